"""Study figures of the in-crop diagnostics (``tae.trackers.diagnostics``): each measure's mean over
sequences, each sequence weighing equally as in OPE, with a percentile-bootstrap interval over
sequences (``tae.evaluation.statistics``), read from a cell's ``summary.json``."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tae.evaluation.statistics import bootstrap_intervals
from tae.reporting.grid import Cell
from tae.trackers.diagnostic_names import KINDS, MEASURES


def overall(per_sequence: Mapping[str, Mapping[str, Mapping[str, Any]]], n_bootstrap: int = 1000,
            seed: int = 0) -> dict[str, dict[str, Any]]:
    """Per kind and measure over ``per_sequence`` (``sequence_means`` by sequence name): ``mean`` of
    the sequences that have it, ``ci`` its 95% percentile-bootstrap interval over those sequences
    (None with ``n_bootstrap=0``), ``sequences`` how many; plus ``crops`` in all."""
    out: dict[str, dict[str, Any]] = {}
    names = sorted(per_sequence)
    for kind in KINDS:
        blocks = [per_sequence[n][kind] for n in names if kind in per_sequence[n]]
        if not blocks or not sum(int(b.get("crops") or 0) for b in blocks):
            continue
        result: dict[str, Any] = {"crops": sum(int(b.get("crops") or 0) for b in blocks)}
        for name in MEASURES:
            values = np.array([b[name] for b in blocks if b.get(name) is not None], dtype=np.float64)
            if not len(values):
                continue
            ci = bootstrap_intervals({name: values}, {}, n_bootstrap, seed)[name] if n_bootstrap > 0 else None
            result[name] = {"mean": float(values.mean()), "ci": None if ci is None else [ci[0], ci[1]],
                            "sequences": int(len(values))}
        out[kind] = result
    return out


def flat_metrics(summary: Mapping[str, Mapping[str, Any]], prefix: str = "crops") -> dict[str, float]:
    """``overall``'s means as ``<prefix>/<kind>/<measure>`` (the MLflow and ``metrics.json`` names)."""
    return {f"{prefix}/{kind}/{name}": float(block[name]["mean"])
            for kind, block in summary.items() for name in MEASURES if name in block}


def read_crop_diagnostics(results_root: Path, cell: Cell, sequences: Sequence[str] | None = None,
                          n_bootstrap: int = 1000, seed: int = 0) -> dict[str, dict[str, Any]] | None:
    """The in-crop diagnostics of ``cell`` (``overall`` of the sequences its ``summary.json`` has
    them for, restricted to ``sequences``); None where it has none."""
    path = Path(results_root) / cell.key / "summary.json"
    if not path.is_file():
        return None
    try:
        per_sequence = json.loads(path.read_text(encoding="utf-8")).get("diagnostics")
    except (json.JSONDecodeError, AttributeError) as exc:
        raise ValueError(f"{path}: not a summary.json of tae track ({exc})") from exc
    if not per_sequence:
        return None
    if not isinstance(per_sequence, dict):
        raise ValueError(f"{path}: not a summary.json of tae track ('diagnostics' is not an object)")
    if sequences is not None:
        keep = set(sequences)
        per_sequence = {name: block for name, block in per_sequence.items() if name in keep}
    return overall(per_sequence, n_bootstrap, seed) or None
