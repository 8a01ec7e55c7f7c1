"""CPU (or GPU) forward time and parameter count of SCT, HVI-CIDNet and DarkIR-m.

Prints one line per method and size: median seconds per frame over ``--repeats`` runs after one
warm-up, with ``torch.set_num_threads(--threads)``, random-initialised weights (speed does not
depend on the weight values), batch 1, eval mode, no gradient.

    PYTHONPATH=src python benchmarks/enhancers_zoo2_speed.py --threads 1 --sizes 288x288 1920x1080
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from tae.enhancers import load_enhancer


def time_forward(model: torch.nn.Module, height: int, width: int, repeats: int, device: str) -> float:
    x = torch.rand(1, 3, height, width, generator=torch.Generator().manual_seed(0)).to(device)
    times = []
    with torch.no_grad():
        for i in range(repeats + 1):
            if device == "cuda":
                torch.cuda.synchronize()
            start = time.perf_counter()
            model(x)
            if device == "cuda":
                torch.cuda.synchronize()
            if i:  # the first run is the warm-up
                times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", nargs="+", default=["sct", "hvi_cidnet", "darkir"])
    parser.add_argument("--sizes", nargs="+", default=["288x288", "1920x1080"], help="WIDTHxHEIGHT")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, device {args.device}, threads {args.threads}, repeats {args.repeats}")
    for name in args.methods:
        torch.manual_seed(0)
        model = load_enhancer(name).to(args.device)
        for size in args.sizes:
            width, height = (int(v) for v in size.split("x"))
            seconds = time_forward(model, height, width, args.repeats, args.device)
            print(f"{name:12s} params {model.param_count:>10,d}  {width}x{height}: {seconds:.3f} s/frame", flush=True)


if __name__ == "__main__":
    main()
