"""DarkLighter, HighlightNet and LDEnhancer: parity with the official outputs, size handling
against independent float64 re-derivations written here from the state dicts, loading errors,
and the training losses."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from conftest import shared_path
from PIL import Image

from tae.enhancers import load_enhancer
from tae.nn.checkpoints import CheckpointError, read_checkpoint

FIXTURES = {"darklighter": "Epoch193.pth", "highlightnet": "Epoch99.pth", "ldenhancer": "model.pth"}
PARAMS = {"darklighter": 74_768, "highlightnet": 14_951, "ldenhancer": 33_522}


def _fixture(name: str) -> tuple[torch.Tensor, np.ndarray, dict[str, torch.Tensor], float]:
    import json

    root = shared_path("parity", "enhancers", name)
    rgb = np.array(Image.open(root / "input_a.png").convert("RGB"))
    x = torch.from_numpy(rgb).permute(2, 0, 1)[None].float() / 255
    meta = json.loads((root / "meta.json").read_text())
    return x, np.load(root / "output_a.npy"), read_checkpoint(root / FIXTURES[name]), float(meta["suggested_atol"])


def _odd_sizes(x: torch.Tensor) -> list[torch.Tensor]:
    """287x287 (the search-crop size) and 250x333 (mirrored to widen), both from the real crop."""
    wide = torch.cat([x, x.flip(-1)], dim=-1)
    return [x[..., :287, :287], wide[..., 13:263, 7:340]]


# ---------------------------------------------------------------- float64 re-derivations


def _conv(s: dict, name: str, x: torch.Tensor, **kw) -> torch.Tensor:
    return F.conv2d(x, s[f"{name}.weight"], s[f"{name}.bias"], **kw)


def _layer_norm(s: dict, name: str, x: torch.Tensor) -> torch.Tensor:
    mu = x.mean(-1, keepdim=True)
    var = ((x - mu) ** 2).mean(-1, keepdim=True)
    return (x - mu) / torch.sqrt(var + 1e-5) * s[f"{name}.weight"] + s[f"{name}.bias"]


def _attention(s: dict, name: str, q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, heads: int) -> torch.Tensor:
    """Multi-head attention on sequence-first (L, B, E) tensors, from the packed projections."""
    e = q.shape[-1]
    w, b = s[f"{name}.in_proj_weight"], s[f"{name}.in_proj_bias"]
    qp, kp, vp = (t @ w[i * e : (i + 1) * e].T + b[i * e : (i + 1) * e] for i, t in enumerate((q, k, v)))
    d = e // heads
    split = lambda t: t.reshape(t.shape[0], t.shape[1], heads, d).permute(1, 2, 0, 3)  # B, h, L, d
    att = torch.softmax(split(qp) @ split(kp).transpose(-1, -2) / math.sqrt(d), dim=-1)
    out = (att @ split(vp)).permute(2, 0, 1, 3).reshape(q.shape[0], q.shape[1], e)
    return out @ s[f"{name}.out_proj.weight"].T + s[f"{name}.out_proj.bias"]


def _ffn_block(s: dict, p: str, x: torch.Tensor, attn: torch.Tensor) -> torch.Tensor:
    x = _layer_norm(s, f"{p}.norm1", x + attn)
    h = torch.relu(x @ s[f"{p}.linear1.weight"].T + s[f"{p}.linear1.bias"])
    return _layer_norm(s, f"{p}.norm2", x + h @ s[f"{p}.linear2.weight"].T + s[f"{p}.linear2.bias"])


def darklighter_reference(s: dict, x: torch.Tensor) -> torch.Tensor:
    c = lambda n, t: torch.relu(_conv(s, n, t, padding=1))
    x1 = c("e_conv1", x); x2 = c("e_conv2", x1)
    x3 = c("e_conv3", torch.cat([x1, x2], 1)); x4 = c("e_conv4", torch.cat([x2, x3], 1))
    x5 = c("e_conv5", torch.cat([x3, x4], 1))
    r = torch.tanh(_conv(s, "e_conv7", torch.cat([x4, x5], 1), padding=1))
    n = torch.tanh(_conv(s, "e_conv8", torch.cat([x4, x5], 1), padding=1))
    for k in range(8):
        x = x * (1 + r[:, k : k + 1]) - n[:, k : k + 1] * (1 + r[:, k : k + 1])
    return x


def highlightnet_reference(s: dict, x: torch.Tensor) -> torch.Tensor:
    v = x.mean(1, keepdim=True)
    c = lambda n, t: torch.relu(_conv(s, n, t, padding=1))
    x1 = c("e_conv1", v); x2 = c("e_conv2", x1); x3 = c("e_conv3", x2); x4 = c("e_conv4", x3)
    x5 = c("e_conv5", torch.cat([x3, x4], 1)); x6 = c("e_conv6", torch.cat([x2, x5], 1))
    r = torch.sigmoid(_conv(s, "e_conv7", torch.cat([x1, x6], 1), padding=1))
    h, w = v.shape[-2:]
    rows = torch.from_numpy(np.floor(np.arange(32) * h / 32).astype(np.int64))
    cols = torch.from_numpy(np.floor(np.arange(32) * w / 32).astype(np.int64))
    g = F.leaky_relu(_conv(s, "model.0", v[..., rows[:, None], cols[None, :]], stride=2, padding=1), 0.2)
    mu, var = g.mean((2, 3), keepdim=True), g.var((2, 3), unbiased=False, keepdim=True)
    g = (g - mu) / torch.sqrt(var + 1e-5) * s["model.2.weight"].view(1, -1, 1, 1) + s["model.2.bias"].view(1, -1, 1, 1)
    tok = g.flatten(2).permute(2, 0, 1)
    tok = _ffn_block(s, "TF", tok, _attention(s, "TF.self_attn", tok, tok, tok, heads=8))
    level = torch.sigmoid((tok.permute(1, 2, 0).flatten(1) @ s["F.weight"].flatten(1).T) + s["F.bias"])
    alpha, beta = (0.2 + 0.1 * level[:, 0]).view(-1, 1, 1, 1), (0.06 + 0.04 * level[:, 1]).view(-1, 1, 1, 1)
    ev = torch.exp(torch.exp(r * torch.log(alpha)) * torch.log(v.clamp(1e-6, 1 - 1e-6)))
    cut = 400 * (beta - v) ** 3
    ev = ev - torch.where(cut < 1e-5, 1e-6, cut)
    return x * ev / (v + 1e-6)


def ldenhancer_reference(s: dict, x: torch.Tensor) -> torch.Tensor:
    def bn_relu(p: str, t: torch.Tensor) -> torch.Tensor:
        sh = (1, -1, 1, 1)
        t = (t - s[f"{p}.running_mean"].view(sh)) / torch.sqrt(s[f"{p}.running_var"].view(sh) + 1e-5)
        return torch.relu(t * s[f"{p}.weight"].view(sh) + s[f"{p}.bias"].view(sh))

    d = x
    for i in range(1, 5):
        d = bn_relu(f"downsamplenet.d{i}.conv.1", _conv(s, f"downsamplenet.d{i}.conv.0", d, stride=2))

    def up(p: str, t: torch.Tensor) -> torch.Tensor:
        for i in range(1, 5):
            q = f"{p}.u{i}.upsample"
            t = bn_relu(f"{q}.1", F.conv_transpose2d(t, s[f"{q}.0.weight"], s[f"{q}.0.bias"], stride=2))
        return t

    light = _conv(s, "decompose", d)
    content = d - light
    b, ch, h, w = d.shape
    pos = torch.cat([s["CrossAttention.col_embed.weight"][:w][None].expand(h, w, -1),
                     s["CrossAttention.row_embed.weight"][:h][:, None].expand(h, w, -1)], -1).reshape(h * w, 1, ch)
    qt, kt = content.flatten(2).permute(2, 0, 1), light.flatten(2).permute(2, 0, 1)
    p = "CrossAttention.layer"
    att = _ffn_block(s, p, qt, _attention(s, f"{p}.multihead_attn", qt + pos, kt + pos, kt, heads=8))
    content_up = up("upsamplenet_content", att.permute(1, 2, 0).reshape(b, ch, h, w))

    def estimate(p: str, t: torch.Tensor) -> torch.Tensor:
        c = lambda n, u: torch.relu(_conv(s, f"{p}.{n}", u, padding=1))
        t1 = c("e_conv1", t); t2 = c("e_conv2", t1); t3 = c("e_conv3", t2); t4 = c("e_conv4", torch.cat([t2, t3], 1))
        return torch.tanh(_conv(s, f"{p}.e_conv5", torch.cat([t1, t4], 1), padding=1))

    alpha = estimate("content_estimation", content_up) - estimate("light_estimation", up("upsamplenet_light", light))
    for k in range(4):
        x = x - alpha[:, 3 * k : 3 * k + 3] * x * (1 - x)
    return x


REFERENCES = {"darklighter": darklighter_reference, "highlightnet": highlightnet_reference, "ldenhancer": ldenhancer_reference}


# ---------------------------------------------------------------- parity


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_matches_official_output(name):
    x, golden, state, atol = _fixture(name)
    model = load_enhancer(name, weights=shared_path("parity", "enhancers", name, FIXTURES[name]))
    assert model.param_count == PARAMS[name]
    with torch.no_grad():
        ours = model(x)[0].permute(1, 2, 0).numpy()
    assert np.abs(ours - golden).max() <= atol
    # The float64 re-derivation is itself checked against the official output.
    ref = REFERENCES[name]({k: v.double() for k, v in state.items()}, x.double()).clamp(0, 1)
    assert np.abs(ref[0].permute(1, 2, 0).numpy() - golden).max() <= atol


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_other_sizes_match_float64_rederivation(name):
    x, _, state, atol = _fixture(name)
    model = load_enhancer(name, weights=shared_path("parity", "enhancers", name, FIXTURES[name]))
    s64 = {k: v.double() for k, v in state.items()}
    for crop in _odd_sizes(x):
        h, w = crop.shape[-2:]
        with torch.no_grad():
            ours = model(crop)
        assert ours.shape == crop.shape and ours.min() >= 0 and ours.max() <= 1
        inp = crop.double()
        if name == "ldenhancer":  # the official harness reflect-pads bottom/right, then crops back
            inp = F.pad(inp, (0, (-w) % 16, 0, (-h) % 16), mode="reflect")
        ref = REFERENCES[name](s64, inp)[..., :h, :w].clamp(0, 1)
        assert (ours.double() - ref).abs().max().item() <= atol, (name, h, w)


def test_ldenhancer_padding_and_size_limits():
    model = load_enhancer("ldenhancer")
    x = torch.rand(1, 3, 287, 287, generator=torch.Generator().manual_seed(0))
    harness = load_enhancer("ldenhancer", pad_multiple=8)
    harness.load_state_dict(model.state_dict())
    with torch.no_grad():  # 287 pads to 288 under both rules
        torch.testing.assert_close(model(x), harness(x), rtol=0, atol=0)
    with pytest.raises(ValueError, match="divisible by 16.*280x280.*pad_multiple=16"):
        harness(torch.rand(1, 3, 280, 280))
    with pytest.raises(ValueError, match="positional tables.*8000 px"):
        model(torch.zeros(1, 3, 16, 8001))


def test_highlightnet_is_channel_permutation_equivariant():
    model = load_enhancer("highlightnet")
    x = torch.rand(2, 3, 40, 52, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        torch.testing.assert_close(model(x[:, [2, 1, 0]]), model(x)[:, [2, 1, 0]])


# ---------------------------------------------------------------- loading errors


def test_checkpoint_errors(tmp_path):
    model = load_enhancer("highlightnet")
    good = tmp_path / "hl.pth"
    torch.save(model.state_dict(), good)
    load_enhancer("highlightnet", weights=good)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_enhancer("highlightnet", weights=tmp_path / "missing.pth")
    truncated = tmp_path / "truncated.pth"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="truncated.pth: cannot read"):
        load_enhancer("highlightnet", weights=truncated)
    foreign = tmp_path / "darklighter.pth"
    torch.save(load_enhancer("darklighter").state_dict(), foreign)
    with pytest.raises(CheckpointError, match="does not fit enhancer 'highlightnet'.*missing keys.*TF.self_attn"):
        load_enhancer("highlightnet", weights=foreign)


def test_state_dict_keys_are_the_official_ones():
    for name, file in FIXTURES.items():
        official = read_checkpoint(shared_path("parity", "enhancers", name, file))
        assert set(load_enhancer(name).state_dict()) == set(official), name


# ---------------------------------------------------------------- training losses


def _batch(name: str, size: int = 32) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(3)
    low = torch.rand(2, 3, size, size, generator=g) * 0.25
    batch = {"low": low}
    if name == "ldenhancer":
        batch["light"] = F.avg_pool2d(low, 5, 1, 2) * 2  # a smooth light map, as NAT_G is
        batch["high"] = (low * 3).clamp(0, 1)
    return batch


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_training_loss_finite_decreasing_with_gradients(name):
    torch.manual_seed(0)
    model = load_enhancer(name).train()
    batch = _batch(name)
    assert set(model.training_inputs) == set(batch)
    assert {"optimizer", "lr", "weight_decay", "grad_clip", "batch_size", "epochs", "crop_size"} <= set(model.training_recipe)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    history = []
    for step in range(6):
        terms = model.training_loss(batch)
        assert all(torch.isfinite(v) for v in terms.values()), terms
        assert torch.isclose(terms["loss"], sum(v for k, v in terms.items() if k != "loss"))
        opt.zero_grad()
        terms["loss"].backward()
        if step == 0:
            # Every parameter gets a finite gradient, except HighlightNet's global branch (the
            # official .item() detachment, tested below) and its unused norm0.
            untrained = ("model.", "TF.", "F.") if name == "highlightnet" else ()
            grads = {n: p.grad for n, p in model.named_parameters() if not n.startswith(untrained)}
            assert all(g is not None and torch.isfinite(g).all() for g in grads.values())
            assert sum(bool(g.abs().sum() > 0) for g in grads.values()) >= 0.9 * len(grads)
        opt.step()
        history.append(terms["loss"].item())
    assert history[-1] < history[0], history


def test_highlightnet_global_branch_gradient_flag():
    batch = _batch("highlightnet")
    global_prefixes = ("model.", "TF.", "F.")
    for fix, expect in ((False, False), (True, True)):
        model = load_enhancer("highlightnet", fix_global_grad=fix).train()
        model.training_loss(batch)["loss"].backward()
        got = [p.grad is not None and p.grad.abs().sum() > 0 for n, p in model.named_parameters() if n.startswith(global_prefixes) and "norm0" not in n]
        assert all(g == expect for g in got), (fix, got)


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_initial_weights_follow_the_seed_only(name):
    torch.manual_seed(123)
    a = load_enhancer(name, seed=5).state_dict()
    torch.manual_seed(456)
    b, c = load_enhancer(name, seed=5).state_dict(), load_enhancer(name, seed=6).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_highlightnet_defaults_to_official_init():
    a = load_enhancer("highlightnet", seed=5)
    assert abs(a.F.weight.std().item() - 0.02) < 0.002 and abs(a.TF.linear1.weight.std().item() - 0.02) < 0.003


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_hydra_config_instantiates(name):
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from conftest import REPO_ROOT

    cfg = OmegaConf.load(REPO_ROOT / "conf" / "enhancer" / f"{name}.yaml")
    assert cfg.name == name and cfg.weights is None
    model = instantiate(cfg)
    assert type(model).name == name and model.param_count == PARAMS[name]


def test_darklighter_vgg16_perceptual_term(tmp_path):
    from tae.enhancers.darklighter import VGG16Relu43

    with pytest.raises(ValueError, match="needs vgg16_weights"):
        load_enhancer("darklighter", perceptual="vgg16")
    vgg = VGG16Relu43()
    path = tmp_path / "vgg16.pth"  # the torchvision layout: features.* plus classifier.*
    torch.save({**vgg.state_dict(), "classifier.0.weight": torch.zeros(4, 4)}, path)
    model = load_enhancer("darklighter", perceptual="vgg16", vgg16_weights=path).train()
    terms = model.training_loss(_batch("darklighter", 16))
    assert "loss_perc" in terms and "loss_struct" not in terms and torch.isfinite(terms["loss"])
    assert set(model.state_dict()) == set(load_enhancer("darklighter").state_dict())
    bad = tmp_path / "bad.pth"
    torch.save({"classifier.0.weight": torch.zeros(4, 4)}, bad)
    with pytest.raises(CheckpointError, match="not a torchvision vgg16"):
        load_enhancer("darklighter", perceptual="vgg16", vgg16_weights=bad)
