"""``EnhancerModule``: a LightningModule that trains ANY ``Enhancer`` with its own ``training_loss``.

* ``training_step`` / ``validation_step`` call ``enhancer.training_loss(batch)`` and log every
  returned term as ``train/<term>`` / ``val/<term>`` (``loss`` is the objective);
* validation also logs ``val/<name>`` for each entry of the optional hook
  ``enhancer.validation_metrics(batch) -> {name: scalar tensor}`` (TAE: mask inside/outside the
  box, objectness IoU/BCE, alpha, fusion weights);
* the optimiser comes from ``OptimConfig`` (adam | adamw, lr, weight decay, grad clip); biases,
  normalisation parameters (every parameter with ``ndim <= 1``) and the names the enhancer lists
  in ``no_weight_decay()`` are put in a group without decay.

The enhancer is the ``enhancer`` attribute, so checkpoint keys are ``enhancer.<name>``, which
``tae.enhancers.load_enhancer`` strips.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import lightning as L
import torch

from tae.enhancers.base import Enhancer

OPTIMIZERS = ("adam", "adamw")


@dataclass(frozen=True)
class OptimConfig:
    """Optimiser settings (``grad_clip`` 0 or None disables clipping)."""

    optimizer: str = "adamw"
    lr: float = 1.0e-4
    weight_decay: float = 1.0e-4
    grad_clip: float | None = 0.1
    betas: tuple[float, float] = (0.9, 0.999)

    def __post_init__(self) -> None:
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {self.optimizer!r}")
        object.__setattr__(self, "betas", tuple(float(b) for b in self.betas))


def parameter_groups(module: torch.nn.Module, weight_decay: float, no_decay_names: set[str] = frozenset()) -> list[dict]:
    """Two groups: decayed weights, and biases / norm parameters / ``no_decay_names`` with no decay."""
    decay, plain = [], []
    for name, p in module.named_parameters():
        if not p.requires_grad:
            continue
        (plain if p.ndim <= 1 or name in no_decay_names else decay).append(p)
    groups = [{"params": decay, "weight_decay": weight_decay}, {"params": plain, "weight_decay": 0.0}]
    return [g for g in groups if g["params"]]


class EnhancerModule(L.LightningModule):
    """Wraps ``enhancer`` for training; ``enhancer_options`` are kept (plain) in ``hparams``."""

    def __init__(
        self, enhancer: Enhancer, optim: OptimConfig | dict[str, Any] | None = None, hparams: dict[str, Any] | None = None
    ) -> None:
        super().__init__()
        self.enhancer = enhancer
        self.optim = optim if isinstance(optim, OptimConfig) else OptimConfig(**(optim or {}))
        # plain containers only: OmegaConf objects break weights_only checkpoint loading
        self.save_hyperparameters({"enhancer": enhancer.name, "optim": asdict(self.optim), **(hparams or {})})

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.enhancer(x)

    def _log_terms(self, stage: str, terms: dict[str, torch.Tensor], batch_size: int) -> None:
        # epoch means under the plain names (train/loss_exp, val/loss, ...); the step-wise
        # objective additionally as train_step/loss for the learning curve
        for name, value in terms.items():
            self.log(f"{stage}/{name}", value.detach().float(), on_step=False, on_epoch=True,
                     batch_size=batch_size, sync_dist=True)
        if stage == "train":
            self.log("train_step/loss", terms["loss"].detach().float(), on_step=True, on_epoch=False,
                     prog_bar=True, batch_size=batch_size)

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        terms = self.enhancer.training_loss(batch)
        self._log_terms("train", terms, batch["low"].shape[0])
        return terms["loss"]

    def validation_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        terms = dict(self.enhancer.training_loss(batch))
        hook = getattr(self.enhancer, "validation_metrics", None)
        if hook is not None:
            extra = hook(batch)
            clash = sorted(set(extra) & set(terms))
            if clash:
                raise KeyError(f"{self.enhancer.name}: validation_metrics repeats loss terms {clash}")
            terms.update(extra)
        self._log_terms("val", terms, batch["low"].shape[0])

    def configure_optimizers(self) -> torch.optim.Optimizer:
        no_decay = getattr(self.enhancer, "no_weight_decay", lambda: set())()
        groups = parameter_groups(self.enhancer, self.optim.weight_decay, set(no_decay))
        cls = torch.optim.AdamW if self.optim.optimizer == "adamw" else torch.optim.Adam
        return cls(groups, lr=self.optim.lr, betas=self.optim.betas)

    def configure_gradient_clipping(self, optimizer, gradient_clip_val=None, gradient_clip_algorithm=None) -> None:
        # the clip lives in OptimConfig (the method's recipe), not in the trainer config
        if self.optim.grad_clip:
            self.clip_gradients(optimizer, gradient_clip_val=self.optim.grad_clip, gradient_clip_algorithm="norm")
