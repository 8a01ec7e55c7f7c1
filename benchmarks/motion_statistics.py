"""How targets move in a benchmark, and what the static box (the frame-1 box held) scores on it.

    PYTHONPATH=src python benchmarks/motion_statistics.py [--index data/prepared/synth/index.json]
        [--dataset uavdark135=/data/UAVDark135] [--results UAVDark135=/path/prdimp50 --frame-width 1920]
        [--split test] [--max-frames 300] [--protocol v4r]

Each source is one column: ``--index`` a prepared benchmark (``tae prepare``'s ``index.json``; its
``--split``), ``--dataset FORMAT=ROOT`` any benchmark layout the project reads (``conf/dataset``
formats: uavdark135, darktrack2021, nat2021, darksot, ...; every sequence), ``--results NAME=DIR``
a folder of ``<sequence>.txt`` box files (annotations, or a strong tracker's result files standing
in for annotations that are not public), whose frame width is ``--frame-width`` (a number, or
``infer``: 1920 unless a box centre lies beyond a 1080p frame, then 3840, as DarkTrack2021 mixes
both). Rows: the median and the 10th–90th percentile over the sequences of each statistic of
``tae.data.motion`` (pixels at 1920-px width), and the OPE AUC / precision of the ``static``
tracker scored under ``--protocol`` exactly as ``tae evaluate`` scores any tracker.
``--max-frames N`` keeps each sequence's first N frames, to compare benchmarks at one length.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from tae.data import load_index
from tae.data.motion import STATISTICS, infer_frame_width, motion_table, summarise_motion
from tae.data.readers import read_benchmark
from tae.evaluation import Protocol, evaluate, load_annotation_folder
from tae.trackers import make_tracker

LABELS = {
    "frames": ("length (frames)", "{:.0f}"),
    "centre_speed": ("centre speed (px/frame)", "{:.2f}"),
    "centre_speed_boxes": ("centre speed (box sizes/frame)", "{:.3f}"),
    "excursion": ("excursion from frame 1 (px)", "{:.0f}"),
    "excursion_boxes": ("excursion (first-box sizes)", "{:.1f}"),
    "scale_change": ("largest scale change vs frame 1 (×)", "{:.2f}"),
    "first_size": ("first box √(w·h) (px)", "{:.0f}"),
}


def static_boxes(gt: np.ndarray) -> np.ndarray:
    """What the ``static`` tracker writes for a sequence: its init box on every frame."""
    tracker = make_tracker("static")
    return np.array([tracker.init(None, gt[0])] + [tracker.update(None) for _ in range(len(gt) - 1)])


def column(boxes: dict[str, np.ndarray], widths: dict[str, float], protocol: Protocol, max_frames: int | None) -> dict:
    boxes = {name: gt[:max_frames] for name, gt in boxes.items()}
    summary = summarise_motion(motion_table(boxes, widths).values())
    scored = evaluate(boxes, {name: static_boxes(gt) for name, gt in boxes.items()}, protocol, n_bootstrap=0)
    totals = scored.summary(intervals=False)
    return {"sequences": len(boxes), "total_frames": sum(len(g) for g in boxes.values()), "motion": summary,
            "static_auc": float(totals["auc"]), "static_precision": float(totals["precision"])}


def _named(text: str, option: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not sep or not name or not value:
        raise SystemExit(f"{option} expects NAME=PATH, got {text!r}")
    return name, value


def sources(args: argparse.Namespace) -> dict[str, tuple[dict[str, np.ndarray], dict[str, float]]]:
    """``{column: (boxes per sequence, frame width per sequence)}`` of every source named."""
    out = {}
    for path in args.index:
        bench = load_index(path)
        seqs = bench.split(args.split)
        out[f"{bench.name} {args.split or 'all'}"] = ({s.name: s.gt for s in seqs}, {s.name: s.frame_size[0] for s in seqs})
    for text in args.dataset:
        fmt, root = _named(text, "--dataset")
        seqs = list(read_benchmark(fmt, root=Path(root)))
        out[fmt] = ({s.name: s.gt for s in seqs}, {s.name: s.frame_size[0] for s in seqs})
    for text in args.results:
        name, folder = _named(text, "--results")
        boxes = load_annotation_folder(folder)
        widths = {n: float(infer_frame_width(b)) if args.frame_width == "infer" else float(args.frame_width)
                  for n, b in boxes.items()}
        out[name] = (boxes, widths)
    if not out:
        raise SystemExit("name at least one --index, --dataset or --results source")
    return out


def render(columns: dict[str, dict], protocol: str, max_frames: int | None) -> str:
    names = list(columns)
    head = ["statistic (median [p10–p90] over sequences)", *names]
    lines = ["| " + " | ".join(head) + " |", "|:---|" + "---:|" * len(names),
             "| sequences / frames | " + " | ".join(f"{c['sequences']} / {c['total_frames']}" for c in columns.values()) + " |"]
    for key in STATISTICS:
        label, form = LABELS[key]
        cells = [f"{form.format(m['median'])} [{form.format(m['p10'])}–{form.format(m['p90'])}]"
                 for m in (c["motion"][key] for c in columns.values())]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append(f"| static box AUC ({protocol}) | " + " | ".join(f"{c['static_auc']:.3f}" for c in columns.values()) + " |")
    lines.append(f"| static box precision ({protocol}) | " + " | ".join(f"{c['static_precision']:.3f}" for c in columns.values()) + " |")
    note = f"First {max_frames} frames of each sequence. " if max_frames else ""
    return "\n".join(lines) + f"\n\n{note}Pixels at 1920-px frame width; excursion = farthest the box centre gets from frame 1.\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--index", action="append", default=[], type=Path, help="a prepared index.json")
    parser.add_argument("--dataset", action="append", default=[], help="FORMAT=ROOT of a benchmark on disk")
    parser.add_argument("--results", action="append", default=[], help="NAME=DIR of <sequence>.txt box files")
    parser.add_argument("--frame-width", default="1920", help="frame width of --results files: a number or 'infer'")
    parser.add_argument("--split", default="test", help="split of --index benchmarks ('all': every sequence)")
    parser.add_argument("--max-frames", type=int, default=None)
    parser.add_argument("--protocol", default="v4r")
    args = parser.parse_args(argv)
    if args.split == "all":
        args.split = None
    protocol = Protocol.preset(args.protocol)
    columns = {name: column(boxes, widths, protocol, args.max_frames) for name, (boxes, widths) in sources(args).items()}
    print(render(columns, args.protocol, args.max_frames))
    return 0


if __name__ == "__main__":
    sys.exit(main())
