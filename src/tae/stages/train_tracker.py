"""Train a tracker network (`tracker=lpat`) with its official recipe: `models/<run>/{last,best}.ckpt`."""

from __future__ import annotations

import resource
import time
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from tae.data import load_index, write_json_atomic
from tae.errors import ConfigError
from tae.stages.train import DEFAULT_BENCHMARK, fit_recorded, trainer_settings

CONFIG_GROUPS = ("train_tracker", "tracker", "dataset", "trainer", "budget", "experiment", "launcher")
EXAMPLES = (
    "tae train-tracker tracker=lpat  # budget=cpu: the reduced LPAT on NightSynth's daylight frames",
    "tae train-tracker tracker=lpat train_tracker.frames=low  # on the night frames instead",
    "tae train-tracker tracker=lpat resume=true  # continue from models/lpat/last.ckpt after a kill",
    "tae train-tracker tracker=lpat budget=paper trainer=gpu dataset=got10k dataset.root=/data/GOT-10k "
    "train_tracker.frames=low train_tracker.backbone.weights=/weights/alexnet-bn.pth",
    "tae train-tracker --params params.yaml dataset=synth tracker=lpat  # as in dvc.yaml",
)
FROZEN_FROM_SCRATCH = (
    "train_tracker.backbone: layers {layers} never train and {epochs} epoch(s) freeze the whole backbone, "
    "which only makes sense on the ImageNet AlexNet-BN the official recipe starts from: give it as "
    "train_tracker.backbone.weights=/path/alexnet-bn.pth, or train from scratch with "
    "train_tracker.backbone.train_layers=[layer1,layer2,layer3,layer4,layer5] train_tracker.backbone.train_epoch=0"
)


def settings(cfg: DictConfig) -> DictConfig:
    """``cfg.train_tracker`` with its output names filled in from the tracker's name."""
    tcfg = OmegaConf.merge(cfg.train_tracker, {})  # a plain copy
    run_name = tcfg.get("run_name") or str(cfg.tracker.name)
    tcfg.run_name = run_name
    tcfg.out_dir = tcfg.get("out_dir") or str(Path(cfg.paths.models) / run_name)
    tcfg.metrics_file = tcfg.get("metrics_file") or str(Path(cfg.paths.metrics) / "train" / f"{run_name}.json")
    return tcfg


def index_path(cfg: DictConfig, tcfg: DictConfig) -> Path:
    """``train_tracker.index``, else ``${paths.prepared}/<train_tracker.benchmark or dataset.name>/index.json``."""
    if tcfg.get("index"):
        return Path(tcfg.index)
    name = tcfg.get("benchmark") or OmegaConf.select(cfg, "dataset.name", default=None) or DEFAULT_BENCHMARK
    return Path(cfg.paths.prepared) / str(name) / "index.json"


def load_backbone(network: Any, weights: str | None, backbone: dict[str, Any]) -> None:
    """Load the ImageNet backbone ``weights`` strictly, or refuse a frozen schedule without them."""
    from tae.enhancers.base import load_state_strict, read_checkpoint
    from tae.training.tracker import BACKBONE_LAYERS

    if weights:
        load_state_strict(network.backbone, read_checkpoint(Path(weights).expanduser()), weights, kind="tracker backbone")
        return
    never = [layer for layer in BACKBONE_LAYERS if layer not in backbone["train_layers"]]
    if never or int(backbone["train_epoch"]) > 0:
        raise ConfigError(FROZEN_FROM_SCRATCH.format(layers=", ".join(never) or "none", epochs=backbone["train_epoch"]))


def cpu_seconds() -> float:
    """CPU seconds of this process and its finished children (DataLoader workers)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def run(cfg: DictConfig, callbacks: tuple = ()) -> dict[str, Any]:
    """Train ``cfg.tracker``'s network on ``train_tracker.split`` of the benchmark; write checkpoints
    and ``train_tracker.metrics_file`` (with the training's wall-clock ``seconds`` and
    ``cpu_seconds``, which a loaded machine inflates less). ``callbacks``:
    extra Lightning callbacks (``benchmarks/tracker_training_curve.py`` snapshots every epoch)."""
    import lightning as L
    from lightning.pytorch.utilities import rank_zero_only

    from tae.training.tracker import PairDataModule, TrackerModule, build_network, training_rule

    tcfg = settings(cfg)
    name = str(cfg.tracker.name)
    plain: dict[str, Any] = OmegaConf.to_container(tcfg, resolve=True)  # type: ignore[assignment]
    try:
        rule = training_rule(name, **plain["loss"])
    except ValueError as err:
        raise ConfigError(f"tae train-tracker: {err}") from None
    trainer_options, epochs = trainer_settings(cfg, tcfg)
    L.seed_everything(int(tcfg.seed), workers=True)  # the initial weights come from the seed
    architecture = {k: v for k, v in plain["network"].items() if v is not None}
    network = build_network(name, architecture)
    load_backbone(network, plain["backbone"].get("weights"), plain["backbone"])
    benchmark = load_index(index_path(cfg, tcfg))
    try:
        datamodule = PairDataModule(
            benchmark, rule, plain["pairs"], split=str(tcfg.split), frames=str(tcfg.frames),
            batch_size=int(tcfg.batch_size), num_workers=int(tcfg.num_workers), pairs_per_epoch=tcfg.pairs_per_epoch,
            val_fraction=float(tcfg.val_fraction), val_repeats=int(tcfg.val_repeats),
            cache_frames=int(tcfg.cache_frames), seed=int(tcfg.seed),
        )
    except ValueError as err:
        raise ConfigError(f"tae train-tracker: {err}") from None
    from tae.trackers import find

    arch = {**find(name).architecture, **architecture}
    schedule = {k: v for k, v in plain["backbone"].items() if k != "weights"}
    module = TrackerModule(network, rule, plain["optim"], schedule, int(tcfg.loss_groups), seed=int(tcfg.seed),
                           hparams={"network": arch, "train_tracker": plain, "benchmark": benchmark.name})
    started, cpu_started = time.perf_counter(), cpu_seconds()
    result = fit_recorded(tcfg, module, datamodule, data_name=benchmark.name, tags={"tracker": name, "variant": str(tcfg.frames)},
                          stage="train-tracker", trainer_options=trainer_options, epochs=epochs, callbacks=tuple(callbacks),
                          setting_names={"train": "train_tracker", "optim": "train_tracker.optim"})
    result["seconds"] = round(time.perf_counter() - started, 1)
    result["cpu_seconds"] = round(cpu_seconds() - cpu_started, 1)
    result["pairs_seen"] = int(result["global_step"]) * int(tcfg.batch_size)
    if rank_zero_only.rank == 0:
        write_json_atomic(tcfg.metrics_file, {"run": tcfg.run_name, "tracker": name, "frames": str(tcfg.frames),
                                              "network": arch, **result})
    return result


def main(argv: list[str]) -> int:
    from tae.stages.command import stage_main

    return stage_main(run, argv, "train-tracker")
