"""What an online enhancer does in the crops a tracker actually uses (``track.diagnostics``).

With an enhancer at a deep tracker's ``"crops"`` hook, ``CropDiagnostics`` measures every
template crop (``init``) and search crop (``update``) the network receives, against the
ground-truth box of that frame mapped into the crop (``tae.boxes.CropWindow``):

* ``tag``: target-aware gain, ``noise_amplification``: background high-pass std output / input
  (``tae.models.target_awareness``; any enhancer);
* ``mask_inside`` / ``mask_outside`` / ``mask_contrast``: mean M over the box / the rest of the
  crop (enhancers that record a mask: TAE, HighlightNet's exponent map ``r``);
* ``objectness_iou``: IoU of O > 0.5 with the box (TAE with target-aware guidance);
* ``prior_iou``: the same pixel IoU for the tracker's own box in the crop (the init box in the
  template, the previous box in the search crop) against the ground truth: the score a box
  prior that knows the previous box would get, the yardstick for ``objectness_iou``.

Crops without the target (no ground-truth box in the frame, or a box that misses the crop
after the tracker lost it) give NaN. The runner (``tae.trackers.runner``) records each
sequence's per-crop values in its timing file and ``sequence_means`` in ``summary.json``;
``tae.reporting.crops`` makes the study figures of them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from tae.boxes import CropWindow
from tae.trackers.diagnostic_names import KINDS, MEASURES, CropKind
from tae.models.objectness import box_mask
from tae.models.target_awareness import mask_iou, region_measures



@torch.no_grad()
def crop_measures(crop: torch.Tensor, enhanced: torch.Tensor, target: np.ndarray,
                  maps: Mapping[str, torch.Tensor] | None = None, reference: np.ndarray | None = None) -> dict[str, float]:
    """The ``MEASURES`` of one crop: ``crop`` and ``enhanced`` float ``(1, 3, H, W)`` 0–255 (what the
    hook sees and returns), ``target`` the ground-truth box in crop pixels, ``maps`` the enhancer's
    recorded maps, ``reference`` the tracker's own box in crop pixels. All NaN where the box
    covers no pixel centre of the crop."""
    values = dict.fromkeys(MEASURES, math.nan)
    if not np.isfinite(target).all() or target[2] <= 0 or target[3] <= 0:
        return values
    maps = maps or {}
    x = crop.detach().to("cpu", torch.float32) / 255.0
    y = enhanced.detach().to("cpu", torch.float32) / 255.0
    h, w = x.shape[-2:]
    inside = box_mask(torch.as_tensor(np.asarray(target, dtype=np.float32))[None], h, w)
    if not bool(inside.any()):
        return values
    mask, objectness = (maps[k].detach().to("cpu", torch.float32) if k in maps else None for k in ("mask", "objectness"))
    for name, value in region_measures(x, y, inside, mask, objectness).items():
        values[name] = float(value)
    if reference is not None and np.isfinite(reference).all():
        prior = box_mask(torch.as_tensor(np.asarray(reference, dtype=np.float32))[None], h, w)
        values["prior_iou"] = float(mask_iou(prior.float(), inside))
    return values


class CropDiagnostics:
    """Per-crop ``MEASURES`` of one sequence. Before each frame the runner sets ``target`` (the
    frame's ground-truth box, frame pixels) and ``frame``; the tracker's crop hook calls ``measure``.
    ``every`` > 1 measures the search crops of every ``every``-th frame only (the template always)."""

    def __init__(self, every: int = 1) -> None:
        if int(every) < 1:
            raise ValueError(f"crop diagnostics: every must be >= 1, got {every!r}")
        self.every = int(every)
        self.target: np.ndarray = np.full(4, np.nan)
        self.frame = 0
        self.records: dict[str, dict[str, list[float]]] = {k: {"frame": [], **{m: [] for m in MEASURES}} for k in KINDS}

    def begin_frame(self, frame: int, target: np.ndarray) -> None:
        self.frame, self.target = int(frame), np.asarray(target, dtype=np.float64).reshape(4)

    def measure(self, kind: CropKind, crop: torch.Tensor, enhanced: torch.Tensor, maps: Mapping[str, torch.Tensor] | None,
                window: CropWindow | None, reference: np.ndarray | None) -> None:
        """Record one crop; a crop without its ``window`` cannot be placed and is refused."""
        if window is None:
            raise ValueError("crop diagnostics need the crop's CropWindow (the tracker passes it to network_crop)")
        if kind == "search" and self.frame % self.every:
            return
        values = crop_measures(crop, enhanced, window.to_crop(self.target), maps, reference)
        record = self.records[kind]
        record["frame"].append(self.frame)
        for name in MEASURES:
            record[name].append(values[name])

    def to_dict(self) -> dict[str, dict[str, list[Any]]]:
        """Per kind, the frame index and every measure per crop (JSON: NaN as null)."""
        return {kind: {name: [None if isinstance(v, float) and not math.isfinite(v) else v for v in values]
                       for name, values in record.items()}
                for kind, record in self.records.items()}


def sequence_means(record: Mapping[str, Mapping[str, list[Any]]]) -> dict[str, dict[str, float | int | None]]:
    """Per kind of a ``CropDiagnostics.to_dict`` record: ``crops`` and each measure's mean over the
    crops that have it (None where none has)."""
    out: dict[str, dict[str, float | int | None]] = {}
    for kind, values in record.items():
        block: dict[str, float | int | None] = {"crops": len(values.get("frame", []))}
        for name in MEASURES:
            finite = [float(v) for v in values.get(name, []) if v is not None and math.isfinite(float(v))]
            block[name] = float(np.mean(finite)) if finite else None
        out[kind] = block
    return out
