"""Stopping short of rock: the free distance along the way the vehicle goes, the speed that
stops within it."""

from __future__ import annotations

import math

import numpy as np

from outcrop.flight.braking import PX4_LAG_S, free_ahead_m, stopping_limit_m_s, stopping_speed_m_s
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.planning.box_geometry import BoxGeometry

WALL = BoxGeometry(np.array([[5.0, -5.0, 0.0]]), np.array([[5.5, 5.0, 4.0]]), reach_m=3.0)
HERE = np.array([0.0, 0.0, 2.0])
EAST, NORTH = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])


def test_the_free_distance_ends_where_the_floor_would_be_crossed() -> None:
    free = free_ahead_m(WALL, HERE, EAST, 0.55, 10.0)  # 0.55 m: radius + floor
    assert abs(free - (5.0 - 0.55)) < 0.06
    assert free_ahead_m(WALL, HERE, NORTH, 0.55, 6.0) == 6.0  # along the wall: all free
    assert free_ahead_m(WALL, HERE, -EAST, 0.55, 6.0) == 6.0


def test_from_closer_than_the_floor_only_coming_closer_counts() -> None:
    close = np.array([4.7, 0.0, 2.0])  # 0.3 m from the face, below 0.55
    assert free_ahead_m(WALL, close, EAST, 0.55, 6.0) <= 0.1  # toward it: the 5 cm allowed
    assert free_ahead_m(WALL, close, NORTH, 0.55, 6.0) == 6.0  # along it: no closer
    assert free_ahead_m(WALL, close, -EAST, 0.55, 6.0) == 6.0  # away from it


def test_the_stopping_speed_covers_the_lag_and_the_braking() -> None:
    for free in (0.0, 0.5, 2.0):
        v = stopping_speed_m_s(free, 2.0, PX4_LAG_S)
        assert math.isclose(v * PX4_LAG_S + v * v / (2.0 * 2.0), free, abs_tol=1e-9)
    config = NavigatorConfig(vehicle_radius_m=0.35, clearance_m=0.5, min_clearance_m=0.2)
    toward = stopping_limit_m_s(WALL, np.array([3.5, 0.0, 2.0]), EAST, config, 2.0)
    along = stopping_limit_m_s(WALL, np.array([3.5, 0.0, 2.0]), NORTH, config, 2.0)
    assert config.crawl_speed_m_s < toward < 1.5 and along > 2.0  # slow toward rock only
    at = stopping_limit_m_s(WALL, np.array([4.4, 0.0, 2.0]), EAST, config, 2.0)
    assert at == config.crawl_speed_m_s  # at the floor: the crawl (the path keeps the floor)
