"""Run a pipeline's stale cells in parallel as SLURM jobs or local processes, recorded in DVC."""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from tae.cluster import (
    EXECUTORS,
    Outcome,
    Resources,
    SubmititRunner,
    check_resource_table,
    resources_for,
    run_dag,
    stage_name,
)
from tae.errors import ConfigError, UserError
from tae.stages.command import stage_main

CONFIG_GROUPS = ("cluster",)
EXAMPLES = (
    "tae cluster  # the root pipeline's stale cells as SLURM jobs (conf/cluster/default.yaml: GPU kinds)",
    "tae cluster cluster=local cluster.jobs=2  # as local processes, two at a time",
    "tae cluster cluster=cpu cluster.pipeline=pipelines/table1 cluster.resources.default.partition=cpu",
    "tae cluster cluster.targets=[track_baseline,track]  # these stages' stale cells and their upstream",
)
SHARED_CHECK = "shared-check"


# ---- DVC's view of the pipeline (the `dvc` CLI; tae imports no DVC) -------------------------


def dvc(args: Sequence[str], folder: Path, check: bool = True) -> subprocess.CompletedProcess:
    """``dvc <args>`` in ``folder``; a failure is a one-line ``UserError`` with DVC's own message."""
    return dvc_all([args], folder, check)[0]


def dvc_all(calls: Sequence[Sequence[str]], folder: Path, check: bool = True) -> list[subprocess.CompletedProcess]:
    """Several ``dvc`` commands at once (each waits for DVC's repository lock, so their start-ups
    overlap and their locked parts take turns; a ``dvc`` the user runs meanwhile waits too)."""
    env = {**os.environ, "DVC_NO_ANALYTICS": "1"}
    procs = [(args, subprocess.Popen(["dvc", "--wait-for-lock", *args], cwd=folder, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)) for args in calls]
    done = []
    for args, proc in procs:
        out, err = proc.communicate()
        done.append(subprocess.CompletedProcess(proc.args, proc.returncode, out, err))
        if check and proc.returncode != 0:
            said = [line for line in (err + out).splitlines() if line.strip()]
            errors = [line for line in said if line.startswith("ERROR")] or said[-3:]
            raise UserError(f"`dvc {' '.join(args)}` in {folder} failed: {' '.join(errors)}")
    return done


_NODE = re.compile(r'^"(?P<a>[^"]+)"(?: -> "(?P<b>[^"]+)")?;$')


def parse_dag_dot(text: str) -> dict[str, set[str]]:
    """``dvc dag --dot``'s graph as cell -> the cells it depends on."""
    upstream: dict[str, set[str]] = {}
    for line in text.splitlines():
        match = _NODE.match(line.strip())
        if not match:
            continue
        upstream.setdefault(match["a"], set())
        if match["b"]:
            upstream.setdefault(match["b"], set()).add(match["a"])
    return upstream


_RUNNING = re.compile(r"^Running stage '(?P<cell>.+)':$")


def parse_dry_run(text: str) -> dict[str, list[str]]:
    """``dvc repro --dry --force``'s stages, in DVC's order, with the commands DVC would run."""
    commands: dict[str, list[str]] = {}
    cell = None
    for line in text.splitlines():
        match = _RUNNING.match(line)
        if match:
            cell = match["cell"]
            commands[cell] = []
        elif cell is not None and line.startswith("> "):
            commands[cell].append(line[2:])
        elif not line.strip():
            cell = None
    return commands


def status_outs(entries: Sequence[Any]) -> list[str]:
    """The outputs a ``dvc status --json`` entry lists as changed (missing, modified, not in cache)."""
    return [path for entry in entries if isinstance(entry, Mapping) for path in (entry.get("changed outs") or {})]


