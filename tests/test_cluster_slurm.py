"""`tae cluster` and Hydra's submitit launcher against a real single-node SLURM (slow), and
docs/how-to/cluster.md followed as written (``test_howto.follow``).

The SLURM is the one ``$SLURM_CONF`` names when it answers, else one started for this module by
``tools/local_slurm.py`` (Debian's ``slurm-wlm``, ``munge``, ``slurmdbd`` over ``mariadb-server``;
installed with apt-get where missing) and stopped after it. Without the packages the tests skip.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from test_howto import follow
from test_pipeline_run import TINY, copy_repository

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
# The node has 2 CPUs: one CPU and 2 GB per cell, every kind on SLURM (evaluate and report too).
NODE = [f"cluster.resources.{kind}.{key}={value}" for kind in ("train", "enhance", "track", "prepare", "default")
        for key, value in (("cpus", 1), ("mem_gb", 2))] + ["cluster.resources.report.where=cluster", "cluster.poll_s=1"]
# Files whose bytes hold the run itself (timings, source-frame modification times, MLflow run ids,
# SVG dates and random clip ids, FPS in speed tables): compared as described, not byte for byte.
RUN_SPECIFIC = re.compile(r"(_time\.txt|_inputs\.txt|/timing/[^/]+\.json|/summary\.json|/mlflow_run_id|\.svg|\.ckpt"
                          r"|^metrics/details/.*|^reports/(speed|results)\.md)$")
OUTPUTS = ("data", "models", "results", "metrics", "plots", "reports")


def _load_tool():
    spec = importlib.util.spec_from_file_location("local_slurm", ROOT / "tools" / "local_slurm.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    """The environment of a SLURM client: a running cluster's, or this module's own."""
    conf = os.environ.get("SLURM_CONF")
    if conf and shutil.which("sinfo") and subprocess.run(["sinfo", "-h"], capture_output=True, timeout=30).returncode == 0:
        yield dict(os.environ)
        return
    tool = _load_tool()
    folder = Path("/tmp") / f"tae-slurm-test-{os.getpid()}"  # short: munge's socket path has a length limit
    try:
        cluster = tool.start(folder)
    except tool.SlurmUnavailable as err:
        pytest.skip(f"no SLURM to test against: {err}")
    try:
        yield cluster.env()
    finally:
        tool.stop(folder)
        shutil.rmtree(folder, ignore_errors=True)


def _env(slurm_env: dict[str, str]) -> dict[str, str]:
    env = {k: v for k, v in slurm_env.items() if k not in ("MLFLOW_TRACKING_URI", "TAE_PARENT_RUN_ID", "TAE_PIPELINE_RUN",
                                                           "DVC_ROOT", "DVC_STAGE")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["DVC_NO_ANALYTICS"] = "1"
    return env


def _run(args, cwd, env, ok=True, timeout=3000) -> subprocess.CompletedProcess:
    done = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if ok:
        assert done.returncode == 0, f"{' '.join(args)} ({done.returncode}):\n{done.stdout[-4000:]}\n{done.stderr[-4000:]}"
    return done


def _cluster(tree: Path, env, *extra, ok=True) -> tuple[subprocess.CompletedProcess, dict[str, str]]:
    """Run `tae cluster` on SLURM in ``tree``; its output and the SLURM job id of each submitted cell."""
    done = _run([sys.executable, "-m", "tae.cli", "cluster", "cluster=cpu", *NODE, *extra], tree, env, ok=ok)
    jobs = dict(re.findall(r"^submitted (\S+) \(SLURM job (\d+);", done.stdout, re.M))
    return done, jobs


def _sacct(env, ids) -> dict[str, tuple[str, str]]:
    """sacct's job name and state of each job id, once none is pending or running any more."""
    deadline = time.monotonic() + 120
    while True:
        out = _run(["sacct", "-X", "-n", "-P", "-o", "JobID,JobName,State", "-j", ",".join(ids)], ROOT, env).stdout
        rows = {i: (name, state.split()[0]) for i, name, state in (line.split("|") for line in out.splitlines() if line)}
        if set(rows) >= set(ids) and not any(s in ("PENDING", "RUNNING", "COMPLETING") for _, s in rows.values()):
            return rows
        assert time.monotonic() < deadline, rows
        time.sleep(1)


