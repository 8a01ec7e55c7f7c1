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


def test_stage_run_lasts_as_long_as_its_work_and_the_parent_spans_it(mlflow_root, monkeypatch):
    import time

    monkeypatch.setenv("DVC_STAGE", "track@synth-kcf-gamma")
    with tracking.stage_run("track", tags={"enhancer": "gamma"}):
        time.sleep(0.3)
    runs = [r for r in _runs() if r.data.tags.get("tae.pipeline") == "test_stage_run_lasts_as_long_as_its_work_and_the_parent_spans_it"
            or r.data.tags.get("dvc_stage") == "track@synth-kcf-gamma"]
    parent = next(r for r in runs if r.data.tags.get("tae.kind") == "pipeline")
    child = next(r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id)
    assert child.info.end_time - child.info.start_time >= 300
    assert parent.info.start_time <= child.info.start_time and parent.info.end_time >= child.info.end_time
    assert parent.info.status == "FINISHED" and "dvc_stage" not in parent.data.tags, "the parent is no stage"


def test_a_stage_run_outside_dvc_has_no_parent(mlflow_root, monkeypatch):
    monkeypatch.delenv("TAE_PIPELINE_RUN")
    monkeypatch.delenv("DVC_STAGE", raising=False)
    with tracking.stage_run("evaluate", run_name="standalone-evaluate"):
        pass
    run = next(r for r in _runs() if r.info.run_name == "standalone-evaluate")
    assert "mlflow.parentRunId" not in run.data.tags


def test_pipeline_key_differs_per_dvc_invocation(monkeypatch, tmp_path):
    monkeypatch.delenv("TAE_PIPELINE_RUN", raising=False)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DVC_STAGE", "prepare@synth")
    keys = set()
    for invocation in ("101@1.0", "102@2.0"):
        monkeypatch.setattr(tracking, "dvc_invocation", lambda inv=invocation: inv)
        keys.add(tracking.pipeline_key())
        assert tracking.pipeline_key() in keys, "every stage of one invocation shares the key"
    assert len(keys) == 2


def test_project_root_of_a_paper_pipeline_is_the_repository(tmp_path, monkeypatch):
    for folder in ("repo/.git", "repo/.dvc", "repo/pipelines/table3/.dvc"):
        (tmp_path / folder).mkdir(parents=True)
    monkeypatch.setenv("DVC_ROOT", str(tmp_path / "repo" / "pipelines" / "table3"))
    assert tracking.project_root() == tmp_path / "repo"
    monkeypatch.setenv("DVC_ROOT", str(tmp_path / "repo"))
    assert tracking.project_root() == tmp_path / "repo"


def test_pipeline_folder_is_relative_to_the_work_tree_running_it(tmp_path, monkeypatch):
    """Also in the temporary copy of a queued experiment, whose $DVC_ROOT is the real repository."""
    for folder in ("repo/.git", "repo/.dvc", "repo/pipelines/table3/.dvc", "copy/.git", "copy/pipelines/table3/.dvc"):
        (tmp_path / folder).mkdir(parents=True)
    monkeypatch.setenv("DVC_ROOT", str(tmp_path / "repo"))
    for work_tree in ("repo", "copy"):
        monkeypatch.chdir(tmp_path / work_tree / "pipelines" / "table3")
        assert tracking.pipeline_folder() == "pipelines/table3"
        monkeypatch.chdir(tmp_path / work_tree)
        assert tracking.pipeline_folder() == "."
