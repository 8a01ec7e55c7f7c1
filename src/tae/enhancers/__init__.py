"""Low-light enhancers: the ``Enhancer`` interface, a registry, and one module per method.

Every module in this package that defines an enhancer registers it with ``@register(name)``;
``discover()`` imports them all, so adding a method means adding one file.
"""

from __future__ import annotations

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
from tae.registry import import_modules

_DISCOVERED = False


def discover() -> dict[str, type[Enhancer]]:
    """Import every enhancer module so that all enhancers are registered; returns the registry."""
    global _DISCOVERED
    if not _DISCOVERED:
        import_modules(__name__, __path__, ("base",))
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
