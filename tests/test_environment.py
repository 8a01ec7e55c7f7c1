"""requirements.lock pins what pyproject.toml asks for, the installed packages are the locked ones,
and runs record the environment they ran in (tae.environment, tools/lock.py)."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
import tomllib
from importlib import metadata

import pytest
from packaging.requirements import Requirement
from packaging.version import Version

from conftest import REPO_ROOT
from tae import environment

LOCK = REPO_ROOT / "requirements.lock"
REFRESH = "refresh it with `python tools/lock.py` and install it (`pip install -r requirements.lock`)"


def _lock_tool():
    spec = importlib.util.spec_from_file_location("lock_tool", REPO_ROOT / "tools" / "lock.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _declared() -> list[Requirement]:
    """pyproject.toml's requirements: the runtime ones and every extra (what the lock covers)."""
    project = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    specs = [*project["dependencies"], *(s for group in project["optional-dependencies"].values() for s in group)]
    return [Requirement(s) for s in specs]


def _requirements(dist: str, extras: set[str] = frozenset()) -> list[Requirement]:
    """``dist``'s installed requirements that apply here, with those of ``extras``."""
    out = []
    for spec in metadata.requires(dist) or ():
        req = Requirement(spec)
        if req.marker is None or any(req.marker.evaluate({"extra": e}) for e in {"", *extras}):
            out.append(req)
    return out


def test_lock_pins_every_requirement_of_pyproject_within_its_range() -> None:
    locked = environment.read_lock(LOCK)
    problems = []
    for req in _declared():
        name = environment.canonical(req.name)
        if name not in locked:
            problems.append(f"{req} is not in the lock")
        elif not req.specifier.contains(Version(locked[name]), prereleases=True):
            problems.append(f"{req}: the lock pins {locked[name]}")
        if req.extras:  # an extra asked for (mkdocstrings[python]) brings packages of its own
            for needed in _requirements(req.name, set(req.extras)):
                if environment.canonical(needed.name) not in locked:
                    problems.append(f"{req} needs {needed}, which is not in the lock")
    assert not problems, f"requirements.lock is behind pyproject.toml ({REFRESH}):\n" + "\n".join(problems)


def test_lock_holds_everything_its_packages_require() -> None:
    """Closed: installing the lock pulls in nothing unpinned (a CUDA build of torch excepted,
    whose CUDA libraries come with it)."""
    locked = environment.read_lock(LOCK)
    missing = []
    for name in locked:
        for req in _requirements(name):
            wanted = environment.canonical(req.name)
            if wanted not in locked and not (name == "torch" and _lock_tool().CUDA_ONLY.match(f"{wanted}==")):
                missing.append(f"{name} requires {req}")
    assert not missing, f"requirements.lock lacks ({REFRESH}):\n" + "\n".join(missing)


def test_installed_packages_are_the_locked_ones() -> None:
    drift = environment.lock_drift(environment.read_lock(LOCK), environment.installed_versions())
    assert not drift, (f"the installed packages differ from requirements.lock (install it: "
                       f"`pip install -r requirements.lock`):\n" + "\n".join(drift))


def test_lock_names_torch_by_release_only() -> None:
    """One line serves the CPU build here and a GPU user's CUDA build of the same release."""
    text = LOCK.read_text(encoding="utf-8")
    assert re.search(r"^torch==\d+(\.\d+)+$", text, flags=re.M), "torch pinned with a local label or missing"
    assert not _lock_tool().CUDA_ONLY.search(text), "the lock was resolved against a CUDA build of torch"


def test_a_pin_without_a_local_label_accepts_every_build_of_its_release() -> None:
    assert environment.same_release("2.13.0+cpu", "2.13.0") and environment.same_release("2.13.0+cu128", "2.13.0")
    assert environment.same_release("2.13.0", "2.13.0") and environment.same_release("1.0", "1.0.0")
    assert not environment.same_release("2.13.1", "2.13.0")
    assert not environment.same_release("2.13.0+cu128", "2.13.0+cpu")


def test_drift_names_each_package_that_differs() -> None:
    drift = environment.lock_drift({"numpy": "2.4.6", "torch": "2.13.0", "six": "1.17.0"},
                                   {"numpy": "2.4.5", "torch": "2.13.0+cpu"})
    assert drift == ["numpy 2.4.5 (lock: 2.4.6)", "six not installed (lock: 1.17.0)"]


