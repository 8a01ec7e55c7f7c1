import torch
import torch.nn.functional as F

from tae.losses.zero_reference import (
    colour_constancy_loss,
    exposure_loss,
    spatial_consistency_loss,
    total_variation_loss,
)


def _official_spa(org, enh):
    """The four-kernel convolution form of the official L_spa, written out for the check."""
    kernels = torch.tensor(
        [[[0, 0, 0], [-1, 1, 0], [0, 0, 0]], [[0, 0, 0], [0, 1, -1], [0, 0, 0]],
         [[0, -1, 0], [0, 1, 0], [0, 0, 0]], [[0, 0, 0], [0, 1, 0], [0, -1, 0]]], dtype=torch.float32
    ).unsqueeze(1)
    o = F.avg_pool2d(org.mean(1, keepdim=True), 4)
    e = F.avg_pool2d(enh.mean(1, keepdim=True), 4)
    return ((F.conv2d(o, kernels, padding=1) - F.conv2d(e, kernels, padding=1)) ** 2).sum(1, keepdim=True).mean()


def test_spatial_consistency_matches_kernel_form():
    g = torch.Generator().manual_seed(0)
    org, enh = torch.rand(2, 3, 32, 24, generator=g), torch.rand(2, 3, 32, 24, generator=g)
    torch.testing.assert_close(spatial_consistency_loss(org, enh), _official_spa(org, enh))
    assert spatial_consistency_loss(org, org) == 0


def test_exposure_and_colour_values():
    x = torch.full((1, 3, 32, 32), 0.4)
    assert abs(exposure_loss(x) - 0.04) < 1e-6
    x = torch.zeros(1, 3, 4, 4)
    x[:, 0] = 0.5  # mR - mG = mR - mB = 0.5 -> D = 0.25 each; k = sqrt(2 * 0.0625)
    assert abs(colour_constancy_loss(x) - (2 * 0.0625) ** 0.5) < 1e-7


def test_total_variation_values():
    a = torch.zeros(2, 1, 3, 3)
    a[:, :, :, 2] = 1.0  # 3 horizontal steps of 1 per image
    expected = 2 * (0 / 6 + 6 / 6) / 2
    assert abs(total_variation_loss(a) - expected) < 1e-7
