"""Seeded initial weights: the ``weights_init`` of the vision4robotics training scripts."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch
from torch import nn


def official_normal_init_(module: nn.Module, seed: int, class_name_parts: tuple[str, ...]) -> None:
    """Draw ``N(0, 0.02)`` weights for every submodule whose class name contains one of the parts.

    The official ``weights_init`` matches on ``classname.find(...)``, so e.g. ``"Linear"`` also
    catches ``MultiheadAttention.out_proj`` (``NonDynamicallyQuantizableLinear``); biases keep
    their PyTorch defaults.
    """
    generator = torch.Generator().manual_seed(seed)
    for sub in module.modules():
        name = type(sub).__name__
        if any(part in name for part in class_name_parts) and isinstance(getattr(sub, "weight", None), torch.Tensor):
            with torch.no_grad():
                sub.weight.copy_(torch.randn(sub.weight.shape, generator=generator) * 0.02)


@contextmanager
def seeded_construction(seed: int) -> Iterator[None]:
    """Build modules under ``torch.manual_seed(seed)`` without touching the caller's RNG state."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield
