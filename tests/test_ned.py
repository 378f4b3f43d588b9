"""ENU <-> NED conversions: analytic cases and round trips."""

import numpy as np
import pytest

from outcrop.flight.ned import enu2ned, ned2enu, wrap_deg, yaw_enu_rad2ned_deg, yaw_ned_deg2enu_rad


def test_east_is_east_and_up_is_minus_down() -> None:
    np.testing.assert_allclose(enu2ned([5.0, 0.0, 0.0]), [0.0, 5.0, 0.0])
    np.testing.assert_allclose(enu2ned([0.0, 2.0, 3.0]), [2.0, 0.0, -3.0])
    np.testing.assert_allclose(ned2enu([1.0, 2.0, -3.0]), [2.0, 1.0, 3.0])


def test_position_round_trip_vectorised() -> None:
    rng = np.random.default_rng(0)
    points_W = rng.uniform(-50.0, 50.0, size=(100, 3))
    points_ned = enu2ned(points_W)
    assert points_ned.shape == (100, 3)
    np.testing.assert_allclose(ned2enu(points_ned), points_W)
    np.testing.assert_allclose(enu2ned(ned2enu(points_W)), points_W)


@pytest.mark.parametrize(
    ("yaw_enu_rad", "yaw_ned_deg"),
    [(0.0, 90.0), (np.pi / 2, 0.0), (np.pi, -90.0), (-np.pi / 2, -180.0)],
)
def test_yaw_cardinal_directions(yaw_enu_rad: float, yaw_ned_deg: float) -> None:
    assert float(wrap_deg(yaw_enu_rad2ned_deg(yaw_enu_rad) - yaw_ned_deg)) == pytest.approx(0.0)


def test_yaw_round_trip_vectorised() -> None:
    rng = np.random.default_rng(0)
    yaw_enu_rad = rng.uniform(-np.pi, np.pi, size=200)
    back_rad = yaw_ned_deg2enu_rad(yaw_enu_rad2ned_deg(yaw_enu_rad))
    np.testing.assert_allclose(np.angle(np.exp(1j * (back_rad - yaw_enu_rad))), 0.0, atol=1e-12)
    yaw_ned_deg = rng.uniform(-180.0, 180.0, size=200)
    np.testing.assert_allclose(
        wrap_deg(yaw_enu_rad2ned_deg(yaw_ned_deg2enu_rad(yaw_ned_deg)) - yaw_ned_deg),
        0.0,
        atol=1e-9,
    )


def test_bad_shape_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"shape \(3,\) or \(N, 3\), got shape \(2,\)"):
        enu2ned([1.0, 2.0])
    with pytest.raises(ValueError, match=r"got shape \(4, 2\)"):
        ned2enu(np.zeros((4, 2)))


def test_px4_attitude_becomes_flu_roll_and_pitch():
    from outcrop.flight.ned import roll_pitch_frd_deg2flu_rad

    roll, pitch = roll_pitch_frd_deg2flu_rad(10.0, 20.0)  # right wing down, nose up (FRD)
    assert roll == pytest.approx(np.radians(10.0))  # right wing down stays positive
    assert pitch == pytest.approx(-np.radians(20.0))  # nose up is negative about FLU's y (left)
