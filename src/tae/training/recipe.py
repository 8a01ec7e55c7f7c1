"""An enhancer's published ``training_recipe`` as settings of the ``train`` config node.

``recipe_settings(enhancer)`` returns the part of a ``train`` node the recipe fixes:
``epochs`` / ``steps`` / ``batch_size``; ``data.crop_size`` and ``data.sample_mode``
(``full_frame`` where the official loader resizes whole images: ``crop: resize``,
``resize_not_crop``, or no crop at all; ``random_crop`` for the random patches of the other
ports; left to the config for methods that train on target boxes); ``optim`` (optimiser, lr,
betas, eps, momentum, weight decay, clip, scheduler) and ``optim.submodules`` for recipe entries
naming a child module with its own optimiser (RUAS's ``denoise_net``).

Mapping notes: ``lr_decay {every_epochs, gamma}`` is ``scheduler: step``;
``warmup_cosine_restart`` (HVI-CIDNet: ``GradualWarmupScheduler`` then one
``CosineAnnealingRestartLR`` period to ``eta_min``) is ``warmup_cosine``. The ports decay every
parameter (``optimizer(model.parameters(), weight_decay=...)`` in their code): ``decay_biases``,
unless the enhancer declares its own ``no_weight_decay()`` grouping (TAE).
"""

from __future__ import annotations

from typing import Any

from torch import nn

from tae.enhancers.base import Enhancer

OPTIM_KEYS = ("optimizer", "lr", "weight_decay", "grad_clip", "betas", "eps", "momentum", "warmup_epochs", "eta_min", "every")
SCHEDULER_ALIASES = {"warmup_cosine_restart": "warmup_cosine"}


def recipe_optim(recipe: dict[str, Any], decay_biases: bool) -> dict[str, Any]:
    """The ``OptimConfig`` fields of one optimiser's recipe entries."""
    optim = {k: (list(v) if isinstance(v, tuple) else v) for k, v in recipe.items() if k in OPTIM_KEYS}
    scheduler = recipe.get("scheduler")
    if recipe.get("lr_decay"):
        scheduler = "step"
        optim["step_every"] = int(recipe["lr_decay"]["every_epochs"])
        optim["step_gamma"] = float(recipe["lr_decay"]["gamma"])
    if scheduler:
        optim["scheduler"] = SCHEDULER_ALIASES.get(scheduler, scheduler)
    optim["decay_biases"] = decay_biases
    return optim


def recipe_settings(enhancer: Enhancer) -> dict[str, Any]:
    """The ``train``-node settings of ``enhancer.training_recipe`` (see the module docstring)."""
    recipe = dict(enhancer.training_recipe)
    if not recipe:
        return {}
    settings: dict[str, Any] = {k: recipe[k] for k in ("epochs", "steps", "batch_size") if recipe.get(k) is not None}
    if "steps" in settings and "epochs" not in settings:
        settings["epochs"] = None  # an iteration budget (RUAS): no epoch bound from elsewhere
    data: dict[str, Any] = {}
    if recipe.get("crop_size"):
        data["crop_size"] = int(recipe["crop_size"])
    if recipe.get("crop") == "resize" or recipe.get("resize_not_crop") or recipe.get("crop_size", 0) is None:
        data["sample_mode"] = "full_frame"
    elif "box" not in enhancer.training_inputs:
        data["sample_mode"] = "random_crop"
    settings["data"] = data
    decay_biases = not hasattr(enhancer, "no_weight_decay")
    optim = recipe_optim(recipe, decay_biases)
    optim["submodules"] = {
        name: recipe_optim(value, decay_biases)
        for name, value in recipe.items()
        if isinstance(value, dict) and isinstance(getattr(enhancer, name, None), nn.Module)
    }
    settings["optim"] = optim
    return settings
