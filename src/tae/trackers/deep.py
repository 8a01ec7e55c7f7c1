"""Deep trackers: their network, its checkpoint, the device, and the crop hook they share.

A ported tracker subclasses ``DeepTracker`` and defines

* ``build_network()``: an ``nn.Module`` whose state-dict keys are the official ones, so the
  authors' released checkpoint loads with ``strict=True``;
* ``checkpoint``: a ``Checkpoint`` saying which file the port needs and where it is published
  (the message of a missing or unset ``weights`` names both);
* ``_init`` / ``_update``: the official tracker's init/track around the network, building
  each crop as a uint8 array and passing it through ``network_crop`` (which applies the crop
  hook of ``tae.trackers.base``).

``architecture`` (a class attribute) names the network's size options with the official values;
``Tracker(weights=path, options_from_checkpoint=True)`` takes them from a ``tae train-tracker``
checkpoint (its ``hyper_parameters.network``), so a pipeline names only the file; a checkpoint
without them (the authors' release) is the official architecture. Explicit options win.

``Tracker(weights=path, device=...)`` reads the file with ``torch.load(weights_only=True)``,
unwraps ``net`` / ``model`` / ``state_dict`` containers and ``module.`` prefixes, and loads it
strictly: a missing, foreign or truncated file gives one line naming the file and the
missing/unexpected keys. ``network=`` injects a ready module instead (parity replays, tests,
benchmarks); it is moved to ``device`` when it is an ``nn.Module``.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
import torch
from torch import nn

from tae.nn.checkpoints import CheckpointError, load_checkpoint_file, load_state_strict, read_checkpoint
from tae.trackers.base import TRACKERS, Hook, Tracker

ColourOrder = Literal["rgb", "bgr"]


@dataclass(frozen=True)
class Checkpoint:
    """The released checkpoint a port loads: file name, where it is published, size, SHA-256."""

    file: str
    published: str
    size: str | None = None
    sha256: str | None = None

    def describe(self) -> str:
        extra = ", ".join(v for v in (self.size, f"SHA-256 {self.sha256}" if self.sha256 else None) if v)
        return f"{self.file} ({extra}), published at {self.published}" if extra else \
            f"{self.file}, published at {self.published}"


def resolve_device(device: str) -> torch.device:
    """``torch.device(device)``, refusing CUDA devices this machine does not have."""
    dev = torch.device(device)
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise ValueError(f"device {device!r} requested but CUDA is not available here (use device=cpu)")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise ValueError(f"device {device!r} requested but only {torch.cuda.device_count()} CUDA device(s) exist")
    return dev


def load_tracker_weights(network: nn.Module, weights: str | Path, name: str, checkpoint: Checkpoint) -> None:
    """Load ``weights`` into ``network`` strictly; one-line ``CheckpointError`` on any mismatch."""
    path = Path(weights).expanduser()
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint file does not exist (tracker {name!r} needs "
                              f"{checkpoint.describe()})")
    load_state_strict(network, read_checkpoint(path), path, kind=f"the {name} tracker's network (from {checkpoint.file})")


def checkpoint_architecture(weights: str | Path, name: str) -> dict[str, Any]:
    """The network options a ``tae train-tracker`` checkpoint was trained with (``{}`` for a file
    without them, such as the authors' release)."""
    obj = load_checkpoint_file(Path(weights).expanduser())
    hparams = obj.get("hyper_parameters") if isinstance(obj, dict) else None
    if not isinstance(hparams, dict) or "network" not in hparams:
        return {}
    if hparams.get("tracker", name) != name:
        raise CheckpointError(f"{weights}: was trained for tracker {hparams.get('tracker')!r}, not {name!r}")
    return dict(hparams["network"])


class DeepTracker(Tracker):
    """A tracker around a neural network, with the ``"crops"`` enhancer hook."""

    enhancer_hooks: ClassVar[tuple[Hook, ...]] = ("frame", "crops")
    checkpoint: ClassVar[Checkpoint]
    network_order: ClassVar[ColourOrder] = "bgr"
    """Colour order of the crops fed to the network (what ``enhance_crop`` is told)."""
    architecture: ClassVar[dict[str, Any]] = {}
    """The network's size options and their official values (``build_network`` reads ``self.architecture``)."""

    def __init__(self, weights: str | Path | None = None, device: str = "cpu", network: Any = None,
                 options_from_checkpoint: bool = False, **architecture: Any) -> None:
        super().__init__()
        known = type(self).architecture
        unknown = sorted(set(architecture) - set(known))
        if unknown:
            raise TypeError(f"tracker {self.name!r}: unknown network option(s) {', '.join(unknown)}"
                            + (f"; it takes {', '.join(sorted(known))}" if known else ""))
        chosen = dict(known)
        if options_from_checkpoint and network is None and weights is not None and str(weights) not in ("", "???"):
            path = Path(weights).expanduser()
            if path.is_file():  # a missing file gets the error of the load below
                chosen.update(checkpoint_architecture(path, self.name))
        chosen.update({k: v for k, v in architecture.items() if v is not None})
        self.architecture = chosen
        self.device = resolve_device(str(device))
        if network is None:
            if weights is None or str(weights) in ("", "???"):
                raise CheckpointError(f"tracker {self.name!r}: tracker.weights is not set; it needs "
                                      f"{self.checkpoint.describe()}")
            network = self.build_network()
            load_tracker_weights(network, weights, self.name, self.checkpoint)
        if isinstance(network, nn.Module):
            network = network.to(self.device).eval()
        self.net = network
        self.weights = None if weights is None else str(weights)

    @classmethod
    @abstractmethod
    def build_network(cls) -> nn.Module:
        """The network with the official module layout and freshly initialised weights."""

    def network_crop(self, patch: np.ndarray, box: np.ndarray | None = None) -> torch.Tensor:
        """uint8 ``(H, W, 3)`` crop in ``network_order`` → float ``(1, 3, H, W)`` 0–255 on the
        device, through the crop hook (enhanced there when an enhancer sits at ``"crops"``)."""
        x = torch.from_numpy(patch.transpose(2, 0, 1)[np.newaxis].astype(np.float32)).to(self.device)
        return self.enhance_crop(x, box, self.network_order)


def deep_trackers() -> dict[str, type[DeepTracker]]:
    """Every registered ``DeepTracker``, by name (what ``benchmarks/deep_tracker_speed.py`` runs)."""
    from tae.trackers import discover

    discover()
    return {name: cls for name, cls in sorted(TRACKERS.items()) if issubclass(cls, DeepTracker)}


def param_count(network: nn.Module) -> int:
    """Unique parameters of ``network`` (tied ones counted once, unused ones included)."""
    return sum(p.numel() for p in network.parameters())
