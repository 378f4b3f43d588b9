"""Probabilistic 3-D occupancy map: OctoMap (Hornung et al., Autonomous Robots 2013) with a
fast insertion path. The only module of the project that imports ``octomap``.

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

Tree-level views (``occupied_voxels``, ``stats``, ``crop``, ``prune``) parse the tree's
own ``.ot`` node stream with numba instead of walking it from Python.
"""

from __future__ import annotations

import gc
import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
import octomap

from outcrop.mapping import octree_stream as ots
from outcrop.mapping import packed_keys as pk
from outcrop.mapping import raycast as rc
from outcrop.mapping import voxel_index as vi
from outcrop.mapping.occupancy_types import (
    KEY_OFFSET,
    ChangedRegion,
    CropReport,
    InsertionReport,
    MapFileError,
    MappingConfig,
    MapStats,
    Occupancy,
    check_points,
    check_vector,
    is_number,
    keys_to_coords,
)

__all__ = ["OccupancyMap", "occupied_iou"]

Float64Array = npt.NDArray[np.float64]
Int64Array = npt.NDArray[np.int64]
StateArray = npt.NDArray[np.int8]


@dataclass(frozen=True, eq=False)
class _TreeDump:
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
class _Index:
    """Hash index of voxel log-odds (see ``mapping.voxel_index``)."""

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


@contextmanager
def _gc_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector (if enabled) for a short block."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _configure_tree(tree: octomap.OcTree, config: MappingConfig) -> None:
    tree.setProbHit(config.prob_hit)
    tree.setProbMiss(config.prob_miss)
    tree.setClampingThresMin(config.clamping_min)
    tree.setClampingThresMax(config.clamping_max)
    tree.setOccupancyThres(config.occupancy_threshold)


