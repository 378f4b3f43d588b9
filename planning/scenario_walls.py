"""Seeded scene families of walls with narrow openings, for :mod:`outcrop.planning.scenarios`.

``wall-opening``: a wall from the floor to the ceiling and from bound to bound, with one
opening 1.6–2.5 m across somewhere in it; start and goal anywhere on either side.  The
opening is narrower than the passages of the other families, so a path through it keeps
:data:`OPENING_PATH_CLEARANCE_M` rather than the 0.6 m the others promise; the other
promises of :mod:`outcrop.planning.scenarios` hold.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

from outcrop.planning.scenario_shapes import Layout, Obstacle, aabb, box, mm

__all__ = ["MAX_OPENING_M", "MIN_OPENING_M", "OPENING_PATH_CLEARANCE_M", "wall_opening"]

MIN_OPENING_M: Final[float] = 1.6
"""Narrowest side of a ``wall-opening`` scene's opening [m]."""
MAX_OPENING_M: Final[float] = 2.5
"""Widest side of a ``wall-opening`` scene's opening [m]."""
OPENING_PATH_CLEARANCE_M: Final[float] = 0.4
"""Distance from the vehicle surface to the wall a path through the opening can keep [m]:
half the narrowest opening (0.8 m) less the vehicle radius (0.35 m), less 0.05 m of margin."""

_WALL_MARGIN_M = 0.3  # wall kept on every side of the opening [m]
_ENDPOINT_CENTRE_M = 1.35  # vehicle radius + endpoint clearance of scenarios [m]
_ENDPOINT_INSET_M = 1.0  # endpoint clearance from the bounds [m]


def wall_opening(rng: np.random.Generator) -> Layout:
    """A floor-to-ceiling, bound-to-bound wall with one opening 1.6–2.5 m across.

    The wall (thickness 0.3–2 m, turned ≤ 8° about the vertical from facing x) spans a
    nominal width W ∈ [8, 24] m along y and the whole height H ∈ [4, 10] m; the bounds'
    y range is the wall's extent, so both its ends meet the bounds (a turned wall leaves a
    wedge at each end that is closed at the far face: no way round).  It is four boxes
    round the opening, which is w × h with w ∈ [1.6, 2.5] m and h = w × [0.85, 1.15]
    within the same range, anywhere in the wall with ≥ 0.3 m of wall on every side (and
    its axis inside the bounds).  3–9 m of free space lie between the wall's extent and
    the bounds on each side along x; start and goal are drawn anywhere on either side,
    ≥ 1.35 m from the wall's faces and ≥ 1 m inside the bounds (not aimed at the opening).

    Solvable by design: every side of the wall is obstacle-free, and the opening's axis
    keeps half the opening, ≥ 0.8 m, from the wall; start → 1.35 m in front of the
    opening's centre → through along its axis → 1.35 m behind it → goal keeps
    radius + :data:`OPENING_PATH_CLEARANCE_M` (0.75 m).
    """
    width_m, height_m = mm(rng.uniform(8.0, 24.0)), mm(rng.uniform(4.0, 10.0))
    thick_m, yaw_deg = mm(rng.uniform(0.3, 2.0)), rng.uniform(-8.0, 8.0)
    yaw = math.radians(yaw_deg)
    cos_y, sin_y = math.cos(yaw), math.sin(yaw)
    open_w = mm(rng.uniform(MIN_OPENING_M, MAX_OPENING_M))
    open_h = mm(np.clip(open_w * rng.uniform(0.85, 1.15), MIN_OPENING_M, MAX_OPENING_M))
    # Wall frame: u across the wall (toward the goal), v along it, origin at its centre.
    half_v = 0.5 * (width_m / cos_y + thick_m * abs(sin_y / cos_y))
    reach_u = 0.5 * thick_m + _ENDPOINT_CENTRE_M  # the axis' ends in front and behind
    v_margin = _WALL_MARGIN_M + reach_u * abs(sin_y / cos_y)
    v0 = mm(rng.uniform(-half_v + v_margin, half_v - v_margin - open_w))
    v1 = mm(v0 + open_w)
    z0 = mm(rng.uniform(_WALL_MARGIN_M, height_m - _WALL_MARGIN_M - open_h))
    z1 = mm(z0 + open_h)
    side_m = [rng.uniform(3.0, 9.0), rng.uniform(3.0, 9.0)]  # free depth before / after
    half_x = 0.5 * thick_m * cos_y + half_v * abs(sin_y)
    centre = np.array([side_m[0] + half_x, 0.0])

    def to_world(u_m: float, v_m: float) -> np.ndarray:
        return centre + np.array([cos_y * u_m - sin_y * v_m, sin_y * u_m + cos_y * v_m])

    def slab(va: float, vb: float, za: float, zb: float) -> Obstacle:
        x, y = to_world(0.0, 0.5 * (va + vb))
        return box((x, y, 0.5 * (za + zb)), (thick_m, vb - va, zb - za), yaw_deg)

    # The sill and lintel reach 0.05 m into the side boxes: no seam where they meet.
    obstacles = [
        slab(-half_v, v0, 0.0, height_m),
        slab(v1, half_v, 0.0, height_m),
        slab(v0 - 0.05, v1 + 0.05, 0.0, z0),
        slab(v0 - 0.05, v1 + 0.05, z1, height_m),
    ]
    lo, hi = aabb(obstacles)
    bounds_min = (0.0, float(lo[1]), 0.0)
    bounds_max = (float(hi[0]) + side_m[1], float(hi[1]), height_m)
    start, goal = (
        _endpoint(rng, bounds_min, bounds_max, centre, yaw, 0.5 * thick_m, side) for side in (-1, 1)
    )
    return Layout(bounds_min, bounds_max, start, goal, obstacles)


def _endpoint(
    rng: np.random.Generator,
    bounds_min: tuple[float, float, float],
    bounds_max: tuple[float, float, float],
    centre: np.ndarray,
    yaw: float,
    half_thick_m: float,
    side: int,
) -> tuple[float, float, float]:
    """A point ≥ 1 m inside the bounds on ``side`` (−1 before, +1 behind the wall), ≥ 1.35 m
    (+ 1 mm) from the wall's face: all of the wall lies within half its thickness of the
    middle plane."""
    lo = np.asarray(bounds_min) + _ENDPOINT_INSET_M
    hi = np.asarray(bounds_max) - _ENDPOINT_INSET_M
    normal = np.array([math.cos(yaw), math.sin(yaw)])
    for _ in range(1000):
        p = rng.uniform(lo, hi)
        if side * float(normal @ (p[:2] - centre)) >= half_thick_m + _ENDPOINT_CENTRE_M + 1e-3:
            return (float(p[0]), float(p[1]), float(p[2]))
    raise RuntimeError("wall-opening: found no endpoint beside the wall")  # pragma: no cover
