"""Score every tracker x enhancer result of the pipeline: per-cell metrics and details, curve CSVs."""

from __future__ import annotations

import time
from pathlib import Path

from omegaconf import DictConfig

from tae.data import write_json_atomic
from tae.evaluation import Protocol, parse_rule
from tae.evaluation.plots import write_curve_csv
from tae.reporting.grid import SCORES, Cell, cell_metrics, compare_grid, load_benchmarks, pipeline_cells, score_cells
from tae.stages.config import stage_main
from tae.tracking import stage_run

CURVES = ("success", "precision", "norm_precision")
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
                           pipeline.get("daylight_in_use") or ())
    scored = score_cells(benchmarks, cfg.paths.results, cells, protocol_from(cfg), split=ev.split,
                         n_bootstrap=int(ev.n_bootstrap), seed=int(ev.seed))
    comparisons = compare_grid(scored, str(pipeline.baseline_enhancer))
    return benchmarks, scored, comparisons


def run(cfg: DictConfig) -> dict[Cell, dict]:
    """Write, per cell ``<benchmark>/<tracker>/<enhancer>``, ``${paths.metrics}/ope/<cell>.json`` (AUC,
    precision, normalized precision: what ``dvc metrics show`` lists) and ``${paths.metrics}/details/<cell>.json``
    (every scalar, Δs with intervals and p-values, per-sequence, attribute and category scores), and
    ``${paths.plots}/<benchmark>/*.csv``."""
    started = int(time.time() * 1000)
    _, scored, comparisons = score_pipeline(cfg)
    metrics_dir = Path(cfg.paths.metrics)
    leaves = cell_metrics(scored, comparisons)
    for cell, result in scored.items():
        detail = {"metrics": leaves[cell], **result.to_dict()}
        if cell in comparisons:
            detail["delta"] = comparisons[cell].to_dict()
        write_json_atomic(metrics_dir / "details" / f"{cell.key}.json", detail)
        write_json_atomic(metrics_dir / "ope" / f"{cell.key}.json", {m: leaves[cell][m] for m in SCORES if m in leaves[cell]})
    plots = Path(cfg.paths.plots)
    for bench in cfg.pipeline.benchmarks:
        cells = {f"{c.tracker}/{c.enhancer}": r for c, r in scored.items() if c.benchmark == bench}
        for curve in CURVES:
            write_curve_csv(cells, plots / str(bench) / f"{curve}.csv", curve, layout="long")
    # One MLflow run per cell (for comparing cells); each spans the scoring, which covers all cells at once.
    for cell in sorted(scored) if cfg.get("mlflow", {}).get("enabled", True) else []:
        with stage_run("evaluate", {"evaluation": dict(cfg.evaluation)}, _tags(cfg, cell), run_name=f"evaluate/{cell.key}",
                       start_time=started) as run:
            run.log_metrics({f"ope/{cell.key}/{k}": v for k, v in leaves[cell].items()})
            run.log_artifact(metrics_dir / "details" / f"{cell.key}.json", "ope")
    print(f"tae evaluate: scored {len(scored)} cells under {protocol_from(cfg).name} -> {metrics_dir / 'ope'}")
    return leaves


def _tags(cfg: DictConfig, cell: Cell) -> dict[str, str]:
    variant = cfg.get("enhancers", {}).get(cell.enhancer, {}).get("variant") if cfg.get("enhancers") else None
    return {"benchmark": cell.benchmark, "tracker": cell.tracker, "enhancer": cell.enhancer,
            "variant": str(variant or cell.enhancer)}


def main(argv: list[str]) -> int:
    return stage_main(run, argv, "evaluate")
