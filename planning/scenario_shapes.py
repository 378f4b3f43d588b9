"""Building blocks of the seeded benchmark scenes of :mod:`outcrop.planning.scenarios`.

Obstacles as scene-file dicts (``box``, vertical ``cylinder``, ``sphere``; world ENU metres,
every number a plain ``float`` rounded to 0.1 mm), the extents and spacing tests the
families place them with, and the :class:`Layout` a family returns before it is named.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "Layout",
    "Obstacle",
    "Vec",
    "aabb",
    "box",
    "cylinder",
    "footprint_radius",
    "half_extent",
    "is_separated",
    "mm",
    "q",
    "rounded",
    "sphere",
]

Obstacle = dict[str, Any]
Vec = Sequence[float] | np.ndarray


@dataclass(frozen=True)
class Layout:
    """A scene before it is named: bounds, endpoints and obstacles, world ENU metres."""

    bounds_min: tuple[float, float, float]
    bounds_max: tuple[float, float, float]
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    obstacles: list[Obstacle]


# --------------------------------------------------------------------------------------
# Obstacle constructors and geometry helpers
# --------------------------------------------------------------------------------------


def q(value: float) -> float:
    """A plain float rounded to 0.1 mm, the resolution of every number in a scene."""
    return round(float(value), 4)


def mm(value: float) -> float:
    """A plain float rounded to the millimetre.

    Drawn lengths that meet other lengths (floor-to-ceiling heights, the wall around a
    window) are rounded to the millimetre first, so that centres and half sizes at 0.1 mm
    add up exactly to the bounds.
    """
    return round(float(value), 3)


def rounded(values: Vec) -> list[float]:
    """Plain floats rounded to 0.1 mm (keeps the JSON short)."""
    return [q(v) for v in values]


def box(center: Vec, size: Vec, yaw_deg: float = 0.0) -> Obstacle:
    """A box obstacle; ``yaw_deg`` turns it about the vertical, counter-clockwise [deg].

    The yaw is reduced to [-90, 90) deg, which describes the same box.
    """
    yaw_deg = (float(yaw_deg) + 90.0) % 180.0 - 90.0
    return {
        "type": "box",
        "center": rounded(center),
        "size": rounded(size),
        "yaw_deg": q(yaw_deg),
    }


def cylinder(center: Vec, radius_m: float, height_m: float) -> Obstacle:
    """A vertical cylinder; ``center`` is the middle of its axis."""
    return {
        "type": "cylinder",
        "center": rounded(center),
        "radius": q(radius_m),
        "height": q(height_m),
    }


def sphere(center: Vec, radius_m: float) -> Obstacle:
    """A sphere obstacle."""
    return {"type": "sphere", "center": rounded(center), "radius": q(radius_m)}


def half_extent(obstacle: Obstacle) -> tuple[float, float, float]:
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


def aabb(obstacles: Sequence[Obstacle]) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corner of the box around all ``obstacles``, (3,) each, metres."""
    centers = np.array([o["center"] for o in obstacles], dtype=np.float64)
    halves = np.array([half_extent(o) for o in obstacles], dtype=np.float64)
    return (centers - halves).min(axis=0), (centers + halves).max(axis=0)


def footprint_radius(obstacle: Obstacle) -> float:
    """Radius of the vertical circle-cylinder around an obstacle's footprint [m]."""
    if obstacle["type"] == "box":
        return 0.5 * math.hypot(obstacle["size"][0], obstacle["size"][1])
    return float(obstacle["radius"])


def is_separated(xy: Vec, radius_m: float, disks: Sequence[Vec], gap_m: float) -> bool:
    """True when the disk (xy, radius_m) is at least ``gap_m`` from every (x, y, r) disk."""
    return all(math.hypot(xy[0] - x, xy[1] - y) >= radius_m + r + gap_m for x, y, r in disks)
