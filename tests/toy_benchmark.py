"""A tiny on-disk benchmark for training tests: dark frames with a brighter moving target."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tae.data import Benchmark, Sequence, write_frame, write_index


def build_toy_benchmark(
    root: Path, n_train: int = 3, n_test: int = 1, frames: int = 6, size: tuple[int, int] = (96, 72),
    with_high: bool = False, seed: int = 0,
) -> Path:
    """Write frames + ``index.json`` under ``root``; return the index path.

    The last frame of every sequence has no box (target absent) so that path is exercised.
    """
    root = Path(root).resolve()
    rng = np.random.default_rng(seed)
    w, h = size
    sequences, names = {}, []
    for s in range(n_train + n_test):
        name = f"seq{s:02d}"
        names.append(name)
        paths, highs, gt = [], [], []
        tw, th = rng.uniform(12, 20), rng.uniform(10, 16)
        x, y = rng.uniform(5, w - tw - 25), rng.uniform(5, h - th - 15)
        for f in range(frames):
            clean = np.clip(rng.normal(60, 12, (h, w, 3)), 0, 255)
            box = [x + 3 * f, y + 1.5 * f, tw, th]
            x0, y0 = int(box[0]), int(box[1])
            clean[y0 : y0 + int(th), x0 : x0 + int(tw)] = [230, 200, 160]
            low = np.clip(clean * 0.12 + rng.normal(0, 1.5, clean.shape), 0, 255).astype(np.uint8)
            p = root / name / f"{f + 1:04d}.png"
            p.parent.mkdir(parents=True, exist_ok=True)
            write_frame(p, low)
            paths.append(p)
            if with_high:
                hp = root / name / "high" / f"{f + 1:04d}.png"
                hp.parent.mkdir(parents=True, exist_ok=True)
                write_frame(hp, clean.astype(np.uint8))
                highs.append(hp)
            gt.append(box if f < frames - 1 else [np.nan] * 4)
        extra = {"high": tuple(highs)} if with_high else {}
        sequences[name] = Sequence(name, tuple(paths), np.array(gt), frame_size=(w, h), extra_frames=extra)
    bench = Benchmark("toy", root, sequences, splits={"train": names[:n_train], "test": names[n_train:]})
    index = root / "index.json"
    write_index(bench, index)
    return index
