"""NightSynth: a procedural night-time UAV tracking benchmark written to disk like a real one.

``build_benchmark(root, preset, seed, n_jobs, **overrides)`` generates it under ``root`` (once;
resumable per sequence) and returns the ``Benchmark``. Modules: ``scene`` (the town),
``targets`` (classes, routes, rendering), ``camera`` (UAV ego-motion), ``night`` (low-light and
sensor model, luma statistics), ``attributes`` (ground truth and the 12 DarkSOT attributes),
``render`` (one sequence), ``writer`` (the layout).
"""

from __future__ import annotations

import shutil
from dataclasses import asdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tae.atomic import write_bytes_atomic
from tae.data.frames import write_frame
from tae.data.generated import claim_output, render_missing
from tae.data.index import write_json_atomic
from tae.data.nightsynth.attributes import compute_attributes, ground_truth
from tae.data.darksot_spec import DARKSOT_COUNTS
from tae.data.nightsynth.presets import ATTRIBUTE_NAMES, CATEGORIES, PRESETS, Preset, resolve_preset
from tae.data.nightsynth.render import SequenceRenderer
from tae.data.nightsynth.writer import (
    FRAME_DIRS,
    MANIFEST,
    format_attributes,
    format_boxes,
    frame_name,
    is_complete,
    publish_sequence,
    read_benchmark,
    write_text_atomic,
)
from tae.data.sequence import Benchmark

__all__ = ["ATTRIBUTE_NAMES", "CATEGORIES", "PRESETS", "Preset", "build_benchmark", "plan_sequences", "render_sequence"]

GENERATOR_VERSION = 4


def _largest_remainder(weights: np.ndarray, total: int, floor: int) -> np.ndarray:
    counts = np.full(len(weights), floor if total >= floor * len(weights) else 0)
    share = weights / weights.sum() * (total - counts.sum())
    counts += np.floor(share).astype(int)
    order = np.argsort(-(share - np.floor(share)), kind="stable")
    counts[order[: total - counts.sum()]] += 1
    return counts


def plan_sequences(preset: Preset, seed: int) -> list[dict[str, Any]]:
    """Names, classes, splits and lengths of every sequence (deterministic from ``seed``)."""
    rng = np.random.default_rng([seed, 7_777_777])
    plan: list[dict[str, Any]] = []
    numbers = dict.fromkeys(CATEGORIES, 0)
    for split, total, column in (("train", preset.n_train, 0), ("test", preset.n_test, 1)):
        weights = np.array([DARKSOT_COUNTS[c][column] for c in CATEGORIES], float)
        if preset.darksot_proportions or total >= len(CATEGORIES):
            counts = _largest_remainder(weights, total, 0 if preset.darksot_proportions else 1)
            classes = [c for c, k in zip(CATEGORIES, counts) for _ in range(k)]
        else:
            classes = list(rng.choice(CATEGORIES, size=total, replace=False, p=weights / weights.sum()))
        for category in classes:
            numbers[category] += 1
            name = f"{category.lower().replace('-', '_')}_{numbers[category]:04d}"
            low, high = preset.lengths(split)
            length = int(rng.integers(low, high + 1))
            plan.append({"name": name, "category": str(category), "split": split, "length": length, "index": len(plan)})
    return plan


