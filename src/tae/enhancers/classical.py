"""Classical baselines: identity (``none``), gamma correction, histogram equalisation and CLAHE.

Each one works as if applied to the 8-bit frame: the float batch is rounded to uint8
(``round(255 x)``, exact for frames read as ``uint8 / 255``), transformed with a 256-entry table
or OpenCV, and returned as ``uint8 / 255``. OpenCV's colour conversions are told the channels are
RGB, so no BGR frame is ever formed. None of them has parameters or can be trained.
"""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np
import torch

from tae.enhancers.base import Enhancer, register


def to_uint8_images(x: torch.Tensor) -> np.ndarray:
    """``(B, 3, H, W)`` float in [0, 1] → ``(B, H, W, 3)`` uint8, rounding like an 8-bit writer."""
    return (x.detach().clamp(0.0, 1.0) * 255.0).round().to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()


def from_uint8_images(images: np.ndarray, like: torch.Tensor) -> torch.Tensor:
    """``(B, H, W, 3)`` uint8 → float ``(B, 3, H, W)`` in [0, 1] on ``like``'s device and dtype."""
    t = torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2)
    return t.to(device=like.device, dtype=like.dtype) / 255.0


class ClassicalEnhancer(Enhancer):
    """A fixed per-image uint8 transform; subclasses implement ``transform_image(rgb_uint8)``."""

    trainable: ClassVar[bool] = False

    def transform_image(self, rgb: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        images = to_uint8_images(x)
        return from_uint8_images(np.stack([self.transform_image(im) for im in images]), x)


@register("none")
class Identity(Enhancer):
    """No enhancement: the input, unchanged (the "w/o enhancer" rows of every table)."""

    trainable: ClassVar[bool] = False

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        return x


@register("gamma")
class Gamma(ClassicalEnhancer):
    """Gamma correction ``out = in ** gamma`` through a rounded 256-entry table (``cv2.LUT``).

    ``gamma < 1`` brightens; the default 0.5 sits in the 0.4-0.5 range used for night scenes.
    Channel-symmetric, so RGB or BGR input gives the same result.
    """

    def __init__(self, gamma: float = 0.5) -> None:
        super().__init__()
        if not gamma > 0:
            raise ValueError(f"gamma: expected a positive exponent, got {gamma}")
        self.gamma = float(gamma)
        levels = np.arange(256, dtype=np.float64) / 255.0
        self.table = np.clip(np.round(255.0 * levels**self.gamma), 0, 255).astype(np.uint8)

    def transform_image(self, rgb: np.ndarray) -> np.ndarray:
        return cv2.LUT(rgb, self.table)

    def extra_repr(self) -> str:
        return f"gamma={self.gamma}"


@register("he")
class HistogramEqualisation(ClassicalEnhancer):
    """``cv2.equalizeHist`` on Y of YCrCb (8-bit single channel, as OpenCV requires); chroma kept."""

    def transform_image(self, rgb: np.ndarray) -> np.ndarray:
        ycrcb = cv2.cvtColor(rgb, cv2.COLOR_RGB2YCrCb)
        ycrcb[..., 0] = cv2.equalizeHist(np.ascontiguousarray(ycrcb[..., 0]))
        return cv2.cvtColor(ycrcb, cv2.COLOR_YCrCb2RGB)


_LUMA_SPACES = {
    "lab": (cv2.COLOR_RGB2LAB, cv2.COLOR_LAB2RGB),
    "ycrcb": (cv2.COLOR_RGB2YCrCb, cv2.COLOR_YCrCb2RGB),
}


@register("clahe")
class CLAHE(ClassicalEnhancer):
    """OpenCV CLAHE on the lightness channel (L of LAB, or Y of YCrCb) of the 8-bit image.

    Defaults ``clip_limit=2.0``, ``tile_grid=8`` (8x8 tiles) are the usual practical setting;
    OpenCV's own defaults are clip 40 with 8x8 tiles.
    """

    def __init__(self, clip_limit: float = 2.0, tile_grid: int | tuple[int, int] = 8, space: str = "lab") -> None:
        super().__init__()
        if space not in _LUMA_SPACES:
            raise ValueError(f"clahe space: expected one of {sorted(_LUMA_SPACES)}, got {space!r}")
        grid = (tile_grid, tile_grid) if isinstance(tile_grid, int) else tuple(tile_grid)
        if len(grid) != 2 or min(grid) < 1:
            raise ValueError(f"clahe tile_grid: expected a positive int or (cols, rows), got {tile_grid!r}")
        if not clip_limit > 0:
            raise ValueError(f"clahe clip_limit: expected a positive number, got {clip_limit}")
        self.clip_limit, self.tile_grid, self.space = float(clip_limit), (int(grid[0]), int(grid[1])), space
        self._clahe = cv2.createCLAHE(clipLimit=self.clip_limit, tileGridSize=self.tile_grid)

    def transform_image(self, rgb: np.ndarray) -> np.ndarray:
        forward, backward = _LUMA_SPACES[self.space]
        converted = cv2.cvtColor(rgb, forward)
        converted[..., 0] = self._clahe.apply(np.ascontiguousarray(converted[..., 0]))
        return cv2.cvtColor(converted, backward)

    def extra_repr(self) -> str:
        return f"clip_limit={self.clip_limit}, tile_grid={self.tile_grid}, space={self.space!r}"
