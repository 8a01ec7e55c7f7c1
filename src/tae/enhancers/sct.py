"""SCT, the spatial-channel transformer enhancer of "Tracker Meets Night" (Ye et al., RA-L 2022).

Reimplemented from ``vision4robotics/SCT`` @ 88956a5 (``SCT/SCT_model.py``, ``lowlight_train.py``,
``Myloss.py``); module names follow the official ones so ``model_latest.pth`` (a plain state dict
with BatchNorm running statistics and the ``relative_position_index`` buffers) loads strictly.
Built as the official ``SCT(img_size=128, embed_dim=32, win_size=4, token_mlp='resffn')``
(7,913,774 parameters).

* Fixed internal resolution: the input is **always** resized to 112x112 (bilinear,
  ``align_corners=False``) and reflect-padded by 8 to 128x128 (the official size guards compare a
  ``torch.Size`` with a list, which is never equal); the 6-channel tanh parameter map is cropped
  ``[8:120, 8:120]`` and resized back to the input size. Any input size works, no padding.
* U-Net: ConvBlocks (two 3x3 convs + LeakyReLU 0.01) and 4x4 stride-2 conv "pools" down to 8x8x256;
  bottleneck = a spatial LeWin block (64 tokens of dim 256, 4x4 windows, 4 heads, Swin relative
  position bias) then a channel LeWin block on the transposed features (256 tokens of dim 64 seen
  as a 16x16 map), each with the LeFF-style ``Resblock`` MLP (linear, 1x1 conv+BN+GELU, depthwise
  3x3+BN, GELU, residual, linear); ``output_proj`` 3x3 conv; transposed-conv decoder with skips;
  ``conv10`` 3x3 + tanh.
* Enhancement at full resolution: 8 times ``x = x + x_n; x = x + x_r (x^2 - x)``; no internal clamp
  (the output is clamped by ``Enhancer.forward``, as ``save_image`` does).
* Stochastic depth as in the official construction: ``drop_path_rate=0.1`` spread over the two
  blocks gives 0 and 0.1 (active in training mode only).

Training (``lowlight_train.py``): LOL pairs, 256 crops, batch 32, 100 epochs, AdamW lr 8e-4,
weight decay 0.02, 5 warm-up epochs then cosine to 1e-6. Loss = sum over layer3, layer4, layer5 of
the MSE between pysot AlexNet features of ``clamp(out, 0, 1)`` and the target (RGB in [0,1], the
AlexNet's BatchNorms in batch-statistics mode since the loss module is never put in eval mode).
``alexnet-bn.pth`` is not obtainable, so the AlexNet has frozen seeded random weights unless
``perceptual_weights`` points to that file (see ``tae.losses.perceptual``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from tae.enhancers.base import Enhancer, register
from tae.losses.perceptual import AlexNetBN, FeatureTaps

_CURVE_ITERATIONS = 8


class ConvBlock(nn.Module):
    """Two 3x3 convs with LeakyReLU(0.01) (keys ``block.0``, ``block.2``)."""

    def __init__(self, in_ch: int, out_ch: int) -> None:
        super().__init__()
        self.block = nn.Sequential(
            nn.Conv2d(in_ch, out_ch, 3, padding=1),
            nn.LeakyReLU(),
            nn.Conv2d(out_ch, out_ch, 3, padding=1),
            nn.LeakyReLU(),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.block(x)


class LinearProjection(nn.Module):
    """Query and key/value projections (``to_q``, ``to_kv``) split into heads."""

    def __init__(self, dim: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.to_q = nn.Linear(dim, dim)
        self.to_kv = nn.Linear(dim, dim * 2)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        b, n, c = x.shape
        q = self.to_q(x).reshape(b, n, self.heads, c // self.heads).permute(0, 2, 1, 3)
        kv = self.to_kv(x).reshape(b, n, 2, self.heads, c // self.heads).permute(2, 0, 3, 1, 4)
        return q, kv[0], kv[1]


def _relative_position_index(win: int) -> torch.Tensor:
    """Swin's pairwise relative position index of a ``win x win`` window, ``(win^2, win^2)`` int64."""
    coords = torch.stack(torch.meshgrid(torch.arange(win), torch.arange(win), indexing="ij")).flatten(1)
    rel = (coords[:, :, None] - coords[:, None, :]).permute(1, 2, 0).contiguous()
    rel[:, :, 0] += win - 1
    rel[:, :, 1] += win - 1
    rel[:, :, 0] *= 2 * win - 1
    return rel.sum(-1)


