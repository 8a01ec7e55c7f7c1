"""Print parameters and CPU time per frame of registered enhancers at given sizes.

    PYTHONPATH=src python benchmarks/enhancer_cpu_time.py darklighter highlightnet ldenhancer \
        --sizes 288x288 1080x1920 --threads 1
"""

from __future__ import annotations

import argparse
import time

import torch

from tae.enhancers import load_enhancer


def time_enhancer(name: str, h: int, w: int, repeats: int, seed: int) -> float:
    """Median seconds of one forward pass (no gradient) on a random (1, 3, h, w) input."""
    model = load_enhancer(name)
    x = torch.rand(1, 3, h, w, generator=torch.Generator().manual_seed(seed))
    times = []
    with torch.inference_mode():
        model(x)  # warm-up
        for _ in range(repeats):
            start = time.perf_counter()
            model(x)
            times.append(time.perf_counter() - start)
    return sorted(times)[len(times) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="+")
    parser.add_argument("--sizes", nargs="+", default=["288x288", "1080x1920"], help="HxW")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} thread(s), median of {args.repeats}")
    for name in args.names:
        params = load_enhancer(name).param_count
        cells = []
        for size in args.sizes:
            h, w = (int(v) for v in size.split("x"))
            cells.append(f"{size}: {time_enhancer(name, h, w, args.repeats, args.seed) * 1000:.0f} ms")
        print(f"{name:14s} params {params:>9,d}  " + "  ".join(cells))


if __name__ == "__main__":
    main()
