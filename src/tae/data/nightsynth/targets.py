"""Targets and distractors: the 9 DarkSOT classes, their routes along roads and walkways, and their rendering."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tae.data.nightsynth.camera import CameraTrack
from tae.data.nightsynth.scene import SIDEWALK_WIDTH, Road, Scene


@dataclass(frozen=True)
class ClassSpec:
    """Size (metres: length, width, height), speed range (m/s), where it moves, and its lights."""

    size: tuple[float, float, float]
    speed: tuple[float, float]
    walkway: bool  # moves on sidewalks (else in a lane; ``kerb`` lanes for two/three-wheelers)
    kerb: bool
    headlights: int  # 0, 1 (centre) or 2 (corners)
    palette: tuple[tuple[float, float, float], ...]
    roof: tuple[tuple[float, float, float], ...] | None = None  # distinct roof colours (bus, truck box, awning)


_CAR_COLOURS = ((0.7, 0.7, 0.68), (0.03, 0.03, 0.03), (0.35, 0.36, 0.38), (0.5, 0.05, 0.04), (0.05, 0.1, 0.4), (0.55, 0.5, 0.35))
CLASS_SPECS: dict[str, ClassSpec] = {
    "People": ClassSpec((0.45, 0.5, 1.7), (0.9, 2.0), True, False, 0, ((0.1, 0.1, 0.12), (0.4, 0.05, 0.05), (0.05, 0.1, 0.3), (0.5, 0.5, 0.45), (0.3, 0.25, 0.1)), ((0.03, 0.02, 0.02),)),
    "Bicycle": ClassSpec((1.8, 0.6, 1.6), (3.0, 6.0), False, True, 1, ((0.15, 0.15, 0.15), (0.4, 0.1, 0.05), (0.1, 0.2, 0.4))),
    "Motor": ClassSpec((2.0, 0.8, 1.5), (6.0, 13.0), False, True, 1, ((0.04, 0.04, 0.04), (0.5, 0.05, 0.03), (0.6, 0.6, 0.6), (0.1, 0.15, 0.45))),
    "Tricycle": ClassSpec((2.6, 1.2, 1.6), (3.0, 7.0), False, True, 1, ((0.45, 0.08, 0.05), (0.08, 0.2, 0.5), (0.5, 0.45, 0.1))),
    "Awning-tricycle": ClassSpec((2.9, 1.3, 2.0), (3.0, 6.0), False, True, 1, ((0.3, 0.3, 0.3),), ((0.05, 0.2, 0.6), (0.6, 0.08, 0.05), (0.6, 0.5, 0.05), (0.1, 0.45, 0.2))),
    "Car": ClassSpec((4.5, 1.8, 1.5), (6.0, 15.0), False, False, 2, _CAR_COLOURS),
    "Van": ClassSpec((5.0, 2.0, 2.1), (6.0, 13.0), False, False, 2, ((0.75, 0.75, 0.73), (0.35, 0.36, 0.38), (0.05, 0.1, 0.35), (0.03, 0.03, 0.03))),
    "Truck": ClassSpec((8.5, 2.5, 3.2), (5.0, 11.0), False, False, 2, ((0.6, 0.1, 0.05), (0.1, 0.2, 0.5), (0.6, 0.6, 0.6), (0.2, 0.35, 0.15)), ((0.5, 0.5, 0.48), (0.3, 0.3, 0.3), (0.55, 0.4, 0.15))),
    "Bus": ClassSpec((11.5, 2.6, 3.2), (5.0, 11.0), False, False, 2, ((0.1, 0.35, 0.15), (0.5, 0.05, 0.05), (0.1, 0.2, 0.55), (0.7, 0.7, 0.65)), ((0.6, 0.6, 0.58), (0.45, 0.45, 0.45))),
}


@dataclass(frozen=True)
class Agent:
    """A moving object: class, size, colours and its per-frame ground position and heading."""

    category: str
    size: tuple[float, float, float]
    body: np.ndarray
    roof: np.ndarray
    xy: np.ndarray  # (N, 2) metres
    heading: np.ndarray  # (N,) radians
    headlights: int

    def corners(self, t: int) -> np.ndarray:
        """The 8 corners ``(8, 3)`` of its box at frame ``t`` (bottom 4, then top 4; front first)."""
        length, width, height = self.size
        c, s = np.cos(self.heading[t]), np.sin(self.heading[t])
        local = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [length / 2, width / 2]
        ground = local @ np.array([[c, s], [-s, c]]) + self.xy[t]
        return np.concatenate([np.c_[ground, np.zeros(4)], np.c_[ground, np.full(4, height)]])

    def lamp_points(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """World positions of its head lights and tail lights at frame ``t``."""
        length, width, _ = self.size
        c, s = np.cos(self.heading[t]), np.sin(self.heading[t])
        lateral = [0.0] if self.headlights == 1 else [-0.36 * width, 0.36 * width]
        rot = np.array([[c, s], [-s, c]])
        front = np.array([[length / 2, y] for y in lateral]) @ rot + self.xy[t]
        back = np.array([[-length / 2, y] for y in lateral]) @ rot + self.xy[t]
        z = np.full((len(lateral), 1), 0.8)
        return np.hstack([front, z]), np.hstack([back, z])


def make_agent(rng: np.random.Generator, category: str, xy: np.ndarray, heading: np.ndarray) -> Agent:
    spec = CLASS_SPECS[category]
    body = np.array(spec.palette[int(rng.integers(len(spec.palette)))]) * rng.uniform(0.8, 1.15)
    roof = np.array(spec.roof[int(rng.integers(len(spec.roof)))]) if spec.roof else body * 1.15
    scale = rng.uniform(0.9, 1.1)
    size = tuple(float(v * scale) for v in spec.size)
    return Agent(category, size, np.clip(body, 0, 0.9), np.clip(roof, 0, 0.9), xy, heading, spec.headlights)


def lane_offset(road: Road, category: str, direction: int, lane: int = 0) -> float:
    """Signed distance from the road centre line of a lane (right-hand traffic) or of the sidewalk."""
    spec = CLASS_SPECS[category]
    if spec.walkway:
        return direction * (road.width / 2 + SIDEWALK_WIDTH / 2)
    if spec.kerb:
        return direction * (road.width / 2 - 1.0)
    lane = min(lane, road.lanes_per_direction - 1)
    return direction * (lane + 0.5) * road.lane_width


def _along(road: Road, s: float, offset: float) -> np.ndarray:
    return np.array([road.centre + offset, s]) if road.axis == 0 else np.array([s, road.centre + offset])


def plan_route(
    rng: np.random.Generator,
    scene: Scene,
    category: str,
    n: int,
    turn: bool,
    road: Road | None = None,
    start: float | None = None,
    direction: int | None = None,
    lane: int = 0,
    speed: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame positions ``(n, 2)`` and headings along a road (optionally turning at a junction)."""
    spec = CLASS_SPECS[category]
    road = road or scene.roads[int(rng.integers(len(scene.roads)))]
    direction = direction if direction is not None else int(rng.choice([-1, 1]))
    speed = speed if speed is not None else float(rng.uniform(*spec.speed))
    speeds = np.clip(speed * np.exp(np.cumsum(rng.normal(0, 0.01, n))), spec.speed[0] * 0.5, spec.speed[1] * 1.2)
    length = float(np.sum(speeds) / 30.0)
    margin = 25.0
    offset = lane_offset(road, category, direction)
    if start is None:
        lo, hi = margin + (length if direction < 0 else 0), scene.extent - margin - (length if direction > 0 else 0)
        start = float(rng.uniform(lo, hi)) if hi > lo else scene.extent / 2
    # heading of travel: along +y for axis 0 / +x for axis 1, flipped when direction < 0
    forward = (np.array([0.0, 1.0]) if road.axis == 0 else np.array([1.0, 0.0])) * direction
    waypoints = [_along(road, start, offset)]
    crossings = [r for r in scene.roads if r.axis != road.axis]
    ahead = [r for r in crossings if 0 < (r.centre - start) * direction < length * 0.8]
    if turn and ahead:
        cross = ahead[0]
        new_dir = int(rng.choice([-1, 1]))
        new_offset = lane_offset(cross, category, new_dir)
        corner = np.empty(2)
        corner[1 - road.axis] = road.centre + offset
        corner[road.axis] = cross.centre + new_offset
        waypoints.append(corner)
        far = corner.copy()
        far[1 - road.axis] += new_dir * scene.extent
        waypoints.append(far)
    else:
        waypoints.append(waypoints[0] + forward * scene.extent)
    path = np.array(waypoints)
    # Dense polyline, corners rounded with a moving average of ~6 m.
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    dense_s = np.arange(0.0, cum[-1], 0.25)
    dense = np.stack([np.interp(dense_s, cum, path[:, k]) for k in range(2)], axis=1)
    radius = 24
    padded = np.concatenate([np.repeat(dense[:1], radius, 0), dense, np.repeat(dense[-1:], radius, 0)])
    kernel = np.ones(2 * radius + 1) / (2 * radius + 1)
    smooth = np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(2)], axis=1)
    seg = np.linalg.norm(np.diff(smooth, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.concatenate([[0.0], np.cumsum(speeds[1:] / 30.0)])
    xy = np.stack([np.interp(s, cum, smooth[:, k]) for k in range(2)], axis=1)
    ahead_xy = np.stack([np.interp(s + 1.0, cum, smooth[:, k]) for k in range(2)], axis=1)
    heading = np.unwrap(np.arctan2(ahead_xy[:, 1] - xy[:, 1], ahead_xy[:, 0] - xy[:, 0]))
    if spec.walkway:  # people sway a little around their path
        xy = xy + np.cumsum(rng.normal(0, 0.01, (n, 2)), axis=0)
    return xy, heading


@dataclass
class Layers:
    """Per-frame image layers the agents are drawn into (linear light)."""

    albedo: np.ndarray  # (H, W, 3)
    emit: np.ndarray  # (H, W, 3)
    light: np.ndarray  # (H, W, 3) local illumination from vehicle lamps


def _fill(canvas: np.ndarray, points: np.ndarray, value: float | tuple) -> None:
    pts = np.round((points - 0.5) * 16).astype(np.int32).reshape(-1, 1, 2)  # continuous → pixel-centre coords
    cv2.fillPoly(canvas, [pts], value, lineType=cv2.LINE_8, shift=4)


def render_agent(agent: Agent, t: int, camera: CameraTrack, layers: Layers, night: bool) -> tuple[np.ndarray | None, tuple]:
    """Draw ``agent`` at frame ``t`` into ``layers``; return its coverage patch and the patch's (y0, x0).

    The agent is rasterised at up to 4× supersampling in a patch around its box and reduced by area
    averaging, so its coverage is exact to a sixteenth of a pixel (boxes and masks agree).
    """
    width, height = camera.size
    uv, depth = camera.project(t, agent.corners(t))
    if np.any(depth <= 0.5) or not np.isfinite(uv).all():
        return None, (0, 0)
    x0, y0 = int(np.floor(uv[:, 0].min())), int(np.floor(uv[:, 1].min()))
    x1, y1 = int(np.ceil(uv[:, 0].max())), int(np.ceil(uv[:, 1].max()))
    cx0, cy0, cx1, cy1 = max(x0, 0), max(y0, 0), min(x1, width), min(y1, height)
    if cx1 <= cx0 or cy1 <= cy0:
        return None, (0, 0)
    ss = int(np.clip(512 // max(cx1 - cx0, cy1 - cy0), 1, 4))
    shape = ((cy1 - cy0) * ss, (cx1 - cx0) * ss)
    local = (uv - [cx0, cy0]) * ss
    hull = cv2.convexHull(local.astype(np.float32)).reshape(-1, 2)
    alpha = np.zeros(shape, np.float32)
    colour = np.zeros((*shape, 3), np.float32)
    _fill(alpha, hull, 1.0)
    _fill(colour, hull, tuple(float(v) for v in agent.body * 0.55))  # sides in shade
    top = local[4:]
    _fill(colour, top, tuple(float(v) for v in agent.roof))
    if agent.category in ("Car", "Van"):  # windscreen and rear window
        front, back = local[4:6], local[6:8]
        _fill(colour, np.array([front[0], front[1], 0.6 * front[1] + 0.4 * back[0], 0.6 * front[0] + 0.4 * back[1]]), (0.02, 0.025, 0.03))
    if ss > 1:
        alpha = cv2.resize(alpha, (cx1 - cx0, cy1 - cy0), interpolation=cv2.INTER_AREA)
        colour = cv2.resize(colour, (cx1 - cx0, cy1 - cy0), interpolation=cv2.INTER_AREA)
    region = (slice(cy0, cy1), slice(cx0, cx1))
    a = alpha[..., None]
    layers.albedo[region] = layers.albedo[region] * (1 - a) + colour  # colour is premultiplied by coverage
    layers.emit[region] *= 1 - a
    if night and agent.headlights:
        _draw_lights(agent, t, camera, layers)
    return alpha, (cy0, cx0)


# Vehicle lamps are directional: the radiance seen from the camera is the lamp's times
# ``housing + (1 - housing) * cos(angle to the lamp's axis) ** lobe`` (head lamps: a narrow forward
# beam; tail lamps: wider). From a UAV looking down the lamps are dim; they glare only when the
# camera is low in front of (or behind) the vehicle.
HEAD_LAMP, TAIL_LAMP = (60.0, 58.0, 50.0), (12.0, 0.6, 0.3)
HEAD_LOBE, TAIL_LOBE = (6.0, 0.03), (2.0, 0.1)
BEAM_COLOUR = np.array([0.2, 0.19, 0.17], np.float32)  # irradiance of one beam trapezoid on the road


def _draw_lights(agent: Agent, t: int, camera: CameraTrack, layers: Layers) -> None:
    front, back = agent.lamp_points(t)
    axis = np.array([np.cos(agent.heading[t]), np.sin(agent.heading[t]), 0.0])
    for points, colour, direction, (lobe, housing) in ((front, HEAD_LAMP, axis, HEAD_LOBE), (back, TAIL_LAMP, -axis, TAIL_LOBE)):
        uv, depth = camera.project(t, points)
        towards = camera.position[t] - points
        cosine = (towards @ direction) / np.linalg.norm(towards, axis=1)
        for (u, v), d, c in zip(uv, depth, cosine):
            if d > 0.5 and np.isfinite(u) and -5 < u < camera.size[0] + 5 and -5 < v < camera.size[1] + 5:
                radius = max(0.12 * camera.focal[t] / d, 0.6)
                seen = tuple(float(k) * (housing + (1 - housing) * max(float(c), 0.0) ** lobe) for k in colour)
                cv2.circle(layers.emit, (int(round(u * 16 - 8)), int(round(v * 16 - 8))), max(int(radius * 16), 8), seen, -1, cv2.LINE_AA, 4)
    # Light cast on the road ahead: three nested trapezoids (irradiance falls off with distance),
    # blurred in proportion to their size on screen so the beam has soft edges.
    length, width, _ = agent.size
    c, s = np.cos(agent.heading[t]), np.sin(agent.heading[t])
    rot = np.array([[c, s], [-s, c]])
    quads = []
    for reach in (7.0, 14.0, 22.0):
        quad = np.array([[length / 2, -width / 2], [length / 2, width / 2], [length / 2 + reach, width / 2 + reach * 0.3], [length / 2 + reach, -width / 2 - reach * 0.3]]) @ rot + agent.xy[t]
        uv, depth = camera.project(t, np.c_[quad, np.zeros(4)])
        if not (np.all(depth > 0.5) and np.isfinite(uv).all()):
            return
        quads.append(uv)
    h, w = layers.light.shape[:2]
    lo, hi = quads[-1].min(axis=0), quads[-1].max(axis=0)
    sigma = 0.1 * float(np.hypot(*(hi - lo))) + 0.5
    pad = int(np.ceil(2.5 * sigma))
    x0, y0 = max(int(np.floor(lo[0])) - pad, 0), max(int(np.floor(lo[1])) - pad, 0)
    x1, y1 = min(int(np.ceil(hi[0])) + pad + 1, w), min(int(np.ceil(hi[1])) + pad + 1, h)
    if x1 <= x0 or y1 <= y0 or (x1 - x0) * (y1 - y0) > 4 * w * h:
        return
    # The beam is smooth (blurred by sigma), so it is blurred on a grid ``step`` times coarser
    # (sigma/step >= 2 cells; drawn at full resolution and area-averaged, so its light is kept)
    # and upsampled; one channel, as its colour is one.
    step = max(1, int(sigma / 2))
    rows, cols = -(-(y1 - y0) // step), -(-(x1 - x0) // step)
    beam, quad_mask = np.zeros((rows * step, cols * step), np.float32), np.zeros((rows * step, cols * step), np.float32)
    for uv in quads:
        quad_mask.fill(0.0)
        _fill(quad_mask, uv - [x0, y0], 1.0)
        beam += quad_mask
    if step > 1:
        beam = cv2.resize(beam, (cols, rows), interpolation=cv2.INTER_AREA)
    beam = cv2.GaussianBlur(beam, (0, 0), sigma / step)
    if step > 1:
        beam = cv2.resize(beam, (cols * step, rows * step), interpolation=cv2.INTER_LINEAR)
    layers.light[y0:y1, x0:x1] += beam[: y1 - y0, : x1 - x0, None] * BEAM_COLOUR  # it lights the road and whatever stands on it
