"""True distances from points to a scene's obstacles (not the potential field).

The signed distance of a point p to an obstacle O is

    d(p) = +dist(p, ∂O)  outside O,    d(p) = −dist(p, ∂O)  inside O,

and the scene's distance is the minimum over obstacles. Outside every obstacle this is the
exact distance to the nearest surface [m]; inside, it is negative with magnitude the
penetration into the obstacle that contains the point most deeply (a lower bound of the
depth when obstacles overlap). Open meshes have no inside: their distance is unsigned
(see :mod:`planning.mesh_io`).

Primitives (yawed boxes, vertical capped cylinders, spheres) use the closed-form distance
of a convex shape q ↦ |max(q, 0)| + min(max_a q_a, 0) (e.g. Quílez, "distance functions"),
compiled with numba. A uniform *candidate grid* keeps queries cheap without giving up
exactness: a signed distance is 1-Lipschitz, so for a cell of centre c and half-diagonal h
an obstacle i can be the nearest one to a point of the cell only if

    d_i(c) − h ≤ min_j d_j(c) + h,

and each cell stores just those candidates (typically one to three). Points outside the grid
are checked against every primitive. Meshes are queried through Open3D only where a
per-cell lower bound d_mesh(c) − h says they could beat the nearest primitive.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import partial

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.planning import mesh_voxels, voxelize
from outcrop.planning.obstacles import (
    BoxObstacle,
    CylinderObstacle,
    MeshObstacle,
    Obstacle,
    SphereObstacle,
)

__all__ = ["SceneGeometry"]

_BOX, _CYLINDER, _SPHERE = 0, 1, 2  # primitive codes of the numba kernels


@numba.njit(cache=True, inline="always")
def _primitive_sd(
    kind: int, params: NDArray[np.float64], k: int, x: float, y: float, z: float
) -> float:
    """Signed distance [m] of (x, y, z) to primitive k; params row layout in _primitives."""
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


@numba.njit(cache=True, inline="always")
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


@numba.njit(cache=True)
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


@numba.njit(cache=True, parallel=True)
def _sd_points(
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


@numba.njit(cache=True)
def _sd_point(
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


def _candidate_lists(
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


@numba.njit(cache=True)
def _scatter_candidates(fill, lengths, flat, pre):  # pragma: no cover - compiled
    """Append each cell's run of ``flat`` (lengths[m] items) at position fill[m]."""
    src = 0
    for m in range(len(lengths)):
        for j in range(lengths[m]):
            pre[fill[m] + j] = flat[src + j]
        fill[m] += lengths[m]
        src += lengths[m]


@numba.njit(cache=True, parallel=True)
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


