"""The tree dump and the voxel index of the occupancy map (``outcrop.mapping.occupancy``), no
octomap.

``TreeDump`` holds an OctoMap tree's nodes as parsed from its ``.ot`` stream
(``outcrop.mapping.occupancy_tree.dump``); ``Index`` holds the map's hash index of voxel log-odds
(the arrays of ``outcrop.mapping.voxel_index``) with the bookkeeping of its kernel calls: built from
a dump, updated by a scan, planned into octree writes, queried.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from outcrop.mapping import packed_keys as pk
from outcrop.mapping import voxel_index as vi
from outcrop.mapping.occupancy_types import Occupancy

__all__ = ["Index", "TreeDump"]

Float64Array = npt.NDArray[np.float64]
Int64Array = npt.NDArray[np.int64]
StateArray = npt.NDArray[np.int8]


@dataclass(frozen=True, eq=False)
class TreeDump:
    """The tree's nodes in ``.ot`` stream order (pre-order)."""

    values: npt.NDArray[np.float32]
    masks: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.int8]
    corner: Int64Array
    end: Int64Array

    @property
    def leaves(self) -> npt.NDArray[np.bool_]:
        return self.masks == 0


@dataclass
class Index:
    """Hash index of voxel log-odds (see ``outcrop.mapping.voxel_index``)."""

    keys: Int64Array = field(default_factory=lambda: np.full(4096, pk.EMPTY, dtype=np.int64))
    vals: npt.NDArray[np.float32] = field(default_factory=lambda: np.zeros(4096, np.float32))
    # the octree's value of voxels updated since the last sync; NaN: in sync
    tvals: npt.NDArray[np.float32] = field(
        default_factory=lambda: np.full(4096, np.nan, np.float32))
    count: int = 0
    level_mask: int = 0
    n_dirty: int = 0

    @property
    def nbytes(self) -> int:
        return int(self.keys.nbytes + self.vals.nbytes + self.tvals.nbytes)

    @classmethod
    def of_tree(cls, dump: TreeDump) -> Index:
        """Index of the octree's leaves (the octree must be in sync with the map's index)."""
        keys, vals, tvals, count, level_mask = vi.build_index(
            dump.depth, dump.corner, dump.masks, dump.values
        )
        return cls(keys=keys, vals=vals, tvals=tvals, count=int(count),
                   level_mask=int(level_mask))

    def apply_scan(self, occ: Int64Array, free: Int64Array, hit: float, miss: float,
                   cmin: float, cmax: float, thr: float) -> tuple[Int64Array, int, int, int]:
        """Apply one scan's occupied and free packed keys (``voxel_index.apply_scan``).

        Returns the packed keys of the voxels that changed state and the numbers of
        occupied, free and skipped (no-op) updates.
        """
        (self.keys, self.vals, self.tvals, self.count, changed, n_hits, n_misses, n_skipped,
         n_new_dirty) = vi.apply_scan(
            self.keys, self.vals, self.tvals, self.count, self.level_mask, occ, free,
            hit, miss, cmin, cmax, thr,
        )
        self.n_dirty += int(n_new_dirty)
        return changed, n_hits, n_misses, n_skipped

    def sync_plan(self, res: float, cmin: float, cmax: float, thr: float
                  ) -> tuple[Float64Array, npt.NDArray[np.float32], Int64Array]:
        """The octree writes of every out-of-sync voxel (``voxel_index.sync_plan``), which
        the index then counts as done."""
        centres, deltas, flipped = vi.sync_plan(
            self.keys, self.vals, self.tvals, res,
            cmin, cmax, thr,
        )
        self.n_dirty = 0
        return centres, deltas, flipped

    def query(self, pts: Float64Array, res: float, thr: float) -> StateArray:
        """``Occupancy`` values of the voxels holding some points (``voxel_index.query_index``)."""
        return vi.query_index(
            self.keys, self.vals, self.level_mask, pts, res, thr,
            int(Occupancy.FREE), int(Occupancy.OCCUPIED), int(Occupancy.UNKNOWN),
        )

    def occupied_keys(self, thr: float) -> Int64Array:
        """Keys (M, 3) of every occupied voxel, sorted (``voxel_index.index_voxel_keys``)."""
        packed = vi.index_voxel_keys(self.keys, self.vals, thr, True)
        return pk.unpack_keys(np.sort(packed))