@dataclass
class Pipeline:
    """DVC's view of one pipeline folder: its cells, their order, commands and upstream cells."""

    folder: Path
    upstream: dict[str, set[str]]
    commands: dict[str, list[str]]
    status: dict[str, list[Any]] = field(default_factory=dict)

    @classmethod
    def read(cls, folder: Path) -> Pipeline:
        """The cells, their order and commands, and which are stale now."""
        dag, dry, status = dvc_all([["dag", "--dot"], ["repro", "--dry", "--force"], ["status", "--json"]], folder)
        upstream = parse_dag_dot(dag.stdout)
        commands = parse_dry_run(dry.stdout)
        # data sources (.dvc files) and frozen stages have no command: `dvc repro` runs none of them
        upstream = {c: {u for u in ups if u in commands} for c, ups in upstream.items() if c in commands}
        pipeline = cls(folder, upstream, commands)
        pipeline._read_status(status.stdout)
        return pipeline

    @property
    def order(self) -> list[str]:
        return list(self.commands)

    def stale(self, cells: Sequence[str]) -> dict[str, list[Any]]:
        """``dvc status --json`` of ``cells``: the stale ones with what changed."""
        return self._read_status(dvc(["status", "--json", *cells], self.folder).stdout)

    def _read_status(self, text: str) -> dict[str, list[Any]]:
        found = {c: v for c, v in (json.loads(text or "{}")).items() if c in self.commands}
        self.status.update(found)
        return found

    def locked_outs(self) -> dict[str, list[str]]:
        """Each cell's outputs as ``dvc.lock`` records them (cells that never ran have none there)."""
        lock = self.folder / "dvc.lock"
        if not lock.is_file():
            return {}
        stages = (OmegaConf.to_container(OmegaConf.load(lock)) or {}).get("stages") or {}
        return {cell: [o["path"] for o in spec.get("outs") or []] for cell, spec in stages.items()}

    def outs_of(self, cell: str, locked: Mapping[str, list[str]]) -> list[str]:
        """What ``dvc repro`` removes before it runs ``cell``: its recorded outputs and those DVC
        reports changed (together every output: an unchanged one is in the lock)."""
        return sorted(set(locked.get(cell, [])) | set(status_outs(self.status.get(cell, []))))

    def commit(self, cells: Sequence[str]) -> dict[str, str]:
        """``dvc commit --force`` the cells (one call; one per cell where that fails); the cells DVC refused, with why."""
        if not cells or dvc(["commit", "--force", *cells], self.folder, check=False).returncode == 0:
            return {}
        refused = {}
        for cell in cells:
            try:
                dvc(["commit", "--force", cell], self.folder)
            except UserError as err:
                refused[cell] = f"{cell}: ran, but {err}"
        return refused


def check_pipeline_folder(folder: Path) -> None:
    if not (folder / "dvc.yaml").is_file() or not (folder / ".dvc").is_dir():
        raise ConfigError(f"cluster.pipeline: {folder} is not a DVC pipeline folder (a dvc.yaml at the root of a DVC "
                          "project: the repository root or pipelines/<table>)")
    import yaml

    stages = (yaml.safe_load((folder / "dvc.yaml").read_text(encoding="utf-8")) or {}).get("stages") or {}
    for name, spec in stages.items():
        if "wdir" in spec:
            raise ConfigError(f"{folder / 'dvc.yaml'}: stage {name!r} sets wdir; `tae cluster` runs every stage in "
                              "the folder of its dvc.yaml (drop wdir, or run this pipeline with `dvc repro`)")
        for key in ("outs", "metrics", "plots"):
            for out in spec.get(key) or []:
                if isinstance(out, Mapping) and any(isinstance(v, Mapping) and v.get("persist") for v in out.values()):
                    raise ConfigError(f"{folder / 'dvc.yaml'}: stage {name!r} has a persist output; `tae cluster` "
                                      "removes every output before a cell runs, as `dvc repro` does for all others")


def select(upstream: Mapping[str, set[str]], targets: Sequence[str]) -> dict[str, set[str]]:
    """The cells of ``targets`` (a cell, or a stage: all its matrix cells) and everything upstream of them."""
    if not targets:
        return dict(upstream)
    chosen = {c for c in upstream if c in targets or stage_name(c) in targets}
    unknown = [t for t in targets if not any(c == t or stage_name(c) == t for c in upstream)]
    if unknown:
        raise ConfigError(f"cluster.targets: no stage or cell {unknown[0]!r} in the pipeline "
                          f"(stages: {', '.join(sorted({stage_name(c) for c in upstream}))})")
    todo = list(chosen)
    while todo:
        for up in upstream[todo.pop()]:
            if up not in chosen:
                chosen.add(up)
                todo.append(up)
    return {c: upstream[c] & chosen for c in upstream if c in chosen}


def remove_outputs(folder: Path, paths: Sequence[str]) -> None:
    """Remove a cell's outputs before it runs (DVC's cache keeps the committed versions: workspace
    files hard-linked to the cache are unlinked, never written through)."""
    for rel in paths:
        path = folder / rel
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists() or path.is_symlink():
            path.unlink()


def dvc_project_root(folder: Path) -> Path:
    """What DVC sets ``$DVC_ROOT`` to for a stage of ``folder`` (the DVC project it belongs to)."""
    return next(p for p in (folder, *folder.parents) if (p / ".dvc").is_dir())


# ---- MLflow ---------------------------------------------------------------------------------


