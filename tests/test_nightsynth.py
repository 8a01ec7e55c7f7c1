"""NightSynth: determinism, layout, frame alignment, box/mask agreement and night statistics (tiny preset)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from tae.data import load_index, write_index
from tae.data.nightsynth import ATTRIBUTE_NAMES, CATEGORIES, build_benchmark, plan_sequences
from tae.data.nightsynth.attributes import ground_truth
from tae.data.nightsynth.night import luma_statistics
from tae.data.nightsynth.presets import resolve_preset
from tae.data.nightsynth.render import SequenceRenderer
from tae.errors import DataFormatError

SHORT = {"min_length": 6, "max_length": 6, "n_train": 1, "n_test": 2, "texture_size": 512}


def _digest(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("nightsynth") / "tiny"
    return build_benchmark(root, preset="tiny", seed=0)


def test_layout_and_benchmark(tiny):
    root = tiny.root
    assert set(tiny.splits) == {"train", "test"}
    assert tiny.attribute_names == ATTRIBUTE_NAMES
    assert (root / "splits" / "train.txt").read_text().split() == tiny.splits["train"]
    for seq in tiny:
        assert seq.category in CATEGORIES
        assert seq.name.startswith(seq.category.lower().replace("-", "_") + "_")
        assert set(seq.attributes) == set(ATTRIBUTE_NAMES)
        assert seq.frame_size == (256, 144) and seq.fps == 30
        assert len(seq) == 20 and np.isfinite(seq.gt[0]).all()
        assert (root / "anno" / f"{seq.name}.txt").read_text().count("\n") == len(seq)
        assert set(seq.extra_frames) == {"high", "low2", "light"}
        for modality, paths in seq.extra_frames.items():  # frame for frame, same size
            assert [p.stem for p in paths] == [p.stem for p in seq.frames]
            assert seq.extra_frame(modality, 3).shape == seq.frame(3).shape == (144, 256, 3)


def test_index_round_trip(tiny, tmp_path):
    write_index(tiny, tmp_path / "index.json")
    loaded = load_index(tmp_path / "index.json")
    assert loaded.splits == tiny.splits
    for seq in tiny:
        other = loaded[seq.name]
        np.testing.assert_array_equal(other.gt, seq.gt)
        assert other.attributes == seq.attributes and other.category == seq.category
        assert other.extra_frames == seq.extra_frames


def test_second_shot_is_independent_and_aligned(tiny):
    seq = tiny.split("test")[0]
    night, low2, high = seq.frame(5).astype(float), seq.extra_frame("low2", 5).astype(float), seq.extra_frame("high", 5).astype(float)
    assert not np.array_equal(night, low2)
    # Same scene: the two night shots correlate far better with each other than with a shifted copy.
    corr = np.corrcoef(night.ravel(), low2.ravel())[0, 1]
    shifted = np.corrcoef(night[:, 8:].ravel(), low2[:, :-8].ravel())[0, 1]
    assert corr > 0.5 and corr > shifted + 0.1
    assert high.mean() > 1.5 * night.mean()  # the clean frame is the normal-light one (this night is a bright one)


def test_deterministic_whatever_n_jobs(tmp_path):
    a = build_benchmark(tmp_path / "a", preset="tiny", seed=3, n_jobs=1, **SHORT)
    b = build_benchmark(tmp_path / "b", preset="tiny", seed=3, n_jobs=2, **SHORT)
    c = build_benchmark(tmp_path / "c", preset="tiny", seed=4, n_jobs=1, **SHORT)
    assert _digest(a.root) == _digest(b.root)
    assert _digest(a.root) != _digest(c.root)


def test_resume_and_regenerate(tmp_path):
    root = tmp_path / "r"
    first = build_benchmark(root, preset="tiny", seed=1, **SHORT)
    digest = _digest(root)
    victim = first.split("train")[0].name
    (root / "meta" / f"{victim}.json").unlink()  # as if killed before this sequence was published
    (root / "data_seq" / victim / "000002.jpg").unlink()
    build_benchmark(root, preset="tiny", seed=1, **SHORT)
    assert _digest(root) == digest
    other = build_benchmark(root, preset="tiny", seed=2, **SHORT)  # other parameters: regenerated
    assert _digest(other.root) != digest


def test_refuses_foreign_folder(tmp_path):
    (tmp_path / "notes.txt").write_text("not ours")
    with pytest.raises(DataFormatError, match="refusing"):
        build_benchmark(tmp_path, preset="tiny")


def test_unknown_preset_and_option():
    with pytest.raises(ValueError, match="preset"):
        resolve_preset("huge")
    with pytest.raises(ValueError, match="option"):
        resolve_preset("tiny", widht=3)


def test_large_plan_follows_darksot():
    plan = plan_sequences(resolve_preset("large"), seed=0)
    assert sum(e["split"] == "train" for e in plan) == 192 and sum(e["split"] == "test" for e in plan) == 76
    cars = [e for e in plan if e["category"] == "Car"]
    assert sum(e["split"] == "train" for e in cars) == 46 and sum(e["split"] == "test" for e in cars) == 18
    assert len({e["name"] for e in plan}) == 268


def _mask_box(alpha: np.ndarray) -> np.ndarray:
    """Sub-pixel bounding box of a coverage mask: an edge column/row covered a fraction c adds c."""
    cols, rows = alpha.max(axis=0), alpha.max(axis=1)
    xs, ys = np.flatnonzero(cols > 0), np.flatnonzero(rows > 0)
    x0 = xs[0] + 1 - cols[xs[0]]
    x1 = xs[-1] + cols[xs[-1]]
    y0 = ys[0] + 1 - rows[ys[0]]
    y1 = ys[-1] + rows[ys[-1]]
    return np.array([x0, y0, x1 - x0, y1 - y0])


def test_boxes_agree_with_rendered_mask():
    """Where the target is visible and at least 16 px on its short side, the annotated box and the
    bounding box of the rendered (supersampled) target coverage have IoU >= 0.95."""
    from tae.boxes import iou

    preset = resolve_preset("tiny", width=768, height=432)
    checked = 0
    for index, category in enumerate(["Car", "Bus", "Truck", "People", "Van"]):
        renderer = SequenceRenderer(preset, seed=5, index=index, category=category, length=8)
        masks = [frame.target_alpha for frame in renderer.track_and_frames()]
        for box, alpha in zip(ground_truth(renderer.track), masks):
            if np.isfinite(box).all() and min(box[2:]) >= 16:
                assert iou(box[None], _mask_box(alpha)[None])[0] >= 0.95
                checked += 1
    assert checked >= 10


def test_tiny_luma_statistics_near_real_night(tiny):
    stats = luma_statistics(seq.frame(i) for seq in tiny for i in range(0, len(seq), 2))
    # Real DarkTrack2021 first frames: mean luma median 23.5 (p10 11.6, p90 45.9), 62 % below 20,
    # 99th percentile 134, log-average 0.058 (reference/datasets.md §5). Bands are loose: 4 sequences.
    assert 10 <= stats["mean_luma_median"] <= 40
    assert 0.35 <= stats["below_20_median"] <= 0.85
    assert 60 <= stats["p99_luma_median"] <= 250
    assert 0.01 <= stats["log_average_median"] <= 0.15


def test_dataset_config_keys_are_accepted(tmp_path):
    with pytest.raises(ValueError, match="nightsynth"):
        build_benchmark(tmp_path / "x", preset="tiny", name="synth", format="darksot")


def test_default_plan_sizes_the_embedded_study():
    """9 test sequences (one per class) of 216-270 frames, 18 train sequences of 50-90."""
    plan = plan_sequences(resolve_preset("default"), seed=0)
    test = [e for e in plan if e["split"] == "test"]
    train = [e for e in plan if e["split"] == "train"]
    assert sorted(e["category"] for e in test) == sorted(CATEGORIES) and len(train) == 18
    assert all(216 <= e["length"] <= 270 for e in test) and all(50 <= e["length"] <= 90 for e in train)
    assert 2000 <= sum(e["length"] for e in test) <= 2500
    with pytest.raises(ValueError, match="train split"):
        resolve_preset("default", train_min_length=100, train_max_length=60)


def test_the_pilot_keeps_a_moving_target_in_view_but_lets_it_wander():
    """A car driving straight for 10 s: it stays in view, yet leaves its frame-1 box (the static box
    would fail), and the camera follows it (its image speed is far below its ground speed)."""
    from tae.data.nightsynth.camera import CameraEvents, plan_camera
    from tae.data.nightsynth.targets import make_agent

    n, size = 300, (480, 270)
    xy = np.stack([np.linspace(0.0, 120.0, n), np.zeros(n)], axis=1)  # 12 m/s
    agent = make_agent(np.random.default_rng(0), "Car", xy, np.zeros(n))

    def box_size(camera, t):
        box = SequenceRenderer.full_box(camera, agent, t)
        return float(np.sqrt(box[2] * box[3]))

    camera = plan_camera(np.random.default_rng(1), xy, size, 25.0, box_size, CameraEvents(False, False, False, False))
    boxes = np.array([SequenceRenderer.full_box(camera, agent, t) for t in range(n)])
    centre = boxes[:, :2] + boxes[:, 2:] / 2
    inside = (centre[:, 0] > 0) & (centre[:, 0] < size[0]) & (centre[:, 1] > 0) & (centre[:, 1] < size[1])
    assert inside.all()
    assert box_size(camera, 0) == pytest.approx(25.0, rel=0.1)
    first = np.sqrt(boxes[0, 2] * boxes[0, 3])
    assert np.linalg.norm(centre - centre[0], axis=1).max() > 2 * first  # it wanders off its first box
    # 0.4 m per frame, in pixels at the look-at point (focal / slant distance)
    ground_px_per_frame = 0.4 * camera.focal[0] * np.sin(camera.pitch[0]) / camera.position[0, 2]
    assert np.median(np.linalg.norm(np.diff(centre, axis=0), axis=1)) < 0.5 * ground_px_per_frame
