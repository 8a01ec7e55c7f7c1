"""Train a baseline enhancer (`enhancer=<name>`) with its published recipe: `models/<name>/{last,best}.ckpt`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from tae.stages.train import train_model, variant_name

CONFIG_GROUPS = ("train_enhancer", "enhancer", "dataset", "trainer", "budget", "experiment", "launcher")
EXAMPLES = (
    "tae train-enhancer enhancer=zero_dce_pp budget=tiny  # the published recipe on a CPU budget",
    "tae train-enhancer enhancer=sci train_enhancer.paired_root=/data/LOL",
    "tae train-enhancer enhancer=ruas train_enhancer.steps=200 train_enhancer.use_recipe=false",
    "tae train-enhancer --params params.yaml dataset=synth enhancer=zero_dce_pp  # as in dvc.yaml",
)
SETTING_KEYS = ("epochs", "steps", "batch_size", "data", "optim")
NAMING_KEYS = ("run_name", "out_dir", "metrics_file", "paired_root")


def non_null(node: Any) -> Any:
    """A plain container with the ``None`` leaves (\"not set\") removed."""
    if isinstance(node, dict):
        kept = {k: non_null(v) for k, v in node.items() if v is not None}
        return {k: v for k, v in kept.items() if v != {}}
    return node


def effective_train(cfg: DictConfig) -> DictConfig:
    """The ``train``-shaped settings of ``tae train-enhancer``, per key the first of:
    ``train_enhancer.<key>`` (when not null) > the enhancer's ``training_recipe`` (when
    ``train_enhancer.use_recipe``) > ``train.<key>``; output names default to the enhancer's."""
    from tae.enhancers import load_enhancer
    from tae.training.recipe import recipe_settings

    tecfg = cfg.train_enhancer
    name = str(cfg.enhancer.name)
    probe = load_enhancer(name, **_options(cfg.enhancer))  # reads the recipe; weights are not needed
    recipe = recipe_settings(probe) if tecfg.use_recipe else {}
    overrides = non_null(OmegaConf.to_container(tecfg, resolve=True))
    chosen = {k: overrides[k] for k in SETTING_KEYS if k in overrides}
    base = OmegaConf.to_container(cfg.train, resolve=True)
    if "optim" in recipe:
        # `tae train`'s per-parameter factors name TAE's parameters; a published optimiser has none
        base["optim"].pop("lr_scales", None)
    tcfg = OmegaConf.merge({"steps": None}, base, recipe, chosen)  # a plain (non-struct) copy
    run_name = overrides.get("run_name") or name
    tcfg.run_name = run_name
    tcfg.out_dir = overrides.get("out_dir") or str(Path(cfg.paths.models) / run_name)
    tcfg.metrics_file = overrides.get("metrics_file") or str(Path(cfg.paths.metrics) / "train" / f"{run_name}.json")
    tcfg.paired_root = overrides.get("paired_root")
    return tcfg


def _options(enhancer_cfg: DictConfig) -> dict[str, Any]:
    options: dict[str, Any] = OmegaConf.to_container(enhancer_cfg, resolve=True)  # type: ignore[assignment]
    for key in ("_target_", "name", "weights"):
        options.pop(key, None)
    return options


def run(cfg: DictConfig) -> dict[str, Any]:
    """Train ``cfg.enhancer`` from scratch (or from ``train_enhancer.init_weights``)."""
    model_cfg = OmegaConf.merge(cfg.enhancer, {"weights": cfg.train_enhancer.get("init_weights")})
    # `enhancer.weights` is where a pipeline later *reads* the trained checkpoint, not an input here
    name = str(cfg.enhancer.name)
    variant = variant_name(cfg.enhancer) if name == "tae" else name  # TAE's Table 3 switches
    return train_model(cfg, model_cfg, effective_train(cfg), variant=variant, stage="train-enhancer")


def main(argv: list[str]) -> int:
    from tae.stages.command import stage_main

    return stage_main(run, argv, "train-enhancer")
