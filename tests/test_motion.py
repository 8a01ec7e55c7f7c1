"""Motion statistics of ground-truth boxes (tae.data.motion) and the benchmark script that prints them."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from conftest import REPO_ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

from tae.data.motion import infer_frame_width, motion_table, sequence_motion, summarise_motion


def _moving(n: int, step: tuple[float, float], size: float = 10.0, grow: float = 1.0) -> np.ndarray:
    t = np.arange(n, dtype=float)[:, None]
    sides = size * grow ** t
    centre = np.array([100.0, 80.0]) + t * np.array(step)
    return np.hstack([centre - sides / 2, sides, sides])


def test_a_box_moving_at_constant_speed():
    stats = sequence_motion(_moving(11, (3.0, 4.0)), frame_width=960)  # 5 px/frame at 960 px = 10 at 1920
    assert stats["frames"] == 11
    assert stats["centre_speed"] == pytest.approx(10.0)
    assert stats["centre_speed_boxes"] == pytest.approx(0.5)
    assert stats["excursion"] == pytest.approx(100.0) and stats["excursion_boxes"] == pytest.approx(5.0)
    assert stats["scale_change"] == pytest.approx(1.0) and stats["first_size"] == pytest.approx(20.0)


def test_frames_without_a_box_are_skipped_and_scale_counts_either_way():
    gt = _moving(5, (1.0, 0.0), grow=0.8)
    gt[2] = np.nan
    stats = sequence_motion(gt, 1920)
    assert stats["centre_speed"] == pytest.approx(1.0)  # the two steps touching frame 3 are not counted
    assert stats["scale_change"] == pytest.approx(0.8 ** -4)
    with pytest.raises(ValueError, match="frame-1 box"):
        sequence_motion(np.full((3, 4), np.nan), 1920)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(0.9, 1.1)), min_size=2, max_size=30),
       st.floats(0.25, 4.0))
def test_statistics_do_not_depend_on_the_resolution(steps, zoom):
    """Boxes and frame width scaled together give the same statistics (pixels are at 1920 px)."""
    gt = [np.array([500.0, 300.0, 40.0, 30.0])]
    for dx, dy, grow in steps:
        x, y, w, h = gt[-1]
        gt.append(np.array([x + dx, y + dy, w * grow, h * grow]))
    gt = np.array(gt)
    a, b = sequence_motion(gt, 1920), sequence_motion(gt * zoom, 1920 * zoom)
    for key in a:
        assert b[key] == pytest.approx(a[key], rel=1e-9, abs=1e-9)
    held = sequence_motion(np.repeat(gt[:1], len(gt), 0), 1920)
    assert held["centre_speed"] == held["excursion"] == 0.0 and held["scale_change"] == 1.0


def test_tables_summaries_and_frame_width_inference():
    boxes = {"a": _moving(10, (1.0, 0.0)), "b": _moving(10, (2.0, 0.0))}
    rows = motion_table(boxes, {"a": 1920, "b": 1920}, max_frames=5)
    assert rows["a"]["frames"] == 5 and rows["b"]["excursion"] == pytest.approx(8.0)
    assert summarise_motion(rows.values())["centre_speed"]["median"] == pytest.approx(1.5)
    with pytest.raises(ValueError, match="no frame width"):
        motion_table(boxes, {"a": 1920})
    assert infer_frame_width(np.array([[1800.0, 1000.0, 200.0, 60.0]])) == 1920  # centre 1900, 1030
    assert infer_frame_width(np.array([[2000.0, 500.0, 50.0, 50.0]])) == 3840


def test_the_benchmark_script_prints_the_static_box(tmp_path, capsys):
    folder = tmp_path / "results"
    folder.mkdir()
    for name, step in (("walk", (2.0, 0.0)), ("still", (0.0, 0.0))):
        np.savetxt(folder / f"{name}.txt", _moving(40, step), delimiter=",")
    spec = importlib.util.spec_from_file_location("motion_statistics", REPO_ROOT / "benchmarks" / "motion_statistics.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main(["--results", f"toy={folder}", "--frame-width", "1920"]) == 0
    out = capsys.readouterr().out
    assert "| sequences / frames | 2 / 80 |" in out and "| static box AUC (v4r) |" in out
    auc = float(out.split("| static box AUC (v4r) | ")[1].split(" |")[0])
    assert 0.3 < auc < 0.8  # the still sequence scores ~1, the walking one much less
