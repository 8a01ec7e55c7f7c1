"""SCI: Self-Calibrated Illumination (Ma et al., CVPR 2022), ``vis-opt-group/SCI`` ``model.py``.

Inference (the official ``Finetunemodel``) is the illumination estimator only:
``i = clamp(sigmoid(out_conv(f)) + x, 1e-4, 1)`` with ``f = in_conv(x); f = f + conv(f)`` and the
reflectance ``r = clamp(x / i, 0, 1)`` is the enhanced image. Its BatchNorm uses running statistics,
so the model must be in eval mode (``load_enhancer`` returns it so).

Training (the official ``Network(stage=3)``) adds the self-calibration module ``calibrate`` that
feeds ``x + calibrate(r_k)`` to the next stage; it is discarded at test time. Both modules keep
the official names, including the shared-weight aliases (``enhance.blocks.0`` *is*
``enhance.conv``, ``calibrate.blocks.{0,1,2}`` *are* ``calibrate.convs``), so the state dict has the
same duplicate keys as the released ``easy/medium/difficult.pt`` and they load strictly. A
checkpoint holding only ``enhance.*`` (``finetune.py`` output) loads the estimator strictly and
leaves the calibration module at its initialisation.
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
from tae.nn.checkpoints import load_state_strict


def _conv3x3(cin: int, cout: int) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, kernel_size=3, stride=1, padding=1)


class SharedBlockTrunk(nn.Module):
    """``in_conv``, then ``fea = fea + block(fea)`` for each (shared) block, then ``out_conv``."""

    def trunk(self, x: torch.Tensor) -> torch.Tensor:
        fea = self.in_conv(x)
        for block in self.blocks:
            fea = fea + block(fea)
        return self.out_conv(fea)


class IlluminationEstimator(SharedBlockTrunk):
    """The official ``EnhanceNetwork(layers=1, channels=3)``: returns the illumination map."""

    def __init__(self, layers: int = 1, channels: int = 3) -> None:
        super().__init__()
        self.in_conv = nn.Sequential(_conv3x3(3, channels), nn.ReLU())
        self.conv = nn.Sequential(_conv3x3(channels, channels), nn.BatchNorm2d(channels), nn.ReLU())
        # The official code appends the same module `layers` times (shared weights, aliased keys).
        self.blocks = nn.ModuleList([self.conv] * layers)
        self.out_conv = nn.Sequential(_conv3x3(channels, 3), nn.Sigmoid())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.clamp(self.trunk(x) + x, 0.0001, 1.0)


class SelfCalibration(SharedBlockTrunk):
    """The official ``CalibrateNetwork(layers=3, channels=16)``: returns ``r - out`` (training only)."""

    def __init__(self, layers: int = 3, channels: int = 16) -> None:
        super().__init__()
        self.in_conv = nn.Sequential(_conv3x3(3, channels), nn.BatchNorm2d(channels), nn.ReLU())
        self.convs = nn.Sequential(
            _conv3x3(channels, channels),
            nn.BatchNorm2d(channels),
            nn.ReLU(),
            _conv3x3(channels, channels),
            nn.BatchNorm2d(channels),
            nn.ReLU(),
        )
        self.blocks = nn.ModuleList([self.convs] * layers)
        self.out_conv = nn.Sequential(_conv3x3(channels, 3), nn.Sigmoid())

    def forward(self, r: torch.Tensor) -> torch.Tensor:
        return r - self.trunk(r)


def _official_init(module: nn.Module) -> None:
    """``Network.weights_init``: conv N(0, 0.02) with zero bias, BN weight N(1, 0.02)."""
    if isinstance(module, nn.Conv2d):
        nn.init.normal_(module.weight, 0.0, 0.02)
        nn.init.zeros_(module.bias)
    elif isinstance(module, nn.BatchNorm2d):
        nn.init.normal_(module.weight, 1.0, 0.02)


@register("sci")
class SCI(Enhancer):
    """SCI; see the module docstring. ``stages`` is the training unrolling (official default 3);
    ``ycbcr_quirk=False`` computes the smoothness weights from true per-pixel YCbCr."""

    training_inputs: ClassVar[tuple[str, ...]] = ("low",)
    training_recipe: ClassVar[dict[str, Any]] = {
        "optimizer": "adam",
        "lr": 3e-4,
        "betas": (0.9, 0.999),
        "weight_decay": 3e-4,
        "grad_clip": 5.0,
        "batch_size": 1,
        "epochs": 1000,
        "crop_size": None,  # the official loader's crop is commented out: whole images
        "stages": 3,
        "loss_weights": {"fidelity": 1.5, "smooth": 1.0},
    }

    def __init__(self, stages: int = 3, ycbcr_quirk: bool = True) -> None:
        super().__init__()
        if int(stages) != stages or stages < 1:
            raise ValueError(f"sci stages: expected a positive integer, got {stages!r}")
        self.stages = int(stages)
        self.ycbcr_quirk = bool(ycbcr_quirk)  # the official loss's view(-1, 3) YCbCr (tae.losses.smoothness)
        # Registered under the official names "enhance" and "calibrate". `Enhancer.enhance` is the
        # interface method (add_module refuses the clash), so the estimator goes into _modules
        # directly and is reached through the `estimator` property.
        self._modules["enhance"] = IlluminationEstimator()
        self.calibrate = SelfCalibration()
        for part in (self.estimator.in_conv, self.estimator.conv, self.estimator.out_conv):
            part.apply(_official_init)
        for part in (self.calibrate.in_conv, self.calibrate.convs, self.calibrate.out_conv):
            part.apply(_official_init)

    @property
    def estimator(self) -> IlluminationEstimator:
        """The illumination estimator (state-dict prefix ``enhance.``)."""
        return self._modules["enhance"]  # type: ignore[return-value]

    @property
    def param_count(self) -> int:
        """Parameters used at inference (the estimator; the calibration module is training-only)."""
        return sum(p.numel() for p in self.estimator.parameters())

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        return torch.clamp(x / self.estimator(x), 0.0, 1.0)

    def load_official_state(self, state: Mapping[str, torch.Tensor], source: str | Path) -> None:
        """Strict load of a training checkpoint, or of an estimator-only (``enhance.*``) one."""
        if state and all(k.startswith("enhance.") for k in state):
            load_state_strict(self.estimator, {k[len("enhance."):]: v for k, v in state.items()}, source)
        else:
            load_state_strict(self, state, source)

    def training_loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``Network._loss``: sum over stages of ``1.5 MSE(i_k, in_k) + Smooth(in_k, i_k)``."""
        low = batch["low"]
        w = self.training_recipe["loss_weights"]
        fidelity = low.new_zeros(())
        smooth = low.new_zeros(())
        stage_input = low
        for _ in range(self.stages):
            illumination = self.estimator(stage_input)
            fidelity = fidelity + F.mse_loss(illumination, stage_input)
            smooth = smooth + edge_aware_smoothness(
                stage_input, illumination, per_pixel=True, ycbcr_quirk=self.ycbcr_quirk
            )
            reflectance = torch.clamp(low / illumination, 0.0, 1.0)
            stage_input = low + self.calibrate(reflectance)
        terms = {"loss_fidelity": w["fidelity"] * fidelity, "loss_smooth": w["smooth"] * smooth}
        return {"loss": sum(terms.values()), **terms}

    def extra_repr(self) -> str:
        return f"stages={self.stages}"
