"""What every reader shares: the annotation parser, the attribute-file parser, split and category
files, the report of warnings and counts, and the assembly of a ``Sequence`` from its parts.

Annotation rules (all formats): text as ``tae.data.text`` reads it (UTF-8, with or without a
byte-order mark, any line ends); values are separated by ``,``, spaces or tabs; empty trailing lines
are ignored; an empty field (``1,,2,3``) or an infinite value is an error naming the file and line;
values are kept as written (no +-1 shift). Each box then obeys ``tae.data.box_rules``: ``nan`` (any
case) in all four fields, or ``w == 0`` or ``h == 0`` (``0,0,0,0`` included), means no box (zero-size
rows are counted in the report); a negative size, a part-``nan`` row, a box beyond 10 frame sizes of
the frame, or a first box that is missing or wholly outside the first frame is an error naming the
file, line and rule (:func:`lenient_reading` reads the first two as no box, named in a warning).
"""

from __future__ import annotations

import logging
import re
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence as SequenceOf
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from tqdm import tqdm

from tae.boxes import xyxy_to_xywh
from tae.data.box_rules import LENIENT_HINT, Locate, check_extent, check_rows, line_per_row
from tae.data.frames import check_frame, image_size
from tae.data.sequence import Benchmark, Sequence
from tae.data.text import read_text
from tae.errors import DataFormatError

log = logging.getLogger("tae.data.readers")

AnnotationFormat = Literal["xywh", "xyxy", "darklabel"]
"""``xywh``: one ``x,y,w,h`` row per frame. ``xyxy``: one ``x1,y1,x2,y2`` row per frame.
``darklabel``: a DarkLabel export, rows ``frame,class,id,x,y,w,h`` (frame: a number counted from
``first_frame``, or an image file name); frames without a row have no box."""

_SEPARATORS = re.compile(r"\s*,\s*|\s+")  # two commas in a row enclose an empty field


# --------------------------------------------------------------------------- report


@dataclass
class ReadReport:
    """Warnings and counts gathered while a benchmark is read (for the validation report)."""

    warnings: list[str] = field(default_factory=list)
    zero_size_rows: dict[str, int] = field(default_factory=dict)  # sequence -> rows with w == 0 or h == 0
    truncated: dict[str, tuple[int, int]] = field(default_factory=dict)  # sequence -> (frames, boxes)


_REPORT: ContextVar[ReadReport | None] = ContextVar("tae_read_report", default=None)
_LENIENT: ContextVar[bool] = ContextVar("tae_lenient_reading", default=False)


@contextmanager
def collect_report() -> Iterator[ReadReport]:
    """Collect the warnings and counts of every reader called inside the ``with`` block."""
    report = ReadReport()
    token = _REPORT.set(report)
    try:
        yield report
    finally:
        _REPORT.reset(token)


@contextmanager
def lenient_reading(lenient: bool = True) -> Iterator[None]:
    """Inside the ``with`` block, box rows with a negative size or NaN in some fields only are read
    as no box, each file's such rows named in one warning, instead of being an error (what LaSOT's
    and GOT-10k's published annotations need; see ``tae.data.box_rules``)."""
    token = _LENIENT.set(lenient)
    try:
        yield
    finally:
        _LENIENT.reset(token)


def data_warning(message: str) -> None:
    """Log a data warning and add it to the report being collected, if any."""
    log.warning(message)
    report = _REPORT.get()
    if report is not None:
        report.warnings.append(message)


# --------------------------------------------------------------------------- text files


def _text_lines(path: Path) -> list[str]:
    """Lines of a text file without trailing empty lines; a clear error when it is not UTF-8 text."""
    lines = read_text(path).splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    return lines


def _rows(path: Path, expected: str) -> Iterator[tuple[int, list[str]]]:
    """``(line number, fields)`` per line; an empty line before the end is an error."""
    for number, line in enumerate(_text_lines(path), start=1):
        stripped = line.strip()
        if not stripped:
            raise DataFormatError(path, f"empty line inside the file (expected {expected})", line=number)
        yield number, _SEPARATORS.split(stripped)


