"""Train TAE (or a variant) on a benchmark's train split: `models/<run>/{last,best}.ckpt`, `metrics/train.json`."""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omegaconf import DictConfig, OmegaConf

from tae.data import load_index, write_json_atomic
from tae.errors import ConfigError
from tae.tracking import pipeline_span, project_root, run_tags, tracking_uri

if TYPE_CHECKING:  # torch and lightning load when training starts, not for --help or a bad override
    from tae.enhancers import Enhancer
    from tae.training import SampleDataModule, SplitCropMetrics

DEFAULT_BENCHMARK = "nightsynth"
CONFIG_GROUPS = ("train", "model", "dataset", "trainer", "budget", "experiment", "launcher")
EXAMPLES = (
    "tae train budget=tiny  # a minute-long CPU run on NightSynth",
    "tae train model.target_aware=false train.run_name=baseline",
    "tae train trainer=gpu budget=paper dataset=darksot dataset.root=/data/DarkSOT",
    "tae train -m experiment=lambda_loc model.lambda_loc=0,0.5,1.0 launcher=joblib",
    "tae train --params params.yaml dataset=synth model=tae  # as in dvc.yaml",
)
CROP_KEYS = ("sample_mode", "crop_size", "context", "scale_jitter", "shift_jitter", "hflip")


def benchmark_index(cfg: DictConfig) -> Path:
    """``train.index``, else ``${paths.prepared}/<train.benchmark or dataset.name>/index.json``."""
    if cfg.train.get("index"):
        return Path(cfg.train.index)
    name = cfg.train.get("benchmark") or OmegaConf.select(cfg, "dataset.name", default=None) or DEFAULT_BENCHMARK
    return Path(cfg.paths.prepared) / str(name) / "index.json"


def build_enhancer(model_cfg: DictConfig) -> Enhancer:
    """The enhancer of a ``conf/model`` (or ``conf/enhancer``) node, in training mode."""
    from tae.enhancers import load_enhancer

    options: dict[str, Any] = OmegaConf.to_container(model_cfg, resolve=True)  # type: ignore[assignment]
    options.pop("_target_", None)
    name = options.pop("name")
    weights = options.pop("weights", None)
    return load_enhancer(name, weights=weights, **options).train()


def _refuse_ddp_in_multirun(strategy: str) -> None:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if strategy == "ddp" and HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
        raise SystemExit("tae train: strategy=ddp under -m reruns the sweep in every rank; use trainer=ddp_spawn")


def variant_name(model_cfg: DictConfig) -> str:
    """``baseline`` | ``ta`` | ``mc`` | ``ta_mc`` from the two Table 3 switches."""
    ta, mc = bool(model_cfg.get("target_aware", True)), bool(model_cfg.get("multi_curve", True))
    return {(False, False): "baseline", (True, False): "ta", (False, True): "mc", (True, True): "ta_mc"}[(ta, mc)]


def build_datamodule(tcfg: DictConfig, cfg: DictConfig, modalities: tuple[str, ...]) -> tuple[SampleDataModule, str]:
    """Crops from the benchmark's ``train.split`` (or, with ``tcfg.paired_root``, a LOL-layout
    folder) carrying ``modalities``; returns the data module and the data's name."""
    from tae.training import EnhancerDataModule
    from tae.training.data import MissingInputError
    from tae.training.paired import PairedFolderDataModule

    data: dict[str, Any] = OmegaConf.to_container(tcfg.data, resolve=True)  # type: ignore[assignment]
    crop = {k: data.pop(k) for k in CROP_KEYS if k in data}
    common = {"batch_size": int(tcfg.batch_size), "num_workers": int(tcfg.num_workers), "seed": int(tcfg.seed)}
    paired_root = tcfg.get("paired_root")
    if paired_root:
        kept = {k: data[k] for k in ("val_fraction", "samples_per_epoch", "cache_frames") if k in data}
        if crop.get("sample_mode", "search_crop") == "search_crop":
            crop["sample_mode"] = "random_crop"
        return PairedFolderDataModule(paired_root, modalities, crop=crop, **kept, **common), Path(paired_root).name
    benchmark = load_index(benchmark_index(cfg))
    try:
        datamodule = EnhancerDataModule(benchmark, modalities=modalities, crop=crop, split=tcfg.split, **data, **common)
    except MissingInputError as err:
        raise SystemExit(
            f"{err}. NightSynth renders every training input (train.benchmark=nightsynth / dataset=synth); "
            "for real paired data give a LOL-layout folder with one sub-folder per input "
            "(train_enhancer.paired_root=/data/LOL with low/ and high/)"
        ) from None
    return datamodule, benchmark.name


def trainer_settings(cfg: DictConfig, tcfg: DictConfig) -> tuple[dict[str, Any], int]:
    """``cfg.trainer`` as ``lightning.Trainer`` options (``tcfg.steps`` as ``max_steps``) and the
    epoch bound (``-1``: steps alone bound the run)."""
    trainer_options: dict[str, Any] = OmegaConf.to_container(cfg.trainer, resolve=True)  # type: ignore[assignment]
    _refuse_ddp_in_multirun(str(trainer_options.get("strategy", "auto")))
    if tcfg.get("steps"):
        trainer_options["max_steps"] = int(tcfg.steps)
    epochs = int(tcfg.epochs) if tcfg.get("epochs") is not None else -1
    return trainer_options, epochs