def _dump(tree: octomap.OcTree) -> _TreeDump:
    raw = tree.write()
    if not isinstance(raw, bytes):
        raise MapFileError("octomap could not serialise the tree")
    start = raw.find(b"\ndata\n")
    if start < 0:
        raise MapFileError("unexpected .ot stream from octomap: no 'data' line")
    start += len(b"\ndata\n")
    n = (len(raw) - start) // 5
    rec = np.frombuffer(raw, dtype=np.dtype([("v", "<f4"), ("c", "u1")]), count=n, offset=start)
    values = np.ascontiguousarray(rec["v"])
    masks = np.ascontiguousarray(rec["c"])
    depth, corner, end = ots.parse_tree(masks)
    return _TreeDump(values=values, masks=masks, depth=depth, corner=corner, end=end)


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
        _configure_tree(self._tree, config)
        self._read_params()
        self._index = _Index()
        self._index_valid = True
        self._pending_changes: list[Int64Array] = []
        self._crop_centre_W: Float64Array | None = None
        # scratch buffers of the fast path, re-used across scans (see raycast._table)
        self._key_buf = np.empty(0, dtype=np.int64)
        self._table_buf = np.empty(1 << 16, dtype=np.int64)

    def _read_params(self) -> None:
        # OctoMap's own float32 log-odds values, so that the index mirrors it bit for bit
        t = self._tree
        self._hit = float(t.getProbHitLog())
        self._miss = float(t.getProbMissLog())
        self._cmin = float(t.getClampingThresMinLog())
        self._cmax = float(t.getClampingThresMaxLog())
        self._thr = float(t.getOccupancyThresLog())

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
        ix = self._index
        (ix.keys, ix.vals, ix.tvals, ix.count, changed, n_hits, n_misses, n_skipped,
         n_new_dirty) = vi.apply_scan(
            ix.keys, ix.vals, ix.tvals, ix.count, ix.level_mask, occ, free,
            self._hit, self._miss, self._cmin, self._cmax, self._thr,
        )
        ix.n_dirty += int(n_new_dirty)
        if self._config.sync_octree_every_scan:
            self._sync()
        if self._pending_changes:
            changed = np.concatenate([changed, *self._pending_changes])
            self._pending_changes.clear()
        region = self._region_from_keys(changed)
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

        Each out-of-sync voxel gets one ``updateNodes`` log-odds delta, batched per delta
        value: ``updateNodes`` loops over rows in Cython, one C++ ``updateNode`` each, and a
        list of lists is its fastest input (~0.31 us per voxel including ``tolist``, against
        ~0.41 for NumPy rows and ~0.55 for one ``updateNode`` call per voxel, measured).
        ``tolist`` creates one list per voxel, which triggers full cyclic-GC passes (30-40 ms
        spikes, measured), so the collector is paused meanwhile. Inner nodes are lazy
        (``prune`` / ``save`` update them).
        """
        ix = self._index
        if ix.n_dirty == 0:
            return
        centres, deltas, flipped = vi.sync_plan(
            ix.keys, ix.vals, ix.tvals, self._config.resolution_m,
            self._cmin, self._cmax, self._thr,
        )
        ix.n_dirty = 0
        if flipped.size:
            self._pending_changes.append(flipped)
        if deltas.size == 0:
            return
        order = np.argsort(deltas, kind="stable")
        cuts = np.flatnonzero(np.diff(deltas[order])) + 1
        with _gc_paused():
            for group in np.split(order, cuts):
                self._tree.updateNodes(centres[group].tolist(), float(deltas[group[0]]), True)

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
        if dedup_endpoints:
            pkeys = np.empty(pts.shape[0], dtype=np.int64)
            n_runs, n_ignored = rc.endpoint_keys(
                pts, origin, self._config.resolution_m, self._max_range(), pkeys
            )
            first = rc.first_of_each_key(pkeys, pkeys.size, n_runs, self._table_buf)
            pts = np.ascontiguousarray(pts[first])
        else:
            finite = np.all(np.isfinite(pts), axis=1)
            n_ignored = int(pts.shape[0] - np.count_nonzero(finite))
            if n_ignored:
                pts = np.ascontiguousarray(pts[finite])
        self._tree.insertPointCloud(
            pts, origin, maxrange=self._max_range(), lazy_eval=bool(lazy_eval),
            discretize=bool(discretize),
        )
        if lazy_eval:
            self._tree.updateInnerOccupancy()
        self._index_valid = False
        region = self._conservative_region(pts, origin)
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

    # -------------------------------------------------------------- change reports

    def _region_from_keys(self, packed: Int64Array) -> ChangedRegion:
        cfg = self._config
        keys = pk.unpack_keys(packed)
        shift = cfg.change_block_voxels.bit_length() - 1
        if keys.shape[0]:
            kmin, kmax = keys.min(axis=0), keys.max(axis=0)
            blocks = pk.unpack_keys(np.unique(pk.pack_keys(keys >> shift)))
        else:
            kmin = kmax = np.zeros(3, dtype=np.int64)
            blocks = np.zeros((0, 3), dtype=np.int64)
        return ChangedRegion(keys=keys, key_min=kmin, key_max=kmax, blocks=blocks,
                             block_voxels=cfg.change_block_voxels,
                             resolution_m=cfg.resolution_m, exact=True)

    def _conservative_region(self, pts: Float64Array, origin: Float64Array) -> ChangedRegion:
        cfg = self._config
        d = pts - origin
        r = np.linalg.norm(d, axis=1)
        max_range = self._max_range()
        if max_range > 0:
            scale = np.minimum(1.0, max_range / np.maximum(r, 1e-12))
            ends = origin + d * scale[:, None]
        else:
            ends = pts
        allp = np.vstack([ends, origin[None, :]])
        keys = np.clip(np.floor(allp / cfg.resolution_m).astype(np.int64) + KEY_OFFSET,
                       0, pk.KEY_LIMIT - 1)
        kmin, kmax = keys.min(axis=0), keys.max(axis=0)
        shift = cfg.change_block_voxels.bit_length() - 1
        bmin, bmax = kmin >> shift, kmax >> shift
        axes = [np.arange(a, b + 1) for a, b in zip(bmin, bmax, strict=True)]
        grid = np.meshgrid(*axes, indexing="ij")
        blocks = np.stack([g.ravel() for g in grid], axis=1).astype(np.int64)
        return ChangedRegion(keys=np.zeros((0, 3), dtype=np.int64), key_min=kmin, key_max=kmax,
                             blocks=blocks, block_voxels=cfg.change_block_voxels,
                             resolution_m=cfg.resolution_m, exact=False)

    # -------------------------------------------------------------- index

    def _ensure_index(self) -> None:
        if not self._index_valid:
            self._rebuild_index(_dump(self._tree))

    def _rebuild_index(self, dump: _TreeDump) -> None:
        """Index of the octree's leaves (the octree must be in sync: see ``_sync``)."""
        keys, vals, tvals, count, level_mask = vi.build_index(
            dump.depth, dump.corner, dump.masks, dump.values
        )
        self._index = _Index(keys=keys, vals=vals, tvals=tvals, count=int(count),
                             level_mask=int(level_mask))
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
        ix = self._index
        return vi.query_index(
            ix.keys, ix.vals, ix.level_mask, pts, self._config.resolution_m, self._thr,
            int(Occupancy.FREE), int(Occupancy.OCCUPIED), int(Occupancy.UNKNOWN),
        )

    def occupied_keys(self) -> Int64Array:
        """Keys of every occupied voxel, pruned leaves expanded to voxels.

        Returns
        -------
        (M, 3) int64 OctoMap keys (not coordinates: see ``keys_to_coords``), sorted by
        (x, y, z).
        """
        self._ensure_index()
        packed = vi.index_voxel_keys(self._index.keys, self._index.vals, self._thr, True)
        return pk.unpack_keys(np.sort(packed))

    def occupied_voxels(self) -> tuple[Float64Array, Float64Array]:
        """Occupied leaves of the octree.

        Returns
        -------
        centres : (M, 3) float64, metres, world frame
        sizes : (M,) float64, metres: edge of each leaf; a pruned leaf (8**k voxels of equal
            value merged) is one entry of edge ``resolution_m * 2**k``.
        """
        self._sync()
        d = _dump(self._tree)
        sel = d.leaves & (d.values >= np.float32(self._thr))
        return self._leaf_boxes(d, sel)

    def _leaf_boxes(self, d: _TreeDump, sel: npt.NDArray[np.bool_]
                    ) -> tuple[Float64Array, Float64Array]:
        res = self._config.resolution_m
        side = (np.int64(1) << (pk.TREE_DEPTH - d.depth[sel].astype(np.int64))).astype(np.float64)
        centres = (d.corner[sel] - KEY_OFFSET).astype(np.float64) * res + (side * res / 2)[:, None]
        return centres, side * res

    def bounds_W(self) -> tuple[Float64Array, Float64Array]:
        """Bounding box of every known (free or occupied) leaf: (min (3,), max (3,)) [m].

        Raises ``ValueError`` on an empty map.
        """
        self._sync()
        if self._tree.size() == 0:
            raise ValueError("the map is empty: no bounds")
        return (np.asarray(self._tree.getMetricMin(), dtype=np.float64),
                np.asarray(self._tree.getMetricMax(), dtype=np.float64))

    def stats(self) -> MapStats:
        """Node, leaf and memory counts (parses the tree: O(map size))."""
        self._sync()
        d = _dump(self._tree)
        leaves = d.leaves
        n_occ = int(np.count_nonzero(leaves & (d.values >= np.float32(self._thr))))
        n_leaves = int(np.count_nonzero(leaves))
        return MapStats(
            n_nodes=int(d.masks.size), n_leaves=n_leaves, n_occupied_leaves=n_occ,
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
        d = _dump(self._tree)
        corners, depths = ots.prune_plan(d.depth, d.corner, d.end, d.masks, d.values)
        n = 0
        centres = self._node_centres(corners, depths)
        for c, depth in zip(centres, depths.tolist(), strict=True):
            node = self._tree.search(c, depth)
            try:
                node.hasChildren()  # raises on a null node (never expected)
            except octomap.NullPointerException:
                continue
            if self._tree.pruneNode(node):
                n += 1
        self._rebuild_index(_dump(self._tree))
        return n

    def _node_centres(self, corners: Int64Array, depths: Int64Array) -> Float64Array:
        res = self._config.resolution_m
        side = (np.int64(1) << (pk.TREE_DEPTH - depths)).astype(np.float64)
        return np.ascontiguousarray(
            (corners - KEY_OFFSET).astype(np.float64) * res + (side * res / 2)[:, None]
        )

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
        # keys whose voxel centre (k - 32768 + 0.5) * res lies in [c - h, c + h]
        kmin = np.ceil((centre - half_size_m) / res - 0.5).astype(np.int64) + KEY_OFFSET
        kmax = np.floor((centre + half_size_m) / res - 0.5).astype(np.int64) + KEY_OFFSET
        kmin = np.clip(kmin, 0, pk.KEY_LIMIT - 1)
        kmax = np.clip(kmax, -1, pk.KEY_LIMIT - 1)
        occ = self.occupied_keys()
        outside = np.any((occ < kmin) | (occ > kmax), axis=1)
        shift = self._config.change_block_voxels.bit_length() - 1
        forgotten = pk.unpack_keys(np.unique(pk.pack_keys(occ[outside] >> shift)))
        self._sync()
        d = _dump(self._tree)
        n_before = int(np.count_nonzero(d.leaves))
        corners, depths = ots.crop_plan(d.depth, d.corner, d.end, d.masks, kmin, kmax)
        if depths.size and np.any(depths == 0):
            self._tree.clear()
        else:
            centres = self._node_centres(corners, depths)
            for c, depth in zip(centres, depths.tolist(), strict=True):
                self._tree.deleteNode(c, depth)
        self._crop_centre_W = centre
        self.prune()
        return CropReport(n_deleted_nodes=int(depths.size), n_leaves_before=n_before,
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
        if rep.forgotten_occupied_blocks.shape[0]:
            blocks = np.vstack([region.blocks, rep.forgotten_occupied_blocks])
            blocks = pk.unpack_keys(np.unique(pk.pack_keys(blocks)))
            region = replace(region, blocks=blocks)
        return True, region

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
        self._tree.updateInnerOccupancy()
        if suffix == ".ot":
            ok = self._tree.write(os.fsencode(p))
        else:
            copy = octomap.OcTree.read(self._tree.write())
            _configure_tree(copy, self._config)
            ok = copy.writeBinary(os.fsencode(p))
        if not ok:
            raise MapFileError(f"octomap could not write {str(p)!r}")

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
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"no map file {str(p)!r}")
        suffix = p.suffix.lower()
        if suffix == ".bt":
            tree = octomap.OcTree(0.1)
            if config is not None:
                _configure_tree(tree, config)
            if not tree.readBinary(os.fsencode(p)):
                raise MapFileError(f"{str(p)!r} is not a readable OctoMap binary (.bt) file")
        elif suffix == ".ot":
            raw = p.read_bytes()
            if not raw.startswith(b"# Octomap OcTree file") or b"\nid OcTree\n" not in raw[:4096]:
                raise MapFileError(f"{str(p)!r} is not an OctoMap OcTree (.ot) file")
            tree = octomap.OcTree.read(raw)
        else:
            raise ValueError(f"map files end in .bt or .ot, got {str(p)!r}")
        res = float(tree.getResolution())
        if config is None:
            config = MappingConfig(resolution_m=res)
        elif not math.isclose(config.resolution_m, res, rel_tol=1e-9):
            raise ValueError(
                f"{str(p)!r} has resolution {res} m, the config asks for {config.resolution_m} m"
            )
        m = cls(config)
        m._tree = tree
        _configure_tree(tree, config)
        m._read_params()
        m._rebuild_index(_dump(tree))
        return m

    # -------------------------------------------------------------- checks

    def _index_mismatches(self, sample: int = 2000, seed: int = 0) -> int:
        """Number of sampled index entries whose log-odds differ from the tree's leaf."""
        self._sync()
        self._ensure_index()
        keys = self._index.keys
        slots = np.flatnonzero((keys != pk.EMPTY) & ((keys >> 48) == 0))
        rng = np.random.default_rng(seed)
        if slots.size > sample:
            slots = rng.choice(slots, size=sample, replace=False)
        centres = keys_to_coords(pk.unpack_keys(keys[slots]), self._config.resolution_m)
        bad = 0
        for c, v in zip(centres, self._index.vals[slots].tolist(), strict=True):
            try:
                tv = self._tree.search(c).getLogOdds()
            except octomap.NullPointerException:
                bad += 1
                continue
            if np.float32(tv) != np.float32(v):
                bad += 1
        return bad


def occupied_iou(map_a: OccupancyMap, map_b: OccupancyMap) -> float:
    """Intersection over union of two maps' occupied voxel keys (same resolution).

    Returns 1.0 when both maps have no occupied voxel.
    """
    if not math.isclose(map_a.resolution_m, map_b.resolution_m, rel_tol=1e-9):
        raise ValueError(
            f"resolutions differ: {map_a.resolution_m} m vs {map_b.resolution_m} m"
        )
    a = pk.pack_keys(map_a.occupied_keys())
    b = pk.pack_keys(map_b.occupied_keys())
    union = np.union1d(a, b).size
    if union == 0:
        return 1.0
    return float(np.intersect1d(a, b, assume_unique=True).size / union)
