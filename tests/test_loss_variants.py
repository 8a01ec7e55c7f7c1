"""The DarkLighter / LDEnhancer variants of the Zero-DCE losses, and the structure substitute."""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from hypothesis import given, settings
from hypothesis import strategies as st

from tae.losses.structure import structure_loss
from tae.losses.zero_reference import (
    centre_weighted_exposure_loss,
    channel_energy_colour_loss,
    smooth_l1_exposure_loss,
)


def test_centre_weighted_exposure_matches_official_map_at_256():
    # The official weights_map((16,16)): x = [0..7, 7..0], V[i][j] = log(e + sqrt(x_i^2 + x_j^2)).
    axis = np.append(np.arange(0, 8), np.arange(7, -1, -1))
    weight = np.array([[math.log(math.e + math.sqrt(axis[i] ** 2 + axis[j] ** 2)) for j in range(16)] for i in range(16)])
    x = torch.rand(2, 3, 256, 256, generator=torch.Generator().manual_seed(0))
    mean = F.avg_pool2d(x.mean(1, keepdim=True), 16).double()
    expected = (((mean - 0.6) * torch.from_numpy(weight)) ** 2).mean()
    torch.testing.assert_close(centre_weighted_exposure_loss(x).double(), expected, rtol=1e-6, atol=0)


def test_channel_energy_colour_value():
    x = torch.zeros(1, 3, 4, 4)
    x[:, 0] = 0.5  # ||R|| = 2, ||G|| = ||B|| = 0 -> (4 + 4 + 0) / 16
    assert abs(channel_energy_colour_loss(x).item() - 0.5) < 1e-7


def test_smooth_l1_exposure_value():
    x = torch.full((1, 3, 32, 32), 0.2)  # 1.5 * 0.2 = 0.3; |0.3 - 0.6| < 1 -> 0.5 * 0.09
    assert abs(smooth_l1_exposure_loss(x).item() - 0.045) < 1e-6
    x = torch.full((1, 3, 32, 32), 1.5)  # 2.25 - 0.6 = 1.65 >= 1 -> 1.65 - 0.5
    assert abs(smooth_l1_exposure_loss(x).item() - 1.15) < 1e-6


@settings(max_examples=20, deadline=None)
@given(gain=st.floats(0.5, 4.0), offset=st.floats(-0.1, 0.3), seed=st.integers(0, 10_000))
def test_structure_loss_ignores_gain_and_offset(gain, offset, seed):
    x = torch.rand(1, 3, 24, 24, generator=torch.Generator().manual_seed(seed))
    assert structure_loss(x, gain * x + offset).item() < 2e-3
    assert structure_loss(x, x).item() < 1e-6


def test_structure_loss_sees_changed_content():
    g = torch.Generator().manual_seed(1)
    x, y = torch.rand(2, 3, 24, 24, generator=g), torch.rand(2, 3, 24, 24, generator=g)
    assert structure_loss(x, y).item() > 0.5
    assert structure_loss(x, x.flip(-1)).item() > 0.5
