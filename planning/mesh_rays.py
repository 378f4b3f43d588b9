"""Open3D adapter for ray casting against triangle meshes: the first hit along each ray.

One of the modules allowed to import :mod:`open3d` (``tests/layering.py``, ``ADAPTERS``);
everything it returns is plain NumPy.  It answers visibility questions for the survey
(:mod:`outcrop.planning.survey_coverage`): is the straight line from a camera to a point on
the face blocked by rock before it gets there?

Open3D's ``RaycastingScene`` works in float32.  As in :mod:`outcrop.planning.mesh_io`,
vertices and ray origins are shifted by the centre of the meshes' bounding box first, so
that meshes far from the origin (the Trier mesh sits at z ≈ 130–227 m) keep hit distances
good to about 1e-5 of their extent.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import open3d as o3d
from numpy.typing import ArrayLike, NDArray

__all__ = ["MeshRaycaster", "RayHits"]


@dataclass(frozen=True)
class RayHits:
    """The first hit of each ray.

    Attributes
    ----------
    t_hit_m : (R,) float64
        Distance from the ray's origin to its first hit [m]; ``inf`` where it hits nothing.
    mesh : (R,) int64
        Index of the hit mesh in the order given to :class:`MeshRaycaster`; -1: no hit.
    triangle : (R,) int64
        Index of the hit triangle within that mesh; -1: no hit.
    """

    t_hit_m: NDArray[np.float64]
    mesh: NDArray[np.int64]
    triangle: NDArray[np.int64]


def _tensor(array: NDArray[Any], dtype: o3d.core.Dtype) -> o3d.core.Tensor:
    return o3d.core.Tensor(array, dtype, o3d.core.Device("CPU:0"))


class MeshRaycaster:
    """First hits of rays against a fixed set of triangle meshes.

    Parameters
    ----------
    meshes : sequence of (vertices_W, triangles)
        ``vertices_W``: array-like, (V, 3) float, metres, world ENU; ``triangles``:
        array-like, (T, 3) int, indices into ``vertices_W``.  At least one mesh, each with
        at least one triangle.
    """

    def __init__(self, meshes: Sequence[tuple[ArrayLike, ArrayLike]]) -> None:
        if len(meshes) == 0:
            raise ValueError("meshes: expected at least one (vertices_W, triangles) mesh, got 0")
        checked = [_checked(i, v, t) for i, (v, t) in enumerate(meshes)]
        lo = np.min([v.min(axis=0) for v, _ in checked], axis=0)
        hi = np.max([v.max(axis=0) for v, _ in checked], axis=0)
        self._offset_W = 0.5 * (lo + hi)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._ids = []
        for verts, tris in checked:
            self._ids.append(
                self._scene.add_triangles(
                    _tensor((verts - self._offset_W).astype(np.float32), o3d.core.float32),
                    _tensor(tris.astype(np.uint32), o3d.core.uint32),
                )
            )

    def first_hits(
        self, origins_W: ArrayLike, directions_W: ArrayLike, threads: int = 0
    ) -> RayHits:
        """The first hit along each ray ``origin + t · direction``, t ≥ 0.

        Parameters
        ----------
        origins_W : array-like, (R, 3) float, metres, world ENU
        directions_W : array-like, (R, 3) float, unit vectors, world ENU
            Hit distances are in units of the direction's length: pass unit vectors to get
            metres.
        threads : int
            Threads Open3D may use (0: as many as it likes).

        Returns
        -------
        RayHits
        """
        o = np.asarray(origins_W, dtype=np.float64)
        d = np.asarray(directions_W, dtype=np.float64)
        if o.ndim != 2 or o.shape[1] != 3 or d.shape != o.shape:
            raise ValueError(
                f"origins_W and directions_W: expected two (R, 3) arrays, got {o.shape} and "
                f"{d.shape}"
            )
        if len(o) == 0:
            empty = np.empty(0, dtype=np.int64)
            return RayHits(np.empty(0, dtype=np.float64), empty, empty.copy())
        rays = np.hstack([o - self._offset_W, d]).astype(np.float32)
        hits = self._scene.cast_rays(_tensor(rays, o3d.core.float32), nthreads=threads)
        t_hit = hits["t_hit"].numpy().astype(np.float64)
        found = np.isfinite(t_hit)
        geometry = hits["geometry_ids"].numpy().astype(np.int64)
        ids = np.asarray(self._ids, dtype=np.int64)
        mesh = np.full(len(o), -1, dtype=np.int64)
        mesh[found] = np.searchsorted(ids, geometry[found])  # ids are handed out increasing
        triangle = np.where(found, hits["primitive_ids"].numpy().astype(np.int64), -1)
        return RayHits(t_hit, mesh, triangle)


def _checked(i: int, vertices: ArrayLike, triangles: ArrayLike) -> tuple[NDArray, NDArray]:
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"meshes[{i}] vertices_W: expected shape (V, 3), got {v.shape}")
    if t.ndim != 2 or t.shape[1] != 3 or len(t) == 0:
        raise ValueError(f"meshes[{i}] triangles: expected shape (T, 3), T >= 1, got {t.shape}")
    if t.min() < 0 or t.max() >= len(v):
        raise ValueError(
            f"meshes[{i}] triangles: indices must lie in [0, {len(v)}), got [{t.min()}, {t.max()}]"
        )
    return v, t
