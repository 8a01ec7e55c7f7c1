"""Deep tracker ports (pysot family): network and post-processing parity with the official code,
the crop hook, checkpoint errors, and `tae track` end to end with procedural weights."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
import pytest
import torch

from conftest import shared_path
from tae.enhancers.base import Enhancer
from tae.enhancers.online import OnlineEnhancer
from tae.nn.checkpoints import CheckpointError
from tae.trackers import make_tracker
from tae.trackers.deep import deep_trackers, load_tracker_weights
from tae.trackers.parity import read_box_lines, read_fixture_frames, replay_fixture
from tae.trackers.pysot_common import network_outputs

PYSOT = ["siamapn_pp", "prl", "lpat"]
FRAMES = ("data", "person11_first8")


def _procedural():
    spec = importlib.util.spec_from_file_location("procedural", shared_path("parity", "procedural.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _fixture(name: str) -> Path:
    return shared_path("parity", "trackers", name)


def _procedural_checkpoint(name: str, path: Path) -> Path:
    """The fixture's weights saved as a training script would: wrapped, with ``module.`` prefixes."""
    state = _procedural().state_dict_from_spec(_fixture(name) / "spec.json")
    torch.save({"epoch": 1, "state_dict": {f"module.{k}": v for k, v in state.items()}}, path)
    return path


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    folder = tmp_path_factory.mktemp("weights")
    return {name: _procedural_checkpoint(name, folder / f"{name}.pth") for name in PYSOT}


def test_every_port_is_registered_as_a_deep_tracker():
    assert set(PYSOT) <= set(deep_trackers())


@pytest.mark.parametrize("name", PYSOT)
def test_network_matches_the_official_outputs(name, checkpoints):
    torch.set_num_threads(1)
    fixture = _fixture(name)
    tracker = make_tracker(name, weights=str(checkpoints[name]))
    meta = json.loads((fixture / "meta.json").read_text())
    inputs, expected = np.load(fixture / "net_inputs.npz"), np.load(fixture / "net_outputs.npz")
    outputs = network_outputs(tracker.net, inputs["template"], inputs["search"])
    assert set(expected.files) <= set(outputs)
    for key in expected.files:
        got = outputs[key]
        assert got.shape == expected[key].shape, key
        err = float(np.abs(got - expected[key]).max())
        assert err <= meta["suggested_atol"][key], f"{name} {key}: max |diff| {err:.3g}"


@pytest.mark.parametrize("name", PYSOT)
def test_procedural_weights_give_the_official_boxes(name, checkpoints):
    """Crops, network and post-processing together over the 8 real frames (a weak check: the
    untrained weights make most of ``pscore`` NaN, see the fixture README)."""
    torch.set_num_threads(1)
    fixture = _fixture(name)
    atol = json.loads((fixture / "meta.json").read_text())["suggested_atol"]
    expected = read_box_lines(fixture / "boxes.txt")
    tracker = make_tracker(name, weights=str(checkpoints[name]))
    frames = read_fixture_frames(shared_path(*FRAMES))
    tracker.init(frames[0], expected[0] - np.array([0.5, 0.5, 0.0, 0.0]))
    boxes, scores = [expected[0]], [np.nan]
    for frame in frames[1:]:
        boxes.append(tracker.update(frame))
        scores.append(tracker.best_score)
    np.testing.assert_allclose(np.array(boxes), expected, rtol=0, atol=atol["boxes_px"])
    np.testing.assert_allclose(scores[1:], np.loadtxt(fixture / "scores.txt")[1:], rtol=0, atol=atol["scores"])


@pytest.mark.parametrize("name", PYSOT)
def test_post_processing_matches_the_official_tracker(name):
    fixture = _fixture(name)
    meta = json.loads((fixture / "postproc_meta.json").read_text())
    atol = meta["suggested_atol"]
    out = replay_fixture(name, fixture, shared_path(*FRAMES))
    expected = read_box_lines(fixture / "postproc_boxes.txt")
    assert out["boxes"].shape == expected.shape
    np.testing.assert_allclose(out["boxes"], expected, rtol=0, atol=atol["boxes_px"])
    scores = np.loadtxt(fixture / "postproc_scores.txt")
    assert np.isnan(out["scores"][0]) and np.isnan(scores[0])
    np.testing.assert_allclose(out["scores"][1:], scores[1:], rtol=0, atol=atol["scores"])


