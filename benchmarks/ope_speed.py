"""Time our OPE evaluator against the got10k package on a UAVDark135-sized synthetic benchmark.

135 sequences, 125,466 frames (UAVDark135's size), results written as got10k writes them. Prints
the time of got10k's own code and ours, and their ratio, for (1) scoring in-memory boxes and (2)
the whole report from result files (reading included; got10k's plotting switched off), and
checks that both give the same numbers. Run: ``PYTHONPATH=src python benchmarks/ope_speed.py``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from tae.evaluation import Protocol, evaluate, read_results

N_SEQ, N_FRAMES = 135, 125_466


def synthetic(seed: int = 0) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    cuts = np.sort(rng.choice(np.arange(1, N_FRAMES), N_SEQ - 1, replace=False))
    lengths = np.diff(np.concatenate([[0], cuts, [N_FRAMES]]))
    gts, preds = {}, {}
    for i, n in enumerate(lengths):
        xy = rng.uniform(50, 500, 2) + np.cumsum(rng.normal(0, 2, (n, 2)), axis=0)
        gt = np.column_stack([xy, np.tile(rng.uniform(10, 80, 2), (n, 1))])
        gt[rng.random(n) < 0.01] = np.nan
        pred = np.round(gt + rng.normal(0, rng.uniform(1, 20), (n, 4)), 3)
        pred[:, 2:] = np.abs(pred[:, 2:])
        gts[f"seq{i:03d}"], preds[f"seq{i:03d}"] = gt, pred
    return gts, preds


def best_of(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out


def main() -> None:
    from got10k.experiments import ExperimentUAV123
    from got10k.utils.metrics import center_error, rect_iou

    gts, preds = synthetic()
    protocol = Protocol.preset("got10k-uav123")
    exp = object.__new__(ExperimentUAV123)
    exp.nbins_iou, exp.nbins_ce = 21, 51

    def got10k_in_memory() -> float:
        curves = []
        for name, gt in gts.items():
            boxes = preds[name].copy()
            boxes[0] = gt[0]
            ious, errors = exp._calc_metrics(boxes, gt)
            curves.append(exp._calc_curves(ious, errors)[0])
        return float(np.mean(np.mean(curves, axis=0)))

    def ours_in_memory() -> float:
        return evaluate(gts, preds, protocol, n_bootstrap=0).summary(intervals=False)["auc"]

    t_theirs, auc_theirs = best_of(got10k_in_memory, 3)
    t_ours, auc_ours = best_of(ours_in_memory, 5)
    t_boot, _ = best_of(lambda: evaluate(gts, preds, protocol, n_bootstrap=1000).summary(), 3)
    print(f"benchmark: {N_SEQ} sequences, {N_FRAMES} frames (synthetic, UAVDark135-sized), preset got10k-uav123")
    print(f"[in memory]  got10k {t_theirs * 1e3:8.1f} ms   ours {t_ours * 1e3:7.1f} ms   ratio {t_theirs / t_ours:5.1f}x"
          f"   (ours with 1000 bootstrap resamples: {t_boot * 1e3:.1f} ms)")
    print(f"             AUC got10k {auc_theirs:.12f}  ours {auc_ours:.12f}  |diff| {abs(auc_theirs - auc_ours):.1e}")

    class Dataset:
        seq_names = list(gts)

        def __len__(self) -> int:
            return len(gts)

        def __getitem__(self, i: int):
            name = self.seq_names[i]
            return [], gts[name]

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "results" / "UAV123" / "tracker"
        folder.mkdir(parents=True)
        for name, pred in preds.items():
            np.savetxt(folder / f"{name}.txt", pred, fmt="%.3f", delimiter=",")
        exp.dataset = Dataset()
        exp.result_dir = str(Path(tmp) / "results" / "UAV123")
        exp.report_dir = str(Path(tmp) / "reports")
        exp.plot_curves = lambda names: None
        t_theirs_files, perf = best_of(lambda: exp.report(["tracker"]), 2)
        lengths = {n: len(g) for n, g in gts.items()}

        def ours_files() -> dict:
            result = evaluate(gts, read_results(folder, gts, protocol, lengths), protocol, n_bootstrap=0)
            return result.to_dict()

        t_ours_files, report = best_of(ours_files, 3)
    theirs_auc = perf["tracker"]["overall"]["success_score"]
    print(f"[from files] got10k {t_theirs_files * 1e3:8.1f} ms   ours {t_ours_files * 1e3:7.1f} ms   ratio "
          f"{t_theirs_files / t_ours_files:5.1f}x   (report incl. reading, per-sequence JSON; got10k plots off)")
    print(f"             AUC got10k {theirs_auc:.12f}  ours {report['overall']['auc']:.12f}  "
          f"P@20 |diff| {abs(perf['tracker']['overall']['precision_score'] - report['overall']['precision']):.1e}")


if __name__ == "__main__":
    main()
