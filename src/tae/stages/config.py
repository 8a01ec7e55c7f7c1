"""A stage's config: ``conf/`` composed with the Hydra compose API (``compose``), or the DVC-composed
``params.yaml`` with overrides (``load_params``); ``tae.stages.command.stage_main`` picks one.

In ``--params`` mode a ``group=option`` override (e.g. ``enhancer=gamma`` in a matrix stage)
selects, in order: the pipeline's own configured ``<group>s.<option>`` node in the params (so the
pipeline can point ``enhancers.tae.weights`` at its trained checkpoint), else the group file
``conf/<group>/<option>.yaml``; any other ``key=value`` is a plain dotted override.
"""

from __future__ import annotations

import os
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from tae.errors import ConfigError
from tae.stages._checks import check_override_types, check_params_overrides, check_ranges, checked_compose, resolve

CONFIG_NAME = "config"


def config_dir() -> Path:
    """The ``conf/`` folder: ``$TAE_CONFIG_DIR``, else ``./conf``, else the one beside the source tree."""
    env = os.environ.get("TAE_CONFIG_DIR")
    if env:
        return Path(env).resolve()
    here = Path.cwd() / "conf"
    if (here / f"{CONFIG_NAME}.yaml").is_file():
        return here.resolve()
    return Path(__file__).resolve().parents[3] / "conf"


def compose(overrides: list[str] | None = None, config_path: Path | None = None) -> DictConfig:
    """Compose ``conf/config.yaml`` with Hydra ``overrides``, resolve interpolations and validate
    (``tae.stages._checks``: a bad key, option, type or range is a one-line ``ConfigError``)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from tae.stages._resolvers import register

    register()
    conf = config_path or config_dir()

    def composed(items: list[str]) -> DictConfig:
        with initialize_config_dir(str(conf), version_base="1.3"):
            cfg = hydra_compose(CONFIG_NAME, overrides=items)
        OmegaConf.resolve(cfg)
        return cfg

    return checked_compose(composed, list(overrides or []), conf)


def load_params(path: str | Path, overrides: list[str] | None = None) -> DictConfig:
    """Read a composed ``params.yaml`` and apply overrides (group selections or dotted keys)."""
    from tae.data.text import read_text

    if Path(path).is_file():
        read_text(path)  # not UTF-8 text: an error naming the file and the first bad byte's line
    cfg = OmegaConf.load(path)
    if not isinstance(cfg, DictConfig) or not len(cfg):
        raise ConfigError(f"{path}: expected a mapping of settings (a params.yaml composed by `tae compose`), got "
                          + ("an empty file" if isinstance(cfg, DictConfig) else "a list"))
    check_params_overrides(cfg, list(overrides or []), config_dir())
    dotted = []
    for item in overrides or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"override {item!r} is not of the form key=value")
        registry = cfg.get(f"{key}s") if "." not in key else None
        group_file = config_dir() / key / f"{value}.yaml"
        if isinstance(registry, DictConfig) and value in registry:
            cfg[key] = registry[value]
        elif "." not in key and group_file.is_file():
            cfg[key] = OmegaConf.load(group_file)
        else:
            dotted.append(item)
    if dotted:
        merged = OmegaConf.merge(cfg, OmegaConf.from_dotlist([o.lstrip("+") for o in dotted]))
        check_override_types(cfg, merged, dotted)
        cfg = merged
    resolve(cfg, path)
    check_ranges(cfg)
    return cfg  # type: ignore[return-value]