def _number(token: str, path: Path, line: int, column: int, expected: str) -> float:
    if not token:
        raise DataFormatError(path, f"field {column} is empty (expected {expected})", line=line)
    try:
        value = float(token)
    except ValueError:
        raise DataFormatError(path, f"field {column} {token!r} is not a number (expected {expected})", line=line) from None
    if value in (float("inf"), float("-inf")):
        raise DataFormatError(path, f"field {column} {token!r} is infinite (expected {expected}; nan marks no box)",
                              line=line)
    return value


@dataclass(frozen=True)
class Annotation:
    """Boxes read from one file: ``(N, 4)`` xywh with NaN rows, the rows that had w == 0 or h == 0,
    and where each row is in the file (for errors found once the frame size is known)."""

    path: Path
    boxes: np.ndarray
    zero_size_rows: tuple[int, ...]
    locate: Locate = line_per_row


def read_annotation(
    path: str | Path,
    format: AnnotationFormat = "xywh",
    frames: SequenceOf[Path] = (),
    object_id: str | None = None,
    first_frame: int = 0,
) -> Annotation:
    """Parse one annotation file (see the module docstring for the rules shared by all formats).

    ``frames`` (the sequence's frame paths) is needed by ``darklabel``, whose rows name frames;
    ``object_id`` picks one object of a multi-object DarkLabel file; ``first_frame`` is the number
    of the first frame in DarkLabel's frame column (DarkLabel counts from 0).
    """
    path = Path(path)
    if format == "darklabel":
        boxes, lines = _read_darklabel(path, frames, object_id, first_frame)
        return make_annotation(path, boxes, lambda row: (lines.get(row), f"frame {row + first_frame}: "))
    if format in ("xywh", "xyxy"):
        expected = "4 values x,y,w,h" if format == "xywh" else "4 values x1,y1,x2,y2"
        boxes = _four_columns(path, expected)
        if format == "xyxy":  # x2 < x1 becomes a negative width, which the box rules name
            return make_annotation(path, xyxy_to_xywh(boxes), lambda row: (row + 1, "as x,y,w,h, "))
    else:
        raise ValueError(f"unknown annotation format {format!r}; expected xywh, xyxy or darklabel")
    return make_annotation(path, boxes)


def _four_columns(path: Path, expected: str) -> np.ndarray:
    """The ``(N, 4)`` numbers of a 4-column file: one numpy conversion when the file is well formed,
    else a line-by-line pass that names the first bad line."""
    fields = [_SEPARATORS.split(line.strip()) for line in _text_lines(path)]
    if all(len(f) == 4 for f in fields):
        try:
            boxes = np.array(fields, dtype=np.float64).reshape(-1, 4)
        except ValueError:
            pass
        else:
            if not np.isinf(boxes).any():
                return boxes
    values = []
    for line, fields in _rows(path, expected):
        if len(fields) != 4:
            empty = f" (field {fields.index('') + 1} is empty)" if "" in fields else ""
            raise DataFormatError(path, f"expected {expected}, got {len(fields)} values{empty}", line=line)
        values.append([_number(t, path, line, i + 1, expected) for i, t in enumerate(fields)])
    return np.array(values, dtype=np.float64).reshape(-1, 4)


def make_annotation(path: Path, boxes: np.ndarray, locate: Locate = line_per_row) -> Annotation:
    """Apply the row rules of ``tae.data.box_rules`` to parsed ``x,y,w,h`` ground-truth rows (NaN
    and zero-size rows become no box); ``locate`` says where a row is in ``path``."""
    if len(boxes) == 0:
        raise DataFormatError(path, "annotation holds no boxes")
    checked = check_rows(boxes, path, locate, kind="ground_truth", lenient=_LENIENT.get(), hint=LENIENT_HINT)
    if checked.lenient_rows:
        where = [locate(row) for row, _ in checked.lenient_rows]
        shown = ", ".join(f"{label}line {line}" if line is not None else label.rstrip(": ") for line, label in where[:5])
        data_warning(f"{path}: {len(where)} row(s) with a negative size or NaN in some fields only read as no box "
                     f"(lenient): {shown}{', ...' if len(where) > 5 else ''}")
    return Annotation(path, checked.boxes, checked.zero_size_rows, locate)


