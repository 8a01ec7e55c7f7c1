"""Scoring a whole study: every (benchmark, tracker, enhancer) cell of a pipeline, and its Δs."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tae.data import Benchmark, load_index
from tae.evaluation import Comparison, OPEResult, Protocol, compare, evaluate_folder


DAYLIGHT_FRAMES = "high"
"""NightSynth's daylight rendering of its frames (``track.frames=high``)."""
CLEAN_LABEL = "clean"
"""The enhancer folder of a tracker's results on the daylight rendering: the `clean` row."""
REFERENCE_ENHANCER = "none"
"""The reference tracker (the static box) reads no frames: it runs without enhancer only."""


def rendering_label(frames: str) -> str:
    """The enhancer folder of a tracker run on a benchmark's ``frames`` rendering (``track.frames``,
    enhancer none): ``clean`` for the daylight one, else the rendering's own name (``low2``)."""
    return CLEAN_LABEL if frames == DAYLIGHT_FRAMES else frames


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


def pipeline_cells(
    benchmarks: Iterable[str], trackers: Iterable[str], enhancers: Iterable[str], reference_tracker: str | None = None,
    daylight: Iterable[str] = (),
) -> list[Cell]:
    """The cells a pipeline produces: every tracker with every enhancer (``enhancers`` starts with the
    baseline) on every benchmark, the reference tracker once per benchmark, and every tracker on the
    daylight rendering of each benchmark in ``daylight``."""
    benchmarks, trackers, daylight = list(benchmarks), list(trackers), set(daylight)
    cells = [Cell(b, t, e) for b in benchmarks for t in trackers for e in enhancers]
    cells += [Cell(b, t, CLEAN_LABEL) for b in benchmarks if b in daylight for t in trackers]
    if reference_tracker:
        cells += [Cell(b, reference_tracker, REFERENCE_ENHANCER) for b in benchmarks]
    return cells


def score_cells(
    benchmarks: Mapping[str, Benchmark],
    results: str | Path,
    cells: Iterable[Cell],
    protocol: Protocol,
    split: str | None = "test",
    n_bootstrap: int = 1000,
    seed: int = 0,
) -> dict[Cell, OPEResult]:
    """Score every cell; a missing or malformed result file is an error naming it."""
    return {
        cell: evaluate_folder(benchmarks[cell.benchmark], Path(results) / cell.key, protocol, split=split,
                              n_bootstrap=n_bootstrap, seed=seed, label=f"{cell.tracker}/{cell.enhancer}")
        for cell in cells
    }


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
