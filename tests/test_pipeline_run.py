"""`dvc repro` of the whole study on the tiny budget, end to end, in a temporary copy of the repository."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TINY = [
    "budget=tiny",
    "pipeline.trackers=[lpat,kcf,mosse]",
    "pipeline.enhancers=[gamma,tae]",
    "pipeline.trained_enhancers=[zero_dce_pp]",
    "report.tables=[{name: table1, layout: tracker_pairs, enhancer: tae}]",
]
# The cells TINY scores: each tracker with each enhancer and by day (clean), and the static box.
CELLS = sorted([*(f"synth/{t}/{e}" for t in ("lpat", "kcf", "mosse") for e in ("none", "gamma", "tae", "clean")),
                "synth/static/none"])


def _env(root: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("MLFLOW_TRACKING_URI", "TAE_PARENT_RUN_ID", "DVC_ROOT")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["DVC_NO_ANALYTICS"] = "1"
    env["OMP_NUM_THREADS"] = env.get("OMP_NUM_THREADS", "2")
    return env


def _run(args: list[str], cwd: Path, env: dict[str, str], timeout: int = 1500) -> subprocess.CompletedProcess:
    out = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, f"{' '.join(args)} failed ({out.returncode}):\n{out.stdout[-4000:]}\n{out.stderr[-4000:]}"
    return out


def copy_repository(dest: Path) -> Path:
    """The project's files (tracked and new, not ignored) in a fresh git repository at ``dest``."""
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, capture_output=True,
                            check=True).stdout.decode().split("\0")
    for rel in filter(None, listed):
        src, dst = ROOT / rel, dest / rel
        if not src.exists() and not src.is_symlink():
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            dst.symlink_to(os.readlink(src))
        else:
            shutil.copy2(src, dst)
    git = ["git", "-c", "user.email=ci@tae", "-c", "user.name=ci"]
    subprocess.run(git + ["init", "-q"], cwd=dest, check=True)
    subprocess.run(git + ["add", "-A"], cwd=dest, check=True)
    subprocess.run(git + ["commit", "-qm", "copy"], cwd=dest, check=True)
    return dest


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory):
    repo = copy_repository(tmp_path_factory.mktemp("study") / "repo")
    env = _env(repo)
    _run([sys.executable, "-m", "tae.cli", "compose", *TINY], repo, env)
    first = _run(["dvc", "repro"], repo, env)
    start = time.perf_counter()
    second = _run(["dvc", "repro"], repo, env)
    return repo, first, second, time.perf_counter() - start


def test_dvc_repro_produces_metrics_and_reports(tiny_study):
    repo, first, _, _ = tiny_study
    for tracker in ("lpat", "kcf", "mosse"):
        for enhancer in ("none", "gamma", "tae", "clean"):
            scores = json.loads((repo / "metrics" / "ope" / "synth" / tracker / f"{enhancer}.json").read_text())
            assert set(scores) == {"auc", "precision", "norm_precision"}
            assert all(0.0 <= v <= 1.0 for v in scores.values())
            leaf = json.loads((repo / "metrics" / "details" / "synth" / tracker / f"{enhancer}.json").read_text())["metrics"]
            if enhancer != "none":
                assert "delta_auc_pp" in leaf and 0.0 <= leaf["p_auc"] <= 1.0
    # LPAT trained inside the DAG on the daylight frames, TAE in its crops; every tracker by day
    assert json.loads((repo / "metrics" / "train" / "lpat.json").read_text())["frames"] == "high"
    assert json.loads((repo / "results" / "synth" / "lpat" / "tae" / "summary.json").read_text())["enhance_at"] == "crops"
    static = json.loads((repo / "metrics" / "ope" / "synth" / "static" / "none.json").read_text())  # the frame-1 box held
    assert set(static) == {"auc", "precision", "norm_precision"} and all(0.0 <= v <= 1.0 for v in static.values())
    tables = (repo / "reports" / "tables.md").read_text()
    assert "KCF(+TAE)" in tables and "MOSSE(+TAE)" in tables and "LPAT(+TAE)" in tables
    assert tables.split("\n| Static box |")[0].count("| KCF") == 0, "the static box is the first row"
    clean = (repo / "reports" / "tables" / "clean.md").read_text()
    assert "LPAT(+daylight)" in clean and "| Static box |" in clean
    assert (repo / "reports" / "tables" / "table1.tex").read_text().startswith("% table1")
    aware = (repo / "reports" / "tables" / "table1_target_awareness.md").read_text()
    assert "| TAE |" in aware and "TAG" in aware  # metrics/train/tae.json's test-crop diagnostics
    # TAE measured in LPAT's crops while tracking (track.diagnostics), not where it runs offline
    crops = json.loads((repo / "metrics" / "details" / "synth" / "lpat" / "tae.json").read_text())["crops"]
    assert crops["search"]["crops"] > 0 and "mean" in crops["search"]["tag"] and len(crops["search"]["tag"]["ci"]) == 2
    assert "crops" not in json.loads((repo / "metrics" / "details" / "synth" / "kcf" / "tae.json").read_text())
    in_crops = (repo / "reports" / "tables" / "table1_crops.md").read_text()
    assert "| LPAT(+TAE) | synth | search |" in in_crops and "KCF" not in in_crops
    for figure in ("trackers/success.png", "trackers/precision.png", "enhancers/success.png", "qualitative.png"):
        assert (repo / "reports" / "figures" / "synth" / figure).stat().st_size > 1000
    assert "NOT the paper" in (repo / "reports" / "results.md").read_text()
    env = json.loads((repo / "reports" / "environment.json").read_text())
    assert env["packages"]["torch"] and env["installed"]["numpy"] and env["lock"]["sha256"]
    for page in ("results.md", "tables.md", "speed.md"):  # each summary names the environment it was made in
        assert f"Python {env['python']}" in (repo / "reports" / page).read_text(), page
    assert (repo / "plots" / "synth" / "success.csv").read_text().startswith("threshold,value,series")
    assert (repo / "models" / "tae" / "best.ckpt").is_file()


