"""What the in-crop diagnostics (``track.diagnostics``) cost: LPAT with an enhancer in its crops,
tracked with the diagnostics off and on, in the same process, as ratios.

Each sequence of the split runs through the runner's own ``track_sequence`` (the path ``tae track``
takes) with ``diagnostics`` off and on, alternating which goes first, ``--repeats`` times; the
figure is the median over repeats of (seconds on) / (seconds off) over the sequences: the summed
per-frame seconds of ``init`` + ``update`` (tracker, enhancer and diagnostics, from the timing
files), and the wall clock around ``track_sequence`` (frame decoding and model loading included);
plus the diagnostics' share of the on-run's per-frame seconds and how many crops had the target
to measure. Load average (``os.getloadavg``) is printed before and after:
on a shared machine the ratio, not the seconds, is the figure.

Run (after the embedded pipeline's ``prepare``, ``train`` and ``train_tracker`` stages, e.g.
``dvc repro train train_tracker``):
``OMP_NUM_THREADS=1 PYTHONPATH=src python benchmarks/crop_diagnostics_overhead.py
[--index data/prepared/synth/index.json] [--tracker-weights models/lpat/last.ckpt]
[--enhancer tae --enhancer-weights models/tae/last.ckpt] [--max-sequences 4] [--repeats 3] [--every 1]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import torch

from tae.data import load_index
from tae.enhancers import load_enhancer
from tae.trackers import make_tracker
from tae.trackers.runner import TrackJob, timing_file, track_sequence


def load() -> str:
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--index", default="data/prepared/synth/index.json")
    parser.add_argument("--split", default="test")
    parser.add_argument("--tracker-weights", default="models/lpat/last.ckpt", help="a `tae train-tracker` LPAT checkpoint")
    parser.add_argument("--enhancer", default="tae")
    parser.add_argument("--enhancer-weights", default="models/tae/last.ckpt", help="its checkpoint (options from it)")
    parser.add_argument("--max-sequences", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--every", type=int, default=1, help="track.diagnostics_every: search crops of every k-th frame")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    bench = load_index(args.index)
    names = bench.splits[args.split][: args.max_sequences]
    enhancer = load_enhancer(args.enhancer, args.enhancer_weights, options_from_checkpoint=True)

    def tracker():
        return make_tracker("lpat", weights=args.tracker_weights, options_from_checkpoint=True)

    print(f"LPAT ({args.tracker_weights}) + {args.enhancer} ({args.enhancer_weights}) in its crops; "
          f"{len(names)} sequences of {bench.name}/{args.split}, {sum(len(bench[n]) for n in names)} frames; "
          f"search crops measured every {args.every} frame(s); {args.threads} thread(s), torch {torch.__version__}; {load()}")
    ratios, walls, shares, measured = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(args.repeats):
            wall, frame_s, timings = {False: 0.0, True: 0.0}, {}, {}
            for diagnostics in ((False, True) if repeat % 2 == 0 else (True, False)):
                out = Path(tmp) / f"diagnostics_{diagnostics}"
                for name in names:
                    job = TrackJob(bench[name], out, tracker, lambda: enhancer, "crops", mode="online",
                                   diagnostics=int(diagnostics) * args.every)
                    start = time.perf_counter()
                    track_sequence(job)
                    wall[diagnostics] += time.perf_counter() - start
                timings[diagnostics] = [json.loads(timing_file(out, n).read_text()) for n in names]
                frame_s[diagnostics] = sum(sum(t["tracker_s"]) + sum(t["enhance_s"]) + sum(t.get("diagnostic_s", []))
                                           for t in timings[diagnostics])
            ratios.append(frame_s[True] / frame_s[False])
            walls.append(wall[True] / wall[False])
            shares.append(sum(sum(t["diagnostic_s"]) for t in timings[True]) / frame_s[True])
            crops = [v for t in timings[True] for kind in t["diagnostics"].values() for v in kind["tag"]]
            measured.append((sum(v is not None for v in crops), len(crops)))
            print(f"repeat {repeat + 1}: per-frame seconds off {frame_s[False]:.1f}, on {frame_s[True]:.1f} "
                  f"(ratio {ratios[-1]:.3f}); wall ratio {walls[-1]:.3f}; diagnostics {100 * shares[-1]:.1f}% of the "
                  f"on-run's per-frame seconds; {load()}", flush=True)
    print(f"\nmedian ratio on / off, per-frame seconds (init + update): {statistics.median(ratios):.3f} "
          f"(range {min(ratios):.3f}-{max(ratios):.3f}); wall clock incl. frame decoding and set-up: "
          f"{statistics.median(walls):.3f}; diagnostics' share: median {100 * statistics.median(shares):.1f}%; "
          f"crops with the target to measure: {measured[-1][0]} of {measured[-1][1]}; {load()}")

if __name__ == "__main__":
    main()
