"""Obstacle boxes grown up and down into space the sensor has not seen.

A sensor with a narrow vertical view (the Evo 64px: 15°) maps a band of whatever it flies
level past.  A planner that takes unknown space for free then routes the path just over or
under the band, and the vehicle, rounding the band's edge, comes close in front of a face
that goes on unseen before it sees it.  :func:`grow_into_unseen` grows each box's top
(bottom) by ``pad_m`` where most of the space just above (below) it is unknown in a map of
what was looked at; a top or bottom over space the rays crossed, or against another mapped
obstacle, stays where it is.

The sides grow only where they are hidden from the vehicle (``shadow_m``): a face whose
plane the vehicle is behind cannot have been seen, and rock goes on behind what the
sensor saw of it (a window's sill, seen from the front, is as deep as its wall).  Growing
every side, the faces toward the vehicle too, was tried on the flight bench and did worse:
fronts grew toward the vehicle through gaps between the 64 rays, and the vehicle, kept
away, ran out of time searching along walls.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import Occupancy

__all__ = ["grow_into_unseen"]

_FRACTIONS = np.linspace(0.1, 0.9, 4)  # where a top or bottom is sampled, along x and y


def grow_into_unseen(
    lo_W: ArrayLike,
    hi_W: ArrayLike,
    seen: OccupancyMap,
    pad_m: float,
    bounds_min_W: ArrayLike,
    bounds_max_W: ArrayLike,
    viewpoint_W: ArrayLike | None = None,
    shadow_m: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Grow the boxes (lo, hi), (K, 3) metres, into unseen space; returns the new (lo, hi).

    A top (bottom) moves out by ``pad_m``, not past the bounds (a box already past them
    stays as it is), when more than half of 16 points just beyond it (in the next voxel:
    the boxes are merged voxels) are unknown in ``seen``.  With a ``viewpoint_W``, a
    vertical side whose plane the viewpoint is behind moves out by ``shadow_m`` by the
    same test.
    """
    lo = np.array(lo_W, dtype=np.float64).reshape(-1, 3)
    hi = np.array(hi_W, dtype=np.float64).reshape(-1, 3)
    if len(lo) == 0:
        return lo, hi
    bmin = np.asarray(bounds_min_W, dtype=np.float64).reshape(3)
    bmax = np.asarray(bounds_max_W, dtype=np.float64).reshape(3)
    new_lo, new_hi = lo.copy(), hi.copy()
    up, down = _unknown_beyond(lo, hi, 2, True, seen), _unknown_beyond(lo, hi, 2, False, seen)
    # never shrinks a box that already reaches past the bounds
    new_hi[up, 2] = np.maximum(hi[up, 2], np.minimum(hi[up, 2] + pad_m, bmax[2]))
    new_lo[down, 2] = np.minimum(lo[down, 2], np.maximum(lo[down, 2] - pad_m, bmin[2]))
    if viewpoint_W is not None and shadow_m > 0:
        eye = np.asarray(viewpoint_W, dtype=np.float64).reshape(3)
        for axis in (0, 1):
            out = (eye[axis] < hi[:, axis]) & _unknown_beyond(lo, hi, axis, True, seen)
            new_hi[out, axis] = hi[out, axis] + shadow_m
            back = (eye[axis] > lo[:, axis]) & _unknown_beyond(lo, hi, axis, False, seen)
            new_lo[back, axis] = lo[back, axis] - shadow_m
    return new_lo, new_hi


def _unknown_beyond(
    lo: NDArray[np.float64], hi: NDArray[np.float64], axis: int, out: bool, seen: OccupancyMap
) -> NDArray[np.bool_]:
    """(K,) True where more than half of 16 points just beyond each box's face across
    ``axis`` (its high face when ``out``, else its low one) are unknown in ``seen``."""
    step = 0.25 * seen.config.resolution_m
    u, v = (a for a in range(3) if a != axis)
    fu, fv = (f.ravel() for f in np.meshgrid(_FRACTIONS, _FRACTIONS, indexing="ij"))
    points = np.empty((len(lo), len(fu), 3))
    points[:, :, u] = lo[:, None, u] + fu[None] * (hi - lo)[:, None, u]
    points[:, :, v] = lo[:, None, v] + fv[None] * (hi - lo)[:, None, v]
    points[:, :, axis] = (hi[:, axis] + step if out else lo[:, axis] - step)[:, None]
    states = seen.query(points.reshape(-1, 3)).reshape(len(lo), -1)
    return np.asarray(np.mean(states == int(Occupancy.UNKNOWN), axis=1) > 0.5)
