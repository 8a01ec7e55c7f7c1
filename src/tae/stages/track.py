"""Run a tracker under OPE on every sequence of a split, with or without an enhancer."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from tae.enhancers.offline import enhanced_sequence, read_manifest, read_seconds, time_file
from tae.errors import ConfigError
from tae.stages._runtime import (
    check_device,
    enhanced_root,
    enhancer_label,
    enhancer_runtime,
    enhancer_settings,
    factory,
    load_benchmark,
    mlflow_stage,
    raise_failures,
    split_sequences,
)
from tae.reporting.grid import rendering_label
from tae.stages.command import stage_main
from tae.trackers.runner import TrackJob, TrackOutcome, run_tracking

MODES = ("offline", "online", "auto")
CONFIG_GROUPS = ("track", "tracker", "enhancer", "dataset", "experiment", "launcher")
EXAMPLES = (
    "tae track tracker=kcf enhancer=none  # the plain tracker on the prepared NightSynth",
    "tae track tracker=csrt enhancer=gamma  # reads the frames `tae enhance enhancer=gamma` wrote",
    "tae track tracker=csrt enhancer=tae track.mode=online track.enhance_at=crops",
    "tae track tracker=lpat enhancer=none track.frames=high  # NightSynth by day: results/synth/lpat/clean",
    "tae track tracker=csrt enhancer=tae track.mode=online track.enhance_at=search_region track.runtime=auto",
    "tae track -m tracker=kcf,csrt,mosse enhancer=none track.n_jobs=2",
    "tae track --params params.yaml dataset=synth tracker=csrt enhancer=tae track.label=tae",
)


def run(cfg: DictConfig) -> TrackOutcome:
    """Write ``${paths.results}/<benchmark>/<tracker>/<enhancer>/`` (see ``tae.trackers.runner``)."""
    stage = cfg.track
    if stage.mode not in MODES:
        raise ConfigError(f"track.mode must be one of {', '.join(MODES)}, got {stage.mode!r}")
    benchmark = load_benchmark(cfg)
    sequences = split_sequences(benchmark, stage.split, stage.get("sequences"))
    frames = str(stage.get("frames") or "low")
    if frames != "low":
        if cfg.enhancer.get("name") != "none":
            raise ConfigError(f"track.frames={frames} tracks a benchmark's {frames!r} rendering as it is: "
                              "set enhancer=none (enhancers act on the night frames)")
        sequences = [seq.rendering(frames) for seq in sequences]
    make_tracker = factory(cfg.tracker)
    probe = make_tracker()  # fails fast on bad options; gives the label and hooks
    make_enhancer = factory(cfg.enhancer)
    # `none` is told from the config, as `tae enhance` tells it: only the online mode builds the
    # enhancer here (offline reads its frames from disk, and needs no torch for them).
    identity = cfg.enhancer.get("name") == "none"
    label = enhancer_label(cfg, stage) if frames == "low" else str(stage.get("label") or rendering_label(frames))
    if not probe.reads_frames:
        if not identity:
            raise ConfigError(f"tracker {probe.name!r} reads no frames (it replays stored results or holds the "
                             "first box): set enhancer=none (for replayed files, name the enhancer they were made "
                             "with in tracker.enhancer_label)")
        label = str(getattr(probe, "enhancer_label", label))
    mode = "none" if identity else str(stage.mode)
    if mode == "auto":  # enhance what the tracker looks at: its crops where it has the hook
        mode = "online" if "crops" in probe.enhancer_hooks else "offline"
    enhance_at = str(stage.enhance_at)
    if enhance_at == "auto":
        enhance_at = "crops" if "crops" in probe.enhancer_hooks else "frame"
    if mode == "online":
        if enhance_at not in probe.enhancer_hooks:
            raise ConfigError(f"tracker {probe.name!r} has no {enhance_at!r} hook (offers: {', '.join(probe.enhancer_hooks)})")
        check_device(str(stage.device))
        runtime, onnx_cache = enhancer_runtime(stage)
        make_enhancer()  # fails on bad options before any worker starts
    else:
        runtime, onnx_cache = "torch", None
    out_dir = Path(cfg.paths.results) / benchmark.name / probe.label / label
    root = enhanced_root(cfg, benchmark, label)
    settings = {"tracker": OmegaConf.to_container(cfg.tracker, resolve=True), "mode": mode, "frames": frames}
    region = OmegaConf.to_container(stage.search_region, resolve=True) if enhance_at == "search_region" else None
    diagnostics = 0
    if mode == "online" and enhance_at == "crops" and stage.get("diagnostics", False):
        diagnostics = int(stage.get("diagnostics_every") or 1)
        if diagnostics < 1:
            raise ConfigError(f"track.diagnostics_every must be >= 1, got {stage.diagnostics_every!r}")
    if mode == "online":
        settings.update(enhancer_settings(cfg, stage), enhance_at=enhance_at)
        if region is not None:
            settings["search_region"] = region
        if diagnostics:  # a sequence finished without them (or at another stride) is redone to get them
            settings["diagnostics_every"] = diagnostics
    elif mode == "offline":
        settings["enhanced_with"] = read_manifest(root)
    jobs = []
    for seq in sequences:
        offline_s = None
        if mode == "offline":
            offline_s = tuple(read_seconds(time_file(root, seq.name), len(seq)))
            seq = enhanced_sequence(root, seq)
        jobs.append(TrackJob(
            seq, out_dir, make_tracker, make_enhancer if mode == "online" else None, enhance_at,
            str(stage.device), stage.channel_order, offline_s, mode, region, runtime, onnx_cache, settings,
            tune_threads=stage.get("torch_threads") is None, diagnostics=diagnostics,
        ))
    meta = {"benchmark": benchmark.name, "tracker": probe.label, "enhancer": label, "mode": mode,
            "enhance_at": enhance_at if mode == "online" else None, "channel_order": stage.channel_order,
            "device": str(stage.device), "runtime": runtime if mode == "online" else None, "n_jobs": int(stage.n_jobs), "split": stage.split,
            "deterministic": probe.deterministic}
    with mlflow_stage("track", {"benchmark": benchmark.name, "tracker": probe.label, "enhancer": label},
                      bool(stage.mlflow)) as run:
        if run:
            run.log_params({**meta, "settings": settings})
        outcome = run_tracking(jobs, out_dir, meta, int(stage.n_jobs), stage.get("torch_threads"), bool(stage.force),
                               bool(stage.isolate))
        summary = outcome.summary
        if run and summary:
            prefix = f"track/{benchmark.name}/{probe.label}/{label}"
            run.log_metrics({f"{prefix}/fps_tracker": summary["fps_tracker"], f"{prefix}/fps_total": summary["fps_total"],
                             f"{prefix}/frames": summary["frames"], f"{prefix}/failed": len(outcome.failures)})
            if summary.get("diagnostics"):
                from tae.reporting.crops import flat_metrics, overall

                run.log_metrics(flat_metrics(overall(summary["diagnostics"], n_bootstrap=0), f"{prefix}/crops"))
            run.log_artifact(out_dir / "summary.json")
    fps = ", ".join(f"{key} {summary[key]:.1f}" for key in ("fps_tracker", "fps_total") if summary.get(key) is not None)
    print(f"tae track: {len(outcome.ran)} run, {len(outcome.skipped)} already finished, "
          f"{len(outcome.failures)} failed -> {out_dir}" + (f"; {fps}" if fps else ""))
    conventions = Counter(r["first_frame"] for r in summary.get("reports", {}).values() if "first_frame" in r)
    if conventions:
        print("tae track: first-frame convention of the imported files: "
              + ", ".join(f"{name} x{count}" for name, count in sorted(conventions.items())))
    raise_failures(outcome.failures, out_dir / "failures.log", outcome.failure_log_written, outcome.reasons,
                   [outcome.summary_error] if outcome.summary_error else [])
    return outcome


def main(argv: list[str]) -> int:
    return stage_main(run, argv, "track")
