"""``external``: replay result files produced by other code (the paper's deep trackers, toolkits).

Users run SiamAPN++, PRL-Track, OSTrack, ... in their own environments and bring the files;
this tracker feeds them through the same runner, so they land in our results layout, are
validated, and score with ``tae ope`` like any other tracker.

Accepted layouts under ``results_dir`` (first match wins, per sequence):

* ``<seq>.txt``: pysot / vision4robotics ``test.py`` (comma), pytracking / OSTrack / ORTrack
  (tab-separated, usually integers), got10k OTB/UAV experiments (comma, ``%.3f``);
* ``<seq>/<seq>_001.txt``: got10k GOT-10k-style experiments (first repetition).

Times are imported from ``<seq>_time.txt`` or ``times/<seq>_time.txt`` (or the got10k
``<seq>/<seq>_time.txt``) when present. Files are text as ``tae.data.text`` reads it (UTF-8, a
byte-order mark and any line ends accepted). Each line is split on tab, comma or whitespace;
``nan`` in all four fields is a missing box, ``w == 0`` or ``h == 0`` is kept as written (a
tracker's "lost"), and a negative size, a part-``nan`` line or a box beyond 10 frame sizes of the
frame is an error naming the file and line (``tae.data.box_rules``). The line count must equal the
sequence's frame count. The first line's
relation to the ground truth is reported per sequence (``first_frame``): ``gt`` (exact),
``pysot_shift`` (``[x+0.5, y+0.5, w, h]``, what the pysot-style ``test.py`` writes), ``int``
(the GT truncated or rounded, as pytracking writers do), or ``other``; ``first_frame="gt"``
replaces line 1 by the ground truth (the evaluator's presets can also do it).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Literal

import numpy as np

from tae.data.box_rules import check_extent, check_rows
from tae.data.text import read_text
from tae.errors import DataFormatError
from tae.trackers.base import Tracker, register

_SPLIT = re.compile(r"[\t,]|\s+")


def read_result_file(path: Path, n_frames: int | None = None,
                     frame_size: tuple[int, int] | None = None) -> tuple[np.ndarray, str]:
    """``(boxes (N, 4), delimiter)`` from a result file; errors name the file and line. The boxes
    obey ``tae.data.box_rules`` for results (and, given ``frame_size``, lie within its extent)."""
    lines = read_text(path).splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    rows: list[list[float]] = []
    delimiters: set[str] = set()
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped:
            raise DataFormatError(path, "empty line (expected x,y,w,h)", line=number)
        delimiters.add("\\t" if "\t" in stripped else "," if "," in stripped else "space")
        fields = [f for f in _SPLIT.split(stripped) if f != ""]
        if len(fields) != 4:
            raise DataFormatError(path, f"{len(fields)} values {stripped!r}; expected 4 (x, y, w, h)", line=number)
        try:
            rows.append([float(f) for f in fields])
        except ValueError:
            raise DataFormatError(path, f"non-numeric value in {stripped!r}; expected 4 numbers", line=number) from None
    if n_frames is not None and len(rows) != n_frames:
        raise DataFormatError(path, f"{len(rows)} lines but the sequence has {n_frames} frames (one line per frame, frame 1 included)")
    boxes = check_rows(np.array(rows, dtype=np.float64).reshape(-1, 4), path, kind="result").boxes
    if frame_size is not None:
        check_extent(boxes, frame_size, path, first_box="no")
    return boxes, "+".join(sorted(delimiters)) or "none"


def read_time_file(path: Path, n_frames: int) -> np.ndarray:
    """Per-frame seconds (one number a line); errors name the file and line."""
    values: list[float] = []
    for number, line in enumerate(read_text(path).splitlines(), start=1):
        if line.strip():
            try:
                values.append(float(line.strip().split()[0]))
            except ValueError:
                raise DataFormatError(path, f"{line.strip()!r} is not a number of seconds", line=number) from None
    if len(values) != n_frames:
        raise DataFormatError(path, f"{len(values)} times but the sequence has {n_frames} frames")
    return np.array(values)


def first_frame_convention(first: np.ndarray, gt: np.ndarray) -> str:
    """How line 1 of a result file relates to the first GT box (see the module docstring)."""
    if not (np.isfinite(first).all() and np.isfinite(gt).all()):
        return "other"
    if np.allclose(first, gt, atol=1e-3):
        return "gt"
    if np.allclose(first, gt + np.array([0.5, 0.5, 0.0, 0.0]), atol=1e-3):
        return "pysot_shift"
    if np.array_equal(first, np.trunc(gt)) or np.array_equal(first, np.round(gt)):
        return "int"
    return "other"


@register("external")
class ExternalTracker(Tracker):
    """Replays ``results_dir/<seq>.txt`` (see the module docstring); enhancement does not apply.

    ``label`` names the tracker folder in our results (e.g. ``SiamAPN++``); ``enhancer_label``
    names the enhancer the files were produced with (their folder; the runner's own enhancer
    must be ``none``).
    """

    enhancer_hooks = ()
    reads_frames = False

    def __init__(
        self,
        results_dir: str,
        label: str = "external",
        enhancer_label: str = "none",
        first_frame: Literal["keep", "gt"] = "keep",
    ) -> None:
        super().__init__()
        if first_frame not in ("keep", "gt"):
            raise ValueError(f"first_frame must be 'keep' or 'gt', got {first_frame!r}")
        self.results_dir = Path(results_dir)
        if not self.results_dir.is_dir():
            raise DataFormatError(self.results_dir, "external results folder does not exist")
        self._label = label
        self.enhancer_label = enhancer_label
        self.first_frame = first_frame
        self._boxes = np.zeros((0, 4))
        self._next = 0
        self.imported_times: np.ndarray | None = None

    @property
    def label(self) -> str:
        return self._label

    def _find(self, name: str) -> Path:
        for candidate in (self.results_dir / f"{name}.txt", self.results_dir / name / f"{name}_001.txt"):
            if candidate.is_file():
                return candidate
        raise DataFormatError(self.results_dir, f"no result file for sequence {name!r} (looked for {name}.txt, {name}/{name}_001.txt)")

    def begin_sequence(self, name: str, n_frames: int, frame_size: tuple[int, int] | None = None) -> None:
        super().begin_sequence(name, n_frames, frame_size)
        path = self._find(name)
        self._boxes, delimiter = read_result_file(path, n_frames, frame_size)
        self._next = 0
        self.imported_times = None
        for times in (self.results_dir / f"{name}_time.txt", self.results_dir / "times" / f"{name}_time.txt",
                      self.results_dir / name / f"{name}_time.txt"):
            if times.is_file():
                self.imported_times = read_time_file(times, n_frames)
                break
        self.report = {"source": str(path), "delimiter": delimiter, "times_imported": self.imported_times is not None}

    def _init(self, frame_rgb: np.ndarray, box: np.ndarray) -> None:
        if not len(self._boxes):
            raise RuntimeError("external: init() before begin_sequence()")
        self.report["first_frame"] = first_frame_convention(self._boxes[0], box)
        if self.first_frame == "gt":
            self._boxes[0] = box
        self._next = 1

    def first_box(self, init_box: np.ndarray) -> np.ndarray:
        """The file's line 1 (the GT with ``first_frame="gt"``)."""
        return self._boxes[0].copy()

    def recorded_times(self) -> np.ndarray | None:
        """The imported ``<seq>_time.txt`` seconds, when the producer wrote them."""
        return self.imported_times

    def _update(self, frame_rgb: np.ndarray) -> tuple[np.ndarray, bool]:
        if self._next >= len(self._boxes):
            raise RuntimeError("external: more update() calls than lines in the result file")
        box = self._boxes[self._next]
        self._next += 1
        return box.copy(), bool(np.isfinite(box).all())
