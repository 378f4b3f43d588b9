"""Geometry of a polyline path by arc length: where a point is, which way it goes, where
the vehicle is along it, how fast its turns may be taken, and flying it level.

Paths are (N, 3) float64 arrays in metres, world ENU, with N ≥ 2; ``s`` is the
cumulative arc length at each vertex (:func:`arc_lengths`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "arc_lengths",
    "chord_limit",
    "level",
    "point_at",
    "project",
    "tangent",
    "turn_speed_limit",
]


def arc_lengths(path_W: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cumulative length at each vertex, (N,) [m], starting at 0 (of a path in any number
    of dimensions: (N, 2) gives the horizontal length)."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path_W, axis=0), axis=1))])


def point_at(path_W: NDArray[np.float64], s: NDArray[np.float64], at_m: float) -> NDArray:
    """The point ``at_m`` along the path (clipped to its ends)."""
    at = float(np.clip(at_m, 0.0, s[-1]))
    i = int(np.clip(np.searchsorted(s, at, side="right") - 1, 0, len(s) - 2))
    seg = s[i + 1] - s[i]
    f = 0.0 if seg <= 0 else (at - s[i]) / seg
    return path_W[i] + f * (path_W[i + 1] - path_W[i])


def tangent(path_W: NDArray[np.float64], s: NDArray[np.float64], at_m: float) -> NDArray:
    """Unit direction of the path about ``at_m`` (over ±0.3 m); zero where it has none."""
    d = point_at(path_W, s, at_m + 0.3) - point_at(path_W, s, at_m - 0.3)
    n = float(np.linalg.norm(d))
    return d / n if n > 1e-9 else np.zeros(3)


def project(
    path_W: NDArray[np.float64], s: NDArray[np.float64], position_W: NDArray, from_m: float
) -> float:
    """Arc length of the path point closest to ``position_W``, searched from 0.5 m behind
    to 5 m ahead of ``from_m`` (the last projection), over the whole path if none is."""
    a, b = path_W[:-1], path_W[1:]
    ab = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    f = np.clip(np.einsum("ij,ij->i", position_W - a, ab) / length2, 0.0, 1.0)
    d = np.linalg.norm(a + f[:, None] * ab - position_W, axis=1)
    along = s[:-1] + f * np.sqrt(length2)
    window = (along >= from_m - 0.5) & (along <= from_m + 5.0)
    if not np.any(window):
        window[:] = True
    i = int(np.flatnonzero(window)[np.argmin(d[window])])
    return float(along[i])


def turn_speed_limit(
    path_W: NDArray[np.float64],
    s: NDArray[np.float64],
    from_m: float,
    accel_m_s2: float,
    lateral_accel_m_s2: float,
    horizon_m: float = 10.0,
) -> float:
    """Fastest speed at ``from_m`` that can brake (at ``accel_m_s2``) for every turn within
    ``horizon_m`` ahead, each taken at v = sqrt(a_lat · r), r the radius of the arc that
    rounds the vertex within half its shorter leg [m/s]; inf without turns."""
    limit = math.inf
    ahead = np.flatnonzero((s[1:-1] > from_m) & (s[1:-1] < from_m + horizon_m)) + 1
    for i in ahead:
        u, w = path_W[i] - path_W[i - 1], path_W[i + 1] - path_W[i]
        nu, nw = float(np.linalg.norm(u)), float(np.linalg.norm(w))
        if nu < 1e-9 or nw < 1e-9:
            continue
        turn = math.acos(float(np.clip(np.dot(u, w) / (nu * nw), -1.0, 1.0)))
        if turn < 1e-3:
            continue
        radius = 0.5 * min(nu, nw) / max(math.tan(turn / 2.0), 1e-6)
        v_turn = math.sqrt(lateral_accel_m_s2 * radius)
        limit = min(limit, math.sqrt(v_turn**2 + 2.0 * accel_m_s2 * (s[i] - from_m)))
    return limit


def chord_limit(
    path_W: NDArray[np.float64],
    s: NDArray[np.float64],
    from_m: float,
    to_m: float,
    tolerance_m: float,
) -> float:
    """The farthest arc length in [``from_m``, ``to_m``] whose point the straight line
    from the point at ``from_m`` reaches without passing more than ``tolerance_m`` from
    the path's vertices in between: a position controller heading for a reference round
    a corner flies that chord, not the path.  Never short of the first vertex past
    ``from_m`` (the chord to it has no vertex in between)."""
    start_W = point_at(path_W, s, from_m)

    def deviation(at_m: float) -> float:
        inner = path_W[(s > from_m) & (s < at_m)]
        if len(inner) == 0:
            return 0.0
        a, b = start_W, point_at(path_W, s, at_m)
        ab = b - a
        f = np.clip((inner - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        return float(np.max(np.linalg.norm(a + f[:, None] * ab - inner, axis=1)))

    if deviation(to_m) <= tolerance_m:
        return to_m
    after = s[s > from_m]
    lo = float(min(after[0], to_m)) if len(after) else to_m
    hi = to_m
    for _ in range(8):  # the deviation grows with the reach past a vertex: bisect
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if deviation(mid) <= tolerance_m else (lo, mid)
    return lo


def level(path_W: NDArray[np.float64]) -> NDArray[np.float64]:
    """The path with its height running straight from its start's to its end's, in
    proportion to the horizontal distance flown."""
    out = path_W.copy()
    flat = arc_lengths(out[:, :2])
    f = flat / flat[-1] if flat[-1] > 1e-9 else np.linspace(0.0, 1.0, len(flat))
    out[:, 2] = out[0, 2] + f * (out[-1, 2] - out[0, 2])
    return out
