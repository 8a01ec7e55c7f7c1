"""Write reports/: the paper's tables, significance companions, Fig. 3/4 style figures, speed table,
and the environment they were made in (``environment.json``, named in every summary page)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from tae import environment
from tae.data.index import write_json_atomic, write_text_atomic
from tae.evaluation.plots import plot_attribute_grid, plot_success_precision
from tae.reporting.grid import REFERENCE_ENHANCER, Cell
from tae.reporting.qualitative import qualitative_strip, tracks_for
from tae.reporting.report import (
    TableSpec,
    build_rows,
    crop_diagnostics_table,
    qualitative_choice,
    read_target_awareness,
    render_table,
    significance_table,
    speed_markdown,
    speed_rows,
    table_csv,
    target_awareness_table,
)
from tae.stages.command import stage_main
from tae.stages.evaluate import cell_diagnostics, score_pipeline
from tae.tracking import stage_run

CONFIG_GROUPS = ("report", "pipeline", "evaluation", "experiment")
EXAMPLES = (
    "tae report  # tables and figures of the embedded pipeline",
    "tae report report.figures.tracker=csrt report.figures.qualitative.sequences=5",
    "tae report experiment=table2 evaluation.protocol=pysot",
)
COLOURS = ("#e6194b", "#4363d8", "#f58231", "#911eb4", "#42d4f4", "#f032e6", "#9a6324", "#469990")


def enhancer_params(cfg: DictConfig, names: list[str]) -> dict[str, int]:
    """Parameter counts of the pipeline's enhancers, built from their configs."""
    from hydra.utils import instantiate

    out = {}
    for name in names:
        node = cfg.enhancers[name]
        enhancer = instantiate(OmegaConf.to_container(node, resolve=True))
        out[name] = int(enhancer.param_count)
    return out


