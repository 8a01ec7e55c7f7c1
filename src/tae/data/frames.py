"""Frame I/O: RGB uint8 arrays in, image sizes from headers only, and checks that a frame file is
whole (:func:`frame_damage`: its structure, read from its header and its end; :func:`check_frame`
adds a full decode on request)."""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path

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


_JPEG_FRAMES = frozenset(b"\xc0\xc1\xc2\xc3\xc5\xc6\xc7\xc9\xca\xcb\xcd\xce\xcf")  # SOFn: the frame's size
Size = tuple[int, int]
ReadAt = Callable[[int, int], bytes]  # (offset, count) -> the bytes there (fewer at the end)


class _Bytes:
    """Random access to an image file's bytes, its first block kept (its header is read from it)."""

    def __init__(self, read_at: ReadAt, length: int, block: int = 4096) -> None:
        self.read_at, self.length, self.head = read_at, length, read_at(0, block)

    def at(self, offset: int, count: int) -> bytes:
        if offset + count <= len(self.head):
            return self.head[offset:offset + count]
        return self.read_at(offset, count)


def _jpeg_header(data: _Bytes) -> tuple[int | None, Size | None, bool]:
    """(offset of the first scan's data, (width, height) of its frame header, whether the file
    ended first), walking the markers before the scan by their lengths."""
    pos, size = 2, None
    while True:
        marker = data.at(pos, 2)
        if len(marker) < 2:
            return None, size, True
        if marker[0] != 0xFF:
            return None, size, False
        while marker[1] == 0xFF:  # fill bytes
            pos += 1
            marker = data.at(pos, 2)
            if len(marker) < 2:
                return None, size, True
        code, pos = marker[1], pos + 2
        if code == 0xD9:
            return None, size, False
        if code == 0xDA:
            return pos, size, False
        if code == 0x01 or 0xD0 <= code <= 0xD7:  # markers without a length
            continue
        length = data.at(pos, 2)
        if len(length) < 2:
            return None, size, True
        if code in _JPEG_FRAMES:
            payload = data.at(pos + 2, 5)  # precision, height, width
            if len(payload) == 5:
                size = (int.from_bytes(payload[3:5], "big"), int.from_bytes(payload[1:3], "big"))
        pos += int.from_bytes(length, "big")


def _inspect(read_at: ReadAt, length: int) -> tuple[str | None, Size | None]:
    """(what is wrong with the structure of an image file of ``length`` bytes, None when it is
    whole; its (width, height) where its header gives it)."""
    if length == 0:
        return "empty file (0 bytes)", None
    data = _Bytes(read_at, length)
    head = data.head[:26]
    if head.startswith(_JPEG):
        scan, size, ended = _jpeg_header(data)
        if scan is None:
            if ended:
                return f"truncated JPEG: the file ends inside its header, before any image data ({length} bytes)", size
            return f"broken JPEG: no image data (the markers of its header end before a scan; {length} bytes)", size
        start = max(scan, length - TAIL_BYTES)
        if _JPEG_END not in data.at(start, length - start):  # entropy-coded data never holds FF D9: it ends the scan
            return f"truncated JPEG: its image data has no end-of-image marker FF D9 ({length} bytes)", size
        return None, size
    if head.startswith(_PNG):
        size = (int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")) if head[12:16] == b"IHDR" else None
        start = max(0, length - TAIL_BYTES)
        whole = _PNG_END in data.at(start, length - start)
        return (None if whole else f"truncated PNG: no IEND chunk at its end ({length} bytes)"), size
    if head.startswith(_BMP) and len(head) >= 26:
        declared = int.from_bytes(head[2:6], "little")
        size = None
        if int.from_bytes(head[14:18], "little") >= 40:  # a BITMAPINFOHEADER or later: 32-bit sizes
            size = (abs(int.from_bytes(head[18:22], "little", signed=True)),
                    abs(int.from_bytes(head[22:26], "little", signed=True)))
        damage = None if length >= declared else f"truncated BMP: {length} of the {declared} bytes its header declares"
        return damage, size
    return f"not a JPEG, PNG or BMP file (it starts with {head[:8].hex(' ').upper()})", None


def _inspect_file(path: str | Path) -> tuple[str | None, Size | None]:
    fd = os.open(path, os.O_RDONLY)
    try:
        return _inspect(lambda offset, count: os.pread(fd, count, offset), os.fstat(fd).st_size)
    finally:
        os.close(fd)


def frame_damage(path: str | Path) -> str | None:
    """What is wrong with the structure of frame file ``path`` (empty, truncated, not an image),
    read from its header and its last :data:`TAIL_BYTES` bytes only; None when it is whole."""
    return _inspect_file(path)[0]


def read_frame(path: str | Path) -> np.ndarray:
    """Read an image file as RGB ``uint8 (H, W, 3)``; a clear error names an unreadable file and
    what is wrong with it (a truncated frame is an error, never a partly grey image)."""
    try:
        data = Path(path).read_bytes()
    except (FileNotFoundError, IsADirectoryError):
        raise DataFormatError(path, "frame file does not exist") from None
    damage = _inspect(lambda offset, count: data[offset:offset + count], len(data))[0]
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if damage is None else None
    if bgr is None:
        raise DataFormatError(path, f"cannot decode frame: {damage or 'the decoder refuses its data (corrupt)'}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def check_frame(path: str | Path, decode: bool = False) -> Size:
    """``(width, height)`` of frame file ``path`` after checking it is whole (:func:`frame_damage`,
    in the same pass that reads the size from the header; ``decode``: and that it decodes in full);
    a :class:`DataFormatError` names the file and the fault."""
    try:
        damage, size = _inspect_file(path)
    except (FileNotFoundError, IsADirectoryError):
        raise DataFormatError(path, "frame file does not exist") from None
    if damage is not None:
        raise DataFormatError(path, damage)
    if size is None or decode:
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
