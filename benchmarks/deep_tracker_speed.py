"""Frames/s of each deep tracker port alone and with TAE / Zero-DCE++ in its crop hook, plus
parameters and MACs of its network, printed as a Markdown table.

    OMP_NUM_THREADS=1 PYTHONPATH=src python benchmarks/deep_tracker_speed.py [--frames 30] [--names prl lpat]

A tracker that ``tae train-tracker`` can train gets a second row at the network size ``budget=cpu``
trains (``train_tracker.network`` of the composed config), e.g. ``lpat (budget=cpu)``.

Every registered ``DeepTracker`` runs on CPU (``--threads`` intra-op threads) and, where CUDA is
present, on ``cuda``, over ``--frames`` synthetic 1280x720 frames (a textured target drifting
over a dark textured background, the same for every tracker). The networks and enhancers carry
freshly initialised weights: their speed, not their output, is measured (the crop sizes and the
work per frame do not depend on the weights). fps = frames / summed ``init`` + ``update``
seconds (frame 1 included, frame synthesis excluded), also by the process's CPU seconds for the
tracker alone on the CPU (on a machine shared with other jobs, the better estimate of what a quiet
one gives); "+ TAE" and "+ Zero-DCE++" include the
enhancer's time in the crop hook. MACs are counted with ``torch.utils.flop_counter.FlopCounterMode``
(FLOPs / 2: convolutions, matmuls, attention) around ``init`` (template branch) and one ``update``
(search branch).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from tae.enhancers import load_enhancer
from tae.enhancers.online import OnlineEnhancer
from tae.trackers.deep import DeepTracker, deep_trackers, param_count

ENHANCERS = {"TAE": "tae", "Zero-DCE++": "zero_dce_pp"}


def synthetic_frames(n: int, width: int = 1280, height: int = 720, seed: int = 0) -> tuple[list[np.ndarray], np.ndarray]:
    """``n`` RGB frames with a 64x40 textured target moving 3 px/frame, and its first box."""
    rng = np.random.default_rng(seed)
    background = rng.integers(0, 60, (height, width, 3)).astype(np.uint8)
    target = rng.integers(90, 200, (40, 64, 3)).astype(np.uint8)
    frames = []
    for i in range(n):
        frame = background.copy()
        x, y = 400 + 3 * i, 300 + i
        frame[y:y + 40, x:x + 64] = target
        frames.append(frame)
    return frames, np.array([400.0, 300.0, 64.0, 40.0])


def fresh_tracker(cls: type[DeepTracker], device: str, architecture: dict | None = None) -> DeepTracker:
    """``cls`` with its default options (network size ``architecture``) and a freshly initialised
    network on ``device``.

    Built with a placeholder network first, since some ports make their network from their
    options (``build_network`` on the instance)."""
    tracker = cls(device=device, network=object(), **(architecture or {}))
    torch.manual_seed(0)
    tracker.net = tracker.build_network().to(tracker.device).eval()
    return tracker


def synchronise(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def fps(tracker: DeepTracker, frames: list[np.ndarray], box: np.ndarray) -> tuple[float, float]:
    """Frames per second of ``init`` on frame 1 and ``update`` on the rest, after one warm-up run:
    by wall clock, and by this process's CPU time (what a loaded machine inflates less)."""
    for timed in (False, True):
        total = cpu = 0.0
        for i, frame in enumerate(frames if timed else frames[:3]):
            synchronise(tracker.device)
            start, cpu_start = time.perf_counter(), time.process_time()
            tracker.init(frame, box) if i == 0 else tracker.update(frame)
            synchronise(tracker.device)
            total += time.perf_counter() - start
            cpu += time.process_time() - cpu_start
    return len(frames) / total, len(frames) / cpu


def gmacs(tracker: DeepTracker, frames: list[np.ndarray], box: np.ndarray) -> tuple[float, float]:
    """GMAC of ``init`` (the template branch) and of one ``update`` (the search branch): counted
    around the tracker's own calls, so it holds for any network interface."""
    init, update = FlopCounterMode(display=False), FlopCounterMode(display=False)
    with init:
        tracker.init(frames[0], box)
    with update:
        tracker.update(frames[1])
    return init.get_total_flops() / 2e9, update.get_total_flops() / 2e9


def sizes(names: list[str]) -> list[tuple[str, str, dict]]:
    """(tracker, row label, network options): each at its official size, and the trainable ones
    also at the size ``budget=cpu`` trains."""
    from tae.stages.config import compose
    from tae.training.tracker import TRAINING_RULES

    out = []
    for name in names:
        out.append((name, name, {}))
        if name in TRAINING_RULES:
            network = compose([f"tracker={name}", "budget=cpu"]).train_tracker.network
            out.append((name, f"{name} (budget=cpu)", {k: v for k, v in network.items() if v is not None}))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--names", nargs="*", help="trackers to measure (default: every registered deep tracker)")
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    registry = deep_trackers()
    names = args.names or sorted(registry)
    unknown = sorted(set(names) - set(registry))
    if unknown:
        parser.error(f"unknown deep trackers {unknown}; registered: {sorted(registry)}")
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    frames, box = synthetic_frames(args.frames)
    cuda = f"; cuda: {torch.cuda.get_device_name(0)}" if "cuda" in devices else ""
    print(f"{args.frames} frames 1280x720; cpu: {args.threads} thread(s){cuda}; torch {torch.__version__}; "
          "MACs by FlopCounterMode (FLOPs/2)\n")
    header = ["tracker", "params", "GMAC init", "GMAC update", "fps alone by CPU time (cpu)"] + [
        f"fps {what} ({device})" for device in devices for what in ("alone", *(f"+ {e}" for e in ENHANCERS))]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for name, label, architecture in sizes(names):
        cls = registry[name]
        row: list[str] = []
        for device in devices:
            tracker = fresh_tracker(cls, device, architecture)
            alone, by_cpu = fps(tracker, frames, box)
            if not row:
                row = [label, f"{param_count(tracker.net) / 1e6:.2f} M", *(f"{g:.3f}" for g in gmacs(tracker, frames, box)),
                       f"{by_cpu:.1f}"]
            row.append(f"{alone:.1f}")
            for enhancer in ENHANCERS.values():
                tracker.set_enhancer(OnlineEnhancer(load_enhancer(enhancer), device), where="crops")
                row.append(f"{fps(tracker, frames, box)[0]:.1f}")
            tracker.set_enhancer(None)
        print("| " + " | ".join(row) + " |", flush=True)


if __name__ == "__main__":
    main()
