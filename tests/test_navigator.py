"""The navigator on its own: live map → plan → set points, with hand-made depth frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from outcrop.flight.depth_sensor import DepthSensorConfig
from outcrop.flight.navigator import Navigator
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.perception.frame import SENSORS, DepthFrame
from outcrop.perception.mount import FORWARD_CAM2BODY, body_to_world

LO, HI = np.array([-5.0, -10.0, 0.0]), np.array([20.0, 10.0, 8.0])
HERE = np.array([0.0, 0.0, 2.0])


def wall_frame(distance_m: float, model: str = "realsense-d435", t: float = 0.0) -> DepthFrame:
    """A flat wall ``distance_m`` ahead (east) of a vehicle at HERE facing east."""
    sensor = DepthSensorConfig(model=model).sensor()
    i = sensor.intrinsics
    depth = np.full((i.height, i.width), distance_m, dtype=np.float32)
    cam2world = body_to_world(HERE, 0.0, 0.0, 0.0) @ FORWARD_CAM2BODY
    return DepthFrame(depth, i, cam2world, t, sensor.name)


def navigator(model: str = "realsense-d435") -> Navigator:
    sensor = DepthSensorConfig(model=model).sensor()
    return Navigator(LO, HI, sensor, NavigatorConfig(vehicle_radius_m=0.35, clearance_m=0.5))


def test_wide_and_narrow_sensors() -> None:
    wide, narrow = navigator(), navigator("teraranger-evo-64px")
    assert not wide.is_narrow and wide.cruise_speed_m_s == 2.0 and wide.clearance_m == 0.5
    assert narrow.is_narrow and narrow.cruise_speed_m_s == 1.0
    assert math.isclose(narrow.clearance_m, 0.5 + narrow.config.narrow_extra_clearance_m)
    assert SENSORS["teraranger-evo-64px"].intrinsics.width == 8


def test_warm_up_leaves_the_navigator_as_it_was() -> None:
    for model in ("realsense-d435", "teraranger-evo-64px"):
        warmed, fresh = navigator(model), navigator(model)
        warmed.warm_up()
        assert warmed.occupancy.n_leaves == 0 and warmed.extractor.n_boxes == 0
        assert len(warmed.path_W) == 0 and warmed.n_plans == 0 and warmed.n_nods == 0
        commands = []
        for nav in (warmed, fresh):
            nav.fuse(wall_frame(4.0, model))
            nav.set_goal([10.0, 0.0, 2.0])
            commands.append(nav.update(0.0, HERE, np.zeros(3), 0.0, 0.05))
        np.testing.assert_array_equal(warmed.path_W, fresh.path_W)
        np.testing.assert_array_equal(commands[0].position_W, commands[1].position_W)
        assert commands[0].plan is not None and commands[1].plan is not None
        assert commands[0].plan.status == commands[1].plan.status


def test_plans_around_a_wall_it_sees_and_speeds_up_along_the_path() -> None:
    nav = navigator()
    nav.fuse(wall_frame(4.0))
    assert nav.extractor.n_boxes > 0
    nav.set_goal([10.0, 0.0, 2.0])
    first = nav.update(0.0, HERE, np.zeros(3), 0.0, 0.05)
    assert first.path_ok and first.plan is not None and first.plan.status == "EXACT"
    assert first.plan.trigger == "no path"
    path = nav.path_W
    assert np.linalg.norm(path[-1] - [10.0, 0.0, 2.0]) < 1e-6
    # the wall is 4 m ahead: the path leaves the straight line to pass it
    assert np.max(np.abs(path[:, 1:] - HERE[1:]).sum(axis=1)) > 1.0
    speeds = []
    for k in range(1, 20):
        cmd = nav.update(0.05 * k, HERE, np.zeros(3), 0.0, 0.05)
        speeds.append(float(np.linalg.norm(cmd.velocity_W)))
    assert speeds[0] < speeds[-1] <= 2.0  # accelerates at most at accel_m_s2
    assert speeds[0] <= 2.0 * 0.05 * 2 + 1e-9


def test_a_new_obstacle_across_the_path_triggers_a_replan() -> None:
    nav = navigator()
    nav.set_goal([10.0, 0.0, 2.0])
    assert nav.update(0.0, HERE, np.zeros(3), 0.0, 0.05).plan is not None  # straight line
    assert nav.update(0.05, HERE, np.zeros(3), 0.0, 0.05).plan is None  # nothing new
    nav.fuse(wall_frame(4.0, t=0.1))
    cmd = nav.update(0.1, HERE, np.zeros(3), 0.0, 0.05)
    assert cmd.plan is not None and cmd.plan.trigger == "blocked"


def test_too_close_to_rock_leaves_straight_away_from_it_first() -> None:
    nav = navigator()
    nav.fuse(wall_frame(0.5))  # the wall's face is 0.5 m ahead: closer than radius + clearance
    nav.set_goal([10.0, 0.0, 2.0])
    cmd = nav.update(0.0, HERE, np.zeros(3), 0.0, 0.05)
    assert cmd.plan is not None and "leaving straight away" in (cmd.plan.reason or "")
    out = nav.path_W[1] - nav.path_W[0]
    assert out[0] < -0.2 and np.allclose(out[1:], 0.0, atol=0.05)  # away from the wall, westward
    assert cmd.velocity_W[0] < 0.0


def test_a_narrow_sensor_sweeps_its_yaw_where_it_has_seen_the_way_ahead() -> None:
    nav = navigator("teraranger-evo-64px")
    nav.set_goal([10.0, 0.0, 2.0])
    yaws = [nav.update(0.05 * k, HERE, np.zeros(3), 0.0, 0.05).yaw_rad for k in range(20)]
    assert max(abs(y) for y in yaws) < 1e-6  # nothing seen yet: it looks along the path
    assert nav.map.seen is not None
    y, z = np.meshgrid(np.linspace(-4.0, 4.0, 81), np.linspace(1.0, 3.0, 21))
    ends = np.column_stack([np.full(y.size, 3.9), y.ravel(), z.ravel()])
    nav.map.seen.insert_points(ends, HERE - [1.0, 0.0, 0.0])  # the tube ahead seen free
    yaws = [nav.update(1.0 + 0.05 * k, HERE, np.zeros(3), 0.0, 0.05).yaw_rad for k in range(60)]
    assert max(yaws) > math.radians(35) and min(yaws) < -math.radians(35)
    wide = navigator()
    wide.set_goal([10.0, 0.0, 2.0])
    yaws = [wide.update(0.05 * k, HERE, np.zeros(3), 0.0, 0.05).yaw_rad for k in range(60)]
    assert max(abs(y) for y in yaws) < 1e-6  # the wide sensor looks along the path


def test_a_narrow_sensor_keeps_its_path_unless_a_refresh_finds_a_shorter_one() -> None:
    evo = "teraranger-evo-64px"
    nav = navigator(evo)
    nav.fuse(wall_frame(4.0, evo))
    nav.set_goal([10.0, 0.0, 2.0])
    assert nav.update(0.0, HERE, np.zeros(3), 0.0, 0.05).plan is not None
    first = nav.path_W.copy()
    cmd = nav.update(1.05, HERE, np.zeros(3), 0.0, 0.05)  # a refresh finds the same way
    assert cmd.plan is not None and cmd.plan.trigger == "refresh"
    assert "kept the current path" in (cmd.plan.reason or "")
    assert np.array_equal(nav.path_W, first)
    # a detour much longer than the way round the wall: the refresh takes the new way
    detour = np.array([HERE, [0.0, 8.0, 2.0], [10.0, 8.0, 2.0], [10.0, 0.0, 2.0]])
    nav._plans.set_path(detour, nav.clearance_m)
    cmd = nav.update(2.1, HERE, np.zeros(3), 0.0, 0.05)
    assert cmd.plan is not None and cmd.plan.reason is None
    assert np.array_equal(nav.path_W, cmd.plan.path_W) and nav.path_W[:, 1].max() < 8.0
    wide = navigator()  # a wide sensor always takes the newest plan
    wide.fuse(wall_frame(4.0))
    wide.set_goal([10.0, 0.0, 2.0])
    wide.update(0.0, HERE, np.zeros(3), 0.0, 0.05)
    cmd = wide.update(1.05, HERE, np.zeros(3), 0.0, 0.05)
    assert cmd.plan is not None and cmd.plan.trigger == "refresh" and cmd.plan.reason is None


def test_a_narrow_sensor_goes_round_at_the_height_from_start_to_goal() -> None:
    nav = navigator("teraranger-evo-64px")
    nav.fuse(wall_frame(4.0, "teraranger-evo-64px"))
    nav.set_goal([10.0, 0.0, 3.0])
    cmd = nav.update(0.0, HERE, np.zeros(3), 0.0, 0.05)
    assert cmd.plan is not None and cmd.plan.status == "EXACT"
    path = nav.path_W
    assert np.max(np.abs(path[:, 1])) > 0.5  # round the wall, sideways
    assert np.all(np.diff(path[:, 2]) >= -1e-9) and math.isclose(path[-1, 2], 3.0)
    horizontal = np.concatenate(
        [[0.0], np.cumsum(np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1))]
    )
    assert np.allclose(path[:, 2], 2.0 + horizontal / horizontal[-1])  # a straight climb


def test_the_navigator_config_refuses_what_it_cannot_fly() -> None:
    for bad in ({"tracking_margin_m": -0.1}, {"tracking_margin_m": math.nan},
                {"min_clearance_m": 0.6}, {"cruise_speed_m_s": 0.0}):  # fmt: skip
        with pytest.raises(ValueError, match=next(iter(bad))):
            NavigatorConfig(clearance_m=0.5, **bad)
    assert NavigatorConfig(tracking_margin_m=0.0).tracking_margin_m == 0.0


def test_holding_the_end_of_its_path_the_vehicle_gets_no_refresh() -> None:
    # a new path from the goal's tolerance would restart the approach (beside rock: leave
    # it straight away and come back); only a blocked path is planned again there
    for goal, refreshed in (([0.2, 0.0, 2.0], False), ([10.0, 0.0, 2.0], True)):
        nav = navigator()
        nav.set_goal(goal)
        assert nav.update(0.0, HERE, np.zeros(3), 0.0, 0.05).plan is not None
        plans = [nav.update(t, HERE, np.zeros(3), 0.0, 0.05).plan for t in (1.05, 2.1, 3.15)]
        assert any(p is not None and p.trigger == "refresh" for p in plans) == refreshed