def fit_recorded(
    tcfg: DictConfig, module: Any, datamodule: Any, *, data_name: str, tags: dict[str, str], stage: str,
    trainer_options: dict[str, Any], epochs: int, callbacks: tuple = (), setting_names: dict[str, str] | None = None,
) -> dict[str, Any]:
    """``tae.training.fit`` under the pipeline's MLflow parent run (when ``tcfg.mlflow.enabled``),
    as run ``tcfg.run_name`` tagged ``tags`` (``run_tags``: benchmark, model, variant, ...) and
    ``dvc_stage=stage``; checkpoints under ``tcfg.out_dir``; ``setting_names`` name the module's
    hyperparameters in a refused resume (``tae.training.checkpoints.check_resume``)."""
    from tae.training import MlflowConfig, fit

    span = pipeline_span(tcfg.mlflow.experiment) if tcfg.mlflow.enabled else nullcontext(None)
    with span as parent:
        mlflow = None
        if tcfg.mlflow.enabled:
            run = run_tags(benchmark=data_name, **tags)
            if parent is not None:
                run["mlflow.parentRunId"] = parent
            run["dvc_stage"] = run.get("dvc_stage") or stage
            mlflow = MlflowConfig(
                uri=tracking_uri(), experiment=tcfg.mlflow.experiment, run_name=tcfg.run_name, tags=run,
                artifact_root=project_root(),
            )
        return fit(
            module, datamodule, tcfg.out_dir, epochs=epochs, seed=int(tcfg.seed), resume=bool(tcfg.resume),
            trainer_options=trainer_options, mlflow=mlflow, grid_samples=int(tcfg.grid_samples), callbacks=callbacks,
            setting_names=setting_names,
        )


def train_model(
    cfg: DictConfig, model_cfg: DictConfig, tcfg: DictConfig, *, variant: str, stage: str
) -> dict[str, Any]:
    """Train the enhancer of ``model_cfg`` with the ``train``-shaped settings ``tcfg`` (plus
    ``cfg.trainer``, ``cfg.paths``): checkpoints under ``tcfg.out_dir``, metrics to
    ``tcfg.metrics_file``, MLflow run ``tcfg.run_name`` tagged ``variant`` and ``dvc_stage=stage``."""
    import lightning as L
    from lightning.pytorch.utilities import rank_zero_only

    from tae.training import EnhancerModule

    trainer_options, epochs = trainer_settings(cfg, tcfg)
    L.seed_everything(int(tcfg.seed), workers=True)  # the initial weights come from the seed too
    enhancer = build_enhancer(model_cfg)
    if not enhancer.trainable:
        raise SystemExit(f"tae {stage}: enhancer {enhancer.name!r} has no trainable parameters (nothing to train)")
    datamodule, data_name = build_datamodule(tcfg, cfg, tuple(enhancer.training_inputs))
    hparams = {
        "model": OmegaConf.to_container(model_cfg, resolve=True),
        "train": OmegaConf.to_container(tcfg, resolve=True),
        "benchmark": data_name,
    }
    module = EnhancerModule(enhancer, OmegaConf.to_container(tcfg.optim, resolve=True), hparams=hparams)
    split_metrics = split_metrics_callback(datamodule, tcfg, cfg)
    result = fit_recorded(tcfg, module, datamodule, data_name=data_name, tags={"enhancer": enhancer.name, "variant": variant},
                          stage=stage, trainer_options=trainer_options, epochs=epochs,
                          callbacks=(split_metrics,) if split_metrics else (),
                          setting_names={"train": stage, "optim": f"{stage}.optim"})
    if split_metrics and split_metrics.metrics:
        result[split_metrics.prefix] = split_metrics.metrics
    if rank_zero_only.rank == 0:  # under ddp every rank runs this stage; under ddp_spawn only rank 0 returns
        write_json_atomic(tcfg.metrics_file, {"run": tcfg.run_name, "enhancer": enhancer.name, "variant": variant,
                                              "seed": int(tcfg.seed), **result})
    return result


def split_metrics_callback(datamodule: SampleDataModule, tcfg: DictConfig, cfg: DictConfig) -> SplitCropMetrics | None:
    """The end-of-fit diagnostics on fixed crops of ``train.crop_metrics.split`` (TAE: target-aware
    gain, noise amplification, objectness IoU, fusion weights), or None where not asked for."""
    from tae.training import EnhancerDataModule, SplitCropMetrics

    spec = tcfg.get("crop_metrics")
    if not spec or not spec.get("split") or not isinstance(datamodule, EnhancerDataModule):
        return None
    try:
        sequences = load_index(benchmark_index(cfg)).split(str(spec.split))
    except ConfigError as err:
        raise ConfigError(f"train.crop_metrics: {err}; set train.crop_metrics.split=null to skip") from None
    return SplitCropMetrics(sequences, datamodule.crop, str(spec.split), int(spec.frame_stride), int(tcfg.batch_size),
                            int(tcfg.seed))


def run(cfg: DictConfig) -> dict[str, Any]:
    """Train from ``cfg.model`` / ``cfg.train`` / ``cfg.trainer``; write checkpoints and metrics."""
    return train_model(cfg, cfg.model, cfg.train, variant=variant_name(cfg.model), stage="train")


def main(argv: list[str]) -> int:
    from tae.stages.command import stage_main

    return stage_main(run, argv, "train")
