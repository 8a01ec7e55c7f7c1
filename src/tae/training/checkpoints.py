"""Training checkpoints written so that a kill or a full disk never leaves a partial file at the
final name, and read back with one clear line when the file to resume from is not usable.

Lightning's own writer goes through a temp file in the system temp folder and then moves it;
across filesystems that move is a copy, which a kill or a full disk can cut short. Here the temp
file lives beside the checkpoint, is fsync'd and then renamed (``tae.atomic.replacing``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import torch
from lightning.fabric.plugins.io.torch_io import TorchCheckpointIO

from tae.atomic import replacing
from tae.errors import ConfigError
from tae.nn.checkpoints import CheckpointError, load_checkpoint_file

LIGHTNING_KEYS = ("state_dict", "epoch", "global_step")


class _WriteErrors:
    """A file torch writes its zip archive to, keeping the ``OSError`` of a failed write (a full
    disk), which torch's writer turns into a ``RuntimeError`` that does not say why."""

    def __init__(self, handle: Any) -> None:
        self.handle, self.error = handle, None

    def write(self, data: bytes) -> int:
        try:
            return self.handle.write(data)
        except OSError as err:
            self.error = err
            raise

    def flush(self) -> None:
        self.handle.flush()


class AtomicCheckpointIO(TorchCheckpointIO):
    """``TorchCheckpointIO`` that writes atomically and durably, and validates what it resumes from.

    ``expected`` (the training module's ``state_dict`` shapes by key) makes a checkpoint of another
    model an error naming the file, not a size-mismatch traceback from deep inside torch.
    """

    def __init__(self, expected: Mapping[str, tuple[int, ...]] | None = None) -> None:
        super().__init__()
        self.expected = dict(expected or {})

    def save_checkpoint(self, checkpoint: dict[str, Any], path: Any, storage_options: Any | None = None) -> None:
        if storage_options is not None:
            raise TypeError(f"{type(self).__name__} takes no storage_options")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with replacing(path, durable=True) as tmp, tmp.open("wb") as handle:
            sink = _WriteErrors(handle)
            try:
                torch.save(checkpoint, sink)
            except RuntimeError:
                if sink.error is not None:  # torch reports a failed write as "unexpected pos ..."; say why
                    raise sink.error from None
                raise

    def load_checkpoint(self, path: Any, map_location: Callable | None = lambda storage, loc: storage,
                        weights_only: bool | None = None) -> dict[str, Any]:
        return read_training_checkpoint(path, self.expected)


def read_training_checkpoint(path: str | Path, expected: Mapping[str, tuple[int, ...]] | None = None) -> dict[str, Any]:
    """A Lightning checkpoint of this training (``weights_only``); :class:`CheckpointError` naming the
    file when it is missing, truncated, not a checkpoint, not a training checkpoint or of another model."""
    path = Path(path)
    checkpoint = load_checkpoint_file(path)
    if not isinstance(checkpoint, Mapping) or any(k not in checkpoint for k in LIGHTNING_KEYS):
        held = sorted(map(str, checkpoint))[:6] if isinstance(checkpoint, Mapping) else type(checkpoint).__name__
        raise CheckpointError(f"{path}: not a training checkpoint (expected keys {', '.join(LIGHTNING_KEYS)}; "
                              f"it holds {held}); resume=true continues from the last.ckpt a training wrote")
    if expected:
        state = checkpoint["state_dict"]
        missing, unexpected = sorted(set(expected) - set(state)), sorted(set(state) - set(expected))
        reshaped = sorted(k for k in set(expected) & set(state) if tuple(state[k].shape) != tuple(expected[k]))
        if missing or unexpected or reshaped:
            example = (missing or unexpected or reshaped)[0]
            raise CheckpointError(f"{path}: a checkpoint of another model ({len(missing)} weights missing, "
                                  f"{len(unexpected)} unexpected, {len(reshaped)} of another shape, e.g. {example}); "
                                  "resume it with the model options it was trained with, or remove it to start over")
    return dict(checkpoint)


RESUMED_SETTINGS = ("enhancer", "model", "optim", "benchmark", "train.batch_size", "train.seed", "train.split",
                    "train.data", "train.paired_root",
                    # `tae train-tracker` (TrackerModule's hyperparameters)
                    "tracker", "network", "backbone", "loss_groups", "train_tracker.batch_size", "train_tracker.seed",
                    "train_tracker.split", "train_tracker.frames", "train_tracker.pairs", "train_tracker.pairs_per_epoch",
                    "train_tracker.loss")
"""The saved hyperparameters (dotted, prefixes of leaves) a resumed run must share with its
checkpoint: each changes what the continued run computes, and so whether it equals the run it
continues (the epochs and steps to reach, the outputs and the logging may change)."""
FREE_SETTINGS = ("model.weights", "train.data.cache_frames")
"""Leaves under :data:`RESUMED_SETTINGS` that may differ (the initial weights a resumed run no
longer loads; a cache size)."""


def _flat(node: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(node, Mapping):
        out: dict[str, Any] = {}
        for key, value in node.items():
            out.update(_flat(value, f"{prefix}{key}."))
        return out or ({prefix[:-1]: {}} if prefix else {})
    return {prefix[:-1]: list(node) if isinstance(node, tuple) else node}


def _shown(value: Any) -> str:
    return "null" if value is None else str(value).lower() if isinstance(value, bool) else str(value)


def check_resume(path: str | Path, checkpoint: Mapping[str, Any], hparams: Mapping[str, Any], epochs: int,
                 max_steps: int = -1, names: Mapping[str, str] | None = None) -> None:
    """Refuse to resume ``checkpoint`` (read from ``path``) with settings that contradict it: a
    model, budget or optimiser other than it was trained with (:data:`RESUMED_SETTINGS`), or
    ``epochs`` (``max_steps``) that it has already reached. A :class:`~tae.errors.ConfigError`
    says which; ``names`` maps a top-level hyperparameter to the config key users set
    (``{"train": "train_enhancer"}``)."""
    names = dict(names or {})

    def named(key: str) -> str:
        top, dot, rest = key.partition(".")
        return names.get(top, top) + dot + rest

    saved, now = _flat(checkpoint.get("hyper_parameters") or {}), _flat(hparams)
    if saved:
        changed = [key for key in sorted(set(saved) | set(now))
                   if any(key == p or key.startswith(p + ".") for p in RESUMED_SETTINGS)
                   and not any(key == p or key.startswith(p + ".") for p in FREE_SETTINGS)
                   and saved.get(key, "<unset>") != now.get(key, "<unset>")]
        if changed:
            shown = ", ".join(f"{named(k)}={_shown(saved.get(k, '<unset>'))} (now {_shown(now.get(k, '<unset>'))})"
                              for k in changed[:4]) + (f", ... ({len(changed)} in all)" if len(changed) > 4 else "")
            raise ConfigError(f"resume=true: {path} was trained with other settings: {shown}; resume with the "
                              "settings it was trained with, or resume=false to train anew")
    done, step = int(checkpoint["epoch"]) + 1, int(checkpoint["global_step"])
    if 0 <= epochs <= done:
        raise ConfigError(f"{named('train')}.epochs={epochs}: {path} has already trained {done} epoch(s); resume=true "
                          f"continues a run up to {named('train')}.epochs (ask for more than {done}), or resume=false "
                          "trains anew")
    if 0 < max_steps <= step:
        raise ConfigError(f"{named('train')}.steps={max_steps}: {path} has already trained {step} step(s); resume=true "
                          f"continues a run up to {named('train')}.steps (ask for more than {step}), or resume=false "
                          "trains anew")
