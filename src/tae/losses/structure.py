"""A structure-preservation term: the structure component of SSIM (local correlation).

Used where an official loss needs ImageNet-pretrained features that cannot be obtained here
(DarkLighter's VGG16 perceptual term). SSIM (Wang et al., 2004) factors into luminance, contrast
and structure; the structure factor ``s = (sigma_xy + C3) / (sigma_x sigma_y + C3)`` is invariant to
local gain and offset, so it asks the enhanced image to keep the content of its input without
penalising the brightening itself, which is what a feature-space content loss is for.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def _gaussian_window(size: int, sigma: float, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    t = torch.arange(size, dtype=dtype, device=device) - (size - 1) / 2
    g = torch.exp(-(t**2) / (2 * sigma**2))
    return g / g.sum()


def _blur(x: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
    """Separable Gaussian filtering without padding (valid region only), per channel."""
    c = x.shape[1]
    x = F.conv2d(x, g.view(1, 1, 1, -1).expand(c, 1, 1, -1), groups=c)
    return F.conv2d(x, g.view(1, 1, -1, 1).expand(c, 1, -1, 1), groups=c)


def structure_loss(x: torch.Tensor, y: torch.Tensor, window: int = 11, sigma: float = 1.5, c3: float = 0.03**2 / 2) -> torch.Tensor:
    """``1 - mean(s)`` between the channel-mean luminances of ``x`` and ``y`` (B,C,H,W in [0,1]).

    Defaults are SSIM's: an 11-tap Gaussian window with sigma 1.5 and ``C3 = C2 / 2 = (0.03 L)^2 / 2``
    for ``L = 1``. Images smaller than the window use a window of their smaller side.
    """
    a, b = x.mean(dim=1, keepdim=True), y.mean(dim=1, keepdim=True)
    window = min(window, *a.shape[-2:])
    g = _gaussian_window(window, sigma, a.dtype, a.device)
    mu_a, mu_b = _blur(a, g), _blur(b, g)
    var_a = (_blur(a * a, g) - mu_a**2).clamp_min(0.0)
    var_b = (_blur(b * b, g) - mu_b**2).clamp_min(0.0)
    cov = _blur(a * b, g) - mu_a * mu_b
    s = (cov + c3) / (torch.sqrt(var_a * var_b + 1e-12) + c3)
    return 1.0 - s.mean()
