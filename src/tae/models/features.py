"""The feature extraction network F: a light U-Net/FPN giving full-resolution features.

Encoder channels (16, 32, 48, 64, 64) at strides (1, 2, 4, 8, 16); every 3x3 conv is followed by
BatchNorm and ReLU. A top-down FPN decoder (1x1 laterals, x2 bilinear upsampling and addition,
3x3 smoothing at strides 8, 4, 2) ends in a full-resolution 3x3 conv to ``out_channels``. The
encoder's receptive field (~93 px) lets the objectness head see whole targets in a 256 crop,
which a Zero-DCE-style full-resolution stack (15 px) cannot. 228,272 parameters by default.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from tae.nn.dce import dce_features, plain_dce_layers
from tae.nn.init import official_normal_init_, seeded_construction


def conv_bn_relu(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    """3x3 conv (with bias) + BatchNorm + ReLU."""
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class FeatureExtractor(nn.Module):
    """Image ``(B, 3, H, W)`` with H, W multiples of ``2**(len(channels)-1)`` → F ``(B, out, H, W)``."""

    def __init__(
        self, channels: Sequence[int] = (16, 32, 48, 64, 64), decoder_channels: int = 32, out_channels: int = 16
    ) -> None:
        super().__init__()
        channels = list(channels)
        self.stride = 2 ** (len(channels) - 1)
        stages = [conv_bn_relu(3, channels[0])]
        for cin, cout in zip(channels[:-1], channels[1:]):
            stages.append(nn.Sequential(conv_bn_relu(cin, cout, 2), conv_bn_relu(cout, cout)))
        self.encoder = nn.ModuleList(stages)
        self.laterals = nn.ModuleList(nn.Conv2d(c, decoder_channels, 1) for c in channels)
        # smoothing after each merge at strides 2 ** (n-2) ... 2; full resolution gets the output conv
        self.smooth = nn.ModuleList(conv_bn_relu(decoder_channels, decoder_channels) for _ in channels[2:])
        self.out = conv_bn_relu(decoder_channels, out_channels)
        self.out_channels = out_channels

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        for stage in self.encoder:
            x = stage(x)
            skips.append(x)
        y = self.laterals[-1](skips[-1])
        for level in range(len(skips) - 2, -1, -1):
            y = F.interpolate(y, size=skips[level].shape[-2:], mode="bilinear", align_corners=False)
            y = y + self.laterals[level](skips[level])
            y = self.smooth[level - 1](y) if level > 0 else self.out(y)
        return y


FEATURE_INITS = ("official", "kaiming")


class HighlightNetFeatures(nn.Module):
    """HighlightNet's range-mask trunk (``vision4robotics/HighlightNet`` ``enhance_net_nopool``:
    ``e_conv1`` ... ``e_conv6``, 4 channels, 3x3, on the grey image V = mean(R, G, B)) without its
    output conv: F = cat(x1, x6), 8 channels at full resolution (what HighlightNet's ``e_conv7``
    reads). Same module names as ``tae.enhancers.highlightnet``; 1,068 parameters, receptive
    field 13 px. ``init="official"``: HighlightNet's seeded N(0, 0.02) weights (the same initial
    weights as the port); ``"kaiming"``: He-normal weights and zero biases drawn under ``seed``.
    The official init shrinks the signal ~8x per layer (6 layers of 4-channel 3x3 convs), so F
    starts nearly constant (per-channel std ~0.003 on a dark crop vs ~0.03 with ``kaiming``) and the
    heads reading it have almost nothing to learn from in a short budget.
    """

    stride = 1

    def __init__(self, width: int = 4, seed: int = 0, init: str = "official") -> None:
        super().__init__()
        if init not in FEATURE_INITS:
            raise ValueError(f"HighlightNetFeatures: init must be one of {FEATURE_INITS}, got {init!r}")
        with seeded_construction(seed):
            for name, layer in plain_dce_layers(1, width, None).items():
                setattr(self, name, layer)
            if init == "kaiming":
                for layer in self.children():
                    nn.init.kaiming_normal_(layer.weight, nonlinearity="relu")
                    nn.init.zeros_(layer.bias)
        if init == "official":
            official_normal_init_(self, seed, ("Conv",))
        self.out_channels = 2 * width

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return dce_features(self, x.mean(dim=1, keepdim=True))
