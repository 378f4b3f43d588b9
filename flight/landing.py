"""Where to land at the end of a flight, and the move there.

A goal at a photo stand-off lies closer to rock than the wanted clearance; landing straight
down from it descends the whole face at that distance, drifting with the wind.  A flight
that ends without reaching its goal (TIMEOUT, UNREACHABLE) may end moving, beside rock.
And the map takes unknown space for free: a forward-looking sensor may never have had the
column below the vehicle in view, and rock there is missing from the map, not absent.

So the vehicle lands down a column that keeps the wanted clearance from every mapped box,
with room for PX4's drift as it lands, and that the sensor has looked at all the way down
(``outcrop.flight.looked_at``): its own, or the nearest such spot level with it, or the
latest such point a little way back along the track it flew, or the track's start, above
where it took off; farther back, down a column clear in the map only, and it says so
(:func:`landing_route`).  It flies there and stops (:func:`fly_route`), then lands.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.position_assist import PositionAssist
from outcrop.flight.vehicle import Clock, LinkError, Vehicle
from outcrop.planning.box_geometry import BoxGeometry

__all__ = [
    "HANDOVER_M", "LAND_DRIFT_M", "SPEED_M_S", "LandingRoute", "end_flight", "fly_route",
    "landing_route",
]  # fmt: skip

_COLUMN_STEP_M = 0.1  # spacing of the column's samples
_SEARCH_M, _SEARCH_STEP_M = 3.0, 0.1  # how far, in what steps, a landing spot is sought
_DIRECTIONS = 32  # horizontal directions tried at each distance
_RIM = 6  # points round a descent's rim, each height
_TRACK_STEP_M = 0.5  # spacing of the flown track's points flown back along
_TRACK_BACK_M = 10.0  # how far back along it a landing column is sought
_ARRIVED_M, _STOPPED_M_S = 0.15, 0.2  # the move ends this close to the spot, this slow
LAND_DRIFT_M = 0.3
"""How far PX4 wanders off the column while it lands in its own mode [m]: its estimate
drifts by tenths of a metre per second (``outcrop.flight.sim.dynamics``) and its position
loop alone holds it off by about that much; a landing column keeps this much more."""
SPEED_M_S = 0.5
"""Speed of the move to the landing spot [m/s] (close to rock: slow)."""
HANDOVER_M = 0.5
"""Height above the ground down to which the companion flies the descent itself, holding
the column against the estimate's drift; PX4's landing mode takes the rest [m]."""


@dataclass(frozen=True)
class LandingRoute:
    """Where a flight goes before it lands (``landing_route``).

    Attributes
    ----------
    waypoints_W : (K, 3) float64, metres, world ENU
        Flown through in order from where the vehicle is, at ``SPEED_M_S``; it lands at
        the last.
    note : str
        What the move is, in words ("" for a stop where the vehicle is).
    """

    waypoints_W: NDArray[np.float64]
    note: str = ""

    @classmethod
    def stop(cls, position_W: NDArray[np.float64], note: str = "") -> LandingRoute:
        """A stop where the vehicle is, ``position_W`` (3,) [m, world ENU] (a brake)."""
        return cls(np.asarray(position_W, dtype=np.float64).reshape(1, 3), note)


def landing_route(
    geometry: BoxGeometry,
    position_W: NDArray[np.float64],
    need_m: float,
    keep_m: float,
    bounds_min_W: NDArray[np.float64],
    bounds_max_W: NDArray[np.float64],
    is_looked_at: Callable[[NDArray[np.float64]], NDArray[np.bool_]],
    track_W: NDArray[np.float64],
) -> LandingRoute:
    """Where to land from ``position_W``: down a column that keeps ``need_m`` (centre to
    surface: radius + wanted clearance + drift) from the mapped boxes (down to ``need_m``
    above the bounds' floor: the ground's own voxels do not count) and that the sensor has
    looked at (``is_looked_at``: (N, 3) points → (N,) bool) within ``keep_m`` (radius +
    floor) all the way down to the ground.

    In order: the vehicle's own column (a stop where it is); the nearest level spot within
    ``_SEARCH_M``, the roomiest of the directions at that distance, reached by a straight
    level move that keeps ``keep_m`` inside the bounds by ``need_m``; else back along the
    flown track (``track_W``: (T, 3), oldest first, metres, world ENU; loops cut out), up to
    ``_TRACK_BACK_M``, to the latest of its points with such a column, or to its start,
    above where the vehicle took off, when that is as near.  Farther back, flying the track
    again would repeat its near misses: the vehicle lands down a column clear in the map
    but not seen, its own or the nearest level one, and says so."""
    here = np.asarray(position_W, dtype=np.float64)
    floor_z = float(bounds_min_W[2]) + need_m  # the ground itself (mapped or not) is no rock
    ground_z = float(bounds_min_W[2]) + _COLUMN_STEP_M

    def looked_down(tops_W: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(N,) True where the sensor looked at the whole descent below each of ``tops_W``."""
        out = np.zeros(len(tops_W), dtype=bool)
        bottoms = np.column_stack([tops_W[:, :2], np.full(len(tops_W), ground_z)])
        maybe = np.flatnonzero(is_looked_at(bottoms))  # the least seen point first: cheap
        if len(maybe):
            descents = [_descent(tops_W[i], keep_m, ground_z) for i in maybe]
            starts = np.cumsum([0] + [len(d) for d in descents[:-1]])
            out[maybe] = np.logical_and.reduceat(is_looked_at(np.vstack(descents)), starts)
        return out

    def first_ok(tops_W: NDArray[np.float64], seen: bool = True) -> int | None:
        """The first of the columns below ``tops_W`` (N, 3) that keeps ``need_m`` from the
        boxes (and, with ``seen``, was looked at all the way down)."""
        ok = np.flatnonzero(_column_clearance(geometry, tops_W, floor_z) >= need_m)
        ok = ok[looked_down(tops_W[ok])] if seen else ok
        return int(ok[0]) if len(ok) else None

    def level_spot(seen: bool) -> tuple[float, NDArray[np.float64]] | None:
        """The nearest level spot whose column does, and how far it is."""
        for r in np.arange(_SEARCH_STEP_M, _SEARCH_M + 1e-9, _SEARCH_STEP_M):
            spots = here + r * ring
            inside = np.all((spots[:, :2] >= lo) & (spots[:, :2] <= hi), axis=1)
            room = np.where(inside, _column_clearance(geometry, spots, floor_z), -math.inf)
            order = np.array([  # roomiest first, of those with room reached by a level move
                i for i in np.argsort(-room)
                if room[i] >= need_m
                and geometry.segments_clear(np.vstack([here, spots[i]]), keep_m)[0]
            ], dtype=np.int64)  # fmt: skip
            ok = order[looked_down(spots[order])] if seen else order
            if len(ok):
                return float(r), spots[ok[0]]
        return None

    angles = np.linspace(0.0, 2.0 * math.pi, _DIRECTIONS, endpoint=False)
    ring = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(_DIRECTIONS)])
    lo, hi = bounds_min_W[:2] + need_m, bounds_max_W[:2] - need_m
    if first_ok(here[None, :]) is not None:
        return LandingRoute.stop(here)
    found = level_spot(seen=True)
    if found is not None:
        r, spot = found
        return LandingRoute(spot[None, :], f"moving {r:.1f} m clear of the rock to land")
    back = _track_back(here, np.asarray(track_W, dtype=np.float64).reshape(-1, 3))
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(back, axis=0), axis=1))])
    near = back[1:][arc[1:] <= _TRACK_BACK_M]
    seen = first_ok(near) if len(near) else None
    if seen is not None or (len(near) == len(back) - 1 and len(near)):  # (or its start)
        stop = 1 + (len(near) - 1 if seen is None else seen)
        where = "where it took off" if seen is None else "where the sensor saw the ground"
        return LandingRoute(
            back[1 : stop + 1], f"flying {arc[stop]:.1f} m back along its track to land {where}",
        )  # fmt: skip
    # farther back than that, the track's own near misses would be flown again: down a
    # column clear in the map, not seen
    unseen = " (its column down is clear in the map, but the sensor has not seen it)"
    if first_ok(here[None, :], seen=False) is not None:
        return LandingRoute.stop(here, f"landing here{unseen}")
    found = level_spot(seen=False)
    if found is None:
        return LandingRoute.stop(here)
    r, spot = found
    return LandingRoute(spot[None, :], f"moving {r:.1f} m clear of the rock to land{unseen}")


