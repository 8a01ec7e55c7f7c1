"""The software environment a run ran in, and how it compares with ``requirements.lock``.

Versions come from the installed distributions' metadata (``importlib.metadata``): nothing is
imported to read them, so recording them costs a stage a fraction of a second, once per process.
``requirements.lock`` (pip-compile's output, refreshed by ``tools/lock.py``) pins every package the
set-up command installs; :func:`lock_drift` names each installed package that differs from it.
"""

from __future__ import annotations

import hashlib
import os
import platform
import re
import sys
from collections.abc import Mapping
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

LOCK_FILE = "requirements.lock"
# The source tree this package runs from (``src/tae/environment.py`` -> the repository root),
# where the set-up command installed the environment from; a non-editable install has no lock.
SOURCE_ROOT = Path(__file__).resolve().parents[2]
# A PEP 508 name pinned with `==`, as pip-compile writes it; the rest of a line is a comment or marker.
HEADER_NAME = re.compile(r"^Name:(.+)$", re.M)
HEADER_VERSION = re.compile(r"^Version:(.+)$", re.M)
PIN = re.compile(r"^(?P<name>[A-Za-z0-9][A-Za-z0-9._-]*)==(?P<version>[^\s;#]+)\s*(?:;.*)?(?:#.*)?$")


def canonical(name: str) -> str:
    """The PEP 503 form of a distribution name (``Ruamel.Yaml_clib`` -> ``ruamel-yaml-clib``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def read_lock(path: str | Path) -> dict[str, str]:
    """``{canonical name: version}`` of a pip-compile lock file; a line that is neither a pin, a
    comment, an indented annotation nor a pip option is an error naming the file and line."""
    path = Path(path)
    pins: dict[str, str] = {}
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        text = line.strip()
        if not text or text.startswith(("#", "-")):
            continue
        match = PIN.match(text)
        if match is None:
            raise ValueError(f"{path}:{number}: expected `name==version` (as pip-compile writes it), got {text!r}")
        pins[canonical(match["name"])] = match["version"]
    return pins


def installed_versions() -> dict[str, str]:
    """``{canonical name: version}`` of every distribution on ``sys.path`` (the first one found
    wins, as for imports)."""
    found: dict[str, str] = {}
    for dist in metadata.distributions():
        # Name and Version from the metadata's header alone: a tenth of the time of parsing it whole
        header = (dist.read_text("METADATA") or dist.read_text("PKG-INFO") or "").split("\n\n", 1)[0]
        name, version = HEADER_NAME.search(header), HEADER_VERSION.search(header)
        if name and version:
            found.setdefault(canonical(name[1].strip()), version[1].strip())
        elif dist.metadata["Name"]:
            found.setdefault(canonical(dist.metadata["Name"]), dist.version)
    return found


def same_release(installed: str, locked: str) -> bool:
    """Whether ``installed`` satisfies the pin ``==locked``: equal versions, where a pin without a
    local label (``2.13.0``) accepts any build of that release (``2.13.0+cpu``, ``2.13.0+cu128``)."""
    from packaging.version import InvalidVersion, Version

    try:
        have, want = Version(installed), Version(locked)
    except InvalidVersion:
        return installed == locked
    return have == want or (want.local is None and have.public == want.public)


def lock_drift(locked: Mapping[str, str], installed: Mapping[str, str]) -> list[str]:
    """One line per locked package that is missing or installed at another version."""
    drift = []
    for name, version in sorted(locked.items()):
        have = installed.get(name)
        if have is None:
            drift.append(f"{name} not installed (lock: {version})")
        elif not same_release(have, version):
            drift.append(f"{name} {have} (lock: {version})")
    return drift


def direct_dependencies(distribution: str = "tae") -> list[str]:
    """Canonical names of ``distribution``'s runtime requirements (no extras), in declared order."""
    from packaging.requirements import Requirement

    names = []
    for spec in metadata.requires(distribution) or ():
        requirement = Requirement(spec)
        if requirement.marker is None or requirement.marker.evaluate({"extra": ""}):
            names.append(canonical(requirement.name))
    return list(dict.fromkeys(names))


def cpu_model() -> str:
    """The processor's model name (``/proc/cpuinfo`` on Linux, else ``platform.processor()``)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as handle:
            for line in handle:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def describe(lock_path: str | Path = SOURCE_ROOT / LOCK_FILE) -> dict[str, Any]:
    """The environment of this process: Python, platform, processor, the versions of ``tae``'s
    direct dependencies, every installed distribution, and the lock's digest with the installed
    packages that differ from it (by default the lock of the source tree ``tae`` runs from)."""
    installed = installed_versions()
    lock_path = Path(lock_path)
    if lock_path.is_file():
        lock: dict[str, Any] = {
            "file": str(lock_path),
            "sha256": hashlib.sha256(lock_path.read_bytes()).hexdigest(),
            "drift": lock_drift(read_lock(lock_path), installed),
        }
    else:
        lock = {"file": str(lock_path), "sha256": None, "drift": [f"{lock_path} not found"]}
    try:
        direct = direct_dependencies()
    except metadata.PackageNotFoundError:  # running from a source tree that is not installed
        direct = []
    return {
        "python": platform.python_version(),
        "implementation": sys.implementation.name,
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu": cpu_model(),
        "cpus": os.cpu_count(),
        "packages": {name: installed.get(name, "not installed") for name in direct},
        "lock": lock,
        "installed": dict(sorted(installed.items())),
    }


@lru_cache(maxsize=1)
def current() -> dict[str, Any]:
    """:func:`describe` once per process (the installed packages do not change under a run)."""
    return describe()


SUMMARY_DRIFT_MAX = 5  # differences named in the one-line summary (all of them are in the JSON)


def summary(env: Mapping[str, Any]) -> str:
    """One line naming the environment: Python, platform, the direct dependencies, the lock."""
    packages = ", ".join(f"{name} {version}" for name, version in env["packages"].items())
    lock = env["lock"]
    name = Path(lock["file"]).name
    if lock["sha256"] is None:
        state = f"no {name}"
    elif lock["drift"]:
        shown = "; ".join(lock["drift"][:SUMMARY_DRIFT_MAX])
        more = len(lock["drift"]) - SUMMARY_DRIFT_MAX
        state = f"{name} {lock['sha256'][:12]}, {len(lock['drift'])} differ: {shown}" + (f"; {more} more" if more > 0 else "")
    else:
        state = f"{name} {lock['sha256'][:12]}, installed as locked"
    return (f"Python {env['python']} on {env['platform']} ({env['cpu']}, {env['cpus']} CPUs); {packages}; {state}")


TAG_VALUE_MAX = 5000  # well under MLflow's limit on a tag's value


def tags(env: Mapping[str, Any]) -> dict[str, str]:
    """MLflow tags of the environment: ``env.python``, ``env.<package>`` per direct dependency,
    ``env.lock`` (the lock's sha256, first 12 digits) and ``env.lock_drift`` (``none`` or the
    differences, cut to ``TAG_VALUE_MAX`` characters)."""
    lock = env["lock"]
    out = {"env.python": str(env["python"]), "env.platform": str(env["platform"]), "env.cpu": str(env["cpu"])}
    out.update({f"env.{name}": str(version) for name, version in env["packages"].items()})
    out["env.lock"] = lock["sha256"][:12] if lock["sha256"] else "absent"
    out["env.lock_drift"] = ("; ".join(lock["drift"]) or "none")[:TAG_VALUE_MAX]
    return out
