"""Paired-supervision losses shared by HVI-CIDNet and DarkIR, with their official code definitions.

* ``gaussian_ssim``: SSIM with an 11x11 Gaussian window (sigma 1.5), zero padding of 5, constants
  ``(0.01)^2`` and ``(0.03)^2`` for data range 1, the mean of the SSIM map (HVI-CIDNet
  ``loss/loss_utils.map_ssim``).
* ``laplacian_edge_loss``: MSE between one-level Laplacian-pyramid residuals ``x - G(up(down(G(x))))``
  with the 5-tap binomial kernel ``[.05, .25, .4, .25, .05]``, replicate padding, zero-insertion
  upsampling times 4 (``EdgeLoss`` of both HVI-CIDNet and DarkIR, identical code).
* ``fft_amplitude_loss``: distance between ``|rfft2|`` amplitudes (DarkIR ``FrequencyLoss``).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F


def _gaussian_window(size: int, sigma: float, channels: int, like: torch.Tensor) -> torch.Tensor:
    g = torch.tensor([math.exp(-((i - size // 2) ** 2) / (2 * sigma**2)) for i in range(size)], dtype=torch.float32)
    g = (g / g.sum()).unsqueeze(1)
    window = (g @ g.t()).expand(channels, 1, size, size).contiguous()
    return window.to(device=like.device, dtype=like.dtype)


def gaussian_ssim(x: torch.Tensor, y: torch.Tensor, window_size: int = 11, sigma: float = 1.5) -> torch.Tensor:
    """Mean SSIM of two ``(B, C, H, W)`` batches in [0, 1] (Gaussian window, zero padding)."""
    c = x.shape[1]
    w = _gaussian_window(window_size, sigma, c, x)
    pad = window_size // 2

    def blur(t: torch.Tensor) -> torch.Tensor:
        return F.conv2d(t, w, padding=pad, groups=c)

    mu_x, mu_y = blur(x), blur(y)
    mu_x2, mu_y2, mu_xy = mu_x.pow(2), mu_y.pow(2), mu_x * mu_y
    var_x = blur(x * x) - mu_x2
    var_y = blur(y * y) - mu_y2
    cov = blur(x * y) - mu_xy
    c1, c2 = 0.01**2, 0.03**2
    ssim_map = ((2 * mu_xy + c1) * (2 * cov + c2)) / ((mu_x2 + mu_y2 + c1) * (var_x + var_y + c2))
    return ssim_map.mean()


def _binomial_blur(x: torch.Tensor) -> torch.Tensor:
    k = torch.tensor([[0.05, 0.25, 0.4, 0.25, 0.05]], dtype=x.dtype, device=x.device)
    c = x.shape[1]
    kernel = (k.t() @ k).unsqueeze(0).repeat(c, 1, 1, 1)
    return F.conv2d(F.pad(x, (2, 2, 2, 2), mode="replicate"), kernel, groups=c)


def laplacian_residual(x: torch.Tensor) -> torch.Tensor:
    """``x`` minus its blurred, decimated, zero-inserted (x4) and re-blurred copy."""
    filtered = _binomial_blur(x)
    upsampled = torch.zeros_like(filtered)
    upsampled[..., ::2, ::2] = filtered[..., ::2, ::2] * 4
    return x - _binomial_blur(upsampled)


def laplacian_edge_loss(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``mean((L(x) - L(y))**2)`` of the Laplacian residuals (unweighted)."""
    return F.mse_loss(laplacian_residual(x), laplacian_residual(y))


def fft_amplitude_loss(x: torch.Tensor, y: torch.Tensor, criterion: str = "l2") -> torch.Tensor:
    """Mean L2 (or L1) distance between ``|rfft2(x)|`` and ``|rfft2(y)|`` (``norm='backward'``)."""
    ax = torch.fft.rfft2(x, norm="backward").abs()
    ay = torch.fft.rfft2(y, norm="backward").abs()
    if criterion == "l2":
        return F.mse_loss(ax, ay)
    if criterion == "l1":
        return F.l1_loss(ax, ay)
    raise ValueError(f"fft_amplitude_loss: criterion must be 'l1' or 'l2', got {criterion!r}")
