"""Training a pysot-family tracker network with Lightning: pairs, the module, the backbone schedule.

* ``TRAINING_RULES``: the trackers ``tae train-tracker`` can train, each with its labels and loss
  (``tae.training.lpat.LPATTraining``) and its network;
* ``PairDataModule``: ``tae.training.pairs.PairDataset`` over a benchmark split's sequences, a
  held-out share of them for validation (fixed pairs every epoch);
* ``BackboneSchedule``: the official freeze/unfreeze (``build_opt_lr`` of ``tools/train.py``):
  before ``train_epoch`` the whole backbone is frozen with its BatchNorms in eval mode; from
  ``train_epoch`` on, ``train_layers`` train (their BatchNorms in train mode) and the optimiser's
  momentum starts afresh (the official code builds a new optimiser there). Layers outside
  ``train_layers`` never train; their BatchNorms stay in eval mode when there was a frozen phase and
  in train mode otherwise (the official behaviour of a run starting at or after ``TRAIN_EPOCH``);
* ``TrackerModule``: SGD over the network (``OptimConfig``: backbone at ``lr_scales.backbone``, the
  official ``LAYERS_LR``), the pysot warm-up + log schedule, gradient clipping, and the official
  skip of a step whose loss is NaN, infinite or above 1e4; dropout draws from a generator seeded by
  (seed, step), so a resumed run equals the uninterrupted one. ``loss_groups`` > 1 computes the
  forward pass and loss per group of the batch and averages them, as ``nn.DataParallel`` over that
  many GPUs did for the official runs (BatchNorm statistics per group).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import lightning as L
import numpy as np
import torch
from torch import nn

from tae.data import Benchmark
from tae.training.data import SampleDataModule, split_train_val
from tae.training.lpat import LPATTraining
from tae.training.module import OptimConfig, with_schedulers
from tae.training.pairs import PairConfig, PairDataset, sequence_tracks

BACKBONE_LAYERS = ("layer1", "layer2", "layer3", "layer4", "layer5")


def _lpat_network(architecture: dict[str, Any]) -> nn.Module:
    from tae.trackers.lpat import LPAT, LPATNet

    arch = {**LPAT.architecture, **architecture}
    return LPATNet(float(arch["backbone_width"]), int(arch["head_channels"]), int(arch["embed_channels"]))


TRAINING_RULES: dict[str, tuple[type, Any]] = {"lpat": (LPATTraining, _lpat_network)}
"""Tracker name → (its training rule class, a function building its network from architecture options)."""


def training_rule(name: str, **options: Any) -> Any:
    """The training rule of tracker ``name`` (``ValueError`` naming the trainable ones otherwise)."""
    if name not in TRAINING_RULES:
        raise ValueError(f"tracker {name!r} cannot be trained by tae train-tracker; trainable: {', '.join(sorted(TRAINING_RULES))}")
    return TRAINING_RULES[name][0](**options)


def build_network(name: str, architecture: dict[str, Any]) -> nn.Module:
    """Tracker ``name``'s network at ``architecture`` (the official size where a key is absent)."""
    training_rule(name)
    return TRAINING_RULES[name][1](architecture)


@dataclass(frozen=True)
class BackboneSchedule:
    """Which backbone layers train, and from which epoch (``BACKBONE.TRAIN_LAYERS`` / ``TRAIN_EPOCH``)."""

    train_layers: tuple[str, ...] = ("layer3", "layer4", "layer5")
    train_epoch: int = 10

    def __post_init__(self) -> None:
        object.__setattr__(self, "train_layers", tuple(self.train_layers))
        unknown = sorted(set(self.train_layers) - set(BACKBONE_LAYERS))
        if unknown:
            raise ValueError(f"backbone train_layers: unknown {unknown}; the backbone has {', '.join(BACKBONE_LAYERS)}")
        if self.train_epoch < 0:
            raise ValueError(f"backbone train_epoch must be >= 0, got {self.train_epoch}")

    def trains(self, layer: str, epoch: int) -> bool:
        return epoch >= self.train_epoch and layer in self.train_layers

    def apply(self, backbone: nn.Module, epoch: int, parameters: bool = True) -> None:
        """Set ``requires_grad`` (with ``parameters``) and the BatchNorm modes for ``epoch``."""
        for layer in BACKBONE_LAYERS:
            module = getattr(backbone, layer)
            trains = self.trains(layer, epoch)
            if parameters:
                for p in module.parameters():
                    p.requires_grad_(trains)
            bn_train = trains or (epoch >= self.train_epoch and self.train_epoch == 0)
            for m in module.modules():
                if isinstance(m, nn.BatchNorm2d):
                    m.train(bn_train)


def _split(batch: dict[str, torch.Tensor], groups: int) -> list[dict[str, torch.Tensor]]:
    n = len(batch["search"])
    size = math.ceil(n / groups)
    return [{k: v[i:i + size] for k, v in batch.items()} for i in range(0, n, size)]


