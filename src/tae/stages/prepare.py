"""Index a benchmark into `data/prepared/<name>/index.json` with a validation report."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from tae.data.index import write_index, write_text_atomic
from tae.data.readers import ReadReport, collect_report, read_benchmark
from tae.data.sequence import Benchmark
from tae.errors import DataFormatError
from tae.stages._runtime import mlflow_stage
from tae.stages.command import stage_main

CONFIG_GROUPS = ("dataset", "budget", "experiment")
EXAMPLES = (
    "tae prepare dataset=synth dataset.preset=tiny  # render a tiny NightSynth and index it",
    "tae prepare dataset=uavdark135 dataset.root=/data/UAVDark135",
    "tae prepare dataset=darksot dataset.root=/data/DarkSOT --cfg job -p dataset",
    "tae prepare --params params.yaml dataset=synth  # as in dvc.yaml",
)

RESERVED_KEYS = ("name", "format", "root")
PATH_KEYS = ("output",)  # reader options that are paths, relative to the project root like ``root``


def stored_root(data_root: Path, index_dir: Path, project: Path) -> str:
    """The root written into the index: relative to the index folder when the data lies inside
    ``project`` (the stage's working directory), else absolute."""
    data_root, index_dir, project = data_root.resolve(), index_dir.resolve(), project.resolve()
    if data_root == project or project in data_root.parents:
        return Path(os.path.relpath(data_root, index_dir)).as_posix()
    return str(data_root)


def _cell(value: Any) -> str:
    return str(value).replace("|", "\\|")


def validation_report(benchmark: Benchmark, fmt: str, root: str, report: ReadReport) -> str:
    """The human-readable validation report (deterministic: same data, same bytes)."""
    split_of = {name: split for split, names in benchmark.splits.items() for name in names}
    missing = {s.name: int((~np.isfinite(s.gt).all(axis=1)).sum()) for s in benchmark}
    frames = sum(len(s) for s in benchmark)
    splits = ", ".join(f"{k} {len(v)}" for k, v in sorted(benchmark.splits.items())) or "none"
    lines = [
        f"# Validation report: {benchmark.name}",
        "",
        f"- format: `{fmt}`",
        f"- root: `{root}`",
        f"- sequences: {len(benchmark)} (splits: {splits})",
        f"- frames: {frames}",
        f"- boxes missing: {sum(missing.values())} (zero-size rows, w = 0 or h = 0: {sum(report.zero_size_rows.values())})",
        f"- sequences truncated to the shorter of frames and boxes: {len(report.truncated)}",
        f"- attributes: {', '.join(benchmark.attribute_names) or 'none'}",
        f"- warnings: {len(report.warnings)}",
        "",
        "## Warnings",
        "",
        *([f"- {_cell(w)}" for w in report.warnings] or ["none"]),
        "",
        "## Sequences",
        "",
        "| sequence | split | category | frames | frame size | boxes missing | zero-size rows | attributes |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in benchmark:
        size = f"{s.frame_size[0]}x{s.frame_size[1]}" if s.frame_size else "?"
        truncated = report.truncated.get(s.name)
        count = f"{len(s)} (of {truncated[0]} frames, {truncated[1]} boxes)" if truncated else str(len(s))
        lines.append(
            f"| {_cell(s.name)} | {split_of.get(s.name) or '-'} | {_cell(s.category or '-')} | {count} | {size} "
            f"| {missing[s.name]} | {report.zero_size_rows.get(s.name, 0)} | {' '.join(s.attribute_names) or '-'} |"
        )
    return "\n".join(lines) + "\n"


def run(cfg: DictConfig) -> Path:
    """Read ``cfg.dataset`` with its reader; write ``<paths.prepared>/<name>/{index.json,report.md}``.

    Relative paths resolve against the working directory: the folder of the ``dvc.yaml`` being run.
    """
    if "dataset" not in cfg or cfg.dataset is None:
        raise ValueError("no dataset chosen: run `tae prepare dataset=<name>` (conf/dataset/<name>.yaml)")
    dataset = OmegaConf.to_container(cfg.dataset, resolve=True)
    missing = [k for k in RESERVED_KEYS if dataset.get(k) in (None, "")]
    if missing:
        raise ValueError(f"dataset config lacks {', '.join(missing)} (conf/dataset/<name>.yaml: name, format, root, ...)")
    name, fmt, root = (dataset.pop(k) for k in RESERVED_KEYS)
    project = Path.cwd()
    root_path = Path(root).expanduser()
    root_path = root_path if root_path.is_absolute() else project / root_path
    for key in PATH_KEYS:
        if dataset.get(key) is not None and not Path(dataset[key]).expanduser().is_absolute():
            dataset[key] = str(project / dataset[key])
    out_dir = Path(cfg.paths.prepared)
    out_dir = (out_dir if out_dir.is_absolute() else project / out_dir) / name
    started = int(time.time() * 1000)
    with collect_report() as report:
        benchmark = read_benchmark(fmt, root=root_path, **dataset)
    benchmark.name = name
    root_text = stored_root(Path(benchmark.root), out_dir, project)
    write_index(benchmark, out_dir / "index.json", root=root_text)
    write_text_atomic(out_dir / "report.md", validation_report(benchmark, fmt, root_text, report))
    frames = sum(len(s) for s in benchmark)
    # logged once the input has proven readable (bad input fails with its one-line error, no run),
    # the run starting when the reading did
    with mlflow_stage("prepare", {"benchmark": name}, bool(cfg.get("mlflow", {}).get("enabled", False)),
                      start_time=started) as run:
        if run:
            missing_boxes = sum(int((~np.isfinite(s.gt).all(axis=1)).sum()) for s in benchmark)
            run.log_params({"format": fmt, "root": root_text, **dataset})
            run.log_metrics({f"prepare/{name}/sequences": len(benchmark), f"prepare/{name}/frames": frames,
                             f"prepare/{name}/boxes_missing": missing_boxes,
                             f"prepare/{name}/warnings": len(report.warnings)})
            run.log_artifact(out_dir / "report.md")
    print(
        f"prepared {name}: {len(benchmark)} sequences, {frames} frames, {len(report.warnings)} warnings "
        f"-> {out_dir / 'index.json'} (report: {out_dir / 'report.md'})"
    )
    return out_dir / "index.json"


def main(argv: list[str]) -> int:
    try:
        return stage_main(run, argv, "prepare")
    except (DataFormatError, ValueError, KeyError) as err:
        # Bad input is reported as one line naming the file and line, not a traceback.
        print(f"tae prepare: error: {err.args[0] if isinstance(err, KeyError) else err}", file=sys.stderr)
        return 1