def run(cfg: DictConfig) -> Path:
    """Write every table, figure and the results summary under ``${paths.reports}``."""
    started = int(time.time() * 1000)
    report, pipeline = cfg.report, cfg.pipeline
    out = Path(cfg.paths.reports)
    benchmarks, scored, comparisons = score_pipeline(cfg)
    crops = cell_diagnostics(cfg, scored)
    baseline = str(pipeline.baseline_enhancer)
    labels = dict(report.get("labels") or {})
    tracker_labels = dict(report.get("tracker_labels") or {})
    reference = pipeline.get("reference_tracker")
    by_day = list(pipeline.get("clean_in_use") or ())
    md_parts, tex_parts = [], []
    specs = [OmegaConf.to_container(raw, resolve=True) for raw in report.tables]
    if report.get("clean_table") and by_day:  # what night costs each tracker, where a daylight rendering exists
        specs.append({**OmegaConf.to_container(report.clean_table, resolve=True), "benchmarks": by_day})
    for raw in specs:
        spec = TableSpec.from_config(raw)
        rows = build_rows(spec, list(spec.benchmarks or pipeline.benchmarks), list(pipeline.trackers), baseline,
                          labels, tracker_labels, reference)
        missing = sorted({c.key for r in rows for c in r.cells.values() if c not in scored})
        if missing:
            raise ValueError(f"report table {spec.name!r} needs results that the pipeline does not produce: "
                             f"{', '.join(missing)} (add them to pipeline.trackers / pipeline.enhancers)")
        md, tex = render_table(spec, rows, scored, "markdown"), render_table(spec, rows, scored, "latex")
        write_text_atomic(out / "tables" / f"{spec.name}.md", md)
        write_text_atomic(out / "tables" / f"{spec.name}.tex", tex)
        write_text_atomic(out / "tables" / f"{spec.name}.csv", table_csv(rows, scored, comparisons, spec.metrics))
        sig_md = significance_table(rows, comparisons, spec.metrics, "markdown")
        if sig_md:
            write_text_atomic(out / "tables" / f"{spec.name}_significance.md", sig_md)
            write_text_atomic(out / "tables" / f"{spec.name}_significance.tex",
                              significance_table(rows, comparisons, spec.metrics, "latex"))
        diagnostics = read_target_awareness(Path(cfg.paths.metrics) / "train",
                                            sorted({c.enhancer for r in rows for c in r.cells.values()}))
        aware_md = target_awareness_table(spec, rows, labels, diagnostics, "markdown")
        if aware_md:
            write_text_atomic(out / "tables" / f"{spec.name}_target_awareness.md", aware_md)
            write_text_atomic(out / "tables" / f"{spec.name}_target_awareness.tex",
                              target_awareness_table(spec, rows, labels, diagnostics, "latex"))
        crops_md = crop_diagnostics_table(rows, crops, "markdown")
        if crops_md:
            write_text_atomic(out / "tables" / f"{spec.name}_crops.md", crops_md)
            write_text_atomic(out / "tables" / f"{spec.name}_crops.tex", crop_diagnostics_table(rows, crops, "latex"))
        md_parts += [md, sig_md, aware_md, crops_md]
        tex_parts.append(tex)
    env = environment.current()
    write_json_atomic(out / "environment.json", env)
    env_note = f"Environment: {environment.summary(env)}. Every installed package: `environment.json`.\n"
    write_text_atomic(out / "tables.md", "\n".join([*(p for p in md_parts if p), env_note]))
    write_text_atomic(out / "tables.tex", "\n".join(tex_parts))

    figures = report.figures
    figure_enhancer = str(figures.enhancer)
    main_tracker = str(figures.get("tracker") or pipeline.trackers[0])
    enhancers = [baseline, *[e for e in pipeline.enhancers if e != baseline]]
    for bench in pipeline.benchmarks:
        fig_dir = out / "figures" / str(bench)
        pairs = {f"{tracker_labels.get(t, t)}{'' if e == baseline else '(+' + labels.get(e, e) + ')'}":
                 scored[Cell(bench, t, e)] for t in pipeline.trackers for e in (baseline, figure_enhancer)
                 if Cell(bench, t, e) in scored}
        if reference:  # the floor every curve is read against
            pairs = {tracker_labels.get(reference, reference): scored[Cell(bench, reference, REFERENCE_ENHANCER)], **pairs}
        plot_success_precision(pairs, fig_dir / "trackers", str(bench))
        by_enhancer = {labels.get(e, e) or e: scored[Cell(bench, main_tracker, e)] for e in enhancers}
        plot_success_precision(by_enhancer, fig_dir / "enhancers", f"{bench}, {tracker_labels.get(main_tracker, main_tracker)}")
        plot_attribute_grid(by_enhancer, fig_dir / "attributes", str(bench), "success", "attributes")
        chosen = qualitative_choice(scored, str(bench), list(pipeline.trackers), figure_enhancer, baseline,
                                    int(figures.qualitative.sequences))
        if chosen:
            rows = []
            for name in chosen:
                seq = benchmarks[str(bench)][name]
                predictions = {f"{t}/{e}": _boxes(scored, Cell(bench, t, e), cfg, name)
                               for t in pipeline.trackers for e in (baseline, figure_enhancer)}
                rows.append((seq, tracks_for(predictions, list(pipeline.trackers), figure_enhancer, baseline, COLOURS,
                                             {**labels, **tracker_labels})))
            qualitative_strip(rows, fig_dir / "qualitative.png", int(figures.qualitative.frames),
                              float(figures.qualitative.display_gamma))

    speed_parts = []
    params = enhancer_params(cfg, enhancers)
    for bench in pipeline.benchmarks:
        rows = speed_rows(Path(cfg.paths.data) / "enhanced", Path(cfg.paths.results), str(bench), enhancers,
                          list(pipeline.trackers), params)
        speed_parts.append(f"**Speed on {bench}**\n\n" + speed_markdown(rows, list(pipeline.trackers)))
    write_text_atomic(out / "speed.md", "\n".join([*speed_parts, env_note]))
    write_text_atomic(out / "results.md", _results_summary(cfg, md_parts, speed_parts, env_note))
    if cfg.get("mlflow", {}).get("enabled", True):
        _log_report(report, out, started)
    print(f"tae report: wrote {out}")
    return out


def _log_report(report: DictConfig, out: Path, started: int) -> None:
    with stage_run("report", {"report": OmegaConf.to_container(report, resolve=True)}, {"variant": "report"},
                   start_time=started) as run:
        run.log_artifact(out, "reports")


def _boxes(scored, cell: Cell, cfg: DictConfig, sequence: str) -> np.ndarray:
    from tae.evaluation.results import read_boxes

    path = Path(cfg.paths.results) / cell.key / f"{sequence}.txt"
    return read_boxes(path, tuple(scored[cell].protocol.delimiters))


def _results_summary(cfg: DictConfig, tables: list[str], speed: list[str], env_note: str) -> str:
    figures = [f"![{b} success plots](figures/{b}/trackers/success.png)" for b in cfg.pipeline.benchmarks]
    figures += [f"![{b} qualitative](figures/{b}/qualitative.png)" for b in cfg.pipeline.benchmarks]
    note = ("Scores on NightSynth, the embedded procedural benchmark: they show the pipeline working end to end "
            "and are NOT the paper's DarkSOT/UAVDark135 numbers.")
    return "\n\n".join([note, *[t for t in tables if t], *speed, *figures, env_note])


def main(argv: list[str]) -> int:
    return stage_main(run, argv, "report")
