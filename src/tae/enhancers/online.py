"""Apply an ``Enhancer`` to uint8 images or tracker crops: the one conversion both modes share.

The ``enhance`` stage (offline: every test frame once, written as lossless PNG) and the ``track``
stage's online mode (each frame or crop enhanced live) both go through ``OnlineEnhancer``, so
for the same enhancer and frames they produce bit-identical uint8 images.

Quantisation: ``uint8 = round(clamp(y, 0, 1) * 255)`` with ``torch.round`` (round half to even),
done on the enhancer's device in float32. Input scaling is ``x = uint8 / 255`` in float32.

``channel_order`` is the order the enhancer *sees*: ``"rgb"`` (correct for every method trained
on RGB, the default) or ``"bgr"`` to reproduce integrations that fed OpenCV's BGR crops straight
into an RGB-trained network (the pysot-style test harnesses of ``vision4robotics/SCT`` and
``vision4robotics/SNOT`` read frames with ``cv2.imread`` and pass the BGR crops on unconverted).
``input_order`` of each call says what the caller holds: library frames are RGB, pysot-style
crops are BGR; the helper reorders exactly once in each direction.
"""

from __future__ import annotations

from collections.abc import Sequence as SequenceOf
from pathlib import Path
from typing import Literal

import numpy as np
import torch

from tae.enhancers.base import Enhancer
from tae.enhancers.runtime import EnhancerRuntime, Runtime

ChannelOrder = Literal["rgb", "bgr"]


def _check_order(order: str, what: str) -> None:
    if order not in ("rgb", "bgr"):
        raise ValueError(f"{what} must be 'rgb' or 'bgr', got {order!r}")


def quantise(y: torch.Tensor) -> torch.Tensor:
    """``[0, 1]`` float → uint8 with round-half-to-even (the rounding every output goes through)."""
    return torch.round(y.clamp(0.0, 1.0) * 255.0).to(torch.uint8)


class OnlineEnhancer:
    """Callable wrapper running ``enhancer`` on uint8 images (frames) or float 0–255 crops.

    ``device`` is where the network runs (``"cpu"``, ``"cuda"``, ``"cuda:1"``); ``batch_size``
    bounds how many images go through one forward pass in ``enhance_images``. ``runtime``
    (``torch`` | ``onnxruntime`` | ``auto``, with its graphs in ``onnx_cache``) is what runs the
    forward pass (``tae.enhancers.runtime``); the conversions around it are the same for all.
    ``tune_threads`` lets each input size run on 1 thread where that is faster than this
    process's torch thread count (``EnhancerRuntime``).
    """

    def __init__(
        self,
        enhancer: Enhancer,
        device: str = "cpu",
        channel_order: ChannelOrder = "rgb",
        batch_size: int = 1,
        runtime: Runtime = "torch",
        onnx_cache: str | Path | None = None,
        tune_threads: bool = False,
    ) -> None:
        _check_order(channel_order, "channel_order")
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.device = torch.device(device)
        self.enhancer = enhancer.to(self.device).eval()
        self.forward = EnhancerRuntime(self.enhancer, runtime, onnx_cache, str(self.device), tune_threads=tune_threads)
        self.channel_order = channel_order
        self.batch_size = int(batch_size)
        self.name = enhancer.name

    def _sync(self) -> None:
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)

    def _run(self, x: torch.Tensor, input_order: ChannelOrder) -> torch.Tensor:
        """``x``: float (B,3,H,W) in [0,1] in ``input_order`` → enhanced, same order, [0,1]."""
        _check_order(input_order, "input_order")
        flip = input_order != self.channel_order
        if flip:
            x = x.flip(1)
        with torch.inference_mode():
            y = self.forward(x)
        return y.flip(1) if flip else y

    def enhance_images(self, images: SequenceOf[np.ndarray], input_order: ChannelOrder = "rgb") -> list[np.ndarray]:
        """Enhance uint8 ``(H, W, 3)`` images in batches of equal-shaped neighbours; uint8 out."""
        out: list[np.ndarray] = []
        start = 0
        while start < len(images):
            shape = images[start].shape
            stop = start + 1
            while stop < len(images) and stop - start < self.batch_size and images[stop].shape == shape:
                stop += 1
            for img in images[start:stop]:
                if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
                    raise ValueError(f"expected uint8 (H, W, 3) images, got {img.dtype} {img.shape}")
            batch = torch.from_numpy(np.stack(images[start:stop])).to(self.device)
            x = batch.permute(0, 3, 1, 2).to(torch.float32) / 255.0
            y = quantise(self._run(x, input_order)).permute(0, 2, 3, 1).cpu().numpy()
            out.extend(np.ascontiguousarray(im) for im in y)
            start = stop
        return out

    def __call__(self, image: np.ndarray, input_order: ChannelOrder = "rgb") -> np.ndarray:
        """Enhance one uint8 image (the whole-frame hook of a tracker)."""
        return self.enhance_images([image], input_order)[0]

    def enhance_crops(self, crops: torch.Tensor, input_order: ChannelOrder = "bgr",
                      maps: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
        """Enhance tracker crops: float ``(B, 3, H, W)`` in 0–255, as pysot's ``get_subwindow`` makes.

        Returns float 0–255 on the crops' device, *not* quantised: the SCT integration divides by
        255, enhances and multiplies by 255 inside the tracker, and the network eats the floats.
        ``maps`` (a dict) receives the enhancer's ``recorded_maps`` of these crops (``mask`` in the
        channel order the enhancer sees): from the same forward pass under PyTorch; where another
        runtime ran it, from one more PyTorch pass (the output returned stays that runtime's).
        """
        source = crops.device
        x = crops.to(self.device, torch.float32) / 255.0
        if maps is None or not self.enhancer.recorded_maps:
            y = self._run(x, input_order)
        else:
            with self.enhancer.maps_recorded() as recorded:
                y = self._run(x, input_order)
                if not recorded:
                    with torch.inference_mode():
                        self.enhancer(x if input_order == self.channel_order else x.flip(1))
            maps.update(recorded)
        y = (y * 255.0).to(source)
        self._sync()  # so a caller's wall-clock timing includes the device work
        return y


def is_identity(enhancer: Enhancer) -> bool:
    """True for the ``none`` enhancer: the runner then skips enhancement entirely (zero cost)."""
    return getattr(enhancer, "name", None) == "none"
