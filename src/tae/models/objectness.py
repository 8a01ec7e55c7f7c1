"""Target-aware guidance: the objectness head, the Gaussian soft label and L_loc (paper §2.1).

The soft label is ``exp(-((u - cx)² / (2 σx²) + (v - cy)² / (2 σy²)))`` with σx = w/2, σy = h/2,
peak 1, evaluated at pixel centres ``u = i + 0.5`` in the box's own continuous coordinates
(``tae.boxes``): 0.61 at the middle of a box edge, 0.37 at a corner. L_loc = BCE (mean over
pixels, on the logits) + Dice ``1 - (2 ΣOG + 1) / (ΣO + ΣG + 1)`` per image; images without a
valid box are masked out of both terms.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn


class ObjectnessHead(nn.Module):
    """Conv3x3(c→c)+ReLU → Conv1x1(c→1): the objectness logit Z; O = sigmoid(Z).

    ``prior`` (e.g. 0.01) initialises the last bias to ``logit(prior)``, so O starts near the
    background value everywhere (the prior-probability init of RetinaNet, Lin et al. 2017, §4.1):
    the head then spends its first steps finding the target instead of unlearning O = 0.5 on
    the ~95 % of a search crop that is background. ``None`` keeps PyTorch's default init.
    """

    def __init__(self, channels: int = 16, prior: float | None = None) -> None:
        super().__init__()
        self.layers = nn.Sequential(nn.Conv2d(channels, channels, 3, 1, 1), nn.ReLU(inplace=True), nn.Conv2d(channels, 1, 1))
        if prior is not None:
            _set_prior(self.layers[-1], prior)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return self.layers(features)


class ContextObjectnessHead(nn.Module):
    """Objectness over a wide context for shallow full-resolution features (HighlightNet's 15 px).

    F is area-pooled by ``pool``; one 3x3 conv per entry of ``dilations`` (default 1, 2, 4; ReLU)
    and a 1x1 conv give a logit at 1/``pool`` resolution (receptive field 1 + 2·Σ dilations cells,
    15·``pool`` px by default), bilinearly upsampled and added to a full-resolution 1x1 logit of F
    (sharp edges). ``prior`` as in
    ``ObjectnessHead`` (it sets the coarse logit's bias). ``normalise`` adds a one-group GroupNorm
    after each context conv. Input sides must be multiples of ``pool``.
    """

    def __init__(self, channels: int, width: int = 16, pool: int = 4, prior: float | None = None,
                 normalise: bool = False, dilations: Sequence[int] = (1, 2, 4)) -> None:
        super().__init__()
        self.pool = int(pool)
        if not dilations or any(int(d) < 1 for d in dilations):
            raise ValueError(f"objectness dilations: expected one or more integers >= 1, got {list(dilations)}")
        layers: list[nn.Module] = []
        for k, d in enumerate(int(d) for d in dilations):
            layers.append(nn.Conv2d(channels if k == 0 else width, width, 3, 1, d, dilation=d))
            # per-image (batch-independent) normalisation: the same statistics for a batch and one crop
            layers.append(nn.GroupNorm(1, width) if normalise else nn.Identity())
            layers.append(nn.ReLU(inplace=True))
        self.context = nn.Sequential(*layers, nn.Conv2d(width, 1, 1))
        self.local = nn.Conv2d(channels, 1, 1)
        nn.init.zeros_(self.local.weight)
        nn.init.zeros_(self.local.bias)
        if prior is not None:
            _set_prior(self.context[-1], prior)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        coarse = self.context(F.avg_pool2d(features, self.pool))
        up = F.interpolate(coarse, size=features.shape[-2:], mode="bilinear", align_corners=False)
        return up + self.local(features)


def _set_prior(layer: nn.Conv2d, prior: float) -> None:
    if not 0.0 < prior < 1.0:
        raise ValueError(f"objectness prior must lie in (0, 1), got {prior}")
    nn.init.constant_(layer.bias, math.log(prior / (1.0 - prior)))


def valid_boxes(boxes: torch.Tensor) -> torch.Tensor:
    """``(B,)`` bool: rows that are finite with positive width and height."""
    return torch.isfinite(boxes).all(dim=1) & (boxes[:, 2] > 0) & (boxes[:, 3] > 0)


def _pixel_centres(height: int, width: int, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    v = torch.arange(height, dtype=like.dtype, device=like.device) + 0.5
    u = torch.arange(width, dtype=like.dtype, device=like.device) + 0.5
    return u.view(1, 1, width), v.view(1, height, 1)


def soft_label(boxes: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Gaussian soft labels ``(B, 1, H, W)`` for boxes ``(B, 4)`` [x, y, w, h]; zeros for invalid rows."""
    boxes = boxes.to(torch.float32)
    ok = valid_boxes(boxes)
    safe = torch.where(ok[:, None], boxes, torch.tensor([0.0, 0.0, 1.0, 1.0], device=boxes.device))
    u, v = _pixel_centres(height, width, safe)
    cx = (safe[:, 0] + safe[:, 2] / 2).view(-1, 1, 1)
    cy = (safe[:, 1] + safe[:, 3] / 2).view(-1, 1, 1)
    sx = (safe[:, 2] / 2).view(-1, 1, 1)
    sy = (safe[:, 3] / 2).view(-1, 1, 1)
    g = torch.exp(-0.5 * (((u - cx) / sx) ** 2 + ((v - cy) / sy) ** 2))
    return (g * ok.view(-1, 1, 1).to(g.dtype)).unsqueeze(1)


def box_mask(boxes: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """``(B, 1, H, W)`` bool: pixel centres inside each box (all False for invalid rows)."""
    boxes = boxes.to(torch.float32)
    ok = valid_boxes(boxes)
    u, v = _pixel_centres(height, width, boxes)
    x0, y0 = boxes[:, 0].view(-1, 1, 1), boxes[:, 1].view(-1, 1, 1)
    x1, y1 = x0 + boxes[:, 2].view(-1, 1, 1), y0 + boxes[:, 3].view(-1, 1, 1)
    inside = (u >= x0) & (u < x1) & (v >= y0) & (v < y1)
    return (inside & ok.view(-1, 1, 1)).unsqueeze(1)


def dice_loss(prob: torch.Tensor, target: torch.Tensor, smooth: float = 1.0) -> torch.Tensor:
    """Per-image ``1 - (2 Σ p t + s) / (Σ p + Σ t + s)``, shape ``(B,)``."""
    dims = tuple(range(1, prob.ndim))
    inter = (prob * target).sum(dim=dims)
    return 1.0 - (2.0 * inter + smooth) / (prob.sum(dim=dims) + target.sum(dim=dims) + smooth)


def localisation_loss(logits: torch.Tensor, boxes: torch.Tensor) -> dict[str, torch.Tensor]:
    """L_loc = BCE + Dice over the images with a valid box; zero (with grad) when there are none.

    Returns ``{"loss_loc", "loss_bce", "loss_dice"}``.
    """
    ok = valid_boxes(boxes)
    if not bool(ok.any()):
        zero = logits.sum() * 0.0
        return {"loss_loc": zero, "loss_bce": zero, "loss_dice": zero}
    z = logits[ok]
    target = soft_label(boxes[ok], logits.shape[-2], logits.shape[-1])
    bce = F.binary_cross_entropy_with_logits(z, target)
    dice = dice_loss(torch.sigmoid(z), target).mean()
    return {"loss_loc": bce + dice, "loss_bce": bce, "loss_dice": dice}
