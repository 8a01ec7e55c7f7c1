import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tae import boxes as B

coord = st.floats(-500, 500, allow_nan=False, allow_infinity=False)
size = st.floats(0.5, 400, allow_nan=False, allow_infinity=False)
box = st.tuples(coord, coord, size, size)
box_arrays = st.lists(box, min_size=1, max_size=16).map(lambda rows: np.array(rows, dtype=np.float64))


@given(box_arrays, box_arrays)
def test_iou_symmetric_and_bounded(a, b):
    n = min(len(a), len(b))
    a, b = a[:n], b[:n]
    ab, ba = B.iou(a, b), B.iou(b, a)
    np.testing.assert_allclose(ab, ba, rtol=0, atol=1e-12)
    assert ((ab >= 0) & (ab <= 1)).all()


@given(box_arrays)
def test_iou_with_itself_is_one(a):
    np.testing.assert_allclose(B.iou(a, a), 1.0, atol=1e-9)


@given(box_arrays)
def test_conversions_round_trip(a):
    np.testing.assert_allclose(B.xyxy_to_xywh(B.xywh_to_xyxy(a)), a, atol=1e-9)
    np.testing.assert_allclose(B.cxcywh_to_xywh(B.xywh_to_cxcywh(a)), a, atol=1e-9)


@settings(max_examples=50)
@given(box_arrays, st.floats(1, 2000), st.floats(1, 2000))
def test_clip_stays_inside(a, w, h):
    c = B.clip_to_image(a, w, h)
    x1, y1, x2, y2 = B.xywh_to_xyxy(c).T
    assert (x1 >= 0).all() and (y1 >= 0).all() and (x2 <= w + 1e-9).all() and (y2 <= h + 1e-9).all()
    assert (c[:, 2:] >= 0).all()


def test_iou_known_values():
    a = np.array([[0, 0, 10, 10], [0, 0, 10, 10], [0, 0, 10, 10]], float)
    b = np.array([[5, 0, 10, 10], [10, 0, 10, 10], [np.nan] * 4], float)
    out = B.iou(a, b)
    assert out[0] == pytest.approx(50 / 150)
    assert out[1] == 0.0
    assert np.isnan(out[2])


def test_zero_size_boxes_have_zero_iou():
    assert B.iou([0, 0, 0, 0], [0, 0, 0, 0]) == 0.0


def test_centre_conventions():
    b = np.array([10.0, 20.0, 4.0, 6.0])
    np.testing.assert_allclose(B.centres(b, "half"), [12.0, 23.0])
    np.testing.assert_allclose(B.centres(b, "half_minus_one"), [11.5, 22.5])
    # the -1 cancels in any centre difference; the conventions differ in the centres themselves
    # (what pysot-style masks of centres > 0 and clipping see), not in the distance
    assert B.centre_error(b, b + [3, 4, 0, 0]) == pytest.approx(5.0)
    d_half = B.centre_error(b, [10, 20, 8, 6], "half")
    d_minus = B.centre_error(b, [10, 20, 8, 6], "half_minus_one")
    assert d_half == pytest.approx(2.0) and d_minus == pytest.approx(2.0)


def test_validity_rules():
    b = np.array([[0, 5, 3, 3], [1, 1, 0, 3], [np.nan] * 4, [2, 2, 2, 2], [-1, 3, 4, 4]], float)
    assert B.valid_mask(b, "finite").tolist() == [True, True, False, True, True]
    assert B.valid_mask(b, "wh_positive").tolist() == [True, False, False, True, True]
    assert B.valid_mask(b, "all_positive").tolist() == [False, False, False, True, False]
    with pytest.raises(ValueError, match="unknown validity rule"):
        B.valid_mask(b, "bogus")


def test_normalized_centre_error():
    g = np.array([[0.0, 0.0, 10.0, 20.0]])
    p = np.array([[5.0, 0.0, 10.0, 20.0]])
    assert B.normalized_centre_error(p, g)[0] == pytest.approx(0.5)


def test_bad_shape_rejected():
    with pytest.raises(ValueError, match=r"shape \(N, 4\)"):
        B.as_boxes(np.zeros((3, 5)))


@given(box_arrays, box_arrays)
def test_centre_error_does_not_depend_on_convention(a, b):
    n = min(len(a), len(b))
    np.testing.assert_allclose(
        B.centre_error(a[:n], b[:n], "half"), B.centre_error(a[:n], b[:n], "half_minus_one"), atol=1e-9
    )


def test_clip_known_values():
    b = np.array([[-5, 2, 10, 4], [8, 8, 10, 10], [20, 20, 5, 5], [np.nan] * 4], float)
    out = B.clip_to_image(b, 12, 10)
    np.testing.assert_allclose(out[:3], [[0, 2, 5, 4], [8, 8, 4, 2], [12, 10, 0, 0]])
    assert np.isnan(out[3]).all()
    assert not B.valid_mask(out, "wh_positive")[2]  # a box clipped away counts as no box
