"""The edge-aware illumination smoothness loss shared by RUAS and SCI (their ``SmoothLoss``).

Both official ``loss.py`` files define the same 24-neighbour loss: for every pixel pair at one of 12
offsets (each listed twice, as ``a - b`` and ``b - a``) an L1 gradient of the output is weighted by
``exp(factor * sum_c (dYCbCr)**2)`` of the input. Two quirks are reproduced because the released
weights were trained with them:

* the "YCbCr" conversion reshapes the NCHW tensor with ``view(-1, 3)``, so it mixes three
  *consecutive memory values of one channel plane*, not the three channels of a pixel
  (``ycbcr_quirk=False`` converts each pixel's RGB instead);
* the exponent factor is ``-0.005`` in both (RUAS writes ``-1.0 / 2 * sigma * sigma`` with
  ``sigma = 0.1``, an operator-precedence slip; SCI ``-1 / (2 * sigma**2)`` with ``sigma = 10``).

They differ in the gradient norm: SCI takes the per-pixel L1 norm over channels
(``per_pixel=True``), RUAS one global ``mean |d|`` scalar per direction (``per_pixel=False``).
"""

from __future__ import annotations

import torch

_YCBCR_MATRIX = ((0.257, -0.148, 0.439), (0.564, -0.291, -0.368), (0.098, 0.439, -0.071))
_YCBCR_BIAS = (16.0 / 255.0, 128.0 / 255.0, 128.0 / 255.0)
# (row, column) offsets of the 12 distinct neighbour pairs within a 5x5 window.
_OFFSETS = ((1, 0), (0, 1), (1, 1), (1, -1), (2, 0), (0, 2), (2, 1), (2, -1), (1, 2), (1, -2), (2, 2), (2, -2))
SMOOTHNESS_FACTOR = -0.005


def official_ycbcr(x: torch.Tensor, quirk: bool = True) -> torch.Tensor:
    """The official ``rgb2yCbCr``: ``x.view(-1, 3) @ M + b`` on the raw NCHW memory (see module doc);
    ``quirk=False``: the same matrix applied to each pixel's (R, G, B)."""
    b, c, h, w = x.shape
    mat = torch.tensor(_YCBCR_MATRIX, dtype=x.dtype, device=x.device)
    bias = torch.tensor(_YCBCR_BIAS, dtype=x.dtype, device=x.device)
    if not quirk:
        return (x.permute(0, 2, 3, 1) @ mat + bias).permute(0, 3, 1, 2)
    return (x.contiguous().reshape(-1, 3) @ mat + bias).reshape(b, c, h, w)


def _pair(t: torch.Tensor, dy: int, dx: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Views ``t[p]`` and ``t[p + (dy, dx)]`` over every pixel p where both exist."""
    h, w = t.shape[-2:]
    x0, x1 = (0, w - dx) if dx >= 0 else (-dx, w)
    a = t[..., : h - dy, x0:x1]
    b = t[..., dy:, x0 + dx : x1 + dx]
    return a, b


def edge_aware_smoothness(
    guide: torch.Tensor,
    output: torch.Tensor,
    per_pixel: bool,
    factor: float = SMOOTHNESS_FACTOR,
    ycbcr_quirk: bool = True,
) -> torch.Tensor:
    """``SmoothLoss(input=guide, output=output)`` of SCI (``per_pixel=True``) or RUAS (``False``)."""
    ycc = official_ycbcr(guide, quirk=ycbcr_quirk)
    total = output.new_zeros(())
    for dy, dx in _OFFSETS:
        ga, gb = _pair(ycc, dy, dx)
        weight = torch.exp(((ga - gb) ** 2).sum(dim=1, keepdim=True) * factor)
        oa, ob = _pair(output, dy, dx)
        grad = (oa - ob).abs()
        grad = grad.sum(dim=1, keepdim=True) if per_pixel else grad.mean()
        # Each offset appears twice in the official sum (a - b and b - a give identical terms).
        total = total + 2.0 * (weight * grad).mean()
    return total
