"""MLflow bookkeeping: the tracking URI, the experiment, the tags every run carries, saved views.

MLflow >= 3.13 has no file store, so the backend is SQLite at the repository root
(``sqlite:///<root>/mlflow.db``) with artifacts under ``<root>/mlruns``. The root comes from
``$DVC_ROOT``, which DVC points at the real repository when it runs a queued experiment in a
temporary copy, so runs land in the real repository whichever pipeline folder runs them.

The experiment is of MLflow's model-training kind (experiment tag ``mlflow.experimentKind``), so
its UI opens on the runs table rather than on the GenAI tracing pages. ``save_runs_view`` stores a
named view of that table (filter, sort, columns) as the experiment tag the UI's "Views" menu and
its ``?viewStateShareKey=`` links read.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import subprocess
import time
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tae import environment

DEFAULT_EXPERIMENT = "tae"
EXPERIMENT_KIND_TAG = "mlflow.experimentKind"
MODEL_TRAINING_KIND = "custom_model_development"
SAVED_VIEW_TAG_PREFIX = "mlflow.sharedViewState."
UI_ADDRESS = "http://127.0.0.1:5000"  # where `mlflow ui` serves by default


def project_root() -> Path:
    """The repository root: the outermost DVC project holding ``$DVC_ROOT`` (set by DVC for stage
    commands; a paper pipeline ``pipelines/<name>`` is a DVC project of its own) within its git
    work tree, else the cwd."""
    root = start = Path(os.environ.get("DVC_ROOT") or Path.cwd()).resolve()
    for folder in (start, *start.parents):
        if (folder / ".dvc").is_dir():
            root = folder
        if (folder / ".git").exists():
            break
    return root


def tracking_uri(root: str | Path | None = None) -> str:
    """``$MLFLOW_TRACKING_URI`` if set, else the SQLite database at the project root (absolute)."""
    env = os.environ.get("MLFLOW_TRACKING_URI")
    if env:
        return env
    return f"sqlite:///{Path(root or project_root()).resolve() / 'mlflow.db'}"


@contextmanager
def database_lock(uri: str) -> Iterator[None]:
    """Hold ``<database>.lock`` (an exclusive ``flock``) for a SQLite ``uri``; nothing for other stores.

    Two processes that create and migrate the same new ``mlflow.db`` at once (the jobs of a Hydra
    multirun) fail inside SQLAlchemy (``CircularDependencyError``, "table already exists"); under
    this lock the first creates it and the others find it made.
    """
    if not uri.startswith("sqlite:///"):
        yield
        return
    database = Path(uri.removeprefix("sqlite:///").split("?", 1)[0])
    database.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(database.with_name(database.name + ".lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def ensure_experiment(name: str = DEFAULT_EXPERIMENT, uri: str | None = None, root: str | Path | None = None) -> str:
    """Create (once) the database and the MLflow experiment ``name`` with artifacts under
    ``<root>/mlruns``, of the model-training kind; return its id. An experiment without a kind
    (made before the kind was set) gets it. Safe to call from parallel processes (:func:`database_lock`)."""
    from mlflow.tracking import MlflowClient

    uri = uri or tracking_uri(root)
    with database_lock(uri):
        client = MlflowClient(tracking_uri=uri)
        existing = client.get_experiment_by_name(name)
        if existing is not None:
            if EXPERIMENT_KIND_TAG not in existing.tags:  # a kind a person chose in the UI stays
                client.set_experiment_tag(existing.experiment_id, EXPERIMENT_KIND_TAG, MODEL_TRAINING_KIND)
            return existing.experiment_id
        artifacts = (Path(root or project_root()).resolve() / "mlruns").as_uri()
        return client.create_experiment(name, artifact_location=artifacts,
                                        tags={EXPERIMENT_KIND_TAG: MODEL_TRAINING_KIND})


def column_keys(tags: Iterable[str] = (), params: Iterable[str] = (), metrics: Iterable[str] = ()) -> list[str]:
    """The runs table's names of these columns (``tags.`variant```, ``metrics.`auc```, ...)."""
    return [f"{kind}.`{key}`" for kind, keys in (("tags", tags), ("params", params), ("metrics", metrics))
            for key in keys]


