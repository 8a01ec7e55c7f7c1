"""LPAT's tracking AUC against training minutes and pairs, on NightSynth's daylight and night test frames.

Trains ``tae train-tracker tracker=lpat`` (the composed config plus the overrides given, ``budget=cpu``
by default) in a scratch folder, snapshots the network after every ``--every``-th epoch, then tracks
the test split with each snapshot on the daylight rendering (``high``) and on the night frames, and
prints a Markdown table: epoch, pairs seen, training wall-clock and CPU minutes, AUC by day and by
night (OPE preset ``v4r``), with the frame-1 box held (``static``) and CSRT on the same frames as
references. The prepared NightSynth must exist (``tae prepare dataset=synth`` or ``dvc repro prepare``).

    PYTHONPATH=src python benchmarks/tracker_training_curve.py [--every 2] [--threads 1] [override ...]

Timings depend on the machine and its load: the table gives ``uptime``'s load average with them.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import lightning as L
import numpy as np
import torch

from tae.data import load_index, read_frame
from tae.evaluation import Protocol
from tae.evaluation.ope import evaluate
from tae.stages.config import compose
from tae.stages.train_tracker import cpu_seconds, index_path, run, settings
from tae.trackers import make_tracker


class Snapshots(L.Callback):
    """Saves the network after every ``every``-th epoch with the time and pairs it took to get there."""

    def __init__(self, folder: Path, every: int, network: dict) -> None:
        self.folder, self.every, self.network = folder, every, network
        self.started = self.cpu_started = 0.0
        self.taken: list[dict] = []

    def on_fit_start(self, trainer: L.Trainer, module: L.LightningModule) -> None:
        self.started, self.cpu_started = time.perf_counter(), cpu_seconds()

    def on_train_epoch_end(self, trainer: L.Trainer, module: L.LightningModule) -> None:
        epoch = trainer.current_epoch + 1
        if epoch % self.every and epoch != trainer.max_epochs:
            return
        path = self.folder / f"epoch_{epoch:03d}.pt"
        state = {k: v.detach().clone() for k, v in module.model.state_dict().items()}
        torch.save({"hyper_parameters": {"tracker": "lpat", "network": self.network}, "state_dict": state}, path)
        self.taken.append({"epoch": epoch, "pairs": trainer.global_step * trainer.train_dataloader.batch_size,
                           "wall_min": (time.perf_counter() - self.started) / 60,
                           "cpu_min": (cpu_seconds() - self.cpu_started) / 60, "path": str(path)})


def track_split(make, sequences, frames: str) -> dict[str, np.ndarray]:
    """Boxes of the tracker ``make()`` on every sequence, on its night frames or its ``high`` rendering."""
    boxes = {}
    for seq in sequences:
        paths = seq.frames if frames == "night" else seq.extra_frames["high"]
        tracker = make()
        out = [tracker.init(read_frame(paths[0]), seq.gt[0])]
        out += [tracker.update(read_frame(p)) for p in paths[1:]]
        boxes[seq.name] = np.asarray(out)
    return boxes


def auc(sequences, boxes: dict[str, np.ndarray]) -> float:
    gt = {s.name: s.gt for s in sequences}
    return float(evaluate(gt, boxes, Protocol.preset("v4r"), n_bootstrap=0).scores()["auc"].mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of the tae config (budget=cpu by default)")
    parser.add_argument("--every", type=int, default=2, help="snapshot every n-th epoch (and the last)")
    parser.add_argument("--threads", type=int, default=None, help="torch threads while training (default: torch's)")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = parser.parse_args()
    load = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="tae_curve_") as tmp:
        folder = Path(tmp)
        cfg = compose(["tracker=lpat", "dataset=synth", "train_tracker.mlflow.enabled=false",
                       f"train_tracker.out_dir={folder}/model", f"train_tracker.metrics_file={folder}/train.json",
                       *args.overrides])
        tcfg = settings(cfg)
        network = {k: v for k, v in dict(cfg.train_tracker.network).items() if v is not None}
        from tae.trackers.lpat import LPAT

        network = {**LPAT.architecture, **network}
        if args.threads:
            torch.set_num_threads(args.threads)
        snapshots = Snapshots(folder, args.every, network)
        run(cfg, callbacks=(snapshots,))
        benchmark = load_index(index_path(cfg, tcfg))
        test = benchmark.split("test")
        torch.set_num_threads(1)
        references = {}
        for frames in ("day", "night"):
            kind = "night" if frames == "night" else "high"
            references[f"static/{frames}"] = auc(test, {s.name: np.repeat(s.gt[:1], len(s), axis=0) for s in test})
            references[f"csrt/{frames}"] = auc(test, track_split(lambda: make_tracker("csrt"), test, kind))
        rows = []
        for snap in snapshots.taken:
            make = lambda p=snap["path"]: make_tracker("lpat", weights=p, options_from_checkpoint=True)  # noqa: E731
            day = auc(test, track_split(make, test, "high"))
            night = auc(test, track_split(make, test, "night"))
            rows.append({**{k: v for k, v in snap.items() if k != "path"}, "auc_day": day, "auc_night": night})
    print(f"load average at start {load[0]:.2f}, at end {os.getloadavg()[0]:.2f}; "
          f"static box: day {references['static/day']:.3f}, night {references['static/night']:.3f}; "
          f"CSRT: day {references['csrt/day']:.3f}, night {references['csrt/night']:.3f}\n")
    print("| epoch | pairs | train min (wall) | train min (CPU) | AUC day | AUC night |")
    print("|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['epoch']} | {r['pairs']} | {r['wall_min']:.1f} | {r['cpu_min']:.1f} | {r['auc_day']:.3f} | {r['auc_night']:.3f} |")
    if args.json:
        args.json.write_text(json.dumps({"load": load, "references": references, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
