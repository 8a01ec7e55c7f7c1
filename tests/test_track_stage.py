"""`tae enhance` and `tae track` end to end on a tiny benchmark: resume, n_jobs, failures, modes."""

from __future__ import annotations

import json
from functools import partial
from pathlib import Path

import numpy as np
import pytest
import torch

from tae.boxes import iou
from tae.data import load_index, read_frame
from tae.enhancers import load_enhancer
from tae.enhancers.online import OnlineEnhancer
from tae.stages import enhance, track
from tae.stages.config import compose
from tae.trackers.runner import TrackJob, run_tracking
from tiny_benchmark import KilledOn, make_tiny_benchmark


@pytest.fixture
def bench(tmp_path):
    return make_tiny_benchmark(tmp_path / "prepared")


def _argv(tmp_path: Path, *extra: str, results: str = "results") -> list[str]:
    """Overrides for a run in this process (``isolate=false``); pool tests set ``isolate=true``."""
    return ["++dataset.name=tiny", f"paths.prepared={tmp_path / 'prepared'}", f"paths.data={tmp_path / 'data'}",
            f"paths.results={tmp_path / results}", "track.isolate=false", "enhance.isolate=false",
            "track.mlflow=false", "enhance.mlflow=false", *extra]


def _texts(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted(folder.glob("seq*.txt")) if not p.name.endswith("_time.txt")}


def test_track_writes_scorable_results_and_resumes_after_a_kill(tmp_path, bench, monkeypatch):
    outcome = track.run(compose(_argv(tmp_path, "tracker=kcf")))
    out = tmp_path / "results" / "tiny" / "kcf" / "none"
    assert outcome.out_dir == out and outcome.ran == ["seq0", "seq1", "seq2"] and not outcome.failures
    first = _texts(out)
    for seq in bench:
        boxes = np.loadtxt(out / f"{seq.name}.txt", delimiter=",")  # how got10k reads results
        assert boxes.shape == (len(seq), 4)
        np.testing.assert_array_equal(boxes[0], seq.gt[0])  # frame 1 = the init box
        assert float(np.mean(iou(boxes, seq.gt))) > 0.5
        assert len((out / f"{seq.name}_time.txt").read_text().split()) == len(seq)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["sequences_finished"] == 3 and summary["fps_tracker"] > 0 and summary["mode"] == "none"
    assert summary["fps_total"] == summary["fps_tracker"]  # no enhancer: nothing added

    # a kill: one sequence never written, one truncated, a stray temp file left behind
    (out / "seq1.txt").unlink()
    (out / "seq2.txt").write_text("".join(first["seq2.txt"].splitlines(keepends=True)[:4]))
    (out / ".seq2.txt.999.tmp").write_text("1,2")
    resumed = track.run(compose(_argv(tmp_path, "tracker=kcf")))
    assert resumed.ran == ["seq1", "seq2"] and resumed.skipped == ["seq0"]
    assert _texts(out) == first
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    monkeypatch.chdir(tmp_path)  # the experiment's artifacts go under ./mlruns
    monkeypatch.setenv("DVC_STAGE", "track")  # as under `dvc repro`: nested under the pipeline's run
    forced = track.run(compose(_argv(tmp_path, "tracker=kcf", "track.force=true", "track.mlflow=true")))
    assert forced.ran == ["seq0", "seq1", "seq2"] and _texts(out) == first
    from tae.tracking import search_runs

    runs = search_runs(f"sqlite:///{tmp_path / 'mlflow.db'}")
    (logged,) = [r for r in runs if r.data.tags.get("tae.kind") != "pipeline"]
    (parent,) = [r for r in runs if r.data.tags.get("tae.kind") == "pipeline"]
    assert logged.data.tags["mlflow.parentRunId"] == parent.info.run_id
    assert logged.data.metrics["track/tiny/kcf/none/fps_tracker"] == pytest.approx(
        json.loads((out / "summary.json").read_text())["fps_tracker"])
    assert logged.data.tags["tracker"] == "kcf" and logged.data.tags["dvc_stage"] == "track"
    changed = track.run(compose(_argv(tmp_path, "tracker=kcf", "tracker.api=new")))  # other settings: redone
    assert changed.ran == ["seq0", "seq1", "seq2"] and not changed.skipped


