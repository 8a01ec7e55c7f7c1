"""Score any tracker's result files by OPE under a toolkit preset (AUC, P@20, NP@0.2, intervals, Δ)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tae.data import load_index, write_json_atomic
from tae.errors import DataFormatError
from tae.evaluation import PRESETS, Protocol, compare, evaluate, load_annotation_folder, parse_rule, read_results, read_times
from tae.evaluation.plots import plot_attribute_grid, plot_success_precision, write_curve_csv
from tae.evaluation.protocols import DEFAULT_PRESET


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tae ope", description=__doc__)
    parser.add_argument("--annotations", required=True, type=Path,
                        help="index.json of a prepared benchmark, or a folder of <seq>.txt annotation files")
    parser.add_argument("--results", required=True, type=Path, help="folder of <seq>.txt results (+ <seq>_time.txt)")
    parser.add_argument("--protocol", default=DEFAULT_PRESET, choices=sorted(PRESETS), help=f"toolkit preset (default {DEFAULT_PRESET})")
    parser.add_argument("--rule", action="append", default=[], metavar="RULE=VALUE",
                        help="override one protocol rule, e.g. --rule first_frame=gt (repeatable)")
    parser.add_argument("--baseline", type=Path, help="folder of baseline results: adds Δ blocks with paired bootstrap")
    parser.add_argument("--split", default=None, help="split of an index.json to score (default: all sequences)")
    parser.add_argument("--label", default=None, help="name of the scored tracker (default: the results folder name)")
    parser.add_argument("--baseline-label", default=None, help="name of the baseline (default: its folder name)")
    parser.add_argument("--n-bootstrap", type=int, default=1000, help="bootstrap resamples (0 disables intervals)")
    parser.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    parser.add_argument("--out", required=True, type=Path, help="metrics JSON to write")
    parser.add_argument("--plots", type=Path, default=None, help="folder for PNG/SVG plots and CSV curves")
    return parser


def _ground_truth(path: Path, split: str | None):
    """``(gt, attributes, categories)`` from an index.json or an annotation folder."""
    if path.is_dir():
        if split is not None:
            raise DataFormatError(path, "--split needs an index.json; an annotation folder has no splits")
        return load_annotation_folder(path), None, None
    sequences = load_index(path).split(split)
    return ({s.name: s.gt for s in sequences}, {s.name: s.attributes for s in sequences},
            {s.name: s.category for s in sequences})


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        overrides = dict(parse_rule(r) for r in args.rule)
        protocol = Protocol.preset(args.protocol, **overrides)
        gt, attributes, categories = _ground_truth(args.annotations, args.split)
        lengths = {n: len(b) for n, b in gt.items()}

        def score(folder: Path, label: str | None):
            return evaluate(gt, read_results(folder, gt, protocol, lengths), protocol, attributes=attributes,
                            categories=categories, times=read_times(folder, gt, lengths),
                            n_bootstrap=args.n_bootstrap, seed=args.seed, label=label or folder.name)

        result = score(args.results, args.label)
        report = result.to_dict()
        results = {result.label: result}
        if args.baseline is not None:
            baseline = score(args.baseline, args.baseline_label)
            if baseline.label == result.label:
                raise ValueError("result and baseline have the same label; set --label / --baseline-label")
            report["delta"] = compare(result, baseline).to_dict()
            results[baseline.label] = baseline
    except (DataFormatError, ValueError, KeyError) as err:
        print(f"tae ope: error: {err}", file=sys.stderr)
        return 2
    write_json_atomic(args.out, report)
    overall = report["overall"]
    line = f"{result.label} [{protocol.name}] AUC {overall['auc']:.3f}  P@20 {overall['precision']:.3f}  NP@0.2 {overall['norm_precision']:.3f}"
    if "delta" in report:
        d = report["delta"]["overall"]
        line += "  Δ(pp) " + " ".join(f"{m} {d[m]['delta_pp']:+.1f} (p={d[m]['p_value']:.3g})" for m in ("auc", "precision", "norm_precision"))
    print(line)
    if args.plots is not None:
        title = args.annotations.parent.name if args.annotations.is_file() else args.annotations.name
        plot_success_precision(results, args.plots, title)
        for kind in ("attributes", "categories"):
            plot_attribute_grid(results, args.plots, title, "success", kind)
        for curve in ("success", "precision", "norm_precision"):
            write_curve_csv(results, args.plots / f"{curve}.csv", curve)
    return 0
