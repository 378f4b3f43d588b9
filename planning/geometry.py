"""True distances from points to a scene's obstacles (not the potential field).

The signed distance of a point p to an obstacle O is

    d(p) = +dist(p, ∂O)  outside O,    d(p) = −dist(p, ∂O)  inside O,

and the scene's distance is the minimum over obstacles. Outside every obstacle this is the
exact distance to the nearest surface [m]; inside, it is negative with magnitude the
penetration into the obstacle that contains the point most deeply (a lower bound of the
depth when obstacles overlap). Open meshes have no inside: their distance is unsigned
(see :mod:`outcrop.planning.mesh_io`).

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

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.planning import mesh_voxels, voxelize
from outcrop.planning.candidate_grid import candidate_lists, primitives, sd_point, sd_points
from outcrop.planning.obstacles import (
    BoxObstacle,
    CylinderObstacle,
    MeshObstacle,
    Obstacle,
    SphereObstacle,
)

__all__ = ["SceneGeometry"]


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
        self._kinds, self._params = primitives(self._obstacles)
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
            self._offsets, self._cands = candidate_lists(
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
            sd_points(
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
        dist, cell = sd_point(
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
            :mod:`outcrop.planning.voxelize` for how each obstacle type is cut.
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
