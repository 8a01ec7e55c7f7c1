"""The OPE runner: one tracker over many sequences, resume-safe, parallel, failures isolated.

Per sequence, in ``out_dir`` (``results/<benchmark>/<tracker>/<enhancer>/``):

    <seq>.txt            one ``x,y,w,h`` line per frame (frame 1 = the init box), full float
                         repr; written last and atomically: its presence with the right line
                         count, made with the same settings from the same inputs, marks the
                         sequence finished (a rerun skips it unless ``force``; changed settings,
                         frames or init box redo it)
    <seq>_time.txt       per-frame seconds, tracker + enhancement (what FPS with the enhancer
                         is computed from); absent for replayed results without times
    timing/<seq>.json    the settings, the inputs' fingerprint (frame names, sizes and
                         modification times, init box), per-frame ``tracker_s``, ``enhance_s`` and the tracker's
                         ``ok`` flags, and its per-sequence report (conventions detected, ...)
    summary.json         FPS of the tracker alone and of tracker + enhancer, per sequence and
                         overall (frames / summed seconds, frame 1 included), for every
                         finished sequence
    failures.log         tracebacks of the sequences that failed in the last run (removed by a
                         clean run; printed to stderr when it cannot be written)
    .tae.lock            held while a run writes here (``tae.jobs.output_lock``): a second run
                         on the folder is refused while the first, or a worker of it, lives

Timing is wall-clock around ``init``/``update`` only (frame decoding excluded, as in got10k
and pysot). Online, the enhancer's share is measured inside the tracker's hooks; offline, it is
the per-frame time the ``enhance`` stage recorded.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tae.data import Sequence, write_json_atomic, write_lines_atomic
from tae.errors import DataFormatError, describe_os_error
from tae.jobs import inputs_fingerprint, output_lock, run_jobs, write_failure_log
from tae.trackers.base import Hook, Tracker

if TYPE_CHECKING:  # torch is imported only where an enhancer runs: OpenCV-only workers start fast
    from tae.enhancers.base import Enhancer
    from tae.enhancers.online import ChannelOrder
    from tae.enhancers.runtime import Runtime


@dataclass(frozen=True)
class TrackJob:
    """One sequence to track (picklable for worker processes).

    ``sequence`` holds the frames to feed: raw ones, or the enhanced PNGs in offline mode (then
    ``offline_enhance_s`` has the enhance stage's per-frame seconds). ``make_enhancer`` is set
    in online mode only.
    """

    sequence: Sequence
    out_dir: Path
    make_tracker: Callable[[], Tracker]
    make_enhancer: Callable[[], Enhancer] | None = None
    enhance_at: Hook = "frame"
    device: str = "cpu"
    channel_order: ChannelOrder = "rgb"
    offline_enhance_s: tuple[float, ...] | None = None
    mode: str = "none"
    search_region: dict[str, Any] | None = None
    """``SearchRegionEnhancer`` options (``crop_size``, ``context``, ``outside``) for ``enhance_at="search_region"``."""
    runtime: Runtime = "torch"
    """What runs the online enhancer's forward pass: ``torch`` | ``onnxruntime`` | ``auto`` (``tae.enhancers.runtime``)."""
    onnx_cache: Path | None = None
    """Where ``onnxruntime`` / ``auto`` keep their ONNX graphs."""
    settings: dict[str, Any] = field(default_factory=dict)
    """What produced the results (tracker and enhancer configs, mode, ...): recorded per sequence;
    a finished sequence made with other settings is redone, not silently kept."""
    tune_threads: bool = False
    """Each crop or frame size may run the enhancer on 1 thread where faster (``EnhancerRuntime``)."""


def format_box(box: np.ndarray) -> str:
    """``x,y,w,h`` with the full float repr (what pysot's ``test.py`` writes; every reader parses it)."""
    return ",".join(repr(float(v)) for v in box)


def result_file(out_dir: Path, name: str) -> Path:
    return out_dir / f"{name}.txt"


def timing_file(out_dir: Path, name: str) -> Path:
    return out_dir / "timing" / f"{name}.json"


def sequence_inputs(seq: Sequence) -> str:
    """The fingerprint of what a sequence's results depend on besides the settings: frames and init box."""
    return inputs_fingerprint(seq.frames, init_box=[float(v) for v in seq.gt[0]])


def is_finished(out_dir: Path, seq: Sequence, settings: dict[str, Any] | None = None) -> bool:
    """True when ``<seq>.txt`` has one line per frame (and, given ``settings``, was made with them
    from the sequence's current frames and init box)."""
    path = result_file(out_dir, seq.name)
    if not path.is_file() or len(path.read_text(encoding="utf-8").splitlines()) != len(seq):
        return False
    if settings is None:
        return True
    timing = timing_file(out_dir, seq.name)
    if not timing.is_file():
        return False
    recorded = json.loads(timing.read_text(encoding="utf-8"))
    return recorded.get("settings") == settings and recorded.get("inputs") == sequence_inputs(seq)


def track_sequence(job: TrackJob) -> int:
    """Run OPE on one sequence and write its files; returns the frame count."""
    seq = job.sequence
    inputs = sequence_inputs(seq)  # before reading: frames changed during the run make it stale
    tracker = job.make_tracker()
    if job.make_enhancer is not None:
        from tae.enhancers.online import OnlineEnhancer

        online = OnlineEnhancer(job.make_enhancer(), job.device, job.channel_order, runtime=job.runtime,
                                onnx_cache=job.onnx_cache, tune_threads=job.tune_threads)
        if job.enhance_at == "search_region":
            from tae.enhancers.search_region import SearchRegionEnhancer

            online = SearchRegionEnhancer(online, **(job.search_region or {}))
        tracker.set_enhancer(online, where=job.enhance_at)
    if not np.isfinite(seq.gt[0]).all():
        raise DataFormatError(seq.frames[0], f"sequence {seq.name!r}: no ground-truth box in frame 1, cannot "
                              "initialise (OPE)")
    n = len(seq)
    tracker.begin_sequence(seq.name, n, tuple(seq.frame_size) if seq.frame_size else None)
    boxes = np.empty((n, 4))
    tracker_s, enhance_s, ok = np.empty(n), np.zeros(n), np.ones(n, dtype=bool)
    for i in range(n):
        frame = seq.frame(i) if tracker.reads_frames else None
        tic = time.perf_counter()
        boxes[i] = tracker.init(frame, seq.gt[0]) if i == 0 else tracker.update(frame)
        elapsed = time.perf_counter() - tic
        tracker_s[i] = elapsed - tracker.enhance_seconds
        enhance_s[i] = tracker.enhance_seconds
        ok[i] = tracker.last_ok
    recorded = tracker.recorded_times()
    if recorded is not None:
        tracker_s = np.asarray(recorded, dtype=np.float64)
    elif not tracker.reads_frames:
        tracker_s = np.full(n, np.nan)  # replaying boxes says nothing about the producer's speed
    if job.offline_enhance_s is not None:
        enhance_s = np.asarray(job.offline_enhance_s, dtype=np.float64)
    out = job.out_dir
    write_json_atomic(timing_file(out, seq.name), {
        "settings": job.settings,
        "inputs": inputs,
        "mode": job.mode,
        "enhance_at": job.enhance_at if job.mode == "online" else None,
        "tracker_s": [None if not np.isfinite(t) else float(t) for t in tracker_s],
        "enhance_s": [float(t) for t in enhance_s],
        "ok": [bool(v) for v in ok],
        "report": tracker.report,
    })
    total = tracker_s + enhance_s
    time_path = out / f"{seq.name}_time.txt"
    if np.isfinite(total).all():
        write_lines_atomic(time_path, [f"{t:.9f}" for t in total])
    else:
        time_path.unlink(missing_ok=True)
    write_lines_atomic(result_file(out, seq.name), [format_box(b) for b in boxes])
    return n


def _fps(frames: int, seconds: float) -> float | None:
    return float(frames / seconds) if frames and np.isfinite(seconds) and seconds > 0 else None


def summarise(out_dir: Path, jobs: list[TrackJob], meta: dict[str, Any]) -> dict[str, Any]:
    """FPS per sequence finished with the jobs' settings, and overall; writes ``summary.json``."""
    sequences = [job.sequence for job in jobs]
    per_sequence: dict[str, Any] = {}
    frames = 0
    tracker_total = enhance_total = 0.0
    reports: dict[str, Any] = {}
    for job in jobs:
        seq = job.sequence
        if not is_finished(out_dir, seq, job.settings):
            continue
        timing_path = timing_file(out_dir, seq.name)
        timing = json.loads(timing_path.read_text(encoding="utf-8"))
        t = np.array([np.nan if v is None else v for v in timing["tracker_s"]], dtype=np.float64)
        e = np.array(timing["enhance_s"], dtype=np.float64)
        per_sequence[seq.name] = {
            "frames": len(t),
            "fps_tracker": _fps(len(t), float(t.sum())),
            "fps_total": _fps(len(t), float((t + e).sum())),
            "ok_false_frames": int(len(timing["ok"]) - sum(timing["ok"])),
            "mode": timing["mode"],
        }
        if timing["report"]:
            reports[seq.name] = timing["report"]
        frames += len(t)
        tracker_total += float(t.sum())
        enhance_total += float(e.sum())
    summary = {
        **meta,
        "sequences_finished": len(per_sequence),
        "sequences_missing": [s.name for s in sequences if s.name not in per_sequence],
        "frames": frames,
        "fps_tracker": _fps(frames, tracker_total),
        "fps_total": _fps(frames, tracker_total + enhance_total),
        "per_sequence": per_sequence,
        "reports": reports,
    }
    write_json_atomic(out_dir / "summary.json", summary)
    return summary


@dataclass
class TrackOutcome:
    """What a run did: sequences run now, skipped as finished, failed (with tracebacks and one-line reasons)."""

    out_dir: Path
    ran: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failures: dict[str, str] = field(default_factory=dict)
    reasons: dict[str, str] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    failure_log_written: bool = True
    summary_error: str | None = None
    """Why ``summary.json`` could not be written (only kept when sequences failed too)."""


def run_tracking(
    jobs: list[TrackJob],
    out_dir: Path,
    meta: dict[str, Any],
    n_jobs: int = 1,
    threads: int | None = None,
    force: bool = False,
    isolate: bool = True,
) -> TrackOutcome:
    """Run every job not yet finished (all with ``force``), then write the failure log and summary."""
    result = TrackOutcome(out_dir)
    with output_lock(out_dir) as lock:
        todo: dict[str, TrackJob] = {}
        for job in jobs:
            if not force and is_finished(out_dir, job.sequence, job.settings):
                result.skipped.append(job.sequence.name)
            else:
                # a stale result (other settings or inputs, forced, truncated) must not outlive a failed rerun
                result_file(out_dir, job.sequence.name).unlink(missing_ok=True)
                todo[job.sequence.name] = job
        outcome = run_jobs(track_sequence, todo, n_jobs, threads, desc=f"track {meta.get('tracker', '')}",
                           frames_of=lambda frames: frames, isolate=isolate, lock=lock)
        result.failure_log_written = write_failure_log(out_dir / "failures.log", outcome)
        result.ran = sorted(outcome.results)
        result.failures = outcome.failures
        result.reasons = outcome.reasons
        try:
            result.summary = summarise(out_dir, jobs, meta)
        except OSError as err:  # the disk that failed the sequences fails the summary too: name them first
            if not outcome.failures:
                raise
            result.summary_error = describe_os_error(err)
    return result
