"""Score every tracker x enhancer result of the pipeline: per-cell metrics and details, curve CSVs."""

from __future__ import annotations

import time
import uuid
from collections.abc import Collection
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from tae.data import write_json_atomic
from tae.evaluation import Protocol, parse_rule
from tae.evaluation.plots import write_curve_csv
from tae.reporting.crops import flat_metrics, read_crop_diagnostics
from tae.reporting.grid import SCORES, Cell, cell_metrics, compare_grid, load_benchmarks, pipeline_cells, score_cells
from tae.reporting.report import read_target_awareness, read_training_record
from tae.stages.command import stage_main
from tae.tracking import column_keys, pipeline_folder, save_runs_view, stage_run

CURVES = ("success", "precision", "norm_precision")
# The saved view's columns beside the run name (which names the cell): MLflow lists a view's
# metrics, then its tags, each in alphabetical order.
VIEW_METRICS = ("auc", "norm_precision", "precision", "tag")
VIEW_TAGS = ("seed", "variant")
CONFIG_GROUPS = ("evaluation", "pipeline", "experiment")
EXAMPLES = (
    "tae evaluate  # every cell of the embedded pipeline",
    "tae evaluate evaluation.protocol=pysot evaluation.n_bootstrap=0",
    "tae evaluate experiment=table1 pipeline.benchmarks=[uavdark135]",
    "tae evaluate --params params.yaml  # as in dvc.yaml",
)


def protocol_from(cfg: DictConfig) -> Protocol:
    """The OPE protocol of ``cfg.evaluation``: a preset plus individual rule overrides."""
    rules = dict(parse_rule(f"{k}={v}") for k, v in (cfg.evaluation.get("rules") or {}).items())
    return Protocol.preset(str(cfg.evaluation.protocol), **rules)


def score_pipeline(cfg: DictConfig):
    """Scores and Δs of every cell named by ``cfg.pipeline`` (shared by ``evaluate`` and ``report``): each
    tracker with each enhancer, on the daylight rendering (its Δ against the baseline is daylight minus
    night) and the reference tracker."""
    pipeline, ev = cfg.pipeline, cfg.evaluation
    benchmarks = load_benchmarks(cfg.paths.prepared, pipeline.benchmarks)
    enhancers = [str(pipeline.baseline_enhancer), *[e for e in pipeline.enhancers if e != pipeline.baseline_enhancer]]
    cells = pipeline_cells(benchmarks, list(pipeline.trackers), enhancers, pipeline.get("reference_tracker"),
                           pipeline.get("clean_in_use") or ())
    scored = score_cells(benchmarks, cfg.paths.results, cells, protocol_from(cfg), split=ev.split,
                         n_bootstrap=int(ev.n_bootstrap), seed=int(ev.seed))
    comparisons = compare_grid(scored, str(pipeline.baseline_enhancer))
    return benchmarks, scored, comparisons


def run(cfg: DictConfig) -> dict[Cell, dict]:
    """Write, per cell ``<benchmark>/<tracker>/<enhancer>``, ``${paths.metrics}/ope/<cell>.json`` (AUC,
    precision, normalized precision: what ``dvc metrics show`` lists) and ``${paths.metrics}/details/<cell>.json``
    (every scalar, Δs with intervals and p-values, per-sequence, attribute and category scores, and
    ``crops``: the in-crop diagnostics with intervals where the cell has them), and
    ``${paths.plots}/<benchmark>/*.csv``."""
    started = int(time.time() * 1000)
    _, scored, comparisons = score_pipeline(cfg)
    metrics_dir = Path(cfg.paths.metrics)
    leaves = cell_metrics(scored, comparisons)
    crops = cell_diagnostics(cfg, scored)
    for cell, result in scored.items():
        detail = {"metrics": leaves[cell], **result.to_dict()}
        if cell in comparisons:
            detail["delta"] = comparisons[cell].to_dict()
        if cell in crops:  # in the details (and MLflow), not in ope/: `dvc metrics show` keeps one short row per cell
            detail["crops"] = crops[cell]
            leaves[cell].update(flat_metrics(crops[cell]))
        write_json_atomic(metrics_dir / "details" / f"{cell.key}.json", detail)
        write_json_atomic(metrics_dir / "ope" / f"{cell.key}.json", {m: leaves[cell][m] for m in SCORES if m in leaves[cell]})
    plots = Path(cfg.paths.plots)
    for bench in cfg.pipeline.benchmarks:
        cells = {f"{c.tracker}/{c.enhancer}": r for c, r in scored.items() if c.benchmark == bench}
        for curve in CURVES:
            write_curve_csv(cells, plots / str(bench) / f"{curve}.csv", curve, layout="long")
    if cfg.get("mlflow", {}).get("enabled", True):
        _log_cells(cfg, scored, leaves, metrics_dir, started)
    print(f"tae evaluate: scored {len(scored)} cells under {protocol_from(cfg).name} -> {metrics_dir / 'ope'}")
    return leaves


