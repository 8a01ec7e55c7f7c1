"""Shared test fixtures: the `../shared` folder (skips cleanly where it is absent); the hypothesis
profiles (``deterministic`` by default, ``HYPOTHESIS_PROFILE=explore`` for a fresh random search)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# the default suite draws the same examples every run; `explore` searches anew (and finds new edge cases)
settings.register_profile("deterministic", derandomize=True)
settings.register_profile("explore", derandomize=False, max_examples=500)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("TAE_SHARED_DIR", REPO_ROOT.parent / "shared"))


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The project's `shared/` folder of parity fixtures and real frames; skip when absent."""
    if not SHARED.is_dir():
        pytest.skip(f"shared fixtures not found at {SHARED} (set TAE_SHARED_DIR); users cloning the repo have none")
    return SHARED


def shared_path(*parts: str) -> Path:
    """A path under `shared/`, skipping the calling test when it does not exist."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared fixture {path} not found (set TAE_SHARED_DIR); users cloning the repo have none")
    return path
