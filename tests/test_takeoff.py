"""When a take-off is done: on PX4's terms (in the air, its take-off mode finished), within
a tolerance of the height asked for; and how long it may take."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from outcrop.flight.takeoff import take_off
from outcrop.flight.vehicle import TakeoffWatch, VehicleTelemetry, takeoff_timeout_s


def state(landed: str, mode: str, height_m: float, climb_m_s: float = 0.0) -> VehicleTelemetry:
    zero, up = np.zeros(3), np.array([0.0, 0.0, climb_m_s])
    return VehicleTelemetry(zero, up, 0.0, 0.0, 0.0, mode, True, landed != "ON_GROUND",
                            landed, 1.0, height_m)  # fmt: skip


def test_a_take_off_is_done_when_px4_has_finished_it_within_the_tolerance() -> None:
    watch = TakeoffWatch(2.5)
    assert not watch.done(0.0, state("ON_GROUND", "HOLD", 0.0))  # before it lifts off
    # in the air before the mode telemetry shows TAKEOFF (it lags): not done, no failure
    for t in np.arange(0.5, 4.0, 0.5):
        assert not watch.done(t, state("IN_AIR", "HOLD", 0.1 + 0.02 * t, 0.5))
    assert not watch.done(4.0, state("TAKING_OFF", "TAKEOFF", 1.2, 1.5))
    assert not watch.done(5.0, state("IN_AIR", "TAKEOFF", 2.5))  # PX4 still taking off
    assert watch.done(6.0, state("IN_AIR", "HOLD", 2.1))  # settled 0.4 m short: done
    assert not watch.off_height


def test_a_take_off_px4_ended_off_the_height_is_done_once_the_vehicle_is_still() -> None:
    watch = TakeoffWatch(2.0, tolerance_m=0.3)
    assert not watch.done(0.0, state("IN_AIR", "TAKEOFF", 1.0, 1.5))
    assert not watch.done(0.5, state("IN_AIR", "HOLD", 2.9, 0.5))  # still climbing
    assert not watch.done(1.0, state("IN_AIR", "HOLD", 2.97))
    assert not watch.done(2.9, state("IN_AIR", "HOLD", 2.97))  # it may still settle
    assert watch.done(3.1, state("IN_AIR", "HOLD", 2.97)) and watch.off_height


def test_the_take_off_timeout_grows_with_the_climb() -> None:
    assert takeoff_timeout_s(2.5) == pytest.approx(15.0)
    assert takeoff_timeout_s(15.0) > takeoff_timeout_s(7.0) > 20.0


class EndedOff:
    """A vehicle whose take-off PX4 ends at ``height_m`` (off the height asked for, or not:
    ``off``)."""

    def __init__(self, height_m: float, off: bool) -> None:
        self.height_m, self.off = height_m, off

    async def arm(self) -> None:
        pass

    async def takeoff(self, altitude_m: float, timeout_s: float) -> bool:
        return self.off

    async def telemetry(self) -> VehicleTelemetry:
        return state("IN_AIR", "HOLD", self.height_m)


def test_take_off_says_when_px4_ended_it_off_the_height_as_the_vehicle_reports() -> None:
    line = asyncio.run(take_off(EndedOff(3.4, True), 2.5, None, 30.0))  # type: ignore[arg-type]
    assert line is not None and "3.4 m above home" in line and "2.5 m asked" in line
    assert asyncio.run(take_off(EndedOff(2.6, False), 2.5, None, 30.0)) is None  # type: ignore[arg-type]
