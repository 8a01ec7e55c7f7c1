"""How a benchmark's targets move in the image: the statistics that decide what holding still scores.

Per sequence, from its ground-truth boxes (frames without a box are skipped; pixel values are
scaled to a ``reference_width``-pixel-wide frame, 1920 by default, so benchmarks of different
resolutions compare):

* ``frames``: the sequence length;
* ``centre_speed``: median distance the box centre moves between consecutive boxed frames (px);
* ``centre_speed_boxes``: the same step divided by the box's √(w·h), median (sizes per frame);
* ``excursion``: the farthest the centre gets from its frame-1 position (px);
* ``excursion_boxes``: ``excursion`` divided by the frame-1 box's √(w·h);
* ``scale_change``: the largest ratio of √(w·h) to frame 1's, either way (≥ 1);
* ``first_size``: the frame-1 box's √(w·h) (px).

``centre_speed_boxes``, ``excursion_boxes`` and ``scale_change`` do not depend on the resolution,
so they compare even where a benchmark's frame sizes are unknown.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

REFERENCE_WIDTH = 1920.0
STATISTICS = ("frames", "centre_speed", "centre_speed_boxes", "excursion", "excursion_boxes", "scale_change", "first_size")


def sequence_motion(gt: np.ndarray, frame_width: float, reference_width: float = REFERENCE_WIDTH) -> dict[str, float]:
    """The motion statistics of one sequence's ``(N, 4)`` boxes (see the module docstring)."""
    gt = np.asarray(gt, dtype=np.float64).reshape(-1, 4)
    if len(gt) == 0 or not np.isfinite(gt[0]).all() or gt[0, 2] <= 0 or gt[0, 3] <= 0:
        raise ValueError("motion statistics need a frame-1 box with positive width and height")
    scale = reference_width / float(frame_width)
    boxed = np.isfinite(gt).all(axis=1) & (gt[:, 2] > 0) & (gt[:, 3] > 0)
    centre = (gt[:, :2] + gt[:, 2:] / 2) * scale
    size = np.sqrt(np.where(boxed, gt[:, 2] * gt[:, 3], np.nan)) * scale
    pairs = boxed[1:] & boxed[:-1]
    step = np.linalg.norm(np.diff(centre, axis=0), axis=1)[pairs]
    excursion = np.linalg.norm(centre[boxed] - centre[0], axis=1).max()
    log_scale = np.abs(np.log(size[boxed] / size[0]))
    return {
        "frames": float(len(gt)),
        "centre_speed": float(np.median(step)) if len(step) else 0.0,
        "centre_speed_boxes": float(np.median(step / size[1:][pairs])) if len(step) else 0.0,
        "excursion": float(excursion),
        "excursion_boxes": float(excursion / size[0]),
        "scale_change": float(np.exp(log_scale.max())),
        "first_size": float(size[0]),
    }


def motion_table(
    boxes: Mapping[str, np.ndarray], frame_widths: Mapping[str, float], max_frames: int | None = None,
    reference_width: float = REFERENCE_WIDTH,
) -> dict[str, dict[str, float]]:
    """``{sequence: statistics}``; ``max_frames`` keeps only each sequence's first frames (to compare
    benchmarks at the same length)."""
    missing = sorted(set(boxes) - set(frame_widths))
    if missing:
        raise ValueError(f"no frame width for sequence(s) {', '.join(missing[:5])}")
    return {name: sequence_motion(gt[:max_frames], frame_widths[name], reference_width) for name, gt in boxes.items()}


def summarise_motion(rows: Iterable[Mapping[str, float]]) -> dict[str, dict[str, float]]:
    """Per statistic: median, 10th and 90th percentiles over the sequences."""
    rows = list(rows)
    if not rows:
        raise ValueError("no sequences to summarise")
    out = {}
    for key in STATISTICS:
        values = np.array([r[key] for r in rows])
        out[key] = {"median": float(np.median(values)), "p10": float(np.percentile(values, 10)),
                    "p90": float(np.percentile(values, 90))}
    return out


def infer_frame_width(boxes: np.ndarray, widths: tuple[tuple[int, int], ...] = ((1920, 1080), (3840, 2160))) -> int:
    """The smallest of ``widths`` (width, height) whose frame holds every box centre: the frame size of
    a tracker's result file, where pysot-style trackers clip the centre to the image (DarkTrack2021
    mixes 1080p and 4K sequences)."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    centre = boxes[:, :2] + boxes[:, 2:] / 2
    reach = np.nanmax(centre, axis=0)
    for width, height in widths:
        if reach[0] <= width + 1 and reach[1] <= height + 1:
            return width
    return widths[-1][0]
