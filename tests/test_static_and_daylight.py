"""The static box (the frame-1 box held) and tracking a paired rendering (NightSynth's daylight
``high``): through the track stage, scored with the pipeline's cells, and in every report layout."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from tiny_benchmark import make_tiny_benchmark

from tae.evaluation import Protocol, evaluate
from tae.reporting.grid import CLEAN_LABEL, Cell, compare_grid, pipeline_cells, score_cells
from tae.reporting.report import TableSpec, build_rows, render_table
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
    out = tmp_path / "results" / "tiny" / "kcf" / CLEAN_LABEL
    assert outcome.out_dir == out and outcome.ran == ["seq0", "seq1", "seq2"]
    timing = json.loads((out / "timing" / "seq0.json").read_text())
    assert timing["settings"]["frames"] == "high"
    assert json.loads((out / "summary.json").read_text())["frames"] == 30
    # the daylight frames are the night ones twice as bright: KCF's boxes differ from the night run's
    assert (out / "seq0.txt").read_text() != (tmp_path / "results" / "tiny" / "kcf" / "none" / "seq0.txt").read_text()
    with pytest.raises(ValueError, match="set enhancer=none"):
        track.run(compose(_argv(tmp_path, "tracker=kcf", "enhancer=gamma", "track.frames=high")))
    with pytest.raises(ValueError, match="no 'low2' frames"):
        track.run(compose(_argv(tmp_path, "tracker=kcf", "track.frames=low2")))


def test_pipeline_cells_and_the_static_row_of_every_table(tmp_path, bench):
    for extra in (["tracker=static"], ["tracker=kcf"], ["tracker=kcf", "track.frames=high"]):
        track.run(compose(_argv(tmp_path, *extra)))
    cells = pipeline_cells(["tiny"], ["kcf"], ["none"], "static", daylight=["tiny"])
    assert cells == [Cell("tiny", "kcf", "none"), Cell("tiny", "kcf", CLEAN_LABEL), Cell("tiny", "static", "none")]
    assert pipeline_cells(["tiny"], ["kcf"], ["none"], None) == [Cell("tiny", "kcf", "none")]
    scored = score_cells({"tiny": bench}, tmp_path / "results", cells, Protocol.preset("v4r"), n_bootstrap=50)
    comparisons = compare_grid(scored, "none")
    assert set(comparisons) == {Cell("tiny", "kcf", CLEAN_LABEL)}  # daylight minus night; the static box has no baseline
    night, day = scored[Cell("tiny", "kcf", "none")], scored[Cell("tiny", "kcf", CLEAN_LABEL)]
    assert comparisons[Cell("tiny", "kcf", CLEAN_LABEL)].baseline is night
    labels = {"kcf": "KCF", "static": "Static box"}
    clean = TableSpec.from_config({"name": "clean", "layout": "tracker_pairs", "enhancer": CLEAN_LABEL})
    rows = build_rows(clean, ["tiny"], ["kcf"], "none", {CLEAN_LABEL: "daylight"}, labels, reference="static")
    assert [(r.label, r.baseline) for r in rows] == [("Static box", None), ("KCF", None), ("KCF(+daylight)", "KCF")]
    table = render_table(clean, rows, scored, "markdown")
    assert table.splitlines()[4].startswith("| Static box |")
    ranked = build_rows(TableSpec.from_config({"name": "t2", "layout": "enhancer_rows", "tracker": "kcf",
                                               "enhancers": ["gamma"]}), ["tiny"], ["kcf"], "none", {}, labels,
                        reference="static")
    assert [r.label for r in ranked][0] == "Static box"
