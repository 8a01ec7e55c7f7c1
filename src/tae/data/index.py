"""``index.json``: the prepared form of any benchmark (pysot schema plus split, category, attributes).

Layout::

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
from pathlib import Path
from typing import Any

import numpy as np

from tae.data.sequence import Benchmark, Sequence
from tae.errors import DataFormatError

INDEX_FORMAT = "tae-index/1"


def safe_join(root: Path, relative: str, source: str | Path) -> Path:
    """Join ``relative`` under ``root``, refusing any path that escapes ``root``."""
    rel = Path(relative)
    if rel.is_absolute():
        raise DataFormatError(source, f"path {relative!r} is absolute; expected a path relative to {root}")
    joined = Path(os.path.normpath(root / rel))
    base = Path(os.path.normpath(root))
    if joined != base and base not in joined.parents:
        raise DataFormatError(source, f"path {relative!r} escapes the benchmark root {root}")
    return joined


def _box_rows(gt: np.ndarray) -> list[list[float] | list[None]]:
    return [[None] * 4 if not np.isfinite(row).all() else [float(v) for v in row] for row in gt]


def _split_of(name: str, splits: dict[str, list[str]]) -> str | None:
    for split, names in splits.items():
        if name in names:
            return split
    return None


def index_dict(benchmark: Benchmark, root: str | None = None) -> dict[str, Any]:
    """The JSON-ready index of ``benchmark``; ``root`` overrides the stored root string."""
    base = Path(benchmark.root)
    sequences: dict[str, Any] = {}
    for seq in benchmark:
        img_names = [Path(os.path.relpath(p, base)).as_posix() for p in seq.frames]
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
                k: [Path(os.path.relpath(p, base)).as_posix() for p in v] for k, v in sorted(seq.extra_frames.items())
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


def write_json_atomic(path: str | Path, data: Any) -> None:
    """Write ``data`` as indented, key-stable JSON via a temp file and rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    tmp.replace(path)


def write_lines_atomic(path: str | Path, lines: list[str]) -> None:
    """Write text ``lines`` (newline-terminated) via a temp file and rename: never a partial file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text("".join(f"{line}\n" for line in lines), encoding="utf-8")
    tmp.replace(path)


def write_index(benchmark: Benchmark, path: str | Path, root: str | None = None) -> None:
    """Write ``benchmark`` to ``path`` as ``index.json`` (atomically)."""
    write_json_atomic(path, index_dict(benchmark, root))


def _gt_array(rows: Any, source: Path, seq: str) -> np.ndarray:
    try:
        return np.array([[np.nan] * 4 if r is None or None in r else r for r in rows], dtype=np.float64).reshape(-1, 4)
    except (TypeError, ValueError):
        raise DataFormatError(source, f"sequence {seq!r}: gt_rect must be a list of [x, y, w, h] rows") from None


def load_index(path: str | Path) -> Benchmark:
    """Load a benchmark from its ``index.json``; frame paths are checked to stay inside the root."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataFormatError(path, "index file does not exist (run `tae prepare` first)") from None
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
            gt=_gt_array(entry["gt_rect"], path, name),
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
