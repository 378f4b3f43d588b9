"""Numba hash index of voxel log-odds that mirrors an OctoMap tree (no octomap import).

Open addressing (linear probing, Fibonacci hashing) from packed keys (see
``outcrop.mapping.packed_keys``) to float32 log-odds. A voxel has its own entry once updated; a
pruned OctoMap leaf (after a load or a rebuild) is one entry at its level, and a voxel's own entry
overrides the pruned node that holds it. Updates use OctoMap's ``updateNode`` arithmetic, so the
index and the tree hold the same values bit for bit.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

from outcrop.mapping.packed_keys import (
    EMPTY,
    KEY_LIMIT,
    KEY_OFFSET,
    TREE_DEPTH,
    Float32Array,
    Float64Array,
    Int64Array,
    _find,
    _pack_level,
    _shift_for,
    _slot,
    pack_key,
)


@njit(cache=True)
def grow_index(
    keys: Int64Array, vals: Float32Array, tvals: Float32Array, new_cap: int
) -> tuple[Int64Array, Float32Array, Float32Array]:
    """Rehash an index into ``new_cap`` slots (a power of two)."""
    nk = np.full(new_cap, EMPTY, dtype=np.int64)
    nv = np.zeros(new_cap, dtype=np.float32)
    nt = np.full(new_cap, np.nan, dtype=np.float32)
    shift = _shift_for(new_cap)
    for i in range(keys.size):
        k = keys[i]
        if k != EMPTY:
            j = _slot(nk, shift, k)
            nk[j] = k
            nv[j] = vals[i]
            nt[j] = tvals[i]
    return nk, nv, nt


@njit(cache=True)
def _lookup(keys: Int64Array, vals: Float32Array, shift: int, level_mask: int,
            kx: int, ky: int, kz: int) -> tuple[bool, float]:
    """Log-odds of the voxel (kx, ky, kz): its own entry, else the pruned node holding it."""
    i = _find(keys, shift, pack_key(kx, ky, kz))
    if i >= 0:
        return True, vals[i]
    if level_mask != 0:
        for level in range(1, TREE_DEPTH + 1):
            if level_mask & (1 << level):
                i = _find(keys, shift, _pack_level(kx, ky, kz, level))
                if i >= 0:
                    return True, vals[i]
    return False, np.float32(0.0)


@njit(cache=True)
def _centre(key: int, res: float, out: Float64Array, row: int) -> None:
    out[row, 0] = (((key >> 32) & 0xFFFF) - KEY_OFFSET + 0.5) * res
    out[row, 1] = (((key >> 16) & 0xFFFF) - KEY_OFFSET + 0.5) * res
    out[row, 2] = ((key & 0xFFFF) - KEY_OFFSET + 0.5) * res


@njit(cache=True)
def apply_scan(
    keys: Int64Array, vals: Float32Array, tvals: Float32Array, count: int, level_mask: int,
    occupied: Int64Array, free: Int64Array,
    hit: float, miss: float, clamp_min: float, clamp_max: float, occ_thres: float,
) -> tuple[Int64Array, Float32Array, Float32Array, int, Int64Array, int, int, int, int]:
    """Apply a scan's hits and misses to the index exactly as OctoMap's ``updateNode`` does.

    Per voxel: ``l <- clamp(l + hit)`` for occupied keys, ``l <- clamp(l + miss)`` for free
    keys, float32 log-odds, unknown voxels start at 0. Updates of voxels already clamped in
    the update's direction change nothing (OctoMap aborts them early too) and are skipped.
    A voxel updated for the first time since the last ``sync_plan`` records in ``tvals``
    the value the octree still holds (0 for a voxel the octree does not have); ``tvals`` is
    NaN for voxels in sync.

    Returns
    -------
    keys, vals, tvals, count : the (possibly grown) index.
    changed : (C,) int64 packed keys whose state (free / occupied / unknown) changed.
    n_hits, n_misses : int, updates applied.
    n_skipped : int, no-op updates skipped.
    n_new_dirty : int, voxels that went out of sync with the octree.
    """
    need = count + occupied.size + free.size
    if 2 * need > keys.size:
        cap = keys.size
        while 2 * need > cap:
            cap *= 2
        keys, vals, tvals = grow_index(keys, vals, tvals, cap)
    shift = _shift_for(keys.size)
    hit32 = np.float32(hit)
    miss32 = np.float32(miss)
    cmin = np.float32(clamp_min)
    cmax = np.float32(clamp_max)
    thr = np.float32(occ_thres)
    changed = np.empty(occupied.size + free.size, dtype=np.int64)
    n_ch = 0
    n_hits = 0
    n_misses = 0
    n_skipped = 0
    n_new_dirty = 0
    for is_hit in (True, False):
        src = occupied if is_hit else free
        delta = hit32 if is_hit else miss32
        for i in range(src.size):
            key = src[i]
            kx = (key >> 32) & 0xFFFF
            ky = (key >> 16) & 0xFFFF
            kz = key & 0xFFFF
            known, v = _lookup(keys, vals, shift, level_mask, kx, ky, kz)
            v = np.float32(v)
            if known and ((is_hit and v >= cmax) or ((not is_hit) and v <= cmin)):
                n_skipped += 1
                continue
            nv = np.float32(v + delta)
            if nv < cmin:
                nv = cmin
            elif nv > cmax:
                nv = cmax
            j = _slot(keys, shift, key)
            if keys[j] == EMPTY:
                keys[j] = key
                count += 1
                tvals[j] = v  # the octree's value: 0 (no node) or its pruned parent's
                n_new_dirty += 1
            elif np.isnan(tvals[j]):
                tvals[j] = v
                n_new_dirty += 1
            vals[j] = nv
            if (not known) or ((v >= thr) != (nv >= thr)):
                changed[n_ch] = key
                n_ch += 1
            if is_hit:
                n_hits += 1
            else:
                n_misses += 1
    return (keys, vals, tvals, count, changed[:n_ch], n_hits, n_misses, n_skipped,
            n_new_dirty)


@njit(cache=True)
def sync_plan(
    keys: Int64Array, vals: Float32Array, tvals: Float32Array, res: float,
    clamp_min: float, clamp_max: float, occ_thres: float,
) -> tuple[Float64Array, Float32Array, Int64Array]:
    """Updates that bring the octree's voxels to the index values, and mark them in sync.

    Each out-of-sync voxel gets one OctoMap update ``l <- clamp(l + d)`` with the float32
    delta ``d = target - l``. Float rounding may land ``l + d`` one ulp off the target:
    the index then takes the value OctoMap will compute, so both stay equal bit for bit.

    Returns
    -------
    centres : (P, 3) float64 voxel centres [m] to update.
    deltas : (P,) float32 log-odds updates, one per centre.
    flipped : (F,) int64 packed keys whose state that rounding changed (practically never).
    """
    cmin = np.float32(clamp_min)
    cmax = np.float32(clamp_max)
    thr = np.float32(occ_thres)
    n = 0
    for j in range(keys.size):
        if keys[j] != EMPTY and not np.isnan(tvals[j]):
            n += 1
    centres = np.empty((n, 3), dtype=np.float64)
    deltas = np.empty(n, dtype=np.float32)
    flipped = np.empty(n, dtype=np.int64)
    p = 0
    nf = 0
    for j in range(keys.size):
        if keys[j] == EMPTY or np.isnan(tvals[j]):
            continue
        base = tvals[j]
        target = vals[j]
        tvals[j] = np.nan
        if target == base:
            continue
        d = np.float32(target - base)
        got = np.float32(base + d)
        if got < cmin:
            got = cmin
        elif got > cmax:
            got = cmax
        if got != target:
            if (got >= thr) != (target >= thr):
                flipped[nf] = keys[j]
                nf += 1
            vals[j] = got
        _centre(keys[j], res, centres, p)
        deltas[p] = d
        p += 1
    return centres[:p], deltas[:p], flipped[:nf]


@njit(cache=True)
def query_index(
    keys: Int64Array, vals: Float32Array, level_mask: int, points: Float64Array,
    res: float, occ_thres: float, free_code: int, occ_code: int, unknown_code: int,
) -> npt.NDArray[np.int8]:
    """State code per point, shape (N,) int8 (non-finite or out-of-range points: unknown)."""
    n = points.shape[0]
    out = np.empty(n, dtype=np.int8)
    shift = _shift_for(keys.size)
    inv_res = 1.0 / res
    thr = np.float32(occ_thres)
    for i in range(n):
        px = np.float64(np.float32(points[i, 0]))
        py = np.float64(np.float32(points[i, 1]))
        pz = np.float64(np.float32(points[i, 2]))
        if not (np.isfinite(px) and np.isfinite(py) and np.isfinite(pz)):
            out[i] = unknown_code
            continue
        kx = np.int64(np.floor(px * inv_res)) + KEY_OFFSET
        ky = np.int64(np.floor(py * inv_res)) + KEY_OFFSET
        kz = np.int64(np.floor(pz * inv_res)) + KEY_OFFSET
        if kx < 0 or ky < 0 or kz < 0 or kx >= KEY_LIMIT or ky >= KEY_LIMIT or kz >= KEY_LIMIT:
            out[i] = unknown_code
            continue
        known, v = _lookup(keys, vals, shift, level_mask, kx, ky, kz)
        if not known:
            out[i] = unknown_code
        elif np.float32(v) >= thr:
            out[i] = occ_code
        else:
            out[i] = free_code
    return out


@njit(cache=True)
def index_voxel_keys(
    keys: Int64Array, vals: Float32Array, occ_thres: float, occupied: bool
) -> Int64Array:
    """Packed level-0 keys of every occupied (or free) voxel, pruned nodes expanded.

    Pruned nodes never overlap each other (they are leaves of one tree); a voxel's own
    entry, written by a later update, overrides the node that held it.
    """
    thr = np.float32(occ_thres)
    shift = _shift_for(keys.size)
    total = 0
    for i in range(keys.size):
        k = keys[i]
        if k != EMPTY and ((vals[i] >= thr) == occupied):
            level = k >> 48
            total += np.int64(1) << (3 * level)
    out = np.empty(total, dtype=np.int64)
    n = 0
    for i in range(keys.size):
        k = keys[i]
        if k == EMPTY or ((vals[i] >= thr) != occupied):
            continue
        level = k >> 48
        if level == 0:
            out[n] = k
            n += 1
            continue
        bx = ((k >> 32) & 0xFFFF) << level
        by = ((k >> 16) & 0xFFFF) << level
        bz = (k & 0xFFFF) << level
        side = np.int64(1) << level
        for x in range(bx, bx + side):
            for y in range(by, by + side):
                for z in range(bz, bz + side):
                    own = pack_key(x, y, z)
                    if _find(keys, shift, own) < 0:  # a voxel entry overrides its node
                        out[n] = own
                        n += 1
    return out[:n]


@njit(cache=True)
def build_index(
    depth: npt.NDArray[np.int8], corner: Int64Array, masks: npt.NDArray[np.uint8],
    values: Float32Array,
) -> tuple[Int64Array, Float32Array, Float32Array, int, int]:
    """Index of a tree's leaves: keys, vals, tvals (all in sync: NaN), count, the mask of
    the pruned levels present."""
    n_leaves = 0
    for i in range(masks.size):
        if masks[i] == 0:
            n_leaves += 1
    cap = 4096
    while cap < 2 * n_leaves:
        cap *= 2
    keys = np.full(cap, EMPTY, dtype=np.int64)
    vals = np.zeros(cap, dtype=np.float32)
    tvals = np.full(cap, np.nan, dtype=np.float32)
    shift = _shift_for(cap)
    level_mask = 0
    for i in range(masks.size):
        if masks[i] != 0:
            continue
        level = TREE_DEPTH - np.int64(depth[i])
        if level > 0:
            level_mask |= 1 << level
        k = _pack_level(corner[i, 0], corner[i, 1], corner[i, 2], level)
        j = _slot(keys, shift, k)
        keys[j] = k
        vals[j] = values[i]
    return keys, vals, tvals, n_leaves, level_mask
