"""The docs' TAE diagram shows the shapes the code gives: the tool's hooks rerun on the model as it is."""

from __future__ import annotations

import importlib.util
import json

from conftest import REPO_ROOT

TOOL = REPO_ROOT / "tools" / "tae_diagram.py"


def _tool():
    spec = importlib.util.spec_from_file_location("tae_diagram", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_diagram_shows_the_shapes_and_parameters_of_the_code() -> None:
    tool = _tool()
    recorded = json.loads(tool.SHAPES.read_text(encoding="utf-8"))
    measured = tool.measure(recorded["size"])
    assert measured == recorded, "TAE changed: rerun `PYTHONPATH=src python tools/tae_diagram.py` and commit the figure"
    svg = tool.SVG.read_text(encoding="utf-8")
    for name, shape in measured["shapes"].items():
        assert tool.shape_text(shape) in svg, f"{name} {shape} is not in {tool.SVG.name}"
    assert f"{measured['params']['total']:,} parameters" in svg
    assert "tae_architecture.svg" in (REPO_ROOT / "docs" / "reference" / "tae.md").read_text(encoding="utf-8")
