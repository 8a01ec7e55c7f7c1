"""Offline enhancement: every frame of a sequence enhanced once and written as lossless PNG.

Layout under ``<enhanced root>`` (``${paths.data}/enhanced/<benchmark>/<enhancer>``):

    <seq>/<frame stem>.png     enhanced frame (RGB uint8, PNG: lossless, so reading it back
                               gives exactly what the online mode feeds the tracker)
    <seq>_inputs.txt           the fingerprint of the source frames (names, byte sizes,
                               modification times) the PNGs were made from
    <seq>_time.txt             per-frame seconds of the enhancer (forward pass and the uint8
                               conversion; no decoding or PNG writing); written last, so its
                               presence, with a fingerprint that matches the current source
                               frames, marks a finished sequence (resume skips it; re-prepared
                               frames are enhanced again)
    enhancer.json              the settings the frames were made with (enhancer config, channel
                               order, batch size), written once the configuration has been
                               checked and a first frame enhanced; a run with other settings
                               refuses to mix frames unless forced (or no sequence is finished)
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tae.data import Sequence, write_frame, write_json_atomic, write_lines_atomic
from tae.errors import DataFormatError
from tae.jobs import inputs_fingerprint

if TYPE_CHECKING:  # torch loads where frames are enhanced, not where enhanced frames are read
    from tae.enhancers.base import Enhancer
    from tae.enhancers.online import ChannelOrder
    from tae.enhancers.runtime import Runtime


MANIFEST = "enhancer.json"


def read_manifest(root: Path) -> dict[str, Any] | None:
    """The settings the frames under ``root`` were made with (``None`` before any run)."""
    path = root / MANIFEST
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None


def check_root(root: Path, settings: dict[str, Any], force: bool) -> None:
    """Refuse to mix frames made with other settings into ``root`` unless ``force`` (a folder whose
    manifest names other settings but that holds no finished sequence is simply taken over)."""
    existing = read_manifest(root)
    finished = sorted(p.name for p in root.glob("*_time.txt")) if root.is_dir() else []
    if existing is not None and existing != settings and not force and finished:
        raise DataFormatError(root / MANIFEST, f"enhanced frames here were made with {existing}, not {settings}; "
                              "rerun with force=true to replace them or set a different label")


def write_manifest(root: Path, settings: dict[str, Any]) -> None:
    """Record the settings of the frames under ``root`` (by :func:`enhance_sequence`, once its
    first batch is written: a run that fails before leaves no manifest to block a corrected rerun)."""
    write_json_atomic(root / MANIFEST, settings)


def enhanced_frame_paths(root: Path, seq: Sequence) -> list[Path]:
    """Where the enhanced frames of ``seq`` live under ``root`` (one PNG per frame, same stems)."""
    return [root / seq.name / f"{Path(f).stem}.png" for f in seq.frames]


def time_file(root: Path, name: str) -> Path:
    """The per-frame timing file of a sequence (its presence marks the sequence finished)."""
    return root / f"{name}_time.txt"


def inputs_file(root: Path, name: str) -> Path:
    """The fingerprint of the source frames a sequence was enhanced from."""
    return root / f"{name}_inputs.txt"


def read_seconds(path: Path, n_frames: int) -> np.ndarray:
    """A per-frame seconds file; a clear error when it is missing or has the wrong length."""
    if not path.is_file():
        raise DataFormatError(path, "timing file missing (the sequence was not finished)")
    values = np.array([float(v) for v in path.read_text(encoding="utf-8").split()], dtype=np.float64)
    if len(values) != n_frames:
        raise DataFormatError(path, f"{len(values)} times but the sequence has {n_frames} frames")
    return values


def is_enhanced(root: Path, seq: Sequence) -> bool:
    """True when ``seq`` was fully enhanced under ``root`` from its current source frames."""
    if not time_file(root, seq.name).is_file() or not all(p.is_file() for p in enhanced_frame_paths(root, seq)):
        return False
    recorded = inputs_file(root, seq.name)
    return recorded.is_file() and recorded.read_text(encoding="utf-8").strip() == _fingerprint(seq, read_manifest(root))


@dataclass(frozen=True)
class EnhanceJob:
    """One sequence to enhance (picklable for worker processes)."""

    sequence: Sequence
    root: Path
    make_enhancer: Callable[[], Enhancer]
    device: str = "cpu"
    channel_order: ChannelOrder = "rgb"
    batch_size: int = 1
    settings: Mapping[str, Any] | None = None  # recorded in the manifest once a first batch is written
    runtime: Runtime = "torch"  # what runs the forward pass (``tae.enhancers.runtime``)
    onnx_cache: Path | None = None  # where ``onnxruntime`` / ``auto`` keep their graphs
    tune_threads: bool = False  # each frame size may run on 1 thread where faster (``EnhancerRuntime``)


def _fingerprint(seq: Sequence, settings: Mapping[str, Any] | None) -> str:
    return inputs_fingerprint(seq.frames, settings=settings)


def enhance_sequence(job: EnhanceJob) -> int:
    """Enhance and write every frame of ``job.sequence``; returns the frame count."""
    from tae.enhancers.online import OnlineEnhancer

    seq = job.sequence
    inputs = _fingerprint(seq, job.settings)  # before reading: frames changed during the run make it stale
    time_file(job.root, seq.name).unlink(missing_ok=True)  # unfinished until the new frames are all written
    online = OnlineEnhancer(job.make_enhancer(), job.device, job.channel_order, job.batch_size, job.runtime,
                            job.onnx_cache, job.tune_threads)
    paths = enhanced_frame_paths(job.root, seq)
    paths[0].parent.mkdir(parents=True, exist_ok=True)
    seconds: list[float] = []
    for start in range(0, len(seq), job.batch_size):
        batch = [seq.frame(i) for i in range(start, min(start + job.batch_size, len(seq)))]
        tic = time.perf_counter()
        enhanced = online.enhance_images(batch)
        per_frame = (time.perf_counter() - tic) / len(batch)
        for offset, image in enumerate(enhanced):
            write_frame(paths[start + offset], image)
            seconds.append(per_frame)
        if start == 0 and job.settings is not None and read_manifest(job.root) != job.settings:
            write_manifest(job.root, dict(job.settings))  # these settings demonstrably enhance a frame
    write_lines_atomic(inputs_file(job.root, seq.name), [inputs])
    write_lines_atomic(time_file(job.root, seq.name), [f"{s:.9f}" for s in seconds])
    return len(seq)


def enhanced_sequence(root: Path, seq: Sequence) -> Sequence:
    """``seq`` with its frames replaced by the enhanced PNGs (errors if not enhanced yet)."""
    if not is_enhanced(root, seq):
        raise DataFormatError(root / seq.name, "enhanced frames missing or unfinished; run `tae enhance` first")
    return Sequence(seq.name, tuple(enhanced_frame_paths(root, seq)), seq.gt, seq.attributes, seq.category,
                    seq.frame_size, seq.fps)