def test_results_do_not_depend_on_n_jobs(tmp_path, bench):
    track.run(compose(_argv(tmp_path, "tracker=boosting", "track.n_jobs=1", results="one")))
    track.run(compose(_argv(tmp_path, "tracker=boosting", "track.n_jobs=2", "track.torch_threads=1",
                             "track.isolate=true", results="two")))
    one, two = _texts(tmp_path / "one" / "tiny" / "boosting" / "none"), _texts(tmp_path / "two" / "tiny" / "boosting" / "none")
    assert len(one) == 3 and one == two


def test_a_failing_sequence_is_isolated_and_named(tmp_path, bench, capsys):
    bench["seq1"].frames[4].write_bytes(b"not a png")
    code = track.main(_argv(tmp_path, "tracker=kcf", "track.n_jobs=2", "track.torch_threads=1", "track.isolate=true"))
    out = tmp_path / "results" / "tiny" / "kcf" / "none"
    assert code == 1
    err = capsys.readouterr().err
    assert "1 sequence(s) failed: seq1" in err and "failures.log" in err
    # the summary names the frame and what is wrong with it, not only the log
    assert f"tae track: seq1: {bench['seq1'].frames[4]}: cannot decode frame: not a JPEG, PNG or BMP file" in err
    log = (out / "failures.log").read_text()
    assert "== seq1" in log and "Traceback" in log and "cannot decode frame" in log and "0005.png" in log
    assert sorted(_texts(out)) == ["seq0.txt", "seq2.txt"]
    assert json.loads((out / "summary.json").read_text())["sequences_missing"] == ["seq1"]
    # once the data is fixed, a rerun does only seq1 and clears the log
    bench["seq1"].frames[4].write_bytes(bench["seq1"].frames[3].read_bytes())
    assert track.main(_argv(tmp_path, "tracker=kcf")) == 0
    assert sorted(_texts(out)) == ["seq0.txt", "seq1.txt", "seq2.txt"] and not (out / "failures.log").exists()


def test_a_worker_killed_by_one_sequence_fails_only_that_sequence(tmp_path):
    bench = make_tiny_benchmark(tmp_path / "prepared", n_sequences=4, n_frames=3)
    out = tmp_path / "results"
    jobs = [TrackJob(seq, out, partial(KilledOn, "seq1")) for seq in bench]
    outcome = run_tracking(jobs, out, {"tracker": "killed_on"}, n_jobs=2, threads=1)
    assert list(outcome.failures) == ["seq1"] and "worker process died" in outcome.failures["seq1"]
    assert outcome.ran == ["seq0", "seq2", "seq3"] and sorted(_texts(out)) == ["seq0.txt", "seq2.txt", "seq3.txt"]


def test_offline_and_online_enhancement_give_the_same_boxes(tmp_path, bench):
    assert sorted(enhance.run(compose(_argv(tmp_path, "enhancer=gamma")))) == ["seq0", "seq1", "seq2"]
    root = tmp_path / "data" / "enhanced" / "tiny" / "gamma"
    online = OnlineEnhancer(load_enhancer("gamma"))
    for seq in load_index(tmp_path / "prepared" / "tiny" / "index.json"):
        for i, frame in enumerate(seq.frames):
            enhanced = read_frame(root / seq.name / f"{frame.stem}.png")
            np.testing.assert_array_equal(enhanced, online(seq.frame(i)))
            assert enhanced.mean() > seq.frame(i).mean() + 10  # the enhancer really changed the frames
        assert len((root / f"{seq.name}_time.txt").read_text().split()) == len(seq)
    assert enhance.run(compose(_argv(tmp_path, "enhancer=gamma"))) == {}  # finished: skipped
    with pytest.raises(ValueError, match="were made with"):  # never mix frames of two settings
        enhance.run(compose(_argv(tmp_path, "enhancer=gamma", "enhance.channel_order=bgr")))

    track.run(compose(_argv(tmp_path, "tracker=kcf", "enhancer=gamma", "track.mode=offline", results="off")))
    track.run(compose(_argv(tmp_path, "tracker=kcf", "enhancer=gamma", "track.mode=online", results="on")))
    off, on = tmp_path / "off" / "tiny" / "kcf" / "gamma", tmp_path / "on" / "tiny" / "kcf" / "gamma"
    assert len(_texts(off)) == 3 and _texts(off) == _texts(on)
    for folder, mode in ((off, "offline"), (on, "online")):
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["mode"] == mode and summary["fps_total"] < summary["fps_tracker"]
        timing = json.loads((folder / "timing" / "seq0.json").read_text())
        assert all(t > 0 for t in timing["enhance_s"])


