"""HVI-CIDNet (Yan et al., CVPR 2025): the HVI colour space with a learnable density ``k`` and the
Colour and Intensity Decoupling Network.

Reimplemented from ``Fediory/HVI-CIDNet`` @ eb43d7d (``net/CIDNet.py``, ``net/HVI_transform.py``,
``net/LCA.py``, ``net/transformer_utils.py``, ``eval.py``, ``train.py``, ``loss/``); module names
follow the official ones so its ``.pth`` state dicts (and the HF ``pytorch_model.bin``) load strictly.

* HVIT: ``I = max(R,G,B)``, HSV hue (grey -> 0), ``s = (max-min)/(max+eps)``,
  ``C_k = (sin(pi I / 2) + eps)^k`` with ``k = trans.density_k`` (init 0.2, "reciprocal to the
  paper"), ``H = C_k s cos(2 pi h)``, ``V = C_k s sin(2 pi h)``.
* PHVIT: clamps, divides by ``C_k + eps`` with ``k`` taken as a Python float (no gradient), atan2
  hue, ``s = sqrt(H^2 + V^2 + eps)``, optional ``gated`` saturation gain ``alpha_s``, HSV->RGB,
  optional ``gated2`` RGB gain ``alpha``.
* Two U-Nets (HV: 3 -> 2 channels, I: 1 -> 1) with bilinear ``align_corners=True`` resampling
  (``nn.UpsamplingBilinear2d``) and twelve LCA cross-attention blocks. Wiring quirks kept because the
  released weights were trained with them: at level 2 both encoders downsample the *pre*-LCA2
  features; ``I_LCA5``'s output is overwritten (its weights have no effect); ``HV_LCA`` has no
  residual around its IEL.
* I/O as ``eval.py``: ``input ** gamma``, reflect padding to a multiple of 8 (bottom/right), output
  clamped and cropped.

Inference options (``eval.py`` flags): defaults ``gated=False, gated2=True, alpha=1.0, gamma=1.0``
are the unpaired/custom path; LOLv1 weights use ``gated=True`` (``alpha_s=1.3``); LOLv2-real uses
``gated2`` with ``alpha`` 0.84 / 0.8 / 0.82 (best-PSNR / best-SSIM / w_perc); the HF demo sets
``gated=gated2=True`` with ``alpha_s=alpha=1.0``.

Training (``train.py``, ``data/options.py``): ``L_rgb + 1.0 * L_hvi`` with, for each space,
``1 * L1 + 0.5 * (1 - SSIM) + 50 * LaplacianEdge + 0.01 * VGG19(MSE on conv1_2, conv2_2, conv3_4,
conv4_4, range_norm (x+1)/2 then ImageNet normalisation)``; the HVI targets are ``HVIT`` of output
and ground truth with the learnable ``k``. The inner ``perceptual_weight`` is 1.0 in ``init_loss``,
so the effective VGG weight is 0.01. ``grad_clip`` runs before ``backward`` (a no-op).
``train_gamma_range=(60, 120)`` is ``train.py --gamma`` (one random input curve ``low ** (n/100)``
per batch, seeded by ``train_seed``; used for ``generalization.pth``). The VGG19
term uses frozen seeded random VGG19 weights unless ``perceptual_weights`` points to torchvision's
ImageNet file (see ``tae.losses.perceptual``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from tae.enhancers._blocks import ChannelLayerNorm
from tae.enhancers.base import Enhancer, pad_to_multiple, register
from tae.losses.perceptual import FeatureTaps, VGG19Features
from tae.losses.supervised import gaussian_ssim, laplacian_edge_loss

PI = 3.141592653589793
_EPS = 1e-8
_VGG_TAPS = (2, 7, 16, 25)  # conv1_2, conv2_2, conv3_4, conv4_4 (before ReLU) of vgg19().features
_IMAGENET_MEAN = (0.485, 0.456, 0.406)
_IMAGENET_STD = (0.229, 0.224, 0.225)


class RGB_HVI(nn.Module):  # noqa: N801 - official module name (key ``trans.density_k``)
    """The HVI transform and its inverse; ``density_k`` is the learnable ``k``."""

    def __init__(self) -> None:
        super().__init__()
        self.density_k = nn.Parameter(torch.full([1], 0.2))

    def hvit(self, img: torch.Tensor) -> torch.Tensor:
        """RGB ``(B, 3, H, W)`` -> HVI."""
        r, g, b = img[:, 0], img[:, 1], img[:, 2]
        value = img.max(1)[0]
        img_min = img.min(1)[0]
        delta = value - img_min + _EPS
        # the official masked assignments in order blue-max, green-max, red-max, grey (later wins)
        hue = torch.zeros_like(value)
        hue = torch.where(b == value, 4.0 + (r - g) / delta, hue)
        hue = torch.where(g == value, 2.0 + (b - r) / delta, hue)
        hue = torch.where(r == value, (0.0 + (g - b) / delta) % 6, hue)
        hue = torch.where(img_min == value, torch.zeros_like(hue), hue) / 6.0
        saturation = (value - img_min) / (value + _EPS)
        saturation = torch.where(value == 0, torch.zeros_like(saturation), saturation)
        hue, saturation, value = hue.unsqueeze(1), saturation.unsqueeze(1), value.unsqueeze(1)
        colour_density = ((value * 0.5 * PI).sin() + _EPS).pow(self.density_k)
        h_axis = colour_density * saturation * (2.0 * PI * hue).cos()
        v_axis = colour_density * saturation * (2.0 * PI * hue).sin()
        return torch.cat([h_axis, v_axis, value], dim=1)

    def phvit(
        self, hvi: torch.Tensor, gated: bool = False, alpha_s: float = 1.3, gated2: bool = False, alpha: float = 1.0
    ) -> torch.Tensor:
        """HVI -> RGB with the official clamps and optional gains; ``k`` enters as a constant."""
        h_axis = torch.clamp(hvi[:, 0], -1, 1)
        v_axis = torch.clamp(hvi[:, 1], -1, 1)
        v = torch.clamp(hvi[:, 2], 0, 1)
        k = self.density_k.item()  # the official ``this_k`` cached by HVIT: no gradient through here
        colour_density = ((v * 0.5 * PI).sin() + _EPS).pow(k)
        h_axis = torch.clamp(h_axis / (colour_density + _EPS), -1, 1)
        v_axis = torch.clamp(v_axis / (colour_density + _EPS), -1, 1)
        h = torch.atan2(v_axis + _EPS, h_axis + _EPS) / (2 * PI)
        h = h % 1
        s = torch.sqrt(h_axis**2 + v_axis**2 + _EPS)
        if gated:
            s = s * alpha_s
        s = torch.clamp(s, 0, 1)
        v = torch.clamp(v, 0, 1)
        hi = torch.floor(h * 6.0)
        f = h * 6.0 - hi
        p = v * (1.0 - s)
        q = v * (1.0 - (f * s))
        t = v * (1.0 - ((1.0 - f) * s))
        # sector -> (r, g, b); a sector outside 0..5 (h*6 rounding to 6) stays black, as officially
        sectors = ((v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q))
        zero = torch.zeros_like(h)
        channels = []
        for c in range(3):
            out = zero
            for i, sector in enumerate(sectors):
                out = torch.where(hi == i, sector[c], out)
            channels.append(out)
        rgb = torch.stack(channels, dim=1)
        if gated2:
            rgb = rgb * alpha
        return rgb


class NormDownsample(nn.Module):
    """3x3 conv (no bias), bilinear x0.5 with ``align_corners=True``, PReLU."""

    def __init__(self, in_ch: int, out_ch: int) -> None:
        super().__init__()
        self.prelu = nn.PReLU()
        self.down = nn.Sequential(
            nn.Conv2d(in_ch, out_ch, 3, padding=1, bias=False), nn.UpsamplingBilinear2d(scale_factor=0.5)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.prelu(self.down(x))


class NormUpsample(nn.Module):
    """3x3 conv, bilinear x2 (``align_corners=True``), concat skip, 1x1 conv, PReLU."""

    def __init__(self, in_ch: int, out_ch: int) -> None:
        super().__init__()
        self.prelu = nn.PReLU()
        self.up_scale = nn.Sequential(
            nn.Conv2d(in_ch, out_ch, 3, padding=1, bias=False), nn.UpsamplingBilinear2d(scale_factor=2)
        )
        self.up = nn.Conv2d(out_ch * 2, out_ch, 1, bias=False)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        return self.prelu(self.up(torch.cat([self.up_scale(x), skip], dim=1)))


class CAB(nn.Module):
    """Cross-attention block: transposed (channel) attention of ``x`` queries over ``y`` keys/values."""

    def __init__(self, dim: int, num_heads: int) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.temperature = nn.Parameter(torch.ones(num_heads, 1, 1))
        self.q = nn.Conv2d(dim, dim, 1, bias=False)
        self.q_dwconv = nn.Conv2d(dim, dim, 3, padding=1, groups=dim, bias=False)
        self.kv = nn.Conv2d(dim, dim * 2, 1, bias=False)
        self.kv_dwconv = nn.Conv2d(dim * 2, dim * 2, 3, padding=1, groups=dim * 2, bias=False)
        self.project_out = nn.Conv2d(dim, dim, 1, bias=False)

    def forward(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        b, c, h, w = x.shape
        q = self.q_dwconv(self.q(x))
        k, v = self.kv_dwconv(self.kv(y)).chunk(2, dim=1)
        # 'b (head c) h w -> b head c (h w)'
        q, k, v = (t.reshape(b, self.num_heads, c // self.num_heads, h * w) for t in (q, k, v))
        q = F.normalize(q, dim=-1)
        k = F.normalize(k, dim=-1)
        attn = ((q @ k.transpose(-2, -1)) * self.temperature).softmax(dim=-1)
        return self.project_out((attn @ v).reshape(b, c, h, w))


class IEL(nn.Module):
    """Intensity enhancement layer: gated depthwise tanh residual MLP (hidden ``int(2.66 C)``)."""

    def __init__(self, dim: int, ffn_expansion_factor: float = 2.66) -> None:
        super().__init__()
        hidden = int(dim * ffn_expansion_factor)
        self.project_in = nn.Conv2d(dim, hidden * 2, 1, bias=False)
        self.dwconv = nn.Conv2d(hidden * 2, hidden * 2, 3, padding=1, groups=hidden * 2, bias=False)
        self.dwconv1 = nn.Conv2d(hidden, hidden, 3, padding=1, groups=hidden, bias=False)
        self.dwconv2 = nn.Conv2d(hidden, hidden, 3, padding=1, groups=hidden, bias=False)
        self.project_out = nn.Conv2d(hidden, dim, 1, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x1, x2 = self.dwconv(self.project_in(x)).chunk(2, dim=1)
        x1 = torch.tanh(self.dwconv1(x1)) + x1
        x2 = torch.tanh(self.dwconv2(x2)) + x2
        return self.project_out(x1 * x2)


class LCA(nn.Module):
    """Lighten cross-attention; ``residual_iel`` distinguishes I_LCA (True) from HV_LCA (False)."""

    def __init__(self, dim: int, num_heads: int, residual_iel: bool) -> None:
        super().__init__()
        self.gdfn = IEL(dim)
        self.norm = ChannelLayerNorm(dim)  # one norm shared by x, y and both steps (official)
        self.ffn = CAB(dim, num_heads)
        self.residual_iel = residual_iel

    def forward(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        x = x + self.ffn(self.norm(x), self.norm(y))
        out = self.gdfn(self.norm(x))
        return x + out if self.residual_iel else out


def _stem(in_ch: int, out_ch: int) -> nn.Sequential:
    """Replication pad 1 + 3x3 conv without bias (keys ``<name>.1.weight``)."""
    return nn.Sequential(nn.ReplicationPad2d(1), nn.Conv2d(in_ch, out_ch, 3, bias=False))


@register("hvi_cidnet")
class HVICIDNet(Enhancer):
    """CIDNet in HVI space; ``forward`` is the ``eval.py`` pipeline (gamma, pad 8, gains, clamp)."""

    pad_multiple: ClassVar[int] = 8
    pad_mode: ClassVar[str] = "reflect"
    training_inputs: ClassVar[tuple[str, ...]] = ("low", "high")
    training_recipe: ClassVar[dict[str, Any]] = {
        "optimizer": "adam",
        "lr": 1e-4,
        "weight_decay": 0.0,
        "grad_clip": None,  # official clip_grad_norm_(0.01) runs before backward: no effect
        "batch_size": 8,
        "epochs": 1000,
        "crop_size": 256,
        "scheduler": "warmup_cosine_restart",
        "warmup_epochs": 3,
        "eta_min": 1e-7,
        "random_gamma": None,  # generalization.pth: train_gamma_range=(60, 120)
    }

    def __init__(
        self,
        channels: tuple[int, int, int, int] = (36, 36, 72, 144),
        heads: tuple[int, int, int, int] = (1, 2, 4, 8),
        gated: bool = False,
        alpha_s: float = 1.3,
        gated2: bool = True,
        alpha: float = 1.0,
        gamma: float = 1.0,
        hvi_weight: float = 1.0,
        train_gamma_range: tuple[int, int] | None = None,
        train_seed: int = 0,
        perceptual_weights: str | Path | None = None,
        perceptual_seed: int = 0,
    ) -> None:
        super().__init__()
        ch1, ch2, ch3, ch4 = channels
        _, head2, head3, head4 = heads
        levels = ((ch1, ch2), (ch2, ch3), (ch3, ch4))
        for enc, dec, c_in, c_out in (("HVE", "HVD", 3, 2), ("IE", "ID", 1, 1)):  # HV branch, I branch
            setattr(self, f"{enc}_block0", _stem(c_in, ch1))
            for level, (shallow, deep) in enumerate(levels, start=1):
                setattr(self, f"{enc}_block{level}", NormDownsample(shallow, deep))
                setattr(self, f"{dec}_block{level}", NormUpsample(deep, shallow))
            setattr(self, f"{dec}_block0", _stem(ch1, c_out))
        for prefix, residual in (("HV", False), ("I", True)):
            for i, (dim, head) in enumerate(
                ((ch2, head2), (ch3, head3), (ch4, head4), (ch4, head4), (ch3, head3), (ch2, head2)), start=1
            ):
                setattr(self, f"{prefix}_LCA{i}", LCA(dim, head, residual_iel=residual))
        self.trans = RGB_HVI()
        self.gated, self.alpha_s, self.gated2, self.alpha, self.gamma = gated, alpha_s, gated2, alpha, gamma
        self.hvi_weight = hvi_weight
        self.train_gamma_range = train_gamma_range
        self._gamma_generator = torch.Generator().manual_seed(train_seed)
        self._vgg = FeatureTaps(lambda: VGG19Features(perceptual_weights, perceptual_seed))

    def hvi_output(self, x: torch.Tensor) -> torch.Tensor:
        """The official ``CIDNet.forward`` up to its HVI-space output (input already padded)."""
        hvi = self.trans.hvit(x)
        i = hvi[:, 2:3]
        i_enc0 = self.IE_block0(i)
        i_enc1 = self.IE_block1(i_enc0)
        hv_0 = self.HVE_block0(hvi)
        hv_1 = self.HVE_block1(hv_0)

        i_enc2 = self.I_LCA1(i_enc1, hv_1)
        hv_2 = self.HV_LCA1(hv_1, i_enc1)
        i_jump1, hv_jump1 = i_enc2, hv_2
        i_enc2 = self.IE_block2(i_enc2)
        hv_2 = self.HVE_block2(hv_2)

        i_jump2 = self.I_LCA2(i_enc2, hv_2)
        hv_jump2 = self.HV_LCA2(hv_2, i_enc2)
        i_enc3 = self.IE_block3(i_enc2)  # quirk: downsamples the pre-LCA2 features
        hv_3 = self.HVE_block3(hv_2)

        i_enc4 = self.I_LCA3(i_enc3, hv_3)
        hv_4 = self.HV_LCA3(hv_3, i_enc3)
        i_dec4 = self.I_LCA4(i_enc4, hv_4)
        hv_4 = self.HV_LCA4(hv_4, i_enc4)

        hv_3 = self.HVD_block3(hv_4, hv_jump2)
        i_dec3 = self.ID_block3(i_dec4, i_jump2)
        # quirk: the official I_LCA5(i_dec3, hv_3) result is overwritten below, so it is not run
        hv_2 = self.HV_LCA5(hv_3, i_dec3)
        hv_2 = self.HVD_block2(hv_2, hv_jump1)
        i_dec2 = self.ID_block2(i_dec3, i_jump1)

        i_dec1 = self.I_LCA6(i_dec2, hv_2)
        hv_1 = self.HV_LCA6(hv_2, i_dec2)
        i_dec0 = self.ID_block0(self.ID_block1(i_dec1, i_enc0))
        hv_0 = self.HVD_block0(self.HVD_block1(hv_1, hv_0))

        return torch.cat([hv_0, i_dec0], dim=1) + hvi

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        hvi = self.hvi_output(x**self.gamma)
        return self.trans.phvit(hvi, self.gated, self.alpha_s, self.gated2, self.alpha)

    def vgg_loss(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """basicsr ``PerceptualLoss`` (weight 1): MSE summed over conv1_2, conv2_2, conv3_4, conv4_4."""
        mean = torch.tensor(_IMAGENET_MEAN, dtype=x.dtype, device=x.device).view(1, 3, 1, 1)
        std = torch.tensor(_IMAGENET_STD, dtype=x.dtype, device=x.device).view(1, 3, 1, 1)

        def prepare(t: torch.Tensor) -> torch.Tensor:
            return ((t + 1.0) / 2.0 - mean) / std  # range_norm=True, then ImageNet normalisation

        fx = self._vgg(prepare(x), _VGG_TAPS)
        fy = self._vgg(prepare(y.detach()), _VGG_TAPS)
        return sum(F.mse_loss(a, b) for a, b in zip(fx, fy, strict=True))

    def _space_loss(self, out: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """``L1 + 0.5 (1 - SSIM) + 50 Edge + 0.01 VGG`` in one colour space."""
        return (
            F.l1_loss(out, target)
            + 0.5 * (1.0 - gaussian_ssim(out, target))
            + 50.0 * laplacian_edge_loss(out, target)
            + 0.01 * self.vgg_loss(out, target)
        )

    def training_loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        low, high = batch["low"], batch["high"]
        h, w = low.shape[-2:]
        x = pad_to_multiple(low, self.pad_multiple, self.pad_mode)
        if self.train_gamma_range is not None:
            # train.py --gamma: one curve per batch, random.randint(start, end) / 100 (both inclusive)
            start, end = self.train_gamma_range
            x = x ** (int(torch.randint(start, end + 1, (1,), generator=self._gamma_generator)) / 100.0)
        # train.py runs the bare model: the gains and the eval-time gamma are eval.py options
        out = self.trans.phvit(self.hvi_output(x))
        out = out[..., :h, :w]
        loss_rgb = self._space_loss(out, high)
        loss_hvi = self._space_loss(self.trans.hvit(out), self.trans.hvit(high))
        return {"loss": loss_rgb + self.hvi_weight * loss_hvi, "loss_rgb": loss_rgb, "loss_hvi": loss_hvi}
