"""Strict reading of result files, time files and annotation folders.

Files are text as ``tae.data.text`` reads it (UTF-8, a byte-order mark and any line ends accepted).
A missing file, a line that is not ``x,y,w,h``, a non-numeric field or a line count that differs
from the ground truth is a ``DataFormatError`` naming the file and line. ``nan`` is a number (a
frame without a box); ``inf`` is not. A protocol with ``length_mismatch="pad_truncate"`` lets the
length differ (the evaluator pads or truncates as pytracking does).
"""

from __future__ import annotations

import csv
import io
import itertools
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from tae.data.text import decode_text
from tae.errors import DataFormatError
from tae.evaluation.protocols import Protocol

_NAMES = {",": "comma", "\t": "tab", "whitespace": "whitespace"}
ANNOTATION_DELIMITERS = (",", "\t", "whitespace")
# what the fast path parses: digits, signs, points, exponents, nan/inf spellings and the delimiters
_FAST_BYTES = b"0123456789.+-eEnNaAiIfFtTyY,\t \n"
_NAN_SPELLINGS = ["".join(c) for c in itertools.product(("", "+", "-"), "nN", "aA", "nN")]  # what float() reads as nan
_NEWLINE = ord("\n")
_BLANKS = re.compile(rb"[ \t]+")
_EDGE_COMMAS = re.compile(rb"^,|,$", re.MULTILINE)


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


def _comma_lines(data: bytes, n_fields: int, delimiters: tuple[str, ...]) -> bytes | None:
    """The file's lines with comma-separated fields, when the strict parser would split every line
    on one and the same delimiter; None for anything else (the strict parser then decides)."""
    data = data.rstrip(b"\r\n\t ")
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n")
    if not data or data.translate(None, _FAST_BYTES):  # empty, a lone CR, non-ASCII, control characters, quotes ...
        return None
    present = [d for d in delimiters if (b" " in data or b"\t" in data if d == "whitespace" else d.encode() in data)]
    if n_fields == 1:
        return None if present else data
    if not present:
        return None
    if present[0] != "," and b"," in data:  # a comma inside a field: not a number
        return None
    if present[0] == "\t":
        return data.replace(b"\t", b",")
    if present[0] == "whitespace":  # runs of blanks separate fields; blanks at either end of a line do not
        return _EDGE_COMMAS.sub(b"", _BLANKS.sub(b",", data))
    return data


def _parse_joined(chunks: list[bytes], n_fields: int) -> list[np.ndarray] | None:
    """Each of ``chunks`` (comma-separated lines), all parsed by one call of pandas' C parser
    (correctly rounded, as ``float`` is); None unless every line is ``n_fields`` finite numbers or ``nan``."""
    import pandas as pd  # imported here: only reading needs it

    lines = [int(np.count_nonzero(np.frombuffer(chunk, np.uint8) == _NEWLINE)) + 1 for chunk in chunks]
    try:
        frame = pd.read_csv(io.BytesIO(b"\n".join(chunks)), header=None, sep=",", engine="c", dtype=np.float64,
                            quoting=csv.QUOTE_NONE, keep_default_na=False, na_values=_NAN_SPELLINGS, comment=None,
                            low_memory=False)
    except (ValueError, pd.errors.ParserError):  # a field that is not a number, a line with too many fields
        return None
    values = frame.to_numpy(dtype=np.float64)
    # too few fields on a line is an error above; blank lines are skipped by pandas, so they change the count
    if values.shape != (sum(lines), n_fields) or np.isinf(values).any():
        return None
    return np.split(values, np.cumsum(lines)[:-1])


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise DataFormatError(path, "file does not exist") from None


def _parse_strict(path: Path, data: bytes, n_fields: int, delimiters: tuple[str, ...]) -> np.ndarray:
    """The strict line-by-line parse of one file, which names the first bad line exactly."""
    text = decode_text(path, data)
    lines = text.rstrip("\r\n\t ").splitlines() if text.strip() else []
    if not lines:
        raise DataFormatError(path, "file is empty")
    return _parse_slow(path, lines, n_fields, delimiters)


