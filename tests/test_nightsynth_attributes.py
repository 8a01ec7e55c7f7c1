"""NightSynth attributes and ground truth on constructed trajectories."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tae.data.nightsynth.attributes import Track, compute_attributes, ground_truth

SIZE = (1920, 1080)


def make_track(n: int = 40, boxes: np.ndarray | None = None, **changes) -> Track:
    """A target at rest in the middle of a 1080p frame, fully visible, evenly lit, alone."""
    if boxes is None:
        n = len(next((v for v in changes.values() if isinstance(v, np.ndarray)), np.zeros(n)))
        boxes = np.tile([900.0, 500.0, 60.0, 40.0], (n, 1))
    n = len(boxes)
    fields = {
        "boxes": boxes,
        "frame_size": SIZE,
        "visible": np.ones(n),
        "illumination": np.ones(n),
        "neighbours": np.zeros(n, int),
        "same_class": np.zeros(n, int),
        "camera_yaw": np.zeros(n),
        "view_azimuth": np.zeros(n),
    }
    fields.update(changes)
    return Track(**fields)


def only(attributes: dict[str, bool]) -> set[str]:
    return {k for k, v in attributes.items() if v}


def test_static_target_has_no_attribute():
    assert only(compute_attributes(make_track())) == set()


def test_shrinking_target_gets_sv_not_arc():
    scale = np.linspace(1.0, 0.4, 40)[:, None]
    boxes = np.c_[900 - 60 * scale, 500 - 40 * scale, 120 * scale, 80 * scale]  # centre fixed
    assert only(compute_attributes(make_track(boxes=boxes))) == {"SV"}


def test_sv_threshold_is_half_and_double():
    at_half = np.tile([900.0, 500.0, 60.0, 40.0], (10, 1))
    at_half[5:, 2:] *= 0.51
    assert not compute_attributes(make_track(boxes=at_half))["SV"]
    at_half[5:, 2:] *= 0.9
    assert compute_attributes(make_track(boxes=at_half))["SV"]


def test_turning_box_gets_arc():
    boxes = np.tile([900.0, 500.0, 60.0, 40.0], (20, 1))
    boxes[10:] = [915.0, 480.0, 30.0, 80.0]  # same centre; aspect 1.5 → 0.375: ratio 0.25; area unchanged
    assert only(compute_attributes(make_track(boxes=boxes))) == {"ARC"}


def test_pushed_out_of_view_gets_ov_and_nan_rows():
    boxes = np.tile([900.0, 500.0, 60.0, 40.0], (30, 1))
    boxes[:, 0] = 900 + np.r_[np.arange(15) * 5, np.full(15, 1200.0)]  # slides right, then beyond the edge
    boxes[10:15, 0] = [1880, 1900, 1910, 1930, 1950]
    track = make_track(boxes=boxes)
    gt = ground_truth(track)
    assert np.isnan(gt[13:]).all() and np.isfinite(gt[:13]).all()
    np.testing.assert_allclose(gt[11], [1900, 500, 20, 40])  # clipped to the frame
    assert compute_attributes(track)["OV"]
    assert compute_attributes(track)["TFD"]  # 1880 - 900 - 45 jump between frames 9 and 10


def test_full_and_partial_occlusion():
    visible = np.ones(30)
    visible[10:15] = 0.5
    attributes = compute_attributes(make_track(visible=visible))
    assert only(attributes) == {"POC"}
    visible[15:18] = 0.0
    track = make_track(visible=visible)
    assert only(compute_attributes(track)) == {"POC", "FOC"}
    assert np.isnan(ground_truth(track)[15:18]).all() and np.isfinite(ground_truth(track)[18:]).all()


def test_fast_displacement_threshold_scales_with_frame_width():
    boxes = np.tile([100.0, 100.0, 60.0, 40.0], (10, 1))
    boxes[:, 0] += np.arange(10) * 19.0
    assert not compute_attributes(make_track(boxes=boxes))["TFD"]
    boxes[:, 0] = 100 + np.arange(10) * 21.0
    assert compute_attributes(make_track(boxes=boxes))["TFD"]
    small = boxes / 3  # the same motion rendered at 640×360 is 7 px per frame: still fast
    assert compute_attributes(make_track(boxes=small, frame_size=(640, 360)))["TFD"]


def test_low_resolution():
    boxes = np.tile([900.0, 500.0, 30.0, 30.0], (10, 1))  # 900 px² < 1000
    assert only(compute_attributes(make_track(boxes=boxes))) == {"LR"}
    boxes[:, 2:] = 32.0
    assert not compute_attributes(make_track(boxes=boxes))["LR"]


def test_illumination_variation_from_the_light_track():
    light = np.ones(60)
    light[2:4] = 5.0  # one lamp flashing past: averaged away
    assert not compute_attributes(make_track(n=60, illumination=light))["IV"]
    light[30:] = 0.2  # the lights go down for good
    assert only(compute_attributes(make_track(n=60, illumination=light))) == {"IV"}


def test_camera_rotation_and_viewpoint():
    yaw = np.radians(np.r_[np.zeros(10), np.arange(1, 11) * 3.0, np.full(10, 30.0)])
    assert only(compute_attributes(make_track(n=30, camera_yaw=yaw))) == {"CR"}
    azimuth = np.radians(np.linspace(0, 90, 30))  # the target turns a corner
    assert only(compute_attributes(make_track(n=30, view_azimuth=azimuth))) == {"AV"}


def test_distractors_give_sob_and_bc():
    same = np.zeros(30, int)
    same[:10] = 1
    assert only(compute_attributes(make_track(n=30, same_class=same, neighbours=same))) == {"SOB"}
    crowd = np.full(30, 4)
    assert only(compute_attributes(make_track(n=30, neighbours=crowd))) == {"BC"}


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-200, 2100), st.floats(-200, 1300), st.floats(1, 400), st.floats(1, 400)), min_size=2, max_size=30),
    st.lists(st.floats(0, 1), min_size=30, max_size=30),
)
def test_ground_truth_is_inside_the_frame_or_nan(rows, visible):
    boxes = np.array(rows)
    track = make_track(boxes=boxes, visible=np.array(visible[: len(rows)]))
    gt = ground_truth(track)
    ok = np.isfinite(gt).all(axis=1)
    assert np.isnan(gt[~ok]).all()
    assert (gt[ok, 0] >= 0).all() and (gt[ok, 0] + gt[ok, 2] <= SIZE[0] + 1e-9).all()
    assert (gt[ok, 2] >= 1).all() and (gt[ok, 3] >= 1).all()
    assert (track.visible[ok] >= 0.05).all()
    assert set(compute_attributes(track)) == {"ARC", "BC", "CR", "TFD", "FOC", "IV", "LR", "OV", "POC", "SOB", "SV", "AV"}
