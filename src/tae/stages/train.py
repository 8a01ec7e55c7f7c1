"""Train TAE (or a variant) on a benchmark's train split: models/<run>/{last,best}.ckpt, metrics/train.json."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import lightning as L
from lightning.pytorch.utilities import rank_zero_only
from omegaconf import DictConfig, OmegaConf

from tae.data import load_index, write_json_atomic
from tae.enhancers import Enhancer, load_enhancer
from tae.tracking import ensure_experiment, parent_run_id, pipeline_key, project_root, run_tags, tracking_uri
from tae.training import EnhancerDataModule, EnhancerModule, MlflowConfig, fit

DEFAULT_BENCHMARK = "nightsynth"


def benchmark_index(cfg: DictConfig) -> Path:
    """``train.index``, else ``${paths.prepared}/<train.benchmark or dataset.name>/index.json``."""
    if cfg.train.get("index"):
        return Path(cfg.train.index)
    name = cfg.train.get("benchmark") or OmegaConf.select(cfg, "dataset.name", default=None) or DEFAULT_BENCHMARK
    return Path(cfg.paths.prepared) / str(name) / "index.json"


def build_enhancer(model_cfg: DictConfig) -> Enhancer:
    """The enhancer of a ``conf/model`` (or ``conf/enhancer``) node, in training mode."""
    options: dict[str, Any] = OmegaConf.to_container(model_cfg, resolve=True)  # type: ignore[assignment]
    options.pop("_target_", None)
    name = options.pop("name")
    weights = options.pop("weights", None)
    return load_enhancer(name, weights=weights, **options).train()


def pipeline_parent(experiment: str) -> str:
    """The pipeline's parent MLflow run (``$TAE_PARENT_RUN_ID`` or found/created by pipeline key)."""
    from mlflow.tracking import MlflowClient

    uri = tracking_uri()
    experiment_id = ensure_experiment(experiment, uri)
    return os.environ.get("TAE_PARENT_RUN_ID") or parent_run_id(MlflowClient(tracking_uri=uri), experiment_id, pipeline_key())


def _refuse_ddp_in_multirun(strategy: str) -> None:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if strategy == "ddp" and HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
        raise SystemExit("tae train: strategy=ddp under -m reruns the sweep in every rank; use trainer=ddp_spawn")


def variant_name(model_cfg: DictConfig) -> str:
    """``baseline`` | ``ta`` | ``mc`` | ``ta_mc`` from the two Table 3 switches."""
    ta, mc = bool(model_cfg.get("target_aware", True)), bool(model_cfg.get("multi_curve", True))
    return {(False, False): "baseline", (True, False): "ta", (False, True): "mc", (True, True): "ta_mc"}[(ta, mc)]


def run(cfg: DictConfig) -> dict[str, Any]:
    """Train from ``cfg.model`` / ``cfg.train`` / ``cfg.trainer``; write checkpoints and metrics."""
    tcfg = cfg.train
    trainer_options: dict[str, Any] = OmegaConf.to_container(cfg.trainer, resolve=True)  # type: ignore[assignment]
    _refuse_ddp_in_multirun(str(trainer_options.get("strategy", "auto")))
    benchmark = load_index(benchmark_index(cfg))
    L.seed_everything(int(tcfg.seed), workers=True)  # the initial weights come from the seed too
    enhancer = build_enhancer(cfg.model)
    data = OmegaConf.to_container(tcfg.data, resolve=True)
    crop_keys = ("sample_mode", "crop_size", "context", "scale_jitter", "shift_jitter", "hflip")
    datamodule = EnhancerDataModule(
        benchmark,
        modalities=enhancer.training_inputs,
        crop={k: data.pop(k) for k in crop_keys if k in data},
        split=tcfg.split,
        batch_size=int(tcfg.batch_size),
        num_workers=int(tcfg.num_workers),
        seed=int(tcfg.seed),
        **data,
    )
    hparams = {
        "model": OmegaConf.to_container(cfg.model, resolve=True),
        "train": OmegaConf.to_container(tcfg, resolve=True),
        "benchmark": benchmark.name,
    }
    module = EnhancerModule(enhancer, OmegaConf.to_container(tcfg.optim, resolve=True), hparams=hparams)
    mlflow = None
    if tcfg.mlflow.enabled:
        tags = run_tags(benchmark=benchmark.name, enhancer=enhancer.name, variant=variant_name(cfg.model))
        tags["mlflow.parentRunId"] = pipeline_parent(tcfg.mlflow.experiment)
        tags["dvc_stage"] = tags.get("dvc_stage") or "train"
        mlflow = MlflowConfig(
            uri=tracking_uri(), experiment=tcfg.mlflow.experiment, run_name=tcfg.run_name, tags=tags,
            artifact_root=project_root(),
        )
    result = fit(
        module, datamodule, tcfg.out_dir, epochs=int(tcfg.epochs), seed=int(tcfg.seed), resume=bool(tcfg.resume),
        trainer_options=trainer_options, mlflow=mlflow, grid_samples=int(tcfg.grid_samples),
    )
    if rank_zero_only.rank == 0:  # under ddp every rank runs this stage; under ddp_spawn only rank 0 returns
        write_json_atomic(tcfg.metrics_file, {"run": tcfg.run_name, "variant": variant_name(cfg.model), **result})
    return result


def main(argv: list[str]) -> int:
    from tae.stages.config import stage_main

    return stage_main(run, argv, "train")
