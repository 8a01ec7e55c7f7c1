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
from tae.nn.checkpoints import CheckpointError, load_checkpoint_file

LIGHTNING_KEYS = ("state_dict", "epoch", "global_step")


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
        with replacing(path, durable=True) as tmp:
            torch.save(checkpoint, tmp)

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
