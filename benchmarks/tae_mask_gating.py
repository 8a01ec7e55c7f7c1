"""TAE target-awareness under a training budget: `tae train` once per setting, timed, with the
validation diagnostics (mean M, output luma and lift inside vs outside the box, objectness IoU,
fusion weights).

Run (after ``tae prepare dataset=synth``):
``OMP_NUM_THREADS=2 PYTHONPATH=src python benchmarks/tae_mask_gating.py [--budget cpu]
[--setting 'name=override override ...']``. Without ``--setting`` it runs the README table's
rows: full TAE before the fix (``none``, PyTorch default head init, batch 8), ``objectness``
at batch 8, ``none`` and ``objectness`` (the shipped default), and the +TA variant with each.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from tae.stages import train
from tae.stages.config import compose

# the rows of the README's "Target awareness" table
SETTINGS = {
    "tae_before": ["model.mask_gating=none", "model.objectness_prior=null", "train.batch_size=8"],
    "tae_objectness_batch8": ["train.batch_size=8"],
    "tae_none": ["model.mask_gating=none"],
    "tae_objectness": [],
    "ta_none": ["model.multi_curve=false", "model.mask_gating=none"],
    "ta_objectness": ["model.multi_curve=false"],
}
KEYS = ("mask_inside", "mask_outside", "luma_inside", "luma_outside", "lift_inside", "lift_outside",
        "objectness_iou", "weight_gamma", "weight_log", "weight_sigmoid", "loss_exp", "loss_loc")


def measure(overrides: list[str], budget: str, out: Path) -> dict:
    """Train with ``overrides`` (MLflow off) under ``out``; the val metrics and wall seconds."""
    cfg = compose([
        f"budget={budget}", f"paths.models={out}/models", f"paths.metrics={out}/metrics",
        "train.mlflow.enabled=false", "trainer.enable_progress_bar=false", *overrides,
    ])
    start = time.perf_counter()
    result = train.run(cfg)
    return {"seconds": time.perf_counter() - start, "steps": result["global_step"], **result["val"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--budget", default="cpu")
    parser.add_argument("--setting", action="append", default=[], help="'name=override override ...' (repeatable)")
    args = parser.parse_args()
    settings = {k: v for k, v in (s.split("=", 1) for s in args.setting)} if args.setting else None
    chosen = {k: v.split() for k, v in settings.items()} if settings else SETTINGS
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, overrides in chosen.items():
            rows[name] = measure(overrides, args.budget, Path(tmp) / name)
            print(name, json.dumps({k: round(v, 4) for k, v in rows[name].items() if k in ("seconds", "steps", *KEYS)}),
                  flush=True)
    print(f"| setting | s | steps | {' | '.join(KEYS)} |")
    for name, row in rows.items():
        cells = " | ".join(f"{row.get(k, float('nan')):.3f}" for k in KEYS)
        print(f"| {name} | {row['seconds']:.0f} | {row['steps']} | {cells} |")


if __name__ == "__main__":
    main()
