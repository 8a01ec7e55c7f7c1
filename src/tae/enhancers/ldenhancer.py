"""LDEnhancer (vision4robotics, 2024): light-distribution suppression for night UAV tracking.

Official code: ``vision4robotics/LDEnhancer`` (``LDEnhancer/model/{model,UNet,CrossAttention}.py``
class ``enhancer``, ``lowlight_test.py``, ``Myloss.py``, ``lowlight_train.py``, ``dataloader.py``, and
the tracking harness ``SOT_test/enhancer/enhancer_builder.py``, which runs the model in eval mode on
crops reflect-padded to a multiple of 8 and clamps). Module names follow the official ones so
``ckpt/model.pth`` (= ``snapshots/Epoch66.pth``) loads strictly.

Four stride-2 conv+BN+ReLU layers take the image to H/16 x W/16 with 8 channels; a 1x1 conv splits
it into a light part and a content part (``down - light``); the light part is upsampled to a 3-channel
light map; the content attends to the light (one post-norm cross-attention layer, 8 heads, learned
row/column embeddings) and is upsampled; two Zero-DCE-like nets give 4 curve maps each, and the image
gets 4 quadratic curves with ``alpha_k = e_k - s_k``.

Size rules: H and W must be multiples of 16 (``pad_multiple=16``, reflect, the default). The
harness's ``pad_multiple=8`` is accepted to reproduce it; sizes it leaves off a multiple of 16 raise
instead of mis-broadcasting. The embedding tables hold 500 positions, so ``H/16`` and ``W/16`` must be
at most 500 (sides up to 8000 px after padding); larger inputs raise a clear error.
"""

from __future__ import annotations

from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from tae.enhancers._transformer import PostNormBlock
from tae.enhancers.base import Enhancer, register
from tae.losses.zero_reference import (
    colour_constancy_loss,
    smooth_l1_exposure_loss,
    spatial_consistency_loss,
    total_variation_loss,
)
from tae.nn.init import seeded_construction

_STRIDE = 16
_POSITIONS = 500


def _stage(conv: nn.Module, channels: int) -> nn.Sequential:
    return nn.Sequential(conv, nn.BatchNorm2d(channels), nn.ReLU())


class DownSampleLayer(nn.Module):
    def __init__(self, cin: int, cout: int) -> None:
        super().__init__()
        self.conv = _stage(nn.Conv2d(cin, cout, kernel_size=2, stride=2), cout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)


