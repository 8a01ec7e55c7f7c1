"""In-crop diagnostics: the ground-truth box mapped into a tracker's crops, the measures of one
crop, the runner's per-sequence records, and their study figures in metrics and reports."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from tae.boxes import CropWindow
from tae.enhancers import Enhancer, load_enhancer
from tae.enhancers.online import OnlineEnhancer
from tae.reporting.grid import Cell
from tae.reporting.crops import flat_metrics, overall, read_crop_diagnostics
from tae.reporting.report import BuiltRow, crop_diagnostics_table
from tae.trackers import make_tracker
from tae.trackers.diagnostics import MEASURES, crop_measures, sequence_means
from tae.trackers.ostrack_family import crop_window, sample_target
from tae.trackers.pysot_common import get_subwindow
from tae.trackers.runner import TrackJob, run_tracking
from tiny_benchmark import make_tiny_benchmark


# ------------------------------------------------------------------------------------- the box mapping

def test_a_pysot_crop_maps_a_box_as_worked_out_by_hand():
    # context square of 41 px centred at (50, 40): floor(50 - 21 + 0.5) = 29, floor(40 - 21 + 0.5) = 19;
    # resized to 82 px, two crop pixels per frame pixel
    frame = np.zeros((80, 100, 3), np.uint8)
    _, xmin, ymin = get_subwindow(frame, np.array([50.0, 40.0]), 82, 41, np.zeros(3))
    window = CropWindow(xmin, ymin, 82 / 41)
    assert (xmin, ymin) == (29.0, 19.0)
    np.testing.assert_allclose(window.to_crop([39.0, 30.0, 10.0, 8.0]), [20.0, 22.0, 20.0, 16.0])
    # a box off the frame's edge maps off the crop's edge the same way; NaN stays NaN
    np.testing.assert_allclose(window.to_crop([[19.0, 9.0, 4.0, 4.0]]), [[-20.0, -20.0, 8.0, 8.0]])
    assert np.isnan(window.to_crop([np.nan] * 4)).all()


def _painted(width: int, height: int, box: tuple[int, int, int, int]) -> np.ndarray:
    frame = np.zeros((height, width, 3), np.uint8)
    x, y, w, h = box
    frame[y:y + h, x:x + w] = 255
    return frame


def _bright(crop: np.ndarray) -> tuple[float, float, float, float]:
    """Extent of the painted rectangle in a crop (pixels above half brightness), as ``[x, y, w, h]``."""
    rows, cols = np.nonzero(crop[..., 0] > 127)
    return cols.min(), rows.min(), cols.max() + 1 - cols.min(), rows.max() + 1 - rows.min()


@settings(max_examples=60, deadline=None)
@given(x=st.integers(5, 60), y=st.integers(5, 40), w=st.integers(3, 20), h=st.integers(3, 20),
       dx=st.integers(-6, 6), dy=st.integers(-6, 6), side=st.integers(30, 60))
def test_the_pysot_window_puts_the_painted_box_where_it_lies_in_the_crop(x, y, w, h, dx, dy, side):
    """Unscaled, the painted rectangle lands exactly on the mapped box (wherever the crop is
    centred, padding included); scaled up x2, on the mapped box scaled, to a pixel."""
    frame = _painted(90, 70, (x, y, w, h))
    centre = np.array([x + w / 2 + dx, y + h / 2 + dy])
    patch, xmin, ymin = get_subwindow(frame, centre, side, side, np.zeros(3))
    np.testing.assert_array_equal(_bright(patch), CropWindow(xmin, ymin, 1.0).to_crop([x, y, w, h]))
    patch, xmin, ymin = get_subwindow(frame, centre, 2 * side, side, np.zeros(3))
    np.testing.assert_allclose(_bright(patch), CropWindow(xmin, ymin, 2.0).to_crop([x, y, w, h]), atol=1.0)


@settings(max_examples=40, deadline=None)
@given(x=st.integers(5, 60), y=st.integers(5, 40), w=st.integers(4, 20), h=st.integers(4, 20))
def test_the_ostrack_window_puts_the_painted_box_where_it_lies_in_the_crop(x, y, w, h):
    frame = _painted(90, 70, (x, y, w, h))
    crop, factor, origin = sample_target(frame, [x, y, w, h], 2.0, 64)
    mapped = crop_window(origin, factor).to_crop([x, y, w, h])
    np.testing.assert_allclose(_bright(crop), mapped, atol=1.0 + factor / 2)


# ---------------------------------------------------------------------------------- one crop measured

def _crop(seed: int = 0, size: int = 32) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    return torch.from_numpy(rng.integers(10, 90, (1, 3, size, size)).astype(np.float32))


def test_measures_of_a_crop_worked_out_by_hand():
    crop = _crop()
    box = np.array([8.0, 8.0, 16.0, 8.0])  # pixel centres x 8..23, y 8..15: 128 of 1024 pixels
    inside = torch.zeros(1, 1, 32, 32, dtype=torch.bool)
    inside[..., 8:16, 8:24] = True
    same = crop_measures(crop, crop.clone(), box)
    assert same["tag"] == pytest.approx(0.0, abs=1e-7) and same["noise_amplification"] == pytest.approx(1.0)
    assert math.isnan(same["objectness_iou"]) and math.isnan(same["mask_inside"]) and math.isnan(same["prior_iou"])
    # any global curve scores 0; +0.1 (25.5 of 255) on the box alone scores 0.1 up to what the curve
    # fit absorbs of it (its input levels also occur outside)
    curve = crop_measures(crop, torch.sqrt(crop / 255) * 255, box)
    assert curve["tag"] == pytest.approx(0.0, abs=1e-6)
    lifted = crop.clone()
    lifted[inside.expand_as(crop)] += 25.5
    assert 0.05 < crop_measures(crop, lifted, box)["tag"] <= 0.1 + 1e-6
    # maps: M 1 on the box, 0.25 around it; O on the box's left half only; the tracker's own box on the target
    mask = torch.where(inside, 1.0, 0.25).expand(1, 3, 32, 32)
    objectness = torch.zeros(1, 1, 32, 32)
    objectness[..., 8:16, 8:16] = 0.9
    maps = {"mask": mask, "objectness": objectness}
    got = crop_measures(crop, crop.clone(), box, maps, reference=np.array([8.0, 8.0, 8.0, 8.0]))
    assert got["mask_inside"] == pytest.approx(1.0) and got["mask_outside"] == pytest.approx(0.25)
    assert got["mask_contrast"] == pytest.approx(0.75)
    assert got["objectness_iou"] == pytest.approx(0.5) and got["prior_iou"] == pytest.approx(0.5)


@pytest.mark.parametrize("box", [[np.nan] * 4, [40.0, 40.0, 5.0, 5.0], [-9.0, 3.0, 8.0, 8.0], [3.0, 3.0, 0.0, 4.0]])
def test_a_crop_without_the_target_measures_nothing(box):
    values = crop_measures(_crop(), _crop(1), np.array(box), {"mask": torch.ones(1, 3, 32, 32)}, np.array([1.0, 1, 4, 4]))
    assert set(values) == set(MEASURES) and all(math.isnan(v) for v in values.values())


def test_tae_records_the_maps_of_the_forward_it_runs():
    """The maps come from the forward pass that made the output (no second pass), cropped back to
    the input size, and the output is the one without recording."""
    torch.manual_seed(0)
    tae = load_enhancer("tae").eval()
    x = torch.rand(1, 3, 45, 37)
    with torch.no_grad():
        plain = tae(x)
        with tae.maps_recorded() as maps:
            recorded = tae(x)
        reference = tae.outputs(x)
    assert torch.equal(plain, recorded) and set(maps) == {"objectness", "mask"}
    assert torch.equal(maps["mask"], reference["mask"]) and torch.equal(maps["objectness"], reference["objectness"])
    assert maps["mask"].shape[-2:] == (45, 37) and not tae.__dict__.get("_recorded")
    with torch.no_grad():
        tae(x)
    assert set(maps) == {"objectness", "mask"}  # closed: later passes record nothing
    highlightnet = load_enhancer("highlightnet")
    with torch.no_grad(), highlightnet.maps_recorded() as maps:
        highlightnet(x)
    assert set(maps) == {"mask"} and maps["mask"].shape == (1, 1, 45, 37)


# --------------------------------------------------------------------------------------- in tracking

class _Lift(Enhancer):
    """Lifts the top-left quarter of the image by a fixed step, records that quarter as its mask."""

    name = "lift"
    recorded_maps = ("mask",)

    def enhance(self, x):
        mask = torch.zeros_like(x[:, :1])
        mask[..., : x.shape[-2] // 2, : x.shape[-1] // 2] = 1.0
        self.record_maps({"mask": mask})
        return x + 0.1 * mask


@pytest.fixture(scope="module")
def tiny_lpat(tmp_path_factory):
    from tae.trackers.lpat import LPATNet

    torch.manual_seed(0)
    net = LPATNet(backbone_width=0.25, head_channels=32, embed_channels=32).eval()
    bench = make_tiny_benchmark(tmp_path_factory.mktemp("prepared"), n_sequences=2, n_frames=5, size=(80, 60))
    return bench, net


def _track(bench, net, out: Path, diagnostics: int, enhancer: Enhancer) -> None:
    jobs = [TrackJob(bench[name], out, lambda: make_tracker("lpat", network=net), lambda: enhancer, "crops",
                     mode="online", diagnostics=diagnostics) for name in bench.splits["test"]]
    outcome = run_tracking(jobs, out, {"tracker": "lpat"}, n_jobs=1, isolate=False)
    assert not outcome.failures, outcome.failures


def test_diagnostics_measure_every_crop_and_change_no_box(tiny_lpat, tmp_path):
    bench, net = tiny_lpat
    enhancer = _Lift()
    _track(bench, net, tmp_path / "off", 0, enhancer)
    _track(bench, net, tmp_path / "on", 1, enhancer)
    _track(bench, net, tmp_path / "every2", 2, enhancer)
    for name in bench.splits["test"]:
        assert (tmp_path / "on" / f"{name}.txt").read_text() == (tmp_path / "off" / f"{name}.txt").read_text()
        assert "diagnostics" not in json.loads((tmp_path / "off" / "timing" / f"{name}.json").read_text())
        timing = json.loads((tmp_path / "on" / "timing" / f"{name}.json").read_text())
        record = timing["diagnostics"]
        assert record["template"]["frame"] == [0] and record["search"]["frame"] == [1, 2, 3, 4]
        assert len(timing["diagnostic_s"]) == 5 and all(t >= 0 for t in timing["diagnostic_s"])
        # the template crop is centred on the ground truth: the tracker's own box is the target
        assert record["template"]["prior_iou"] == [pytest.approx(1.0)]
        assert record["template"]["objectness_iou"] == [None]  # no objectness map recorded
        # the first search crop is centred on the init box, the target a pixel or two away (the
        # untrained network may lose it later: those crops measure nothing)
        inside = record["search"]["mask_inside"]
        assert inside[0] is not None and all(0.0 <= v <= 1.0 for v in inside if v is not None)
        strided = json.loads((tmp_path / "every2" / "timing" / f"{name}.json").read_text())["diagnostics"]
        assert strided["template"]["frame"] == [0] and strided["search"]["frame"] == [2, 4]
        assert strided["search"]["tag"] == [record["search"]["tag"][i] for i in (1, 3)]
    assert "diagnostics" not in json.loads((tmp_path / "off" / "summary.json").read_text())
    summary = json.loads((tmp_path / "on" / "summary.json").read_text())
    assert set(summary["diagnostics"]) == set(bench.splits["test"])
    assert summary["diagnostics"]["seq0"]["search"]["crops"] == 4


def test_diagnostics_of_tae_in_lpat_crops_are_deterministic(tiny_lpat, tmp_path):
    bench, net = tiny_lpat
    torch.manual_seed(1)
    tae = load_enhancer("tae").eval()
    _track(bench, net, tmp_path / "a", 1, tae)
    _track(bench, net, tmp_path / "b", 1, tae)
    a, b = (json.loads((tmp_path / r / "summary.json").read_text())["diagnostics"] for r in ("a", "b"))
    assert a == b
    block = a["seq0"]["search"]
    assert block["objectness_iou"] is not None and block["tag"] is not None and block["mask_outside"] is not None
    first = overall(a, n_bootstrap=200, seed=0)
    assert first == overall(a, n_bootstrap=200, seed=0)
    assert first["search"]["crops"] == 8 and first["search"]["tag"]["sequences"] == 2
    low, high = first["search"]["tag"]["ci"]
    assert low <= first["search"]["tag"]["mean"] <= high


# ------------------------------------------------------------------------------------ figures, tables

def _per_sequence(values: dict[str, list[float | None]]) -> dict[str, dict]:
    """Per-sequence means of search crops with the given ``tag`` and ``objectness_iou`` per crop."""
    out = {}
    for name, tags in values.items():
        record = {"template": {"frame": [0], **{m: [None] for m in MEASURES}},
                  "search": {"frame": list(range(1, len(tags) + 1)), **{m: [None] * len(tags) for m in MEASURES}}}
        record["search"]["tag"] = tags
        record["search"]["objectness_iou"] = [0.5] * len(tags)
        out[name] = sequence_means(record)
    return out


def test_study_figures_weigh_each_sequence_equally():
    per_sequence = _per_sequence({"a": [0.1, 0.3], "b": [0.4, None, None], "c": [None]})
    assert per_sequence["a"]["search"] == {**dict.fromkeys(MEASURES), "crops": 2, "tag": pytest.approx(0.2),
                                           "objectness_iou": 0.5}
    assert per_sequence["c"]["search"]["tag"] is None
    figures = overall(per_sequence, n_bootstrap=0)
    assert figures["search"]["tag"] == {"mean": pytest.approx(0.3), "ci": None, "sequences": 2}
    assert figures["search"]["crops"] == 6 and figures["template"] == {"crops": 3}  # crops, nothing measurable
    assert "mask_inside" not in figures["search"]
    assert flat_metrics(figures)["crops/search/tag"] == pytest.approx(0.3)


def test_the_companion_table_and_the_summary_reader(tmp_path):
    cell = Cell("synth", "lpat", "tae")
    folder = tmp_path / cell.key
    folder.mkdir(parents=True)
    (folder / "summary.json").write_text(json.dumps({"diagnostics": _per_sequence({"a": [0.1], "b": [0.3], "x": [9.0]})}))
    figures = read_crop_diagnostics(tmp_path, cell, sequences=["a", "b"], n_bootstrap=100)
    assert figures["search"]["tag"]["mean"] == pytest.approx(0.2) and figures["search"]["tag"]["sequences"] == 2
    assert read_crop_diagnostics(tmp_path, Cell("synth", "lpat", "none")) is None
    rows = [BuiltRow("LPAT", {"synth": Cell("synth", "lpat", "none")}, None), BuiltRow("+TAE", {"synth": cell}, "LPAT")]
    md = crop_diagnostics_table(rows, {cell: figures}, "markdown")
    lines = md.splitlines()
    assert lines[0].startswith("| Row | Benchmark | Crops | TAG | noise amp. | obj. IoU | prior IoU | M in | M out | n |")
    low, high = figures["search"]["tag"]["ci"]
    assert lines[2] == f"| +TAE | synth | search | 0.200 [{low:.3f}, {high:.3f}] | – | 0.50 [0.50, 0.50] | – | – | – | 2 |"
    assert len([line for line in lines if line.startswith("| +TAE")]) == 2  # search and template
    assert crop_diagnostics_table(rows, {}, "markdown") == ""
    assert crop_diagnostics_table(rows, {cell: figures}, "latex").count(r"\\") == 3
    (folder / "summary.json").write_text("{broken")
    with pytest.raises(ValueError, match="summary.json"):
        read_crop_diagnostics(tmp_path, cell)


def test_an_onnx_runtime_still_gets_the_maps(tmp_path):
    """Where ONNX Runtime ran the forward pass, the maps come from one more PyTorch pass."""
    pytest.importorskip("onnxruntime")
    online = OnlineEnhancer(_Lift(), runtime="onnxruntime", onnx_cache=tmp_path)
    maps: dict[str, torch.Tensor] = {}
    out = online.enhance_crops(_crop(size=16), input_order="bgr", maps=maps)
    assert set(maps) == {"mask"} and maps["mask"][..., :8, :8].eq(1).all() and maps["mask"][..., 8:, :].eq(0).all()
    assert out.shape == (1, 3, 16, 16)
