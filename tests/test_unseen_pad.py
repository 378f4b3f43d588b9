"""Boxes grown up and down into space a narrow sensor has not seen
(``outcrop.mapping.unseen_pad``)."""

from __future__ import annotations

import math

import numpy as np

from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import MappingConfig
from outcrop.mapping.unseen_pad import grow_into_unseen

LO, HI = np.array([0.0, -10.0, 0.0]), np.array([20.0, 10.0, 8.0])
BOX_LO, BOX_HI = np.array([[9.8, -3.0, 2.6]]), np.array([[10.2, 3.0, 3.4]])


def grown(seen: OccupancyMap, pad_m: float = 0.4) -> tuple[np.ndarray, np.ndarray]:
    return grow_into_unseen(BOX_LO, BOX_HI, seen, pad_m, LO, HI)


def test_a_box_with_nothing_seen_above_or_below_grows_both_ways() -> None:
    lo, hi = grown(OccupancyMap(MappingConfig(resolution_m=0.2)))
    assert math.isclose(hi[0, 2], 3.8) and math.isclose(lo[0, 2], 2.2)
    assert np.array_equal(lo[0, :2], BOX_LO[0, :2]) and np.array_equal(hi[0, :2], BOX_HI[0, :2])


def test_a_top_over_space_the_rays_crossed_stays() -> None:
    seen = OccupancyMap(MappingConfig(resolution_m=0.2))
    for y in np.arange(-2.9, 3.0, 0.2):  # rays across, just above the box: seen free
        seen.insert_points(np.array([[12.0, y, 3.5]]), np.array([8.0, y, 3.5]))
    lo, hi = grown(seen)
    assert hi[0, 2] == 3.4 and math.isclose(lo[0, 2], 2.2)


def test_growth_stops_at_the_bounds_and_nothing_in_nothing_out() -> None:
    lo, hi = grow_into_unseen(BOX_LO, BOX_HI, OccupancyMap(MappingConfig()), 5.0, LO, HI)
    assert lo[0, 2] == 0.0 and hi[0, 2] == 8.0
    empty_lo, empty_hi = grow_into_unseen(
        np.zeros((0, 3)), np.zeros((0, 3)), OccupancyMap(MappingConfig()), 0.4, LO, HI
    )
    assert empty_lo.shape == (0, 3) and empty_hi.shape == (0, 3)
