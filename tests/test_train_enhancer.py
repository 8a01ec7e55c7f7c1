"""`tae train-enhancer`: every baseline trains on NightSynth with its recipe; LOL-layout folders."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from tae.data import write_frame, write_index
from tae.data.nightsynth import build_benchmark
from tae.enhancers import load_enhancer
from tae.errors import DataFormatError
from tae.stages.config import compose
from tae.training.data import CropConfig
from tae.training.module import EnhancerModule, OptimConfig
from tae.training.paired import PairedFolderDataModule, paired_files
from tae.training.recipe import recipe_settings

REPO = Path(__file__).resolve().parents[1]
# (name, crop size, extra overrides) sized so each fast run takes a few seconds on one core
BASELINES = [
    ("zero_dce_pp", 32, ()),
    ("sci", 32, ()),
    ("ruas", 32, ()),
    ("pairlie", 32, ()),
    ("darklighter", 32, ()),
    ("highlightnet", 32, ()),
    ("ldenhancer", 32, ()),
    ("sct", 96, ()),  # the AlexNet perceptual loss needs >= ~90 px
    ("hvi_cidnet", 32, ()),
    ("darkir", 32, ()),
    ("tae", 32, ("enhancer.multi_curve=false",)),  # an ablation variant, trained on boxes
]
NATIVE = 64  # the tiny NightSynth frame height


@pytest.fixture(scope="module")
def synth(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("nightsynth")
    benchmark = build_benchmark(
        root / "frames", preset="tiny", n_train=2, n_test=1, min_length=6, max_length=6, width=96, height=64,
        texture_size=256,
    )
    write_index(benchmark, root / "index.json")
    return root / "index.json"


def _cfg(tmp_path: Path, index: Path, name: str, crop: int, *overrides: str):
    return compose(
        [
            f"enhancer={name}",
            f"train.index={index}",
            f"paths.models={tmp_path}/models",
            f"paths.metrics={tmp_path}/metrics",
            "train.num_workers=0",
            "train.mlflow.enabled=false",
            "train.data.frame_stride=3",
            "train.data.val_frame_stride=3",
            "train.data.samples_per_epoch=null",
            "train.data.cache_frames=0",
            "trainer.enable_progress_bar=false",
            "train_enhancer.epochs=1",
            "train_enhancer.batch_size=2",
            f"train_enhancer.data.crop_size={crop}",
            *overrides,
        ],
        config_path=REPO / "conf",
    )


def _night_frames(index: Path) -> torch.Tensor:
    from tae.data import load_index

    bench = load_index(index)
    frames = [seq.frame(i) for seq in bench.split("test") for i in range(0, len(seq), 2)]
    return torch.from_numpy(np.stack(frames)).permute(0, 3, 1, 2).float() / 255.0


@pytest.mark.parametrize(("name", "crop", "extra"), BASELINES, ids=[b[0] for b in BASELINES])
def test_each_baseline_trains_through_the_stage_and_loads_back(tmp_path, synth, name, crop, extra):
    from tae.stages import train_enhancer

    result = train_enhancer.run(_cfg(tmp_path, synth, name, crop, *extra))
    assert np.isfinite(result["train"]["loss"]) and result["global_step"] >= 1
    ckpt = tmp_path / "models" / name / "best.ckpt"
    assert ckpt.is_file() and (tmp_path / "models" / name / "last.ckpt").is_file()
    metrics = json.loads((tmp_path / "metrics" / "train" / f"{name}.json").read_text())
    assert metrics["enhancer"] == name and metrics["run"] == name
    assert metrics["variant"] == ("ta" if name == "tae" else name)
    options = {"multi_curve": False} if name == "tae" else {}
    enhancer = load_enhancer(name, weights=ckpt, **options)
    with torch.no_grad():
        out = enhancer(_night_frames(synth)[:1, :, :NATIVE, :NATIVE])
    assert torch.isfinite(out).all() and out.shape == (1, 3, NATIVE, NATIVE)


def test_recipe_fills_what_the_config_leaves_null_and_overrides_win(tmp_path, synth):
    from tae.stages.train_enhancer import effective_train

    t = effective_train(_cfg(tmp_path, synth, "pairlie", 32, "budget=paper", "train_enhancer.epochs=null",
                             "train_enhancer.batch_size=null", "train_enhancer.data.crop_size=null"))
    assert (t.epochs, t.batch_size, t.data.crop_size, t.data.sample_mode) == (400, 1, 128, "random_crop")
    assert (t.optim.optimizer, t.optim.lr, t.optim.scheduler, t.optim.step_every, t.optim.step_gamma) == ("adam", 1e-4, "step", 100, 0.5)
    assert t.out_dir == f"{tmp_path}/models/pairlie" and t.metrics_file == f"{tmp_path}/metrics/train/pairlie.json"
    t = effective_train(_cfg(tmp_path, synth, "pairlie", 32, "train_enhancer.optim.lr=0.5", "train_enhancer.run_name=p2"))
    assert (t.epochs, t.batch_size, t.data.crop_size, t.optim.lr, t.optim.optimizer) == (1, 2, 32, 0.5, "adam")
    assert t.out_dir.endswith("models/p2")
    t = effective_train(_cfg(tmp_path, synth, "zero_dce_pp", 32, "train_enhancer.use_recipe=false", "train.optim.lr=0.25"))
    assert (t.optim.optimizer, t.optim.lr, t.data.sample_mode) == ("adamw", 0.25, "search_crop")
    ruas = effective_train(_cfg(tmp_path, synth, "ruas", 32, "budget=paper", "train_enhancer.epochs=null"))
    assert ruas.epochs is None and ruas.steps == 800 and ruas.optim.submodules.denoise_net.every == 50


def test_tae_train_lr_scales_reach_a_baseline_only_without_its_recipe(tmp_path, synth):
    from tae.stages.train_enhancer import effective_train

    scaled = "+train.optim.lr_scales.conv1=30"
    assert not effective_train(_cfg(tmp_path, synth, "zero_dce_pp", 32, scaled)).optim.get("lr_scales")
    t = effective_train(_cfg(tmp_path, synth, "zero_dce_pp", 32, scaled, "train_enhancer.use_recipe=false"))
    assert t.optim.lr_scales.conv1 == 30


def test_recipes_map_to_schedules_and_full_frame_sampling():
    assert recipe_settings(load_enhancer("zero_dce_pp"))["data"] == {"crop_size": 512, "sample_mode": "full_frame"}
    assert recipe_settings(load_enhancer("darklighter"))["data"]["sample_mode"] == "full_frame"
    assert recipe_settings(load_enhancer("sci"))["data"] == {"sample_mode": "full_frame"}
    hvi = recipe_settings(load_enhancer("hvi_cidnet"))["optim"]
    assert (hvi["scheduler"], hvi["warmup_epochs"], hvi["eta_min"]) == ("warmup_cosine", 3, 1e-7)
    tae = recipe_settings(load_enhancer("tae"))
    assert "sample_mode" not in tae["data"] and tae["optim"]["decay_biases"] is False
    warm = OptimConfig(lr=1e-3, scheduler="warmup_cosine", warmup_epochs=2, eta_min=1e-5)
    assert [warm.lr_factor(e, 6) for e in (0, 1, 2)] == [0.0, 0.5, 1.0]
    assert warm.lr_factor(6, 6) == pytest.approx(1e-2)
    assert OptimConfig(scheduler="step", step_every=2, step_gamma=0.5).lr_factor(5, 10) == 0.25
    cos = OptimConfig(lr=1.0, scheduler="cosine", eta_min=0.0)
    assert cos.lr_factor(5, 10) == pytest.approx(0.5)


def test_ruas_denoiser_has_its_own_sgd_stepping_every_nth_iteration():
    ruas = load_enhancer("ruas").train()
    settings = recipe_settings(ruas)["optim"]
    settings["submodules"]["denoise_net"]["every"] = 2
    module = EnhancerModule(ruas, settings)
    main, sub = module.configure_optimizers()[0]
    assert isinstance(main, torch.optim.SGD) and isinstance(sub, torch.optim.SGD) and not module.automatic_optimization
    denoise = {id(p) for p in ruas.denoise_net.parameters()}
    assert all(id(p) not in denoise for g in main.param_groups for p in g["params"])
    assert {id(p) for g in sub.param_groups for p in g["params"]} == denoise
    assert sub.defaults["lr"] == 1e-3 and main.defaults["lr"] == 0.015 and main.defaults["momentum"] == 0.9


@pytest.mark.parametrize(("steps", "changed"), [(1, {"enhance_net"}), (2, {"enhance_net", "denoise_net"})])
def test_ruas_manual_optimisation_steps_the_denoiser_only_every_nth(tmp_path, synth, steps, changed):
    from tae.stages import train_enhancer

    cfg = _cfg(tmp_path, synth, "ruas", 32, "train_enhancer.batch_size=1", "train_enhancer.epochs=null",
               f"train_enhancer.steps={steps}", "+train_enhancer.optim.submodules.denoise_net.every=2")
    torch.manual_seed(int(cfg.train.seed))  # the stage builds the network under this seed too
    before = load_enhancer("ruas").state_dict()
    result = train_enhancer.run(cfg)
    after = load_enhancer("ruas", weights=tmp_path / "models" / "ruas" / "last.ckpt").state_dict()
    assert result["global_step"] == steps  # iterations, not optimiser steps of both networks
    assert {k.split(".")[0] for k in before if not torch.equal(before[k], after[k])} == changed


def test_epoch_scheduler_is_applied_during_training(tmp_path, synth):
    from tae.stages import train_enhancer

    train_enhancer.run(_cfg(tmp_path, synth, "zero_dce_pp", 32, "train_enhancer.epochs=2", "train_enhancer.optim.scheduler=step",
                            "+train_enhancer.optim.step_every=1", "+train_enhancer.optim.step_gamma=0.5"))
    ckpt = torch.load(tmp_path / "models" / "zero_dce_pp" / "last.ckpt", weights_only=True)
    assert ckpt["optimizer_states"][0]["param_groups"][0]["lr"] in (pytest.approx(5e-5), pytest.approx(2.5e-5))
    assert ckpt["lr_schedulers"][0]["last_epoch"] >= 1


def test_random_crop_is_a_native_scale_window_inside_the_frame():
    from tae.training.data import crop_geometry

    for seed in range(50):
        rng = np.random.default_rng(seed)
        for crop, (w, h) in ((16, (96, 64)), (128, (96, 64))):
            m, _ = crop_geometry(None, (w, h), CropConfig("random_crop", crop, hflip=0.0), rng, 0.0)
            side = min(crop, w, h)
            assert m[0, 0] == pytest.approx(crop / side) and m[1, 1] == pytest.approx(crop / side)
            x0, y0 = -m[0, 2] / m[0, 0], -m[1, 2] / m[1, 1]
            assert 0 <= x0 <= w - side + 1e-9 and 0 <= y0 <= h - side + 1e-9


def test_non_trainable_enhancers_are_refused(tmp_path, synth):
    from tae.stages import train_enhancer

    for name in ("none", "gamma", "he", "clahe"):
        with pytest.raises(SystemExit, match="no trainable parameters"):
            train_enhancer.run(_cfg(tmp_path, synth, name, 32))


def test_missing_inputs_name_the_key_and_how_to_provide_it(tmp_path):
    from tae.stages import train_enhancer
    from toy_benchmark import build_toy_benchmark

    toy = build_toy_benchmark(tmp_path / "toy")
    with pytest.raises(SystemExit, match=r"lacks the training inputs \['high'\].*paired_root"):
        train_enhancer.run(_cfg(tmp_path, toy, "sct", 32))


def _lol(root: Path, stems=("1", "2", "3"), high_stems=None, size=(40, 48)) -> Path:
    rng = np.random.default_rng(0)
    for folder, names in (("low", stems), ("high", high_stems or stems)):
        (root / folder).mkdir(parents=True, exist_ok=True)
        for stem in names:
            img = rng.integers(0, 255 if folder == "high" else 40, (*size, 3), dtype=np.uint8)
            write_frame(root / folder / f"{stem}.png", img)
    return root


def test_lol_folder_yields_matched_cropped_pairs(tmp_path):
    root = _lol(tmp_path / "LOL")
    scenes = paired_files(root, ("low", "high"))
    assert [s["low"].stem for s in scenes] == ["1", "2", "3"] and all(s["high"].stem == s["low"].stem for s in scenes)
    dm = PairedFolderDataModule(root, ("low", "high"), crop={"crop_size": 16}, batch_size=2, val_fraction=0.34, seed=1)
    assert len(dm.train_set) == 2 and len(dm.val_set) == 1
    batch = next(iter(dm.train_dataloader()))
    assert batch["low"].shape == (2, 3, 16, 16) == batch["high"].shape and torch.isnan(batch["box"]).all()
    assert batch["low"].max() < batch["high"].max()  # low and high are not swapped
    again = dm.train_set[(0, 0)]
    assert torch.equal(again["low"], dm.train_set[(0, 0)]["low"])  # (seed, epoch, index) decides the crop


def test_lol_folder_crop_is_shared_by_low_and_high(tmp_path):
    rng = np.random.default_rng(3)
    img = rng.integers(0, 255, (40, 48, 3), dtype=np.uint8)
    for folder in ("low", "high"):
        (tmp_path / "L" / folder).mkdir(parents=True)
        write_frame(tmp_path / "L" / folder / "a.png", img)
    dm = PairedFolderDataModule(tmp_path / "L", ("low", "high"), crop=CropConfig("random_crop", 16, hflip=0.5), val_fraction=0)
    for epoch in range(4):
        s = dm.train_set[(epoch, 0)]
        assert torch.equal(s["low"], s["high"])


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda r: _lol(r, stems=("1", "2"), high_stems=("1",)), r"unmatched: no '2' image in .*high"),
        (lambda r: (_lol(r), __import__("shutil").rmtree(r / "high")), r"missing folder.*'high'"),
        (lambda r: None, "paired dataset folder does not exist"),
    ],
    ids=["unmatched", "missing-folder", "missing-root"],
)
def test_lol_folder_errors_are_clear(tmp_path, make, message):
    root = tmp_path / "LOL"
    make(root)
    with pytest.raises(DataFormatError, match=message):
        paired_files(root, ("low", "high"))


def test_paired_method_trains_on_a_lol_folder_through_the_stage(tmp_path, synth):
    from tae.stages import train_enhancer

    root = _lol(tmp_path / "LOL")
    result = train_enhancer.run(_cfg(tmp_path, synth, "sct", 96, f"train_enhancer.paired_root={root}"))
    assert np.isfinite(result["train"]["loss"]) and (tmp_path / "models" / "sct" / "best.ckpt").is_file()
    with pytest.raises(DataFormatError, match="missing folder.*'low2'"):
        train_enhancer.run(_cfg(tmp_path, synth, "pairlie", 32, f"train_enhancer.paired_root={root}"))


def test_mlflow_run_is_tagged_with_the_stage_and_logs_grids(tmp_path, synth, monkeypatch):
    from mlflow.tracking import MlflowClient

    from tae.stages import train_enhancer

    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    train_enhancer.run(_cfg(tmp_path, synth, "sci", 32, "train.mlflow.enabled=true", "train.grid_samples=1"))
    client = MlflowClient(tracking_uri=uri)
    run = client.get_run((tmp_path / "models" / "sci" / "mlflow_run_id").read_text())
    assert run.data.tags["dvc_stage"] == "train-enhancer" and run.data.tags["enhancer"] == "sci"
    assert run.data.params["optim/optimizer"] == "adam" and "train/loss_smooth" in run.data.metrics
    assert [a.path for a in client.list_artifacts(run.info.run_id, "grids")] == ["grids/epoch_000.png"]


def test_resume_continues_from_last_checkpoint(tmp_path, synth):
    from tae.stages import train_enhancer

    train_enhancer.run(_cfg(tmp_path, synth, "zero_dce_pp", 32))
    result = train_enhancer.run(_cfg(tmp_path, synth, "zero_dce_pp", 32, "train_enhancer.epochs=2", "resume=true"))
    assert result["epochs"] == 2


# Every baseline, trained long enough on tiny NightSynth that the enhanced night frames get brighter
# (the recipe's optimiser; a larger lr where the published one is too small to move in a few steps).
BRIGHTEN = [
    ("zero_dce_pp", 64, ("train_enhancer.optim.lr=1e-3",)),
    ("sci", 64, ()),
    ("ruas", 64, ()),
    ("pairlie", 64, ("train_enhancer.optim.lr=1e-3",)),
    ("darklighter", 64, ("train_enhancer.optim.lr=1e-3",)),
    ("highlightnet", 64, ("train_enhancer.optim.lr=1e-3",)),
    ("ldenhancer", 64, ("train_enhancer.optim.lr=1e-2",)),  # its published 1e-6 barely moves
    ("sct", 96, ("train_enhancer.optim.scheduler=null",)),
    ("hvi_cidnet", 64, ("train_enhancer.optim.scheduler=null", "train_enhancer.optim.lr=1e-3")),
    ("darkir", 64, ("train_enhancer.optim.scheduler=null",)),
]


def mean_luma(x: torch.Tensor) -> float:
    return float((0.299 * x[:, 0] + 0.587 * x[:, 1] + 0.114 * x[:, 2]).mean())


@pytest.mark.slow
@pytest.mark.parametrize(("name", "crop", "extra"), BRIGHTEN, ids=[b[0] for b in BRIGHTEN])
def test_training_brightens_night_frames(tmp_path, synth, name, crop, extra):
    from tae.stages import train_enhancer

    overrides = ("train_enhancer.epochs=6", "train_enhancer.batch_size=2", "train.data.frame_stride=1", *extra)
    train_enhancer.run(_cfg(tmp_path, synth, name, crop, *overrides))
    enhancer = load_enhancer(name, weights=tmp_path / "models" / name / "last.ckpt")
    night = _night_frames(synth)[..., :NATIVE, :NATIVE]
    with torch.no_grad():
        out = enhancer(night)
    assert torch.isfinite(out).all()
    assert mean_luma(out) > mean_luma(night), (name, mean_luma(out), mean_luma(night))
