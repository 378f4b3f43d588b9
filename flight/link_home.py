"""PX4's home as MAVSDK's telemetry reports it (HOME_POSITION): where it lies in PX4's local
frame (world ENU) and on the globe, read by :class:`outcrop.flight.link.VehicleLink`.

Home is where PX4 armed, or booted; not where the vehicle stands.
"""

from __future__ import annotations

import math
from collections.abc import Awaitable, Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.ned import ned2enu
from outcrop.flight.vehicle import GeodeticPoint

__all__ = ["read_home_W", "read_home_geodetic"]

WaitUntil = Callable[[Callable[[], Awaitable[bool]], float, str], Awaitable[None]]
"""The link's wait (``MavsdkSession._wait_until``): poll a check until True, or LinkError
``"TIMEOUT"`` after the time given [s], naming what was waited for."""
_LOCAL = ("local_north_m", "local_east_m", "local_down_m")
_GLOBAL = ("latitude_deg", "longitude_deg", "absolute_altitude_m")


async def read_home_W(
    telemetry: Any, wait_until: WaitUntil, timeout_s: float
) -> NDArray[np.float64]:
    """Home in PX4's local frame, world ENU [m], read-only, from MAVSDK's
    ``Telemetry.home()`` (``telemetry``), waited for with ``wait_until``; LinkError
    ``"TIMEOUT"`` when none came within ``timeout_s`` [s]."""
    position = np.array(ned2enu(await _read(telemetry, wait_until, timeout_s, _LOCAL)))
    position.flags.writeable = False
    return position


async def read_home_geodetic(
    telemetry: Any, wait_until: WaitUntil, timeout_s: float
) -> GeodeticPoint:
    """Home's latitude, longitude [deg] and altitude above mean sea level [m], from MAVSDK's
    ``Telemetry.home()``, as :func:`read_home_W`."""
    return GeodeticPoint(*await _read(telemetry, wait_until, timeout_s, _GLOBAL))


async def _read(
    telemetry: Any, wait_until: WaitUntil, timeout_s: float, fields: tuple[str, ...]
) -> tuple[float, ...]:
    """The first HOME_POSITION whose ``fields`` are all known (finite)."""
    found: list[tuple[float, ...]] = []

    async def known() -> bool:
        home = await telemetry.home()
        values = tuple(float(getattr(home, name)) for name in fields)
        if all(math.isfinite(v) for v in values):
            found.append(values)
        return bool(found)

    await wait_until(known, timeout_s, "PX4's home position")
    return found[0]
