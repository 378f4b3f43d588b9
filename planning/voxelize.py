"""Obstacles → axis-aligned boxes: the box sources of the potential field (SEED.md).

Every function returns ``(lo, hi)``, two (K, 3) float64 arrays [m, world ENU] of box
corners, with two guarantees for a resolution ``r`` [m]:

* **cover** — the union of the boxes contains the obstacle (a superset: nothing of the
  obstacle is left outside a box, so a field built on the boxes never misses it);
* **tight** — every point of every box is within ``r`` of the obstacle, so the union's
  surface lies within ``r`` of the true surface.

and as few boxes as that allows, using the shape where it helps:

* an axis-aligned box is itself (1 box); a box turned by a multiple of 90° as well;
* a yawed box or a vertical cylinder is a vertical prism: it is cut into slabs of width
  ≤ r along x (or y), each slab covered by one full-height box over the slab's extent —
  about (2·radius / r) boxes for a cylinder, none stacked;
* a sphere is cut into columns whose footprint diagonal is ≤ r, each covered by one box
  over the sphere's vertical extent above the footprint's nearest point;
* a triangle mesh is voxelised with voxel edge r/√3 (so a voxel that touches a triangle
  is within r of it): every voxel a triangle touches is marked (triangle–box separating
  axis test, Akenine-Möller 2001, "Fast 3D triangle-box overlap testing"), the interior of
  a watertight mesh is optionally filled, and the voxels are merged greedily into boxes
  (grow along x, then y, then z); this is :mod:`outcrop.planning.mesh_voxels`.

For the prisms: a slab of width w over a convex footprint is covered by the footprint's
extent inside the slab, and any point of that box is within w of the footprint (the
footprint's top boundary inside a slab is concave, so the box lies within w of the chord
to its peak). For the sphere columns: a column over a footprint of diagonal δ reaches at
most r_s + δ from the centre.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Iterator

import numpy as np
from numpy.typing import ArrayLike, NDArray

Boxes = tuple[NDArray[np.float64], NDArray[np.float64]]

__all__ = [
    "Boxes",
    "box_to_boxes",
    "check_resolution",
    "cylinder_to_boxes",
    "quiet_numba_threading",
    "sphere_to_boxes",
]


@contextlib.contextmanager
def quiet_numba_threading() -> Iterator[None]:
    """Run numba parallel kernels without numba's one-time TBB notice.

    Open3D ships an older TBB than numba accepts; on its first parallel launch numba then
    warns that it falls back to another threading layer (OpenMP or its work queue), which
    works the same. The notice is noise in command-line output, so it is silenced here
    (only that message, only around the launch; no global settings are changed).
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The TBB threading layer requires")
        yield


def check_resolution(resolution_m: float) -> float:
    res = float(resolution_m)
    if not math.isfinite(res) or res <= 0.0:
        raise ValueError(f"resolution_m: must be finite and > 0, got {resolution_m!r}")
    return res


def _slab_edges(lo: float, hi: float, width_m: float) -> NDArray[np.float64]:
    """Edges of the fewest equal slabs of width <= width_m covering [lo, hi]."""
    n = max(1, math.ceil((hi - lo) / width_m - 1e-9))
    return np.linspace(lo, hi, n + 1)


def _convex_slab_range(poly: NDArray[np.float64], a0: float, a1: float) -> tuple[float, float]:
    """Extent along column 1 of the convex polygon ``poly`` (n, 2) inside a0 <= col 0 <= a1."""
    values = [p[1] for p in poly if a0 <= p[0] <= a1]
    for p, q in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        for a in (a0, a1):
            if (p[0] - a) * (q[0] - a) <= 0.0 and p[0] != q[0]:
                t = (a - p[0]) / (q[0] - p[0])
                values.append(p[1] + t * (q[1] - p[1]))
    return min(values), max(values)


