"""GOT-10k (Huang et al., TPAMI 2021) in its published layout: the daytime set the official
pysot-family trackers train on.

    <root>/train/list.txt                      sequence names, one per line (GOT-10k_Train_000001 ...)
    <root>/train/GOT-10k_Train_000001/00000001.jpg ...
    <root>/train/GOT-10k_Train_000001/groundtruth.txt   x,y,w,h per frame
    <root>/train/GOT-10k_Train_000001/absence.label     0/1 per frame (1: target not in view)
    <root>/train/GOT-10k_Train_000001/cover.label       0..8 per frame (visible share in eighths)
    <root>/val/...                              the same for GOT-10k_Val_*

Each sequence holds one target; a frame whose ``absence`` is 1 or whose ``cover`` is 0 has no box
(NaN row), as pytracking's GOT-10k loader marks it not visible. Counts are validated: frames,
``groundtruth.txt``, ``absence.label`` and ``cover.label`` must have one entry per frame (an error
naming the file and the counts otherwise), every name in ``list.txt`` must be a folder of the
subset, and a full subset whose size differs from the published one (train 9,335, val 180) is
warned about. The test subset (first-frame boxes only) is not a training or scoring set here.
"""

from __future__ import annotations

from collections.abc import Sequence as SequenceOf
from pathlib import Path

import numpy as np

from tae.data.frames import list_frames
from tae.data.readers.common import (
    build_sequence,
    check_frame_numbering,
    data_warning,
    make_annotation,
    read_annotation,
    read_name_list,
)
from tae.data.sequence import Benchmark, Sequence
from tae.errors import DataFormatError

PUBLISHED_COUNTS = {"train": 9335, "val": 180}
SUBSETS = tuple(PUBLISHED_COUNTS)


def _labels(path: Path, n: int, allowed: range) -> np.ndarray:
    """A per-frame integer label file (one value per line) with exactly ``n`` values in ``allowed``."""
    if not path.is_file():
        raise DataFormatError(path, "file does not exist (GOT-10k puts one beside every groundtruth.txt)")
    values = []
    for line in read_name_list(path):
        try:
            value = int(float(line))
        except ValueError:
            raise DataFormatError(path, f"{line!r} is not a number (expected integers in {allowed.start}..{allowed.stop - 1})") from None
        if value not in allowed:
            raise DataFormatError(path, f"value {value} outside {allowed.start}..{allowed.stop - 1}")
        values.append(value)
    if len(values) != n:
        raise DataFormatError(path, f"{len(values)} values for {n} frames (expected one per frame)")
    return np.asarray(values)


def read_got10k_sequence(folder: Path) -> Sequence:
    """One ``GOT-10k_*`` folder as a ``Sequence`` (boxes NaN where the target is absent or fully covered)."""
    frames = list_frames(folder)
    check_frame_numbering(folder.name, frames)
    annotation = read_annotation(folder / "groundtruth.txt")
    if len(annotation.boxes) != len(frames):
        raise DataFormatError(annotation.path, f"{len(annotation.boxes)} boxes for {len(frames)} frames in {folder}")
    absence = _labels(folder / "absence.label", len(frames), range(2))
    cover = _labels(folder / "cover.label", len(frames), range(9))
    boxes = annotation.boxes.copy()
    boxes[(absence == 1) | (cover == 0)] = np.nan
    return build_sequence(folder.name, frames, make_annotation(annotation.path, boxes), fps=10.0)


def _subset_names(folder: Path) -> list[str]:
    listing = folder / "list.txt"
    if not listing.is_file():
        return sorted(p.name for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))
    names = read_name_list(listing)
    for name in names:
        if Path(name).name != name or name in ("", ".", ".."):
            raise DataFormatError(listing, f"{name!r} is not a sequence folder name (no paths in list.txt)")
        if not (folder / name).is_dir():
            raise DataFormatError(listing, f"lists {name!r}, which is not a folder of {folder}")
    return names


def read_got10k(
    root: str | Path,
    *,
    subsets: SequenceOf[str] = ("train",),
    sequences: SequenceOf[str] | None = None,
    name: str = "got10k",
    check_published_counts: bool = True,
) -> Benchmark:
    """Read the GOT-10k ``subsets`` (``train``, ``val``) under ``root``; each becomes a split.

    ``sequences`` restricts the index to those names (e.g. a few for a smoke run).
    """
    root = Path(root).expanduser()
    if not root.is_dir():
        raise DataFormatError(root, "GOT-10k root does not exist")
    unknown = sorted(set(subsets) - set(SUBSETS))
    if unknown:
        raise ValueError(f"unknown GOT-10k subset(s) {unknown}; expected some of {', '.join(SUBSETS)}")
    wanted = set(sequences) if sequences is not None else None
    found: dict[str, Sequence] = {}
    splits: dict[str, list[str]] = {}
    for subset in subsets:
        folder = root / subset
        if not folder.is_dir():
            raise DataFormatError(folder, f"no {subset}/ folder (GOT-10k's {subset} subset)")
        names = _subset_names(folder)
        if check_published_counts and wanted is None and len(names) != PUBLISHED_COUNTS[subset]:
            data_warning(f"{name}: {subset} has {len(names)} sequences, published {PUBLISHED_COUNTS[subset]}")
        chosen = [n for n in names if wanted is None or n in wanted]
        for seq_name in chosen:
            found[seq_name] = read_got10k_sequence(folder / seq_name)
        splits[subset] = chosen
    if wanted is not None:
        missing = sorted(wanted - set(found))
        if missing:
            raise DataFormatError(root, f"sequences not in the subsets read: {', '.join(missing[:5])}")
    return Benchmark(name, root, found, splits)
