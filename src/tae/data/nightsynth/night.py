"""The low-light model: illumination over time, local light sources with bloom, and a camera sensor.

Radiance in linear light is ``albedo · (ambient + street lamps + vehicle lamps) + emitters``.
The sensor scales it by an exposure (chosen once per sequence by auto-exposure), draws Poisson
shot noise at ``full_well`` electrons per full scale plus Gaussian read noise, adds a black-level
pedestal, subtracts the black point, applies a gamma tone curve and quantises to 8 bits.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

LUMA = np.array([0.299, 0.587, 0.114], np.float32)  # BT.601, as ADTrack's illuminance test


@dataclass(frozen=True)
class NightParams:
    """Per-sequence night and sensor parameters."""

    ambient: float  # moon/sky-glow irradiance relative to a lamp-pool centre (= 1)
    ambient_colour: tuple[float, float, float]
    target_mean_luma: float  # what auto-exposure aims the first frame's mean luma at (0-255)
    second_exposure: float  # exposure of the second low-light shot relative to the first
    full_well: float  # electrons at full scale (low at high ISO: stronger shot noise)
    read_noise: float  # electrons (std)
    black_level: float  # pedestal as a fraction of full scale
    gamma: float
    bloom: float  # share of emitter radiance scattered into the glow around it
    light_change: tuple[int, int, float] | None  # (start frame, duration, lamp factor) or None
    flicker: float  # std of the slow global illumination drift (log units per frame)


def sample_night(rng: np.random.Generator, n: int, light_change: bool) -> NightParams:
    change = None
    if light_change:
        duration = int(rng.integers(5, 20))
        start = int(rng.integers(2, max(n - duration - 2, 3)))
        change = (start, duration, float(rng.choice([rng.uniform(0.1, 0.3), rng.uniform(3.5, 6.0)])))
    return NightParams(
        ambient=float(np.exp(rng.uniform(np.log(0.003), np.log(0.02)))),
        ambient_colour=tuple(float(v) for v in rng.uniform([0.7, 0.8, 1.0], [0.9, 0.95, 1.2])),
        target_mean_luma=float(np.clip(np.exp(rng.normal(np.log(24.0), 0.55)), 7.0, 70.0)),
        second_exposure=float(np.exp(rng.uniform(np.log(0.5), np.log(2.0)))),
        full_well=float(np.exp(rng.uniform(np.log(800), np.log(6000)))),
        read_noise=float(rng.uniform(1.0, 4.0)),
        black_level=float(rng.uniform(0.002, 0.01)),
        gamma=float(rng.uniform(1.7, 2.2)),
        bloom=float(rng.uniform(0.05, 0.2)),
        light_change=change,
        flicker=float(rng.uniform(0.0, 0.01)),
    )


def illumination_track(rng: np.random.Generator, params: NightParams, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame scales of the ambient light and of the street lamps (slow drift plus any scripted change)."""
    drift = np.exp(np.cumsum(rng.normal(0.0, params.flicker, n)))
    lamps = drift.copy()
    if params.light_change:
        start, duration, factor = params.light_change
        ramp = np.clip((np.arange(n) - start) / duration, 0.0, 1.0)
        lamps *= np.exp(np.log(factor) * ramp)
    return drift, lamps


def bloom(emit: np.ndarray, strength: float, width: int) -> np.ndarray:
    """The glow of emitters: two Gaussian halos (a tight one and a wide one) scaled to the frame width."""
    sigma = width / 640.0
    near = cv2.GaussianBlur(emit, (0, 0), 1.5 * sigma)
    far = cv2.GaussianBlur(cv2.resize(emit, None, fx=0.25, fy=0.25, interpolation=cv2.INTER_AREA), (0, 0), 2.5 * sigma)
    far = cv2.resize(far, (emit.shape[1], emit.shape[0]), interpolation=cv2.INTER_LINEAR)
    return strength * (0.7 * near + 0.3 * far)


LUT_SIZE = 65536  # tone curves are applied through lookup tables over linear full scale


def tone_table(params: NightParams) -> np.ndarray:
    """The 8-bit output for each of ``LUT_SIZE`` linear levels: black point, then gamma."""
    black = params.black_level
    x = np.clip((np.arange(LUT_SIZE) / (LUT_SIZE - 1) - black) / (1.0 - black), 0.0, 1.0)
    return np.round(255.0 * x ** (1.0 / params.gamma)).astype(np.uint8)


