"""DarkLighter (Ye et al., IROS 2021): an iterative illumination and noise curve, "LE-Net".

Official code: ``vision4robotics/DarkLighter`` (``DarkLighter_model.py`` class ``enhancer``,
``lowlight_test.py`` loading ``snapshots/Epoch193.pth``, ``Myloss.py``, ``lowlight_train.py``).
Module names follow the official ones so its checkpoints load strictly.

A 7-layer, 32-channel CNN predicts 8 illumination maps ``r_k`` and 8 noise maps ``n_k`` (1 channel
each, tanh); the image is updated 8 times as ``x <- (x - n_k) * (r_k + 1)``. No padding, no
internal clamp (``forward`` clamps, as the official ``save_image`` does).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import torch
from torch import nn

from tae.enhancers.base import Enhancer, register
from tae.losses.structure import structure_loss
from tae.losses.zero_reference import (
    centre_weighted_exposure_loss,
    channel_energy_colour_loss,
    total_variation_loss,
)
from tae.nn.checkpoints import CheckpointError, load_state_strict, read_checkpoint
from tae.nn.init import official_normal_init_, seeded_construction

# torchvision ``vgg16().features`` layer indices up to relu4_3 (index 22): conv indices and widths.
_VGG16_CONVS = ((0, 3, 64), (2, 64, 64), (5, 64, 128), (7, 128, 128), (10, 128, 256), (12, 256, 256),
                (14, 256, 256), (17, 256, 512), (19, 512, 512), (21, 512, 512))
_VGG16_POOLS = (4, 9, 16)


class VGG16Relu43(nn.Module):
    """VGG16 ``features[:23]`` (up to relu4_3) with torchvision's layer indices, frozen."""

    def __init__(self) -> None:
        super().__init__()
        convs = {i: nn.Conv2d(cin, cout, 3, 1, 1) for i, cin, cout in _VGG16_CONVS}
        layers: list[nn.Module] = []
        for i in range(23):
            layers.append(convs[i] if i in convs else nn.MaxPool2d(2, 2) if i in _VGG16_POOLS else nn.ReLU(inplace=True))
        self.features = nn.Sequential(*layers)
        self.requires_grad_(False)

    @classmethod
    def from_torchvision_file(cls, path: str | Path) -> VGG16Relu43:
        """Load the ``features.*`` tensors of a torchvision ``vgg16`` ImageNet state dict file."""
        state = read_checkpoint(path)
        wanted = {f"features.{i}.{p}" for i, _, _ in _VGG16_CONVS for p in ("weight", "bias")}
        if not wanted <= set(state):
            raise CheckpointError(f"{path}: not a torchvision vgg16 state dict (missing {sorted(wanted - set(state))[:4]} ...)")
        net = cls()
        load_state_strict(net, {k: state[k] for k in wanted}, path)
        return net.eval()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.features(x)


@register("darklighter")
class DarkLighter(Enhancer):
    """DarkLighter ``enhancer``; ``official_outputs`` gives ``(image, r + 1, n)`` as the code does.

    Training options (the official ``lowlight_train.py`` objective needs an ImageNet VGG16):
    ``perceptual="vgg16"`` with ``vgg16_weights`` (a torchvision ``vgg16`` state dict the user
    supplies) reproduces it exactly; the default ``perceptual="structure"`` replaces that term by
    ``structure_weight * tae.losses.structure.structure_loss(enhanced, low)`` (SSIM's structure
    factor on luminance) because the pretrained weights cannot be downloaded here.
    """

    training_inputs: ClassVar[tuple[str, ...]] = ("low",)
    training_recipe: ClassVar[dict[str, Any]] = {
        "optimizer": "adam", "lr": 1e-4, "weight_decay": 1e-4, "grad_clip": 0.1,
        "batch_size": 32, "epochs": 200, "crop_size": 256, "crop": "resize",
        "init": "N(0, 0.02) conv weights",
    }

    def __init__(self, perceptual: str = "structure", vgg16_weights: str | Path | None = None,
                 structure_weight: float = 1.0, seed: int = 0) -> None:
        super().__init__()
        if perceptual not in ("structure", "vgg16", "none"):
            raise ValueError(f"darklighter: perceptual must be 'structure', 'vgg16' or 'none', got {perceptual!r}")
        if perceptual == "vgg16" and vgg16_weights is None:
            raise ValueError("darklighter: perceptual='vgg16' needs vgg16_weights (a torchvision vgg16 state dict file)")
        self.relu = nn.ReLU(inplace=True)
        f = 32
        with seeded_construction(seed):
            self.e_conv1 = nn.Conv2d(3, f, 3, 1, 1)
            self.e_conv2 = nn.Conv2d(f, f, 3, 1, 1)
            self.e_conv3 = nn.Conv2d(2 * f, f, 3, 1, 1)
            self.e_conv4 = nn.Conv2d(2 * f, f, 3, 1, 1)
            self.e_conv5 = nn.Conv2d(2 * f, f, 3, 1, 1)
            self.e_conv7 = nn.Conv2d(2 * f, 8, 3, 1, 1)  # illumination maps (the official code has no e_conv6)
            self.e_conv8 = nn.Conv2d(2 * f, 8, 3, 1, 1)  # noise maps
        official_normal_init_(self, seed, ("Conv",))
        self.perceptual = perceptual
        self.structure_weight = structure_weight
        # Kept outside the module tree so that state_dict() holds the official keys only.
        self._vgg = (VGG16Relu43.from_torchvision_file(vgg16_weights),) if perceptual == "vgg16" else ()

    def official_outputs(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(enhanced, cat(r_k + 1), cat(n_k))`` exactly as the official ``forward``."""
        x1 = self.relu(self.e_conv1(x))
        x2 = self.relu(self.e_conv2(x1))
        x3 = self.relu(self.e_conv3(torch.cat([x1, x2], 1)))
        x4 = self.relu(self.e_conv4(torch.cat([x2, x3], 1)))
        x5 = self.relu(self.e_conv5(torch.cat([x3, x4], 1)))
        head = torch.cat([x4, x5], 1)
        r = torch.tanh(self.e_conv7(head))
        n = torch.tanh(self.e_conv8(head))
        for k in range(8):
            x = (x - n[:, k : k + 1]) * (r[:, k : k + 1] + 1)
        return x, r + 1, n

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        return self.official_outputs(x)[0]

    def training_loss(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``1600 L_ill(r+1) + 10 L_cen + 50 L_color + perceptual + 50 mean ||n||^2`` (``lowlight_train.py``)."""
        low = batch["low"]
        enhanced, r, n = self.official_outputs(low)
        terms = {
            # Official L_ill is the Zero-DCE TV without its factor 2.
            "loss_ill": 1600 * 0.5 * total_variation_loss(r),
            "loss_cen": 10 * centre_weighted_exposure_loss(enhanced, 16, 0.6),
            "loss_col": 50 * channel_energy_colour_loss(enhanced),
            # noise_loss: squared Frobenius norm of each n_k, mean over k, then over the batch.
            "loss_noise": 50 * (torch.linalg.vector_norm(n, dim=(2, 3)) ** 2).mean(),
        }
        if self.perceptual == "vgg16":
            vgg = self._vgg[0].to(low.device)
            # No ImageNet normalisation, as in the official code; Frobenius norm over the batch.
            terms["loss_perc"] = 0.001 * torch.linalg.vector_norm(vgg(enhanced) - vgg(low))
        elif self.perceptual == "structure":
            terms["loss_struct"] = self.structure_weight * structure_loss(enhanced, low)
        terms["loss"] = sum(terms.values())
        return terms
