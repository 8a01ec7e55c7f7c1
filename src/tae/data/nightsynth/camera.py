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


@dataclass(frozen=True)
class Operator:
    """How the pilot keeps the target in view, per sequence (pixel values at this frame size).

    Each frame the pilot pans the gimbal by ``feedforward`` times the target's image velocity seen
    ``delay`` frames ago (averaged over ``window`` frames), plus ``gain`` times how far the target then
    sat beyond ``comfort`` pixels from where the pilot wants it (a point that wanders), plus the
    gimbal's own smooth ``jitter``; at most ``max_rate`` pixels per frame. So the target leads the
    frame centre while it moves, wanders inside the comfort zone, and is pulled back when it strays.
    """

    delay: int
    window: int
    feedforward: float
    gain: float
    comfort: float
    jitter: float
    max_rate: float


def sample_operator(rng: np.random.Generator, size: tuple[int, int]) -> Operator:
    px = size[0] / REFERENCE_WIDTH
    return Operator(
        delay=int(rng.integers(3, 9)),
        window=int(rng.integers(4, 12)),
        feedforward=float(rng.uniform(0.6, 0.95)),
        gain=float(np.exp(rng.uniform(np.log(0.02), np.log(0.1)))),
        comfort=float(rng.uniform(0.05, 0.25) * size[1]),
        jitter=float(np.exp(rng.uniform(np.log(0.7), np.log(3.0))) * px),
        max_rate=60.0 * px,
    )


def _smooth_noise(rng: np.random.Generator, n: int, std: float, smooth: float = 0.8) -> np.ndarray:
    """Zero-mean AR(1) noise ``(n, 2)`` with stationary standard deviation ``std``."""
    out = np.zeros((n, 2))
    step = rng.normal(0.0, std * np.sqrt(1 - smooth**2), (n, 2))
    out[0] = rng.normal(0.0, std, 2)
    for i in range(1, n):
        out[i] = smooth * out[i - 1] + step[i]
    return out


class _Pose:
    """Per-frame yaw, pitch, focal length and altitude: image offsets of ground points for a look-at point."""

    def __init__(self, yaw: np.ndarray, pitch: np.ndarray, focal: np.ndarray, altitude: np.ndarray) -> None:
        self.rot, self.pitch, self.focal, self.altitude = rotations(yaw, pitch), pitch, focal, altitude
        self.forward = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
        self.right = np.stack([np.sin(yaw), -np.cos(yaw)], axis=1)
        self.metres_per_px = altitude / np.sin(pitch) / focal  # at the look-at point

    def position(self, look_at: np.ndarray, t: int | slice) -> np.ndarray:
        back = self.altitude[t] / np.tan(self.pitch[t])
        ground = look_at - self.forward[t] * np.asarray(back)[..., None]
        return np.concatenate([ground, np.asarray(self.altitude[t])[..., None]], axis=-1)

    def offset(self, t: int, look_at: np.ndarray, point: np.ndarray) -> np.ndarray:
        """Image position of ground ``point`` relative to the frame centre, for the camera aimed at ``look_at``."""
        cam = self.rot[t] @ (np.append(point, 0.0) - self.position(look_at, t))
        return self.focal[t] * cam[:2] / cam[2]

    def shift(self, t: int | slice, image: np.ndarray) -> np.ndarray:
        """The move of the look-at point that shifts the image content by ``-image`` pixels near the centre."""
        image = np.asarray(image, float)
        t_right, t_forward = self.right[t], self.forward[t]
        return (image[..., :1] * t_right - image[..., 1:] * t_forward / np.sin(self.pitch[t])[..., None]) \
            * np.asarray(self.metres_per_px[t])[..., None]


def follow_target(
    rng: np.random.Generator, target_xy: np.ndarray, pose: _Pose, start: np.ndarray, operator: Operator,
    size: tuple[int, int],
) -> np.ndarray:
    """Look-at points ``(N, 2)`` of a pilot following ``target_xy`` (see :class:`Operator`); the target
    starts at image offset ``start`` from the frame centre."""
    n = len(target_xy)
    limit = 0.25 * np.array(size, float)
    wanted = np.clip(np.stack([_smooth_walk(rng, n, 1.2), _smooth_walk(rng, n, 0.8)], axis=1) * size[0] / 100, -limit, limit)
    jitter = _smooth_noise(rng, n, operator.jitter)
    look = np.empty((n, 2))
    seen = np.zeros((n, 2))  # the target's image offset, camera as it was: what the pilot reacts to
    offset = np.empty((n, 2))
    look[0] = target_xy[0] - pose.shift(0, start)
    offset[0] = pose.offset(0, look[0], target_xy[0])
    for t in range(1, n):
        seen[t] = pose.offset(t, look[t - 1], target_xy[t])
        s = max(t - operator.delay, 1)
        velocity = (seen[max(s - operator.window + 1, 1) : s + 1] - offset[max(s - operator.window, 0) : s]).mean(axis=0) \
            if t > operator.delay else np.zeros(2)
        error = offset[t - operator.delay if t > operator.delay else 0] - wanted[t]
        distance = float(np.hypot(*error))
        correction = error * (operator.gain * max(distance - operator.comfort, 0.0) / distance) if distance > 0 else 0.0
        pan = operator.feedforward * velocity + correction + jitter[t]
        rate = float(np.hypot(*pan))
        if rate > operator.max_rate:
            pan *= operator.max_rate / rate
        look[t] = look[t - 1] + pose.shift(t, pan)
        offset[t] = pose.offset(t, look[t], target_xy[t])
    return look


