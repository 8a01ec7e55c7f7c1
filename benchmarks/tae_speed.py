"""TAE speed: training crops/s, inference time per variant (288² crop, 1920x1080 frame), params, MACs.

Run: ``OMP_NUM_THREADS=<cores> PYTHONPATH=src python benchmarks/tae_speed.py [--threads N] [--device cpu|cuda]``.
Inference MACs and times come from ``enhancer_speed.measure`` (FlopCounterMode, FLOPs / 2, at
the padded size; the element-wise curve maths is not counted).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from tae.data import Benchmark, Sequence, write_frame
from enhancer_speed import measure
from tae.enhancers import load_enhancer
from tae.enhancers.tae import variant_options
from tae.training import EnhancerDataModule, EnhancerModule

VARIANTS = ("baseline", "ta", "ta_mc")
REFERENCE_PARAMS = {"baseline": 243_030, "ta": 245_655, "ta_mc": 260_288}


def synthetic_benchmark(root: Path, n_seq: int = 4, frames: int = 20, size: tuple[int, int] = (640, 360)) -> Benchmark:
    """Dark 640x360 frames with a moving box: enough to measure the data + training loop."""
    rng = np.random.default_rng(0)
    seqs = {}
    for s in range(n_seq):
        paths, gt = [], []
        for f in range(frames):
            img = rng.integers(0, 40, (size[1], size[0], 3), dtype=np.uint8)
            p = root / f"s{s}" / f"{f:04d}.jpg"
            p.parent.mkdir(parents=True, exist_ok=True)
            write_frame(p, img)
            paths.append(p)
            gt.append([100 + 5 * f, 100 + 2 * f, 40, 30])
        seqs[f"s{s}"] = Sequence(f"s{s}", tuple(paths), np.array(gt, float), frame_size=size)
    return Benchmark("speed", root, seqs, splits={"train": list(seqs)})


def data_throughput(batches: int, batch: int, crop: int, workers: int) -> float:
    """Crops/s of the data pipeline alone (decode 640x360 JPEG, crop, warp, collate)."""
    with tempfile.TemporaryDirectory() as tmp:
        dm = EnhancerDataModule(synthetic_benchmark(Path(tmp)), crop={"crop_size": crop}, batch_size=batch,
                                num_workers=workers, frame_stride=1, val_fraction=0.0,
                                samples_per_epoch=batch * (batches + 1))
        loader = iter(dm.train_dataloader())
        next(loader)
        t = time.perf_counter()
        for _ in range(batches):
            next(loader)
        return batches * batch / (time.perf_counter() - t)


def training_throughput(steps: int, batch: int, crop: int, workers: int, device: str) -> float:
    """Crops/s of data loading + forward + backward + AdamW step of the full TAE."""
    with tempfile.TemporaryDirectory() as tmp:
        bench = synthetic_benchmark(Path(tmp))
        dm = EnhancerDataModule(bench, crop={"crop_size": crop}, batch_size=batch, num_workers=workers,
                                frame_stride=1, val_fraction=0.0, samples_per_epoch=batch * (steps + 1))
        module = EnhancerModule(load_enhancer("tae").train().to(device))
        optim = module.configure_optimizers()
        loader = iter(dm.train_dataloader())
        t = None
        for i in range(steps + 1):
            b = {k: v.to(device) for k, v in next(loader).items()}
            loss = module.enhancer.training_loss(b)["loss"]
            optim.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(module.enhancer.parameters(), 0.1)
            optim.step()
            if device == "cuda":
                torch.cuda.synchronize()
            if i == 0:
                t = time.perf_counter()  # exclude worker start-up and the first step
        return steps * batch / (time.perf_counter() - t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--train-steps", type=int, default=5)
    parser.add_argument("--train-batch", type=int, default=16)
    parser.add_argument("--train-crop", type=int, default=256)
    parser.add_argument("--workers", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"device {args.device}, torch threads {args.threads}, torch {torch.__version__}")
    print("| variant | params | reference | GMAC 256² | GMAC 288² | GMAC 1920x1080 | ms 288² | fps 288² | ms 1920x1080 |")
    print("|---|---|---|---|---|---|---|---|---|")
    device = torch.device(args.device)
    for variant in VARIANTS:
        options = variant_options(variant)
        params = load_enhancer("tae", **options).param_count
        gmac256, _ = measure("tae", 256, 256, device, 1, **options)
        gmac288, crop = measure("tae", 288, 288, device, args.repeats, **options)
        gmac_frame, frame = measure("tae", 1080, 1920, device, max(1, args.repeats // 2), **options)
        print(f"| {variant} | {params:,} | {REFERENCE_PARAMS[variant]:,} | {gmac256:.2f} | {gmac288:.2f} | "
              f"{gmac_frame:.1f} | {crop:.1f} | {1e3 / crop:.1f} | {frame:.0f} |")
    data = data_throughput(10, args.train_batch, args.train_crop, args.workers)
    print(f"data pipeline alone ({args.workers} workers, {args.train_crop}² crops): {data:.0f} crops/s")
    rate = training_throughput(args.train_steps, args.train_batch, args.train_crop, args.workers, args.device)
    print(f"training (full TAE, batch {args.train_batch}, {args.train_crop}², data + fwd + bwd + AdamW): {rate:.1f} crops/s")


if __name__ == "__main__":
    main()
