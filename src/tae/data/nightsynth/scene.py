"""The static world: a procedural town drawn once per sequence into ground-plane textures.

Textures are linear-light float32 arrays over a square of ``extent`` metres at
``texels_per_metre``: ``albedo`` (RGB reflectance), ``lamp`` (street-lamp irradiance on the
ground, RGB, 1 ≈ the centre of a lamp pool), ``emit`` (self-luminous radiance: lamp heads,
neon strips, windows) and ``occluder`` (RGBA: tree canopies and overpasses drawn over targets).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

ASPHALT = (0.075, 0.075, 0.08)
SIDEWALK = (0.26, 0.25, 0.23)
GRASS = (0.05, 0.11, 0.035)
MARKING_WHITE = (0.65, 0.65, 0.62)
MARKING_YELLOW = (0.55, 0.42, 0.08)
PARKING = (0.11, 0.11, 0.115)
CANOPY = (0.035, 0.08, 0.03)
CONCRETE = (0.3, 0.29, 0.27)
LAMP_COLOURS = {"sodium": (1.0, 0.6, 0.25), "led": (0.92, 0.93, 1.0), "warm": (1.0, 0.82, 0.6)}
NEON = ((1.0, 0.15, 0.6), (0.2, 0.5, 1.0), (0.2, 1.0, 0.5), (1.0, 0.9, 0.7), (1.0, 0.4, 0.1))
SIDEWALK_WIDTH = 3.5
LAMP_GRID = 4  # lamp irradiance is smooth: it is kept on a 4× coarser grid
MIP_LEVELS = 4  # texture levels of 1, 2, 4 and 8 texels: a view that minifies the ground reads the level
                # whose texels are about a pixel, as a camera pixel integrates what it sees


@dataclass(frozen=True)
class Road:
    """A straight road across the town: ``axis`` 0 runs along y at ``x = centre``; 1 along x at ``y = centre``."""

    axis: int
    centre: float
    width: float

    @property
    def lanes_per_direction(self) -> int:
        return max(1, int(round(self.width / 7.0)))

    @property
    def lane_width(self) -> float:
        return self.width / (2 * self.lanes_per_direction)


@dataclass
class Scene:
    """The textures plus what the planners need: roads, lamps, parked objects (x, y, heading, class)."""

    extent: float
    texels_per_metre: float
    albedo: np.ndarray
    lamp: np.ndarray
    emit: np.ndarray
    occluder: np.ndarray
    roads: list[Road]
    lamp_height: float
    parked: list[tuple[float, float, float, str]] = field(default_factory=list)

    _pyramids: dict[str, list[np.ndarray]] = field(default_factory=dict, repr=False)

    def lamp_at(self, xy: np.ndarray) -> np.ndarray:
        """Street-lamp irradiance ``(M, 3)`` at world points ``(M, 2)`` (nearest cell, clamped to the town)."""
        ij = np.clip(np.round(np.asarray(xy) * (self.lamp.shape[0] / self.extent)).astype(int), 0, self.lamp.shape[0] - 1)
        return self.lamp[ij[:, 1], ij[:, 0]]

    def pyramid(self, name: str) -> list[np.ndarray]:
        """The mip levels of texture ``name`` (``albedo``, ``emit``, ``occluder``, ``lamp``): each an
        area average of the one before at half the size, made on first use; four channels (an RGB
        texture gets a zero fourth), which OpenCV warps twice as fast as three."""
        if name not in self._pyramids:
            texture = getattr(self, name)
            if texture.shape[2] == 3:
                texture = cv2.cvtColor(texture, cv2.COLOR_RGB2RGBA)
                texture[..., 3] = 0.0
            levels = [texture]
            while len(levels) < MIP_LEVELS and min(levels[-1].shape[:2]) >= 64:
                top = levels[-1]
                levels.append(cv2.resize(top, (top.shape[1] // 2, top.shape[0] // 2), interpolation=cv2.INTER_AREA))
            self._pyramids[name] = levels
        return self._pyramids[name]


def multiscale_noise(rng: np.random.Generator, size: int) -> np.ndarray:
    """Zero-mean texture detail at four scales (≈ 64, 16, 4 and 1 texels), ``(size, size)`` float32."""
    total = np.zeros((size, size), np.float32)
    for cells, weight in ((size // 64, 0.35), (size // 16, 0.25), (size // 4, 0.2), (size, 0.12)):
        small = rng.standard_normal((max(cells, 2), max(cells, 2))).astype(np.float32)
        total += weight * cv2.resize(small, (size, size), interpolation=cv2.INTER_CUBIC)
    return total


def _road_positions(rng: np.random.Generator, extent: float) -> list[tuple[float, float]]:
    positions, pos = [], rng.uniform(10, 40)
    while pos < extent - 10:
        width = float(rng.choice([8.0, 11.0, 14.0, 20.0], p=[0.3, 0.3, 0.25, 0.15]))
        positions.append((pos, width))
        pos += rng.uniform(45, 95) + width
    return positions


class _Painter:
    """Drawing in metres onto the scene textures."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.ppm = scene.texels_per_metre

    def _pts(self, points: np.ndarray) -> np.ndarray:
        return np.round((np.asarray(points, np.float64) * self.ppm - 0.5) * 16).astype(np.int32).reshape(-1, 1, 2)

    def polygon(self, layer: np.ndarray, points: np.ndarray, colour: tuple) -> None:
        cv2.fillPoly(layer, [self._pts(points)], tuple(float(v) for v in colour), lineType=cv2.LINE_AA, shift=4)

    def rect(self, layer: np.ndarray, x0: float, y0: float, x1: float, y1: float, colour: tuple) -> None:
        self.polygon(layer, np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), colour)

    def oriented_rect(self, layer, cx, cy, length, width, heading, colour) -> None:
        c, s = np.cos(heading), np.sin(heading)
        corners = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [length / 2, width / 2]
        self.polygon(layer, corners @ np.array([[c, s], [-s, c]]) + [cx, cy], colour)

    def disc(self, layer: np.ndarray, cx: float, cy: float, radius: float, colour: tuple) -> None:
        centre = tuple(int(v) for v in np.round((np.array([cx, cy]) * self.ppm - 0.5) * 16))
        cv2.circle(layer, centre, max(int(radius * self.ppm * 16), 8), tuple(float(v) for v in colour), -1, cv2.LINE_AA, shift=4)


