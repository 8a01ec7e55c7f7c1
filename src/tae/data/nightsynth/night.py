"""The low-light model: illumination over time, local light sources with bloom, and a camera sensor.

Radiance in linear light is ``albedo · (ambient + street lamps + vehicle lamps) + emitters``.
The sensor scales it by an exposure (chosen once per sequence by auto-exposure), draws Poisson
shot noise at ``full_well`` electrons per full scale plus Gaussian read noise, adds a black-level
pedestal, subtracts the black point, applies the camera's tone curve (a power curve with a linear
toe), quantises to 8 bits, and (``CameraProcessing``) reduces noise, sharpens and compresses.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

LUMA = np.array([0.299, 0.587, 0.114], np.float32)  # BT.601, as ADTrack's illuminance test
# Ranges of the in-camera processing drawn per sequence (CameraProcessing), set against the
# 20 real frames (docs/explanation/calibration.md).
LUMA_SIGMA = (1.0, 2.0)
DARK_LUMA = (32.0, 64.0)
QUALITY = (35, 70)
TOE = (0.005, 0.02)
MEAN_LUMA = 21.0  # median of the mean luma auto-exposure aims at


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
    toe: float  # linear level below which the tone curve is linear (BT.709-style toe; 0: a pure power curve)
    bloom: float  # share of emitter radiance scattered into the glow around it
    light_change: tuple[int, int, float] | None  # (start frame, duration, lamp factor) or None
    flicker: float  # std of the slow global illumination drift (log units per frame)
    processing: CameraProcessing | None = None  # the camera's in-camera processing (None: raw sensor output)


@dataclass(frozen=True)
class CameraProcessing:
    """What a UAV camera does to a night frame before it is stored: noise reduction, sharpening, compression.

    Noise reduction smooths luma with a Gaussian of ``luma_sigma`` px where the scene is dark (fully
    below ``dark_luma``, fading out to none at twice it, as noise reduction keyed to local brightness
    does) and chroma everywhere with ``chroma_sigma`` px; an unsharp mask of ``sharpen`` (radius
    1.5 px) restores edges; the frame is then JPEG-coded at ``quality`` (4:2:0), the stand-in for
    H.264 at UAV bit rates: it removes the low-contrast texture of dark regions.
    """

    luma_sigma: float
    dark_luma: float
    chroma_sigma: float
    sharpen: float
    quality: int


def sample_processing(rng: np.random.Generator) -> CameraProcessing:
    return CameraProcessing(
        luma_sigma=float(rng.uniform(LUMA_SIGMA[0], LUMA_SIGMA[1])),
        dark_luma=float(rng.uniform(DARK_LUMA[0], DARK_LUMA[1])),
        chroma_sigma=float(rng.uniform(1.5, 3.0)),
        sharpen=float(rng.uniform(0.1, 0.5)),
        quality=int(rng.integers(QUALITY[0], QUALITY[1] + 1)),
    )


def sample_night(rng: np.random.Generator, n: int, light_change: bool, processing: bool = True) -> NightParams:
    change = None
    if light_change:
        duration = int(rng.integers(5, 20))
        start = int(rng.integers(2, max(n - duration - 2, 3)))
        change = (start, duration, float(rng.choice([rng.uniform(0.1, 0.3), rng.uniform(3.5, 6.0)])))
    return NightParams(
        ambient=float(np.exp(rng.uniform(np.log(0.003), np.log(0.02)))),
        ambient_colour=tuple(float(v) for v in rng.uniform([0.7, 0.8, 1.0], [0.9, 0.95, 1.2])),
        target_mean_luma=float(np.clip(np.exp(rng.normal(np.log(MEAN_LUMA), 0.45)), 11.0, 70.0)),
        second_exposure=float(np.exp(rng.uniform(np.log(0.5), np.log(2.0)))),
        full_well=float(np.exp(rng.uniform(np.log(800), np.log(6000)))),
        read_noise=float(rng.uniform(1.0, 4.0)),
        black_level=float(rng.uniform(0.002, 0.01)),
        gamma=float(rng.uniform(1.7, 2.2)),
        toe=float(rng.uniform(TOE[0], TOE[1])) if processing else 0.0,
        bloom=float(rng.uniform(0.08, 0.25)),
        light_change=change,
        flicker=float(rng.uniform(0.0, 0.01)),
        processing=sample_processing(rng) if processing else None,
    )


def camera_jpeg(rgb: np.ndarray, processing: CameraProcessing) -> bytes:
    """The JPEG file the camera stores for its sensor's 8-bit output ``rgb`` (see :class:`CameraProcessing`)."""
    p = processing
    ycc = cv2.cvtColor(rgb, cv2.COLOR_RGB2YCrCb)
    y = ycc[..., 0].astype(np.float32)
    smooth = cv2.GaussianBlur(y, (0, 0), p.luma_sigma)
    weight = np.clip(2.0 - smooth * np.float32(1.0 / p.dark_luma), 0.0, 1.0)  # 1 below dark_luma, 0 above twice it
    smooth -= y
    smooth *= weight
    y += smooth
    # unsharp mask y + sharpen·(y − blur(y)), rounded to 8 bits in the same pass
    luma = cv2.addWeighted(y, 1.0 + p.sharpen, cv2.GaussianBlur(y, (0, 0), 1.5), -p.sharpen, 0.0, dtype=cv2.CV_8U)
    chroma = cv2.GaussianBlur(np.ascontiguousarray(ycc[..., 1:]), (0, 0), p.chroma_sigma)  # 8-bit, as JPEG codes it
    out = cv2.merge([luma, chroma])
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(out, cv2.COLOR_YCrCb2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(p.quality)])
    if not ok:
        raise RuntimeError("JPEG encoding of a NightSynth frame failed")
    return data.tobytes()


