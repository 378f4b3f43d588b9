"""Accuracy of an occupancy map against the known surface, for ``outcrop bench mapping``.

:func:`voxel_tolerance_m` (the "within one voxel" rule), :class:`SurfaceAccuracy` and
:func:`surface_accuracy` (precision and recall of occupied voxel centres against the true
surface) and :func:`thin_points` (one surface sample per cell, so that a surface counts by
its area).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

__all__ = ["SurfaceAccuracy", "surface_accuracy", "thin_points", "voxel_tolerance_m"]

Float64Array = NDArray[np.float64]


def voxel_tolerance_m(resolution_m: float) -> float:
    """ "Within one voxel" [m]: ``resolution_m · (1 + √3/2)``.

    A voxel that contains a surface point has its centre within half its diagonal,
    √3/2 · res, of the surface; allowing the occupied voxel to be off by one voxel along
    one axis adds res.  The same bound covers recall: a surface point is within
    √(1.5² + 0.5² + 0.5²) · res ≈ 1.66 · res of the centre of its own voxel's face
    neighbours, and within √3/2 · res of its own voxel's centre.
    """
    if not (math.isfinite(resolution_m) and resolution_m > 0):
        raise ValueError(f"resolution_m must be finite and > 0, got {resolution_m!r}")
    return resolution_m * (1.0 + math.sqrt(3.0) / 2.0)


@dataclass(frozen=True)
class SurfaceAccuracy:
    """Occupied voxels against the true surface.

    Attributes
    ----------
    precision : float
        Fraction of occupied voxel centres within ``tolerance_m`` of the true surface
        (NaN when there is no occupied voxel).
    recall : float
        Fraction of surface samples within ``tolerance_m`` of an occupied voxel centre
        (NaN when there is no sample).
    n_occupied, n_surface : int
        Occupied voxels and surface samples counted.
    tolerance_m : float
    """

    precision: float
    recall: float
    n_occupied: int
    n_surface: int
    tolerance_m: float


def surface_accuracy(
    occupied_W: ArrayLike,
    surface_W: ArrayLike,
    signed_distance: Callable[[Float64Array], Float64Array],
    tolerance_m: float,
) -> SurfaceAccuracy:
    """Precision and recall of occupied voxels against a known surface.

    Parameters
    ----------
    occupied_W : (K, 3) float, metres, world ENU
        Centres of the occupied voxels.
    surface_W : (M, 3) float, metres, world ENU
        Sample points on the surfaces the sensor saw.
    signed_distance : callable, (N, 3) float64 [m] -> (N,) float64 [m]
        Distance to the true surface (sign ignored), e.g. ``scene.geometry.signed_distance``.
    tolerance_m : float
        "Within one voxel", see :func:`voxel_tolerance_m`.
    """
    occ = np.asarray(occupied_W, dtype=np.float64)
    surf = np.asarray(surface_W, dtype=np.float64)
    for name, arr in (("occupied_W", occ), ("surface_W", surf)):
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    if not (math.isfinite(tolerance_m) and tolerance_m > 0):
        raise ValueError(f"tolerance_m must be finite and > 0, got {tolerance_m!r}")
    precision = recall = math.nan
    if len(occ):
        d = np.abs(np.asarray(signed_distance(occ), dtype=np.float64)).reshape(-1)
        precision = float(np.count_nonzero(d <= tolerance_m) / len(occ))
    if len(surf):
        recall = 0.0
        if len(occ):
            dist, _ = cKDTree(occ).query(surf, k=1, distance_upper_bound=tolerance_m)
            recall = float(np.count_nonzero(np.isfinite(dist)) / len(surf))
    return SurfaceAccuracy(precision, recall, int(len(occ)), int(len(surf)), float(tolerance_m))


def thin_points(points_W: ArrayLike, cell_m: float) -> Float64Array:
    """One point per cubic cell of edge ``cell_m`` (the first in order), so that a surface
    seen by many pixels or frames counts by its area, not by how often it was seen.

    Parameters
    ----------
    points_W : (N, 3) float, metres
    cell_m : float, cell edge [m]

    Returns
    -------
    (M, 3) float64, M <= N, in the input's order.
    """
    pts = np.asarray(points_W, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_W must have shape (N, 3), got {pts.shape}")
    if not (math.isfinite(cell_m) and cell_m > 0):
        raise ValueError(f"cell_m must be finite and > 0, got {cell_m!r}")
    if len(pts) == 0:
        return pts.copy()
    ijk = np.floor(pts / cell_m).astype(np.int64)
    ijk -= ijk.min(axis=0)
    span = ijk.max(axis=0) + 1
    packed = (ijk[:, 0] * span[1] + ijk[:, 1]) * span[2] + ijk[:, 2]
    _, first = np.unique(packed, return_index=True)
    return pts[np.sort(first)]
