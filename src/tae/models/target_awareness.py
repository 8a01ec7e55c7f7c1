"""Measures of TAE's claim (paper §2): the target is enhanced more than a global curve would,
the background conservatively, without amplifying its noise.

All functions take the enhancer's input ``x`` on the exact 8-bit grid (``uint8 / 255``, what a
tracker's crop or frame is), its output ``y`` (clamped to [0, 1] here) and the box region
``inside`` ``(B, 1, H, W)`` bool; images without box pixels (or without background pixels) are
left out of the means.

* **Target-aware gain** (``target_aware_gain``): per image and channel, the best global tone
  curve in the least-squares sense is the mean output at each of the 256 input levels; the
  residual ``y - curve[level(x)]`` is what no global curve can produce. TAG is the mean residual
  inside the box minus the mean residual outside, averaged over channels and images. Any global
  curve (also one chosen per image, like the GPP's weights) scores exactly 0; a brighter target
  in the input does not count, because the curve is compared level by level.
* **Background noise amplification** (``noise_amplification``): the high-pass of the luma
  (``L - box3x3(L)``, reflect-padded), its standard deviation over low-texture background pixels
  (outside the box, local input gradient energy at most the background median), output / input.
* **Objectness IoU** (``mask_iou``): per image, the IoU of ``O > 0.5`` with the box region (1
  where both are empty), averaged over images.

``region_measures`` gives these with the mean mask M inside and outside the box: what TAE's
validation (``TAE.validation_metrics``) and the tracking diagnostics (``tae.trackers.diagnostics``)
both report.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

LEVELS = 256


def input_levels(x: torch.Tensor) -> torch.Tensor:
    """``(B, C, H, W)`` int64 8-bit levels of ``x``; raises unless ``x`` lies on the ``k / 255`` grid."""
    scaled = x * (LEVELS - 1)
    levels = torch.round(scaled)
    if float((scaled - levels).abs().max()) > 1e-3 or float(levels.min()) < 0 or float(levels.max()) > LEVELS - 1:
        raise ValueError("target-aware gain needs 8-bit inputs (values k/255 in [0, 1]); quantise x first")
    return levels.long()


def quantise_input(x: torch.Tensor) -> torch.Tensor:
    """``round(clamp(x) * 255) / 255``: the 8-bit image a tracker would hand the enhancer."""
    return torch.round(x.clamp(0.0, 1.0) * (LEVELS - 1)) / (LEVELS - 1)


def global_curve_residual(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``y`` minus the per-image, per-channel mean of ``y`` at each 8-bit level of ``x``."""
    b, c = x.shape[:2]
    levels = input_levels(x).flatten(2)  # (B, C, N)
    flat_y = y.to(torch.float64).flatten(2)
    offsets = (torch.arange(b * c, device=x.device) * LEVELS).view(b, c, 1)
    index = (levels + offsets).flatten()
    sums = torch.zeros(b * c * LEVELS, dtype=torch.float64, device=x.device).index_add_(0, index, flat_y.flatten())
    counts = torch.zeros_like(sums).index_add_(0, index, torch.ones_like(flat_y.flatten()))
    curve = sums / counts.clamp(min=1)
    return (flat_y - curve[index].view_as(flat_y)).view(y.shape)


def _region_means(values: torch.Tensor, inside: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per-image means of ``values`` (B, C, H, W) inside and outside, and which images have both."""
    inside = inside.expand_as(values).to(values.dtype)
    n_in, n_out = inside.sum(dim=(1, 2, 3)), (1 - inside).sum(dim=(1, 2, 3))
    mean_in = (values * inside).sum(dim=(1, 2, 3)) / n_in.clamp(min=1)
    mean_out = (values * (1 - inside)).sum(dim=(1, 2, 3)) / n_out.clamp(min=1)
    return mean_in, mean_out, (n_in > 0) & (n_out > 0)


def target_aware_gain(x: torch.Tensor, y: torch.Tensor, inside: torch.Tensor) -> torch.Tensor:
    """TAG (module docstring): mean over images with box and background pixels; NaN if none."""
    residual = global_curve_residual(x, y.clamp(0.0, 1.0))
    mean_in, mean_out, ok = _region_means(residual, inside)
    return (mean_in - mean_out)[ok].mean().to(torch.float32)


def _high_pass(luma: torch.Tensor) -> torch.Tensor:
    return luma - F.avg_pool2d(F.pad(luma, (1, 1, 1, 1), mode="reflect"), 3, stride=1)


def noise_amplification(x: torch.Tensor, y: torch.Tensor, inside: torch.Tensor) -> torch.Tensor:
    """Background high-pass std ratio output / input (module docstring); mean over images, NaN if none."""
    lx, ly = x.mean(dim=1, keepdim=True), y.clamp(0.0, 1.0).mean(dim=1, keepdim=True)
    hx, hy = _high_pass(lx), _high_pass(ly)
    # texture = local input gradient energy, smoothed so a noisy pixel does not define it alone
    texture = F.avg_pool2d(F.pad(hx**2, (3, 3, 3, 3), mode="reflect"), 7, stride=1)
    ratios = []
    for i in range(x.shape[0]):
        background = ~inside[i, 0]
        if int(background.sum()) < 2:
            continue
        flat = texture[i, 0][background]
        calm = background & (texture[i, 0] <= flat.median())
        sx, sy = hx[i, 0][calm].std(), hy[i, 0][calm].std()
        if float(sx) > 0:
            ratios.append(sy / sx)
    if not ratios:
        return torch.tensor(float("nan"))
    return torch.stack(ratios).mean()


def mask_iou(prob: torch.Tensor, inside: torch.Tensor) -> torch.Tensor:
    """Mean over images of the IoU of ``prob > 0.5`` (B, 1, H, W) with ``inside`` (1 where both are empty)."""
    pred = prob > 0.5
    inter = (pred & inside).flatten(1).sum(1).float()
    union = (pred | inside).flatten(1).sum(1).float()
    return torch.where(union > 0, inter / union.clamp(min=1), torch.ones_like(union)).mean()


def region_measures(x: torch.Tensor, y: torch.Tensor, inside: torch.Tensor, mask: torch.Tensor | None = None,
                    objectness: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """``tag`` and ``noise_amplification`` of output ``y`` for 8-bit input ``x`` with box region
    ``inside`` (where the images have box and background pixels); with the enhancer's mask M
    (any channel count) ``mask_inside``/``mask_outside`` (channel-mean M over the box / background
    pixels of all images) and ``mask_contrast``; with O ``objectness_iou`` (``mask_iou``)."""
    out: dict[str, torch.Tensor] = {}
    has_in, has_out = bool(inside.any()), bool((~inside).any())
    if mask is not None:
        m = mask.mean(dim=1, keepdim=True)
        if has_in:
            out["mask_inside"] = m[inside].mean()
        if has_out:
            out["mask_outside"] = m[~inside].mean()
        if has_in and has_out:
            out["mask_contrast"] = out["mask_inside"] - out["mask_outside"]
    if has_in and has_out:
        out["tag"] = target_aware_gain(x, y, inside)
        out["noise_amplification"] = noise_amplification(x, y, inside)
    if objectness is not None:
        out["objectness_iou"] = mask_iou(objectness, inside)
    return out
