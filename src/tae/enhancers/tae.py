"""TAE, the Target-Aware Enhancer (paper §2): the registered ``Enhancer`` ``tae``.

I (RGB, [0, 1]) → features F (``tae.models.features``) → [target_aware] objectness logit Z,
O = sigmoid(Z) → mask M = f_CNN(concat(O, F)) (or f_CNN(F) without TA) → per-channel curves:
Gamma with gamma_c = alpha_c ** M_c, and [multi_curve] Log and Sigmoid fused with softmax weights
from the Global Parameter Predictor. Loss: λloc·L_loc + λ1·L_exp + λ2·L_col + λ3·L_tv(M).

``backbone`` (Table 3's Baseline row equals Table 2's HighlightNet row, so TAE is read as
HighlightNet plus the TA module and the curve fusion):

* ``highlightnet`` (default): F = HighlightNet's range-mask trunk (``HighlightNetFeatures``, 8
  channels at full resolution); the objectness head is ``ContextObjectnessHead`` (a dilated
  context branch at 1/4 resolution, because the trunk sees only 13 px). The Baseline row (both
  switches off) *is* ``tae.enhancers.highlightnet.HighlightNet``, its loss included.
* ``unet``: the 228 k-parameter U-Net/FPN F and the 3x3 objectness head (``conf/model/tae_unet.yaml``).

The two switches give the paper's Table 3 rows: Baseline (both off), +TA (``target_aware``), +TA+MC
(both; the full TAE). ``lambda_loc`` is Table 4's sweep.

``fusion`` (our reading where Eq. 4/8 and the stated behaviour disagree; ``docs/explanation/tae-design.md``):

* ``mask_weighted`` (default): Y = I + M ⊙ (Σ_k w_k C_k(I) − I). M weights the whole fused
  enhancement ("assigns higher enhancement weights to target regions"), so where M ≈ 0 the output
  is the input whatever the global curves do; ``mask_floor`` lifts M's minimum for a moderate
  background enhancement.
* ``weighted_sum``: the paper's literal Y = Σ_k w_k C_k(I), M acting only through γ_c = α_c^{M_c}.
  Under the paper's loss the GPP then puts all weight on the Log curve, a global curve.

``mask_gating`` (our design choice where the paper is silent; with TA only):

* ``none``: the paper's literal Eq. (4), M = f_CNN(concat(O, F)). Nothing in the paper's loss ties
  M to O (only L_loc supervises O), and L_exp pulls every 16x16 patch toward 0.6, so on dark
  frames M saturates to 1 everywhere (uniform, target-blind brightening).
* ``objectness`` (default): M = O ⊙ f_CNN(concat(O, F)), O detached in the product so the
  enhancement losses cannot buy brightness by raising O off the target (only L_loc and the
  paper's concat path train the objectness branch). M ≤ O.

``objectness_prior`` (default 0.01) initialises the objectness head's bias to logit(prior), the
RetinaNet prior init; with PyTorch's default init the head did not learn within the CPU budget.
``gpp_temperature`` divides the GPP's logits (T > 1 slows the softmax's saturation);
``gpp_max_weight`` (default 0.9) bounds any one curve's fusion weight (``docs/explanation/tae-design.md``: without it
the loss drives the fusion to a single curve). ``feature_scale`` s > 1 computes F, O and M on the
input bilinearly downscaled by s and upsamples O's logits and M back (Zero-DCE++'s ``scale_factor``
applied to TAE's maps; not in the paper): the curves and the fusion still act at full resolution.
The Baseline (HighlightNet itself) ignores it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch
import torch.nn.functional as F

from torch import nn

from tae.enhancers.base import Enhancer, pad_to_multiple, register
from tae.enhancers.highlightnet import HighlightNet
from tae.losses.zero_reference import (
    colour_constancy_loss,
    exposure_loss,
    spatial_consistency_loss,
    total_variation_loss,
)
from tae.models.curves import AlphaParameter, fuse_curves, gamma_curve, gamma_exponent, log_curve, sigmoid_curve
from tae.models.features import FeatureExtractor, HighlightNetFeatures
from tae.models.gpp import GlobalParameterPredictor
from tae.models.mask import MaskCNN
from tae.models.objectness import (
    ContextObjectnessHead,
    ObjectnessHead,
    box_mask,
    localisation_loss,
    soft_label,
    valid_boxes,
)
from tae.models.target_awareness import noise_amplification, quantise_input, target_aware_gain

TV_TARGETS = ("mask", "gamma_map", "output")
MASK_GATINGS = ("objectness", "none")
BACKBONES = ("highlightnet", "unet")
FUSIONS = ("mask_weighted", "weighted_sum")
CURVES = ("gamma", "log", "sigmoid")


@register("tae")
class TAE(Enhancer):
    """Target-Aware Enhancer. ``outputs(x)`` gives every intermediate map; ``enhance`` the image."""

    pad_multiple = 16
    training_inputs = ("low", "box")
    training_recipe = {
        "optimizer": "adamw",
        "lr": 1.0e-4,
        "weight_decay": 1.0e-4,
        "grad_clip": 0.1,
        "batch_size": 16,
        "epochs": 30,
        "crop_size": 256,
    }

    def __init__(
        self,
        target_aware: bool = True,
        multi_curve: bool = True,
        enc_channels: Sequence[int] = (16, 32, 48, 64, 64),
        decoder_channels: int = 32,
        feat_channels: int = 16,
        mask_hidden: int = 8,
        alpha_range: Sequence[float] = (0.2, 0.3),
        alpha_init: float = 0.25,
        gamma_eps: float = 1.0e-3,
        log_k: float = 10.0,
        sig_k: float = 10.0,
        sig_center: float = 0.5,
        gpp_input: int = 64,
        gpp_bias_init: Sequence[float] | None = None,
        lambda_loc: float = 1.0,
        lambda_exp: float = 1.0,
        lambda_col: float = 0.2,
        lambda_tv: float = 0.1,
        lambda_spa: float = 0.0,
        exp_patch: int = 16,
        exp_level: float = 0.6,
        tv_on: str = "mask",
        mask_gating: str = "objectness",
        objectness_prior: float | None = 0.01,
        backbone: str = "highlightnet",
        fusion: str = "mask_weighted",
        gpp_temperature: float = 1.0,
        gpp_max_weight: float | None = 0.9,
        objectness_pool: int = 4,
        objectness_width: int = 32,
        objectness_dilations: Sequence[int] = (1, 2, 4),
        objectness_rgb: bool = True,
        objectness_norm: bool = True,
        features_init: str = "kaiming",
        mask_stride: int = 2,
        mask_floor: float = 0.0,
        feature_scale: int = 1,
        seed: int = 0,
    ) -> None:
        super().__init__()
        if tv_on not in TV_TARGETS:
            raise ValueError(f"tae: tv_on must be one of {TV_TARGETS}, got {tv_on!r}")
        if mask_gating not in MASK_GATINGS:
            raise ValueError(f"tae: mask_gating must be one of {MASK_GATINGS}, got {mask_gating!r}")
        if backbone not in BACKBONES:
            raise ValueError(f"tae: backbone must be one of {BACKBONES}, got {backbone!r}")
        if fusion not in FUSIONS:
            raise ValueError(f"tae: fusion must be one of {FUSIONS}, got {fusion!r}")
        self.target_aware, self.multi_curve = bool(target_aware), bool(multi_curve)
        if not 0.0 <= mask_floor < 1.0:
            raise ValueError(f"tae: mask_floor must lie in [0, 1), got {mask_floor}")
        self.backbone, self.fusion, self.mask_floor = backbone, fusion, float(mask_floor)
        if int(feature_scale) != feature_scale or feature_scale < 1:
            raise ValueError(f"tae: feature_scale must be an integer >= 1, got {feature_scale}")
        self.feature_scale = int(feature_scale)
        # the HighlightNet trunk is grey; the objectness head may also see the colour image
        self.objectness_rgb = bool(objectness_rgb) and backbone == "highlightnet"
        # without O there is nothing to gate by (the Baseline row)
        self.mask_gating = mask_gating if self.target_aware else "none"
        self.highlightnet: HighlightNet | None = None
        self.features: nn.Module | None = None
        self.objectness: nn.Module | None = None
        self.mask: MaskCNN | None = None
        self.gpp: GlobalParameterPredictor | None = None
        self.alpha = AlphaParameter(alpha_init, alpha_range[0], alpha_range[1])
        if backbone == "highlightnet" and not (self.target_aware or self.multi_curve):
            # Table 3's Baseline row is Table 2's HighlightNet row: HighlightNet itself, its loss too
            self.highlightnet = HighlightNet(seed=seed)
            self.alpha = None
        else:
            if backbone == "highlightnet":
                self.features = HighlightNetFeatures(seed=seed, init=features_init)
                if self.target_aware:
                    self.objectness = ContextObjectnessHead(
                        self.features.out_channels + 3 * int(objectness_rgb), objectness_width, objectness_pool,
                        objectness_prior, objectness_norm, objectness_dilations,
                    )
            else:
                self.features = FeatureExtractor(enc_channels, decoder_channels, feat_channels)
                if self.target_aware:
                    self.objectness = ObjectnessHead(feat_channels, objectness_prior)
            self.mask = MaskCNN(self.features.out_channels + int(self.target_aware), mask_hidden, mask_stride)
            if self.multi_curve:
                self.gpp = GlobalParameterPredictor(
                    gpp_input, bias_init=list(gpp_bias_init) if gpp_bias_init else None, temperature=gpp_temperature,
                    max_weight=gpp_max_weight,
                )
        self.gamma_eps, self.log_k, self.sig_k, self.sig_center = gamma_eps, log_k, sig_k, sig_center
        # without the objectness branch there is nothing for L_loc to supervise
        self.lambda_loc = float(lambda_loc) if self.target_aware else 0.0
        self.lambda_exp, self.lambda_col, self.lambda_tv, self.lambda_spa = lambda_exp, lambda_col, lambda_tv, lambda_spa
        self.exp_patch, self.exp_level, self.tv_on = exp_patch, exp_level, tv_on
        parts = (self.features, self.objectness, self.mask)
        heads_multiple = math.lcm(*(int(getattr(p, a, 1)) for p in parts for a in ("stride", "pool")))
        self.pad_multiple = heads_multiple * (self.feature_scale if self.highlightnet is None else 1)

    # ----------------------------------------------------------------------------------- model
    def _maps(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        if self.highlightnet is not None:
            enhanced, r, t = self.highlightnet.official_outputs(x)
            return {"enhanced": enhanced, "mask": r.expand(-1, 3, -1, -1), "truncated": t}
        # feature_scale s: F, O and M at 1/s of the input (as Zero-DCE++'s scale_factor), upsampled
        # bilinearly; the curves still act on every input pixel
        small = x if self.feature_scale == 1 else F.interpolate(x, scale_factor=1 / self.feature_scale, mode="bilinear")
        features = self.features(small)
        out: dict[str, torch.Tensor] = {}
        if self.objectness is not None:
            logits = self.objectness(torch.cat([small, features], dim=1) if self.objectness_rgb else features)
            objectness = torch.sigmoid(logits)
            features = torch.cat([objectness, features], dim=1)
            if self.feature_scale > 1:
                logits = _upsample(logits, x)
                objectness = torch.sigmoid(logits)
            out["logits"], out["objectness"] = logits, objectness
        mask = self.mask(features)
        if self.feature_scale > 1:
            mask = _upsample(mask, x)
        if self.mask_gating == "objectness":
            # M <= O: the background's gamma stays near the identity whatever L_exp asks for;
            # detached so the enhancement losses cannot buy brightness by raising O (only L_loc
            # and the paper's concat path train the objectness branch)
            mask = out["objectness"].detach() * mask
        if self.mask_floor > 0:
            # the knob for "moderate" background enhancement: M never falls below the floor
            mask = self.mask_floor + (1.0 - self.mask_floor) * mask
        alpha = self.alpha()
        gamma = gamma_exponent(alpha, mask)
        c_gamma = gamma_curve(x, gamma, self.gamma_eps)
        if self.gpp is not None:
            weights = self.gpp(x)
            curves = [c_gamma, log_curve(x, self.log_k), sigmoid_curve(x, self.sig_k, self.sig_center)]
            fused = fuse_curves(curves, weights)
            out["weights"] = weights
        else:
            fused = c_gamma
        # mask_weighted (our reading of "assigns higher enhancement weights to target regions"):
        # M weights the whole fused enhancement, so no global curve can lift the gated background
        out["enhanced"] = x + mask * (fused - x) if self.fusion == "mask_weighted" else fused
        out.update(mask=mask, gamma=gamma, alpha=alpha)
        return out

    def outputs(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """All maps for ``x`` of any size, cropped back: ``enhanced`` (unclamped), ``mask`` M,
        ``gamma``, ``alpha`` (3,), and with TA ``logits``/``objectness``, with MC ``weights`` (B,3,3)."""
        h, w = x.shape[-2:]
        out = self._maps(pad_to_multiple(x, self.pad_multiple, self.pad_mode))
        return {k: (v[..., :h, :w] if v.ndim == 4 else v) for k, v in out.items()}

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        return self._maps(x)["enhanced"]

    # -------------------------------------------------------------------------------- training
    def no_weight_decay(self) -> set[str]:
        """Parameter names AdamW must not decay (alpha's logit; biases and norms go by ndim)."""
        return {"alpha.logit"}

    def _losses(self, batch: dict[str, torch.Tensor], out: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        if self.highlightnet is not None:
            return self.highlightnet.training_loss(batch)
        x, y = batch["low"], out["enhanced"]
        terms = {
            "loss_exp": exposure_loss(y, self.exp_patch, self.exp_level),
            "loss_col": colour_constancy_loss(y),
            "loss_tv": total_variation_loss({"mask": out["mask"], "gamma_map": out["gamma"], "output": y}[self.tv_on]),
        }
        total = self.lambda_exp * terms["loss_exp"] + self.lambda_col * terms["loss_col"] + self.lambda_tv * terms["loss_tv"]
        if self.lambda_spa:
            terms["loss_spa"] = spatial_consistency_loss(x, y)
            total = total + self.lambda_spa * terms["loss_spa"]
        if "logits" in out:
            boxes = batch.get("box")
            if boxes is None:
                raise KeyError("tae with target_aware=true needs a 'box' batch entry (NaN rows where no box)")
            loc = localisation_loss(out["logits"], boxes.to(x.device))
            terms.update(loc)
            total = total + self.lambda_loc * loc["loss_loc"]
        terms["loss"] = total
        return terms

    def training_loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``{"loss", "loss_exp", "loss_col", "loss_tv"[, "loss_loc", "loss_bce", "loss_dice", "loss_spa"]}``
        (the HighlightNet Baseline: HighlightNet's own terms).

        Losses use the unclamped fused output, which lies in [0, 1.0003] already.
        """
        if self.highlightnet is not None:
            return self.highlightnet.training_loss(batch)
        return self._losses(batch, self.outputs(batch["low"]))

    @torch.no_grad()
    def validation_metrics(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Diagnostics on the 8-bit crop (``low`` quantised as a tracker's crop is): target-aware
        gain ``tag`` and background ``noise_amplification`` (``tae.models.target_awareness``);
        mean M, output luma (clamped output's RGB mean) and lift (output − input luma)
        inside/outside the box, objectness IoU (O > 0.5 vs box) and BCE against the soft label,
        alpha per channel, mean and largest fusion weight per curve."""
        low = quantise_input(batch["low"])
        out = self.outputs(low)
        luma = out["enhanced"].clamp(0, 1).mean(dim=1, keepdim=True)
        lift = luma - low.mean(dim=1, keepdim=True)
        m = out["mask"].mean(dim=1, keepdim=True)
        metrics: dict[str, torch.Tensor] = {}
        if out.get("alpha") is not None:
            metrics.update({f"alpha_{c}": a for c, a in zip("rgb", out["alpha"])})
        if out.get("weights") is not None:
            mean_w = out["weights"].mean(dim=(0, 1))
            max_w = out["weights"].amax(dim=(0, 1))
            metrics.update({f"weight_{k}": w for k, w in zip(CURVES, mean_w)})
            metrics.update({f"weight_max_{k}": w for k, w in zip(CURVES, max_w)})
        boxes = batch.get("box")
        if boxes is None:
            return metrics
        ok = valid_boxes(boxes)
        if not bool(ok.any()):
            return metrics
        h, w = m.shape[-2:]
        inside = box_mask(boxes[ok], h, w)
        has_in, has_out = inside.any(), (~inside).any()
        for name, value in (("mask", m), ("luma", luma), ("lift", lift)):
            if has_in:
                metrics[f"{name}_inside"] = value[ok][inside].mean()
            if has_out:
                metrics[f"{name}_outside"] = value[ok][~inside].mean()
        if has_in and has_out:
            metrics["mask_contrast"] = metrics["mask_inside"] - metrics["mask_outside"]
            metrics["tag"] = target_aware_gain(low[ok], out["enhanced"][ok], inside)
            metrics["noise_amplification"] = noise_amplification(low[ok], out["enhanced"][ok], inside)
        if "logits" in out:
            pred = out["objectness"][ok] > 0.5
            inter = (pred & inside).flatten(1).sum(1).float()
            union = (pred | inside).flatten(1).sum(1).float()
            metrics["objectness_iou"] = torch.where(union > 0, inter / union.clamp(min=1), torch.ones_like(union)).mean()
            target = soft_label(boxes[ok], h, w)
            metrics["objectness_bce"] = F.binary_cross_entropy_with_logits(out["logits"][ok], target)
        return metrics

    def visualise(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """Maps in [0, 1] for image grids: ``enhanced``, ``O`` (TA only), ``M``."""
        out = self.outputs(x)
        maps = {"enhanced": out["enhanced"].clamp(0, 1)}
        if "objectness" in out:
            maps["O"] = out["objectness"]
        maps["M"] = out["mask"]
        return maps

    def extra_repr(self) -> str:
        return (
            f"backbone={self.backbone}, target_aware={self.target_aware}, multi_curve={self.multi_curve}, "
            f"lambda_loc={self.lambda_loc}, mask_gating={self.mask_gating}, fusion={self.fusion}"
        )


def _upsample(maps: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return F.interpolate(maps, size=like.shape[-2:], mode="bilinear", align_corners=False)


def variant_options(variant: str) -> dict[str, Any]:
    """The Table 3 switches for ``baseline`` | ``ta`` | ``ta_mc``."""
    table = {
        "baseline": {"target_aware": False, "multi_curve": False},
        "ta": {"target_aware": True, "multi_curve": False},
        "ta_mc": {"target_aware": True, "multi_curve": True},
    }
    if variant not in table:
        raise KeyError(f"unknown TAE variant {variant!r}; known: {', '.join(table)}")
    return dict(table[variant])