def _read_darklabel(
    path: Path, frames: SequenceOf[Path], object_id: str | None, first_frame: int
) -> tuple[np.ndarray, dict[int, int]]:
    """The ``(len(frames), 4)`` boxes of a DarkLabel export and the line of each annotated frame."""
    expected = "frame,class,id,x,y,w,h"
    if not frames:
        raise ValueError("darklabel annotations need the sequence's frames")
    by_name = {p.name: i for i, p in enumerate(frames)} | {p.stem: i for i, p in enumerate(frames)}
    rows = []
    for line, fields in _rows(path, expected):
        if len(fields) < 7:
            raise DataFormatError(path, f"expected 7 values {expected}, got {len(fields)}", line=line)
        rows.append((line, fields))
    ids = sorted({fields[2] for _, fields in rows})
    if object_id is None and len(ids) > 1:
        raise DataFormatError(path, f"holds several object ids ({', '.join(ids)}); choose one with object_id")
    boxes = np.full((len(frames), 4), np.nan)
    seen: dict[int, int] = {}
    for line, fields in rows:
        frame, oid = fields[0], fields[2]
        if object_id is not None and oid != str(object_id):
            continue
        if frame.lstrip("-").isdigit():
            index = int(frame) - first_frame
        elif frame in by_name:
            index = by_name[frame]
        else:
            raise DataFormatError(path, f"frame {frame!r} is neither a frame number nor a frame file name", line=line)
        if not 0 <= index < len(frames):
            raise DataFormatError(
                path, f"frame {frame} is outside the sequence's {len(frames)} frames (first frame {first_frame})", line=line
            )
        if index in seen:
            raise DataFormatError(path, f"frame {frame} has a second box (first on line {seen[index]})", line=line)
        seen[index] = line
        boxes[index] = [_number(t, path, line, i + 4, expected) for i, t in enumerate(fields[3:7])]
    if not seen:
        raise DataFormatError(path, f"no rows for object id {object_id!r}" if object_id is not None else "no rows")
    return boxes, seen


def read_attribute_file(path: str | Path, names: SequenceOf[str]) -> dict[str, bool]:
    """A per-sequence attribute file: one row of 0/1 flags in the order of ``names``.

    The row may use ``,``, spaces or tabs; a file holding a single ``0``/``1`` character (as
    UAVDark70's LAI files do) serves a one-name list.
    """
    path = Path(path)
    expected = f"one row of {len(names)} 0/1 flags ({', '.join(names)})"
    rows = list(_rows(path, expected))
    if len(rows) != 1:
        raise DataFormatError(path, f"expected {expected}, got {len(rows)} rows")
    line, fields = rows[0]
    if len(fields) != len(names):
        raise DataFormatError(path, f"expected {expected}, got {len(fields)} values", line=line)
    flags = [_number(t, path, line, i + 1, expected) for i, t in enumerate(fields)]
    if any(v not in (0.0, 1.0) for v in flags):
        raise DataFormatError(path, f"flags must be 0 or 1 (expected {expected})", line=line)
    return {name: bool(v) for name, v in zip(names, flags)}


def read_name_list(path: str | Path) -> list[str]:
    """A split list: sequence names separated by newlines, commas, spaces or tabs."""
    return [name for _, fields in _rows(Path(path), "sequence names") for name in fields if name]


def read_name_map(path: str | Path) -> dict[str, str]:
    """A ``sequence category`` map: two fields per line (``,``, spaces or tabs between them)."""
    path = Path(path)
    mapping: dict[str, str] = {}
    for line, fields in _rows(path, "two fields: sequence,category"):
        if len(fields) != 2:
            raise DataFormatError(path, f"expected two fields sequence,category, got {len(fields)}", line=line)
        if fields[0] in mapping:
            raise DataFormatError(path, f"sequence {fields[0]!r} is mapped twice", line=line)
        mapping[fields[0]] = fields[1]
    return mapping