@pytest.mark.parametrize("name", PYSOT)
def test_crops_fed_to_the_network_match_the_official_crops(name):
    """Template of frame 1 and search crop of frame 2, as the official init/track made them."""
    inputs = np.load(_fixture(name) / "net_inputs.npz")
    net = _Recorder()
    tracker = make_tracker(name, network=net)
    frames = read_fixture_frames(shared_path(*FRAMES))
    tracker.init(frames[0], np.array([17.0, 920.0, 268.0, 129.0]))
    np.testing.assert_array_equal(net.seen[0].numpy(), inputs["template"])
    net.outputs = _scripted_outputs(name)
    tracker.update(frames[1])
    np.testing.assert_array_equal(net.seen[1].numpy(), inputs["search"])


class _Recorder:
    """A network stand-in recording its inputs and returning the fixture's frame-2 head outputs."""

    def __init__(self) -> None:
        self.seen: list[torch.Tensor] = []
        self.outputs: dict[str, np.ndarray] = {}

    def template(self, z):
        self.seen.append(z.clone())

    def track(self, x):
        self.seen.append(x.clone())
        return {k: torch.from_numpy(v.copy()) for k, v in self.outputs.items()}


def _scripted_outputs(name: str, frame: int = 2) -> dict[str, np.ndarray]:
    data = np.load(_fixture(name) / "postproc_inputs.npz")
    return {k[: -len(f"_f{frame}")]: data[k] for k in data.files if k.endswith(f"_f{frame}")}


class _SeeingEnhancer(Enhancer):
    """Records what the crop hook hands it and brightens by a fixed gain."""

    name = "seeing"

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[torch.Tensor] = []

    def enhance(self, x):
        self.seen.append(x.clone())
        return x * 1.5


@pytest.mark.parametrize("name", PYSOT)
@pytest.mark.parametrize("channel_order", ["rgb", "bgr"])
def test_crop_hook_sees_the_template_and_search_crops(name, channel_order):
    net = _Recorder()
    net.outputs = _scripted_outputs(name)
    tracker = make_tracker(name, network=net)
    enhancer = _SeeingEnhancer()
    tracker.set_enhancer(OnlineEnhancer(enhancer, channel_order=channel_order), where="crops")
    frames = read_fixture_frames(shared_path(*FRAMES))
    box = np.array([17.0, 920.0, 268.0, 129.0])
    tracker.init(frames[0], box)
    template_box = tracker.crop_box
    tracker.update(frames[1])
    assert [tuple(x.shape) for x in enhancer.seen] == [(1, 3, 127, 127), (1, 3, 287, 287)]
    for seen, fed in zip(enhancer.seen, net.seen):
        assert 0.0 <= float(seen.min()) and float(seen.max()) <= 1.0 and float(seen.max()) > 0.1
        # the network eats BGR 0-255; the enhancer sees RGB unless channel_order=bgr
        bgr = seen.flip(1) if channel_order == "rgb" else seen
        np.testing.assert_allclose(fed.numpy(), (bgr * 1.5).clamp(0, 1).numpy() * 255, rtol=0, atol=1e-3)
    # the template crop: a 391 px context square around the box, scaled to 127 px
    scale = 127 / 391
    np.testing.assert_allclose(template_box[2:], box[2:] * scale)
    assert abs(template_box[0] + template_box[2] / 2 - 63.5) < scale and abs(template_box[1] + template_box[3] / 2 - 63.5) < scale


@pytest.mark.parametrize("name", PYSOT)
def test_identity_crop_enhancer_changes_no_box(name, checkpoints):
    torch.set_num_threads(1)
    frames = [f[800:1080, 0:480].copy() for f in read_fixture_frames(shared_path(*FRAMES))[:3]]
    box = np.array([17.0, 120.0, 268.0, 129.0])

    def run(hooked: bool) -> np.ndarray:
        tracker = make_tracker(name, weights=str(checkpoints[name]))
        if hooked:
            from tae.enhancers import load_enhancer

            tracker.set_enhancer(OnlineEnhancer(load_enhancer("none")), where="crops")
            assert tracker.crop_enhancer is None  # as the runner skips it: its /255, x255 is not exact
        return np.array([tracker.init(frames[0], box)] + [tracker.update(f) for f in frames[1:]])

    np.testing.assert_array_equal(run(True), run(False))


