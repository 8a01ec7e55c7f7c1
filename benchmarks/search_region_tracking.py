"""Whole-frame trackers with an enhancer on the whole frame vs on the search region only.

For each tracker (default KCF, CSRT, MOSSE) on a prepared benchmark split, OPE (v4r preset,
bootstrap intervals over sequences) of four inputs: raw frames (``none``), every frame enhanced
(``frame``: computed once per frame and shared by the trackers), the search region around the
previous box enhanced (``search_region``, ``tae.enhancers.search_region``, outside kept) and the
same with the rest of the frame through the region's tone curve (``search_region+curve``).
Enhancement milliseconds per frame are printed beside the scores.

Run (after ``tae prepare dataset=synth`` and ``tae train budget=cpu``):
``OMP_NUM_THREADS=1 PYTHONPATH=src python benchmarks/search_region_tracking.py --weights models/tae/last.ckpt
[--index data/prepared/synth/index.json] [--split test] [--crop-size 128] [--trackers kcf csrt mosse]
[--modes none frame ...]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch

from tae.data import load_index
from tae.enhancers import load_enhancer
from tae.enhancers.online import OnlineEnhancer
from tae.enhancers.search_region import PYSOT_CONTEXT, SearchRegionEnhancer
from tae.evaluation.ope import evaluate
from tae.trackers import make_tracker

MODES = ("none", "frame", "search_region", "search_region+curve")


def track(tracker_name: str, frames: list[np.ndarray], init: np.ndarray,
          region: SearchRegionEnhancer | None) -> tuple[np.ndarray, float]:
    """OPE boxes of one sequence and the seconds spent enhancing."""
    tracker = make_tracker(tracker_name)
    if region is not None:
        tracker.set_enhancer(region, where="search_region")
    boxes, spent = [tracker.init(frames[0], init)], tracker.enhance_seconds
    for frame in frames[1:]:
        boxes.append(tracker.update(frame))
        spent += tracker.enhance_seconds
    return np.array(boxes), spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--weights", required=True, help="a `tae train` checkpoint")
    parser.add_argument("--index", default="data/prepared/synth/index.json")
    parser.add_argument("--split", default="test")
    parser.add_argument("--crop-size", type=int, default=128, help="the training crop size (train.data.crop_size)")
    parser.add_argument("--context", type=float, default=PYSOT_CONTEXT)
    parser.add_argument("--trackers", nargs="*", default=["kcf", "csrt", "mosse"])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--max-sequences", type=int, help="only the first N sequences of the split")
    parser.add_argument("--modes", nargs="*", choices=MODES, default=list(MODES), help="inputs to compare")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"load average at start: {os.getloadavg()}", flush=True)
    online = OnlineEnhancer(load_enhancer("tae", weights=args.weights, options_from_checkpoint=True))
    regions = {
        "search_region": SearchRegionEnhancer(online, args.crop_size, args.context, "keep"),
        "search_region+curve": SearchRegionEnhancer(online, args.crop_size, args.context, "region_curve"),
    }
    sequences = load_index(args.index).split(args.split)[: args.max_sequences]
    gt = {seq.name: seq.gt for seq in sequences}
    modes = args.modes
    boxes = {(t, m): {} for t in args.trackers for m in modes}
    seconds = {(t, m): 0.0 for t in args.trackers for m in modes}
    n_frames = sum(len(seq) for seq in sequences)
    for seq in sequences:
        raw = [seq.frame(i) for i in range(len(seq))]
        start = time.perf_counter()
        enhanced = [online(frame) for frame in raw] if "frame" in modes else []
        frame_s = time.perf_counter() - start
        for name in args.trackers:
            for mode in modes:
                frames = enhanced if mode == "frame" else raw
                boxes[name, mode][seq.name], spent = track(name, frames, seq.gt[0], regions.get(mode))
                seconds[name, mode] += frame_s if mode == "frame" else spent
        print(f"{seq.name}: {len(seq)} frames", flush=True)
    print(f"\n{len(sequences)} sequences, {n_frames} frames of {args.index} ({args.split}); "
          f"load average after: {os.getloadavg()}")
    print("| tracker | input | AUC [95% CI] | precision [95% CI] | enhance ms/frame |")
    print("|---|---|---|---|---|")
    for name in args.trackers:
        for mode in modes:
            s = evaluate(gt, boxes[name, mode]).summary()
            ci = s["intervals"]
            print(f"| {name} | {mode} | {s['auc']:.3f} [{ci['auc'][0]:.3f}, {ci['auc'][1]:.3f}] | "
                  f"{s['precision']:.3f} [{ci['precision'][0]:.3f}, {ci['precision'][1]:.3f}] | "
                  f"{1e3 * seconds[name, mode] / n_frames:.1f} |")


if __name__ == "__main__":
    main()