def decode_jpeg(data: bytes) -> np.ndarray:
    """RGB uint8 pixels of a JPEG file's bytes (as every frame reader decodes them)."""
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def process(rgb: np.ndarray, processing: CameraProcessing | None) -> np.ndarray:
    """The stored 8-bit frame of the sensor's 8-bit output ``rgb`` after ``processing`` (None: ``rgb`` itself)."""
    return rgb if processing is None else decode_jpeg(camera_jpeg(rgb, processing))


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
    """The 8-bit output for each of ``LUT_SIZE`` linear levels: black point, then the camera's tone curve.

    The curve is ``a·x^(1/gamma) − (a − 1)`` above ``toe`` and linear below it, with ``a`` and the
    slope chosen so value and slope are continuous (BT.709's OETF is ``gamma`` 1/0.45 with toe
    0.018). A camera's toe keeps the darkest tones at low codes, where a pure power curve would
    stretch them (its slope is infinite at black): what brightening enhancers then recover.
    """
    black = params.black_level
    x = np.clip((np.arange(LUT_SIZE) / (LUT_SIZE - 1) - black) / (1.0 - black), 0.0, 1.0)
    p, toe = 1.0 / params.gamma, params.toe
    if toe <= 0:
        return np.round(255.0 * x**p).astype(np.uint8)
    a = 1.0 / (1.0 - (1.0 - p) * toe**p)
    slope = a * p * toe ** (p - 1.0)
    curve = np.where(x < toe, slope * x, a * np.power(np.maximum(x, toe), p) - (a - 1.0))
    return np.round(255.0 * np.clip(curve, 0.0, 1.0)).astype(np.uint8)


def _saturate(values: np.ndarray, depth: int, scale: float = 1.0, offset: float = 0.0) -> np.ndarray:
    """``values · scale + offset`` rounded to the nearest integer and clamped to the range of ``depth`` (one pass)."""
    return cv2.addWeighted(values, scale, values, 0.0, offset, dtype=depth)


def _lookup(table: np.ndarray, linear: np.ndarray, scale: float = 1.0, offset: float = 0.0) -> np.ndarray:
    """``table`` at the level nearest to ``linear · scale + offset`` (full scale 1, clamped to [0, 1])."""
    linear = np.asarray(linear, np.float32)
    top = LUT_SIZE - 1  # 16-bit saturation clamps the index to [0, LUT_SIZE - 1]
    return np.take(table, _saturate(linear, cv2.CV_16U, scale * top, offset * top))


