"""The zero-reference losses of Zero-DCE / Zero-DCE++ (``Myloss.py``), with their code definitions.

These follow the official code, not the papers' formulas, since every published loss weight
(Zero-DCE++'s 1600/1/5/10, TAE's 1.0/0.2/0.1, HighlightNet's, DarkLighter's) was tuned on them:

* exposure: the mean over patches of ``(patch mean of channel-mean Y - E)**2`` (squared);
* colour: ``sqrt(Drg**2 + Drb**2 + Dgb**2)`` with ``D = (mean_p - mean_q)**2`` (4th powers), per image;
* spatial consistency: 4x4 average pooling of channel means, squared differences of the four
  neighbour gradients between input and output, summed over directions (zero padding at borders);
* total variation: ``2 * (sum dh**2 / ((H-1) W) + sum dw**2 / (H (W-1))) / B``.

The reductions match the official training scripts, which wrap colour and spatial terms in
``torch.mean``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def exposure_loss(x: torch.Tensor, patch: int = 16, level: float = 0.6) -> torch.Tensor:
    """Zero-DCE ``L_exp(patch)(x, E=level)``: squared distance of patch luminance to ``level``."""
    y = x.mean(dim=1, keepdim=True)
    return ((F.avg_pool2d(y, patch) - level) ** 2).mean()


def colour_constancy_loss(x: torch.Tensor) -> torch.Tensor:
    """Zero-DCE ``L_color`` averaged over the batch (the official ``torch.mean(L_color(x))``)."""
    m = x.mean(dim=(2, 3))
    d_rg = (m[:, 0] - m[:, 1]) ** 2
    d_rb = (m[:, 0] - m[:, 2]) ** 2
    d_gb = (m[:, 2] - m[:, 1]) ** 2
    return torch.sqrt(d_rg**2 + d_rb**2 + d_gb**2).mean()


def _neighbour_differences(y: torch.Tensor) -> torch.Tensor:
    """``centre - neighbour`` for left, right, up, down with zero padding (the official kernels)."""
    p = F.pad(y, (1, 1, 1, 1))
    c = p[..., 1:-1, 1:-1]
    return torch.stack(
        [c - p[..., 1:-1, :-2], c - p[..., 1:-1, 2:], c - p[..., :-2, 1:-1], c - p[..., 2:, 1:-1]], dim=0
    )


def spatial_consistency_loss(original: torch.Tensor, enhanced: torch.Tensor, pool: int = 4) -> torch.Tensor:
    """Zero-DCE ``L_spa(org, enhance)`` averaged (the official ``torch.mean(L_spa(...))``)."""
    o = F.avg_pool2d(original.mean(dim=1, keepdim=True), pool)
    e = F.avg_pool2d(enhanced.mean(dim=1, keepdim=True), pool)
    d = (_neighbour_differences(o) - _neighbour_differences(e)) ** 2
    return d.sum(dim=0).mean()


def total_variation_loss(a: torch.Tensor) -> torch.Tensor:
    """Zero-DCE ``L_TV`` (weight 1) of a map ``a`` of shape (B, C, H, W)."""
    b, _, h, w = a.shape
    h_tv = ((a[:, :, 1:, :] - a[:, :, :-1, :]) ** 2).sum()
    w_tv = ((a[:, :, :, 1:] - a[:, :, :, :-1]) ** 2).sum()
    return 2.0 * (h_tv / ((h - 1) * w) + w_tv / (h * (w - 1))) / b


# Variants of the Zero-DCE terms in later methods' code, each under its own name because their
# definitions (and so their published weights) differ from the ones above.


def centre_weighted_exposure_loss(x: torch.Tensor, patch: int = 16, level: float = 0.6) -> torch.Tensor:
    """DarkLighter ``L_cen``: exposure error of each patch scaled by ``log(e + distance to centre)``.

    The official map is built for a 16x16 patch grid (256-px training images), with distances
    ``min(i, n - 1 - i)`` per axis; the same rule gives a map for any grid, identical at 16x16.
    The weight multiplies the difference before squaring, as in the code.
    """
    mean = F.avg_pool2d(x.mean(dim=1, keepdim=True), patch)
    rows, cols = mean.shape[-2:]
    dy = torch.minimum(torch.arange(rows), rows - 1 - torch.arange(rows)).to(torch.float64)
    dx = torch.minimum(torch.arange(cols), cols - 1 - torch.arange(cols)).to(torch.float64)
    weight = torch.log(torch.e + torch.sqrt(dy[:, None] ** 2 + dx[None, :] ** 2))
    # The official map is float64 (numpy), which promotes the product; the mean is cast back.
    return (((mean - level) * weight.to(mean.device)) ** 2).mean().to(x.dtype)


def channel_energy_colour_loss(x: torch.Tensor) -> torch.Tensor:
    """DarkLighter ``L_color``: squared differences of per-channel L2 norms over ``H*W``, batch mean."""
    _, _, h, w = x.shape
    n = torch.linalg.vector_norm(x, dim=(2, 3))
    d = (n[:, 0] - n[:, 1]) ** 2 + (n[:, 0] - n[:, 2]) ** 2 + (n[:, 2] - n[:, 1]) ** 2
    return (d / (h * w)).mean()


def smooth_l1_exposure_loss(x: torch.Tensor, patch: int = 16, level: float = 0.6, scale: float = 1.5) -> torch.Tensor:
    """LDEnhancer ``L_exp_k``: SmoothL1 (beta 1) between ``scale`` x patch luminance and ``level``."""
    mean = F.avg_pool2d(x.mean(dim=1, keepdim=True), patch)
    return F.smooth_l1_loss(scale * mean, torch.full_like(mean, level))
