"""Training samples from a paired image folder in the LOL layout (``<root>/low/``, ``<root>/high/``).

Every modality an enhancer's ``training_inputs`` ask for is a sub-folder of ``root`` named after
it (``low`` always; ``high`` for the paired methods, ``low2`` for PairLIE's second shot,
``light`` for LDEnhancer), with one image per scene, matched across folders by file stem
(``low/12.png`` ↔ ``high/12.png``; extensions may differ). A stem present in one folder but not in
another, two files with the same stem, or a missing folder is a ``DataFormatError`` naming it.
Samples are cut with ``CropConfig`` (``random_crop`` or ``full_frame``; all modalities share the
geometry and the horizontal flip) and keyed by ``(epoch, index)`` like ``CropDataset``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from tae.data import list_frames
from tae.errors import DataFormatError
from tae.training.data import CropConfig, FrameCache, SampleDataModule, crop_geometry, split_train_val, to_tensor, warp_frame

FOLDER_MODALITIES = ("low", "high", "low2", "light")


def paired_files(root: str | Path, modalities: Sequence[str]) -> list[dict[str, Path]]:
    """``[{modality: path}]`` per scene, sorted by stem, after checking every folder matches."""
    root = Path(root)
    if not root.is_dir():
        raise DataFormatError(root, "paired dataset folder does not exist (expected <root>/low/, <root>/high/, ...)")
    unsupported = [m for m in modalities if m not in FOLDER_MODALITIES]
    if unsupported:
        raise DataFormatError(root, f"a paired folder cannot provide {unsupported} (only {', '.join(FOLDER_MODALITIES)})")
    by_stem: dict[str, dict[str, Path]] = {}
    for modality in modalities:
        folder = root / modality
        if not folder.is_dir():
            raise DataFormatError(folder, f"missing folder: the training inputs need {modality!r} images in {folder}")
        for path in list_frames(folder):
            scene = by_stem.setdefault(path.stem, {})
            if modality in scene:
                raise DataFormatError(path, f"two files with the stem {path.stem!r} ({scene[modality].name}, {path.name})")
            scene[modality] = path
    for stem, scene in sorted(by_stem.items()):
        lacking = [m for m in modalities if m not in scene]
        if lacking:
            have = next(iter(scene.values()))
            raise DataFormatError(have, f"unmatched: no {stem!r} image in " + ", ".join(str(root / m) for m in lacking))
    return [by_stem[stem] for stem in sorted(by_stem)]


class PairedFolderDataset(Dataset):
    """Crops of the matched images of a paired folder (see the module docstring)."""

    def __init__(
        self, scenes: Sequence[dict[str, Path]], crop: CropConfig, seed: int = 0, cache_frames: int = 0
    ) -> None:
        if crop.sample_mode == "search_crop":
            raise ValueError("a paired folder has no boxes: use sample_mode random_crop or full_frame")
        self.scenes, self.crop, self.seed = list(scenes), crop, int(seed)
        self.cache = FrameCache(cache_frames)

    def __len__(self) -> int:
        return len(self.scenes)

    def __getitem__(self, key: int | tuple[int, int]) -> dict[str, torch.Tensor]:
        epoch, index = key if isinstance(key, tuple) else (0, key)
        rng = np.random.default_rng([self.seed, int(epoch), int(index)])
        images = {m: self.cache.read(p) for m, p in self.scenes[index].items()}
        h, w = images["low"].shape[:2]
        for modality, rgb in images.items():
            if rgb.shape[:2] != (h, w):
                raise DataFormatError(self.scenes[index][modality], f"size {rgb.shape[1]}x{rgb.shape[0]} differs from the low image's {w}x{h}")
        matrix, _ = crop_geometry(None, (w, h), self.crop, rng, fallback_side=min(w, h))
        sample = {m: to_tensor(warp_frame(rgb, matrix, self.crop.crop_size)) for m, rgb in images.items()}
        sample["box"] = torch.full((4,), float("nan"))
        return sample


class PairedFolderDataModule(SampleDataModule):
    """Train/val loaders over a paired folder; ``val_fraction`` of the scenes are held out."""

    def __init__(
        self,
        root: str | Path,
        modalities: Sequence[str] = ("low", "high"),
        crop: CropConfig | dict | None = None,
        batch_size: int = 16,
        num_workers: int = 0,
        val_fraction: float = 0.1,
        samples_per_epoch: int | None = None,
        cache_frames: int = 0,
        seed: int = 0,
    ) -> None:
        if "box" in modalities:
            raise DataFormatError(root, "the training inputs need target boxes ('box'), which a paired folder lacks; train on a benchmark")
        self.crop = crop if isinstance(crop, CropConfig) else CropConfig(**{"sample_mode": "random_crop", **(crop or {})})
        train, val = split_train_val(paired_files(root, modalities), val_fraction, seed)
        kw = {"crop": self.crop, "seed": seed, "cache_frames": cache_frames}
        super().__init__(
            PairedFolderDataset(train, **kw), PairedFolderDataset(val, **kw) if val else None,
            batch_size, num_workers, samples_per_epoch, seed,
        )