def test_checkpoint_errors_are_one_line_and_name_the_file(tmp_path, checkpoints):
    good = checkpoints["siamapn_pp"]
    with pytest.raises(CheckpointError, match="tracker.weights is not set; it needs general\\+\\+.pth") as err:
        make_tracker("siamapn_pp")
    assert "vision4robotics/SiamAPN" in str(err.value)
    missing = tmp_path / "nowhere.pth"
    with pytest.raises(CheckpointError, match="does not exist") as err:
        make_tracker("siamapn_pp", weights=str(missing))
    assert str(missing) in str(err.value) and "general++.pth" in str(err.value)
    truncated = tmp_path / "truncated.pth"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="cannot read as a PyTorch checkpoint") as err:
        make_tracker("siamapn_pp", weights=str(truncated))
    assert str(truncated) in str(err.value)
    foreign = tmp_path / "foreign.pth"
    state = torch.load(good, weights_only=True)["state_dict"]
    torch.save({**{k: v for k, v in state.items() if not k.startswith("module.new.")},
                "module.grader.vit.head.weight": torch.zeros(3)}, foreign)
    with pytest.raises(CheckpointError) as err:
        make_tracker("siamapn_pp", weights=str(foreign))
    message = str(err.value)
    assert str(foreign) in message and "missing keys" in message and "unexpected keys" in message
    assert "missing keys (" in message and "new.conv1.0.weight" in message and "grader.vit.head.weight" in message
    assert "\n" not in message


def test_weights_load_strictly_from_the_usual_containers(tmp_path, checkpoints):
    state = torch.load(checkpoints["siamapn_pp"], weights_only=True)["state_dict"]
    plain = {k.removeprefix("module."): v for k, v in state.items()}
    for i, wrapped in enumerate(({"net": plain}, {"model": plain}, plain)):
        path = tmp_path / f"w{i}.pth"
        torch.save(wrapped, path)
        net = make_tracker("siamapn_pp", network=None, weights=str(path)).net
        assert torch.equal(net.state_dict()["new.cls1.weight"], plain["new.cls1.weight"])
    from tae.trackers.siamapn_pp import SiamAPNpp

    net = SiamAPNpp.build_network()
    del plain["new.cls3.bias"]
    torch.save(plain, tmp_path / "short.pth")
    with pytest.raises(CheckpointError, match=r"missing keys \(1\): new.cls3.bias"):
        load_tracker_weights(net, tmp_path / "short.pth", "siamapn_pp", SiamAPNpp.checkpoint)


def test_unknown_options_and_devices_are_refused():
    with pytest.raises(TypeError, match="unknown option.*penalty"):
        make_tracker("siamapn_pp", network=_Recorder(), penaltyk=0.1)
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA is not available"):
            make_tracker("siamapn_pp", network=_Recorder(), device="cuda")


def test_lpat_ties_the_encoder_norms_and_adds_its_window_mask_to_the_logits(checkpoints):
    from tae.trackers.lpat import local_window_mask

    transformer = make_tracker("lpat", weights=str(checkpoints["lpat"])).net.grader.transformer
    assert transformer.encoder1.norm is transformer.encoder2.norm
    state = _procedural().state_dict_from_spec(_fixture("lpat") / "spec.json")
    # both keys are in the file; the tied module ends up with encoder2's values (loaded last)
    assert torch.equal(transformer.encoder1.norm.weight, state["grader.transformer.encoder2.norm.weight"])
    mask = local_window_mask(11, 11)
    assert mask.dtype == torch.float32 and mask.shape == (121, 121)
    centre, corner = 5 * 11 + 5, 0
    assert mask[centre].reshape(11, 11)[3:8, 3:8].eq(0).all() and mask[centre].sum() == 121 - 25
    assert mask[corner].reshape(11, 11)[:3, :3].eq(0).all() and mask[corner].sum() == 121 - 9


def test_prl_keeps_the_unused_timm_tensors_of_its_checkpoint(checkpoints):
    net = make_tracker("prl", weights=str(checkpoints["prl"])).net
    assert tuple(net.grader.vit.pos_embed.shape) == (1, 256 ** 2 + 1, 192)
    assert {"grader.vit.cls_token", "grader.vit.head.weight", "grader.vit.norm.bias"} <= set(net.state_dict())


def _track_argv(tmp_path: Path, name: str, weights: Path, *extra: str) -> list[str]:
    return ["++dataset.name=tiny", f"paths.prepared={tmp_path / 'prepared'}", f"paths.data={tmp_path / 'data'}",
            f"paths.results={tmp_path / 'results'}", f"tracker={name}", f"tracker.weights={weights}",
            "track.isolate=false", "track.n_jobs=1", "track.torch_threads=1", "track.mlflow=false", *extra]


