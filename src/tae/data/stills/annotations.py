"""Annotated still images: one box per image, from a CSV file or a detection dataset's per-image files.

Formats:

- ``csv``: a header row naming at least ``file,x,y,w,h`` (optional ``class`` or ``category``;
  optional ``width,height``, checked against the image); ``file`` relative to the images folder.
- ``exdark``: ExDark's per-image files (Piotr Dollár's ``bbGt`` version 3, as ExDark ships them:
  ``ExDark_Annno/<Class>/<image file>.txt`` beside ``ExDark/<Class>/<image file>``): a
  ``% bbGt version=3`` line, then one object per line, ``label left top width height`` and seven
  flags. ``object`` picks one object per image.

Boxes are ``x,y,w,h`` in pixels of the image, 0-based, used as written; each obeys
``tae.data.box_rules`` with w and h > 0 and the box overlapping its image (an error names the
file, line and rule). Files are text as ``tae.data.text`` reads it (UTF-8, a byte-order mark and
any line ends accepted).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from tae.data.box_rules import check_extent, check_rows
from tae.data.frames import FRAME_EXTENSIONS, image_size
from tae.data.index import safe_join
from tae.data.readers.common import data_warning
from tae.data.text import read_text
from tae.errors import DataFormatError

StillsFormat = Literal["csv", "exdark"]
STILLS_FORMATS = ("csv", "exdark")
BBGT_HEADER = "% bbGt version=3"


@dataclass(frozen=True)
class Still:
    """One annotated image: its path relative to the images folder, box and class."""

    file: str
    box: tuple[float, float, float, float]
    category: str | None
    size: tuple[int, int]  # (width, height) from the header


def _checked_box(values: list[float], size: tuple[int, int], source: Path, line: int) -> tuple[float, float, float, float]:
    """The box of one still under ``tae.data.box_rules``: finite, w and h > 0, overlapping the image."""
    def locate(row: int) -> tuple[int, str]:
        return line, ""

    box = check_rows(np.array([values], dtype=np.float64), source, locate, kind="still").boxes
    check_extent(box, size, source, locate, first_box="required")
    x, y, w, h = (float(v) for v in box[0])
    return (x, y, w, h)


def _image(images: Path, relative: str, source: Path, line: int) -> tuple[Path, tuple[int, int]]:
    path = safe_join(images, relative, f"{source}:{line}")
    if not path.is_file():
        raise DataFormatError(source, f"image {relative!r} does not exist under {images}", line=line)
    return path, image_size(path)


def read_csv_stills(images: Path, annotations: Path) -> list[Still]:
    """Stills from a ``file,x,y,w,h[,class][,width,height]`` CSV with a header row."""
    if not annotations.is_file():
        raise DataFormatError(annotations, "annotation file does not exist (set dataset.annotations)")
    rows = list(csv.reader(io.StringIO(read_text(annotations), newline="")))
    if not rows:
        raise DataFormatError(annotations, "empty file; expected a header row file,x,y,w,h", line=1)
    header = [c.strip().lower() for c in rows[0]]
    missing = [c for c in ("file", "x", "y", "w", "h") if c not in header]
    if missing:
        raise DataFormatError(annotations, f"header lacks column(s) {', '.join(missing)}; expected file,x,y,w,h", line=1)
    column = {name: header.index(name) for name in header}
    label = column.get("class", column.get("category"))
    stills, seen = [], {}
    for number, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise DataFormatError(annotations, f"expected {len(header)} fields ({','.join(header)}), got {len(row)}", line=number)
        file = row[column["file"]].strip()
        if file in seen:
            raise DataFormatError(annotations, f"image {file!r} is listed twice (also line {seen[file]}); one box per image", line=number)
        seen[file] = number
        try:
            values = [float(row[column[k]]) for k in ("x", "y", "w", "h")]
        except ValueError:
            raise DataFormatError(annotations, f"expected numbers in x,y,w,h, got {[row[column[k]] for k in 'xywh']}", line=number) from None
        _, size = _image(images, file, annotations, number)
        if "width" in column and "height" in column:
            stated = (int(float(row[column["width"]])), int(float(row[column["height"]])))
            if stated != size:
                raise DataFormatError(annotations, f"width,height {stated} differ from the image's {size}", line=number)
        category = (row[label].strip() or None) if label is not None else None
        stills.append(Still(file, _checked_box(values, size, annotations, number), category, size))
    if not stills:
        raise DataFormatError(annotations, "no annotated images (only a header row)")
    return stills


def _read_bbgt(path: Path) -> list[tuple[str, list[float], int]]:
    lines = read_text(path).splitlines()
    if not lines or not lines[0].strip().startswith("% bbGt"):
        raise DataFormatError(path, f"expected the header {BBGT_HEADER!r}", line=1)
    objects = []
    for number, line in enumerate(lines[1:], start=2):
        parts = line.split()
        if not parts:
            continue
        if len(parts) < 5:
            raise DataFormatError(path, f"expected 'label left top width height ...', got {line!r}", line=number)
        try:
            values = [float(v) for v in parts[1:5]]
        except ValueError:
            raise DataFormatError(path, f"expected numbers for left top width height, got {parts[1:5]}", line=number) from None
        objects.append((parts[0], values, number))
    return objects


def read_exdark_stills(images: Path, annotations: Path, object: str = "largest") -> list[Still]:
    """Stills from ExDark-style ``<annotations>/<rel path>.txt`` files for ``<images>/<rel path>``.

    ``object``: ``largest`` (the largest box of the image), ``first`` (the first listed), or a
    class label (the largest box of that class, case-insensitive). Images without such an object
    are left out, and one warning counts them.
    """
    if not annotations.is_dir():
        raise DataFormatError(annotations, "annotation folder does not exist (set dataset.annotations)")
    stills, without = [], []
    for path in sorted(annotations.rglob("*.txt")):
        relative = path.relative_to(annotations).as_posix()[: -len(".txt")]
        if not relative.lower().endswith(FRAME_EXTENSIONS):
            continue
        objects = _read_bbgt(path)
        if object not in ("largest", "first"):
            objects = [o for o in objects if o[0].lower() == object.lower()]
        if not objects:
            without.append(relative)
            continue
        chosen = objects[0] if object == "first" else max(objects, key=lambda o: o[1][2] * o[1][3])
        _, size = _image(images, relative, path, chosen[2])
        stills.append(Still(relative, _checked_box(chosen[1], size, path, chosen[2]), chosen[0], size))
    if without:
        data_warning(f"{len(without)} annotated images have no {object!r} object and are left out ({', '.join(without[:3])}{', ...' if len(without) > 3 else ''})")
    if not stills:
        raise DataFormatError(annotations, f"no image with an annotated {object!r} object (files <image>.txt in bbGt format)")
    return stills


def read_stills(root: Path, format: StillsFormat, images: str, annotations: str, object: str) -> tuple[Path, list[Still]]:
    """The images folder and its stills; ``images`` and ``annotations`` are relative to ``root``."""
    if format not in STILLS_FORMATS:
        raise ValueError(f"stills annotation_format must be one of {', '.join(STILLS_FORMATS)}, got {format!r}")
    if not root.is_dir():
        raise DataFormatError(root, "folder of still images does not exist (set dataset.root)")
    image_dir = safe_join(root, images, root)
    annotation_path = safe_join(root, annotations, root)
    if format == "csv":
        return image_dir, read_csv_stills(image_dir, annotation_path)
    return image_dir, read_exdark_stills(image_dir, annotation_path, object)
