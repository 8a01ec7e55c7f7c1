"""The one box convention of `tae` and vectorised box maths.

Boxes are float ``[x, y, w, h]``: 0-based, continuous pixel coordinates, exactly as the
benchmarks' annotation files store them. ``(x, y)`` is the top-left corner. A row of NaN means
"no box" (target absent or not annotated). Arrays are ``(N, 4) float64``; every function also
accepts a single box of shape ``(4,)`` and returns the matching shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

CentreConvention = Literal["half", "half_minus_one"]
"""``half``: centre ``x + w/2`` (got10k, pytracking, continuous).
``half_minus_one``: centre ``x + (w-1)/2`` (pysot-toolkit and its vision4robotics copies, OTB MATLAB)."""

IoUForm = Literal["continuous", "inclusive"]
"""``continuous``: ``x2 = x + w`` corners (got10k, pysot). ``inclusive``: ``x2 = x + w - 1`` pixel
corners with ``+1`` sides (pytracking, OTB MATLAB); equal up to rounding."""

IoUNaN = Literal["propagate", "ignore_in_min_max"]
"""``propagate``: a box with any NaN coordinate has NaN IoU (numpy, torch). ``ignore_in_min_max``:
MATLAB's ``min`` / ``max`` skip NaN, so OTB's ``calcRectInt`` gives a box whose x (or y) is NaN,
with finite w, h, the ground truth's whole extent on that axis (a finite IoU)."""

ValidityRule = Literal["finite", "wh_positive", "all_positive"]
"""``finite``: no NaN/inf. ``wh_positive``: finite and w, h > 0 (vision4robotics toolkits).
``all_positive``: finite and x, y, w, h all > 0 (StrangerZhang pysot-toolkit, OTB MATLAB)."""


def as_boxes(boxes: np.ndarray | list) -> np.ndarray:
    """Return ``boxes`` as a float64 array of shape ``(N, 4)`` (a single box becomes ``(1, 4)``)."""
    arr = np.asarray(boxes, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"expected boxes of shape (N, 4) or (4,), got {arr.shape}")
    return arr


def _rows_finite(b: np.ndarray) -> np.ndarray:
    """Rows whose four numbers are finite (column-wise: reductions over a length-4 axis are slow)."""
    return np.isfinite(b[:, 0]) & np.isfinite(b[:, 1]) & np.isfinite(b[:, 2]) & np.isfinite(b[:, 3])


def _like(result: np.ndarray, original: np.ndarray | list) -> np.ndarray:
    return result[0] if np.ndim(original) == 1 else result


def valid_mask(boxes: np.ndarray, rule: ValidityRule = "wh_positive") -> np.ndarray:
    """Boolean mask of the rows that are a usable box under a toolkit's ``rule``."""
    b = as_boxes(boxes)
    finite = _rows_finite(b)
    with np.errstate(invalid="ignore"):
        if rule == "finite":
            mask = finite
        elif rule == "wh_positive":
            mask = finite & (b[:, 2] > 0) & (b[:, 3] > 0)
        elif rule == "all_positive":
            mask = finite & (b[:, 0] > 0) & (b[:, 1] > 0) & (b[:, 2] > 0) & (b[:, 3] > 0)
        else:
            raise ValueError(f"unknown validity rule {rule!r}; expected finite, wh_positive or all_positive")
    return _like(mask, boxes)


def xywh_to_xyxy(boxes: np.ndarray) -> np.ndarray:
    """``[x, y, w, h]`` → ``[x1, y1, x2, y2]`` with ``x2 = x + w`` (continuous corners)."""
    b = as_boxes(boxes)
    out = np.concatenate([b[:, :2], b[:, :2] + b[:, 2:]], axis=1)
    return _like(out, boxes)


def xyxy_to_xywh(boxes: np.ndarray) -> np.ndarray:
    """``[x1, y1, x2, y2]`` → ``[x, y, w, h]``."""
    b = as_boxes(boxes)
    out = np.concatenate([b[:, :2], b[:, 2:] - b[:, :2]], axis=1)
    return _like(out, boxes)


