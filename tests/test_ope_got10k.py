"""Cross-check of the got10k presets against the real got10k package's report code (to 1e-9)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ope_cases import random_benchmark
from tae.evaluation import Protocol, evaluate, read_results, read_times

experiments = pytest.importorskip("got10k.experiments", reason="got10k (dev dependency) is not installed")


class _Dataset:
    """The two things got10k's report() uses of a dataset: seq_names and (img_files, anno) items."""

    def __init__(self, gts: dict[str, np.ndarray]) -> None:
        self.seq_names = list(gts)
        self._gts = gts

    def __len__(self) -> int:
        return len(self.seq_names)

    def __getitem__(self, index: int):
        name = self.seq_names[index]
        return [f"{name}/{i:04d}.jpg" for i in range(len(self._gts[name]))], self._gts[name]


def _write(root: Path, gts: dict[str, np.ndarray], preds: dict[str, np.ndarray], seed: int) -> Path:
    """Results written exactly as got10k's _record writes them (boxes %.3f, times %.8f)."""
    folder = root / "tracker"
    (folder / "times").mkdir(parents=True)
    rng = np.random.default_rng(seed + 100)
    for name, pred in preds.items():
        np.savetxt(folder / f"{name}.txt", pred, fmt="%.3f", delimiter=",")
        times = rng.uniform(0.005, 0.05, size=len(pred))
        times[0] = 0.0 if name.endswith("3") else times[0]
        np.savetxt(folder / "times" / f"{name}_time.txt", times, fmt="%.8f")
    return folder


@pytest.mark.parametrize("preset,experiment", [("got10k-otb", "ExperimentOTB"), ("got10k-uav123", "ExperimentUAV123")])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_got10k_presets_match_the_got10k_package(tmp_path: Path, preset: str, experiment: str, seed: int) -> None:
    gts, preds = random_benchmark(seed)
    result_root = tmp_path / "results"
    folder = _write(result_root / "BENCH", gts, preds, seed)

    exp = object.__new__(getattr(experiments, experiment))
    exp.dataset = _Dataset({k: v.copy() for k, v in gts.items()})
    exp.result_dir = str(result_root / "BENCH")
    exp.report_dir = str(tmp_path / "reports")
    exp.nbins_iou, exp.nbins_ce = 21, 51
    exp.plot_curves = lambda tracker_names: None  # plotting is not scoring
    theirs = exp.report([folder.name])[folder.name]

    protocol = Protocol.preset(preset)
    names = list(gts)
    lengths = {n: len(g) for n, g in gts.items()}
    ours = evaluate(gts, read_results(folder, names, protocol, lengths), protocol,
                    times=read_times(folder, names, lengths), n_bootstrap=0)
    summary = ours.summary(intervals=False)
    overall = theirs["overall"]
    np.testing.assert_allclose(summary["success_curve"], overall["success_curve"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(summary["precision_curve"], overall["precision_curve"], rtol=0, atol=1e-9)
    assert summary["auc"] == pytest.approx(overall["success_score"], abs=1e-9)
    assert summary["precision"] == pytest.approx(overall["precision_score"], abs=1e-9)
    assert summary["success_rate"] == pytest.approx(overall["success_rate"], abs=1e-9)
    # got10k averages speed over sequences with a speed (sum / count_nonzero): so do we (nanmean).
    assert summary["fps"] == pytest.approx(overall["speed_fps"], rel=1e-12)
    per_seq = ours.sequence_summaries()
    for name, block in theirs["seq_wise"].items():
        np.testing.assert_allclose(per_seq[name]["success_curve"], block["success_curve"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(per_seq[name]["precision_curve"], block["precision_curve"], rtol=0, atol=1e-9)
        assert per_seq[name]["auc"] == pytest.approx(block["success_score"], abs=1e-9)
    # the report file got10k wrote is the same numbers
    written = json.loads((tmp_path / "reports" / folder.name / "performance.json").read_text())
    assert written[folder.name]["overall"]["success_score"] == pytest.approx(summary["auc"], abs=1e-9)
