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
