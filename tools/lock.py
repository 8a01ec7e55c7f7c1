"""Refresh ``requirements.lock``: every package the set-up command installs, at one exact version.

pyproject.toml holds the ranges (runtime dependencies and every extra); this resolves them with
pip-compile (pip-tools, in the ``dev`` extra) through pip's own configuration, so the index and
wheel folders pip uses here are used for the lock too. Without ``--upgrade`` every existing pin is
kept where the ranges allow, so adding a dependency to pyproject.toml changes only the lines it
brings. torch stays at its pin (``--torch`` moves it): the lock names the release only
(``torch==2.13.0``), which the CPU build and a GPU user's CUDA build both satisfy.

    python tools/lock.py                         # after editing pyproject.toml
    python tools/lock.py --upgrade               # the newest releases the ranges allow
    python tools/lock.py --upgrade-package mlflow
    python tools/lock.py --torch 2.14.1
    python tools/lock.py -- --find-links /wheels # options for pip-compile after --

Then install it (``pip install -r requirements.lock``) and run the tests.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"
TORCH_PIN = re.compile(r"^torch==(?P<release>[^\s+;#]+)(?P<local>\+\S+)?", re.M)
# Packages only a CUDA build of torch requires: a lock that has them was resolved against it.
CUDA_ONLY = re.compile(r"^(nvidia-\S+|triton|cuda-\S+)==", re.M)
COMMAND = "python tools/lock.py"


def torch_release(lock: Path) -> str | None:
    """The torch release pinned in ``lock`` (its local label dropped), or None."""
    if not lock.is_file():
        return None
    match = TORCH_PIN.search(lock.read_text(encoding="utf-8"))
    return match["release"] if match else None


def portable(text: str) -> str:
    """pip-compile's output with torch pinned by release only (``torch==2.13.0+cpu`` -> ``torch==2.13.0``)."""
    return TORCH_PIN.sub(lambda m: f"torch=={m['release']}", text)


def compile_command(output: Path, torch: str, upgrade: bool, packages: list[str], extra: list[str]) -> list[str]:
    """The pip-compile command writing the lock of pyproject.toml (runtime and every extra) to ``output``."""
    command = [sys.executable, "-m", "piptools", "compile", "pyproject.toml", "--all-extras", "--strip-extras",
               "--allow-unsafe", "--no-emit-index-url", "--no-emit-find-links", "--no-emit-trusted-host",
               "--output-file", str(output),
               "--upgrade-package", f"torch=={torch}"]
    if upgrade:
        command.append("--upgrade")
    for package in packages:
        command += ["--upgrade-package", package]
    return command + extra


def pins(text: str) -> dict[str, str]:
    return dict(re.findall(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==(\S+)", text, flags=re.M))


def changes(before: str, after: str) -> list[str]:
    """Lines saying which pins were added, removed or moved."""
    old, new = pins(before), pins(after)
    out = [f"+ {name}=={new[name]}" for name in sorted(new.keys() - old.keys())]
    out += [f"- {name}=={old[name]}" for name in sorted(old.keys() - new.keys())]
    out += [f"~ {name} {old[name]} -> {new[name]}" for name in sorted(old.keys() & new.keys()) if old[name] != new[name]]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="options after -- go to pip-compile")
    parser.add_argument("--upgrade", action="store_true", help="re-resolve every package to its newest allowed release")
    parser.add_argument("--upgrade-package", action="append", default=[], metavar="NAME[==VERSION]",
                        help="re-resolve this package (and what it needs); repeatable")
    parser.add_argument("--torch", help="the torch release to pin (default: the lock's)")
    args, extra = parser.parse_known_args(argv)
    if importlib.util.find_spec("piptools") is None:
        parser.error(f"pip-tools is not installed for {sys.executable} (the set-up command installs it)")
    extra = [a for a in extra if a != "--"]
    before = LOCK.read_text(encoding="utf-8") if LOCK.is_file() else ""
    torch = args.torch or torch_release(LOCK)
    if torch is None:
        parser.error(f"{LOCK} names no torch release: give one with --torch")
    # pip-compile seeds its pins from the output file: start from a copy of the lock, then rename
    fd, name = tempfile.mkstemp(prefix=".requirements.", suffix=".lock", dir=ROOT)
    work = Path(name)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(before)
        start = time.perf_counter()
        command = compile_command(work, torch, args.upgrade, args.upgrade_package, extra)
        done = subprocess.run(command, cwd=ROOT, env={**os.environ, "CUSTOM_COMPILE_COMMAND": COMMAND})
        if done.returncode != 0:
            print(f"tools/lock.py: pip-compile failed (exit {done.returncode}); {LOCK.name} is unchanged", file=sys.stderr)
            return done.returncode
        after = portable(work.read_text(encoding="utf-8").replace(work.name, LOCK.name))
        cuda = CUDA_ONLY.findall(after)
        if cuda:
            print(f"tools/lock.py: pip resolved a CUDA build of torch {torch} (it brings {', '.join(cuda[:3])}, ...); "
                  f"make the CPU wheel visible to pip (-- --find-links DIR or --extra-index-url URL) and rerun. "
                  f"{LOCK.name} is unchanged", file=sys.stderr)
            return 1
        work.write_text(after, encoding="utf-8")
        work.replace(LOCK)
    finally:
        work.unlink(missing_ok=True)
    moved = changes(before, after)
    print("\n".join(moved) if moved else "no pin changed")
    print(f"{LOCK.name}: {len(pins(after))} pins, resolved in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
