"""Where to land after a goal close to rock (``outcrop.flight.landing``)."""

from __future__ import annotations

import asyncio

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.landing import HANDOVER_M, LandingRoute, end_flight, landing_route
from outcrop.flight.position_assist import PositionAssist
from outcrop.flight.vehicle import VehicleTelemetry
from outcrop.planning.box_geometry import BoxGeometry

LO, HI = np.array([0.0, 0.0, 0.0]), np.array([10.0, 10.0, 6.0])
NEED, KEEP = 0.85, 0.55  # radius + wanted clearance, radius + floor
FACE = BoxGeometry(np.array([[6.0, 0.0, 0.0]]), np.array([[7.0, 10.0, 6.0]]), 2.0)
NO_TRACK = np.zeros((0, 3))


def everywhere(points_W: NDArray[np.float64]) -> NDArray[np.bool_]:
    return np.ones(len(points_W), dtype=bool)


def west_of(x_m: float):  # looked at: the half of the world west of x
    return lambda points_W: points_W[:, 0] < x_m


def route(geometry, here, looked=everywhere, track=NO_TRACK):
    return landing_route(geometry, np.asarray(here, float), NEED, KEEP, LO, HI, looked, track)


def test_a_goal_with_room_all_the_way_down_is_landed_from() -> None:
    r = route(FACE, [4.0, 5.0, 3.0])
    assert np.array_equal(r.waypoints_W, [[4.0, 5.0, 3.0]]) and r.note == ""


def test_a_goal_close_to_a_face_moves_straight_out_to_the_wanted_clearance() -> None:
    r = route(FACE, [5.4, 5.0, 3.0])
    (spot,) = r.waypoints_W
    assert spot[2] == 3.0  # level
    assert 6.0 - NEED - 0.1 <= spot[0] <= 6.0 - NEED + 1e-9  # the nearest spot far enough
    assert abs(spot[1] - 5.0) < 0.5
    assert r.note.startswith("moving ") and "clear of the rock" in r.note


def test_a_ledge_below_the_goal_counts_and_the_ground_does_not() -> None:
    ledge = BoxGeometry(np.array([[3.0, 0.0, 0.0]]), np.array([[5.0, 10.0, 1.5]]), 2.0)
    (spot,) = route(ledge, [5.3, 5.0, 3.0]).waypoints_W
    assert spot[0] >= 5.0 + NEED - 1e-9  # off the ledge's edge
    ground = BoxGeometry(np.array([[0.0, 0.0, 0.0]]), np.array([[10.0, 10.0, 0.2]]), 2.0)
    assert np.array_equal(route(ground, [5.0, 5.0, 3.0]).waypoints_W, [[5.0, 5.0, 3.0]])


def test_a_column_the_sensor_never_saw_is_not_landed_down() -> None:
    """Clear in the map but not looked at (east of x = 2 m, farther than the level search
    goes): back along the track to the latest point whose column (and rim) the sensor
    saw, then down there."""
    track = np.column_stack([np.linspace(0.5, 5.5, 51), np.full(51, 5.0), np.full(51, 3.0)])
    r = route(FACE, [5.5, 5.0, 3.0], west_of(2.0), track)
    end = r.waypoints_W[-1]
    assert 2.0 - KEEP - 0.6 <= end[0] < 2.0 - KEEP  # the nearest looked-at column, ±a step
    assert np.all(np.diff(r.waypoints_W[:, 0]) < 0)  # straight back along the track
    assert "back along its track" in r.note and "saw the ground" in r.note


def test_with_no_column_seen_it_goes_back_to_where_it_took_off() -> None:
    track = np.column_stack([np.linspace(1.0, 5.0, 41), np.full(41, 5.0), np.full(41, 3.0)])
    r = route(FACE, [5.0, 5.0, 3.0], west_of(-1.0), track)
    assert np.allclose(r.waypoints_W[-1], track[0])
    assert "where it took off" in r.note


def test_farther_back_than_that_it_lands_down_a_column_clear_in_the_map_and_says_so() -> None:
    """A 12 m track, nothing seen: flying it all again would repeat its near misses."""
    track = np.column_stack([np.linspace(-6.6, 5.4, 121), np.full(121, 5.0), np.full(121, 3.0)])
    r = route(FACE, [5.4, 5.0, 3.0], west_of(-10.0), track)
    (spot,) = r.waypoints_W
    assert 6.0 - NEED - 0.1 <= spot[0] <= 6.0 - NEED + 1e-9  # the nearest spot clear in the map
    assert "has not seen" in r.note