def _road_rect(road: Road, extent: float, margin: float = 0.0) -> tuple[float, float, float, float]:
    half = road.width / 2 + margin
    if road.axis == 0:
        return road.centre - half, 0.0, road.centre + half, extent
    return 0.0, road.centre - half, extent, road.centre + half


def build_scene(rng: np.random.Generator, extent: float, texture_size: int) -> Scene:
    """A town of crossing roads with lane markings, crossings, sidewalks, blocks of roofs, parking lots and parks."""
    size = texture_size
    ppm = size / extent
    albedo = np.empty((size, size, 3), np.float32)
    albedo[:] = GRASS
    scene = Scene(
        extent=extent,
        texels_per_metre=ppm,
        albedo=albedo,
        lamp=np.zeros((size // LAMP_GRID, size // LAMP_GRID, 3), np.float32),
        emit=np.zeros((size, size, 3), np.float32),
        occluder=np.zeros((size, size, 4), np.float32),
        roads=[],
        lamp_height=float(rng.uniform(5, 9)),
    )
    paint = _Painter(scene)
    xs = _road_positions(rng, extent)
    ys = _road_positions(rng, extent)
    scene.roads = [Road(0, x, w) for x, w in xs] + [Road(1, y, w) for y, w in ys]
    # Blocks between roads: roofs, parking lots or parks.
    edges_x = [0.0] + [v for x, w in xs for v in (x - w / 2 - SIDEWALK_WIDTH, x + w / 2 + SIDEWALK_WIDTH)] + [extent]
    edges_y = [0.0] + [v for y, w in ys for v in (y - w / 2 - SIDEWALK_WIDTH, y + w / 2 + SIDEWALK_WIDTH)] + [extent]
    for x0, x1 in zip(edges_x[::2], edges_x[1::2]):
        for y0, y1 in zip(edges_y[::2], edges_y[1::2]):
            if x1 - x0 > 6 and y1 - y0 > 6:
                _fill_block(rng, scene, paint, x0 + 1.5, y0 + 1.5, x1 - 1.5, y1 - 1.5)
    for road in scene.roads:  # sidewalks first, then all carriageways over them
        paint.rect(albedo, *_road_rect(road, extent, SIDEWALK_WIDTH), SIDEWALK)
    for road in scene.roads:
        paint.rect(albedo, *_road_rect(road, extent), ASPHALT)
    for road in scene.roads:
        _markings(scene, paint, road, xs if road.axis == 1 else ys)
    _tiles(scene)
    noise = multiscale_noise(rng, size)
    albedo *= np.clip(1.0 + 0.8 * noise, 0.3, 2.2)[..., None]
    np.clip(albedo, 0.0, 0.9, out=albedo)
    lamp_colour = np.array(LAMP_COLOURS[str(rng.choice(list(LAMP_COLOURS)))], np.float32)
    for road in scene.roads:
        _street_lamps(rng, scene, paint, road, lamp_colour)
    return scene


def _tiles(scene: Scene) -> None:
    """Paving joints on sidewalks: a fine grid darkens light-grey areas only."""
    size = scene.albedo.shape[0]
    step = max(int(round(1.2 * scene.texels_per_metre)), 3)
    grid = np.ones(size, np.float32)
    grid[::step] = 0.75
    joints = np.minimum.outer(grid, grid)
    light = scene.albedo.mean(axis=2) > 0.2
    scene.albedo[light] *= joints[light][:, None]


def _markings(scene: Scene, paint: _Painter, road: Road, crossing: list[tuple[float, float]]) -> None:
    ext, a = scene.extent, road.axis
    along = np.arange(0.0, ext, 9.0)

    def segment(offset: float, start: float, stop: float, line_width: float, colour: tuple) -> None:
        c = road.centre + offset
        if a == 0:
            paint.rect(scene.albedo, c - line_width / 2, start, c + line_width / 2, stop, colour)
        else:
            paint.rect(scene.albedo, start, c - line_width / 2, stop, c + line_width / 2, colour)

    if road.lanes_per_direction > 1:
        segment(0.0, 0.0, ext, 0.3, MARKING_YELLOW)
    for k in range(1, road.lanes_per_direction):
        for side in (-1, 1):
            for s in along:
                segment(side * k * road.lane_width, s, s + 4.0, 0.18, MARKING_WHITE)
    if road.lanes_per_direction == 1:
        for s in along:
            segment(0.0, s, s + 4.0, 0.18, MARKING_WHITE)
    for side in (-1, 1):
        segment(side * (road.width / 2 - 0.4), 0.0, ext, 0.15, MARKING_WHITE)
    # Zebra crossings just before each junction, and a clean junction box.
    for centre, width in crossing:
        for side in (-1, 1):
            start = centre + side * (width / 2 + 1.0) - (4.0 if side < 0 else 0.0)
            for k in np.arange(-road.width / 2 + 0.6, road.width / 2 - 0.6, 1.0):
                segment(k + 0.25, start, start + 4.0, 0.5, MARKING_WHITE)
        if a == 0:
            paint.rect(scene.albedo, road.centre - road.width / 2, centre - width / 2, road.centre + road.width / 2, centre + width / 2, ASPHALT)
        else:
            paint.rect(scene.albedo, centre - width / 2, road.centre - road.width / 2, centre + width / 2, road.centre + road.width / 2, ASPHALT)


def _fill_block(rng: np.random.Generator, scene: Scene, paint: _Painter, x0: float, y0: float, x1: float, y1: float) -> None:
    kind = rng.choice(["buildings", "parking", "park"], p=[0.5, 0.25, 0.25])
    if kind == "buildings":
        for _ in range(int(rng.integers(1, 5))):
            w, h = rng.uniform(10, max(x1 - x0, 11)), rng.uniform(10, max(y1 - y0, 11))
            bx, by = rng.uniform(x0, max(x1 - w, x0 + 0.1)), rng.uniform(y0, max(y1 - h, y0 + 0.1))
            bx1, by1 = min(bx + w, x1), min(by + h, y1)
            grey = rng.uniform(0.08, 0.4)
            tint = rng.uniform(0.85, 1.15, 3) * grey
            paint.rect(scene.albedo, bx, by, bx1, by1, tuple(0.6 * tint))  # parapet
            paint.rect(scene.albedo, bx + 0.6, by + 0.6, bx1 - 0.6, by1 - 0.6, tuple(tint))
            for _ in range(int(rng.integers(0, 6))):  # rooftop units
                ux, uy = rng.uniform(bx + 1, max(bx1 - 3, bx + 1.1)), rng.uniform(by + 1, max(by1 - 3, by + 1.1))
                paint.rect(scene.albedo, ux, uy, ux + rng.uniform(1, 3), uy + rng.uniform(1, 3), tuple(rng.uniform(0.15, 0.5, 3)))
            if rng.random() < 0.6:  # a lit sign or neon strip along one roof edge
                colour = np.array(NEON[int(rng.integers(len(NEON)))]) * rng.uniform(3, 12)
                if rng.random() < 0.5:
                    paint.rect(scene.emit, bx, by, bx1, by + 0.8, tuple(colour))
                else:
                    paint.rect(scene.emit, bx, by, bx + 0.8, by1, tuple(colour))
            for _ in range(int(rng.poisson(2))):  # skylights and rooftop lamps
                paint.disc(scene.emit, rng.uniform(bx, bx1), rng.uniform(by, by1), 0.4, tuple([rng.uniform(2, 8)] * 3))
    elif kind == "parking":
        paint.rect(scene.albedo, x0, y0, x1, y1, PARKING)
        horizontal = (x1 - x0) > (y1 - y0)
        rows = np.arange(y0 + 3, y1 - 3, 12.0) if horizontal else np.arange(x0 + 3, x1 - 3, 12.0)
        for r in rows:
            stalls = np.arange(x0 + 1, x1 - 2.5, 2.7) if horizontal else np.arange(y0 + 1, y1 - 2.5, 2.7)
            for s in stalls:
                if horizontal:
                    paint.rect(scene.albedo, s, r, s + 0.12, r + 5.0, MARKING_WHITE)
                else:
                    paint.rect(scene.albedo, r, s, r + 5.0, s + 0.12, MARKING_WHITE)
                if rng.random() < 0.55:
                    cx, cy = (s + 1.35, r + 2.5) if horizontal else (r + 2.5, s + 1.35)
                    heading = np.pi / 2 if horizontal else 0.0
                    _parked_car(rng, scene, paint, cx, cy, heading)
        for _ in range(int(rng.integers(0, 3))):  # floodlights
            _lamp_pool(scene, rng.uniform(x0, x1), rng.uniform(y0, y1), 12.0, np.array([1.0, 0.95, 0.85]) * rng.uniform(0.4, 1.0))
    else:
        for _ in range(int(rng.integers(1, 3))):  # walkways through the park
            if rng.random() < 0.5:
                y = rng.uniform(y0, y1)
                paint.rect(scene.albedo, x0, y - 1.2, x1, y + 1.2, SIDEWALK)
            else:
                x = rng.uniform(x0, x1)
                paint.rect(scene.albedo, x - 1.2, y0, x + 1.2, y1, SIDEWALK)
        area = (x1 - x0) * (y1 - y0)
        for _ in range(int(rng.poisson(area / 120))):
            add_tree(scene, rng, rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(1.8, 4.0))


def _parked_car(rng: np.random.Generator, scene: Scene, paint: _Painter, cx: float, cy: float, heading: float) -> None:
    colour = np.array([(0.7, 0.7, 0.7), (0.03, 0.03, 0.03), (0.35, 0.36, 0.38), (0.45, 0.05, 0.04), (0.05, 0.1, 0.35)][int(rng.integers(5))])
    colour = colour * rng.uniform(0.8, 1.1)
    cls = "Van" if rng.random() < 0.15 else "Car"
    length = 5.0 if cls == "Van" else 4.4
    paint.oriented_rect(scene.albedo, cx, cy, length, 1.8, heading, tuple(colour))
    c, s = np.cos(heading), np.sin(heading)
    paint.oriented_rect(scene.albedo, cx + 0.6 * c, cy + 0.6 * s, 1.0, 1.5, heading, (0.02, 0.025, 0.03))
    scene.parked.append((cx, cy, heading, cls))


def add_tree(scene: Scene, rng: np.random.Generator, cx: float, cy: float, radius: float) -> None:
    """A tree canopy in the occluder layer (and its darker shadow on the ground)."""
    paint = _Painter(scene)
    colour = np.array(CANOPY) * rng.uniform(0.6, 1.5)
    paint.disc(scene.occluder, cx, cy, radius, (*colour, 1.0))
    for _ in range(4):  # lumpy outline
        paint.disc(scene.occluder, cx + rng.normal(0, radius / 3), cy + rng.normal(0, radius / 3), radius * 0.6, (*(colour * 1.2), 1.0))


def add_overpass(scene: Scene, centre: np.ndarray, direction: np.ndarray, width: float) -> None:
    """A bridge deck of ``width`` metres crossing the point ``centre`` perpendicular to ``direction``."""
    paint = _Painter(scene)
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    n = np.array([-d[1], d[0]])
    span = scene.extent
    corners = np.array([centre + n * span - d * width / 2, centre + n * span + d * width / 2, centre - n * span + d * width / 2, centre - n * span - d * width / 2])
    paint.polygon(scene.occluder, corners, (*CONCRETE, 1.0))
    for side in (-1, 1):  # parapets and a lamp row on the deck
        edge = centre + side * d * (width / 2 - 0.3)
        paint.polygon(scene.occluder, np.array([edge + n * span - d * 0.3, edge + n * span + d * 0.3, edge - n * span + d * 0.3, edge - n * span - d * 0.3]), (0.15, 0.15, 0.15, 1.0))
    for k in np.arange(-span, span, 30.0):
        p = centre + n * k
        _lamp_pool(scene, p[0], p[1], 6.0, np.array([1.0, 0.85, 0.6]) * 0.8)


# Street and flood lights are not bare point sources: their optics (a "batwing" distribution) send
# more light to wide angles, as road-lighting standards ask for uniform illuminance between poles,
# and cut it off towards the horizon. Intensity I(θ) ∝ (1 + BATWING·tan²θ), tapered to none at
# tanθ = CUT_OFF (76°): the ground irradiance is E(u) ∝ (1 + BATWING·u²)(1 + u²)^(-3/2)(1 - u²/CUT_OFF²)²
# with u = r/h, 1 at the pool centre.
BATWING = 1.0
CUT_OFF = 4.0


def _lamp_pool(scene: Scene, x: float, y: float, height: float, colour: np.ndarray) -> None:
    """Add one lamp's ground irradiance around (x, y), ``height`` metres up (see BATWING)."""
    size = scene.lamp.shape[0]
    ppm = size / scene.extent
    reach = int(CUT_OFF * height * ppm)
    cx, cy = x * ppm, y * ppm
    i0, i1 = max(int(cy) - reach, 0), min(int(cy) + reach + 1, size)
    j0, j1 = max(int(cx) - reach, 0), min(int(cx) + reach + 1, size)
    if i0 >= i1 or j0 >= j1:
        return
    yy = (np.arange(i0, i1, dtype=np.float32) + 0.5 - cy)[:, None] / (height * ppm)
    xx = (np.arange(j0, j1, dtype=np.float32) + 0.5 - cx)[None, :] / (height * ppm)
    u2 = xx * xx + yy * yy
    q = 1.0 + u2
    taper = np.square(np.clip(1.0 - u2 * np.float32(1.0 / CUT_OFF**2), 0.0, 1.0))
    falloff = (1.0 + np.float32(BATWING) * u2) * taper / (q * np.sqrt(q))
    scene.lamp[i0:i1, j0:j1] += falloff[..., None] * colour.astype(np.float32)


def _street_lamps(rng: np.random.Generator, scene: Scene, paint: _Painter, road: Road, colour: np.ndarray) -> None:
    spacing = rng.uniform(22, 40)
    for side in (-1, 1):
        for s in np.arange(rng.uniform(0, spacing), scene.extent, spacing):
            if rng.random() < 0.12:  # a dead lamp leaves a dark gap
                continue
            offset = road.centre + side * (road.width / 2 + 0.8)
            x, y = (offset, s) if road.axis == 0 else (s, offset)
            strength = rng.uniform(0.6, 1.6)
            _lamp_pool(scene, x, y, scene.lamp_height, colour * strength)
            paint.disc(scene.emit, x, y, 0.5, tuple(colour * 60.0 * strength))
