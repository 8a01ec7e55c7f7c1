"""The DCE-Net trunk shared by Zero-DCE++ and HighlightNet (their official ``enhance_net_nopool``)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def dce_trunk(net: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """``e_conv1`` ... ``e_conv6`` with ReLU and the symmetric skips (x3|x4, x2|x5, x1|x6), then
    ``e_conv7`` on ``cat(x1, x6)``, before its output activation; ``net`` holds the seven layers."""
    x1 = F.relu(net.e_conv1(x))
    x2 = F.relu(net.e_conv2(x1))
    x3 = F.relu(net.e_conv3(x2))
    x4 = F.relu(net.e_conv4(x3))
    x5 = F.relu(net.e_conv5(torch.cat([x3, x4], 1)))
    x6 = F.relu(net.e_conv6(torch.cat([x2, x5], 1)))
    return net.e_conv7(torch.cat([x1, x6], 1))
