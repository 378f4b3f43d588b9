"""Before the cruise: whether a mission may start, and the take-off on PX4's terms.

:func:`refusal` says why a mission cannot start (a waypoint outside the bounds, or, in a
known world, closer to rock than the clearance floor); :func:`take_off` arms and takes off
to the first waypoint's height, done when PX4 says so
(:class:`~outcrop.flight.vehicle.TakeoffWatch`), and lands again when the take-off fails
with the vehicle possibly in the air.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.vehicle import (
    ClearanceProbe,
    LinkError,
    Vehicle,
    takeoff_timeout_s,
)

__all__ = ["LOST", "refusal", "take_off"]

LOST = ("NO_AUTOPILOT", "LINK_LOST")
"""The link's reasons (``LinkError.result``) that make a flight LINK_LOST."""


def refusal(
    legs_W: NDArray[np.float64],
    bounds_min_W: NDArray[np.float64],
    bounds_max_W: NDArray[np.float64],
    radius_m: float,
    need_m: float,
    clearance_probe: ClearanceProbe | None,
) -> str | None:
    """Why the mission cannot start: a waypoint outside the bounds, or (with the world's
    ``clearance_probe``) closer to an obstacle than ``need_m`` beyond the radius."""
    lo, hi = bounds_min_W, bounds_max_W
    for i, p in enumerate(legs_W):
        if np.any(p < lo) or np.any(p > hi):
            return f"waypoint {i} {p.tolist()} is outside the bounds {lo.tolist()}..{hi.tolist()}"
        d = math.inf if clearance_probe is None else clearance_probe(p)
        if d < need_m:
            where = (
                "inside an obstacle"
                if d < -radius_m
                else f"{d + radius_m:.2f} m from an obstacle surface"
            )
            return (
                f"waypoint {i} {p.tolist()} is {where}; the vehicle needs radius "
                f"{radius_m:g} m + clearance {need_m:g} m"
            )
    return None


async def take_off(
    vehicle: Vehicle, altitude_m: float, timeout_s: float | None, land_timeout_s: float
) -> str | None:
    """Arm and take off to ``altitude_m`` above home within ``timeout_s`` (None: from the
    climb, :func:`~outcrop.flight.vehicle.takeoff_timeout_s`); a line to say when PX4 ended
    the take-off off that height.  A failed take-off lands (the vehicle may be in the air)
    unless the link is lost, and raises its LinkError."""
    await vehicle.arm()
    timeout = takeoff_timeout_s(altitude_m) if timeout_s is None else timeout_s
    try:
        off_height = await vehicle.takeoff(altitude_m, timeout)
    except LinkError as exc:
        if exc.result not in LOST:
            with contextlib.suppress(LinkError):
                await vehicle.land(land_timeout_s)
        raise
    if not off_height:
        return None
    height = (await vehicle.telemetry()).relative_altitude_m
    return (
        f"PX4 ended its take-off at {height:.1f} m above home ({altitude_m:.1f} m asked "
        "for): flying on from there"
    )
