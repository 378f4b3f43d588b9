"""Obstacle extraction from the occupancy map: merged boxes, incremental, unknown space."""

from __future__ import annotations

import numpy as np
import pytest

from outcrop.mapping.extract import ExtractionConfig, ObstacleExtractor
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import MappingConfig


def wall(x=3.0, z0=-1.0, z1=2.0, y0=-2.0, y1=2.0, n=120):
    y, z = np.meshgrid(np.linspace(y0, y1, n), np.linspace(z0, z1, n))
    return np.c_[np.full(y.size, x), y.ravel(), z.ravel()]


def voxel_set(lo, hi, res):
    out = set()
    for a, b in zip(np.round(lo / res).astype(int), np.round(hi / res).astype(int), strict=True):
        for i in range(a[0], b[0]):
            for j in range(a[1], b[1]):
                for k in range(a[2], b[2]):
                    out.add((i, j, k))
    return out


def test_boxes_cover_exactly_the_occupied_voxels_and_stay_current():
    occ = OccupancyMap(MappingConfig(resolution_m=0.1))
    occ.insert_points(wall(), np.zeros(3))
    ex = ObstacleExtractor(occ, ExtractionConfig(unknown="free"))
    first = ex.boxes()
    assert first.n_unknown == 0
    # a wall at x = 3 m: boxes within one voxel of it, few of them
    assert np.all(first.lo_W[:, 0] >= 2.9 - 1e-9) and np.all(first.hi_W[:, 0] <= 3.1 + 1e-9)
    assert first.n_occupied < 100
    report = occ.insert_points(wall(z0=2.0, z1=4.0), np.zeros(3))
    assert ex.update(report.changed) > 0
    got = ex.boxes()
    expected = {tuple(k) for k in (occ.occupied_keys() - 32768).tolist()}
    assert voxel_set(got.lo_W, got.hi_W, 0.1) == expected
    full = ObstacleExtractor(occ, ExtractionConfig(unknown="free")).boxes()
    assert voxel_set(full.lo_W, full.hi_W, 0.1) == expected


def test_unknown_space_in_range_is_an_obstacle_but_not_around_the_vehicle():
    occ = OccupancyMap(MappingConfig(resolution_m=0.1))
    occ.insert_points(wall(), np.zeros(3))  # looking +x: free in front, unknown elsewhere
    cfg = ExtractionConfig(unknown="obstacle-in-range", sensor_range_m=4.0, keep_clear_m=1.0)
    boxes = ObstacleExtractor(occ, cfg).boxes(centre_W=[0, 0, 0])
    assert boxes.n_unknown > 0
    lo, hi = boxes.lo_W[boxes.n_occupied :], boxes.hi_W[boxes.n_occupied :]
    centre_in = np.all((lo <= 0) & (hi >= 0), axis=1)
    assert not np.any(centre_in)  # the vehicle's own surroundings stay clear
    behind = np.all((lo <= [-2.0, 0, 0]) & (hi >= [-2.0, 0, 0]), axis=1)
    assert np.any(behind)  # never looked behind: not assumed free
    seen = np.all((lo <= [1.5, 0, 0.5]) & (hi >= [1.5, 0, 0.5]), axis=1)
    assert not np.any(seen)  # observed free space in front is free
    optimistic = ObstacleExtractor(occ, ExtractionConfig(unknown="free")).boxes(centre_W=[0, 0, 0])
    assert optimistic.n_unknown == 0


def test_extraction_config_validates():
    with pytest.raises(ValueError, match="unknown"):
        ExtractionConfig(unknown="pessimistic")
    with pytest.raises(ValueError, match="sensor_range_m"):
        ExtractionConfig(sensor_range_m=0.0)
