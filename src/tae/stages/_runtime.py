"""Shared pieces of the ``enhance`` and ``track`` stages: benchmark, factories, labels, failures."""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omegaconf import DictConfig, OmegaConf

from tae.data import Benchmark, Sequence, load_index
from tae.errors import ConfigError, UserError

if TYPE_CHECKING:
    from tae.tracking import StageRun


class SequencesFailed(UserError):
    """Some sequences failed (the others finished); the stage exits 1 naming them (``exit_status``)."""


def load_benchmark(cfg: DictConfig) -> Benchmark:
    """The prepared benchmark ``${paths.prepared}/${dataset.name}/index.json``."""
    return load_index(Path(cfg.paths.prepared) / str(cfg.dataset.name) / "index.json")


def split_sequences(benchmark: Benchmark, split: str | None, only: list[str] | None) -> list[Sequence]:
    """The sequences of ``split``, optionally restricted to the names in ``only``."""
    sequences = benchmark.split(split)
    if only:
        unknown = sorted(set(only) - {s.name for s in sequences})
        if unknown:
            raise ConfigError(f"sequences not in split {split!r} of {benchmark.name}: {', '.join(unknown)}")
        sequences = [s for s in sequences if s.name in set(only)]
    return sequences


def _instantiate(node: dict[str, Any]) -> Any:
    """Hydra's ``instantiate``, with the error a user can act on (a bad checkpoint, an option the
    target does not take) raised as itself rather than inside Hydra's wrapper."""
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate

    try:
        return instantiate(node)
    except InstantiationException as err:
        if isinstance(err.__cause__, UserError):
            raise err.__cause__ from None
        if isinstance(err.__cause__, TypeError):
            raise ConfigError(f"{node.get('_target_')}: {err.__cause__}") from None
        raise


def factory(node: DictConfig) -> partial:
    """A picklable zero-argument builder for a ``_target_`` config node (runs in each worker)."""
    return partial(_instantiate, OmegaConf.to_container(node, resolve=True))


def enhancer_label(cfg: DictConfig, stage: DictConfig) -> str:
    """The enhancer's folder name: the stage's ``label`` if set, else ``enhancer.name``."""
    return str(stage.get("label") or cfg.enhancer.name)


def enhancer_settings(cfg: DictConfig, stage: DictConfig) -> dict[str, Any]:
    """What an enhanced frame depends on: the enhancer config and the conversion settings."""
    settings = {"enhancer": OmegaConf.to_container(cfg.enhancer, resolve=True), "channel_order": stage.channel_order}
    if "batch_size" in stage:
        settings["batch_size"] = int(stage.batch_size)
    if stage.get("runtime", "torch") != "torch":  # ONNX Runtime may move a value by one uint8 step
        settings["runtime"] = str(stage.runtime)
    return settings


def enhancer_runtime(stage: DictConfig) -> tuple[str, Path | None]:
    """``stage.runtime`` (checked against ``stage.device``) and the folder of its ONNX graphs."""
    from tae.enhancers.runtime import check_runtime

    runtime = str(stage.get("runtime", "torch"))
    check_runtime(runtime, str(stage.device))
    cache = stage.get("onnx_cache")
    return runtime, Path(str(cache)) if cache and runtime != "torch" else None


def check_device(device: str) -> None:
    """Fail before any worker starts when a CUDA device is asked for and there is none."""
    if device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise ConfigError(f"device={device!r} but torch {torch.__version__} sees no CUDA device; use device=cpu")


def enhanced_root(cfg: DictConfig, benchmark: Benchmark, label: str) -> Path:
    """``${paths.data}/enhanced/<benchmark>/<enhancer>``."""
    return Path(cfg.paths.data) / "enhanced" / benchmark.name / label


def raise_failures(failures: dict[str, Any], log: Path, log_written: bool = True,
                   reasons: dict[str, str] | None = None, notes: list[str] | None = None) -> None:
    """Raise ``SequencesFailed``: one line per failed sequence with its reason (the file at fault
    and what is wrong with it), one per ``note`` (another output that could not be written), then
    one naming them all and where their tracebacks are."""
    if failures:
        names = ", ".join(sorted(failures))
        where = f"in {log}" if log_written else f"not kept: {log} could not be written"
        lines = [f"{name}: {(reasons or {}).get(name, 'failed')}" for name in sorted(failures)]
        lines += list(notes or [])
        raise SequencesFailed("\n".join([*lines, f"{len(failures)} sequence(s) failed: {names} (tracebacks {where})"]))


def mlflow_stage(stage: str, tags: dict[str, str], enabled: bool,
                 start_time: int | None = None) -> AbstractContextManager[StageRun | None]:
    """The MLflow run of one stage invocation around its work (``None`` inside when disabled);
    ``start_time`` (ms) backdates it to work done before."""
    if not enabled:
        return nullcontext(None)
    from tae.tracking import stage_run

    return stage_run(stage, tags=tags, run_name=f"{stage}/" + "/".join(tags.values()), start_time=start_time)