def test_second_repro_changes_nothing(tiny_study):
    _, _, second, seconds = tiny_study
    assert "didn't change" in second.stdout and "Running stage" not in second.stdout
    print(f"no-op dvc repro: {seconds:.1f} s")


def test_dvc_views_fit_a_terminal(tiny_study):
    """`dvc metrics show`, `plots show`, `status` and `exp show` after `dvc repro`: no errors, no
    paper pipeline, short lines."""
    repo = tiny_study[0]
    env = _env(repo)
    metrics = _run(["dvc", "metrics", "show"], repo, env).stdout
    assert "metrics/ope/synth/kcf/tae.json" in metrics and "pipelines/" not in metrics
    assert max(len(line) for line in metrics.splitlines()) <= 100, metrics
    plots = _run(["dvc", "plots", "show"], repo, env)
    assert (repo / "dvc_plots" / "index.html").is_file() and "dvc_plots/index.html" in plots.stdout
    assert "dvc_plots" not in _run(["git", "status", "--porcelain"], repo, env).stdout, "git-ignored"
    status = _run(["dvc", "status"], repo, env).stdout
    assert "up to date" in status, status
    shown = _run(["dvc", "exp", "show", "--no-pager"], repo, env)
    for out in (metrics, plots.stdout + plots.stderr, status, shown.stdout + shown.stderr):
        assert "failed" not in out.lower() and "error" not in out.lower(), out
    assert len(shown.stdout.splitlines()) < 30


def test_mlflow_has_every_stage_and_metric(tiny_study):
    from tae.tracking import search_runs

    repo = tiny_study[0]
    runs = search_runs(f"sqlite:///{repo}/mlflow.db")
    parents = [r for r in runs if r.data.tags.get("tae.kind") == "pipeline"]
    assert len(parents) == 1, "one parent run per pipeline run"
    children = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parents[0].info.run_id]
    stages = {r.data.tags.get("dvc_stage", "").split("@")[0] for r in children}
    assert {"train", "train_enhancer", "train_tracker", "evaluate", "report"} <= stages, stages
    metrics = {k for r in children for k in r.data.metrics}
    assert any(k.startswith("train/") for k in metrics) and any(k.startswith("val/") for k in metrics)
    tagged = [r for r in children if r.data.tags.get("enhancer") == "tae" and r.data.tags.get("tracker") == "kcf"]
    assert tagged and all(r.data.tags.get("benchmark") == "synth" and r.data.tags.get("git_sha") for r in tagged)
    cells = {r.info.run_name: r for r in children if r.data.tags.get("dvc_stage") == "evaluate"}
    assert sorted(cells) == CELLS
    for name, run in cells.items():
        scores = json.loads((repo / "metrics" / "ope" / f"{name}.json").read_text())
        assert {k: run.data.metrics[k] for k in scores} == scores  # the numbers `dvc metrics show` lists
    trained = cells["synth/kcf/tae"].data
    record = json.loads((repo / "metrics" / "train" / "tae.json").read_text())
    assert trained.metrics["tag"] == record["test"]["tag"] and "delta_auc_pp" in trained.metrics
    assert trained.tags["variant"] == trained.params["variant"] == "ta_mc" and trained.tags["seed"] == str(record["seed"])

    # every run names its environment; the parent also holds every installed package
    assert all(r.data.tags.get("env.torch") and r.data.tags.get("env.lock") for r in [*parents, *children])
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{repo}/mlflow.db")
    assert [a.path for a in client.list_artifacts(parents[0].info.run_id)] == ["environment.json"]


