"""A wide sensor backs off to look where a steep path goes (``outcrop.flight.blind_look``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from outcrop.flight.blind_look import BackOff, BlindConfig, BlindLook
from outcrop.flight.depth_sensor import DepthSensorConfig
from outcrop.flight.live_map import LiveMap
from outcrop.flight.looked_at import LookedAt
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.path_follower import PathFollower
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import MappingConfig
from outcrop.perception.frame import SENSORS
from outcrop.perception.mount import FORWARD_CAM2BODY, body_to_world
from outcrop.planning.box_geometry import BoxGeometry

LO, HI = np.array([0.0, -5.0, 0.0]), np.array([12.0, 5.0, 6.0])
EYE = np.array([3.0, 0.0, 4.0])  # where the camera looked from, along +x
NO_BOXES = BoxGeometry(np.zeros((0, 3)), np.zeros((0, 3)), 2.0)
HALF_VFOV = math.radians(29.0)


def seen_map(approach: bool = True) -> OccupancyMap:
    """What a camera at EYE looking along +x saw of a wall at x = 6: its band ±29° about
    the horizontal (z 2.34..5.66 at the wall), and the free space in front of it; with
    ``approach``, also what it saw of the wall from 3.5 m farther back on its way there."""
    occupancy = OccupancyMap(MappingConfig(resolution_m=0.1, max_range_m=10.0))
    z = np.linspace(EYE[2] - 3 * math.tan(HALF_VFOV), EYE[2] + 3 * math.tan(HALF_VFOV), 60)
    y = np.linspace(-1.5, 1.5, 60)
    yy, zz = np.meshgrid(y, z)
    wall = np.column_stack([np.full(yy.size, 6.0), yy.ravel(), zz.ravel()])
    if approach:
        occupancy.insert_points(wall, EYE - [3.5, 0.0, 0.0])
    occupancy.insert_points(wall, EYE)
    return occupancy


def blind_look(config: BlindConfig | None = None, approach: bool = True) -> BlindLook:
    occupancy = seen_map(approach)
    looked = LookedAt(SENSORS["realsense-d435"], occupancy)  # the same views' poses
    for eye in [EYE - [3.5, 0.0, 0.0]] * approach + [EYE]:
        looked.add(body_to_world(eye, 0.0, 0.0, 0.0) @ FORWARD_CAM2BODY)
    return BlindLook(occupancy, looked.is_looked_at, LO, HI, 0.35, 0.75, HALF_VFOV, config)


def straight(a: list[float], b: list[float], n: int = 31) -> tuple[np.ndarray, np.ndarray]:
    """Samples of the segment a → b and its direction."""
    a_, b_ = np.array(a), np.array(b)
    t = (b_ - a_) / np.linalg.norm(b_ - a_)
    return np.linspace(a_, b_, n), np.tile(t, (n, 1))


def test_a_steep_descent_into_unseen_space_is_blind_until_looked_at() -> None:
    look = blind_look()
    points, tangents = straight([4.0, 0.0, 4.0], [4.3, 0.0, 3.0])  # 73° down
    found = look.find_blind(points, tangents)
    assert found is not None
    i, looked = found
    band_bottom = EYE[2] - (points[i, 0] - EYE[0]) * math.tan(HALF_VFOV)
    assert not looked and points[i, 2] - 0.35 < band_bottom  # its lower side below the band
    wall = BoxGeometry(np.array([[6.0, -5.0, 0.0]]), np.array([[6.3, 5.0, 6.0]]), 2.0)
    back = look.plan_backoff(0.0, points[0], points[i], points[-1], points[-1], wall)
    assert back is not None and look.n_backoffs == 1
    assert back.to_W[2] == points[0, 2] and back.to_W[0] < points[0, 0]  # level, away from it
    down = straight([4.0, 0.0, 4.0], [4.0, 0.0, 2.5])  # straight down, then on along +y
    on = np.array([4.0, 2.0, 2.5])
    sideways = look.plan_backoff(0.0, down[0][0], down[0][3], down[0][-1], on, wall)
    assert sideways is not None and sideways.to_W[1] < 0.0 and sideways.to_W[0] == 4.0
    # from there the end of the steep stretch lies at the steep limit below the horizontal
    rise, run = 4.0 - 3.0, 4.3 - back.to_W[0]
    assert rise / run == pytest.approx(look.tan_steep, rel=1e-6)
    again = look.find_blind(points, tangents)
    assert again is not None and again[1]  # looked at: crawled through next time
    deep = straight([4.0, 0.0, 4.0], [5.0, 0.0, 1.0])  # would need 8 m: as far as the bounds
    far = look.plan_backoff(0.0, deep[0][0], deep[0][5], deep[0][-1], deep[0][-1], wall)
    assert far is not None and far.to_W[0] == pytest.approx(LO[0] + 0.75, abs=0.1)


def test_shallow_paths_and_paths_through_seen_space_are_not_blind() -> None:
    look = blind_look()
    shallow = straight([3.5, 0.0, 4.0], [5.5, 0.0, 3.6])  # 11° down
    assert look.find_blind(*shallow) is None
    seen = straight([4.5, 0.0, 4.3], [5.0, 0.0, 3.7])  # steep, but into space seen free
    assert look.find_blind(*seen) is None
    climb = straight([4.0, 0.0, 4.0], [4.3, 0.0, 5.0])  # steep up, its top seen from afar
    assert look.find_blind(*climb) is None


def test_a_steep_climb_whose_top_was_never_in_view_is_blind() -> None:
    """Seen from EYE only, 1 m ahead: its view ends 29° up, 0.55 m above its height."""
    climb = straight([4.0, 0.0, 4.0], [4.3, 0.0, 5.0])  # 73° up
    found = blind_look(approach=False).find_blind(*climb)
    assert found is not None
    i, looked = found
    top = climb[0][i, 2] + 0.35
    assert not looked and top > EYE[2] + (climb[0][i, 0] - EYE[0]) * math.tan(HALF_VFOV)


def test_the_back_off_is_shortened_by_what_is_behind_and_the_bounds() -> None:
    look = blind_look()
    points, tangents = straight([4.0, 0.0, 4.0], [5.0, 0.0, 1.5])
    behind = BoxGeometry(np.array([[2.0, -5.0, 0.0]]), np.array([[2.3, 5.0, 6.0]]), 2.0)
    back = look.plan_backoff(0.0, points[0], points[3], points[-1], points[-1], behind)
    assert back is not None and back.to_W[0] >= 2.3 + 0.75 - 1e-9  # keeps off the wall behind
    boxed_in = BoxGeometry(np.array([[3.4, -5.0, 0.0]]), np.array([[3.6, 5.0, 6.0]]), 2.0)
    assert look.plan_backoff(0.0, points[0], points[3], points[-1], points[-1], boxed_in) is None


def test_the_back_off_goes_only_through_space_seen_free() -> None:
    look = blind_look(approach=False)  # nothing seen behind the camera at EYE
    points, tangents = straight([4.0, 0.0, 4.0], [4.3, 0.0, 3.0])
    back = look.plan_backoff(0.0, points[0], points[3], points[-1], points[-1], NO_BOXES)
    assert back is not None and back.to_W[0] >= EYE[0] + 0.35 - 0.1  # its back edge seen


def test_a_back_off_runs_level_at_its_speed_and_ends_there() -> None:
    back = BackOff(np.zeros(3), np.array([-2.0, 0.0, 0.0]), np.ones(3), 10.0, 0.5)
    p, v = back.point(12.0)
    np.testing.assert_allclose(p, [-1.0, 0.0, 0.0])
    np.testing.assert_allclose(v, [-0.5, 0.0, 0.0])
    p, v = back.point(20.0)
    np.testing.assert_allclose(p, back.to_W)
    np.testing.assert_allclose(v, 0.0)
    assert not back.is_done(13.0, np.array([-1.5, 0.0, 0.0]))
    assert back.is_done(14.1, np.array([-1.95, 0.0, 0.0]))
    assert back.is_done(17.5, np.array([-1.5, 0.0, 0.0]))  # stuck short of it: given up


def test_the_config_is_checked() -> None:
    with pytest.raises(ValueError, match="speed_m_s"):
        BlindConfig(speed_m_s=0.0)
    with pytest.raises(ValueError, match="half the vertical field of view"):
        BlindLook(
            seen_map(), lambda p: np.ones(len(p), bool), LO, HI, 0.35, 0.75, math.radians(5.0),
            BlindConfig(margin_deg=9.0),
        )  # fmt: skip


def test_a_vehicle_held_against_a_drift_backs_off_once_its_reference_has_rested() -> None:
    sensor = DepthSensorConfig().sensor()
    config = NavigatorConfig(vehicle_radius_m=0.35, clearance_m=0.75)
    live = LiveMap(sensor, 0.1, False)
    wall = BoxGeometry(np.array([[6.0, -5.0, 0.0]]), np.array([[6.3, 5.0, 6.0]]), 2.0)
    start = np.array([4.0, 0.0, 3.4])
    began = []
    # PX4's velocity reads 0.4 m/s while it holds against its estimate's drift: the
    # vehicle counts as at rest once the reference has rested 2 s
    for velocity in (np.zeros(3), np.array([0.0, 0.4, 0.0])):
        follower = PathFollower(config, sensor, 2.0, False, live, None, blind_look())
        follower.set_path(np.array([start, [4.6, 0.0, 1.4]]))  # 73° down into unseen space
        at, rested, backing = start.copy(), None, None
        for k in range(100):  # the vehicle is where it is sent
            sent = follower.follow(k * 0.05, at, velocity, 0.0, 0.05, wall, None).position_W
            if rested is None and k > 0 and np.allclose(sent, at):
                rested = k * 0.05  # stopped short of the blind point
            if backing is None and sent[0] < at[0] - 1e-3:
                backing = k * 0.05  # backing away from it, level
                assert math.isclose(sent[2], at[2])
            at = sent
        assert rested is not None and backing is not None
        began.append(backing - rested)
    assert began[0] < 0.2 and 1.9 < began[1] < 2.3
