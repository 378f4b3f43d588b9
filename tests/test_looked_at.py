"""Where the sensor has looked, from the poses of its frames (``outcrop.flight.looked_at``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from outcrop.flight.looked_at import LookedAt
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import MappingConfig
from outcrop.perception.frame import SENSORS
from outcrop.perception.mount import FORWARD_CAM2BODY, body_to_world

REALSENSE, EVO = SENSORS["realsense-d435"], SENSORS["teraranger-evo-64px"]


def camera(x_m: float, yaw_deg: float = 0.0) -> np.ndarray:
    """A forward camera at (x, 0, 2) m facing ``yaw_deg`` from east."""
    return body_to_world(np.array([x_m, 0.0, 2.0]), 0.0, 0.0, math.radians(yaw_deg)) @ (
        FORWARD_CAM2BODY
    )


def test_a_point_in_view_within_range_is_looked_at_and_one_behind_or_beyond_is_not() -> None:
    looked = LookedAt(REALSENSE, OccupancyMap(MappingConfig(resolution_m=0.1)))
    looked.add(camera(0.0))
    points = np.array([
        [3.0, 0.0, 2.0],  # ahead
        [3.0, 0.0, 0.5],  # ahead and below, inside the 29° half view
        [3.0, 0.0, 0.0],  # below the view (34°)
        [-3.0, 0.0, 2.0],  # behind
        [0.1, 0.0, 2.0],  # closer than the minimum range
        [11.0, 0.0, 2.0],  # beyond the range
        [3.0, 3.2, 2.0],  # beside the 43.5° half view
    ])  # fmt: skip
    assert looked.is_looked_at(points).tolist() == [True, True, False, False, False, False, False]


def test_a_point_behind_mapped_rock_is_not_looked_at() -> None:
    occupancy = OccupancyMap(MappingConfig(resolution_m=0.1))
    y, z = np.meshgrid(np.arange(-1.0, 1.0, 0.05), np.arange(1.0, 3.0, 0.05))
    wall = np.column_stack([np.full(y.size, 2.05), y.ravel(), z.ravel()])  # at x = 2 m
    occupancy.insert_points(wall, np.array([0.0, 0.0, 2.0]))
    looked = LookedAt(REALSENSE, occupancy)
    looked.add(camera(0.0))
    before_and_behind = np.array([[1.5, 0.0, 2.0], [4.0, 0.0, 2.0]])
    assert looked.is_looked_at(before_and_behind).tolist() == [True, False]


def test_a_narrow_sensor_sees_a_thin_slice_from_poses_kept_by_move_or_turn() -> None:
    looked = LookedAt(EVO, OccupancyMap(MappingConfig(resolution_m=0.1)))
    for x in np.arange(0.0, 3.0, 0.1):  # flying east at 2 m
        looked.add(camera(x))
    assert looked.n_poses == 10  # one every 0.3 m
    # 7.5° half view: ±0.26 m about its height 2 m ahead, ±0.66 m at its 5 m range
    points = np.array([[5.0, 0.0, 2.2], [4.9, 0.0, 1.4], [5.0, 0.0, 1.2], [3.0, 0.0, 1.0]])
    assert looked.is_looked_at(points).tolist() == [True, True, False, False]
    looked.add(camera(2.9, yaw_deg=90.0))  # a turn is kept however short the move
    assert looked.n_poses == 11


def test_bad_spacing_is_refused() -> None:
    with pytest.raises(ValueError, match="spacing_m > 0"):
        LookedAt(EVO, OccupancyMap(MappingConfig(resolution_m=0.1)), spacing_m=0.0)
