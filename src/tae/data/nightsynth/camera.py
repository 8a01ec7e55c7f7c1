"""The UAV camera: a pinhole over a flat ground, following the target with scripted ego-motion.

World coordinates are metres with z up; the ground is z = 0. A camera has a position, a yaw
(heading of its optical axis on the ground), a pitch below the horizon (15-90°) and a focal
length in pixels; it has no roll, so the horizon stays level.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

MIN_ALTITUDE, MAX_ALTITUDE = 10.0, 100.0
MIN_PITCH, MAX_PITCH = np.radians(15.0), np.radians(89.5)
REFERENCE_WIDTH = 1920.0  # sizes and motions are sampled at 1080p-equivalent and scaled to the frame


@dataclass(frozen=True)
class CameraTrack:
    """Per-frame camera parameters (arrays of length N) and the frame size."""

    position: np.ndarray  # (N, 3) metres
    yaw: np.ndarray  # (N,) radians
    pitch: np.ndarray  # (N,) radians below the horizon
    focal: np.ndarray  # (N,) pixels
    size: tuple[int, int]  # (width, height)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_rotations", rotations(self.yaw, self.pitch))

    def __len__(self) -> int:
        return len(self.yaw)

    def rotation(self, t: int) -> np.ndarray:
        """World-to-camera rotation (rows: image right, image down, optical axis)."""
        return self._rotations[t]

    def intrinsics(self, t: int) -> np.ndarray:
        w, h = self.size
        return np.array([[self.focal[t], 0, w / 2], [0, self.focal[t], h / 2], [0, 0, 1.0]])

    def project(self, t: int, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Image coordinates ``(M, 2)`` and depths ``(M,)`` of world points ``(M, 3)``."""
        cam = (np.asarray(points, dtype=np.float64) - self.position[t]) @ self.rotation(t).T
        depth = cam[:, 2]
        safe = np.where(depth > 1e-3, depth, np.nan)
        uv = cam[:, :2] / safe[:, None] * self.focal[t] + np.array(self.size) / 2
        return uv, depth

    def ground_homography(self, t: int, texels_per_metre: float) -> np.ndarray:
        """3×3 map from ground-texture pixels (``u = x·ppm, v = y·ppm``) to image pixels."""
        r = self.rotation(t)
        trans = -r @ self.position[t]
        plane = np.stack([r[:, 0], r[:, 1], trans], axis=1)
        to_world = np.diag([1 / texels_per_metre, 1 / texels_per_metre, 1.0])
        return self.intrinsics(t) @ plane @ to_world

    def horizon_row(self, t: int) -> float:
        """Image row of the horizon (rows above it see the sky)."""
        return self.size[1] / 2 - self.focal[t] * np.tan(self.pitch[t])


def rotations(yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """``(N, 3, 3)`` world-to-camera rotations for per-frame yaw and pitch (no roll)."""
    yaw, pitch = np.asarray(yaw, float), np.asarray(pitch, float)
    forward = np.stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)], axis=-1)
    right = np.stack([np.sin(yaw), -np.cos(yaw), np.zeros_like(yaw)], axis=-1)
    down = np.cross(forward, right)
    return np.stack([right, down, forward], axis=-2)


def _ramp(n: int, start: int, duration: int) -> np.ndarray:
    """0 before ``start``, a smooth (cosine) rise to 1 over ``duration`` frames, then 1."""
    s = np.clip((np.arange(n) - start) / max(duration, 1), 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * s)


def _smooth_walk(rng: np.random.Generator, n: int, scale: float, smooth: float = 0.93) -> np.ndarray:
    """A smooth zero-start random walk (AR(1) velocity), ``(n,)``."""
    velocity = np.zeros(n)
    noise = rng.normal(0.0, scale, n)
    for i in range(1, n):
        velocity[i] = smooth * velocity[i - 1] + (1 - smooth) * noise[i]
    return np.cumsum(velocity)


def _event_start(rng: np.random.Generator, n: int, duration: int) -> int:
    return int(rng.integers(3, max(n - duration - 1, 4)))


@dataclass(frozen=True)
class CameraEvents:
    """Which scripted ego-motions happen in a sequence."""

    zoom: bool
    rotate: bool
    fast: bool
    lag: bool


