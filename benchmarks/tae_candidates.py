"""TAE candidates under a training budget: `tae train` once per setting, timed, with the target-
awareness diagnostics on the validation crops and on fixed crops of the test split (what a
tracker feeds the enhancer): target-aware gain (TAG), background noise amplification, objectness
IoU, fusion weights (mean and largest), mean M and lift inside vs outside the box.

With ``--track kcf csrt mosse`` each trained model also enhances every frame of the test split
(whole frames, as ``tae enhance`` does) in front of those trackers: OPE AUC (default protocol,
v4r) per tracker, and the raw frames' AUC once as the reference.

Run (after ``tae prepare dataset=synth``):
``OMP_NUM_THREADS=1 PYTHONPATH=src:benchmarks python benchmarks/tae_candidates.py [--budget cpu]
[--only name ...] [--setting 'name=override override ...'] [--track kcf ...] [--json out.json]``.
Without ``--setting`` it runs the rows of the table of docs/measurements/tae-ablation.md (``SETTINGS``).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from search_region_tracking import track
from tae.data import load_index
from tae.enhancers import load_enhancer
from tae.enhancers.online import OnlineEnhancer
from tae.evaluation.ope import evaluate
from tae.stages import train
from tae.stages.config import compose

UNET = ["model=tae_unet"]
# the HighlightNet backbone as HighlightNet initialises it, its objectness head on F alone without GroupNorm
OFFICIAL = ["model.features_init=official", "model.objectness_rgb=false", "model.objectness_norm=false"]
SETTINGS = {
    # HighlightNet backbone: Table 3's rows with the default settings
    "hl_baseline": ["model.target_aware=false", "model.multi_curve=false"],
    "hl_ta": ["model.multi_curve=false"],
    "hl_default": [],
    # what each default choice does, one at a time
    "hl_unbounded": ["model.gpp_max_weight=null"],
    "hl_alpha_at_lr": ["train.optim.lr_scales.alpha.logit=1"],
    "hl_alpha_005": ["model.alpha_range=[0.05,0.95]"],
    "hl_width16": ["model.objectness_width=16"],
    "hl_official_init": OFFICIAL,
    # what does not raise the objectness IoU: twice the steps, a context branch that sees the whole crop
    "hl_768_steps": ["train.epochs=32"],
    "hl_context_124px": ["model.objectness_dilations=[1,2,4,8]"],
    # F, O and M at half resolution (the speed option)
    "hl_feature_scale2": ["model.feature_scale=2"],
    # the paper's forms of Eq. 4 and 8
    "hl_gated": ["model.fusion=weighted_sum"],
    "hl_literal": ["model.mask_gating=none", "model.fusion=weighted_sum"],
    # all four choices undone: width 16, unbounded fusion, alpha at the base lr, 4 epochs (96 steps)
    "hl_none_of_the_four": ["model.objectness_width=16", "model.gpp_max_weight=null",
                            "train.optim.lr_scales.alpha.logit=1", "train.epochs=4"],
    # the U-Net TAE with our fusion
    "unet_mask_weighted": [*UNET, "model.fusion=mask_weighted"],
}
KEYS = ("tag", "noise_amplification", "objectness_iou", "weight_gamma", "weight_log", "weight_sigmoid",
        "weight_max_gamma", "weight_max_log", "weight_max_sigmoid", "mask_inside", "mask_outside",
        "lift_inside", "lift_outside", "loss_exp")


def measure(overrides: list[str], budget: str, out: Path) -> tuple[dict, Path, Path]:
    """Train with ``overrides`` (MLflow off) under ``out``: (seconds, steps, val and test metrics),
    the best checkpoint and the benchmark index it trained on."""
    cfg = compose([
        f"budget={budget}", f"paths.models={out}/models", f"paths.metrics={out}/metrics",
        "train.mlflow.enabled=false", "trainer.enable_progress_bar=false", *overrides,
    ])
    start = time.perf_counter()
    result = train.run(cfg)
    row = {"seconds": time.perf_counter() - start, "steps": result["global_step"], "params": result["params"],
           "val": result.get("val", {}), "test": result.get("test", {})}
    return row, Path(cfg.train.out_dir) / "last.ckpt", train.benchmark_index(cfg)


def tracking_auc(weights: Path | None, index: Path, trackers: list[str], split: str = "test") -> dict[str, Any]:
    """OPE AUC of each tracker on ``split`` with every frame enhanced by ``weights`` (None: raw frames),
    and under ``"ci"`` its 95 % bootstrap interval over sequences."""
    online = None if weights is None else OnlineEnhancer(load_enhancer("tae", weights=str(weights),
                                                                       options_from_checkpoint=True))
    gt, boxes = {}, {t: {} for t in trackers}
    for seq in load_index(index).split(split):
        frames = [seq.frame(i) for i in range(len(seq))]
        frames = frames if online is None else [online(f) for f in frames]
        gt[seq.name] = seq.gt
        for name in trackers:
            boxes[name][seq.name], _ = track(name, frames, seq.gt[0], None)
    summaries = {name: evaluate(gt, boxes[name]).summary() for name in trackers}
    return {**{name: float(s["auc"]) for name, s in summaries.items()},
            "ci": {name: [float(v) for v in s["intervals"]["auc"]] for name, s in summaries.items()}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--budget", default="cpu")
    parser.add_argument("--only", nargs="*", help="names of SETTINGS to run")
    parser.add_argument("--setting", action="append", default=[], help="'name=override override ...' (repeatable)")
    parser.add_argument("--json", help="also write the rows here")
    parser.add_argument("--keep", help="train under this folder (<name>/models/...) instead of a temporary one")
    parser.add_argument("--track", nargs="*", default=[], help="trackers to run on the enhanced test split (AUC)")
    args = parser.parse_args()
    if args.setting:
        chosen = {k: v.split() for k, v in (s.split("=", 1) for s in args.setting)}
    else:
        chosen = {k: v for k, v in SETTINGS.items() if not args.only or k in args.only}
    print(f"load average at start: {os.getloadavg()}", flush=True)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        if args.keep:
            tmp = args.keep
        index = None
        for name, overrides in chosen.items():
            rows[name], weights, index = measure(overrides, args.budget, Path(tmp) / name)
            if args.track:
                rows[name]["auc"] = tracking_auc(weights, index, args.track)
            rows[name]["load_after"] = os.getloadavg()[0]
            print(name, json.dumps(rows[name]), flush=True)
        if args.track and index is not None:
            raw = tracking_auc(None, index, args.track)
            print("raw frames AUC:", json.dumps(raw), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    auc_heads = "".join(f" AUC {t} |" for t in args.track)
    for part in ("test", "val"):
        print(f"\n{part} crops\n| setting | params | s | steps | {' | '.join(KEYS)} |{auc_heads}")
        print("|---" * (len(KEYS) + 4 + len(args.track)) + "|")
        for name, row in rows.items():
            cells = " | ".join(f"{row[part].get(k, float('nan')):.3f}" for k in KEYS)
            aucs = "".join(f" {row['auc'][t]:.3f} |" for t in args.track)
            print(f"| {name} | {row['params']:,} | {row['seconds']:.0f} | {row['steps']} | {cells} |{aucs}")


if __name__ == "__main__":
    main()
