"""HighlightNet (Fu et al., IROS 2022): range-masked gamma with a transformer "global" branch.

Official code: ``vision4robotics/HighlightNet`` (``model.py`` class ``enhance_net_nopool``,
``lowlight_test.py`` loading ``snapshots/Epoch99.pth`` in eval mode, ``Myloss.py``,
``lowlight_train.py``). Module names follow the official ones so its checkpoints load strictly.

On the grey image ``v = mean(R, G, B)`` a 4-channel CNN predicts a range mask ``r`` (sigmoid); a
global branch (``v`` resized to 32x32 nearest, stride-2 conv + LeakyReLU + InstanceNorm, one
post-norm transformer layer over 256 tokens, a 16x16 conv, sigmoid) predicts two levels giving
``alpha = 0.1 l0 + 0.2`` and ``beta = 0.04 l1 + 0.06``. Then ``ev = clip(v)^(alpha^r) - L`` with the
soft truncation ``L = 400 (beta - v)^3`` (``1e-6`` where ``L < 1e-5``), and each channel is scaled
by ``ev / (v + 1e-6)``.

Quirk kept by default: the official code takes alpha and beta with ``.item()``, so the global
branch never receives a gradient and its released weights are still their random initialisation
(bit-identical between ``Epoch0.pth`` and ``Epoch99.pth``). ``fix_global_grad=False`` reproduces that
(``level.detach()``); ``True`` lets the gradient reach the branch.
"""

from __future__ import annotations

from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from tae.enhancers._transformer import PostNormBlock
from tae.enhancers.base import Enhancer, register
from tae.losses.zero_reference import exposure_loss, spatial_consistency_loss, total_variation_loss
from tae.nn.dce import dce_trunk, plain_dce_layers
from tae.nn.init import official_normal_init_, seeded_construction

_LOW, _HIGH = 0.000001, 0.999999  # the official clip of v before the power


class TF(PostNormBlock):
    """The official one-layer encoder: self-attention (``norm0`` is declared but unused)."""

    def __init__(self, d_model: int = 16, nhead: int = 8, dim_feedforward: int = 128, dropout: float = 0.1) -> None:
        super().__init__(d_model, nhead, dim_feedforward, dropout, attn_name="self_attn")
        self.norm0 = nn.LayerNorm(d_model)

    def forward(self, src: torch.Tensor) -> torch.Tensor:
        """``src`` is (tokens, batch, d_model)."""
        return self.block(src, src, src, residual=src)


@register("highlightnet")
class HighlightNet(Enhancer):
    """HighlightNet ``enhance_net_nopool``; ``official_outputs`` gives ``(image, r, t)``."""

    training_inputs: ClassVar[tuple[str, ...]] = ("low",)
    training_recipe: ClassVar[dict[str, Any]] = {
        "optimizer": "adam", "lr": 1e-4, "weight_decay": 1e-4, "grad_clip": 0.1,
        "batch_size": 8, "epochs": 100, "crop_size": 256, "crop": "resize",
        "init": "N(0, 0.02) conv and linear weights",
    }

    def __init__(self, fix_global_grad: bool = False, seed: int = 0) -> None:
        super().__init__()
        self.fix_global_grad = fix_global_grad
        f = 4
        with seeded_construction(seed):
            for name, layer in plain_dce_layers(1, f, 1).items():
                setattr(self, name, layer)
            self.model = nn.Sequential(nn.Conv2d(1, 16, 3, stride=2, padding=1), nn.LeakyReLU(0.2), nn.InstanceNorm2d(16, affine=True))
            self.TF = TF(16, 8)
            self.F = nn.Conv2d(16, 2, 16, padding=0)
        official_normal_init_(self, seed, ("Conv", "Linear"))

    def levels(self, v: torch.Tensor) -> torch.Tensor:
        """The global branch on the grey image ``v`` (B,1,H,W): ``level`` of shape (B, 2) in (0, 1)."""
        f = self.model(F.interpolate(v, size=(32, 32), mode="nearest"))
        b, c, h, w = f.shape
        tokens = self.TF(f.flatten(2).permute(2, 0, 1))
        return torch.sigmoid(self.F(tokens.permute(1, 2, 0).reshape(b, c, h, w))).flatten(1)

    def official_outputs(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(enhanced, A = r, t)`` as the official ``forward``; ``t`` keeps pixels with ``v + 1e-6 <= 0.04``."""
        red, green, blue = x[:, 0:1], x[:, 1:2], x[:, 2:3]
        v = (red + green + blue) / 3
        r = torch.sigmoid(dce_trunk(self, v))
        level = self.levels(v)
        if not self.fix_global_grad:
            level = level.detach()  # the official .item(): no gradient reaches the global branch
        alpha = (0.1 * level[:, 0] + 0.2).view(-1, 1, 1, 1)
        beta = (0.04 * level[:, 1] + 0.06).view(-1, 1, 1, 1)
        ev0 = torch.pow(v.clamp(_LOW, _HIGH), torch.pow(alpha, r))
        trunc = 400 * (beta - v) ** 3
        trunc = torch.where(trunc < 0.00001, torch.full_like(trunc, _LOW), trunc)
        v_eps = v + 0.000001
        enhanced = torch.cat([red / v_eps * (ev0 - trunc), green / v_eps * (ev0 - trunc), blue / v_eps * (ev0 - trunc)], 1)
        # The official mask compares v + 1e-6 (v was incremented in place before it) with 0.04.
        t = torch.where(v_eps.expand_as(enhanced) > 0.04, torch.zeros_like(enhanced), enhanced)
        return enhanced, r, t

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        return self.official_outputs(x)[0]

    def training_loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``L_spa + 20 L_exp(16, 0.6) + 200 TV(r) + 50 L_exp(16, 0)(t)`` (``lowlight_train.py``; no colour term)."""
        low = batch["low"]
        enhanced, r, t = self.official_outputs(low)
        terms = {
            "loss_spa": spatial_consistency_loss(low, enhanced),
            "loss_exp": 20 * exposure_loss(enhanced, 16, 0.6),
            "loss_tv": 200 * total_variation_loss(r),
            "loss_dna": 50 * exposure_loss(t, 16, 0.0),
        }
        terms["loss"] = sum(terms.values())
        return terms