def plan_camera(
    rng: np.random.Generator,
    target_xy: np.ndarray,
    size: tuple[int, int],
    initial_size_px: float,
    box_size_at: Callable[[CameraTrack, int], float],
    events: CameraEvents,
) -> CameraTrack:
    """A camera that keeps the moving target in view, with drift and the scripted ``events``.

    ``initial_size_px`` is the wanted √(w·h) of the first box (at this frame size);
    ``box_size_at(camera, t)`` measures the target's √(w·h) under a trial camera, which sets the
    focal length (zoom) and, where the zoom range is not enough, the altitude.
    """
    n = len(target_xy)
    width, height = size
    px_scale = width / REFERENCE_WIDTH
    pitch0 = float(np.radians(rng.choice([rng.uniform(15, 40), rng.uniform(35, 70), rng.uniform(60, 89.5)], p=[0.3, 0.45, 0.25])))
    altitude0 = float(np.exp(rng.uniform(np.log(MIN_ALTITUDE * 1.5), np.log(MAX_ALTITUDE))))
    yaw0 = float(rng.uniform(-np.pi, np.pi))
    yaw = yaw0 + np.radians(_smooth_walk(rng, n, 0.6))
    pitch = np.clip(pitch0 + np.radians(_smooth_walk(rng, n, 0.3)), MIN_PITCH, MAX_PITCH)
    zoom = np.exp(_smooth_walk(rng, n, 0.004))
    altitude_walk = np.exp(_smooth_walk(rng, n, 0.003))
    # Where in the frame the target sits: a drifting offset (in pixels), plus scripted excursions.
    offset_px = np.stack([_smooth_walk(rng, n, 1.2), _smooth_walk(rng, n, 0.8)], axis=1) * px_scale * 3
    offset_px += rng.uniform(-0.12, 0.12, 2) * np.array([width, height])
    if events.rotate:
        duration = int(rng.integers(8, 20))
        turn = np.radians(rng.uniform(40, 110)) * rng.choice([-1, 1])
        yaw = yaw + turn * _ramp(n, _event_start(rng, n, duration), duration)
    if events.zoom:
        duration = int(rng.integers(min(20, n // 3), max(min(45, n - 6), min(20, n // 3) + 1)))
        factor = rng.uniform(2.2, 2.8) if rng.random() < 0.5 else 1 / rng.uniform(2.2, 2.8)
        zoom = zoom * np.exp(np.log(factor) * _ramp(n, _event_start(rng, n, duration), duration))
    if events.fast:
        for _ in range(int(rng.integers(1, 3))):
            duration = int(rng.integers(3, 8))
            start = _event_start(rng, n, duration * 2)
            direction = rng.normal(size=2)
            direction /= np.linalg.norm(direction)
            jump = rng.uniform(25, 45) * px_scale * duration  # 25-45 px per frame at 1080p
            offset_px += direction * jump * (_ramp(n, start, duration) - _ramp(n, start + duration + 2, duration))[:, None]
    if events.lag:
        out, back = int(rng.integers(6, 12)), int(rng.integers(8, 15))
        hold = int(rng.integers(8, 25))
        start = _event_start(rng, n, out + hold + back)
        direction = rng.choice([-1, 1], 2) * rng.uniform(0.5, 1.0, 2)
        excursion = direction * np.array([width, height]) * 0.8
        shape = _ramp(n, start, out) - _ramp(n, start + out + hold, back)
        offset_px += excursion * shape[:, None]

    def build(focal0: float, altitude: float) -> CameraTrack:
        alt = np.clip(altitude * altitude_walk, MIN_ALTITUDE, MAX_ALTITUDE)
        focal = focal0 * zoom
        slant = alt / np.sin(pitch)
        metres_per_px = slant / focal
        forward = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
        right = np.stack([np.sin(yaw), -np.cos(yaw)], axis=1)
        # Image offset → ground offset of the look-at point (foreshortened along the view).
        ground_offset = -(offset_px[:, :1] * right - offset_px[:, 1:] * forward / np.sin(pitch)[:, None]) * metres_per_px[:, None]
        look_at = target_xy + ground_offset
        back_dist = alt / np.tan(pitch)
        position = np.concatenate([look_at - forward * back_dist[:, None], alt[:, None]], axis=1)
        return CameraTrack(position=position, yaw=yaw, pitch=pitch, focal=focal, size=size)

    focal_min, focal_max = width / 2 / np.tan(np.radians(45)), width / 2 / np.tan(np.radians(5))
    focal0, altitude = width / 2 / np.tan(np.radians(33)), altitude0
    for _ in range(4):  # zoom first, then altitude, to reach the wanted first-box size
        measured = box_size_at(build(focal0, altitude), 0)
        focal0 = float(np.clip(focal0 * initial_size_px / measured, focal_min, focal_max))
        measured = box_size_at(build(focal0, altitude), 0)
        altitude = float(np.clip(altitude * measured / initial_size_px, MIN_ALTITUDE, MAX_ALTITUDE))
    return build(focal0, altitude)
