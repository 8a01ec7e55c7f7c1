"""How fast LPAT's loss falls from scratch under one optimiser: validation loss and IoU every 25 steps.

    PYTHONPATH=src python benchmarks/tracker_optimiser.py sgd 0.005 [--steps 100]
    PYTHONPATH=src python benchmarks/tracker_optimiser.py adamw 1e-3

A plain loop over ``tae.training.tracker``'s pairs (NightSynth's daylight train frames, the
prepared ``data/prepared/synth``), network (the ``budget=cpu`` size unless given) and LPAT loss,
at a constant learning rate with gradient clipping at 10 and weight decay 1e-4, one thread, seed
0. Every 25 steps it prints the loss on 16 fixed held-out pairs and the mean IoU of the box at the
score map's maximum (``(softmax(cls2) + cls3) / 2``) with the pair's target, and the process's
CPU seconds so far.
"""

from __future__ import annotations

import argparse
import time

import torch

from tae.data import load_index
from tae.training.lpat import decoded_boxes
from tae.training.tracker import PairDataModule, build_network, training_rule


def best_box_iou(outputs: dict[str, torch.Tensor], target: torch.Tensor) -> float:
    score = (torch.softmax(outputs["cls2"], 1)[:, 1] + outputs["cls3"][:, 0]).reshape(len(target), -1) / 2
    best = score.argmax(1)
    box = decoded_boxes(outputs["loc"])[torch.arange(len(best)), best]
    w = (torch.min(box[:, 2], target[:, 2]) - torch.max(box[:, 0], target[:, 0])).clamp(min=0)
    h = (torch.min(box[:, 3], target[:, 3]) - torch.max(box[:, 1], target[:, 1])).clamp(min=0)
    inter = w * h
    area = (box[:, 2] - box[:, 0]).clamp(min=0) * (box[:, 3] - box[:, 1]).clamp(min=0)
    return float((inter / (area + (target[:, 2] - target[:, 0]) * (target[:, 3] - target[:, 1]) - inter)).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("optimiser", choices=("sgd", "adamw"))
    parser.add_argument("lr", type=float)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--index", default="data/prepared/synth/index.json")
    parser.add_argument("--network", default="0.25,64,128", help="backbone_width,head_channels,embed_channels")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    width, head, embed = args.network.split(",")
    rule = training_rule("lpat")
    data = PairDataModule(load_index(args.index), rule, {}, frames="high", batch_size=args.batch,
                          pairs_per_epoch=args.steps * args.batch, cache_frames=2000, val_repeats=8)
    net = build_network("lpat", {"backbone_width": float(width), "head_channels": int(head), "embed_channels": int(embed)})
    opt = (torch.optim.SGD(net.parameters(), lr=args.lr, momentum=0.9, weight_decay=1e-4) if args.optimiser == "sgd"
           else torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=1e-4))
    held = [{k: torch.as_tensor(v) for k, v in data.val_set[(0, i)].items()} for i in range(16)]
    val = {k: torch.stack([h[k] for h in held]) for k in held[0]}

    def evaluate() -> tuple[float, float]:
        net.eval()
        with torch.no_grad():
            out = net(val["template"], val["search"])
            loss = float(rule.loss(out, val)["loss"])
            iou = best_box_iou(out, val["bbox"])
        net.train()
        return loss, iou

    start = time.process_time()
    print("| step | CPU s | val loss | val IoU |\n|---:|---:|---:|---:|")
    print("| 0 | 0 | %.3f | %.3f |" % evaluate(), flush=True)
    for step, batch in enumerate(data.train_dataloader(), start=1):
        batch = {k: torch.as_tensor(v) for k, v in batch.items()}
        loss = rule.loss(net(batch["template"], batch["search"]), batch)["loss"]
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 10)
        opt.step()
        if step % 25 == 0:
            print(f"| {step} | {time.process_time() - start:.0f} | %.3f | %.3f |" % evaluate(), flush=True)


if __name__ == "__main__":
    main()
