"""``index.json``: the prepared form of any benchmark (pysot schema plus split, category, attributes).

Layout:

    {"format": "tae-index/1", "name": ..., "root": ..., "attribute_names": [...],
     "splits": {"train": [...], "test": [...]},
     "sequences": {"<seq>": {"video_dir", "init_rect", "img_names", "gt_rect", "attr",
                             "split", "category", "attributes", "frame_size", "fps",
                             "extra_frames": {"high": [...], "low2": [...], "light": [...]}}}}

``sequences`` is exactly a pysot-toolkit dataset JSON (``video_dir``, ``init_rect``, ``img_names``,
``gt_rect``, ``attr``) with extra keys; ``img_names`` are relative to ``root``. Missing boxes are
written as ``null`` rows (strict JSON). ``root`` is stored as given; a relative root is relative to
the directory holding the index.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from tae.atomic import write_bytes_atomic
from tae.data.box_rules import check_extent, check_rows
from tae.data.sequence import Benchmark, Sequence
from tae.data.text import read_text
from tae.errors import DataFormatError

INDEX_FORMAT = "tae-index/1"


def safe_join(root: Path, relative: str, source: str | Path) -> Path:
    """Join ``relative`` under ``root``, refusing any path that escapes ``root``."""
    if os.path.isabs(relative):
        raise DataFormatError(source, f"path {relative!r} is absolute; expected a path relative to {root}")
    # String operations, not pathlib: this runs once per frame when an index is loaded.
    base = os.path.normpath(root)
    joined = os.path.normpath(os.path.join(base, relative))
    if joined != base and not joined.startswith(base.rstrip(os.sep) + os.sep):
        raise DataFormatError(source, f"path {relative!r} escapes the benchmark root {root}")
    return Path(joined)


def _box_rows(gt: np.ndarray) -> list[list[float] | list[None]]:
    rows = gt.tolist()
    for i in np.flatnonzero(~np.isfinite(gt).all(axis=1)):
        rows[i] = [None] * 4
    return rows


def _split_of(name: str, splits: dict[str, list[str]]) -> str | None:
    for split, names in splits.items():
        if name in names:
            return split
    return None


def relative_names(paths: Any, base: Path) -> list[str]:
    """``paths`` as POSIX strings relative to ``base`` (a prefix cut for paths under it, which is fast)."""
    prefix = str(base).rstrip(os.sep) + os.sep
    return [
        (s[len(prefix) :] if (s := str(p)).startswith(prefix) else os.path.relpath(s, base)).replace(os.sep, "/")
        for p in paths
    ]


def index_dict(benchmark: Benchmark, root: str | None = None) -> dict[str, Any]:
    """The JSON-ready index of ``benchmark``; ``root`` overrides the stored root string."""
    base = Path(benchmark.root)
    sequences: dict[str, Any] = {}
    for seq in benchmark:
        img_names = relative_names(seq.frames, base)
        rows = _box_rows(seq.gt)
        sequences[seq.name] = {
            "video_dir": Path(img_names[0]).parent.as_posix() if img_names else seq.name,
            "init_rect": rows[0] if rows else [None] * 4,
            "img_names": img_names,
            "gt_rect": rows,
            "attr": seq.attribute_names,
            "split": _split_of(seq.name, benchmark.splits),
            "category": seq.category,
            "attributes": {k: bool(v) for k, v in seq.attributes.items()},
            "frame_size": list(seq.frame_size) if seq.frame_size else None,
            "fps": float(seq.fps),
            "extra_frames": {
                k: relative_names(v, base) for k, v in sorted(seq.extra_frames.items())
            },
        }
    return {
        "format": INDEX_FORMAT,
        "name": benchmark.name,
        "root": root if root is not None else str(benchmark.root),
        "attribute_names": list(benchmark.attribute_names),
        "splits": {k: list(v) for k, v in benchmark.splits.items()},
        "sequences": sequences,
    }


def write_json_atomic(path: str | Path, data: Any, allow_nan: bool = False) -> None:
    """Write ``data`` as indented, key-stable JSON via a temp file and rename.

    ``allow_nan`` writes NaN as the ``NaN`` literal (what pysot-toolkit JSON files hold)."""
    write_text_atomic(path, json.dumps(data, indent=1, allow_nan=allow_nan) + "\n")


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write a UTF-8 text file via a temp file and rename (never a partial file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, text.encode("utf-8"))


def write_lines_atomic(path: str | Path, lines: list[str]) -> None:
    """Write text ``lines`` (newline-terminated) via a temp file and rename: never a partial file."""
    write_text_atomic(path, "".join(f"{line}\n" for line in lines))


def write_index(benchmark: Benchmark, path: str | Path, root: str | None = None) -> None:
    """Write ``benchmark`` to ``path`` as ``index.json`` (atomically), one sequence per line.

    Each sequence is encoded compactly by the C JSON encoder (``indent`` falls back to the
    pure-Python one, about 10x slower on a 100k-frame benchmark); the header stays indented.
    """
    data = index_dict(benchmark, root)
    sequences = data.pop("sequences")
    head = json.dumps(data, indent=1, allow_nan=False)[:-2]
    body = ",\n".join(
        f"  {json.dumps(name)}: {json.dumps(entry, allow_nan=False, separators=(',', ':'))}"
        for name, entry in sequences.items()
    )
    write_text_atomic(path, f'{head},\n "sequences": {{\n{body}\n }}\n}}\n')


def _gt_array(rows: Any, source: Path, seq: str, text: str, frame_size: Any) -> np.ndarray:
    """A sequence's ``gt_rect`` as boxes, checked by ``tae.data.box_rules`` (a hand-edited or foreign index)."""
    try:
        gt = np.array([[np.nan] * 4 if r is None or None in r else r for r in rows], dtype=np.float64).reshape(-1, 4)
    except (TypeError, ValueError):
        raise DataFormatError(source, f"sequence {seq!r}: gt_rect must be a list of [x, y, w, h] rows") from None

    def locate(row: int) -> tuple[int | None, str]:
        match = re.search(rf"^\s*{re.escape(json.dumps(seq))}\s*:", text, re.MULTILINE)
        return (text.count("\n", 0, match.start()) + 1 if match else None), f"sequence {seq!r}: gt_rect[{row}]: "

    gt = check_rows(gt, source, locate).boxes
    if frame_size:
        check_extent(gt, tuple(frame_size), source, locate, first_box="if_present")
    return gt


