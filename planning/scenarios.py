"""Seeded benchmark scenes for the planners, as plain dicts in the scene-file format.

Each generator returns a dict with exactly the keys of the scene file described in
``ARCHITECTURE.md`` ("Scene file") plus ``"name"``: ``bounds{min,max}``, ``start``, ``goal``,
``vehicle{radius_m}`` and ``obstacles`` (``box`` with ``center``, ``size``, ``yaw_deg``;
vertical ``cylinder`` with ``center`` (middle of the axis), ``radius``, ``height``; ``sphere``
with ``center``, ``radius``). Coordinates are world ENU metres (x east, y north, z up),
rounded to 0.1 mm; every number is a plain Python ``float`` so the dict is
JSON-serialisable as it is.

Every scene keeps these promises, by construction rather than by checking afterwards:

- start and goal are at least ``VEHICLE_RADIUS_M + ENDPOINT_CLEARANCE_M`` (1.35 m) from
  every obstacle surface and at least ``ENDPOINT_CLEARANCE_M`` (1.0 m) inside the bounds;
- a path exists whose centre stays at least ``VEHICLE_RADIUS_M + PATH_CLEARANCE_M``
  (0.95 m) from every obstacle surface, inside the bounds (the passages the argument below
  relies on are wider than 2 × 0.95 m, with a margin for a coarse grid search);
- every obstacle lies inside the bounds.

The families ``thesis-2d`` and ``thesis-3d`` follow the test layouts of the thesis the
project is built from (SEED.md §2: "5 obstacles organised to block as much as possible of
the straight line between start and goal"); ``forest`` follows the random-pillar forests of
EGO-Planner (Zhou et al., "EGO-Planner: An ESDF-free Gradient-based Local Planner for
Quadrotors", RA-L 2021); the others are the classic traps of potential-field planners
(a U-shaped pocket, a window, a goal beside an obstacle) and a primitive outcrop face.

Examples
--------
>>> from planning.scenarios import FAMILIES, generate
>>> scene = generate("u-trap", 3)
>>> scene["name"]
'u-trap-003'
>>> generate("u-trap", 3) == scene
True
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

__all__ = [
    "ENDPOINT_CLEARANCE_M",
    "FAMILIES",
    "PATH_CLEARANCE_M",
    "VEHICLE_RADIUS_M",
    "generate",
]

# The benchmark's definition (not tuning knobs): the vehicle every scene is made for, the
# clearance a path through every scene can keep, and the clearance of the start and goal.
VEHICLE_RADIUS_M: Final[float] = 0.35
"""Radius of the vehicle every scene is built for [m]."""
PATH_CLEARANCE_M: Final[float] = 0.6
"""Distance from the vehicle surface to every obstacle a path through every scene can keep [m]."""
ENDPOINT_CLEARANCE_M: Final[float] = 1.0
"""Distance from the vehicle surface to every obstacle at the start and the goal [m]; also
the minimum distance of the start and goal inside the bounds."""

FAMILIES: Final[tuple[str, ...]] = (
    "thesis-2d",
    "thesis-3d",
    "forest",
    "dense-forest",
    "u-trap",
    "window",
    "goal-beside-obstacle",
    "outcrop",
)
"""Names of the scene families, in the order they are documented."""

Obstacle = dict[str, Any]
_Vec = Sequence[float] | np.ndarray


@dataclass(frozen=True)
class _Layout:
    """A scene before it is named: bounds, endpoints and obstacles, world ENU metres."""

    bounds_min: tuple[float, float, float]
    bounds_max: tuple[float, float, float]
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    obstacles: list[Obstacle]


def generate(family: str, seed: int) -> dict[str, Any]:
    """Generate one benchmark scene.

    Parameters
    ----------
    family : str
        One of ``FAMILIES``.
    seed : int
        Non-negative seed. The same ``(family, seed)`` always gives an identical dict; the
        family name is mixed into the seed, so families do not share random streams.

    Returns
    -------
    dict
        Scene-file dict with keys ``name`` (``f"{family}-{seed:03d}"``), ``bounds``,
        ``start``, ``goal``, ``vehicle`` and ``obstacles``; world ENU metres.

    Raises
    ------
    ValueError
        If ``family`` is not one of ``FAMILIES`` (the message lists them) or ``seed`` is not
        a non-negative integer.
    """
    if family not in _GENERATORS:
        raise ValueError(
            f"unknown scene family {family!r}; valid families are: {', '.join(FAMILIES)}"
        )
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng([int(seed), zlib.crc32(family.encode("utf-8"))])
    layout = _GENERATORS[family](rng)
    return {
        "name": f"{family}-{int(seed):03d}",
        "bounds": {
            "min": [math.floor(round(v * 1e4, 6)) / 1e4 for v in layout.bounds_min],
            "max": [math.ceil(round(v * 1e4, 6)) / 1e4 for v in layout.bounds_max],
        },
        "start": _rounded(layout.start),
        "goal": _rounded(layout.goal),
        "vehicle": {"radius_m": VEHICLE_RADIUS_M},
        "obstacles": layout.obstacles,
    }


# --------------------------------------------------------------------------------------
# Obstacle constructors and geometry helpers
# --------------------------------------------------------------------------------------


def _q(value: float) -> float:
    """A plain float rounded to 0.1 mm, the resolution of every number in a scene."""
    return round(float(value), 4)


def _mm(value: float) -> float:
    """A plain float rounded to the millimetre.

    Drawn lengths that meet other lengths (floor-to-ceiling heights, the wall around a
    window) are rounded to the millimetre first, so that centres and half sizes at 0.1 mm
    add up exactly to the bounds.
    """
    return round(float(value), 3)


def _rounded(values: _Vec) -> list[float]:
    """Plain floats rounded to 0.1 mm (keeps the JSON short)."""
    return [_q(v) for v in values]


def _box(center: _Vec, size: _Vec, yaw_deg: float = 0.0) -> Obstacle:
    """A box obstacle; ``yaw_deg`` turns it about the vertical, counter-clockwise [deg].

    The yaw is reduced to [-90, 90) deg, which describes the same box.
    """
    yaw_deg = (float(yaw_deg) + 90.0) % 180.0 - 90.0
    return {
        "type": "box",
        "center": _rounded(center),
        "size": _rounded(size),
        "yaw_deg": _q(yaw_deg),
    }


def _cylinder(center: _Vec, radius_m: float, height_m: float) -> Obstacle:
    """A vertical cylinder; ``center`` is the middle of its axis."""
    return {
        "type": "cylinder",
        "center": _rounded(center),
        "radius": _q(radius_m),
        "height": _q(height_m),
    }


def _sphere(center: _Vec, radius_m: float) -> Obstacle:
    """A sphere obstacle."""
    return {"type": "sphere", "center": _rounded(center), "radius": _q(radius_m)}


def _half_extent(obstacle: Obstacle) -> tuple[float, float, float]:
    """Half sizes of the world-axis-aligned box around an obstacle [m]."""
    if obstacle["type"] == "box":
        hx, hy, hz = (0.5 * s for s in obstacle["size"])
        yaw = math.radians(obstacle["yaw_deg"])
        c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
        return (c * hx + s * hy, s * hx + c * hy, hz)
    r = obstacle["radius"]
    if obstacle["type"] == "cylinder":
        return (r, r, 0.5 * obstacle["height"])
    return (r, r, r)


def _aabb(obstacles: Sequence[Obstacle]) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corner of the box around all ``obstacles``, (3,) each, metres."""
    centers = np.array([o["center"] for o in obstacles], dtype=np.float64)
    halves = np.array([_half_extent(o) for o in obstacles], dtype=np.float64)
    return (centers - halves).min(axis=0), (centers + halves).max(axis=0)


