"""`tae cluster`: resources per stage kind, the schedule, DVC's view, the job on its node, and a
toy DVC pipeline run through submitit's local executor (the SLURM runs: test_cluster_slurm.py)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf

from tae.cluster import CellFailed, check_resource_table, resources_for, run_cell, run_dag, stage_kind
from tae.errors import ConfigError
from tae.stages.cluster import parse_dag_dot, parse_dry_run, select, status_outs

ROOT = Path(__file__).resolve().parents[1]
TABLE = OmegaConf.to_container(OmegaConf.load(ROOT / "conf" / "cluster" / "default.yaml").resources)


# ---- resources per stage kind --------------------------------------------------------------


@pytest.mark.parametrize("cell,kind", [
    ("train@tae", "train"), ("train_enhancer@zero_dce_pp", "train"), ("train_tracker@lpat", "train"),
    ("enhance@synth-gamma", "enhance"), ("enhance_trained@synth-tae", "enhance"),
    ("track_baseline@synth-kcf", "track"), ("track@synth-kcf-tae", "track"), ("prepare@synth", "prepare"),
    ("evaluate", "report"), ("report", "report"), ("export_onnx", "default"), ("sub/dvc.yaml:train@x", "train"),
])
def test_stage_kinds_match_by_stage_name(cell, kind):
    assert stage_kind(cell, TABLE) == kind


def test_a_kind_takes_defaults_for_what_it_does_not_set():
    report = resources_for("evaluate", TABLE)
    assert report.where == "submit" and report.cpus == TABLE["default"]["cpus"] and report.gpus == 0
    train = resources_for("train_tracker@lpat", TABLE)
    assert (train.gpus, train.cpus, train.time_min, train.where) == (1, 8, 720, "cluster")
    assert resources_for("something_new", TABLE).kind == "default"


def test_the_cpu_preset_asks_for_no_gpu():
    cpu = OmegaConf.merge(OmegaConf.load(ROOT / "conf" / "cluster" / "default.yaml"),
                          OmegaConf.load(ROOT / "conf" / "cluster" / "cpu.yaml"))
    table = OmegaConf.to_container(cpu.resources)
    assert all(resources_for(c, table).gpus == 0 for c in ("train@tae", "enhance@x", "track@y", "prepare@z"))


@pytest.mark.parametrize("change,message", [
    ({"default": None}, "needs a `default` kind"),
    ({"train": {"match": ["train*"], "gpu": 1}}, "unknown key 'gpu'"),
    ({"report": {"match": ["report"], "where": "login"}}, "where must be one of cluster, submit"),
    ({"track": {"match": ["track*"], "cpus": 0}}, "cpus must be a whole number >= 1"),
])
def test_bad_resource_tables_are_one_line_errors(change, message):
    table = {k: v for k, v in {**TABLE, **change}.items() if v is not None}
    with pytest.raises(ConfigError, match=message):
        check_resource_table(table)


# ---- the schedule ---------------------------------------------------------------------------


class FakeJobs:
    """Jobs that end on the next poll (``fail``: with a failure line), recording what ran when."""

    def __init__(self, fail=(), refuse=()):
        self.fail, self.refuse = set(fail), set(refuse)
        self.running: list[str] = []
        self.started: list[str] = []
        self.concurrent = 0
        self.recorded: list[str] = []
        self.batches: list[list[str]] = []
        self.asked: list[list[str]] = []

    def start(self, cell):
        self.started.append(cell)
        self.running.append(cell)
        self.concurrent = max(self.concurrent, len(self.running))

    def finished(self):
        ended, self.running = self.running[:1], self.running[1:]
        return [(c, f"{c}: broke; log x y" if c in self.fail else None) for c in ended]

    def record(self, cells):
        self.recorded += cells
        self.batches.append(list(cells))
        return {c: f"{c}: refused" for c in cells if c in self.refuse}


DIAMOND = {"prep": set(), "a": {"prep"}, "b": {"prep"}, "c": {"prep"}, "score": {"a", "b", "c"}, "table": {"score"}}


def schedule(jobs, stale, upstream=DIAMOND, still=lambda cells: cells, limit=2):
    return run_dag(upstream, stale, start=jobs.start, finished=jobs.finished, still_stale=lambda cells: (
        jobs.asked.append(list(cells)) or still(cells)), record=jobs.record, limits={"cluster": limit},
        order=list(upstream), poll_s=0, say=lambda line: None)


def test_cells_start_after_their_upstream_and_at_most_limit_at_once():
    jobs = FakeJobs()
    outcome = schedule(jobs, set(DIAMOND))
    assert jobs.started == ["prep", "a", "b", "c", "score", "table"] and jobs.concurrent == 2
    assert outcome.ran == jobs.recorded == jobs.started and outcome.ok


def test_cells_are_recorded_in_batches_before_a_cell_that_reads_them_starts():
    jobs = FakeJobs()
    schedule(jobs, set(DIAMOND), limit=3)
    assert jobs.batches == [["prep"], ["a", "b", "c"], ["score"], ["table"]]
    jobs = FakeJobs()
    schedule(jobs, {"a", "b", "c"}, upstream={"a": set(), "b": set(), "c": set()}, limit=1)
    assert jobs.batches == [["a", "b", "c"]], "nothing reads them: one record when nothing runs any more"


def test_a_failed_cell_blocks_only_its_downstream():
    jobs = FakeJobs(fail={"b"})
    outcome = schedule(jobs, set(DIAMOND))
    assert set(outcome.ran) == {"prep", "a", "c"} and list(outcome.failed) == ["b"]
    assert outcome.not_run == {"score": "b", "table": "b"} and "b" not in jobs.recorded


def test_a_cell_dvc_refuses_to_record_counts_as_failed():
    outcome = schedule(FakeJobs(refuse={"a"}), set(DIAMOND))
    assert outcome.failed == {"a": "a: refused"} and set(outcome.not_run) == {"score", "table"}


def test_cells_are_asked_again_only_after_an_upstream_cell_reran():
    jobs = FakeJobs()
    outcome = schedule(jobs, {"a"}, still=lambda cells: [])  # a reran; score is asked, finds itself current
    assert jobs.started == ["a"] and jobs.asked == [["score"]] and set(outcome.up_to_date) == {"prep", "b", "c", "score", "table"}
    jobs = FakeJobs()
    schedule(jobs, {"a"}, still=lambda cells: cells)  # a's new output makes score (then table) stale
    assert jobs.started == ["a", "score", "table"] and jobs.asked == [["score"], ["table"]]
    jobs = FakeJobs()
    assert schedule(jobs, set()).up_to_date == list(DIAMOND) and not jobs.started and not jobs.asked


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_any_dag_runs_each_stale_cell_once_after_its_upstream(data):
    n = data.draw(st.integers(1, 9))
    upstream = {f"c{i}": {f"c{j}" for j in data.draw(st.sets(st.integers(0, i - 1))) } if i else set() for i in range(n)}
    stale = data.draw(st.sets(st.sampled_from(sorted(upstream))))
    fail = data.draw(st.sets(st.sampled_from(sorted(upstream))))
    jobs = FakeJobs(fail=fail)
    outcome = schedule(jobs, stale, upstream, still=lambda cells: cells, limit=data.draw(st.integers(1, 3)))
    assert len(jobs.started) == len(set(jobs.started))
    for i, cell in enumerate(jobs.started):
        assert all(u in outcome.ran or u in outcome.up_to_date for u in upstream[cell])
        assert all(u not in jobs.started or jobs.started.index(u) < i for u in upstream[cell])
    ended = set(outcome.ran) | set(outcome.up_to_date) | set(outcome.failed) | set(outcome.not_run)
    assert ended == set(upstream) and set(outcome.failed) <= fail


# ---- DVC's view -----------------------------------------------------------------------------


def test_dvcs_dag_and_dry_run_are_read_as_dvc_prints_them():
    dot = 'strict digraph {\n"prepare@synth";\n"train@tae";\n"evaluate";\n"prepare@synth" -> "train@tae";\n' \
          '"prepare@synth" -> "evaluate";\n"train@tae" -> "evaluate";\n}\n'
    assert parse_dag_dot(dot) == {"prepare@synth": set(), "train@tae": {"prepare@synth"},
                                  "evaluate": {"prepare@synth", "train@tae"}}
    dry = ("Running stage 'prepare@synth':\n> tae prepare --params params.yaml dataset=synth\n\n"
           "Running stage 'two':\n> echo a > out.txt\n> echo 'b: c' >> out.txt\n\nUse `dvc push` to send your updates\n")
    assert parse_dry_run(dry) == {"prepare@synth": ["tae prepare --params params.yaml dataset=synth"],
                                  "two": ["echo a > out.txt", "echo 'b: c' >> out.txt"]}
    entry = [{"changed deps": {"a": "modified"}}, {"changed outs": {"out": "deleted", "m.json": "not in cache"}}, "always changed"]
    assert status_outs(entry) == ["out", "m.json"]


def test_targets_select_their_cells_and_everything_upstream():
    upstream = {"prepare@s": set(), "train@t": {"prepare@s"}, "track@s-k": {"prepare@s"}, "track@s-m": {"prepare@s"},
                "evaluate": {"track@s-k", "track@s-m"}}
    assert set(select(upstream, ["track"])) == {"prepare@s", "track@s-k", "track@s-m"}
    assert set(select(upstream, ["track@s-m"])) == {"prepare@s", "track@s-m"}
    assert select(upstream, []) == upstream
    with pytest.raises(ConfigError, match="no stage or cell 'trak'"):
        select(upstream, ["trak"])


# ---- the job on its node --------------------------------------------------------------------


def test_run_cell_runs_the_commands_in_order_with_dvcs_variables(tmp_path):
    run_cell("s", ["echo $DVC_STAGE > out.txt", "echo two >> out.txt"], str(tmp_path), {"DVC_STAGE": "s@x"})
    assert (tmp_path / "out.txt").read_text() == "s@x\ntwo\n"
    with pytest.raises(CellFailed, match="`exit 3` exited with status 3"):
        run_cell("s", ["true", "exit 3", "touch never"], str(tmp_path), {})
    assert not (tmp_path / "never").exists()


def test_a_node_that_does_not_see_the_pipeline_folder_fails_the_cell_saying_so(tmp_path):
    token = tmp_path / "shared-check"
    with pytest.raises(CellFailed, match="not on storage shared with .*is missing there"):
        run_cell("s", ["touch out"], str(tmp_path), {}, (str(token), "abc"))
    token.write_text("other\n")
    with pytest.raises(CellFailed, match="holds another run"):
        run_cell("s", ["touch out"], str(tmp_path), {}, (str(token), "abc"))
    token.write_text("abc\n")
    run_cell("s", ["touch out"], str(tmp_path), {}, (str(token), "abc"))
    assert (tmp_path / "out").is_file()


def test_sigterm_stops_the_cells_command_and_its_children(tmp_path):
    code = ("import sys; sys.path.insert(0, %r); from tae.cluster import run_cell\n"
            "run_cell('s', ['sleep 300 & echo $! > child; wait'], %r, {})" % (str(ROOT / "src"), str(tmp_path)))
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, text=True)
    child = tmp_path / "child"
    deadline = time.monotonic() + 30
    while not (child.is_file() and child.read_text().strip()) and time.monotonic() < deadline:
        time.sleep(0.1)
    pid = int(child.read_text())
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode != 0 and "CellFailed: stopped by SIGTERM" in err
    assert _ended(pid, 5), "the command's child is stopped with it"


def _ended(pid: int, within: float) -> bool:
    """The process is gone (or a zombie: a container's pid 1 may never reap it) within ``within`` s."""
    import psutil

    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.1)
    return False


