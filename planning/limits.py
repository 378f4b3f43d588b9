"""What outcrop can plan in: the size limits that every input is checked against first.

They come from the vehicle and the machine, not from any one scene: a quadrotor's survey
flight covers at most a kilometre or so (issue: a coastline is planned in sections); grids
and indexes over the scene must fit in memory on a Jetson-class computer.  Each check raises
:class:`~outcrop.planning.obstacles.SceneError` (a ValueError) with the limit in its one-line
message, before any work starts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from outcrop.planning.obstacles import (
    BoxObstacle,
    CylinderObstacle,
    Obstacle,
    SceneError,
    SphereObstacle,
)

__all__ = [
    "MAX_EXTENT_M",
    "MAX_OBSTACLE_M",
    "MAX_VEHICLE_RADIUS_M",
    "MAX_VOXELS",
    "MIN_RESOLUTION_M",
    "check_extent",
    "check_near_bounds",
    "check_obstacle",
    "check_resolution_fits",
]

MAX_EXTENT_M = 1000.0
"""Largest side of a scene's bounds [m]."""
MAX_OBSTACLE_M = 2.0 * MAX_EXTENT_M
"""Largest size, radius or height of one obstacle [m] (a wall may run past the bounds)."""
MAX_VEHICLE_RADIUS_M = 5.0
"""Largest vehicle radius [m]."""
MIN_RESOLUTION_M = 0.01
"""Finest voxel size [m]: finer than depth noise and than any clearance that matters."""
MAX_VOXELS = 1e9
"""Most voxels a resolution may cut the bounds into (memory grows with them)."""


def check_extent(lo_W: ArrayLike, hi_W: ArrayLike) -> None:
    """SceneError when a side of the bounds [lo_W, hi_W] is longer than MAX_EXTENT_M."""
    extent = np.asarray(hi_W, dtype=np.float64) - np.asarray(lo_W, dtype=np.float64)
    for axis, side in zip("xyz", extent.tolist(), strict=True):
        if side > MAX_EXTENT_M:
            raise SceneError(
                f"bounds: {side:g} m along {axis}, more than the {MAX_EXTENT_M:g} m outcrop "
                "plans in (plan a larger area in sections)"
            )


def check_near_bounds(
    lo_W: ArrayLike, hi_W: ArrayLike, bounds_min_W: ArrayLike, bounds_max_W: ArrayLike, key: str
) -> None:
    """SceneError naming ``key`` when the box [lo_W, hi_W] reaches farther than MAX_EXTENT_M
    beyond the bounds (an obstacle there cannot matter, and its size would)."""
    lo = np.asarray(bounds_min_W, dtype=np.float64) - MAX_EXTENT_M
    hi = np.asarray(bounds_max_W, dtype=np.float64) + MAX_EXTENT_M
    if np.any(np.asarray(lo_W) < lo) or np.any(np.asarray(hi_W) > hi):
        raise SceneError(
            f"{key}: reaches more than {MAX_EXTENT_M:g} m beyond the bounds; shrink it or "
            "leave it out"
        )


def check_obstacle(
    obstacle: Obstacle, bounds_min_W: ArrayLike, bounds_max_W: ArrayLike, key: str
) -> None:
    """SceneError naming ``key`` when the obstacle is larger than MAX_OBSTACLE_M across or
    reaches farther than MAX_EXTENT_M beyond the bounds."""
    lo, hi = _aabb(obstacle)
    size = float(np.max(hi - lo))
    if isinstance(obstacle, BoxObstacle):
        size = float(np.max(obstacle.size_m))
    if size > MAX_OBSTACLE_M:
        raise SceneError(
            f"{key}: {size:g} m across, more than the {MAX_OBSTACLE_M:g} m an obstacle may be"
        )
    check_near_bounds(lo, hi, bounds_min_W, bounds_max_W, key)


def _aabb(obstacle: Obstacle) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(obstacle, BoxObstacle):
        c, s = math.cos(math.radians(obstacle.yaw_deg)), math.sin(math.radians(obstacle.yaw_deg))
        hx, hy, hz = 0.5 * np.asarray(obstacle.size_m)
        half = np.array([abs(c) * hx + abs(s) * hy, abs(s) * hx + abs(c) * hy, hz])
        return obstacle.center_W - half, obstacle.center_W + half
    if isinstance(obstacle, CylinderObstacle):
        r, h = obstacle.radius_m, 0.5 * obstacle.height_m
        return obstacle.center_W - [r, r, h], obstacle.center_W + [r, r, h]
    if isinstance(obstacle, SphereObstacle):
        return obstacle.center_W - obstacle.radius_m, obstacle.center_W + obstacle.radius_m
    vertices = obstacle.vertices_W
    return vertices.min(axis=0), vertices.max(axis=0)


def check_resolution_fits(
    resolution_m: float, bounds_min_W: Sequence[float] | ArrayLike,
    bounds_max_W: Sequence[float] | ArrayLike, option: str,
) -> None:  # fmt: skip
    """SceneError naming ``option`` when ``resolution_m`` is finer than MIN_RESOLUTION_M or
    cuts the bounds into more than MAX_VOXELS voxels; the message gives the finest that fits."""
    extent = np.asarray(bounds_max_W, dtype=np.float64) - np.asarray(bounds_min_W, np.float64)
    volume = float(np.prod(extent))
    finest = max(MIN_RESOLUTION_M, (volume / MAX_VOXELS) ** (1.0 / 3.0))
    if not (math.isfinite(resolution_m) and resolution_m > 0):
        raise SceneError(f"{option}: must be a number > 0, got {resolution_m!r}")
    if resolution_m < MIN_RESOLUTION_M:
        raise SceneError(
            f"{option} {resolution_m:g}: finer than the {MIN_RESOLUTION_M:g} m outcrop maps at"
        )
    if volume / resolution_m**3 > MAX_VOXELS:
        raise SceneError(
            f"{option} {resolution_m:g}: cuts the bounds ({volume:.3g} m^3) into "
            f"{volume / resolution_m**3:.2g} voxels, more than {MAX_VOXELS:.0e}; "
            f"use {math.ceil(finest * 1000) / 1000:g} m or coarser"
        )
