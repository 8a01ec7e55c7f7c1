"""OTB-style success / precision plots (PNG and SVG) and CSV curve files for ``dvc plots``."""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from tae.evaluation.ope import CENTRE_THRESHOLDS, NORM_THRESHOLDS, OPEResult

# curve key -> (x values of a result, axis label, score key, score shown in the legend)
CURVES = {
    "success": ("Overlap threshold", "Success rate", "auc", "AUC"),
    "precision": ("Location error threshold (px)", "Precision", "precision", "P@20"),
    "norm_precision": ("Normalized location error threshold", "Normalized precision", "norm_precision", "NP@0.2"),
}


def curve_x(result: OPEResult, curve: str) -> np.ndarray:
    """Thresholds of ``curve`` under the result's protocol."""
    if curve == "success":
        return result.protocol.overlap_threshold_values()
    if curve == "precision":
        return CENTRE_THRESHOLDS
    if curve == "norm_precision":
        return NORM_THRESHOLDS
    raise ValueError(f"unknown curve {curve!r}; expected one of {', '.join(CURVES)}")


def _ranked(summaries: Mapping[str, dict], score: str) -> list[str]:
    """Labels sorted by score, best first (NaN last)."""
    return sorted(summaries, key=lambda label: -summaries[label][score] if summaries[label][score] is not None
                  and math.isfinite(summaries[label][score]) else math.inf)


def _draw(ax, results: Mapping[str, OPEResult], summaries: Mapping[str, dict], curve: str, title: str) -> None:
    xlabel, ylabel, score, _ = CURVES[curve]
    for label in _ranked(summaries, score):
        s = summaries[label]
        ax.plot(curve_x(results[label], curve), s[f"{curve}_curve"], linewidth=2, label=f"{label} [{s[score]:.3f}]")
    ax.set_xlim(0, float(curve_x(next(iter(results.values())), curve)[-1]))
    ax.set_ylim(0, 1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.4)
    ax.legend(loc="lower left" if curve == "success" else "lower right", fontsize="small")


def _save(fig, out_dir: Path, stem: str) -> list[Path]:
    """PNG and SVG via temp files and rename (no partial figures)."""
    paths = []
    for ext in ("png", "svg"):
        path = out_dir / f"{stem}.{ext}"
        tmp = out_dir / f".{stem}.tmp.{ext}"
        fig.savefig(tmp, dpi=150, bbox_inches="tight")
        os.replace(tmp, path)
        paths.append(path)
    return paths


def plot_success_precision(
    results: Mapping[str, OPEResult], out_dir: str | Path, title: str, curves: tuple[str, ...] = ("success", "precision", "norm_precision")
) -> list[Path]:
    """One figure per curve with every tracker / enhancer; legend sorted by score, score in the label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not results:
        raise ValueError("no results to plot")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summaries = {label: r.summary(intervals=False) for label, r in results.items()}
    paths: list[Path] = []
    for curve in curves:
        fig, ax = plt.subplots(figsize=(6, 4.7))
        protocol = next(iter(results.values())).protocol.name
        _draw(ax, results, summaries, curve, f"{CURVES[curve][1]} plots of OPE on {title} ({protocol})")
        paths += _save(fig, out_dir, curve)
        plt.close(fig)
    return paths


def plot_attribute_grid(
    results: Mapping[str, OPEResult], out_dir: str | Path, title: str, curve: str = "success", kind: str = "attributes"
) -> list[Path]:
    """A grid of ``curve`` plots, one panel per attribute (or category) with at least 2 sequences."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = next(iter(results.values()))
    groups = {g: names for g, names in sorted(first.groups()[kind].items()) if len(names) >= 2}
    if not groups:
        return []
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cols = min(3, len(groups))
    rows = math.ceil(len(groups) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 4 * rows), squeeze=False)
    for ax, (group, names) in zip(axes.flat, groups.items()):
        summaries = {label: r.summary(names, intervals=False) for label, r in results.items()}
        _draw(ax, results, summaries, curve, f"{group} ({len(names)})")
    for ax in list(axes.flat)[len(groups):]:
        ax.axis("off")
    fig.suptitle(f"{CURVES[curve][1]} per {kind[:-1] if kind != 'categories' else 'category'} on {title}")
    paths = _save(fig, out_dir, f"{curve}_{kind}")
    plt.close(fig)
    return paths


def write_curve_csv(
    results: Mapping[str, OPEResult],
    path: str | Path,
    curve: str = "success",
    names: Iterable[str] | None = None,
    layout: str = "wide",
) -> Path:
    """Curve CSV for ``dvc plots``.

    ``wide``: a ``threshold`` column and one column per label (``x: threshold``,
    ``y: {file: [label, ...]}``). ``long``: columns ``threshold, value, series``, one row per label
    and threshold, which the pipeline's ``ope_curves`` template colours by series, so a plot
    definition need not know the labels.
    """
    if not results:
        raise ValueError("no results to write")
    if layout not in ("wide", "long"):
        raise ValueError(f"layout must be wide or long, got {layout!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    labels = list(results)
    x = curve_x(results[labels[0]], curve)
    columns = [results[label].summary(names, intervals=False)[f"{curve}_curve"] for label in labels]
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        if layout == "wide":
            writer.writerow(["threshold", *labels])
            for i, threshold in enumerate(x):
                writer.writerow([f"{threshold:.6g}", *(f"{col[i]:.6f}" for col in columns)])
        else:
            writer.writerow(["threshold", "value", "series"])
            for label, col in zip(labels, columns):
                for threshold, value in zip(x, col):
                    writer.writerow([f"{threshold:.6g}", f"{value:.6f}", label])
    os.replace(tmp, path)
    return path