def _primitives(obstacles: Sequence[Obstacle]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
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


def _extent(ob: Obstacle) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Axis-aligned bounding box (lo, hi) of one obstacle [m, world ENU]."""
    if isinstance(ob, MeshObstacle):
        return ob.vertices_W.min(axis=0), ob.vertices_W.max(axis=0)
    if isinstance(ob, BoxObstacle):
        c, s = abs(math.cos(math.radians(ob.yaw_deg))), abs(math.sin(math.radians(ob.yaw_deg)))
        hx, hy, hz = 0.5 * ob.size_m
        half = np.array([c * hx + s * hy, s * hx + c * hy, hz])
    elif isinstance(ob, CylinderObstacle):
        half = np.array([ob.radius_m, ob.radius_m, 0.5 * ob.height_m])
    else:
        half = np.full(3, ob.radius_m)
    return ob.center_W - half, ob.center_W + half


class SceneGeometry:
    """Exact signed distances to a fixed set of obstacles, and their field boxes.

    Parameters
    ----------
    obstacles : sequence of Obstacle
    domain_min_W, domain_max_W : array-like, (3,) float, metres, world ENU, optional
        Region where queries are expected (a scene's bounds). The candidate grid covers it
        and the obstacles; queries elsewhere are still exact, only slower.
    hash_cells : int
        Number of cells of the candidate grid (more cells: fewer candidates per cell,
        longer construction).
    """

    def __init__(
        self,
        obstacles: Sequence[Obstacle],
        *,
        domain_min_W: ArrayLike | None = None,
        domain_max_W: ArrayLike | None = None,
        hash_cells: int = 32768,
    ) -> None:
        self._obstacles = tuple(obstacles)
        for i, ob in enumerate(self._obstacles):
            if not isinstance(ob, (BoxObstacle, CylinderObstacle, SphereObstacle, MeshObstacle)):
                raise TypeError(f"obstacles[{i}]: expected an Obstacle, got {type(ob).__name__}")
        if int(hash_cells) < 1:
            raise ValueError(f"hash_cells: must be >= 1, got {hash_cells!r}")
        self._kinds, self._params = _primitives(self._obstacles)
        extents = [_extent(ob) for ob in self._obstacles]
        if extents:
            self._min_W = np.min([lo for lo, _ in extents], axis=0)
            self._max_W = np.max([hi for _, hi in extents], axis=0)
        else:
            self._min_W, self._max_W = np.full(3, np.inf), np.full(3, -np.inf)
        for array in (self._min_W, self._max_W):
            array.setflags(write=False)

        meshes = [ob for ob in self._obstacles if isinstance(ob, MeshObstacle)]
        if meshes:
            from outcrop.planning.mesh_io import (
                MeshDistance,  # imports open3d (~1 s): only if needed
            )

            self._meshes = [MeshDistance(ob.vertices_W, ob.triangles) for ob in meshes]
        else:
            self._meshes = []

        lo, hi = self._min_W.copy(), self._max_W.copy()
        if domain_min_W is not None and domain_max_W is not None:
            lo = np.minimum(lo, np.asarray(domain_min_W, dtype=np.float64))
            hi = np.maximum(hi, np.asarray(domain_max_W, dtype=np.float64))
        if not extents and (domain_min_W is None or domain_max_W is None):
            lo, hi = np.zeros(3), np.ones(3)  # nothing to find: any grid will do
        size = np.maximum(hi - lo, 1e-3)
        cell = float(np.cbrt(np.prod(size) / int(hash_cells)))
        cell = max(cell, float(size.max()) / int(hash_cells))
        self._dims = np.maximum(np.ceil(size / cell), 1).astype(np.int64)
        self._grid_lo = lo
        self._inv_cell = 1.0 / cell
        axes = [lo[a] + (np.arange(self._dims[a]) + 0.5) * cell for a in range(3)]
        centers = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        half_diagonal = 0.5 * math.sqrt(3.0) * cell
        tolerance = 1e-9 * (1.0 + float(np.abs(centers).max()))
        with voxelize.quiet_numba_threading():
            self._offsets, self._cands = _candidate_lists(
                centers, 2.0 * half_diagonal + tolerance, self._kinds, self._params
            )
        # Lower bounds of each mesh's distance over each cell; float32 inside Open3D.
        mesh_tolerance = 1e-5 * (1.0 + float(np.abs(centers).max()))
        self._mesh_lower = [
            m.signed_distance(centers) - half_diagonal - mesh_tolerance for m in self._meshes
        ]
        self._box_cache: dict[tuple[float, bool], voxelize.Boxes] = {}

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """The obstacles, in the order given."""
        return self._obstacles

    @property
    def obstacles_min_W(self) -> NDArray[np.float64]:
        """(3,) float64 [m, world ENU]: lower corner of all obstacles (+inf when none)."""
        return self._min_W

    @property
    def obstacles_max_W(self) -> NDArray[np.float64]:
        """(3,) float64 [m, world ENU]: upper corner of all obstacles (−inf when none)."""
        return self._max_W

    def signed_distance(self, points_W: ArrayLike) -> NDArray[np.float64]:
        """Distance from each point to the nearest obstacle surface.

        Parameters
        ----------
        points_W : array-like, (N, 3) float, metres, world ENU
            Any leading shape (..., 3) is accepted.

        Returns
        -------
        (N,) float64, metres
            Positive outside, negative inside an obstacle (unsigned near an open mesh);
            +inf when the scene has no obstacles.
        """
        pts = np.asarray(points_W, dtype=np.float64)
        if pts.ndim < 1 or pts.shape[-1] != 3:
            raise ValueError(f"points_W: expected shape (N, 3), got {pts.shape}")
        flat = np.ascontiguousarray(pts.reshape(-1, 3))
        if not np.all(np.isfinite(flat)):
            bad = flat[~np.all(np.isfinite(flat), axis=1)][0]
            raise ValueError(f"points_W: every coordinate must be finite, got {bad.tolist()}")
        dist = np.empty(flat.shape[0])
        cell = np.empty(flat.shape[0], dtype=np.int64)
        with voxelize.quiet_numba_threading():
            _sd_points(
                flat,
                self._kinds,
                self._params,
                self._grid_lo,
                self._inv_cell,
                self._dims,
                self._offsets,
                self._cands,
                dist,
                cell,
            )
        for mesh, lower in zip(self._meshes, self._mesh_lower, strict=True):
            outside = cell < 0
            need = np.flatnonzero(outside | (dist > lower[np.where(outside, 0, cell)]))
            if need.size:
                dist[need] = np.minimum(dist[need], mesh.signed_distance(flat[need]))
        return dist.reshape(pts.shape[:-1])

    def nearest_distance(self, point_W: Sequence[float] | NDArray[np.float64]) -> float:
        """:meth:`signed_distance` of one point, with little overhead.

        About 2 µs per call for primitives (the cell's candidates only); where a mesh could
        be nearest, one Open3D query is added (10–50 µs).

        Parameters
        ----------
        point_W : array-like, (3,) float, metres, world ENU

        Returns
        -------
        float
            Signed distance to the nearest obstacle surface [m].
        """
        try:
            x, y, z = point_W
            x, y, z = float(x), float(y), float(z)
        except (TypeError, ValueError):
            raise ValueError(f"point_W: expected 3 numbers, got {point_W!r}") from None
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            raise ValueError(f"point_W: every coordinate must be finite, got {[x, y, z]}")
        dist, cell = _sd_point(
            x,
            y,
            z,
            self._kinds,
            self._params,
            self._grid_lo,
            self._inv_cell,
            self._dims,
            self._offsets,
            self._cands,
        )
        for mesh, lower in zip(self._meshes, self._mesh_lower, strict=True):
            if cell < 0 or dist > lower[cell]:
                dist = min(dist, mesh.distance_at(x, y, z))
        return float(dist)

    def field_boxes(
        self, resolution_m: float, *, fill_meshes: bool = True
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Axis-aligned boxes covering every obstacle, for the potential field.

        Parameters
        ----------
        resolution_m : float
            Tightness [m]: every point of every box lies within resolution_m of an
            obstacle, while the union of the boxes contains every obstacle.
        fill_meshes : bool
            Cover the inside of watertight meshes too (else their surface only).

        Returns
        -------
        lo, hi : (K, 3) float64, metres, world ENU
            Lower and upper box corners (read-only; cached per resolution). See
            :mod:`planning.voxelize` for how each obstacle type is cut.
        """
        res = float(resolution_m)
        if not math.isfinite(res) or res <= 0.0:
            raise ValueError(f"resolution_m: must be finite and > 0, got {resolution_m!r}")
        key = (res, bool(fill_meshes))
        if key not in self._box_cache:
            self._box_cache[key] = self._make_boxes(res, bool(fill_meshes))
        return self._box_cache[key]

    def _make_boxes(self, res: float, fill_meshes: bool) -> voxelize.Boxes:
        lows: list[NDArray[np.float64]] = [np.empty((0, 3))]
        highs: list[NDArray[np.float64]] = [np.empty((0, 3))]
        meshes = iter(self._meshes)
        for ob in self._obstacles:
            if isinstance(ob, BoxObstacle):
                lo, hi = voxelize.box_to_boxes(ob.center_W, ob.size_m, ob.yaw_deg, res)
            elif isinstance(ob, CylinderObstacle):
                lo, hi = voxelize.cylinder_to_boxes(ob.center_W, ob.radius_m, ob.height_m, res)
            elif isinstance(ob, SphereObstacle):
                lo, hi = voxelize.sphere_to_boxes(ob.center_W, ob.radius_m, res)
            else:
                mesh = next(meshes)
                # Three rays per inside/outside decision guard against a grazing ray.
                fill = (
                    partial(mesh.signed_distance, nsamples=3)
                    if fill_meshes and mesh.is_watertight
                    else None
                )
                lo, hi = mesh_voxels.mesh_to_boxes(ob.vertices_W, ob.triangles, res, fill)
            lows.append(lo)
            highs.append(hi)
        lo_all, hi_all = np.concatenate(lows), np.concatenate(highs)
        lo_all.setflags(write=False)
        hi_all.setflags(write=False)
        return lo_all, hi_all