def _files(tree: Path) -> dict[str, Path]:
    found = {}
    for top in OUTPUTS:
        for path in (tree / top).rglob("*"):
            if path.is_file():
                found[path.relative_to(tree).as_posix()] = path
    return found


def _locked(tree: Path) -> dict:
    """``dvc.lock``'s record of each cell."""
    import yaml

    return yaml.safe_load((tree / "dvc.lock").read_text())["stages"]


def _locked_hashes(tree: Path) -> dict[tuple[str, str], str]:
    return {(cell, out["path"]): out.get("md5") for cell, spec in _locked(tree).items() for out in spec.get("outs", [])}


def _state_dicts_equal(a: Path, b: Path) -> bool:
    import torch

    x, y = (torch.load(p, map_location="cpu", weights_only=True)["state_dict"] for p in (a, b))
    return x.keys() == y.keys() and all(torch.equal(x[k], y[k]) for k in x)


def test_the_tiny_study_through_slurm_matches_dvc_repro(slurm, tmp_path_factory):
    env = _env(slurm)
    work = tmp_path_factory.mktemp("slurm-study")
    tree, fresh, serial = work / "repo", work / "fresh", work / "serial"
    copy_repository(tree)
    _run([sys.executable, "-m", "tae.cli", "compose", *TINY], tree, env)
    subprocess.run(["cp", "-a", str(tree), str(fresh)], check=True)
    # The reference: `dvc repro` of the same tree at the same path (checkpoints and fingerprints hold paths).
    _run(["dvc", "repro"], tree, env)
    tree.rename(serial)
    subprocess.run(["cp", "-a", str(fresh), str(tree)], check=True)

    cells = set(_locked(serial))

    # A bad option in one cell's command (train_enhancer@zero_dce_pp): it fails with its log named,
    # the others finish.
    dvc_yaml = tree / "dvc.yaml"
    good = dvc_yaml.read_text()
    option = "train_enhancer.metrics_file=${paths.metrics}/train/${item.enhancer}.json"
    assert good.count(option) == 1
    dvc_yaml.write_text(good.replace(option, option + " train_enhancer.epochs=-1"))
    first, jobs1 = _cluster(tree, env, ok=False)
    said = first.stdout + first.stderr
    assert first.returncode == 1, said
    assert "MLflow server for the cells: http://127.0.0.1:" in said
    failed = [line for line in said.splitlines() if line.startswith("failed: ")]
    assert len(failed) == 1 and failed[0].startswith("failed: train_enhancer@zero_dce_pp: `tae train-enhancer"), failed
    out_log, err_log = failed[0].split("; log ")[1].split()
    assert "train_enhancer.epochs=-1: expected an integer >= 1" in Path(err_log).read_text() and Path(out_log).is_file()
    assert "not run: report (upstream train_enhancer@zero_dce_pp failed)" in said
    assert set(jobs1) == cells - {"report"}
    assert json.loads((tree / "metrics" / "ope" / "synth" / "kcf" / "tae.json").read_text()), "evaluate ran"

    # Fixed: a rerun submits only what is still stale.
    dvc_yaml.write_text(good)
    second, jobs2 = _cluster(tree, env)
    assert set(jobs2) == {"train_enhancer@zero_dce_pp", "report"}, second.stdout
    third, jobs3 = _cluster(tree, env)
    assert not jobs3 and "0 stale" in third.stdout, third.stdout
    assert "up to date" in _run(["dvc", "status"], tree, env).stdout
    assert "Running stage" not in _run(["dvc", "repro"], tree, env).stdout

    # Every cell ran as a SLURM job.
    accounted = _sacct(env, [*jobs1.values(), *jobs2.values()])
    for cell, job in {**jobs1, **jobs2}.items():
        expected = "FAILED" if job == jobs1["train_enhancer@zero_dce_pp"] else "COMPLETED"
        assert accounted[job] == (cell, expected), (cell, accounted[job])

    # The same outputs as `dvc repro`.
    ours, theirs = _files(tree), _files(serial)
    assert ours.keys() == theirs.keys(), set(ours) ^ set(theirs)
    exact = [rel for rel in ours if not RUN_SPECIFIC.search(rel)]
    assert any(rel.startswith("results/") for rel in exact) and any(rel.startswith("metrics/ope/") for rel in exact)
    differ = [rel for rel in exact if ours[rel].read_bytes() != theirs[rel].read_bytes()]
    assert not differ, differ
    assert all(_state_dicts_equal(ours[rel], theirs[rel]) for rel in ours if rel.endswith(".ckpt"))
    same_hash = {k for k, md5 in _locked_hashes(tree).items() if md5 == _locked_hashes(serial)[k]}
    assert {("prepare@synth", "data/prepared/synth"), ("evaluate", "metrics/ope"), ("evaluate", "plots")} <= same_hash

    # MLflow: each run's cells under that run's parent, as `dvc repro` nests its stages.
    from tae.tracking import search_runs

    runs = search_runs(f"sqlite:///{tree}/mlflow.db")
    parents = {r.info.run_id: r for r in runs if r.data.tags.get("tae.kind") == "pipeline"}
    assert len(parents) == 2, "one parent per tae cluster run that submitted cells"
    under = {}  # parent -> the cells with a run under it
    for r in runs:
        if r.data.tags.get("dvc_stage"):
            assert r.data.tags.get("mlflow.parentRunId") in parents, r.data.tags
            under.setdefault(r.data.tags["mlflow.parentRunId"], set()).add(r.data.tags["dvc_stage"])
    first_parent = next(p for p, cells_under in under.items() if "prepare@synth" in cells_under)
    second_parent = next(p for p in parents if p != first_parent)
    assert under[first_parent] == set(jobs1) - {"train_enhancer@zero_dce_pp"}, "it failed before it logged"
    assert under[second_parent] == set(jobs2)
    assert (parents[first_parent].info.status, parents[second_parent].info.status) == ("FAILED", "FINISHED")
    assert cells == set(jobs1) | set(jobs2)