def cell_diagnostics(cfg: DictConfig, scored: dict[Cell, Any]) -> dict[Cell, dict[str, Any]]:
    """The in-crop diagnostics of each cell that has them (``tae.trackers.diagnostics``), over its
    scored sequences, with intervals from ``evaluation.n_bootstrap`` and ``evaluation.seed``."""
    ev = cfg.evaluation
    found = {cell: read_crop_diagnostics(Path(cfg.paths.results), cell, result.sequences, int(ev.n_bootstrap),
                                         int(ev.seed)) for cell, result in scored.items()}
    return {cell: block for cell, block in found.items() if block}


def _log_cells(cfg: DictConfig, cells: Collection[Cell], leaves: dict[Cell, dict], metrics_dir: Path, started: int) -> None:
    """One MLflow run per cell (``<benchmark>/<tracker>/<enhancer>``), each spanning the scoring (which
    covers all cells at once): the cell's scores and Δs under their plain names (``auc``, ...; one
    column of the runs table each), its in-crop diagnostics (``crops/<kind>/<measure>``, where
    tracked with them) and its enhancer's target-aware gain on the training crops (``tag``), where
    it was trained here; then the saved view "<pipeline>: cells by AUC" of this evaluation's runs."""
    evaluation = uuid.uuid4().hex[:12]
    enhancers = sorted({cell.enhancer for cell in cells})
    records = {name: read_training_record(metrics_dir / "train", name) for name in enhancers}
    gains = read_target_awareness(metrics_dir / "train", enhancers)
    for cell in sorted(cells):
        identity = cell_identity(cfg, cell, records[cell.enhancer])
        with stage_run("evaluate", {**identity, "evaluation": dict(cfg.evaluation)},
                       {**identity, "tae.evaluation": evaluation}, run_name=cell.key, start_time=started) as run:
            run.log_metrics({**leaves[cell], "tag": gains.get(cell.enhancer, {}).get("tag")})
            run.log_artifact(metrics_dir / "details" / f"{cell.key}.json", "ope")
    folder = pipeline_folder()
    label = "study" if folder == "." else Path(folder).name
    address = save_runs_view(label, f"{label}: cells by AUC (last tae evaluate)", f"tags.`tae.evaluation` = '{evaluation}'",
                             column_keys(tags=VIEW_TAGS, metrics=VIEW_METRICS), column_keys(metrics=["auc"])[0])
    print(f"tae evaluate: the cells side by side in `mlflow ui`: {address}")


def cell_identity(cfg: DictConfig, cell: Cell, record: dict[str, Any] | None) -> dict[str, str]:
    """What tells a cell's run from the others (its tags and params: ``tags.variant = 'ta'``):
    ``benchmark``, ``tracker``, ``enhancer``, ``variant`` and ``seed``. ``variant``: what ``tae train``
    recorded for its enhancer (``baseline``, ``ta``, ``ta_mc`` for Table 3's rows), else the enhancer
    config's ``variant``, else its name. ``seed``: the seed its enhancer was trained with, else the
    study's ``seed``."""
    options = (cfg.get("enhancers") or {}).get(cell.enhancer) or {}
    variant = (record or {}).get("variant") or options.get("variant") or cell.enhancer
    seed = (record or {}).get("seed", cfg.get("seed"))
    return {"benchmark": cell.benchmark, "tracker": cell.tracker, "enhancer": cell.enhancer,
            "variant": str(variant), "seed": str(seed)}


def main(argv: list[str]) -> int:
    return stage_main(run, argv, "evaluate")
