"""Run one function over many independent items (sequences) in processes, isolating failures.

Used by the ``enhance`` and ``track`` stages. Items run in a ``spawn`` process pool (no fork: torch and OpenMP thread pools do not survive a fork
safely). Each worker limits torch and OpenCV to ``threads`` threads so ``n_jobs × threads``
does not oversubscribe the machine. An exception in one item is captured with its traceback
and the others go on; a worker that dies (killed, segfault) fails only the item that killed it
(see ``run_jobs``). ``isolate=False`` with ``n_jobs=1`` runs in this process instead.
"""

from __future__ import annotations

import os
import sys
import time
import traceback
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from tqdm import tqdm

from tae.data import write_lines_atomic


def default_threads(n_jobs: int) -> int:
    """Threads per worker so that ``n_jobs`` workers fill, not exceed, the CPU count."""
    return max(1, (os.cpu_count() or 1) // max(1, n_jobs))


def limit_threads(threads: int) -> None:
    """Limit torch's (now, or when it is first imported here) and OpenCV's thread pools."""
    import cv2

    for variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[variable] = str(threads)  # read by torch at import: workers import it lazily
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)
    cv2.setNumThreads(threads)


@dataclass
class JobOutcome:
    """Results by item key, and the tracebacks of the items that failed."""

    results: dict[str, Any] = field(default_factory=dict)
    failures: dict[str, str] = field(default_factory=dict)


def _call(fn: Callable[[Any], Any], arg: Any) -> tuple[Any, str | None]:
    try:
        return fn(arg), None
    except Exception:  # one item's crash must not stop the others; the traceback is kept
        return None, traceback.format_exc()


_DIED = ("worker process died while running this item (killed, out of memory, or a crash in native "
         "code such as a segfault); the items around it were rerun one at a time to single it out\n")


def _pool_round(fn: Callable[[Any], Any], keys: list[str], items: Mapping[str, Any], workers: int, threads: int,
                record: Callable[[str, Any, str | None], None]) -> list[str]:
    """Run ``keys`` in a fresh pool; returns, in submission order, the keys lost to a dead worker."""
    lost: list[str] = []
    with ProcessPoolExecutor(max_workers=min(workers, len(keys)), mp_context=get_context("spawn"),
                             initializer=limit_threads, initargs=(threads,)) as pool:
        futures = {pool.submit(_call, fn, items[key]): key for key in keys}
        for future in as_completed(futures):
            try:
                record(futures[future], *future.result())
            except BrokenProcessPool:
                lost.append(futures[future])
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
) -> JobOutcome:
    """``fn(item)`` for every item (``fn`` and items must pickle when run in processes).

    With ``isolate`` (or ``n_jobs > 1``) items run in worker processes, so even a native crash
    (OpenCV's legacy Boosting segfaults on some small targets) fails only its own item: after a
    worker dies, the items it took down are rerun one at a time until the one that kills its
    worker is found, and the rest go back to ``n_jobs`` workers. ``isolate=False`` with
    ``n_jobs=1`` runs in this process. The progress bar counts items and shows frames/s from
    ``frames_of(result)``.
    """
    outcome = JobOutcome()
    if not items:
        return outcome
    threads = threads or default_threads(n_jobs)
    bar = tqdm(total=len(items), desc=desc, unit="seq", dynamic_ncols=True)
    start, frames = time.perf_counter(), 0

    def record(key: str, result: Any, error: str | None) -> None:
        nonlocal frames
        if error is None:
            outcome.results[key] = result
            frames += frames_of(result)
        else:
            outcome.failures[key] = error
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
            lost = _pool_round(fn, queue, items, workers, threads, record)
            if lost and workers == 1:  # one worker runs in order: the first lost item killed it
                record(lost[0], None, _DIED)
                lost, workers = lost[1:], max(1, n_jobs)
            elif lost:
                workers = 1
            queue = lost
        return outcome
    finally:
        bar.close()


def write_failure_log(path: Path, outcome: JobOutcome) -> None:
    """Tracebacks of this run's failed items, or no file at all when none failed."""
    if not outcome.failures:
        path.unlink(missing_ok=True)
        return
    stamp = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    lines = [f"# {len(outcome.failures)} failed ({stamp})"]
    for name, trace in sorted(outcome.failures.items()):
        lines += [f"== {name}", trace.rstrip()]
    write_lines_atomic(path, lines)