def _footprint_radius(obstacle: Obstacle) -> float:
    """Radius of the vertical circle-cylinder around an obstacle's footprint [m]."""
    if obstacle["type"] == "box":
        return 0.5 * math.hypot(obstacle["size"][0], obstacle["size"][1])
    return float(obstacle["radius"])


def _is_separated(xy: _Vec, radius_m: float, disks: Sequence[_Vec], gap_m: float) -> bool:
    """True when the disk (xy, radius_m) is at least ``gap_m`` from every (x, y, r) disk."""
    return all(math.hypot(xy[0] - x, xy[1] - y) >= radius_m + r + gap_m for x, y, r in disks)


def _random_prism(
    rng: np.random.Generator,
    center: _Vec,
    height_m: float,
) -> Obstacle:
    """A floor-to-ceiling box (random size and yaw) or cylinder at ``center`` [m]."""
    if rng.random() < 0.5:
        size = (rng.uniform(1.0, 2.4), rng.uniform(1.6, 4.0), height_m)
        return _box(center, size, rng.uniform(-35.0, 35.0))
    return _cylinder(center, rng.uniform(0.7, 1.6), height_m)


# --------------------------------------------------------------------------------------
# Families
# --------------------------------------------------------------------------------------


def _thesis_2d(rng: np.random.Generator) -> _Layout:
    """Thesis 2-D layout: 5 floor-to-ceiling prisms staggered across a ~20 m line.

    Start (0, 0, 2), goal (L, 0, 2) with L ∈ [18, 22] m; bounds x ∈ [−3, L + 3],
    y ∈ [−9, 9], z ∈ [0, 4]. Obstacle i sits at x = t_i L, t_i ≈ 0.28 … 0.72; the middle
    one is centred on the line, the others alternate sides with a lateral offset of
    0.3–1.3 × their half width, so most overlap the line. Their footprints stay within
    |y| ≤ 4.5 m, which leaves a 4.5 m corridor on each side: solvable by design.
    """
    length_m = rng.uniform(18.0, 22.0)
    height_m, z_m = 4.0, 2.0
    side = 1.0 if rng.random() < 0.5 else -1.0
    ts = np.linspace(0.28, 0.72, 5) + rng.uniform(-0.03, 0.03, 5)
    obstacles: list[Obstacle] = []
    for i, t in enumerate(ts):
        ob = _random_prism(rng, (t * length_m, 0.0, z_m), height_m)
        half_y = _half_extent(ob)[1]
        if i != 2:
            offset = rng.uniform(0.3, 1.3) * half_y
            offset = min(offset, 4.5 - half_y)
            ob["center"][1] = _q(side * (-1.0) ** i * offset)
        obstacles.append(ob)
    return _Layout(
        bounds_min=(-3.0, -9.0, 0.0),
        bounds_max=(length_m + 3.0, 9.0, height_m),
        start=(0.0, 0.0, z_m),
        goal=(length_m, 0.0, z_m),
        obstacles=obstacles,
    )


