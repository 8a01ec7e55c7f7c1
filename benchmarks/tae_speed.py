"""TAE speed: inference per variant, against Zero-DCE++ and the U-Net TAE, per runtime and thread setting; training crops/s.

Run: ``OMP_NUM_THREADS=2 PYTHONPATH=src:benchmarks python benchmarks/tae_speed.py [--device cpu|cuda]``.
Inference MACs and times come from ``enhancer_speed.measure`` (FlopCounterMode, FLOPs / 2, at
the padded size; the element-wise curve maths is not counted; median of ``--repeats`` passes).
The comparison table times, in the same run and thread setting, the default TAE (HighlightNet
backbone), TAE with ``feature_scale=2`` (F, O and M at half resolution), the U-Net TAE
(``conf/model/tae_unet.yaml``) and Zero-DCE++ on a 256² crop and a 640x360 frame, with 1 and with
2 intra-op threads, and prints the ratios the budget is stated in. ``--feature-scale 2`` runs the
runtime table below with that TAE.
``uptime``'s load is printed with the figures: on a shared machine absolute times vary 2-4x.

The runtime table (``--competitors N`` busy-loop processes run beside it, default 1) times TAE and
Zero-DCE++ at both sizes under PyTorch and ONNX Runtime (``tae.enhancers.runtime``) with 1 thread,
2 threads waiting actively (libgomp's spinning default; ORT's spinning pool), and the threads
``tae.jobs.worker_threads`` picks, waiting passively (2 for one worker here); each setting runs in a fresh process
(libgomp reads ``OMP_WAIT_POLICY`` once), ``--rounds`` times interleaved, median of the rounds'
medians. The ``n_jobs=2`` rows run two such processes at once (the runner's two workers) and give
their mean time per pass. The goals are then checked against these figures. The ``rule + tuning``
rows let each size choose between 1 thread and the rule's count (``EnhancerRuntime(tune_threads=True)``);
their mean ms per pass (probes paid) is compared with 1 thread's within each round.
``--tuning-only`` runs just those rows and the 1-thread rows, for more rounds at less cost.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from tae.data import Benchmark, Sequence, write_frame
from enhancer_speed import measure
from tae.enhancers import load_enhancer
from tae.enhancers.runtime import EnhancerRuntime
from tae.enhancers.tae import variant_options
from tae.jobs import WAIT_POLICY, worker_threads
from tae.training import EnhancerDataModule, EnhancerModule

VARIANTS = ("baseline", "ta", "ta_mc")
UNET = {"backbone": "unet", "mask_hidden": 32, "mask_stride": 1, "fusion": "weighted_sum"}  # conf/model/tae_unet.yaml
COMPARED = {"tae": ("tae", {}), "tae_feature_scale2": ("tae", {"feature_scale": 2}), "tae_unet": ("tae", UNET),
            "zero_dce_pp": ("zero_dce_pp", {})}
SIZES = {"256²": (256, 256), "640x360": (360, 640)}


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


def compare(device: torch.device, repeats: int, threads: tuple[int, ...]) -> dict[tuple[str, str, int], float]:
    """Median ms of each ``COMPARED`` model per size and thread count, measured interleaved."""
    times = {}
    for n in threads:
        torch.set_num_threads(n)
        for size, (h, w) in SIZES.items():
            for label, (name, options) in COMPARED.items():
                times[label, size, n] = measure(name, h, w, device, repeats, **options)[1]
    return times


GOAL_CROP_MS, GOAL_FRAME_MS, GOAL_RATIO = 33.0, 100.0, 5.0
RUNTIME_MODELS = ("tae", "zero_dce_pp")
COLUMNS = tuple(f"{name} {size}" for name in RUNTIME_MODELS for size in SIZES)
SETTINGS = {  # label: (runtime, threads or "rule", wait policy, processes at once)
    "torch, 1 thread": ("torch", 1, "passive", 1),
    "torch, 2 threads, spinning": ("torch", 2, "active", 1),
    "torch, rule (n_jobs=1)": ("torch", "rule", "passive", 1),
    "torch, rule + tuning (n_jobs=1)": ("torch", "tuned", "passive", 1),
    "onnxruntime, 1 thread": ("onnxruntime", 1, "passive", 1),
    "onnxruntime, 2 threads, spinning": ("onnxruntime", 2, "active", 1),
    "onnxruntime, rule (n_jobs=1)": ("onnxruntime", "rule", "passive", 1),
    "onnxruntime, rule + tuning (n_jobs=1)": ("onnxruntime", "tuned", "passive", 1),
    "torch, n_jobs=2 x 2 threads, passive": ("torch", 2, "passive", 2),
    "torch, n_jobs=2 x rule": ("torch", "rule", "passive", 2),
    "onnxruntime, n_jobs=2 x rule": ("onnxruntime", "rule", "passive", 2),
}


def runtime_model(name: str, runtime: str, cache: Path, tune_threads: bool = False, feature_scale: int = 1) -> EnhancerRuntime:
    """The seeded model ``name`` behind ``runtime`` (same seed, same weights: one cached graph per
    size); TAE with ``feature_scale``."""
    torch.manual_seed(0)
    options = {"feature_scale": feature_scale} if name == "tae" else {}
    return EnhancerRuntime(load_enhancer(name, **options).eval(), runtime, cache, tune_threads=tune_threads)  # type: ignore[arg-type]


def child(runtime: str, threads: int, repeats: int, cache: Path, spinning: bool, tune: bool, feature_scale: int) -> None:
    """One setting in this fresh process: the median and the mean ms per pass of ``repeats``
    passes per model and size, as JSON on stdout (a tuned setting's mean pays for its probes of
    the slower thread count)."""
    torch.set_num_threads(threads)
    out, mean, used = {}, {}, {}
    with torch.inference_mode():
        for name in RUNTIME_MODELS:
            model = runtime_model(name, runtime, cache, tune, feature_scale)
            if model.onnx is not None:
                model.onnx.spinning = spinning
            for size, (h, w) in SIZES.items():
                x = torch.rand(1, 3, h, w, generator=torch.Generator().manual_seed(0)) * 0.3
                model(x)  # first pass: the parity check against PyTorch (onnxruntime), the tuning's timing
                model(x)
                times = []
                for _ in range(repeats):
                    tic = time.perf_counter()
                    model(x)
                    times.append(time.perf_counter() - tic)
                out[f"{name} {size}"] = 1e3 * statistics.median(times)
                mean[f"{name} {size}"] = 1e3 * statistics.mean(times)
            used[name] = model.usage()
    print(json.dumps({"threads": threads, "ms": out, "mean_ms": mean, **({"usage": used} if tune else {})}))


def run_setting(setting: tuple, repeats: int, cache: Path, feature_scale: int) -> dict:
    """Start the setting's process(es); returns the threads used and the mean of their medians."""
    runtime, threads, wait, processes = setting
    tune = threads == "tuned"
    if threads in ("rule", "tuned"):
        threads = worker_threads(processes)
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "OMP_WAIT_POLICY")}
    env["OMP_NUM_THREADS"] = str(threads)
    if wait == "passive":
        env["OMP_WAIT_POLICY"] = WAIT_POLICY
    command = [sys.executable, __file__, "--child", runtime, str(threads), "--repeats", str(repeats),
               "--cache", str(cache), "--feature-scale", str(feature_scale)]
    if runtime == "onnxruntime" and wait == "active":
        command.append("--spin")
    if tune:
        command.append("--tune")
    procs = [subprocess.Popen(command, env=env, stdout=subprocess.PIPE, text=True) for _ in range(processes)]
    results = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
    keys = results[0]["ms"]
    usage = {"usage": results[0]["usage"]} if tune else {}
    return {"threads": threads, **{stat: {k: statistics.mean(r[stat][k] for r in results) for k in keys}
                                   for stat in ("ms", "mean_ms")}, **usage}


