"""One sequence: plan the world, the target, distractors and camera, then render every frame."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tae.data.nightsynth.attributes import Track
from tae.data.nightsynth.camera import REFERENCE_WIDTH, CameraEvents, CameraTrack, plan_camera
from tae.data.nightsynth.night import (
    LUMA,
    NightParams,
    auto_exposure,
    bloom,
    camera_jpeg,
    decode_jpeg,
    encode_srgb,
    expose,
    illumination_track,
    metered_luma,
    next_exposure,
    sample_night,
    tone_table,
)
from tae.data.nightsynth.presets import CATEGORIES, Preset
from tae.data.nightsynth.scene import LAMP_GRID, Scene, add_overpass, add_tree, build_scene
from tae.data.nightsynth.targets import CLASS_SPECS, Agent, Layers, make_agent, plan_route, render_agent

DAYLIGHT = 1.1  # exposure of the normal-light frame (albedo 0.9 → near white)
SKY_DAY = (0.35, 0.5, 0.8)
LIGHT_MAP_SCALE = 0.5  # light-map value 1 (sRGB 255) = twice a lamp-pool centre
MAX_ATTEMPTS = 30
EVENTS = ("zoom", "turn", "rotate", "fast", "overpass", "trees", "lag", "same_class", "crowd", "light_change")


@dataclass
class Frame:
    """Everything rendered for one frame."""

    high: np.ndarray
    light: np.ndarray
    target_alpha: np.ndarray  # (H, W) coverage of the target, before occlusion
    visible: float
    illumination: float
    # The two night shots as stored: the camera's own JPEG files (camera processing on; written as
    # they are, not re-encoded), else the sensor's 8-bit output.
    night_stored: np.ndarray | bytes
    low2_stored: np.ndarray | bytes

    @property
    def night(self) -> np.ndarray:
        """The night frame as every reader decodes it."""
        return _pixels(self.night_stored)

    @property
    def low2(self) -> np.ndarray:
        return _pixels(self.low2_stored)


def _pixels(stored: np.ndarray | bytes) -> np.ndarray:
    return decode_jpeg(stored) if isinstance(stored, bytes) else stored


def initial_size(rng: np.random.Generator, width: int) -> float:
    """First-box √(w·h) in pixels: log-normal, median 100 px at 1080p-equivalent (UAVDark135's first
    boxes: median 104, 10th percentile 44), within 48-320 px (12-80 px at 480×270)."""
    return float(np.clip(np.exp(rng.normal(np.log(100.0), 0.5)), 48.0, 320.0)) * width / REFERENCE_WIDTH


class SequenceRenderer:
    """A planned sequence (scene, agents, camera, night) that renders frame ``t`` on demand.

    All randomness comes from ``seed`` and ``index``, so a sequence is the same whatever process
    renders it.
    """

    def __init__(self, preset: Preset, seed: int, index: int, category: str, length: int) -> None:
        if category not in CLASS_SPECS:
            raise ValueError(f"unknown category {category!r} (known: {', '.join(CATEGORIES)})")
        rng = np.random.default_rng([seed, index])
        # The night (light, sensor, camera processing) has its own stream: changing the night model
        # leaves every scene, route and camera path as it is, so their effects can be compared.
        self.night_seed = [seed, index, 1]
        self.size = (preset.width, preset.height)
        self.category = category
        self.n = length
        for _attempt in range(MAX_ATTEMPTS):  # re-plan until the target starts fully in view and visible
            self._plan(rng, preset)
            if self._first_frame_ok():
                break
        else:
            raise RuntimeError(f"NightSynth could not place a visible {category} in sequence {index} (seed {seed})")
        self.exposure: list[float] | None = None  # per frame, set by auto-exposure as frames are rendered
        self._metered = 0.0
        self.noise_seed = int(rng.integers(2**30))
        self.tone_table = tone_table(self.night_params)

    def _plan(self, rng: np.random.Generator, preset: Preset) -> None:
        n, category = self.n, self.category
        spec = CLASS_SPECS[category]
        events = {k: bool(rng.random() < getattr(preset, f"p_{k}")) for k in EVENTS}
        self.events = events
        speed = float(rng.uniform(*spec.speed))
        # The town holds the route (its speed drifts by at most ~30 % over a sequence) with room
        # around it for the view and the traffic.
        travel = speed * 1.3 * n / 30.0
        extent = float(np.clip(travel + 160, 200, preset.texture_size / 3))  # at least 3 texels per metre
        self.scene = scene = build_scene(rng, extent, preset.texture_size)
        road = scene.roads[int(rng.integers(len(scene.roads)))]
        direction = int(rng.choice([-1, 1]))
        xy, heading = plan_route(rng, scene, category, n, events["turn"], road=road, direction=direction, speed=speed)
        self.target = make_agent(rng, category, xy, heading)
        start = float(xy[0][1 - road.axis])
        self.others = self._distractors(rng, scene, road, direction, start, n, events)
        clear = self.target.size[0] + 4.0  # occluders stay this far from where the target starts
        if events["overpass"]:
            t = int(rng.integers(n // 3, max(2 * n // 3, n // 3 + 1)))
            width = self.target.size[0] + float(rng.uniform(3, 8))  # the deck hides the target for a moment
            if np.linalg.norm(xy[t] - xy[0]) > width / 2 + clear:
                add_overpass(scene, xy[t], np.array([np.cos(heading[t]), np.sin(heading[t])]), width)
        if events["trees"]:
            for _ in range(int(rng.integers(1, 4))):
                t = int(rng.integers(n // 4, n))
                radius = float(rng.uniform(0.4, 0.8) * np.sqrt(self.target.size[0] * self.target.size[1]) + 1.0)
                centre = xy[t] + rng.normal(0, 0.6, 2)
                if np.linalg.norm(centre - xy[0]) > 1.6 * radius + clear:
                    add_tree(scene, rng, *centre, radius)
        self.occluded = bool(scene.occluder[..., 3].max() > 0)  # else its (empty) texture need not be warped
        camera_events = CameraEvents(events["zoom"], events["rotate"], events["fast"], events["lag"])
        self.camera = plan_camera(rng, xy, self.size, initial_size(rng, preset.width), self._box_size, camera_events)
        night_rng = np.random.default_rng(self.night_seed)
        self.night_params: NightParams = sample_night(night_rng, n, events["light_change"], preset.camera_processing)
        self.ambient_scale, self.lamp_scale = illumination_track(night_rng, self.night_params, n)
        self.parked = np.array([[p[0], p[1]] for p in scene.parked]).reshape(-1, 2)
        self.parked_class = [p[3] for p in scene.parked]

    def _first_frame_ok(self) -> bool:
        box = self.full_box(self.camera, self.target, 0)
        w, h = self.size
        if not np.isfinite(box).all() or box[0] < 1 or box[1] < 1 or box[0] + box[2] > w - 1 or box[1] + box[3] > h - 1:
            return False
        self.exposure, self.tone_table, self.noise_seed = [1.0], tone_table(self.night_params), 0
        return self.render(0).visible > 0.97

    def _box_size(self, camera: CameraTrack, t: int) -> float:
        box = self.full_box(camera, self.target, t)
        return float(np.sqrt(box[2] * box[3])) if np.isfinite(box).all() else 1.0

    @staticmethod
    def full_box(camera: CameraTrack, agent: Agent, t: int) -> np.ndarray:
        uv, depth = camera.project(t, agent.corners(t))
        if np.any(depth <= 0.5) or not np.isfinite(uv).all():
            return np.full(4, np.nan)
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        return np.array([lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]])

    def _distractors(self, rng, scene: Scene, road, direction: int, start: float, n: int, events: dict) -> list[Agent]:
        others: list[Agent] = []

        def add(category: str, along: float, dirn: int, lane: int, speed: float | None = None) -> None:
            xy, heading = plan_route(rng, scene, category, n, False, road=road, start=start + along, direction=dirn, lane=lane, speed=speed)
            others.append(make_agent(rng, category, xy, heading))

        vehicle_classes = [c for c in CATEGORIES if not CLASS_SPECS[c].walkway]
        if events["same_class"]:
            speed = float(np.linalg.norm(self.target.xy[-1] - self.target.xy[0]) * 30 / max(n - 1, 1))
            for _ in range(int(rng.integers(1, 3))):
                add(self.category, direction * rng.uniform(3, 12) * rng.choice([-1, 1]), direction, int(rng.integers(0, 2)), speed * rng.uniform(0.9, 1.1))
        if events["crowd"]:
            for _ in range(int(rng.integers(4, 7))):
                category = str(rng.choice(["People", "Bicycle", "Motor"] if CLASS_SPECS[self.category].walkway or CLASS_SPECS[self.category].kerb else vehicle_classes))
                add(category, rng.uniform(-12, 12), direction * int(rng.choice([-1, 1])), int(rng.integers(0, 3)))
        for _ in range(int(rng.integers(2, 6))):  # ordinary traffic on the same road
            category = str(rng.choice(list(CATEGORIES), p=_traffic_mix()))
            add(category, rng.uniform(-60, 60), int(rng.choice([-1, 1])), int(rng.integers(0, 3)))
        return others

    def track_and_frames(self):
        """Yield ``Frame`` for every t; afterwards ``self.track`` holds the per-frame target quantities."""
        n = self.n
        boxes = np.full((n, 4), np.nan)
        visible = np.ones(n)
        illumination = np.zeros(n)
        neighbours = np.zeros(n, int)
        same = np.zeros(n, int)
        for t in range(n):
            frame = self.render(t)
            boxes[t] = self.full_box(self.camera, self.target, t)
            visible[t] = frame.visible
            illumination[t] = frame.illumination
            neighbours[t], same[t] = self._neighbours(t, boxes[t])
            yield frame
        self.track = Track(
            boxes=boxes,
            frame_size=self.size,
            visible=visible,
            illumination=illumination,
            neighbours=neighbours,
            same_class=same,
            camera_yaw=self.camera.yaw.copy(),
            view_azimuth=self.target.heading - self.camera.yaw,
        )

    def _neighbours(self, t: int, box: np.ndarray) -> tuple[int, int]:
        if not np.isfinite(box).all():
            return 0, 0
        centres = [a.xy[t] for a in self.others] + list(self.parked)
        classes = [a.category for a in self.others] + self.parked_class
        if not centres:
            return 0, 0
        uv, depth = self.camera.project(t, np.c_[np.array(centres), np.zeros(len(centres))])
        dist = np.linalg.norm(uv - (box[:2] + box[2:] / 2), axis=1)
        near = np.nan_to_num(dist, nan=np.inf) < 3 * np.sqrt(box[2] * box[3])
        return int(near.sum()), int(sum(1 for k, c in zip(near, classes) if k and c == self.category))

    def render(self, t: int) -> Frame:
        """Render frame ``t`` (clean, two night shots, light map) and measure the target's visibility."""
        w, h = self.size
        cam, scene = self.camera, self.scene
        hom = cam.ground_homography(t, scene.texels_per_metre)
        horizon = int(np.clip(np.ceil(cam.horizon_row(t) + 2), 0, h))  # rows above it see the sky
        albedo, emit = (cv2.cvtColor(warp_ground(scene.pyramid(name), hom, (w, h), horizon), cv2.COLOR_RGBA2RGB)
                        for name in ("albedo", "emit"))
        occluder = [warp_ground(scene.pyramid("occluder"), hom, (w, h), horizon)] if self.occluded else []
        # Lamp irradiance is smooth: warped from its coarse grid at half resolution, then upsampled.
        half = np.diag([0.5, 0.5, 1.0]) @ hom
        lamp = warp_ground(scene.pyramid("lamp"), half, (w // 2, h // 2), horizon // 2, LAMP_GRID)
        lamp = cv2.resize(cv2.cvtColor(lamp, cv2.COLOR_RGBA2RGB), (w, h), interpolation=cv2.INTER_LINEAR)
        lamp[:horizon] = 0.0
        layers = Layers(albedo=albedo, emit=emit, light=np.zeros_like(albedo))
        agents = [self.target] + self.others
        depth = [float(cam.project(t, np.c_[a.xy[t : t + 1], [[0.0]]])[1][0]) for a in agents]
        target_alpha = np.zeros((h, w), np.float32)
        over = np.zeros((h, w), np.float32)  # coverage of whatever is drawn in front of the target
        target_region = None
        for k in np.argsort(depth)[::-1]:
            alpha, (y0, x0) = render_agent(agents[k], t, cam, layers, night=True)
            if alpha is None:
                continue
            region = (slice(y0, y0 + alpha.shape[0]), slice(x0, x0 + alpha.shape[1]))
            if k == 0:
                target_alpha[region] = alpha
                target_region = region
            elif target_region is not None:
                over[region] = 1 - (1 - over[region]) * (1 - alpha)
        albedo, emit, local = layers.albedo, layers.emit, layers.light
        cover = cv2.extractChannel(occluder[0], 3) if occluder else None
        if cover is not None and cover.max() > 0:  # trees or a bridge in view: they cover the ground, the lights and the agents
            keep = 1 - cover
            keep3 = cv2.merge([keep, keep, keep])
            albedo *= keep3
            albedo += cv2.cvtColor(occluder[0], cv2.COLOR_RGBA2RGB)  # drawn anti-aliased, area-averaged over 0: colour × coverage
            emit *= keep3
            local *= keep3
            over = 1 - (1 - over) * keep
        visible = 0.0
        if target_region is not None and target_alpha[target_region].sum() > 0:
            roi = target_alpha[target_region]
            visible = float((roi * (1 - over[target_region])).sum() / roi.sum())
        p = self.night_params
        ambient = np.array(p.ambient_colour, np.float32) * np.float32(self.ambient_scale[t] * p.ambient)  # float32, as every layer
        glow = bloom(emit, p.bloom, w)
        sources = lamp  # local sources' irradiance, reused in place: lamps (scaled) + vehicle lamps
        sources *= np.float32(self.lamp_scale[t])
        sources += local
        radiance = sources + ambient
        radiance *= albedo
        radiance += emit
        radiance += glow
        radiance[:horizon] += (ambient * 0.3)[None, None, :]
        if self.exposure is None:  # the first frame: auto-exposure settles on it before recording starts
            self.exposure = [auto_exposure(radiance, p)]
        elif t == len(self.exposure):  # later frames: the running auto-exposure, metered on the last frame
            self.exposure.append(next_exposure(self.exposure[-1], self._metered, p))
        exposure = self.exposure[t]
        self._metered = metered_luma(radiance, exposure, p, self.tone_table)
        night = expose(radiance, exposure, p, self.noise_seed + 2 * t, self.tone_table)
        low2 = expose(radiance, exposure * p.second_exposure, p, self.noise_seed + 2 * t + 1, self.tone_table)
        if p.processing is not None:
            night, low2 = camera_jpeg(night, p.processing), camera_jpeg(low2, p.processing)
        albedo *= np.float32(DAYLIGHT)
        high = encode_srgb(albedo)
        high[:horizon] = encode_srgb(np.array(SKY_DAY, np.float32))
        sources += emit
        sources += glow
        sources *= np.float32(LIGHT_MAP_SCALE)
        light = encode_srgb(sources)
        target_lamp = float(scene.lamp_at(self.target.xy[t : t + 1])[0] @ LUMA)
        illumination = float(ambient @ LUMA + self.lamp_scale[t] * target_lamp)
        return Frame(high, light, target_alpha, visible, illumination, night, low2)


def warp_ground(levels: list[np.ndarray], hom: np.ndarray, size: tuple[int, int], top: int, cell: float = 1.0) -> np.ndarray:
    """The ground texture seen through ``hom`` (texture units → image pixels) in a ``size`` image,
    rows from ``top`` down (rows above are 0); beyond its edge the town continues mirrored, so high,
    oblique views see no border.

    ``levels`` is the texture's mip pyramid, level 0's texels ``cell`` texture units wide. The camera
    has no roll, so every image row sees the ground at one distance: each band of rows reads the level
    whose texels are nearest its pixels' footprint on the ground (the geometric mean of its sides).
    """
    w, h = size
    out = np.zeros((h, w, levels[0].shape[2]), np.float32)
    if top >= h:
        return out
    rows = np.arange(top, h, dtype=np.float64)
    inv = np.linalg.inv(hom)
    points = np.stack([np.full_like(rows, w / 2), rows, np.ones_like(rows)])
    corners = [inv @ (points + shift[:, None]) for shift in (np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))]
    ground = [c[:2] / c[2] for c in corners]
    dx, dy = ground[1] - ground[0], ground[2] - ground[0]
    footprint = np.sqrt(np.abs(dx[0] * dy[1] - dx[1] * dy[0])) / cell
    level = np.clip(np.floor(np.log2(np.maximum(footprint, 1e-9)) + 0.5), 0, len(levels) - 1).astype(int)
    starts = np.flatnonzero(np.diff(level, prepend=-1))
    for begin, end in zip(starts, [*starts[1:], len(rows)]):
        texel = cell * 2.0 ** level[begin]
        y0, y1 = top + int(begin), top + int(end)
        to_level = np.array([[texel, 0, 0.5 * texel - 0.5], [0, texel, 0.5 * texel - 0.5], [0, 0, 1.0]])
        band = np.array([[1, 0, 0], [0, 1, -y0], [0, 0, 1.0]]) @ hom @ to_level
        out[y0:y1] = cv2.warpPerspective(levels[level[begin]], band, (w, y1 - y0), flags=cv2.INTER_LINEAR,
                                         borderMode=cv2.BORDER_REFLECT_101).reshape(y1 - y0, w, -1)
    return out


def _traffic_mix() -> list[float]:
    weights = np.array([3, 1, 1, 1, 1, 1, 2, 6, 1.5], float)
    return list(weights / weights.sum())
