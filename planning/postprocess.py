"""Shortcut and smooth a path without losing clearance.

Every new segment must keep ``min_distance_m`` from the field's undilated boxes, which
cover the true obstacles (``SceneGeometry.field_boxes``), so a new segment is never closer
to the true geometry than that.  A corner or a stretch whose new segment fails the check is
kept as it was: post-processing never makes the path's clearance worse than
min(its clearance before, min_distance_m).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from outcrop.planning.field import SigmoidField, segment_clear


def shortcut(path_W: NDArray[np.float64], field: SigmoidField, min_distance_m: float) -> NDArray:
    """Greedy shortcutting: from each kept point jump to the farthest clear point ahead,
    once from the start and once back from the goal.

    Parameters
    ----------
    path_W : (N, 3) float64, metres, world ENU
    field : SigmoidField
        Its undilated boxes are the obstacles checked against.
    min_distance_m : float
        Centre distance every new segment keeps from the boxes [m].

    Returns
    -------
    (M, 3) float64, M <= N, a subsequence of ``path_W`` with the same end points.
    """
    if len(path_W) <= 2:
        return path_W.copy()
    path = np.ascontiguousarray(path_W, dtype=np.float64)
    forward = path[_shortcut_indices(path, min_distance_m, field.params())]
    backward = np.ascontiguousarray(forward[::-1])  # a second pass from the goal's end
    return backward[_shortcut_indices(backward, min_distance_m, field.params())][::-1].copy()


def smooth(
    path_W: NDArray[np.float64],
    field: SigmoidField,
    min_distance_m: float,
    iterations: int = 3,
    max_cut_m: float = 1.0,
) -> NDArray:
    """Chaikin corner cutting, each cut at most ``max_cut_m`` from its corner.

    A corner P_i is replaced by two points on its adjacent segments when the chord between
    them is clear; otherwise it stays.  Each iteration roughly halves the turn angles.

    Parameters
    ----------
    path_W : (N, 3) float64, metres, world ENU
    field : SigmoidField
    min_distance_m : float
        Centre distance every chord keeps from the boxes [m].
    iterations : int
    max_cut_m : float
        Longest distance from a corner to where it is cut [m].

    Returns
    -------
    (M, 3) float64 with the same end points.
    """
    path = np.ascontiguousarray(path_W, dtype=np.float64)
    for _ in range(iterations):
        if len(path) <= 2:
            break
        path = _drop_duplicates(_chaikin_pass(path, min_distance_m, max_cut_m, field.params()))
    return path


def _drop_duplicates(path: NDArray, tol_m: float = 1e-6) -> NDArray:
    keep = np.ones(len(path), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(path, axis=0), axis=1) > tol_m
    keep[-1] = True
    return path[keep]


@numba.njit(cache=True, nogil=True)
def _shortcut_indices(path, min_distance, prm):  # pragma: no cover
    n = path.shape[0]
    keep = [0]
    i = 0
    while i < n - 1:
        # exponential search for a blocked point ahead, then bisect back to the last clear one
        good = i + 1
        jump = 1
        bad = n
        while True:
            j = min(i + jump, n - 1)
            if segment_clear(
                path[i, 0],
                path[i, 1],
                path[i, 2],
                path[j, 0],
                path[j, 1],
                path[j, 2],
                min_distance,
                0.02,
                prm,
            ):
                good = j
                if j == n - 1:
                    break
                jump *= 2
            else:
                bad = j
                break
        while bad - good > 1:
            mid = (good + bad) // 2
            if segment_clear(
                path[i, 0],
                path[i, 1],
                path[i, 2],
                path[mid, 0],
                path[mid, 1],
                path[mid, 2],
                min_distance,
                0.02,
                prm,
            ):
                good = mid
            else:
                bad = mid
        keep.append(good)
        i = good
    return np.array(keep)


@numba.njit(cache=True, nogil=True)
def _chaikin_pass(path, min_distance, max_cut, prm):  # pragma: no cover - compiled
    """One corner-cutting pass: each corner P_i becomes the two points at most ``max_cut``
    along its adjacent segments (a quarter of each) when the chord between them is clear."""
    n = path.shape[0]
    out = np.empty((2 * n, 3))
    out[0] = path[0]
    m = 1
    for i in range(1, n - 1):
        a = np.empty(3)
        b = np.empty(3)
        for j, other in enumerate((path[i - 1], path[i + 1])):
            d = other - path[i]
            length = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            f = min(0.25, max_cut / length) if length > 0 else 0.0
            if j == 0:
                a[:] = path[i] + f * d
            else:
                b[:] = path[i] + f * d
        if segment_clear(a[0], a[1], a[2], b[0], b[1], b[2], min_distance, 0.02, prm):
            out[m] = a
            out[m + 1] = b
            m += 2
        else:
            out[m] = path[i]
            m += 1
    out[m] = path[n - 1]
    return out[: m + 1].copy()