def runtime_table(rounds: int, repeats: int, competitors: int, settings: dict[str, tuple] = SETTINGS,
                  feature_scale: int = 1) -> tuple[dict[str, dict[str, float]], dict[str, list[dict]]]:
    """Median over ``rounds`` interleaved rounds of each of ``settings``, beside ``competitors`` busy
    loops; also each round's results per setting."""
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp)
        for name in RUNTIME_MODELS:  # export once here, so no child times an export
            model = runtime_model(name, "onnxruntime", cache, feature_scale=feature_scale)
            for h, w in SIZES.values():
                with torch.inference_mode():
                    model(torch.rand(1, 3, h, w) * 0.3)
        busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(competitors)]
        signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # a timeout's SIGTERM still stops the busy loops
        try:
            print(f"\nruntimes and threads beside {competitors} busy-loop process(es); load before {os.getloadavg()}")
            runs: dict[str, list[dict]] = {label: [] for label in settings}
            for round_ in range(rounds):
                for label, setting in settings.items():
                    runs[label].append(run_setting(setting, repeats, cache, feature_scale))
                    print(f"round {round_ + 1}, {label}: " + json.dumps(runs[label][-1]), flush=True)
        finally:
            for process in busy:
                process.kill()
                process.wait()
    table = {}
    for label, results in runs.items():
        table[label] = {k: statistics.median(r["ms"][k] for r in results) for k in results[0]["ms"]}
        table[label]["threads"] = results[0]["threads"]
    print("\n| setting | threads | " + " | ".join(f"ms {c}" for c in COLUMNS) + " |")
    print("|---|---|" + "---|" * len(COLUMNS))
    for label, row in table.items():
        print(f"| {label} | {row['threads']:.0f} | " + " | ".join(f"{row[c]:.1f}" for c in COLUMNS) + " |")
    print(f"load after {os.getloadavg()}")
    return table, runs