# ---- a toy DVC pipeline through submitit's local executor ------------------------------------

TOY = """\
stages:
  make:
    matrix:
      n: [1, 2, 3]
    cmd: python -c "import time; time.sleep(1); open('out/${item.n}.txt', 'w').write('${item.n}')"
    outs:
      - out/${item.n}.txt
  broken:
    cmd: python broken.py ${fail}
    deps:
      - broken.py
    params:
      - fail
    outs:
      - broken.txt
  logged:
    cmd: python logged.py
    deps:
      - logged.py
      - out/1.txt
    outs:
      - logged.txt
  total:
    cmd: cat out/1.txt out/2.txt out/3.txt > total.txt
    deps:
      - out/1.txt
      - out/2.txt
      - out/3.txt
    outs:
      - total.txt
  after_broken:
    cmd: cp broken.txt copy.txt
    deps:
      - broken.txt
    outs:
      - copy.txt
"""
SCRIPTS = {
    "broken.py": "import sys\nif int(sys.argv[1]):\n    sys.exit(print('bad option', file=sys.stderr) or int(sys.argv[1]))\n"
                 "with open('broken.txt', 'a') as f:  # appends: a stale file left there would show\n    f.write('ok')\n",
    "logged.py": "import os\nfrom tae.tracking import stage_run\nwith stage_run('logged'):\n"
                 "    open('logged.txt', 'w').write(os.environ['DVC_STAGE'])\n",
}