def plan_camera(
    rng: np.random.Generator,
    target_xy: np.ndarray,
    size: tuple[int, int],
    initial_size_px: float,
    box_size_at: Callable[[CameraTrack, int], float],
    events: CameraEvents,
) -> CameraTrack:
    """A camera whose pilot follows the moving target imperfectly (:func:`follow_target`), with slow
    drifts of yaw, pitch, zoom and altitude and the scripted ``events``.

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
    zoom = np.exp(_smooth_walk(rng, n, 0.003))
    altitude_walk = np.exp(_smooth_walk(rng, n, 0.003))
    start = rng.uniform(-0.22, 0.22, 2) * np.array([width, height])  # where the pilot first has it: anywhere near the middle
    # Scripted image-plane excursions the pilot does not correct (a fast re-aim, a camera that stops
    # following and comes back), added to where the pilot's camera puts the target.
    scripted = np.zeros((n, 2))
    if events.rotate:  # a yaw of 30-90° in 0.5-1.5 s (0.7-6°/frame, as a UAV turns)
        duration = int(rng.integers(15, 45))
        turn = np.radians(rng.uniform(30, 90)) * rng.choice([-1, 1])
        yaw = yaw + turn * _ramp(n, _event_start(rng, n, duration), duration)
    if events.zoom:  # a zoom ramp over 1-3 s
        duration = int(rng.integers(min(30, n // 3), max(min(90, n - 6), min(30, n // 3) + 1)))
        factor = rng.uniform(2.2, 2.8) if rng.random() < 0.5 else 1 / rng.uniform(2.2, 2.8)
        zoom = zoom * np.exp(np.log(factor) * _ramp(n, _event_start(rng, n, duration), duration))
    if events.fast:
        for _ in range(int(rng.integers(1, 3))):
            duration = int(rng.integers(3, 8))
            begin = _event_start(rng, n, duration * 2)
            direction = rng.normal(size=2)
            direction /= np.linalg.norm(direction)
            jump = rng.uniform(25, 45) * px_scale * duration  # 25-45 px per frame at 1080p
            scripted += direction * jump * (_ramp(n, begin, duration) - _ramp(n, begin + duration + 2, duration))[:, None]
    if events.lag:  # the camera drifts off the target over 0.7-1.5 s, holds, and comes back
        out, back = int(rng.integers(20, 45)), int(rng.integers(20, 45))
        hold = int(rng.integers(8, 25))
        begin = _event_start(rng, n, out + hold + back)
        direction = rng.choice([-1, 1], 2) * rng.uniform(0.5, 1.0, 2)
        excursion = direction * np.array([width, height]) * rng.uniform(0.5, 0.8)
        shape = _ramp(n, begin, out) - _ramp(n, begin + out + hold, back)
        scripted += excursion * shape[:, None]
    operator = sample_operator(rng, size)

    def pose(focal0: float, altitude: float) -> _Pose:
        return _Pose(yaw, pitch, focal0 * zoom, np.clip(altitude * altitude_walk, MIN_ALTITUDE, MAX_ALTITUDE))

    def build(camera_pose: _Pose, look_at: np.ndarray) -> CameraTrack:
        position = camera_pose.position(look_at, slice(None))
        return CameraTrack(position=position, yaw=yaw, pitch=pitch, focal=camera_pose.focal, size=size)

    focal_min, focal_max = width / 2 / np.tan(np.radians(45)), width / 2 / np.tan(np.radians(5))
    focal0, altitude = width / 2 / np.tan(np.radians(33)), altitude0
    for _ in range(4):  # zoom first, then altitude, to reach the wanted first-box size
        trial = pose(focal0, altitude)
        measured = box_size_at(build(trial, target_xy - trial.shift(slice(None), np.broadcast_to(start, (n, 2)))), 0)
        focal0 = float(np.clip(focal0 * initial_size_px / measured, focal_min, focal_max))
        trial = pose(focal0, altitude)
        measured = box_size_at(build(trial, target_xy - trial.shift(slice(None), np.broadcast_to(start, (n, 2)))), 0)
        altitude = float(np.clip(altitude * measured / initial_size_px, MIN_ALTITUDE, MAX_ALTITUDE))
    final = pose(focal0, altitude)
    look_at = follow_target(rng, target_xy, final, start, operator, size) - final.shift(slice(None), scripted)
    return build(final, look_at)