def print_goals(table: dict[str, dict[str, float]]) -> None:
    """The speed goals against the runtime table, for each runtime."""
    crop, frame = (f"tae {s}" for s in SIZES)
    print()
    for runtime in ("torch", "onnxruntime"):
        rule, one = table[f"{runtime}, rule (n_jobs=1)"], table[f"{runtime}, 1 thread"]
        two = rule[crop] if rule["threads"] == 2 else table[f"{runtime}, 2 threads, spinning"][crop]
        ratio = one[crop] / one["zero_dce_pp 256²"]
        best_frame = min(rule[frame], one[frame])
        print(f"{runtime}: TAE 256² on 2 threads {two:.1f} ms (goal <= {GOAL_CROP_MS:.0f}: "
              f"{'met' if two <= GOAL_CROP_MS else 'missed'}); TAE / Zero-DCE++ on 1 thread {ratio:.2f} "
              f"(goal <= {GOAL_RATIO:.0f}: {'met' if ratio <= GOAL_RATIO else 'missed'}); TAE 640x360 best "
              f"{best_frame:.1f} ms (goal <= {GOAL_FRAME_MS:.0f}: {'met' if best_frame <= GOAL_FRAME_MS else 'missed'})")
    base = table["torch, 1 thread"][crop]
    print("TAE 256² relative to torch on 1 thread: " + ", ".join(
        f"{label} {row[crop] / base:.2f}" for label, row in table.items()))


TUNING_PAIRS = tuple(f"{runtime}, {kind}" for runtime in ("torch", "onnxruntime")
                     for kind in ("1 thread", "rule + tuning (n_jobs=1)"))


def print_tuning(runs: dict[str, list[dict]]) -> None:
    """Rule + tuning against 1 thread: mean ms per pass (probes paid), as a ratio within each round
    (the two ran minutes apart at most), then the median over the rounds."""
    for runtime in ("torch", "onnxruntime"):
        tuned, one = runs[f"{runtime}, rule + tuning (n_jobs=1)"], runs[f"{runtime}, 1 thread"]
        ratios = {c: statistics.median(t["mean_ms"][c] / o["mean_ms"][c] for t, o in zip(tuned, one)) for c in COLUMNS}
        print(f"{runtime}: rule + tuning / 1 thread, mean per pass: " + ", ".join(f"{c} {r:.2f}" for c, r in ratios.items())
              + f" (slower than 1 thread by more than 5 % in {sum(r > 1.05 for r in ratios.values())} of {len(ratios)})")


