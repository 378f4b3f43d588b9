"""Probabilistic 3-D occupancy map: OctoMap (Hornung et al., Autonomous Robots 2013) with a
fast insertion path. With ``outcrop.mapping.occupancy_tree`` (the tree's operations) and
``outcrop.mapping.occupancy_files`` (its files), the only modules of the project that import
``octomap``.

Frames and units: every metric array is in the map (world ENU) frame, in metres. Voxel
*keys* are OctoMap's integer addresses, ``key = floor(x / resolution_m) + 32768`` per axis;
they are not coordinates (``keys_to_coords`` gives a voxel's centre).

How the fast path works (``OccupancyMap.insert_points``)
--------------------------------------------------------
1. Endpoints are reduced to one per voxel: keys packed into one int64 (a parallel numba
   pass) and de-duplicated in a numba hash set. Beams longer than ``max_range_m`` are cut
   there and give free space only (as OctoMap does).
2. One ray per distinct endpoint voxel is traversed by a numba 3-D DDA (a port of
   OctoMap's ``computeRayKeys``); cells are de-duplicated across rays; endpoint cells win
   over free ones, so each voxel gets at most one update per scan (OctoMap's rule).
3. A numba hash *index* holds every voxel's log-odds, updated with OctoMap's own float32
   arithmetic (``updateNode``: add, clamp). It tells which updates are no-ops (voxel
   already clamped) and which voxels changed state, so ``changed_region`` is exact, and it
   answers queries without any per-voxel Python call.
4. The OctoMap tree is written lazily: voxels updated since the last write get one
   log-odds delta each through ``updateNodes`` (batched per delta value) when the tree is
   read (save, crop, prune, stats, leaves, plain insertion) or after every scan with
   ``sync_octree_every_scan``. The index then takes the value OctoMap computed, so tree
   and index agree bit for bit (tested). The tree is what is saved, loaded and shown in
   octovis.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import numpy.typing as npt
import octomap

from outcrop.mapping import occupancy_regions as regions
from outcrop.mapping import occupancy_tree as ot
from outcrop.mapping import raycast as rc
from outcrop.mapping.occupancy_files import read_tree, write_tree
from outcrop.mapping.occupancy_index import Index, TreeDump
from outcrop.mapping.occupancy_types import (
    KEY_OFFSET,
    ChangedRegion,
    CropReport,
    InsertionReport,
    MappingConfig,
    MapStats,
    check_points,
    check_vector,
    is_number,
)

__all__ = ["OccupancyMap"]

Float64Array = npt.NDArray[np.float64]
Int64Array = npt.NDArray[np.int64]
StateArray = npt.NDArray[np.int8]


# ------------------------------------------------------------------ the map


class OccupancyMap:
    """An OctoMap ``OcTree`` with a fast insertion path and vectorised queries.

    Parameters
    ----------
    config : MappingConfig

    Notes
    -----
    Not thread-safe: use one map per thread or a lock. Memory: the octree plus the index
    (~24 bytes per known voxel or pruned leaf; ``prune`` compacts both) plus scratch
    buffers of the fast path (~8 bytes per point of the largest scan, ~8 MB of tables).
    """

    def __init__(self, config: MappingConfig) -> None:
        if not isinstance(config, MappingConfig):
            raise ValueError(f"config must be a MappingConfig, got {type(config).__name__}")
        self._config = config
        self._tree = octomap.OcTree(config.resolution_m)
        ot.configure_tree(self._tree, config)
        self._read_params()
        self._index = Index()
        self._index_valid = True
        self._pending_changes: list[Int64Array] = []
        self._crop_centre_W: Float64Array | None = None
        # scratch buffers of the fast path, re-used across scans (see raycast._table)
        self._key_buf = np.empty(0, dtype=np.int64)
        self._table_buf = np.empty(1 << 16, dtype=np.int64)

    def _read_params(self) -> None:
        self._hit, self._miss, self._cmin, self._cmax, self._thr = ot.log_odds(self._tree)

    # -------------------------------------------------------------- properties

    @property
    def config(self) -> MappingConfig:
        """The map's parameters."""
        return self._config

    @property
    def resolution_m(self) -> float:
        """Voxel edge [m]."""
        return self._config.resolution_m

    @property
    def n_leaves(self) -> int:
        """Number of OctoMap leaves (see ``stats`` for the full picture)."""
        self._sync()
        return int(self._tree.getNumLeafNodes())

    # -------------------------------------------------------------- insertion

    def _max_range(self) -> float:
        r = self._config.max_range_m
        return -1.0 if math.isinf(r) else float(r)

    def insert_points(self, points_W: npt.ArrayLike, origin_W: npt.ArrayLike) -> InsertionReport:
        """Fuse one scan (the fast path).

        Parameters
        ----------
        points_W : (N, 3) float64, metres, world frame
            Measurement endpoints. Non-finite points and points outside the key range
            are ignored (counted in the report).
        origin_W : (3,) float64, metres, world frame
            Sensor origin of the scan.

        Returns
        -------
        InsertionReport, with the exact ``changed`` region.

        Notes
        -----
        OctoMap semantics per scan: every cell a beam crosses gets one miss, every endpoint
        voxel one hit (hits win), beams longer than ``max_range_m`` are cut and give misses
        only. Unlike ``insert_points_plain`` only one beam per endpoint voxel is traced
        (to the first point in it by default), which is what makes it fast; the occupied
        voxels agree with plain insertion (IoU ≥ 0.98 in the tests and benchmark).
        """
        pts = check_points(points_W)
        origin = check_vector(origin_W, "origin_W")
        self._check_origin(origin)
        self._ensure_index()
        occ, free, n_rays, n_ignored = self._scan(pts, origin)
        changed, n_hits, n_misses, n_skipped = self._index.apply_scan(
            occ, free, self._hit, self._miss, self._cmin, self._cmax, self._thr
        )
        if self._config.sync_octree_every_scan:
            self._sync()
        if self._pending_changes:
            changed = np.concatenate([changed, *self._pending_changes])
            self._pending_changes.clear()
        region = regions.region_from_keys(changed, self._config)
        cropped, region = self._maybe_crop(origin, region)
        return InsertionReport(
            n_points=int(pts.shape[0]), n_ignored=int(n_ignored), n_rays=int(n_rays),
            n_occupied_updates=int(n_hits), n_free_updates=int(n_misses),
            n_skipped_updates=int(n_skipped), changed=region, cropped=cropped,
        )

    def _scan(self, pts: Float64Array, origin: Float64Array
              ) -> tuple[Int64Array, Int64Array, int, int]:
        """Occupied and free packed keys of one scan (``raycast.scan_keys``)."""
        if self._key_buf.size < pts.shape[0]:
            self._key_buf = np.empty(pts.shape[0], dtype=np.int64)
        occ, free, n_rays, n_ignored, table_size = rc.scan_keys(
            pts, origin, self._config.resolution_m, self._max_range(),
            self._config.ray_to_voxel_centre, self._key_buf, self._table_buf,
        )
        if table_size > self._table_buf.size:  # keep the largest table for the next scans
            self._table_buf = np.empty(table_size, dtype=np.int64)
        return occ, free, int(n_rays), int(n_ignored)

    def sync_octree(self) -> None:
        """Write pending updates into the OctoMap tree (see ``sync_octree_every_scan``).

        Every method that reads the tree calls it; callers need it only to time it.
        """
        self._sync()

    def _sync(self) -> None:
        """Bring the octree up to date with the index (a no-op when nothing is pending).

        Each out-of-sync voxel gets one log-odds delta (``occupancy_tree.write_deltas``).
        Inner nodes are lazy (``prune`` / ``save`` update them).
        """
        if self._index.n_dirty == 0:
            return
        centres, deltas, flipped = self._index.sync_plan(
            self._config.resolution_m, self._cmin, self._cmax, self._thr
        )
        if flipped.size:
            self._pending_changes.append(flipped)
        if deltas.size == 0:
            return
        ot.write_deltas(self._tree, centres, deltas)

    def insert_points_plain(
        self,
        points_W: npt.ArrayLike,
        origin_W: npt.ArrayLike,
        *,
        lazy_eval: bool = False,
        discretize: bool = False,
        dedup_endpoints: bool = False,
    ) -> InsertionReport:
        """Fuse one scan with OctoMap's own ``insertPointCloud`` (reference and benchmarks).

        Parameters are those of ``insert_points``; ``lazy_eval`` and ``discretize`` are
        OctoMap's (with ``lazy_eval`` the inner nodes are updated once at the end).
        ``dedup_endpoints`` passes OctoMap only the first point of each endpoint voxel
        (beams cut at the maximum range de-duplicated apart). The report's region is a
        conservative cover (``exact`` False): the bounding box of the origin and the
        (range-cut) endpoints. Update counts are not known (reported 0).
        """
        pts = check_points(points_W)
        origin = check_vector(origin_W, "origin_W")
        self._check_origin(origin)
        self._sync()
        n_points = int(pts.shape[0])
        pts, n_ignored = ot.insert_point_cloud(
            self._tree, pts, origin, self._config.resolution_m, self._max_range(),
            self._table_buf, lazy_eval, discretize, dedup_endpoints,
        )
        self._index_valid = False
        region = regions.conservative_region(pts, origin, self._config, self._max_range())
        cropped, region = self._maybe_crop(origin, region)
        return InsertionReport(
            n_points=n_points, n_ignored=int(n_ignored), n_rays=int(pts.shape[0]),
            n_occupied_updates=0, n_free_updates=0, n_skipped_updates=0,
            changed=region, cropped=cropped,
        )

    def _check_origin(self, origin: Float64Array) -> None:
        limit = KEY_OFFSET * self._config.resolution_m
        if np.any(np.abs(origin) >= limit):
            raise ValueError(f"origin_W {origin} is outside the map's ±{limit:g} m key range")

    # -------------------------------------------------------------- index

    def _ensure_index(self) -> None:
        if not self._index_valid:
            self._rebuild_index(ot.dump(self._tree))

    def _rebuild_index(self, dump: TreeDump) -> None:
        """Index of the octree's leaves (the octree must be in sync: see ``_sync``)."""
        self._index = Index.of_tree(dump)
        self._index_valid = True

    # -------------------------------------------------------------- queries

    def query(self, points_W: npt.ArrayLike) -> StateArray:
        """State of the voxels holding some points.

        Parameters
        ----------
        points_W : (N, 3) float64, metres, world frame

        Returns
        -------
        (N,) int8 ``Occupancy`` values (compare with ``Occupancy.FREE`` etc.). Points never
        observed, non-finite or outside the key range are ``UNKNOWN``.
        """
        pts = check_points(points_W)
        self._ensure_index()
        return self._index.query(pts, self._config.resolution_m, self._thr)

    def occupied_keys(self) -> Int64Array:
        """Keys of every occupied voxel, pruned leaves expanded to voxels.

        Returns
        -------
        (M, 3) int64 OctoMap keys (not coordinates: see ``keys_to_coords``), sorted by
        (x, y, z).
        """
        self._ensure_index()
        return self._index.occupied_keys(self._thr)

    def occupied_voxels(self) -> tuple[Float64Array, Float64Array]:
        """Occupied leaves of the octree.

        Returns
        -------
        centres : (M, 3) float64, metres, world frame
        sizes : (M,) float64, metres: edge of each leaf; a pruned leaf (8**k voxels of equal
            value merged) is one entry of edge ``resolution_m * 2**k``.
        """
        self._sync()
        return ot.occupied_leaves(self._tree, self._config.resolution_m, self._thr)

    def bounds_W(self) -> tuple[Float64Array, Float64Array]:
        """Bounding box of every known (free or occupied) leaf: (min (3,), max (3,)) [m].

        Raises ``ValueError`` on an empty map.
        """
        self._sync()
        return ot.bounds(self._tree)

    def stats(self) -> MapStats:
        """Node, leaf and memory counts (parses the tree: O(map size))."""
        self._sync()
        n_nodes, n_leaves, n_occ = ot.leaf_counts(self._tree, self._thr)
        return MapStats(
            n_nodes=n_nodes, n_leaves=n_leaves, n_occupied_leaves=n_occ,
            n_free_leaves=n_leaves - n_occ, octree_bytes=int(self._tree.memoryUsage()),
            index_bytes=self._index.nbytes, index_entries=self._index.count,
            scratch_bytes=int(self._key_buf.nbytes + self._table_buf.nbytes),
        )

    # -------------------------------------------------------------- maintenance

    def prune(self) -> int:
        """Merge every set of 8 sibling leaves of equal log-odds into their parent.

        Value-preserving (queries do not change); lazily inserted trees need it to stay
        small. The index is rebuilt from the pruned tree, which compacts it too.

        Returns
        -------
        int, number of inner nodes turned into leaves.
        """
        self._sync()
        n = ot.prune_tree(self._tree, self._config.resolution_m)
        self._rebuild_index(ot.dump(self._tree))
        return n

    def crop(self, centre_W: npt.ArrayLike, half_size_m: float) -> CropReport:
        """Forget every voxel whose centre lies outside an axis-aligned cube.

        Parameters
        ----------
        centre_W : (3,) float64, metres, world frame
            Centre of the cube (typically the vehicle).
        half_size_m : float
            Half edge of the cube [m].

        Returns
        -------
        CropReport. Forgotten voxels become UNKNOWN; the tree is pruned afterwards.
        """
        centre = check_vector(centre_W, "centre_W")
        if not is_number(half_size_m) or not math.isfinite(half_size_m) or half_size_m <= 0:
            raise ValueError(f"half_size_m must be a finite number > 0, got {half_size_m!r}")
        res = self._config.resolution_m
        kmin, kmax = regions.crop_key_box(centre, half_size_m, res)
        forgotten = regions.blocks_outside(self.occupied_keys(), kmin, kmax,
                                           self._config.change_block_voxels)
        self._sync()
        n_deleted, n_before = ot.crop_tree(self._tree, res, kmin, kmax)
        self._crop_centre_W = centre
        self.prune()
        return CropReport(n_deleted_nodes=n_deleted, n_leaves_before=n_before,
                          n_leaves_after=self.n_leaves, forgotten_occupied_blocks=forgotten)

    def _maybe_crop(self, origin: Float64Array, region: ChangedRegion
                    ) -> tuple[bool, ChangedRegion]:
        """Apply the keep region if due; the crop's emptied blocks join the region's."""
        keep = self._config.keep_half_size_m
        if keep is None:
            return False, region
        last = self._crop_centre_W
        if last is not None and np.linalg.norm(origin - last) < self._config.recrop_distance_m:
            return False, region
        rep = self.crop(origin, keep)
        return True, regions.with_blocks(region, rep.forgotten_occupied_blocks)

    # -------------------------------------------------------------- files

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the map: ``.bt`` (OctoMap binary, opens in octovis) or ``.ot`` (full).

        ``.bt`` keeps each leaf's state (free / occupied) but not its log-odds: OctoMap
        writes the maximum-likelihood map. The live map is not modified (OctoMap's
        ``writeBinary`` would do that, so a copy is written). ``.ot`` keeps log-odds.
        """
        p = Path(path)
        suffix = p.suffix.lower()
        if suffix not in (".bt", ".ot"):
            raise ValueError(f"map files end in .bt or .ot, got {str(p)!r}")
        self._sync()
        write_tree(self._tree, self._config, p, suffix)

    @classmethod
    def load(cls, path: str | os.PathLike[str], config: MappingConfig | None = None
             ) -> OccupancyMap:
        """Read a ``.bt`` or ``.ot`` OctoMap file.

        Parameters
        ----------
        path : str or PathLike
        config : MappingConfig or None
            Parameters for further updates; None takes the defaults with the file's
            resolution. A config whose resolution differs from the file's is refused.
            A ``.bt`` file has no log-odds: its voxels are set to the clamping bounds.
        """
        tree, config = read_tree(path, config)
        m = cls(config)
        m._tree = tree
        ot.configure_tree(tree, config)
        m._read_params()
        m._rebuild_index(ot.dump(tree))
        return m

    # -------------------------------------------------------------- checks

    def _index_mismatches(self, sample: int = 2000, seed: int = 0) -> int:
        """Number of sampled index entries whose log-odds differ from the tree's leaf."""
        self._sync()
        self._ensure_index()
        return ot.index_mismatches(self._tree, self._index.keys, self._index.vals,
                                   self._config.resolution_m, sample, seed)
