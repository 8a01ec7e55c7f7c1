"""Enhance every frame of a split once with one enhancer (lossless PNG, resumable, parallel)."""

from __future__ import annotations

from omegaconf import DictConfig

from tae.enhancers.offline import EnhanceJob, check_root, enhance_sequence, is_enhanced, read_seconds, time_file
from tae.jobs import output_lock, run_jobs, write_failure_log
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
from tae.stages.command import stage_main

CONFIG_GROUPS = ("enhance", "enhancer", "dataset", "budget", "experiment", "launcher")
EXAMPLES = (
    "tae enhance enhancer=gamma  # the test split of the prepared NightSynth",
    "tae enhance enhancer=tae enhancer.weights=models/tae/last.ckpt enhance.device=cuda",
    "tae enhance -m enhancer=gamma,clahe,he enhance.n_jobs=2",
    "tae enhance enhancer=tae enhancer.weights=models/tae/last.ckpt enhance.runtime=auto  # ONNX Runtime where faster",
    "tae enhance --params params.yaml dataset=synth enhancer=tae enhance.label=tae  # as in dvc.yaml",
)


def run(cfg: DictConfig) -> dict[str, int]:
    """Write ``${paths.data}/enhanced/<benchmark>/<enhancer>/<seq>/*.png`` + ``<seq>_time.txt``."""
    stage = cfg.enhance
    if cfg.enhancer.name == "none":
        print("tae enhance: enhancer none leaves frames as they are; `tae track` reads the originals")
        return {}
    benchmark = load_benchmark(cfg)
    root = enhanced_root(cfg, benchmark, enhancer_label(cfg, stage))
    check_device(str(stage.device))
    runtime, onnx_cache = enhancer_runtime(stage)
    make_enhancer = factory(cfg.enhancer)
    settings = enhancer_settings(cfg, stage)
    check_root(root, settings, bool(stage.force))
    sequences = split_sequences(benchmark, stage.split, stage.get("sequences"))
    make_enhancer()  # fails fast, in one line, on bad options or weights
    with mlflow_stage("enhance", {"benchmark": benchmark.name, "enhancer": root.name}, bool(stage.mlflow)) as run:
        if run:
            run.log_params({"device": stage.device, "batch_size": stage.batch_size, "n_jobs": stage.n_jobs,
                            "runtime": runtime, "settings": settings})
        with output_lock(root) as lock:
            jobs = {
                seq.name: EnhanceJob(seq, root, make_enhancer, str(stage.device), stage.channel_order,
                                     int(stage.batch_size), settings, runtime, onnx_cache,
                                     tune_threads=stage.get("torch_threads") is None)
                for seq in sequences
                if stage.force or not is_enhanced(root, seq)
            }
            outcome = run_jobs(enhance_sequence, jobs, int(stage.n_jobs), stage.get("torch_threads"),
                               desc=f"enhance {root.name}", frames_of=lambda frames: frames, isolate=bool(stage.isolate),
                               lock=lock)
            log_written = write_failure_log(root / "failures.log", outcome)
        if run:
            seconds = [read_seconds(time_file(root, s.name), len(s)) for s in sequences if is_enhanced(root, s)]
            frames, total = sum(len(t) for t in seconds), float(sum(t.sum() for t in seconds))
            prefix = f"enhance/{benchmark.name}/{root.name}"
            run.log_metrics({f"{prefix}/fps": frames / total if total > 0 else None, f"{prefix}/frames": frames,
                             f"{prefix}/failed": len(outcome.failures)})
    raise_failures(outcome.failures, root / "failures.log", log_written, outcome.reasons)
    return outcome.results


def main(argv: list[str]) -> int:
    return stage_main(run, argv, "enhance")
