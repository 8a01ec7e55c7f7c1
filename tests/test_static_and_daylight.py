"""The static box (the frame-1 box held) and tracking a paired rendering (NightSynth's daylight
``high``): through the track stage, scored with the pipeline's cells, and in every report layout."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from tiny_benchmark import make_tiny_benchmark

from tae.evaluation import Protocol, evaluate
from tae.reporting.grid import DAYLIGHT, Cell, compare_grid, pipeline_cells, score_cells
from tae.reporting.report import TableSpec, build_rows, render_table, row_comparisons
from tae.stages import track
from tae.stages.config import compose
from tae.trackers import make_tracker


@pytest.fixture
def bench(tmp_path):
    return make_tiny_benchmark(tmp_path / "prepared", high=True)


def _argv(tmp_path: Path, *extra: str) -> list[str]:
    return ["++dataset.name=tiny", f"paths.prepared={tmp_path / 'prepared'}", f"paths.data={tmp_path / 'data'}",
            f"paths.results={tmp_path / 'results'}", "track.isolate=false", "track.mlflow=false", *extra]


def test_static_tracker_holds_the_first_box_and_reads_no_frames():
    tracker = make_tracker("static")
    box = np.array([3.5, 4.0, 10.0, 12.25])
    assert not tracker.reads_frames
    np.testing.assert_array_equal(tracker.init(None, box), box)
    for _ in range(3):
        np.testing.assert_array_equal(tracker.update(None), box)


def test_static_runs_through_the_stage_and_scores_as_its_boxes(tmp_path, bench):
    outcome = track.run(compose(_argv(tmp_path, "tracker=static")))
    out = tmp_path / "results" / "tiny" / "static" / "none"
    assert outcome.out_dir == out and not outcome.failures
    for seq in bench:
        np.testing.assert_array_equal(np.loadtxt(out / f"{seq.name}.txt", delimiter=","), np.repeat(seq.gt[:1], len(seq), 0))
    assert json.loads((out / "summary.json").read_text())["fps_tracker"] is None  # it does nothing: no speed
    with pytest.raises(ValueError, match="reads no frames"):
        track.run(compose(_argv(tmp_path, "tracker=static", "enhancer=gamma")))
    protocol = Protocol.preset("v4r")
    scored = score_cells({"tiny": bench}, tmp_path / "results", [Cell("tiny", "static", "none")], protocol, n_bootstrap=0)
    direct = evaluate({s.name: s.gt for s in bench}, {s.name: np.repeat(s.gt[:1], len(s), 0) for s in bench}, protocol,
                      n_bootstrap=0)
    assert scored[Cell("tiny", "static", "none")].summary(intervals=False)["auc"] == direct.summary(intervals=False)["auc"]


def test_a_paired_rendering_is_tracked_into_its_own_folder(tmp_path, bench):
    track.run(compose(_argv(tmp_path, "tracker=kcf")))
    outcome = track.run(compose(_argv(tmp_path, "tracker=kcf", "track.frames=high")))
    out = tmp_path / "results" / "tiny" / "kcf" / DAYLIGHT
    assert outcome.out_dir == out and outcome.ran == ["seq0", "seq1", "seq2"]
    timing = json.loads((out / "timing" / "seq0.json").read_text())
    assert timing["settings"]["frames"] == "high"
    assert json.loads((out / "summary.json").read_text())["frames"] == 30
    # the daylight frames are the night ones twice as bright: KCF's boxes differ from the night run's
    assert (out / "seq0.txt").read_text() != (tmp_path / "results" / "tiny" / "kcf" / "none" / "seq0.txt").read_text()
    with pytest.raises(ValueError, match="enhance the rendering live"):
        track.run(compose(_argv(tmp_path, "tracker=kcf", "enhancer=gamma", "track.frames=high")))
    with pytest.raises(ValueError, match="no 'low2' frames"):
        track.run(compose(_argv(tmp_path, "tracker=kcf", "track.frames=low2")))


def test_pipeline_cells_and_the_day_night_table(tmp_path, bench):
    for extra in (["tracker=static"], ["tracker=kcf"], ["tracker=kcf", "track.frames=high"]):
        track.run(compose(_argv(tmp_path, *extra)))
    cells = pipeline_cells(["tiny"], ["kcf"], ["none"], "static", daylight=["tiny"])
    assert cells == [Cell("tiny", "kcf", "none"), Cell("tiny", "kcf", DAYLIGHT), Cell("tiny", "static", "none")]
    assert pipeline_cells(["tiny"], ["kcf"], ["none"], None) == [Cell("tiny", "kcf", "none")]
    scored = score_cells({"tiny": bench}, tmp_path / "results", cells, Protocol.preset("v4r"), n_bootstrap=50)
    comparisons = compare_grid(scored, "none")
    assert set(comparisons) == {Cell("tiny", "kcf", DAYLIGHT)}  # daylight minus night; the static box has no baseline
    labels = {"kcf": "KCF", "static": "Static box"}
    spec = TableSpec.from_config({"name": "day_night", "layout": "day_night"})
    rows = build_rows(spec, ["tiny"], ["kcf"], "none", {}, labels, reference="static")
    assert [(r.label, r.baseline) for r in rows] == [("Static box", None), ("KCF (day)", None), ("KCF (night)", "KCF (day)")]
    compared = row_comparisons(rows, scored, comparisons)
    night, day = scored[Cell("tiny", "kcf", "none")], scored[Cell("tiny", "kcf", DAYLIGHT)]
    assert compared[Cell("tiny", "kcf", "none")].baseline is day and compared[Cell("tiny", "kcf", "none")].result is night
    table = render_table(spec, rows, scored, "markdown")
    assert table.splitlines()[4].startswith("| Static box |")
    pairs = build_rows(TableSpec.from_config({"name": "t1", "layout": "tracker_pairs", "enhancer": "gamma"}),
                       ["tiny"], ["kcf"], "none", {}, labels, reference="static")
    assert [r.label for r in pairs] == ["Static box", "KCF", "KCF(+gamma)"]
    with pytest.raises(ValueError, match="layout must be one of"):
        TableSpec.from_config({"name": "x", "layout": "columns"})
