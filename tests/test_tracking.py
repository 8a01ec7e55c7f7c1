import pytest

from tae import tracking


def _runs():
    return tracking.search_runs(tracking.tracking_uri())


@pytest.fixture(scope="module")
def shared_root(tmp_path_factory):
    """One MLflow database for the module: creating the SQLite schema takes seconds."""
    return tmp_path_factory.mktemp("mlflow")


@pytest.fixture()
def mlflow_root(shared_root, request, monkeypatch):
    monkeypatch.setenv("DVC_ROOT", str(shared_root))
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    monkeypatch.delenv("TAE_PARENT_RUN_ID", raising=False)
    monkeypatch.setenv("TAE_PIPELINE_RUN", request.node.name)
    return shared_root


def test_tracking_uri_is_absolute_sqlite_at_root(mlflow_root):
    assert tracking.tracking_uri() == f"sqlite:///{mlflow_root.resolve()}/mlflow.db"


def test_stage_runs_nest_under_one_parent(mlflow_root):
    for enhancer in ("none", "gamma"):
        with tracking.stage_run("track", {"tracker": {"name": "kcf"}}, {"enhancer": enhancer}) as run:
            run.log_metrics({"ope": {"auc": 0.5}})
            (mlflow_root / "x.txt").write_text("hi")
            run.log_artifact(mlflow_root / "x.txt", "tables")
    runs = [r for r in _runs() if r.data.tags.get("tae.pipeline") == "test_stage_runs_nest_under_one_parent"
            or r.data.tags.get("mlflow.parentRunId")]
    parents = [r for r in runs if r.data.tags.get("tae.kind") == "pipeline"]
    children = [r for r in runs if r.data.tags.get("mlflow.parentRunId") in {p.info.run_id for p in parents}]
    assert len(parents) == 1 and len(children) == 2
    assert {c.data.tags["mlflow.parentRunId"] for c in children} == {parents[0].info.run_id}
    assert {c.data.tags["enhancer"] for c in children} == {"none", "gamma"}
    assert children[0].data.metrics["ope/auc"] == 0.5
    assert children[0].data.params["tracker/name"] == "kcf"
    assert (mlflow_root / "mlruns").is_dir()


def test_failed_stage_marks_run_failed(mlflow_root):
    with pytest.raises(RuntimeError):
        with tracking.stage_run("evaluate"):
            raise RuntimeError("boom")
    runs = _runs()
    assert any(r.info.status == "FAILED" for r in runs)