def test_offline_mode_without_enhanced_frames_says_what_to_run(tmp_path, bench):
    with pytest.raises(ValueError, match="run `tae enhance` first|timing file missing"):
        track.run(compose(_argv(tmp_path, "tracker=kcf", "enhancer=gamma")))
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="sees no CUDA device"):
            track.run(compose(_argv(tmp_path, "tracker=kcf", "enhancer=gamma", "track.mode=online",
                                    "track.device=cuda")))


def test_external_results_go_through_the_runner(tmp_path, bench):
    ext = tmp_path / "siamapn_results"
    ext.mkdir()
    for seq in bench:
        rows = seq.gt.copy()
        rows[0, :2] += 0.5  # what pysot's test.py writes on line 1
        (ext / f"{seq.name}.txt").write_text("".join(",".join(str(v) for v in r) + "\n" for r in rows))
    argv = _argv(tmp_path, "tracker=external", f"tracker.results_dir={ext}", "tracker.label=SiamAPN++",
                 "tracker.enhancer_label=tae")
    outcome = track.run(compose(argv))
    out = tmp_path / "results" / "tiny" / "SiamAPN++" / "tae"
    assert outcome.out_dir == out and outcome.ran == ["seq0", "seq1", "seq2"]
    np.testing.assert_allclose(np.loadtxt(out / "seq0.txt", delimiter=","), np.loadtxt(ext / "seq0.txt", delimiter=","))
    summary = json.loads((out / "summary.json").read_text())
    assert {r["first_frame"] for r in summary["reports"].values()} == {"pysot_shift"}
    assert summary["fps_tracker"] is None and not (out / "seq0_time.txt").exists()
    with pytest.raises(ValueError, match="set enhancer=none"):
        track.run(compose([*argv, "enhancer=gamma"]))
    (ext / "seq2.txt").write_text("1,2,3,4\n")
    assert track.main([*argv, "track.force=true"]) == 1
    assert "1 lines but the sequence has 10 frames" in (out / "failures.log").read_text()
    assert not (out / "seq2.txt").exists()  # the earlier import is not left to be scored as if current


def test_search_region_hook_runs_through_the_stage(tmp_path, bench):
    track.run(compose(_argv(tmp_path, "tracker=kcf", "enhancer=gamma", "track.mode=online",
                            "track.enhance_at=search_region", "track.search_region.crop_size=32",
                            "track.search_region.outside=region_curve", results="region")))
    folder = tmp_path / "region" / "tiny" / "kcf" / "gamma"
    assert len(_texts(folder)) == 3
    timing = json.loads((folder / "timing" / "seq0.json").read_text())
    assert timing["enhance_at"] == "search_region" and all(t > 0 for t in timing["enhance_s"])
    assert timing["settings"]["search_region"] == {"crop_size": 32, "context": pytest.approx(287 / 127),
                                                   "outside": "region_curve"}


def test_track_by_day_runs_on_the_daylight_rendering_and_writes_clean(tmp_path):
    from toy_benchmark import build_toy_benchmark

    from tae.errors import ConfigError

    index = build_toy_benchmark(tmp_path / "prepared" / "toy", n_train=1, n_test=2, with_high=True)
    argv = _argv(tmp_path, "++dataset.name=toy", "tracker=kcf", "track.frames=high")
    outcome = track.run(compose(argv))
    assert outcome.out_dir == tmp_path / "results" / "toy" / "kcf" / "clean" and len(outcome.ran) == 2
    seq = load_index(index).split("test")[0]
    timing = json.loads((outcome.out_dir / "timing" / f"{seq.name}.json").read_text())
    assert timing["settings"]["frames"] == "high"
    night = track.run(compose(_argv(tmp_path, "++dataset.name=toy", "tracker=kcf")))
    assert night.out_dir.name == "none" and _texts(night.out_dir) != _texts(outcome.out_dir)
    with pytest.raises(ConfigError, match="set enhancer=none"):
        track.run(compose(argv + ["enhancer=gamma"]))


def test_track_by_day_needs_a_daylight_rendering(tmp_path, bench):
    from tae.errors import ConfigError

    with pytest.raises(ConfigError, match="sequence seq0 has no 'high' frames .* only NightSynth renders"):
        track.run(compose(_argv(tmp_path, "tracker=kcf", "track.frames=high")))
