"""NightSynth generation speed (frames/s), optionally against another checkout timed in the same run.

    OMP_NUM_THREADS=1 PYTHONPATH=src python benchmarks/nightsynth_speed.py [--preset default]
        [--every 4] [--n-jobs 2] [--repeat 2] [--baseline /path/to/other/checkout/src] [--set key=value ...]

Renders every ``--every``-th planned sequence of the preset (all frames, every modality, written to
a temporary folder exactly as ``build_benchmark`` writes them) over ``--n-jobs`` processes and
prints night frames per wall-clock second. With ``--baseline`` the same sequences are rendered by
the generator of that source tree too, alternating with this tree's run by run, so both see the
same machine load; it prints both speeds, their ratio and the load average (``os.getloadavg``)
before and after. It also prints frames per CPU-second (user + system time of the run and its
worker processes), which the load of other work does not change much: ``--n-jobs`` times it is the
speed on that many otherwise idle cores. Each run is a fresh interpreter with ``OMP_NUM_THREADS=1``.
``--set`` overrides preset fields in both trees (e.g. ``--set n_train=16 n_test=12 min_length=50
max_length=90`` plans the same sequences, classes and lengths, in two versions of the generator).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

THIS_SRC = Path(__file__).resolve().parents[1] / "src"


def worker(preset: str, every: int, n_jobs: int, seed: int, overrides: dict[str, int]) -> dict[str, float]:
    """Render the selected sequences with whatever ``tae`` is first on ``sys.path``; frames and seconds."""
    from tae.data.generated import render_missing
    from tae.data.nightsynth import plan_sequences, render_sequence
    from tae.data.nightsynth.presets import resolve_preset

    params = resolve_preset(preset, **overrides)
    todo = plan_sequences(params, seed)[::every]
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        render_missing(render_sequence, (Path(tmp), params, seed), todo, len(todo), n_jobs, f"NightSynth {preset}")
        seconds = time.perf_counter() - start
    return {"frames": sum(e["length"] for e in todo), "sequences": len(todo), "seconds": seconds}


def timed_run(src: Path, args: argparse.Namespace) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1"}
    command = [sys.executable, __file__, "--worker", "--preset", args.preset, "--every", str(args.every),
               "--n-jobs", str(args.n_jobs), "--seed", str(args.seed), "--set", *args.set]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(command, env=env, check=True, capture_output=True, text=True).stdout
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {**json.loads(out.strip().splitlines()[-1]), "cpu_seconds": cpu}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="default")
    parser.add_argument("--every", type=int, default=4, help="render every N-th planned sequence")
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--baseline", type=Path, default=None, help="the src/ folder of another checkout to compare with")
    parser.add_argument("--set", nargs="*", default=[], help="preset fields, key=value (integers)")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        overrides = {key: int(value) for key, _, value in (item.partition("=") for item in args.set)}
        print(json.dumps(worker(args.preset, args.every, args.n_jobs, args.seed, overrides)))
        return 0
    trees = {"this tree": THIS_SRC} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
    speeds: dict[str, list[float]] = {name: [] for name in trees}
    per_cpu: dict[str, list[float]] = {name: [] for name in trees}
    load_before = os.getloadavg()
    for _ in range(args.repeat):
        for name, src in trees.items():
            run = timed_run(src, args)
            speeds[name].append(run["frames"] / run["seconds"])
            per_cpu[name].append(run["frames"] / run["cpu_seconds"])
            print(f"  {name}: {run['sequences']} sequences, {run['frames']} frames in {run['seconds']:.1f} s "
                  f"= {speeds[name][-1]:.1f} frames/s; {run['cpu_seconds']:.1f} CPU-s = {per_cpu[name][-1]:.2f} frames per CPU-second", flush=True)
    load_after = os.getloadavg()
    print(f"NightSynth {args.preset}, every {args.every}th sequence, {args.n_jobs} jobs, {os.cpu_count()} CPUs; "
          f"load average (1/5/15 min) before {load_before[0]:.2f}/{load_before[1]:.2f}/{load_before[2]:.2f}, "
          f"after {load_after[0]:.2f}/{load_after[1]:.2f}/{load_after[2]:.2f}")
    for name, values in speeds.items():
        cpu = max(per_cpu[name])
        print(f"{name}: best {max(values):.1f} frames/s, median {sorted(values)[len(values) // 2]:.1f} over {len(values)} runs; "
              f"best {cpu:.2f} frames per CPU-second (= {args.n_jobs * cpu:.1f} frames/s on {args.n_jobs} idle cores)")
    if args.baseline:
        print(f"speed-up over the baseline (best / best): {max(speeds['this tree']) / max(speeds['baseline']):.2f}x wall-clock, "
              f"{max(per_cpu['this tree']) / max(per_cpu['baseline']):.2f}x per CPU-second")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
