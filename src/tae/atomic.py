"""Atomic file replacement: write a temp file in the destination's folder, then ``os.replace``.

A reader sees the old file or the new one, never a partial one; on any error (a full disk, a
kill by SIGTERM or Ctrl-C) the temp file is removed before the error propagates (a system error then
names the destination, not the hidden temp file). The temp file
lives beside the destination, so the final rename never crosses a filesystem (where a "move"
would be a copy that a kill or a full disk can cut short).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

TEMP_SUFFIX = ".tmp"


def temp_path(path: Path) -> Path:
    """The hidden temp name of ``path`` for this process (``.<name>.<pid>.tmp``, swept on resume)."""
    return path.with_name(f".{path.name}.{os.getpid()}{TEMP_SUFFIX}")


def _fsync(path: Path, directory: bool = False) -> None:
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if directory else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def replacing(path: str | Path, durable: bool = False) -> Iterator[Path]:
    """Yield a temp path to write; on success it replaces ``path`` (``durable``: fsync'd, file and
    folder, so a power cut keeps the old or the new file); on failure it is removed."""
    path = Path(path)
    tmp = temp_path(path)
    try:
        yield tmp
        if durable:
            _fsync(tmp)
        os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        if err.filename is None or Path(err.filename) == tmp:  # a write's error names no file, or the hidden temp
            raise OSError(err.errno, err.strerror or str(err), str(path)) from err
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if durable:
        _fsync(path.parent, directory=True)


def write_bytes_atomic(path: str | Path, data: bytes, durable: bool = False) -> None:
    """Write ``data`` to ``path`` through :func:`replacing`."""
    with replacing(path, durable) as tmp:
        tmp.write_bytes(data)


def remove_stale_temps(folder: Path) -> list[Path]:
    """Remove the temp files a killed run left under ``folder`` (call only while holding its lock)."""
    removed = []
    for tmp in folder.rglob(f".*{TEMP_SUFFIX}"):
        if tmp.is_file():
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed
