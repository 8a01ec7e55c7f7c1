"""Strict reading of result files, time files and annotation folders.

A missing file, a line that is not ``x,y,w,h``, a non-numeric field or a line count that differs
from the ground truth is a ``DataFormatError`` naming the file and line. ``nan`` is a number (a
frame without a box); ``inf`` is not. A protocol with ``length_mismatch="pad_truncate"`` lets the
length differ (the evaluator pads or truncates as pytracking does).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from operator import methodcaller
from pathlib import Path

import numpy as np

from tae.errors import DataFormatError
from tae.evaluation.protocols import Protocol

_NAMES = {",": "comma", "\t": "tab", "whitespace": "whitespace"}
ANNOTATION_DELIMITERS = (",", "\t", "whitespace")


def _split(line: str, delimiters: tuple[str, ...]) -> list[str]:
    """Split ``line`` on the first accepted delimiter it contains (whitespace splits on runs)."""
    for delimiter in delimiters:
        if delimiter == "whitespace":
            parts = line.split()
            if len(parts) > 1:
                return parts
        elif delimiter in line:
            return [p.strip() for p in line.split(delimiter)]
    return [line.strip()]


def _parse_slow(path: Path, lines: list[str], n_fields: int, delimiters: tuple[str, ...]) -> np.ndarray:
    """Line-by-line parse that reports the first bad line exactly."""
    allowed = " or ".join(_NAMES[d] for d in delimiters)
    rows = np.empty((len(lines), n_fields), dtype=np.float64)
    for i, line in enumerate(lines):
        parts = _split(line, delimiters)
        if len(parts) != n_fields:
            what = "x,y,w,h" if n_fields == 4 else "one number"
            raise DataFormatError(
                path, f"expected {what} ({n_fields} field(s) separated by {allowed}), got {line.strip()!r}", line=i + 1
            )
        for j, part in enumerate(parts):
            try:
                value = float(part)
            except ValueError:
                raise DataFormatError(path, f"field {j + 1} {part!r} is not a number", line=i + 1) from None
            if np.isinf(value):
                raise DataFormatError(path, f"field {j + 1} {part!r} is infinite; expected a finite number or nan", line=i + 1)
            rows[i, j] = value
    return rows


def _parse_fast(lines: list[str], n_fields: int, delimiter: str) -> np.ndarray | None:
    """Whole-file parse for well-formed files (one delimiter, ``n_fields`` per line); None otherwise."""
    if delimiter == "whitespace":
        if any(len(line.split()) != n_fields for line in lines):
            return None
        joined, sep = " ".join(lines), " "
    else:
        if any(count != n_fields - 1 for count in map(methodcaller("count", delimiter), lines)):
            return None
        joined, sep = delimiter.join(lines), delimiter
    try:
        values = np.fromstring(joined, dtype=np.float64, sep=sep)
    except ValueError:  # a malformed field: the line-by-line parse reports it
        return None
    if len(values) != n_fields * len(lines) or np.isinf(values).any():
        return None
    return values.reshape(len(lines), n_fields)


def parse_numeric_file(path: str | Path, n_fields: int, delimiters: tuple[str, ...]) -> np.ndarray:
    """Read ``path`` as rows of ``n_fields`` numbers; trailing blank lines are allowed, others are not."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DataFormatError(path, "file does not exist") from None
    except UnicodeDecodeError:
        raise DataFormatError(path, "not a UTF-8 text file") from None
    lines = text.rstrip("\r\n\t ").splitlines() if text.strip() else []
    if not lines:
        raise DataFormatError(path, "file is empty")
    for delimiter in delimiters:
        values = _parse_fast(lines, n_fields, delimiter)
        if values is not None:
            return values
    return _parse_slow(path, lines, n_fields, delimiters)


def read_boxes(path: str | Path, delimiters: tuple[str, ...]) -> np.ndarray:
    """One ``(N, 4)`` box file (result or annotation)."""
    return parse_numeric_file(path, 4, delimiters)


def read_results(
    folder: str | Path,
    sequence_names: Iterable[str],
    protocol: Protocol,
    lengths: Mapping[str, int] | None = None,
) -> dict[str, np.ndarray]:
    """``<folder>/<seq>.txt`` for every sequence, parsed with the protocol's delimiters.

    With ``lengths`` (ground-truth frame counts) a different line count is an error unless the
    protocol allows ``pad_truncate``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DataFormatError(folder, "results folder does not exist")
    out: dict[str, np.ndarray] = {}
    for name in sequence_names:
        path = folder / f"{name}.txt"
        if not path.is_file():
            raise DataFormatError(path, f"missing result file for sequence {name!r}")
        boxes = read_boxes(path, protocol.delimiters)
        if lengths is not None and protocol.length_mismatch == "error" and len(boxes) != lengths[name]:
            raise DataFormatError(
                path, f"has {len(boxes)} boxes but the ground truth of {name!r} has {lengths[name]} frames"
            )
        out[name] = boxes
    return out


def read_times(folder: str | Path, sequence_names: Iterable[str], lengths: Mapping[str, int] | None = None) -> dict[str, np.ndarray]:
    """Per-frame seconds from ``<seq>_time.txt`` (or got10k's ``times/<seq>_time.txt``) where present."""
    folder = Path(folder)
    out: dict[str, np.ndarray] = {}
    for name in sequence_names:
        for path in (folder / f"{name}_time.txt", folder / "times" / f"{name}_time.txt"):
            if path.is_file():
                times = parse_numeric_file(path, 1, ANNOTATION_DELIMITERS)[:, 0]
                if lengths is not None and len(times) != lengths[name]:
                    raise DataFormatError(path, f"has {len(times)} times but sequence {name!r} has {lengths[name]} frames")
                if np.isnan(times).any():
                    line = int(np.flatnonzero(np.isnan(times))[0]) + 1
                    raise DataFormatError(path, "time is nan; expected seconds", line=line)
                out[name] = times
                break
    return out


def load_annotation_folder(folder: str | Path) -> dict[str, np.ndarray]:
    """Ground truth from a folder of ``<seq>.txt`` files (comma, tab or whitespace; ``nan`` rows allowed)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DataFormatError(folder, "annotation folder does not exist")
    files = sorted(p for p in folder.glob("*.txt") if not p.name.endswith("_time.txt"))
    if not files:
        raise DataFormatError(folder, "no <sequence>.txt annotation files in the folder")
    return {p.stem: read_boxes(p, ANNOTATION_DELIMITERS) for p in files}
