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


def follower_seeing(half_width_m: float, ahead_m: float = 5.0) -> PathFollower:
    """A narrow sensor's follower on a straight 10 m path east, whose map of what was seen
    holds rays from 3 m behind the start to ``ahead_m`` ahead of it across
    ±``half_width_m``."""
    sensor = DepthSensorConfig(model="teraranger-evo-64px").sensor()
    config = NavigatorConfig(vehicle_radius_m=0.35, clearance_m=0.5)
    live = LiveMap(sensor, config.map_resolution_m, keeps_seen=True)
    assert live.seen is not None
    y, z = np.meshgrid(np.linspace(-half_width_m, half_width_m, 41), np.linspace(1.6, 2.4, 9))
    ends = np.column_stack([np.full(y.size, ahead_m), y.ravel(), z.ravel()])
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


def command_at(follower: PathFollower, yaw_rad: float, ticks: int = 20) -> tuple[float, float]:
    """The fastest set-point speed over ``ticks`` ticks at the start, the vehicle held at
    ``yaw_rad``, and the last yaw set point [rad]."""
    speed, yaw = 0.0, math.nan
    for tick in range(ticks):
        command = follower.follow(tick * 0.05, START.copy(), np.zeros(3), yaw_rad, 0.05, NONE, None)
        speed, yaw = max(speed, float(np.linalg.norm(command.velocity_W))), command.yaw_rad
    return speed, yaw


def test_a_narrow_sensor_turns_to_unseen_path_just_ahead_before_moving_into_it() -> None:
    # the rays stop 0.2 m past the start (a surface there): the path beyond is unseen
    speed, yaw = command_at(follower_seeing(2.0, 0.2), math.radians(90.0))  # looking north
    assert speed == 0.0 and abs(yaw) < math.radians(5.0)  # stops, turns east, to the path
    speed, _ = command_at(follower_seeing(2.0, 0.2), 0.0)  # looking east along it
    assert 0.0 < speed <= NavigatorConfig().crawl_speed_m_s + 1e-9  # crawls in


def test_on_a_steep_climb_the_sensor_looks_where_the_path_drifts_not_where_it_looked() -> None:
    sensor = DepthSensorConfig(model="realsense-d435").sensor()
    config = NavigatorConfig(vehicle_radius_m=0.35, clearance_m=0.5)
    follower = PathFollower(
        config, sensor, 2.0, False, LiveMap(sensor, 0.2, keeps_seen=False), None
    )
    # up along a wall to the east, drifting 0.7 m toward it over 3.6 m, then over its top
    follower.set_path(np.array([START, START + [0.7, 0.0, 3.6], START + [5.0, 0.0, 4.0]]))
    follower._heading = math.pi / 2  # it looked north before
    command = follower.follow(0.0, START.copy(), np.zeros(3), math.pi / 2, 0.05, NONE, None)
    assert abs(command.yaw_rad) < math.radians(10.0)  # east: toward the wall it drifts to
    follower.set_path(np.array([START, START + [0.0, 0.0, 3.0]]))  # straight up: no heading
    command = follower.follow(0.0, START.copy(), np.zeros(3), 0.0, 0.05, NONE, None)
    assert abs(command.yaw_rad) < 1e-9  # keeps the one it had


_WIDE = (  # config, sensor, cruise speed, is narrow
    NavigatorConfig(vehicle_radius_m=0.35, clearance_m=0.5),
    DepthSensorConfig().sensor(),
    2.0,
    False,
)


def wide_follower(path_W: np.ndarray) -> PathFollower:
    follower = PathFollower(*_WIDE, LiveMap(_WIDE[1], 0.1, False), None)
    follower.set_path(path_W)
    return follower


def test_past_the_end_the_rest_of_the_path_still_leads_back_to_it() -> None:
    end = START + [2.0, 0.0, 0.0]
    follower = wide_follower(np.array([START, end]))
    past = end + [0.4, 0.0, 0.0]  # PX4 overshot the end
    follower.follow(0.0, past, np.zeros(3), 0.0, 0.05, NONE, None)
    rest = follower.rest_of_path(past)
    assert len(rest) == 2 and np.allclose(rest[-1], end)


def test_slow_near_an_end_clear_of_rock_it_holds_the_end_itself() -> None:
    end = START + [3.0, 0.0, 0.0]
    follower = wide_follower(np.array([START, end]))
    near = end - [0.45, 0.0, 0.0]  # PX4's drift stalls the vehicle short of the end
    command = follower.follow(0.0, near, np.array([0.2, 0.0, 0.0]), 0.0, 0.05, NONE, None)
    assert np.allclose(command.position_W, end) and np.allclose(command.velocity_W, 0.0)
    moving = follower.follow(0.05, near, np.array([1.0, 0.0, 0.0]), 0.0, 0.05, NONE, None)
    assert not np.allclose(moving.position_W, end)  # arriving fast: the reference slows it


