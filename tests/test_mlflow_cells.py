"""`tae evaluate`'s MLflow runs: one per cell, its scores under plain names, what tells it apart as
tags and params, the experiment's kind, and the saved view that lists the cells by AUC."""

from __future__ import annotations

import json

import pytest

from tae import tracking
from tae.reporting.grid import Cell
from tae.stages import enhance, evaluate, track
from tae.stages.config import compose
from tiny_benchmark import make_tiny_benchmark


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    """Real `tae track` results of KCF with and without gamma on a tiny benchmark, a training record
    for gamma as `tae train` writes one, scored by `tae evaluate` into a fresh MLflow database."""
    root = tmp_path_factory.mktemp("study")
    make_tiny_benchmark(root / "prepared")
    overrides = ["++dataset.name=tiny", f"paths.prepared={root / 'prepared'}", f"paths.data={root / 'data'}",
                 f"paths.results={root / 'results'}", f"paths.metrics={root / 'metrics'}", f"paths.plots={root / 'plots'}",
                 "track.isolate=false", "enhance.isolate=false", "track.mlflow=false", "enhance.mlflow=false",
                 "pipeline.benchmarks=[tiny]", "pipeline.trackers=[kcf]", "pipeline.enhancers=[gamma]",
                 "evaluation.n_bootstrap=50", "seed=3"]
    enhance.run(compose([*overrides, "enhancer=gamma"]))
    for enhancer in ("none", "gamma"):
        track.run(compose([*overrides, "tracker=kcf", f"enhancer={enhancer}"]))
    record = {"run": "gamma", "enhancer": "gamma", "variant": "ta", "seed": 7, "test": {"tag": 0.25, "objectness_iou": 0.5}}
    (root / "metrics" / "train").mkdir(parents=True)
    (root / "metrics" / "train" / "gamma.json").write_text(json.dumps(record))
    mp = pytest.MonkeyPatch()
    mp.setenv("DVC_ROOT", str(root))
    mp.setenv("TAE_PIPELINE_RUN", "cells")
    mp.delenv("MLFLOW_TRACKING_URI", raising=False)
    mp.delenv("TAE_PARENT_RUN_ID", raising=False)
    mp.chdir(root)  # where a person runs `tae evaluate`: the project's root
    try:
        leaves = evaluate.run(compose(overrides))
    finally:
        mp.undo()
    return root, leaves


def _client(root):
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=f"sqlite:///{root}/mlflow.db")


def test_each_cell_run_carries_its_scores_under_plain_names(evaluated):
    root, leaves = evaluated
    runs = {r.info.run_name: r for r in tracking.search_runs(f"sqlite:///{root}/mlflow.db")
            if r.data.tags.get("dvc_stage") == "evaluate"}
    assert sorted(runs) == ["tiny/kcf/gamma", "tiny/kcf/none"], "one run per cell, named by the cell"
    for name, run in runs.items():
        cell = Cell(*name.split("/"))
        scores = json.loads((root / "metrics" / "ope" / f"{name}.json").read_text())
        assert {k: run.data.metrics[k] for k in scores} == pytest.approx(scores)  # the numbers `dvc metrics show` lists
        assert {k: run.data.metrics[k] for k in leaves[cell]} == pytest.approx(leaves[cell])
    assert "delta_auc_pp" in runs["tiny/kcf/gamma"].data.metrics and "delta_auc_pp" not in runs["tiny/kcf/none"].data.metrics
    assert runs["tiny/kcf/gamma"].data.metrics["tag"] == 0.25, "the trained enhancer's target-aware gain"
    assert "tag" not in runs["tiny/kcf/none"].data.metrics
    assert not any("/" in key for run in runs.values() for key in run.data.metrics), "one column per score"


def test_each_cell_run_says_what_it_is_in_tags_and_params(evaluated):
    root, _ = evaluated
    runs = {r.info.run_name: r for r in tracking.search_runs(f"sqlite:///{root}/mlflow.db")
            if r.data.tags.get("dvc_stage") == "evaluate"}
    expected = {"tiny/kcf/gamma": {"benchmark": "tiny", "tracker": "kcf", "enhancer": "gamma", "variant": "ta", "seed": "7"},
                "tiny/kcf/none": {"benchmark": "tiny", "tracker": "kcf", "enhancer": "none", "variant": "none", "seed": "3"}}
    for name, identity in expected.items():
        data = runs[name].data
        assert {k: data.tags[k] for k in identity} == identity and {k: data.params[k] for k in identity} == identity
        assert data.params["evaluation/protocol"] and data.tags["mlflow.parentRunId"]
    found = _client(root).search_runs([runs["tiny/kcf/gamma"].info.experiment_id], "tags.variant = 'ta'")
    assert [r.info.run_name for r in found] == ["tiny/kcf/gamma"]


def test_the_experiment_is_of_the_model_training_kind(evaluated):
    root, _ = evaluated
    assert _client(root).get_experiment_by_name("tae").tags["mlflow.experimentKind"] == "custom_model_development"


def test_an_experiment_made_without_a_kind_gets_it_and_a_chosen_kind_stays(tmp_path):
    client = _client(tmp_path)
    made = client.create_experiment("old")
    assert tracking.ensure_experiment("old", client.tracking_uri, tmp_path) == made
    assert client.get_experiment(made).tags["mlflow.experimentKind"] == "custom_model_development"
    client.set_experiment_tag(made, "mlflow.experimentKind", "genai_development")
    tracking.ensure_experiment("old", client.tracking_uri, tmp_path)
    assert client.get_experiment(made).tags["mlflow.experimentKind"] == "genai_development"


def test_the_saved_view_lists_this_evaluation_s_cells_by_auc(evaluated, capsys):
    root, leaves = evaluated
    client = _client(root)
    experiment = client.get_experiment_by_name("tae")
    view = json.loads(experiment.tags["mlflow.sharedViewState.study"])
    state = json.loads(view["state"])
    assert view["name"].startswith("study: cells by AUC") and isinstance(view["createdAt"], int)
    assert {k: view[k] for k in state} == state, "the same state where MLflow < 3.18 reads a shared view"
    assert state["orderByKey"] == "metrics.`auc`" and state["orderByAsc"] is False
    assert state["selectedColumns"] == ["tags.`seed`", "tags.`variant`", "metrics.`auc`", "metrics.`norm_precision`",
                                        "metrics.`precision`", "metrics.`tag`"]
    found = client.search_runs([experiment.experiment_id], state["searchFilter"], order_by=["metrics.auc DESC"])
    by_auc = sorted(leaves, key=lambda c: -leaves[c]["auc"])
    assert [r.info.run_name for r in found] == [c.key for c in by_auc]


def test_view_address_opens_the_runs_tab_of_the_model_training_pages():
    assert tracking.view_address("4", "table3", "http://127.0.0.1:5001") == (
        "http://127.0.0.1:5001/#/experiments/4/runs?workflowType=machine_learning&viewStateShareKey=table3")
