"""The safety supervisor's verdicts, one check at a time."""

from __future__ import annotations

import numpy as np
import pytest

from outcrop.flight.supervisor import Supervisor, SupervisorConfig, Verdict

LO, HI = np.array([-5.0, -5.0, 0.0]), np.array([5.0, 5.0, 5.0])
HERE = np.array([0.0, 0.0, 2.0])
STILL = np.zeros(3)


def check(
    sup: Supervisor,
    now: float,
    position=HERE,
    velocity=STILL,
    battery=0.9,
    last_frame=None,
    fuse_s=0.01,
    path_ok=True,
) -> Verdict:
    frame = now if last_frame is None else last_frame
    return sup.check(now, position, velocity, battery, frame, fuse_s, path_ok, "GOAL_IN_COLLISION")


def test_healthy_is_ok_with_no_events() -> None:
    sup = Supervisor(LO, HI)
    assert check(sup, 0.0) == Verdict.OK and check(sup, 0.05) == Verdict.OK
    assert sup.events == []


def test_stale_depth_brakes_to_the_stopping_point_then_resumes() -> None:
    sup = Supervisor(LO, HI, SupervisorConfig(depth_stale_s=0.5, brake_decel_m_s2=2.0))
    assert check(sup, 1.0, last_frame=0.55) == Verdict.OK  # 0.45 s: still fresh
    v = np.array([2.0, 0.0, 0.0])
    assert check(sup, 1.1, velocity=v, last_frame=0.55) == Verdict.BRAKE
    # 2 m/s braking at 2 m/s^2 stops 1 m further on, held while the brake lasts
    np.testing.assert_allclose(sup.stop_point_W, HERE + [1.0, 0.0, 0.0])
    assert check(sup, 1.2, position=HERE + 0.3, velocity=v / 2, last_frame=0.55) == Verdict.BRAKE
    np.testing.assert_allclose(sup.stop_point_W, HERE + [1.0, 0.0, 0.0])
    assert check(sup, 1.3) == Verdict.OK
    assert [e.kind for e in sup.events] == ["BRAKE", "RESUME"]
    assert sup.events[0].cause == "depth stale for 0.55 s"
    assert sup.events[0].time_s == pytest.approx(1.1)


def test_no_safe_path_brakes_and_a_long_brake_lands() -> None:
    sup = Supervisor(LO, HI, SupervisorConfig(give_up_s=2.0))
    assert check(sup, 0.0, path_ok=False) == Verdict.BRAKE
    assert "no safe path: GOAL_IN_COLLISION" in sup.events[0].cause
    assert check(sup, 1.9, path_ok=False) == Verdict.BRAKE
    assert check(sup, 2.1, path_ok=False) == Verdict.LAND
    assert sup.events[-1].kind == "LAND" and "braked for 2 s" in sup.events[-1].cause


def test_map_lag_brakes() -> None:
    sup = Supervisor(LO, HI)
    assert check(sup, 0.0, fuse_s=0.8) == Verdict.BRAKE
    assert "map lagging" in sup.events[0].cause


def test_geofence_lands_and_low_battery_returns_home() -> None:
    sup = Supervisor(LO, HI)
    assert check(sup, 0.0, position=np.array([5.5, 0.0, 2.0])) == Verdict.LAND
    assert "geofence" in sup.events[0].cause
    sup = Supervisor(LO, HI)
    assert check(sup, 0.0, battery=0.19) == Verdict.RTL
    assert sup.events[0].cause == "battery 19% below 20%"
    # an unknown battery level is not low
    assert check(Supervisor(LO, HI), 0.0, battery=float("nan")) == Verdict.OK


def test_closer_to_mapped_rock_than_the_floor_is_an_event_once_each_way() -> None:
    sup = Supervisor(LO, HI, SupervisorConfig(clear_margin_m=0.05), floor_m=0.2)
    clearances = [0.5, 0.25, 0.15, 0.1, 0.19, 0.22, 0.26, 0.3, 0.1]
    for i, clearance in enumerate(clearances):
        args = (i * 0.05, HERE, STILL, 0.9, i * 0.05, 0.01, True, "")
        assert sup.check(*args, clearance) == Verdict.OK  # no verdict changes
    kinds = [(e.kind, round(e.time_s, 3)) for e in sup.events]
    assert kinds == [("TOO_CLOSE", 0.1), ("CLEAR", 0.3), ("TOO_CLOSE", 0.4)]
    assert sup.events[0].cause == (
        "0.15 m from mapped rock, below the 0.2 m clearance floor: pushing away"
    )


def test_no_floor_or_no_map_no_clearance_events() -> None:
    for floor, clearance in ((float("nan"), 0.0), (0.2, float("nan"))):
        sup = Supervisor(LO, HI, floor_m=floor)
        sup.check(0.0, HERE, STILL, 0.9, 0.0, 0.01, True, "", clearance)
        assert sup.events == []