def centre_columns(boxes: np.ndarray, convention: CentreConvention = "half") -> tuple[np.ndarray, np.ndarray]:
    """Box centres as two 1-D arrays ``(cx, cy)`` under a toolkit's centre ``convention``
    (column-wise, so it runs on contiguous memory for the column-ordered arrays the OPE scorer stacks)."""
    b = as_boxes(boxes)
    if convention == "half":
        return b[:, 0] + b[:, 2] * 0.5, b[:, 1] + b[:, 3] * 0.5  # * 0.5 is / 2 bit for bit
    if convention == "half_minus_one":
        return b[:, 0] + (b[:, 2] - 1.0) * 0.5, b[:, 1] + (b[:, 3] - 1.0) * 0.5
    raise ValueError(f"unknown centre convention {convention!r}; expected half or half_minus_one")


def centres(boxes: np.ndarray, convention: CentreConvention = "half") -> np.ndarray:
    """Box centres ``(N, 2)`` under a toolkit's centre ``convention``."""
    return _like(np.stack(centre_columns(boxes, convention), axis=1), boxes)


def distance(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """``sqrt(dx**2 + dy**2)`` in the toolkits' order of operations (not ``hypot``, which rounds differently)."""
    return np.sqrt(dx * dx + dy * dy)


def xywh_to_cxcywh(boxes: np.ndarray) -> np.ndarray:
    """``[x, y, w, h]`` → ``[cx, cy, w, h]`` with the continuous centre ``x + w/2``."""
    b = as_boxes(boxes)
    out = np.concatenate([b[:, :2] + b[:, 2:] / 2.0, b[:, 2:]], axis=1)
    return _like(out, boxes)


def cxcywh_to_xywh(boxes: np.ndarray) -> np.ndarray:
    """``[cx, cy, w, h]`` → ``[x, y, w, h]``."""
    b = as_boxes(boxes)
    out = np.concatenate([b[:, :2] - b[:, 2:] / 2.0, b[:, 2:]], axis=1)
    return _like(out, boxes)


def iou(a: np.ndarray, b: np.ndarray, eps: float = 0.0, form: IoUForm = "continuous", nan: IoUNaN = "propagate") -> np.ndarray:
    """Row-wise IoU of two box arrays of equal length.

    ``continuous``: intersection ``max(0, min(x2) - max(x1))`` on continuous corners (no ``+1``),
    as in got10k and pysot-toolkit, clipped to [0, 1]. ``inclusive``: the pixel-inclusive form of
    pytracking's ``calc_iou_overlap`` and OTB MATLAB's ``calcRectInt`` (``right = x + w - 1``,
    side ``max(0, min(right) - max(left) + 1)``), not clipped: algebraically the same number, but
    its rounding can put a box's IoU with itself one ulp above 1, which then passes threshold 1.0.
    A zero (or NaN) union gives 0. ``eps`` is added to the union (got10k's ``rect_iou`` adds machine
    epsilon). With ``nan="propagate"`` rows where either box is not finite give NaN; with
    ``"ignore_in_min_max"`` the formula runs as MATLAB evaluates it (see ``IoUNaN``).
    """
    pa, pb = as_boxes(a), as_boxes(b)
    if pa.shape != pb.shape:
        raise ValueError(f"iou needs arrays of equal shape, got {pa.shape} and {pb.shape}")
    if form not in ("continuous", "inclusive"):
        raise ValueError(f"unknown IoU form {form!r}; expected continuous or inclusive")
    if nan not in ("propagate", "ignore_in_min_max"):
        raise ValueError(f"unknown IoU NaN rule {nan!r}; expected propagate or ignore_in_min_max")
    skip_nan = nan == "ignore_in_min_max"
    (ax, ay, aw, ah), (bx, by, bw, bh) = pa.T, pb.T
    with np.errstate(invalid="ignore", divide="ignore"):
        inter = _side(ax, aw, bx, bw, form, skip_nan)
        inter *= _side(ay, ah, by, bh, form, skip_nan)
        union = aw * ah
        union += bw * bh
        union -= inter
        if eps:
            union += eps
        out = np.divide(inter, union, out=inter)
        np.copyto(out, 0.0, where=~(union > 0))  # a zero (or NaN) union gives 0
    if form == "continuous":
        np.clip(out, 0.0, 1.0, out=out)
    if not skip_nan:
        out[~(_rows_finite(pa) & _rows_finite(pb))] = np.nan
    return _like(out, a)


def _side(a: np.ndarray, a_size: np.ndarray, b: np.ndarray, b_size: np.ndarray, form: IoUForm,
          skip_nan: bool = False) -> np.ndarray:
    """Intersection length of intervals ``[a, a + a_size]`` and ``[b, b + b_size]`` (one axis of ``iou``);
    ``skip_nan``: with MATLAB's NaN-skipping ``min`` / ``max`` (numpy's ``fmin`` / ``fmax``)."""
    minimum, maximum = (np.fmin, np.fmax) if skip_nan else (np.minimum, np.maximum)
    if form == "continuous":
        side = minimum(a + a_size, b + b_size)
        side -= maximum(a, b)
    else:
        side = minimum(a + a_size - 1.0, b + b_size - 1.0)
        side -= maximum(a, b)
        side += 1.0
    return maximum(0.0, side, out=side)


def centre_error(a: np.ndarray, b: np.ndarray, convention: CentreConvention = "half") -> np.ndarray:
    """Row-wise Euclidean distance between box centres (pixels); NaN where either box is NaN."""
    (ax, ay), (bx, by) = centre_columns(a, convention), centre_columns(b, convention)
    return _like(distance(ax - bx, ay - by), a)


def normalized_centre_error(
    pred: np.ndarray, gt: np.ndarray, convention: CentreConvention = "half"
) -> np.ndarray:
    """Centre error with each axis divided by the ground-truth width/height (pysot/LaSOT NP)."""
    p, g = as_boxes(pred), as_boxes(gt)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = (centres(p, convention) - centres(g, convention)) / g[:, 2:]
    return _like(np.sqrt((d**2).sum(axis=1)), pred)


def clip_to_image(boxes: np.ndarray, width: float, height: float) -> np.ndarray:
    """Clip boxes to the image ``[0, width] x [0, height]``; boxes fully outside get w or h = 0."""
    xyxy = xywh_to_xyxy(as_boxes(boxes))
    xyxy[:, [0, 2]] = np.clip(xyxy[:, [0, 2]], 0.0, float(width))
    xyxy[:, [1, 3]] = np.clip(xyxy[:, [1, 3]], 0.0, float(height))
    return _like(xyxy_to_xywh(xyxy), boxes)


def area(boxes: np.ndarray) -> np.ndarray:
    """Box areas ``w * h``."""
    b = as_boxes(boxes)
    return _like(b[:, 2] * b[:, 3], boxes)


def search_size(box: np.ndarray, context: float) -> float:
    """pysot's search-region side ``context * sqrt((w + p)(h + p))`` with ``p = (w + h) / 2`` for
    one box (the training crop's and the ``search_region`` hook's geometry)."""
    w, h = float(box[2]), float(box[3])
    p = (w + h) / 2.0
    return context * math.sqrt((w + p) * (h + p))


@dataclass(frozen=True)
class CropWindow:
    """Where a tracker's resized square crop lies in its frame: the crop's top-left corner
    ``(x0, y0)`` in frame pixels and ``scale`` crop pixels per frame pixel (continuous
    coordinates: frame point ``u`` is crop point ``(u - x0) * scale``, which is what
    ``cv2.resize`` of the frame window ``[x0, x0 + side)`` to ``side * scale`` pixels does)."""

    x0: float
    y0: float
    scale: float

    def to_crop(self, boxes: np.ndarray | list) -> np.ndarray:
        """``boxes`` (frame pixels) in crop pixels; NaN rows stay NaN."""
        b = as_boxes(boxes)
        out = np.column_stack([(b[:, 0] - self.x0) * self.scale, (b[:, 1] - self.y0) * self.scale,
                               b[:, 2] * self.scale, b[:, 3] * self.scale])
        return _like(out, boxes)
