"""LPAT training (`tae train-tracker`): labels, augmentation, losses and schedule against fixtures made
with the official code (tests/data/lpat_training/, see generate.py there); pairs, the backbone
schedule, the stage with MLflow, exact resume, and the trained checkpoint in the tracker."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import shared_path
from tae.data import load_index
from tae.errors import ConfigError
from tae.stages.config import compose
from tae.training.lpat import LPATTraining, lpat_labels
from tae.training.module import OptimConfig
from tae.training.pairs import AugmentConfig, PairConfig, PairDataset, Track, augment, sequence_tracks
from tae.training.tracker import BackboneSchedule, PairDataModule, TrackerModule, build_network
from toy_benchmark import build_toy_benchmark

REPO = Path(__file__).resolve().parents[1]
FIXTURES = REPO / "tests" / "data" / "lpat_training"
LABEL_KEYS = LPATTraining.label_keys
TINY = {"backbone_width": 0.125, "head_channels": 32, "embed_channels": 32}
torch.set_num_threads(1)


def _fixture(name: str):
    path = FIXTURES / name
    if not path.is_file():
        pytest.skip(f"{path} is absent: regenerate it with tests/data/lpat_training/generate.py <LPAT checkout>")
    return json.loads(path.read_text()) if path.suffix == ".json" else np.load(path)


def test_fixtures_name_the_official_commit():
    meta = _fixture("meta.json")
    assert meta["official_repo"] == "github.com/vision4robotics/LPAT"
    assert meta["official_commit"] == "a54fabae485794a5585164930db0aab8e579688c"


def test_label_maps_equal_the_official_anchor_target():
    fixture = _fixture("labels.npz")
    assert len(fixture["boxes"]) >= 40
    for i, (box, seed) in enumerate(zip(fixture["boxes"], fixture["seeds"])):
        ours = lpat_labels(box, np.random.RandomState(int(seed)))
        for key in LABEL_KEYS:
            assert ours[key].dtype == fixture[key].dtype, key
            np.testing.assert_array_equal(ours[key], fixture[key][i], err_msg=f"box {box}: {key}")


def test_augmentation_equals_the_official_crops():
    fixture = _fixture("augment.npz")
    cases = _fixture("meta.json")["augment_cases"]
    for i, (shift, scale, blur, flip, color, size, gray, box) in enumerate(cases):
        for seed in range(4):
            crop, new_box = augment(fixture["image"], np.asarray(box), size, AugmentConfig(shift, scale, blur, flip, color),
                                    np.random.RandomState(100 * i + seed), gray=gray)
            np.testing.assert_allclose(crop, fixture[f"case{i}_seed{seed}_crop"], atol=1e-4, rtol=0)
            np.testing.assert_array_equal(new_box, fixture[f"case{i}_seed{seed}_box"])


def test_losses_and_their_gradients_equal_the_official_model_builder():
    fixture = _fixture("loss.npz")
    labels = _fixture("labels.npz")
    outputs = {k: torch.tensor(fixture[k], requires_grad=True) for k in ("loc", "cls2", "cls3")}
    batch = {k: torch.from_numpy(labels[k][:4]) for k in LABEL_KEYS}
    terms = LPATTraining().loss(outputs, batch)
    for ours, official in (("loss", "total_loss"), ("cls_loss", "cls_loss"), ("loc_loss", "loc_loss")):
        assert float(terms[ours].detach()) == pytest.approx(float(fixture[official]), rel=1e-5), ours
    terms["loss"].backward()
    for key in ("loc", "cls2", "cls3"):  # clamped loc cells get no gradient, as in the official in-place clamp
        expected = fixture[f"grad_{key}"]
        np.testing.assert_allclose(outputs[key].grad.numpy(), expected, atol=1e-5 * np.abs(expected).max())
    assert ((np.abs(fixture["loc"]) >= 1) & (fixture["grad_loc"] == 0)).any()


def _procedural_state():
    path = shared_path("parity", "procedural.py")
    spec = importlib.util.spec_from_file_location("procedural", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.state_dict_from_spec(shared_path("parity", "trackers", "lpat", "spec.json"))


def test_training_forward_and_loss_equal_the_official_on_the_procedural_weights():
    fixture = _fixture("forward.npz")
    labels = _fixture("labels.npz")
    net = build_network("lpat", {})
    net.load_state_dict(_procedural_state(), strict=True)
    net.train()
    for m in net.modules():
        if isinstance(m, (torch.nn.Dropout, torch.nn.MultiheadAttention)):
            m.eval()  # as the fixture: dropout off, BatchNorm on batch statistics

    def expand(images: np.ndarray, size: int) -> torch.Tensor:
        index = np.arange(size) * images.shape[1] // size
        return torch.from_numpy(np.ascontiguousarray(images[:, index][:, :, index].transpose(0, 3, 1, 2), np.float32))

    outputs = net(expand(fixture["template_small"], 127), expand(fixture["search_small"], 287))
    terms = LPATTraining().loss(outputs, {k: torch.from_numpy(labels[k][4:6]) for k in LABEL_KEYS})
    for ours, official in (("loss", "total_loss"), ("cls_loss", "cls_loss"), ("loc_loss", "loc_loss")):
        assert float(terms[ours].detach()) == pytest.approx(float(fixture[official]), rel=1e-4), ours


def test_lr_schedule_and_backbone_freeze_equal_the_official_build_opt_lr():
    fixture = _fixture("schedule.json")
    recipe = compose(["tracker=lpat", "budget=paper"], config_path=REPO / "conf").train_tracker
    optim = OptimConfig(**dict(recipe.optim))
    epochs = fixture["epochs_total"]
    np.testing.assert_allclose(optim.lr_spaces(epochs), fixture["lr_spaces"], rtol=1e-12)
    official = BackboneSchedule(tuple(recipe.backbone.train_layers), int(recipe.backbone.train_epoch))
    assert official.train_epoch == fixture["train_epoch"]
    starting_late = BackboneSchedule(official.train_layers, 0)  # a run that starts at TRAIN_EPOCH
    cases = {"run_from_0/epoch_0": (official, 0), f"run_from_0/epoch_{official.train_epoch}": (official, official.train_epoch),
             f"run_from_{official.train_epoch}/epoch_{official.train_epoch}": (starting_late, 0)}
    for name, (schedule, epoch) in cases.items():
        expected = fixture["after_build_opt_lr"][name]
        net = build_network("lpat", {}).train()
        schedule.apply(net.backbone, epoch)
        trainable = sorted(n for n, p in net.backbone.named_parameters() if p.requires_grad)
        bn_train = sorted(n for n, m in net.backbone.named_modules() if isinstance(m, torch.nn.BatchNorm2d) and m.training)
        assert trainable == expected["trainable_backbone"], name
        assert bn_train == expected["backbone_bn_train"], name
        official_epoch = int(name.split("epoch_")[1])
        factor = optim.lr_factor(official_epoch, epochs)
        lrs = sorted(g["lr"] * factor for g in [{"lr": optim.lr * 0.1}, {"lr": optim.lr}])
        assert lrs == pytest.approx(sorted(expected["group_lrs"]), rel=1e-12), name


@settings(max_examples=60, deadline=None)
@given(cx=st.floats(0, 287), cy=st.floats(0, 287), w=st.floats(24, 240), h=st.floats(24, 240), seed=st.integers(0, 2**31))
def test_labels_without_the_quirks_are_bounded_and_ring_the_positives(cx, cy, w, h, seed):
    box = np.array([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2])
    labels = lpat_labels(box, np.random.RandomState(seed), quirks=False)
    weight, cls2, cls3 = labels["weightxff"][0], labels["label_cls2"][0], labels["labelcls3"][0]
    assert set(np.unique(weight[weight > 1])) <= {1.5}  # no squared distance left as a weight
    assert set(np.unique(cls2)) <= {-2.0, -1.0, 0.0, 1.0}
    assert ((cls3 >= 0) & (cls3 <= 1)).all()
    assert np.count_nonzero(cls2 == 0) == min(int(np.count_nonzero(cls2 == 1) * 2.5), np.count_nonzero(cls2 <= 0) - np.count_nonzero(cls2 == -2))
    np.testing.assert_array_equal(labels["labelxff"], lpat_labels(box, np.random.RandomState(seed))["labelxff"])


def test_the_tie_quirk_keeps_a_squared_distance_as_a_weight():
    # cells 2..8 both ways: radius (3 + 3) * 4 / 1.5 = 16, and cell (9, 5) lies exactly 16 from the centre (5, 5)
    box = np.array([63.0 + 16 * 2, 63.0 + 16 * 2, 63.0 + 16 * 8, 63.0 + 16 * 8])
    quirky = lpat_labels(box, np.random.RandomState(0))["weightxff"][0]
    clean = lpat_labels(box, np.random.RandomState(0), quirks=False)["weightxff"][0]
    assert quirky[9, 5] == 256.0 and clean[9, 5] == 0.0 and clean.max() <= 1.5


def test_a_single_positive_cell_is_dropped_only_with_the_quirks():
    logits = {"cls2": torch.zeros(1, 2, 11, 11), "cls3": torch.zeros(1, 1, 11, 11), "loc": torch.zeros(1, 4, 11, 11)}
    label = torch.full((1, 1, 11, 11), -1.0)
    label[0, 0, 5, 5] = 1
    batch = {"label_cls2": label, "labelcls3": torch.zeros(1, 1, 11, 11), "labelxff": torch.full((1, 4, 11, 11), 0.3),
             "weightxff": torch.ones(1, 1, 11, 11)}
    assert float(LPATTraining().loss(logits, batch)["cls2_loss"]) == 0.0
    assert float(LPATTraining(quirks=False).loss(logits, batch)["cls2_loss"]) == pytest.approx(0.5 * np.log(2))


# ------------------------------------------------------------------ pairs


@pytest.fixture(scope="module")
def toy(tmp_path_factory) -> Path:
    return build_toy_benchmark(tmp_path_factory.mktemp("toy") / "toy", n_train=3, frames=6, size=(120, 90), with_high=True)


def test_pairs_depend_only_on_seed_epoch_and_index_and_centre_the_target(toy):
    bench = load_index(toy)
    videos = [sequence_tracks(s, "high") for s in bench.split("train")]
    still = PairConfig(template=AugmentConfig(color=0.0), search=AugmentConfig(color=0.0), neg=0.0)
    data = PairDataset(videos, still, LPATTraining(), seed=3)
    a, b = data[(1, 2)], data[(1, 2)]
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(a["search"], data[(2, 2)]["search"])
    assert a["template"].shape == (3, 127, 127) and a["search"].shape == (3, 287, 287)
    x1, y1, x2, y2 = a["bbox"]
    assert (x1 + x2) / 2 == pytest.approx(143, abs=0.5) and (y1 + y2) / 2 == pytest.approx(143, abs=0.5)
    w, h = x2 - x1, y2 - y1
    assert np.sqrt((w + (w + h) / 2) * (h + (w + h) / 2)) == pytest.approx(127, rel=1e-5)  # s_z at exemplar scale


def test_pairs_are_made_from_the_daylight_or_the_night_frames(toy):
    seq = load_index(toy).split("train")[0]
    day, night = sequence_tracks(seq, "high")[0], sequence_tracks(seq, "low")[0]
    assert day.frames[0] == seq.extra_frames["high"][0] and night.frames[0] == seq.frames[0]
    assert len(day.frames) == len(seq) - 1  # the frame without a box is no target
    with pytest.raises(ValueError, match="has no 'light' frames to train on"):
        sequence_tracks(seq, "light")


def test_negative_pairs_take_the_search_crop_from_any_video(toy):
    bench = load_index(toy)
    videos = [[Track(t.frames, t.boxes)] for s in bench.split("train") for t in sequence_tracks(s, "high")]
    data = PairDataset(videos, PairConfig(neg=1.0), LPATTraining(), seed=0)
    assert all(np.isfinite(data[(0, i)]["search"]).all() for i in range(4))


# ------------------------------------------------------------------ the stage


def _cfg(tmp_path: Path, toy: Path, *overrides: str):
    return compose([
        "tracker=lpat", f"train_tracker.index={toy}", f"paths.models={tmp_path}/models",
        f"paths.metrics={tmp_path}/metrics", "train_tracker.epochs=2", "train_tracker.batch_size=2",
        "train_tracker.pairs_per_epoch=4", "train_tracker.val_fraction=0.34", "train_tracker.val_repeats=1",
        "train_tracker.num_workers=0", *(f"train_tracker.network.{k}={v}" for k, v in TINY.items()),
        "trainer.enable_progress_bar=false", *overrides,
    ], config_path=REPO / "conf")


def test_train_tracker_writes_a_checkpoint_the_tracker_loads_strictly(tmp_path, toy, monkeypatch):
    from mlflow.tracking import MlflowClient

    from tae.stages import train_tracker
    from tae.trackers import make_tracker

    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    result = train_tracker.run(_cfg(tmp_path, toy))
    out = tmp_path / "models" / "lpat"
    saved = json.loads((tmp_path / "metrics" / "train" / "lpat.json").read_text())
    assert saved["epochs"] == 2 and saved["pairs_seen"] == 8 and saved["frames"] == "high"
    assert saved["network"] == TINY and result["params"] == saved["params"] and saved["cpu_seconds"] > 0
    for key in ("loss", "cls_loss", "loc_loss", "cls2_loss", "cls3_loss"):
        assert np.isfinite(saved["val"][key]), key
    run = MlflowClient(tracking_uri=uri).get_run((out / "mlflow_run_id").read_text())
    assert run.data.tags["tracker"] == "lpat" and run.data.params["optim/optimizer"] == "adamw"  # budget=cpu
    assert len(MlflowClient(tracking_uri=uri).get_metric_history(run.info.run_id, "val/loss")) == 2
    tracker = make_tracker("lpat", weights=str(out / "last.ckpt"), options_from_checkpoint=True)
    assert tracker.architecture == TINY
    seq = load_index(toy).split("test")[0]
    tracker.init(seq.frame(0), seq.gt[0])
    assert np.isfinite(tracker.update(seq.frame(1))).all()
    with pytest.raises(Exception, match="shape mismatch"):  # the official size cannot take these weights
        make_tracker("lpat", weights=str(out / "last.ckpt"))


def test_official_recipe_without_imagenet_weights_is_refused(tmp_path, toy):
    from tae.stages import train_tracker

    cfg = _cfg(tmp_path, toy, "budget=paper")
    with pytest.raises(ConfigError, match=r"layers layer1, layer2 never train and 10 epoch\(s\) freeze"):
        train_tracker.run(cfg)


def test_untrainable_trackers_are_named(tmp_path, toy):
    from tae.stages import train_tracker

    with pytest.raises(ConfigError, match="cannot be trained by tae train-tracker; trainable: lpat"):
        train_tracker.run(_cfg(tmp_path, toy, "tracker=kcf"))


class _Crash(L.Callback):
    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        if trainer.current_epoch == 1 and batch_idx == 1:
            raise RuntimeError("simulated kill")


def _fit(toy: Path, out: Path, resume: bool = False, callbacks=()) -> TrackerModule:
    from tae.training import fit

    L.seed_everything(0)
    rule = LPATTraining()
    dm = PairDataModule(load_index(toy), rule, {}, batch_size=2, pairs_per_epoch=4, val_fraction=0.34, val_repeats=1)
    module = TrackerModule(build_network("lpat", TINY), rule,
                           {"optimizer": "sgd", "lr": 0.005, "momentum": 0.9, "scheduler": "warmup_log", "warmup_epochs": 1},
                           {"train_layers": ["layer3", "layer4", "layer5"], "train_epoch": 1})
    fit(module, dm, out, epochs=3, seed=0, resume=resume, callbacks=callbacks,
        trainer_options={"accelerator": "cpu", "enable_progress_bar": False})
    return module


def test_resume_after_a_kill_gives_the_uninterrupted_weights(tmp_path, toy):
    reference = _fit(toy, tmp_path / "straight").model.state_dict()
    with pytest.raises(RuntimeError, match="simulated kill"):
        _fit(toy, tmp_path / "killed", callbacks=[_Crash()])
    resumed = _fit(toy, tmp_path / "killed", resume=True).model.state_dict()
    for key in reference:
        assert torch.equal(reference[key], resumed[key]), key
    # layers 1 and 2 never trained; layer 3 did from epoch 1
    L.seed_everything(0)
    initial = build_network("lpat", TINY).state_dict()
    assert torch.equal(resumed["backbone.layer1.0.weight"], initial["backbone.layer1.0.weight"])
    assert not torch.equal(resumed["backbone.layer3.0.weight"], initial["backbone.layer3.0.weight"])


def test_a_checkpoint_without_training_options_is_the_official_size(tmp_path):
    from tae.enhancers.base import CheckpointError
    from tae.trackers import make_tracker
    from tae.trackers.lpat import LPAT

    plain = tmp_path / "general_model.pth"
    torch.save({"state_dict": {f"module.{k}": v for k, v in build_network("lpat", {}).state_dict().items()}}, plain)
    assert make_tracker("lpat", weights=str(plain), options_from_checkpoint=True).architecture == LPAT.architecture
    other = tmp_path / "prl.ckpt"
    torch.save({"hyper_parameters": {"tracker": "prl", "network": {}}, "state_dict": {}}, other)
    with pytest.raises(CheckpointError, match="was trained for tracker 'prl', not 'lpat'"):
        make_tracker("lpat", weights=str(other), options_from_checkpoint=True)