def test_a_malformed_lock_line_names_the_file_and_line(tmp_path) -> None:
    lock = tmp_path / "requirements.lock"
    lock.write_text("# header\nnumpy==2.4.6\n    # via tae\n--extra-index-url x\nmlflow>=3\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"requirements\.lock:5: expected `name==version`.*'mlflow>=3'"):
        environment.read_lock(lock)
    lock.write_text("Ruamel.Yaml_clib==0.2.15 ; python_version < '3.14'  # via dvc\nnumpy==2.4.6\n", encoding="utf-8")
    assert environment.read_lock(lock) == {"ruamel-yaml-clib": "0.2.15", "numpy": "2.4.6"}


def test_the_environment_names_python_the_direct_dependencies_and_the_lock() -> None:
    env = environment.describe(LOCK)
    assert env["python"] == ".".join(map(str, sys.version_info[:3]))
    assert {"torch", "numpy", "opencv-contrib-python-headless", "lightning", "mlflow", "dvc"} <= set(env["packages"])
    assert env["packages"]["numpy"] == metadata.version("numpy") and env["cpus"] >= 1
    assert len(env["lock"]["sha256"]) == 64
    env["lock"]["drift"] = []  # whatever is installed here (test_installed_packages_are_the_locked_ones checks that)
    line = environment.summary(env)
    assert f"Python {env['python']}" in line and f"numpy {env['packages']['numpy']}" in line
    assert line.endswith(f"{env['lock']['sha256'][:12]}, installed as locked")
    tags = environment.tags(env)
    assert tags["env.torch"] == metadata.version("torch") and tags["env.lock_drift"] == "none"
    assert all(len(value) <= environment.TAG_VALUE_MAX for value in tags.values())
    assert tags["env.lock"] == env["lock"]["sha256"][:12]


def test_without_a_lock_the_environment_says_so(tmp_path) -> None:
    env = environment.describe(tmp_path / "requirements.lock")
    assert env["lock"]["sha256"] is None and environment.tags(env)["env.lock"] == "absent"
    assert environment.summary(env).endswith("no requirements.lock")


def test_a_long_drift_is_cut_in_the_summary_and_the_tag() -> None:
    env = environment.describe(LOCK)
    env["lock"]["drift"] = [f"package-{i} 1.{i} (lock: 2.0)" for i in range(2000)]
    line = environment.summary(env)
    assert "2000 differ" in line and "package-4 " in line and "package-5 " not in line and line.endswith("1995 more")
    assert len(environment.tags(env)["env.lock_drift"]) == environment.TAG_VALUE_MAX


def test_reading_the_environment_imports_no_package_it_names() -> None:
    code = ("import sys; from tae import environment; environment.describe(); "
            "heavy = {'torch', 'numpy', 'cv2', 'lightning', 'mlflow', 'dvc'} & set(sys.modules); "
            "assert not heavy, heavy")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO_ROOT)


def test_lock_tool_pins_torch_by_release_and_reports_what_moved() -> None:
    tool = _lock_tool()
    text = "numpy==2.4.6\n    # via tae\ntorch==2.13.0+cpu\n    # via lightning\n"
    assert tool.portable(text) == "numpy==2.4.6\n    # via tae\ntorch==2.13.0\n    # via lightning\n"
    assert tool.torch_release(LOCK) == environment.read_lock(LOCK)["torch"]
    moved = tool.changes("numpy==2.4.5\nsix==1.17.0\n", "numpy==2.4.6\nwebsocket-client==1.9.0\n")
    assert moved == ["+ websocket-client==1.9.0", "- six==1.17.0", "~ numpy 2.4.5 -> 2.4.6"]
    command = tool.compile_command(LOCK, "2.13.0", False, ["mlflow"], ["--find-links", "/wheels"])
    assert command[1:4] == ["-m", "piptools", "compile"] and "--all-extras" in command and "--upgrade" not in command
    assert command[-6:] == ["--upgrade-package", "torch==2.13.0", "--upgrade-package", "mlflow", "--find-links", "/wheels"]
    assert "--no-emit-index-url" in command and "--no-emit-find-links" in command  # the lock names no index


@pytest.mark.slow
def test_every_pin_is_on_the_default_index() -> None:
    """The lock installs on a machine that has only pip's default index (torch: its release is
    listed there; which build to install is the user's choice, see docs/reference/development.md)."""
    pins = [f"{n}=={v}" for n, v in environment.read_lock(LOCK).items() if n != "torch"]
    cmd = [sys.executable, "-m", "pip", "install", "--isolated", "--dry-run", "--ignore-installed", "--no-deps",
           "--quiet", *pins]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    if done.returncode != 0 and "Could not find a version" not in done.stderr:
        pytest.skip(f"pip could not reach its default index: {done.stderr.strip()[-300:]}")
    assert done.returncode == 0, done.stderr[-3000:]
    torch = environment.read_lock(LOCK)["torch"]
    listed = subprocess.run([sys.executable, "-m", "pip", "index", "versions", "torch", "--isolated"],
                            capture_output=True, text=True, timeout=300)
    assert re.search(rf"\b{re.escape(torch)}\b", listed.stdout), listed.stdout[-1000:]
