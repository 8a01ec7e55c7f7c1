"""A tiny benchmark for tracker tests (short sequences of small textured frames, a moving square),
and a tracker whose worker dies; kept free of torch so worker processes start fast."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np

from tae.data import Benchmark, Sequence, write_frame, write_index
from tae.trackers import Tracker


def make_tiny_benchmark(prepared: Path, name: str = "tiny", n_sequences: int = 3, n_frames: int = 10,
                        size: tuple[int, int] = (64, 48), seed: int = 0, high: bool = False) -> Benchmark:
    """Write ``prepared/<name>/index.json`` + PNG frames; returns the benchmark (all sequences in ``test``).

    ``high``: each sequence also has a ``high`` rendering (its frames twice as bright), as NightSynth's
    daylight frames."""
    rng = np.random.default_rng(seed)
    width, height = size
    root = prepared / name / "frames"
    sequences = {}
    for s in range(n_sequences):
        background = (rng.integers(0, 90, (height, width, 3))).astype(np.uint8)
        target = rng.integers(120, 256, (14, 16, 3)).astype(np.uint8)
        vx, vy = rng.uniform(-1.5, 1.5, 2)
        x0, y0 = 20.0 + s, 15.0
        frames, gt, bright = [], [], []
        for i in range(n_frames):
            x, y = x0 + vx * i, y0 + vy * i
            frame = background.copy()
            xi, yi = int(round(x)), int(round(y))
            frame[yi:yi + 14, xi:xi + 16] = target
            path = root / f"seq{s}" / f"{i + 1:04d}.png"
            path.parent.mkdir(parents=True, exist_ok=True)
            write_frame(path, frame)
            frames.append(path)
            gt.append([xi + 0.25, yi + 0.5, 16.0, 14.0])
            if high:
                bright.append(root / "high" / f"seq{s}" / path.name)
                bright[-1].parent.mkdir(parents=True, exist_ok=True)
                write_frame(bright[-1], np.clip(frame.astype(int) * 2, 0, 255).astype(np.uint8))
        extra = {"high": tuple(bright)} if high else {}
        sequences[f"seq{s}"] = Sequence(f"seq{s}", tuple(frames), np.array(gt), frame_size=size, extra_frames=extra)
    benchmark = Benchmark(name, root, sequences, {"test": sorted(sequences)})
    write_index(benchmark, prepared / name / "index.json")
    return benchmark


class KilledOn(Tracker):
    """Replays the ground truth, but its process dies (SIGKILL, like a segfault) on one sequence."""

    reads_frames = False

    def __init__(self, victim: str) -> None:
        super().__init__()
        self.victim = victim

    def begin_sequence(self, name: str, n_frames: int, frame_size: tuple[int, int] | None = None) -> None:
        super().begin_sequence(name, n_frames, frame_size)
        if name == self.victim:
            os.kill(os.getpid(), signal.SIGKILL)

    def _init(self, frame_rgb, box):
        self.box = box

    def _update(self, frame_rgb):
        return self.box, True


class Sleepy(Tracker):
    """Replays the ground truth's first box, ``seconds`` per frame: a run long enough to stop."""

    reads_frames = False

    def __init__(self, seconds: float) -> None:
        super().__init__()
        self.seconds = seconds

    def _init(self, frame_rgb, box):
        self.box = box

    def _update(self, frame_rgb):
        time.sleep(self.seconds)
        return self.box, True
