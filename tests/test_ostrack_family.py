"""OSTrack and AVTrack ports: network and post-processing parity with the official code, crop hook,
checkpoint errors, and `tae track` end to end (fixtures in ../shared/parity/trackers)."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import shared_path
from tae.data import write_index
from tae.data.nightsynth import build_benchmark
from tae.enhancers import load_enhancer
from tae.enhancers.base import Enhancer
from tae.enhancers.online import OnlineEnhancer
from tae.nn.checkpoints import CheckpointError
from tae.stages import track
from tae.stages.config import compose
from tae.trackers import make_tracker
from tae.trackers.avtrack import AVTrack, AVTrackNet
from tae.trackers.ortrack import ORTrack, ORTrackNet
from tae.trackers.ostrack import OSTrack, OSTrackNet, centre_token_mask
from tae.trackers.ostrack_family import box_in_crop, clip_box, hann2d, sample_target
from tae.trackers.parity import read_box_lines, read_fixture_frames, replay_fixture

torch.set_num_threads(1)


def _procedural():
    spec = importlib.util.spec_from_file_location("procedural", shared_path("parity", "procedural.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _fixture(name: str):
    return shared_path("parity", "trackers", name)


def _outputs(out: dict, key: str) -> np.ndarray:
    """A network output by its fixture name (lists are stored as ``<name>_<i>``)."""
    for listed in ("removed_indexes_s", "probs_active"):
        if key.startswith(listed + "_"):
            return out[listed][int(key.rsplit("_", 1)[1])].numpy()
    return out[key].numpy()


NETWORKS = {
    "ostrack": (lambda: OSTrackNet(), ""),
    "avtrack": (lambda: AVTrackNet("manual"), ""),
    "avtrack_fused": (lambda: AVTrackNet("fused"), "_fused_attn"),
}


@pytest.mark.parametrize("variant", sorted(NETWORKS))
def test_network_matches_the_official_outputs(variant):
    build, suffix = NETWORKS[variant]
    folder = _fixture(variant.split("_")[0])
    meta = json.loads((folder / "meta.json").read_text())
    net = build().eval()
    net.load_state_dict(_procedural().state_dict_from_spec(folder / "spec.json"), strict=True)
    inputs = np.load(folder / "net_inputs.npz")
    ref = np.load(folder / f"net_outputs{suffix}.npz")
    template, search = torch.from_numpy(inputs["template"]), torch.from_numpy(inputs["search"])
    with torch.inference_mode():
        if variant == "ostrack":
            mask = torch.from_numpy(inputs["ce_template_mask"])
            assert torch.equal(mask, centre_token_mask(8))  # what our tracker passes
            out = net(template, search, ce_template_mask=mask)
        else:
            out = net(template, search)
    atol = meta["suggested_atol"]
    for key in ref.files:
        tol = atol.get(key, atol.get(key.rsplit("_", 1)[0] + "_*"))
        np.testing.assert_allclose(_outputs(out, key), ref[key], rtol=0, atol=tol, err_msg=f"{variant} {key}")


def test_avtrack_attention_branches_are_told_apart_by_the_fixtures():
    """Each variant misses the other branch's backbone_feat by more than the fixture's atol."""
    folder = _fixture("avtrack")
    state = _procedural().state_dict_from_spec(folder / "spec.json")
    inputs = np.load(folder / "net_inputs.npz")
    atol = json.loads((folder / "meta.json").read_text())["suggested_atol"]["backbone_feat"]
    for attention, other in (("manual", "_fused_attn"), ("fused", "")):
        net = AVTrackNet(attention).eval()
        net.load_state_dict(state, strict=True)
        with torch.inference_mode():
            feat = net(torch.from_numpy(inputs["template"]), torch.from_numpy(inputs["search"]))["backbone_feat"]
        assert np.abs(feat.numpy() - np.load(folder / f"net_outputs{other}.npz")["backbone_feat"]).max() > 5 * atol


@pytest.mark.parametrize("name", ["ostrack", "avtrack"])
def test_post_processing_replays_the_official_boxes(name):
    folder = _fixture(name)
    meta = json.loads((folder / "postproc_meta.json").read_text())
    result = replay_fixture(name, folder, shared_path("data", "person11_first8"))
    expected = read_box_lines(folder / "postproc_boxes.txt")
    assert result["scores"] is None and result["boxes"].shape == expected.shape == (8, 4)
    np.testing.assert_allclose(result["boxes"], expected, rtol=0, atol=meta["suggested_atol"]["boxes_px"])
    # dtype-faithful re-typing: the strict tolerance holds too
    np.testing.assert_allclose(result["boxes"], expected, rtol=0, atol=meta["suggested_atol_strict"]["boxes_px"])


def test_ortrack_post_processing_replays_avtracks_official_boxes():
    """ORTrack's test tracker post-processes exactly as AVTrack's, so AVTrack's fixture applies."""
    folder = _fixture("avtrack")
    result = replay_fixture("ortrack", folder, shared_path("data", "person11_first8"))
    expected = read_box_lines(folder / "postproc_boxes.txt")
    atol = json.loads((folder / "postproc_meta.json").read_text())["suggested_atol_strict"]["boxes_px"]
    np.testing.assert_allclose(result["boxes"], expected, rtol=0, atol=atol)


