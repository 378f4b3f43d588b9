"""Seeded benchmark scenes for the planners, as plain dicts in the scene-file format.

Each generator returns a dict with exactly the keys of the scene file described in
``ARCHITECTURE.md`` ("Scene file") plus ``"name"``: ``bounds{min,max}``, ``start``, ``goal``,
``vehicle{radius_m}`` and ``obstacles`` (``box`` with ``center``, ``size``, ``yaw_deg``;
vertical ``cylinder`` with ``center`` (middle of the axis), ``radius``, ``height``; ``sphere``
with ``center``, ``radius``). Coordinates are world ENU metres (x east, y north, z up),
rounded to 0.1 mm; every number is a plain Python ``float`` so the dict is
JSON-serialisable as it is.

Every scene of ``FAMILIES`` keeps these promises, by construction rather than by checking
afterwards (``FLIGHT_ONLY_FAMILIES`` bring the goal closer, see there):

- start and goal are at least ``VEHICLE_RADIUS_M + ENDPOINT_CLEARANCE_M`` (1.35 m) from
  every obstacle surface and at least ``ENDPOINT_CLEARANCE_M`` (1.0 m) inside the bounds;
- a path exists whose centre stays at least ``VEHICLE_RADIUS_M + PATH_CLEARANCE_M``
  (0.95 m) from every obstacle surface, inside the bounds (the passages the argument below
  relies on are wider than 2 × 0.95 m, with a margin for a coarse grid search), but in
  ``wall-opening``, whose narrow opening keeps ``VEHICLE_RADIUS_M + OPENING_PATH_CLEARANCE_M``
  (0.75 m, :mod:`outcrop.planning.scenario_walls`);
- every obstacle lies inside the bounds.

The families ``thesis-2d`` and ``thesis-3d`` follow the test layouts of the thesis the
project is built from (SEED.md §2: "5 obstacles organised to block as much as possible of
the straight line between start and goal"); ``forest`` follows the random-pillar forests of
EGO-Planner (Zhou et al., "EGO-Planner: An ESDF-free Gradient-based Local Planner for
Quadrotors", RA-L 2021); the others are the classic traps of potential-field planners
(a U-shaped pocket, a window, a goal beside an obstacle), a primitive outcrop face and a
wall with one narrow opening (``wall-opening``, :mod:`outcrop.planning.scenario_walls`);
``tall-face``, ``forest-dense`` and ``standoff`` are in
:mod:`outcrop.planning.scenario_faces` and :mod:`outcrop.planning.scenario_clutter`.

Examples
--------
>>> from outcrop.planning.scenarios import FAMILIES, generate
>>> scene = generate("u-trap", 3)
>>> scene["name"]
'u-trap-003'
>>> generate("u-trap", 3) == scene
True
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from typing import Any, Final

import numpy as np

from outcrop.planning.scenario_clutter import (
    dense_forest,
    forest,
    forest_dense,
    thesis_2d,
    thesis_3d,
)
from outcrop.planning.scenario_faces import (
    buttress_row,
    face_wall,
    foot_boulders,
    overhang_over_line,
    standoff,
    tall_face,
)
from outcrop.planning.scenario_shapes import (
    Layout,
    Obstacle,
    aabb,
    box,
    cylinder,
    footprint_radius,
    is_separated,
    mm,
    rounded,
)
from outcrop.planning.scenario_walls import wall_opening

__all__ = [
    "ENDPOINT_CLEARANCE_M",
    "FAMILIES",
    "FLIGHT_ONLY_FAMILIES",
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
    "wall-opening",
    "tall-face",
    "forest-dense",
)
"""Names of the scene families, in the order they are documented."""
FLIGHT_ONLY_FAMILIES: Final[tuple[str, ...]] = ("standoff",)
"""Families whose goal is closer to the rock than the promised 1.35 m (``standoff``:
0.6–1.0 m, :mod:`outcrop.planning.scenario_faces`): :func:`generate` makes them, the
planner bench, planning every family with its clearance of 0.5 m, leaves them out."""


def generate(family: str, seed: int) -> dict[str, Any]:
    """Generate one benchmark scene.

    Parameters
    ----------
    family : str
        One of ``FAMILIES`` or ``FLIGHT_ONLY_FAMILIES``.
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
        If ``family`` is not one of ``FAMILIES`` or ``FLIGHT_ONLY_FAMILIES`` (the message
        lists them) or ``seed`` is not a non-negative integer.
    """
    if family not in _GENERATORS:
        valid = ", ".join(FAMILIES + FLIGHT_ONLY_FAMILIES)
        raise ValueError(f"unknown scene family {family!r}; valid families are: {valid}")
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
        "start": rounded(layout.start),
        "goal": rounded(layout.goal),
        "vehicle": {"radius_m": VEHICLE_RADIUS_M},
        "obstacles": layout.obstacles,
    }


# --------------------------------------------------------------------------------------
# Families
# --------------------------------------------------------------------------------------


def _u_trap(rng: np.random.Generator) -> Layout:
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
        return box((x, y, z_m), (size_u_m, size_v_m, height_m), math.degrees(yaw))

    arm_v = 0.5 * (width_m + thick_m)
    obstacles = [
        wall(0.5 * thick_m, 0.0, thick_m, width_m + 2.0 * thick_m),
        wall(-0.5 * depth_m, arm_v, depth_m, thick_m),
        wall(-0.5 * depth_m, -arm_v, depth_m, thick_m),
    ]
    goal_xy = origin + rot @ np.array([thick_m + rng.uniform(3.0, 4.5), 0.0])
    lo, hi = aabb(obstacles)
    return Layout(
        bounds_min=(-3.0, min(lo[1], 0.0) - 4.5, 0.0),
        bounds_max=(float(goal_xy[0]) + 3.0, max(hi[1], float(goal_xy[1])) + 4.5, height_m),
        start=(0.0, 0.0, z_m),
        goal=(float(goal_xy[0]), float(goal_xy[1]), z_m),
        obstacles=obstacles,
    )


def _window(rng: np.random.Generator) -> Layout:
    """A wall across the whole bounds with one window that is off the straight line.

    Bounds x ∈ [0, L], L ∈ [18, 22]; y ∈ [0, W], W ∈ [14, 18]; z ∈ [0, H], H ∈ [7, 9] m.
    The wall (thickness 0.3–1 m, near x = L/2) is four boxes round a window of
    2.6–3.4 m × 2.6–3.4 m (≥ 0.6 m of wall on every side). Start at x = 1.5 m, goal at
    x = L − 1.5 m, the line between them meeting the wall ≥ 1.5 m from the window. The
    window's half width, ≥ 1.3 m, exceeds the 0.95 m clearance: solvable by design.
    """
    length_m, width_m = mm(rng.uniform(18.0, 22.0)), mm(rng.uniform(14.0, 18.0))
    height_m = mm(rng.uniform(7.0, 9.0))
    wall_x, thick_m = mm(0.5 * length_m + rng.uniform(-1.0, 1.0)), mm(rng.uniform(0.3, 1.0))
    win_w, win_h = mm(rng.uniform(2.6, 3.4)), mm(rng.uniform(2.6, 3.4))
    y0 = mm(rng.uniform(0.6, width_m - win_w - 0.6))
    z0 = mm(rng.uniform(0.6, height_m - win_h - 0.6))
    y1, z1 = mm(y0 + win_w), mm(z0 + win_h)

    def slab(ya: float, yb: float, za: float, zb: float) -> Obstacle:
        return box((wall_x, 0.5 * (ya + yb), 0.5 * (za + zb)), (thick_m, yb - ya, zb - za))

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
    return Layout(
        bounds_min=(0.0, 0.0, 0.0),
        bounds_max=(length_m, width_m, height_m),
        start=(float(start[0]), float(start[1]), float(start[2])),
        goal=(float(goal[0]), float(goal[1]), float(goal[2])),
        obstacles=obstacles,
    )


def _goal_beside_obstacle(rng: np.random.Generator) -> Layout:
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
        key = box((x, y, z_m), (depth_m, rng.uniform(2.0, 4.0), height_m), math.degrees(phi))
    else:
        radius_m = rng.uniform(0.8, 1.6)
        x, y = goal + (dist_m + radius_m) * toward
        key = cylinder((x, y, z_m), radius_m, height_m)
    obstacles = [key]
    disks = [(x, y, footprint_radius(key))]
    endpoints = [(0.0, 0.0, 0.0), (length_m, 0.0, 0.0)]
    n_others = int(rng.integers(2, 5))
    for _ in range(400 * n_others):
        if len(obstacles) == n_others + 1:
            break
        xy = (rng.uniform(0.15 * length_m, 0.9 * length_m), rng.uniform(-7.0, 7.0))
        if rng.random() < 0.5:
            size = (rng.uniform(1.0, 2.5), rng.uniform(1.0, 2.5), height_m)
            ob = box((xy[0], xy[1], z_m), size, rng.uniform(-45.0, 45.0))
        else:
            ob = cylinder((xy[0], xy[1], z_m), rng.uniform(0.6, 1.4), height_m)
        r = footprint_radius(ob)
        if (
            is_separated(xy, r, disks, gap_m)
            and is_separated(xy, r, endpoints, VEHICLE_RADIUS_M + ENDPOINT_CLEARANCE_M + 0.4)
            and abs(xy[1]) + r <= half_width_m - gap_m
        ):
            obstacles.append(ob)
            disks.append((xy[0], xy[1], r))
    if len(obstacles) < 3:  # pragma: no cover - the tests check many seeds
        raise RuntimeError(f"goal-beside-obstacle: placed only {len(obstacles) - 1} others")
    return Layout(
        bounds_min=(-3.0, -half_width_m, 0.0),
        bounds_max=(length_m + 3.5, half_width_m, height_m),
        start=(0.0, 0.0, z_m),
        goal=(length_m, 0.0, z_m),
        obstacles=obstacles,
    )


def _outcrop(rng: np.random.Generator) -> Layout:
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

    face = face_wall(rng, -3.0, length_m + 3.0, lambda: mm(rng.uniform(9.0, 13.0)))

    def buttress_height(x_m: float) -> float:
        return mm(min(rng.uniform(4.0, 9.0), face.height_between(x_m - 2.0, x_m + 2.0)))

    obstacles = list(face.segments)
    n_buttress = int(rng.integers(2, 4))
    obstacles += buttress_row(
        rng, n_buttress, 0.2 * length_m, 0.8 * length_m, line_y, buttress_height
    )
    obstacles.append(overhang_over_line(rng, 0.3 * length_m, 0.7 * length_m, face, line_y))
    n_boulders = int(rng.integers(3, 7))
    obstacles += foot_boulders(rng, n_boulders, 0.2 * length_m, 0.8 * length_m, line_y)

    lo, hi = aabb(obstacles)
    return Layout(
        bounds_min=(min(float(lo[0]), -3.0), float(lo[1]), 0.0),
        bounds_max=(max(float(hi[0]), length_m + 3.0), float(hi[1]) + 4.5, 16.0),
        start=(float(start[0]), float(start[1]), float(start[2])),
        goal=(float(goal[0]), float(goal[1]), float(goal[2])),
        obstacles=obstacles,
    )


_GENERATORS: Final[dict[str, Callable[[np.random.Generator], Layout]]] = {
    "thesis-2d": thesis_2d,
    "thesis-3d": thesis_3d,
    "forest": forest,
    "dense-forest": dense_forest,
    "u-trap": _u_trap,
    "window": _window,
    "goal-beside-obstacle": _goal_beside_obstacle,
    "outcrop": _outcrop,
    "wall-opening": wall_opening,
    "tall-face": tall_face,
    "forest-dense": forest_dense,
    "standoff": standoff,
}