def resolve_file(root: Path, value: str | Path) -> Path:
    """A list or map file named in a config: relative paths are relative to the benchmark root."""
    path = Path(value).expanduser()
    return path if path.is_absolute() else root / path


# --------------------------------------------------------------------------- splits and categories


def resolve_splits(
    root: Path,
    splits: Mapping[str, str | SequenceOf[str]] | None,
    names: SequenceOf[str],
    default_split: str | None = None,
) -> dict[str, list[str]]:
    """Split name -> sequence names, each given as a list file (relative to ``root``) or a list;
    sequences in no split join ``default_split`` when one is given (``test`` for test-only benchmarks)."""
    known = set(names)
    result: dict[str, list[str]] = {}
    owner: dict[str, str] = {}
    for split, value in (splits or {}).items():
        if isinstance(value, (str, Path)):
            source: str | Path = resolve_file(root, value)
            members = read_name_list(source)
        else:
            source, members = f"split {split!r} of the dataset config", [str(v) for v in value]
        for name in members:
            if name not in known:
                raise DataFormatError(source, f"split {split!r} names sequence {name!r}, which the benchmark does not have")
            if name in owner:
                raise DataFormatError(source, f"sequence {name!r} is in split {split!r} and in split {owner[name]!r}")
            owner[name] = split
        result[str(split)] = sorted(members)
    rest = sorted(known - set(owner))
    if default_split is not None and rest:
        result[default_split] = sorted(result.get(default_split, []) + rest)
    return result


def resolve_categories(
    root: Path,
    names: SequenceOf[str],
    categories: str | Mapping[str, str] | None = None,
    category_pattern: str | None = None,
) -> dict[str, str | None]:
    """Sequence -> category, from a map (file relative to ``root``, or a mapping) or a name regex.

    ``category_pattern`` is a regular expression whose first group is the category, matched
    against the sequence name (e.g. ``^([a-z]+)_\\d+$`` for DarkTrack2021's ``car_12``).
    """
    mapping: dict[str, str] = {}
    if isinstance(categories, (str, Path)):
        source = resolve_file(root, categories)
        mapping = read_name_map(source)
        unknown = sorted(set(mapping) - set(names))
        if unknown:
            raise DataFormatError(source, f"maps sequences the benchmark does not have: {', '.join(unknown[:5])}")
    elif categories:
        mapping = {str(k): str(v) for k, v in categories.items()}
    pattern = re.compile(category_pattern) if category_pattern else None
    result: dict[str, str | None] = {}
    for name in names:
        if name in mapping:
            result[name] = mapping[name]
        elif pattern is not None and (match := pattern.search(name)):
            result[name] = match.group(1)
        else:
            result[name] = None
    return result


# --------------------------------------------------------------------------- sequences

_NUMBERED_STEM = re.compile(r"(.*?)(\d+)")


def _shown(items: SequenceOf[str], limit: int = 5) -> str:
    return ", ".join(items[:limit]) + (f", ... ({len(items)} in all)" if len(items) > limit else "")