def _thesis_3d(rng: np.random.Generator) -> _Layout:
    """Thesis 3-D layout: 5 boxes/spheres staggered around a ~20 m line at mid height.

    Start (0, 0, 6), goal (L, 0, 6), L ∈ [18, 22] m; bounds x ∈ [−3, L + 3], y ∈ [−8, 8],
    z ∈ [0, 12]. The middle obstacle is centred on the line; the others are offset in the
    plane across the line, each a quarter turn further round it. Footprints stay within
    |y| ≤ 4 m and 2.5 ≤ z ≤ 9.5 m, so there is free space beside, above and below.
    """
    length_m = rng.uniform(18.0, 22.0)
    z_m = 6.0
    ts = np.linspace(0.28, 0.72, 5) + rng.uniform(-0.03, 0.03, 5)
    phase = rng.uniform(0.0, 2.0 * math.pi)
    obstacles: list[Obstacle] = []
    for i, t in enumerate(ts):
        center = [t * length_m, 0.0, z_m]
        if rng.random() < 0.5:
            size = (rng.uniform(1.0, 2.4), rng.uniform(2.0, 4.5), rng.uniform(2.0, 4.5))
            ob = _box(center, size, rng.uniform(-35.0, 35.0))
        else:
            ob = _sphere(center, rng.uniform(1.2, 2.2))
        _, half_y, half_z = _half_extent(ob)
        if i != 2:
            angle = phase + i * 0.5 * math.pi + rng.uniform(-0.4, 0.4)
            magnitude = rng.uniform(0.3, 1.2) * min(half_y, half_z)
            dy = float(np.clip(magnitude * math.cos(angle), half_y - 4.0, 4.0 - half_y))
            dz = float(np.clip(magnitude * math.sin(angle), half_z - 3.5, 3.5 - half_z))
            ob["center"][1] = _q(dy)
            ob["center"][2] = _q(z_m + dz)
        obstacles.append(ob)
    return _Layout(
        bounds_min=(-3.0, -8.0, 0.0),
        bounds_max=(length_m + 3.0, 8.0, 12.0),
        start=(0.0, 0.0, z_m),
        goal=(length_m, 0.0, z_m),
        obstacles=obstacles,
    )


