"""The telemetry history that places live frames: interpolation, SLERP, gaps, PX4's quaternion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from outcrop.flight.ned import attitude_quaternion_ned2enu_rad
from outcrop.flight.pose_history import (
    PoseHistory,
    matrix_from_quaternion,
    quaternion_from_matrix,
    slerp,
)
from outcrop.perception.mount import body_to_world

NED_TO_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return matrix_from_quaternion(q / np.linalg.norm(q))


def test_quaternion_round_trip_covers_every_branch() -> None:
    rng = np.random.default_rng(3)
    rotations = [random_rotation(rng) for _ in range(200)]
    rotations += [
        np.diag([1.0, -1.0, -1.0]),
        np.diag([-1.0, 1.0, -1.0]),
        np.diag([-1.0, -1.0, 1.0]),
    ]
    for r in rotations:
        q = quaternion_from_matrix(r)
        assert q[0] >= 0 and math.isclose(float(np.linalg.norm(q)), 1.0, rel_tol=1e-12)
        np.testing.assert_allclose(matrix_from_quaternion(q), r, atol=1e-12)


def test_slerp_turns_at_constant_rate_the_short_way() -> None:
    def yaw(deg: float) -> np.ndarray:
        return quaternion_from_matrix(body_to_world(np.zeros(3), 0, 0, math.radians(deg))[:3, :3])

    for fraction in (0.0, 0.25, 0.5, 0.9, 1.0):
        q = slerp(yaw(10.0), yaw(100.0), fraction)
        r = matrix_from_quaternion(q)
        assert math.degrees(math.atan2(r[1, 0], r[0, 0])) == pytest.approx(10 + 90 * fraction)
    # 170° to -170° is 20° through 180°, not 340° back through 0
    r = matrix_from_quaternion(slerp(yaw(170.0), yaw(-170.0), 0.5))
    assert abs(math.degrees(math.atan2(r[1, 0], r[0, 0]))) == pytest.approx(180.0)


def test_px4_quaternion_gives_the_euler_telemetry_angles() -> None:
    """ATTITUDE_QUATERNION (FRD → NED) read as the link's roll/pitch (FLU) and ENU yaw gives
    the same body rotation in ENU as converting the matrix by the axes themselves."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        roll, pitch, yaw = rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-3.1, 3.1)
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        r_ned_frd = (
            np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
            @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
            @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        )
        w, x, y, z = quaternion_from_matrix(r_ned_frd)
        angles = attitude_quaternion_ned2enu_rad(w, x, y, z)
        expected = NED_TO_ENU @ r_ned_frd @ FLU_TO_FRD
        np.testing.assert_allclose(body_to_world(np.zeros(3), *angles)[:3, :3], expected, atol=1e-9)
    assert all(math.isnan(v) for v in attitude_quaternion_ned2enu_rad(0.0, 0.0, 0.0, 0.0))


def yawing(history: PoseHistory, rate_hz: float, duration_s: float) -> None:
    """A vehicle flying east at 2 m/s while yawing at 60°/s, sampled at ``rate_hz``."""
    for k in range(int(duration_s * rate_hz) + 1):
        t = k / rate_hz
        history.add(t, [2.0 * t, 0.0, 3.0], 0.0, 0.0, math.radians(60.0 * t))


def test_pose_between_samples_is_interpolated() -> None:
    history = PoseHistory()
    yawing(history, 50.0, 2.0)
    for t in (0.0, 0.013, 0.5, 1.234, 2.0):
        pose = history.body_to_world(t, 0.05)
        assert pose is not None
        np.testing.assert_allclose(pose[:3, 3], [2.0 * t, 0.0, 3.0], atol=1e-12)
        expected = body_to_world(np.zeros(3), 0.0, 0.0, math.radians(60.0 * t))[:3, :3]
        np.testing.assert_allclose(pose[:3, :3], expected, atol=1e-9)
    assert history.newest_s() == pytest.approx(2.0)


def test_no_pose_outside_the_history_or_in_a_gap() -> None:
    history = PoseHistory(span_s=1.0)
    yawing(history, 50.0, 3.0)
    assert history.body_to_world(1.0, 0.05) is None  # older than the span kept
    ahead = history.body_to_world(3.04, 0.05)  # just after the newest: carried on
    assert ahead is not None and ahead[0, 3] == pytest.approx(6.08)
    expected = body_to_world(np.zeros(3), 0.0, 0.0, math.radians(60.0 * 3.04))[:3, :3]
    np.testing.assert_allclose(ahead[:3, :3], expected, atol=1e-9)
    assert history.body_to_world(3.2, 0.05) is None
    for t in np.arange(3.5, 4.0, 0.02):  # telemetry resumes after a 0.5 s gap
        history.add(float(t), [0, 0, 3], 0, 0, 0)
    assert history.body_to_world(3.25, 0.05) is None
    assert history.body_to_world(3.47, 0.05) is not None


def test_position_and_attitude_streams_arrive_apart() -> None:
    history = PoseHistory()
    assert history.body_to_world(0.0, 1.0) is None and history.newest_s() == -math.inf
    for k in range(10):
        history.add_position(k * 0.02, [k * 0.02, 0, 1])
    assert history.body_to_world(0.1, 0.05) is None  # no attitude yet
    for k in range(10):
        history.add_attitude(0.01 + k * 0.02, 0.0, 0.0, 0.5)
    pose = history.body_to_world(0.1, 0.05)
    assert pose is not None and pose[0, 3] == pytest.approx(0.1)
    history.add_position(0.05, [9, 9, 9])  # out of order: ignored
    history.add_position(0.5, [math.nan, 0, 0])  # not finite: ignored
    pose = history.body_to_world(0.06, 0.05)
    assert pose is not None and pose[0, 3] == pytest.approx(0.06)
    with pytest.raises(ValueError, match="span_s"):
        PoseHistory(span_s=0.0)
