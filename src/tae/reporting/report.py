"""The paper's tables (1–4 layouts), their significance companions, and the speed table.

A table is described by a plain spec (from config), so every paper table is one of two layouts:

* ``tracker_pairs`` (Table 1): for each tracker, a row without and a row with ``enhancer``, the Δ
  of the second against the first, one column block per benchmark;
* ``enhancer_rows`` (Tables 2–4): one ``tracker``; a baseline row (the tracker alone) and one
  ``+<enhancer>`` row per enhancer (or per TAE variant), each compared with the baseline.

What night costs each tracker is a ``tracker_pairs`` table whose enhancer is ``clean`` (the tracker
on the daylight rendering of the same frames, compared with the night frames).

Every layout starts with the reference tracker's row (the static frame-1 box), so a reader sees at
once what each tracker adds over doing nothing.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tae.evaluation import Comparison, OPEResult
from tae.evaluation.tables import TableRow, paper_table
from tae.reporting.grid import REFERENCE_ENHANCER, Cell

METRIC_NAMES = {"auc": "AUC", "precision": "P", "norm_precision": "NormP."}


@dataclass(frozen=True)
class TableSpec:
    """One report table: its ``layout`` and what fills it (see the module docstring)."""

    name: str
    layout: str
    caption: str = ""
    tracker: str | None = None
    trackers: tuple[str, ...] = ()
    enhancer: str | None = None
    enhancers: tuple[str, ...] = ()
    benchmarks: tuple[str, ...] = ()
    metrics: tuple[str, ...] = ("auc", "precision", "norm_precision")
    deltas: bool = True
    include_baseline: bool = True
    row_header: str = "Trackers"
    row_labels: Mapping[str, str] = field(default_factory=dict)

    @classmethod
    def from_config(cls, spec: Mapping[str, Any]) -> TableSpec:
        data = dict(spec)
        for key in ("trackers", "enhancers", "benchmarks", "metrics"):
            if key in data and data[key] is not None:
                data[key] = tuple(data[key])
        data["row_labels"] = dict(data.get("row_labels") or {})
        if data.get("layout") not in ("tracker_pairs", "enhancer_rows"):
            raise ValueError(f"report table {data.get('name')!r}: layout must be tracker_pairs or enhancer_rows, "
                             f"got {data.get('layout')!r}")
        return cls(**data)

    def label(self, enhancer: str, labels: Mapping[str, str]) -> str:
        """The display name of ``enhancer`` in this table (``row_labels``, else ``labels``, else the name)."""
        return self.row_labels.get(enhancer) or labels.get(enhancer) or enhancer


@dataclass(frozen=True)
class BuiltRow:
    """A table row: its label, the cell per benchmark, and the label of the row it is compared with."""

    label: str
    cells: Mapping[str, Cell]
    baseline: str | None


def build_rows(spec: TableSpec, benchmarks: Sequence[str], trackers: Sequence[str], baseline: str,
               labels: Mapping[str, str], tracker_labels: Mapping[str, str], reference: str | None = None) -> list[BuiltRow]:
    """The rows of ``spec`` over ``benchmarks`` (cells name ``results/<b>/<t>/<e>``), after the
    ``reference`` tracker's row where one is given."""

    def name(enhancer: str) -> str:
        return spec.label(enhancer, labels)

    def tname(tracker: str) -> str:
        return tracker_labels.get(tracker) or tracker

    def cells(tracker: str, enhancer: str) -> dict[str, Cell]:
        return {b: Cell(b, tracker, enhancer) for b in benchmarks}

    rows: list[BuiltRow] = [BuiltRow(tname(reference), cells(reference, REFERENCE_ENHANCER), None)] if reference else []
    if spec.layout == "tracker_pairs":
        if not spec.enhancer:
            raise ValueError(f"report table {spec.name!r}: tracker_pairs needs `enhancer`")
        for tracker in spec.trackers or trackers:
            base = tname(tracker)
            rows.append(BuiltRow(base, cells(tracker, baseline), None))
            rows.append(BuiltRow(f"{base}(+{name(spec.enhancer)})", cells(tracker, spec.enhancer), base))
        return rows
    tracker = spec.tracker or trackers[0]
    base = tname(tracker)
    if spec.include_baseline:
        rows.append(BuiltRow(base, cells(tracker, baseline), None))
    for enhancer in spec.enhancers:
        label = name(enhancer) if not spec.include_baseline else f"+{name(enhancer)}"
        rows.append(BuiltRow(label, cells(tracker, enhancer), base if spec.include_baseline and spec.deltas else None))
    return rows


