"""NightSynth presets, the DarkSOT category table and the 12 DarkSOT attribute names."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from tae.data.darksot_spec import DARKSOT_ATTRIBUTES, DARKSOT_CLASSES
from tae.data.generated import apply_overrides

ATTRIBUTE_NAMES = DARKSOT_ATTRIBUTES
CATEGORIES = DARKSOT_CLASSES


@dataclass(frozen=True)
class Preset:
    """Everything that sizes a generated benchmark; any field can be overridden by keyword."""

    n_train: int
    n_test: int
    min_length: int  # frames per sequence, drawn uniformly in [min_length, max_length]
    max_length: int
    width: int
    height: int
    texture_size: int  # side of the static world texture, in texels
    # Night frames without camera processing: None stores them as lossless PNG, else as JPEG at this
    # quality. With camera processing they are the camera's own JPEG files (its quality, 35-70).
    jpeg_quality: int | None = None
    train_min_length: int | None = None  # the train split's lengths (None: as the test split's)
    train_max_length: int | None = None
    darksot_proportions: bool = False  # class counts follow DarkSOT's (else: every class in both splits)
    camera_processing: bool = True  # in-camera noise reduction, sharpening and compression of the night frames
    # Per-sequence probabilities of the scripted events that drive the attributes.
    p_zoom: float = 0.65  # zoom/altitude ramp (SV)
    p_turn: float = 0.45  # target turns at a junction (ARC, AV)
    p_rotate: float = 0.55  # abrupt camera yaw (CR)
    p_fast: float = 0.3  # fast camera motion bursts (TFD)
    p_overpass: float = 0.15  # an overpass across the route (FOC)
    p_trees: float = 0.35  # tree canopy over the route (POC)
    p_lag: float = 0.3  # camera stops following; the target leaves the view (OV)
    p_same_class: float = 0.5  # same-class distractors next to the target (SOB)
    p_crowd: float = 0.15  # a crowd of objects around the target (BC)
    p_light_change: float = 0.2  # street lights dim or brighten (IV)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def lengths(self, split: str) -> tuple[int, int]:
        """The smallest and largest sequence length of ``split``."""
        if split == "train":
            return self.train_min_length or self.min_length, self.train_max_length or self.max_length
        return self.min_length, self.max_length


PRESETS: dict[str, Preset] = {
    # Unit tests: seconds.
    "tiny": Preset(n_train=2, n_test=2, min_length=20, max_length=20, width=256, height=144, texture_size=768),
    # The embedded pipeline (see docs/reference/nightsynth.md): 9 test sequences of 216-270 frames
    # (UAVDark135's shortest is 216), 18 train sequences of 50-90, at 480x270.
    "default": Preset(n_train=18, n_test=9, min_length=216, max_length=270, train_min_length=50, train_max_length=90,
                      width=480, height=270, texture_size=1280),
    # DarkSOT's size and class mix (192/76) at 1280x720, with longer sequences and JPEG frames.
    "large": Preset(
        n_train=192,
        n_test=76,
        min_length=216,  # UAVDark135: 216-4,571 frames, median 806, mean 929
        max_length=1600,
        width=1280,
        height=720,
        texture_size=2560,
        jpeg_quality=95,  # applies with camera_processing=false
        darksot_proportions=True,
    ),
}


def resolve_preset(name: str, **overrides: Any) -> Preset:
    """The named preset with ``overrides`` applied; unknown names or keys raise ``ValueError``."""
    preset = apply_overrides(PRESETS, name, "NightSynth", **overrides)
    for split in ("train", "test"):
        low, high = preset.lengths(split)
        if low < 2 or high < low:
            raise ValueError(f"need 2 <= min_length <= max_length ({split} split), got {low}, {high}")
    if preset.n_train < 0 or preset.n_test < 1:
        raise ValueError("need n_train >= 0 and n_test >= 1")
    return preset