class TrackerModule(L.LightningModule):
    """Trains ``network`` (attribute ``model``, so checkpoint keys are the official ones after the
    ``model.`` prefix, which the tracker's loader strips) with ``rule``'s loss."""

    def __init__(self, network: nn.Module, rule: Any, optim: OptimConfig | dict[str, Any],
                 backbone: BackboneSchedule | dict[str, Any] | None = None, loss_groups: int = 1,
                 seed: int = 0, hparams: dict[str, Any] | None = None) -> None:
        super().__init__()
        self.model = network
        self.rule = rule
        self.optim = optim if isinstance(optim, OptimConfig) else OptimConfig(**optim)
        self.schedule = backbone if isinstance(backbone, BackboneSchedule) else BackboneSchedule(**(backbone or {}))
        self.loss_groups = max(1, int(loss_groups))
        self.seed = int(seed)
        self.save_hyperparameters({"tracker": rule.name, "optim": asdict(self.optim), "backbone": asdict(self.schedule),
                                   "loss_groups": self.loss_groups, **(hparams or {})})

    @property
    def param_count(self) -> int:
        return sum(p.numel() for p in self.model.parameters())

    def image_logger(self, samples: Any, n: int) -> L.Callback | None:
        return None

    def losses(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The rule's loss terms, averaged over ``loss_groups`` groups of the batch."""
        parts = [self.rule.loss(self.model(part["template"], part["search"]), part) for part in _split(batch, self.loss_groups)]
        return {k: torch.stack([torch.as_tensor(p[k], dtype=torch.float32) for p in parts]).mean() for k in parts[0]}

    def _log_terms(self, stage: str, terms: dict[str, torch.Tensor], batch_size: int) -> None:
        for name, value in terms.items():
            self.log(f"{stage}/{name}", value.detach().float(), on_step=False, on_epoch=True, batch_size=batch_size,
                     sync_dist=True)
        if stage == "train":
            self.log("train_step/loss", terms["loss"].detach().float(), on_step=True, on_epoch=False, prog_bar=True,
                     batch_size=batch_size)

    def on_train_epoch_start(self) -> None:
        epoch = self.current_epoch
        self.schedule.apply(self.model.backbone, epoch)
        if epoch == self.schedule.train_epoch > 0:
            optimiser = self.optimizers()
            optimiser.optimizer.state.clear()  # the official code builds a new SGD here

    def on_train_batch_start(self, batch: Any, batch_idx: int) -> None:
        # Lightning puts every module in train mode around validation: frozen BatchNorms go back to eval
        self.schedule.apply(self.model.backbone, self.current_epoch, parameters=False)
        # dropout masks from (seed, step) alone: a resumed run draws those of the uninterrupted one
        torch.manual_seed(int(np.random.SeedSequence([self.seed, self.global_step]).generate_state(1)[0]))

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor | None:
        terms = self.losses(batch)
        self._log_terms("train", terms, len(batch["search"]))
        loss = float(terms["loss"].detach())
        if math.isnan(loss) or math.isinf(loss) or loss > 1e4:
            return None  # official `is_valid_number`: no step on this batch
        return terms["loss"]

    def validation_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        self._log_terms("val", self.losses(batch), len(batch["search"]))

    def configure_optimizers(self) -> Any:
        last = 10 ** 9  # every parameter that trains at some epoch joins its group now
        self.schedule.apply(self.model.backbone, max(last, self.schedule.train_epoch))
        optimiser = self.optim.build(self.model)
        self.schedule.apply(self.model.backbone, self.current_epoch if self._trainer is not None else 0)
        return with_schedulers(self, [optimiser], [self.optim])

    def configure_gradient_clipping(self, optimizer, gradient_clip_val=None, gradient_clip_algorithm=None) -> None:
        if self.optim.grad_clip:
            self.clip_gradients(optimizer, gradient_clip_val=self.optim.grad_clip, gradient_clip_algorithm="norm")


class PairDataModule(SampleDataModule):
    """Train/val pairs from ``benchmark``'s ``split``: every sequence's target, on its ``frames``
    (``low``: the benchmark's frames; ``high``: NightSynth's daylight rendering of them)."""

    def __init__(self, benchmark: Benchmark, rule: Any, pairs: PairConfig | dict[str, Any] | None = None,
                 split: str = "train", frames: str = "low", batch_size: int = 32, num_workers: int = 0,
                 pairs_per_epoch: int | None = None, val_fraction: float = 0.1, val_repeats: int = 8,
                 cache_frames: int = 0, seed: int = 0) -> None:
        self.pairs = pairs if isinstance(pairs, PairConfig) else PairConfig(**(pairs or {}))
        sequences = benchmark.split(split)
        if not sequences:
            raise ValueError(f"benchmark {benchmark.name}: split {split!r} has no sequences to train on")
        train, val = split_train_val(sequences, val_fraction, seed)
        self.train_sequences, self.val_sequences = train, val
        kw = {"cfg": self.pairs, "labeller": rule, "cache_frames": cache_frames}
        train_set = PairDataset([sequence_tracks(s, frames) for s in train], seed=seed, **kw)
        val_set = PairDataset([sequence_tracks(s, frames) for s in val], seed=seed + 1, repeats=val_repeats, **kw) if val else None
        super().__init__(train_set, val_set, batch_size, num_workers, pairs_per_epoch, seed)