def parse_numeric_files(paths: Sequence[str | Path], n_fields: int, delimiters: tuple[str, ...]) -> list[np.ndarray]:
    """Read each file as rows of ``n_fields`` numbers; trailing blank lines are allowed, others are not.

    Fast path: the files that use one delimiter throughout are parsed together by one C-level call;
    if that fails, each of them alone. A file the fast path refuses goes to the strict line-by-line
    parser, which either reads it (e.g. mixed delimiters, blanks around ``nan``) or raises the
    ``DataFormatError`` naming its first bad line.
    """
    paths = [Path(p) for p in paths]
    data = [_read_bytes(p) for p in paths]
    chunks = [_comma_lines(d, n_fields, delimiters) for d in data]
    fast = [i for i, chunk in enumerate(chunks) if chunk is not None]
    out: list[np.ndarray | None] = [None] * len(paths)
    joined = _parse_joined([chunks[i] for i in fast], n_fields) if fast else None
    for i, values in zip(fast, joined or ()):
        out[i] = values
    if joined is None and len(fast) > 1:  # some file is not for the fast path after all: find which
        for i in fast:
            out[i] = (_parse_joined([chunks[i]], n_fields) or [None])[0]
    return [values if values is not None else _parse_strict(p, d, n_fields, delimiters)
            for p, d, values in zip(paths, data, out)]


def parse_numeric_file(path: str | Path, n_fields: int, delimiters: tuple[str, ...]) -> np.ndarray:
    """Read ``path`` as rows of ``n_fields`` numbers (see ``parse_numeric_files``)."""
    return parse_numeric_files([path], n_fields, delimiters)[0]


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
    names = list(sequence_names)
    paths = [folder / f"{name}.txt" for name in names]
    for name, path in zip(names, paths):
        if not path.is_file():
            raise DataFormatError(path, f"missing result file for sequence {name!r}")
    out = dict(zip(names, parse_numeric_files(paths, 4, protocol.delimiters)))
    if lengths is not None and protocol.length_mismatch == "error":
        for name, path in zip(names, paths):
            if len(out[name]) != lengths[name]:
                raise DataFormatError(
                    path, f"has {len(out[name])} boxes but the ground truth of {name!r} has {lengths[name]} frames"
                )
    return out


def read_times(folder: str | Path, sequence_names: Iterable[str], lengths: Mapping[str, int] | None = None) -> dict[str, np.ndarray]:
    """Per-frame seconds from ``<seq>_time.txt`` (or got10k's ``times/<seq>_time.txt``) where present."""
    folder = Path(folder)
    found: dict[str, Path] = {}
    for name in sequence_names:
        for path in (folder / f"{name}_time.txt", folder / "times" / f"{name}_time.txt"):
            if path.is_file():
                found[name] = path
                break
    out: dict[str, np.ndarray] = {}
    for (name, path), values in zip(found.items(), parse_numeric_files(list(found.values()), 1, ANNOTATION_DELIMITERS)):
        times = values[:, 0]
        if lengths is not None and len(times) != lengths[name]:
            raise DataFormatError(path, f"has {len(times)} times but sequence {name!r} has {lengths[name]} frames")
        if np.isnan(times).any():
            line = int(np.flatnonzero(np.isnan(times))[0]) + 1
            raise DataFormatError(path, "time is nan; expected seconds", line=line)
        out[name] = times
    return out


def load_annotation_folder(folder: str | Path) -> dict[str, np.ndarray]:
    """Ground truth from a folder of ``<seq>.txt`` files (comma, tab or whitespace; ``nan`` rows allowed)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DataFormatError(folder, "annotation folder does not exist")
    files = sorted(p for p in folder.glob("*.txt") if not p.name.endswith("_time.txt"))
    if not files:
        raise DataFormatError(folder, "no <sequence>.txt annotation files in the folder")
    return dict(zip((p.stem for p in files), parse_numeric_files(files, 4, ANNOTATION_DELIMITERS)))
