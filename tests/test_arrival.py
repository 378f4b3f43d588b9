"""Arrival at the last waypoint (``outcrop.flight.arrival``)."""

from __future__ import annotations

from outcrop.flight.arrival import Arrival


def ticks(arrival: Arrival, distances: list[float], speed: float, dt: float = 0.05) -> int | None:
    """The first tick at which the vehicle has arrived, or None."""
    for i, d in enumerate(distances):
        if arrival.update(i * dt, d, speed):
            return i
    return None


def test_stopped_near_the_goal_has_arrived_at_once() -> None:
    assert ticks(Arrival(0.5, 0.1, 3.0), [0.2], 0.05) == 0
    assert ticks(Arrival(0.5, 0.1, 3.0), [0.3], 0.05) is None  # not near enough to stop


def test_moving_near_the_goal_arrives_after_the_settle_time() -> None:
    # PX4's drift keeps it moving at 0.3 m/s within 0.25 m: 3 s later, at tick 60
    assert ticks(Arrival(0.5, 0.1, 3.0), [0.2] * 100, 0.3) == 60


def test_within_the_tolerance_only_arrives_after_twice_the_settle_time() -> None:
    assert ticks(Arrival(0.5, 0.1, 3.0), [0.4] * 200, 0.0) == 120


def test_leaving_restarts_the_timers_and_so_does_a_reset() -> None:
    near_then_out = [0.2] * 50 + [0.6] + [0.2] * 100  # out at tick 50: 60 more from 51
    assert ticks(Arrival(0.5, 0.1, 3.0), near_then_out, 0.3) == 111
    arrival = Arrival(0.5, 0.1, 3.0)
    assert ticks(arrival, [0.4] * 100, 0.0) is None
    arrival.reset()
    assert not arrival.update(5.0, 0.4, 0.0)  # the timer restarted at 5 s
    assert arrival.update(11.0, 0.4, 0.0)
