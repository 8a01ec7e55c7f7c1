"""The data model: a tracking ``Sequence`` and a ``Benchmark`` of sequences with splits."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tae.data.frames import read_frame
from tae.errors import ConfigError, DataFormatError


def _paths(items) -> tuple[Path, ...]:
    # Path(Path) re-parses the string; skipping it matters at 100k+ frames per benchmark.
    return tuple(p if isinstance(p, Path) else Path(p) for p in items)


@dataclass(frozen=True, eq=False)
class Sequence:
    """One tracking sequence.

    ``gt`` is ``(N, 4) float64`` in the ``tae.boxes`` convention, with NaN rows for frames
    without a box. ``frames`` are absolute paths in playback order; frames load lazily as RGB.
    ``extra_frames`` maps a modality to per-frame paths aligned with ``frames``: ``high`` (the
    paired normal-light frame), ``low2`` (a second independent low-light shot of the same frame)
    and ``light`` (the light-distribution map), where a benchmark provides them (NightSynth).
    """

    name: str
    frames: tuple[Path, ...]
    gt: np.ndarray
    attributes: dict[str, bool] = field(default_factory=dict)
    category: str | None = None
    frame_size: tuple[int, int] | None = None  # (width, height)
    fps: float = 30.0
    extra_frames: dict[str, tuple[Path, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        gt = np.asarray(self.gt, dtype=np.float64).reshape(-1, 4)
        if len(gt) != len(self.frames):
            raise ValueError(f"sequence {self.name}: {len(self.frames)} frames but {len(gt)} boxes")
        for modality, paths in self.extra_frames.items():
            if len(paths) != len(self.frames):
                raise ValueError(f"sequence {self.name}: {len(self.frames)} frames but {len(paths)} {modality} frames")
        object.__setattr__(self, "gt", gt)
        object.__setattr__(self, "frames", _paths(self.frames))
        object.__setattr__(self, "extra_frames", {k: _paths(v) for k, v in self.extra_frames.items()})

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def init_box(self) -> np.ndarray:
        """The first-frame box, which initialises a tracker under OPE."""
        return self.gt[0]

    def frame(self, index: int) -> np.ndarray:
        """Frame ``index`` as RGB ``uint8 (H, W, 3)``; an error names a frame whose size differs from
        the sequence's ``frame_size`` (the size of its first frame)."""
        return self._checked(self.frames[index], read_frame(self.frames[index]))

    def _checked(self, path: Path, image: np.ndarray) -> np.ndarray:
        if self.frame_size is not None and (image.shape[1], image.shape[0]) != tuple(self.frame_size):
            width, height = self.frame_size
            raise DataFormatError(path, f"frame of sequence {self.name!r} is {image.shape[1]}x{image.shape[0]}, "
                                  f"expected {width}x{height} like the sequence's first frame")
        return image

    def extra_frame(self, modality: str, index: int) -> np.ndarray:
        """Frame ``index`` of an extra modality (``high``, ``low2``, ``light``) as RGB uint8."""
        if modality not in self.extra_frames:
            have = ", ".join(sorted(self.extra_frames)) or "none"
            raise KeyError(f"sequence {self.name} has no {modality!r} frames (has: {have})")
        return read_frame(self.extra_frames[modality][index])

    def rendering(self, modality: str | None) -> Sequence:
        """This sequence with its ``modality`` frames (e.g. NightSynth's daylight ``high``) as its frames,
        the boxes unchanged (the renderings are pixel-aligned); ``None``: the sequence itself."""
        if modality is None:
            return self
        if modality not in self.extra_frames:
            have = ", ".join(sorted(self.extra_frames)) or "none"
            raise ConfigError(f"sequence {self.name} has no {modality!r} frames (it has: {have}); only NightSynth "
                              "renders its scenes more than once (high: by day, low2: a second night exposure)")
        return replace(self, frames=self.extra_frames[modality], extra_frames={})

    def iter_frames(self) -> Iterator[np.ndarray]:
        """Frames in order, each decoded when reached."""
        for path in self.frames:
            yield self._checked(path, read_frame(path))

    @property
    def attribute_names(self) -> list[str]:
        """Names of the attributes this sequence has."""
        return [name for name, present in self.attributes.items() if present]


@dataclass(eq=False)
class Benchmark:
    """A named set of sequences under one root, with named splits (e.g. ``train``/``test``)."""

    name: str
    root: Path
    sequences: dict[str, Sequence]
    splits: dict[str, list[str]] = field(default_factory=dict)
    attribute_names: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.sequences)

    def __iter__(self) -> Iterator[Sequence]:
        return iter(self.sequences.values())

    def __getitem__(self, name: str) -> Sequence:
        return self.sequences[name]

    def split(self, name: str | None) -> list[Sequence]:
        """Sequences of split ``name`` (all sequences when ``name`` is None or ``"all"``)."""
        if name in (None, "all"):
            return list(self.sequences.values())
        if name not in self.splits:
            known = ", ".join(sorted(self.splits)) or "none"
            raise ConfigError(f"benchmark {self.name} has no split {name!r} (splits: {known})")
        return [self.sequences[s] for s in self.splits[name]]
