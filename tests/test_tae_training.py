"""TAE training: crop sampling, optimiser groups, the train stage with MLflow, resume, variants."""

from __future__ import annotations

import json
from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch

from tae.data import load_index
from tae.enhancers import load_enhancer
from tae.stages.config import compose
from tae.training import CropConfig, CropDataset, EnhancerDataModule, EnhancerModule, EpochSampler, fit
from tae.training.module import OptimConfig, parameter_groups
from toy_benchmark import build_toy_benchmark

REPO = Path(__file__).resolve().parents[1]
torch.set_num_threads(1)


@pytest.fixture(scope="module")
def toy(tmp_path_factory) -> Path:
    return build_toy_benchmark(tmp_path_factory.mktemp("toy") / "toy", with_high=True)


def _bright_centroid(img: torch.Tensor) -> np.ndarray:
    lum = img.mean(0).numpy()
    ys, xs = np.nonzero(lum > lum.max() * 0.6)
    return np.array([xs.mean() + 0.5, ys.mean() + 0.5])


@pytest.mark.parametrize("mode", ["search_crop", "full_frame"])
def test_crop_box_follows_the_target(toy, mode):
    bench = load_index(toy)
    ds = CropDataset(bench.split("train"), CropConfig(sample_mode=mode, crop_size=64, hflip=0.5), ("low", "box", "high"))
    for i in range(len(ds)):
        sample = ds[(0, i)]
        assert sample["low"].shape == (3, 64, 64) and sample["high"].shape == (3, 64, 64)
        box = sample["box"].numpy()
        if np.isnan(box).all():
            continue
        centre = box[:2] + box[2:] / 2
        # the bright target sits at the warped box in the low and in the paired high frame alike
        assert np.abs(_bright_centroid(sample["low"]) - centre).max() < 0.15 * box[2:].max() + 1.5
        assert np.abs(_bright_centroid(sample["high"]) - centre).max() < 0.15 * box[2:].max() + 1.5
    assert len(ds) == 3 * 6


def test_search_crop_scale_matches_pysot_context(toy):
    bench = load_index(toy)
    seq = bench.split("train")[0]
    cfg = CropConfig(crop_size=127, scale_jitter=0.0, shift_jitter=0.0, hflip=0.0, context=1.0)
    sample = CropDataset([seq], cfg)[(0, 0)]
    w, h = seq.gt[0, 2:]
    p = (w + h) / 2
    s_z = np.sqrt((w + p) * (h + p))
    box = sample["box"].numpy()
    np.testing.assert_allclose(box[2:], [w * 127 / s_z, h * 127 / s_z], rtol=1e-6)
    np.testing.assert_allclose(box[:2] + box[2:] / 2, [63.5, 63.5], atol=1e-6)


def test_samples_depend_only_on_seed_epoch_and_index(toy):
    bench = load_index(toy)
    a = CropDataset(bench.split("train"), CropConfig(crop_size=32), seed=3)
    b = CropDataset(bench.split("train"), CropConfig(crop_size=32), seed=3, cache_frames=4)
    torch.testing.assert_close(a[(2, 5)]["low"], b[(2, 5)]["low"])
    assert not torch.equal(a[(2, 5)]["low"], a[(3, 5)]["low"])
    s = EpochSampler(10, seed=1)
    first = list(s)
    s.set_epoch(1)
    assert sorted(i for _, i in first) == list(range(10)) and list(s) != first
    assert all(e == 1 for e, _ in s)
    fixed = EpochSampler(10, shuffle=False, fixed=True)
    fixed.set_epoch(5)
    assert list(fixed) == [(0, i) for i in range(10)]


def test_no_box_frames_give_nan_boxes_and_missing_modalities_are_refused(toy):
    bench = load_index(toy)
    ds = CropDataset(bench.split("train"), CropConfig(crop_size=32))
    last = ds[(0, 5)]  # last frame of the first sequence has no box
    assert torch.isnan(last["box"]).all() and last["low"].shape == (3, 32, 32)
    bench.sequences["seq00"].extra_frames.clear()
    with pytest.raises(ValueError, match="seq00 lacks the training inputs \\['high'\\]"):
        CropDataset(bench.split("train"), CropConfig(crop_size=32), ("low", "box", "high"))


def test_datamodule_holds_out_validation_sequences(toy):
    dm = EnhancerDataModule(load_index(toy), crop={"crop_size": 32}, batch_size=4, frame_stride=2, val_fraction=0.34)
    train_names = {s.name for s in dm.train_sequences}
    val_names = {s.name for s in dm.val_sequences}
    assert len(val_names) == 1 and not train_names & val_names
    batch = next(iter(dm.train_dataloader()))
    assert batch["low"].shape == (4, 3, 32, 32) and batch["box"].shape == (4, 4)


