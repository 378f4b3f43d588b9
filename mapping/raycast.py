"""Numba kernels of one scan on OctoMap voxel keys (no octomap import here).

Endpoint de-duplication per voxel and a 3-D DDA over voxel keys (Amanatides & Woo, "A Fast
Voxel Traversal Algorithm for Ray Tracing", Eurographics 1987), ported from OctoMap's
``computeRayKeys`` so that a scan yields OctoMap's own free / occupied key sets. The keys,
their packing and the hash primitives are in ``outcrop.mapping.packed_keys``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from outcrop.mapping.packed_keys import (
    EMPTY,
    KEY_LIMIT,
    KEY_OFFSET,
    Float64Array,
    Int64Array,
    _find,
    _shift_for,
    _slot,
    pack_key,
)

__all__ = ["endpoint_keys", "first_of_each_key", "scan_keys"]

_TRUNCATED = np.int64(1) << np.int64(62)  # flag of a ray cut at the maximum range


# --------------------------------------------------------------------------- scan


@njit(cache=True)
def _trace(
    ox: float, oy: float, oz: float, ex: float, ey: float, ez: float,
    res: float, inv_res: float, fk: Int64Array, fshift: int,
) -> int:
    """Add the keys of the cells a ray crosses (origin cell included, end cell excluded).

    A port of OctoMap's ``OcTreeBaseImpl::computeRayKeys``. ``fk`` must have room for
    every cell of the ray (the caller sizes it). Returns the number of keys added.
    """
    k0 = np.int64(np.floor(ox * inv_res)) + KEY_OFFSET
    k1 = np.int64(np.floor(oy * inv_res)) + KEY_OFFSET
    k2 = np.int64(np.floor(oz * inv_res)) + KEY_OFFSET
    e0 = np.int64(np.floor(ex * inv_res)) + KEY_OFFSET
    e1 = np.int64(np.floor(ey * inv_res)) + KEY_OFFSET
    e2 = np.int64(np.floor(ez * inv_res)) + KEY_OFFSET
    if k0 == e0 and k1 == e1 and k2 == e2:
        return 0
    added = 0
    dx = ex - ox
    dy = ey - oy
    dz = ez - oz
    length = np.sqrt(dx * dx + dy * dy + dz * dz)
    dx /= length
    dy /= length
    dz /= length
    big = np.inf
    s0 = 1 if dx > 0.0 else (-1 if dx < 0.0 else 0)
    s1 = 1 if dy > 0.0 else (-1 if dy < 0.0 else 0)
    s2 = 1 if dz > 0.0 else (-1 if dz < 0.0 else 0)
    if s0 != 0:
        t0 = ((k0 - KEY_OFFSET + 0.5) * res + s0 * res * 0.5 - ox) / dx
        d0 = res / abs(dx)
    else:
        t0 = big
        d0 = big
    if s1 != 0:
        t1 = ((k1 - KEY_OFFSET + 0.5) * res + s1 * res * 0.5 - oy) / dy
        d1 = res / abs(dy)
    else:
        t1 = big
        d1 = big
    if s2 != 0:
        t2 = ((k2 - KEY_OFFSET + 0.5) * res + s2 * res * 0.5 - oz) / dz
        d2 = res / abs(dz)
    else:
        t2 = big
        d2 = big
    key = pack_key(k0, k1, k2)
    max_steps = abs(e0 - k0) + abs(e1 - k1) + abs(e2 - k2) + 3
    for _ in range(max_steps):
        j = _slot(fk, fshift, key)
        if fk[j] == EMPTY:
            fk[j] = key
            added += 1
        if t0 < t1:
            dim = 0 if t0 < t2 else 2
        else:
            dim = 1 if t1 < t2 else 2
        if dim == 0:
            k0 += s0
            t0 += d0
        elif dim == 1:
            k1 += s1
            t1 += d1
        else:
            k2 += s2
            t2 += d2
        if k0 == e0 and k1 == e1 and k2 == e2:
            break
        if min(t0, min(t1, t2)) > length:  # missed the end cell by round-off
            break
        key = pack_key(k0, k1, k2)
    return added


@njit(cache=True)
def _point_key(
    points: Float64Array, i: int, ox: float, oy: float, oz: float, inv_res: float,
    max_range: float,
) -> int:
    px = np.float64(np.float32(points[i, 0]))
    py = np.float64(np.float32(points[i, 1]))
    pz = np.float64(np.float32(points[i, 2]))
    dx = px - ox
    dy = py - oy
    dz = pz - oz
    r2 = dx * dx + dy * dy + dz * dz
    if not r2 < np.inf:  # NaN or infinite coordinate
        return -1
    flag = np.int64(0)
    if max_range > 0.0 and r2 > max_range * max_range:
        r = np.sqrt(r2)
        if r > max_range:
            s = max_range / r
            px = ox + dx * s
            py = oy + dy * s
            pz = oz + dz * s
            flag = _TRUNCATED
    kx = np.int64(np.floor(px * inv_res)) + KEY_OFFSET
    ky = np.int64(np.floor(py * inv_res)) + KEY_OFFSET
    kz = np.int64(np.floor(pz * inv_res)) + KEY_OFFSET
    if kx < 0 or ky < 0 or kz < 0 or kx >= KEY_LIMIT or ky >= KEY_LIMIT or kz >= KEY_LIMIT:
        return -1
    return pack_key(kx, ky, kz) | flag


@njit(cache=True)
def endpoint_keys(
    points: Float64Array, origin: Float64Array, res: float, max_range: float, out: Int64Array
) -> tuple[int, int]:
    """Packed endpoint key per point into ``out[:N]``: -1 for a dropped point, flag bit 62
    for a beam cut at the maximum range.

    See ``scan_keys`` for the parameters. Returns the number of runs of equal consecutive
    keys (an upper bound of the number of distinct keys) and the number of dropped points
    (non-finite or outside the key range).

    Single-threaded on purpose: a ``prange`` version saved ~2 ms per 640x480 frame on an
    idle 2-core machine but, with the other core busy, waited for its descheduled worker
    (median 13.3 vs 7.9 ms, p95 25.5 vs 9.8 ms per fused frame, measured).
    """
    n = points.shape[0]
    ox = np.float64(np.float32(origin[0]))
    oy = np.float64(np.float32(origin[1]))
    oz = np.float64(np.float32(origin[2]))
    inv_res = 1.0 / res
    last = np.int64(-2)
    n_runs = 0
    n_ignored = 0
    for i in range(n):
        key = _point_key(points, i, ox, oy, oz, inv_res, max_range)
        out[i] = key
        if key < 0:
            n_ignored += 1
        elif key != last:
            n_runs += 1
            last = key
    return n_runs, n_ignored


@njit(cache=True)
def _table(buf: Int64Array, cap: int) -> Int64Array:
    """An empty hash table of ``cap`` slots, in ``buf`` when it is large enough.

    Re-using one buffer avoids page faults on fresh memory, which cost ~3 us per 4 KiB
    page on this VM (a new 2.4 MB array per frame cost ~2 ms, measured).
    """
    t = buf[:cap] if cap <= buf.size else np.empty(cap, dtype=np.int64)
    for i in range(cap):
        t[i] = EMPTY
    return t


@njit(cache=True)
def _first_into(pkeys: Int64Array, n: int, cap: int, buf: Int64Array) -> tuple[Int64Array, bool]:
    ek = _table(buf, cap)
    eshift = _shift_for(cap)
    limit = cap // 2
    first = np.empty(limit, dtype=np.int64)
    m = 0
    last = np.int64(-2)
    prev = np.int64(-2)
    for i in range(n):
        key = pkeys[i]
        # neighbouring pixels usually share a voxel, or flicker between two (noise)
        if key < 0 or key == last or key == prev:
            continue
        prev = last
        last = key
        j = _slot(ek, eshift, key)
        if ek[j] == EMPTY:
            if m == limit:
                return first[:m], False
            ek[j] = key
            first[m] = i
            m += 1
    return first[:m], True


@njit(cache=True)
def _trace_all(
    ox: float, oy: float, oz: float, ends: Float64Array, res: float, inv_res: float, cap: int,
    buf: Int64Array,
) -> tuple[Int64Array, int]:
    """Free-cell set of all rays in a table of ``cap`` slots; count -1 if it got too full."""
    fk = _table(buf, cap)
    fshift = _shift_for(cap)
    fn = 0
    for i in range(ends.shape[0]):
        fn += _trace(ox, oy, oz, ends[i, 0], ends[i, 1], ends[i, 2], res, inv_res, fk, fshift)
        if 2 * fn > cap:
            return fk, -1
    return fk, fn


@njit(cache=True)
def first_of_each_key(pkeys: Int64Array, n: int, n_runs: int, buf: Int64Array) -> Int64Array:
    """Index of the first of each distinct non-negative key of ``pkeys[:n]``, input order.

    ``n_runs`` (from ``endpoint_keys``) bounds the number of distinct keys; ``buf`` is a
    scratch buffer for the hash set (any size; see ``_table``). The hash set
    starts small (cache-friendly: distinct keys are usually far fewer than runs) and the
    pass restarts with a 4x larger one if it fills up; arrays are never re-bound inside
    the hot loop, which costs ~15 ns per iteration in numba (measured).
    """
    cap = 4096
    while cap < 2 * min(n_runs, 8192):
        cap *= 2
    while True:
        first, ok = _first_into(pkeys, n, cap, buf)
        if ok:  # always once cap >= 2 * n_runs
            return first
        cap *= 4


@njit(cache=True)
def scan_keys(
    points: Float64Array,
    origin: Float64Array,
    res: float,
    max_range: float,
    ray_to_centre: bool,
    key_buf: Int64Array,
    table_buf: Int64Array,
) -> tuple[Int64Array, Int64Array, int, int, int]:
    """OctoMap's per-scan key sets, with one ray per distinct endpoint voxel.

    Parameters
    ----------
    points : (N, 3) float64, metres, map frame
        Measurement endpoints. Coordinates are rounded to float32 first, as OctoMap does.
    origin : (3,) float64, metres, map frame
        Sensor origin (must lie inside the key range).
    res : float
        Voxel edge [m].
    max_range : float
        Beams longer than this [m] are cut there: free cells up to the cut, no occupied
        endpoint (OctoMap's ``maxrange``). ``<= 0`` means unlimited.
    ray_to_centre : bool
        Trace each de-duplicated ray to its end voxel's centre (True) or to the first
        measured point in that voxel (False).
    key_buf, table_buf : int64 scratch buffers, ``key_buf`` of at least N elements,
        ``table_buf`` of any size (see ``_table``; the largest table used is returned).

    Returns
    -------
    occupied : (K,) int64 packed keys of the endpoint voxels (within range).
    free : (F,) int64 packed keys of the cells crossed by the rays, minus ``occupied``.
    n_rays : int, number of rays traced (distinct endpoint voxels, cut rays counted apart).
    n_ignored : int, points dropped (non-finite or outside the key range).
    table_size : int, slots of the largest hash table used (to size ``table_buf``).
    """
    inv_res = 1.0 / res
    ox = np.float64(np.float32(origin[0]))
    oy = np.float64(np.float32(origin[1]))
    oz = np.float64(np.float32(origin[2]))
    n = points.shape[0]
    pkeys = key_buf
    n_runs, n_ignored = endpoint_keys(points, origin, res, max_range, pkeys)
    first = first_of_each_key(pkeys, n, n_runs, table_buf)
    m = first.size
    ends = np.empty((m, 3), dtype=np.float64)
    end_keys = np.empty(m, dtype=np.int64)
    for r in range(m):
        i = first[r]
        key = pkeys[i]
        end_keys[r] = key
        if ray_to_centre:
            ends[r, 0] = (((key >> 32) & 0xFFFF) - KEY_OFFSET + 0.5) * res
            ends[r, 1] = (((key >> 16) & 0xFFFF) - KEY_OFFSET + 0.5) * res
            ends[r, 2] = ((key & 0xFFFF) - KEY_OFFSET + 0.5) * res
        else:
            px = np.float64(np.float32(points[i, 0]))
            py = np.float64(np.float32(points[i, 1]))
            pz = np.float64(np.float32(points[i, 2]))
            if key & _TRUNCATED:
                dx = px - ox
                dy = py - oy
                dz = pz - oz
                s = max_range / np.sqrt(dx * dx + dy * dy + dz * dz)
                px = ox + dx * s
                py = oy + dy * s
                pz = oz + dz * s
            ends[r, 0] = px
            ends[r, 1] = py
            ends[r, 2] = pz
    bound = 0  # cells the rays can cross: key distance + 1 (+ margin for round-off)
    ko0 = np.int64(np.floor(ox * inv_res)) + KEY_OFFSET
    ko1 = np.int64(np.floor(oy * inv_res)) + KEY_OFFSET
    ko2 = np.int64(np.floor(oz * inv_res)) + KEY_OFFSET
    n_occ = 0
    longest = 0
    for r in range(m):
        key = end_keys[r]
        cells = (abs(((key >> 32) & 0xFFFF) - ko0) + abs(((key >> 16) & 0xFFFF) - ko1)
                 + abs((key & 0xFFFF) - ko2) + 3)
        bound += cells
        longest = max(longest, cells)
        if (key & _TRUNCATED) == 0:
            n_occ += 1
    # start small, restart 4x larger if over half full (see first_of_each_key); checked
    # after each ray, so a table of >= 4 x the longest ray never fills up mid-ray
    cap = 4096
    while cap < 2 * min(bound, 16 * m) or cap < 4 * longest:
        cap *= 2
    while True:
        fk, fn = _trace_all(ox, oy, oz, ends, res, inv_res, cap, table_buf)
        if fn >= 0:
            break
        cap *= 4
    occupied = np.empty(n_occ, dtype=np.int64)
    j = 0
    for i in range(m):
        if (end_keys[i] & _TRUNCATED) == 0:
            occupied[j] = end_keys[i]
            j += 1
    cap = 1024
    while cap < 2 * m:
        cap *= 2
    ek = np.full(cap, EMPTY, dtype=np.int64)
    eshift = _shift_for(cap)
    for i in range(occupied.size):
        ek[_slot(ek, eshift, occupied[i])] = occupied[i]
    free = np.empty(fn, dtype=np.int64)
    j = 0
    for i in range(fk.size):
        k = fk[i]
        if k != EMPTY and _find(ek, eshift, k) < 0:  # occupied cells win over free ones
            free[j] = k
            j += 1
    return occupied, free[:j], m, n_ignored, fk.size
