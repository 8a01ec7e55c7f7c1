"""Reading PyTorch checkpoints safely and loading them strictly, for every network of the project.

``torch.load(weights_only=True)`` on the CPU, the usual containers (``state_dict``, ``model``, ...)
and wrapper prefixes (``module.``, ``enhancer.``) unwrapped, and strict loading whose error lists
the missing, unexpected and mismatched keys. Enhancers, trackers and the losses' frozen networks
all read their weights through this module.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from torch import nn

from tae.errors import UserError, unreadable_checkpoint

_WRAPPER_PREFIXES = ("module.", "enhancer.", "model.", "module.")
_CONTAINER_KEYS = ("state_dict", "params", "model_state_dict", "model", "net", "params_ema")


class CheckpointError(UserError, ValueError):
    """A checkpoint that cannot be read, or that does not fit the network it is loaded into."""


def _describe(obj: Any) -> str:
    if isinstance(obj, Mapping):
        keys = list(obj.keys())
        shown = ", ".join(map(str, keys[:8])) + (", ..." if len(keys) > 8 else "")
        return f"a mapping with {len(keys)} keys ({shown})"
    return f"an object of type {type(obj).__name__}"


def unwrap_state_dict(obj: Any, source: str | Path = "<checkpoint>") -> dict[str, torch.Tensor]:
    """Find the tensor state dict inside the usual checkpoint containers; strip ``module.``."""
    seen = 0
    while isinstance(obj, Mapping) and seen < 4:
        if obj and all(isinstance(v, torch.Tensor) for v in obj.values()):
            break
        inner = next((obj[k] for k in _CONTAINER_KEYS if k in obj and isinstance(obj[k], Mapping)), None)
        if inner is None:
            break
        obj, seen = inner, seen + 1
    if not isinstance(obj, Mapping) or not obj or not all(isinstance(v, torch.Tensor) for v in obj.values()):
        raise CheckpointError(f"{source}: no tensor state dict found; the file holds {_describe(obj)}")
    state = dict(obj)
    # DataParallel/DDP (``module.``) and training wrappers such as our Lightning ``EnhancerModule``
    # (``enhancer.``) or other repos' ``model.`` prefix every key; strip such a common prefix.
    for prefix in _WRAPPER_PREFIXES:
        if all(k.startswith(prefix) for k in state):
            state = {k[len(prefix):]: v for k, v in state.items()}
    return state


def load_checkpoint_file(path: str | Path) -> Any:
    """``torch.load(weights_only=True)`` on the CPU; :class:`CheckpointError` naming the file when it
    is missing, truncated or not a PyTorch checkpoint."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint file does not exist")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for truncated or foreign files
        raise CheckpointError(unreadable_checkpoint(path, err)) from None


def read_checkpoint(path: str | Path) -> dict[str, torch.Tensor]:
    """Load a checkpoint file (:func:`load_checkpoint_file`) and unwrap its state dict."""
    return unwrap_state_dict(load_checkpoint_file(path), Path(path))


def load_state_strict(
    module: nn.Module, state: Mapping[str, torch.Tensor], source: str | Path, kind: str = "enhancer"
) -> None:
    """``load_state_dict(strict=True)`` with an error listing missing/unexpected/mismatched keys.

    ``kind`` names what ``module`` is in the message (``enhancer``, ``tracker``)."""
    own = module.state_dict()
    missing = [k for k in own if k not in state]
    unexpected = [k for k in state if k not in own]
    mismatched = [
        f"{k} (checkpoint {tuple(state[k].shape)}, model {tuple(own[k].shape)})"
        for k in own
        if k in state and tuple(state[k].shape) != tuple(own[k].shape)
    ]
    if missing or unexpected or mismatched:
        parts = []
        for label, keys in (("missing", missing), ("unexpected", unexpected), ("shape mismatch", mismatched)):
            if keys:
                parts.append(f"{label} keys ({len(keys)}): " + ", ".join(keys[:10]) + (" ..." if len(keys) > 10 else ""))
        name = getattr(module, "name", type(module).__name__)
        described = f"; the file holds {_describe(state)}"
        raise CheckpointError(f"{source}: does not fit {kind} {name!r}: " + "; ".join(parts) + described)
    module.load_state_dict(dict(state), strict=True)
