"""Where to land after a goal close to rock (``outcrop.flight.landing``)."""

from __future__ import annotations

import numpy as np

from outcrop.flight.landing import landing_spot
from outcrop.planning.box_geometry import BoxGeometry

LO, HI = np.array([0.0, 0.0, 0.0]), np.array([10.0, 10.0, 6.0])
NEED, KEEP = 0.85, 0.55  # radius + wanted clearance, radius + floor
FACE = BoxGeometry(np.array([[6.0, 0.0, 0.0]]), np.array([[7.0, 10.0, 6.0]]), 2.0)


def test_a_goal_with_room_all_the_way_down_is_landed_from() -> None:
    assert landing_spot(FACE, np.array([4.0, 5.0, 3.0]), NEED, KEEP, LO, HI) is None


def test_a_goal_close_to_a_face_moves_straight_out_to_the_wanted_clearance() -> None:
    spot = landing_spot(FACE, np.array([5.4, 5.0, 3.0]), NEED, KEEP, LO, HI)
    assert spot is not None and spot[2] == 3.0  # level
    assert 6.0 - NEED - 0.1 <= spot[0] <= 6.0 - NEED + 1e-9  # the nearest spot far enough
    assert abs(spot[1] - 5.0) < 0.5


def test_a_ledge_below_the_goal_counts_and_the_ground_does_not() -> None:
    ledge = BoxGeometry(np.array([[3.0, 0.0, 0.0]]), np.array([[5.0, 10.0, 1.5]]), 2.0)
    spot = landing_spot(ledge, np.array([5.3, 5.0, 3.0]), NEED, KEEP, LO, HI)
    assert spot is not None and spot[0] >= 5.0 + NEED - 1e-9  # off the ledge's edge
    ground = BoxGeometry(np.array([[0.0, 0.0, 0.0]]), np.array([[10.0, 10.0, 0.2]]), 2.0)
    assert landing_spot(ground, np.array([5.0, 5.0, 3.0]), NEED, KEEP, LO, HI) is None


def test_no_room_within_reach_lands_where_it_is() -> None:
    lo = np.array([[4.0, 0.0, 0.0], [5.3, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 5.3, 0.0]])
    hi = np.array([[4.7, 10.0, 6.0], [6.0, 10.0, 6.0], [6.0, 4.7, 6.0], [6.0, 10.0, 6.0]])
    boxed = BoxGeometry(lo, hi, 2.0)  # a 0.6 m shaft around the vehicle
    assert landing_spot(boxed, np.array([5.0, 5.0, 3.0]), NEED, KEEP, LO, HI) is None
