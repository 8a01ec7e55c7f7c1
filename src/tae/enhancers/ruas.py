"""RUAS (Liu et al., CVPR 2021), ``KarelZhang/RUAS`` ``model.py`` / ``operations.py`` / ``genotypes.py``.

``Network`` = ``enhance_net`` (3 IEM stages on 3 channels) then ``denoise_net`` (stem, 3 NRM
blocks on 6 channels, conv to the noise ``n``). Both are built from the IMDN-style ``SearchBlock``
with the *searched* genotypes fixed in ``genotypes.py`` (no architecture search is run here):

* IEM: skip, resconv_1x1, resdilconv_3x3, conv_3x3, conv_3x3, skip, conv_3x3
* NRM: resconv_1x1, resconv_1x1, resdilconv_3x3, skip, resconv_1x1, resconv_1x1, skip

for the slots c1_d, c1_r, c2_d, c2_r, c3_d, c3_r, c4. IEM stage k: ``t_hat = maxpool(y)`` (k=0) or
``maxpool(u) - 0.5 (u - y)``, ``t = clamp(sigmoid(cell(t_hat)), 1e-3, 1)``, ``u = clamp(y / t, 0, 1)``.
Output selection follows ``test.py``: the ``lol`` weights give the denoised ``u - n``; ``upe`` and
``dark`` the last IEM output ``u`` (the denoiser does not run for them).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from tae.enhancers.base import Enhancer, register
from tae.losses.smoothness import edge_aware_smoothness
from tae.losses.zero_reference import total_variation_loss
from tae.nn.checkpoints import load_state_strict

IEM_GENOTYPE = ("skip_connect", "resconv_1x1", "resdilconv_3x3", "conv_3x3", "conv_3x3", "skip_connect", "conv_3x3")
NRM_GENOTYPE = (
    "resconv_1x1", "resconv_1x1", "resdilconv_3x3", "skip_connect", "resconv_1x1", "resconv_1x1", "skip_connect"
)
SLOTS = ("c1_d", "c1_r", "c2_d", "c2_r", "c3_d", "c3_r", "c4")
VARIANT_OUTPUT = {"lol": "denoised", "upe": "illumination", "dark": "illumination"}


class ConvOp(nn.Module):
    """``ConvBlock`` / ``ResBlock`` of ``operations.py``: ``op(x)`` (+ ``x`` when residual)."""

    def __init__(self, channels: int, kernel_size: int, dilation: int = 1, residual: bool = False) -> None:
        super().__init__()
        padding = (kernel_size - 1) // 2 * dilation
        self.op = nn.Conv2d(channels, channels, kernel_size, padding=padding, dilation=dilation)
        self.residual = residual

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.op(x)
        return out + x if self.residual else out


def make_op(name: str, channels: int) -> nn.Module:
    """One genotype primitive; ``skip_connect`` is a weightless identity."""
    if name == "skip_connect":
        return nn.Identity()
    kinds = {"conv": (False, 1), "resconv": (True, 1), "dilconv": (False, 2), "resdilconv": (True, 2)}
    kind, size = name.rsplit("_", 1)
    if kind not in kinds or size not in ("1x1", "3x3", "5x5", "7x7"):
        raise ValueError(f"unknown RUAS primitive {name!r}")
    residual, dilation = kinds[kind]
    return ConvOp(channels, int(size[0]), dilation=dilation, residual=residual)


class SearchBlock(nn.Module):
    """The official ``SearchBlock``: distillation cell, LeakyReLU(0.05), 1x1 fusion ``c5``."""

    def __init__(self, channels: int, genotype: tuple[str, ...]) -> None:
        super().__init__()
        for slot, op_name in zip(SLOTS, genotype, strict=True):
            self.add_module(slot, make_op(op_name, channels))
        self.c5 = nn.Conv2d(channels * 4, channels, kernel_size=1)
        self.act = nn.LeakyReLU(negative_slope=0.05)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        act = self.act
        d1 = act(self.c1_d(x))
        r1 = act(self.c1_r(x) + x)
        d2 = act(self.c2_d(r1))
        r2 = act(self.c2_r(r1) + r1)
        d3 = act(self.c3_d(r2))
        r3 = act(self.c3_r(r2) + r2)
        r4 = act(self.c4(r3))
        return self.c5(torch.cat([d1, d2, d3, r4], dim=1))


def shifted_max(x: torch.Tensor) -> torch.Tensor:
    """``IEM.max_operation``: 2x2 max over (i, j)..(i+1, j+1), zeros beyond the bottom/right edge."""
    p = F.pad(x, (0, 1, 0, 1))
    p = torch.maximum(p[..., :-1, :], p[..., 1:, :])
    return torch.maximum(p[..., :, :-1], p[..., :, 1:])


class IEM(nn.Module):
    """Illumination estimation module: ``(u, t)`` for stage ``k``."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.cell = SearchBlock(channels, IEM_GENOTYPE)

    def forward(self, y: torch.Tensor, u: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
        t_hat = shifted_max(y) if k == 0 else shifted_max(u) - 0.5 * (u - y)
        t = torch.clamp(torch.sigmoid(self.cell(t_hat)), 0.001, 1.0)
        return torch.clamp(y / t, 0.0, 1.0), t


class EnhanceNetwork(nn.Module):
    """The unrolled IEM stages; returns the lists of ``u`` and ``t``."""

    def __init__(self, stages: int = 3, channels: int = 3) -> None:
        super().__init__()
        self.iems = nn.ModuleList(IEM(channels) for _ in range(stages))

    def forward(self, y: torch.Tensor) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        u = torch.ones_like(y)
        u_list, t_list = [], []
        for k, iem in enumerate(self.iems):
            u, t = iem(y, u, k)
            u_list.append(u)
            t_list.append(t)
        return u_list, t_list


class DenoiseNetwork(nn.Module):
    """The noise removal network: returns ``(x - n, n)``."""

    def __init__(self, blocks: int = 3, channels: int = 6) -> None:
        super().__init__()
        self.stem = nn.Conv2d(3, channels, 3, padding=1)
        self.nrms = nn.ModuleList(SearchBlock(channels, NRM_GENOTYPE) for _ in range(blocks))
        self.activate = nn.Sequential(nn.Conv2d(channels, 3, 3, padding=1))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        feat = self.stem(x)
        for block in self.nrms:
            feat = block(feat)
        noise = self.activate(feat)
        return x - noise, noise


@register("ruas")
class RUAS(Enhancer):
    """RUAS with the output rule of ``variant`` (``lol`` | ``upe`` | ``dark``), see the module doc;
    ``ycbcr_quirk=False`` computes the smoothness weights from true per-pixel YCbCr."""

    training_inputs: ClassVar[tuple[str, ...]] = ("low",)
    training_recipe: ClassVar[dict[str, Any]] = {
        # The enhancement branch, stepped every iteration on loss_enhance.
        "optimizer": "sgd",
        "lr": 0.015,
        "momentum": 0.9,
        "weight_decay": 3e-4,
        "grad_clip": 5.0,
        "batch_size": 1,
        "steps": 800,
        "crop_size": 320,
        # The denoiser has its own SGD, stepped on loss_denoise every 50th iteration only, and is
        # initialised from the official model/denoise.pt before training.
        "denoise_net": {"optimizer": "sgd", "lr": 0.001, "momentum": 0.9, "weight_decay": 3e-4,
                        "grad_clip": 5.0, "every": 50, "init": "model/denoise.pt"},
        "loss_weights": {"fidelity": 0.5, "smooth": 1.0, "denoise_fidelity": 1e-7, "denoise_tv": 1.0},
    }

    def __init__(self, variant: str = "lol", ycbcr_quirk: bool = True) -> None:
        super().__init__()
        if variant not in VARIANT_OUTPUT:
            raise ValueError(f"ruas variant: expected one of {sorted(VARIANT_OUTPUT)}, got {variant!r}")
        self.variant = variant
        self.ycbcr_quirk = bool(ycbcr_quirk)  # the official loss's view(-1, 3) YCbCr (tae.losses.smoothness)
        self.enhance_net = EnhanceNetwork()
        self.denoise_net = DenoiseNetwork()

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        u_list, _ = self.enhance_net(x)
        if VARIANT_OUTPUT[self.variant] == "illumination":
            return u_list[-1]
        return self.denoise_net(u_list[-1])[0]

    def load_official_state(self, state: Mapping[str, torch.Tensor], source: str | Path) -> None:
        """Strict load of a full ``ckpt/*.pt``, or of the denoiser-only ``model/denoise.pt``.

        ``model/denoise.pt`` (keys without the ``denoise_net.`` prefix) is what the official
        ``Network.__init__`` loads before training; the enhancement network keeps its initialisation.
        """
        prefixed = any(k.startswith(("enhance_net.", "denoise_net.")) for k in state)
        if not prefixed and set(state) & set(self.denoise_net.state_dict()):
            load_state_strict(self.denoise_net, state, f"{source} (denoiser-only checkpoint)")
        else:
            load_state_strict(self, state, source)

    def training_loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``LossFunction`` + ``DenoiseLossFunction`` of ``model.py`` (unsupervised, low only).

        The official code steps two optimisers, each on its own loss, so the enhancement network
        never receives the denoising gradient; the denoiser here sees a detached ``u``, so one
        backward pass on ``loss`` gives each network exactly its official gradient.
        """
        low = batch["low"]
        w = self.training_recipe["loss_weights"]
        u_list, t_list = self.enhance_net(low)
        fidelity = F.mse_loss(t_list[-1], low)
        smooth = edge_aware_smoothness(low, t_list[-1], per_pixel=False, ycbcr_quirk=self.ycbcr_quirk)
        u_last = u_list[-1].detach()
        denoised, _ = self.denoise_net(u_last)
        # The official TVLoss normalises by C*(H-1)*W, the Zero-DCE one by (H-1)*W.
        tv = total_variation_loss(denoised) / denoised.shape[1]
        terms = {
            "loss_fidelity": w["fidelity"] * fidelity,
            "loss_smooth": w["smooth"] * smooth,
            "loss_denoise_fidelity": w["denoise_fidelity"] * F.mse_loss(denoised, u_last),
            "loss_denoise_tv": w["denoise_tv"] * tv,
        }
        terms["loss_enhance"] = terms["loss_fidelity"] + terms["loss_smooth"]
        terms["loss_denoise"] = terms["loss_denoise_fidelity"] + terms["loss_denoise_tv"]
        return {"loss": terms["loss_enhance"] + terms["loss_denoise"], **terms}

    def extra_repr(self) -> str:
        return f"variant={self.variant!r}"
