"""How fast the vehicle may go toward mapped rock: it must be able to stop short of it.

PX4 does not stop where the set point stops: its velocity loop lags (about half a second
on PX4 SITL) and brakes at a bounded deceleration, so a stop from 1 m/s overshoots by
tenths of a metre (``datasets/px4_response``).  The free distance along the direction of
motion, to where the vehicle would come closer to the map than the clearance floor, is
found by sphere tracing the boxes' distance field; the speed is the one that stops within
it: ``v·lag + v²/(2·a) = free``.  Motion along a surface (passing beside rock) sees the
whole ``reach_m`` free; only motion toward it is slowed.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.planning.box_geometry import BoxGeometry

__all__ = ["PX4_LAG_S", "free_ahead_m", "stopping_limit_m_s", "stopping_speed_m_s"]

PX4_LAG_S = 0.5
"""How long PX4's velocity loop takes before its braking bites [s]."""
_MIN_STEP_M = 0.05  # the sphere tracer's smallest step
_CLOSER_M = 0.05  # from closer than the floor, the motion may come this much closer


def free_ahead_m(
    geometry: BoxGeometry,
    position_W: NDArray[np.float64],
    direction_W: NDArray[np.float64],
    need_m: float,
    reach_m: float,
) -> float:
    """How far from ``position_W`` along the unit ``direction_W`` the distance to the boxes
    first falls below ``need_m`` [m] (``reach_m`` when it does not within that); from a
    point closer than ``need_m`` already, how far it goes before coming closer still."""
    need = min(need_m, geometry.nearest_distance(position_W) - _CLOSER_M)
    t = 0.0
    while t < reach_m:
        gap = geometry.nearest_distance(position_W + t * direction_W)
        if gap < need:
            return t
        t += max(gap - need, _MIN_STEP_M)
    return reach_m


def stopping_speed_m_s(free_m: float, accel_m_s2: float, lag_s: float) -> float:
    """The speed from which a vehicle that reacts after ``lag_s`` and then brakes at
    ``accel_m_s2`` stops within ``free_m`` [m/s]."""
    a_lag = accel_m_s2 * lag_s
    return -a_lag + math.sqrt(a_lag * a_lag + 2.0 * accel_m_s2 * max(free_m, 0.0))


def stopping_limit_m_s(
    geometry: BoxGeometry,
    position_W: NDArray[np.float64],
    way_W: NDArray[np.float64],
    config: NavigatorConfig,
    cruise_m_s: float,
) -> float:
    """The speed from which PX4, going the unit ``way_W``, stops before it comes closer to
    the boxes than the vehicle radius + the clearance floor [m/s]: between the crawl speed
    (the floor itself is kept by the path) and what stops from ``cruise_m_s``."""
    accel = config.accel_m_s2
    need = config.vehicle_radius_m + min(config.min_clearance_m, config.clearance_m)
    reach = cruise_m_s * PX4_LAG_S + cruise_m_s**2 / (2.0 * accel) + 0.5
    free = free_ahead_m(geometry, position_W, way_W, need, reach)
    return max(config.crawl_speed_m_s, stopping_speed_m_s(free, accel, PX4_LAG_S))
