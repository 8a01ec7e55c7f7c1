"""What `tae evaluate` tells MLflow about a cell, the experiment's kind and the saved views of the
runs table (the cell runs of a whole `dvc repro`: tests/test_pipeline_run.py; in a browser:
tests/test_mlflow_browser.py)."""

from __future__ import annotations

import json

import pytest
from omegaconf import OmegaConf

from tae import tracking
from tae.reporting.grid import Cell
from tae.stages.evaluate import cell_identity

CFG = OmegaConf.create({"seed": 3, "enhancers": {"ruas": {"name": "ruas", "variant": "lol"}, "gamma": {"name": "gamma"}}})


@pytest.mark.parametrize(("enhancer", "record", "variant", "seed"), [
    ("tae_ta", {"variant": "ta", "seed": 7}, "ta", "7"),  # trained here: what `tae train` recorded
    ("tae", {"variant": "ta_mc"}, "ta_mc", "3"),  # a record from before seeds were recorded: the study's seed
    ("ruas", None, "lol", "3"),  # released weights: the config's variant
    ("gamma", None, "gamma", "3"),
    ("none", None, "none", "3"),
])
def test_a_cell_says_which_it_is(enhancer, record, variant, seed):
    assert cell_identity(CFG, Cell("synth", "csrt", enhancer), record) == {
        "benchmark": "synth", "tracker": "csrt", "enhancer": enhancer, "variant": variant, "seed": seed}


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    """One MLflow database for the module: creating its schema takes seconds."""
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=f"sqlite:///{tmp_path_factory.mktemp('mlflow')}/mlflow.db")


def test_an_experiment_is_made_of_the_model_training_kind(client, tmp_path):
    made = tracking.ensure_experiment("new", client.tracking_uri, tmp_path)
    assert client.get_experiment(made).tags["mlflow.experimentKind"] == "custom_model_development"


def test_an_experiment_without_a_kind_gets_it_and_a_chosen_kind_stays(client, tmp_path):
    made = client.create_experiment("old")
    assert tracking.ensure_experiment("old", client.tracking_uri, tmp_path) == made
    assert client.get_experiment(made).tags["mlflow.experimentKind"] == "custom_model_development"
    client.set_experiment_tag(made, "mlflow.experimentKind", "genai_development")
    tracking.ensure_experiment("old", client.tracking_uri, tmp_path)
    assert client.get_experiment(made).tags["mlflow.experimentKind"] == "genai_development"


def test_a_saved_view_is_what_mlflow_s_views_menu_and_share_links_read(client, tmp_path, monkeypatch):
    monkeypatch.setenv("DVC_ROOT", str(tmp_path))
    columns = tracking.column_keys(tags=["variant"], metrics=["auc", "tag"])
    assert columns == ["tags.`variant`", "metrics.`auc`", "metrics.`tag`"]
    address = tracking.save_runs_view("table3", "table3: cells by AUC", "tags.variant = 'ta'", columns, "metrics.`auc`",
                                      experiment="views", uri=client.tracking_uri)
    experiment = client.get_experiment_by_name("views")
    assert address == tracking.view_address(experiment.experiment_id, "table3")
    saved = json.loads(experiment.tags["mlflow.sharedViewState.table3"])
    state = json.loads(saved["state"])  # MLflow >= 3.18: a named envelope, the state inside
    assert saved["name"] == "table3: cells by AUC" and isinstance(saved["createdAt"], int)
    assert {k: saved[k] for k in state} == state, "the same state at the top, where earlier versions read it"
    assert state["searchFilter"] == "tags.variant = 'ta'" and state["selectedColumns"] == columns
    assert state["orderByKey"] == "metrics.`auc`" and state["orderByAsc"] is False
    tracking.save_runs_view("table3", "again", "", columns, "metrics.`auc`", experiment="views", uri=client.tracking_uri)
    tags = client.get_experiment_by_name("views").tags
    assert [k for k in tags if k.startswith("mlflow.sharedViewState.")] == ["mlflow.sharedViewState.table3"]
    assert json.loads(tags["mlflow.sharedViewState.table3"])["name"] == "again", "saving a key again replaces it"


def test_a_view_address_opens_the_runs_tab_of_the_model_training_pages():
    assert tracking.view_address("4", "table3", "http://127.0.0.1:5001") == (
        "http://127.0.0.1:5001/#/experiments/4/runs?workflowType=machine_learning&viewStateShareKey=table3")
