"""NightSynth against real night: the camera processing, the target measures, the goal logic,
the tracker x enhancer table; and (slow) the calibration goals on NightSynth ``default``."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import yaml
from conftest import REPO_ROOT, SHARED
from tiny_benchmark import make_tiny_benchmark

from tae.data import read_frame
from tae.errors import ConfigError
from tae.data.nightsynth import build_benchmark
from tae.data.nightsynth.night import (
    DARKTRACK_110,
    LUMA_GOAL_KEYS,
    CameraProcessing,
    luma_statistics,
    process,
    real_luma_ranges,
    target_statistics,
)
from tae.evaluation.enhancement_gain import calibration_goals, enhancement_table

PROCESSING = CameraProcessing(luma_sigma=1.2, dark_luma=30.0, chroma_sigma=2.0, sharpen=0.5, quality=95)


def _noisy(level: float, size=(96, 128), seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.clip(rng.normal(level, 4.0, (*size, 3)), 0, 255).astype(np.uint8)


def test_processing_smooths_dark_noise_more_than_bright():
    dark, bright = _noisy(12.0), _noisy(150.0)
    out_dark, out_bright = process(dark, PROCESSING), process(bright, PROCESSING)
    assert out_dark.dtype == np.uint8 and out_dark.shape == dark.shape
    residual = lambda im: float(np.diff(im.astype(np.float32).mean(axis=2), axis=1).std())  # noqa: E731
    assert residual(out_dark) < 0.5 * residual(dark)  # fully denoised below dark_luma
    assert residual(out_bright) > 0.8 * residual(bright)  # left alone above twice it (sharpened)
    texture = _noisy(150.0, seed=1) // 8 + 100  # faint texture, amplitude about 0.5 levels
    coarse = process(texture, replace(PROCESSING, quality=30))
    assert residual(coarse) < residual(process(texture, PROCESSING))  # low bit rates remove faint texture
    assert abs(float(out_dark.mean()) - float(dark.mean())) < 1.5
    assert np.array_equal(process(dark, PROCESSING), out_dark)  # deterministic
    assert process(dark, None) is dark


def test_target_statistics_see_a_dark_target_on_a_lit_ground():
    frame = np.full((60, 80, 3), 60, np.uint8)
    frame[20:30, 30:42] = 10
    stats = target_statistics([(frame, np.array([30.0, 20.0, 12.0, 10.0])), (frame, np.full(4, np.nan))])
    assert stats["target_luma"] == pytest.approx(10.0, abs=0.5) and stats["ring_luma"] == pytest.approx(60.0, abs=0.5)
    assert stats["target_dark"] == 1.0 and stats["target_contrast"] == pytest.approx(50 / 61, abs=0.02)
    with pytest.raises(ValueError, match="no frames with a box"):
        target_statistics([(frame, np.full(4, np.nan))])


def test_real_luma_ranges_span_the_references_with_slack():
    other = {**DARKTRACK_110, "p99_luma_median": 100.0}
    ranges = real_luma_ranges([DARKTRACK_110, other], slack=0.1)
    assert set(ranges) == set(LUMA_GOAL_KEYS)
    assert ranges["p99_luma_median"] == pytest.approx((90.0, 134.0 * 1.1))


def _table(values: dict[str, dict[str, float]]) -> dict:
    return {t: {e: {"auc": v, "precision": v, "norm_precision": v} for e, v in row.items()} for t, row in values.items()}


def test_calibration_goals():
    night = _table({"kcf": {"none": 0.40, "gamma": 0.44, "clahe": 0.42}, "mosse": {"none": 0.5, "gamma": 0.52, "clahe": 0.49}})
    clean = _table({"kcf": {"none": 0.47}})
    stills = _table({"kcf": {"none": 0.48, "gamma": 0.54, "clahe": 0.54}, "mosse": {"none": 0.56, "gamma": 0.57, "clahe": 0.572}})
    goals = {g.name: g for g in calibration_goals(night, clean, stills)}
    assert goals["kcf: clean - night >= 5 AUC points"].met and goals["kcf: clean - night >= 5 AUC points"].measured == "+7.0"
    assert goals["kcf: gamma lifts night AUC by >= 3 points"].met
    assert not goals["kcf: clahe lifts night AUC by >= 3 points"].met
    # mosse gamma on stills is +1.0 (not beyond the 1-point margin): no sign goal; clahe +1.2 vs -1.0: missed
    assert [n for n in goals if n.startswith("mosse")] == ["mosse: sign of the clahe delta as on stills (+1.2)"]
    assert not goals["mosse: sign of the clahe delta as on stills (+1.2)"].met
    # without the reference tracker (e.g. a CSRT-only run) only the sign goals remain
    without = {k: v for k, v in night.items() if k != "kcf"}
    assert [g.name for g in calibration_goals(without, {}, stills)] == ["mosse: sign of the clahe delta as on stills (+1.2)"]


def test_enhancement_table_runs_the_pipeline_runner(tmp_path):
    bench = make_tiny_benchmark(tmp_path / "prepared", n_sequences=2, n_frames=8)
    test = bench.split("test")
    trackers = {"mosse": {"name": "mosse"}}
    enhancers = {"none": {"name": "none"}, "gamma": {"name": "gamma", "gamma": 0.5}}
    table = enhancement_table(test, trackers, enhancers, tmp_path / "work")
    assert set(table["mosse"]) == {"none", "gamma"}
    assert all(0.0 <= table["mosse"][e]["auc"] <= 1.0 for e in enhancers)
    assert (tmp_path / "work" / "mosse" / "gamma" / "seq0.txt").is_file()
    assert enhancement_table(test, trackers, enhancers, tmp_path / "work") == table  # reused, same numbers
    seq = replace(test[0], extra_frames={"high": test[0].frames})
    assert seq.rendering("high").frames == test[0].frames and seq.rendering(None) is seq
    with pytest.raises(ConfigError, match="no 'high' frames"):
        test[0].rendering("high")


def _configs(group: str, names) -> dict:
    params = yaml.safe_load((REPO_ROOT / "params.yaml").read_text())
    return {n: {k: v for k, v in params[group][n].items() if k != "_target_"} for n in names}


@pytest.mark.slow
def test_nightsynth_default_meets_the_calibration_goals(tmp_path):
    """The goals of docs/explanation/calibration.md on ``default``'s test split."""
    test = build_benchmark(tmp_path / "synth", preset="default", n_jobs=2).split("test")
    enhancers = _configs("enhancers", ("none", "gamma", "clahe"))
    signs = (SHARED / "data" / "night_frames" / "boxes.csv").is_file()
    trackers = _configs("trackers", ("kcf", "mosse", "csrt") if signs else ("kcf",))
    night = enhancement_table(test, trackers, enhancers, tmp_path / "synth_results", n_jobs=2)
    clean = enhancement_table(test, _configs("trackers", ("kcf",)), {"none": enhancers["none"]}, tmp_path / "synth_results",
                              n_jobs=2, modality="high")
    stills = None
    references = [DARKTRACK_110]
    if signs:
        from tae.data.stills import build_stills

        frames = SHARED / "data" / "night_frames"
        bench = build_stills(frames, tmp_path / "stills", preset="default", n_jobs=2)
        stills = enhancement_table(bench.split("test"), trackers, enhancers, tmp_path / "stills_results", n_jobs=2)
        references.append(luma_statistics(read_frame(p) for p in sorted(frames.glob("*.jpg"))))
    goals = calibration_goals(night, clean, stills)
    missed = [f"{g.name}: {g.measured}" for g in goals if not g.met]
    luma = luma_statistics(s.frame(i) for s in test for i in range(0, len(s), 3))
    for key, (lo, hi) in real_luma_ranges(references).items():
        if not lo <= luma[key] <= hi:
            missed.append(f"luma {key} {luma[key]:.3g} outside [{lo:.3g}, {hi:.3g}]")
    assert not missed, missed
