"""DarkIR (Feijoo et al., CVPR 2025): a NAFNet-style U-Net with frequency-domain encoder blocks.

Reimplemented from ``cidautai/DarkIR`` @ 0910291 (``archs/DarkIR.py``, ``archs/arch_model.py``);
module names follow the official ones so the released checkpoints (``ckpt['params']`` or a
training checkpoint's ``model_state_dict`` with ``module.`` keys) load strictly. The default is the
released DarkIR-m (width 32, ``DarkIR_384.pt``, 3,321,638 parameters); ``width=64`` is DarkIR-l.

* EBlock: ``x = conv1(dw3x3(LN(inp)))``, one depthwise 3x3 branch (the constructor never passes
  the dilation list, so dilation 1), SimpleGate, SCA, ``conv3``; ``y = inp + beta * x``; then
  ``y + gamma * y * FreMLP(LN(y))``, FreMLP being a 1x1-conv MLP on the rfft2 magnitude that keeps
  the phase.
* DBlock: ``extra_conv`` (3x3, groups=C on 2C channels) *after* ``conv1``, three depthwise
  branches with dilations 1, 4, 9 summed, SimpleGate, SCA, ``conv3``; a SimpleGate FFN.
* Zero padding to a multiple of ``2**len(enc_blk_nums)`` (8), global input residual, crop back,
  clamp (``inference.py``). ``side_out`` only serves the optional training side loss.
* ``resize_large=True`` is ``inference.py``'s ``Resize`` option (off in its configs): frames with a
  side >= 1500 px are halved (torchvision ``Resize``: bilinear, antialiased) before the model, and
  the padded output is resized to the input size before the clamp and crop, for every frame (so a
  padded small frame is squeezed rather than cropped, as in the official script).

Training (``losses`` at 0910291 and ``options/train/LOLBlur.yml`` from the history, e.g. 51db8ec):
``L1 + 0.01 * VGG19(L1; 1/32, 1/16, 1/8, 1/4, 1 over relu1_1..relu5_1, no input normalisation)
+ 50 * Laplacian-edge MSE``; the frequency loss is off in the config (and dead in the official
``calculate_loss``, which looks for the key ``frequency_loss`` that ``create_loss`` stores as
``frequecy_loss``); the side "enhance" loss is off (``outside_batch = None`` in ``train.py``).
The VGG19 term uses frozen seeded random VGG19 weights unless ``perceptual_weights`` points to
torchvision's ImageNet file (see ``tae.losses.perceptual``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from tae.enhancers._blocks import ChannelLayerNorm
from tae.enhancers.base import Enhancer, pad_to_multiple, register
from tae.losses.perceptual import FeatureTaps, VGG19Features
from tae.losses.supervised import fft_amplitude_loss, laplacian_edge_loss

_VGG_TAPS = (1, 6, 11, 20, 29)  # relu1_1 .. relu5_1 of torchvision vgg19().features
_VGG_LAYER_WEIGHTS = (1.0 / 32, 1.0 / 16, 1.0 / 8, 1.0 / 4, 1.0)


def _resize(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """torchvision ``Resize(size)`` on a float tensor: bilinear, antialiased, no corner alignment."""
    return F.interpolate(x, size=size, mode="bilinear", align_corners=False, antialias=True)


def _simple_gate(x: torch.Tensor) -> torch.Tensor:
    a, b = x.chunk(2, dim=1)
    return a * b


def _sca(channels: int) -> nn.Sequential:
    """Simplified channel attention: global average pool then 1x1 conv (keys ``sca.1.*``)."""
    return nn.Sequential(nn.AdaptiveAvgPool2d(1), nn.Conv2d(channels, channels, 1))


class FreMLP(nn.Module):
    """1x1-conv MLP on the rfft2 magnitude, phase kept, back with irfft2 at the input size."""

    def __init__(self, channels: int, expand: int = 2) -> None:
        super().__init__()
        self.process1 = nn.Sequential(
            nn.Conv2d(channels, expand * channels, 1), nn.LeakyReLU(0.1), nn.Conv2d(expand * channels, channels, 1)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, w = x.shape[-2:]
        spectrum = torch.fft.rfft2(x, norm="backward")
        magnitude = self.process1(spectrum.abs())
        phase = spectrum.angle()
        out = torch.complex(magnitude * torch.cos(phase), magnitude * torch.sin(phase))
        return torch.fft.irfft2(out, s=(h, w), norm="backward")


class Branch(nn.Module):
    """One depthwise 3x3 conv with ``dilation`` (keys ``branch.0.*``)."""

    def __init__(self, channels: int, dilation: int = 1) -> None:
        super().__init__()
        self.branch = nn.Sequential(
            nn.Conv2d(channels, channels, 3, padding=dilation, groups=channels, dilation=dilation)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.branch(x)


class EBlock(nn.Module):
    """Encoder block: gated depthwise conv + SCA, then a frequency-magnitude MLP modulation."""

    def __init__(self, c: int, extra_depth_wise: bool = True) -> None:
        super().__init__()
        dw = 2 * c
        self.extra_conv = nn.Conv2d(c, c, 3, padding=1, groups=c) if extra_depth_wise else nn.Identity()
        self.conv1 = nn.Conv2d(c, dw, 1)
        self.branches = nn.ModuleList([Branch(dw, dilation=1)])
        self.sca = _sca(c)
        self.conv3 = nn.Conv2d(c, c, 1)
        self.norm1 = ChannelLayerNorm(c)
        self.norm2 = ChannelLayerNorm(c)
        self.freq = FreMLP(c)
        self.gamma = nn.Parameter(torch.zeros(1, c, 1, 1))
        self.beta = nn.Parameter(torch.zeros(1, c, 1, 1))

    def forward(self, inp: torch.Tensor) -> torch.Tensor:
        x = self.conv1(self.extra_conv(self.norm1(inp)))
        z = _simple_gate(sum(branch(x) for branch in self.branches))
        x = self.conv3(self.sca(z) * z)
        y = inp + self.beta * x
        return y + (y * self.freq(self.norm2(y))) * self.gamma


class DBlock(nn.Module):
    """Decoder block: dilated depthwise branches (1, 4, 9) + SCA, then a SimpleGate FFN."""

    def __init__(self, c: int, dilations: Sequence[int] = (1, 4, 9), extra_depth_wise: bool = True) -> None:
        super().__init__()
        dw = 2 * c
        self.conv1 = nn.Conv2d(c, dw, 1)
        self.extra_conv = nn.Conv2d(dw, dw, 3, padding=1, groups=c) if extra_depth_wise else nn.Identity()
        self.branches = nn.ModuleList([Branch(dw, dilation=d) for d in dilations])
        self.sca = _sca(c)
        self.conv3 = nn.Conv2d(c, c, 1)
        self.conv4 = nn.Conv2d(c, 2 * c, 1)
        self.conv5 = nn.Conv2d(c, c, 1)
        self.norm1 = ChannelLayerNorm(c)
        self.norm2 = ChannelLayerNorm(c)
        self.gamma = nn.Parameter(torch.zeros(1, c, 1, 1))
        self.beta = nn.Parameter(torch.zeros(1, c, 1, 1))

    def forward(self, inp: torch.Tensor) -> torch.Tensor:
        x = self.extra_conv(self.conv1(self.norm1(inp)))
        z = _simple_gate(sum(branch(x) for branch in self.branches))
        x = self.conv3(self.sca(z) * z)
        y = inp + self.beta * x
        x = self.conv5(_simple_gate(self.conv4(self.norm2(y))))
        return y + x * self.gamma


class BlockSequence(nn.Module):
    """The official ``CustomSequential`` (keys ``modules_list.<j>.*``)."""

    def __init__(self, blocks: Sequence[nn.Module]) -> None:
        super().__init__()
        self.modules_list = nn.ModuleList(blocks)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for block in self.modules_list:
            x = block(x)
        return x


@register("darkir")
class DarkIR(Enhancer):
    """DarkIR restoration network; output = ``ending(decoder(...)) + input``."""

    pad_mode: ClassVar[str] = "zeros"
    training_inputs: ClassVar[tuple[str, ...]] = ("low", "high")
    training_recipe: ClassVar[dict[str, Any]] = {
        "optimizer": "adamw",
        "lr": 5e-4,
        "betas": (0.9, 0.9),
        "weight_decay": 1e-3,
        "grad_clip": None,
        "batch_size": 2,
        "epochs": 500,
        "crop_size": 256,
        "flips": True,
        "scheduler": "cosine",
        "eta_min": 1e-6,
    }

    def __init__(
        self,
        width: int = 32,
        middle_blk_num_enc: int = 2,
        middle_blk_num_dec: int = 2,
        enc_blk_nums: Sequence[int] = (1, 2, 3),
        dec_blk_nums: Sequence[int] = (3, 1, 1),
        dilations: Sequence[int] = (1, 4, 9),
        extra_depth_wise: bool = True,
        perceptual_weights: str | Path | None = None,
        perceptual_seed: int = 0,
        frequency_weight: float = 0.0,
        side_loss_weight: float = 0.0,
        resize_large: bool = False,
    ) -> None:
        super().__init__()
        self.intro = nn.Conv2d(3, width, 3, padding=1)
        self.ending = nn.Conv2d(width, 3, 3, padding=1)
        self.encoders = nn.ModuleList()
        self.downs = nn.ModuleList()
        self.ups = nn.ModuleList()
        self.decoders = nn.ModuleList()
        chan = width
        for num in enc_blk_nums:
            self.encoders.append(BlockSequence([EBlock(chan, extra_depth_wise) for _ in range(num)]))
            self.downs.append(nn.Conv2d(chan, 2 * chan, 2, 2))
            chan *= 2
        self.middle_blks_enc = BlockSequence([EBlock(chan, extra_depth_wise) for _ in range(middle_blk_num_enc)])
        self.middle_blks_dec = BlockSequence(
            [DBlock(chan, dilations, extra_depth_wise) for _ in range(middle_blk_num_dec)]
        )
        for num in dec_blk_nums:
            self.ups.append(nn.Sequential(nn.Conv2d(chan, chan * 2, 1, bias=False), nn.PixelShuffle(2)))
            chan //= 2
            self.decoders.append(BlockSequence([DBlock(chan, dilations, extra_depth_wise) for _ in range(num)]))
        self.side_out = nn.Conv2d(width * 2 ** len(enc_blk_nums), 3, 3, padding=1)
        self.pad_multiple = 2 ** len(enc_blk_nums)  # the official ``padder_size``
        self.frequency_weight = frequency_weight
        self.side_loss_weight = side_loss_weight
        self.resize_large = resize_large
        self._vgg = FeatureTaps(lambda: VGG19Features(perceptual_weights, perceptual_seed))

    def _run(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The official forward on a padded batch: ``(restored, x_light)``."""
        feat = self.intro(x)
        skips = []
        for encoder, down in zip(self.encoders, self.downs, strict=True):
            feat = encoder(feat)
            skips.append(feat)
            feat = down(feat)
        x_light = self.middle_blks_enc(feat)
        feat = self.middle_blks_dec(x_light) + x_light
        for decoder, up, skip in zip(self.decoders, self.ups, skips[::-1], strict=True):
            feat = decoder(up(feat) + skip)
        return self.ending(feat) + x, x_light

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        return self._run(x)[0]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.resize_large:
            return super().forward(x)
        h, w = x.shape[-2:]
        if h >= 1500 or w >= 1500:
            x = _resize(x, (h // 2, w // 2))
        out = _resize(self.enhance(pad_to_multiple(x, self.pad_multiple, self.pad_mode)), (h, w))
        return out.clamp(0.0, 1.0)

    def vgg_loss(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """The official ``VGGLoss`` (before its 0.01 weight): weighted L1 over relu1_1..relu5_1."""
        fx, fy = self._vgg(x, _VGG_TAPS), self._vgg(y, _VGG_TAPS)
        return sum(w * F.l1_loss(a, b.detach()) for w, a, b in zip(_VGG_LAYER_WEIGHTS, fx, fy, strict=True))

    def training_loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        low, high = batch["low"], batch["high"]
        h, w = low.shape[-2:]
        out, x_light = self._run(pad_to_multiple(low, self.pad_multiple, self.pad_mode))
        out = out[..., :h, :w]  # official training loss sees the unclamped output
        terms = {
            "loss_l1": F.l1_loss(out, high),
            "loss_perceptual": 0.01 * self.vgg_loss(out, high),
            "loss_edge": 50.0 * laplacian_edge_loss(out, high),
        }
        if self.frequency_weight:
            terms["loss_frequency"] = self.frequency_weight * fft_amplitude_loss(out, high)
        if self.side_loss_weight:
            # EnhanceLoss: the x8 nearest-upsampled side output against the ground truth
            side = F.interpolate(self.side_out(x_light), scale_factor=self.pad_multiple, mode="nearest")[..., :h, :w]
            terms["loss_side"] = self.side_loss_weight * F.l1_loss(side, high) + 0.01 * self.vgg_loss(side, high)
        terms["loss"] = sum(terms.values())
        return terms
