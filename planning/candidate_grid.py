"""The candidate grid of :class:`outcrop.planning.geometry.SceneGeometry`, compiled with numba.

Kernel tables of the primitives (yawed boxes, vertical capped cylinders, spheres), their
closed-form signed distances, the candidate lists of each cell of the uniform grid, and the
point queries through them. Why a cell's candidates give the exact distance is in
:mod:`outcrop.planning.geometry`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np
from numpy.typing import NDArray

from outcrop.planning.obstacles import BoxObstacle, CylinderObstacle, Obstacle, SphereObstacle

__all__ = ["candidate_lists", "primitives", "sd_point", "sd_points"]

_BOX, _CYLINDER, _SPHERE = 0, 1, 2  # primitive codes of the numba kernels


@numba.njit(cache=True, nogil=True, inline="always")
def _primitive_sd(
    kind: int, params: NDArray[np.float64], k: int, x: float, y: float, z: float
) -> float:
    """Signed distance [m] of (x, y, z) to primitive k; params row layout in primitives."""
    dx = x - params[k, 0]
    dy = y - params[k, 1]
    dz = z - params[k, 2]
    if kind == _SPHERE:
        return math.sqrt(dx * dx + dy * dy + dz * dz) - params[k, 3]
    if kind == _CYLINDER:
        qa = math.sqrt(dx * dx + dy * dy) - params[k, 3]
        qb = abs(dz) - params[k, 4]
        ra, rb = max(qa, 0.0), max(qb, 0.0)
        return math.sqrt(ra * ra + rb * rb) + min(max(qa, qb), 0.0)
    cos, sin = params[k, 6], params[k, 7]  # box: rotate into its own frame (by −yaw)
    qa = abs(cos * dx + sin * dy) - params[k, 3]
    qb = abs(-sin * dx + cos * dy) - params[k, 4]
    qc = abs(dz) - params[k, 5]
    ra, rb, rc = max(qa, 0.0), max(qb, 0.0), max(qc, 0.0)
    return math.sqrt(ra * ra + rb * rb + rc * rc) + min(max(qa, qb, qc), 0.0)


@numba.njit(cache=True, nogil=True, inline="always")
def _cell_of(
    x: float,
    y: float,
    z: float,
    grid_lo: NDArray[np.float64],
    inv_cell: float,
    dims: NDArray[np.int64],
) -> int:
    """Linear index of the grid cell holding (x, y, z), or −1 outside the grid."""
    fx = (x - grid_lo[0]) * inv_cell
    fy = (y - grid_lo[1]) * inv_cell
    fz = (z - grid_lo[2]) * inv_cell
    if fx < 0.0 or fy < 0.0 or fz < 0.0:
        return -1
    ix, iy, iz = int(fx), int(fy), int(fz)
    if ix >= dims[0] or iy >= dims[1] or iz >= dims[2]:
        return -1
    return (ix * dims[1] + iy) * dims[2] + iz


@numba.njit(cache=True, nogil=True)
def _nearest(
    x: float,
    y: float,
    z: float,
    cell: int,
    kinds: NDArray[np.int64],
    params: NDArray[np.float64],
    offsets: NDArray[np.int64],
    cands: NDArray[np.int64],
) -> float:
    """Minimum primitive distance at one point: the cell's candidates, or all primitives."""
    best = np.inf
    if cell >= 0:
        for t in range(offsets[cell], offsets[cell + 1]):
            k = cands[t]
            best = min(best, _primitive_sd(kinds[k], params, k, x, y, z))
    else:
        for k in range(kinds.shape[0]):
            best = min(best, _primitive_sd(kinds[k], params, k, x, y, z))
    return best


@numba.njit(cache=True, nogil=True, parallel=True)
def sd_points(
    points: NDArray[np.float64],
    kinds: NDArray[np.int64],
    params: NDArray[np.float64],
    grid_lo: NDArray[np.float64],
    inv_cell: float,
    dims: NDArray[np.int64],
    offsets: NDArray[np.int64],
    cands: NDArray[np.int64],
    out_d: NDArray[np.float64],
    out_cell: NDArray[np.int64],
) -> None:
    for i in numba.prange(points.shape[0]):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        cell = _cell_of(x, y, z, grid_lo, inv_cell, dims)
        out_cell[i] = cell
        out_d[i] = _nearest(x, y, z, cell, kinds, params, offsets, cands)


@numba.njit(cache=True, nogil=True)
def sd_point(
    x: float,
    y: float,
    z: float,
    kinds: NDArray[np.int64],
    params: NDArray[np.float64],
    grid_lo: NDArray[np.float64],
    inv_cell: float,
    dims: NDArray[np.int64],
    offsets: NDArray[np.int64],
    cands: NDArray[np.int64],
) -> tuple[float, int]:
    cell = _cell_of(x, y, z, grid_lo, inv_cell, dims)
    return _nearest(x, y, z, cell, kinds, params, offsets, cands), cell