@pytest.mark.parametrize("name", PYSOT)
def test_tae_track_runs_the_port_with_tae_in_its_crops(name, checkpoints, tmp_path):
    from tiny_benchmark import make_tiny_benchmark

    from tae.stages import track
    from tae.stages.config import compose

    (seq,) = make_tiny_benchmark(tmp_path / "prepared", n_sequences=1, n_frames=3)
    outcome = track.run(compose(_track_argv(tmp_path, name, checkpoints[name], "enhancer=tae", "track.mode=auto")))
    assert outcome.ran == [seq.name] and not outcome.failures
    boxes = np.loadtxt(outcome.out_dir / f"{seq.name}.txt", delimiter=",")
    assert boxes.shape == (len(seq), 4) and np.isfinite(boxes).all()
    np.testing.assert_array_equal(boxes[0], seq.gt[0])
    summary = json.loads((outcome.out_dir / "summary.json").read_text())
    assert summary["mode"] == "online" and summary["enhance_at"] == "crops"
    assert summary["fps_total"] < summary["fps_tracker"]  # TAE's time in the crop hook is counted


def test_tae_track_without_weights_says_which_file_and_where_in_one_line(tmp_path, capsys):
    from tiny_benchmark import make_tiny_benchmark

    from tae.stages import track

    make_tiny_benchmark(tmp_path / "prepared", n_sequences=1, n_frames=3)
    argv = [a for a in _track_argv(tmp_path, "lpat", Path("unused")) if not a.startswith("tracker.weights")]
    assert track.main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "tracker.weights is not set" in err
    assert "general_model.pth" in err and "vision4robotics/LPAT" in err


@pytest.mark.slow
def test_tae_track_runs_every_port_on_nightsynth(checkpoints, tmp_path):
    from tae.data import write_index
    from tae.data.nightsynth import build_benchmark
    from tae.stages import track
    from tae.stages.config import compose

    prepared = tmp_path / "prepared"
    bench = build_benchmark(prepared / "synth" / "frames", preset="tiny", seed=0)
    write_index(bench, prepared / "synth" / "index.json")
    first = bench.splits["test"][0]
    for name in PYSOT:
        argv = _track_argv(tmp_path, name, checkpoints[name], "enhancer=tae", "track.mode=auto",
                           f"track.sequences=[{first}]")
        outcome = track.run(compose(["dataset=synth", *argv[1:]]))
        assert outcome.ran == [first] and not outcome.failures
        boxes = np.loadtxt(outcome.out_dir / f"{first}.txt", delimiter=",")
        assert boxes.shape == (len(bench[first]), 4) and np.isfinite(boxes).all()


@settings(max_examples=25, deadline=None)
@given(rows=st.integers(1, 13), window=st.sampled_from([1, 3, 5, 7]))
def test_lpat_window_mask_is_the_official_padded_block_loop(rows, window):
    """The official ``LOGO`` loop: per query cell, ones on a grid padded by ``window - 1``, the
    ``window``² block from the cell zeroed, the centre cropped back (square maps, as LPAT's are)."""
    from tae.trackers.lpat import local_window_mask

    expected = torch.ones(rows * rows, rows * rows)
    half = window // 2
    for i in range(rows):
        for j in range(rows):
            grid = torch.ones(rows + window - 1, rows + window - 1)
            grid[i:i + window, j:j + window] = 0
            expected[i * rows + j] = grid[half:rows + half, half:rows + half].reshape(-1)
    assert torch.equal(local_window_mask(rows, rows, window), expected)


def test_track_mode_auto_reads_the_offline_frames_for_trackers_without_a_crop_hook(tmp_path):
    from tiny_benchmark import make_tiny_benchmark

    from tae.stages import enhance, track
    from tae.stages.config import compose

    make_tiny_benchmark(tmp_path / "prepared", n_sequences=1, n_frames=3)
    argv = [a for a in _track_argv(tmp_path, "kcf", Path("unused")) if not a.startswith("tracker.weights")]
    argv += ["enhancer=gamma", "enhance.isolate=false", "enhance.mlflow=false"]
    enhance.run(compose(argv))
    outcome = track.run(compose([*argv, "track.mode=auto"]))
    assert json.loads((outcome.out_dir / "summary.json").read_text())["mode"] == "offline"
