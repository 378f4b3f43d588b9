"""The set point along the path (``outcrop.flight.path_follower``): a narrow sensor flies
faster than a crawl only where the path's tube, not just its centre line, was seen free."""

from __future__ import annotations

import math

import numpy as np

from outcrop.flight.depth_sensor import DepthSensorConfig
from outcrop.flight.live_map import LiveMap
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.path_follower import PathFollower
from outcrop.flight.vertical_look import VerticalLook
from outcrop.planning.box_geometry import BoxGeometry

START = np.array([0.0, 0.0, 2.0])
NONE = BoxGeometry(np.zeros((0, 3)), np.zeros((0, 3)), 2.0)  # no obstacle mapped


def follower_seeing(half_width_m: float) -> PathFollower:
    """A narrow sensor's follower on a straight 10 m path east, whose map of what was seen
    holds rays from 3 m behind the start to 5 m ahead of it across ±``half_width_m``."""
    sensor = DepthSensorConfig(model="teraranger-evo-64px").sensor()
    config = NavigatorConfig(vehicle_radius_m=0.35, clearance_m=0.5)
    live = LiveMap(sensor, config.map_resolution_m, keeps_seen=True)
    assert live.seen is not None
    y, z = np.meshgrid(np.linspace(-half_width_m, half_width_m, 41), np.linspace(1.6, 2.4, 9))
    ends = np.column_stack([np.full(y.size, 5.0), y.ravel(), z.ravel()])
    live.seen.insert_points(ends, START - [3.0, 0.0, 0.0])
    look = VerticalLook(live.seen, START - 20.0, START + 20.0, 1.0, 0.9, math.radians(7.5))
    follower = PathFollower(config, sensor, 1.0, True, live, look)
    follower.set_path(np.array([START, START + [10.0, 0.0, 0.0]]))
    return follower


def top_speed(follower: PathFollower) -> float:
    speeds = []
    for tick in range(40):
        command = follower.follow(tick * 0.05, START.copy(), np.zeros(3), 0.0, 0.05, NONE, None)
        speeds.append(float(np.linalg.norm(command.velocity_W)))
    return max(speeds)


def test_a_narrow_sensor_crawls_where_the_sides_of_its_tube_are_unseen() -> None:
    crawl = NavigatorConfig().crawl_speed_m_s
    assert top_speed(follower_seeing(0.1)) <= crawl + 1e-9  # only the centre line seen
    assert top_speed(follower_seeing(2.0)) > 2 * crawl  # the whole tube seen free
