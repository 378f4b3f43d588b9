"""The OctoMap tree of the occupancy map (``outcrop.mapping.occupancy``): part of its OctoMap
adapter.

Everything the map does to its ``octomap.OcTree`` itself: configuration and log-odds parameters, the
lazy writes of the fast path, plain point-cloud insertion, the tree-level views and maintenance, and
the check of the voxel index against the tree's leaves. Tree-level views (``occupied_voxels``,
``stats``, ``crop``, ``prune``) parse the tree's own ``.ot`` node stream with numba instead of
walking it from Python. With ``outcrop.mapping.occupancy`` and ``outcrop.mapping.occupancy_files``,
the only modules of the project that import ``octomap``.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import numpy.typing as npt
import octomap

from outcrop.mapping import octree_stream as ots
from outcrop.mapping import packed_keys as pk
from outcrop.mapping import raycast as rc
from outcrop.mapping.occupancy_index import TreeDump
from outcrop.mapping.occupancy_types import KEY_OFFSET, MapFileError, MappingConfig, keys_to_coords

__all__ = [
    "bounds",
    "configure_tree",
    "crop_tree",
    "dump",
    "index_mismatches",
    "insert_point_cloud",
    "leaf_counts",
    "log_odds",
    "occupied_leaves",
    "prune_tree",
    "write_deltas",
]

Float64Array = npt.NDArray[np.float64]
Int64Array = npt.NDArray[np.int64]


def configure_tree(tree: octomap.OcTree, config: MappingConfig) -> None:
    tree.setProbHit(config.prob_hit)
    tree.setProbMiss(config.prob_miss)
    tree.setClampingThresMin(config.clamping_min)
    tree.setClampingThresMax(config.clamping_max)
    tree.setOccupancyThres(config.occupancy_threshold)


def log_odds(tree: octomap.OcTree) -> tuple[float, float, float, float, float]:
    """The tree's hit, miss, clamping min / max and occupancy threshold log-odds."""
    # OctoMap's own float32 log-odds values, so that the index mirrors it bit for bit
    return (float(tree.getProbHitLog()), float(tree.getProbMissLog()),
            float(tree.getClampingThresMinLog()), float(tree.getClampingThresMaxLog()),
            float(tree.getOccupancyThresLog()))


def dump(tree: octomap.OcTree) -> TreeDump:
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
    return TreeDump(values=values, masks=masks, depth=depth, corner=corner, end=end)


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


def write_deltas(tree: octomap.OcTree, centres: Float64Array, deltas: npt.NDArray[np.float32]
                 ) -> None:
    """Add one log-odds delta to each voxel centre [m] (see ``OccupancyMap._sync``).

    Each out-of-sync voxel gets one ``updateNodes`` log-odds delta, batched per delta
    value: ``updateNodes`` loops over rows in Cython, one C++ ``updateNode`` each, and a
    list of lists is its fastest input (~0.31 us per voxel including ``tolist``, against
    ~0.41 for NumPy rows and ~0.55 for one ``updateNode`` call per voxel, measured).
    ``tolist`` creates one list per voxel, which triggers full cyclic-GC passes (30-40 ms
    spikes, measured), so the collector is paused meanwhile.
    """
    order = np.argsort(deltas, kind="stable")
    cuts = np.flatnonzero(np.diff(deltas[order])) + 1
    with _gc_paused():
        for group in np.split(order, cuts):
            tree.updateNodes(centres[group].tolist(), float(deltas[group[0]]), True)


def insert_point_cloud(
    tree: octomap.OcTree,
    pts: Float64Array,
    origin: Float64Array,
    res: float,
    max_range: float,
    table_buf: Int64Array,
    lazy_eval: bool,
    discretize: bool,
    dedup_endpoints: bool,
) -> tuple[Float64Array, int]:
    """One scan through OctoMap's ``insertPointCloud`` (see ``OccupancyMap.insert_points_plain``).

    ``max_range`` [m] ``<= 0`` means unlimited; ``table_buf`` is the hash-table scratch
    buffer of ``raycast.first_of_each_key``. Returns the points given to OctoMap and the
    number of points ignored.
    """
    if dedup_endpoints:
        pkeys = np.empty(pts.shape[0], dtype=np.int64)
        n_runs, n_ignored = rc.endpoint_keys(pts, origin, res, max_range, pkeys)
        first = rc.first_of_each_key(pkeys, pkeys.size, n_runs, table_buf)
        pts = np.ascontiguousarray(pts[first])
    else:
        finite = np.all(np.isfinite(pts), axis=1)
        n_ignored = int(pts.shape[0] - np.count_nonzero(finite))
        if n_ignored:
            pts = np.ascontiguousarray(pts[finite])
    tree.insertPointCloud(
        pts, origin, maxrange=max_range, lazy_eval=bool(lazy_eval),
        discretize=bool(discretize),
    )
    if lazy_eval:
        tree.updateInnerOccupancy()
    return pts, int(n_ignored)


