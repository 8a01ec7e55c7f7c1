"""The per-worker thread rule of `tae.jobs` (serving `enhance` and the track runner) and passive waiting."""

from __future__ import annotations

import os
import sys

import pytest
import torch

from tae import jobs
from tae.jobs import limit_threads, passive_waiting, run_jobs, worker_threads


@pytest.mark.parametrize("cpus,n_jobs,threads", [(2, 1, 2), (2, 2, 1), (2, 3, 1), (16, 3, 5), (1, 1, 1), (4, 0, 4)])
def test_workers_share_the_cpus_and_never_exceed_them(monkeypatch, cpus, n_jobs, threads):
    monkeypatch.setattr(jobs, "usable_cpus", lambda: cpus)
    assert worker_threads(n_jobs) == threads
    assert max(1, n_jobs) * worker_threads(n_jobs) <= max(cpus, max(1, n_jobs))


def test_a_requested_count_wins_and_spinning_in_process_gets_one_thread(monkeypatch):
    monkeypatch.setattr(jobs, "usable_cpus", lambda: 8)
    assert worker_threads(2, requested=3) == 3 and worker_threads(1, requested=3, in_process=True) == 3
    monkeypatch.setattr(jobs, "passive_waiting", lambda: False)
    assert worker_threads(1, in_process=True) == 1 and worker_threads(1) == 8  # workers set it before torch loads
    monkeypatch.setattr(jobs, "passive_waiting", lambda: True)
    assert worker_threads(1, in_process=True) == 8


def test_passive_waiting_reads_the_environment_the_process_started_with(monkeypatch, tmp_path):
    started = tmp_path / "environ"
    monkeypatch.setattr(jobs, "_STARTING_ENVIRONMENT", started)
    started.write_bytes(b"HOME=/root\0OMP_WAIT_POLICY=passive\0")
    assert "torch" in sys.modules and passive_waiting()
    started.write_bytes(b"HOME=/root\0")
    monkeypatch.setenv("OMP_WAIT_POLICY", "PASSIVE")  # set after torch loaded: libgomp never saw it
    assert not passive_waiting()
    started.unlink()  # no /proc: the current environment is all there is
    assert passive_waiting()
    monkeypatch.setitem(sys.modules, "torch", None)
    monkeypatch.delitem(sys.modules, "torch")
    monkeypatch.delenv("OMP_WAIT_POLICY")
    assert passive_waiting()  # torch not loaded yet: limit_threads sets the policy before it is


def test_limit_threads_makes_openmp_wait_passively_unless_told_otherwise(monkeypatch):
    threads = torch.get_num_threads()
    try:
        monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
        limit_threads(1)
        assert os.environ["OMP_WAIT_POLICY"] == "PASSIVE" and os.environ["OMP_NUM_THREADS"] == "1"
        monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
        limit_threads(1)
        assert os.environ["OMP_WAIT_POLICY"] == "ACTIVE"
    finally:
        torch.set_num_threads(threads)


def _worker_view(_: object) -> tuple[str | None, int]:
    return os.environ.get("OMP_WAIT_POLICY"), torch.get_num_threads()


def test_workers_get_the_rule_and_passive_waiting(monkeypatch):
    """The worker's initializer sets both before this module (and torch with it) loads there."""
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    outcome = run_jobs(_worker_view, {"a": 0}, n_jobs=1)
    assert outcome.results["a"] == ("PASSIVE", worker_threads(1))
