"""Zero-DCE++, SCI, RUAS and PairLIE: parity with the official outputs, float64 re-derivations of
the official forward passes at odd sizes, padding behaviour, and checkpoint loading errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from conftest import shared_path
from tae.enhancers import load_enhancer
from tae.nn.checkpoints import CheckpointError

FIXTURES = {
    # fixture: (enhancer name, weights file, options)
    "zero_dce_pp": ("zero_dce_pp", "Epoch99.pth", {}),
    "sci_medium": ("sci", "medium.pt", {}),
    "ruas_lol": ("ruas", "lol.pt", {"variant": "lol"}),
    "ruas_dark": ("ruas", "dark.pt", {"variant": "dark"}),
    "pairlie": ("pairlie", "PairLIE.pth", {}),
}
PARAMS = {"zero_dce_pp": 10_561, "sci": 258, "ruas": 3_438, "pairlie": 341_767}


def read_rgb(path: Path) -> torch.Tensor:
    return torch.from_numpy(np.array(Image.open(path).convert("RGB"))).permute(2, 0, 1)[None].float() / 255.0


def night_image(h: int, w: int, seed: int) -> torch.Tensor:
    """A dark test image with smooth structure, black and saturated pixels."""
    g = torch.Generator().manual_seed(seed)
    base = F.interpolate(torch.rand(1, 3, h // 8 + 2, w // 8 + 2, generator=g), size=(h, w), mode="bilinear")
    img = (0.35 * base**2 + 0.05 * torch.rand(1, 3, h, w, generator=g)).clamp(0, 1)
    img[..., : h // 10, : w // 10] = 0.0
    img[..., -3:, -5:] = 1.0
    return (img * 255).round() / 255


def fixture_model(fixture: str, **extra):
    name, weights, options = FIXTURES[fixture]
    path = shared_path("parity", "enhancers", fixture, weights)
    state = torch.load(path, map_location="cpu", weights_only=True)
    return load_enhancer(name, weights=path, **{**options, **extra}), state


# ---- float64 re-derivations of the official forwards, straight from the state dicts ----


def _conv(x, sd, key, **kw):
    return F.conv2d(x, sd[f"{key}.weight"].double(), sd[f"{key}.bias"].double(), **kw)


def ref_zero_dce_pp(x, sd, s=12):
    def layer(t, i):
        t = _conv(t, sd, f"e_conv{i}.depth_conv", padding=1, groups=t.shape[1])
        return _conv(t, sd, f"e_conv{i}.point_conv")

    small = F.interpolate(x, size=(x.shape[2] // s, x.shape[3] // s), mode="bilinear", align_corners=False)
    x1 = layer(small, 1).relu()
    x2 = layer(x1, 2).relu()
    x3 = layer(x2, 3).relu()
    x4 = layer(x3, 4).relu()
    x5 = layer(torch.cat([x3, x4], 1), 5).relu()
    x6 = layer(torch.cat([x2, x5], 1), 6).relu()
    a = torch.tanh(layer(torch.cat([x1, x6], 1), 7))
    a = F.interpolate(a, size=x.shape[2:], mode="bilinear", align_corners=True)
    for _ in range(8):
        x = x + a * (x**2 - x)
    return x


def _bn_eval(x, sd, key, eps=1e-5):
    mean, var = sd[f"{key}.running_mean"].double(), sd[f"{key}.running_var"].double()
    w, b = sd[f"{key}.weight"].double(), sd[f"{key}.bias"].double()
    return (x - mean[:, None, None]) / torch.sqrt(var[:, None, None] + eps) * w[:, None, None] + b[:, None, None]


def ref_sci(x, sd):
    f = _conv(x, sd, "enhance.in_conv.0", padding=1).relu()
    f = f + _bn_eval(_conv(f, sd, "enhance.conv.0", padding=1), sd, "enhance.conv.1").relu()
    illu = (torch.sigmoid(_conv(f, sd, "enhance.out_conv.0", padding=1)) + x).clamp(1e-4, 1)
    return (x / illu).clamp(0, 1)


def _ruas_block(x, sd, prefix, genotype):
    slots = SLOTS

    def op(slot, t):
        kind = genotype[slot]
        if kind == "skip":
            return t
        k = sd[f"{prefix}.{slot}.op.weight"].shape[-1]
        dil = 2 if kind.endswith("dil") else 1
        out = _conv(t, sd, f"{prefix}.{slot}.op", padding=(k - 1) // 2 * dil, dilation=dil)
        return out + t if kind.startswith("res") else out

    act = lambda t: torch.where(t >= 0, t, 0.05 * t)  # noqa: E731
    d1 = act(op(slots[0], x))
    r1 = act(op(slots[1], x) + x)
    d2 = act(op(slots[2], r1))
    r2 = act(op(slots[3], r1) + r1)
    d3 = act(op(slots[4], r2))
    r3 = act(op(slots[5], r2) + r2)
    r4 = act(op(slots[6], r3))
    return _conv(torch.cat([d1, d2, d3, r4], 1), sd, f"{prefix}.c5")


SLOTS = ["c1_d", "c1_r", "c2_d", "c2_r", "c3_d", "c3_r", "c4"]
IEM = dict(zip(SLOTS, ["skip", "res", "resdil", "conv", "conv", "skip", "conv"]))  # genotypes.IEM
NRM = dict(zip(SLOTS, ["res", "res", "resdil", "skip", "res", "res", "skip"]))  # genotypes.NRM


def ref_ruas(y, sd, denoise):
    def maxop(t):  # max over the 2x2 window starting at each pixel, zeros outside
        p = torch.zeros(t.shape[0], t.shape[1], t.shape[2] + 1, t.shape[3] + 1, dtype=t.dtype)
        p[..., :-1, :-1] = t
        return torch.stack([p[..., :-1, :-1], p[..., 1:, :-1], p[..., :-1, 1:], p[..., 1:, 1:]]).amax(0)

    u = torch.ones_like(y)
    for k in range(3):
        t_hat = maxop(y) if k == 0 else maxop(u) - 0.5 * (u - y)
        t = torch.sigmoid(_ruas_block(t_hat, sd, f"enhance_net.iems.{k}.cell", IEM)).clamp(0.001, 1)
        u = (y / t).clamp(0, 1)
    if not denoise:
        return u
    f = _conv(u, sd, "denoise_net.stem", padding=1)
    for k in range(3):
        f = _ruas_block(f, sd, f"denoise_net.nrms.{k}", NRM)
    return u - _conv(f, sd, "denoise_net.activate.0", padding=1)


def ref_pairlie(x, sd, exponent=0.2):
    def cnn(t, name):
        for i, idx in enumerate((1, 4, 7, 10, 13)):
            t = _conv(F.pad(t, (1, 1, 1, 1), mode="reflect"), sd, f"{name}.{name}.{idx}")
            t = t.relu() if i < 4 else t
        return torch.sigmoid(t)

    clean = cnn(x, "N_net")
    return cnn(clean, "L_net") ** exponent * cnn(clean, "R_net")


REFERENCES = {
    "zero_dce_pp": lambda x, sd: ref_zero_dce_pp(x, sd),
    "sci_medium": ref_sci,
    "ruas_lol": lambda x, sd: ref_ruas(x, sd, denoise=True),
    "ruas_dark": lambda x, sd: ref_ruas(x, sd, denoise=False),
    "pairlie": ref_pairlie,
}


# ---- parity with the golden official outputs ----


@pytest.mark.parametrize("fixture", sorted(FIXTURES))
def test_matches_official_output(fixture):
    folder = shared_path("parity", "enhancers", fixture)
    meta = json.loads((folder / "meta.json").read_text())
    model, _ = fixture_model(fixture)
    with torch.no_grad():
        ours = model(read_rgb(folder / "input_a.png"))[0].permute(1, 2, 0).numpy()
    golden = np.load(folder / "output_a.npy")
    assert ours.shape == golden.shape == (288, 288, 3)
    assert np.abs(ours - np.clip(golden, 0, 1)).max() <= meta["suggested_atol"]
    assert model.param_count == meta["param_count"]


# PairLIE (28 GMAC at 288x288, ~10x that in float64) runs these at full size only in the slow suite.
HEAVY = {"pairlie"}
FIXTURE_PARAMS = [pytest.param(f, marks=pytest.mark.slow) if f in HEAVY else f for f in sorted(FIXTURES)]


@pytest.mark.parametrize("fixture", FIXTURE_PARAMS)
def test_float64_rederivation_on_fixture_input(fixture):
    folder = shared_path("parity", "enhancers", fixture)
    model, sd = fixture_model(fixture)
    x = read_rgb(folder / "input_a.png")
    ref = REFERENCES[fixture](x.double(), sd).clamp(0, 1)[0].permute(1, 2, 0).numpy()
    assert np.abs(ref - np.clip(np.load(folder / "output_a.npy"), 0, 1)).max() <= 1e-5  # the reference is right
    with torch.no_grad():
        ours64 = model.double()(x.double())[0].permute(1, 2, 0).numpy()
    assert np.abs(ours64 - ref).max() <= 1e-10


@pytest.mark.parametrize("size", [(287, 287), (250, 333)])
@pytest.mark.parametrize("fixture", FIXTURE_PARAMS)
def test_odd_sizes_follow_the_official_forward(fixture, size):
    """At sizes the network does not divide, ours = official forward on the padded image, cropped."""
    h, w = size
    model, sd = fixture_model(fixture)
    x = night_image(h, w, seed=h + w)
    with torch.no_grad():
        ours = model(x)
    assert ours.shape == (1, 3, h, w) and ours.dtype == torch.float32
    assert ours.min() >= 0 and ours.max() <= 1
    multiple = 12 if fixture == "zero_dce_pp" else 1
    padded = F.pad(x.double(), (0, (-w) % multiple, 0, (-h) % multiple), mode="reflect")
    ref = REFERENCES[fixture](padded, sd)[..., :h, :w].clamp(0, 1)
    assert (ours.double() - ref).abs().max() <= 2e-5


@pytest.mark.parametrize("fixture", sorted(HEAVY))
def test_heavy_ports_at_small_odd_size(fixture):
    test_odd_sizes_follow_the_official_forward(fixture, (31, 45))


def test_zero_dce_pp_padding_is_bottom_right_reflect():
    """A 288x288 image cropped to 287x287: the pad re-creates reflected rows, not the lost ones."""
    model, sd = fixture_model("zero_dce_pp")
    x = night_image(287, 299, seed=3)
    with torch.no_grad():
        ours = model(x)
    # 287 -> 288 (pad 1), 299 -> 300 (pad 1): the padded row/column mirror rows 285 / columns 297.
    manual = torch.cat([x, x[..., 285:286, :]], dim=2)
    manual = torch.cat([manual, manual[..., 297:298]], dim=3)
    assert torch.allclose(ours.double(), ref_zero_dce_pp(manual.double(), sd)[..., :287, :299].clamp(0, 1), atol=2e-5)


def test_ruas_variants_select_the_official_outputs():
    model_dark, _ = fixture_model("ruas_dark")
    model_lol, sd = fixture_model("ruas_dark", variant="lol")
    x = night_image(40, 52, seed=1)
    with torch.no_grad():
        assert torch.allclose(model_lol(x).double(), ref_ruas(x.double(), sd, denoise=True).clamp(0, 1), atol=1e-5)
        assert torch.allclose(model_dark(x).double(), ref_ruas(x.double(), sd, denoise=False), atol=1e-5)
    with pytest.raises(ValueError, match="variant"):
        load_enhancer("ruas", variant="night")


@pytest.fixture(scope="module")
def models_at_init():
    torch.manual_seed(0)
    return [load_enhancer(name) for name in ("zero_dce_pp", "sci", "ruas")]


@settings(max_examples=15, deadline=None)
@given(h=st.integers(1, 40), w=st.integers(1, 40), seed=st.integers(0, 1000))
def test_any_size_gives_a_clamped_image_of_that_size(models_at_init, h, w, seed):
    """Down to 1x1 (Zero-DCE++ pads past the side with replicate, reflect being impossible)."""
    x = torch.rand(2, 3, h, w, generator=torch.Generator().manual_seed(seed))
    for model in models_at_init:
        with torch.no_grad():
            out = model(x)
        assert out.shape == x.shape and torch.isfinite(out).all() and out.min() >= 0 and out.max() <= 1


def test_batch_equals_single_images():
    model, _ = fixture_model("sci_medium")
    x = torch.cat([night_image(37, 41, seed=s) for s in (1, 2)])
    with torch.no_grad():
        assert torch.allclose(model(x), torch.cat([model(x[:1]), model(x[1:])]), atol=1e-6)


# ---- without shared fixtures: real-size models, official key layout, strict round trip ----


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_param_counts_and_strict_round_trip(name, tmp_path):
    torch.manual_seed(0)
    model = load_enhancer(name)
    assert model.param_count == PARAMS[name]
    path = tmp_path / "own.pt"
    torch.save(model.state_dict(), path)
    reloaded = load_enhancer(name, weights=path)
    x = night_image(30, 26, seed=5)
    with torch.no_grad():
        assert torch.equal(model.eval()(x), reloaded(x))


def test_sci_checkpoint_keys_are_the_official_aliases():
    model = load_enhancer("sci")
    keys = set(model.state_dict())
    assert {"enhance.conv.0.weight", "enhance.blocks.0.0.weight", "calibrate.blocks.2.3.weight"} <= keys
    assert model.estimator.blocks[0] is model.estimator.conv
    assert all(block is model.calibrate.convs for block in model.calibrate.blocks)
    assert sum(p.numel() for p in model.parameters()) == 5_877  # unique, as the official training net


def test_sci_estimator_only_checkpoint(tmp_path):
    _, sd = fixture_model("sci_medium")
    path = tmp_path / "finetuned.pt"
    torch.save({k: v for k, v in sd.items() if k.startswith("enhance.")}, path)
    model = load_enhancer("sci", weights=path)
    full, _ = fixture_model("sci_medium")
    x = night_image(33, 35, seed=2)
    with torch.no_grad():
        assert torch.equal(model(x), full(x))


def test_ruas_denoiser_only_checkpoint(tmp_path):
    """``model/denoise.pt`` (prefix-less denoiser keys) initialises only the denoiser, strictly."""
    torch.manual_seed(1)
    source = load_enhancer("ruas")
    path = tmp_path / "denoise.pt"
    torch.save(source.denoise_net.state_dict(), path)
    torch.manual_seed(2)
    model = load_enhancer("ruas", weights=path)
    assert all(torch.equal(v, source.denoise_net.state_dict()[k]) for k, v in model.denoise_net.state_dict().items())
    assert not torch.equal(model.enhance_net.iems[0].cell.c5.weight, source.enhance_net.iems[0].cell.c5.weight)
    partial = dict(source.denoise_net.state_dict())
    del partial["stem.bias"]
    torch.save(partial, path)
    with pytest.raises(CheckpointError, match=r"denoiser-only checkpoint\): does not fit .*missing keys \(1\): stem\.bias"):
        load_enhancer("ruas", weights=path)


# ---- loading errors ----


def load_error(tmp_path: Path, state: dict, name: str) -> str:
    """The CheckpointError message of loading ``state`` (saved to a file) into enhancer ``name``."""
    path = tmp_path / "checkpoint.pth"
    torch.save(state, path)
    with pytest.raises(CheckpointError) as err:
        load_enhancer(name, weights=path)
    return str(err.value)


def test_missing_keys_are_named(tmp_path):
    state = load_enhancer("zero_dce_pp").state_dict()
    del state["e_conv7.point_conv.weight"]
    message = load_error(tmp_path, state, "zero_dce_pp")
    assert "checkpoint.pth: does not fit enhancer 'zero_dce_pp'" in message
    assert "missing keys (1): e_conv7.point_conv.weight" in message and "a mapping with 27 keys" in message


def test_foreign_checkpoint_names_unexpected_keys(tmp_path):
    message = load_error(tmp_path, load_enhancer("pairlie").state_dict(), "ruas")
    assert "unexpected keys (30): L_net.L_net.1.weight" in message
    assert "missing keys (76)" in message and "a mapping with 30 keys (L_net.L_net.1.weight" in message


def test_shape_mismatch_is_named(tmp_path):
    state = load_enhancer("sci").state_dict()
    state["enhance.in_conv.0.weight"] = torch.zeros(4, 3, 3, 3)
    message = load_error(tmp_path, state, "sci")
    expected = "shape mismatch keys (1): enhance.in_conv.0.weight (checkpoint (4, 3, 3, 3), model (3, 3, 3, 3))"
    assert expected in message


def test_truncated_checkpoint(tmp_path):
    source = tmp_path / "full.pth"
    torch.save(load_enhancer("pairlie").state_dict(), source)
    path = tmp_path / "truncated.pth"
    path.write_bytes(source.read_bytes()[: source.stat().st_size // 2])
    with pytest.raises(CheckpointError, match=r"truncated\.pth: cannot read as a PyTorch checkpoint: truncated or corrupt"):
        load_enhancer("pairlie", weights=path)


def test_random_bytes_are_not_a_checkpoint(tmp_path):
    path = tmp_path / "noise.pth"
    path.write_bytes(bytes(range(7, 256)) * 4)
    with pytest.raises(CheckpointError, match=r"noise\.pth: cannot read as a PyTorch checkpoint: not a checkpoint") as err:
        load_enhancer("pairlie", weights=path)
    assert "weights_only" not in str(err.value)


def test_not_a_state_dict_and_absent_file(tmp_path):
    path = tmp_path / "list.pt"
    torch.save({"epoch": 3, "notes": "x"}, path)
    with pytest.raises(CheckpointError, match=r"no tensor state dict found; the file holds a mapping with 2 keys"):
        load_enhancer("sci", weights=path)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_enhancer("sci", weights=tmp_path / "nowhere.pt")


def test_wrapped_checkpoint_is_unwrapped(tmp_path):
    state = load_enhancer("zero_dce_pp").state_dict()
    path = tmp_path / "wrapped.pth"
    torch.save({"epoch": 99, "state_dict": {f"module.{k}": v for k, v in state.items()}}, path)
    model = load_enhancer("zero_dce_pp", weights=path)
    assert all(torch.equal(v, model.state_dict()[k]) for k, v in state.items())
