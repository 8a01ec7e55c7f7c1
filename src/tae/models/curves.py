"""The three per-channel curves of TAE and their fusion (paper §2.2), computed in fp32.

* Gamma ``(I + eps) ** gamma_c`` with ``gamma_c = alpha_c ** M_c`` ∈ [alpha_c, 1]: M = 0 is the
  identity (up to eps), M = 1 the strongest brightening;
* Log ``log(1 + k I) / log(1 + k)`` (k = 10): global brightening, steep in the dark;
* Sigmoid ``1 / (1 + exp(-k (I - c)))`` (k = 10, c = 0.5): contrast; it darkens I < 0.5 and maps
  [0, 1] to [0.0067, 0.9933] (the paper's raw form, not renormalised).
"""

from __future__ import annotations

import math

import torch
from torch import nn


class AlphaParameter(nn.Module):
    """Learnable per-channel gamma base ``alpha = lo + (hi - lo) * sigmoid(logit)`` ∈ (lo, hi).

    The sigmoid keeps alpha inside the range with unconstrained optimisation; ``logit`` must be
    excluded from weight decay (decay would pull alpha toward the middle of the range).
    """

    def __init__(self, init: float = 0.25, low: float = 0.05, high: float = 0.95, channels: int = 3) -> None:
        super().__init__()
        if not low < init < high:
            raise ValueError(f"alpha init {init} must lie strictly inside ({low}, {high})")
        self.low, self.high = float(low), float(high)
        p = (init - low) / (high - low)
        self.logit = nn.Parameter(torch.full((channels,), math.log(p / (1 - p))))

    def forward(self) -> torch.Tensor:
        return self.low + (self.high - self.low) * torch.sigmoid(self.logit)


def gamma_exponent(alpha: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``gamma_c = alpha_c ** M_c`` = ``exp(M_c log alpha_c)``; alpha ``(3,)``, mask ``(B, 3, H, W)``."""
    return torch.exp(mask * torch.log(alpha).view(1, -1, 1, 1))


def gamma_curve(x: torch.Tensor, gamma: torch.Tensor, eps: float = 1e-3) -> torch.Tensor:
    """``(x + eps) ** gamma`` (as ``exp(gamma log(x + eps))``)."""
    return torch.exp(gamma * torch.log(x + eps))


def log_curve(x: torch.Tensor, k: float = 10.0) -> torch.Tensor:
    """``log(1 + k x) / log(1 + k)``."""
    return torch.log1p(k * x) / math.log1p(k)


def sigmoid_curve(x: torch.Tensor, k: float = 10.0, centre: float = 0.5) -> torch.Tensor:
    """``1 / (1 + exp(-k (x - centre)))``."""
    return torch.sigmoid(k * (x - centre))


def fuse_curves(curves: list[torch.Tensor], weights: torch.Tensor) -> torch.Tensor:
    """``sum_k w[:, c, k] * C_k`` for curves ``(B, 3, H, W)`` and weights ``(B, 3, K)``.

    Both evaluations give the same bits (the sum runs over k in order either way). Where a
    gradient is recorded, the stacked product keeps the summation order of the weights' gradient
    that trained the pipeline's checkpoints; without one, the running sum skips the interleaved
    (B, 3, H, W, K) copy, ~25x faster at 256².
    """
    if torch.is_grad_enabled() and (weights.requires_grad or any(c.requires_grad for c in curves)):
        stacked = torch.stack(curves, dim=-1)  # (B, 3, H, W, K)
        return (stacked * weights[:, :, None, None, :]).sum(dim=-1)
    fused = curves[0] * weights[:, :, 0, None, None]
    for k in range(1, len(curves)):
        fused = fused + curves[k] * weights[:, :, k, None, None]
    return fused
