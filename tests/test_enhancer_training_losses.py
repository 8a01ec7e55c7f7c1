"""Training losses of Zero-DCE++, SCI, RUAS and PairLIE on tiny batches, and the shared
edge-aware smoothness loss against a literal re-derivation of the official 24-term sum."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from conftest import shared_path
from tae.enhancers import load_enhancer
from tae.losses.smoothness import edge_aware_smoothness, official_ycbcr


def tiny_batch(seed: int, b: int = 2, h: int = 32, w: int = 32) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    scene = F.interpolate(torch.rand(b, 3, 6, 6, generator=g), size=(h, w), mode="bilinear")
    low = (0.25 * scene + 0.03 * torch.rand(b, 3, h, w, generator=g)).clamp(0, 1)
    low2 = (0.15 * scene + 0.03 * torch.rand(b, 3, h, w, generator=g)).clamp(0, 1)
    return {"low": low, "low2": low2}


# (name, options, batch size): SCI and RUAS train with batch 1 officially.
METHODS = [("zero_dce_pp", {}, 2), ("sci", {}, 1), ("ruas", {"variant": "lol"}, 1), ("pairlie", {}, 1)]


@pytest.mark.parametrize(("name", "options", "b"), METHODS)
def test_loss_finite_decreasing_and_reaches_every_parameter(name, options, b):
    torch.manual_seed(0)
    model = load_enhancer(name, **options).train()
    batch = {k: v for k, v in tiny_batch(1, b=b).items() if k in model.training_inputs}
    assert set(model.training_inputs) == set(batch)
    terms = model.training_loss(batch)
    assert terms["loss"].ndim == 0 and all(torch.isfinite(v) for v in terms.values())
    terms["loss"].backward()
    for pname, p in model.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), pname
    for child_name, child in model.named_children():
        grads = [p.grad.abs().sum() for p in child.parameters()]
        assert grads and sum(grads) > 0, f"no gradient reaches {child_name}"
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-3)
    first = None
    for _ in range(6):
        optimiser.zero_grad()
        loss = model.training_loss(batch)["loss"]
        first = loss.item() if first is None else first
        loss.backward()
        optimiser.step()
    assert model.training_loss(batch)["loss"].item() < first


@pytest.mark.parametrize(("name", "options", "b"), METHODS)
def test_recipe_has_the_published_optimiser(name, options, b):
    recipe = load_enhancer(name, **options).training_recipe
    assert recipe["optimizer"] in {"adam", "sgd"} and recipe["lr"] > 0 and recipe["batch_size"] == {
        "zero_dce_pp": 8, "sci": 1, "ruas": 1, "pairlie": 1}[name]


def test_published_settings():
    assert load_enhancer("zero_dce_pp").training_recipe["grad_clip"] == 0.1
    assert load_enhancer("sci").training_recipe["weight_decay"] == 3e-4
    assert load_enhancer("ruas").training_recipe["denoise_net"]["every"] == 50
    assert load_enhancer("pairlie").training_inputs == ("low", "low2")


def test_zero_dce_pp_loss_is_the_weighted_zero_reference_sum():
    model = load_enhancer("zero_dce_pp").train()
    batch = tiny_batch(2)
    terms = model.training_loss(batch)
    assert torch.allclose(terms["loss"], terms["loss_tv"] + terms["loss_spa"] + terms["loss_col"] + terms["loss_exp"])
    with pytest.raises(ValueError, match="multiples of 4"):
        load_enhancer("zero_dce_pp", train_scale_factor=4).training_loss(tiny_batch(2, h=30))


def test_ruas_each_network_gets_only_its_own_gradient():
    torch.manual_seed(0)
    model = load_enhancer("ruas").train()
    batch = tiny_batch(3, b=1)

    def grads(term: str) -> dict[str, torch.Tensor]:
        model.zero_grad()
        model.training_loss(batch)[term].backward()
        return {n: p.grad.clone() if p.grad is not None else torch.zeros_like(p) for n, p in model.named_parameters()}

    total, enhance, denoise = grads("loss"), grads("loss_enhance"), grads("loss_denoise")
    for n in total:
        expected = enhance[n] if n.startswith("enhance_net.") else denoise[n]
        assert torch.allclose(total[n], expected, atol=1e-7), n
        if n.startswith("enhance_net."):
            assert not denoise[n].any(), n


def test_sci_loss_uses_the_calibrated_stage_inputs():
    torch.manual_seed(0)
    model = load_enhancer("sci").train()
    low = tiny_batch(4, b=1)["low"]
    expected = torch.zeros(())
    stage_input = low
    for _ in range(3):
        illu = model.estimator(stage_input)
        expected = expected + 1.5 * ((illu - stage_input) ** 2).mean() + edge_aware_smoothness(stage_input, illu, True)
        stage_input = low + model.calibrate((low / illu).clamp(0, 1))
    assert torch.allclose(model.training_loss({"low": low})["loss"], expected, rtol=1e-5)
    assert load_enhancer("sci", stages=1).stages == 1


def test_ycbcr_quirk_flag():
    g = torch.Generator().manual_seed(8)
    x = torch.rand(1, 3, 5, 6, generator=g)
    proper = official_ycbcr(x, quirk=False)
    mat = torch.tensor([[0.257, -0.148, 0.439], [0.564, -0.291, -0.368], [0.098, 0.439, -0.071]])
    assert torch.allclose(proper[0, :, 2, 3], x[0, :, 2, 3] @ mat + torch.tensor([16, 128, 128]) / 255)
    assert not torch.allclose(proper, official_ycbcr(x))
    low = tiny_batch(5, b=1)
    for name in ("sci", "ruas"):
        torch.manual_seed(0)
        quirk = load_enhancer(name).train().training_loss(low)["loss_smooth"]
        torch.manual_seed(0)
        fixed = load_enhancer(name, ycbcr_quirk=False).train().training_loss(low)["loss_smooth"]
        assert torch.isfinite(fixed) and not torch.isclose(quirk, fixed)


def _literal_smoothness(guide, output, per_pixel):
    """The official SmoothLoss written out as its 24 (a, b) slice pairs, in float64."""
    ycc = official_ycbcr(guide.double())
    out = output.double()
    s = slice
    pairs = []
    for dy, dx in [(1, 0), (0, 1), (1, 1), (1, -1), (2, 0), (0, 2), (2, 1), (2, -1), (1, 2), (1, -2), (2, 2), (2, -2)]:
        rows_a, rows_b = s(0, -dy if dy else None), s(dy, None)
        cols_a, cols_b = (s(0, -dx if dx else None), s(dx, None)) if dx >= 0 else (s(-dx, None), s(0, dx))
        pairs += [((rows_a, cols_a), (rows_b, cols_b)), ((rows_b, cols_b), (rows_a, cols_a))]
    total = 0.0
    for (ra, ca), (rb, cb) in pairs:
        w = torch.exp(((ycc[:, :, ra, ca] - ycc[:, :, rb, cb]) ** 2).sum(1, keepdim=True) * (-1.0 / 2 * 0.1 * 0.1))
        d = out[:, :, ra, ca] - out[:, :, rb, cb]
        g = d.abs().sum(1, keepdim=True) if per_pixel else d.abs().mean()
        total = total + (w * g).mean()
    return total


@pytest.mark.parametrize("per_pixel", [True, False])
def test_smoothness_matches_the_24_term_official_sum(per_pixel):
    g = torch.Generator().manual_seed(7)
    guide, output = torch.rand(2, 3, 11, 13, generator=g), torch.rand(2, 3, 11, 13, generator=g)
    ours = edge_aware_smoothness(guide.double(), output.double(), per_pixel=per_pixel)
    assert torch.allclose(ours, _literal_smoothness(guide, output, per_pixel), rtol=1e-12)


def test_official_ycbcr_mixes_memory_triples():
    """The quirk: view(-1, 3) of NCHW takes 3 consecutive values of one channel plane."""
    x = torch.arange(2 * 3 * 2 * 3, dtype=torch.float64).reshape(2, 3, 2, 3) / 100
    first = x.flatten()[:3]  # R of pixels (0,0), (0,1), (0,2)
    mat = torch.tensor([[0.257, -0.148, 0.439], [0.564, -0.291, -0.368], [0.098, 0.439, -0.071]], dtype=torch.float64)
    expected_y = first @ mat[:, 0] + 16 / 255
    assert torch.isclose(official_ycbcr(x)[0, 0, 0, 0], expected_y)


# Loss values of the official training code (Zero-DCE_extension@09f202b lowlight_train.py / Myloss.py,
# SCI@9d28a3f Network(stage=3)._loss in train mode, RUAS@f621bb1 LossFunction / DenoiseLossFunction,
# PairLIE@3fd5c15 main.py with utils.py), run once on CPU (torch 2.13, `.cuda()` removed) with the
# released weights on `torch.rand(shape, generator=seed) * scale` inputs.
OFFICIAL_LOSSES = [
    # (fixture, weights, name, options, [(seed, shape, scale) per batch key], term, value)
    ("zero_dce_pp", "Epoch99.pth", "zero_dce_pp", {}, [(11, (2, 3, 48, 48), 0.3)], "loss", 0.36440885066986084),
    ("sci_medium", "medium.pt", "sci", {}, [(12, (1, 3, 40, 44), 0.3)], "loss", 16.70517349243164),
    ("ruas_lol", "lol.pt", "ruas", {}, [(13, (1, 3, 40, 44), 0.3)], "loss_enhance", 0.0048888567835092545),
    ("ruas_lol", "lol.pt", "ruas", {}, [(13, (1, 3, 40, 44), 0.3)], "loss_denoise", 0.6806719303131104),
    ("pairlie", "PairLIE.pth", "pairlie", {}, [(14, (1, 3, 40, 44), 0.3), (15, (1, 3, 40, 44), 0.2)], "loss",
     1.8014031648635864),
]


@pytest.mark.parametrize(("fixture", "weights", "name", "options", "inputs", "term", "value"), OFFICIAL_LOSSES)
def test_loss_equals_the_official_training_code(fixture, weights, name, options, inputs, term, value):
    model = load_enhancer(name, weights=shared_path("parity", "enhancers", fixture, weights), **options).train()
    tensors = [torch.rand(shape, generator=torch.Generator().manual_seed(seed)) * scale for seed, shape, scale in inputs]
    batch = dict(zip(model.training_inputs, tensors, strict=True))
    assert model.training_loss(batch)[term].item() == pytest.approx(value, rel=2e-5)
