"""pysot-toolkit dataset JSON, read and written.

The file holds one object per video:

    {"<video>": {"video_dir": "<video>", "init_rect": [x, y, w, h],
                 "img_names": ["<video>/img/0001.jpg", ...], "gt_rect": [[x, y, w, h], ...],
                 "attr": ["Scale Variation", ...]}}

``img_names`` are relative to the benchmark root (or to ``image_root`` under it) and may not
escape it, neither by name nor through a symbolic link (the resolved path is checked). A missing
box is ``NaN`` (pysot-toolkit's own files) or ``null`` in ``gt_rect``, and each row obeys
``tae.data.box_rules`` (errors name the video, the row and the video's line). The optional LaSOT-style
``absent`` list (one 0/1 per frame, 1 = target visible) turns frames marked 0 into no-box frames.
A key given twice in one object (a video, or a field of a video) is an error, not "the last wins".
"""

from __future__ import annotations

import json as jsonlib
import math
import re
from collections.abc import Mapping, Sequence as SequenceOf
from pathlib import Path
from typing import Any

import numpy as np

from tae.data.index import index_dict, safe_join, write_json_atomic
from tae.data.readers.common import (
    build_sequence,
    data_warning,
    make_annotation,
    resolve_categories,
    resolve_file,
    resolve_splits,
)
from tae.data.sequence import Benchmark
from tae.data.text import read_text
from tae.errors import DataFormatError

REQUIRED_KEYS = ("video_dir", "init_rect", "img_names", "gt_rect")


def _line_of(text: str, key: str) -> int | None:
    """The line where ``"key":`` first appears, so errors can point into the file."""
    match = re.search(r'"' + re.escape(key) + r'"\s*:', text)
    return text.count("\n", 0, match.start()) + 1 if match else None


def _box_row(row: Any, path: Path, line: int | None, video: str, field: str) -> list[float]:
    if row is None:
        return [math.nan] * 4
    if not isinstance(row, list) or len(row) != 4:
        raise DataFormatError(path, f"video {video!r}: {field} must be a list of 4 numbers x,y,w,h", line=line)
    try:
        return [math.nan if v is None else float(v) for v in row]
    except (TypeError, ValueError):
        raise DataFormatError(path, f"video {video!r}: {field} holds a non-number ({row!r})", line=line) from None


class _DuplicateKey(ValueError):
    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    seen: dict[str, Any] = {}
    for key, value in pairs:
        if key in seen:
            raise _DuplicateKey(key)
        seen[key] = value
    return seen


def _second_line_of(text: str, key: str) -> int | None:
    matches = list(re.finditer(r'"' + re.escape(key) + r'"\s*:', text))
    return text.count("\n", 0, matches[1].start()) + 1 if len(matches) > 1 else None


def _inside(root: Path, frame: Path, path: Path) -> Path:
    """``frame`` itself, after checking that its resolved target (symbolic links followed) is under ``root``."""
    target = frame.resolve()
    if not target.is_relative_to(root):
        raise DataFormatError(path, f"frame {frame} is a link to {target}, outside the benchmark root {root}")
    return frame


def _absent_flags(absent: Any, n_frames: int, path: Path, line: int | None, video: str) -> list[int]:
    """The ``absent`` list validated: one 0 or 1 (int or bool) per frame."""
    if not isinstance(absent, list) or len(absent) != n_frames:
        got = f"a list of {len(absent)}" if isinstance(absent, list) else f"{type(absent).__name__} {absent!r}"
        raise DataFormatError(path, f"video {video!r}: absent must be a list of {n_frames} flags 0/1 (one per "
                              f"frame), got {got}", line=line)
    bad = next((i for i, flag in enumerate(absent) if type(flag) not in (int, bool) or flag not in (0, 1)), None)
    if bad is not None:
        raise DataFormatError(path, f"video {video!r}: absent[{bad}] is {absent[bad]!r}; expected 0 or 1", line=line)
    return [int(flag) for flag in absent]


def _find_json(root: Path, json: str | None, name: str | None) -> Path:
    if json:
        return resolve_file(root, json)
    if name and (root / f"{name}.json").is_file():
        return root / f"{name}.json"
    candidates = sorted(root.glob("*.json"))
    if len(candidates) != 1:
        raise DataFormatError(root, f"expected one pysot JSON file in the root, found {len(candidates)}; set json=<file>")
    return candidates[0]


