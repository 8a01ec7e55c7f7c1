"""The committed params files equal the composition of conf/, and every experiment composes and builds."""

from pathlib import Path

import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from tae.stages.compose import composed_yaml, pipeline_overrides
from tae.stages.config import compose

ROOT = Path(__file__).resolve().parents[1]
PIPELINES = sorted(p.parent for p in (ROOT / "pipelines").glob("*/compose.yaml"))
EXPERIMENTS = sorted(p.stem for p in (ROOT / "conf" / "experiment").glob("*.yaml"))
BUDGETS = sorted(p.stem for p in (ROOT / "conf" / "budget").glob("*.yaml"))


def test_root_params_yaml_is_the_composition_of_conf():
    assert (ROOT / "params.yaml").read_text() == composed_yaml([]), (
        "params.yaml is out of date with conf/: run `tae compose` (or `dvc exp run`) and commit params.yaml")


@pytest.mark.parametrize("folder", PIPELINES, ids=lambda p: p.name)
def test_pipeline_params_are_the_composition_of_their_overrides(folder):
    assert (folder / "params.yaml").read_text() == composed_yaml(pipeline_overrides(folder)), (
        f"{folder}/params.yaml is out of date: run `tae compose --pipeline {folder.relative_to(ROOT)}` and commit it")
    assert (folder / "dvc.yaml").resolve() == (ROOT / "dvc.yaml").resolve()


@pytest.mark.parametrize("overrides", [[f"experiment={e}"] for e in EXPERIMENTS] + [[f"budget={b}"] for b in BUDGETS],
                         ids=lambda o: o[0])
def test_every_experiment_composes_and_its_registries_instantiate(overrides):
    cfg = compose(overrides)
    for group in ("enhancers", "models"):
        for name, node in cfg[group].items():
            built = instantiate({**OmegaConf.to_container(node, resolve=True), "weights": None})
            assert built.name == node.name, f"{group}.{name}"
    for name, node in cfg.trackers.items():
        spec = OmegaConf.to_container(node, resolve=True)
        if "weights" in spec and spec["weights"] is None:  # a deep tracker port: the user gives its checkpoint
            with pytest.raises(Exception, match="tracker.weights is not set; it needs ") as err:
                instantiate(spec)
            assert name in str(err.value)
            continue
        if name in cfg.pipeline.trained_trackers:  # `tae train-tracker` writes it first
            assert spec["weights"] == f"{cfg.paths.models}/{name}/last.ckpt" and spec["options_from_checkpoint"]
            with pytest.raises(Exception, match="checkpoint file does not exist"):
                instantiate(spec)
            continue
        assert instantiate(spec).name == node.name
    pipeline = cfg.pipeline
    for key, registry in (("enhancers", "enhancers"), ("trained_enhancers", "enhancers"), ("models", "models"),
                          ("trackers", "trackers"), ("trained_trackers", "trackers"), ("benchmarks", "datasets"),
                          ("clean_benchmarks", "datasets")):
        missing = [n for n in pipeline[key] if n not in cfg[registry]]
        assert not missing, f"pipeline.{key} names {missing}, which are not in `{registry}`"
    for table in cfg.report.tables:
        assert set(table.get("enhancers") or []) <= set(pipeline.enhancers)
