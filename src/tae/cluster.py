"""Run the cells of a pipeline DAG as jobs, in dependency order, several at a time.

Plain Python over an abstract graph: ``tae cluster`` (:mod:`tae.stages.cluster`) gives it DVC's
view of the pipeline (which cells are stale, their order, their commands) and records each cell
that ends well with ``dvc commit``. Here:

* :func:`resources_for`: the resources of a cell from its stage kind (the first kind whose
  ``match`` globs take the stage's name, else ``default``);
* :func:`run_dag`: the schedule: a cell starts once every upstream cell ended well, if it is
  stale (or, after an upstream cell reran, still stale when asked again, as ``dvc repro`` asks
  each stage when its turn comes); a failed cell blocks its downstream cells only;
* :class:`SubmititRunner`: cells as submitit jobs, on SLURM or as local processes;
* :func:`run_cell`: what a job runs on its node: the shared-storage check, then the cell's commands.
"""

from __future__ import annotations

import fnmatch
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tae.errors import ConfigError, UserError

WHERE = ("cluster", "submit")
"""Where a kind's cells run: as jobs of the executor, or as local processes on the submitting node."""
DEFAULT_KIND = "default"
STOP_SECONDS = 3.0
"""How long a stopped cell's commands get between SIGTERM and SIGKILL."""


# ---- resources ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Resources:
    """What one cell asks for."""

    kind: str
    where: str = "cluster"
    gpus: int = 0
    cpus: int = 1
    mem_gb: float = 4.0
    time_min: int = 60
    partition: str | None = None
    slurm: Mapping[str, Any] = field(default_factory=dict)  # further sbatch options: account, qos, constraint, ...

    def describe(self) -> str:
        gpus = f"{self.gpus} GPU{'s' if self.gpus != 1 else ''}, " if self.gpus else ""
        where = f" on {self.partition}" if self.partition else ""
        return f"{self.kind}: {gpus}{self.cpus} CPU{'s' if self.cpus != 1 else ''}, {self.mem_gb:g} GB, {self.time_min} min{where}"


RESOURCE_KEYS = ("match", "where", "gpus", "cpus", "mem_gb", "time_min", "partition", "slurm")


def stage_name(cell: str) -> str:
    """The stage a cell belongs to: ``track@synth-kcf-tae`` -> ``track`` (``dvc.yaml:`` prefixes dropped)."""
    return cell.rsplit(":", 1)[-1].split("@", 1)[0]


def stage_kind(cell: str, table: Mapping[str, Mapping[str, Any]]) -> str:
    """The first kind of ``table`` whose ``match`` globs take the cell's stage name, else ``default``."""
    name = stage_name(cell)
    for kind, spec in table.items():
        if kind != DEFAULT_KIND and any(fnmatch.fnmatchcase(name, str(p)) for p in spec.get("match") or ()):
            return kind
    return DEFAULT_KIND


def check_resource_table(table: Mapping[str, Mapping[str, Any]], where: str = "cluster.resources") -> None:
    """A one-line ``ConfigError`` for an unknown key, a bad ``where`` or a missing ``default`` kind."""
    if DEFAULT_KIND not in table:
        raise ConfigError(f"{where} needs a `{DEFAULT_KIND}` kind (the resources of stages no kind matches)")
    for kind, spec in table.items():
        unknown = sorted(set(spec) - set(RESOURCE_KEYS))
        if unknown:
            raise ConfigError(f"{where}.{kind}: unknown key {unknown[0]!r} (expected one of {', '.join(RESOURCE_KEYS)})")
        if spec.get("where", "cluster") not in WHERE:
            raise ConfigError(f"{where}.{kind}.where must be one of {', '.join(WHERE)}, got {spec.get('where')!r}")
        for key in ("gpus", "cpus", "time_min"):
            if key in spec and (not isinstance(spec[key], int) or spec[key] < (1 if key != "gpus" else 0)):
                raise ConfigError(f"{where}.{kind}.{key} must be a whole number >= {1 if key != 'gpus' else 0}, got {spec[key]!r}")


