"""Zero-DCE++ (Li, Guo & Loy, TPAMI 2021), ``Li-Chongyi/Zero-DCE_extension`` ``Zero-DCE++/model.py``.

DCE-Net++ (seven depthwise-separable 3x3 convolutions, 32 channels, symmetric skip
concatenations) predicts one 3-channel curve map ``A`` from a bilinearly downsampled copy of the
image; ``A`` is upsampled back and the quadratic curve ``x <- x + A (x^2 - x)`` is applied 8 times
at full resolution. Attribute names follow the official ``enhance_net_nopool`` (``e_conv1`` ...
``e_conv7``, each with ``depth_conv`` / ``point_conv``), so ``Epoch99.pth`` loads strictly.

Resolution: the official test uses ``scale_factor=12`` with ``F.interpolate(1/12, bilinear,
align_corners=False)`` down and ``nn.UpsamplingBilinear2d`` (``align_corners=True``) up, so H and W
must be multiples of 12. The official test crops the image; like the vision4robotics tracking
harness we reflect-pad bottom/right to a multiple of 12 and crop the output back, so every pixel
is enhanced. Training runs at ``scale_factor=1`` (the official ``lowlight_train.py`` default).
"""

from __future__ import annotations

from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from tae.enhancers.base import Enhancer, register
from tae.losses.zero_reference import (
    colour_constancy_loss,
    exposure_loss,
    spatial_consistency_loss,
    total_variation_loss,
)
from tae.nn.dce import dce_trunk

CURVE_ITERATIONS = 8


class DepthwiseSeparableConv(nn.Module):
    """The official ``CSDN_Tem``: depthwise 3x3 then pointwise 1x1, both with bias."""

    def __init__(self, in_ch: int, out_ch: int) -> None:
        super().__init__()
        self.depth_conv = nn.Conv2d(in_ch, in_ch, kernel_size=3, padding=1, groups=in_ch)
        self.point_conv = nn.Conv2d(in_ch, out_ch, kernel_size=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.point_conv(self.depth_conv(x))


def apply_curves(x: torch.Tensor, curve: torch.Tensor, iterations: int = CURVE_ITERATIONS) -> torch.Tensor:
    """The LE-curve ``x <- x + A (x^2 - x)`` applied ``iterations`` times with one map ``A``."""
    for _ in range(iterations):
        x = x + curve * (x * x - x)
    return x


@register("zero_dce_pp")
class ZeroDCEPlusPlus(Enhancer):
    """Zero-DCE++ at the official test scale (``scale_factor=12``); see the module docstring."""

    training_inputs: ClassVar[tuple[str, ...]] = ("low",)
    training_recipe: ClassVar[dict[str, Any]] = {
        "optimizer": "adam",
        "lr": 1e-4,
        "weight_decay": 1e-4,
        "grad_clip": 0.1,
        "batch_size": 8,
        "epochs": 100,
        "crop_size": 512,  # the official loader resizes every training image to 512x512
        "resize_not_crop": True,
        "train_scale_factor": 1,
        "loss_weights": {"tv": 1600.0, "spa": 1.0, "col": 5.0, "exp": 10.0},
        "exposure": {"patch": 16, "level": 0.6},
    }

    def __init__(self, scale_factor: int = 12, train_scale_factor: int = 1) -> None:
        super().__init__()
        for label, s in (("scale_factor", scale_factor), ("train_scale_factor", train_scale_factor)):
            if int(s) != s or s < 1:
                raise ValueError(f"zero_dce_pp {label}: expected a positive integer, got {s!r}")
        self.scale_factor, self.train_scale_factor = int(scale_factor), int(train_scale_factor)
        self.pad_multiple = self.scale_factor
        self.pad_mode = "reflect"
        width = 32
        self.e_conv1 = DepthwiseSeparableConv(3, width)
        self.e_conv2 = DepthwiseSeparableConv(width, width)
        self.e_conv3 = DepthwiseSeparableConv(width, width)
        self.e_conv4 = DepthwiseSeparableConv(width, width)
        self.e_conv5 = DepthwiseSeparableConv(width * 2, width)
        self.e_conv6 = DepthwiseSeparableConv(width * 2, width)
        self.e_conv7 = DepthwiseSeparableConv(width * 2, 3)

    def curve_map(self, x: torch.Tensor, scale_factor: int) -> torch.Tensor:
        """The full-resolution curve map ``A`` (tanh, in [-1, 1]) for ``x`` (H, W multiples of s)."""
        small = x if scale_factor == 1 else F.interpolate(x, scale_factor=1 / scale_factor, mode="bilinear")
        curve = torch.tanh(dce_trunk(self, small))
        if scale_factor == 1:
            return curve
        return F.interpolate(curve, scale_factor=scale_factor, mode="bilinear", align_corners=True)

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        return apply_curves(x, self.curve_map(x, self.scale_factor))

    def training_loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Zero-reference loss ``1600 TV(A) + spa + 5 col + 10 exp(16, 0.6)`` (``lowlight_train.py``)."""
        low = batch["low"]
        s = self.train_scale_factor
        if low.shape[-1] % s or low.shape[-2] % s:
            raise ValueError(f"zero_dce_pp training: H, W must be multiples of {s}, got {tuple(low.shape[-2:])}")
        curve = self.curve_map(low, s)
        enhanced = apply_curves(low, curve)
        w = self.training_recipe["loss_weights"]
        exp_cfg = self.training_recipe["exposure"]
        terms = {
            "loss_tv": w["tv"] * total_variation_loss(curve),
            "loss_spa": w["spa"] * spatial_consistency_loss(enhanced, low),
            "loss_col": w["col"] * colour_constancy_loss(enhanced),
            "loss_exp": w["exp"] * exposure_loss(enhanced, exp_cfg["patch"], exp_cfg["level"]),
        }
        return {"loss": sum(terms.values()), **terms}

    def extra_repr(self) -> str:
        return f"scale_factor={self.scale_factor}"