def read_pysot_json(
    root: str | Path,
    *,
    json: str | None = None,
    name: str | None = None,
    image_root: str = "",
    attribute_names: SequenceOf[str] | None = None,
    splits: Mapping[str, str | SequenceOf[str]] | None = None,
    categories: str | Mapping[str, str] | None = None,
    category_pattern: str | None = None,
    default_split: str | None = "test",
    fps: float = 30.0,
) -> Benchmark:
    """Read a pysot-toolkit JSON (``json``, default ``<root>/<name>.json`` or the root's only JSON)."""
    root = Path(root).expanduser()
    if not root.is_dir():
        raise DataFormatError(root, "benchmark root does not exist (set dataset.root)")
    path = _find_json(root, json, name)
    if not path.is_file():
        raise DataFormatError(path, "JSON file does not exist")
    text = read_text(path)
    try:
        data = jsonlib.loads(text, object_pairs_hook=_unique_keys)
    except jsonlib.JSONDecodeError as err:
        raise DataFormatError(path, f"invalid JSON ({err.msg})", line=err.lineno) from None
    except _DuplicateKey as err:
        raise DataFormatError(path, f"key {err.key!r} appears twice in one object (a JSON reader would keep only "
                              "the last)", line=_second_line_of(text, err.key)) from None
    if not isinstance(data, dict) or not data:
        raise DataFormatError(path, "expected a JSON object mapping each video name to its entry")
    image_base = safe_join(root, image_root, path) if image_root else root
    resolved_root = root.resolve()
    built = {}
    for video in sorted(data):
        entry, line = data[video], _line_of(text, video)
        if not isinstance(entry, dict) or any(k not in entry for k in REQUIRED_KEYS):
            raise DataFormatError(path, f"video {video!r}: expected keys {', '.join(REQUIRED_KEYS)}", line=line)
        names = entry["img_names"]
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise DataFormatError(path, f"video {video!r}: img_names must be a non-empty list of paths", line=line)
        frames = [safe_join(image_base, n, path) for n in names]
        missing = next((f for f in frames if not f.is_file()), None)
        if missing is not None:
            raise DataFormatError(path, f"video {video!r}: frame {missing} does not exist", line=line)
        frames = [_inside(resolved_root, f, path) for f in frames]
        rows = entry["gt_rect"]
        if not isinstance(rows, list):
            raise DataFormatError(path, f"video {video!r}: gt_rect must be a list of [x, y, w, h] rows", line=line)
        boxes = np.array([_box_row(r, path, line, video, f"gt_rect[{i}]") for i, r in enumerate(rows)]).reshape(-1, 4)
        init = _box_row(entry["init_rect"], path, line, video, "init_rect")
        if len(boxes) and not np.allclose(init, boxes[0], equal_nan=True):
            # Trackers start from gt_rect[0] here; pysot-toolkit starts from init_rect.
            data_warning(f"{video}: init_rect {init} differs from gt_rect[0] {boxes[0].tolist()} in {path}")
        absent = entry.get("absent")
        if absent is not None:
            flags = _absent_flags(absent, len(frames), path, line, video)
            hidden = [i for i, flag in enumerate(flags[: len(boxes)]) if not flag]
            if hidden:
                boxes[hidden] = np.nan
                data_warning(f"{video}: {len(hidden)} frames marked absent in {path} have no box")
        attr = entry.get("attr") or []
        if not isinstance(attr, list):
            raise DataFormatError(path, f"video {video!r}: attr must be a list of attribute names", line=line)
        label = f"video {video!r}: gt_rect"
        built[video] = (frames, make_annotation(path, boxes, lambda row, line=line, label=label: (line, f"{label}[{row}]: ")),
                        [str(a) for a in attr])
    if attribute_names is None:
        attribute_names = sorted({a for _, _, attr in built.values() for a in attr})
    known = set(attribute_names)
    category_of = resolve_categories(root, list(built), categories, category_pattern)
    sequences = {}
    for video, (frames, annotation, attr) in built.items():
        unknown = sorted(set(attr) - known)
        if unknown:
            raise DataFormatError(path, f"video {video!r}: attributes {unknown} are not in attribute_names", line=_line_of(text, video))
        flags = {a: a in attr for a in attribute_names}
        sequences[video] = build_sequence(video, frames, annotation, flags, category_of[video], fps)
    return Benchmark(
        name=name or path.stem,
        root=root,
        sequences=sequences,
        splits=resolve_splits(root, splits, list(sequences), default_split),
        attribute_names=tuple(attribute_names),
    )


def pysot_dict(benchmark: Benchmark) -> dict[str, Any]:
    """The pysot-toolkit JSON object of ``benchmark`` (``img_names`` relative to its root, NaN for no box)."""
    out = {}
    for video, entry in index_dict(benchmark)["sequences"].items():
        nan_rows = [[math.nan] * 4 if None in row else row for row in entry["gt_rect"]]
        out[video] = {
            "video_dir": entry["video_dir"],
            "init_rect": nan_rows[0],
            "img_names": entry["img_names"],
            "gt_rect": nan_rows,
            "attr": entry["attr"],
        }
    return out


def write_pysot_json(benchmark: Benchmark, path: str | Path) -> None:
    """Write ``benchmark`` as a pysot-toolkit JSON (atomically); read it back with root = ``benchmark.root``."""
    write_json_atomic(path, pysot_dict(benchmark), allow_nan=True)