def check_frame_numbering(name: str, frames: SequenceOf[Path]) -> None:
    """Boxes pair with frames by position, so the frame numbers must run without a gap.

    Where most frame names are ``<prefix><number>`` (``000001.jpg``, ``img0001.png``), a name that
    does not fit that numbering (``000005 copy.png``), a number given twice or a missing number is
    an error naming the sequence and the frames: each would shift every later box onto the wrong
    frame. Folders whose frames are not numbered are left as listed.
    """
    if not frames:
        return
    matches = [_NUMBERED_STEM.fullmatch(Path(f).stem) for f in frames]
    prefixes = Counter(m.group(1) for m in matches if m)
    if not prefixes:
        return
    prefix, count = prefixes.most_common(1)[0]
    if count * 2 < len(frames):
        return
    folder = Path(frames[0]).parent
    misfits = [Path(f).name for f, m in zip(frames, matches) if not m or m.group(1) != prefix]
    if misfits:
        raise DataFormatError(folder, f"sequence {name!r}: frame(s) {_shown(misfits)} do not fit the numbering "
                              f"{prefix}<number> of the other frames (boxes pair with frames by number; remove or "
                              "rename them)")
    digits = [m.group(2) for m in matches if m]
    numbers = [int(d) for d in digits]
    times = Counter(numbers)
    repeated = sorted(Path(f).name for f, n in zip(frames, numbers) if times[n] > 1)
    if repeated:
        raise DataFormatError(folder, f"sequence {name!r}: frame number given twice: {_shown(repeated)}")
    width = Counter(len(d) for d in digits).most_common(1)[0][0]
    have = set(numbers)
    missing = [f"{prefix}{n:0{width}d}" for n in range(min(numbers), max(numbers) + 1) if n not in have]
    if missing:
        raise DataFormatError(folder, f"sequence {name!r}: frame numbering has a gap, missing {_shown(missing)} "
                              f"(between {prefix}{min(numbers):0{width}d} and {prefix}{max(numbers):0{width}d}; "
                              "boxes pair with frames by number, so every later box would land on the wrong frame)")



def build_sequence(
    name: str,
    frames: SequenceOf[Path],
    annotation: Annotation,
    attributes: Mapping[str, bool] | None = None,
    category: str | None = None,
    fps: float = 30.0,
) -> Sequence:
    """A ``Sequence`` from listed frames and parsed boxes: reads the frame size from the first
    frame's header and checks the boxes against it (``tae.data.box_rules.check_extent``), counts
    zero-size rows, and warns and truncates on a frame/box count mismatch."""
    report = _REPORT.get()
    boxes = annotation.boxes
    frame_size = image_size(frames[0])
    check_extent(boxes, frame_size, annotation.path, annotation.locate)
    keep = min(len(frames), len(boxes))
    zero_size = sum(1 for row in annotation.zero_size_rows if row < keep)
    if zero_size and report is not None:
        report.zero_size_rows[name] = zero_size
    if len(frames) != len(boxes):
        data_warning(
            f"{name}: {len(frames)} frames in {Path(frames[0]).parent} but {len(boxes)} boxes in "
            f"{annotation.path}; truncating to {keep}"
        )
        if report is not None:
            report.truncated[name] = (len(frames), len(boxes))
        frames, boxes = frames[:keep], boxes[:keep]
    return Sequence(
        name=name,
        frames=tuple(frames),
        gt=boxes,
        attributes=dict(attributes or {}),
        category=category,
        frame_size=frame_size,
        fps=float(fps),
    )


FrameCheck = Literal["header", "decode"]
"""``header``: every frame file is whole (``tae.data.frames.frame_damage``: not empty, not truncated,
an image) and of its sequence's size, read from its header; ``decode``: and it decodes in full."""


def check_benchmark_frames(benchmark: Benchmark, check: FrameCheck = "header") -> None:
    """Check every frame (and every extra frame: ``high``, ``low2``, ``light``) of ``benchmark``
    (see :data:`FrameCheck`); the first bad one is a ``DataFormatError`` naming it and the fault."""
    if check not in ("header", "decode"):
        raise ValueError(f"verify_frames must be header or decode, got {check!r}")
    work = [(seq, paths) for seq in benchmark for paths in (seq.frames, *seq.extra_frames.values())]
    total = sum(len(paths) for _, paths in work)
    with tqdm(total=total, desc=f"check frames ({check})", unit="frame", dynamic_ncols=True,
              disable=total < 5000) as bar:
        for seq, paths in work:
            for path in paths:
                size = check_frame(path, decode=check == "decode")
                if seq.frame_size is not None and size != tuple(seq.frame_size):
                    raise DataFormatError(path, f"frame of sequence {seq.name!r} is {size[0]}x{size[1]}, expected "
                                          f"{seq.frame_size[0]}x{seq.frame_size[1]} like the sequence's first frame")
            bar.update(len(paths))