def resources_for(cell: str, table: Mapping[str, Mapping[str, Any]]) -> Resources:
    """The resources of ``cell`` from its kind's row of ``table`` (the kind's unset keys: ``default``'s)."""
    kind = stage_kind(cell, table)
    merged = {**table[DEFAULT_KIND], **table[kind]}
    merged.pop("match", None)
    return Resources(kind=kind, **{k: v for k, v in merged.items() if v is not None or k == "partition"})


# ---- the schedule -------------------------------------------------------------------------


RECORD_EVERY_S = 120.0
"""The longest a cell that ended well waits to be recorded while other cells still run."""


@dataclass
class Outcome:
    """How each cell of one run ended (filled in as the run goes)."""

    ran: list[str] = field(default_factory=list)
    up_to_date: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  # cell -> one line: why, and where its logs are
    not_run: dict[str, str] = field(default_factory=dict)  # cell -> the failed upstream cell that blocked it
    unrecorded: list[str] = field(default_factory=list)  # ended well, not recorded yet

    @property
    def ok(self) -> bool:
        return not self.failed and not self.not_run


def run_dag(
    upstream: Mapping[str, Collection[str]],
    stale: Collection[str],
    *,
    start: Callable[[str], None],
    finished: Callable[[], list[tuple[str, str | None]]],
    still_stale: Callable[[list[str]], Collection[str]],
    record: Callable[[list[str]], Mapping[str, str]],
    pool_of: Callable[[str], str] = lambda cell: "cluster",
    limits: Mapping[str, int] | None = None,
    order: Sequence[str] | None = None,
    poll_s: float = 1.0,
    record_every_s: float = RECORD_EVERY_S,
    outcome: Outcome | None = None,
    say: Callable[[str], None] = print,
) -> Outcome:
    """Run the stale cells of the DAG ``upstream`` (cell -> the cells it depends on).

    ``start(cell)`` submits a cell (an exception fails it with its message); ``finished()`` returns
    the cells that ended since the last call, with ``None`` or a failure line; ``still_stale(cells)``
    says which of the cells are stale now (asked only for cells that were not stale at first and
    have an upstream cell that reran); ``record(cells)`` records cells that ended well and returns
    those it could not record, with why. Cells are recorded in batches: before a cell that depends
    on them starts, when nothing runs any more, and at least every ``record_every_s``.
    ``limits`` caps the running cells of each pool (0: no cap); ``order`` breaks ties (DVC's order
    of the stages); ``outcome`` is filled in as cells end (the caller sees it after an interrupt).
    """
    order = [c for c in (order or ()) if c in upstream] + sorted(set(upstream) - set(order or ()))
    rank = {c: i for i, c in enumerate(order)}
    stale = set(stale)
    state = {c: "waiting" for c in order}
    outcome = outcome if outcome is not None else Outcome()
    running: set[str] = set()
    queued: list[str] = []
    limits = dict(limits or {})
    recorded_at = time.monotonic()

    def settle() -> None:
        """Move waiting cells whose upstream cells have all ended: to the queue, up to date, or blocked."""
        changed = True
        while changed:
            changed = False
            to_check = []
            for cell in order:
                if state[cell] != "waiting":
                    continue
                ups = [state[u] for u in upstream[cell] if u in state]
                blocked = sorted((u for u in upstream[cell] if state.get(u) in ("failed", "blocked")), key=rank.get)
                if blocked:
                    state[cell] = "blocked"
                    outcome.not_run[cell] = outcome.not_run.get(blocked[0], blocked[0])
                    changed = True
                elif all(s in ("ran", "up_to_date") for s in ups):
                    if cell in stale:
                        state[cell] = "queued"
                        queued.append(cell)
                        changed = True
                    elif "ran" in ups:
                        to_check.append(cell)
                    else:
                        state[cell] = "up_to_date"
                        outcome.up_to_date.append(cell)
                        changed = True
            if to_check:
                now_stale = set(still_stale(to_check))
                for cell in to_check:
                    if cell in now_stale:
                        state[cell] = "queued"
                        queued.append(cell)
                    else:
                        state[cell] = "up_to_date"
                        outcome.up_to_date.append(cell)
                changed = True

    def waits_for_record() -> bool:
        """A waiting cell would be ready if the cells that ended well were recorded."""
        return any(state[c] == "waiting" and all(state[u] in ("ran", "up_to_date", "ended") for u in upstream[c])
                   and any(state[u] == "ended" for u in upstream[c]) for c in order)

    def flush() -> None:
        nonlocal recorded_at
        cells, outcome.unrecorded[:] = list(outcome.unrecorded), []
        refused = dict(record(cells))
        recorded_at = time.monotonic()
        for cell in cells:
            if cell in refused:
                fail(cell, refused[cell])
            else:
                state[cell] = "ran"
                outcome.ran.append(cell)

    def fail(cell: str, why: str) -> None:
        state[cell] = "failed"
        outcome.failed[cell] = why
        say(f"failed: {why}")

    def launch() -> None:
        queued.sort(key=rank.get)
        for cell in list(queued):
            pool = pool_of(cell)
            cap = limits.get(pool, 0)
            if cap and sum(1 for c in running if pool_of(c) == pool) >= cap:
                continue
            queued.remove(cell)
            try:
                start(cell)
            except (UserError, OSError, RuntimeError, ValueError) as err:
                fail(cell, f"{cell}: could not be submitted: {last_line(err)}")
                continue
            state[cell] = "running"
            running.add(cell)

    while True:
        settle()
        launch()
        if outcome.unrecorded and (not running or waits_for_record()
                                   or time.monotonic() - recorded_at >= record_every_s):
            flush()
            continue
        if not running:
            if queued:  # nothing runs and nothing can start: a pool without slots
                raise RuntimeError(f"cells {queued} cannot start (limits {limits})")
            return outcome
        ended = finished()
        if not ended:
            time.sleep(poll_s)
            continue
        for cell, why in ended:
            running.discard(cell)
            if why is None:
                state[cell] = "ended"
                outcome.unrecorded.append(cell)
            else:
                fail(cell, why)