def render_table(spec: TableSpec, rows: Sequence[BuiltRow], scored: Mapping[Cell, OPEResult], fmt: str) -> str:
    """The table as the paper prints it (Markdown or LaTeX; Δ in points; best value bold)."""
    table_rows = [TableRow(r.label, {b: scored[c] for b, c in r.cells.items()}, r.baseline) for r in rows]
    body = paper_table(table_rows, fmt=fmt, metrics=spec.metrics, deltas=spec.deltas, bold_best=True,
                       row_header=spec.row_header)
    if fmt == "latex":
        caption = spec.caption.replace("%", r"\%")
        return f"% {spec.name}: {caption}\n" + body
    return (f"**{spec.name}**: {spec.caption}\n\n" if spec.caption else f"**{spec.name}**\n\n") + body


def table_csv(rows: Sequence[BuiltRow], scored: Mapping[Cell, OPEResult], comparisons: Mapping[Cell, Comparison],
              metrics: Sequence[str]) -> str:
    """Long CSV of a table: row, benchmark, metric, value, Δ (points), its 95% CI and p-value."""
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(["row", "benchmark", "tracker", "enhancer", "metric", "value", "delta_pp", "ci_low_pp",
                     "ci_high_pp", "p_value"])
    for row in rows:
        for bench, cell in row.cells.items():
            summary = scored[cell].summary(intervals=False)
            block = comparisons[cell].block() if cell in comparisons and row.baseline else None
            for metric in metrics:
                d = block[metric] if block else None
                writer.writerow([row.label, bench, cell.tracker, cell.enhancer, metric, f"{summary[metric]:.6f}",
                                 *(("", "", "", "") if d is None else
                                   (f"{d['delta_pp']:.4f}", f"{d['ci_pp'][0]:.4f}", f"{d['ci_pp'][1]:.4f}",
                                    f"{d['p_value']:.4f}"))])
    return out.getvalue()


def _companion_table(heads: Sequence[str], body: Sequence[Sequence[str]], labels: int, fmt: str, note: str) -> str:
    """A plain table (``labels`` left-aligned label columns, then centred values) in Markdown or LaTeX."""
    if fmt == "latex":
        def tex(text: str) -> str:
            return text.replace("Δ", r"$\Delta$").replace("γ", r"$\gamma$").replace("%", r"\%").replace("_", r"\_")

        lines = [r"\begin{tabular}{@{} " + "l " * labels + "c" * (len(heads) - labels) + r" @{}}", r"\toprule",
                 " & ".join(tex(h) for h in heads) + r" \\", r"\midrule"]
        lines += [" & ".join(tex(c) for c in row) + r" \\" for row in body]
        lines += [r"\bottomrule", r"\end{tabular}"]
    else:
        lines = ["| " + " | ".join(heads) + " |", "|" + ":---|" * labels + ":---:|" * (len(heads) - labels)]
        lines += ["| " + " | ".join(row) + " |" for row in body]
        lines += ["", note]
    return "\n".join(lines) + "\n"


def significance_table(rows: Sequence[BuiltRow], comparisons: Mapping[Cell, Comparison], metrics: Sequence[str],
                       fmt: str) -> str:
    """Companion table: each Δ (points) with its paired-bootstrap 95% interval and p-value."""
    compared = [(r, b, c) for r in rows if r.baseline for b, c in r.cells.items() if c in comparisons]
    if not compared:
        return ""
    body = []
    for row, bench, cell in compared:
        block = comparisons[cell].block()
        texts = []
        for m in metrics:
            d = block[m]
            star = "*" if d["p_value"] < 0.05 else ""
            texts.append(f"{d['delta_pp']:+.1f} [{d['ci_pp'][0]:+.1f}, {d['ci_pp'][1]:+.1f}], {d['p_value']:.3f}{star}")
        body.append([row.label, bench, *texts])
    heads = ["Row", "Benchmark", *(f"Δ{METRIC_NAMES.get(m, m)} [95% CI], p" for m in metrics)]
    return _companion_table(heads, body, 2, fmt, "Δ in percentage points against the row's baseline; paired "
                            "bootstrap over sequences (the same resampled sequences for both); * p < 0.05.")