def test_weight_decay_groups_exclude_alpha_biases_and_norms():
    model = load_enhancer("tae")
    groups = parameter_groups(model, 1e-4, model.no_weight_decay())
    decayed = {id(p) for p in groups[0]["params"]}
    names = {n for n, p in model.named_parameters() if id(p) not in decayed}
    assert "alpha.logit" in names and "objectness.context.1.weight" in names and "mask.layers.0.bias" in names
    assert "mask.layers.0.weight" not in names and groups[1]["weight_decay"] == 0.0
    optimiser = EnhancerModule(model).configure_optimizers()
    assert isinstance(optimiser, torch.optim.AdamW) and optimiser.defaults["lr"] == 1e-4


def test_lr_scales_give_named_parameters_their_own_rate():
    model = load_enhancer("tae")
    optim = OptimConfig(lr=1e-3, lr_scales={"alpha": {"logit": 30}, "gpp.head": 2})  # nested = dotted names
    assert optim.lr_scales == {"alpha.logit": 30.0, "gpp.head": 2.0}
    groups = optim.build(model, model.no_weight_decay()).param_groups
    rate = {id(p): g["lr"] for g in groups for p in g["params"]}
    decay = {id(p): g["weight_decay"] for g in groups for p in g["params"]}
    params = dict(model.named_parameters())
    assert rate[id(params["alpha.logit"])] == pytest.approx(0.03) and decay[id(params["alpha.logit"])] == 0.0
    assert rate[id(params["gpp.head.weight"])] == pytest.approx(2e-3) and decay[id(params["gpp.head.weight"])] == 1e-4
    assert rate[id(params["mask.layers.0.weight"])] == pytest.approx(1e-3)
    assert len(rate) == len(params)
    with pytest.warns(UserWarning, match="alpha.logi match no parameter of TAE; ignored"):
        OptimConfig(lr_scales={"alpha.logi": 3}).build(model)
    with pytest.raises(ValueError, match="lr_scales.alpha must be a factor > 0"):
        OptimConfig(lr_scales={"alpha": -1})


def _cfg(tmp_path: Path, toy: Path, *overrides: str):
    return compose(
        [
            f"train.index={toy}",
            f"paths.models={tmp_path}/models",
            f"paths.metrics={tmp_path}/metrics",
            "train.epochs=2",
            "train.batch_size=4",
            "train.num_workers=0",
            "train.data.crop_size=32",
            "train.data.frame_stride=2",
            "train.data.val_fraction=0.34",
            "train.data.val_frame_stride=2",
            "train.data.samples_per_epoch=null",
            "train.grid_samples=2",
            "trainer.enable_progress_bar=false",
            *overrides,
        ],
        config_path=REPO / "conf",
    )


def test_train_stage_logs_params_metrics_and_image_grids(tmp_path, toy, monkeypatch):
    from mlflow.tracking import MlflowClient

    from tae.stages import train

    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    monkeypatch.setenv("DVC_STAGE", "train")  # as under `dvc repro`: nested under the pipeline's run
    result = train.run(_cfg(tmp_path, toy))
    out = tmp_path / "models" / "tae"
    assert (out / "last.ckpt").is_file() and (out / "best.ckpt").is_file()
    saved = json.loads((tmp_path / "metrics" / "train.json").read_text())
    assert saved["variant"] == "ta_mc" and saved["params"] == 39_096 and saved["epochs"] == 2
    for key in ("loss", "loss_exp", "loss_col", "loss_tv", "loss_loc", "mask_inside", "mask_outside",
                "objectness_iou", "objectness_bce", "alpha_r", "weight_gamma", "weight_log", "weight_sigmoid",
                "tag", "noise_amplification", "weight_max_log"):
        assert key in saved["val"], key
    # the claim's diagnostics on fixed crops of the test split too (what a tracker feeds TAE)
    for key in ("tag", "noise_amplification", "objectness_iou", "weight_gamma"):
        assert np.isfinite(saved["test"][key]), key
    assert result["train"]["loss_loc"] == pytest.approx(saved["train"]["loss_loc"])
    client = MlflowClient(tracking_uri=uri)
    run = client.get_run((out / "mlflow_run_id").read_text())
    assert run.data.params["optim/optimizer"] == "adamw" and run.data.params["model/target_aware"] == "True"
    assert run.data.tags["variant"] == "ta_mc" and run.data.tags["enhancer"] == "tae"
    assert run.data.tags["env.torch"] == torch.__version__ and run.data.tags["env.lock"]  # the versions it ran with
    parent = client.get_run(run.data.tags["mlflow.parentRunId"])  # nested under the pipeline's run
    assert parent.data.tags["tae.kind"] == "pipeline" and run.data.tags["dvc_stage"] == "train"
    assert parent.info.status == "FINISHED" and parent.info.end_time >= run.info.end_time
    assert {"train/loss_exp", "val/loss_loc", "val/mask_inside", "val/tag", "test/tag", "train_step/loss"} <= set(run.data.metrics)
    assert run.data.metrics["test/tag"] == pytest.approx(saved["test"]["tag"])
    assert len(client.get_metric_history(run.info.run_id, "val/loss")) == 2
    grids = [a.path for a in client.list_artifacts(run.info.run_id, "grids")]
    assert grids == ["grids/epoch_000.png", "grids/epoch_001.png"]
    # input | enhanced | O | M for each of the 2 fixed validation crops
    local = client.download_artifacts(run.info.run_id, "grids/epoch_001.png", str(tmp_path))
    from tae.data import read_frame

    assert read_frame(local).shape == (2 * 32, 4 * 32, 3)
    # the zoo loads the Lightning checkpoint directly
    enhancer = load_enhancer("tae", weights=out / "best.ckpt")
    assert enhancer(torch.rand(1, 3, 40, 30)).shape == (1, 3, 40, 30)
    # resuming with more epochs continues the same MLflow run (params are immutable there), under
    # another torch here: the run keeps the version it started with and records the new one beside it
    from tae import environment

    upgraded = environment.describe()
    upgraded["packages"] = {**upgraded["packages"], "torch": "9.9.9"}
    monkeypatch.setattr(environment, "current", lambda: upgraded)
    train.run(_cfg(tmp_path, toy, "resume=true", "train.epochs=3"))
    assert (out / "mlflow_run_id").read_text() == run.info.run_id
    # (Lightning re-runs the validation of the checkpointed epoch on restart: same step, same value)
    assert sorted({m.step for m in client.get_metric_history(run.info.run_id, "val/loss")}) == [0, 1, 2]
    resumed = client.get_run(run.info.run_id).data.tags
    assert resumed["resumed/train/epochs"] == "3"
    assert resumed["env.torch"] == torch.__version__ and resumed["resumed/env.torch"] == "9.9.9"