def _procedural_tracker(name: str, **options):
    folder = _fixture(name.split("_")[0])
    net = (OSTrackNet() if name == "ostrack" else AVTrackNet(options.get("attention", "manual"))).eval()
    net.load_state_dict(_procedural().state_dict_from_spec(folder / "spec.json"), strict=True)
    return (OSTrack if name == "ostrack" else AVTrack)(network=net, **options)


def _run(tracker, frames, init_box):
    return np.array([tracker.init(frames[0], init_box)] + [tracker.update(f) for f in frames[1:]])


@pytest.mark.parametrize("attention,suffix", [("manual", ""), ("fused", "_fused_attn")])
def test_avtrack_with_procedural_weights_reproduces_the_official_run(attention, suffix):
    folder = _fixture("avtrack")
    frames = read_fixture_frames(shared_path("data", "person11_first8"))
    expected = read_box_lines(folder / f"boxes{suffix}.txt")
    tracker = _procedural_tracker("avtrack", attention=attention)
    boxes = _run(tracker, frames, expected[0])
    atol = json.loads((folder / "meta.json").read_text())["suggested_atol"]["boxes_px"]
    np.testing.assert_allclose(boxes, expected, rtol=0, atol=atol)
    inputs = np.load(folder / "net_inputs.npz")  # the template crop is the official one
    np.testing.assert_allclose(tracker.template.numpy(), inputs["template"], rtol=0, atol=1e-6)


