"""The target-awareness companion of a report table: read from `tae train`'s metrics files."""

from __future__ import annotations

import json

import pytest

from tae.reporting.grid import Cell
from tae.reporting.report import BuiltRow, TableSpec, read_target_awareness, target_awareness_table


def _rows() -> list[BuiltRow]:
    return [
        BuiltRow("CSRT", {"synth": Cell("synth", "csrt", "none")}, None),
        BuiltRow("+Baseline+TA", {"synth": Cell("synth", "csrt", "tae_ta")}, "CSRT"),
        BuiltRow("+Baseline+TA+MC", {"synth": Cell("synth", "csrt", "tae")}, "CSRT"),
        BuiltRow("+Gamma", {"synth": Cell("synth", "csrt", "gamma")}, "CSRT"),
    ]


def test_rows_with_training_diagnostics_are_listed(tmp_path):
    (tmp_path / "tae.json").write_text(json.dumps({"run": "tae", "test": {
        "tag": 0.1234, "noise_amplification": 1.05, "objectness_iou": 0.52, "weight_gamma": 0.3,
        "weight_log": 0.6, "weight_sigmoid": 0.1, "weight_max_gamma": 0.4, "weight_max_log": 0.81,
        "weight_max_sigmoid": 0.2}}))
    (tmp_path / "tae_ta.json").write_text(json.dumps({"test": {"tag": 0.2, "objectness_iou": 0.4}}))
    (tmp_path / "gamma.json").write_text(json.dumps({"test": {"loss": 0.3}}))  # no diagnostics: not listed
    found = read_target_awareness(tmp_path, ["none", "gamma", "tae_ta", "tae"])
    assert set(found) == {"tae_ta", "tae"} and found["tae"]["weight_max"] == pytest.approx(0.81)
    spec = TableSpec.from_config({"name": "table3", "layout": "enhancer_rows", "row_labels": {"tae_ta": "Baseline+TA"}})
    labels = {"tae": "TAE", "gamma": "Gamma"}
    md = target_awareness_table(spec, _rows(), labels, found, "markdown")
    lines = md.splitlines()
    assert lines[0].startswith("| Enhancer | TAG | noise amp. | obj. IoU |")
    assert lines[2:4] == ["| Baseline+TA | 0.200 | – | 0.40 | – | – | – | – |",
                          "| TAE | 0.123 | 1.05 | 0.52 | 0.30 | 0.60 | 0.10 | 0.81 |"]
    assert not any("Gamma" in line or "CSRT" in line for line in lines)
    tex = target_awareness_table(spec, _rows(), labels, found, "latex")
    assert r"$\gamma$" in tex and tex.count(r"\\") == 3  # head and two rows
    assert target_awareness_table(spec, _rows(), labels, {}, "markdown") == ""


def test_a_broken_metrics_file_names_itself(tmp_path):
    (tmp_path / "tae.json").write_text("{not json")
    with pytest.raises(ValueError, match="tae.json"):
        read_target_awareness(tmp_path, ["tae"])
