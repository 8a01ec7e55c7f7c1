"""Classical enhancers: each equals the OpenCV recipe applied to the 8-bit BGR frame."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from tae.enhancers import load_enhancer


def frames(seed: int, n: int = 2, h: int = 37, w: int = 53) -> np.ndarray:
    rng = np.random.default_rng(seed)
    dark = (rng.random((n, h, w, 3)) ** 3 * 120).astype(np.uint8)
    dark[:, :5, :5] = 0
    dark[:, -2:, -2:] = 255
    return dark


def as_batch(rgb: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(rgb).permute(0, 3, 1, 2).float() / 255.0


def as_uint8(x: torch.Tensor) -> np.ndarray:
    out = (x * 255.0).permute(0, 2, 3, 1).numpy()
    assert np.allclose(out, out.round(), atol=1e-3), "classical outputs are 8-bit levels"
    return out.round().astype(np.uint8)


def opencv_on_bgr(rgb: np.ndarray, to_space: int, from_space: int, channel_op) -> np.ndarray:
    """The textbook OpenCV pipeline on an 8-bit BGR frame, returned as RGB."""
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    converted = cv2.cvtColor(bgr, to_space)
    converted[..., 0] = channel_op(np.ascontiguousarray(converted[..., 0]))
    return cv2.cvtColor(cv2.cvtColor(converted, from_space), cv2.COLOR_BGR2RGB)


def test_none_is_identity():
    x = as_batch(frames(0))
    model = load_enhancer("none")
    assert torch.equal(model(x), x) and model.param_count == 0 and not model.trainable


def test_he_equals_equalize_hist_on_y():
    rgb = frames(1)
    ours = as_uint8(load_enhancer("he")(as_batch(rgb)))
    for i in range(len(rgb)):
        ref = opencv_on_bgr(rgb[i], cv2.COLOR_BGR2YCrCb, cv2.COLOR_YCrCb2BGR, cv2.equalizeHist)
        assert np.array_equal(ours[i], ref)


@pytest.mark.parametrize("space", ["lab", "ycrcb"])
@pytest.mark.parametrize(("clip", "grid"), [(2.0, 8), (4.0, (4, 6))])
def test_clahe_equals_opencv(space, clip, grid):
    rgb = frames(2)
    ours = as_uint8(load_enhancer("clahe", clip_limit=clip, tile_grid=grid, space=space)(as_batch(rgb)))
    tiles = (grid, grid) if isinstance(grid, int) else grid
    clahe = cv2.createCLAHE(clipLimit=clip, tileGridSize=tiles)
    to_space, from_space = {
        "lab": (cv2.COLOR_BGR2LAB, cv2.COLOR_LAB2BGR),
        "ycrcb": (cv2.COLOR_BGR2YCrCb, cv2.COLOR_YCrCb2BGR),
    }[space]
    for i in range(len(rgb)):
        assert np.array_equal(ours[i], opencv_on_bgr(rgb[i], to_space, from_space, clahe.apply))


@settings(max_examples=25, deadline=None)
@given(gamma=st.floats(0.2, 3.0), seed=st.integers(0, 10_000))
def test_gamma_is_the_rounded_power_table(gamma, seed):
    rgb = frames(seed, n=1, h=9, w=11)
    ours = as_uint8(load_enhancer("gamma", gamma=gamma)(as_batch(rgb)))
    expected = np.clip(np.round(255.0 * (rgb / 255.0) ** gamma), 0, 255).astype(np.uint8)
    assert np.array_equal(ours, expected)


def test_gamma_default_brightens():
    model = load_enhancer("gamma")
    assert model.gamma == 0.5
    x = as_batch(frames(3))
    assert (model(x) >= x).all() and model(x).mean() > x.mean()


@pytest.mark.parametrize("name", ["gamma", "he", "clahe"])
def test_batchwise_odd_sizes_and_rounding(name):
    model = load_enhancer(name)
    rgb = frames(4, n=3, h=31, w=17)
    x = as_batch(rgb)
    out = model(x)
    assert out.shape == x.shape and out.dtype == torch.float32 and 0 <= out.min() and out.max() <= 1
    assert torch.equal(out[1:2], model(x[1:2]))
    # A float input between levels is treated as the rounded 8-bit frame.
    assert torch.equal(model((x + 0.4 / 255).clamp(0, 1)), out)


@pytest.mark.parametrize(
    ("name", "options", "message"),
    [
        ("gamma", {"gamma": 0}, "positive exponent"),
        ("clahe", {"space": "hsv"}, "space"),
        ("clahe", {"tile_grid": 0}, "tile_grid"),
        ("clahe", {"clip_limit": -1}, "clip_limit"),
    ],
)
def test_bad_options(name, options, message):
    with pytest.raises(ValueError, match=message):
        load_enhancer(name, **options)


@pytest.mark.parametrize("name", ["none", "gamma", "he", "clahe"])
def test_not_trainable(name):
    model = load_enhancer(name)
    assert not model.trainable
    with pytest.raises(NotImplementedError, match="not trainable"):
        model.training_loss({"low": torch.zeros(1, 3, 8, 8)})
