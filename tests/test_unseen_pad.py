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


def test_sides_hidden_from_the_viewpoint_grow_behind_the_box_only() -> None:
    seen = OccupancyMap(MappingConfig(resolution_m=0.2))
    eye = np.array([5.0, 0.0, 3.0])  # in front of the box (x < 9.8), within its y span
    lo, hi = grow_into_unseen(BOX_LO, BOX_HI, seen, 0.4, LO, HI, eye, 1.0)
    assert math.isclose(hi[0, 0], 11.2)  # the back (+x) goes on unseen
    assert lo[0, 0] == 9.8  # the front, toward the eye, never grows
    # both ends are hidden from an eye within the box's y span: they go on too
    assert math.isclose(lo[0, 1], -4.0) and math.isclose(hi[0, 1], 4.0)
    # the back seen free (rays along it from the side): it stays
    for z in np.arange(2.7, 3.4, 0.2):
        for y in np.arange(-2.9, 3.0, 0.4):
            seen.insert_points(np.array([[10.35, y, z]]), np.array([10.35, y - 4.0, z]))
    lo, hi = grow_into_unseen(BOX_LO, BOX_HI, seen, 0.4, LO, HI, eye, 1.0)
    assert hi[0, 0] == 10.2
    # an eye beside the box sees its -y end: only the +y end and the back grow
    side = np.array([10.0, -6.0, 3.0])
    lo, hi = grow_into_unseen(BOX_LO, BOX_HI, OccupancyMap(seen.config), 0.4, LO, HI, side, 1.0)
    assert lo[0, 1] == -3.0 and math.isclose(hi[0, 1], 4.0)
    assert math.isclose(lo[0, 0], 8.8) and math.isclose(hi[0, 0], 11.2)  # x: within its span