def _descent(top_W: NDArray[np.float64], keep_m: float, ground_z: float) -> NDArray[np.float64]:
    """Points (N, 3) of the cylinder of radius ``keep_m`` below ``top_W`` down to
    ``ground_z``: its axis and ``_RIM`` points round its rim, every ``_COLUMN_STEP_M``."""
    z = np.arange(float(top_W[2]), ground_z - 1e-9, -_COLUMN_STEP_M)
    angles = np.linspace(0.0, 2.0 * math.pi, _RIM, endpoint=False)
    rim = np.vstack([np.zeros(2), keep_m * np.column_stack([np.cos(angles), np.sin(angles)])])
    xy = top_W[:2] + rim  # (R, 2)
    return np.column_stack([np.repeat(xy, len(z), axis=0), np.tile(z, len(xy))]).astype(np.float64)


def _track_back(here_W: NDArray[np.float64], track_W: NDArray[np.float64]) -> NDArray[np.float64]:
    """The flown track from ``here_W`` back to its start, (K, 3), one point every
    ``_TRACK_STEP_M`` of it, loops cut out: from each point on, the oldest point within
    ``_TRACK_STEP_M`` of it is next."""
    if len(track_W) == 0:
        return here_W[None, :]
    seg = np.linalg.norm(np.diff(track_W, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.searchsorted(arc, np.arange(0.0, arc[-1] + 1e-9, _TRACK_STEP_M))
    samples = track_W[np.unique(np.append(keep, len(track_W) - 1))]
    out, i = [here_W], len(samples) - 1
    while i >= 0:
        near = np.linalg.norm(samples[: i + 1] - samples[i], axis=1) <= _TRACK_STEP_M
        i = int(np.argmax(near))  # the oldest close by (itself at least): a loop skipped
        out.append(samples[i])
        i -= 1
    return np.array(out)


def _column_clearance(
    geometry: BoxGeometry, tops_W: NDArray[np.float64], floor_z: float
) -> NDArray[np.float64]:
    """The least distance to the boxes down each column from ``tops_W`` (N, 3) to
    ``floor_z`` [m]."""
    depth = np.arange(0.0, max(float(np.max(tops_W[:, 2])) - floor_z, 0.0) + 1e-9, _COLUMN_STEP_M)
    columns = tops_W[:, None, :] - depth[None, :, None] * np.array([0.0, 0.0, 1.0])
    d = geometry.signed_distance(columns.reshape(-1, 3)).reshape(len(tops_W), len(depth))
    d = np.where(columns[:, :, 2] >= floor_z, d, math.inf)  # below the ground: no matter
    return np.asarray(np.min(d, axis=1), dtype=np.float64)


async def fly_route(
    vehicle: Vehicle,
    clock: Clock,
    route: LandingRoute,
    rate_hz: float,
    say: Callable[[str], None] | None,
    assist: PositionAssist,
    tick: Callable[[float], None] | None = None,
) -> None:
    """Stream set points (``rate_hz``) along the polyline from where the vehicle is through
    ``route``'s waypoints at ``SPEED_M_S`` until it is at the last and stopped (or the move's
    time + 5 s has passed), their velocity feed-forward through ``assist``; with one
    waypoint where the vehicle is, this brakes it to a stop.  ``tick`` is called with the
    time before each set point (the link's watchdog is fed there); ``say`` hears the
    route's note."""
    state = await vehicle.telemetry()
    start, yaw = np.asarray(state.position_W, dtype=np.float64), state.yaw_enu_rad
    points = np.vstack([start, route.waypoints_W])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    length, speed, end = float(arc[-1]), SPEED_M_S, points[-1]
    if route.note and say is not None:
        say(route.note)
    t0 = clock.now()
    while (now := clock.now()) - t0 < length / speed + 5.0:
        if tick is not None:
            tick(now)
        s = min(speed * (now - t0), length)
        k = min(int(np.searchsorted(arc, s, side="right")), len(points) - 1)  # segment end
        seg = points[k] - points[k - 1]
        unit = seg / max(float(np.linalg.norm(seg)), 1e-9)
        at = points[k - 1] + (s - arc[k - 1]) * unit
        position = np.asarray(state.position_W, dtype=np.float64)
        velocity = assist.velocity(
            now, at, unit * (speed if s < length else 0.0), position,
            np.asarray(state.velocity_W, dtype=np.float64),
        )  # fmt: skip
        await vehicle.set_position_velocity(at, velocity, yaw)
        state = await vehicle.telemetry()
        there = float(np.linalg.norm(np.asarray(state.position_W) - end)) < _ARRIVED_M
        if s >= length and there and float(np.linalg.norm(state.velocity_W)) < _STOPPED_M_S:
            return
        await clock.sleep_until(now + 1.0 / rate_hz)


async def end_flight(
    vehicle: Vehicle,
    clock: Clock,
    how: str,
    route: LandingRoute | None,
    rate_hz: float,
    say: Callable[[str], None],
    land_timeout_s: float,
    assist: PositionAssist,
    tick: Callable[[float], None] | None = None,
    ground_z: float | None = None,
) -> None:
    """End a flight in the air: first fly ``route`` and stop at its end (one waypoint
    where the vehicle is: a brake; None: at once), then ``how``: ``"land"`` (waiting for
    PX4's landed state), ``"rtl"`` (PX4's return to launch) or ``"hold"`` (PX4 holds).
    Landing after a route over ``ground_z`` [m], the descent down its last waypoint's
    column to ``HANDOVER_M`` above it is flown too, as the route is: PX4's own landing mode
    lets its drifting estimate take it tenths of a metre off the column (toward rock
    beside it).  A link failure is said, not raised: the flight is over either way."""
    if route is not None:
        moving_say = say if how == "land" else None  # a brake before RTL or hold: quietly
        await fly_route(vehicle, clock, route, rate_hz, moving_say, assist, tick=tick)
        column = route.waypoints_W[-1]
        if how == "land" and ground_z is not None and column[2] > ground_z + HANDOVER_M:
            down = LandingRoute(np.array([[column[0], column[1], ground_z + HANDOVER_M]]))
            await fly_route(vehicle, clock, down, rate_hz, None, assist, tick=tick)
    try:
        if how == "rtl":
            await vehicle.return_to_launch()
        elif how == "hold":
            await vehicle.hold()
        else:
            say("landing")
            await vehicle.land(land_timeout_s)
    except LinkError as exc:
        say(f"{'landing' if how == 'land' else how}: {exc}")