def save_runs_view(key: str, name: str, search_filter: str, columns: Iterable[str], order_by: str,
                   ascending: bool = False, experiment: str = DEFAULT_EXPERIMENT, uri: str | None = None) -> str:
    """Store the view ``name`` of the experiment's runs table: the runs matching ``search_filter``
    (MLflow's search syntax), sorted by the column ``order_by``, showing ``columns`` (``column_keys``).

    It is the experiment tag ``mlflow.sharedViewState.<key>`` that MLflow's UI lists under "Views"
    and opens from ``?viewStateShareKey=<key>``; saving ``key`` again replaces the view. The value
    is the named envelope of MLflow >= 3.18 (``name``, ``createdAt``, ``state`` as plain JSON) with
    the same state also at its top level, where earlier versions read a shared view. Returns the
    address that opens the view: on the tracking server when ``uri`` is one, else on ``mlflow ui``'s
    default ``UI_ADDRESS``."""
    from mlflow.tracking import MlflowClient

    uri = uri or tracking_uri()
    experiment_id = ensure_experiment(experiment, uri)
    state = {
        "searchFilter": search_filter, "orderByKey": order_by, "orderByAsc": ascending,
        "selectedColumns": list(columns), "runsExpanded": {}, "runsPinned": [], "runsHidden": [],
        "runsVisibilityMap": {}, "runsHiddenMode": "SHOW_ALL", "viewMaximized": False, "runListHidden": False,
        "isAccordionReordered": False, "groupBy": None, "groupsExpanded": {}, "useGroupedValuesInCharts": True,
        "hideEmptyCharts": True, "autoRefreshEnabled": True,
    }
    envelope = {"name": name, "createdAt": int(time.time() * 1000), "state": json.dumps(state), **state}
    MlflowClient(tracking_uri=uri).set_experiment_tag(experiment_id, SAVED_VIEW_TAG_PREFIX + key, json.dumps(envelope))
    return view_address(experiment_id, key, uri.rstrip("/") if uri.startswith(("http://", "https://")) else UI_ADDRESS)


def view_address(experiment_id: str, key: str, base: str = UI_ADDRESS) -> str:
    """The address of the saved view ``key`` in MLflow's UI at ``base``: the runs tab of the
    experiment in the model-training pages (``workflowType``, which MLflow 3.18 asks for)."""
    return f"{base}/#/experiments/{experiment_id}/runs?workflowType=machine_learning&viewStateShareKey={key}"


def git_sha(root: str | Path | None = None) -> str:
    """The current git commit of the project, or ``unknown`` outside a repository."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root or project_root(), capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 else "unknown"


def environment_tags() -> dict[str, str]:
    """The ``env.*`` tags of this process's environment (:func:`tae.environment.tags`)."""
    return environment.tags(environment.current())


def run_tags(**tags: str | None) -> dict[str, str]:
    """Standard run tags (``git_sha``, ``dvc_stage``, ``dvc_exp``, the ``env.*`` versions) plus
    the given non-empty ones."""
    base = {
        "git_sha": git_sha(),
        "dvc_stage": os.environ.get("DVC_STAGE", ""),
        "dvc_exp": os.environ.get("DVC_EXP_NAME", ""),
        **environment_tags(),
    }
    base.update({k: str(v) for k, v in tags.items() if v is not None})
    return {k: v for k, v in base.items() if v}


