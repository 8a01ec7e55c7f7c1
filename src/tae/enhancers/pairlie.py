"""PairLIE (Fu et al., CVPR 2023), ``zhenqifu/PairLIE`` ``net/net.py`` / ``eval.py`` / ``utils.py``.

Three plain CNNs (5 reflection-padded 3x3 convolutions, 64 channels, ReLU, final sigmoid):
``x = N_net(input)`` removes noise, ``L = L_net(x)`` (1 channel) is the illumination and
``R = R_net(x)`` the reflectance; the enhanced image is ``I = L ** exponent * R`` with the
``eval.py`` default exponent 0.2 (its comment: 0.14 for LOL). ``I`` lies in (0, 1) by
construction; the official output is not clamped (``forward`` clamps, a no-op). Names follow the
official ``net`` (``L_net.L_net.1.weight`` ...), so ``PairLIE.pth`` loads strictly.
"""

from __future__ import annotations

from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from tae.enhancers.base import Enhancer, register


def _plain_cnn(out_channels: int, width: int = 64) -> nn.Sequential:
    """ReflectionPad(1)+conv3x3 (+ReLU) five times; conv weights at Sequential indices 1,4,7,10,13."""
    layers: list[nn.Module] = []
    channels = [3, width, width, width, width, out_channels]
    for i, (cin, cout) in enumerate(zip(channels[:-1], channels[1:])):
        layers += [nn.ReflectionPad2d(1), nn.Conv2d(cin, cout, 3, 1, 0)]
        if i < 4:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class SigmoidCNN(nn.Module):
    """One of ``L_net`` / ``R_net`` / ``N_net``: ``sigmoid(cnn(x))`` with the CNN under ``attr``."""

    def __init__(self, attr: str, out_channels: int) -> None:
        super().__init__()
        self.attr = attr
        self.add_module(attr, _plain_cnn(out_channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self._modules[self.attr](x))


def _gradient_tv(x: torch.Tensor) -> torch.Tensor:
    """``utils.tv_loss``: mean |x[i+2] - x[i]| over rows plus the same over columns (stride 2)."""
    return (x[:, :, 2:, :] - x[:, :, :-2, :]).abs().mean() + (x[:, :, :, 2:] - x[:, :, :, :-2]).abs().mean()


@register("pairlie")
class PairLIE(Enhancer):
    """PairLIE; see the module docstring."""

    training_inputs: ClassVar[tuple[str, ...]] = ("low", "low2")
    training_recipe: ClassVar[dict[str, Any]] = {
        "optimizer": "adam",
        "lr": 1e-4,
        "betas": (0.9, 0.999),
        "eps": 1e-8,
        "weight_decay": 0.0,
        "grad_clip": None,
        "batch_size": 1,
        "epochs": 400,
        "lr_decay": {"every_epochs": 100, "gamma": 0.5},
        "crop_size": 128,  # one random crop shared by both instances
        "loss_weights": {"consistency": 1.0, "retinex": 1.0, "projection": 500.0},
    }

    def __init__(self, exponent: float = 0.2) -> None:
        super().__init__()
        self.exponent = float(exponent)
        self.L_net = SigmoidCNN("L_net", 1)
        self.R_net = SigmoidCNN("R_net", 3)
        self.N_net = SigmoidCNN("N_net", 3)

    def decompose(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The official ``net.forward``: ``(L, R, X)``."""
        clean = self.N_net(x)
        return self.L_net(clean), self.R_net(clean), clean

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        illumination, reflectance, _ = self.decompose(x)
        return torch.pow(illumination, self.exponent) * reflectance

    def training_loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``main.py``: ``C(R1, R2) + R(L1, R1, im1, X1) + 500 P(im1, X1)`` on two low-light shots."""
        im1, im2 = batch["low"], batch["low2"]
        w = self.training_recipe["loss_weights"]
        l1, r1, x1 = self.decompose(im1)
        _, r2, _ = self.decompose(im2)
        max_rgb = im1.max(dim=1, keepdim=True).values
        retinex = (
            F.mse_loss(l1 * r1, x1)
            + F.mse_loss(r1, x1 / l1.detach())
            + F.mse_loss(l1, max_rgb)
            + _gradient_tv(l1)
        )
        terms = {
            "loss_consistency": w["consistency"] * F.mse_loss(r1, r2),
            "loss_retinex": w["retinex"] * retinex,
            "loss_projection": w["projection"] * F.mse_loss(im1, x1),
        }
        return {"loss": sum(terms.values()), **terms}

    def extra_repr(self) -> str:
        return f"exponent={self.exponent}"