class WindowAttention(nn.Module):
    """Window multi-head self-attention with a learned relative position bias table."""

    def __init__(self, dim: int, win: int, num_heads: int) -> None:
        super().__init__()
        self.win = win
        self.num_heads = num_heads
        self.scale = (dim // num_heads) ** -0.5
        self.relative_position_bias_table = nn.Parameter(torch.zeros((2 * win - 1) ** 2, num_heads))
        self.register_buffer("relative_position_index", _relative_position_index(win))
        self.qkv = LinearProjection(dim, num_heads)
        self.proj = nn.Linear(dim, dim)
        nn.init.trunc_normal_(self.relative_position_bias_table, std=0.02)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, c = x.shape
        q, k, v = self.qkv(x)
        attn = (q * self.scale) @ k.transpose(-2, -1)
        area = self.win * self.win
        bias = self.relative_position_bias_table[self.relative_position_index.view(-1)].view(area, area, -1)
        attn = (attn + bias.permute(2, 0, 1).unsqueeze(0)).softmax(dim=-1)
        return self.proj((attn @ v).transpose(1, 2).reshape(b, n, c))


class _ConvBN(nn.Module):
    """``conv`` = Sequential(conv (no bias), BatchNorm[, GELU]) (official ``_ConvBNReLU``/``_DWConv``)."""

    def __init__(self, channels: int, kernel: int, depthwise: bool, act: bool) -> None:
        super().__init__()
        layers: list[nn.Module] = [
            nn.Conv2d(channels, channels, kernel, padding=kernel // 2, groups=channels if depthwise else 1, bias=False),
            nn.BatchNorm2d(channels),
        ]
        if act:
            layers.append(nn.GELU())
        self.conv = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)


class Resblock(nn.Module):
    """The 'resffn' token MLP: linear + GELU, ``x + GELU(BN(dw3x3(GELU(BN(1x1(x))))))``, linear."""

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.linear1 = nn.Sequential(nn.Linear(dim, hidden), nn.GELU())
        self.linear2 = nn.Sequential(nn.Linear(hidden, dim))
        self.block = nn.Sequential(_ConvBN(hidden, 1, False, True), _ConvBN(hidden, 3, True, False), nn.GELU())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, _ = x.shape
        side = int(n**0.5)
        x = self.linear1(x)
        x = x.transpose(1, 2).reshape(b, -1, side, side)  # 'b (h w) c -> b c h w'
        x = x + self.block(x)
        return self.linear2(x.flatten(2).transpose(1, 2))  # 'b c h w -> b (h w) c'


def _drop_path(x: torch.Tensor, prob: float, training: bool) -> torch.Tensor:
    """Per-sample stochastic depth (the official timm-style ``drop_path``; global RNG)."""
    if prob == 0.0 or not training:
        return x
    keep = 1 - prob
    mask = (keep + torch.rand((x.shape[0],) + (1,) * (x.ndim - 1), dtype=x.dtype, device=x.device)).floor_()
    return x.div(keep) * mask


class LeWinTransformerBlock(nn.Module):
    """Pre-norm window attention + Resblock MLP with residuals (no shift: depth 1)."""

    def __init__(self, dim: int, resolution: int, num_heads: int, win: int, mlp_ratio: float, drop_path: float) -> None:
        super().__init__()
        self.win = min(win, resolution)
        self.norm1 = nn.LayerNorm(dim)
        self.attn = WindowAttention(dim, self.win, num_heads)
        self.norm2 = nn.LayerNorm(dim)
        self.mlp = Resblock(dim, int(dim * mlp_ratio))
        self.drop_path = drop_path

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, c = x.shape
        side, win = int(n**0.5), self.win
        grid = side // win
        y = self.norm1(x).view(b, grid, win, grid, win, c)
        windows = y.permute(0, 1, 3, 2, 4, 5).reshape(-1, win * win, c)
        y = self.attn(windows).view(b, grid, grid, win, win, c).permute(0, 1, 3, 2, 4, 5).reshape(b, n, c)
        x = x + _drop_path(y, self.drop_path, self.training)
        return x + _drop_path(self.mlp(self.norm2(x)), self.drop_path, self.training)


class BasicSCT(nn.Module):
    """A stage of LeWin blocks (keys ``blocks.<i>.*``)."""

    def __init__(self, blocks: list[LeWinTransformerBlock]) -> None:
        super().__init__()
        self.blocks = nn.ModuleList(blocks)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for block in self.blocks:
            x = block(x)
        return x


class OutputProj(nn.Module):
    """``(B, C, L)`` tokens viewed as a square map, then a 3x3 conv (key ``proj.0``)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.proj = nn.Sequential(nn.Conv2d(channels, channels, 3, padding=1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, n = x.shape
        side = int(n**0.5)
        return self.proj(x.reshape(b, c, side, side))


@register("sct")
class SCT(Enhancer):
    """SCT: curve parameters estimated at a fixed 128x128 resolution, applied at full resolution."""

    training_inputs: ClassVar[tuple[str, ...]] = ("low", "high")
    training_recipe: ClassVar[dict[str, Any]] = {
        "optimizer": "adamw",
        "lr": 8e-4,
        "weight_decay": 0.02,
        "grad_clip": None,
        "batch_size": 32,
        "epochs": 100,
        "crop_size": 256,
        "scheduler": "warmup_cosine",
        "warmup_epochs": 5,
        "eta_min": 1e-6,
    }

    def __init__(
        self,
        img_size: int = 128,
        embed_dim: int = 32,
        win_size: int = 4,
        depths: tuple[int, int] = (1, 1),
        num_heads: tuple[int, int] = (4, 4),
        mlp_ratio: float = 4.0,
        drop_path_rate: float = 0.1,
        perceptual_weights: str | Path | None = None,
        perceptual_seed: int = 0,
    ) -> None:
        super().__init__()
        self.img_size = img_size
        e = embed_dim
        self.output_proj = OutputProj(e * 8)
        self.ConvBlock1 = ConvBlock(3, e)
        self.pool1 = nn.Conv2d(e, e, 4, stride=2, padding=1)
        self.ConvBlock2 = ConvBlock(e, e * 2)
        self.pool2 = nn.Conv2d(e * 2, e * 2, 4, stride=2, padding=1)
        self.ConvBlock3 = ConvBlock(e * 2, e * 4)
        self.pool3 = nn.Conv2d(e * 4, e * 4, 4, stride=2, padding=1)
        self.ConvBlock4 = ConvBlock(e * 4, e * 8)
        self.pool4 = nn.Conv2d(e * 8, e * 8, 4, stride=2, padding=1)
        self.upv6 = nn.ConvTranspose2d(e * 8, e * 8, 2, stride=2)
        self.ConvBlock6 = ConvBlock(e * 16, e * 8)
        self.upv7 = nn.ConvTranspose2d(e * 8, e * 4, 2, stride=2)
        self.ConvBlock7 = ConvBlock(e * 8, e * 4)
        self.upv8 = nn.ConvTranspose2d(e * 4, e * 2, 2, stride=2)
        self.ConvBlock8 = ConvBlock(e * 4, e * 2)
        self.upv9 = nn.ConvTranspose2d(e * 2, e, 2, stride=2)
        self.ConvBlock9 = ConvBlock(e * 2, e)
        self.conv10 = nn.Sequential(nn.Conv2d(e, 6, 3, padding=1), nn.Tanh())
        # the official float32 ``torch.linspace`` stochastic-depth rule (0.1 -> 0.10000000149...)
        dpr = [x.item() for x in torch.linspace(0, drop_path_rate, sum(depths))]
        bottleneck = img_size // 16
        spatial_dim, channel_tokens = e * 8, bottleneck**2
        channel_side = int((e * 8) ** 0.5)
        self.encoderlayer_0 = BasicSCT(
            [
                LeWinTransformerBlock(spatial_dim, bottleneck, num_heads[0], win_size, mlp_ratio, p)
                for p in dpr[: depths[0]]
            ]
        )
        self.encoderlayer_1 = BasicSCT(
            [
                LeWinTransformerBlock(channel_tokens, channel_side, num_heads[1], win_size, mlp_ratio, p)
                for p in dpr[depths[0] : depths[0] + depths[1]]
            ]
        )
        self._alexnet = FeatureTaps(lambda: AlexNetBN(perceptual_weights, perceptual_seed))

    def curve_parameters(self, x: torch.Tensor) -> torch.Tensor:
        """The 6-channel tanh map ``(x_r, x_n)`` estimated at 128x128, resized to the input size."""
        inner = self.img_size - 16
        y = F.pad(F.interpolate(x, size=inner, mode="bilinear", align_corners=False), (8, 8, 8, 8), mode="reflect")
        conv1 = self.ConvBlock1(y)
        conv2 = self.ConvBlock2(self.pool1(conv1))
        conv3 = self.ConvBlock3(self.pool2(conv2))
        conv4 = self.ConvBlock4(self.pool3(conv3))
        tokens = self.pool4(conv4).flatten(2).transpose(1, 2)  # (B, 64 positions, 256 channels)
        tokens = self.encoderlayer_0(tokens).transpose(1, 2)  # channel tokens: (B, 256, 64)
        conv5 = self.output_proj(self.encoderlayer_1(tokens))
        conv6 = self.ConvBlock6(torch.cat([self.upv6(conv5), conv4], 1))
        conv7 = self.ConvBlock7(torch.cat([self.upv7(conv6), conv3], 1))
        conv8 = self.ConvBlock8(torch.cat([self.upv8(conv7), conv2], 1))
        conv9 = self.ConvBlock9(torch.cat([self.upv9(conv8), conv1], 1))
        params = self.conv10(conv9)[:, :, 8 : 8 + inner, 8 : 8 + inner]
        return F.interpolate(params, size=x.shape[-2:], mode="bilinear", align_corners=False)

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        x_r, x_n = torch.split(self.curve_parameters(x), 3, dim=1)
        for _ in range(_CURVE_ITERATIONS):
            x = x + x_n
            x = x + x_r * (torch.pow(x, 2) - x)
        return x

    def training_loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        out = torch.clamp(self.enhance(batch["low"]), 0, 1)
        f_out = self._alexnet(out, (3, 4, 5))
        f_high = self._alexnet(batch["high"], (3, 4, 5))
        pairs = zip((3, 4, 5), f_out, f_high, strict=True)
        terms = {f"loss_layer{i}": torch.mean(torch.pow(a - b, 2)) for i, a, b in pairs}
        return {"loss": sum(terms.values()), **terms}
