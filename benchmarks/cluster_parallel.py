"""Wall time of the tracking cells: serial `dvc repro` against `tae cluster` with local workers.

Builds the embedded study on NightSynth ``tiny`` (the pipeline tests' settings) in a temporary
copy of the repository, reproduces everything the tracking cells depend on (prepare, training,
enhancement) and keeps that tree; then, over ``--repeat`` rounds, alternating which goes first,
restores it at the same path (``cp -a``: the enhanced frames' fingerprints hold the source frames'
paths and modification times) and runs only the tracking cells (``track_baseline`` and ``track``):

* ``dvc repro track_baseline track`` (one cell after another), and
* ``tae cluster cluster=local cluster.jobs=N cluster.targets=[track_baseline,track]`` (N cells at
  a time, each recorded with ``dvc commit``).

Prints both wall times and CPU times (every process each started), their ratio, the load average
around each, and whether the two ended with the same tracking results (every box file byte-identical)
and a clean ``dvc status`` of the tracking stages.

    python benchmarks/cluster_parallel.py [--jobs 2] [--repeat 2] [--keep DIR]
"""

from __future__ import annotations

import argparse
import filecmp
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from test_pipeline_run import TINY, copy_repository  # noqa: E402

TRACKING = ["track_baseline", "track"]


def env() -> dict[str, str]:
    out = {k: v for k, v in os.environ.items() if k not in ("MLFLOW_TRACKING_URI", "TAE_PARENT_RUN_ID", "DVC_ROOT")}
    out["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{out.get('PATH', '')}"
    out["DVC_NO_ANALYTICS"] = "1"
    return out


def run(args: list[str], cwd: Path) -> tuple[float, float]:
    """Wall and CPU seconds (user + system of every process it started and waited for)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(args, cwd=cwd, env=env(), capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed in {cwd}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def boxes(tree: Path) -> list[Path]:
    return sorted(p.relative_to(tree) for p in (tree / "results").rglob("*.txt") if not p.name.endswith("_time.txt"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--jobs", type=int, default=2, help="tae cluster's local workers (default 2)")
    parser.add_argument("--repeat", type=int, default=2, help="rounds, alternating which runs first (default 2)")
    parser.add_argument("--keep", type=Path, help="build the trees here and keep them (default: a temp folder)")
    args = parser.parse_args()
    work = Path(args.keep or tempfile.mkdtemp(prefix="tae-cluster-bench-")).resolve()
    base, tree = work / "base", work / "tree"
    if not (base / "dvc.lock").is_file():
        shutil.rmtree(tree, ignore_errors=True)
        copy_repository(tree)
        run([sys.executable, "-m", "tae.cli", "compose", *TINY], tree)
        print(f"reproducing the cells upstream of tracking in {tree} (load {load()}) ...", flush=True)
        run(["dvc", "repro", "enhance", "enhance_trained"], tree)
        shutil.rmtree(base, ignore_errors=True)
        subprocess.run(["cp", "-a", str(tree), str(base)], check=True)  # -a keeps DVC's hard links and mtimes
    cluster = ["tae", "cluster", "cluster=local", f"cluster.jobs={args.jobs}", f"cluster.targets=[{','.join(TRACKING)}]"]
    ratios = []
    for round_ in range(args.repeat):
        times = {}
        order = ("serial", "cluster") if round_ % 2 == 0 else ("cluster", "serial")
        for name in order:
            shutil.rmtree(tree, ignore_errors=True)
            subprocess.run(["cp", "-a", str(base), str(tree)], check=True)
            before = load()
            times[name], cpu = run(["dvc", "repro", *TRACKING] if name == "serial" else cluster, tree)
            print(f"round {round_ + 1}: {name:7s} {times[name]:6.1f} s wall, {cpu:6.1f} s CPU   load before {before}, "
                  f"after {load()}", flush=True)
            shutil.rmtree(work / f"{name}-{round_}", ignore_errors=True)
            tree.rename(work / f"{name}-{round_}")
        serial, parallel = work / f"serial-{round_}", work / f"cluster-{round_}"
        same = boxes(serial) == boxes(parallel) and all(filecmp.cmp(serial / p, parallel / p, shallow=False)
                                                        for p in boxes(serial))
        clean = all("up to date" in subprocess.run(["dvc", "status", *TRACKING], cwd=t, env=env(), capture_output=True,
                                                   text=True).stdout for t in (serial, parallel))
        ratios.append(times["cluster"] / times["serial"])
        print(f"round {round_ + 1}: ratio {ratios[-1]:.2f} ({len(boxes(serial))} box files "
              f"{'identical' if same else 'DIFFERENT'}; `dvc status` of the tracking stages {'clean' if clean else 'NOT clean'} in both)")
        if not args.keep:
            shutil.rmtree(serial)
            shutil.rmtree(parallel)
    print(f"tracking cells, tae cluster with {args.jobs} local workers / serial dvc repro: "
          f"{', '.join(f'{r:.2f}' for r in ratios)} (mean {sum(ratios) / len(ratios):.2f}) on {os.cpu_count()} CPUs")
    if not args.keep:
        shutil.rmtree(work)
    return 0


if __name__ == "__main__":
    sys.exit(main())