def tone(signal: np.ndarray, params: NightParams) -> np.ndarray:
    """Black point and gamma of linear full-scale ``signal`` → 8-bit."""
    return _lookup(tone_table(params), signal)


def expose(radiance: np.ndarray, exposure: float, params: NightParams, seed: int, table: np.ndarray | None = None) -> np.ndarray:
    """One noisy 8-bit shot of ``radiance`` at ``exposure``: shot and read noise, pedestal, tone curve.

    Shot noise is drawn by its normal approximation (variance = mean electrons, so the noise grows
    with the signal, as Poisson noise does), plus Gaussian read noise; ``seed`` fixes the draw.
    """
    electrons = radiance * np.float32(exposure * params.full_well)
    np.clip(electrons, 0.0, params.full_well * 4, out=electrons)
    noise = np.empty_like(electrons)
    cv2.setRNGSeed(int(seed) % (2**31 - 1))
    cv2.randn(noise, 0.0, 1.0)
    std = electrons + np.float32(params.read_noise**2)
    np.sqrt(std, out=std)
    noise *= std
    noise += electrons  # the noisy signal, in electrons
    return _lookup(table if table is not None else tone_table(params), noise, 1.0 / params.full_well, params.black_level)


def metered_luma(radiance: np.ndarray, exposure: float, params: NightParams, table: np.ndarray | None = None) -> float:
    """Mean luma of the noise-free frame of ``radiance`` at ``exposure``, on a 4× coarser grid (what auto-exposure meters)."""
    small = cv2.resize(radiance, None, fx=0.25, fy=0.25, interpolation=cv2.INTER_AREA)
    table = table if table is not None else tone_table(params)
    return float((_lookup(table, small, exposure, params.black_level) @ LUMA).mean())


def auto_exposure(radiance: np.ndarray, params: NightParams) -> float:
    """The exposure at which the noise-free frame's mean luma equals ``params.target_mean_luma``."""
    small = cv2.resize(radiance, None, fx=0.25, fy=0.25, interpolation=cv2.INTER_AREA)
    table = tone_table(params)
    lo, hi = -12.0, 12.0
    for _ in range(30):
        mid = (lo + hi) / 2
        mean = float((_lookup(table, small, float(np.exp(mid)), params.black_level) @ LUMA).mean())
        lo, hi = (mid, hi) if mean < params.target_mean_luma else (lo, mid)
    return float(np.exp((lo + hi) / 2))


# Auto-exposure keeps running after the first frame, as a UAV camera's does: each frame it moves
# the exposure by AE_RATE of the (log) error of the last frame's metered luma, times gamma (luma
# grows as exposure^(1/gamma)), at most AE_MAX_STEP in log units: a time constant of ~1/AE_RATE
# frames, slow enough not to flicker, so a scene that darkens or a light that dims is compensated
# within a second.
AE_RATE = 0.08
AE_MAX_STEP = 0.05


def next_exposure(exposure: float, metered: float, params: NightParams) -> float:
    """The exposure of the next frame after one metered at ``metered`` mean luma with ``exposure``."""
    error = np.log(params.target_mean_luma / max(metered, 0.5))
    return float(exposure * np.exp(np.clip(AE_RATE * params.gamma * error, -AE_MAX_STEP, AE_MAX_STEP)))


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


# The 110 real DarkTrack2021 first frames of vision4robotics/SCT (reference/datasets.md, §5).
DARKTRACK_110 = {"frames": 110, "mean_luma_median": 23.5, "mean_luma_p10": 11.6, "mean_luma_p90": 45.9, "below_20_median": 0.62,
                 "p99_luma_median": 134.0, "log_average_median": 0.058}
LUMA_GOAL_KEYS = ("mean_luma_median", "mean_luma_p10", "mean_luma_p90", "below_20_median", "p99_luma_median")


