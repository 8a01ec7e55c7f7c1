"""Building blocks shared by several enhancer ports (not an enhancer module itself)."""

from __future__ import annotations

import torch
from torch import nn


class ChannelLayerNorm(nn.Module):
    """LayerNorm over the channels of a ``(B, C, H, W)`` map: biased variance, ``eps`` inside the sqrt.

    Same numerics as HVI-CIDNet's channels-first ``LayerNorm`` and DarkIR's ``LayerNorm2d``
    (whose custom autograd function computes the same gradient); keys ``weight`` and ``bias``.
    """

    def __init__(self, channels: int, eps: float = 1e-6) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.ones(channels))
        self.bias = nn.Parameter(torch.zeros(channels))
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mu = x.mean(1, keepdim=True)
        var = (x - mu).pow(2).mean(1, keepdim=True)
        x = (x - mu) / torch.sqrt(var + self.eps)
        return self.weight[:, None, None] * x + self.bias[:, None, None]
