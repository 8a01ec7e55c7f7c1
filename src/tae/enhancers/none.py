"""``none``: the identity enhancer, the "no enhancement" row of every table."""

from __future__ import annotations

import torch

from tae.enhancers.base import Enhancer, register


@register("none")
class NoEnhancer(Enhancer):
    """Returns its input unchanged (nothing to train, no weights)."""

    trainable = False

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        return x