def _lookup(table: np.ndarray, linear: np.ndarray) -> np.ndarray:
    index = np.clip(linear * (LUT_SIZE - 1) + 0.5, 0, LUT_SIZE - 1).astype(np.uint16)
    return table[index]


def tone(signal: np.ndarray, params: NightParams) -> np.ndarray:
    """Black point and gamma of linear full-scale ``signal`` → 8-bit."""
    return _lookup(tone_table(params), signal)


def expose(radiance: np.ndarray, exposure: float, params: NightParams, seed: int, table: np.ndarray | None = None) -> np.ndarray:
    """One noisy 8-bit shot of ``radiance`` at ``exposure``: shot and read noise, pedestal, tone curve.

    Shot noise is drawn by its normal approximation (variance = mean electrons, so the noise grows
    with the signal, as Poisson noise does), plus Gaussian read noise; ``seed`` fixes the draw.
    """
    electrons = np.clip(radiance * np.float32(exposure * params.full_well), 0.0, params.full_well * 4)
    noise = np.empty_like(electrons)
    cv2.setRNGSeed(int(seed) % (2**31 - 1))
    cv2.randn(noise, 0.0, 1.0)
    noisy = electrons + np.sqrt(electrons + np.float32(params.read_noise**2)) * noise
    return _lookup(table if table is not None else tone_table(params), noisy * np.float32(1.0 / params.full_well) + np.float32(params.black_level))


def auto_exposure(radiance: np.ndarray, params: NightParams) -> float:
    """The exposure at which the noise-free frame's mean luma equals ``params.target_mean_luma``."""
    small = cv2.resize(radiance, None, fx=0.25, fy=0.25, interpolation=cv2.INTER_AREA)
    table = tone_table(params)
    lo, hi = -12.0, 12.0
    for _ in range(30):
        mid = (lo + hi) / 2
        mean = float((_lookup(table, small * np.exp(mid) + params.black_level) @ LUMA).mean())
        lo, hi = (mid, hi) if mean < params.target_mean_luma else (lo, mid)
    return float(np.exp((lo + hi) / 2))


def _srgb_table() -> np.ndarray:
    x = np.arange(LUT_SIZE) / (LUT_SIZE - 1)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.round(255.0 * srgb).astype(np.uint8)


SRGB_TABLE = _srgb_table()


def encode_srgb(linear: np.ndarray) -> np.ndarray:
    """Linear [0, 1] → sRGB 8-bit (the normal-light frame and the light map)."""
    return _lookup(SRGB_TABLE, np.asarray(linear, np.float32))


def luma(rgb: np.ndarray) -> np.ndarray:
    """BT.601 luma of an RGB uint8 frame, on 0-255."""
    return rgb.astype(np.float32) @ LUMA


def frame_statistics(rgb: np.ndarray) -> dict[str, float]:
    """Mean luma, share of pixels below luma 20, 99th-percentile luma and ADTrack's log-average luminance."""
    y = luma(rgb)
    return {
        "mean_luma": float(y.mean()),
        "below_20": float((y < 20).mean()),
        "p99_luma": float(np.percentile(y, 99)),
        "log_average": float(np.exp(np.mean(np.log(0.001 + y / 255.0)))),
    }


def luma_statistics(frames: Iterable[np.ndarray]) -> dict[str, float]:
    """Across frames: mean-luma median/p10/p90 and the medians of the other per-frame statistics."""
    stats = [frame_statistics(f) for f in frames]
    if not stats:
        raise ValueError("no frames to measure")
    mean = np.array([s["mean_luma"] for s in stats])
    return {
        "frames": len(stats),
        "mean_luma_median": float(np.median(mean)),
        "mean_luma_p10": float(np.percentile(mean, 10)),
        "mean_luma_p90": float(np.percentile(mean, 90)),
        "below_20_median": float(np.median([s["below_20"] for s in stats])),
        "p99_luma_median": float(np.median([s["p99_luma"] for s in stats])),
        "log_average_median": float(np.median([s["log_average"] for s in stats])),
    }