def main() -> None:
    if "--child" in sys.argv:
        parser = argparse.ArgumentParser()
        parser.add_argument("--child", nargs=2)
        parser.add_argument("--repeats", type=int)
        parser.add_argument("--cache", type=Path)
        parser.add_argument("--spin", action="store_true")
        parser.add_argument("--tune", action="store_true")
        parser.add_argument("--feature-scale", type=int, default=1)
        args = parser.parse_args()
        child(args.child[0], int(args.child[1]), args.repeats, args.cache, args.spin, args.tune, args.feature_scale)
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--train-steps", type=int, default=5)
    parser.add_argument("--train-batch", type=int, default=16)
    parser.add_argument("--train-crop", type=int, default=256)
    parser.add_argument("--workers", type=int, default=0)
    parser.add_argument("--skip-training", action="store_true")
    parser.add_argument("--rounds", type=int, default=2, help="interleaved rounds of the runtime table")
    parser.add_argument("--competitors", type=int, default=1, help="busy-loop processes beside the runtime table")
    parser.add_argument("--only-runtimes", action="store_true", help="the runtime table and the goals only")
    parser.add_argument("--tuning-only", action="store_true",
                        help="only 1 thread and rule + tuning per runtime, interleaved: the tuning ratios")
    parser.add_argument("--feature-scale", type=int, default=1,
                        help="the runtime table's TAE with this model.feature_scale (F, O and M downscaled)")
    args = parser.parse_args()
    device = torch.device(args.device)
    print(f"device {args.device}, torch {torch.__version__}, load average {os.getloadavg()}")
    if device.type == "cpu":
        if args.tuning_only:
            _, runs = runtime_table(args.rounds, args.repeats, args.competitors,
                                    {k: v for k, v in SETTINGS.items() if k in TUNING_PAIRS}, args.feature_scale)
            print_tuning(runs)
            return
        table, runs = runtime_table(args.rounds, args.repeats, args.competitors, feature_scale=args.feature_scale)
        print_goals(table)
        print_tuning(runs)
    if args.only_runtimes:
        return
    torch.set_num_threads(1)
    print("\n| variant (default backbone) | params | GMAC 256² | GMAC 640x360 | ms 256², 1 thread |")
    print("|---|---|---|---|---|")
    for variant in VARIANTS:
        options = variant_options(variant)
        params = load_enhancer("tae", **options).param_count
        gmac256, crop = measure("tae", 256, 256, device, args.repeats, **options)
        gmac_frame, _ = measure("tae", 360, 640, device, 1, **options)
        print(f"| {variant} | {params:,} | {gmac256:.3f} | {gmac_frame:.3f} | {crop:.1f} |")
    times = compare(device, args.repeats, (1, 2))
    print("\n| model | params | " + " | ".join(f"ms {s}, {n} thr" for n in (1, 2) for s in SIZES) + " |")
    print("|---|---|" + "---|" * 2 * len(SIZES))
    for label, (name, options) in COMPARED.items():
        cells = " | ".join(f"{times[label, s, n]:.1f}" for n in (1, 2) for s in SIZES)
        print(f"| {label} | {load_enhancer(name, **options).param_count:,} | {cells} |")
    for n in (1, 2):
        for s in SIZES:
            print(f"{s}, {n} thread(s): TAE / Zero-DCE++ = {times['tae', s, n] / times['zero_dce_pp', s, n]:.2f}, "
                  f"TAE feature_scale 2 / Zero-DCE++ = {times['tae_feature_scale2', s, n] / times['zero_dce_pp', s, n]:.2f}, "
                  f"U-Net TAE / TAE = {times['tae_unet', s, n] / times['tae', s, n]:.1f}")
    print(f"load average after: {os.getloadavg()}")
    if args.skip_training:
        return
    torch.set_num_threads(1)
    data = data_throughput(10, args.train_batch, args.train_crop, args.workers)
    print(f"data pipeline alone ({args.workers} workers, {args.train_crop}² crops): {data:.0f} crops/s")
    rate = training_throughput(args.train_steps, args.train_batch, args.train_crop, args.workers, args.device)
    print(f"training (full TAE, batch {args.train_batch}, {args.train_crop}², data + fwd + bwd + AdamW): {rate:.1f} crops/s")


if __name__ == "__main__":
    main()
