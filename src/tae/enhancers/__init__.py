"""Low-light enhancers: the ``Enhancer`` interface, a registry, and one module per method.

Every module in this package that defines an enhancer registers it with ``@register(name)``;
``discover()`` imports them all, so adding a method means adding one file.
"""

from __future__ import annotations

import importlib
import pkgutil

from tae.enhancers.base import (
    ENHANCERS,
    CheckpointError,
    Enhancer,
    load_enhancer,
    load_state_strict,
    pad_to_multiple,
    read_checkpoint,
    register,
    unwrap_state_dict,
)

_DISCOVERED = False


def discover() -> dict[str, type[Enhancer]]:
    """Import every enhancer module so that all enhancers are registered; returns the registry."""
    global _DISCOVERED
    if not _DISCOVERED:
        for info in pkgutil.iter_modules(__path__):
            if not info.name.startswith("_") and info.name != "base":
                importlib.import_module(f"{__name__}.{info.name}")
        _DISCOVERED = True
    return ENHANCERS


__all__ = [
    "ENHANCERS",
    "CheckpointError",
    "Enhancer",
    "discover",
    "load_enhancer",
    "load_state_strict",
    "pad_to_multiple",
    "read_checkpoint",
    "register",
    "unwrap_state_dict",
]
