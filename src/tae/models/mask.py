"""The adaptive enhancement mask f_CNN: a 3-layer CNN on concat(O, F) → M ∈ (0, 1)^{3×H×W}."""

from __future__ import annotations

import torch
from torch import nn


class MaskCNN(nn.Module):
    """Conv3x3(in→hidden)+ReLU → Conv3x3(hidden→hidden)+ReLU → Conv3x3(hidden→3) → sigmoid.

    No normalisation layers, so mask statistics are the same for a training batch and a single
    tracker crop. The last bias starts at 0 (M ≈ 0.5 at the start).
    """

    def __init__(self, in_channels: int, hidden: int = 32) -> None:
        super().__init__()
        self.layers = nn.Sequential(
            nn.Conv2d(in_channels, hidden, 3, 1, 1),
            nn.ReLU(inplace=True),
            nn.Conv2d(hidden, hidden, 3, 1, 1),
            nn.ReLU(inplace=True),
            nn.Conv2d(hidden, 3, 3, 1, 1),
        )
        nn.init.zeros_(self.layers[-1].bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.layers(x))
