"""``fit``: train an enhancer or a tracker with Lightning, MLflow logging, fixed-path checkpoints and resume.

Outputs under ``out_dir``: ``last.ckpt`` (end of the latest epoch; the final model),
``best.ckpt`` (lowest monitored loss), both written atomically beside their final name
(``tae.training.checkpoints``),
``mlflow_run_id`` (so a resumed run logs into the same MLflow run). ``resume=True``
continues from ``last.ckpt``: the interrupted epoch is replayed from its start with the weights,
optimiser state and data order it had (samples depend only on seed, epoch and index), so the
result equals that of an uninterrupted run.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import lightning as L
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.fabric.utilities.logger import _convert_params, _flatten_dict
from lightning.pytorch.loggers import MLFlowLogger
from lightning.pytorch.utilities import rank_zero_info, rank_zero_only

from tae.data.index import write_text_atomic
from tae.training.checkpoints import AtomicCheckpointIO, check_resume, read_training_checkpoint
from tae.training.data import SampleDataModule

RUN_ID_FILE = "mlflow_run_id"


@dataclass
class MlflowConfig:
    """Where and how the run is recorded (``uri`` None disables MLflow)."""

    uri: str | None
    experiment: str = "tae"
    run_name: str | None = None
    tags: dict[str, str] = field(default_factory=dict)
    artifact_root: str | Path | None = None


def nest(flat: dict[str, float]) -> dict[str, Any]:
    """``{"val/loss": 1}`` → ``{"val": {"loss": 1}}``."""
    out: dict[str, Any] = {}
    for key, value in sorted(flat.items()):
        node = out
        *parents, leaf = key.split("/")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


class ResumableMLFlowLogger(MLFlowLogger):
    """``MLFlowLogger`` that can log into a resumed run, whose params MLflow forbids changing:
    new params are logged, changed ones (e.g. a longer ``train/epochs``) become tags
    ``resumed/<param>`` with the new value."""

    @rank_zero_only
    def log_hyperparams(self, params: dict[str, Any] | Any) -> None:
        existing = self.experiment.get_run(self.run_id).data.params
        if not existing:
            super().log_hyperparams(params)
            return
        flat = {k: str(v)[:250] for k, v in _flatten_dict(_convert_params(params)).items()}
        new = {k: v for k, v in flat.items() if k not in existing}
        if new:
            super().log_hyperparams(new)
        self._tag_changes(existing, flat)

    @rank_zero_only
    def log_resumed_tags(self, tags: dict[str, str]) -> None:
        """On a resumed run (which keeps the tags it was created with): set the tags it lacks, and
        a changed one (``env.torch`` after an upgrade) as ``resumed/<tag>``."""
        existing = self.experiment.get_run(self.run_id).data.tags
        for key, value in tags.items():
            if key not in existing:
                self.experiment.set_tag(self.run_id, key, value)
        self._tag_changes(existing, tags)

    def _tag_changes(self, existing: dict[str, str], values: dict[str, str]) -> None:
        for key, value in values.items():
            if key in existing and existing[key] != value:
                self.experiment.set_tag(self.run_id, f"resumed/{key}", value)


def _logger(cfg: MlflowConfig, out_dir: Path, resume: bool) -> MLFlowLogger:
    from tae.tracking import ensure_experiment

    ensure_experiment(cfg.experiment, uri=cfg.uri, root=cfg.artifact_root)
    id_file = out_dir / RUN_ID_FILE
    run_id = id_file.read_text().strip() if resume and id_file.is_file() else None
    logger = ResumableMLFlowLogger(
        experiment_name=cfg.experiment, run_name=cfg.run_name, tracking_uri=cfg.uri, tags=cfg.tags or None, run_id=run_id
    )
    if run_id is not None and cfg.tags:
        logger.log_resumed_tags(cfg.tags)
    return logger


class RunIdRecorder(L.Callback):
    """Writes the MLflow run id into ``out_dir`` once training starts, so a resumed run logs into
    the same run. Not earlier: ``ModelCheckpoint`` warns about a non-empty directory at setup."""

    def __init__(self, id_file: Path, run_id: str) -> None:
        self.id_file, self.run_id = id_file, run_id

    @rank_zero_only
    def on_fit_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        write_text_atomic(self.id_file, self.run_id)


class _DropAdvert(logging.Filter):
    """Lightning advertises its cloud logger at every ``Trainer`` start; the runs log to MLflow."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "litlogger" not in record.getMessage()


