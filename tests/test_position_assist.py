"""The navigator's position assist and the estimate's drift (``outcrop.flight.position_assist``)."""

from __future__ import annotations

import numpy as np
import pytest

from outcrop.flight.flight_config import FlightConfig
from outcrop.flight.position_assist import DriftObserver, PositionAssist, assisted_velocity
from outcrop.flight.sim.dynamics import DynamicsConfig, PointMassQuad, Setpoint

DT = 0.05  # the control tick [s]


def test_a_steady_drift_is_found_and_a_jump_or_gap_is_not_taken_for_one() -> None:
    obs = DriftObserver(tau_s=1.0, limit_m_s=0.8)
    drift, v = np.array([0.3, -0.2, 0.05]), np.array([1.0, 0.5, 0.0])
    p = np.zeros(3)
    for k in range(200):  # 10 s: ten time constants
        obs.update(k * DT, p, v)
        p = p + (v + drift) * DT
    assert np.allclose(obs.drift_W, drift, atol=1e-3)
    obs.update(200 * DT, p + np.array([1.0, 0.0, 0.0]), v)  # a reset of the estimate: 20 m/s
    assert np.allclose(obs.drift_W, drift, atol=1e-3)
    obs.update(300 * DT, p, v)  # 5 s without telemetry: afresh
    assert np.array_equal(obs.drift_W, np.zeros(3))


def test_the_drift_fed_forward_is_limited() -> None:
    obs = DriftObserver(tau_s=0.5, limit_m_s=0.4)
    p = np.zeros(3)
    for k in range(100):
        obs.update(k * DT, p, np.zeros(3))
        p = p + np.array([2.0, 0.0, 0.0]) * DT  # moving at 2 m/s while saying 0
    assert np.linalg.norm(obs.drift_W) == pytest.approx(0.4)


def test_without_a_drift_time_constant_the_assist_is_the_position_gain_alone() -> None:
    assist = PositionAssist(1.5, 0.5, drift_tau_s=0.0, drift_limit_m_s=0.8)
    target, here = np.array([1.0, 0.2, 2.0]), np.array([1.0, 0.0, 2.0])
    moving = np.array([1.0, 0.0, 0.0])
    out = assist.velocity(0.0, target, moving, here, moving)
    assert np.allclose(out, assisted_velocity(target, moving, here, 1.5, 0.5))
    assert np.allclose(out, [1.0, 0.3, 0.0])  # the error across the motion, times the gain


def hold_rms_m(drift_tau_s: float, seed: int) -> float:
    """The RMS horizontal distance from a held set point over 30 s of PX4-like control
    with PX4 SITL's drifting estimate (seeded), after 2 s to settle."""
    start = np.array([0.0, 0.0, 2.0])
    quad = PointMassQuad(DynamicsConfig(seed=seed, gust_std_m_s2=0.0), position_W=start)
    assist = PositionAssist(1.5, 0.5, drift_tau_s, 0.8)
    errors = []
    for k in range(600):
        ff = assist.velocity(k * DT, start, np.zeros(3), quad.position_W, quad.velocity_W)
        for _ in range(5):  # the simulator steps at 100 Hz
            quad.step(DT / 5, Setpoint(start, ff, 0.0), motors_on=True)
        if k * DT >= 2.0:
            errors.append(float(np.linalg.norm(quad.position_W[:2] - start[:2])))
    return float(np.sqrt(np.mean(np.square(errors))))


def test_feeding_the_drift_forward_holds_a_set_point_closer() -> None:
    for seed in (3, 4):
        assert hold_rms_m(0.5, seed) < 0.8 * hold_rms_m(0.0, seed)


def test_flight_config_refuses_a_negative_or_nan_assist() -> None:
    with pytest.raises(ValueError, match="drift_tau_s must be finite and >= 0"):
        FlightConfig(drift_tau_s=-1.0)
    with pytest.raises(ValueError, match="assist_limit_m_s must be finite and >= 0"):
        FlightConfig(assist_limit_m_s=float("nan"))
