"""Triangle meshes → axis-aligned boxes through voxels, for :mod:`outcrop.planning.voxelize`.

A mesh is voxelised with voxel edge r/√3 for a resolution r [m], so that a voxel that
touches a triangle is within r of it: every voxel a triangle touches is marked (triangle–box
separating axis test, Akenine-Möller 2001, "Fast 3D triangle-box overlap testing"), the
interior of a watertight mesh is optionally filled, and the voxels are merged greedily into
boxes (grow along x, then y, then z). The boxes keep the cover and tight guarantees of
:mod:`outcrop.planning.voxelize`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from outcrop.mapping.boxes import merge_voxels_zyx
from outcrop.planning.voxelize import Boxes, check_resolution, quiet_numba_threading

SignedDistanceFn = Callable[[NDArray[np.float64]], NDArray[np.float64]]

__all__ = ["mesh_to_boxes", "triangles_to_voxels"]


def _empty() -> Boxes:
    return np.empty((0, 3)), np.empty((0, 3))


@numba.njit(cache=True, inline="always")
def _separates(
    ax: float,
    ay: float,
    az: float,
    x0: float,
    y0: float,
    z0: float,
    x1: float,
    y1: float,
    z1: float,
    x2: float,
    y2: float,
    z2: float,
    h: float,
) -> bool:
    """True when axis ``a`` separates the triangle (box-centred) from the cube of half edge h."""
    p0 = ax * x0 + ay * y0 + az * z0
    p1 = ax * x1 + ay * y1 + az * z1
    p2 = ax * x2 + ay * y2 + az * z2
    rad = h * (abs(ax) + abs(ay) + abs(az))
    return min(p0, p1, p2) > rad or max(p0, p1, p2) < -rad


@numba.njit(cache=True)
def _triangle_touches_cube(
    x0: float,
    y0: float,
    z0: float,
    x1: float,
    y1: float,
    z1: float,
    x2: float,
    y2: float,
    z2: float,
    h: float,
) -> bool:
    """Separating axis test of a triangle (vertices relative to the cube centre) against
    the closed cube of half edge h (13 axes; Akenine-Möller 2001)."""
    if min(x0, x1, x2) > h or max(x0, x1, x2) < -h:  # the cube's face normals
        return False
    if min(y0, y1, y2) > h or max(y0, y1, y2) < -h:
        return False
    if min(z0, z1, z2) > h or max(z0, z1, z2) < -h:
        return False
    ex = (x1 - x0, x2 - x1, x0 - x2)
    ey = (y1 - y0, y2 - y1, y0 - y2)
    ez = (z1 - z0, z2 - z1, z0 - z2)
    for e in range(3):  # the cube's axes crossed with the triangle's edges
        if _separates(0.0, -ez[e], ey[e], x0, y0, z0, x1, y1, z1, x2, y2, z2, h):
            return False
        if _separates(ez[e], 0.0, -ex[e], x0, y0, z0, x1, y1, z1, x2, y2, z2, h):
            return False
        if _separates(-ey[e], ex[e], 0.0, x0, y0, z0, x1, y1, z1, x2, y2, z2, h):
            return False
    nx = ey[0] * ez[1] - ez[0] * ey[1]  # the triangle's normal
    ny = ez[0] * ex[1] - ex[0] * ez[1]
    nz = ex[0] * ey[1] - ey[0] * ex[1]
    return not _separates(nx, ny, nz, x0, y0, z0, x1, y1, z1, x2, y2, z2, h)


@numba.njit(cache=True, parallel=True)
def _mark_voxels(
    vertices: NDArray[np.float64],
    triangles: NDArray[np.int64],
    origin: NDArray[np.float64],
    voxel: float,
    x_begin: int,
    occ_zyx: NDArray[np.bool_],
) -> None:
    """Set occ_zyx[k, j, i - x_begin] for every voxel (i, j, k) a triangle touches.

    The cube is inflated by 1e-7 voxel so that rounding can only add voxels, never drop
    one (the cover guarantee).
    """
    nz, ny, nx = occ_zyx.shape
    h = 0.5 * voxel * (1.0 + 2e-7)
    for t in numba.prange(triangles.shape[0]):
        a = vertices[triangles[t, 0]]
        b = vertices[triangles[t, 1]]
        c = vertices[triangles[t, 2]]
        i0 = max(int(math.floor((min(a[0], b[0], c[0]) - origin[0]) / voxel)) - x_begin, 0)
        i1 = min(int(math.floor((max(a[0], b[0], c[0]) - origin[0]) / voxel)) - x_begin, nx - 1)
        j0 = max(int(math.floor((min(a[1], b[1], c[1]) - origin[1]) / voxel)), 0)
        j1 = min(int(math.floor((max(a[1], b[1], c[1]) - origin[1]) / voxel)), ny - 1)
        k0 = max(int(math.floor((min(a[2], b[2], c[2]) - origin[2]) / voxel)), 0)
        k1 = min(int(math.floor((max(a[2], b[2], c[2]) - origin[2]) / voxel)), nz - 1)
        for i in range(i0, i1 + 1):
            cx = origin[0] + (i + x_begin + 0.5) * voxel
            for j in range(j0, j1 + 1):
                cy = origin[1] + (j + 0.5) * voxel
                for k in range(k0, k1 + 1):
                    if occ_zyx[k, j, i]:
                        continue
                    cz = origin[2] + (k + 0.5) * voxel
                    if _triangle_touches_cube(
                        a[0] - cx,
                        a[1] - cy,
                        a[2] - cz,
                        b[0] - cx,
                        b[1] - cy,
                        b[2] - cz,
                        c[0] - cx,
                        c[1] - cy,
                        c[2] - cz,
                        h,
                    ):
                        occ_zyx[k, j, i] = True


def triangles_to_voxels(
    vertices_W: ArrayLike,
    triangles: ArrayLike,
    voxel_m: float,
    origin_W: ArrayLike,
    dims: tuple[int, int, int],
) -> NDArray[np.bool_]:
    """Mark every voxel of a grid that a triangle touches (conservative: no gaps).

    Parameters
    ----------
    vertices_W : array-like, (V, 3) float, metres, world ENU
    triangles : array-like, (T, 3) int
    voxel_m : float
        Voxel edge [m].
    origin_W : array-like, (3,) float, metres, world ENU
        Lower corner of voxel (0, 0, 0).
    dims : (nx, ny, nz)

    Returns
    -------
    (nx, ny, nz) bool
        True where the closed voxel cube intersects a triangle.
    """
    occ_zyx = np.zeros((dims[2], dims[1], dims[0]), dtype=bool)
    with quiet_numba_threading():
        _mark_voxels(
            np.asarray(vertices_W, dtype=np.float64),
            np.asarray(triangles, np.int64),
            np.asarray(origin_W, dtype=np.float64),
            float(voxel_m),
            0,
            occ_zyx,
        )
    return occ_zyx.transpose(2, 1, 0).copy()


def _fill_interior(
    occ_zyx: NDArray[np.bool_],
    centre_of: Callable[[NDArray[np.int64]], NDArray[np.float64]],
    signed_distance: SignedDistanceFn,
) -> None:
    """Mark untouched voxels inside a watertight mesh, in place.

    A voxel no triangle touches lies wholly inside or wholly outside, and so does every
    voxel face-connected to it through untouched voxels (the segment joining two adjacent
    centres stays in their two cubes, which the surface does not reach). So each
    6-connected component of untouched voxels is decided by the sign of the distance at
    one of its voxels.
    """
    labels, n_components = ndimage.label(~occ_zyx)
    if n_components == 0:
        return
    representatives = np.empty((n_components, 3), dtype=np.int64)
    for index, box in enumerate(ndimage.find_objects(labels)):
        part = labels[box] == index + 1
        offset = np.unravel_index(int(np.argmax(part)), part.shape)
        representatives[index] = [sl.start + o for sl, o in zip(box, offset, strict=True)]
    inside = np.zeros(n_components + 1, dtype=bool)
    inside[1:] = signed_distance(centre_of(representatives)) < 0.0
    occ_zyx |= inside[labels]


def mesh_to_boxes(
    vertices_W: ArrayLike,
    triangles: ArrayLike,
    resolution_m: float,
    signed_distance: SignedDistanceFn | None = None,
    max_grid_voxels: int = 2**27,
) -> Boxes:
    """Boxes covering a triangle mesh's surface (and its inside when filled).

    Parameters
    ----------
    vertices_W : array-like, (V, 3) float, metres, world ENU
    triangles : array-like, (T, 3) int
    resolution_m : float
        Tightness bound [m]; the voxel edge is resolution_m / √3.
    signed_distance : callable, optional
        ``(N, 3) points [m] -> (N,) signed distance [m]`` of the mesh, negative inside. When
        given (for a watertight mesh) the inside is filled as well, so the boxes cover the
        solid; otherwise only the surface is covered. It is called once per connected
        region of untouched voxels, so a few calls suffice.
    max_grid_voxels : int
        Largest dense voxel grid held at once [voxels, 1 byte each]; bigger meshes are
        processed in slabs along x (boxes then do not cross slab borders).
    """
    res = check_resolution(resolution_m)
    verts = np.asarray(vertices_W, dtype=np.float64)
    tris = np.asarray(triangles, dtype=np.int64)
    if tris.shape[0] == 0:
        return _empty()
    voxel = res / math.sqrt(3.0)
    first = np.floor(verts.min(axis=0) / voxel).astype(np.int64)
    dims = np.floor(verts.max(axis=0) / voxel).astype(np.int64) - first + 1
    origin = first * voxel
    corners = verts[tris]  # (T, 3, 3)
    tri_x0 = np.floor((corners[:, :, 0].min(axis=1) - origin[0]) / voxel).astype(np.int64)
    tri_x1 = np.floor((corners[:, :, 0].max(axis=1) - origin[0]) / voxel).astype(np.int64)
    slab = max(1, int(max_grid_voxels) // int(dims[1] * dims[2]))
    lows: list[NDArray[np.int64]] = []
    highs: list[NDArray[np.int64]] = []
    for x_begin in range(0, int(dims[0]), slab):
        x_end = min(x_begin + slab, int(dims[0]))
        sel = tris[(tri_x0 < x_end) & (tri_x1 >= x_begin)]
        occ_zyx = np.zeros((dims[2], dims[1], x_end - x_begin), dtype=bool)
        with quiet_numba_threading():
            _mark_voxels(verts, sel, origin, voxel, x_begin, occ_zyx)
        if signed_distance is not None:

            def centre_of(kji: NDArray[np.int64], x_begin: int = x_begin) -> NDArray[np.float64]:
                ijk = kji[:, ::-1] + np.array([x_begin, 0, 0])
                return origin + (ijk + 0.5) * voxel

            _fill_interior(occ_zyx, centre_of, signed_distance)
        rows = merge_voxels_zyx(occ_zyx)
        rows[:, [0, 3]] += x_begin
        lows.append(rows[:, :3])
        highs.append(rows[:, 3:])
    lo_ijk = np.concatenate(lows)
    hi_ijk = np.concatenate(highs)
    return origin + lo_ijk * voxel, origin + hi_ijk * voxel