class UpSampleLayer(nn.Module):
    def __init__(self, cin: int, cout: int) -> None:
        super().__init__()
        self.upsample = _stage(nn.ConvTranspose2d(cin, cout, kernel_size=2, stride=2), cout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.upsample(x)


class DownSampleNet(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.d1, self.d2, self.d3, self.d4 = DownSampleLayer(3, 4), DownSampleLayer(4, 4), DownSampleLayer(4, 8), DownSampleLayer(8, 8)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.d4(self.d3(self.d2(self.d1(x))))


class UpSampleNet(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.u1, self.u2, self.u3, self.u4 = UpSampleLayer(8, 8), UpSampleLayer(8, 4), UpSampleLayer(4, 4), UpSampleLayer(4, 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.u4(self.u3(self.u2(self.u1(x))))


class Attention(PostNormBlock):
    """Cross-attention: query ``tgt + pos_q``, key ``memory + pos_k``, value ``memory``."""

    def __init__(self, d_model: int = 8, nhead: int = 8, dim_feedforward: int = 64, dropout: float = 0.3) -> None:
        super().__init__(d_model, nhead, dim_feedforward, dropout, attn_name="multihead_attn")

    def forward(self, tgt: torch.Tensor, memory: torch.Tensor, pos_q: torch.Tensor, pos_k: torch.Tensor) -> torch.Tensor:
        return self.block(tgt + pos_q, memory + pos_k, memory, residual=tgt)


class CrossAttention(nn.Module):
    """Content tokens attend to light tokens on the H/16 x W/16 grid, with learned positions."""

    def __init__(self, channel: int = 8) -> None:
        super().__init__()
        self.layer = Attention(channel, 8)
        self.row_embed = nn.Embedding(_POSITIONS, channel // 2)
        self.col_embed = nn.Embedding(_POSITIONS, channel // 2)

    def pos_embedding(self, x: torch.Tensor) -> torch.Tensor:
        """(H*W, B, C) positions: ``cat(col_embed[x], row_embed[y])`` in row-major order."""
        b, _, h, w = x.shape
        cols = self.col_embed(torch.arange(w, device=x.device))
        rows = self.row_embed(torch.arange(h, device=x.device))
        pos = torch.cat([cols.unsqueeze(0).expand(h, w, -1), rows.unsqueeze(1).expand(h, w, -1)], dim=-1)
        return pos.reshape(h * w, 1, -1).expand(h * w, b, -1)

    def forward(self, search: torch.Tensor, template: torch.Tensor) -> torch.Tensor:
        b, c, h, w = search.shape
        out = self.layer(search.flatten(2).permute(2, 0, 1), template.flatten(2).permute(2, 0, 1),
                         self.pos_embedding(search), self.pos_embedding(template))
        return out.permute(1, 2, 0).reshape(b, c, h, w)


class EstimateNet(nn.Module):
    """A 5-layer, 16-channel Zero-DCE-like net giving 4 three-channel curve maps (tanh)."""

    def __init__(self, number_f: int = 16) -> None:
        super().__init__()
        self.e_conv1 = nn.Conv2d(3, number_f, 3, 1, 1)
        self.e_conv2 = nn.Conv2d(number_f, number_f, 3, 1, 1)
        self.e_conv3 = nn.Conv2d(number_f, number_f, 3, 1, 1)
        self.e_conv4 = nn.Conv2d(number_f * 2, number_f, 3, 1, 1)
        self.e_conv5 = nn.Conv2d(number_f * 2, 12, 3, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x1 = F.relu(self.e_conv1(x))
        x2 = F.relu(self.e_conv2(x1))
        x3 = F.relu(self.e_conv3(x2))
        x4 = F.relu(self.e_conv4(torch.cat([x2, x3], 1)))
        return torch.tanh(self.e_conv5(torch.cat([x1, x4], 1)))


@register("ldenhancer")
class LDEnhancer(Enhancer):
    """LDEnhancer ``enhancer``; ``official_outputs`` gives ``(image, light_up_x, A)``.

    Training batch keys: ``low`` (the NAT night image), ``light`` (its 3-channel light-distribution
    map, the official NAT_G, target of the SmoothL1 on ``light_up_x``) and ``high`` (the official
    NAT_J reference image, against which the spatial-consistency term is taken).
    """

    training_inputs: ClassVar[tuple[str, ...]] = ("low", "light", "high")
    training_recipe: ClassVar[dict[str, Any]] = {
        "optimizer": "adamw", "lr": 1e-6, "weight_decay": 1e-4, "grad_clip": 0.1,
        "batch_size": 4, "epochs": 100, "crop_size": 256, "crop": "random",
        "lr_note": "lowlight_train.py default 1e-6 (its comment says 1e-4); README: best weight epoch 66",
    }

    def __init__(self, pad_multiple: int = _STRIDE, seed: int = 0) -> None:
        super().__init__()
        if pad_multiple < 1:
            raise ValueError(f"ldenhancer: pad_multiple must be >= 1, got {pad_multiple}")
        self.pad_multiple = pad_multiple
        # The official training uses PyTorch's default initialisation; seed it explicitly.
        with seeded_construction(seed):
            self.downsamplenet = DownSampleNet()
            self.upsamplenet_light = UpSampleNet()
            self.upsamplenet_content = UpSampleNet()
            self.CrossAttention = CrossAttention()
            self.decompose = nn.Conv2d(8, 8, 1, 1, 0)
            self.light_estimation = EstimateNet()
            self.content_estimation = EstimateNet()

    def _check_size(self, x: torch.Tensor) -> None:
        h, w = x.shape[-2:]
        if h % _STRIDE or w % _STRIDE:
            raise ValueError(
                f"ldenhancer: the network needs H and W divisible by {_STRIDE}, got {h}x{w} after padding to "
                f"a multiple of {self.pad_multiple}; use pad_multiple=16"
            )
        if h // _STRIDE > _POSITIONS or w // _STRIDE > _POSITIONS:
            raise ValueError(
                f"ldenhancer: input {h}x{w} exceeds the positional tables ({_POSITIONS} positions, i.e. at most "
                f"{_POSITIONS * _STRIDE} px per side); downscale or tile the image"
            )

    def official_outputs(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(enhanced, light_up_x, A = cat(e_k - s_k))`` as the official ``forward``."""
        self._check_size(x)
        down = self.downsamplenet(x)
        light_down = self.decompose(down)
        light_up = self.upsamplenet_light(light_down)
        content_up = self.upsamplenet_content(self.CrossAttention(down - light_down, light_down))
        alpha = self.content_estimation(content_up) - self.light_estimation(light_up)
        for k in range(4):
            a = alpha[:, 3 * k : 3 * k + 3]
            x = x + a * (torch.pow(x, 2) - x)
        return x, light_up, alpha

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        return self.official_outputs(x)[0]

    def training_loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``10 L_exp_k + 10 L_spa(enh, high) + SmoothL1(light_up, light) + 5 L_color + 1000 TV(A)``."""
        enhanced, light_up, alpha = self.official_outputs(batch["low"])
        terms = {
            "loss_ie": 10 * smooth_l1_exposure_loss(enhanced, 16, 0.6, 1.5),
            "loss_spa": 10 * spatial_consistency_loss(batch["high"], enhanced),
            "loss_light": F.smooth_l1_loss(light_up, batch["light"]),
            "loss_col": 5 * colour_constancy_loss(enhanced),
            "loss_tv": 1000 * total_variation_loss(alpha),
        }
        terms["loss"] = sum(terms.values())
        return terms
