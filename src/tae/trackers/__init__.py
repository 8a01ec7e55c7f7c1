"""Trackers: the ``Tracker`` interface, a registry, and one module per tracker family.

Every module in this package that defines a tracker registers it with ``@register(name)``;
``discover()`` imports them all, so adding a family means adding one file.
"""

from __future__ import annotations

import importlib
import pkgutil

from tae.trackers.base import TRACKERS, Tracker, make_tracker, register

_DISCOVERED = False
_NOT_TRACKERS = ("base", "runner")


def discover() -> dict[str, type[Tracker]]:
    """Import every tracker module so that all trackers are registered; returns the registry."""
    global _DISCOVERED
    if not _DISCOVERED:
        for info in pkgutil.iter_modules(__path__):
            if not info.name.startswith("_") and info.name not in _NOT_TRACKERS:
                importlib.import_module(f"{__name__}.{info.name}")
        _DISCOVERED = True
    return TRACKERS


__all__ = ["TRACKERS", "Tracker", "discover", "make_tracker", "register"]
