"""Trackers: the ``Tracker`` interface, a registry, and one module per tracker family.

Every module in this package that defines a tracker registers it with ``@register(name)``;
``discover()`` imports them all, so adding a family means adding one file. ``find(name)``
imports only until ``name`` is registered: the module named after it, then the torch-free
families, then the rest, so building an OpenCV tracker does not import torch.
"""

from __future__ import annotations

from tae.registry import import_modules
from tae.trackers.base import TRACKERS, Tracker, make_tracker, register

_DISCOVERED = False
_NOT_TRACKERS = ("base", "runner", "deep", "parity", "pysot_common")
_TORCH_FREE = ("opencv", "external", "static")


def discover() -> dict[str, type[Tracker]]:
    """Import every tracker module so that all trackers are registered; returns the registry."""
    global _DISCOVERED
    if not _DISCOVERED:
        import_modules(__name__, __path__, _NOT_TRACKERS)
        _DISCOVERED = True
    return TRACKERS


def find(name: str) -> type[Tracker] | None:
    """The tracker class registered as ``name``, importing as few modules as that needs; None if none."""
    if name not in TRACKERS and not _DISCOVERED:
        import_modules(__name__, __path__, _NOT_TRACKERS, first=(name, *_TORCH_FREE), until=lambda: name in TRACKERS)
    return TRACKERS.get(name)


__all__ = ["TRACKERS", "Tracker", "discover", "find", "make_tracker", "register"]