TARGET_AWARENESS_COLUMNS = (
    ("tag", "TAG", "{:.3f}"),
    ("noise_amplification", "noise amp.", "{:.2f}"),
    ("objectness_iou", "obj. IoU", "{:.2f}"),
    ("weight_gamma", "w γ", "{:.2f}"),
    ("weight_log", "w log", "{:.2f}"),
    ("weight_sigmoid", "w sig", "{:.2f}"),
    ("weight_max", "largest w", "{:.2f}"),
)


def read_training_record(metrics_root: Path, enhancer: str) -> dict[str, Any] | None:
    """What ``tae train`` / ``tae train-enhancer`` wrote to ``metrics_root/<enhancer>.json`` (its run,
    variant, seed and scores); None where the pipeline did not train ``enhancer``."""
    path = Path(metrics_root) / f"{enhancer}.json"
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not a training metrics file of tae train ({exc})") from exc
    if not isinstance(record, dict):
        raise ValueError(f"{path}: not a training metrics file of tae train (expected a JSON object)")
    return record


def read_target_awareness(metrics_root: Path, enhancers: Sequence[str], split: str = "test") -> dict[str, dict[str, float]]:
    """The training diagnostics (the ``<split>`` block of ``tae train``'s ``metrics_root/<enhancer>.json``)
    of each enhancer that has them, with ``weight_max`` = the largest ``weight_max_*``."""
    out: dict[str, dict[str, float]] = {}
    for enhancer in enhancers:
        record = read_training_record(metrics_root, enhancer)
        block = (record or {}).get(split) or {}
        if not isinstance(block, dict):
            raise ValueError(f"{Path(metrics_root) / f'{enhancer}.json'}: not a training metrics file of tae train "
                             f"({split!r} is not an object)")
        values = {k: float(v) for k, v in block.items() if isinstance(v, (int, float))}
        if "tag" not in values:
            continue
        peaks = [v for k, v in values.items() if k.startswith("weight_max_")]
        if peaks:
            values["weight_max"] = max(peaks)
        out[enhancer] = values
    return out


def target_awareness_table(spec: TableSpec, rows: Sequence[BuiltRow], labels: Mapping[str, str],
                           diagnostics: Mapping[str, Mapping[str, float]], fmt: str) -> str:
    """Companion table of a table's trained enhancers, one row each in table order: target-aware
    gain, background noise amplification, objectness IoU and fusion weights on the test-split crops
    (``docs/explanation/tae-design.md``)."""
    listed = list(dict.fromkeys(c.enhancer for r in rows for c in r.cells.values() if c.enhancer in diagnostics))
    if not listed:
        return ""
    body = [[spec.label(e, labels), *(form.format(diagnostics[e][key]) if key in diagnostics[e] else "–"
                                      for key, _, form in TARGET_AWARENESS_COLUMNS)] for e in listed]
    heads = ["Enhancer", *(head for _, head, _ in TARGET_AWARENESS_COLUMNS)]
    return _companion_table(heads, body, 1, fmt, "On the fixed test-split crops after training (`tae train`): TAG = "
                            "target-aware gain (0 for any global tone curve), noise amp. = background high-pass std "
                            "output / input, obj. IoU = O > 0.5 vs the box, w = mean fusion weight per curve, largest w "
                            "over crops and channels.")


CROP_COLUMNS = (
    ("tag", "TAG", "{:.3f}"),
    ("noise_amplification", "noise amp.", "{:.2f}"),
    ("objectness_iou", "obj. IoU", "{:.2f}"),
    ("prior_iou", "prior IoU", "{:.2f}"),
    ("mask_inside", "M in", "{:.2f}"),
    ("mask_outside", "M out", "{:.2f}"),
)


