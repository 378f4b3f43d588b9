"""Occupied voxels → merged axis-aligned boxes: the obstacle sources of the planning field.

Voxel (i, j, k) of a grid with resolution r spans [i·r, (i+1)·r) × [j·r, (j+1)·r) ×
[k·r, (k+1)·r) [m, world ENU] — the OctoMap grid, whose cell boundaries lie on multiples of
its resolution.  Voxel indices ("ijk", int64) and metric coordinates are different things:
only :func:`ijk_to_boxes` turns one into the other.

Merging is greedy (grow along x, then y, then z): the boxes are disjoint and their union
is exactly the voxel set, so the surface stays within one voxel of the mapped one.  For
incremental extraction, :class:`BlockBoxes` cuts space into cubic blocks and keeps the
boxes of each block, so only the blocks whose voxels changed are merged again.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray


@numba.njit(cache=True)
def merge_voxels_zyx(occ_zyx: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Greedy box merge of a (nz, ny, nx) voxel grid: rows [i0, j0, k0, i1, j1, k1) ."""
    nz, ny, nx = occ_zyx.shape
    free = occ_zyx.copy()
    out = np.empty((1024, 6), np.int64)
    count = 0
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                if not free[k, j, i]:
                    continue
                i1 = i + 1
                while i1 < nx and free[k, j, i1]:
                    i1 += 1
                j1 = j + 1
                while j1 < ny and free[k, j1, i:i1].all():
                    j1 += 1
                k1 = k + 1
                while k1 < nz and free[k1, j:j1, i:i1].all():
                    k1 += 1
                free[k:k1, j:j1, i:i1] = False
                if count == out.shape[0]:
                    grown = np.empty((2 * count, 6), np.int64)
                    grown[:count] = out
                    out = grown
                out[count, 0], out[count, 1], out[count, 2] = i, j, k
                out[count, 3], out[count, 4], out[count, 5] = i1, j1, k1
                count += 1
    return out[:count].copy()


def merge_voxels(occupied: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Merge occupied voxels greedily into few boxes (grow along x, then y, then z).

    Parameters
    ----------
    occupied : array-like, (nx, ny, nz) bool
        Voxel grid indexed [i, j, k] (x, y, z).

    Returns
    -------
    lo_ijk, hi_ijk : (K, 3) int64
        Voxel index ranges [lo, hi) of each box; the boxes are disjoint and their union is
        exactly the occupied set.
    """
    occ = np.asarray(occupied, dtype=bool)
    if occ.ndim != 3:
        raise ValueError(f"occupied: expected a 3-D grid (nx, ny, nz), got shape {occ.shape}")
    rows = merge_voxels_zyx(np.ascontiguousarray(occ.transpose(2, 1, 0)))
    return rows[:, :3].copy(), rows[:, 3:].copy()


def check_ijk(ijk: ArrayLike) -> NDArray[np.int64]:
    """``ijk`` as an (M, 3) int64 array of voxel indices, or ValueError quoting its shape."""
    arr = np.asarray(ijk)
    if arr.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != 3 or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(
            f"voxel indices must be an (M, 3) integer array, got {arr.shape} {arr.dtype}"
        )
    return arr.astype(np.int64, copy=False)


def ijk_to_boxes(
    ijk: ArrayLike, resolution_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Merge a set of voxels into boxes in metres.

    Parameters
    ----------
    ijk : (M, 3) int voxel indices (duplicates allowed)
    resolution_m : float
        Voxel edge [m].

    Returns
    -------
    lo_W, hi_W : (K, 3) float64, metres, world ENU
        Box corners; the union of the boxes is exactly the union of the voxels.
    """
    if not resolution_m > 0:
        raise ValueError(f"resolution_m must be > 0, got {resolution_m!r}")
    idx = check_ijk(ijk)
    if len(idx) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    base = idx.min(axis=0)
    dims = idx.max(axis=0) - base + 1
    grid = np.zeros(tuple(dims), dtype=bool)
    local = idx - base
    grid[local[:, 0], local[:, 1], local[:, 2]] = True
    lo, hi = merge_voxels(grid)
    return (lo + base) * resolution_m, (hi + base) * resolution_m


class BlockBoxes:
    """Boxes of a voxel map kept per cubic block, so that updates re-merge only changed blocks.

    Parameters
    ----------
    resolution_m : float
        Voxel edge [m].
    block_voxels : int
        Edge of a block in voxels; boxes never cross block borders.
    """

    def __init__(self, resolution_m: float, block_voxels: int = 16) -> None:
        if not resolution_m > 0:
            raise ValueError(f"resolution_m must be > 0, got {resolution_m!r}")
        if block_voxels < 1:
            raise ValueError(f"block_voxels must be >= 1, got {block_voxels}")
        self.resolution_m = float(resolution_m)
        self.block_voxels = int(block_voxels)
        self._blocks: dict[tuple[int, int, int], tuple[NDArray, NDArray]] = {}

    def blocks_of(self, ijk: ArrayLike) -> NDArray[np.int64]:
        """The distinct blocks (B, 3) that the voxels ``ijk`` lie in."""
        idx = check_ijk(ijk)
        return np.unique(np.floor_divide(idx, self.block_voxels), axis=0)

    def update(self, blocks: ArrayLike, occupied_ijk: ArrayLike) -> int:
        """Replace the content of ``blocks`` (B, 3) by the occupied voxels ``occupied_ijk``.

        ``occupied_ijk`` must hold every occupied voxel of those blocks (others are
        ignored).  Returns the number of boxes now in the changed blocks.
        """
        blk = check_ijk(blocks)
        idx = check_ijk(occupied_ijk)
        owner = np.floor_divide(idx, self.block_voxels)
        wanted = {tuple(b) for b in blk.tolist()}
        for key in wanted:
            self._blocks.pop(key, None)
        count = 0
        if len(idx):
            order = np.lexsort(owner.T[::-1])
            owner, idx = owner[order], idx[order]
            starts = np.flatnonzero(np.any(np.diff(owner, axis=0) != 0, axis=1)) + 1
            for part_owner, part in zip(
                np.split(owner, starts), np.split(idx, starts), strict=True
            ):
                key = tuple(int(v) for v in part_owner[0])
                if key in wanted:
                    lo, hi = ijk_to_boxes(part, self.resolution_m)
                    self._blocks[key] = (lo, hi)
                    count += len(lo)
        return count

    def boxes(
        self, centre_W: ArrayLike | None = None, radius_m: float | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """All boxes, or those of the blocks within ``radius_m`` of ``centre_W``: (lo, hi)."""
        items = list(self._blocks.items())
        if centre_W is not None and radius_m is not None:
            c = np.asarray(centre_W, dtype=np.float64)
            edge = self.block_voxels * self.resolution_m
            keep = []
            for key, boxes in items:
                lo = np.asarray(key, dtype=np.float64) * edge
                gap = np.maximum(np.maximum(lo - c, c - (lo + edge)), 0.0)
                if float(np.linalg.norm(gap)) <= radius_m:
                    keep.append((key, boxes))
            items = keep
        if not items:
            return np.zeros((0, 3)), np.zeros((0, 3))
        return (np.vstack([b[0] for _, b in items]), np.vstack([b[1] for _, b in items]))

    @property
    def n_boxes(self) -> int:
        return sum(len(lo) for lo, _ in self._blocks.values())
