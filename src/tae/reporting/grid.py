"""Scoring a whole study: every (benchmark, tracker, enhancer) cell of a pipeline, and its Δs."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tae.data import Benchmark, load_index
from tae.evaluation import Comparison, OPEResult, Protocol, compare, evaluate_folder


CLEAN_LABEL = "clean"
"""The enhancer folder of a tracker's results on NightSynth's daylight rendering (``track.frames=high``)."""


@dataclass(frozen=True, order=True)
class Cell:
    """One result folder ``results/<benchmark>/<tracker>/<enhancer>``."""

    benchmark: str
    tracker: str
    enhancer: str

    @property
    def key(self) -> str:
        return f"{self.benchmark}/{self.tracker}/{self.enhancer}"


def load_benchmarks(prepared: str | Path, names: Iterable[str]) -> dict[str, Benchmark]:
    """The prepared benchmarks ``<prepared>/<name>/index.json``."""
    return {name: load_index(Path(prepared) / name / "index.json") for name in names}


def score_grid(
    benchmarks: Mapping[str, Benchmark],
    results: str | Path,
    trackers: Iterable[str],
    enhancers: Iterable[str],
    protocol: Protocol,
    split: str | None = "test",
    n_bootstrap: int = 1000,
    seed: int = 0,
) -> dict[Cell, OPEResult]:
    """Score every cell; a missing or malformed result file is an error naming it."""
    scored: dict[Cell, OPEResult] = {}
    for bench_name, bench in benchmarks.items():
        for tracker in trackers:
            for enhancer in enhancers:
                cell = Cell(bench_name, tracker, enhancer)
                scored[cell] = evaluate_folder(
                    bench, Path(results) / cell.key, protocol, split=split, n_bootstrap=n_bootstrap, seed=seed,
                    label=f"{tracker}/{enhancer}",
                )
    return scored


def compare_grid(
    scored: Mapping[Cell, OPEResult], baseline: str = "none", n_bootstrap: int | None = None, seed: int | None = None
) -> dict[Cell, Comparison]:
    """Each cell against the same tracker with the ``baseline`` enhancer (paired bootstrap)."""
    out: dict[Cell, Comparison] = {}
    for cell, result in scored.items():
        base = Cell(cell.benchmark, cell.tracker, baseline)
        if cell.enhancer != baseline and base in scored:
            out[cell] = compare(result, scored[base], n_bootstrap=n_bootstrap, seed=seed)
    return out


SCALARS = ("auc", "precision", "norm_precision", "success_rate", "fps")
# What `dvc metrics show` lists per cell (one row each): the scores of the paper's tables.
SCORES = ("auc", "precision", "norm_precision")


def cell_metrics(scored: Mapping[Cell, OPEResult], comparisons: Mapping[Cell, Comparison]) -> dict[Cell, dict[str, Any]]:
    """Each cell's scalars ``{auc, ..., fps}`` plus, against the baseline, ``delta_<m>_pp`` and ``p_<m>``."""
    out: dict[Cell, dict[str, Any]] = {}
    for cell in sorted(scored):
        summary = scored[cell].summary(intervals=False)
        leaf = {m: summary[m] for m in SCALARS if summary.get(m) is not None}
        if cell in comparisons:
            overall = comparisons[cell].block()
            for m in SCORES:
                leaf[f"delta_{m}_pp"] = overall[m]["delta_pp"]
                leaf[f"p_{m}"] = overall[m]["p_value"]
        out[cell] = leaf
    return out
