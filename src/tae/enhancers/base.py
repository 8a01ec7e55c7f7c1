"""The ``Enhancer`` interface, the registry, and building an enhancer from its name and weights."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from tae.nn.checkpoints import (
    CheckpointError,
    load_checkpoint_file,
    load_state_strict,
    read_checkpoint,
)
from tae.registry import registrar

ENHANCERS: dict[str, type[Enhancer]] = {}
register = registrar(ENHANCERS, "enhancer")
"""Class decorator ``@register(name)`` registering an enhancer for ``load_enhancer``."""


class Enhancer(nn.Module):
    """A low-light enhancer: ``float32 (B, 3, H, W)`` RGB in [0, 1] → same shape, clamped to [0, 1].

    Subclasses implement ``enhance`` on an input already padded to ``pad_multiple`` (with
    ``pad_mode``); ``forward`` pads, calls it, crops back and clamps, so any H and W work.
    """

    name: ClassVar[str] = "enhancer"
    pad_multiple: ClassVar[int] = 1
    pad_mode: ClassVar[str] = "reflect"
    trainable: ClassVar[bool] = True
    max_pixels: ClassVar[int | None] = None
    """Largest H*W the method is meant to run on in one piece (e.g. global attention whose memory
    grows with the square of the pixel count); ``None`` = no limit. Benchmarks skip larger sizes."""
    training_inputs: ClassVar[tuple[str, ...]] = ("low",)
    """Batch keys the training loss needs: ``low`` (B,3,H,W night input in [0,1]), ``box`` (B,4
    target box in crop pixels, NaN rows where none), ``high`` (paired normal-light image), ``low2``
    (a second independent low-light shot of the same scene), ``light`` (light-distribution map)."""
    training_recipe: ClassVar[dict[str, Any]] = {}
    """The published optimiser settings: ``optimizer`` (adam | adamw | sgd), ``lr``, ``weight_decay``,
    ``grad_clip``, ``batch_size``, ``epochs`` (or ``steps``), ``crop_size`` (and optimiser or
    method-specific keys such as ``betas``, ``eps``, ``momentum``, ``lr_decay``, ``loss_weights``)."""

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        """The method itself on a padded batch; returns the enhanced image (unclamped is fine)."""
        raise NotImplementedError

    def training_loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The method's published objective on a batch: ``{"loss": total, "<term>": value, ...}``."""
        raise NotImplementedError(f"enhancer {self.name!r} is not trainable")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.ndim != 4 or x.shape[1] != 3:
            raise ValueError(f"{self.name}: expected a (B, 3, H, W) RGB batch, got shape {tuple(x.shape)}")
        h, w = x.shape[-2:]
        padded = pad_to_multiple(x, self.pad_multiple, self.pad_mode)
        out = self.enhance(padded)[..., :h, :w]
        return out.clamp(0.0, 1.0)

    @property
    def param_count(self) -> int:
        """Number of unique parameters."""
        return sum(p.numel() for p in self.parameters())


def pad_to_multiple(x: torch.Tensor, multiple: int, mode: str = "reflect") -> torch.Tensor:
    """Pad the bottom and right of ``x`` so H and W are multiples of ``multiple``.

    Reflect padding needs the pad to be smaller than the side; larger pads fall back to
    ``replicate`` for the excess (tiny inputs only).
    """
    if multiple <= 1:
        return x
    h, w = x.shape[-2:]
    ph, pw = (-h) % multiple, (-w) % multiple
    if ph == 0 and pw == 0:
        return x
    if mode == "reflect" and (ph >= h or pw >= w):
        mode = "replicate"
    if mode == "zeros":
        return F.pad(x, (0, pw, 0, ph), mode="constant", value=0.0)
    return F.pad(x, (0, pw, 0, ph), mode=mode)


def checkpoint_options(path: str | Path, name: str) -> dict[str, Any]:
    """The enhancer options a ``tae train`` / ``tae train-enhancer`` checkpoint was trained with."""
    obj = load_checkpoint_file(path)
    model = (obj.get("hyper_parameters") or {}).get("model") if isinstance(obj, Mapping) else None
    if not isinstance(model, Mapping):
        raise CheckpointError(f"{path}: holds no training options (hyper_parameters.model); it is not a checkpoint "
                              "written by `tae train` or `tae train-enhancer`, so give the options explicitly")
    if model.get("name", name) != name:
        raise CheckpointError(f"{path}: was trained for enhancer {model.get('name')!r}, not {name!r}")
    return {k: v for k, v in model.items() if k not in ("_target_", "name", "weights", "options_from_checkpoint")}


def load_enhancer(
    name: str, weights: str | Path | None = None, options_from_checkpoint: bool = False, **options: Any
) -> Enhancer:
    """Build the registered enhancer ``name`` with ``options``; load ``weights`` strictly if given.

    With ``options_from_checkpoint`` a checkpoint of ours also supplies the options it was
    trained with (explicit ``options`` still win), so a pipeline names only the file.
    """
    from tae.enhancers import discover

    discover()
    if name not in ENHANCERS:
        raise KeyError(f"unknown enhancer {name!r}; registered: {', '.join(sorted(ENHANCERS))}")
    if options_from_checkpoint and weights is not None:
        options = {**checkpoint_options(weights, name), **options}
    enhancer = ENHANCERS[name](**options)
    if weights is not None:
        state = read_checkpoint(weights)
        loader = getattr(enhancer, "load_official_state", None)
        if loader is not None:
            loader(state, weights)
        else:
            load_state_strict(enhancer, state, weights)
    return enhancer.eval()
