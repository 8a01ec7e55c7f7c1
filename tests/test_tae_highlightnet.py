"""TAE built on HighlightNet (the default backbone): Baseline = HighlightNet, the trunk features,
the mask-weighted fusion, the GPP temperature, the strided mask CNN."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from tae.enhancers import load_enhancer
from tae.nn.dce import dce_trunk
from tae.enhancers.highlightnet import HighlightNet
from tae.enhancers.tae import variant_options
from tae.models.curves import fuse_curves, gamma_curve, log_curve, sigmoid_curve
from tae.models.gpp import GlobalParameterPredictor
from tae.models.mask import MaskCNN

torch.set_num_threads(1)


def _x(h: int = 32, w: int = 48, b: int = 2) -> torch.Tensor:
    return torch.rand(b, 3, h, w, generator=torch.Generator().manual_seed(0)) * 0.3


def test_baseline_is_highlightnet_itself():
    baseline = load_enhancer("tae", **variant_options("baseline")).eval()
    reference = HighlightNet(seed=0).eval()
    assert baseline.param_count == reference.param_count == 14_951
    assert baseline.lambda_loc == 0.0 and baseline.objectness is None and baseline.gpp is None
    x = _x()
    torch.testing.assert_close(baseline(x), reference(x), rtol=0, atol=0)
    batch = {"low": x, "box": torch.tensor([[4.0, 4, 10, 8], [20, 10, 8, 8]])}
    got, want = baseline.training_loss(batch), reference.training_loss(batch)
    assert set(got) == set(want)
    for key in want:
        torch.testing.assert_close(got[key], want[key])


def test_features_are_highlightnets_trunk_with_the_same_initial_weights():
    model = load_enhancer("tae", features_init="official").eval()
    reference = HighlightNet(seed=0)
    for k in range(1, 7):
        torch.testing.assert_close(getattr(model.features, f"e_conv{k}").weight, getattr(reference, f"e_conv{k}").weight)
    assert not hasattr(model.features, "e_conv7")
    x = _x()
    v = x.mean(dim=1, keepdim=True)
    f = model.features(x)
    assert f.shape == (2, 8, 32, 48)
    # the trunk is exactly what HighlightNet's e_conv7 reads
    torch.testing.assert_close(reference.e_conv7(f), dce_trunk(reference, v))


def test_parameter_counts_of_the_highlightnet_variants():
    ta, full = (load_enhancer("tae", **variant_options(v)) for v in ("ta", "ta_mc"))
    # trunk 1,068 + context objectness head (width 32) on cat(I, F) with GroupNorms 21,933 + mask CNN 1,459
    # + alpha 3; GPP 14,633
    assert ta.param_count == 1_068 + 21_933 + 1_459 + 3 == 24_463
    assert full.param_count == ta.param_count + 14_633 == 39_096
    assert load_enhancer("tae", objectness_width=16).param_count == 23_528


def test_mask_weighted_fusion_is_identity_where_m_is_zero_and_the_fusion_where_one():
    model = load_enhancer("tae").eval()
    x = _x()
    with torch.no_grad():
        model.mask.layers[-1].weight.zero_()
        model.mask.layers[-1].bias.fill_(-1e4)  # M = 0 everywhere
        torch.testing.assert_close(model(x), x, rtol=0, atol=0)
        # M ≡ 1: the ungated mask saturated, so Y = the paper's weighted sum of the curves
        ungated = load_enhancer("tae", mask_gating="none").eval()
        ungated.mask.layers[-1].weight.zero_()
        ungated.mask.layers[-1].bias.fill_(1e4)
        out = ungated.outputs(x)
        gamma = gamma_curve(x, out["gamma"], ungated.gamma_eps)
        want = fuse_curves([gamma, log_curve(x), sigmoid_curve(x)], out["weights"])
        torch.testing.assert_close(out["enhanced"], want)
        literal = load_enhancer("tae", mask_gating="none", fusion="weighted_sum").eval()
        literal.load_state_dict(ungated.state_dict())
        torch.testing.assert_close(literal(x), want)


def test_target_awareness_is_measured_on_8bit_crops():
    model = load_enhancer("tae").eval()
    x = torch.round(_x(64, 64) * 255) / 255
    metrics = model.validation_metrics({"low": x, "box": torch.tensor([[20.0, 20, 16, 12], [8, 30, 10, 10]])})
    for key in ("tag", "noise_amplification", "objectness_iou", "weight_max_gamma", "weight_gamma"):
        assert torch.isfinite(metrics[key]), key
    assert float(metrics["weight_max_gamma"]) >= float(metrics["weight_gamma"])


def test_gpp_temperature_divides_the_logits():
    torch.manual_seed(0)
    cold = GlobalParameterPredictor(bias_init=[3.0, 0.0, 0.0])
    warm = GlobalParameterPredictor(bias_init=[3.0, 0.0, 0.0], temperature=4.0)
    warm.load_state_dict(cold.state_dict())
    x = _x(64, 64)
    logits = torch.log(cold(x))
    torch.testing.assert_close(warm(x), torch.softmax(logits / 4.0, dim=-1))
    with torch.no_grad():
        assert float(warm(x).max()) < float(cold(x).max())
    with pytest.raises(ValueError, match="temperature"):
        GlobalParameterPredictor(temperature=0.0)


def test_strided_mask_cnn_keeps_parameters_and_output_size():
    dense, strided = MaskCNN(9, 8), MaskCNN(9, 8, stride=2)
    assert sum(p.numel() for p in dense.parameters()) == sum(p.numel() for p in strided.parameters())
    assert strided(torch.rand(1, 9, 32, 48)).shape == (1, 3, 32, 48)


def test_any_input_size_is_padded_to_the_heads_multiple():
    model = load_enhancer("tae").eval()
    assert model.pad_multiple == 4
    out = model.outputs(torch.rand(1, 3, 37, 51) * 0.3)
    assert out["enhanced"].shape == (1, 3, 37, 51) and out["objectness"].shape == (1, 1, 37, 51)


def test_feature_scale_computes_the_maps_downscaled_and_the_curves_at_full_resolution():
    torch.manual_seed(0)
    model = load_enhancer("tae", feature_scale=2).eval()
    assert model.pad_multiple == 8
    x = 0.1 + 0.2 * torch.rand(1, 3, 48, 64)
    x[..., ::2, ::2] = 0.05  # one-pixel detail that a half-resolution output could not carry
    with torch.no_grad():
        out = model.outputs(x)
        small = F.interpolate(x, scale_factor=0.5, mode="bilinear")
        features = model.features(small)
        logits = model.objectness(torch.cat([small, features], dim=1))
        mask = model.mask(torch.cat([torch.sigmoid(logits), features], dim=1))
        logits, mask = (F.interpolate(m, size=x.shape[-2:], mode="bilinear", align_corners=False) for m in (logits, mask))
        torch.testing.assert_close(out["logits"], logits)
        torch.testing.assert_close(out["mask"], torch.sigmoid(logits) * mask)
        # pointwise curves: a pixel's output follows its own input value, so the detail stays
        assert bool((out["enhanced"][..., ::2, ::2] < out["enhanced"][..., 1::2, 1::2]).all())
    assert model.outputs(torch.rand(1, 3, 37, 51) * 0.3)["enhanced"].shape == (1, 3, 37, 51)
    for bad in (0, 1.5):
        with pytest.raises(ValueError, match="feature_scale"):
            load_enhancer("tae", feature_scale=bad)


def test_unknown_backbone_or_fusion_is_refused():
    with pytest.raises(ValueError, match="backbone"):
        load_enhancer("tae", backbone="resnet")
    with pytest.raises(ValueError, match="fusion"):
        load_enhancer("tae", fusion="max")


def test_mask_floor_gives_the_background_a_share_of_the_fusion():
    x = _x()
    model = load_enhancer("tae", mask_floor=0.25).eval()
    with torch.no_grad():
        model.mask.layers[-1].weight.zero_()
        model.mask.layers[-1].bias.fill_(-1e4)  # f_CNN = 0: only the floor remains
        out = model.outputs(x)
    torch.testing.assert_close(out["mask"], torch.full_like(out["mask"], 0.25))
    fused = fuse_curves([gamma_curve(x, out["gamma"], model.gamma_eps), log_curve(x), sigmoid_curve(x)], out["weights"])
    torch.testing.assert_close(out["enhanced"], x + 0.25 * (fused - x))
    with pytest.raises(ValueError, match="mask_floor"):
        load_enhancer("tae", mask_floor=1.0)


def test_trunk_init_and_objectness_head_options():
    from tae.models.features import HighlightNetFeatures

    x = _x(64, 64)
    official, kaiming = HighlightNetFeatures(seed=0), HighlightNetFeatures(seed=0, init="kaiming")
    # the official N(0, 0.02) init leaves F nearly constant; He-normal keeps a spatial signal
    with torch.no_grad():
        assert float(kaiming(x).std(dim=(2, 3)).mean()) > 3 * float(official(x).std(dim=(2, 3)).mean())
    torch.testing.assert_close(HighlightNetFeatures(seed=0, init="kaiming").e_conv3.weight, kaiming.e_conv3.weight)
    with pytest.raises(ValueError, match="init"):
        HighlightNetFeatures(init="xavier")
    model = load_enhancer("tae").eval()
    plain = load_enhancer("tae", objectness_rgb=False, objectness_norm=False)
    assert model.param_count == plain.param_count + 3 * 9 * 32 + 3 + 3 * 2 * 32  # RGB into both branches, 3 GroupNorms
    one, batch = model.outputs(x[:1])["objectness"], model.outputs(x)["objectness"][:1]
    torch.testing.assert_close(one, batch)  # per-image normalisation: a crop alone = the same crop in a batch


@pytest.mark.parametrize("max_weight", [0.5, 0.9, 0.99])
def test_gpp_max_weight_bounds_every_curve(max_weight):
    torch.manual_seed(0)
    gpp = GlobalParameterPredictor(max_weight=max_weight)
    x = _x(64, 64)
    with torch.no_grad():
        gpp.head.weight.zero_()
        gpp.head.bias.copy_(torch.tensor([60.0, -60.0, -60.0] * 3))  # saturated logits
        w = gpp(x)
        assert float(w.max()) == pytest.approx(max_weight, abs=1e-6) and float(w.max()) <= max_weight + 1e-7
        gpp.head.bias.copy_(torch.tensor([0.4, -0.2, 0.1] * 3))  # small logits pass nearly unchanged
        free = GlobalParameterPredictor()
        free.load_state_dict(gpp.state_dict())
        torch.testing.assert_close(gpp(x), free(x), atol=0.03, rtol=0)
    w = gpp(x)
    w[:, :, 0].sum().backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in gpp.parameters())
    for bad in (1.0 / 3.0, 1.0):
        with pytest.raises(ValueError, match="max_weight"):
            GlobalParameterPredictor(max_weight=bad)


@pytest.mark.parametrize("dilations,reach", [((1, 2, 4), 7), ((1, 2, 4, 8), 15)])
def test_objectness_context_reaches_as_far_as_its_dilations(dilations, reach):
    from tae.models.objectness import ContextObjectnessHead

    torch.manual_seed(0)
    head = ContextObjectnessHead(3, width=8, pool=1, dilations=dilations).eval()
    x = torch.zeros(1, 3, 41, 41)
    bumped = x.clone()
    bumped[0, :, 20, 20] = 1.0
    with torch.no_grad():
        changed = (head(bumped) - head(x)).abs()[0, 0, 20] > 0
    assert changed[20 - reach] and changed[20 + reach]
    assert not changed[: 20 - reach].any() and not changed[20 + reach + 1:].any()
    with pytest.raises(ValueError, match="dilations"):
        ContextObjectnessHead(3, dilations=(1, 0))


@pytest.mark.parametrize("shape", [(1, 3, 256, 256), (4, 3, 37, 53), (2, 3, 360, 640)])
def test_fused_curves_give_the_same_bits_with_and_without_a_gradient(shape):
    g = torch.Generator().manual_seed(0)
    curves = [torch.rand(*shape, generator=g) for _ in range(3)]
    weights = torch.softmax(torch.randn(shape[0], 3, 3, generator=g), dim=-1)
    with torch.no_grad():
        fast = fuse_curves(curves, weights)
    recorded = fuse_curves(curves, weights.clone().requires_grad_(True))
    assert recorded.requires_grad and torch.equal(fast, recorded.detach())
