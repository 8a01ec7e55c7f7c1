"""The Tracker interface, the OpenCV adapters, the online enhancer helper and external results."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from tae.boxes import iou
from tae.enhancers import Enhancer, load_enhancer
from tae.enhancers.online import OnlineEnhancer, quantise
from tae.errors import DataFormatError
from tae.trackers import Tracker, discover, make_tracker
from tae.trackers import opencv as cv_trackers
from tae.trackers.external import ExternalTracker, first_frame_convention, read_result_file

OPENCV = ("csrt", "kcf", "mosse", "medianflow", "tld", "boosting", "mil")


class RedGain(Enhancer):
    """Brightens channel 0 only, so channel-order mistakes are visible."""

    trainable = False

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat([x[:, :1] * 1.5 + 0.1, x[:, 1:]], dim=1)


def _moving_square(n: int = 8) -> tuple[list[np.ndarray], np.ndarray]:
    rng = np.random.default_rng(3)
    background = rng.integers(0, 80, (60, 80, 3)).astype(np.uint8)
    target = rng.integers(140, 256, (16, 18, 3)).astype(np.uint8)
    frames, gt = [], []
    for i in range(n):
        frame = background.copy()
        frame[20 + i:36 + i, 25 + 2 * i:43 + 2 * i] = target
        frames.append(frame)
        gt.append([25.0 + 2 * i, 20.0 + i, 18.0, 16.0])
    return frames, np.array(gt)


def test_registry_lists_every_opencv_tracker_and_external():
    assert set(OPENCV) | {"external"} <= set(discover())
    with pytest.raises(KeyError, match="unknown tracker 'nope'"):
        make_tracker("nope")


@pytest.mark.parametrize("name", OPENCV)
def test_opencv_tracker_follows_the_square_with_float_boxes(name):
    frames, gt = _moving_square()
    tracker = make_tracker(name)
    init = np.array([25.25, 20.5, 18.0, 16.0])
    first = tracker.init(frames[0], init)
    np.testing.assert_array_equal(first, init)  # legacy API: the float init box is kept as is
    boxes = [tracker.update(f) for f in frames[1:]]
    assert all(b.dtype == np.float64 and b.shape == (4,) and np.isfinite(b).all() for b in boxes)
    if name not in ("mosse", "tld"):  # both drift on an 80x60 toy frame; the others follow a clean square
        assert float(np.mean(iou(np.array(boxes), gt[1:]))) > 0.4


@pytest.mark.parametrize("name", [n for n in OPENCV if n not in cv_trackers.NOT_REPEATABLE])
def test_seeded_opencv_trackers_repeat_exactly(name):
    frames, _ = _moving_square(6)

    def run() -> np.ndarray:
        tracker = make_tracker(name, seed=5)
        return np.array([tracker.init(frames[0], [25.0, 20.0, 18.0, 16.0])] + [tracker.update(f) for f in frames[1:]])

    assert make_tracker(name).deterministic
    np.testing.assert_array_equal(run(), run())


class _FakeCV:
    def __init__(self, results):
        self.results = list(results)
        self.seen: list[np.ndarray] = []
        self.init_rect = None

    def init(self, image, rect):
        self.seen.append(image.copy())
        self.init_rect = rect
        return True

    def update(self, image):
        self.seen.append(image.copy())
        return self.results.pop(0)


def test_opencv_edge_converts_rgb_to_bgr_and_keeps_the_box_when_update_fails(monkeypatch):
    fake = _FakeCV([(True, (1.5, 2.0, 3.0, 4.0)), (False, (0.0, 0.0, 0.0, 0.0)), (True, (9.0, 9.0, 0.0, 2.0))])
    tracker = make_tracker("kcf")
    monkeypatch.setattr(cv_trackers, "create_cv2_tracker", lambda algorithm, api: fake)
    frame = np.zeros((10, 12, 3), np.uint8)
    frame[..., 0] = 200  # red in RGB
    tracker.init(frame, [1, 1, 4, 4])
    assert fake.seen[0][..., 2].min() == 200 and fake.seen[0][..., 0].max() == 0  # OpenCV got BGR
    np.testing.assert_array_equal(tracker.update(frame), [1.5, 2.0, 3.0, 4.0])
    assert tracker.last_ok
    np.testing.assert_array_equal(tracker.update(frame), [1.5, 2.0, 3.0, 4.0])  # ok=False: previous box
    assert not tracker.last_ok
    np.testing.assert_array_equal(tracker.update(frame), [1.5, 2.0, 3.0, 4.0])  # zero width: previous box


def test_new_api_rounds_the_init_box(monkeypatch):
    with pytest.raises(ValueError, match="only in the legacy API"):
        make_tracker("mosse", api="new")
    fake = _FakeCV([])
    tracker = make_tracker("csrt", api="new")
    monkeypatch.setattr(cv_trackers, "create_cv2_tracker", lambda algorithm, api: fake)
    tracker.init(np.zeros((20, 20, 3), np.uint8), [1.4, 2.6, 0.3, 5.5])
    assert fake.init_rect == (1, 3, 1, 6) and all(isinstance(v, int) for v in fake.init_rect)


def test_quantise_rounds_half_to_even():
    y = torch.tensor([0.5, 1.5, 2.5, 254.6, 300.0, -3.0]) / 255.0
    assert quantise(y).tolist() == [0, 2, 2, 255, 255, 0]


def test_online_enhancer_batches_and_single_images_agree_and_channel_order_is_applied():
    rng = np.random.default_rng(0)
    images = [rng.integers(0, 256, (9, 11, 3)).astype(np.uint8) for _ in range(3)] + [
        rng.integers(0, 256, (5, 7, 3)).astype(np.uint8)]
    online = OnlineEnhancer(RedGain(), batch_size=3)
    batched = online.enhance_images(images)
    for image, out in zip(images, batched, strict=True):
        np.testing.assert_array_equal(out, online(image))
        expected_red = np.round(np.clip(image[..., 0] / 255.0 * 1.5 + 0.1, 0, 1).astype(np.float32) * 255)
        assert np.abs(out[..., 0].astype(int) - expected_red).max() <= 1
        np.testing.assert_array_equal(out[..., 1:], image[..., 1:])
    as_bgr = OnlineEnhancer(RedGain(), channel_order="bgr")(images[0])  # the network sees BGR: blue changes
    np.testing.assert_array_equal(as_bgr[..., :2], images[0][..., :2])
    assert (as_bgr[..., 2] != images[0][..., 2]).any()


class _CropTracker(Tracker):
    """A crop-based tracker in miniature: it passes a BGR float crop through the crop hook."""

    enhancer_hooks = ("frame", "crops")

    def _init(self, frame_rgb, box):
        self.crop = self.enhance_crop(torch.from_numpy(frame_rgb[..., ::-1].copy()).permute(2, 0, 1)[None].float())

    def _update(self, frame_rgb):
        return np.zeros(4), True


@pytest.mark.parametrize(("order", "changed"), [("rgb", 2), ("bgr", 0)])
def test_crop_hook_converts_bgr_crops_for_the_enhancer(order, changed):
    tracker = _CropTracker()
    tracker.set_enhancer(OnlineEnhancer(RedGain(), channel_order=order), where="crops")
    frame = np.full((6, 6, 3), 100, np.uint8)
    tracker.init(frame, [0, 0, 2, 2])
    crop = tracker.crop[0]  # BGR, float 0-255
    expected = (100 / 255 * 1.5 + 0.1) * 255
    for channel in range(3):
        value = expected if channel == changed else 100.0
        assert torch.allclose(crop[channel], torch.tensor(value), atol=1e-3)
    assert tracker.enhance_seconds > 0
    with pytest.raises(ValueError, match="no 'crops' enhancer hook"):
        make_tracker("kcf").set_enhancer(OnlineEnhancer(RedGain()), where="crops")


def test_frame_hook_enhances_before_the_tracker_sees_the_frame(monkeypatch):
    fake = _FakeCV([])
    tracker = make_tracker("kcf")
    monkeypatch.setattr(cv_trackers, "create_cv2_tracker", lambda algorithm, api: fake)
    tracker.set_enhancer(OnlineEnhancer(RedGain()))
    tracker.init(np.full((4, 4, 3), 100, np.uint8), [0, 0, 2, 2])
    assert fake.seen[0][0, 0].tolist() == [100, 100, 176]  # BGR of the enhanced frame


def _write(path, lines):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(line + "\n" for line in lines))


def test_external_detects_pysot_shift_and_replays_boxes(tmp_path):
    gt0 = np.array([10.0, 20.0, 30.0, 40.0])
    _write(tmp_path / "car1.txt", ["10.5,20.5,30,40", "11.25,21,30,40", "nan,nan,nan,nan"])
    tracker = make_tracker("external", results_dir=str(tmp_path), label="SiamAPN++")
    tracker.begin_sequence("car1", 3)
    np.testing.assert_array_equal(tracker.init(None, gt0), [10.5, 20.5, 30, 40])
    np.testing.assert_array_equal(tracker.update(None), [11.25, 21, 30, 40])
    assert np.isnan(tracker.update(None)).all() and not tracker.last_ok
    assert tracker.report["first_frame"] == "pysot_shift" and tracker.report["delimiter"] == ","
    assert tracker.label == "SiamAPN++" and tracker.recorded_times() is None
    replaced = ExternalTracker(str(tmp_path), first_frame="gt")
    replaced.begin_sequence("car1", 3)
    np.testing.assert_array_equal(replaced.init(None, gt0), gt0)


def test_external_reads_tab_separated_pytracking_files_and_got10k_layout(tmp_path):
    _write(tmp_path / "a.txt", ["10\t20\t30\t40", "12\t21\t30\t40"])
    _write(tmp_path / "a_time.txt", ["0.01", "0.02"])
    _write(tmp_path / "b" / "b_001.txt", ["10.000,20.000,30.000,40.000", "1,2,3,4"])
    tracker = ExternalTracker(str(tmp_path))
    tracker.begin_sequence("a", 2)
    tracker.init(None, [10.4, 20.7, 30, 40])
    assert tracker.report["delimiter"] == "\\t" and tracker.report["first_frame"] == "int"
    np.testing.assert_array_equal(tracker.recorded_times(), [0.01, 0.02])
    tracker.begin_sequence("b", 2)
    tracker.init(None, [10, 20, 30, 40])
    assert tracker.report["first_frame"] == "gt" and tracker.report["source"].endswith("b/b_001.txt")
    assert first_frame_convention(np.array([1.0, 2, 3, 4]), np.array([5.0, 2, 3, 4])) == "other"


def test_external_errors_name_the_file_and_line(tmp_path):
    _write(tmp_path / "s.txt", ["1,2,3,4", "1,2,3"])
    with pytest.raises(DataFormatError, match=r"s\.txt:2: 3 values"):
        read_result_file(tmp_path / "s.txt")
    _write(tmp_path / "t.txt", ["1,2,3,4", "1,2,x,4"])
    with pytest.raises(DataFormatError, match=r"t\.txt:2: non-numeric"):
        read_result_file(tmp_path / "t.txt")
    _write(tmp_path / "u.txt", ["1,2,3,4"] * 3)
    tracker = ExternalTracker(str(tmp_path))
    with pytest.raises(DataFormatError, match=r"u\.txt: 3 lines but the sequence has 5 frames"):
        tracker.begin_sequence("u", 5)
    with pytest.raises(DataFormatError, match="no result file for sequence 'v'"):
        tracker.begin_sequence("v", 5)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 9), st.integers(1, 9), st.integers(0, 2**31 - 1))
def test_identity_enhancer_round_trips_every_uint8_image_exactly(h, w, seed):
    image = np.random.default_rng(seed).integers(0, 256, (h, w, 3)).astype(np.uint8)
    image.flat[:3] = [0, 255, 128]
    online = OnlineEnhancer(load_enhancer("none"))
    np.testing.assert_array_equal(online(image), image)
    crops = torch.from_numpy(image).permute(2, 0, 1)[None].float()
    torch.testing.assert_close(online.enhance_crops(crops), crops, atol=1e-4, rtol=0)
