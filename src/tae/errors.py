"""Errors raised on bad input; each names the file (and line) and what was expected.

:class:`UserError` marks an error whose message says all a user needs: :func:`exit_status` (what
every ``tae`` command runs through) prints it alone on one line, without a traceback of tae's own
frames; so it does with the errors of the environment and of the libraries that read the
configuration (:func:`user_message`: a failed system call, a YAML syntax error, a Hydra or
OmegaConf error). A traceback means a bug. ``TAE_DEBUG=1`` (or Hydra's ``HYDRA_FULL_ERROR=1``)
prints the traceback of every error as well.
"""

from __future__ import annotations

import errno
import os
import sys
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT), as a shell reports it."""


class UserError(Exception):
    """An error caused by the input, the configuration or the environment, fully told by its message."""


class DataFormatError(UserError, ValueError):
    """A data file does not have the expected form."""

    def __init__(self, path: str | Path, message: str, line: int | None = None) -> None:
        self.path = Path(path)
        self.line = line
        self.message = message
        where = f"{path}:{line}" if line is not None else f"{path}"
        super().__init__(f"{where}: {message}")

    def __reduce__(self) -> tuple:  # rebuilt from its parts where a worker process sends it back
        return type(self), (self.path, self.message, self.line)


class ConfigError(UserError, ValueError):
    """A configuration value is unknown, of the wrong type or out of range (exit status 2)."""


def unreadable_checkpoint(path: str | Path, err: BaseException) -> str:
    """Why ``torch.load`` could not read ``path``, judged from its first bytes (torch's own message
    suggests ``weights_only=False``, which is never the answer for a file that is not a checkpoint)."""
    path = Path(path)
    if not path.is_file():
        return f"{path}: checkpoint file does not exist"
    with path.open("rb") as f:
        head = f.read(4)
    size = path.stat().st_size
    why = f"{path}: cannot read as a PyTorch checkpoint: "
    if head.startswith(b"PK"):
        detail = str(err).split(". ")[0].splitlines()[0] if str(err) else type(err).__name__
        return why + f"truncated or corrupt ({size} bytes; the zip archive cannot be read: {detail})"
    if head[:1] == b"\x80":
        return why + f"a legacy pickle file that weights_only=True refuses to load ({type(err).__name__})"
    return why + f"not a checkpoint (a {size}-byte file that is neither a torch zip archive nor a pickle)"


_OS_HINTS = {
    errno.ENOSPC: "the disk is full; free space and rerun: finished work is kept",
    errno.EDQUOT: "disk quota exceeded; free space and rerun: finished work is kept",
    errno.EROFS: "a read-only filesystem; point the output paths elsewhere",
    errno.EACCES: "no permission; fix the permissions of the file or folder, or point the paths elsewhere",
    errno.EPERM: "not permitted; fix the permissions of the file or folder, or point the paths elsewhere",
    errno.EMFILE: "too many open files; raise the limit (ulimit -n) or lower n_jobs",
    errno.EIO: "an input/output error of the device; check the disk or the network filesystem",
}


def describe_os_error(err: OSError) -> str:
    """``<file>: <reason> (<what it means>)`` of a failed system call."""
    where = f"{err.filename}: " if err.filename else ""
    if err.filename2:
        where = f"{err.filename} -> {err.filename2}: "
    reason = err.strerror or str(err)
    hint = _OS_HINTS.get(err.errno) if err.errno is not None else None
    return f"{where}{reason}" + (f" ({hint})" if hint else "")


_YAML_HINTS = {
    "mapping values are not allowed here": "a key indented unlike the keys beside it, or a value holding ': ' "
                                           "that needs quotes",
    "found character '\\t' that cannot start any token": "YAML indents with spaces, not tabs",
}


def describe_yaml_error(err: Exception) -> str:
    """``<file>:<line>:<column>: <problem> (<context>)`` of a PyYAML error (a ``MarkedYAMLError``)."""
    mark, problem = getattr(err, "problem_mark", None), getattr(err, "problem", None) or str(err).splitlines()[0]
    where = f"{mark.name}:{mark.line + 1}:{mark.column + 1}: " if mark is not None else ""
    context, at = getattr(err, "context", None), getattr(err, "context_mark", None)
    if context and at is not None and (mark is None or (at.line, at.column) != (mark.line, mark.column)):
        context = f"{context} from line {at.line + 1}, column {at.column + 1}"
    hint = _YAML_HINTS.get(problem)
    notes = "; ".join(n for n in (context, hint) if n)
    return f"{where}{problem}" + (f" ({notes})" if notes else "") + "; expected YAML of key: value lines"


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def user_message(err: BaseException) -> tuple[str, int] | None:
    """``(message, exit status)`` of an error a user can act on, None for a bug.

    :class:`ConfigError`, a YAML syntax error in a config file, a Hydra or OmegaConf error: 2;
    any other :class:`UserError` or an ``OSError`` (a missing or unwritable file, a full disk): 1.
    """
    if isinstance(err, ConfigError):
        return str(err), 2
    if isinstance(err, UserError):
        return str(err), 1
    if isinstance(err, OSError):
        return describe_os_error(err), 1
    yaml = sys.modules.get("yaml")  # an error of a library that is not loaded cannot be raised
    if yaml is not None and isinstance(err, yaml.MarkedYAMLError):
        return describe_yaml_error(err), 2
    hydra = sys.modules.get("hydra.errors")
    # an InstantiationException wraps what a constructor raised: a bug keeps its traceback
    if hydra is not None and isinstance(err, hydra.HydraException) and not isinstance(err, hydra.InstantiationException):
        cause = err.__cause__
        detail = f" ({_one_line(cause)})" if cause is not None and str(cause) not in str(err) else ""
        return _one_line(str(err)) + detail, 2
    omegaconf = sys.modules.get("omegaconf.errors")
    if omegaconf is not None and isinstance(err, omegaconf.OmegaConfBaseException):
        key = getattr(err, "full_key", None)
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        return (f"{key}: " if key and key not in first else "") + first, 2
    return None


DEBUG_VARIABLES = ("TAE_DEBUG", "HYDRA_FULL_ERROR")
_hydra_raising = False  # HYDRA_FULL_ERROR is ours (``hydra_raises``), not the user's


def debug_mode() -> bool:
    """``TAE_DEBUG=1`` (or ``HYDRA_FULL_ERROR=1``): print the traceback of every error too."""
    if os.environ.get("TAE_DEBUG", "") not in ("", "0"):
        return True
    return os.environ.get("HYDRA_FULL_ERROR") == "1" and not _hydra_raising


@contextmanager
def hydra_raises() -> Iterator[None]:
    """``hydra.main`` prints an error with its traceback and exits 1 itself unless
    ``HYDRA_FULL_ERROR=1``; inside this block it is set, so the error reaches :func:`exit_status`."""
    global _hydra_raising
    if os.environ.get("HYDRA_FULL_ERROR") == "1":
        yield
        return
    os.environ["HYDRA_FULL_ERROR"] = "1"
    _hydra_raising = True
    try:
        yield
    finally:
        del os.environ["HYDRA_FULL_ERROR"]
        _hydra_raising = False


def exit_status(prog: str, call: Callable[[], int | None]) -> int:
    """Run a command's ``call`` and turn the errors a user can act on (:func:`user_message`) into
    one line on stderr (one per line of a message that lists several items), each starting
    ``tae <prog>:``; returns the exit status.

    Ctrl-C: ``interrupted`` and status 130 (the work already finished is kept, a rerun resumes).
    Other exceptions (bugs) keep their traceback; with :func:`debug_mode` every error does.
    """
    try:
        return int(call() or 0)
    except KeyboardInterrupt:
        print(f"tae {prog}: interrupted; finished work is kept and a rerun resumes", file=sys.stderr)
        return INTERRUPTED
    except Exception as err:
        told = user_message(err)
        if told is None:
            raise
        if debug_mode():
            traceback.print_exc()
        message, status = told
        for line in message.splitlines() or [""]:
            print(f"tae {prog}: {line}", file=sys.stderr)
        return status