class _Crash(L.Callback):
    """Simulates a kill: raises at the second step of the second epoch."""

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        if trainer.current_epoch == 1 and batch_idx == 1:
            raise RuntimeError("simulated kill")


class _StepCounter(L.Callback):
    def __init__(self) -> None:
        self.steps = 0

    def on_train_batch_end(self, *args, **kwargs):
        self.steps += 1


def _fit(toy: Path, out: Path, resume: bool = False, callbacks=()) -> EnhancerModule:
    torch.manual_seed(0)
    # 2 training sequences x 6 frames: 3 batches of 4 per epoch
    dm = EnhancerDataModule(load_index(toy), crop={"crop_size": 32}, batch_size=4, frame_stride=1, val_fraction=0.34)
    module = EnhancerModule(load_enhancer("tae").train(), {"lr": 1e-3})
    fit(module, dm, out, epochs=3, seed=0, resume=resume, callbacks=callbacks,
        trainer_options={"accelerator": "cpu", "enable_progress_bar": False})
    return module


def test_resume_after_a_kill_gives_the_uninterrupted_weights(tmp_path, toy):
    reference = _fit(toy, tmp_path / "straight").enhancer.state_dict()
    with pytest.raises(RuntimeError, match="simulated kill"):
        _fit(toy, tmp_path / "killed", callbacks=[_Crash()])
    assert torch.load(tmp_path / "killed" / "last.ckpt", weights_only=True)["epoch"] == 0
    counter = _StepCounter()
    resumed = _fit(toy, tmp_path / "killed", resume=True, callbacks=[counter]).enhancer.state_dict()
    assert counter.steps == 2 * 3  # epochs 1 and 2 only: it continued, it did not start over
    assert reference.keys() == resumed.keys()
    for key in reference:
        assert torch.equal(reference[key], resumed[key]), key


@pytest.mark.parametrize("experiment,variant,params", [
    ("ablation_baseline", "baseline", 14_951), ("ablation_ta", "ta", 24_463), ("ablation_ta_mc", "ta_mc", 39_096),
])
def test_ablation_configs_select_the_variants(tmp_path, toy, experiment, variant, params):
    from tae.stages.train import build_enhancer, variant_name

    cfg = _cfg(tmp_path, toy, f"experiment={experiment}")
    assert variant_name(cfg.model) == variant and cfg.train.out_dir.endswith(f"models/tae_{variant}")
    assert build_enhancer(cfg.model).param_count == params


@pytest.mark.slow
@pytest.mark.parametrize("experiment", ["ablation_baseline", "ablation_ta", "ablation_ta_mc"])
def test_ablation_variants_train_from_config_alone(tmp_path, toy, experiment):
    from tae.stages import train

    result = train.run(_cfg(tmp_path, toy, f"experiment={experiment}", "train.epochs=1", "train.mlflow.enabled=false"))
    assert np.isfinite(result["train"]["loss"])
    assert ("loss_loc" in result["train"]) == (experiment != "ablation_baseline")