def _env(tmp: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("MLFLOW_TRACKING_URI", "TAE_PARENT_RUN_ID",
                                                            "TAE_PIPELINE_RUN", "DVC_ROOT", "DVC_STAGE")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["DVC_NO_ANALYTICS"] = "1"
    return env


def toy_pipeline(folder: Path, fail: int) -> Path:
    folder.mkdir(parents=True)
    (folder / "out").mkdir()
    (folder / "dvc.yaml").write_text(TOY)
    (folder / "params.yaml").write_text(f"fail: {fail}\n")
    for name, text in SCRIPTS.items():
        (folder / name).write_text(text)
    env = _env(folder)
    for args in (["git", "init", "-q"], ["dvc", "init", "-q"]):
        subprocess.run(args, cwd=folder, env=env, check=True)
    return folder


def tae_cluster(folder: Path, *extra: str) -> subprocess.CompletedProcess:
    args = [sys.executable, "-m", "tae.cli", "cluster", "cluster=local", "cluster.jobs=2", "cluster.poll_s=0.2",
            f"cluster.pipeline={folder}", *extra]
    return subprocess.run(args, cwd=ROOT, env=_env(folder), capture_output=True, text=True, timeout=600)


def test_toy_pipeline_runs_in_parallel_records_in_dvc_and_reports_the_failed_cell(tmp_path):
    repo = toy_pipeline(tmp_path / "toy", fail=2)
    first = tae_cluster(repo)
    said = first.stdout + first.stderr
    assert first.returncode == 1, said
    failed = [line for line in said.splitlines() if line.startswith("failed: ")]
    assert len(failed) == 1 and failed[0].startswith("failed: broken: `python broken.py 2` exited with status 2")
    logs = failed[0].split("; log ")[1].split()
    assert "bad option" in Path(logs[1]).read_text() and Path(logs[0]).is_file(), "the stdout and stderr paths"
    assert "not run: after_broken (upstream broken failed)" in said
    assert (repo / "total.txt").read_text() == "123" and (repo / "logged.txt").read_text() == "logged"
    starts = {c: said.index(f"submitted {c} ") for c in ("make@1", "make@2", "make@3", "total")}
    assert starts["total"] > max(starts[c] for c in ("make@1", "make@2", "make@3"))
    status = json.loads(subprocess.run(["dvc", "status", "--json"], cwd=repo, env=_env(repo), capture_output=True,
                                       text=True, check=True).stdout)
    assert set(status) == {"broken", "after_broken"}, "the cells that ended well are recorded"

    from tae.tracking import search_runs

    runs = search_runs(f"sqlite:///{repo}/mlflow.db")
    parent = [r for r in runs if r.data.tags.get("tae.kind") == "pipeline"]
    child = [r for r in runs if r.data.tags.get("dvc_stage") == "logged"]
    assert len(parent) == 1 and len(child) == 1 and child[0].data.tags["mlflow.parentRunId"] == parent[0].info.run_id

    (repo / "params.yaml").write_text("fail: 0\n")
    (repo / "broken.txt").write_text("left by hand\n")  # a stale output: removed before the cell runs
    second = tae_cluster(repo)
    assert second.returncode == 0, second.stdout + second.stderr
    submitted = sorted(line.split()[1] for line in second.stdout.splitlines() if line.startswith("submitted "))
    assert submitted == ["after_broken", "broken"]
    assert (repo / "broken.txt").read_text() == "ok" and (repo / "copy.txt").read_text() == "ok"
    third = tae_cluster(repo)
    assert third.returncode == 0 and "0 stale" in third.stdout and "submitted" not in third.stdout
    repro = subprocess.run(["dvc", "repro"], cwd=repo, env=_env(repo), capture_output=True, text=True, check=True)
    assert "Running stage" not in repro.stdout, repro.stdout
    parents = [r for r in search_runs(f"sqlite:///{repo}/mlflow.db") if r.data.tags.get("tae.kind") == "pipeline"]
    assert len(parents) == 1, "a parent per run whose cells log (as with dvc repro): the later ones logged nothing"


def test_ctrl_c_cancels_the_running_cells_and_leaves_them_stale(tmp_path):
    repo = toy_pipeline(tmp_path / "toy", fail=0)
    (repo / "dvc.yaml").write_text(TOY.replace("time.sleep(1)", "time.sleep(300)"))
    args = [sys.executable, "-m", "tae.cli", "cluster", "cluster=local", "cluster.jobs=2", "cluster.poll_s=0.2",
            f"cluster.pipeline={repo}", "cluster.targets=[make]"]
    proc = subprocess.Popen(args, cwd=ROOT, env=_env(repo), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    while sum(line.startswith("submitted ") for line in lines) < 2:
        line = proc.stdout.readline()
        assert line, "".join(lines) + proc.stderr.read()
        lines.append(line)
    deadline = time.monotonic() + 120
    while len(_sleepers(repo)) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert len(_sleepers(repo)) == 2, "two cells at a time"
    start = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, out + err
    assert "interrupted: cancelled 2 local processes" in err and "none of them is queued or running" in err
    while _sleepers(repo) and time.monotonic() - start < 10:
        time.sleep(0.2)
    assert not _sleepers(repo), "the cells' commands are stopped within 10 s"
    status = subprocess.run(["dvc", "status", "--json"], cwd=repo, env=_env(repo), capture_output=True, text=True).stdout
    assert {"make@1", "make@2", "make@3"} <= set(json.loads(status))


def _sleepers(repo: Path) -> list[int]:
    """The pids of the toy cells' `python -c ... sleep(300)` commands (found by their command line)."""
    import psutil

    found = []
    for proc in psutil.process_iter(["pid", "cmdline", "cwd"]):
        try:
            cmdline = proc.info["cmdline"] or []
            if proc.info["cwd"] == str(repo) and cmdline[:1] and "python" in Path(cmdline[0]).name \
                    and any("time.sleep(300)" in part for part in cmdline) and proc.status() != psutil.STATUS_ZOMBIE:
                found.append(proc.info["pid"])
        except psutil.Error:
            continue
    return found


def test_a_second_tae_cluster_on_the_same_pipeline_is_refused(tmp_path):
    from tae.stages.cluster import one_run

    with one_run(tmp_path / "lock", tmp_path):
        code = ("import sys; from pathlib import Path; from tae.stages.cluster import one_run\n"
                "with one_run(Path(sys.argv[1]), Path(sys.argv[2])): pass")
        other = subprocess.run([sys.executable, "-c", code, str(tmp_path / "lock"), str(tmp_path)], capture_output=True,
                               text=True, env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
        assert other.returncode != 0 and "UserError: another `tae cluster` runs the pipeline" in other.stderr
        assert f"pid {os.getpid()}" in other.stderr
    with one_run(tmp_path / "lock", tmp_path):  # released when the first run ends
        pass
