"""Where to land at the end of a flight, and the level move there.

A goal at a photo stand-off lies closer to rock than the wanted clearance; landing straight
down from it descends the whole face at that distance, drifting with the wind.  A flight
that ends without reaching its goal (TIMEOUT, UNREACHABLE) may end moving, beside rock.
So the vehicle first stops and moves level, away from the mapped surface, to the nearest
spot whose column down to the ground keeps the wanted clearance from every mapped box,
and room for PX4's drift as it lands (:func:`landing_spot`), then lands
(:func:`fly_level_to`).  Where its own column has room all the way down, it stops and
lands where it is.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.vehicle import Clock, LinkError, Vehicle
from outcrop.planning.box_geometry import BoxGeometry

__all__ = ["LAND_DRIFT_M", "SPEED_M_S", "end_flight", "fly_level_to", "landing_spot"]

_COLUMN_STEP_M = 0.1  # spacing of the column's samples
_SEARCH_M, _SEARCH_STEP_M = 3.0, 0.1  # how far, in what steps, a landing spot is sought
_DIRECTIONS = 32  # horizontal directions tried at each distance
_ARRIVED_M, _STOPPED_M_S = 0.15, 0.2  # the move ends this close to the spot, this slow
LAND_DRIFT_M = 0.3
"""How far PX4 wanders off the column while it lands in its own mode [m]: its estimate
drifts by tenths of a metre per second (``outcrop.flight.sim.dynamics``) and its position
loop alone holds it off by about that much; a landing column keeps this much more."""
SPEED_M_S = 0.5
"""Speed of the level move to the landing spot [m/s] (close to rock: slow)."""


def landing_spot(
    geometry: BoxGeometry,
    position_W: NDArray[np.float64],
    need_m: float,
    keep_m: float,
    bounds_min_W: NDArray[np.float64],
    bounds_max_W: NDArray[np.float64],
) -> NDArray[np.float64] | None:
    """The nearest point level with ``position_W`` whose column down to the ground keeps
    ``need_m`` (centre to surface: radius + wanted clearance) from the boxes (down to
    ``need_m`` above the bounds' floor: the ground's own voxels do not count), reached by a
    straight level move that keeps ``keep_m`` (radius + floor) and inside the bounds by
    ``need_m``; None when the vehicle's own column keeps it (land here) or no such point lies
    within ``_SEARCH_M``.  Of the directions at the nearest distance, the roomiest."""
    floor_z = float(bounds_min_W[2]) + need_m  # the ground itself (mapped or not) is no rock
    if _column_clearance(geometry, position_W[None, :], floor_z)[0] >= need_m:
        return None
    angles = np.linspace(0.0, 2.0 * math.pi, _DIRECTIONS, endpoint=False)
    ring = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(_DIRECTIONS)])
    lo, hi = bounds_min_W[:2] + need_m, bounds_max_W[:2] - need_m
    for r in np.arange(_SEARCH_STEP_M, _SEARCH_M + 1e-9, _SEARCH_STEP_M):
        spots = position_W + r * ring
        inside = np.all((spots[:, :2] >= lo) & (spots[:, :2] <= hi), axis=1)
        room = np.where(inside, _column_clearance(geometry, spots, floor_z), -math.inf)
        for i in np.argsort(-room):
            if room[i] < need_m:
                break
            if np.all(geometry.segments_clear(np.vstack([position_W, spots[i]]), keep_m)):
                return np.asarray(spots[i], dtype=np.float64)
    return None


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


async def fly_level_to(
    vehicle: Vehicle,
    clock: Clock,
    spot_W: NDArray[np.float64],
    rate_hz: float,
    say: Callable[[str], None] | None,
    speed_m_s: float = SPEED_M_S,
    tick: Callable[[float], None] | None = None,
) -> None:
    """Stream set points (``rate_hz``) along the straight line from where the vehicle is to
    ``spot_W`` at ``speed_m_s`` until it is there and stopped (or the move's time + 5 s has
    passed); with ``spot_W`` where the vehicle is, this brakes it to a stop.  ``tick`` is
    called with the time before each set point (the link's watchdog is fed there)."""
    state = await vehicle.telemetry()
    start, yaw = np.asarray(state.position_W, dtype=np.float64), state.yaw_enu_rad
    gap = float(np.linalg.norm(spot_W - start))
    unit = (spot_W - start) / max(gap, 1e-9)
    if gap >= 0.05 and say is not None:
        say(f"moving {gap:.1f} m clear of the rock to land")
    t0 = clock.now()
    while (now := clock.now()) - t0 < gap / speed_m_s + 5.0:
        if tick is not None:
            tick(now)
        s = min(speed_m_s * (now - t0), gap)
        await vehicle.set_position_velocity(
            start + s * unit, unit * (speed_m_s if s < gap else 0.0), yaw
        )
        state = await vehicle.telemetry()
        there = float(np.linalg.norm(np.asarray(state.position_W) - spot_W)) < _ARRIVED_M
        if s >= gap and there and float(np.linalg.norm(state.velocity_W)) < _STOPPED_M_S:
            return
        await clock.sleep_until(now + 1.0 / rate_hz)


async def end_flight(
    vehicle: Vehicle,
    clock: Clock,
    how: str,
    spot_W: NDArray[np.float64] | None,
    rate_hz: float,
    say: Callable[[str], None],
    land_timeout_s: float,
    tick: Callable[[float], None] | None = None,
) -> None:
    """End a flight in the air: first move level to ``spot_W`` and stop there (where the
    vehicle is: a brake; None: at once), then ``how``: ``"land"`` (waiting for PX4's landed
    state), ``"rtl"`` (PX4's return to launch) or ``"hold"`` (PX4 holds).  A link failure
    is said, not raised: the flight is over either way."""
    if spot_W is not None:
        moving_say = say if how == "land" else None  # a brake before RTL or hold: quietly
        await fly_level_to(vehicle, clock, spot_W, rate_hz, moving_say, tick=tick)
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