logging.getLogger("lightning.pytorch.utilities.rank_zero").addFilter(_DropAdvert())
# Lightning 2.6 builds torch's deprecated LeafSpec at every step; nothing for a user to act on.
warnings.filterwarnings("ignore", message=r"`isinstance\(treespec, LeafSpec\)` is deprecated")


def fit(
    module: L.LightningModule,
    datamodule: SampleDataModule,
    out_dir: str | Path,
    *,
    epochs: int,
    seed: int = 0,
    resume: bool = False,
    trainer_options: dict[str, Any] | None = None,
    mlflow: MlflowConfig | None = None,
    grid_samples: int = 4,
    callbacks: Sequence[L.Callback] = (),
    setting_names: dict[str, str] | None = None,
) -> dict[str, Any]:
    """Train ``module`` on ``datamodule`` for ``epochs``; return the final metrics (nested).

    ``module`` is an ``EnhancerModule`` or a ``TrackerModule``: it gives ``param_count`` and
    ``image_logger(dataset, n)`` (the per-epoch MLflow image grid, or None).

    ``trainer_options`` go to ``lightning.Trainer`` (accelerator, devices, strategy, precision,
    num_nodes, limit_*_batches, log_every_n_steps, ...). ``callbacks`` are extra callbacks.
    ``resume`` refuses a ``last.ckpt`` whose settings the module's contradict
    (``tae.training.checkpoints.check_resume``; ``setting_names`` names its hparams' config keys).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    L.seed_everything(seed, workers=True)
    has_val = datamodule.val_set is not None
    monitor = "val/loss" if has_val else "train/loss"
    checkpoint = ModelCheckpoint(
        dirpath=out_dir, filename="best", monitor=monitor, mode="min", save_top_k=1,
        enable_version_counter=False, auto_insert_metric_name=False,
    )
    # its own callback: Lightning's save_last rewrites last.ckpt only in epochs that improve the
    # monitor, which would leave resume and the pipeline on an early epoch once val/loss rises
    latest = ModelCheckpoint(
        dirpath=out_dir, filename="last", monitor=None, save_top_k=1, every_n_epochs=1,
        enable_version_counter=False, auto_insert_metric_name=False,
    )
    all_callbacks: list[L.Callback] = [checkpoint, latest, *callbacks]
    loggers = []
    if mlflow is not None and mlflow.uri:
        logger = _logger(mlflow, out_dir, resume)
        loggers.append(logger)
        all_callbacks.append(RunIdRecorder(out_dir / RUN_ID_FILE, logger.run_id))
        grid_set = datamodule.val_set if has_val else datamodule.train_set
        grid = module.image_logger(grid_set, min(grid_samples, len(grid_set)))
        if grid is not None:
            all_callbacks.append(grid)
    options = {"log_every_n_steps": 1, "deterministic": True, "enable_model_summary": False, **(trainer_options or {})}
    shapes = {key: tuple(value.shape) for key, value in module.state_dict().items()}
    trainer = L.Trainer(
        max_epochs=epochs,
        plugins=[AtomicCheckpointIO(shapes), *options.pop("plugins", [])],
        default_root_dir=str(out_dir),
        logger=loggers or False,
        callbacks=all_callbacks,
        use_distributed_sampler=False,  # EpochSampler shards by rank itself
        num_sanity_val_steps=0,
        **options,
    )
    last = out_dir / "last.ckpt"
    ckpt_path = str(last) if resume and last.is_file() else None
    if ckpt_path:
        # settings first: they name the key; another model's weights are then refused by AtomicCheckpointIO
        check_resume(last, read_training_checkpoint(last), module.hparams, epochs,
                     int(options.get("max_steps", -1) or -1), names=setting_names)
    elif resume:
        rank_zero_info(f"resume=true: no {last} yet; training from the start")
    trainer.fit(module, datamodule=datamodule, ckpt_path=ckpt_path, weights_only=True)
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items() if k.split("/")[0] in ("train", "val")}
    result = nest(metrics)
    result["epochs"] = trainer.current_epoch
    result["global_step"] = trainer.global_step
    result["params"] = module.param_count
    if checkpoint.best_model_score is not None:
        result["best"] = {monitor: float(checkpoint.best_model_score)}
    return result