def crop_diagnostics_table(rows: Sequence[BuiltRow], diagnostics: Mapping[Cell, Mapping[str, Any]], fmt: str,
                           kinds: Sequence[str] = ("search", "template")) -> str:
    """Companion table of the rows whose cell has in-crop diagnostics (``tae.trackers.diagnostics``):
    one line per row and crop kind, each measure's mean over sequences with its 95% interval."""

    def value(block: Mapping[str, Any], key: str, form: str) -> str:
        if key not in block:
            return "–"
        ci = block[key].get("ci")
        text = form.format(block[key]["mean"])
        return f"{text} [{form.format(ci[0])}, {form.format(ci[1])}]" if ci else text

    body = []
    for row in rows:
        for bench, cell in row.cells.items():
            for kind in kinds:
                block = (diagnostics.get(cell) or {}).get(kind)
                if block:
                    body.append([row.label, bench, kind, *(value(block, k, form) for k, _, form in CROP_COLUMNS),
                                 str(block["crops"])])
    if not body:
        return ""
    heads = ["Row", "Benchmark", "Crops", *(head for _, head, _ in CROP_COLUMNS), "n"]
    return _companion_table(heads, body, 3, fmt, "In the crops the tracker fed its network while tracking (the "
                            "enhancer at its crop hook), against the ground-truth box mapped into each crop: mean over "
                            "sequences [95% bootstrap interval over sequences]; TAG = target-aware gain, noise amp. = "
                            "background high-pass std output / input, obj. IoU = O > 0.5 vs the box, prior IoU = the "
                            "tracker's own box (search: the previous box) vs the box, M in / out = mean mask inside / "
                            "outside the box, n = crops.")


def speed_rows(enhanced_root: Path, results_root: Path, benchmark: str, enhancers: Sequence[str],
               trackers: Sequence[str], params: Mapping[str, int]) -> list[dict[str, Any]]:
    """Per enhancer: parameters, ms per frame (from the enhance stage's timing) and each tracker's FPS with it."""
    rows = []
    for enhancer in enhancers:
        times = [np.loadtxt(p, ndmin=1) for p in sorted((enhanced_root / benchmark / enhancer).glob("*_time.txt"))]
        ms = float(np.concatenate(times).mean() * 1e3) if times else 0.0
        row: dict[str, Any] = {"enhancer": enhancer, "params": int(params.get(enhancer, 0)), "ms_per_frame": ms}
        for tracker in trackers:
            summary_path = results_root / benchmark / tracker / enhancer / "summary.json"
            summary = json.loads(summary_path.read_text(encoding="utf-8")) if summary_path.is_file() else {}
            row[f"fps_{tracker}"] = summary.get("fps_total")
            row[f"fps_{tracker}_alone"] = summary.get("fps_tracker")
        rows.append(row)
    return rows


def speed_markdown(rows: Sequence[Mapping[str, Any]], trackers: Sequence[str], budget_fps: float = 30.0) -> str:
    """The enhancer speed table against the onboard real-time budget."""
    head = ["Enhancer", "Params", "ms/frame"] + [f"{t} FPS (alone → with enhancer)" for t in trackers]
    lines = ["| " + " | ".join(head) + " |", "|:---|---:|---:|" + "---:|" * len(trackers)]

    def fps(v: Any) -> str:
        return "–" if v is None else f"{v:.1f}"

    for r in rows:
        cells = [r["enhancer"], f"{r['params']:,}", f"{r['ms_per_frame']:.1f}"]
        for t in trackers:
            flag = "" if r[f"fps_{t}"] is None or r[f"fps_{t}"] >= budget_fps else " (below 30)"
            cells.append(f"{fps(r[f'fps_{t}_alone'])} → {fps(r[f'fps_{t}'])}{flag}")
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(f"ms/frame: the enhancer alone at the benchmark's resolution (enhance stage timing, CPU unless "
                 f"configured); FPS: tracker alone → tracker including enhancement; budget {budget_fps:.0f} fps.")
    return "\n".join(lines) + "\n"


def qualitative_choice(scored: Mapping[Cell, OPEResult], benchmark: str, trackers: Sequence[str], enhancer: str,
                       baseline: str, count: int) -> list[str]:
    """The ``count`` sequences where ``enhancer`` gains most AUC over ``baseline``, averaged over trackers."""
    gains: dict[str, list[float]] = {}
    for tracker in trackers:
        a, b = scored.get(Cell(benchmark, tracker, enhancer)), scored.get(Cell(benchmark, tracker, baseline))
        if a is None or b is None:
            continue
        auc_a = dict(zip(a.sequences, a.scores()["auc"]))
        auc_b = dict(zip(b.sequences, b.scores()["auc"]))
        for name in a.sequences:
            gains.setdefault(name, []).append(float(auc_a[name] - auc_b[name]))
    ranked = sorted(gains, key=lambda n: (-float(np.mean(gains[n])), n))
    return ranked[:count]
