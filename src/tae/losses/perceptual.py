"""Frozen feature networks for the perceptual terms of SCT, HVI-CIDNet and DarkIR.

The published losses use ImageNet-trained torchvision VGG19 (HVI-CIDNet, DarkIR) or pysot's
``alexnet-bn.pth`` tracking backbone (SCT). Those weights cannot be downloaded here and are not
ours to ship, so each network is built with its exact architecture and key layout and then

* loaded from a user-supplied file when one is given (``weights=``: torchvision's
  ``vgg19-dcbb9e9d.pth`` / a ``features.*`` state dict; pysot's ``alexnet-bn.pth``), which gives the
  published loss exactly; or
* **substituted** by the same architecture with frozen, seeded random weights (Kaiming-normal,
  fan-out, ``torch.Generator`` seed ``seed``). Random-weight conv features keep the structure of
  the term (multi-layer feature matching over the same receptive fields and weights) and are a
  known, if weaker, perceptual signal (He, Wang, Hopcroft 2016, "A Powerful Generative Model Using
  Random Weights for the Deep Image Representation"); they are not ImageNet features, so trained
  models differ from the authors' ones.

The networks live outside the enhancers' module trees (``FeatureTaps``), so enhancer state dicts
keep the official key layout and the feature weights never receive gradients.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import torch
from torch import nn

from tae.nn.checkpoints import load_state_strict, read_checkpoint

# torchvision ``vgg19().features``: conv widths, "M" = 2x2 max pool (37 modules, indices 0..36).
_VGG19_CFG = (64, 64, "M", 128, 128, "M", 256, 256, 256, 256, "M", 512, 512, 512, 512, "M", 512, 512, 512, 512, "M")


def _seeded_init(module: nn.Module, seed: int) -> None:
    """Kaiming-normal (fan-out, ReLU) conv weights, zero biases, unit BN, from generator ``seed``."""
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in module.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu", generator=gen)
                if m.bias is not None:
                    m.bias.zero_()
            elif isinstance(m, nn.BatchNorm2d):
                m.weight.fill_(1.0)
                m.bias.zero_()


def _freeze(module: nn.Module) -> nn.Module:
    for p in module.parameters():
        p.requires_grad_(False)
    return module


class VGG19Features(nn.Module):
    """torchvision's VGG19 ``features`` (keys ``features.<i>.weight|bias``) returning chosen taps."""

    def __init__(self, weights: str | Path | None = None, seed: int = 0) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        channels = 3
        for v in _VGG19_CFG:
            if v == "M":
                layers.append(nn.MaxPool2d(kernel_size=2, stride=2))
            else:
                # not in-place: tapped conv outputs must survive the following ReLU
                layers += [nn.Conv2d(channels, int(v), kernel_size=3, padding=1), nn.ReLU()]
                channels = int(v)
        self.features = nn.Sequential(*layers)
        _seeded_init(self, seed)
        if weights is not None:
            state = read_checkpoint(weights)
            state = {k: v for k, v in state.items() if k.startswith("features.")}
            load_state_strict(self, state, weights)
        _freeze(self).eval()

    def forward(self, x: torch.Tensor, taps: Sequence[int]) -> list[torch.Tensor]:
        """Outputs of ``features[i]`` for each ``i`` in ``taps`` (ascending)."""
        out = []
        for i, layer in enumerate(self.features[: max(taps) + 1]):
            x = layer(x)
            if i in taps:
                out.append(x)
        return out


class AlexNetBN(nn.Module):
    """pysot's ``AlexNet`` (``alexnet-bn.pth`` keys ``layer1..5``) returning layer3, 4 and 5 outputs.

    The SCT loss module is never put in eval mode, so its BatchNorms normalise with the batch
    statistics; ``forward`` does the same (running statistics are updated but never used).
    """

    def __init__(self, weights: str | Path | None = None, seed: int = 0) -> None:
        super().__init__()
        c = (3, 96, 256, 384, 384, 256)
        self.layer1 = nn.Sequential(
            nn.Conv2d(c[0], c[1], 11, stride=2), nn.BatchNorm2d(c[1]), nn.MaxPool2d(3, 2), nn.ReLU()
        )
        self.layer2 = nn.Sequential(nn.Conv2d(c[1], c[2], 5), nn.BatchNorm2d(c[2]), nn.MaxPool2d(3, 2), nn.ReLU())
        self.layer3 = nn.Sequential(nn.Conv2d(c[2], c[3], 3), nn.BatchNorm2d(c[3]), nn.ReLU())
        self.layer4 = nn.Sequential(nn.Conv2d(c[3], c[4], 3), nn.BatchNorm2d(c[4]), nn.ReLU())
        self.layer5 = nn.Sequential(nn.Conv2d(c[4], c[5], 3), nn.BatchNorm2d(c[5]))
        _seeded_init(self, seed)
        if weights is not None:
            load_state_strict(self, read_checkpoint(weights), weights)
        _freeze(self)

    def forward(self, x: torch.Tensor, taps: Sequence[int] = (3, 4, 5)) -> list[torch.Tensor]:
        """Outputs of ``layer<i>`` for ``i`` in ``taps``; needs inputs of at least 87x87."""
        self.train()
        out = []
        for i, layer in enumerate((self.layer1, self.layer2, self.layer3, self.layer4, self.layer5), start=1):
            x = layer(x)
            if i in taps:
                out.append(x)
        return out


class FeatureTaps:
    """A frozen feature network held outside a module tree, built on first use, moved to the input's device."""

    def __init__(self, build: Callable[[], nn.Module]) -> None:
        self._build = build
        self._net: nn.Module | None = None

    def __call__(self, x: torch.Tensor, taps: Sequence[int]) -> list[torch.Tensor]:
        if self._net is None:
            self._net = self._build()
        self._net = self._net.to(device=x.device, dtype=x.dtype)
        return self._net(x, taps)
