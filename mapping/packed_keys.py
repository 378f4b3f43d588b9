"""Packed OctoMap voxel keys and the open-addressing hash primitives on them (numba kernels,
no octomap import here).

The key constants and packing, and the hash-set primitives (linear probing, Fibonacci hashing)
shared by ``outcrop.mapping.raycast`` (one scan's key sets), ``outcrop.mapping.voxel_index`` (the
voxel log-odds index) and ``outcrop.mapping.octree_stream`` (OctoMap's ``.ot`` node stream).

Keys
----
An OctoMap key is the voxel index shifted by ``KEY_OFFSET``: ``key = floor(x / res) +
32768`` per axis, in ``[0, 65536)``. A key is not a coordinate: the voxel centre is
``(key - 32768 + 0.5) * res``. Keys are packed into one int64 as
``level << 48 | kx' << 32 | ky' << 16 | kz'`` where ``level`` is the node size exponent
(0 for a voxel, L for a pruned node spanning ``2**L`` voxels per axis, depth ``16 - L``) and
``k' = k >> level``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

__all__ = [
    "EMPTY",
    "KEY_LIMIT",
    "KEY_OFFSET",
    "TREE_DEPTH",
    "Float32Array",
    "Float64Array",
    "Int64Array",
    "pack_key",
    "pack_keys",
    "unpack_keys",
]

KEY_OFFSET = 32768  # OctoMap's tree_max_val for its 16-level tree [voxels]
TREE_DEPTH = 16  # OctoMap's fixed tree depth (levels below the root)
KEY_LIMIT = 65536  # keys lie in [0, KEY_LIMIT)
EMPTY = -1  # marks an empty hash slot (packed keys are >= 0)
_HASH_MUL = np.uint64(0x9E3779B97F4A7C15)  # Fibonacci hashing multiplier

Int64Array = npt.NDArray[np.int64]
Float32Array = npt.NDArray[np.float32]
Float64Array = npt.NDArray[np.float64]


# --------------------------------------------------------------------------- keys


@njit(cache=True)
def pack_key(kx: int, ky: int, kz: int) -> int:
    """Pack a voxel key (three ints in [0, 65536)) into one int64."""
    return (np.int64(kx) << 32) | (np.int64(ky) << 16) | np.int64(kz)


@njit(cache=True)
def _pack_level(kx: int, ky: int, kz: int, level: int) -> int:
    return (
        (np.int64(level) << 48)
        | (np.int64(kx >> level) << 32)
        | (np.int64(ky >> level) << 16)
        | np.int64(kz >> level)
    )


def unpack_keys(packed: Int64Array) -> Int64Array:
    """Unpack level-0 packed keys, shape (N,) int64 -> voxel keys, shape (N, 3) int64."""
    packed = np.asarray(packed, dtype=np.int64)
    out = np.empty((packed.size, 3), dtype=np.int64)
    out[:, 0] = (packed >> 32) & 0xFFFF
    out[:, 1] = (packed >> 16) & 0xFFFF
    out[:, 2] = packed & 0xFFFF
    return out


def pack_keys(keys: Int64Array) -> Int64Array:
    """Pack voxel keys, shape (N, 3) int in [0, 65536) -> shape (N,) int64."""
    k = np.asarray(keys, dtype=np.int64)
    return (k[:, 0] << 32) | (k[:, 1] << 16) | k[:, 2]


# --------------------------------------------------------------------------- hashing


@njit(cache=True)
def _home(key: int, shift: int) -> int:
    return np.int64((np.uint64(key) * _HASH_MUL) >> np.uint64(shift))


@njit(cache=True)
def _shift_for(cap: int) -> int:
    bits = 0
    while (1 << bits) < cap:
        bits += 1
    return 64 - bits


@njit(cache=True)
def _find(keys: Int64Array, shift: int, key: int) -> int:
    """Slot of ``key`` or -1."""
    mask = keys.size - 1
    i = _home(key, shift)
    while True:
        k = keys[i]
        if k == key:
            return i
        if k == EMPTY:
            return -1
        i = (i + 1) & mask


@njit(cache=True)
def _slot(keys: Int64Array, shift: int, key: int) -> int:
    """Slot holding ``key``, or the empty slot where it belongs."""
    mask = keys.size - 1
    i = _home(key, shift)
    while True:
        k = keys[i]
        if k == key or k == EMPTY:
            return i
        i = (i + 1) & mask