def box_to_boxes(
    center_W: ArrayLike, size_m: ArrayLike, yaw_deg: float, resolution_m: float
) -> Boxes:
    """Boxes covering a box turned by ``yaw_deg`` about +z (see the module docstring).

    Parameters
    ----------
    center_W : array-like, (3,) float, metres, world ENU
    size_m : array-like, (3,) float, metres
        Full edge lengths along the box's own axes.
    yaw_deg : float
        Counter-clockwise rotation about +z [deg].
    resolution_m : float
        Slab width, the tightness bound [m].
    """
    res = check_resolution(resolution_m)
    c = np.asarray(center_W, dtype=np.float64)
    half = 0.5 * np.asarray(size_m, dtype=np.float64)
    quarter_turns = round(yaw_deg / 90.0)
    if abs(yaw_deg - 90.0 * quarter_turns) < 1e-9:
        if quarter_turns % 2:
            half = half[[1, 0, 2]]
        return (c - half)[None, :], (c + half)[None, :]
    cos, sin = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    corners = np.array(
        [[sx * half[0], sy * half[1]] for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    )
    poly = c[:2] + corners @ np.array([[cos, sin], [-sin, cos]])  # box frame -> world xy
    # Slabs across the axis with the smaller extent: fewer boxes, same bound.
    axis = 0 if np.ptp(poly[:, 0]) <= np.ptp(poly[:, 1]) else 1
    poly_a = poly[:, [axis, 1 - axis]]
    edges = _slab_edges(poly_a[:, 0].min(), poly_a[:, 0].max(), res)
    lo = np.empty((edges.size - 1, 3))
    hi = np.empty((edges.size - 1, 3))
    for i, (a0, a1) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        b0, b1 = _convex_slab_range(poly_a, a0, a1)
        lo[i, axis], hi[i, axis] = a0, a1
        lo[i, 1 - axis], hi[i, 1 - axis] = b0, b1
    lo[:, 2], hi[:, 2] = c[2] - half[2], c[2] + half[2]
    return lo, hi


def cylinder_to_boxes(
    center_W: ArrayLike, radius_m: float, height_m: float, resolution_m: float
) -> Boxes:
    """Full-height boxes (x slabs of width <= resolution_m) covering a vertical cylinder.

    Parameters
    ----------
    center_W : array-like, (3,) float, metres, world ENU
        Middle of the axis.
    radius_m, height_m : float
        Radius and full height [m].
    resolution_m : float
        Slab width, the tightness bound [m].
    """
    res = check_resolution(resolution_m)
    c = np.asarray(center_W, dtype=np.float64)
    edges = _slab_edges(c[0] - radius_m, c[0] + radius_m, res) - c[0]
    a0, a1 = edges[:-1], edges[1:]
    nearest = np.where((a0 <= 0.0) & (a1 >= 0.0), 0.0, np.minimum(np.abs(a0), np.abs(a1)))
    half_y = np.sqrt(np.maximum(radius_m**2 - nearest**2, 0.0))
    n = a0.size
    lo = np.column_stack([c[0] + a0, c[1] - half_y, np.full(n, c[2] - 0.5 * height_m)])
    hi = np.column_stack([c[0] + a1, c[1] + half_y, np.full(n, c[2] + 0.5 * height_m)])
    return lo, hi


def sphere_to_boxes(center_W: ArrayLike, radius_m: float, resolution_m: float) -> Boxes:
    """Columns (footprint diagonal <= resolution_m) covering a ball.

    Parameters
    ----------
    center_W : array-like, (3,) float, metres, world ENU
    radius_m : float
        Radius [m].
    resolution_m : float
        Tightness bound [m].
    """
    res = check_resolution(resolution_m)
    c = np.asarray(center_W, dtype=np.float64)
    edges = _slab_edges(-radius_m, radius_m, res / math.sqrt(2.0))
    a0, a1 = np.meshgrid(edges[:-1], edges[:-1], indexing="ij")
    b0, b1 = np.meshgrid(edges[1:], edges[1:], indexing="ij")  # (x0, y0) and (x1, y1)
    near_x = np.where((a0 <= 0.0) & (b0 >= 0.0), 0.0, np.minimum(np.abs(a0), np.abs(b0)))
    near_y = np.where((a1 <= 0.0) & (b1 >= 0.0), 0.0, np.minimum(np.abs(a1), np.abs(b1)))
    keep = near_x**2 + near_y**2 < radius_m**2
    near_x, near_y = near_x[keep], near_y[keep]
    x0, y0, x1, y1 = a0[keep], a1[keep], b0[keep], b1[keep]
    reach_x = np.sqrt(radius_m**2 - near_y**2)  # the disk's x extent within the column's y
    reach_y = np.sqrt(radius_m**2 - near_x**2)
    half_z = np.sqrt(radius_m**2 - near_x**2 - near_y**2)
    lo = c + np.column_stack([np.maximum(x0, -reach_x), np.maximum(y0, -reach_y), -half_z])
    hi = c + np.column_stack([np.minimum(x1, reach_x), np.minimum(y1, reach_y), half_z])
    solid = np.all(hi > lo, axis=1)  # columns that only graze the sphere cover nothing
    return lo[solid], hi[solid]
