"""NightSynth generation speed and night statistics per preset, next to real night UAV frames.

    OMP_NUM_THREADS=1 PYTHONPATH=src python benchmarks/nightsynth_stats.py [--presets tiny default] [--large]
        [--n-jobs 2] [--real ../shared/data/night_frames] [--image docs/assets/nightsynth.png]

Prints frames/s (night frames per wall-clock second; each frame also writes its clean, second
night and light-map images) and the luma statistics of reference/datasets.md §5: mean-luma
median/p10/p90, median share of pixels below luma 20, median 99th-percentile luma, median ADTrack
log-average luminance. ``--image`` saves clean-vs-night frames with their boxes from the last preset.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from tae.data import Benchmark, read_frame
from tae.data.nightsynth import build_benchmark
from tae.data.nightsynth.night import DARKTRACK_110, luma_statistics

ROWS = [
    ("frames", "frames measured", "{:.0f}"),
    ("mean_luma_median", "mean luma, median", "{:.1f}"),
    ("mean_luma_p10", "mean luma, p10", "{:.1f}"),
    ("mean_luma_p90", "mean luma, p90", "{:.1f}"),
    ("below_20_median", "pixels below luma 20, median", "{:.0%}"),
    ("p99_luma_median", "99th-percentile luma, median", "{:.0f}"),
    ("log_average_median", "log-average luminance, median", "{:.3f}"),
]


def montage(benchmark: Benchmark, path: Path, count: int = 4, width: int = 240) -> None:
    """Rows of (clean, night, light map) frames with the ground-truth box, from the test split."""
    rows = []
    for seq in benchmark.split("test")[:count]:
        t = len(seq) // 2
        if not np.isfinite(seq.gt[t]).all():
            t = 0
        tiles = []
        for image in (seq.extra_frame("high", t), seq.frame(t), seq.extra_frame("light", t)):
            scale = width / image.shape[1]
            tile = cv2.resize(image, (width, round(image.shape[0] * scale)), interpolation=cv2.INTER_AREA)
            x, y, w, h = seq.gt[t] * scale
            cv2.rectangle(tile, (int(x), int(y)), (int(x + w), int(y + h)), (0, 255, 0), 1)
            cv2.putText(tile, seq.name, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1, cv2.LINE_AA)
            tiles.append(tile)
        rows.append(np.hstack(tiles))
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(np.vstack(rows), cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["tiny", "default"])
    parser.add_argument("--large", action="store_true", help="also generate the large preset (DarkSOT scale: long)")
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--real", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared" / "data" / "night_frames")
    parser.add_argument("--image", type=Path, default=None)
    args = parser.parse_args(argv)
    presets = args.presets + (["large"] if args.large else [])
    columns: dict[str, dict[str, float]] = {}
    speed: dict[str, str] = {}
    attributes: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for preset in presets:
            start = time.perf_counter()
            benchmark = build_benchmark(Path(tmp) / preset, preset=preset, seed=args.seed, n_jobs=args.n_jobs)
            seconds = time.perf_counter() - start
            frames = sum(len(s) for s in benchmark)
            w, h = next(iter(benchmark)).frame_size
            speed[preset] = f"{len(benchmark)} seqs, {frames} frames at {w}x{h}: {seconds:.1f} s, {frames / seconds:.1f} frames/s ({args.n_jobs} jobs)"
            columns[preset] = luma_statistics(s.frame(i) for s in benchmark for i in range(0, len(s), 3))
            counts = {a: sum(s.attributes[a] for s in benchmark) for a in benchmark.attribute_names}
            absent = sum(int((~np.isfinite(s.gt).all(axis=1)).sum()) for s in benchmark)
            sizes = np.array([np.sqrt(s.gt[0, 2] * s.gt[0, 3]) * 1920 / w for s in benchmark])
            attributes[preset] = (
                "attributes (sequences): " + ", ".join(f"{a} {k}" for a, k in counts.items())
                + f"; NaN rows {absent}/{frames}; first-box sqrt(w*h) at 1080p-equivalent: "
                + f"p10 {np.percentile(sizes, 10):.0f}, median {np.median(sizes):.0f}, p90 {np.percentile(sizes, 90):.0f} px"
            )
            if args.image and preset == presets[-1]:
                montage(benchmark, args.image)
    if args.real.is_dir():
        columns[f"real ({args.real.name})"] = luma_statistics(read_frame(p) for p in sorted(args.real.glob("*.jpg")))
    else:
        print(f"(real frames not found at {args.real}; column skipped)", file=sys.stderr)
    columns["DarkTrack2021, 110 first frames (§5)"] = DARKTRACK_110
    print("Generation speed")
    for preset, line in speed.items():
        print(f"  {preset}: {line}")
        print(f"    {attributes[preset]}")
    print()
    names = list(columns)
    print("| statistic | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for key, label, fmt in ROWS:
        print(f"| {label} | " + " | ".join(fmt.format(columns[n][key]) for n in names) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
