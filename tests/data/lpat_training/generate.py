"""Regenerate the LPAT training fixtures of this folder by running the official modules on CPU.

    pip install yacs          # the official config system (not a dependency of tae)
    git clone https://github.com/vision4robotics/LPAT /tmp/LPAT   # or any checkout of it
    python tests/data/lpat_training/generate.py /tmp/LPAT [--shared ../shared]

The official code is imported from the given path (``pysot`` under it) and never copied: its
``.cuda()`` calls are redirected to the CPU at run time (``torch.Tensor.cuda`` and
``nn.Module.cuda`` become the identity) and ``np.float`` (gone from numpy 2) is aliased to
``float``. What it writes (plain arrays, loadable with ``np.load`` / ``json``):

* ``labels.npz``: ``AnchorTarget().get(Corner(*box), 11)`` for boxes of the official crop
  geometry and edge cases, ``np.random.seed(seed)`` before each;
* ``augment.npz``: ``Augmentation(...)(image, Corner(*box), size, gray)`` on one image for the
  template and search settings of the yaml and a blur/flip case, ``np.random.seed(seed)`` before each;
* ``loss.npz``: ``ModelBuilder.forward`` with its backbone and head replaced by given outputs
  (``loc``, ``cls2``, ``cls3``; 4 samples, ``BATCH_SIZE // NUM_GPU = 4``) and the labels of
  ``labels.npz``'s first 4 boxes: ``total_loss``, ``cls_loss``, ``loc_loss`` and their gradients;
* ``forward.npz`` (with ``--shared``): the whole ``ModelBuilder.forward`` in train mode (dropout
  off) on 2 crops (``expand``-ed from the stored small images) with the labels of boxes 4 and 5
  and the procedural weights of ``shared/parity/trackers/lpat/spec.json``;
* ``schedule.json``: ``build_lr_scheduler``'s ``lr_spaces`` for the yaml's 70 epochs, and what
  ``build_opt_lr(model, epoch)`` sets (group learning rates, trainable backbone parameters,
  BatchNorms in train mode) in a run from epoch 0 at epochs 0 and 10, and in a run starting at 10;
* ``meta.json``: the official commit, the config and what each file holds.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

HERE = Path(__file__).resolve().parent
LABEL_KEYS = ("label_cls2", "labelxff", "labelcls3", "weightxff")


def official(path: Path):
    """Import the official modules from ``path`` with CUDA redirected to the CPU."""
    torch.Tensor.cuda = lambda self, *a, **k: self
    torch.nn.Module.cuda = lambda self, *a, **k: self
    np.float = float  # removed in numpy 2; the official augmentation casts with it
    sys.path.insert(0, str(path))
    from pysot.core.config import cfg

    cfg.merge_from_file(str(path / "experiments" / "config.yaml"))
    cfg.TRAIN.BATCH_SIZE, cfg.TRAIN.NUM_GPU = 8, 2  # getcentercuda allocates BATCH_SIZE // NUM_GPU rows
    import pysot.datasets.anchortarget as anchortarget
    import pysot.datasets.augmentation as augmentation
    import pysot.models.model_builder as model_builder
    import pysot.utils.bbox as bbox
    import pysot.utils.lr_scheduler as lr_scheduler

    return cfg, anchortarget, augmentation, model_builder, bbox, lr_scheduler


def label_boxes() -> np.ndarray:
    """Targets as the official crops place them (~64 px at the centre, shifted up to 64 px and
    scaled by up to 18 %) plus edge cases: at the crop border, tiny, large, off-centre."""
    rng = np.random.RandomState(7)
    boxes = []
    for _ in range(40):
        w, h = 64 * np.exp(rng.uniform(-0.8, 0.8, 2))
        cx, cy = 143 + rng.uniform(-64, 64, 2)
        boxes.append([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2])
    boxes += [[0.0, 0.0, 70.0, 60.0], [240.0, 250.0, 286.0, 286.0], [100.0, 110.0, 180.0, 170.0],
              [10.0, 130.0, 280.0, 160.0], [130.0, 5.0, 150.0, 280.0], [-20.0, -30.0, 60.0, 40.0],
              [111.0, 111.0, 175.0, 175.0], [95.0, 95.0, 191.0, 191.0]]
    return np.asarray(boxes)


def make_labels(anchortarget, bbox) -> dict[str, np.ndarray]:
    kept, seeds, maps = [], [], {k: [] for k in LABEL_KEYS}
    for seed, box in enumerate(label_boxes()):
        np.random.seed(seed)
        try:
            out = anchortarget.AnchorTarget().get(bbox.Corner(*box), 11)
        except ValueError:  # a zero ramp radius: min() of an empty array in the official code
            continue
        kept.append(box)
        seeds.append(seed)
        for key, value in zip(LABEL_KEYS, out):
            maps[key].append(value)
    return {"boxes": np.asarray(kept), "seeds": np.asarray(seeds), **{k: np.stack(v) for k, v in maps.items()}}


AUGMENT_CASES = (  # shift, scale, blur, flip, color, size, gray, box (x1, y1, x2, y2) in the 63² image
    (4, 0.05, 0.0, 0.0, 1.0, 31, False, (20.0, 22.0, 42.0, 40.0)),
    (64, 0.18, 0.2, 0.0, 1.0, 47, False, (18.0, 20.0, 44.0, 41.0)),
    (8, 0.18, 1.0, 1.0, 0.0, 47, True, (18.0, 20.0, 44.0, 41.0)),
)


def make_augment(augmentation) -> dict[str, np.ndarray]:
    import cv2

    rng = np.random.RandomState(3)
    image = cv2.GaussianBlur((rng.rand(63, 63, 3) * 255).astype(np.uint8), (5, 5), 1.5)
    out: dict[str, np.ndarray] = {"image": image}
    for i, (shift, scale, blur, flip, color, size, gray, box) in enumerate(AUGMENT_CASES):
        for seed in range(4):
            np.random.seed(100 * i + seed)
            crop, new_box = augmentation.Augmentation(shift, scale, blur, flip, color)(image, augmentation.Corner(*box),
                                                                                        size, gray=gray)
            out[f"case{i}_seed{seed}_crop"] = np.asarray(crop, dtype=np.float32)
            out[f"case{i}_seed{seed}_box"] = np.asarray(new_box, dtype=np.float64)
    return out


def _stub(function):
    class Stub(torch.nn.Module):
        def forward(self, *args):
            return function(*args)

    return Stub()


def make_loss(model_builder, labels: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    g = torch.Generator().manual_seed(0)
    loc = (torch.rand(4, 4, 11, 11, generator=g) * 2.4 - 1.2).requires_grad_()
    cls2 = torch.randn(4, 2, 11, 11, generator=g).requires_grad_()
    cls3 = torch.randn(4, 1, 11, 11, generator=g).requires_grad_()
    batch = {k: torch.from_numpy(labels[k][:4]) for k in LABEL_KEYS}
    model = model_builder.ModelBuilder()
    model.backbone = _stub(lambda x: None)
    model.grader = _stub(lambda xf, zf: (loc * 1.0, cls2, cls3))  # a copy: the official decoder clamps in place
    out = model({**batch, "template": torch.zeros(1), "search": torch.zeros(1), "bbox": torch.zeros(1)})
    out["total_loss"].backward()
    return {"loc": loc.detach().numpy(), "cls2": cls2.detach().numpy(), "cls3": cls3.detach().numpy(),
            **{k: float(v) for k, v in out.items()},
            "grad_loc": loc.grad.numpy(), "grad_cls2": cls2.grad.numpy(), "grad_cls3": cls3.grad.numpy()}


def expand(images: np.ndarray, size: int) -> np.ndarray:
    """Nearest-neighbour upsampling of ``(B, s, s, 3)`` to ``size``² (integer indexing, exact everywhere)."""
    index = np.arange(size) * images.shape[1] // size
    return images[:, index][:, :, index]


def make_forward(model_builder, labels: dict[str, np.ndarray], shared: Path) -> dict[str, np.ndarray]:
    spec = importlib.util.spec_from_file_location("procedural", shared / "parity" / "procedural.py")
    procedural = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(procedural)
    model = model_builder.ModelBuilder()
    model.load_state_dict(procedural.state_dict_from_spec(shared / "parity" / "trackers" / "lpat" / "spec.json"), strict=True)
    model.train()
    for m in model.modules():  # dropout off: the only randomness of the forward pass
        if isinstance(m, (torch.nn.Dropout, torch.nn.MultiheadAttention)):
            m.eval()
    rng = np.random.RandomState(5)
    template_small = (rng.rand(2, 32, 32, 3) * 255).astype(np.uint8)
    search_small = (rng.rand(2, 72, 72, 3) * 255).astype(np.uint8)
    template, search = expand(template_small, 127), expand(search_small, 287)
    batch = {k: torch.from_numpy(labels[k][4:6]) for k in LABEL_KEYS}
    data = {**batch, "template": torch.from_numpy(np.ascontiguousarray(template.transpose(0, 3, 1, 2), np.float32)),
            "search": torch.from_numpy(np.ascontiguousarray(search.transpose(0, 3, 1, 2), np.float32)),
            "bbox": torch.zeros(2, 4)}
    from pysot.core.config import cfg

    cfg.TRAIN.BATCH_SIZE, cfg.TRAIN.NUM_GPU = 2, 1
    out = model(data)
    cfg.TRAIN.BATCH_SIZE, cfg.TRAIN.NUM_GPU = 8, 2
    return {"template_small": template_small, "search_small": search_small, **{k: float(v) for k, v in out.items()}}


def make_schedule(cfg, model_builder, lr_scheduler, path: Path) -> dict:
    spec = importlib.util.spec_from_file_location("official_train", path / "tools" / "train.py")
    saved = sys.argv
    sys.argv = ["train.py"]  # its argparse runs at import
    try:
        train = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(train)
    finally:
        sys.argv = saved
    optimiser = torch.optim.SGD([torch.nn.Parameter(torch.zeros(1))], lr=0.1)
    spaces = lr_scheduler.build_lr_scheduler(optimiser, epochs=cfg.TRAIN.EPOCH).lr_spaces
    def state(model, opt) -> dict:
        return {
            "group_lrs": [float(g["lr"]) for g in opt.param_groups],
            "trainable_backbone": sorted(n for n, p in model.backbone.named_parameters() if p.requires_grad),
            "backbone_bn_train": sorted(n for n, m in model.backbone.named_modules()
                                        if isinstance(m, torch.nn.BatchNorm2d) and m.training),
        }

    states = {}
    model = model_builder.ModelBuilder().train()  # one run from epoch 0: frozen, then unfrozen at TRAIN_EPOCH
    for epoch in (0, cfg.BACKBONE.TRAIN_EPOCH):
        opt, scheduler = train.build_opt_lr(model, epoch)
        scheduler.step(epoch)
        states[f"run_from_0/epoch_{epoch}"] = state(model, opt)
    model = model_builder.ModelBuilder().train()  # a run starting at TRAIN_EPOCH (the yaml's START_EPOCH 30 is one)
    opt, scheduler = train.build_opt_lr(model, cfg.BACKBONE.TRAIN_EPOCH)
    scheduler.step(cfg.BACKBONE.TRAIN_EPOCH)
    states[f"run_from_{cfg.BACKBONE.TRAIN_EPOCH}/epoch_{cfg.BACKBONE.TRAIN_EPOCH}"] = state(model, opt)
    return {"epochs_total": int(cfg.TRAIN.EPOCH), "train_epoch": int(cfg.BACKBONE.TRAIN_EPOCH),
            "lr_spaces": [float(v) for v in spaces], "after_build_opt_lr": states}


def commit_of(path: Path, given: str | None) -> str:
    if given:
        return given
    try:
        return subprocess.run(["git", "-C", str(path), "rev-parse", "HEAD"], check=True, capture_output=True,
                              text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        raise SystemExit(f"{path} is not a git checkout: give the official commit with --commit") from None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("official", type=Path, help="a checkout of vision4robotics/LPAT (the folder holding pysot/)")
    parser.add_argument("--commit", help="the checkout's commit (default: git rev-parse HEAD in it)")
    parser.add_argument("--shared", type=Path, default=None, help="the shared/ folder (procedural weights) for forward.npz")
    parser.add_argument("--out", type=Path, default=HERE)
    args = parser.parse_args()
    commit = commit_of(args.official, args.commit)
    torch.manual_seed(0)
    torch.set_num_threads(1)
    cfg, anchortarget, augmentation, model_builder, bbox, lr_scheduler = official(args.official.resolve())
    labels = make_labels(anchortarget, bbox)
    np.savez_compressed(args.out / "labels.npz", **labels)
    np.savez_compressed(args.out / "augment.npz", **make_augment(augmentation))
    np.savez_compressed(args.out / "loss.npz", **make_loss(model_builder, labels))
    files = ["labels.npz", "augment.npz", "loss.npz", "schedule.json"]
    if args.shared is not None:
        np.savez_compressed(args.out / "forward.npz", **make_forward(model_builder, labels, args.shared))
        files.append("forward.npz")
    (args.out / "schedule.json").write_text(json.dumps(make_schedule(cfg, model_builder, lr_scheduler, args.official),
                                                       indent=1) + "\n")
    meta = {"official_repo": "github.com/vision4robotics/LPAT", "official_commit": commit,
            "config": "experiments/config.yaml over pysot/core/config.py (TRAIN.BATCH_SIZE 8, NUM_GPU 2 for loss.npz)",
            "files": files, "augment_cases": [list(c) for c in AUGMENT_CASES], "torch": torch.__version__,
            "numpy": np.__version__}
    (args.out / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
    print(f"wrote {', '.join(files)} and meta.json to {args.out} (official commit {commit})")


if __name__ == "__main__":
    main()