def real_luma_ranges(references: Iterable[dict[str, float]], slack: float = 0.2) -> dict[str, tuple[float, float]]:
    """Per statistic of :data:`LUMA_GOAL_KEYS`: ``[(1 - slack)·min, (1 + slack)·max]`` over the real references."""
    refs = list(references)
    return {k: ((1 - slack) * min(r[k] for r in refs), (1 + slack) * max(r[k] for r in refs)) for k in LUMA_GOAL_KEYS}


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


def _box_rows(box: np.ndarray, shape: tuple[int, ...], grow: float) -> tuple[slice, slice]:
    x, y, w, h = box
    x0, y0 = int(max(0, np.floor(x - grow * w))), int(max(0, np.floor(y - grow * h)))
    x1, y1 = int(min(shape[1], np.ceil(x + w + grow * w))), int(min(shape[0], np.ceil(y + h + grow * h)))
    return slice(y0, y1), slice(x0, x1)


def target_statistics(frames: Iterable[tuple[np.ndarray, np.ndarray]], min_side: float = 4.0) -> dict[str, float]:
    """What a tracker sees of a night target: medians over ``(frame, box)`` pairs (boxes with both sides ≥ ``min_side``).

    ``target_luma``/``ring_luma``: mean luma in the box and in the ring around it (the box grown by
    its size on every side, minus the box); ``target_contrast``: |target − ring| / (ring + 1);
    ``target_std``: luma std in the box; ``target_gradient``/``ring_gradient``: mean Sobel gradient
    magnitude; ``target_dark``: share of box pixels below luma 20; ``noise_dark``/``noise_mid``: std of
    luma minus its 5×5 Gaussian blur over the frame's pixels whose blurred luma is below 20 / within
    20–60 (noise plus fine texture); ``chroma``: mean |R − B| / (R + G + B) over the frame's lit pixels
    (luma ≥ 20; colour casts of sodium and LED lamps).
    """
    rows: dict[str, list[float]] = {k: [] for k in ("target_luma", "ring_luma", "target_contrast", "target_std", "target_gradient",
                                                    "ring_gradient", "target_dark", "noise_dark", "noise_mid", "chroma")}
    for rgb, box in frames:
        if not np.isfinite(box).all() or box[2] < min_side or box[3] < min_side:
            continue
        y = luma(rgb)
        gradient = cv2.magnitude(cv2.Sobel(y, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(y, cv2.CV_32F, 0, 1, ksize=3)) / 8.0
        inner, outer = _box_rows(box, y.shape, 0.0), _box_rows(box, y.shape, 1.0)
        ring = np.ones(y.shape, bool)[outer]
        ring[inner[0].start - outer[0].start : inner[0].stop - outer[0].start, inner[1].start - outer[1].start : inner[1].stop - outer[1].start] = False
        target, around = y[inner], y[outer][ring]
        if target.size == 0 or around.size == 0:
            continue
        rows["target_luma"].append(float(target.mean()))
        rows["ring_luma"].append(float(around.mean()))
        rows["target_contrast"].append(abs(float(target.mean() - around.mean())) / (float(around.mean()) + 1.0))
        rows["target_std"].append(float(target.std()))
        rows["target_gradient"].append(float(gradient[inner].mean()))
        rows["ring_gradient"].append(float(gradient[outer][ring].mean()))
        rows["target_dark"].append(float((target < 20).mean()))
        smooth = cv2.GaussianBlur(y, (5, 5), 0)
        residual = y - smooth
        for key, (lo, hi) in (("noise_dark", (0, 20)), ("noise_mid", (20, 60))):
            sel = (smooth >= lo) & (smooth < hi)
            if sel.sum() > 100:
                rows[key].append(float(residual[sel].std()))
        lit = y >= 20
        if lit.sum() > 100:
            f = rgb[lit].astype(np.float32)
            rows["chroma"].append(float((np.abs(f[:, 0] - f[:, 2]) / (f.sum(axis=1) + 1.0)).mean()))
    if not rows["target_luma"]:
        raise ValueError("no frames with a box to measure")
    return {k: float(np.median(v)) if v else float("nan") for k, v in rows.items()}
