"""Parameters, MACs and forward time of every registered enhancer, printed as a Markdown table.

MACs are counted with ``torch.utils.flop_counter.FlopCounterMode`` (convolutions, transposed
convolutions, matmul/linear/bmm and attention kernels; FLOPs / 2), so element-wise work, pooling,
interpolation and OpenCV calls are not included: the classical methods show 0. Time is the median
wall time of ``--repeats`` ``torch.no_grad`` forward passes after one warm-up pass (which is also
the counted one), at batch 1, on ``--device`` with ``--threads`` intra-op threads. Sizes: a
288x288 crop (the tracker search region) and a 1920x1080 frame; an enhancer whose ``max_pixels``
is below a size, or that is named in ``--skip-large``, is marked "skipped" there.

    OMP_NUM_THREADS=1 PYTHONPATH=src python benchmarks/enhancer_speed.py [--names sci ruas] [--device cuda]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from torch.utils.flop_counter import FlopCounterMode

from tae.enhancers import discover, load_enhancer

SIZES = {"288x288": (288, 288), "1920x1080": (1080, 1920)}


def synchronise(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def measure(name: str, h: int, w: int, device: torch.device, repeats: int, **options) -> tuple[float, float]:
    """(GMAC, median milliseconds) of one enhancer (built with ``options``) at ``h`` x ``w``."""
    model = load_enhancer(name, **options).to(device)
    x = torch.rand(1, 3, h, w, generator=torch.Generator().manual_seed(0)).mul_(0.3).to(device)
    with torch.no_grad():
        counter = FlopCounterMode(display=False)
        with counter:
            model(x)
        times = []
        for _ in range(repeats):
            synchronise(device)
            start = time.perf_counter()
            model(x)
            synchronise(device)
            times.append(time.perf_counter() - start)
    return counter.get_total_flops() / 2e9, 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--names", nargs="*", help="enhancers to measure (default: every registered one)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=5, help="timed passes at 288x288")
    parser.add_argument("--repeats-large", type=int, default=2, help="timed passes at 1920x1080")
    parser.add_argument("--skip-large", nargs="*", default=[], help="enhancers not to run at 1920x1080")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    registry = discover()
    names = args.names or sorted(registry)
    unknown = sorted(set(names) - set(registry))
    if unknown:
        parser.error(f"unknown enhancers {unknown}; registered: {sorted(registry)}")
    where = torch.cuda.get_device_name(device) if device.type == "cuda" else f"CPU, {args.threads} thread(s)"
    print(f"device: {where}; torch {torch.__version__}; MACs by FlopCounterMode (FLOPs/2)\n")
    header = ["enhancer", "params"] + [f"{col} {s}" for s in SIZES for col in ("GMAC", "ms")]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for name in names:
        cls = registry[name]
        row = [name, f"{load_enhancer(name).param_count:,}"]
        for label, (h, w) in SIZES.items():
            too_big = (cls.max_pixels is not None and h * w > cls.max_pixels) or (
                label != "288x288" and name in args.skip_large
            )
            if too_big:
                row += ["skipped", "skipped"]
                continue
            repeats = args.repeats if label == "288x288" else args.repeats_large
            gmac, ms = measure(name, h, w, device, repeats)
            row += [f"{gmac:.3f}", f"{ms:.1f}"]
        print("| " + " | ".join(row) + " |", flush=True)


if __name__ == "__main__":
    main()