def test_a_loop_in_the_track_is_not_flown_again() -> None:
    """Out east, a 4 m loop round a box and back, then on east: the way back skips it."""
    out = np.column_stack([np.linspace(1.0, 3.0, 21), np.full(21, 5.0), np.full(21, 3.0)])
    a = np.linspace(0.0, 2.0 * np.pi, 60)
    loop = np.column_stack([3.0 + 0.7 * np.sin(a), 5.7 - 0.7 * np.cos(a), np.full(60, 3.0)])
    on = np.column_stack([np.linspace(3.0, 5.0, 21), np.full(21, 5.0), np.full(21, 3.0)])
    r = route(FACE, [5.0, 5.0, 3.0], west_of(2.0), np.vstack([out, loop, on]))
    assert np.all(r.waypoints_W[:, 1] < 5.0 + 0.5)  # never up the loop
    assert 2.0 - KEEP - 0.6 <= r.waypoints_W[-1, 0] < 2.0 - KEEP


def test_no_room_within_reach_and_no_track_lands_where_it_is() -> None:
    lo = np.array([[4.0, 0.0, 0.0], [5.3, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 5.3, 0.0]])
    hi = np.array([[4.7, 10.0, 6.0], [6.0, 10.0, 6.0], [6.0, 4.7, 6.0], [6.0, 10.0, 6.0]])
    boxed = BoxGeometry(lo, hi, 2.0)  # a 0.6 m shaft around the vehicle
    assert np.array_equal(route(boxed, [5.0, 5.0, 3.0]).waypoints_W, [[5.0, 5.0, 3.0]])


class _Clock:
    """Mission time that jumps ahead when slept on."""

    simulated = True

    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    async def sleep_until(self, t: float) -> None:
        self.t = max(self.t, t)


class _Vehicle:
    """Goes where it is told at once; records its set points and where it was told to land."""

    def __init__(self, at: np.ndarray) -> None:
        self.at = at.copy()
        self.set_points: list[np.ndarray] = []
        self.landed_from: np.ndarray | None = None

    async def telemetry(self) -> VehicleTelemetry:
        return VehicleTelemetry(
            self.at.copy(), np.zeros(3), 0.0, 0.0, 0.0, "OFFBOARD", True, True, "IN_AIR",
            1.0, float(self.at[2]),
        )  # fmt: skip

    async def set_position_velocity(self, p: np.ndarray, v: np.ndarray, yaw: float) -> None:
        self.at = np.asarray(p, dtype=float).copy()
        self.set_points.append(self.at)

    async def land(self, timeout_s: float) -> None:
        self.landed_from = self.at.copy()


async def land(vehicle: _Vehicle, route: LandingRoute, assist: PositionAssist) -> None:
    await end_flight(
        vehicle, _Clock(), "land", route, 20.0, lambda _: None, 60.0, assist,  # type: ignore[arg-type]
        ground_z=0.0,
    )  # fmt: skip


def test_the_descent_down_the_column_is_flown_before_px4_lands_the_last_of_it() -> None:
    spot = np.array([2.0, 1.0, 3.0])
    vehicle = _Vehicle(spot)
    assist = PositionAssist(1.5, 0.5, 1.0, 0.8)
    asyncio.run(land(vehicle, LandingRoute(np.array([spot])), assist))
    assert vehicle.landed_from is not None
    assert np.allclose(vehicle.landed_from, [2.0, 1.0, HANDOVER_M], atol=0.15)
    heights = np.array(vehicle.set_points)[:, 2]
    assert np.all(np.diff(heights) <= 1e-9)  # straight down, never back up
    assert np.allclose(np.array(vehicle.set_points)[:, :2], spot[:2])  # on the column
    low = _Vehicle(np.array([2.0, 1.0, 0.4]))  # already below the hand-over: PX4 at once
    asyncio.run(land(low, LandingRoute(np.array([low.at])), assist))
    assert low.landed_from is not None and np.allclose(low.landed_from, [2.0, 1.0, 0.4])
