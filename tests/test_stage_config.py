import os

from omegaconf import OmegaConf

from tae.stages.config import load_params


def test_params_overrides_select_registry_then_group_file_then_dotted(tmp_path, monkeypatch):
    conf = tmp_path / "conf"
    (conf / "enhancer").mkdir(parents=True)
    (conf / "config.yaml").write_text("defaults: [_self_]\n")
    (conf / "enhancer" / "gamma.yaml").write_text("name: gamma\ngamma: 0.5\n")
    monkeypatch.setenv("TAE_CONFIG_DIR", str(conf))
    params = tmp_path / "params.yaml"
    OmegaConf.save(
        OmegaConf.create({"seed": 0, "enhancer": {"name": "none"}, "enhancers": {"tae": {"name": "tae", "weights": "m.ckpt"}}}),
        params,
    )
    cfg = load_params(params, ["enhancer=tae", "seed=3"])
    assert cfg.enhancer.weights == "m.ckpt" and cfg.seed == 3
    assert load_params(params, ["enhancer=gamma"]).enhancer.gamma == 0.5
    assert load_params(params, ["enhancer.name=x"]).enhancer.name == "x"


def _write_seed(cfg):
    from pathlib import Path

    Path(cfg.paths.metrics).mkdir(parents=True, exist_ok=True)
    (Path(cfg.paths.metrics) / f"seed{cfg.seed}.txt").write_text(str(os.getpid()))


def test_multirun_sweeps_with_the_joblib_launcher(tmp_path, monkeypatch):
    from tae.stages.command import stage_main

    monkeypatch.chdir(tmp_path)
    argv = ["-m", "seed=1,2", "launcher=joblib", f"paths.metrics={tmp_path}/out", f"hydra.sweep.dir={tmp_path}/sweep"]
    assert stage_main(_write_seed, argv, "probe") == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["seed1.txt", "seed2.txt"]