def candidate_lists(
    centers: NDArray[np.float64],
    slack: float,
    kinds: NDArray[np.int64],
    params: NDArray[np.float64],
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """CSR lists (offsets (M+1,), indices) of the primitives k with
    d_k(c) <= min_j d_j(c) + slack at each cell centre c, without testing every primitive.

    Each primitive k lies in a ball of radius R_k about its centre, so
    |c − centre_k| − R_k <= d_k(c) <= |c − centre_k| + R_k.  The nearest few centres give
    an upper bound U(c) of min_j d_j(c); a primitive can be a candidate only if
    |c − centre_k| <= U(c) + slack + R_k.  Primitives are grouped by radius (factors of
    two), one KD-tree per group, so each group is searched with its own largest radius.
    Same lists as the brute force, at a fraction of the cost for many primitives
    (occupancy-map voxels).
    """
    n = len(kinds)
    if n <= 64:  # few primitives: every one is a pre-candidate of every cell
        pre_offsets = np.arange(len(centers) + 1, dtype=np.int64) * n
        pre = np.tile(np.arange(n, dtype=np.int64), len(centers))
        return _filter_candidates(centers, slack, kinds, params, pre_offsets, pre)
    from scipy.spatial import cKDTree

    radii = np.linalg.norm(params[:, 3:6], axis=1)  # half sizes or radius and half height
    group = np.ceil(np.log2(np.maximum(radii, 1e-3) / 0.25)).astype(np.int64)
    trees = []
    upper = np.full(len(centers), np.inf)
    for g in np.unique(group):
        ids = np.flatnonzero(group == g)
        tree = cKDTree(params[ids, :3])
        k = min(4, len(ids))
        dd, ii = tree.query(centers, k=k)
        dd, ii = dd.reshape(len(centers), k), ii.reshape(len(centers), k)
        upper = np.minimum(upper, np.min(dd + radii[ids][ii], axis=1))
        trees.append((ids, tree, float(radii[ids].max())))
    parts = []
    for ids, tree, r_max in trees:
        near = tree.query_ball_point(centers, upper + slack + r_max)
        lengths = np.fromiter((len(x) for x in near), dtype=np.int64, count=len(near))
        flat = np.concatenate([np.asarray(x, dtype=np.int64) for x in near]) if lengths.sum() else (
            np.zeros(0, dtype=np.int64)
        )  # fmt: skip
        parts.append((lengths, ids[flat]))
    lengths = np.sum([p[0] for p in parts], axis=0)
    pre_offsets = np.zeros(len(centers) + 1, dtype=np.int64)
    np.cumsum(lengths, out=pre_offsets[1:])
    pre = np.empty(pre_offsets[-1], dtype=np.int64)
    fill = pre_offsets[:-1].copy()
    for part_lengths, part_ids in parts:
        _scatter_candidates(fill, part_lengths, part_ids, pre)
    return _filter_candidates(centers, slack, kinds, params, pre_offsets, pre)


@numba.njit(cache=True, nogil=True)
def _scatter_candidates(fill, lengths, flat, pre):  # pragma: no cover - compiled
    """Append each cell's run of ``flat`` (lengths[m] items) at position fill[m]."""
    src = 0
    for m in range(len(lengths)):
        for j in range(lengths[m]):
            pre[fill[m] + j] = flat[src + j]
        fill[m] += lengths[m]
        src += lengths[m]


@numba.njit(cache=True, nogil=True, parallel=True)
def _filter_candidates(centers, slack, kinds, params, pre_offsets, pre):  # pragma: no cover
    """Keep, per cell, the pre-candidates with d_k(c) <= min_j d_j(c) + slack (CSR)."""
    m_cells = centers.shape[0]
    best = np.full(m_cells, np.inf)
    counts = np.zeros(m_cells, np.int64)
    for m in numba.prange(m_cells):
        x, y, z = centers[m, 0], centers[m, 1], centers[m, 2]
        for t in range(pre_offsets[m], pre_offsets[m + 1]):
            k = pre[t]
            best[m] = min(best[m], _primitive_sd(kinds[k], params, k, x, y, z))
        for t in range(pre_offsets[m], pre_offsets[m + 1]):
            k = pre[t]
            if _primitive_sd(kinds[k], params, k, x, y, z) <= best[m] + slack:
                counts[m] += 1
    offsets = np.zeros(m_cells + 1, np.int64)
    offsets[1:] = np.cumsum(counts)
    cands = np.empty(offsets[-1], np.int64)
    for m in numba.prange(m_cells):
        x, y, z = centers[m, 0], centers[m, 1], centers[m, 2]
        t = offsets[m]
        for s in range(pre_offsets[m], pre_offsets[m + 1]):
            k = pre[s]
            if _primitive_sd(kinds[k], params, k, x, y, z) <= best[m] + slack:
                cands[t] = k
                t += 1
    return offsets, cands


def primitives(obstacles: Sequence[Obstacle]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Kernel tables: kinds (K,) and params (K, 8) = centre xyz, a, b, c, cos yaw, sin yaw.

    box: a, b, c = half sizes; cylinder: a = radius, b = half height; sphere: a = radius.
    """
    kinds: list[int] = []
    rows: list[list[float]] = []
    for ob in obstacles:
        if isinstance(ob, BoxObstacle):
            yaw = math.radians(ob.yaw_deg)
            kinds.append(_BOX)
            rows.append([*ob.center_W, *(0.5 * ob.size_m), math.cos(yaw), math.sin(yaw)])
        elif isinstance(ob, CylinderObstacle):
            kinds.append(_CYLINDER)
            rows.append([*ob.center_W, ob.radius_m, 0.5 * ob.height_m, 0.0, 1.0, 0.0])
        elif isinstance(ob, SphereObstacle):
            kinds.append(_SPHERE)
            rows.append([*ob.center_W, ob.radius_m, 0.0, 0.0, 1.0, 0.0])
    return np.array(kinds, dtype=np.int64), np.array(rows, dtype=np.float64).reshape(-1, 8)