class Tracking:
    """The MLflow side of one run: the key of the parent run its cells log under and, for cells
    on other nodes (which must not share one SQLite file), a tracking server on this machine.

    With the SQLite store the cells find or create the parent themselves by the key, under the
    database's lock, as the stages of ``dvc repro`` do. With a server or any other store there is
    no such lock, so the parent is created here before the first cell starts, and ended here.
    """

    def __init__(self, cfg: DictConfig, executor: str, folder: Path, log_dir: Path) -> None:
        import psutil

        from tae.tracking import invocation_key, tracking_uri

        self.uri = tracking_uri()
        mode = str(cfg.server).lower()
        if mode not in ("auto", "true", "false"):
            raise ConfigError(f"cluster.mlflow.server must be auto, true or false, got {cfg.server!r}")
        sqlite = self.uri.startswith("sqlite:")
        self.serve = sqlite and (mode == "true" or (mode == "auto" and executor == "slurm"))
        params = folder / "params.yaml"
        logged = OmegaConf.load(params).get("mlflow", {}).get("enabled", True) if params.is_file() else True
        self.create_parent = bool(logged) and (self.serve or not sqlite)
        self.host, self.port = str(cfg.host), int(cfg.port)
        self.key = invocation_key(f"{os.getpid()}@{psutil.Process().create_time()}")
        self.log = log_dir / "mlflow-server.log"
        self.opened = False
        self.parent: str | None = None
        self.server: subprocess.Popen | None = None
        self.server_uri: str | None = None

    def env(self) -> dict[str, str]:
        """The MLflow variables of every cell (a parent made here, and the server, start with the first cell)."""
        if not self.opened:
            self.opened = True
            if self.create_parent or self.serve:
                self._open()
        env = {"TAE_PIPELINE_RUN": self.key}
        if self.parent:
            env["TAE_PARENT_RUN_ID"] = self.parent
        if self.server_uri:
            env["MLFLOW_TRACKING_URI"] = self.server_uri
        return env

    def _open(self) -> None:
        from tae.tracking import ensure_experiment, pipeline_parent

        os.environ["TAE_PIPELINE_RUN"] = self.key
        ensure_experiment(uri=self.uri)  # the database, migrated once, before any cell or server opens it
        if self.create_parent:
            self.parent = pipeline_parent(uri=self.uri)
        if self.serve:
            self._start_server()

    def _start_server(self) -> None:
        import urllib.request

        port = self.port or _free_port(self.host)
        self.log.parent.mkdir(parents=True, exist_ok=True)
        with self.log.open("ab") as log:
            self.server = subprocess.Popen(
                [sys.executable, "-m", "mlflow", "server", "--backend-store-uri", self.uri, "--host", self.host,
                 "--port", str(port), "--workers", "1"], stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        uri = f"http://{self.host}:{port}"
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline:
            if self.server.poll() is not None:
                raise UserError(f"the MLflow server exited ({self.server.returncode}); its log: {self.log}")
            try:
                with urllib.request.urlopen(f"{uri}/health", timeout=2) as answer:
                    if answer.status == 200:
                        self.server_uri = uri
                        print(f"MLflow server for the cells: {uri} (store {self.uri}; log {self.log})")
                        return
            except OSError:
                time.sleep(0.5)
        self.close(None)
        raise UserError(f"the MLflow server did not answer at {uri} within 180 s; its log: {self.log}")

    def close(self, status: str | None) -> None:
        """Stop the server, and end a parent made here with ``status`` (FINISHED, FAILED, KILLED)."""
        if self.server is not None and self.server.poll() is None:
            os.killpg(self.server.pid, signal.SIGTERM)
            try:
                self.server.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(self.server.pid, signal.SIGKILL)
        self.server = self.server_uri = None
        if self.parent and status:
            from mlflow.tracking import MlflowClient

            MlflowClient(tracking_uri=self.uri).set_terminated(self.parent, status)


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


# ---- the command ----------------------------------------------------------------------------


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM (a batch system or `kill`) ends the run as Ctrl-C does: jobs cancelled."""
    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run(cfg: DictConfig) -> Outcome:
    """Run the stale cells of the DVC pipeline in ``cluster.pipeline`` through submitit and record
    each that ends well with ``dvc commit``; the others are reported with their log paths."""
    c = cfg.cluster
    executor = str(c.executor)
    if executor not in EXECUTORS:
        raise ConfigError(f"cluster.executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    table = OmegaConf.to_container(c.resources, resolve=True)
    check_resource_table(table)
    folder = Path(str(c.pipeline)).resolve()
    check_pipeline_folder(folder)
    os.chdir(folder)  # as `dvc repro` in that folder: MLflow's root and the cells' key are found from here
    log_dir = folder / Path(str(c.folder)).parent
    log_dir.mkdir(parents=True, exist_ok=True)
    with one_run(log_dir / "tae-cluster.lock", folder):
        pipeline = Pipeline.read(folder)
        upstream = select(pipeline.upstream, list(c.targets or []))
        stale = set(pipeline.status) & set(upstream)
        print(f"tae cluster: {len(upstream)} cells in {folder}, {len(stale)} stale "
              f"({executor}{', ' + str(c.jobs) + ' at a time' if int(c.jobs) else ''})")
        if not stale:
            return Outcome(up_to_date=list(upstream))
        return _run_stale(c, executor, table, folder, pipeline, upstream, stale, log_dir)


@contextmanager
def one_run(path: Path, folder: Path) -> Iterator[None]:
    """Refuse a second ``tae cluster`` on the same pipeline while one runs (both would run its cells)."""
    import fcntl

    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            held = Path(path).read_text(encoding="utf-8").strip() or "another process"
            raise UserError(f"another `tae cluster` runs the pipeline in {folder} ({held}); wait for it, or stop it "
                            "with Ctrl-C") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}".encode())
        yield
    finally:
        os.close(fd)


def _run_stale(c: DictConfig, executor: str, table: dict, folder: Path, pipeline: Pipeline,
               upstream: dict[str, set[str]], stale: set[str], log_dir: Path) -> Outcome:
    shared = None
    if c.check_shared:
        token_file = log_dir / SHARED_CHECK
        token = f"{socket.gethostname()}-{secrets.token_hex(8)}"
        token_file.write_text(token + "\n", encoding="utf-8")
        shared = (str(token_file), token)
    locked = pipeline.locked_outs()
    tracking = Tracking(c.mlflow, executor, folder, log_dir)
    resources: dict[str, Resources] = {cell: resources_for(cell, table) for cell in upstream}
    root = str(dvc_project_root(folder))

    def job_args(cell: str) -> tuple:
        env = {"DVC_ROOT": root, "DVC_STAGE": cell, **tracking.env()}
        return cell, pipeline.commands[cell], str(folder), env, shared

    runner = SubmititRunner(folder / str(c.folder), executor, resources.__getitem__, job_args, list(c.setup or []))

    def start(cell: str) -> None:
        remove_outputs(folder, pipeline.outs_of(cell, locked))
        runner.start(cell)

    local_cap = (int(c.jobs) or os.cpu_count() or 1) if executor == "local" else int(c.submit_jobs)
    limits = {"local": local_cap, "slurm": int(c.jobs)}
    outcome = Outcome()
    interrupted = False
    try:
        with sigterm_as_interrupt():
            run_dag(upstream, stale, start=start, finished=runner.finished,
                    still_stale=lambda cells: set(pipeline.stale(cells)), record=pipeline.commit,
                    pool_of=runner.backend, limits=limits, order=pipeline.order, poll_s=float(c.poll_s),
                    outcome=outcome)
    except KeyboardInterrupt:
        interrupted = True
        cancelled = runner.cancel()
        left = runner.wait_gone(10.0)
        said = "; ".join(f"{len(ids)} {'SLURM jobs (scancel ' if kind == 'slurm' else 'local processes ('}{' '.join(ids)})"
                         for kind, ids in cancelled.items()) or "no job was running"
        queue = f"still listed after 10 s: {' '.join(left)}" if left else "none of them is queued or running"
        print(f"tae cluster: interrupted: cancelled {said}; {queue}; their cells stay stale", file=sys.stderr)
        if outcome.unrecorded:  # finished work is kept
            refused = pipeline.commit(outcome.unrecorded)
            print(f"tae cluster: recorded {len(outcome.unrecorded) - len(refused)} cells that had ended well",
                  file=sys.stderr)
        raise
    finally:
        tracking.close("KILLED" if interrupted else "FINISHED" if outcome.ok else "FAILED")
    summary = [f"{len(outcome.ran)} ran", f"{len(outcome.up_to_date)} up to date"]
    if outcome.failed:
        summary.append(f"{len(outcome.failed)} failed")
    if outcome.not_run:
        summary.append(f"{len(outcome.not_run)} not run (upstream failed)")
    print(f"tae cluster: {', '.join(summary)}")
    for cell, blocker in outcome.not_run.items():
        print(f"not run: {cell} (upstream {blocker} failed)")
    return outcome


def main(argv: list[str]) -> int:
    outcome: list[Outcome] = []
    status = stage_main(lambda cfg: outcome.append(run(cfg)), argv, "cluster")
    return status or (1 if outcome and not outcome[0].ok else 0)
