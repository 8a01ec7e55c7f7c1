"""The crop kinds and measures of ``tae.trackers.diagnostics``, without its torch import, so the
report stages that read the recorded figures start without torch."""

from __future__ import annotations

from typing import Literal

CropKind = Literal["template", "search"]
KINDS: tuple[CropKind, ...] = ("template", "search")
MEASURES = ("tag", "noise_amplification", "objectness_iou", "prior_iou", "mask_inside", "mask_outside",
            "mask_contrast")