@pytest.mark.slow
def test_ostrack_with_procedural_weights_reproduces_the_official_run():
    """ViT-B on 8 full-HD frames (tens of seconds on CPU). Lines 7-8 sit on a 3e-7 argmax gap."""
    folder = _fixture("ostrack")
    frames = read_fixture_frames(shared_path("data", "person11_first8"))
    expected = read_box_lines(folder / "boxes.txt")
    tracker = _procedural_tracker("ostrack")
    boxes = _run(tracker, frames, expected[0])
    atol = json.loads((folder / "meta.json").read_text())["suggested_atol"]["boxes_px_frames_1_to_6"]
    np.testing.assert_allclose(boxes[:6], expected[:6], rtol=0, atol=atol)
    np.testing.assert_allclose(tracker.template.numpy(), np.load(folder / "net_inputs.npz")["template"], rtol=0, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# pieces checked without fixtures


def test_hann_window_is_the_centred_official_one():
    window = hann2d(16)[0, 0]
    assert window.shape == (16, 16) and window.dtype == torch.float32
    torch.testing.assert_close(window, window.flip(0), rtol=0, atol=1e-7)
    torch.testing.assert_close(window, window.T, rtol=0, atol=0)
    assert int(window.argmax()) in (7 * 16 + 7, 7 * 16 + 8, 8 * 16 + 7, 8 * 16 + 8)  # the four centre cells
    assert float(window.min()) > 0  # the zeros of the window fall just outside the grid


def test_clip_box_keeps_a_margin_inside_the_frame():
    assert clip_box([-20.0, 5.0, 50.0, 30.0], 100, 200, margin=10) == [0, 5.0, 30.0, 30.0]
    assert clip_box([195.0, 95.0, 50.0, 30.0], 100, 200, margin=10) == [190, 90, 10, 10]


coordinate = st.floats(-500, 800, allow_nan=False)
extent = st.floats(0, 600, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(x=coordinate, y=coordinate, w=extent, h=extent, width=st.integers(20, 400), height=st.integers(20, 400))
def test_clip_box_always_returns_a_box_of_at_least_the_margin_inside_the_frame(x, y, w, h, width, height):
    cx, cy, cw, ch = clip_box([x, y, w, h], height, width, margin=10)
    assert 0 <= cx <= width - 10 and 0 <= cy <= height - 10 and cw >= 10 and ch >= 10
    assert cx + cw <= width and cy + ch <= height
    if 0 <= x and 0 <= y and x + w <= width and y + h <= height and w >= 10 and h >= 10:
        np.testing.assert_allclose([cx, cy, cw, ch], [x, y, w, h], rtol=0, atol=1e-9)  # kept (w = x2 - x1)


@settings(max_examples=60, deadline=None)
@given(x=st.floats(-30, 90), y=st.floats(-30, 60), w=st.floats(2, 40), h=st.floats(2, 40),
       factor=st.sampled_from([2.0, 4.0, 5.0]), size=st.sampled_from([32, 64]))
def test_the_box_in_the_crop_is_centred_up_to_the_corner_rounding(x, y, w, h, factor, size):
    frame = np.full((60, 90, 3), 128, dtype=np.uint8)
    crop, resize_factor, origin = sample_target(frame, [x, y, w, h], factor, size)
    assert crop.shape == (size, size, 3) and crop.dtype == np.uint8
    assert origin[2] == int(np.ceil(np.sqrt(w * h) * factor)) and resize_factor == size / origin[2]
    bx, by, bw, bh = box_in_crop([x, y, w, h], origin, resize_factor)
    np.testing.assert_allclose([bw, bh], [w * resize_factor, h * resize_factor])
    for centre in (bx + bw / 2, by + bh / 2):
        assert abs(centre - size / 2) <= 0.5 * resize_factor + 1e-9


def test_sample_target_pads_with_zeros_and_reports_its_geometry():
    frame = np.full((40, 60, 3), 200, dtype=np.uint8)
    crop, factor, (x1, y1, side) = sample_target(frame, [0.0, 0.0, 10.0, 10.0], 4.0, 64)
    assert crop.shape == (64, 64, 3) and side == 40 and factor == 64 / 40 and (x1, y1) == (-15, -15)
    assert crop[0, 0].tolist() == [0, 0, 0] and crop[40, 40].tolist() == [200, 200, 200]
    off = sample_target(frame, [0.0, -3.0, 2.0, 2.0], 2.0, 32)  # the crop lies wholly above the frame
    assert off[0].shape == (32, 32, 3) and not off[0].any() and off[2] == (-1, -4, 4)
    with pytest.raises(ValueError, match="too small"):
        sample_target(frame, [5.0, 5.0, 0.0, 0.0], 2.0, 64)


class Recorder(Enhancer):
    """Identity enhancer that keeps every crop it is given (what the hook hands over)."""

    name = "recorder"

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[torch.Tensor] = []

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        self.seen.append(x.clone())
        return x


def _frames(n: int = 4) -> list[np.ndarray]:
    """Small frames with a red target on a blue-green background that drifts right."""
    rng = np.random.default_rng(0)
    frames = []
    for i in range(n):
        frame = np.zeros((96, 128, 3), dtype=np.uint8)
        frame[..., 1] = rng.integers(30, 60, (96, 128))
        frame[..., 2] = 90
        frame[40:56, 50 + 2 * i:70 + 2 * i] = (230, 20, 20)
        frames.append(frame)
    return frames


RANDOM_NETWORKS = {"avtrack": AVTrackNet, "ortrack": ORTrackNet, "ostrack": OSTrackNet}


@pytest.fixture(scope="module")
def random_networks():
    """One seeded, untrained network per port (built once: ViT-B takes seconds)."""
    nets = {}
    for name, build in RANDOM_NETWORKS.items():
        torch.manual_seed(0)
        nets[name] = build().eval()
    return nets


def _tracker(name: str, network, **options):
    return make_tracker(name, network=network, **options)


@pytest.mark.parametrize("name", sorted(RANDOM_NETWORKS))
@pytest.mark.parametrize("order", ["rgb", "bgr"])
def test_crop_hook_sees_template_and_search_crops_in_rgb_with_the_target_box(name, order, random_networks):
    tracker = _tracker(name, random_networks[name])
    recorder = Recorder()
    tracker.set_enhancer(OnlineEnhancer(recorder, channel_order=order), where="crops")
    frames, box = _frames(), np.array([50.0, 40.0, 20.0, 16.0])
    tracker.init(frames[0], box)
    template_box = tracker.crop_box.copy()
    tracker.update(frames[1])
    search_box = tracker.crop_box.copy()
    (template, search) = recorder.seen
    assert template.shape == (1, 3, 128, 128) and search.shape == (1, 3, 256, 256)
    for crop in (template, search):
        assert 0.0 <= float(crop.min()) and float(crop.max()) <= 1.0  # the enhancer's [0, 1] convention
    crop, factor, (x1, y1, _) = sample_target(frames[0], box.tolist(), 2.0, 128)
    seen_rgb = template[0] if order == "rgb" else template[0].flip(0)
    np.testing.assert_allclose(seen_rgb.permute(1, 2, 0).numpy() * 255.0, crop, atol=1e-4)
    # the target (red in RGB) fills the middle of the template; its box is the init box in crop pixels
    centre = seen_rgb[:, 60:68, 60:68].mean(dim=(1, 2))
    assert centre[0] > 0.8 and centre[2] < 0.2
    np.testing.assert_allclose(template_box, [(50 - x1) * factor, (40 - y1) * factor, 20 * factor, 16 * factor])
    assert np.allclose(template_box[2:], [20 * 128 / 36, 16 * 128 / 36])  # side ceil(2 sqrt(320)) = 36
    np.testing.assert_allclose(search_box[2:], [20 * 256 / 72, 16 * 256 / 72])  # the previous (init) box
    assert abs(search_box[0] + search_box[2] / 2 - 128) <= 256 / 72  # centred up to the crop's rounding


@pytest.mark.parametrize("name", sorted(RANDOM_NETWORKS))
def test_the_none_enhancer_in_the_crop_hook_changes_no_box(name, random_networks):
    net = random_networks[name]
    frames, box = _frames(3), np.array([50.0, 40.0, 20.0, 16.0])
    plain = _run(_tracker(name, net), frames, box)
    hooked = _tracker(name, net)
    hooked.set_enhancer(OnlineEnhancer(load_enhancer("none")), where="crops")
    np.testing.assert_array_equal(_run(hooked, frames, box), plain)
    lifted = _tracker(name, net)
    lifted.set_enhancer(OnlineEnhancer(load_enhancer("gamma")), where="crops")
    _run(lifted, frames, box)
    assert lifted.enhance_seconds > 0  # the hook really ran the enhancer


def test_crop_factors_are_options(random_networks):
    frame, box = _frames(1)[0], np.array([50.0, 40.0, 20.0, 16.0])
    tracker = _tracker("avtrack", random_networks["avtrack"], search_factor=3.0)
    tracker.init(frame, box)
    tracker.update(frame)
    np.testing.assert_allclose(tracker.crop_box[2:], [20 * 256 / 54, 16 * 256 / 54])  # side ceil(3 sqrt(320))
    with pytest.raises(ValueError, match="search_factor and template_factor must be > 0"):
        _tracker("ortrack", random_networks["ortrack"], template_factor=0.0)


def test_ostrack_384_config_builds_and_runs_its_grids():
    torch.manual_seed(0)
    net = OSTrackNet(192, 384)
    tracker = OSTrack(network=net, config=384)
    assert (tracker.template_size, tracker.search_size, tracker.search_factor) == (192, 384, 5.0)
    assert OSTrack(network=net, config=384, search_factor=4.5).search_factor == 4.5
    assert tracker.output_window.shape == (1, 1, 24, 24) and tracker.label == "ostrack384"
    assert int(tracker.ce_template_mask.nonzero()[0, 1]) == 5 * 12 + 5
    assert net.backbone.pos_embed_x.shape == (1, 576, 768) and net.backbone.pos_embed_z.shape == (1, 144, 768)
    with pytest.raises(ValueError, match="256 or 384"):
        OSTrack(network=net, config=512)
    # one step through the 384 network: 576 search tokens, 3 eliminations, the 24 x 24 head
    frames, box = _frames(2), np.array([50.0, 40.0, 20.0, 16.0])
    boxes = _run(tracker, frames, box)
    assert tracker.template.shape == (1, 3, 192, 192) and np.isfinite(boxes).all()
    with torch.inference_mode():
        out = net(tracker.template, torch.zeros(1, 3, 384, 384), ce_template_mask=tracker.ce_template_mask)
    assert out["score_map"].shape == (1, 1, 24, 24) and out["backbone_feat"].shape == (1, 144 + 576, 768)
    kept = [576]
    for removed in out["removed_indexes_s"]:
        kept.append(kept[-1] - removed.shape[1])
    assert kept == [576, 404, 283, 199]  # ceil(0.7 n) kept at each elimination


# ---------------------------------------------------------------------------------------------
# checkpoints


@pytest.fixture(scope="module")
def avtrack_checkpoint(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ckpt") / "AVTrack_ep0300.pth.tar"
    torch.save({"net": AVTrackNet().state_dict(), "epoch": 300}, path)
    return path


def test_a_released_style_checkpoint_loads_strictly(avtrack_checkpoint, tmp_path):
    tracker = make_tracker("avtrack", weights=str(avtrack_checkpoint))
    state = torch.load(avtrack_checkpoint, weights_only=True)["net"]
    assert all(torch.equal(v, state[k]) for k, v in tracker.net.state_dict().items())
    wrapped = tmp_path / "wrapped.pth"  # DataParallel-saved: module. prefixes
    torch.save({"state_dict": {f"module.{k}": v for k, v in state.items()}}, wrapped)
    make_tracker("avtrack", weights=str(wrapped))


def test_bad_checkpoints_give_one_line_naming_the_file(avtrack_checkpoint, tmp_path):
    cases = {}
    cases["missing"] = tmp_path / "nope.pth.tar"
    truncated = tmp_path / "truncated.pth.tar"
    truncated.write_bytes(avtrack_checkpoint.read_bytes()[:5000])
    cases["truncated"] = truncated
    foreign = tmp_path / "foreign.pth.tar"
    state = torch.load(avtrack_checkpoint, weights_only=True)["net"]
    torch.save({"net": {k: v for k, v in state.items() if not k.startswith("global_stat_x")}}, foreign)
    cases["foreign"] = foreign
    for what, path in cases.items():
        with pytest.raises(CheckpointError) as err:
            make_tracker("avtrack", weights=str(path))
        message = str(err.value)
        assert str(path) in message and "\n" not in message, what
    with pytest.raises(CheckpointError, match="global_stat_x.dense1.weight"):
        make_tracker("avtrack", weights=str(foreign))
    with pytest.raises(CheckpointError, match="does not fit.*shape mismatch"):  # AVTrack weights are not OSTrack's
        make_tracker("ostrack", weights=str(avtrack_checkpoint))
    with pytest.raises(CheckpointError, match="OSTrack_ep0300.pth.tar"):  # unset: says what to get
        make_tracker("ostrack", weights="???")


# ---------------------------------------------------------------------------------------------
# ORTrack (no recording of the official network exists: its layout and the shared code path)


def test_ortrack_has_the_official_layout_and_variants():
    net = ORTrackNet("deit")
    keys = set(net.state_dict())
    assert {"backbone.pos_embed_z", "backbone.pos_embed_x", "backbone.cls_token", "backbone.pos_embed",
            "box_head.conv5_size.weight", "backbone.blocks.11.mlp.fc2.bias"} <= keys
    assert not any("active_score" in k or "global_stat" in k for k in keys)
    # ORTrack-DeiT is AVTrack-DeiT's backbone without the adaptive gates and the MI estimator
    avtrack = {k for k in AVTrackNet().state_dict() if "active_score" not in k and "global_stat" not in k}
    assert keys == avtrack
    assert len(ORTrackNet("deit_distilled").backbone.blocks) == 6
    tracker = ORTrack(network=ORTrackNet("deit_distilled").eval(), variant="deit_distilled")
    assert tracker.label == "ortrack_d" and "deit_tiny_distilled_patch16_224" in tracker.checkpoint.file
    with pytest.raises(ValueError, match="variant"):
        ORTrackNet("vit")


def test_ortrack_attention_branches_differ_only_by_rounding():
    torch.manual_seed(0)
    manual, fused = ORTrackNet(attention="manual").eval(), ORTrackNet(attention="fused").eval()
    fused.load_state_dict(manual.state_dict(), strict=True)
    z, x = torch.randn(1, 3, 128, 128), torch.randn(1, 3, 256, 256)
    with torch.inference_mode():
        a, b = manual(z, x), fused(z, x)
    torch.testing.assert_close(a["backbone_feat"], b["backbone_feat"], rtol=0, atol=1e-4)
    torch.testing.assert_close(a["score_map"], b["score_map"], rtol=0, atol=1e-5)


# ---------------------------------------------------------------------------------------------
# `tae track` end to end on a tiny NightSynth, TAE in the crops


@pytest.fixture(scope="module")
def night(tmp_path_factory):
    root = tmp_path_factory.mktemp("night")
    bench = build_benchmark(root / "data" / "synth", preset="tiny", seed=0, n_train=1, n_test=1,
                            min_length=4, max_length=4, texture_size=512)
    write_index(bench, root / "prepared" / "synth" / "index.json")
    return root, bench


def _seeded_weights(path, build):
    torch.manual_seed(0)
    torch.save({"net": build().state_dict()}, path)
    return path


def _track(root, *extra):
    argv = ["dataset=synth", f"paths.prepared={root / 'prepared'}", f"paths.data={root / 'data'}",
            f"paths.results={root / 'results'}", "track.isolate=false", "track.mlflow=false", "track.split=test",
            "track.torch_threads=1", *extra]
    return track.run(compose(argv))


def _check_results(out, seq):
    boxes = np.loadtxt(out / f"{seq.name}.txt", delimiter=",")
    assert boxes.shape == (len(seq), 4) and np.isfinite(boxes).all()
    np.testing.assert_array_equal(boxes[0], seq.gt[0])
    width, height = seq.frame_size
    assert (boxes[1:, 0] >= 0).all() and (boxes[1:, 0] <= width - 10).all() and (boxes[1:, 2:] >= 10).all()
    return boxes


@pytest.mark.parametrize("name,build,checkpoint", [
    ("avtrack", AVTrackNet, "AVTrack_ep0300.pth.tar"),
    pytest.param("ortrack", ORTrackNet, "ORTrack_ep0300.pth.tar", marks=pytest.mark.slow),  # the same code path
])
def test_tae_track_runs_the_deit_ports_online_with_tae_in_their_crops(night, name, build, checkpoint):
    root, bench = night
    weights = _seeded_weights(root / checkpoint, build)
    (seq,) = [bench[s] for s in bench.splits["test"]]
    outcome = _track(root, f"tracker={name}", f"tracker.weights={weights}", "enhancer=tae",
                     "track.mode=online", "track.enhance_at=crops")
    assert not outcome.failures and outcome.ran == [seq.name]
    out = root / "results" / "synth" / name / "tae"
    _check_results(out, seq)
    timing = json.loads((out / "timing" / f"{seq.name}.json").read_text())
    assert timing["enhance_at"] == "crops" and all(t > 0 for t in timing["enhance_s"])
    plain = _track(root, f"tracker={name}", f"tracker.weights={weights}")
    assert not plain.failures
    assert (root / "results" / "synth" / name / "none" / f"{seq.name}.txt").is_file()


@pytest.mark.slow
def test_tae_track_runs_ostrack_256_online_with_tae_in_its_crops(night):
    """ViT-B: a few frames take tens of seconds on a loaded CPU."""
    root, bench = night
    weights = _seeded_weights(root / "OSTrack_ep0300.pth.tar", OSTrackNet)
    (seq,) = [bench[name] for name in bench.splits["test"]]
    outcome = _track(root, "tracker=ostrack", f"tracker.weights={weights}", "enhancer=tae",
                     "track.mode=online", "track.enhance_at=crops")
    assert not outcome.failures
    _check_results(root / "results" / "synth" / "ostrack" / "tae", seq)


def test_tae_track_says_which_checkpoint_is_missing(night, capsys):
    root, _ = night
    base = ["dataset=synth", f"paths.prepared={root / 'prepared'}", f"paths.data={root / 'data'}",
            f"paths.results={root / 'results'}", "track.isolate=false", "track.mlflow=false", "track.split=test"]
    for extra, expected in ((["tracker=avtrack"], "tracker.weights is not set; it needs AVTrack_ep0300.pth.tar"),
                            (["tracker=ostrack", "tracker.config=384"], "vitb_384_mae_ce_32x4_ep300, published"),
                            (["tracker=ortrack", f"tracker.weights={root / 'absent' / 'ORTrack_ep0300.pth.tar'}"],
                             "ORTrack_ep0300.pth.tar: checkpoint file does not exist")):
        assert track.main(base + extra) == 1
        err = capsys.readouterr().err.strip()
        assert expected in err and "\n" not in err and err.startswith("tae track: "), err
