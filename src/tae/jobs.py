"""Run one function over many independent items (sequences) in processes, isolating failures.

Used by the ``enhance`` and ``track`` stages. Items run in a ``spawn`` process pool (no fork: torch and OpenMP thread pools do not survive a fork
safely). Each worker limits torch and OpenCV to ``threads`` threads (default :func:`worker_threads`:
the CPU share, 1 where torch already spins) and makes OpenMP wait passively, so
``n_jobs × threads`` does not oversubscribe the machine. An exception in one item is captured with its traceback
and the others go on; a worker that dies (killed, segfault) fails only the item that killed it
(see ``run_jobs``). ``isolate=False`` with ``n_jobs=1`` runs in this process instead.

Nothing is left behind when the run is stopped:

* a worker exits within a fraction of a second of its parent's death (``kill -9`` included): a
  watchdog thread waits on the parent's end of the spawn pipe;
* Ctrl-C cancels the queued items and stops the running workers (SIGTERM, then SIGKILL after
  ``STOP_SECONDS``); workers ignore SIGINT themselves, so the parent alone decides; items already
  finished stay finished, and a rerun resumes;
* :func:`output_lock` refuses a second run on the same output folder while the first one (or a
  dying worker of it) is alive, and removes the temp files a killed run left there.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from tqdm import tqdm

from tae.atomic import remove_stale_temps
from tae.data import write_lines_atomic
from tae.errors import UserError, debug_mode, user_message

STOP_SECONDS = 4.0
"""How long stopped workers get to remove their temp files and exit before they are killed."""

LOCK_NAME = ".tae.lock"


WAIT_POLICY = "PASSIVE"
"""``OMP_WAIT_POLICY`` of the workers (unless the user's environment sets one): an OpenMP thread
that waits for work sleeps instead of spinning. libgomp (torch's OpenMP) otherwise spins for a
while at every barrier; on a machine whose cores other processes also want, the spinning thread
takes the core from the very thread it waits for, and TAE, with dozens of element-wise ops per
forward pass, meets a barrier after each (``docs/reference/runtimes.md``)."""


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one, else the CPU count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


_STARTING_ENVIRONMENT = Path("/proc/self/environ")  # as the process was started (putenv does not change it)


def passive_waiting() -> bool:
    """True when torch's OpenMP pool in this process waits passively: torch is not loaded yet (so
    :func:`limit_threads` sets ``OMP_WAIT_POLICY`` before it is), or this process was started with
    ``OMP_WAIT_POLICY=PASSIVE`` (libgomp reads the variable once, when torch loads it)."""
    if "torch" not in sys.modules:
        return True
    try:
        started_with = _STARTING_ENVIRONMENT.read_bytes().split(b"\0")
    except OSError:
        return os.environ.get("OMP_WAIT_POLICY", "").upper() == WAIT_POLICY
    return f"OMP_WAIT_POLICY={WAIT_POLICY}".encode() in (v.upper() for v in started_with)


def worker_threads(n_jobs: int, requested: int | None = None, in_process: bool = False) -> int:
    """Intra-op threads for each of ``n_jobs`` workers: ``requested`` when given, else the workers'
    share of the CPUs (:func:`usable_cpus` // ``n_jobs``, at least 1), waiting passively.

    Passive waiting removes the collapse of spinning threads: beside a busy process on 2 cores,
    2 passive threads took TAE's 256² crop in 0.4-0.75x the time of 1 thread at load 8-13, spinning
    ones in 3-10x (``benchmarks/tae_speed.py``). It does not always beat 1 thread: at 256² on an idle
    machine, and beside one busy loop at load ~2, 2 passive threads took 1.3-1.5x the time of 1
    (short layers pay a sleeping thread's wake-up; ``docs/measurements/tae-speed.md``). So the share drops to 1
    where the waiting cannot be passive: work run in this process (``in_process``) after torch was
    loaded with spinning waits (:func:`passive_waiting`). ``n_jobs`` workers never hold more
    threads than there are CPUs. Within that share the stages let the enhancer run each input
    size on 1 thread where that is measured faster (``EnhancerRuntime(tune_threads=True)``).
    """
    if requested:
        return int(requested)
    if in_process and not passive_waiting():
        return 1
    return max(1, usable_cpus() // max(1, n_jobs))


def limit_threads(threads: int) -> None:
    """Limit torch's (now, or when it is first imported here) and OpenCV's thread pools, and make
    OpenMP threads wait passively (:data:`WAIT_POLICY`) unless the environment says otherwise."""
    import cv2

    for variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[variable] = str(threads)  # read by torch at import: workers import it lazily
    os.environ.setdefault("OMP_WAIT_POLICY", WAIT_POLICY)  # read by libgomp when torch loads it
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)
    cv2.setNumThreads(threads)


class OutputLocked(UserError, RuntimeError):
    """Another live run holds the output folder."""


class _Terminated(BaseException):
    """Raised in a worker by SIGTERM while it runs an item, so temp-file cleanup runs on the way out."""


_busy = False  # a worker is inside an item (SIGTERM unwinds it) rather than waiting for one (exits at once)


def _on_sigterm(signum: int, frame: Any) -> None:
    if _busy:
        raise _Terminated
    os._exit(128 + signum)


def _watch_parent(parent_pid: int) -> None:
    """Stop this worker when its parent dies: SIGTERM to unwind, then a hard exit."""
    parent = multiprocessing.parent_process()
    sentinel = parent.sentinel if parent is not None else None
    while True:
        if sentinel is not None:
            multiprocessing.connection.wait([sentinel], timeout=0.5)
        else:
            time.sleep(0.25)
        if os.getppid() != parent_pid or (parent is not None and not parent.is_alive()):
            break
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(STOP_SECONDS / 2)  # the main thread may be inside native code that ignores the signal
    os._exit(1)


def _init_worker(threads: int, lock: Path | None) -> None:
    """Worker set-up: thread limits, SIGINT left to the parent, SIGTERM unwinds, a parent watchdog."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_sigterm)
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True, name="tae-parent-watchdog").start()
    if lock is not None:  # a rerun waits for this worker too, not only for its parent
        with lock.open("a", encoding="utf-8") as f:
            f.write(f"{os.getpid()}\n")
    limit_threads(threads)


def _alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie, which an init that does not reap may keep, counts as dead)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state not in ("Z", "X")


def _listed_pids(path: Path) -> list[int]:
    try:
        return [int(v) for v in path.read_text(encoding="utf-8").split() if v.isdigit()]
    except OSError:
        return []


@contextmanager
def output_lock(folder: Path, wait_s: float = 2 * STOP_SECONDS) -> Iterator[Path]:
    """Hold ``folder/.tae.lock`` (an ``flock`` with this process's PID, and its workers' PIDs) for a run.

    A second run is refused with :class:`OutputLocked` naming the holder's PID while the holder
    lives; workers of a killed run still exiting are waited for (``wait_s``). The temp files a
    killed run left are removed once the lock is held. The lock file is removed on release.
    """
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_NAME
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            os.close(fd)
            if err.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            holder = (_listed_pids(path) or ["?"])[0]
            raise OutputLocked(f"{folder} is in use by tae process {holder} (lock file {path}); wait for it to "
                               f"finish or stop it (kill {holder})") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino  # not unlinked by a releasing holder meanwhile
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        deadline = time.monotonic() + wait_s
        while (left := [p for p in _listed_pids(path) if p != os.getpid() and _alive(p)]) and time.monotonic() < deadline:
            time.sleep(0.1)
        if left:
            raise OutputLocked(f"{folder}: worker process(es) {', '.join(map(str, left))} of an earlier run still "
                               f"live (lock file {path}); stop them (kill {' '.join(map(str, left))})")
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        remove_stale_temps(folder)
        yield path
    finally:
        path.unlink(missing_ok=True)
        os.close(fd)


def inputs_fingerprint(frames: Any, **extra: Any) -> str:
    """A digest of what an item's outputs depend on: each frame's name, byte size and modification
    time (re-prepared or re-enhanced frames change it) and ``extra`` (boxes, settings). Recorded
    with the outputs, it makes a rerun redo an item whose inputs changed instead of keeping it."""
    digest = hashlib.sha256()
    for frame in frames:
        try:
            stat = os.stat(frame)
            digest.update(f"{frame}\0{stat.st_size}\0{stat.st_mtime_ns}\n".encode())
        except OSError:
            digest.update(f"{frame}\0missing\n".encode())
    digest.update(json.dumps(extra, sort_keys=True, default=str).encode())
    return digest.hexdigest()


@dataclass
class JobOutcome:
    """Results by item key; of the items that failed, the traceback, the one-line reason (the
    file and what is wrong with it, for an error a user can act on) and which failed by a bug."""

    results: dict[str, Any] = field(default_factory=dict)
    failures: dict[str, str] = field(default_factory=dict)
    reasons: dict[str, str] = field(default_factory=dict)
    bugs: set[str] = field(default_factory=set)


@dataclass(frozen=True)
class Failure:
    """Why an item failed: its traceback, one line for the summary, and whether it is a bug."""

    traceback: str
    reason: str
    bug: bool = False


def failure_of(err: BaseException) -> Failure:
    """The :class:`Failure` of an exception raised by an item (``tae.errors.user_message`` tells
    the errors a user can act on from bugs, whose reason points at the traceback)."""
    told = user_message(err)
    if told is not None:
        return Failure(traceback.format_exc(), told[0])
    return Failure(traceback.format_exc(), f"{type(err).__name__}: {err} (a bug in tae; its traceback is in "
                   "failures.log)", bug=True)


def _call(fn: Callable[[Any], Any], arg: Any) -> tuple[Any, Failure | None]:
    global _busy
    _busy = True
    try:
        return fn(arg), None
    except Exception as err:  # one item's crash must not stop the others; the traceback is kept
        return None, failure_of(err)
    except _Terminated:  # the item's own cleanup has run on the way here
        os._exit(128 + signal.SIGTERM)
    finally:
        _busy = False


_DIED = Failure("worker process died while running this item (killed, out of memory, or a crash in native "
                "code such as a segfault); the items around it were rerun one at a time to single it out\n",
                "its worker process died (killed, out of memory, or a crash in native code such as a segfault)")


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while workers are spawned: they inherit the ignored state from birth."""
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: signals are not ours to change
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def stop_workers(pool: ProcessPoolExecutor, grace_s: float = STOP_SECONDS) -> None:
    """Cancel the queued items and stop the running workers: SIGTERM, then SIGKILL after ``grace_s``."""
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + grace_s
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            process.kill()
            process.join(1.0)


def _pool_round(fn: Callable[[Any], Any], keys: list[str], items: Mapping[str, Any], workers: int, threads: int,
                record: Callable[[str, Any, Failure | None], None], lock: Path | None) -> list[str]:
    """Run ``keys`` in a fresh pool; returns, in submission order, the keys lost to a dead worker."""
    lost: list[str] = []
    pool = ProcessPoolExecutor(max_workers=min(workers, len(keys)), mp_context=get_context("spawn"),
                               initializer=_init_worker, initargs=(threads, lock))
    try:
        with _sigint_ignored():
            futures = {pool.submit(_call, fn, items[key]): key for key in keys}
        for future in as_completed(futures):
            try:
                record(futures[future], *future.result())
            except BrokenProcessPool:
                lost.append(futures[future])
    except BaseException:  # Ctrl-C (KeyboardInterrupt) or a failing record: no worker outlives the run
        stop_workers(pool)
        raise
    pool.shutdown(wait=True)
    order = {key: i for i, key in enumerate(keys)}
    return sorted(lost, key=order.__getitem__)


def run_jobs(
    fn: Callable[[Any], Any],
    items: Mapping[str, Any],
    n_jobs: int = 1,
    threads: int | None = None,
    desc: str = "jobs",
    frames_of: Callable[[Any], int] = lambda result: 0,
    isolate: bool = True,
    lock: Path | None = None,
) -> JobOutcome:
    """``fn(item)`` for every item (``fn`` and items must pickle when run in processes).

    With ``isolate`` (or ``n_jobs > 1``) items run in worker processes, so even a native crash
    (OpenCV's legacy Boosting segfaults on some small targets) fails only its own item: after a
    worker dies, the items it took down are rerun one at a time until the one that kills its
    worker is found, and the rest go back to ``n_jobs`` workers. ``isolate=False`` with
    ``n_jobs=1`` runs in this process. The progress bar counts items and shows frames/s from
    ``frames_of(result)``. ``lock`` (the :func:`output_lock` file held by the caller) gets the
    workers' PIDs, so a rerun also waits for workers of a killed run.
    """
    outcome = JobOutcome()
    if not items:
        return outcome
    threads = worker_threads(n_jobs, threads, in_process=n_jobs <= 1 and not isolate)
    bar = tqdm(total=len(items), desc=desc, unit="seq", dynamic_ncols=True)
    start, frames = time.perf_counter(), 0

    def record(key: str, result: Any, failure: Failure | None) -> None:
        nonlocal frames
        if failure is None:
            outcome.results[key] = result
            frames += frames_of(result)
        else:
            outcome.failures[key] = failure.traceback
            outcome.reasons[key] = failure.reason
            if failure.bug:
                outcome.bugs.add(key)
        bar.update(1)
        bar.set_postfix(frames_per_s=f"{frames / max(time.perf_counter() - start, 1e-9):.1f}", failed=len(outcome.failures))

    try:
        if n_jobs <= 1 and not isolate:
            limit_threads(threads)
            for key, arg in items.items():
                record(key, *_call(fn, arg))
            return outcome
        queue, workers = list(items), max(1, n_jobs)
        while queue:
            lost = _pool_round(fn, queue, items, workers, threads, record, lock)
            if lost and workers == 1:  # one worker runs in order: the first lost item killed it
                record(lost[0], None, _DIED)
                lost, workers = lost[1:], max(1, n_jobs)
            elif lost:
                workers = 1
            queue = lost
        return outcome
    finally:
        bar.close()


def write_failure_log(path: Path, outcome: JobOutcome) -> bool:
    """Tracebacks of this run's failed items, or no file at all when none failed.

    When the log cannot be written (a full disk, a read-only folder) one line says so; each
    failure's one-line reason is then the caller's to print, and only the tracebacks of bugs go to
    stderr (all of them with ``TAE_DEBUG=1``), so no bug is lost. Returns whether the file holds them."""
    try:
        if not outcome.failures:
            path.unlink(missing_ok=True)
            return True
        stamp = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        lines = [f"# {len(outcome.failures)} failed ({stamp})"]
        for name, trace in sorted(outcome.failures.items()):
            lines += [f"== {name}", trace.rstrip()]
        write_lines_atomic(path, lines)
        return True
    except OSError as err:
        debug = debug_mode()
        shown = sorted(name for name in outcome.failures if debug or name in outcome.bugs)
        print(f"tae: cannot write {path} ({err.strerror or err})" + ("; the tracebacks follow" if shown else
              "; TAE_DEBUG=1 prints the tracebacks"), file=sys.stderr)
        for name in shown:
            print(f"== {name}\n{outcome.failures[name].rstrip()}", file=sys.stderr)
        return False
