"""How long `tae prepare` takes on a UAVDark135-sized benchmark (135 sequences, 125,466 frames).

Builds the tree in a temporary folder (``Sequences/<seq>/00001.jpg`` + ``anno_revise/<seq>.txt``,
under ``UAVDark135_TSP_out/``) from one small JPEG per sequence hard-linked to its every frame path (so the tree
costs almost no disk), then times the prepare stage end to end (listing, annotation parsing,
the check of every frame's header and end, index.json and report.md) and loading the index back,
and prints the figures.

    PYTHONPATH=src python benchmarks/prepare_speed.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from tae.data import load_index, write_frame
from tae.stages import prepare

SEQUENCES, FRAMES = 135, 125_466  # UAVDark135 as published: 135 sequences, 125,466 frames


def build_tree(root: Path) -> None:
    """A UAVDark135-sized tree of hard-linked 1920x1080 JPEG frames and one box per frame."""
    base = root / "UAVDark135_TSP_out"
    frame = np.zeros((1080, 1920, 3), np.uint8)
    lengths = [FRAMES // SEQUENCES + (i < FRAMES % SEQUENCES) for i in range(SEQUENCES)]
    for s, length in enumerate(lengths):
        name = f"seq{s + 1}"
        folder = base / "Sequences" / name
        folder.mkdir(parents=True)
        first = folder / "00001.jpg"
        write_frame(first, frame, jpeg_quality=10)
        for i in range(2, length + 1):  # one inode per sequence stays under the file system's link limit
            os.link(first, folder / f"{i:05d}.jpg")
        anno = base / "anno_revise" / f"{name}.txt"
        anno.parent.mkdir(exist_ok=True)
        anno.write_text("".join(f"{100 + i % 50},{200 + i % 30},40,80\n" for i in range(length)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        start = time.perf_counter()
        build_tree(tmp_path / "raw")
        print(f"built {SEQUENCES} sequences / {FRAMES} frames in {time.perf_counter() - start:.1f} s")
        cfg = OmegaConf.create({
            "paths": {"prepared": str(tmp_path / "prepared")},
            "dataset": {"name": "uavdark135", "format": "uavdark135", "root": str(tmp_path / "raw")},
        })
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            index = prepare.run(cfg)
            times.append(time.perf_counter() - start)
        size = index.stat().st_size / 2**20
        print(f"tae prepare, UAVDark135-sized ({FRAMES} frames): best {min(times):.2f} s, "
              f"median {sorted(times)[len(times) // 2]:.2f} s over {len(times)} runs; index.json {size:.1f} MiB")
        start = time.perf_counter()
        load_index(index)
        print(f"load_index of that index.json: {time.perf_counter() - start:.2f} s")


if __name__ == "__main__":
    main()
