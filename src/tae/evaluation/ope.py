"""Vectorised one-pass evaluation (OPE) under a ``Protocol``.

All frames of all sequences are scored at once: the predictions are prepared per the protocol
(rejection, replacement, length, frame 1), IoU and (normalized) centre errors come from
``tae.boxes`` on the concatenated arrays, and each frame's pass/fail over every threshold is
reduced to the index of the first threshold it passes, so per-sequence curves are one
``bincount`` and a cumulative sum, with the toolkits' exact comparisons (``>`` for overlap,
``<=`` for errors) and counts divided by the toolkit's denominator.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tae import boxes
from tae.evaluation.protocols import Protocol
from tae.evaluation.results import read_results, read_times
from tae.evaluation.statistics import bootstrap_interval, paired_bootstrap

CENTRE_THRESHOLDS = np.arange(0, 51, dtype=np.float64)
NORM_THRESHOLDS = np.arange(0, 51, dtype=np.float64) / 100.0
REPORT_INDEX = 20  # P@20 px and NP@0.2
SUCCESS_RATE_INDEX = 10  # IoU > 0.5
METRICS = ("auc", "precision", "norm_precision", "success_rate")
MATLAB_EPS = float(np.finfo(float).eps)
FORMAT = "tae-ope/1"

_VALIDITY = {"nan": "finite", "wh_nonpositive": "wh_positive", "any_nonpositive": "all_positive"}


def rejected_rows(pred: np.ndarray, protocol: Protocol) -> np.ndarray:
    """Indices of predictions the protocol refuses to score (pytracking: NaN or negative size)."""
    if protocol.reject_predictions == "none":
        return np.zeros(0, dtype=np.int64)
    p = boxes.as_boxes(pred)
    with np.errstate(invalid="ignore"):
        bad = np.isnan(p).any(axis=1) | (p[:, 2:] < 0).any(axis=1)
    return np.flatnonzero(bad)


def _replacement_mask(pred: np.ndarray, gt: np.ndarray, protocol: Protocol) -> np.ndarray:
    gt_has_nan = np.isnan(gt).any(axis=1)
    with np.errstate(invalid="ignore"):
        if protocol.replace_predictions == "zero_wh":
            bad = (pred[:, 2:] == 0).any(axis=1)
        else:  # MATLAB: `if (isnan(r) | r(3)<=0 | r(4)<=0) & ~isnan(anno)` is true only element-wise everywhere
            bad = np.isnan(pred).all(axis=1) | (pred[:, 2:] <= 0).any(axis=1)
    mask = bad & ~gt_has_nan
    mask[0] = False
    return mask


def prepare_predictions(name: str, pred: np.ndarray, gt: np.ndarray, protocol: Protocol) -> np.ndarray:
    """Predictions of one sequence as the protocol scores them (in the toolkits' order of steps)."""
    try:
        pred = boxes.as_boxes(pred).copy()
    except ValueError as err:
        raise ValueError(f"sequence {name!r} predictions: {err}") from None
    bad = rejected_rows(pred, protocol)
    if len(bad):
        raise ValueError(
            f"sequence {name!r}: frame {bad[0] + 1} prediction {pred[bad[0]].tolist()} is NaN or has a negative "
            f"size, which protocol {protocol.name!r} rejects (reject_predictions={protocol.reject_predictions})"
        )
    n = len(gt)
    if len(pred) != n and protocol.length_mismatch == "error":
        raise ValueError(f"sequence {name!r}: {len(pred)} predictions but {n} ground-truth frames")
    pred = pred[:n]
    if protocol.replace_predictions != "none" and len(pred) > 1:
        mask = _replacement_mask(pred, gt[: len(pred)], protocol)
        source = np.where(mask, 0, np.arange(len(pred)))
        pred = pred[np.maximum.accumulate(source)]  # chained: each takes the last kept box
    if len(pred) < n:
        pred = np.concatenate([pred, np.zeros((n - len(pred), 4))])
    if protocol.first_frame == "gt":
        pred[0] = gt[0]
    return pred


def threshold_index(values: np.ndarray, thresholds: np.ndarray, step: float) -> np.ndarray:
    """``np.searchsorted(thresholds, values, side="left")`` (how many thresholds are < each value)
    for thresholds spaced ``step`` apart from 0, in O(1) per value: a guess from the spacing, then
    one exact correction each way against the threshold values themselves (ties stay exact)."""
    n = len(thresholds)
    with np.errstate(invalid="ignore", over="ignore"):
        index = np.ceil(np.clip(values / step, -1.0, float(n))).astype(np.int64)
    np.clip(index, 0, n, out=index)
    below = np.concatenate([[-np.inf], thresholds, [np.inf]])  # below[k] = thresholds[k - 1]
    index -= below[index] >= values
    np.maximum(index, 0, out=index)
    index += below[index + 1] < values
    return index


def _curves(sid: np.ndarray, keep: np.ndarray, index: np.ndarray, n_seq: int, n_thr: int, prefix: bool,
            denominators: np.ndarray) -> np.ndarray:
    """Per-sequence fraction of frames passing each threshold."""
    counts = np.bincount(sid[keep] * (n_thr + 1) + index[keep], minlength=n_seq * (n_thr + 1)).reshape(n_seq, n_thr + 1)
    if prefix:  # passes thresholds t < index
        passes = np.cumsum(counts[:, ::-1], axis=1)[:, ::-1][:, 1:]
    else:  # passes thresholds t >= index
        passes = np.cumsum(counts, axis=1)[:, :n_thr]
    return passes / denominators[:, None]


def _error_values(err: np.ndarray, invalid: np.ndarray, handling: str) -> np.ndarray:
    """Errors with NaN failing and invalid frames set to pass (``hit``) or fail every threshold."""
    values = np.where(np.isnan(err), np.inf, err)
    if handling == "hit":
        values[invalid] = -np.inf
    elif handling == "fail":
        values[invalid] = np.inf
    return values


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
                **{
                    m: list(bootstrap_interval(scores[m], kept[m], self.n_bootstrap, self.seed))
                    for m in ("auc", "precision", "norm_precision")
                },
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
        return value if np.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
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
    preds = [prepare_predictions(n, predictions[n], g, protocol) for n, g in zip(names, gts)]
    lengths = np.array([len(g) for g in gts], dtype=np.int64)
    sid = np.repeat(np.arange(len(names)), lengths)
    g = np.concatenate(gts)
    p = np.concatenate(preds)

    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if protocol.invalid_gt == "none":
            invalid = np.zeros(len(g), dtype=bool)
        else:
            invalid = ~boxes.valid_mask(g, _VALIDITY[protocol.invalid_gt])
        overlap = boxes.iou(p, g, eps=protocol.iou_eps, form=protocol.iou_form)
        # centre errors as boxes.centre_error computes them, with the centres shared by both metrics
        pred_centre, gt_centre = boxes.centres(p, protocol.centre), boxes.centres(g, protocol.centre)
        d = pred_centre - gt_centre
        centre_err = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
        # normalized: both centres divided by the GT size first, as pysot and pytracking do
        wh = g[:, 2:] + protocol.norm_eps
        gt_norm_centre = gt_centre / wh
        d = pred_centre / wh - gt_norm_centre
        norm_err = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
        if protocol.precision_validity == "centre_positive":
            invalid_p = ~((gt_centre[:, 0] > 0) & (gt_centre[:, 1] > 0))
            invalid_np = ~((gt_norm_centre[:, 0] > 0) & (gt_norm_centre[:, 1] > 0))
        else:
            invalid_p = invalid_np = invalid

    overlap = np.where(np.isnan(overlap), -np.inf, overlap)
    if protocol.invalid_in_success == "fail":
        overlap[invalid] = -np.inf
    thresholds = protocol.overlap_threshold_values()
    blocks = []
    for values, bad, handling, thr, step, strict in (
        (overlap, invalid, protocol.invalid_in_success, thresholds, 0.05, True),
        (_error_values(centre_err, invalid_p, protocol.invalid_in_precision), invalid_p, protocol.invalid_in_precision, CENTRE_THRESHOLDS, 1.0, False),
        (_error_values(norm_err, invalid_np, protocol.invalid_in_norm_precision), invalid_np, protocol.invalid_in_norm_precision, NORM_THRESHOLDS, 0.01, False),
    ):
        keep = ~bad if handling == "exclude" else np.ones(len(g), dtype=bool)
        denominators = np.bincount(sid[keep], minlength=len(names))
        empty = np.flatnonzero(denominators == 0)
        if len(empty):
            raise ValueError(
                f"sequence {names[empty[0]]!r} has no valid ground-truth frame, so protocol {protocol.name!r} "
                "(which excludes invalid frames) cannot score it"
            )
        index = threshold_index(values, thr, step)
        blocks.append((_curves(sid, keep, index, len(names), len(thr), strict, denominators.astype(np.float64)), denominators))

    fps = np.full(len(names), np.nan)
    for i, name in enumerate(names):
        if times is not None and name in times:
            fps[i] = sequence_fps(times[name])
    return OPEResult(
        protocol=protocol,
        sequences=names,
        success=blocks[0][0],
        precision=blocks[1][0],
        norm_precision=blocks[2][0],
        n_frames=lengths,
        n_scored=np.stack([b[1] for b in blocks], axis=1),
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
