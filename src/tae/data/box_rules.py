"""The rules every box read from a file obeys: ground truth (every reader and ``index.json``),
annotated stills, and replayed result files (``tracker=external``).

Per row (:func:`check_rows`), before the frame size is known:

- ``NaN`` in all four fields: no box (UAV123's "fully occluded or outside the frame", pysot JSON's
  ``NaN`` or ``null``); ``NaN`` in some fields only is an error;
- an infinite value is an error;
- ``w < 0`` or ``h < 0`` is an error: no published convention gives a negative size a meaning. With
  ``lenient`` such a row (and a part-``NaN`` one) is read as no box and named in a warning: LaSOT
  needs it (``lion-5`` frame 553 is ``1,1,-1,-1``, ``tiger-6`` frame 118 is ``613,731,247,-11``:
  boxes of fully occluded frames), as does GOT-10k's train split;
- ``w == 0`` or ``h == 0`` (``0,0,0,0`` included): in ground truth, no box (the all-zero rows the
  vision4robotics loaders accept for a frame without the target); in a result file, kept as the
  tracker wrote it (a tracker's "lost", scored as the evaluation protocol says); in a still, an error.

With the frame size (:func:`check_extent`):

- every box lies within :data:`EXTENT` frame sizes of the frame (``-10 W <= x`` and
  ``x + w <= 11 W``, the same for y with H): a box beyond that is in another frame size's pixels
  (or not a box at all), never a target partly out of view;
- the first frame's box exists and overlaps the frame (ground truth and stills): OPE starts every
  tracker from it.

Each violation is a :class:`~tae.errors.DataFormatError` naming the file, the line and the rule.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from tae.errors import DataFormatError

EXTENT = 10
"""A box lies within this many frame widths (heights) left of and right of (above and below) the frame."""

Locate = Callable[[int], tuple[int | None, str]]
"""Row index -> (line in the file, or None; a label such as ``"video 'v': gt_rect[3]: "``)."""

BoxKind = Literal["ground_truth", "result", "still"]
"""What the rows are: ``ground_truth`` (NaN and zero-size rows mean no box), ``result`` (NaN: no
box; zero-size rows kept as written), ``still`` (one box per image: NaN and zero size are errors)."""
LENIENT_HINT = "+dataset.lenient=true reads such rows as no box"


def line_per_row(row: int) -> tuple[int | None, str]:
    """Row ``i`` is line ``i + 1`` (a file of one box per line)."""
    return row + 1, ""


def box_text(box: np.ndarray) -> str:
    return ",".join(f"{v:g}" for v in np.asarray(box, dtype=np.float64))


@dataclass(frozen=True)
class CheckedRows:
    """Boxes after the row rules: NaN where there is no box; which rows had zero size, which were
    read as no box by ``lenient`` (with the rule they broke)."""

    boxes: np.ndarray
    zero_size_rows: tuple[int, ...]
    lenient_rows: tuple[tuple[int, str], ...]


def _fail(path: Path, locate: Locate, row: int, message: str) -> DataFormatError:
    line, label = locate(row)
    return DataFormatError(path, f"{label}{message}", line=line)


def check_rows(boxes: np.ndarray, path: str | Path, locate: Locate = line_per_row, *, kind: BoxKind = "ground_truth",
               lenient: bool = False, hint: str = "") -> CheckedRows:
    """Apply the row rules (module docstring) to ``(N, 4)`` x,y,w,h rows of ``kind`` read from ``path``.

    ``hint`` ends the message of a rule ``lenient`` relaxes (what the user can set)."""
    path = Path(path)
    b = np.array(boxes, dtype=np.float64).reshape(-1, 4)
    nan = np.isnan(b)
    none = nan.all(axis=1)
    partial = nan.any(axis=1) & ~none
    infinite = np.isinf(b).any(axis=1)
    finite = ~nan.any(axis=1) & ~infinite
    with np.errstate(invalid="ignore"):
        negative = finite & ((b[:, 2] < 0) | (b[:, 3] < 0))
        zero = finite & ~negative & ((b[:, 2] == 0) | (b[:, 3] == 0))
    relaxed = (partial | negative) if lenient else np.zeros(len(b), dtype=bool)
    still = kind == "still"
    bad = infinite | (partial | negative) & ~relaxed | ((zero | none) if still else False)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        text = box_text(b[row])
        tail = f"; {hint}" if hint else ""
        if infinite[row]:
            raise _fail(path, locate, row, f"box {text} is infinite; expected finite x,y,w,h (NaN in all four marks no box)")
        if partial[row]:
            fields = ", ".join("xywh"[i] for i in np.flatnonzero(nan[row]))
            raise _fail(path, locate, row, f"box {text} is NaN in {fields} only; a frame without a box is NaN in all four "
                        f"fields{tail}")
        if negative[row]:
            size = f"w = {b[row, 2]:g}" if b[row, 2] < 0 else f"h = {b[row, 3]:g}"
            raise _fail(path, locate, row, f"box {text} has a negative size ({size}); expected w, h >= 0 "
                        f"(0,0,0,0 or NaN marks a frame without a box){tail}")
        what = f"no box ({text})" if none[row] else f"box {text} has zero size"
        raise _fail(path, locate, row, f"{what}; expected a box of finite x,y and w, h > 0")
    out = b.copy()
    out[none | relaxed | (zero if kind == "ground_truth" else False)] = np.nan
    lenient_rows = tuple((int(i), "NaN in some fields" if partial[i] else "negative size") for i in np.flatnonzero(relaxed))
    return CheckedRows(out, tuple(int(i) for i in np.flatnonzero(zero)), lenient_rows)


def check_extent(boxes: np.ndarray, frame_size: tuple[int, int], path: str | Path, locate: Locate = line_per_row, *,
                 first_box: Literal["required", "if_present", "no"] = "required") -> None:
    """Every box within :data:`EXTENT` frame sizes of a ``frame_size = (W, H)`` frame; the first
    row a box overlapping the frame (``required``; ``if_present``: when it is a box)."""
    path = Path(path)
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    width, height = frame_size
    x1, y1, x2, y2 = b[:, 0], b[:, 1], b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    with np.errstate(invalid="ignore"):
        far = (x1 < -EXTENT * width) | (x2 > (EXTENT + 1) * width) | (y1 < -EXTENT * height) | (y2 > (EXTENT + 1) * height)
    if far.any():
        row = int(np.flatnonzero(far)[0])
        raise _fail(path, locate, row, f"box {box_text(b[row])} reaches beyond {EXTENT} frame sizes of the "
                    f"{width}x{height} frame (x in [{-EXTENT * width}, {(EXTENT + 1) * width}], y in "
                    f"[{-EXTENT * height}, {(EXTENT + 1) * height}]); are the boxes in another frame size's pixels?")
    if first_box == "no" or not len(b):
        return
    if not np.isfinite(b[0]).all():
        if first_box == "required":
            raise _fail(path, locate, 0, "the first frame has no box; OPE starts every tracker from it")
        return
    if not (x1[0] < width and y1[0] < height and x2[0] > 0 and y2[0] > 0):
        raise _fail(path, locate, 0, f"the first box {box_text(b[0])} lies wholly outside the {width}x{height} "
                    "frame; OPE starts every tracker from the first frame's box")
