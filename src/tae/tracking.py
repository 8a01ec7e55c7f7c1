"""MLflow bookkeeping: the tracking URI, the experiment, and the tags every run carries.

MLflow >= 3.13 has no file store, so the backend is SQLite at the repository root
(``sqlite:///<root>/mlflow.db``) with artifacts under ``<root>/mlruns``. The root is ``$DVC_ROOT``
when DVC runs a queued experiment in a temporary copy, so runs land in the real repository.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

DEFAULT_EXPERIMENT = "tae"


def project_root() -> Path:
    """``$DVC_ROOT`` (set by DVC for stage commands and queued experiments), else the cwd."""
    return Path(os.environ.get("DVC_ROOT") or Path.cwd()).resolve()


def tracking_uri(root: str | Path | None = None) -> str:
    """``$MLFLOW_TRACKING_URI`` if set, else the SQLite database at the project root (absolute)."""
    env = os.environ.get("MLFLOW_TRACKING_URI")
    if env:
        return env
    return f"sqlite:///{Path(root or project_root()).resolve() / 'mlflow.db'}"


def ensure_experiment(name: str = DEFAULT_EXPERIMENT, uri: str | None = None, root: str | Path | None = None) -> str:
    """Create (once) the MLflow experiment ``name`` with artifacts under ``<root>/mlruns``; return its id.

    Call this from one process before starting parallel jobs: SQLite schema creation and
    experiment creation race otherwise.
    """
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=uri or tracking_uri(root))
    existing = client.get_experiment_by_name(name)
    if existing is not None:
        return existing.experiment_id
    artifacts = (Path(root or project_root()).resolve() / "mlruns").as_uri()
    try:
        return client.create_experiment(name, artifact_location=artifacts)
    except Exception:  # another process created it in between
        found = client.get_experiment_by_name(name)
        if found is None:
            raise
        return found.experiment_id


def git_sha(root: str | Path | None = None) -> str:
    """The current git commit of the project, or ``unknown`` outside a repository."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root or project_root(), capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 else "unknown"


def run_tags(**tags: str | None) -> dict[str, str]:
    """Standard run tags (``git_sha``, ``dvc_stage``, ``dvc_exp``) plus the given non-empty ones."""
    base = {
        "git_sha": git_sha(),
        "dvc_stage": os.environ.get("DVC_STAGE", ""),
        "dvc_exp": os.environ.get("DVC_EXP_NAME", ""),
        "mlflow.parentRunId": os.environ.get("TAE_PARENT_RUN_ID", ""),
    }
    base.update({k: str(v) for k, v in tags.items() if v is not None})
    return {k: v for k, v in base.items() if v}
