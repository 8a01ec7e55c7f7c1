"""Every ``conf/enhancer/<name>.yaml`` instantiates its registered enhancer with its options."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from tae.enhancers import Enhancer, discover

CONF = Path(__file__).resolve().parents[1] / "conf" / "enhancer"


@pytest.mark.parametrize("path", sorted(CONF.glob("*.yaml")), ids=lambda p: p.stem)
def test_config_instantiates(path):
    cfg = OmegaConf.load(path)
    assert cfg._target_ == "tae.enhancers.load_enhancer" and cfg.name == path.stem and cfg.weights is None
    enhancer = instantiate(cfg)
    assert isinstance(enhancer, Enhancer) and enhancer.name == path.stem and not enhancer.training


def test_every_registered_enhancer_has_a_config():
    assert {p.stem for p in CONF.glob("*.yaml")} >= set(discover())