def flatten(params: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested mappings to ``a/b/c`` keys (lists become their string form)."""
    out: dict[str, Any] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{name}/"))
        else:
            out[name] = value
    return out


def dvc_invocation() -> str:
    """``<pid>@<start time>`` of the nearest ``dvc`` process above this one ("" when there is none)."""
    import psutil

    try:
        proc = psutil.Process().parent()
        while proc is not None:
            words = [proc.name(), *proc.cmdline()[:3]]
            if any(Path(w).name in ("dvc", "dvc.exe") for w in words):
                return f"{proc.pid}@{proc.create_time()}"
            proc = proc.parent()
    except psutil.Error:
        pass
    return ""


def pipeline_key(params_file: str | Path | None = None) -> str | None:
    """Identity of one pipeline run, or None for a stage run on its own.

    ``$TAE_PIPELINE_RUN`` when set; else, for a stage that DVC runs (``$DVC_STAGE`` set), a hash of
    the ``dvc`` process running it, the pipeline folder, the git SHA, the experiment name and the
    pipeline's ``params.yaml``: every stage of one ``dvc repro`` / ``dvc exp run`` computes the
    same key, the next ``dvc repro`` another.
    """
    env = os.environ.get("TAE_PIPELINE_RUN")
    if env:
        return env
    if not os.environ.get("DVC_STAGE"):
        return None
    return invocation_key(dvc_invocation(), params_file)


def invocation_key(invocation: str, params_file: str | Path | None = None) -> str:
    """The pipeline-run key of the process ``invocation`` (``<pid>@<start time>``) running the
    pipeline of the cwd: a hash of it, the folder, the git SHA, the experiment name and the
    pipeline's ``params.yaml``. ``tae cluster`` hands its own key to its cells (``$TAE_PIPELINE_RUN``),
    which run on other nodes, under no ``dvc`` process."""
    digest = hashlib.sha1()
    for part in (invocation, str(Path.cwd().resolve()), git_sha(), os.environ.get("DVC_EXP_NAME", "")):
        digest.update(part.encode() + b"\0")
    path = Path(params_file or "params.yaml")
    if path.is_file():
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def pipeline_folder() -> str:
    """The folder of the ``dvc.yaml`` being run, relative to the git work tree holding it (``.`` for
    the root, ``pipelines/table3``): the same in the temporary copy where DVC runs a queued
    experiment, whose ``$DVC_ROOT`` is the real repository. Outside git: relative to ``project_root``."""
    here = Path.cwd().resolve()
    top = next((folder for folder in (here, *here.parents) if (folder / ".git").exists()), None)
    try:
        return Path(os.path.relpath(here, top or project_root())).as_posix()
    except ValueError:  # another drive
        return str(here)


def parent_run_id(client: Any, experiment_id: str, key: str, start_time: int | None = None) -> str:
    """The id of the pipeline's parent run tagged ``tae.pipeline=<key>``, created when missing.

    Its tags describe the pipeline run (git SHA, experiment, folder, the ``env.*`` versions), none
    of its stages; its artifact ``environment.json`` lists every installed distribution.
    """
    found = client.search_runs([experiment_id], filter_string=f"tags.`tae.pipeline` = '{key}'", max_results=1)
    if found:
        return found[0].info.run_id
    folder = pipeline_folder()
    tags = {k: v for k, v in {"git_sha": git_sha(), "dvc_exp": os.environ.get("DVC_EXP_NAME", ""),
                              "dvc_pipeline": folder}.items() if v}
    name = "pipeline" if folder == "." else f"pipeline-{Path(folder).name}"
    run = client.create_run(experiment_id, run_name=f"{name}-{key}", start_time=start_time,
                            tags={**tags, **environment_tags(), "tae.pipeline": key, "tae.kind": "pipeline"})
    client.log_dict(run.info.run_id, environment.current(), "environment.json")
    return run.info.run_id


def pipeline_parent(experiment: str = DEFAULT_EXPERIMENT, uri: str | None = None,
                    start_time: int | None = None) -> str | None:
    """This pipeline run's parent MLflow run: ``$TAE_PARENT_RUN_ID``, else found or created by
    ``pipeline_key``; None for a stage run on its own (outside ``dvc repro``)."""
    explicit = os.environ.get("TAE_PARENT_RUN_ID")
    if explicit:
        return explicit
    key = pipeline_key()
    if key is None:
        return None
    from mlflow.tracking import MlflowClient

    uri = uri or tracking_uri()
    experiment_id = ensure_experiment(experiment, uri)
    with database_lock(uri):  # parallel stage runs share one parent run
        return parent_run_id(MlflowClient(tracking_uri=uri), experiment_id, key, start_time)


@contextmanager
def pipeline_span(experiment: str = DEFAULT_EXPERIMENT, uri: str | None = None,
                  start_time: int | None = None) -> Iterator[str | None]:
    """The pipeline's parent run id (None for a stage on its own) around one stage's work.

    The parent is RUNNING while the body runs and ends when it ends (FAILED if it raises), so it
    spans its stages from the first one's start to the last one's end.
    """
    parent = pipeline_parent(experiment, uri, start_time)
    if parent is None:
        yield None
        return
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=uri or tracking_uri())
    client.update_run(parent, status="RUNNING")
    try:
        yield parent
    except BaseException:
        client.set_terminated(parent, status="FAILED")
        raise
    client.set_terminated(parent)


@contextmanager
def stage_run(
    stage: str,
    params: Mapping[str, Any] | None = None,
    tags: Mapping[str, str | None] | None = None,
    experiment: str = DEFAULT_EXPERIMENT,
    run_name: str | None = None,
    start_time: int | None = None,
) -> Iterator[StageRun]:
    """An MLflow run for one stage cell that lasts as long as the body (start it before the work).

    Nested under the pipeline's parent run when DVC runs the stage (``pipeline_span``); a stage
    run on its own has no parent. Logs ``params`` (flattened) and the standard tags; the yielded
    ``StageRun`` logs metrics and artifacts. The run is marked FAILED if the body raises.
    ``start_time`` (ms) backdates the start (and a new parent's) to work done before the run opens.
    """
    from mlflow.tracking import MlflowClient

    uri = tracking_uri()
    client = MlflowClient(tracking_uri=uri)
    experiment_id = ensure_experiment(experiment, uri)
    with pipeline_span(experiment, uri, start_time) as parent:
        all_tags = {**run_tags(**dict(tags or {})), "dvc_stage": os.environ.get("DVC_STAGE") or stage}
        if parent is not None:
            all_tags["mlflow.parentRunId"] = parent
        run = client.create_run(experiment_id, run_name=run_name or stage, tags=all_tags, start_time=start_time)
        handle = StageRun(client, run.info.run_id)
        if params:
            handle.log_params(params)
        try:
            yield handle
        except BaseException:
            client.set_terminated(run.info.run_id, status="FAILED")
            raise
        client.set_terminated(run.info.run_id)


class StageRun:
    """Logging handle of one MLflow run (metrics with ``/`` names, params, artifacts)."""

    def __init__(self, client: Any, run_id: str) -> None:
        self.client = client
        self.run_id = run_id

    def log_params(self, params: Mapping[str, Any]) -> None:
        from mlflow.entities import Param

        flat = [Param(k, str(v)[:6000]) for k, v in flatten(params).items()]
        for i in range(0, len(flat), 100):
            self.client.log_batch(self.run_id, params=flat[i : i + 100])

    def log_metrics(self, metrics: Mapping[str, float | None], step: int = 0) -> None:
        """Log the numeric values (None and NaN are left out)."""
        import time

        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        flat = [Metric(k, float(v), now, step) for k, v in flatten(metrics).items() if _is_number(v)]
        for i in range(0, len(flat), 1000):
            self.client.log_batch(self.run_id, metrics=flat[i : i + 1000])

    def log_artifact(self, path: str | Path, artifact_path: str | None = None) -> None:
        path = Path(path)
        if path.is_dir():
            self.client.log_artifacts(self.run_id, str(path), artifact_path)
        elif path.is_file():
            self.client.log_artifact(self.run_id, str(path), artifact_path)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and value == value


def search_runs(uri: str | None = None, experiment: str = DEFAULT_EXPERIMENT) -> list[Any]:
    """Every run of ``experiment`` in the store at ``uri`` (explicit: no global MLflow state involved)."""
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=uri or tracking_uri())
    found = client.get_experiment_by_name(experiment)
    if found is None:
        return []
    runs, token = [], None
    while True:
        page = client.search_runs([found.experiment_id], max_results=1000, page_token=token)
        runs += list(page)
        token = page.token
        if not token:
            return runs
