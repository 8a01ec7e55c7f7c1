"""Frame I/O: RGB uint8 arrays in, image sizes from headers only, and checks that a frame file is
whole (:func:`frame_damage`: its structure, read from its header and its end; :func:`check_frame`
adds a full decode on request)."""

from __future__ import annotations

import io
import os
import re
from pathlib import Path
from typing import BinaryIO

import cv2
import numpy as np
from PIL import Image

from tae.atomic import write_bytes_atomic
from tae.errors import DataFormatError

FRAME_EXTENSIONS = (".jpg", ".jpeg", ".png", ".bmp")


TAIL_BYTES = 4096
"""How far from a file's end its end marker (JPEG's FF D9, PNG's IEND chunk) may lie (trailing bytes)."""

_JPEG, _PNG, _BMP = b"\xff\xd8", b"\x89PNG\r\n\x1a\n", b"BM"
_JPEG_END, _PNG_END = b"\xff\xd9", b"IEND\xaeB`\x82"


def _jpeg_scan_start(f: BinaryIO) -> int | None:
    """Offset of the first scan's data: the markers before it are walked by their lengths."""
    f.seek(2)
    while True:
        if f.read(1) != b"\xff":
            return None
        marker = f.read(1)
        while marker == b"\xff":  # fill bytes
            marker = f.read(1)
        if not marker or marker == b"\xd9":
            return None
        if marker == b"\xda":
            return f.tell()
        if marker == b"\x01" or b"\xd0" <= marker <= b"\xd7":  # markers without a length
            continue
        length = f.read(2)
        if len(length) < 2:
            return None
        f.seek(int.from_bytes(length, "big") - 2, os.SEEK_CUR)


def _damage(f: BinaryIO, size: int) -> str | None:
    """What is wrong with the structure of the image file ``f`` of ``size`` bytes; None when whole."""
    if size == 0:
        return "empty file (0 bytes)"
    head = f.read(16)
    if head.startswith(_JPEG):
        scan = _jpeg_scan_start(f)
        if scan is None:
            if f.tell() >= size:
                return f"truncated JPEG: the file ends inside its header, before any image data ({size} bytes)"
            return f"broken JPEG: no image data (the markers of its header end before a scan; {size} bytes)"
        f.seek(max(scan, size - TAIL_BYTES))
        if _JPEG_END not in f.read():  # entropy-coded data never holds FF D9: the first one after the scan ends it
            return f"truncated JPEG: its image data has no end-of-image marker FF D9 ({size} bytes)"
        return None
    if head.startswith(_PNG):
        f.seek(max(0, size - TAIL_BYTES))
        return None if _PNG_END in f.read() else f"truncated PNG: no IEND chunk at its end ({size} bytes)"
    if head.startswith(_BMP) and len(head) >= 6:
        declared = int.from_bytes(head[2:6], "little")
        return None if size >= declared else f"truncated BMP: {size} of the {declared} bytes its header declares"
    return f"not a JPEG, PNG or BMP file (it starts with {head[:8].hex(' ').upper()})"


def frame_damage(path: str | Path) -> str | None:
    """What is wrong with the structure of frame file ``path`` (empty, truncated, not an image),
    read from its header and its last :data:`TAIL_BYTES` bytes only; None when it is whole."""
    with open(path, "rb") as f:
        return _damage(f, os.fstat(f.fileno()).st_size)


def read_frame(path: str | Path) -> np.ndarray:
    """Read an image file as RGB ``uint8 (H, W, 3)``; a clear error names an unreadable file and
    what is wrong with it (a truncated frame is an error, never a partly grey image)."""
    try:
        data = Path(path).read_bytes()
    except (FileNotFoundError, IsADirectoryError):
        raise DataFormatError(path, "frame file does not exist") from None
    damage = _damage(io.BytesIO(data), len(data))
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if damage is None else None
    if bgr is None:
        raise DataFormatError(path, f"cannot decode frame: {damage or 'the decoder refuses its data (corrupt)'}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def check_frame(path: str | Path, decode: bool = False) -> tuple[int, int]:
    """``(width, height)`` of frame file ``path`` after checking it is whole (:func:`frame_damage`;
    ``decode``: and that it decodes in full); a :class:`DataFormatError` names the file and the fault."""
    try:
        damage = frame_damage(path)
    except FileNotFoundError:
        raise DataFormatError(path, "frame file does not exist") from None
    if damage is not None:
        raise DataFormatError(path, damage)
    size = image_size(path)
    if decode:
        try:
            with Image.open(path) as im:
                im.load()
        except (OSError, SyntaxError, ValueError) as err:
            raise DataFormatError(path, f"cannot decode frame: {err}") from None
    return size


def write_frame(path: str | Path, rgb: np.ndarray, jpeg_quality: int | None = None) -> None:
    """Write an RGB uint8 frame atomically (temp file then rename). PNG is lossless."""
    path = Path(path)
    ext = path.suffix.lower()
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if ext in (".jpg", ".jpeg") and jpeg_quality else []
    ok, buf = cv2.imencode(ext, cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise DataFormatError(path, "OpenCV could not encode the frame")
    write_bytes_atomic(path, buf.tobytes())


def image_size(path: str | Path) -> tuple[int, int]:
    """``(width, height)`` read from the image header only (no decoding)."""
    try:
        with Image.open(path) as im:
            return int(im.width), int(im.height)
    except FileNotFoundError:
        raise DataFormatError(path, "frame file does not exist") from None
    except (OSError, SyntaxError) as err:
        raise DataFormatError(path, frame_damage(path) or f"cannot read image header ({err})") from None


_NUMBER = re.compile(r"(\d+)")


def _stem_key(stem: str) -> tuple:
    numbers = _NUMBER.findall(stem)
    return (int(numbers[-1]) if numbers else -1, stem)


def frame_sort_key(path: Path) -> tuple:
    """Sort key ordering frames numerically by the last number in the stem (no padding assumed)."""
    return _stem_key(path.stem)


def list_frames(folder: str | Path) -> list[Path]:
    """Image files of ``folder`` sorted numerically by stem; errors when missing or empty."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DataFormatError(folder, "frame folder does not exist")
    with os.scandir(folder) as entries:  # scandir's is_file needs no stat per frame
        names = [
            e.name
            for e in entries
            # hidden files (macOS "._00001.jpg" forks in archives) are not frames
            if e.name.lower().endswith(FRAME_EXTENSIONS) and not e.name.startswith(".") and e.is_file()
        ]
    if not names:
        raise DataFormatError(folder, f"frame folder holds no images ({', '.join(FRAME_EXTENSIONS)})")
    names.sort(key=lambda name: _stem_key(os.path.splitext(name)[0]))
    return [folder / name for name in names]
