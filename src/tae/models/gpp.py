"""The Global Parameter Predictor: per-channel softmax weights over the three curves."""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

N_CURVES = 3


def adaptive_pool_matrix(size: int, out: int, like: torch.Tensor) -> torch.Tensor:
    """``(out, size)`` averaging matrix with PyTorch's adaptive-pooling bins [floor(i s/o), ceil((i+1) s/o))."""
    rows = np.zeros((out, size), dtype=np.float32)  # built in numpy: one constant in a traced graph
    for i in range(out):
        start, end = (i * size) // out, -((-(i + 1) * size) // out)
        rows[i, start:end] = 1.0 / (end - start)
    return torch.from_numpy(rows).to(dtype=like.dtype, device=like.device)


def adaptive_pool_matmul(x: torch.Tensor, out: int) -> torch.Tensor:
    """``adaptive_avg_pool2d(x, out)`` written as two matrix products (exportable to ONNX)."""
    # int(): the bins are constants of the traced size (symbolic shape arithmetic mis-rounds them)
    ph = adaptive_pool_matrix(int(x.shape[-2]), out, x)
    pw = adaptive_pool_matrix(int(x.shape[-1]), out, x)
    return ph @ x @ pw.T


class GlobalParameterPredictor(nn.Module):
    """Image ``(B, 3, H, W)`` → fusion weights ``(B, 3 channels, 3 curves)``, softmax over curves.

    The input is area-pooled to ``input_size``² first, so the cost and the statistics do not
    depend on the resolution; then three stride-2 3x3 convs with ReLU, global average pooling and
    a linear layer to 9 logits (14,633 parameters). ``bias_init`` optionally sets the curve
    logits' initial bias (e.g. ``[2, 0, 0]`` favours gamma); PyTorch's default init otherwise.
    ``temperature`` divides the logits before the softmax: above 1 it slows the softmax's
    saturation (its gradient on w_k is proportional to w_k, so a weight driven to 0 never recovers).
    ``max_weight`` (in (1/3, 1)) bounds the logits smoothly, ``s·tanh(z / s)``, with ``s`` such that
    one logit at ``+s`` and the others at ``-s`` give that curve exactly ``max_weight``: no curve
    can take the whole fusion, so none is driven to 0 (``None``: unbounded).
    """

    def __init__(
        self, input_size: int = 64, width: int = 32, bias_init: list[float] | None = None, temperature: float = 1.0,
        max_weight: float | None = None,
    ) -> None:
        super().__init__()
        if temperature <= 0:
            raise ValueError(f"gpp temperature must be > 0, got {temperature}")
        if max_weight is not None and not 1.0 / N_CURVES < max_weight < 1.0:
            raise ValueError(f"gpp max_weight must lie in (1/{N_CURVES}, 1), got {max_weight}")
        self.input_size, self.temperature = input_size, float(temperature)
        # w_max = e^s / (e^s + (K-1) e^-s)  =>  s = log((K-1) w_max / (1 - w_max)) / 2
        self.logit_bound = (
            None if max_weight is None else 0.5 * math.log((N_CURVES - 1) * max_weight / (1.0 - max_weight))
        )
        self.features = nn.Sequential(
            nn.Conv2d(3, width // 2, 3, 2, 1),
            nn.ReLU(inplace=True),
            nn.Conv2d(width // 2, width, 3, 2, 1),
            nn.ReLU(inplace=True),
            nn.Conv2d(width, width, 3, 2, 1),
            nn.ReLU(inplace=True),
        )
        self.head = nn.Linear(width, 3 * N_CURVES)
        if bias_init is not None:
            if len(bias_init) != N_CURVES:
                raise ValueError(f"gpp bias_init needs {N_CURVES} values (gamma, log, sigmoid), got {bias_init}")
            with torch.no_grad():
                self.head.bias.copy_(torch.tensor(list(bias_init) * 3, dtype=torch.float32))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if torch.onnx.is_in_onnx_export():
            # ONNX has no adaptive pooling for sizes that are not multiples of the output size
            pooled = adaptive_pool_matmul(x, self.input_size)
        else:
            pooled = F.adaptive_avg_pool2d(x, self.input_size)
        h = self.features(pooled).mean(dim=(2, 3))
        logits = self.head(h).view(-1, 3, N_CURVES) / self.temperature
        if self.logit_bound is not None:
            logits = self.logit_bound * torch.tanh(logits / self.logit_bound)
        return torch.softmax(logits, dim=-1)
