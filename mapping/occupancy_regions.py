"""Change reports and crop regions of the occupancy map (``outcrop.mapping.occupancy``), no octomap.

The ``ChangedRegion`` of one insertion: exact, from the packed keys of the voxels that
changed state (the fast path), or a conservative cover, from the scan's origin and its
range-cut endpoints (plain insertion); the key box a crop keeps, the blocks of the occupied
voxels it forgets, and a region with those blocks joined.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import numpy.typing as npt

from outcrop.mapping import packed_keys as pk
from outcrop.mapping.occupancy_types import KEY_OFFSET, ChangedRegion, MappingConfig

__all__ = [
    "blocks_outside",
    "conservative_region",
    "crop_key_box",
    "region_from_keys",
    "with_blocks",
]

Float64Array = npt.NDArray[np.float64]
Int64Array = npt.NDArray[np.int64]


def region_from_keys(packed: Int64Array, cfg: MappingConfig) -> ChangedRegion:
    """The exact region of the voxels whose packed keys are given."""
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


def conservative_region(pts: Float64Array, origin: Float64Array, cfg: MappingConfig,
                        max_range: float) -> ChangedRegion:
    """A cover of what a scan can change: the bounding box of its origin and endpoints,
    cut at ``max_range`` [m] (``<= 0``: unlimited)."""
    d = pts - origin
    r = np.linalg.norm(d, axis=1)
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


def crop_key_box(centre: Float64Array, half_size_m: float, res: float
                 ) -> tuple[Int64Array, Int64Array]:
    """Key range (min (3,), max (3,), inclusive) of the voxels a crop keeps."""
    # keys whose voxel centre (k - 32768 + 0.5) * res lies in [c - h, c + h]
    kmin = np.ceil((centre - half_size_m) / res - 0.5).astype(np.int64) + KEY_OFFSET
    kmax = np.floor((centre + half_size_m) / res - 0.5).astype(np.int64) + KEY_OFFSET
    kmin = np.clip(kmin, 0, pk.KEY_LIMIT - 1)
    kmax = np.clip(kmax, -1, pk.KEY_LIMIT - 1)
    return kmin, kmax


def blocks_outside(occ: Int64Array, kmin: Int64Array, kmax: Int64Array, block_voxels: int
                   ) -> Int64Array:
    """Blocks (of ``block_voxels`` per edge) of the voxel keys ``occ`` outside a key box."""
    outside = np.any((occ < kmin) | (occ > kmax), axis=1)
    shift = block_voxels.bit_length() - 1
    return pk.unpack_keys(np.unique(pk.pack_keys(occ[outside] >> shift)))


def with_blocks(region: ChangedRegion, forgotten: Int64Array) -> ChangedRegion:
    """The region with some more blocks (a crop's forgotten ones) joined."""
    if forgotten.shape[0]:
        blocks = np.vstack([region.blocks, forgotten])
        blocks = pk.unpack_keys(np.unique(pk.pack_keys(blocks)))
        region = replace(region, blocks=blocks)
    return region
