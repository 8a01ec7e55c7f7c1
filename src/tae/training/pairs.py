"""Template/search training pairs as the pysot-family trackers (LPAT, SiamAPN++, PRL-Track) make them.

Ported from vision4robotics/LPAT ``pysot/datasets/dataset.py`` and ``augmentation.py`` and
pysot's ``training_dataset/*/par_crop.py``:

* ``crop_like_siamfc``: the 511² "crop511" of a frame around its target (context 0.5, the
  exemplar side ``s_z`` mapped to 127 px, padded with the frame's channel mean), which pysot writes
  to disk before training; here it is made on the fly from the frame;
* ``centred_box``: the target's box in that crop (``TrkDataset._get_bbox``: centred at
  ``(W // 2, H // 2)``, scaled by ``127 / s_z``);
* ``augment``: ``Augmentation.__call__``: shift and scale of the crop window (``shift`` pixels,
  ``1 ± scale``), the crop (``size``², zero padding), PCA colour jitter (no clipping), a random
  line-blur kernel, optional flip and grey, drawn in the official order;
* ``PairDataset``: per sample, a video; with probability ``neg`` a negative pair (the template
  from that video, the search from any video), else a positive pair (template frame uniform,
  search frame within ``frame_range`` of it); both crops augmented (template 127 px: shift 4,
  scale 0.05; search 287 px: shift 64, scale 0.18, blur 0.2), then the method's label maps of the
  search crop's box.

Frames are BGR here (``cv2.imread`` order, what the networks eat and the colour jitter assumes);
crops are float32 ``(3, S, S)`` BGR 0–255 (off-range after the colour jitter, as the official
ones are). Boxes are ``x1, y1, x2, y2`` with ``x2 = x + w`` in frame pixels (pysot's ``gen_json``
layout). Randomness: one ``numpy.random.RandomState`` per sample, seeded from (seed, epoch,
index), drawing what the official global ``np.random`` draws in the same order, so a sample
depends only on those three numbers (exact resume, any worker count).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
from torch.utils.data import Dataset

from tae.boxes import valid_mask
from tae.data import Sequence as TrackSequence
from tae.training.data import FrameCache

# PCA colour directions of pysot's `Augmentation.rgbVar` (from SiamFC's training set)
RGB_VAR = np.array([[-0.55919361, 0.98062831, -0.41940627],
                    [1.72091413, 0.19879334, -1.82968581],
                    [4.64467907, 4.73710203, 4.88324118]], dtype=np.float32)


@dataclass(frozen=True)
class AugmentConfig:
    """One crop's augmentation (``DATASET.TEMPLATE`` / ``DATASET.SEARCH`` of the yaml)."""

    shift: float = 0.0
    scale: float = 0.0
    blur: float = 0.0
    flip: float = 0.0
    color: float = 1.0


@dataclass(frozen=True)
class PairConfig:
    """Sizes, sampling and augmentation of the pairs (the LPAT yaml's values by default)."""

    exemplar_size: int = 127
    search_size: int = 287
    crop_size: int = 511
    context_amount: float = 0.5
    frame_range: int = 50  # DATASET.GOT.FRAME_RANGE
    neg: float = 0.05
    gray: float = 0.0
    template: AugmentConfig = field(default_factory=lambda: AugmentConfig(shift=4, scale=0.05, color=1.0))
    search: AugmentConfig = field(default_factory=lambda: AugmentConfig(shift=64, scale=0.18, blur=0.2, color=1.0))

    def __post_init__(self) -> None:
        for name in ("template", "search"):
            value = getattr(self, name)
            if isinstance(value, dict):
                object.__setattr__(self, name, AugmentConfig(**value))
        if not 0.0 <= self.neg <= 1.0 or not 0.0 <= self.gray <= 1.0:
            raise ValueError(f"neg and gray are probabilities, got {self.neg}, {self.gray}")
        if self.frame_range < 0:
            raise ValueError(f"frame_range must be >= 0, got {self.frame_range}")


def _crop_hwc(image: np.ndarray, box: Sequence[float], out_sz: int, padding: Any) -> np.ndarray:
    """pysot's ``crop_hwc`` / ``_crop_roi``: the window ``box`` mapped onto ``out_sz``² pixels."""
    a = (out_sz - 1) / (box[2] - box[0])
    b = (out_sz - 1) / (box[3] - box[1])
    mapping = np.array([[a, 0, -a * box[0]], [0, b, -b * box[1]]], dtype=np.float64)
    return cv2.warpAffine(image, mapping, (out_sz, out_sz), borderMode=cv2.BORDER_CONSTANT, borderValue=padding)


def _context_side(w: float, h: float, context_amount: float) -> float:
    return float(np.sqrt((w + context_amount * (w + h)) * (h + context_amount * (w + h))))


