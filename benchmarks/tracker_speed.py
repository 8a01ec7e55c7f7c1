"""Frames/s of each OpenCV tracker on a prepared benchmark (NightSynth by default), with the
``none`` enhancer and with a real enhancer online, and throughput scaling from 1 to 2 processes.

    python benchmarks/tracker_speed.py [--index data/prepared/synth/index.json] [--frames 60]

Prepare NightSynth first (``tae prepare dataset=synth``) or point ``--index`` at any prepared
benchmark. The enhancer is ``zero_dce_pp`` or ``gamma`` where registered (first found), else a
3-layer 32-channel conv net of Zero-DCE size standing in for one (random weights: its speed, not its
output, is what is measured). Speed = frames / summed ``init``+``update`` seconds over the
first ``--frames`` frames of ``--sequences`` test sequences (frame decoding excluded), from the
runner's own ``summary.json``; scaling = frames / wall seconds of a whole run with ``n_jobs``
1 and 2 (decoding included, one torch/OpenCV thread per process), also net of the worker
start-up (the same run on 2-frame sequences).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from functools import partial
from pathlib import Path

import torch
from torch import nn

from tae.data import Sequence, load_index
from tae.enhancers import Enhancer, discover, load_enhancer, register
from tae.trackers import make_tracker
from tae.trackers.opencv import ALGORITHMS
from tae.trackers.runner import TrackJob, run_tracking


@register("speed_conv")
class SpeedConv(Enhancer):
    """Zero-DCE-sized stand-in (3 conv layers, 32 channels, curve output) for timing only."""

    trainable = False

    def __init__(self) -> None:
        super().__init__()
        torch.manual_seed(0)
        self.net = nn.Sequential(nn.Conv2d(3, 32, 3, padding=1), nn.ReLU(), nn.Conv2d(32, 32, 3, padding=1),
                                 nn.ReLU(), nn.Conv2d(32, 3, 3, padding=1), nn.Tanh())

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        a = self.net(x)
        return x + a * x * (1 - x)


def _pick_enhancer() -> str:
    registry = discover()
    return next((n for n in ("zero_dce_pp", "gamma") if n in registry), "speed_conv")


def _cut(seq: Sequence, frames: int) -> Sequence:
    n = min(frames, len(seq))
    return Sequence(seq.name, seq.frames[:n], seq.gt[:n], frame_size=seq.frame_size)


def _run(sequences: list[Sequence], tracker: str, enhancer: str | None, n_jobs: int) -> tuple[dict, float, list[str]]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        jobs = [TrackJob(s, out, partial(make_tracker, tracker), partial(load_enhancer, enhancer) if enhancer else None,
                         mode="online" if enhancer else "none") for s in sequences]
        start = time.perf_counter()
        outcome = run_tracking(jobs, out, {"tracker": tracker}, n_jobs=n_jobs, threads=1)
        wall = time.perf_counter() - start
        return outcome.summary, wall, sorted(outcome.failures)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--index", type=Path, default=Path("data/prepared/synth/index.json"))
    parser.add_argument("--split", default="test")
    parser.add_argument("--sequences", type=int, default=4)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--trackers", default=",".join(ALGORITHMS))
    parser.add_argument("--scaling-tracker", default="csrt", help="a slow tracker, so worker start-up does not dominate")
    args = parser.parse_args()
    if not args.index.is_file():
        raise SystemExit(f"{args.index}: no prepared benchmark; run `tae prepare dataset=synth` or pass --index")
    benchmark = load_index(args.index)
    sequences = [_cut(s, args.frames) for s in benchmark.split(args.split)[: args.sequences]]
    w, h = sequences[0].frame(0).shape[1], sequences[0].frame(0).shape[0]
    enhancer = _pick_enhancer()
    print(f"benchmark {benchmark.name}: {len(sequences)} sequences x {args.frames} frames, {w}x{h}; "
          f"enhancer {enhancer}; torch {torch.__version__}, 1 thread")
    print(f"{'tracker':<11} {'fps none':>9} {'fps tracker':>12} {'fps +' + enhancer:>16}")
    for name in args.trackers.split(","):
        plain, _, failed = _run(sequences, name, None, 1)
        enhanced, _, failed_enhanced = _run(sequences, name, enhancer, 1)
        if plain["fps_tracker"] is None or enhanced["fps_total"] is None:
            print(f"{name:<11} every sequence failed (see the runner's failures.log)")
            continue
        note = f"   failed: {', '.join(sorted(set(failed) | set(failed_enhanced)))}" if failed or failed_enhanced else ""
        print(f"{name:<11} {plain['fps_tracker']:>9.1f} {enhanced['fps_tracker']:>12.1f} {enhanced['fps_total']:>16.1f}{note}")
    frames = sum(len(s) for s in sequences)
    stubs = [_cut(s, 2) for s in sequences]
    print(f"\nscaling ({args.scaling_tracker}, none, {frames} frames; wall clock incl. decoding; start-up = the same "
          "run on 2-frame sequences):")
    for n_jobs in (1, 2):
        _, wall, _ = _run(sequences, args.scaling_tracker, None, n_jobs)
        _, startup, _ = _run(stubs, args.scaling_tracker, None, n_jobs)
        print(f"  n_jobs={n_jobs}: {frames / wall:8.1f} frames/s ({wall:.2f} s; start-up {startup:.2f} s; "
              f"{frames / max(wall - startup, 1e-9):.1f} frames/s without it)")


if __name__ == "__main__":
    main()