def occupied_leaves(tree: octomap.OcTree, res: float, thr: float
                    ) -> tuple[Float64Array, Float64Array]:
    """Centres and edges [m] of the leaves at or above log-odds ``thr`` (see
    ``OccupancyMap.occupied_voxels``; ``res``: voxel edge [m])."""
    d = dump(tree)
    sel = d.leaves & (d.values >= np.float32(thr))
    return _leaf_boxes(d, sel, res)


def _leaf_boxes(d: TreeDump, sel: npt.NDArray[np.bool_], res: float
                ) -> tuple[Float64Array, Float64Array]:
    side = (np.int64(1) << (pk.TREE_DEPTH - d.depth[sel].astype(np.int64))).astype(np.float64)
    centres = (d.corner[sel] - KEY_OFFSET).astype(np.float64) * res + (side * res / 2)[:, None]
    return centres, side * res


def leaf_counts(tree: octomap.OcTree, thr: float) -> tuple[int, int, int]:
    """Numbers of nodes, leaves and leaves at or above log-odds ``thr``."""
    d = dump(tree)
    leaves = d.leaves
    n_occ = int(np.count_nonzero(leaves & (d.values >= np.float32(thr))))
    n_leaves = int(np.count_nonzero(leaves))
    return int(d.masks.size), n_leaves, n_occ


def bounds(tree: octomap.OcTree) -> tuple[Float64Array, Float64Array]:
    """Bounding box (min (3,), max (3,)) [m] of the tree's leaves; ``ValueError`` if empty."""
    if tree.size() == 0:
        raise ValueError("the map is empty: no bounds")
    return (np.asarray(tree.getMetricMin(), dtype=np.float64),
            np.asarray(tree.getMetricMax(), dtype=np.float64))


def _node_centres(corners: Int64Array, depths: Int64Array, res: float) -> Float64Array:
    side = (np.int64(1) << (pk.TREE_DEPTH - depths)).astype(np.float64)
    return np.ascontiguousarray(
        (corners - KEY_OFFSET).astype(np.float64) * res + (side * res / 2)[:, None]
    )


def prune_tree(tree: octomap.OcTree, res: float) -> int:
    """Prune every node ``octree_stream.prune_plan`` finds in the tree's dump.

    Returns the number of inner nodes turned into leaves (``res``: voxel edge [m]).
    """
    d = dump(tree)
    corners, depths = ots.prune_plan(d.depth, d.corner, d.end, d.masks, d.values)
    n = 0
    centres = _node_centres(corners, depths, res)
    for c, depth in zip(centres, depths.tolist(), strict=True):
        node = tree.search(c, depth)
        try:
            node.hasChildren()  # raises on a null node (never expected)
        except octomap.NullPointerException:
            continue
        if tree.pruneNode(node):
            n += 1
    return n


def crop_tree(tree: octomap.OcTree, res: float, kmin: Int64Array, kmax: Int64Array
              ) -> tuple[int, int]:
    """Delete every node ``octree_stream.crop_plan`` finds outside keys ``kmin``..``kmax``.

    Returns the number of nodes deleted and the number of leaves before.
    """
    d = dump(tree)
    n_before = int(np.count_nonzero(d.leaves))
    corners, depths = ots.crop_plan(d.depth, d.corner, d.end, d.masks, kmin, kmax)
    if depths.size and np.any(depths == 0):
        tree.clear()
    else:
        centres = _node_centres(corners, depths, res)
        for c, depth in zip(centres, depths.tolist(), strict=True):
            tree.deleteNode(c, depth)
    return int(depths.size), n_before


def index_mismatches(tree: octomap.OcTree, keys: Int64Array, vals: npt.NDArray[np.float32],
                     res: float, sample: int, seed: int) -> int:
    """Number of sampled index entries whose log-odds differ from the tree's leaf."""
    slots = np.flatnonzero((keys != pk.EMPTY) & ((keys >> 48) == 0))
    rng = np.random.default_rng(seed)
    if slots.size > sample:
        slots = rng.choice(slots, size=sample, replace=False)
    centres = keys_to_coords(pk.unpack_keys(keys[slots]), res)
    bad = 0
    for c, v in zip(centres, vals[slots].tolist(), strict=True):
        try:
            tv = tree.search(c).getLogOdds()
        except octomap.NullPointerException:
            bad += 1
            continue
        if np.float32(tv) != np.float32(v):
            bad += 1
    return bad
