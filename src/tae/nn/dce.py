"""The DCE-Net trunk shared by Zero-DCE++ and HighlightNet (their official ``enhance_net_nopool``)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def plain_dce_layers(in_channels: int, width: int, out_channels: int | None) -> dict[str, nn.Conv2d]:
    """HighlightNet's 3x3 convs ``e_conv1`` ... ``e_conv6`` (and ``e_conv7`` unless ``out_channels``
    is None), in the official construction order, so a seeded build draws the same weights."""
    layers = {"e_conv1": nn.Conv2d(in_channels, width, 3, 1, 1)}
    for k in (2, 3, 4):
        layers[f"e_conv{k}"] = nn.Conv2d(width, width, 3, 1, 1)
    layers["e_conv5"] = nn.Conv2d(2 * width, width, 3, 1, 1)
    layers["e_conv6"] = nn.Conv2d(2 * width, width, 3, 1, 1)
    if out_channels is not None:
        layers["e_conv7"] = nn.Conv2d(2 * width, out_channels, 3, 1, 1)
    return layers


def dce_features(net: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """``e_conv1`` ... ``e_conv6`` with ReLU and the symmetric skips (x3|x4, x2|x5), returning
    ``cat(x1, x6)``: what ``e_conv7`` reads."""
    x1 = F.relu(net.e_conv1(x))
    x2 = F.relu(net.e_conv2(x1))
    x3 = F.relu(net.e_conv3(x2))
    x4 = F.relu(net.e_conv4(x3))
    x5 = F.relu(net.e_conv5(torch.cat([x3, x4], 1)))
    x6 = F.relu(net.e_conv6(torch.cat([x2, x5], 1)))
    return torch.cat([x1, x6], 1)


def dce_trunk(net: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """``e_conv7`` on ``dce_features`` (x3|x4, x2|x5, x1|x6 skips), before its output activation."""
    return net.e_conv7(dce_features(net, x))
