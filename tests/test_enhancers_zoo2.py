"""SCT, HVI-CIDNet and DarkIR: official key layout, parity with the official code, sizes, options, losses."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from PIL import Image

from tae.enhancers import load_enhancer
from tae.nn.checkpoints import CheckpointError, load_state_strict, read_checkpoint
from tae.losses.perceptual import AlexNetBN, VGG19Features
from tae.losses.supervised import gaussian_ssim, laplacian_edge_loss, laplacian_residual

from conftest import REPO_ROOT, shared_path

METHODS = ("sct", "hvi_cidnet", "darkir")
PARAMS = {"sct": 7_913_774, "hvi_cidnet": 1_975_569, "darkir": 3_321_638}


def _fixture(name: str, *parts: str) -> Path:
    return shared_path("parity", "enhancers", name, *parts)


def _image(path: Path) -> torch.Tensor:
    rgb = np.array(Image.open(path).convert("RGB"))
    return torch.from_numpy(rgb).permute(2, 0, 1)[None].float() / 255.0


def _run(model: torch.nn.Module, x: torch.Tensor) -> np.ndarray:
    with torch.no_grad():
        return model(x)[0].permute(1, 2, 0).numpy()


@pytest.fixture(scope="module", params=METHODS)
def fixture_model(request: pytest.FixtureRequest):
    name = request.param
    meta = json.loads(_fixture(name, "meta.json").read_text())
    return name, meta, load_enhancer(name, _fixture(name, "random_init.pt"))


def test_strict_load_and_param_count(fixture_model) -> None:
    name, meta, model = fixture_model
    assert model.param_count == PARAMS[name] == meta["param_count"]
    state = read_checkpoint(_fixture(name, "random_init.pt"))
    assert set(state) == set(model.state_dict())
    if name == "sct":  # buffers are part of the official layout
        assert "encoderlayer_1.blocks.0.attn.relative_position_index" in state
        assert "encoderlayer_0.blocks.0.mlp.block.0.conv.1.running_var" in state
    dropped = dict(state)
    key = sorted(dropped)[0]
    del dropped[key]
    with pytest.raises(CheckpointError, match="missing keys"):
        load_state_strict(load_enhancer(name), dropped, "test")


def test_matches_official_output(fixture_model) -> None:
    name, meta, model = fixture_model
    ours = _run(model, _image(_fixture(name, "input_a.png")))
    golden = np.load(_fixture(name, "output_a.npy"))
    assert ours.shape == golden.shape
    assert np.abs(ours - golden).max() <= meta["suggested_atol"]


def test_matches_official_extra_case(fixture_model) -> None:
    name, meta, _ = fixture_model
    (case,) = meta["extra_cases"]
    state = read_checkpoint(_fixture(name, "random_init.pt"))
    state.update(torch.load(_fixture(name, "perturb_constants_seed1.pt"), weights_only=True))
    if name == "sct":
        for key, scale in json.loads(_fixture(name, "scale_recipe.json").read_text()).items():
            state[key] = state[key] * scale
    model = load_enhancer(name)
    load_state_strict(model, state, "extra case")
    model.eval()
    ours = _run(model, _image(_fixture(name, "input_a_c96.png")))
    golden = np.load(_fixture(name, f"output_a_{case['name']}.npy"))
    assert np.abs(ours - golden).max() <= meta["suggested_atol"]


def test_official_wrappers_load(tmp_path: Path) -> None:
    """DarkIR-style ``{'params': ...}`` and DDP ``module.`` keys load into the same model."""
    torch.manual_seed(0)
    source = load_enhancer("darkir")
    path = tmp_path / "ddp.pt"
    torch.save({"epoch": 3, "model_state_dict": {f"module.{k}": v for k, v in source.state_dict().items()}}, path)
    loaded = load_enhancer("darkir", path)
    x = torch.rand(1, 3, 24, 24, generator=torch.Generator().manual_seed(1))
    assert torch.equal(_t(loaded, x), _t(source.eval(), x))


def _t(model: torch.nn.Module, x: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return model(x)


@pytest.mark.parametrize("name", METHODS)
@pytest.mark.parametrize("size", [(37, 53), (9, 130)])
def test_odd_sizes_shape_and_range(name: str, size: tuple[int, int]) -> None:
    torch.manual_seed(0)
    model = load_enhancer(name)
    x = torch.rand(2, 3, *size, generator=torch.Generator().manual_seed(2))
    out = _t(model, x)
    assert out.shape == x.shape
    assert torch.isfinite(out).all() and out.min() >= 0 and out.max() <= 1


def test_padding_behaviour() -> None:
    """HVI-CIDNet reflect-pads to 8 (eval.py), DarkIR zero-pads to 8, SCT always works at 128x128."""
    torch.manual_seed(0)
    x = torch.rand(1, 3, 21, 30, generator=torch.Generator().manual_seed(3))
    hvi = load_enhancer("hvi_cidnet")
    padded = torch.nn.functional.pad(x, (0, 2, 0, 3), mode="reflect")
    with torch.no_grad():
        assert torch.equal(hvi(x), hvi.enhance(padded)[..., :21, :30].clamp(0, 1))
    darkir = load_enhancer("darkir")
    with torch.no_grad():
        zero_padded = torch.nn.functional.pad(x, (0, 2, 0, 3))
        assert torch.equal(darkir(x), darkir.enhance(zero_padded)[..., :21, :30].clamp(0, 1))
    sct = load_enhancer("sct")
    seen = []
    sct.ConvBlock1.register_forward_hook(lambda m, i, o: seen.append(tuple(i[0].shape)))
    for size in ((21, 30), (300, 200)):
        _t(sct, torch.rand(1, 3, *size))
    assert seen == [(1, 3, 128, 128), (1, 3, 128, 128)]


def test_hvi_transform_round_trip_and_learnable_k() -> None:
    model = load_enhancer("hvi_cidnet")
    x = torch.rand(2, 3, 16, 16, generator=torch.Generator().manual_seed(4)) * 0.9 + 0.05
    with torch.no_grad():
        model.trans.density_k.fill_(0.35)
        hvi = model.trans.hvit(x)
        assert torch.allclose(model.trans.phvit(hvi), x, atol=1e-3)
        grey = torch.full((1, 3, 2, 2), 0.5)
        assert torch.equal(model.trans.hvit(grey)[:, :2], torch.zeros(1, 2, 2, 2))
    k = model.trans.density_k
    model.trans.hvit(x).sum().backward()
    assert k.grad is not None and k.grad.abs().item() > 0


def test_hvi_inference_options_and_dead_lca5() -> None:
    torch.manual_seed(0)
    base = load_enhancer("hvi_cidnet")
    x = torch.rand(1, 3, 16, 24, generator=torch.Generator().manual_seed(5)) * 0.5
    state = base.state_dict()
    dimmed = load_enhancer("hvi_cidnet", alpha=0.8)
    gamma = load_enhancer("hvi_cidnet", gamma=0.7)
    for m in (dimmed, gamma):
        m.load_state_dict(state)
    with torch.no_grad():
        assert torch.allclose(dimmed.enhance(x), 0.8 * base.enhance(x))
        assert torch.equal(gamma.enhance(x), base.enhance(x**0.7))
        saturated = load_enhancer("hvi_cidnet", gated=True)
        saturated.load_state_dict(state)
        assert not torch.equal(saturated(x), base(x))
        before = base(x)
        for p in base.I_LCA5.parameters():
            p.add_(1.0)
        assert torch.equal(base(x), before)  # the official I_LCA5 output is overwritten


def test_hvi_random_training_gamma_is_seeded() -> None:
    gen = torch.Generator().manual_seed(9)
    batch = {"low": torch.rand(1, 3, 16, 16, generator=gen) * 0.3, "high": torch.rand(1, 3, 16, 16, generator=gen)}
    losses = []
    for options in ({}, {"train_gamma_range": (60, 120)}, {"train_gamma_range": (60, 120)}):
        torch.manual_seed(0)
        model = load_enhancer("hvi_cidnet", **options)
        with torch.no_grad():
            losses.append(model.training_loss(batch)["loss"].item())
    assert losses[1] == losses[2] != losses[0]


def test_darkir_resize_option() -> None:
    """inference.py Resize: halve sides >= 1500 px; the padded output is resized back (not cropped)."""
    torch.manual_seed(0)
    plain = load_enhancer("darkir")
    resizing = load_enhancer("darkir", resize_large=True)
    resizing.load_state_dict(plain.state_dict())
    calls = []
    resizing.intro.register_forward_hook(lambda m, i, o: calls.append(tuple(i[0].shape[-2:])))
    x = torch.rand(1, 3, 1500, 20, generator=torch.Generator().manual_seed(10))
    assert _t(resizing, x).shape == x.shape and calls == [(752, 16)]
    small = x[..., :30, :20]  # padded to 32 x 24, then squeezed back to 30 x 20
    with torch.no_grad():
        squeezed = torch.nn.functional.interpolate(
            plain.enhance(torch.nn.functional.pad(small, (0, 4, 0, 2))), size=(30, 20), mode="bilinear", antialias=True
        )
        assert torch.allclose(resizing(small), squeezed.clamp(0, 1))
        assert not torch.allclose(resizing(small), plain(small))


def test_darkir_large_variant_param_count() -> None:
    assert load_enhancer("darkir", width=64).param_count == 12_957_254


def _train_steps(name: str, size: int, steps: int = 3, **options) -> tuple[list[float], torch.nn.Module]:
    torch.manual_seed(0)
    model = load_enhancer(name, **options).train()
    gen = torch.Generator().manual_seed(6)
    high = torch.rand(2, 3, size, size, generator=gen) * 0.6 + 0.3
    batch = {"low": high * 0.15, "high": high}
    assert set(model.training_inputs) == {"low", "high"}
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=1e-4)
    losses = []
    for step in range(steps):
        opt.zero_grad()
        terms = model.training_loss(batch)
        assert all(torch.isfinite(v) for v in terms.values())
        terms["loss"].backward()
        if step == 0:
            grads = {n: p.grad.abs().sum().item() for n, p in model.named_parameters() if p.grad is not None}
            model.first_grads = grads
        opt.step()
        losses.append(terms["loss"].item())
    return losses, model


@pytest.mark.parametrize(
    ("name", "size", "options", "reached"),
    [
        ("sct", 96, {}, ("ConvBlock1.block.0.weight", "encoderlayer_1.blocks.0.attn.qkv.to_q.weight", "conv10.0.weight")),
        ("hvi_cidnet", 32, {}, ("HVE_block0.1.weight", "I_LCA3.ffn.q.weight", "ID_block0.1.weight", "trans.density_k")),
        (
            "darkir",
            32,
            {"side_loss_weight": 0.8, "frequency_weight": 0.01},
            ("intro.weight", "middle_blks_enc.modules_list.0.gamma", "ending.weight", "side_out.weight"),
        ),
    ],
)
def test_training_loss_decreases_and_reaches_parameters(name, size, options, reached) -> None:
    losses, model = _train_steps(name, size, **options)
    assert losses[-1] < losses[0]
    for key in reached:
        assert model.first_grads.get(key, 0.0) > 0, key
    recipe = model.training_recipe
    assert {"optimizer", "lr", "weight_decay", "batch_size", "epochs", "crop_size"} <= set(recipe)


def test_training_loss_terms_follow_published_weights() -> None:
    torch.manual_seed(0)
    model = load_enhancer("darkir")
    gen = torch.Generator().manual_seed(7)
    batch = {"low": torch.rand(1, 3, 16, 16, generator=gen), "high": torch.rand(1, 3, 16, 16, generator=gen)}
    terms = model.training_loss(batch)
    with torch.no_grad():
        out = model.enhance(batch["low"])
    assert torch.allclose(terms["loss_edge"], 50 * laplacian_edge_loss(out, batch["high"]))
    assert torch.allclose(terms["loss"], terms["loss_l1"] + terms["loss_perceptual"] + terms["loss_edge"])
    hvi = load_enhancer("hvi_cidnet")
    t = hvi.training_loss(batch)
    assert torch.allclose(t["loss"], t["loss_rgb"] + t["loss_hvi"])


def test_supervised_loss_definitions() -> None:
    x = torch.rand(1, 3, 20, 20, generator=torch.Generator().manual_seed(8))
    assert gaussian_ssim(x, x).item() == pytest.approx(1.0, abs=1e-6)
    assert gaussian_ssim(x, 1 - x).item() < 0.5
    assert laplacian_edge_loss(x, x).item() == 0.0
    # the pyramid reconstructs constants exactly away from the (replicate-padded) border
    residual = laplacian_residual(torch.full_like(x, 0.3))
    assert residual[..., 4:-4, 4:-4].abs().max().item() < 1e-6 < residual.abs().max().item()


def test_perceptual_networks_load_user_weights(tmp_path: Path) -> None:
    """A user-supplied torchvision / pysot file replaces the seeded substitute, strictly."""
    vgg = VGG19Features(seed=3)
    full = {**vgg.state_dict(), "classifier.0.weight": torch.zeros(2, 2)}  # torchvision files hold more
    torch.save(full, tmp_path / "vgg19.pth")
    loaded = VGG19Features(tmp_path / "vgg19.pth")
    assert all(torch.equal(a, b) for a, b in zip(loaded.state_dict().values(), vgg.state_dict().values()))
    assert not torch.equal(VGG19Features(seed=0).features[0].weight, vgg.features[0].weight)
    alex = AlexNetBN(seed=4)
    torch.save(alex.state_dict(), tmp_path / "alexnet-bn.pth")
    assert torch.equal(AlexNetBN(tmp_path / "alexnet-bn.pth").layer5[0].weight, alex.layer5[0].weight)
    torch.save({"layer1.0.weight": torch.zeros(1)}, tmp_path / "bad.pth")
    with pytest.raises(CheckpointError):
        AlexNetBN(tmp_path / "bad.pth")


@pytest.mark.parametrize("name", METHODS)
def test_config_instantiates(name: str) -> None:
    from hydra.utils import instantiate

    cfg = OmegaConf.load(REPO_ROOT / "conf" / "enhancer" / f"{name}.yaml")
    assert cfg.name == name and cfg.weights is None
    model = instantiate(cfg)
    assert model.name == name and not model.training
