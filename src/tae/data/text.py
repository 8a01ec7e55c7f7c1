"""Text files as every reader of ``tae`` takes them: UTF-8, with or without a byte-order mark, with
``\\n``, ``\\r\\n`` or ``\\r`` line ends (what Windows editors and exporters write passes as it is).

Anything else is a :class:`~tae.errors.DataFormatError` naming the file and the encoding problem:
a UTF-16 or UTF-32 byte-order mark (Notepad's "Unicode"), bytes that are not UTF-8 (a Latin-1 or
GBK export, with the line and column of the first one), or a NUL byte (UTF-16 without a
byte-order mark, or a binary file under a text name).
"""

from __future__ import annotations

import codecs
from pathlib import Path

from tae.errors import DataFormatError

_FOREIGN_MARKS = (  # UTF-32 first: its little-endian mark begins with UTF-16's
    (codecs.BOM_UTF32_LE, "UTF-32 little-endian"),
    (codecs.BOM_UTF32_BE, "UTF-32 big-endian"),
    (codecs.BOM_UTF16_LE, "UTF-16 little-endian"),
    (codecs.BOM_UTF16_BE, "UTF-16 big-endian"),
)
SAVE_AS = "save it as UTF-8"


def _position(data: bytes, offset: int) -> tuple[int, int]:
    """1-based (line, column in bytes) of byte ``offset``."""
    return data.count(b"\n", 0, offset) + 1, offset - data.rfind(b"\n", 0, offset)


def decode_text(path: str | Path, data: bytes) -> str:
    """``data`` (the bytes of ``path``) as text; the UTF-8 byte-order mark, if any, removed."""
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8):]
    else:
        for mark, name in _FOREIGN_MARKS:
            if data.startswith(mark):
                raise DataFormatError(path, f"{name} text (byte-order mark {mark.hex(' ').upper()}); {SAVE_AS}")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        line, column = _position(data, err.start)
        raise DataFormatError(path, f"not UTF-8 text: byte 0x{data[err.start]:02X} at column {column} cannot be "
                              f"decoded ({err.reason}; a Latin-1, GBK or other legacy encoding?); {SAVE_AS}",
                              line=line) from None
    nul = text.find("\x00")
    if nul >= 0:
        raise DataFormatError(path, "holds a NUL byte, which no text file has (UTF-16 without a byte-order mark, "
                              f"or a binary file?); {SAVE_AS}", line=text.count("\n", 0, nul) + 1)
    return text


def read_text(path: str | Path) -> str:
    """The text of ``path`` (see the module docstring); a missing file is an error naming it."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise DataFormatError(path, "file does not exist") from None
    except IsADirectoryError:
        raise DataFormatError(path, "is a folder, expected a text file") from None
    return decode_text(path, data)
