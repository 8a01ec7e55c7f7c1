"""Vectorised one-pass evaluation (OPE) under a ``Protocol``.

Frames are scored in blocks of whole sequences (about ``BLOCK`` frames each, so the temporaries
stay small and are reused; no Python loop over sequences or thresholds): each block's ground
truth and predictions are stacked column by column once, the predictions prepared per the
protocol (rejection, replacement, length, frame 1), IoU and (normalized) centre errors computed
by ``tae.boxes``, and each frame's pass/fail over every threshold reduced to the index of the
first threshold it passes, so per-sequence curves are one ``bincount`` per curve and a
cumulative sum, with the toolkits' exact comparisons (``>`` for overlap, ``<=`` for errors) and
counts divided by the toolkit's denominator.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tae import boxes
from tae.evaluation.protocols import Protocol
from tae.evaluation.results import read_results, read_times
from tae.evaluation.statistics import bootstrap_intervals, paired_bootstrap

CENTRE_THRESHOLDS = np.arange(0, 51, dtype=np.float64)
NORM_THRESHOLDS = np.arange(0, 51, dtype=np.float64) / 100.0
REPORT_INDEX = 20  # P@20 px and NP@0.2
SUCCESS_RATE_INDEX = 10  # IoU > 0.5
METRICS = ("auc", "precision", "norm_precision", "success_rate")
MATLAB_EPS = float(np.finfo(float).eps)
FORMAT = "tae-ope/1"

_VALIDITY = {"nan": "finite", "wh_nonpositive": "wh_positive", "any_nonpositive": "all_positive"}


def stack_boxes(arrays: list[np.ndarray]) -> np.ndarray:
    """Concatenate ``(n_i, 4)`` box arrays into one ``(N, 4)`` array stored column by column
    (Fortran order), so that every column ``b[:, k]`` the box maths reads is contiguous."""
    return np.concatenate([a.T for a in arrays], axis=1).T


def _first_flagged(flags: np.ndarray, starts: np.ndarray) -> tuple[int, int]:
    """``(sequence, 0-based frame)`` of the first true entry of per-frame ``flags``."""
    row = int(np.flatnonzero(flags)[0])
    seq = int(np.searchsorted(starts, row, side="right")) - 1
    return seq, row - int(starts[seq])


def _offsets(lengths: np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)


def _prepare(names: tuple[str, ...], preds: list[np.ndarray], g: np.ndarray, lengths: np.ndarray,
             protocol: Protocol) -> np.ndarray:
    """All predictions ``(N, 4)`` as the protocol scores them, in the toolkits' order of steps:
    rejection (of every recorded row), length, replacement (chained within each sequence),
    zero padding, frame 1. ``preds`` are validated ``(n_i, 4)`` arrays, ``g`` the stacked GT."""
    recorded = np.array([len(p) for p in preds], dtype=np.int64)
    raw = stack_boxes(preds)
    raw_starts = _offsets(recorded)
    if protocol.reject_predictions != "none":
        with np.errstate(invalid="ignore"):
            bad = (np.isnan(raw[:, 0]) | np.isnan(raw[:, 1]) | np.isnan(raw[:, 2]) | np.isnan(raw[:, 3])
                   | (raw[:, 2] < 0) | (raw[:, 3] < 0))
        if bad.any():
            seq, frame = _first_flagged(bad, raw_starts)
            raise ValueError(
                f"sequence {names[seq]!r}: frame {frame + 1} prediction {raw[raw_starts[seq] + frame].tolist()} is NaN or "
                f"has a negative size, which protocol {protocol.name!r} rejects (reject_predictions={protocol.reject_predictions})"
            )
    starts = _offsets(lengths)
    if (recorded == lengths).all():
        p, in_record = raw, None
    else:
        if protocol.length_mismatch == "error":
            i = int(np.flatnonzero(recorded != lengths)[0])
            raise ValueError(f"sequence {names[i]!r}: {recorded[i]} predictions but {lengths[i]} ground-truth frames")
        local = np.arange(len(g)) - np.repeat(starts, lengths)
        in_record = local < np.repeat(recorded, lengths)  # rows past a short result are padded with zeros
        p = np.zeros((len(g), 4), order="F")
        p[in_record] = raw[(np.repeat(raw_starts, lengths) + local)[in_record]]
    if protocol.replace_predictions != "none":
        with np.errstate(invalid="ignore"):
            if protocol.replace_predictions == "zero_wh":
                replace = (p[:, 2] == 0) | (p[:, 3] == 0)
            else:  # MATLAB: `if (isnan(r) | r(3)<=0 | r(4)<=0) & ~isnan(anno)` is true only element-wise everywhere
                replace = ((np.isnan(p[:, 0]) & np.isnan(p[:, 1]) & np.isnan(p[:, 2]) & np.isnan(p[:, 3]))
                           | (p[:, 2] <= 0) | (p[:, 3] <= 0))
        replace &= ~(np.isnan(g[:, 0]) | np.isnan(g[:, 1]) | np.isnan(g[:, 2]) | np.isnan(g[:, 3]))
        if in_record is not None:
            replace &= in_record
        replace[starts] = False  # frame 1 is never replaced, so no chain crosses into the previous sequence
        if replace.any():
            source = np.where(replace, 0, np.arange(len(p)))
            p = p[np.maximum.accumulate(source)]  # chained: each takes the last kept box
    if protocol.first_frame == "gt":
        p[starts] = g[starts]  # p is this function's own array
    return p


def prepare_predictions(name: str, pred: np.ndarray, gt: np.ndarray, protocol: Protocol) -> np.ndarray:
    """Predictions of one sequence as the protocol scores them (in the toolkits' order of steps)."""
    try:
        pred = boxes.as_boxes(pred)
    except ValueError as err:
        raise ValueError(f"sequence {name!r} predictions: {err}") from None
    g = boxes.as_boxes(gt)
    return np.ascontiguousarray(_prepare((name,), [pred], stack_boxes([g]), np.array([len(g)]), protocol))


def threshold_index(values: np.ndarray, thresholds: np.ndarray, step: float) -> np.ndarray:
    """``np.searchsorted(thresholds, values, side="left")`` (how many thresholds are < each value)
    for thresholds within a few ulps of ``k * step`` and values that are not NaN, in O(1) per value:
    every threshold below the nearest one ``m`` is < the value and every one above is >, so the
    answer is ``m`` plus one exact comparison with ``thresholds[m]`` (ties stay exact). For the
    integers ``0, 1, ...`` it is ``ceil(value)``, exactly."""
    top = len(thresholds) - 1.0
    if step == 1.0 and np.array_equal(thresholds, np.arange(len(thresholds))):
        index = np.ceil(values)
        np.clip(index, 0.0, top + 1.0, out=index)
        return index.astype(np.intp)
    guess = np.multiply(values, 1.0 / step)
    np.rint(guess, out=guess)
    np.clip(guess, 0.0, top, out=guess)
    index = guess.astype(np.intp)
    index += np.take(thresholds, index) < values
    return index


def _frame_values(g: np.ndarray, p: np.ndarray, protocol: Protocol) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """Per frame of a block: overlap, centre error and normalized centre error, each with the
    mask of frames that are invalid for it (None: none are)."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        invalid = None if protocol.invalid_gt == "none" else ~boxes.valid_mask(g, _VALIDITY[protocol.invalid_gt])
        overlap = boxes.iou(p, g, eps=protocol.iou_eps, form=protocol.iou_form)
        # centre errors as boxes.centre_error computes them, with the centres shared by both metrics
        (px, py), (gx, gy) = boxes.centre_columns(p, protocol.centre), boxes.centre_columns(g, protocol.centre)
        centre_err = boxes.distance(px - gx, py - gy)
        # normalized: both centres divided by the GT size first, as pysot and pytracking do
        gw, gh = g[:, 2] + protocol.norm_eps, g[:, 3] + protocol.norm_eps
        norm_gx, norm_gy = gx / gw, gy / gh
        px /= gw
        px -= norm_gx
        py /= gh
        py -= norm_gy
        norm_err = boxes.distance(px, py)
        if protocol.precision_validity == "centre_positive":
            invalid_p = ~((gx > 0) & (gy > 0))
            invalid_np = ~((norm_gx > 0) & (norm_gy > 0))
        else:
            invalid_p = invalid_np = invalid
    return [(overlap, invalid), (centre_err, invalid_p), (norm_err, invalid_np)]


@dataclass(frozen=True)
class _Curve:
    """How one curve bins its per-frame values: thresholds ``t_k ~ k * step``, pass ``>`` (strict)
    or ``<=``, and what invalid frames do."""

    thresholds: np.ndarray
    step: float
    strict: bool
    handling: str

    def bins(self, values: np.ndarray, bad: np.ndarray | None) -> np.ndarray:
        """Threshold index per frame (``len(thresholds) + 1`` for excluded frames); ``values`` is overwritten."""
        fail = -np.inf if self.strict else np.inf
        np.copyto(values, fail, where=np.isnan(values))  # NaN (no box) fails every threshold
        if bad is not None and self.handling != "exclude":
            np.copyto(values, fail if self.handling == "fail" else -fail, where=bad)
        index = threshold_index(values, self.thresholds, self.step)
        if bad is not None and self.handling == "exclude":
            np.copyto(index, len(self.thresholds) + 1, where=bad)
        return index

    def fractions(self, counts: np.ndarray) -> np.ndarray:
        """``(S, T)`` fraction passing each threshold from ``(S, T + 1)`` counts per threshold index."""
        if self.strict:  # passes thresholds t < index
            passes = np.cumsum(counts[:, ::-1], axis=1)[:, ::-1][:, 1:]
        else:  # passes thresholds t >= index
            passes = np.cumsum(counts, axis=1)[:, :-1]
        return passes / counts.sum(axis=1, keepdims=True).astype(np.float64)


BLOCK = 8192  # frames per block of whole sequences: the block's temporaries stay small and are reused


def _blocks(lengths: np.ndarray, size: int = BLOCK) -> list[tuple[int, int]]:
    """Consecutive ``[i, j)`` ranges of whole sequences, each ending with the sequence in which the
    next multiple of ``size`` frames falls (so a block holds at most ``size`` frames plus one sequence)."""
    ends = np.cumsum(lengths)
    cuts = np.unique(np.searchsorted(ends, np.arange(size, ends[-1], size), side="left") + 1)
    edges = [0, *cuts[cuts < len(lengths)].tolist(), len(lengths)]
    return list(zip(edges[:-1], edges[1:]))


def _score(names: tuple[str, ...], gts: list[np.ndarray], preds: list[np.ndarray],
           protocol: Protocol) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """The success, precision and normalized precision curves ``(S, T)``, the frames ``(S,)`` and
    the frames scored per sequence ``(S, 3)``. Frames are scored in blocks of whole sequences:
    each block is stacked once, its predictions prepared, and each frame's threshold index counted
    per sequence with one ``bincount`` per curve (no loop over sequences or thresholds)."""
    curves = (
        _Curve(protocol.overlap_threshold_values(), 0.05, True, protocol.invalid_in_success),
        _Curve(CENTRE_THRESHOLDS, 1.0, False, protocol.invalid_in_precision),
        _Curve(NORM_THRESHOLDS, 0.01, False, protocol.invalid_in_norm_precision),
    )
    lengths = np.array([len(g) for g in gts], dtype=np.int64)
    sizes = [len(c.thresholds) + 2 for c in curves]
    counts = [np.empty((len(names), size), dtype=np.intp) for size in sizes]
    for i, j in _blocks(lengths):
        g = stack_boxes(gts[i:j])
        p = _prepare(names[i:j], preds[i:j], g, lengths[i:j], protocol)
        sid = np.repeat(np.arange(j - i, dtype=np.intp), lengths[i:j])
        for curve, size, total, (values, bad) in zip(curves, sizes, counts, _frame_values(g, p, protocol)):
            bins = curve.bins(values, bad)
            bins += sid * size
            total[i:j] = np.bincount(bins, minlength=(j - i) * size).reshape(j - i, size)
    out, scored = [], []
    for curve, total in zip(curves, counts):
        total = total[:, :-1]  # the last bin holds excluded frames
        n_scored = total.sum(axis=1)
        empty = np.flatnonzero(n_scored == 0)
        if len(empty):
            raise ValueError(
                f"sequence {names[empty[0]]!r} has no valid ground-truth frame, so protocol {protocol.name!r} "
                "(which excludes invalid frames) cannot score it"
            )
        out.append(curve.fractions(total))
        scored.append(n_scored)
    return out, lengths, np.stack(scored, axis=1)


@dataclass(frozen=True, eq=False)
class OPEResult:
    """Per-sequence curves of one tracker on one benchmark, with aggregates and intervals."""

    protocol: Protocol
    sequences: tuple[str, ...]
    success: np.ndarray  # (S, 21)
    precision: np.ndarray  # (S, 51)
    norm_precision: np.ndarray  # (S, 51)
    n_frames: np.ndarray  # (S,)
    n_scored: np.ndarray  # (S, 3): frames in the denominator of success, precision, norm precision
    fps: np.ndarray  # (S,), NaN where no time file
    attributes: dict[str, tuple[str, ...]] = field(default_factory=dict)
    categories: dict[str, tuple[str, ...]] = field(default_factory=dict)
    n_bootstrap: int = 1000
    seed: int = 0
    label: str | None = None

    def __len__(self) -> int:
        return len(self.sequences)

    def scores(self) -> dict[str, np.ndarray]:
        """Per-sequence scalar scores ``(S,)`` for each metric."""
        norm = self.norm_precision.mean(axis=1) if self.protocol.norm_precision_report == "curve_mean" else self.norm_precision[:, REPORT_INDEX]
        return {
            "auc": self.success.mean(axis=1),
            "precision": self.precision[:, REPORT_INDEX],
            "norm_precision": norm,
            "success_rate": self.success[:, SUCCESS_RATE_INDEX],
        }

    def kept(self) -> dict[str, np.ndarray]:
        """Per metric, the sequences that enter the mean (MATLAB drops all-zero curves)."""
        ones = np.ones(len(self), dtype=bool)
        if not self.protocol.drop_all_zero_sequences:
            return {m: ones for m in METRICS}
        success = self.success.sum(axis=1) > MATLAB_EPS
        return {"auc": success, "success_rate": success, "precision": self.precision.sum(axis=1) > MATLAB_EPS,
                "norm_precision": self.norm_precision.sum(axis=1) > MATLAB_EPS}

    def indices(self, names: Iterable[str] | None = None) -> np.ndarray:
        """Row indices of ``names`` (all sequences when None)."""
        if names is None:
            return np.arange(len(self))
        position = {n: i for i, n in enumerate(self.sequences)}
        missing = [n for n in names if n not in position]
        if missing:
            raise KeyError(f"sequences not in this result: {', '.join(missing[:5])}")
        return np.array([position[n] for n in names], dtype=np.int64)

    def summary(self, names: Iterable[str] | None = None, intervals: bool = True) -> dict[str, Any]:
        """Metrics, curves and bootstrap intervals over ``names`` (all sequences when None)."""
        idx = self.indices(names)
        kept = {m: k[idx] for m, k in self.kept().items()}
        scores = {m: s[idx] for m, s in self.scores().items()}

        def mean_curve(curves: np.ndarray, keep: np.ndarray) -> np.ndarray:
            return np.mean(curves[idx][keep], axis=0) if keep.any() else np.full(curves.shape[1], np.nan)

        success = mean_curve(self.success, kept["auc"])
        precision = mean_curve(self.precision, kept["precision"])
        norm = mean_curve(self.norm_precision, kept["norm_precision"])
        fps = self.fps[idx]
        out: dict[str, Any] = {
            "n_sequences": int(len(idx)),
            "n_frames": int(self.n_frames[idx].sum()),
            "auc": float(np.mean(success)),
            "precision": float(precision[REPORT_INDEX]),
            "norm_precision": float(np.mean(norm) if self.protocol.norm_precision_report == "curve_mean" else norm[REPORT_INDEX]),
            "success_rate": float(success[SUCCESS_RATE_INDEX]),
            "fps": float(np.nanmean(fps)) if np.isfinite(fps).any() else None,
            "success_curve": success.tolist(),
            "precision_curve": precision.tolist(),
            "norm_precision_curve": norm.tolist(),
        }
        if self.protocol.drop_all_zero_sequences:
            out["n_dropped_all_zero"] = {m: int((~kept[m]).sum()) for m in ("auc", "precision", "norm_precision")}
        if intervals and self.n_bootstrap > 0:
            out["intervals"] = {
                "method": "percentile bootstrap over sequences",
                "level": 0.95,
                "n_bootstrap": self.n_bootstrap,
                "seed": self.seed,
                **{m: list(ci) for m, ci in bootstrap_intervals({m: scores[m] for m in ("auc", "precision", "norm_precision")},
                                                                kept, self.n_bootstrap, self.seed).items()},
            }
        return out

    def groups(self) -> dict[str, dict[str, tuple[str, ...]]]:
        return {"attributes": self.attributes, "categories": self.categories}

    def group_summaries(self, kind: str) -> dict[str, Any]:
        """Per attribute or per category: the summary over its sequences (fewer than 2: not scored)."""
        out: dict[str, Any] = {}
        for group, names in sorted(self.groups()[kind].items()):
            if len(names) < 2:
                out[group] = {"n_sequences": len(names), "reported": False, "reason": "fewer than 2 sequences"}
            else:
                out[group] = {"reported": True, **self.summary(names)}
        return out

    def sequence_summaries(self) -> dict[str, Any]:
        scores = self.scores()
        out: dict[str, Any] = {}
        for i, name in enumerate(self.sequences):
            out[name] = {
                "n_frames": int(self.n_frames[i]),
                "n_scored": dict(zip(("success", "precision", "norm_precision"), map(int, self.n_scored[i]))),
                **{m: float(scores[m][i]) for m in METRICS},
                "fps": float(self.fps[i]) if np.isfinite(self.fps[i]) else None,
                "success_curve": self.success[i].tolist(),
                "precision_curve": self.precision[i].tolist(),
                "norm_precision_curve": self.norm_precision[i].tolist(),
            }
        return out

    def to_dict(self) -> dict[str, Any]:
        """The ``metrics.json`` schema: protocol and rules, overall, per-sequence/attribute/category."""
        return _json_ready({
            "format": FORMAT,
            "label": self.label,
            "protocol": self.protocol.to_dict(),
            "thresholds": {
                "overlap": self.protocol.overlap_threshold_values().tolist(),
                "centre_error_px": CENTRE_THRESHOLDS.tolist(),
                "normalized_centre_error": NORM_THRESHOLDS.tolist(),
            },
            "overall": self.summary(),
            "sequences": self.sequence_summaries(),
            "attributes": self.group_summaries("attributes"),
            "categories": self.group_summaries("categories"),
        })


def _json_ready(value: Any) -> Any:
    """NaN → None recursively, so the JSON is strict."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        try:
            if all(map(math.isfinite, value)):  # a curve of finite numbers (the common case): nothing to convert
                return list(value)
        except TypeError:  # not all numbers
            pass
        return [_json_ready(v) for v in value]
    return value


def _group_members(groups: Mapping[str, Any] | None, names: tuple[str, ...], single: bool) -> dict[str, tuple[str, ...]]:
    """Invert ``sequence -> attribute(s) / category`` into ``group -> sequences`` (in result order)."""
    out: dict[str, list[str]] = {}
    for name in names:
        value = (groups or {}).get(name)
        if value is None:
            continue
        if single:
            members = [value]
        elif isinstance(value, Mapping):  # {attribute: bool}: absent attributes are still listed (0 sequences)
            for k in value:
                out.setdefault(str(k), [])
            members = [k for k, present in value.items() if present]
        else:
            members = list(value)
        for group in members:
            out.setdefault(str(group), []).append(name)
    return {k: tuple(v) for k, v in out.items()}


def sequence_fps(times: np.ndarray) -> float:
    """got10k / pytracking speed: mean of ``1/t`` over frames with ``t > 0`` (NaN if none)."""
    t = np.asarray(times, dtype=np.float64)
    t = t[t > 0]
    return float(np.mean(1.0 / t)) if len(t) else float("nan")


def evaluate(
    gt: Mapping[str, np.ndarray],
    predictions: Mapping[str, np.ndarray],
    protocol: Protocol | None = None,
    attributes: Mapping[str, Any] | None = None,
    categories: Mapping[str, str | None] | None = None,
    times: Mapping[str, np.ndarray] | None = None,
    n_bootstrap: int = 1000,
    seed: int = 0,
    label: str | None = None,
) -> OPEResult:
    """Score ``predictions`` against ``gt`` (both ``sequence -> (N, 4)``) under ``protocol``.

    ``attributes`` maps a sequence to its attribute names (or ``{name: bool}``), ``categories`` to
    its category, ``times`` to per-frame seconds. Every sequence of ``gt`` needs a prediction.
    """
    protocol = protocol or Protocol.preset("v4r")
    names = tuple(gt)
    if not names:
        raise ValueError("no sequences to evaluate")
    missing = [n for n in names if n not in predictions]
    if missing:
        raise ValueError(f"no predictions for sequence(s) {', '.join(missing[:5])}" + (" ..." if len(missing) > 5 else ""))
    gts = []
    for name in names:
        try:
            g = boxes.as_boxes(gt[name])
        except ValueError as err:
            raise ValueError(f"sequence {name!r} ground truth: {err}") from None
        if len(g) == 0:
            raise ValueError(f"sequence {name!r} has no ground-truth frames")
        gts.append(g)
    preds = []
    for name in names:
        try:
            preds.append(boxes.as_boxes(predictions[name]))
        except ValueError as err:
            raise ValueError(f"sequence {name!r} predictions: {err}") from None
    (success, precision, norm_precision), lengths, n_scored = _score(names, gts, preds, protocol)

    fps = np.full(len(names), np.nan)
    for i, name in enumerate(names):
        if times is not None and name in times:
            fps[i] = sequence_fps(times[name])
    return OPEResult(
        protocol=protocol,
        sequences=names,
        success=success,
        precision=precision,
        norm_precision=norm_precision,
        n_frames=lengths,
        n_scored=n_scored,
        fps=fps,
        attributes=_group_members(attributes, names, single=False),
        categories=_group_members(categories, names, single=True),
        n_bootstrap=int(n_bootstrap),
        seed=int(seed),
        label=label,
    )


def evaluate_folder(
    benchmark: Any,
    results_dir: str | Path,
    protocol: Protocol | None = None,
    split: str | None = None,
    n_bootstrap: int = 1000,
    seed: int = 0,
    label: str | None = None,
) -> OPEResult:
    """Score ``<results_dir>/<seq>.txt`` (and ``<seq>_time.txt``) against a ``tae.data.Benchmark``."""
    protocol = protocol or Protocol.preset("v4r")
    sequences = benchmark.split(split)
    gt = {s.name: s.gt for s in sequences}
    lengths = {n: len(b) for n, b in gt.items()}
    predictions = read_results(results_dir, gt, protocol, lengths)
    return evaluate(
        gt,
        predictions,
        protocol,
        attributes={s.name: s.attributes for s in sequences},
        categories={s.name: s.category for s in sequences},
        times=read_times(results_dir, gt, lengths),
        n_bootstrap=n_bootstrap,
        seed=seed,
        label=label,
    )


@dataclass(frozen=True)
class Comparison:
    """Δ of a result against a baseline on the same sequences, with paired bootstrap tests."""

    result: OPEResult
    baseline: OPEResult
    n_bootstrap: int
    seed: int

    def block(self, names: Iterable[str] | None = None) -> dict[str, Any]:
        names = None if names is None else list(names)
        ours, theirs = self.result.summary(names, intervals=False), self.baseline.summary(names, intervals=False)
        idx_a = self.result.indices(names)
        idx_b = self.baseline.indices(names if names is not None else self.result.sequences)
        sa, sb = self.result.scores(), self.baseline.scores()
        ka, kb = self.result.kept(), self.baseline.kept()
        out: dict[str, Any] = {"n_sequences": int(len(idx_a))}
        for m in ("auc", "precision", "norm_precision"):
            test = paired_bootstrap(sa[m][idx_a], sb[m][idx_b], ka[m][idx_a], kb[m][idx_b], self.n_bootstrap, self.seed)
            delta = ours[m] - theirs[m]
            out[m] = {
                "value": ours[m],
                "baseline": theirs[m],
                "delta": delta,
                "delta_pp": 100.0 * delta,
                "ci": [test.low, test.high],
                "ci_pp": [100.0 * test.low, 100.0 * test.high],
                "p_value": test.p_value,
            }
        return out

    def to_dict(self) -> dict[str, Any]:
        groups: dict[str, Any] = {}
        for kind in ("attributes", "categories"):
            groups[kind] = {}
            for group, names in sorted(self.result.groups()[kind].items()):
                if len(names) < 2:
                    groups[kind][group] = {"n_sequences": len(names), "reported": False, "reason": "fewer than 2 sequences"}
                else:
                    groups[kind][group] = {"reported": True, **self.block(names)}
        return _json_ready({
            "label": self.result.label,
            "baseline": self.baseline.label,
            "protocol": self.result.protocol.name,
            "test": {"method": "paired percentile bootstrap over sequences, two-sided p-value", "level": 0.95,
                     "n_bootstrap": self.n_bootstrap, "seed": self.seed},
            "overall": self.block(),
            **groups,
        })


def compare(result: OPEResult, baseline: OPEResult, n_bootstrap: int | None = None, seed: int | None = None) -> Comparison:
    """Δ of ``result`` against ``baseline``; both must cover the same sequences under the same protocol."""
    if result.protocol != baseline.protocol:
        raise ValueError(f"cannot compare results scored under different protocols ({result.protocol.name} vs {baseline.protocol.name})")
    if set(result.sequences) != set(baseline.sequences):
        only = sorted(set(result.sequences) ^ set(baseline.sequences))
        raise ValueError(f"result and baseline cover different sequences (e.g. {', '.join(only[:5])})")
    return Comparison(result, baseline, result.n_bootstrap if n_bootstrap is None else int(n_bootstrap),
                      result.seed if seed is None else int(seed))
