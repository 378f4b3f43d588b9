"""Comparisons of two occupancy maps (``outcrop.mapping.occupancy``), for tests and benchmarks.

``occupied_iou``: how far two maps agree on their occupied voxels, e.g. the fast insertion
path against OctoMap's own ``insertPointCloud``.
"""

from __future__ import annotations

import math

import numpy as np

from outcrop.mapping import packed_keys as pk
from outcrop.mapping.occupancy import OccupancyMap

__all__ = ["occupied_iou"]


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