def test_a_new_path_against_the_motion_starts_from_rest() -> None:
    follower = wide_follower(np.array([START, START + [10.0, 0.0, 0.0]]))
    for tick in range(40):  # up to speed eastward
        at = START + [0.1 * tick, 0.0, 0.0]
        follower.follow(tick * 0.05, at, np.array([2.0, 0.0, 0.0]), 0.0, 0.05, NONE, None)
    here = START + [4.0, 0.0, 0.0]
    follower.set_path(np.array([here, here - [6.0, 0.0, 0.0]]))  # back west
    command = follower.follow(2.0, here, np.array([2.0, 0.0, 0.0]), 0.0, 0.05, NONE, None)
    assert float(np.linalg.norm(command.velocity_W)) <= 2.0 * 0.05 + 1e-9  # from rest


def test_a_vehicle_running_ahead_of_a_braking_reference_does_not_drag_it_along() -> None:
    follower = wide_follower(np.array([START, START + [10.0, 0.0, 0.0]]))
    for tick in range(20):  # under way at the start
        follower.follow(tick * 0.05, START.copy(), np.array([1.0, 0.0, 0.0]), 0.0, 0.05, NONE, None)
    ref = follower.follow(1.0, START.copy(), np.array([1.0, 0.0, 0.0]), 0.0, 0.05, NONE, None)
    ahead = ref.position_W + [0.6, 0.0, 0.0]  # a gust took the vehicle past its reference
    command = follower.follow(1.05, ahead, np.array([1.5, 0.0, 0.0]), 0.0, 0.05, NONE, None)
    assert command.position_W[0] < ahead[0] - 0.3  # the set point stays behind: pulled back


def test_round_a_corner_the_reference_leads_no_farther_than_the_chord_allows() -> None:
    corner = START + [4.0, 0.0, 0.0]  # a 60° turn, gentle enough to take at 2 m/s
    on = corner + 4.0 * np.array([0.5, math.sqrt(0.75), 0.0])
    follower = wide_follower(np.array([START, corner, on]))
    at = corner - [0.4, 0.0, 0.0]
    yaw = math.radians(30.0)  # looking round the corner: no stop to turn
    for tick in range(60):  # at speed just short of the corner
        command = follower.follow(tick * 0.05, at, np.array([2.0, 0.0, 0.0]), yaw, 0.05, NONE, None)
    ref = command.position_W
    assert float(np.linalg.norm(ref - corner)) > 0.05  # past the corner, up the second leg
    # the chord from the vehicle (on the path) to the reference passes the corner within
    # 0.2 x the clearance (0.5 m)
    f = float(np.clip((corner - at) @ (ref - at) / float((ref - at) @ (ref - at)), 0.0, 1.0))
    assert float(np.linalg.norm(at + f * (ref - at) - corner)) <= 0.1 + 1e-6


def test_a_wide_sensor_does_not_stop_to_turn_on_a_near_vertical_descent() -> None:
    # down 1.8 m, wavering 0.45 m west on the way: the tangent points west, the heading
    # (where the path goes on, within 0.5 m across) stays north; the descent goes on
    path = np.array([START, START + [-0.45, 0.0, -1.2], START + [0.0, 0.0, -1.8]])
    follower = wide_follower(path)
    follower._heading = math.pi / 2
    speed, yaw = 0.0, math.nan
    for tick in range(20):
        command = follower.follow(
            tick * 0.05, START.copy(), np.zeros(3), math.pi / 2, 0.05, NONE, None
        )
        speed, yaw = max(speed, float(np.linalg.norm(command.velocity_W))), command.yaw_rad
    assert speed > 0.2 and math.isclose(yaw, math.pi / 2)


def test_braking_into_an_end_beside_rock_a_vehicle_faster_than_its_reference_gets_less() -> None:
    end = START + [4.0, 0.0, 0.0]
    at = end - [2.5, 0.0, 0.0]  # 2.5 m short of an end 0.2 m from rock
    speeds = []
    for along in (1.0, 1.6):  # on the braking curve (1.35 m/s here), or 0.25 m/s above it
        follower = PathFollower(*_WIDE, LiveMap(_WIDE[1], 0.1, False), None)
        follower.set_path(np.array([START, end]), end_clearance_m=0.2)
        for tick in range(40):
            v = np.array([along, 0.0, 0.0])
            command = follower.follow(tick * 0.05, at, v, 0.0, 0.05, NONE, None)
        speeds.append(float(np.linalg.norm(command.velocity_W)))
    # PX4 lags a braking reference: one lower by the vehicle's excess speed brakes it harder
    assert math.isclose(speeds[0], 1.35, abs_tol=0.02)
    assert math.isclose(speeds[1], speeds[0] - 0.25, abs_tol=0.02)
