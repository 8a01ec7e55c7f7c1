"""Imports in `src/tae` run one way: down the layers of `docs/layout.md`, never up and never sideways.

Every `import` counts, also those inside functions and under `TYPE_CHECKING`: an import that runs
upward is a circle waiting to happen, wherever it sits.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "tae"

# Top to bottom. A unit (a sub-package or a top-level module of `tae`) imports only from its own
# unit and from the layers below its own; units of one layer do not import each other.
LAYERS = (
    ("cli",),
    ("stages",),
    ("reporting",),
    ("evaluation", "training"),
    ("trackers",),
    ("enhancers",),
    ("models", "losses"),
    ("nn",),
    ("jobs", "cluster"),
    ("data",),
    ("boxes", "errors", "atomic", "registry", "tracking"),
    ("environment",),
)
RANK = {unit: depth for depth, units in enumerate(LAYERS) for unit in units}


def _unit(module: str) -> str:
    """``tae.enhancers.base`` → ``enhancers``; ``tae`` itself → ``tae``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "tae"


def _module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, root: Path) -> list[tuple[int, str]]:
    """``(line, imported tae module)`` of every import statement in ``path`` (absolute or relative)."""
    own = _module_name(path, root)
    package = own if path.name == "__init__.py" else own.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            # `from tae import boxes` imports the module tae.boxes
            targets = [f"{base}.{alias.name}" for alias in node.names] if base == "tae" else [base]
            found += [(node.lineno, target) for target in targets]
    return [(line, name) for line, name in found if name == "tae" or name.startswith("tae.")]


def upward_imports(root: Path = SRC) -> list[str]:
    """Every import in ``root`` that runs up or sideways, as ``file:line: a -> b`` lines."""
    wrong = []
    for path in sorted(root.rglob("*.py")):
        unit = _unit(_module_name(path, root))
        for line, target in imports_of(path, root):
            other = _unit(target)
            if other == unit or other == "tae":
                continue
            if unit not in RANK or other not in RANK:
                wrong.append(f"{path.relative_to(root.parent)}:{line}: {unit} or {other} is in no layer of LAYERS")
            elif RANK[other] <= RANK[unit]:
                direction = "sideways" if RANK[other] == RANK[unit] else "upward"
                wrong.append(f"{path.relative_to(root.parent)}:{line}: {unit} -> {other} ({direction}: {target})")
    return wrong


def test_every_import_runs_down_the_layers():
    wrong = upward_imports()
    assert not wrong, "imports against the layers of tests/test_import_layers.py:\n" + "\n".join(wrong)


def test_every_unit_of_tae_has_a_layer():
    units = {p.stem for p in SRC.glob("*.py") if p.stem != "__init__"} | {p.name for p in SRC.iterdir()
                                                                          if (p / "__init__.py").is_file()}
    assert units == set(RANK), f"units without a layer: {sorted(units - set(RANK))}; gone: {sorted(set(RANK) - units)}"


@pytest.mark.parametrize(("source", "expected"), [
    ("from tae.enhancers.base import Enhancer\n", ["models -> enhancers (upward: tae.enhancers.base)"]),
    ("def f():\n    from tae.stages import track\n", ["models -> stages (upward: tae.stages)"]),
    ("from tae import trackers\n", ["models -> trackers (upward: tae.trackers)"]),
    ("from tae.losses import zero_reference\n", ["models -> losses (sideways: tae.losses)"]),
    ("from ..enhancers import base\n", ["models -> enhancers (upward: tae.enhancers)"]),
    ("from tae.nn.init import seeded_construction\nfrom . import curves\nimport numpy\n", []),
])
def test_the_check_catches_an_import_that_runs_up(tmp_path, source, expected):
    """The check itself, on a throw-away package laid out like `src/tae`."""
    root = tmp_path / "tae"
    (root / "models").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "models" / "__init__.py").write_text("")
    (root / "models" / "probe.py").write_text(source)
    assert [line.split(": ", 1)[1] for line in upward_imports(root)] == expected
