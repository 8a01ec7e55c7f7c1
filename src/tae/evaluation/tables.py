"""The paper's result tables in Markdown and LaTeX: per benchmark AUC, Δ(%), P, Δ(%), NormP., Δ(%).

Δ is printed in percentage points, as the paper prints it (0.337 vs 0.299 → 3.8). By default Δ is
the difference of the printed (rounded) scores, so every row reads consistently, which is how the
paper's tables read; ``delta_from="exact"`` uses the unrounded scores.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from tae.evaluation.ope import OPEResult

HEADERS = {"auc": ("AUC", r"$S_{\text{AUC}}$"), "precision": ("P", "P"), "norm_precision": ("NormP.", "NormP."),
           "success_rate": ("SR@0.5", "SR$_{0.5}$")}


@dataclass(frozen=True)
class TableRow:
    """One table line: ``scores`` per benchmark (an ``OPEResult`` or ``{metric: value}``) and the
    label of the row it is compared with (``None``: no Δ, printed as ``-``)."""

    label: str
    scores: Mapping[str, OPEResult | Mapping[str, float]]
    baseline: str | None = None


def _value(scores: OPEResult | Mapping[str, float], metric: str) -> float:
    if isinstance(scores, OPEResult):
        return float(scores.summary(intervals=False)[metric])
    return float(scores[metric])


def paper_table(
    rows: Sequence[TableRow],
    fmt: str = "markdown",
    metrics: Sequence[str] = ("auc", "precision", "norm_precision"),
    benchmarks: Sequence[str] | None = None,
    deltas: bool = True,
    digits: int = 3,
    delta_digits: int = 1,
    delta_from: str = "rounded",
    bold_best: bool = False,
    row_header: str = "Trackers",
) -> str:
    """Render ``rows`` as the paper's table (``fmt`` ``markdown`` or ``latex``).

    Positive Δs are bold, as in the paper; ``bold_best`` also bolds the best score of each column.
    """
    if fmt not in ("markdown", "latex"):
        raise ValueError(f"unknown table format {fmt!r}; expected markdown or latex")
    if delta_from not in ("rounded", "exact"):
        raise ValueError(f"delta_from must be rounded or exact, got {delta_from!r}")
    if not rows:
        raise ValueError("no rows for the table")
    benchmarks = list(benchmarks or rows[0].scores)
    by_label = {row.label: row for row in rows}
    values: dict[str, dict[str, dict[str, float]]] = {
        row.label: {b: {m: _value(row.scores[b], m) for m in metrics} for b in benchmarks} for row in rows
    }

    def delta(row: TableRow, bench: str, metric: str) -> float | None:
        if row.baseline is None:
            return None
        if row.baseline not in by_label:
            raise ValueError(f"row {row.label!r}: baseline row {row.baseline!r} is not in the table")
        a, b = values[row.label][bench][metric], values[row.baseline][bench][metric]
        if delta_from == "rounded":
            a, b = round(a, digits), round(b, digits)
        return 100.0 * (a - b)

    latex = fmt == "latex"
    bold = (lambda s: rf"\textbf{{{s}}}") if latex else (lambda s: f"**{s}**")
    dash = "-"
    best = {(b, m): max(round(values[r.label][b][m], digits) for r in rows) for b in benchmarks for m in metrics}
    body: list[list[str]] = []
    for row in rows:
        cells = [row.label]
        for bench in benchmarks:
            for metric in metrics:
                value = values[row.label][bench][metric]
                text = f"{value:.{digits}f}"
                cells.append(bold(text) if bold_best and round(value, digits) == best[(bench, metric)] else text)
                if deltas:
                    d = delta(row, bench, metric)
                    text = dash if d is None else f"{d:.{delta_digits}f}"
                    cells.append(bold(text) if d is not None and d > 0 else text)
        body.append(cells)

    names = [HEADERS.get(m, (m, m))[1 if latex else 0] for m in metrics]
    delta_head = r"$\Delta$(\%)" if latex else "Δ(%)"
    per_bench = [c for n in names for c in ([n, delta_head] if deltas else [n])]
    width = len(per_bench)
    if latex:
        lines = [rf"\begin{{tabular}}{{@{{}} l {'c' * width * len(benchmarks)} @{{}}}}", r"\toprule"]
        if len(benchmarks) > 1:
            lines.append(rf"\multirow{{2}}{{*}}{{{row_header}}} & " + " & ".join(
                rf"\multicolumn{{{width}}}{{c}}{{{b}}}" for b in benchmarks) + r" \\")
            lines.append(" ".join(rf"\cmidrule(lr){{{2 + i * width}-{1 + (i + 1) * width}}}" for i in range(len(benchmarks))))
            lines.append(" & " + " & ".join(per_bench * len(benchmarks)) + r" \\")
        else:
            lines.append(f"{row_header} & " + " & ".join(per_bench) + r" \\")
        lines.append(r"\midrule")
        lines += [" & ".join(_latex_escape(c) if i == 0 else c for i, c in enumerate(cells)) + r" \\" for cells in body]
        lines += [r"\bottomrule", r"\end{tabular}"]
        return "\n".join(lines) + "\n"
    header = [row_header] + [f"{b} {h}" if len(benchmarks) > 1 else h for b in benchmarks for h in per_bench]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join([":---"] + [":---:"] * (len(header) - 1)) + "|"]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    return "\n".join(lines) + "\n"


def _latex_escape(text: str) -> str:
    for char in ("&", "%", "_", "#"):
        text = text.replace(char, "\\" + char)
    return text