def test_ddp_is_refused_inside_a_hydra_multirun(monkeypatch):
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from tae.stages import train

    monkeypatch.setattr(HydraConfig, "initialized", staticmethod(lambda: True))
    monkeypatch.setattr(HydraConfig, "get", staticmethod(lambda: type("C", (), {"mode": RunMode.MULTIRUN})()))
    with pytest.raises(SystemExit, match="ddp_spawn"):
        train._refuse_ddp_in_multirun("ddp")
    train._refuse_ddp_in_multirun("ddp_spawn")


def test_large_downscale_warp_keeps_geometry():
    from tae.training.data import warp_box, warp_frame

    img = np.zeros((600, 800, 3), np.uint8)
    img[200:260, 300:380] = 255  # box [300, 200, 80, 60]
    matrix = np.array([[0.08, 0.0, 0.0], [0.0, 0.1, 0.0]])  # the full_frame map to 64x60
    out = warp_frame(img, matrix, 64)
    box = warp_box(np.array([300.0, 200.0, 80.0, 60.0]), matrix, False)
    np.testing.assert_allclose(box, [24.0, 20.0, 6.4, 6.0])
    lum = out[..., 0].astype(float)
    ys, xs = np.nonzero(lum > 127)
    np.testing.assert_allclose([xs.mean() + 0.5, ys.mean() + 0.5], box[:2] + box[2:] / 2, atol=0.6)


@pytest.mark.slow
def test_ddp_spawn_on_two_cpu_processes(tmp_path, toy):
    from tae.stages import train

    cfg = _cfg(tmp_path, toy, "train.epochs=1", "train.mlflow.enabled=false", "trainer=ddp_spawn",
               "trainer.accelerator=cpu", "trainer.devices=2", "trainer.sync_batchnorm=false",
               "trainer.deterministic=true")
    result = train.run(cfg)
    assert np.isfinite(result["train"]["loss"]) and (tmp_path / "models" / "tae" / "last.ckpt").is_file()


@pytest.mark.parametrize("name", sorted(p.stem for p in (REPO / "conf" / "experiment").glob("*.yaml")))
def test_every_experiment_config_composes(tmp_path, toy, name):
    from tae.stages.train import build_enhancer

    cfg = _cfg(tmp_path, toy, f"experiment={name}")
    assert build_enhancer(cfg.model).name == "tae" and cfg.train.out_dir.startswith(f"{tmp_path}/models/")


def test_train_stage_is_deterministic_for_a_seed(tmp_path, toy):
    from tae.stages import train

    runs = [train.run(_cfg(tmp_path / str(i), toy, "train.epochs=1", "train.mlflow.enabled=false")) for i in range(2)]
    assert runs[0]["val"] == runs[1]["val"] and runs[0]["train"] == runs[1]["train"]
    a = torch.load(tmp_path / "0" / "models" / "tae" / "last.ckpt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "1" / "models" / "tae" / "last.ckpt", weights_only=True)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_training_without_validation_sequences_checkpoints_on_train_loss(tmp_path, toy):
    from tae.stages import train

    result = train.run(_cfg(tmp_path, toy, "train.epochs=1", "train.mlflow.enabled=false", "train.data.val_fraction=0"))
    assert "val" not in result and "train/loss" in result["best"]
    assert (tmp_path / "models" / "tae" / "best.ckpt").is_file()


def test_crop_metrics_on_a_missing_split_fail_before_training(tmp_path, toy):
    from tae.stages import train

    from tae.errors import ConfigError

    with pytest.raises(ConfigError, match="crop_metrics: benchmark toy has no split 'val2'"):
        train.run(_cfg(tmp_path, toy, "train.crop_metrics.split=val2", "train.mlflow.enabled=false"))
    assert not (tmp_path / "models" / "tae" / "last.ckpt").exists()


def test_last_checkpoint_is_the_final_epoch_when_the_monitor_stops_improving(tmp_path, toy):
    # lr 0: val/loss never improves after epoch 0, so only best.ckpt may stay there
    dm = EnhancerDataModule(load_index(toy), crop={"crop_size": 32}, batch_size=4, frame_stride=1, val_fraction=0.34)
    module = EnhancerModule(load_enhancer("tae").train(), {"lr": 0.0, "weight_decay": 0.0})
    fit(module, dm, tmp_path, epochs=3, seed=0, trainer_options={"accelerator": "cpu", "enable_progress_bar": False})
    last = torch.load(tmp_path / "last.ckpt", weights_only=True)
    best = torch.load(tmp_path / "best.ckpt", weights_only=True)
    assert (last["epoch"], last["global_step"]) == (2, 9)
    assert (best["epoch"], best["global_step"]) == (0, 3)