# ---- submitit -----------------------------------------------------------------------------


EXECUTORS = ("slurm", "local")
NEVER_STARTS = frozenset({"PartitionConfig", "PartitionNodeLimit", "PartitionTimeLimit", "BadConstraints",
                          "InvalidAccount", "InvalidQOS"})
"""``squeue`` reasons of a pending job that no wait resolves (it asks for more than the partition has)."""
PENDING_CHECK_S = 15.0


class SubmititRunner:
    """Cells as submitit jobs: ``executor`` ``slurm`` (``sbatch``) or ``local`` (processes); cells
    whose kind runs on the submitting node (``where: submit``) always as local processes.

    ``job_args(cell)`` gives the arguments of :func:`run_cell` for a cell; ``resources(cell)``
    its resources; ``setup`` lines run before each SLURM job (``module load``, activating the venv).
    """

    def __init__(self, folder: str | Path, executor: str, resources: Callable[[str], Resources],
                 job_args: Callable[[str], tuple], setup: Sequence[str] = (), say: Callable[[str], None] = print) -> None:
        import submitit

        if executor not in EXECUTORS:
            raise ConfigError(f"cluster.executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
        self.folder = Path(folder)
        self.executor = executor
        self.resources = resources
        self.job_args = job_args
        self.say = say
        self._executors = {"local": submitit.AutoExecutor(folder=self.folder, cluster="local")}
        if executor == "slurm":
            check_slurm()
            self._executors["slurm"] = submitit.AutoExecutor(folder=self.folder, cluster="slurm")
        self.setup = list(setup)
        self.jobs: dict[str, Any] = {}
        self.started: dict[str, float] = {}
        self._pending_checked = time.monotonic()

    def backend(self, cell: str) -> str:
        return "local" if self.executor == "local" or self.resources(cell).where == "submit" else "slurm"

    def start(self, cell: str) -> None:
        res = self.resources(cell)
        backend = self.backend(cell)
        executor = self._executors[backend]
        # A local process sees the machine's first `gpus` GPUs (CUDA_VISIBLE_DEVICES), none for 0.
        params: dict[str, Any] = {"name": cell, "timeout_min": res.time_min, "tasks_per_node": 1, "nodes": 1,
                                  "gpus_per_node": res.gpus}
        if backend == "slurm":
            params.update(cpus_per_task=res.cpus, mem_gb=res.mem_gb, slurm_setup=self.setup,
                          slurm_additional_parameters=dict(res.slurm))
            if res.partition:
                params["slurm_partition"] = res.partition
            if not res.gpus:
                del params["gpus_per_node"]
        executor.update_parameters(**params)
        job = executor.submit(run_cell, *self.job_args(cell))
        self.jobs[cell] = job
        self.started[cell] = time.monotonic()
        asked = f"SLURM job {job.job_id}; {res.describe()}" if backend == "slurm" else f"local process {job.job_id}; {res.kind}"
        self.say(f"submitted {cell} ({asked})")

    def finished(self) -> list[tuple[str, str | None]]:
        """The cells whose jobs ended since the last call, with ``None`` or a failure line; a SLURM
        job that can never start (:data:`NEVER_STARTS`) is cancelled and fails its cell."""
        ended = self._never_starting()
        for cell, job in list(self.jobs.items()):
            if not job.done():
                continue
            del self.jobs[cell]
            seconds = time.monotonic() - self.started.pop(cell)
            why = _failure(cell, job)
            if why is None:
                self.say(f"finished {cell} in {seconds:.0f} s")
            ended.append((cell, why))
        return ended

    def _never_starting(self) -> list[tuple[str, str]]:
        if time.monotonic() - self._pending_checked < PENDING_CHECK_S:
            return []
        self._pending_checked = time.monotonic()
        ids = {job.job_id: cell for cell, job in self.jobs.items() if self.backend(cell) == "slurm"}
        if not ids:
            return []
        out = subprocess.run(["squeue", "-h", "-o", "%i %t %r", "-j", ",".join(ids)], capture_output=True, text=True)
        ended = []
        for line in out.stdout.splitlines() if out.returncode == 0 else []:
            job_id, state, reason = (line.split(None, 2) + ["", ""])[:3]
            if state == "PD" and reason.strip() in NEVER_STARTS and job_id in ids:
                cell = ids[job_id]
                subprocess.run(["scancel", job_id], check=False)
                del self.jobs[cell], self.started[cell]
                ended.append((cell, f"{cell}: SLURM cannot start job {job_id} ({reason.strip()}: "
                                    f"{self.resources(cell).describe()} is more than the partition allows); scancelled"))
        return ended

    def cancel(self) -> dict[str, list[str]]:
        """Cancel every running job (``scancel`` for SLURM jobs); the job ids by backend."""
        cancelled: dict[str, list[str]] = {}
        slurm = [job.job_id for cell, job in self.jobs.items() if self.backend(cell) == "slurm"]
        if slurm:
            subprocess.run(["scancel", *slurm], check=False)
            cancelled["slurm"] = slurm
        for cell, job in self.jobs.items():
            if self.backend(cell) == "local":
                job.cancel(check=False)
                cancelled.setdefault("local", []).append(job.job_id)
        return cancelled

    def wait_gone(self, timeout: float = 10.0) -> list[str]:
        """Wait until no job of this run is queued or running (``squeue``); the ids still there."""
        deadline = time.monotonic() + timeout
        while True:
            left = [job.job_id for cell, job in self.jobs.items()
                    if self.backend(cell) == "local" and job.state == "RUNNING"]
            slurm = [job.job_id for cell, job in self.jobs.items() if self.backend(cell) == "slurm"]
            if slurm:
                out = subprocess.run(["squeue", "-h", "-o", "%i", "-j", ",".join(slurm)], capture_output=True, text=True)
                left += out.stdout.split() if out.returncode == 0 else []
            if not left or time.monotonic() >= deadline:
                return left
            time.sleep(0.25)


def check_slurm() -> None:
    """A one-line ``UserError`` unless this machine has a SLURM client whose controller answers
    (``sinfo``), checked once before any cell is submitted."""
    import shutil

    if shutil.which("sbatch") is None:
        raise UserError("cluster.executor=slurm: no `sbatch` on this machine; run on a SLURM login node, "
                        "or use cluster=local")
    try:
        done = subprocess.run(["sinfo", "-h", "-o", "%P"], capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        raise UserError("cluster.executor=slurm: `sinfo` did not answer within 120 s") from None
    if done.returncode != 0:
        raise UserError(f"cluster.executor=slurm: SLURM does not answer: {last_line(done.stderr or done.stdout)}")


def last_line(text: str) -> str:
    lines = [line.strip() for line in str(text).splitlines() if line.strip()]
    return lines[-1] if lines else ""


def _failure(cell: str, job: Any) -> str | None:
    """``None`` when the job ended well, else one line: why, and the job's stdout and stderr paths."""
    try:
        job.result()
        return None
    except Exception as err:  # submitit's FailedJobError / UncompletedJobError carry the job's trace or state
        lines = [line.strip() for line in str(err).splitlines() if line.strip()]
        reason = next((line.split(": ", 1)[1] for line in reversed(lines) if line.startswith("tae.cluster.CellFailed")), None)
        if reason is None:
            state = getattr(job, "state", "unknown")
            reason = f"job {job.job_id} ended {state}" + (f" ({lines[-1][:200]})" if lines else "")
        return f"{cell}: {reason}; log {job.paths.stdout} {job.paths.stderr}"


# ---- on the node --------------------------------------------------------------------------


class CellFailed(RuntimeError):
    """A cell's command failed, or the cell cannot run on this node (its message says which)."""


class _Stopped(BaseException):
    pass


def _raise_stopped(signum: int, frame: Any) -> None:
    raise _Stopped(signal.Signals(signum).name)


def shared_token_check(path: str | Path, token: str) -> None:
    """Fail unless ``path`` holds ``token``: the submitting node wrote it into the pipeline folder,
    so a node that does not see it does not share that folder (the outputs would be lost)."""
    path = Path(path)
    try:
        seen = path.read_text(encoding="utf-8").strip()
    except OSError:
        seen = None
    if seen != token:
        host = os.uname().nodename
        raise CellFailed(f"the pipeline folder is not on storage shared with {host}: {path} (written by the submitting "
                         f"node) {'is missing' if seen is None else 'holds another run'} there; put the repository "
                         "(outputs, DVC cache, submitit folder) on a filesystem every node mounts at the same path")


def run_cell(cell: str, commands: Sequence[str], cwd: str, env: Mapping[str, str],
             shared: tuple[str, str] | None = None) -> str:
    """Run a cell's ``commands`` one after another in ``cwd`` (as ``dvc repro`` runs a stage: its
    shell without profile, this job's environment plus ``env``), after the shared-storage check.

    A failing command raises :class:`CellFailed` (the job fails, and its log holds the command's
    output). SIGTERM (``scancel``) or SIGINT stops the running command's process group.
    """
    if shared is not None:
        shared_token_check(*shared)
    environ = {**os.environ, **env}
    shell = os.environ.get("SHELL") or "/bin/sh"
    flags = ["--noprofile", "--norc"] if Path(shell).name == "bash" else []
    previous = signal.signal(signal.SIGTERM, _raise_stopped)
    try:
        for command in commands:
            print(f"> {command}", flush=True)
            proc = subprocess.Popen([shell, *flags, "-c", command], cwd=cwd, env=environ, start_new_session=True)
            try:
                status = proc.wait()
            except BaseException:
                _stop_group(proc)
                raise
            if status != 0:
                raise CellFailed(f"`{command}` exited with status {status}")
    except _Stopped as stop:
        raise CellFailed(f"stopped by {stop}") from None
    finally:
        signal.signal(signal.SIGTERM, previous)
        sys.stdout.flush()
    return cell


def _stop_group(proc: subprocess.Popen) -> None:
    for sig, wait in ((signal.SIGTERM, STOP_SECONDS), (signal.SIGKILL, 1.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait)
            return
        except subprocess.TimeoutExpired:
            continue
