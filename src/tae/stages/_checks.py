"""One validation pass over a stage's configuration, so a bad value fails in one line at start-up
(exit status 2) instead of deep inside torch: unknown keys and group options (Hydra's errors
restated with what is accepted), overrides of another type than the value they replace, and the
types and ranges of the numeric settings named in ``RULES``."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

from tae.errors import ConfigError


@dataclass(frozen=True)
class Rule:
    """A numeric setting: ``integer`` or any real number, at least ``low`` (``strict``: above it)."""

    integer: bool
    low: float
    strict: bool = False

    def accepts(self, value: Any) -> bool:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if self.integer and not isinstance(value, int):
            return False
        return value > self.low if self.strict else value >= self.low

    def describe(self) -> str:
        kind = "an integer" if self.integer else "a number"
        bound = f"{self.low:g}".replace("-0", "0")
        return f"{kind} {'>' if self.strict else '>='} {bound}"


_COUNT, _SIZE = Rule(True, 0), Rule(True, 1)
_POSITIVE, _NONNEGATIVE = Rule(False, 0, strict=True), Rule(False, 0)

RULES: dict[str, Rule] = {
    "*batch_size": _SIZE, "train*.epochs": _SIZE, "train*.steps": _SIZE, "*.n_jobs": _SIZE,
    "*.torch_threads": _SIZE, "*data.crop_size": _SIZE, "trainer.num_nodes": _SIZE,
    "*data.samples_per_epoch": _SIZE, "*data.*frame_stride": _SIZE,
    "*.num_workers": _COUNT, "*data.cache_frames": _COUNT, "*.grid_samples": _COUNT, "*seed": _COUNT,
    "evaluation.n_bootstrap": _COUNT,
    "*optim.lr": _POSITIVE, "*optim.weight_decay": _NONNEGATIVE, "*optim.grad_clip": _NONNEGATIVE,
    "*data.context": _POSITIVE, "*data.*_jitter": _NONNEGATIVE, "model*.lambda_*": _NONNEGATIVE,
    "enhancer*.gamma": _POSITIVE, "export.tolerance": _NONNEGATIVE,
}
"""Settings checked by dotted key (``*`` matches any part: ``*batch_size`` covers
``train.batch_size`` and ``enhance.batch_size``); ``null`` is always accepted (it means "not set")."""


def _leaves(node: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(node, DictConfig):
        for key in node.keys():
            yield from _leaves(node._get_node(key) if OmegaConf.is_missing(node, key) else node[key], f"{prefix}{key}.")
    elif isinstance(node, ListConfig):
        return
    else:
        yield prefix[:-1], node


def resolve(cfg: DictConfig, source: str | Path) -> None:
    """``OmegaConf.resolve(cfg)``; an interpolation that cannot be resolved (``${paths.nosuch}``) is a
    :class:`ConfigError` naming ``source`` and the key that holds it."""
    from omegaconf.errors import OmegaConfBaseException

    try:
        OmegaConf.resolve(cfg)
    except OmegaConfBaseException as err:
        held = next((key for key in _interpolated_keys(cfg) if not _resolves(cfg, key)), None)
        where = ""
        if held:
            parent, _, leaf = held.rpartition(".")
            node = OmegaConf.select(cfg, parent, throw_on_resolution_failure=False) if parent else cfg
            where = f"{held}={node._get_node(leaf)._value()}: "
        raise ConfigError(f"{source}: {where}{str(err).splitlines()[0]}") from None


def _interpolated_keys(node: Any, prefix: str = "") -> Iterator[str]:
    if isinstance(node, DictConfig):
        for key in node.keys():
            if OmegaConf.is_interpolation(node, key):
                yield f"{prefix}{key}"
            elif not OmegaConf.is_missing(node, key):
                yield from _interpolated_keys(node[key], f"{prefix}{key}.")


def _resolves(cfg: DictConfig, key: str) -> bool:
    from omegaconf.errors import OmegaConfBaseException

    try:
        OmegaConf.select(cfg, key)
    except OmegaConfBaseException:
        return False
    return True


def check_ranges(cfg: DictConfig) -> None:
    """Every setting named in :data:`RULES` is of its type and in its range (or null)."""
    for key, value in _leaves(cfg):
        rule = next((r for pattern, r in RULES.items() if fnmatchcase(key, pattern)), None)
        if rule is not None and value is not None and not rule.accepts(value):
            raise ConfigError(f"{key}={value!r}: expected {rule.describe()}")


def _kind(value: Any) -> str | None:
    """The type an override of ``value`` must keep (None: any)."""
    if value is None or isinstance(value, str):
        return None
    if isinstance(value, bool):
        return "true or false"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, DictConfig):
        return "a mapping"
    if isinstance(value, ListConfig):
        return "a list"
    return None


def _fits(kind: str, value: Any) -> bool:
    if value is None:  # null: "not set", accepted for every setting
        return True
    if kind == "true or false":
        return isinstance(value, bool)
    if kind == "an integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if kind == "a number":
        return isinstance(value, int | float) and not isinstance(value, bool)
    if kind == "a mapping":
        return isinstance(value, DictConfig)
    return isinstance(value, ListConfig)


def _split(item: str) -> tuple[str, str]:
    key, _, value = item.partition("=")
    return key.lstrip("+~"), value


def check_override_types(reference: DictConfig, cfg: DictConfig, overrides: list[str]) -> None:
    """A dotted ``key=value`` override keeps the type of the value it replaces in ``reference``."""
    for item in overrides:
        key, raw = _split(item)
        if "." not in key or item.startswith("~"):
            continue
        default = OmegaConf.select(reference, key, default=None, throw_on_missing=False)
        kind = _kind(default)
        if kind is not None and not _fits(kind, OmegaConf.select(cfg, key, default=None)):
            raise ConfigError(f"{key}={raw}: expected {kind}, like the default {_shown(default)}")


def _shown(value: Any) -> str:
    if isinstance(value, DictConfig | ListConfig):
        return str(OmegaConf.to_container(value))
    return repr(value)


def group_options(conf_dir: Path, group: str) -> list[str]:
    """The options of config group ``group`` (``conf/<group>/*.yaml``)."""
    return sorted(p.stem for p in (conf_dir / group).glob("*.yaml"))


def is_group(conf_dir: Path, key: str) -> bool:
    """``key`` (``enhancer``, ``dataset@datasets.x``) selects a config group."""
    return "." not in key.split("@")[0] and (conf_dir / key.split("@")[0].lstrip("+~")).is_dir()


def unknown_group_option(conf_dir: Path, group: str, option: str) -> ConfigError:
    options = ", ".join(group_options(conf_dir, group)) or "none"
    return ConfigError(f"{group}={option}: no such option in group {group!r} (available: {options})")


def unknown_key(cfg: DictConfig, key: str, raw: str) -> ConfigError:
    """``key`` is not in ``cfg``: name the keys that are, at the deepest level that exists."""
    parent, _, leaf = key.rpartition(".")
    node = OmegaConf.select(cfg, parent, default=None) if parent else cfg
    while parent and not isinstance(node, DictConfig):
        parent, _, leaf = parent.rpartition(".")
        node = OmegaConf.select(cfg, parent, default=None) if parent else cfg
    where = f"in {parent}" if parent else "at the top level"
    keys = ", ".join(sorted(map(str, node.keys()))) if isinstance(node, DictConfig) else "none"
    return ConfigError(f"{key}={raw}: unknown key {leaf!r} {where} (keys: {keys}; prefix + to add a new key)")


def check_params_overrides(cfg: DictConfig, overrides: list[str], conf_dir: Path) -> None:
    """``--params`` mode: a ``group=option`` names an existing option, a dotted key exists (``+`` adds)."""
    for item in overrides:
        key, raw = _split(item)
        if item.startswith(("+", "~")):
            continue
        if "." not in key:
            registry = cfg.get(f"{key}s")
            known = isinstance(registry, DictConfig) and raw in registry
            if (conf_dir / key).is_dir() and not known and not (conf_dir / key / f"{raw}.yaml").is_file():
                raise unknown_group_option(conf_dir, key, raw)
        if OmegaConf.select(cfg, key, default=_ABSENT, throw_on_missing=False) is _ABSENT:
            raise unknown_key(cfg, key, raw)


_ABSENT = object()


@contextmanager
def hydra_errors(overrides: list[str], conf_dir: Path, reference: Callable[[], DictConfig]) -> Iterator[None]:
    """Restate Hydra's composition errors as one-line :class:`ConfigError` (``reference()``: the
    configuration composed without the failing overrides, to list the keys there are)."""
    from hydra.errors import ConfigCompositionException, MissingConfigException, OverrideParseException

    try:
        yield
    except MissingConfigException as err:
        missing = str(getattr(err, "missing_cfg_file", "") or "")
        group, _, option = missing.rpartition("/")
        if group and (conf_dir / group).is_dir():
            raise unknown_group_option(conf_dir, group, option) from None
        raise ConfigError(str(err).split("\n")[0]) from None
    except OverrideParseException as err:
        first = str(err).splitlines()[0]
        where = "" if err.override in first else f"override {err.override!r}: "
        raise ConfigError(f"{where}{first}: expected key=value, group=option, +key=value or ~key") from None
    except ConfigCompositionException as err:
        message = str(err)
        if message.startswith("Could not override '"):
            key = message.split("'")[1]
            raw = next((_split(o)[1] for o in overrides if _split(o)[0] == key), "")
            raise unknown_key(reference(), key, raw) from None
        raise ConfigError(" ".join(message.split())) from None


def checked_compose(compose: Callable[[list[str]], DictConfig], overrides: list[str], conf_dir: Path) -> DictConfig:
    """``compose(overrides)`` validated: Hydra's errors restated, override types kept, ranges checked."""
    groups = [o for o in overrides if is_group(conf_dir, _split(o)[0])]
    with hydra_errors(overrides, conf_dir, lambda: compose(groups)):
        cfg = compose(overrides)
    dotted = [o for o in overrides if o not in groups]
    if dotted:
        check_override_types(compose(groups), cfg, dotted)
    check_ranges(cfg)
    return cfg