def _forest(rng: np.random.Generator) -> _Layout:
    """EGO-Planner-style forest: 30 pillars in a 50 × 50 × 10 m box.

    Pillars: vertical cylinders standing on the floor, radius 0.3–0.8 m, height 3–7 m,
    ≥ 1 m apart surface to surface, centres in x ∈ [4, 46] m; 3–5 of them are placed
    within (radius + 0.5) m of the straight line. Start (1.5, y_s, z_s), goal
    (48.5, y_g, z_g), y_s ∈ [15, 35], |y_g − y_s| ≤ 6, z ∈ [1.5, 2] m. Flying over every
    pillar (z ≥ 7.95 m, ceiling 10 m) always works: solvable by design.
    """
    n_pillars, gap_m, side_m = 30, 1.0, 50.0
    y_s = rng.uniform(15.0, 35.0)
    y_g = float(np.clip(y_s + rng.uniform(-6.0, 6.0), 10.0, 40.0))
    start = np.array([1.5, y_s, rng.uniform(1.5, 2.0)])
    goal = np.array([side_m - 1.5, y_g, rng.uniform(1.5, 2.0)])
    line_dir = (goal[:2] - start[:2]) / np.linalg.norm(goal[:2] - start[:2])
    line_normal = np.array([-line_dir[1], line_dir[0]])
    n_near = int(rng.integers(3, 6))
    disks: list[tuple[float, float, float]] = []
    for _ in range(50 * n_pillars):
        if len(disks) == n_pillars:
            break
        r = rng.uniform(0.3, 0.8)
        if len(disks) < n_near:
            t = rng.uniform(0.12, 0.88)
            xy = start[:2] + t * (goal[:2] - start[:2])
            xy = xy + rng.uniform(-(r + 0.5), r + 0.5) * line_normal
        else:
            xy = np.array([rng.uniform(4.0, side_m - 4.0), rng.uniform(0.8, side_m - 0.8)])
        if _is_separated(xy, r, disks, gap_m):
            disks.append((float(xy[0]), float(xy[1]), r))
    if len(disks) < n_pillars:  # pragma: no cover - 1500 darts for 30 sparse pillars
        raise RuntimeError(f"forest: placed only {len(disks)} of {n_pillars} pillars")
    obstacles = []
    for x, y, r in disks:
        h = _mm(rng.uniform(3.0, 7.0))
        obstacles.append(_cylinder((x, y, 0.5 * h), r, h))
    return _Layout(
        bounds_min=(0.0, 0.0, 0.0),
        bounds_max=(side_m, side_m, 10.0),
        start=(float(start[0]), float(start[1]), float(start[2])),
        goal=(float(goal[0]), float(goal[1]), float(goal[2])),
        obstacles=obstacles,
    )