def test_ctrl_c_cancels_the_slurm_jobs(slurm, tmp_path):
    """Interrupted with jobs running and queued: scancel, and squeue has none of them within 10 s."""
    env = _env(slurm)
    repo = tmp_path / "toy"
    repo.mkdir()
    (repo / "dvc.yaml").write_text("stages:\n  wait:\n    matrix:\n      n: [1, 2, 3, 4]\n"
                                   "    cmd: sleep 600 && touch out${item.n}\n    outs:\n      - out${item.n}\n")
    for args in (["git", "init", "-q"], ["dvc", "init", "-q"]):
        _run(args, repo, env)
    args = [sys.executable, "-m", "tae.cli", "cluster", "cluster=cpu", *NODE, f"cluster.pipeline={repo}"]
    proc = subprocess.Popen(args, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    jobs = []
    while len(jobs) < 4:
        line = proc.stdout.readline()
        assert line, proc.stderr.read()
        jobs += re.findall(r"SLURM job (\d+);", line)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        states = _run(["squeue", "-h", "-o", "%t", "-j", ",".join(jobs)], ROOT, env).stdout.split()
        if states.count("R") == 2:  # two on the node's 2 CPUs, two waiting
            break
        time.sleep(0.5)
    assert sorted(states) == ["PD", "PD", "R", "R"], states
    proc.send_signal(signal.SIGINT)
    start = time.monotonic()
    while _run(["squeue", "-h", "-j", ",".join(jobs)], ROOT, env).stdout.strip():
        assert time.monotonic() - start < 10, "squeue empty within 10 s of Ctrl-C"
        time.sleep(0.2)
    print(f"squeue empty {time.monotonic() - start:.1f} s after Ctrl-C (load {os.getloadavg()[0]:.1f})")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, out + err
    assert f"cancelled 4 SLURM jobs (scancel {' '.join(jobs)})" in err and "none of them is queued or running" in err
    assert {s for _, s in _sacct(env, jobs).values()} == {"CANCELLED"}


def test_a_cell_slurm_can_never_start_fails_instead_of_waiting(slurm, tmp_path):
    env = _env(slurm)
    repo = tmp_path / "toy"
    repo.mkdir()
    (repo / "dvc.yaml").write_text("stages:\n  big:\n    cmd: touch out\n    outs:\n      - out\n")
    for args in (["git", "init", "-q"], ["dvc", "init", "-q"]):
        _run(args, repo, env)
    done = _run([sys.executable, "-m", "tae.cli", "cluster", "cluster=cpu", *NODE, "cluster.resources.default.cpus=512",
                 "cluster.mlflow.server=false", f"cluster.pipeline={repo}"], ROOT, env, ok=False, timeout=600)
    assert done.returncode == 1, done.stdout + done.stderr
    assert re.search(r"^failed: big: SLURM cannot start job (\d+) \(PartitionConfig: default: 512 CPUs", done.stdout, re.M), done.stdout
    job = re.search(r"SLURM cannot start job (\d+)", done.stdout)[1]
    assert _sacct(env, [job])[job] == ("big", "CANCELLED")


def test_hydra_submitit_launcher_sweeps_tae_train_on_slurm(slurm, tmp_path):
    """`tae train -m launcher=submitit`: one SLURM job per sweep point (conf/launcher/submitit.yaml)."""
    env = _env(slurm)
    repo = copy_repository(tmp_path / "repo")
    _run([sys.executable, "-m", "tae.cli", "prepare", "dataset=synth", "dataset.preset=tiny"], repo, env)
    sweep = [sys.executable, "-m", "tae.cli", "train", "-m", "launcher=submitit", "hydra.launcher.gpus_per_node=0",
             "hydra.launcher.cpus_per_task=1", "hydra.launcher.mem_gb=2", "hydra.launcher.timeout_min=30",
             "budget=tiny", "trainer=cpu", "dataset=synth", "dataset.preset=tiny", "model.lambda_loc=0,1",
             "train.run_name=lambda_${model.lambda_loc}", "train.metrics_file=sweep/${train.run_name}.json",
             "paths.models=sweep"]
    done = _run(sweep, repo, env)
    assert "Submitit 'slurm' sweep output dir" in done.stdout + done.stderr
    for point in ("0", "1"):
        assert json.loads((repo / "sweep" / f"lambda_{point}.json").read_text())
        assert (repo / "sweep" / f"lambda_{point}" / "last.ckpt").is_file()
    arrays = sorted(p.name for p in (repo / "multirun" / "submitit").iterdir() if re.fullmatch(r"\d+_\d+", p.name))
    assert len(arrays) == 2, arrays
    accounted = _sacct(env, arrays)
    assert {(name, state) for name, state in accounted.values()} == {("train", "COMPLETED")}


def test_the_cluster_how_to_runs_as_written(tmp_path):
    """how-to/cluster.md: its one-machine SLURM, the tiny study through it, sacct and dvc status."""
    tool = _load_tool()
    try:
        tool.ensure_packages()
    except tool.SlurmUnavailable as err:
        pytest.skip(f"no SLURM to follow the page with: {err}")
    repo = copy_repository(tmp_path / "repo")
    env = _env(dict(os.environ))
    env["PYTHONPATH"] = str(repo / "src")
    printed = follow("cluster.md", (repo, env, tmp_path / "data"))
    assert "Data and pipelines are up to date." in printed, printed[-3000:]
    accounted = dict(re.findall(r"^\s*\d+\s+(\S+)\s+(\S+)\s*$", printed, re.M))
    assert accounted.get("track@synth-kcf-tae") == "COMPLETED" and accounted.get("train@tae") == "COMPLETED", printed[-3000:]