def crop_like_siamfc(image: np.ndarray, box: np.ndarray, context_amount: float = 0.5, exemplar_size: int = 127,
                     instance_size: int = 511) -> np.ndarray:
    """The ``instance_size``² crop pysot's ``par_crop.py`` stores for a frame and its target box."""
    cx, cy = (box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0
    s_z = _context_side(box[2] - box[0], box[3] - box[1], context_amount)
    s_x = s_z + 2 * ((instance_size - exemplar_size) / 2) / (exemplar_size / s_z)
    padding = tuple(float(v) for v in np.mean(image, axis=(0, 1)))
    return _crop_hwc(image, [cx - s_x / 2, cy - s_x / 2, cx + s_x / 2, cy + s_x / 2], instance_size, padding)


def centred_box(box: np.ndarray, image_shape: tuple[int, ...], exemplar_size: int = 127,
                context_amount: float = 0.5) -> np.ndarray:
    """``TrkDataset._get_bbox``: the target of a crop511, centred and at exemplar scale."""
    imh, imw = image_shape[:2]
    w, h = box[2] - box[0], box[3] - box[1]
    scale = exemplar_size / _context_side(w, h, context_amount)
    w, h = w * scale, h * scale
    cx, cy = imw // 2, imh // 2
    return np.array([cx - w * 0.5, cy - h * 0.5, cx + w * 0.5, cy + h * 0.5])


def _uniform(rng: np.random.RandomState) -> float:
    return rng.random_sample() * 2 - 1.0


def augment(image: np.ndarray, box: np.ndarray, size: int, aug: AugmentConfig, rng: np.random.RandomState,
            gray: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``Augmentation.__call__`` on a crop511 ``image`` (BGR) and its target ``box``; returns the
    ``size``² crop (float64 after colour jitter, else uint8) and the box in it."""
    shape = image.shape
    # (H // 2, W // 2) as (x, y), as the official code has it (the crops are square)
    half = (size - 1) * 0.5
    crop = [shape[0] // 2 - half, shape[1] // 2 - half, shape[0] // 2 + half, shape[1] // 2 + half]
    if gray:
        image = cv2.cvtColor(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR)
    im_h, im_w = shape[:2]
    cx, cy, cw, ch = (crop[0] + crop[2]) * 0.5, (crop[1] + crop[3]) * 0.5, crop[2] - crop[0], crop[3] - crop[1]
    scale_x = scale_y = 1.0
    if aug.scale:
        scale_x = min(1.0 + _uniform(rng) * aug.scale, float(im_w) / cw)
        scale_y = min(1.0 + _uniform(rng) * aug.scale, float(im_h) / ch)
        cw, ch = cw * scale_x, ch * scale_y
    crop = [cx - cw * 0.5, cy - ch * 0.5, cx + cw * 0.5, cy + ch * 0.5]
    if aug.shift:
        sx, sy = _uniform(rng) * aug.shift, _uniform(rng) * aug.shift
        sx = max(-crop[0], min(im_w - 1 - crop[2], sx))
        sy = max(-crop[1], min(im_h - 1 - crop[3], sy))
        crop = [crop[0] + sx, crop[1] + sy, crop[2] + sx, crop[3] + sy]
    box = np.array([box[0] - crop[0], box[1] - crop[1], box[2] - crop[0], box[3] - crop[1]])
    if aug.scale:
        box = box / np.array([scale_x, scale_y, scale_x, scale_y])
    out = _crop_hwc(image, crop, size, (0, 0, 0))
    if aug.color > rng.random_sample():
        offset = np.dot(RGB_VAR, rng.randn(3, 1))[::-1].reshape(3)
        out = out - offset
    if aug.blur > rng.random_sample():
        k = int(rng.choice(np.arange(5, 46, 2)))
        kernel = np.zeros((k, k))
        c = int(k / 2)
        wx = rng.random_sample()
        kernel[:, c] += 1.0 / k * wx
        kernel[c, :] += 1.0 / k * (1 - wx)
        out = cv2.filter2D(out, -1, kernel)
    if aug.flip and aug.flip > rng.random_sample():
        out = cv2.flip(out, 1)
        width = out.shape[1]
        box = np.array([width - 1 - box[2], box[1], width - 1 - box[0], box[3]])
    return out, box


class Labeller(Protocol):
    """A tracker's training rule: the label maps of a search crop whose target is a box."""

    label_keys: tuple[str, ...]

    def labels(self, box: np.ndarray, rng: np.random.RandomState) -> dict[str, np.ndarray]: ...


@dataclass(frozen=True)
class Track:
    """One annotated object of a video: its frames (paths) and ``x1, y1, x2, y2`` boxes where it is visible."""

    frames: tuple[Path, ...]
    boxes: np.ndarray


def sequence_tracks(sequence: TrackSequence, frames: str = "low") -> list[Track]:
    """The target of ``sequence`` as a ``Track`` over the frames with a box (``w, h > 0``), read
    from the night frames (``low``) or an extra modality such as NightSynth's daylight ``high``."""
    paths = sequence.frames if frames == "low" else sequence.extra_frames.get(frames)
    if paths is None:
        have = ", ".join(["low", *sorted(sequence.extra_frames)])
        raise ValueError(f"sequence {sequence.name} has no {frames!r} frames to train on (it has: {have})")
    ok = valid_mask(sequence.gt, rule="wh_positive")
    gt = sequence.gt[ok]
    boxes = np.column_stack([gt[:, 0], gt[:, 1], gt[:, 0] + gt[:, 2], gt[:, 1] + gt[:, 3]])
    return [Track(tuple(p for p, keep in zip(paths, ok) if keep), boxes)] if len(gt) else []


def sample_rng(seed: int, epoch: int, index: int) -> np.random.RandomState:
    """The legacy generator of one sample (the official draws are ``np.random``'s)."""
    return np.random.RandomState(np.random.SeedSequence([seed, epoch, index]).generate_state(1)[0])


class PairDataset(Dataset):
    """Training pairs over ``videos`` (each a list of ``Track``s), keyed by ``(epoch, index)``.

    Index ``i`` takes video ``i % len(videos)`` (``repeats`` copies of the video list make one
    pass); each item holds ``template`` (3, 127, 127), ``search`` (3, 287, 287), ``bbox`` (the
    search crop's box) and the labeller's maps.
    """

    def __init__(self, videos: Sequence[Sequence[Track]], cfg: PairConfig, labeller: Labeller, seed: int = 0,
                 repeats: int = 1, cache_frames: int = 0) -> None:
        self.videos = [list(v) for v in videos if v]
        if not self.videos:
            raise ValueError("no annotated frames to make training pairs from")
        self.cfg, self.labeller, self.seed, self.repeats = cfg, labeller, int(seed), max(1, int(repeats))
        self.cache = FrameCache(cache_frames)

    def __len__(self) -> int:
        return len(self.videos) * self.repeats

    def _read(self, path: Path) -> np.ndarray:
        return np.ascontiguousarray(self.cache.read(path)[:, :, ::-1])  # RGB -> BGR, as cv2.imread gives

    def _random_target(self, video: list[Track], rng: np.random.RandomState) -> tuple[Path, np.ndarray]:
        track = video[rng.randint(len(video))]
        frame = rng.randint(len(track.frames))
        return track.frames[frame], track.boxes[frame]

    def _positive_pair(self, video: list[Track], rng: np.random.RandomState) -> tuple[tuple, tuple]:
        track = video[rng.randint(len(video))]
        n = len(track.frames)
        template = rng.randint(0, n)
        left, right = max(template - self.cfg.frame_range, 0), min(template + self.cfg.frame_range, n - 1) + 1
        search = int(rng.choice(np.arange(left, right)))
        return (track.frames[template], track.boxes[template]), (track.frames[search], track.boxes[search])

    def _crop(self, path: Path, box: np.ndarray, size: int, aug: AugmentConfig, rng: np.random.RandomState,
              gray: bool) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.cfg
        image = crop_like_siamfc(self._read(path), box, cfg.context_amount, cfg.exemplar_size, cfg.crop_size)
        return augment(image, centred_box(box, image.shape, cfg.exemplar_size, cfg.context_amount), size, aug, rng, gray)

    def __getitem__(self, key: int | tuple[int, int]) -> dict[str, Any]:
        epoch, index = key if isinstance(key, tuple) else (0, key)
        rng = sample_rng(self.seed, int(epoch), int(index))
        cfg = self.cfg
        video = self.videos[int(index) % len(self.videos)]
        gray = bool(cfg.gray and cfg.gray > rng.random_sample())
        neg = bool(cfg.neg and cfg.neg > rng.random_sample())
        if neg:
            template = self._random_target(video, rng)
            search = self._random_target(self.videos[rng.randint(len(self.videos))], rng)
        else:
            template, search = self._positive_pair(video, rng)
        template_crop, _ = self._crop(*template, cfg.exemplar_size, cfg.template, rng, gray)
        search_crop, box = self._crop(*search, cfg.search_size, cfg.search, rng, gray)
        labels = self.labeller.labels(box, rng)
        return {
            "template": np.ascontiguousarray(template_crop.transpose(2, 0, 1), dtype=np.float32),
            "search": np.ascontiguousarray(search_crop.transpose(2, 0, 1), dtype=np.float32),
            "bbox": box.astype(np.float32),
            **labels,
        }