def load_index(path: str | Path) -> Benchmark:
    """Load a benchmark from its ``index.json``; frame paths are checked to stay inside the root."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "index file does not exist (run `tae prepare` first)")
    text = read_text(path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise DataFormatError(path, f"invalid JSON ({err.msg})", line=err.lineno) from None
    if not isinstance(data, dict) or data.get("format") != INDEX_FORMAT:
        raise DataFormatError(path, f"not a tae index (expected \"format\": \"{INDEX_FORMAT}\")")
    root = Path(data["root"])
    if not root.is_absolute():
        root = (path.parent / root).resolve()
    sequences: dict[str, Sequence] = {}
    for name, entry in data["sequences"].items():
        frames = tuple(safe_join(root, rel, path) for rel in entry["img_names"])
        size = entry.get("frame_size")
        sequences[name] = Sequence(
            name=name,
            frames=frames,
            gt=_gt_array(entry["gt_rect"], path, name, text, size),
            attributes={k: bool(v) for k, v in (entry.get("attributes") or {}).items()},
            category=entry.get("category"),
            frame_size=tuple(size) if size else None,
            fps=float(entry.get("fps") or 30.0),
            extra_frames={
                k: tuple(safe_join(root, rel, path) for rel in v) for k, v in (entry.get("extra_frames") or {}).items()
            },
        )
    return Benchmark(
        name=data["name"],
        root=root,
        sequences=sequences,
        splits={k: list(v) for k, v in data.get("splits", {}).items()},
        attribute_names=tuple(data.get("attribute_names", ())),
    )
