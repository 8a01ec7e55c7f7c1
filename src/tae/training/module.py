"""``EnhancerModule``: a LightningModule that trains ANY ``Enhancer`` with its own ``training_loss``.

* ``training_step`` / ``validation_step`` call ``enhancer.training_loss(batch)`` and log every
  returned term as ``train/<term>`` / ``val/<term>`` (``loss`` is the objective);
* validation also logs ``val/<name>`` for each entry of the optional hook
  ``enhancer.validation_metrics(batch) -> {name: scalar tensor}`` (TAE: mask inside/outside the
  box, objectness IoU/BCE, alpha, fusion weights);
* the optimiser comes from ``OptimConfig`` (adam | adamw | sgd, lr, betas/eps/momentum, weight
  decay, grad clip, an epoch-wise LR ``scheduler``); biases, normalisation parameters (every
  parameter with ``ndim <= 1``) and the names the enhancer lists in ``no_weight_decay()`` are put
  in a group without decay;
* ``OptimConfig.submodules`` gives named child modules their own optimiser (RUAS's denoiser: its
  own SGD stepped every 50th iteration); the module then optimises manually, one backward pass on
  ``loss`` per batch and each optimiser stepping on its own ``every``.

The enhancer is the ``enhancer`` attribute, so checkpoint keys are ``enhancer.<name>``, which
``tae.enhancers.load_enhancer`` strips.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field
from typing import Any

import lightning as L
import numpy as np
import torch

from tae.enhancers.base import Enhancer

OPTIMIZERS = ("adam", "adamw", "sgd")
SCHEDULERS = (None, "step", "cosine", "warmup_cosine", "warmup_log")


@dataclass(frozen=True)
class OptimConfig:
    """Optimiser settings (``grad_clip`` 0 or None disables clipping).

    ``scheduler`` (stepped once per epoch, factor on ``lr``): None = constant; ``step`` = times
    ``step_gamma`` every ``step_every`` epochs (StepLR); ``cosine`` = cosine from ``lr`` to
    ``eta_min`` over all epochs (CosineAnnealingLR, T_max = epochs); ``warmup_cosine`` = linear
    warmup ``lr * epoch / warmup_epochs`` (GradualWarmupScheduler, multiplier 1: epoch 0 runs at
    lr 0), then cosine to ``eta_min`` over the remaining epochs; ``warmup_log`` = pysot's
    ``WarmUPScheduler``: ``warmup_lr`` (start, end) in ``warmup_epochs`` geometric steps, then
    ``log_lr`` (start, end) log-spaced over the remaining epochs, each group at ``lr`` times that
    value over ``log_lr[0]`` (pysot's ``lr_spaces[epoch] * initial_lr / start_lr``).
    ``decay_biases``: one group, weight decay on every parameter (what
    ``optimizer(model.parameters(), weight_decay=...)`` in the baselines' code does). ``every``: step this optimiser on
    every ``every``-th iteration only (``submodules`` entries). ``submodules``: ``{child name:
    OptimConfig fields}``, optimised separately (their parameters leave the main optimiser).
    ``lr_scales``: ``{parameter-name prefix: factor}``, those parameters train at ``factor · lr``
    (the longest matching prefix wins; e.g. TAE's global ``alpha.logit`` under a short budget);
    nested mappings are dotted names (``{alpha: {logit: 30}}`` is ``alpha.logit``, what the
    override ``+train.optim.lr_scales.alpha.logit=30`` gives).
    """

    optimizer: str = "adamw"
    lr: float = 1.0e-4
    weight_decay: float = 1.0e-4
    grad_clip: float | None = 0.1
    betas: tuple[float, float] = (0.9, 0.999)
    eps: float = 1.0e-8
    momentum: float = 0.0
    scheduler: str | None = None
    step_every: int = 1
    step_gamma: float = 1.0
    warmup_epochs: int = 0
    eta_min: float = 0.0
    warmup_lr: tuple[float, float] = (0.005, 0.01)
    log_lr: tuple[float, float] = (0.01, 0.0001)
    decay_biases: bool = False
    every: int = 1
    submodules: dict[str, dict[str, Any]] = field(default_factory=dict)
    lr_scales: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {self.optimizer!r}")
        if self.scheduler not in SCHEDULERS:
            raise ValueError(f"scheduler must be one of {SCHEDULERS}, got {self.scheduler!r}")
        if self.every < 1 or self.step_every < 1:
            raise ValueError(f"every and step_every must be >= 1, got {self.every}, {self.step_every}")
        for key in ("betas", "warmup_lr", "log_lr"):
            object.__setattr__(self, key, tuple(float(b) for b in getattr(self, key)))
        object.__setattr__(self, "lr_scales", _flat_scales(self.lr_scales))
        for name, sub in self.submodules.items():
            if sub.get("submodules"):
                raise ValueError(f"submodule optimiser {name!r} cannot have submodules itself")
            OptimConfig(**sub)  # validate early

    def lr_factor(self, epoch: int, epochs: int) -> float:
        """The scheduler's multiplier on ``lr`` during ``epoch`` (0-based) of ``epochs``."""
        floor = self.eta_min / self.lr if self.lr else 0.0
        if self.scheduler == "step":
            return self.step_gamma ** (epoch // self.step_every)
        if self.scheduler == "cosine":
            return floor + (1.0 - floor) * (1.0 + math.cos(math.pi * epoch / max(epochs, 1))) / 2.0
        if self.scheduler == "warmup_cosine":
            if epoch < self.warmup_epochs:
                return epoch / self.warmup_epochs
            span = max(epochs - self.warmup_epochs, 1)
            return floor + (1.0 - floor) * (1.0 + math.cos(math.pi * (epoch - self.warmup_epochs) / span)) / 2.0
        if self.scheduler == "warmup_log":
            return float(self.lr_spaces(epochs)[min(epoch, epochs - 1)] / self.log_lr[0])
        return 1.0

    def lr_spaces(self, epochs: int) -> np.ndarray:
        """pysot's ``lr_spaces`` of ``warmup_log`` over ``epochs``: the warm-up's ``StepScheduler``
        (step 1, ``mult = (end / start) ** (1 / warmup_epochs)``), then ``LogScheduler``'s logspace."""
        warm = self.warmup_epochs
        if epochs - warm < 1:
            raise ValueError(f"scheduler warmup_log needs more epochs ({epochs}) than warmup_epochs ({warm})")
        start, end = self.warmup_lr
        mult = (end / start) ** (1.0 / warm) if warm else 1.0
        warmup = start * mult ** np.arange(warm)
        normal = np.logspace(math.log10(self.log_lr[0]), math.log10(self.log_lr[1]), epochs - warm)
        return np.concatenate([warmup, normal])

    def build(
        self, module: torch.nn.Module, no_decay_names: set[str] = frozenset(), exclude: set[int] = frozenset()
    ) -> torch.optim.Optimizer:
        """The optimiser over ``module``'s trainable parameters not in ``exclude`` (by ``id``)."""
        groups = parameter_groups(module, self.weight_decay, no_decay_names, exclude, self.decay_biases,
                                  self.lr_scales, self.lr)
        if self.optimizer == "sgd":
            return torch.optim.SGD(groups, lr=self.lr, momentum=self.momentum)
        cls = torch.optim.AdamW if self.optimizer == "adamw" else torch.optim.Adam
        return cls(groups, lr=self.lr, betas=self.betas, eps=self.eps)


def _flat_scales(scales: Any, prefix: str = "") -> dict[str, float]:
    out: dict[str, float] = {}
    for key, value in dict(scales).items():
        name = f"{prefix}{key}"
        if hasattr(value, "items"):
            out.update(_flat_scales(value, name + "."))
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0:
            out[name] = float(value)
        else:
            raise ValueError(f"optim.lr_scales.{name} must be a factor > 0, got {value!r}")
    return out


def parameter_groups(
    module: torch.nn.Module, weight_decay: float, no_decay_names: set[str] = frozenset(), exclude: set[int] = frozenset(),
    decay_biases: bool = False, lr_scales: dict[str, float] | None = None, lr: float = 1.0,
) -> list[dict]:
    """Parameter groups by (weight decay, lr factor): decayed weights, and biases / norm parameters /
    ``no_decay_names`` with no decay (one decayed group with ``decay_biases``); a parameter whose name
    starts with a ``lr_scales`` prefix gets that factor times ``lr`` (parameters whose ``id`` is in
    ``exclude`` are left out). Prefixes that match no parameter are ignored with a warning."""
    lr_scales = lr_scales or {}
    used: set[str] = set()
    groups: dict[tuple[float, float], list[torch.nn.Parameter]] = {}
    for name, p in module.named_parameters():
        if not p.requires_grad or id(p) in exclude:
            continue
        decay = weight_decay if decay_biases or not (p.ndim <= 1 or name in no_decay_names) else 0.0
        matches = [prefix for prefix in lr_scales if name == prefix or name.startswith(prefix + ".")]
        prefix = max(matches, key=len) if matches else None
        used.update(matches)
        groups.setdefault((decay, lr_scales[prefix] if prefix else 1.0), []).append(p)
    unused = sorted(set(lr_scales) - used)
    if unused:
        # one budget serves every variant (the HighlightNet Baseline has no alpha): say so, go on
        warnings.warn(f"optim.lr_scales: {', '.join(unused)} match no parameter of {type(module).__name__}; "
                      "ignored", stacklevel=2)
    return [{"params": params, "weight_decay": decay, **({"lr": lr * factor} if factor != 1.0 else {})}
            for (decay, factor), params in sorted(groups.items(), key=lambda kv: (-kv[0][0], kv[0][1]))]


def with_schedulers(module: L.LightningModule, optimisers: list[torch.optim.Optimizer], configs: list[OptimConfig]) -> Any:
    """``configure_optimizers``' return value: the optimisers with an epoch-wise ``LambdaLR`` for
    each config that has a ``scheduler`` (over the trainer's ``max_epochs``)."""
    epochs = module.trainer.max_epochs if module._trainer is not None and module.trainer.max_epochs else 1
    if epochs < 1 and any(cfg.scheduler for cfg in configs):
        raise ValueError("an epoch-wise LR scheduler needs a bounded number of epochs (set epochs, not only steps)")
    schedulers = [
        torch.optim.lr_scheduler.LambdaLR(opt, lambda e, c=cfg: c.lr_factor(e, max(epochs, 1)))
        for opt, cfg in zip(optimisers, configs, strict=True)
        if cfg.scheduler
    ]
    if len(optimisers) == 1 and not schedulers:
        return optimisers[0]
    return optimisers, schedulers


class EnhancerModule(L.LightningModule):
    """Wraps ``enhancer`` for training; ``enhancer_options`` are kept (plain) in ``hparams``."""

    def __init__(
        self, enhancer: Enhancer, optim: OptimConfig | dict[str, Any] | None = None, hparams: dict[str, Any] | None = None
    ) -> None:
        super().__init__()
        self.enhancer = enhancer
        self.optim = optim if isinstance(optim, OptimConfig) else OptimConfig(**(optim or {}))
        for name in self.optim.submodules:
            if not isinstance(getattr(enhancer, name, None), torch.nn.Module):
                raise ValueError(f"{enhancer.name}: optim.submodules names {name!r}, which is not a child module")
        # several optimisers stepping on their own schedules: Lightning's manual optimisation
        self.automatic_optimization = not self.optim.submodules
        # plain containers only: OmegaConf objects break weights_only checkpoint loading
        self.save_hyperparameters({"enhancer": enhancer.name, "optim": asdict(self.optim), **(hparams or {})})

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.enhancer(x)

    @property
    def param_count(self) -> int:
        """Parameters of the model being trained."""
        return self.enhancer.param_count

    def image_logger(self, samples: Any, n: int) -> L.Callback | None:
        """The per-epoch MLflow image grid of the first ``n`` samples of ``samples`` (a dataset)."""
        from tae.training.callbacks import ImageGridLogger

        return ImageGridLogger(torch.stack([samples[i]["low"] for i in range(n)])) if n else None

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
        if not self.automatic_optimization:
            self._manual_step(terms["loss"], batch_idx)
        return terms["loss"]

    def _configs(self) -> list[OptimConfig]:
        return [self.optim, *(OptimConfig(**sub) for sub in self.optim.submodules.values())]

    def _manual_step(self, loss: torch.Tensor, batch_idx: int) -> None:
        """One backward pass; optimiser k steps when the iteration count is a multiple of its ``every``."""
        iteration = self.current_epoch * self.trainer.num_training_batches + batch_idx + 1
        optimisers = self.optimizers()
        optimisers = optimisers if isinstance(optimisers, list) else [optimisers]
        for opt in optimisers:
            opt.zero_grad()
        self.manual_backward(loss)
        for k, (opt, cfg) in enumerate(zip(optimisers, self._configs(), strict=True)):
            if iteration % cfg.every:
                continue
            if cfg.grad_clip:
                self.clip_gradients(opt, gradient_clip_val=cfg.grad_clip, gradient_clip_algorithm="norm")
            # only the main optimiser's steps count as trainer.global_step (max_steps = iterations)
            opt.step() if k == 0 else opt.optimizer.step()

    def on_train_epoch_end(self) -> None:
        if not self.automatic_optimization:
            schedulers = self.lr_schedulers()
            for scheduler in schedulers if isinstance(schedulers, list) else [schedulers] if schedulers else []:
                scheduler.step()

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

    def configure_optimizers(self) -> Any:
        no_decay = set(getattr(self.enhancer, "no_weight_decay", lambda: set())())
        children = {name: getattr(self.enhancer, name) for name in self.optim.submodules}
        taken = {id(p) for child in children.values() for p in child.parameters()}
        optimisers = [self.optim.build(self.enhancer, no_decay, exclude=taken)]
        for name, cfg in zip(children, self._configs()[1:], strict=True):
            local = {n[len(name) + 1:] for n in no_decay if n.startswith(name + ".")}
            optimisers.append(cfg.build(children[name], local))
        return with_schedulers(self, optimisers, self._configs())

    def configure_gradient_clipping(self, optimizer, gradient_clip_val=None, gradient_clip_algorithm=None) -> None:
        # the clip lives in OptimConfig (the method's recipe), not in the trainer config
        if self.optim.grad_clip:
            self.clip_gradients(optimizer, gradient_clip_val=self.optim.grad_clip, gradient_clip_algorithm="norm")
