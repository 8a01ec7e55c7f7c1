"""Tracker × enhancer OPE scores on a set of sequences, run exactly as the ``track`` stage runs them.

This is what calibrates NightSynth against real night (``benchmarks/night_calibration.py``):
each tracker runs over the sequences with each enhancer attached at the whole-frame hook (what
offline enhancement gives bit for bit, see ``tae.enhancers.online``), through the same runner
and OPE scoring as the pipeline. ``modality="high"`` tracks the clean normal-light frames of a
NightSynth sequence instead of its night frames.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence as SequenceOf
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from tae.data import Sequence
from tae.enhancers.base import load_enhancer
from tae.evaluation.ope import evaluate
from tae.evaluation.protocols import Protocol
from tae.evaluation.results import read_results
from tae.trackers.base import make_tracker
from tae.trackers.runner import TrackJob, run_tracking

SCORES = ("auc", "precision", "norm_precision")


def score_cell(
    sequences: SequenceOf[Sequence],
    tracker: Mapping[str, Any],
    enhancer: Mapping[str, Any] | None,
    out_dir: Path,
    protocol: Protocol,
    n_jobs: int = 1,
) -> dict[str, float]:
    """AUC, precision and normalised precision of ``tracker`` (a ``make_tracker`` config) with
    ``enhancer`` (a ``load_enhancer`` config, ``None`` or name ``none``: raw frames) over ``sequences``.

    Results are written under ``out_dir`` in the pipeline's layout (a rerun with the same settings
    reuses them); a sequence that fails raises.
    """
    enhance = enhancer is not None and enhancer.get("name") != "none"
    settings = {"tracker": dict(tracker), "enhancer": dict(enhancer) if enhance else None, "mode": "online" if enhance else "none"}
    jobs = [
        TrackJob(seq, out_dir, partial(make_tracker, **tracker), partial(load_enhancer, **enhancer) if enhance else None,
                 "frame", mode=settings["mode"], settings=settings)
        for seq in sequences
    ]
    outcome = run_tracking(jobs, out_dir, {"tracker": tracker.get("name", "")}, n_jobs=n_jobs, threads=1, isolate=n_jobs > 1)
    if outcome.failures:
        name, trace = next(iter(outcome.failures.items()))
        raise RuntimeError(f"tracking {name} with {tracker.get('name')} failed:\n{trace}")
    gt = {s.name: s.gt for s in sequences}
    predictions = read_results(out_dir, gt, protocol, {n: len(b) for n, b in gt.items()})
    summary = evaluate(gt, predictions, protocol, n_bootstrap=0).summary(intervals=False)
    return {k: float(summary[k]) for k in SCORES}


def enhancement_table(
    sequences: SequenceOf[Sequence],
    trackers: Mapping[str, Mapping[str, Any]],
    enhancers: Mapping[str, Mapping[str, Any] | None],
    work_dir: str | Path,
    protocol: str | Protocol = "v4r",
    n_jobs: int = 1,
    modality: str | None = None,
) -> dict[str, dict[str, dict[str, float]]]:
    """``{tracker: {enhancer: {auc, precision, norm_precision}}}`` over ``sequences``.

    ``trackers`` and ``enhancers`` map a label to a config; results go to
    ``<work_dir>/<tracker>/<enhancer>/`` (``<enhancer>@<modality>`` for another modality).
    """
    protocol = protocol if isinstance(protocol, Protocol) else Protocol.preset(protocol)
    sequences = [s.rendering(modality) for s in sequences]
    work_dir = Path(work_dir)
    table: dict[str, dict[str, dict[str, float]]] = {}
    for t_label, tracker in trackers.items():
        row = table.setdefault(t_label, {})
        for e_label, enhancer in enhancers.items():
            folder = work_dir / t_label / (e_label if modality is None else f"{e_label}@{modality}")
            row[e_label] = score_cell(sequences, tracker, enhancer, folder, protocol, n_jobs)
    return table


@dataclass(frozen=True)
class Goal:
    """One calibration goal: what it asks, what was measured, whether it holds."""

    name: str
    measured: str
    met: bool


def points(table: Mapping[str, Mapping[str, Mapping[str, float]]], tracker: str, enhancer: str, base: str = "none") -> float:
    """AUC of ``tracker`` with ``enhancer`` minus without, in points (AUC × 100)."""
    return 100.0 * (table[tracker][enhancer]["auc"] - table[tracker][base]["auc"])


def calibration_goals(
    night: Mapping[str, Mapping[str, Mapping[str, float]]],
    clean: Mapping[str, Mapping[str, Mapping[str, float]]],
    stills: Mapping[str, Mapping[str, Mapping[str, float]]] | None = None,
    *,
    reference: str = "kcf",
    classical: SequenceOf[str] = ("gamma", "clahe"),
    min_drop: float = 5.0,
    min_lift: float = 3.0,
    sign_margin: float = 1.0,
) -> list[Goal]:
    """The tracking goals of NightSynth's calibration against real night (all in AUC points).

    ``night`` and ``stills`` are :func:`enhancement_table` results on NightSynth's night frames and
    on a ``stills`` benchmark of real frames, ``clean`` the ``none`` column on NightSynth's clean
    frames. Goals: ``reference`` loses at least ``min_drop`` at night; every ``classical`` enhancer
    lifts it by at least ``min_lift``; for every other tracker and enhancer, the sign of the Δ on
    NightSynth agrees with the one on ``stills`` wherever the ``stills`` Δ exceeds ``sign_margin``.
    """
    goals = []
    if reference in night and reference in clean:  # (a table without the reference tracker has only the sign goals)
        drop = 100.0 * (clean[reference]["none"]["auc"] - night[reference]["none"]["auc"])
        goals.append(Goal(f"{reference}: clean - night >= {min_drop:g} AUC points", f"{drop:+.1f}", drop >= min_drop))
        for name in classical:
            if name in night[reference]:
                lift = points(night, reference, name)
                goals.append(Goal(f"{reference}: {name} lifts night AUC by >= {min_lift:g} points", f"{lift:+.1f}", lift >= min_lift))
    for tracker, row in (stills or {}).items():
        if tracker == reference or tracker not in night:
            continue
        for name in row:
            if name == "none" or name not in night[tracker]:
                continue
            real, synth = points(stills, tracker, name), points(night, tracker, name)
            if abs(real) > sign_margin:
                goals.append(Goal(f"{tracker}: sign of the {name} delta as on stills ({real:+.1f})", f"{synth:+.1f}", real * synth > 0))
    return goals