def render_sequence(root: Path, preset: Preset, seed: int, entry: dict[str, Any]) -> str:
    """Render one planned sequence into a staging folder, then publish it into ``root``."""
    cv2.setNumThreads(1)
    name = entry["name"]
    staging = root / ".staging" / name
    shutil.rmtree(staging, ignore_errors=True)
    for folder in FRAME_DIRS:
        (staging / folder).mkdir(parents=True)
    renderer = SequenceRenderer(preset, seed, entry["index"], entry["category"], entry["length"])
    # With camera processing the night frames are the camera's own JPEG files; without it, the
    # sensor output is stored losslessly (PNG) or, where the preset asks, as JPEG.
    night_ext = ".jpg" if preset.camera_processing or preset.jpeg_quality else ".png"
    for t, frame in enumerate(renderer.track_and_frames()):
        for folder, stored in (("data_seq", frame.night_stored), ("low2", frame.low2_stored)):
            if isinstance(stored, bytes):
                write_bytes_atomic(staging / folder / frame_name(t, night_ext), stored)
            else:
                write_frame(staging / folder / frame_name(t, night_ext), stored, preset.jpeg_quality)
        write_frame(staging / "high" / frame_name(t, ".png"), frame.high)
        write_frame(staging / "light" / frame_name(t, ".png"), frame.light)
    track = renderer.track
    gt = ground_truth(track)
    attributes = compute_attributes(track)
    write_text_atomic(staging / "anno.txt", format_boxes(gt))
    write_text_atomic(staging / "att.txt", format_attributes(attributes))
    cam = renderer.camera
    meta = {
        **entry,
        "attributes": attributes,
        "events": renderer.events,
        "visible": [round(float(v), 4) for v in track.visible],
        "illumination": [round(float(v), 6) for v in track.illumination],
        "camera": {
            "altitude_m": [round(float(v), 3) for v in cam.position[:, 2]],
            "pitch_deg": [round(float(v), 3) for v in np.degrees(cam.pitch)],
            "yaw_deg": [round(float(v), 3) for v in np.degrees(cam.yaw)],
            "focal_px": [round(float(v), 3) for v in cam.focal],
        },
        "night": asdict(renderer.night_params),
        "exposure": [round(float(v), 6) for v in renderer.exposure],
    }
    publish_sequence(root, staging, name, meta)
    return name


def _manifest(preset_name: str, preset: Preset, seed: int, plan: list[dict[str, Any]], complete: bool) -> dict[str, Any]:
    return {
        "format": "nightsynth",
        "generator_version": GENERATOR_VERSION,
        "preset": preset_name,
        "seed": int(seed),
        "params": preset.to_dict(),
        "attribute_names": list(ATTRIBUTE_NAMES),
        "sequences": plan,
        "complete": complete,
    }


def build_benchmark(root: str | Path, preset: str = "default", seed: int = 0, n_jobs: int = 1, **overrides: Any) -> Benchmark:
    """Generate NightSynth under ``root`` (unless it is already there, complete, for the same
    preset/seed/overrides) and return it as a ``Benchmark`` with ``train``/``test`` splits.

    Sequences are rendered in parallel over ``n_jobs`` processes; the files are the same for any
    ``n_jobs``. A killed run resumes: finished sequences are kept, unfinished ones redone.
    """
    root = Path(root)
    # A dataset config may pass its own ``name`` and ``format`` along; they are not generation options.
    overrides.pop("name", None)
    if overrides.pop("format", "nightsynth") != "nightsynth":
        raise ValueError("build_benchmark generates format 'nightsynth' only")
    params = resolve_preset(preset, **overrides)
    plan = plan_sequences(params, seed)
    manifest_path = root / MANIFEST
    wanted = _manifest(preset, params, seed, plan, complete=False)
    claim_output(root, MANIFEST, wanted, (*FRAME_DIRS, "anno", "att", "meta", "splits"))
    todo = [e for e in plan if not is_complete(root, e["name"])]
    render_missing(render_sequence, (root, params, seed), todo, len(plan), n_jobs, f"NightSynth {preset}")
    splits = {s: [e["name"] for e in plan if e["split"] == s] for s in ("train", "test")}
    for split, names in splits.items():
        write_text_atomic(root / "splits" / f"{split}.txt", "".join(f"{n}\n" for n in names))
    categories = {e["name"]: e["category"] for e in plan}
    write_json_atomic(root / "categories.json", categories)
    write_text_atomic(root / "att" / "README.txt", "One row per sequence, 0/1, columns: " + ",".join(ATTRIBUTE_NAMES) + "\n")
    shutil.rmtree(root / ".staging", ignore_errors=True)
    write_json_atomic(manifest_path, {**wanted, "complete": True})
    return read_benchmark(root, [e["name"] for e in plan], splits, categories, (params.width, params.height))