def test_the_printed_view_lists_the_cells_by_auc(tiny_study):
    """`tae evaluate` prints the address of the saved view `study`: the cells it scored, best AUC first."""
    from mlflow.tracking import MlflowClient

    from tae.tracking import view_address

    repo, first, _, _ = tiny_study
    client = MlflowClient(tracking_uri=f"sqlite:///{repo}/mlflow.db")
    experiment = client.get_experiment_by_name("tae")
    assert experiment.tags["mlflow.experimentKind"] == "custom_model_development"
    assert f"the cells side by side in `mlflow ui`: {view_address(experiment.experiment_id, 'study')}" in first.stdout
    state = json.loads(json.loads(experiment.tags["mlflow.sharedViewState.study"])["state"])
    found = client.search_runs([experiment.experiment_id], state["searchFilter"], order_by=["metrics.auc DESC"])
    assert sorted(r.info.run_name for r in found) == CELLS
    scores = [json.loads((repo / "metrics" / "ope" / f"{r.info.run_name}.json").read_text())["auc"] for r in found]
    assert scores == sorted(scores, reverse=True)


@pytest.mark.skipif(shutil.which("chromium") is None, reason="no chromium on PATH (apt-get install chromium): the "
                                                              "printed view is checked in a browser where it is")
def test_the_printed_view_in_a_browser(tiny_study):
    """The page a person opens from that address, in headless Chromium: every cell a row with its AUC,
    best first (Table 3's rows and the clicks to them: tests/test_mlflow_browser.py, slow)."""
    from test_mlflow_browser import assert_rows_by_auc, chromium, mlflow_ui  # tools/mlflow_browser.py

    from tae.tracking import UI_ADDRESS

    repo, first, _, _ = tiny_study
    (address,) = re.findall(r"tae evaluate: the cells side by side in `mlflow ui`: (\S+)", first.stdout)
    auc = {f"synth/{p.parent.name}/{p.stem}": json.loads(p.read_text())["auc"]
           for p in (repo / "metrics" / "ope" / "synth").glob("*/*.json")}
    with mlflow_ui(repo / "mlflow.db") as base, chromium() as page:
        page.goto(address.replace(UI_ADDRESS, base))
        assert_rows_by_auc(page, auc, variants=("gamma", "none", "ta_mc"))


@pytest.mark.slow
def test_dvc_exp_run_with_a_hydra_override(tmp_path):
    """`dvc exp run -S` composes conf/ with the override (Hydra composition on) and reruns what it affects."""
    repo = copy_repository(tmp_path / "repo")
    env = _env(repo)
    sets = [arg for o in [*TINY, "model.target_aware=false"] for arg in ("-S", o)]
    _run(["dvc", "exp", "run", "--name", "no-ta", *sets], repo, env)
    shown = json.loads(_run(["dvc", "exp", "show", "--json"], repo, env).stdout)
    experiments = [e for rev in shown for e in (rev.get("experiments") or [])]
    names = {run.get("name") for e in experiments for run in (e.get("revs") or [])} | {e.get("name") for e in experiments}
    assert "no-ta" in names, shown
    assert json.loads((repo / "metrics" / "train" / "tae.json").read_text())["variant"] == "mc"
    params = (repo / "params.yaml").read_text()
    assert "target_aware: false" in params


@pytest.mark.slow
@pytest.mark.parametrize("table", ["table1", "table2", "table3", "table4"])
def test_paper_pipeline_runs_in_its_folder(tmp_path, table):
    """`cd pipelines/<table> && dvc repro` on NightSynth (tiny budget): every output lands in the folder,
    MLflow at the repository root."""
    repo = copy_repository(tmp_path / "repo")
    env = _env(repo)
    folder = repo / "pipelines" / table
    extra = ["pipeline.benchmarks=[synth]"] if table == "table1" else []
    _run([sys.executable, "-m", "tae.cli", "compose", "--pipeline", f"pipelines/{table}", "budget=tiny", *extra], repo, env)
    _run(["dvc", "repro"], folder, env, timeout=3600)
    cells = sorted((folder / "metrics" / "ope" / "synth").glob("*/*.json"))
    assert cells, "no scores"
    for cell in cells:
        scores = json.loads(cell.read_text())
        assert set(scores) == {"auc", "precision", "norm_precision"} and all(0 <= v <= 1 for v in scores.values())
    assert (folder / "reports" / "tables" / f"{table}.tex").read_text().startswith(f"% {table}")
    assert not any((repo / name).exists() for name in ("data", "models", "results", "metrics", "reports", "plots"))
    assert (repo / "mlflow.db").is_file() and not (folder / "mlflow.db").exists()
    status = _run(["dvc", "status"], folder, env)
    assert "up to date" in status.stdout, status.stdout
