"""ONNX export of an enhancer (TAE and any other ``Enhancer``) and an onnxruntime parity check.

The graph is traced for one input size (H, W): ``forward``'s pad-to-multiple amounts and the
GPP's 64x64 area-pooling bins are constants of that size (ONNX has no adaptive pooling for
sizes that are not multiples of 64, so the GPP pools by two averaging matrices while
exporting). Export once per crop size (a tracker's 287/288 crop, a 1920x1080 frame).
``dynamic=True`` leaves the batch axis symbolic.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from tae.atomic import replacing
from tae.enhancers.base import Enhancer


def export_onnx(
    enhancer: Enhancer, path: str | Path, height: int = 288, width: int = 288, dynamic: bool = False, opset: int = 17
) -> Path:
    """Write ``enhancer`` (eval mode, fp32, CPU) to ``path`` with input ``low`` → output ``enhanced``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    enhancer = enhancer.eval().float().cpu()
    example = torch.rand(1, 3, height, width, generator=torch.Generator().manual_seed(0))  # leaves the global RNG alone
    axes = {"low": {0: "batch"}, "enhanced": {0: "batch"}}
    with torch.no_grad(), replacing(path) as tmp:  # a per-process temp name: workers may export the same file
        torch.onnx.export(
            enhancer, (example,), str(tmp), input_names=["low"], output_names=["enhanced"],
            dynamic_axes=axes if dynamic else None, opset_version=opset, dynamo=False,
        )
    return path


def onnx_max_error(enhancer: Enhancer, path: str | Path, x: torch.Tensor) -> float:
    """Largest absolute difference between onnxruntime on ``path`` and PyTorch on ``x``."""
    import onnxruntime as ort

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    (got,) = session.run(["enhanced"], {"low": x.numpy().astype(np.float32)})
    with torch.no_grad():
        want = enhancer.eval()(x).numpy()
    return float(np.abs(got - want).max())
