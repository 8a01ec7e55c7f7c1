"""NightSynth against real night: tracker × enhancer OPE on NightSynth and on a ``stills`` benchmark, side by side.

    OMP_NUM_THREADS=1 PYTHONPATH=src python benchmarks/night_calibration.py [--preset default] [--seed 0]
        [--stills ../shared/data/night_frames] [--stills-preset default] [--stills-set key=value ...] [--trackers kcf csrt mosse]
        [--enhancers none gamma clahe zero_dce_pp tae] [--params params.yaml] [--n-jobs 2]
        [--work-dir DIR] [--synth-root DIR] [--set key=value ...] [--image docs/assets/night_calibration.jpg]

Generates NightSynth ``--preset`` (``--set`` overrides preset fields, e.g. ``--set n_train=0``) and the
``stills`` benchmark of ``--stills`` (CSV ``boxes.csv``; ``--stills-set`` overrides its preset fields,
e.g. ``--stills-set noise=0`` for no added sensor noise), runs every tracker of ``params.yaml``
``trackers`` with every enhancer of ``params.yaml`` ``enhancers`` (trained ones only where their
weights exist) on NightSynth's test split, on its clean frames (``none``) and on ``stills``, scores
OPE ``v4r`` and prints: the AUC table with Δ in points, the calibration goals
(``tae.evaluation.enhancement_gain.calibration_goals``) with the luma statistics against the real
ranges, and what the trackers see of the targets (``tae.data.nightsynth.night.target_statistics``).
Results are kept under ``--work-dir`` (a rerun reuses finished cells). ``--image`` saves NightSynth
test frames beside ``stills`` frames (raw and through the ``gamma`` enhancer), boxes drawn.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, NamedTuple

import cv2
import numpy as np
import yaml

from tae.data import Sequence, read_frame
from tae.data.nightsynth import build_benchmark
from tae.data.nightsynth.night import DARKTRACK_110, LUMA_GOAL_KEYS, luma_statistics, real_luma_ranges, target_statistics
from tae.data.stills import build_stills
from tae.evaluation.enhancement_gain import Goal, calibration_goals, enhancement_table, points
from tae.evaluation.ope import evaluate
from tae.evaluation.protocols import Protocol
from tae.evaluation.results import read_results

REPO = Path(__file__).resolve().parents[1]
STILLS_CATEGORIES = r"^DJI_\d+_([a-z]+)_\d+$"


def _value(text: str) -> Any:
    return yaml.safe_load(text)


def _configs(params: dict[str, Any], group: str, names: list[str]) -> dict[str, dict[str, Any]]:
    out = {}
    for name in names:
        if name not in params.get(group, {}):
            raise SystemExit(f"{group}.{name} is not in the params file")
        cfg = {k: v for k, v in params[group][name].items() if k != "_target_"}
        weights = cfg.get("weights")
        if weights and not (REPO / weights).is_file() and not Path(weights).is_file():
            print(f"(skipping enhancer {name}: no weights at {weights}; run the pipeline's training first)", file=sys.stderr)
            continue
        if weights and not Path(weights).is_absolute():
            cfg["weights"] = str(REPO / weights)
        out[name] = cfg
    return out


def _pairs(sequences: list[Sequence], step: int = 5):
    for seq in sequences:
        for t in range(0, len(seq), step):
            yield read_frame(seq.frames[t]), seq.gt[t]


def side_by_side(columns: dict[str, list[Sequence]], path: Path, rows: int = 3, width: int = 320) -> None:
    """``rows`` middle frames per column (raw, then gamma 0.5), box drawn, as one PNG."""
    lines = []
    for k in range(rows):
        tiles = []
        for label, sequences in columns.items():
            seq = sequences[(k * len(sequences)) // rows]
            t = len(seq) // 2 if np.isfinite(seq.gt[len(seq) // 2]).all() else 0
            image = seq.frame(t)
            scale = width / image.shape[1]
            tile = cv2.resize(image, (width, round(image.shape[0] * scale)), interpolation=cv2.INTER_AREA)
            x, y, w, h = seq.gt[t] * scale
            for shown in (tile, np.round(255.0 * (tile / 255.0) ** 0.5).astype(np.uint8)):
                shown = shown.copy()
                cv2.rectangle(shown, (int(x), int(y)), (int(x + w), int(y + h)), (0, 255, 0), 1)
                cv2.putText(shown, f"{label}: {seq.name}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
                tiles.append(shown)
        height = min(t.shape[0] for t in tiles)
        lines.append(np.hstack([t[:height] for t in tiles]))
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(np.vstack(lines), cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])


def _print_table(columns: dict[str, dict[str, dict[str, dict[str, float]]]], trackers: list[str], enhancers: list[str]) -> None:
    head = ["tracker", "NightSynth clean"] + [f"NightSynth {e}" for e in enhancers] + [f"stills {e}" for e in enhancers if "stills" in columns]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for tracker in trackers:
        cells = [tracker, f"{columns['clean'][tracker]['none']['auc']:.3f}"]
        for key in ("night", "stills"):
            if key not in columns:
                continue
            for e in enhancers:
                auc = columns[key][tracker][e]["auc"]
                cells.append(f"{auc:.3f}" if e == "none" else f"{auc:.3f} ({points(columns[key], tracker, e):+.1f})")
        print("| " + " | ".join(cells) + " |")


class DeltaSpread(NamedTuple):
    """A (tracker, enhancer) Δ in AUC points over sequences: mean, standard error (std / √n), and
    how many sequences it moves by more than ``MOVE_POINTS`` up and down."""

    mean: float
    se: float
    up: int
    down: int
    n: int


MOVE_POINTS = 1.0


def delta_errors(sequences: list[Sequence], results: Path, trackers: list[str], enhancers: list[str]) -> dict[tuple[str, str], DeltaSpread]:
    """Per (tracker, enhancer): the per-sequence AUC Δ vs ``none`` as a ``DeltaSpread``: how much of
    a Δ one draw of sequences can give, and on how few sequences its sign rests."""
    protocol = Protocol.preset("v4r")
    gt = {s.name: s.gt for s in sequences}
    lengths = {n: len(b) for n, b in gt.items()}

    def per_sequence(tracker: str, enhancer: str) -> np.ndarray:
        predictions = read_results(results / tracker / enhancer, gt, protocol, lengths)
        result = evaluate(gt, predictions, protocol, n_bootstrap=0)
        return result.scores()["auc"][result.indices(list(gt))]

    out = {}
    for tracker in trackers:
        base = per_sequence(tracker, "none")
        for enhancer in enhancers:
            if enhancer != "none":
                delta = 100.0 * (per_sequence(tracker, enhancer) - base)
                out[tracker, enhancer] = DeltaSpread(float(delta.mean()), float(delta.std(ddof=1) / np.sqrt(len(delta))),
                                                     int((delta > MOVE_POINTS).sum()), int((delta < -MOVE_POINTS).sum()), len(delta))
    return out


def _print_errors(label: str, errors: dict[tuple[str, str], DeltaSpread]) -> None:
    print(f"  {label} (sequences up / down by > {MOVE_POINTS:g} point of n): " + "; ".join(
        f"{t} {e} {d.mean:+.1f} ± {d.se:.1f} ({d.up}/{d.down} of {d.n})" for (t, e), d in errors.items()))


def _print_goals(goals: list[Goal]) -> None:
    for goal in goals:
        print(f"  [{'met' if goal.met else 'MISSED'}] {goal.name}: {goal.measured}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="default")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="NightSynth preset overrides")
    parser.add_argument("--stills", type=Path, default=REPO.parent / "shared" / "data" / "night_frames")
    parser.add_argument("--stills-preset", default="default")
    parser.add_argument("--stills-set", nargs="*", default=[], metavar="KEY=VALUE", help="stills preset overrides, e.g. noise=0")
    parser.add_argument("--trackers", nargs="+", default=["kcf", "csrt", "mosse"])
    parser.add_argument("--enhancers", nargs="+", default=["none", "gamma", "clahe", "zero_dce_pp", "tae"])
    parser.add_argument("--params", type=Path, default=REPO / "params.yaml")
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--work-dir", type=Path, default=None)
    parser.add_argument("--synth-root", type=Path, default=None, help="where NightSynth is generated (default: under --work-dir)")
    parser.add_argument("--image", type=Path, default=None, help="save NightSynth and stills frames side by side")
    args = parser.parse_args(argv)
    params = yaml.safe_load(args.params.read_text(encoding="utf-8"))
    trackers = _configs(params, "trackers", args.trackers)
    enhancers = _configs(params, "enhancers", ["none", *[e for e in args.enhancers if e != "none"]])
    overrides = dict(item.split("=", 1) for item in args.set)
    overrides = {k: _value(v) for k, v in overrides.items()}
    stills_overrides = {k: _value(v) for k, v in (item.split("=", 1) for item in args.stills_set)}
    # Other stills settings are another benchmark: their frames and results get their own folders.
    stills_key = args.stills_preset + "".join(f"_{k}={v}" for k, v in sorted(stills_overrides.items()))
    stills_results = "stills" if stills_key == "default" else f"stills_{stills_key}"
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work_dir or Path(tmp)
        start = time.perf_counter()
        synth = build_benchmark(args.synth_root or work / f"synth_{args.preset}", preset=args.preset, seed=args.seed, n_jobs=args.n_jobs, **overrides)
        test = synth.split("test")
        frames = sum(len(s) for s in synth)
        print(f"NightSynth {args.preset} {overrides or ''}: {len(synth)} sequences, {frames} frames in {time.perf_counter() - start:.0f} s; "
              f"test split {len(test)} sequences, {sum(len(s) for s in test)} frames")
        columns = {
            "night": enhancement_table(test, trackers, enhancers, work / "results" / "synth", n_jobs=args.n_jobs),
            "clean": enhancement_table(test, trackers, {"none": enhancers["none"]}, work / "results" / "synth", n_jobs=args.n_jobs, modality="high"),
        }
        stills_test: list[Sequence] = []
        if (args.stills / "boxes.csv").is_file():
            stills = build_stills(args.stills, work / f"stills_{stills_key}", preset=args.stills_preset, seed=args.seed,
                                  n_jobs=args.n_jobs, category_pattern=STILLS_CATEGORIES, **stills_overrides)
            stills_test = stills.split("test")
            print(f"stills {stills_key} of {args.stills}: {len(stills_test)} sequences, {sum(len(s) for s in stills_test)} frames")
            columns["stills"] = enhancement_table(stills_test, trackers, enhancers, work / "results" / stills_results, n_jobs=args.n_jobs)
        else:
            print(f"(no {args.stills}/boxes.csv: the stills column and the sign goals are skipped)", file=sys.stderr)
        names = list(enhancers)
        print("\nOPE v4r AUC (Δ vs none in AUC points)")
        _print_table(columns, list(trackers), names)
        print("\nPer-sequence Δ vs none, mean ± standard error over sequences (AUC points), and how many sequences move")
        _print_errors("NightSynth", delta_errors(test, work / "results" / "synth", list(trackers), names))
        if stills_test:
            _print_errors("stills", delta_errors(stills_test, work / "results" / stills_results, list(trackers), names))
        print("\nGoals")
        goals = calibration_goals(columns["night"], columns["clean"], columns.get("stills"))
        references = [DARKTRACK_110]
        real_frames = sorted(args.stills.glob("*.jpg")) if args.stills.is_dir() else []
        luma = {"NightSynth": luma_statistics(s.frame(i) for s in test for i in range(0, len(s), 3))}
        if real_frames:
            luma["real frames"] = luma_statistics(read_frame(p) for p in real_frames)
            references.append(luma["real frames"])
        if stills_test:
            luma["stills"] = luma_statistics(s.frame(i) for s in stills_test for i in range(0, len(s), 3))
        ranges = real_luma_ranges(references)
        for key in LUMA_GOAL_KEYS:
            lo, hi = ranges[key]
            value = luma["NightSynth"][key]
            goals.append(Goal(f"luma {key} within the real range [{lo:.3g}, {hi:.3g}]", f"{value:.3g}", lo <= value <= hi))
        _print_goals(goals)
        print("\nLuma statistics (BT.601, 0-255)")
        print("| statistic | " + " | ".join(luma) + " | DarkTrack2021, 110 first frames |")
        print("|---|" + "---|" * (len(luma) + 1))
        for key in ("frames", *LUMA_GOAL_KEYS, "log_average_median"):
            print(f"| {key} | " + " | ".join(f"{luma[c][key]:.3g}" for c in luma) + f" | {DARKTRACK_110[key]:.3g} |")
        if args.image and stills_test:
            side_by_side({"NightSynth": test, "stills": stills_test}, args.image)
        print("\nWhat the trackers see of the targets (medians over every 5th frame)")
        seen = {"NightSynth night": target_statistics(_pairs(test)),
                "NightSynth clean": target_statistics((read_frame(s.extra_frames["high"][t]), s.gt[t]) for s in test for t in range(0, len(s), 5))}
        if stills_test:
            seen["stills"] = target_statistics(_pairs(stills_test))
        print("| statistic | " + " | ".join(seen) + " |")
        print("|---|" + "---|" * len(seen))
        for key in next(iter(seen.values())):
            print(f"| {key} | " + " | ".join(f"{seen[c][key]:.3g}" for c in seen) + " |")
    return 0 if all(g.met for g in goals) else 1


if __name__ == "__main__":
    raise SystemExit(main())