def _dense_forest(rng: np.random.Generator) -> _Layout:
    """Dense forest of floor-to-ceiling pillars: 60–70 in a 40 × 26 × 4 m box.

    Pillars sit on a triangular lattice of spacing 3.6 m, turned by 8–22° against the
    flight direction (so no lattice row is a straight corridor) and shifted at random,
    each jittered by ≤ 0.3 m; radius 0.2–0.4 m. Centres are ≥ 3.0 m apart, so pillars are
    ≥ 2.2 m apart surface to surface: wider than the 2 × 0.95 m the vehicle centre needs,
    so every gap is passable (solvable by design). Centres in x ∈ [4.5, 35.5] m; start
    (1.5, y_s, 2), goal (38.5, y_g, 2), y_s, y_g ∈ [4, 22] m.
    """
    spacing_m, jitter_m, height_m = 3.6, 0.3, 4.0
    lo, hi = np.array([4.8, 0.8]), np.array([35.2, 25.2])
    theta = math.radians(rng.uniform(8.0, 22.0) * (1.0 if rng.random() < 0.5 else -1.0))
    a1 = spacing_m * np.array([math.cos(theta), math.sin(theta)])
    a2 = spacing_m * np.array([math.cos(theta + math.pi / 3), math.sin(theta + math.pi / 3)])
    origin = 0.5 * (lo + hi) + rng.uniform(0.0, 1.0) * a1 + rng.uniform(0.0, 1.0) * a2
    k = np.arange(-12, 13)
    ii, jj = np.meshgrid(k, k, indexing="ij")
    lattice = origin + ii.reshape(-1, 1) * a1 + jj.reshape(-1, 1) * a2
    inside = np.all((lattice >= lo) & (lattice <= hi), axis=1)
    lattice = lattice[inside]
    n_keep = min(len(lattice), int(rng.integers(60, 81)))
    lattice = lattice[np.sort(rng.permutation(len(lattice))[:n_keep])]
    angles = rng.uniform(0.0, 2.0 * math.pi, len(lattice))
    radii = jitter_m * np.sqrt(rng.uniform(0.0, 1.0, len(lattice)))
    centers = lattice + radii[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    obstacles = [
        _cylinder((x, y, 0.5 * height_m), rng.uniform(0.2, 0.4), height_m) for x, y in centers
    ]
    return _Layout(
        bounds_min=(0.0, 0.0, 0.0),
        bounds_max=(40.0, 26.0, height_m),
        start=(1.5, rng.uniform(4.0, 22.0), 0.5 * height_m),
        goal=(38.5, rng.uniform(4.0, 22.0), 0.5 * height_m),
        obstacles=obstacles,
    )


def _u_trap(rng: np.random.Generator) -> _Layout:
    """A U of floor-to-ceiling walls opening toward the start; the goal behind its base.

    Inner width 5–7.5 m, depth 4.5–7 m, wall thickness 0.5–0.9 m; the opening is 5–7 m
    ahead of the start (0, 0, 2), the U turned by ≤ 10° and shifted ≤ 0.5 m sideways; the
    goal is 3–4.5 m behind the middle of the closed end. Bounds z ∈ [0, 4] and 4.5 m of
    free space beside the U and 3 m past the goal: the way round is open by design.
    """
    width_m, depth_m = rng.uniform(5.0, 7.5), rng.uniform(4.5, 7.0)
    thick_m, height_m, z_m = rng.uniform(0.5, 0.9), 4.0, 2.0
    yaw = math.radians(rng.uniform(-10.0, 10.0))
    rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    # U frame: u toward the goal, v to the left, origin at the middle of the base's inside.
    origin = np.array([rng.uniform(5.0, 7.0) + depth_m, rng.uniform(-0.5, 0.5)])

    def wall(u_m: float, v_m: float, size_u_m: float, size_v_m: float) -> Obstacle:
        x, y = origin + rot @ np.array([u_m, v_m])
        return _box((x, y, z_m), (size_u_m, size_v_m, height_m), math.degrees(yaw))

    arm_v = 0.5 * (width_m + thick_m)
    obstacles = [
        wall(0.5 * thick_m, 0.0, thick_m, width_m + 2.0 * thick_m),
        wall(-0.5 * depth_m, arm_v, depth_m, thick_m),
        wall(-0.5 * depth_m, -arm_v, depth_m, thick_m),
    ]
    goal_xy = origin + rot @ np.array([thick_m + rng.uniform(3.0, 4.5), 0.0])
    lo, hi = _aabb(obstacles)
    return _Layout(
        bounds_min=(-3.0, min(lo[1], 0.0) - 4.5, 0.0),
        bounds_max=(float(goal_xy[0]) + 3.0, max(hi[1], float(goal_xy[1])) + 4.5, height_m),
        start=(0.0, 0.0, z_m),
        goal=(float(goal_xy[0]), float(goal_xy[1]), z_m),
        obstacles=obstacles,
    )


def _window(rng: np.random.Generator) -> _Layout:
    """A wall across the whole bounds with one window that is off the straight line.

    Bounds x ∈ [0, L], L ∈ [18, 22]; y ∈ [0, W], W ∈ [14, 18]; z ∈ [0, H], H ∈ [7, 9] m.
    The wall (thickness 0.3–1 m, near x = L/2) is four boxes round a window of
    2.6–3.4 m × 2.6–3.4 m (≥ 0.6 m of wall on every side). Start at x = 1.5 m, goal at
    x = L − 1.5 m, the line between them meeting the wall ≥ 1.5 m from the window. The
    window's half width, ≥ 1.3 m, exceeds the 0.95 m clearance: solvable by design.
    """
    length_m, width_m = _mm(rng.uniform(18.0, 22.0)), _mm(rng.uniform(14.0, 18.0))
    height_m = _mm(rng.uniform(7.0, 9.0))
    wall_x, thick_m = _mm(0.5 * length_m + rng.uniform(-1.0, 1.0)), _mm(rng.uniform(0.3, 1.0))
    win_w, win_h = _mm(rng.uniform(2.6, 3.4)), _mm(rng.uniform(2.6, 3.4))
    y0 = _mm(rng.uniform(0.6, width_m - win_w - 0.6))
    z0 = _mm(rng.uniform(0.6, height_m - win_h - 0.6))
    y1, z1 = _mm(y0 + win_w), _mm(z0 + win_h)

    def slab(ya: float, yb: float, za: float, zb: float) -> Obstacle:
        return _box((wall_x, 0.5 * (ya + yb), 0.5 * (za + zb)), (thick_m, yb - ya, zb - za))

    obstacles = [
        slab(0.0, y0, 0.0, height_m),
        slab(y1, width_m, 0.0, height_m),
        slab(y0, y1, 0.0, z0),
        slab(y0, y1, z1, height_m),
    ]
    for _ in range(1000):
        y_s, y_g = rng.uniform(1.5, width_m - 1.5, 2)
        z_s, z_g = rng.uniform(1.0, height_m - 1.0, 2)
        start = np.array([1.5, y_s, z_s])
        goal = np.array([length_m - 1.5, y_g, z_g])
        cross = start + (wall_x - start[0]) / (goal[0] - start[0]) * (goal - start)
        dy = max(y0 - cross[1], cross[1] - y1, 0.0)
        dz = max(z0 - cross[2], cross[2] - z1, 0.0)
        if math.hypot(dy, dz) >= 1.5:
            break
    else:  # pragma: no cover - about one draw in three is rejected
        raise RuntimeError("window: found no start/goal whose line misses the window")
    return _Layout(
        bounds_min=(0.0, 0.0, 0.0),
        bounds_max=(length_m, width_m, height_m),
        start=(float(start[0]), float(start[1]), float(start[2])),
        goal=(float(goal[0]), float(goal[1]), float(goal[2])),
        obstacles=obstacles,
    )


def _goal_beside_obstacle(rng: np.random.Generator) -> _Layout:
    """The goal 1.45–1.9 m from an obstacle on its start side, plus 2–4 other obstacles.

    2-D layout (floor-to-ceiling prisms, bounds z ∈ [0, 4], start (0, 0, 2), goal
    (L, 0, 2), L ∈ [16, 22] m, bounds x ∈ [−3, L + 3.5], y ∈ [−10.5, 10.5]). The key
    obstacle (a box facing the goal or a cylinder) lies in a direction within ±50° of the
    goal→start direction, so it sits on or just beside the line, in front of the goal:
    the attraction of the goal and the repulsion of the obstacle balance short of it (the
    thesis's failure case of gradient descent). The other obstacles are spread between
    start and goal. All footprint circles are ≥ 2.5 m apart and ≥ 2.5 m from the bounds,
    so the free space is connected: solvable by design.
    """
    length_m, z_m, height_m, gap_m = rng.uniform(16.0, 22.0), 2.0, 4.0, 2.5
    half_width_m = 10.5
    goal = np.array([length_m, 0.0])
    phi = math.pi + math.radians(rng.uniform(-50.0, 50.0))
    toward = np.array([math.cos(phi), math.sin(phi)])
    dist_m = rng.uniform(1.45, 1.9)
    if rng.random() < 0.5:
        depth_m = rng.uniform(1.0, 2.0)
        x, y = goal + (dist_m + 0.5 * depth_m) * toward
        key = _box((x, y, z_m), (depth_m, rng.uniform(2.0, 4.0), height_m), math.degrees(phi))
    else:
        radius_m = rng.uniform(0.8, 1.6)
        x, y = goal + (dist_m + radius_m) * toward
        key = _cylinder((x, y, z_m), radius_m, height_m)
    obstacles = [key]
    disks = [(x, y, _footprint_radius(key))]
    endpoints = [(0.0, 0.0, 0.0), (length_m, 0.0, 0.0)]
    n_others = int(rng.integers(2, 5))
    for _ in range(400 * n_others):
        if len(obstacles) == n_others + 1:
            break
        xy = (rng.uniform(0.15 * length_m, 0.9 * length_m), rng.uniform(-7.0, 7.0))
        if rng.random() < 0.5:
            size = (rng.uniform(1.0, 2.5), rng.uniform(1.0, 2.5), height_m)
            ob = _box((xy[0], xy[1], z_m), size, rng.uniform(-45.0, 45.0))
        else:
            ob = _cylinder((xy[0], xy[1], z_m), rng.uniform(0.6, 1.4), height_m)
        r = _footprint_radius(ob)
        if (
            _is_separated(xy, r, disks, gap_m)
            and _is_separated(xy, r, endpoints, VEHICLE_RADIUS_M + ENDPOINT_CLEARANCE_M + 0.4)
            and abs(xy[1]) + r <= half_width_m - gap_m
        ):
            obstacles.append(ob)
            disks.append((xy[0], xy[1], r))
    if len(obstacles) < 3:  # pragma: no cover - the tests check many seeds
        raise RuntimeError(f"goal-beside-obstacle: placed only {len(obstacles) - 1} others")
    return _Layout(
        bounds_min=(-3.0, -half_width_m, 0.0),
        bounds_max=(length_m + 3.5, half_width_m, height_m),
        start=(0.0, 0.0, z_m),
        goal=(length_m, 0.0, z_m),
        obstacles=obstacles,
    )


def _outcrop(rng: np.random.Generator) -> _Layout:
    """A primitive outcrop face: wall, buttresses, an overhang and boulders.

    The face runs along x at y ≈ 0 (rock at y < 0): boxes 5–9 m long, 2.5 m thick, 9–13 m
    high, their fronts within ±0.3 m and turned ≤ 2°, covering x ∈ [−3, L + 3]. Start
    (0, y_s, z_s), goal (L, y_g, z_g), L ∈ [30, 40] m, y ∈ [3, 4] m from the face,
    z ∈ [2, 3.5] m. Two or three buttresses (boxes 1.5–3 m thick, 4–9 m high, turned
    ≤ 20° from the face normal) stick out 1.2–2.5 m past the flight line, in
    x ∈ [0.2 L, 0.8 L]; one overhang (1–2 m thick, 4–8 m long) hangs from high on the face,
    its bottom ≥ 2 m above the line, jutting 0.5–2 m past it; 3–6 boulders (spheres of
    radius 0.8–1.8 m, resting on the ground) lie at the foot. Bounds z ∈ [0, 16] and 4.5 m of free
    space beyond the farthest obstacle from the face: the way round is open by design.
    """
    length_m = rng.uniform(30.0, 40.0)
    start = np.array([0.0, rng.uniform(3.0, 4.0), rng.uniform(2.0, 3.5)])
    goal = np.array([length_m, rng.uniform(3.0, 4.0), rng.uniform(2.0, 3.5)])

    def line_y(x_m: float) -> float:
        return float(start[1] + (goal[1] - start[1]) * x_m / length_m)

    # The face: consecutive segments from x = -3 to x = L + 3, overlapping by 0.6 m.
    obstacles: list[Obstacle] = []
    face_heights: list[tuple[float, float, float]] = []  # (x from, x to, height) [m]
    x_a, thick_m = -3.0, 2.5
    while x_a < length_m + 3.0:
        x_b = min(x_a + rng.uniform(5.0, 9.0), length_m + 3.0)
        h = _mm(rng.uniform(9.0, 13.0))
        front_y = rng.uniform(-0.3, 0.3)
        seg_len = x_b - x_a + 0.6
        center = (0.5 * (x_a + x_b), front_y - 0.5 * thick_m, 0.5 * h)
        obstacles.append(_box(center, (seg_len, thick_m, h), rng.uniform(-2.0, 2.0)))
        face_heights.append((x_a - 0.3, x_b + 0.3, h))
        x_a = x_b

    def face_height(x_from: float, x_to: float) -> float:
        return min(h for a, b, h in face_heights if b > x_from and a < x_to)

    # Buttresses across the flight line, one per slot of [0.2 L, 0.8 L].
    n_buttress = int(rng.integers(2, 4))
    edges = np.linspace(0.2 * length_m, 0.8 * length_m, n_buttress + 1)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        x_root = rng.uniform(a + 0.2 * (b - a), b - 0.2 * (b - a))
        tilt = math.radians(rng.uniform(-20.0, 20.0))
        reach_m = (line_y(x_root) + rng.uniform(1.2, 2.5)) / math.cos(tilt)
        out = np.array([-math.sin(tilt), math.cos(tilt)])  # from the face outward
        cx, cy = np.array([x_root, 0.0]) + 0.5 * (reach_m - 1.0) * out
        h = _mm(min(rng.uniform(4.0, 9.0), face_height(x_root - 2.0, x_root + 2.0)))
        size = (reach_m + 1.0, rng.uniform(1.5, 3.0), h)  # 1 m of it inside the face
        obstacles.append(_box((cx, cy, 0.5 * h), size, 90.0 + math.degrees(tilt)))

    # The overhang, high on the face, jutting out over the line.
    x_o, len_o = rng.uniform(0.3 * length_m, 0.7 * length_m), rng.uniform(4.0, 8.0)
    top_m = face_height(x_o - 0.5 * len_o, x_o + 0.5 * len_o) - rng.uniform(0.5, 1.5)
    thick_o = rng.uniform(1.0, 2.0)
    jut_m = line_y(x_o) + rng.uniform(0.5, 2.0)
    obstacles.append(
        _box((x_o, 0.5 * (jut_m - 1.0), top_m - 0.5 * thick_o), (len_o, jut_m + 1.0, thick_o))
    )

    # Boulders at the foot of the face.
    for _ in range(int(rng.integers(3, 7))):
        r = _mm(rng.uniform(0.8, 1.8))
        x = rng.uniform(0.2 * length_m + r, 0.8 * length_m - r)
        y = rng.uniform(0.3, line_y(x) + 0.3)
        obstacles.append(_sphere((x, y, r), r))  # resting on the ground

    lo, hi = _aabb(obstacles)
    return _Layout(
        bounds_min=(min(float(lo[0]), -3.0), float(lo[1]), 0.0),
        bounds_max=(max(float(hi[0]), length_m + 3.0), float(hi[1]) + 4.5, 16.0),
        start=(float(start[0]), float(start[1]), float(start[2])),
        goal=(float(goal[0]), float(goal[1]), float(goal[2])),
        obstacles=obstacles,
    )


_GENERATORS: Final[dict[str, Callable[[np.random.Generator], _Layout]]] = {
    "thesis-2d": _thesis_2d,
    "thesis-3d": _thesis_3d,
    "forest": _forest,
    "dense-forest": _dense_forest,
    "u-trap": _u_trap,
    "window": _window,
    "goal-beside-obstacle": _goal_beside_obstacle,
    "outcrop": _outcrop,
}
