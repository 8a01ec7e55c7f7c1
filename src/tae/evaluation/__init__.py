"""OPE evaluation with toolkit-exact presets, bootstrap statistics, plots and paper tables."""

from tae.evaluation.ope import Comparison, OPEResult, compare, evaluate, evaluate_folder, prepare_predictions
from tae.evaluation.protocols import DEFAULT_PRESET, PRESETS, Protocol, parse_rule, rule_names
from tae.evaluation.results import load_annotation_folder, read_results, read_times

__all__ = [
    "DEFAULT_PRESET",
    "PRESETS",
    "Comparison",
    "OPEResult",
    "Protocol",
    "compare",
    "evaluate",
    "evaluate_folder",
    "load_annotation_folder",
    "parse_rule",
    "prepare_predictions",
    "read_results",
    "read_times",
    "rule_names",
]
