"""The vehicle as the mission runner sees it, in world ENU: what it is asked, what it reports.

:class:`Vehicle` is what the runner asks of a vehicle (the MAVSDK
:class:`outcrop.flight.link.VehicleLink` on PX4, or the simulator's
:class:`outcrop.flight.sim.lockstep.LockstepVehicle`), :class:`VehicleTelemetry` what it
reports, :class:`LinkError` how it fails; :class:`Clock` is mission time (the wall clock, or
the simulator's in lock-step) and :class:`DepthSource` the on-board depth sensor.  These
value types are shared: the simulated PX4 may import this module (and ``ned``), nothing
else of the runtime.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.perception.frame import DepthFrame

__all__ = [
    "TAKEOFF_TOLERANCE_M",
    "ClearanceProbe",
    "Clock",
    "CrashProbe",
    "DepthSource",
    "GeodeticPoint",
    "LinkError",
    "SensorEvent",
    "TakeoffWatch",
    "Vehicle",
    "VehicleTelemetry",
    "WallClock",
    "takeoff_timeout_s",
]

TAKEOFF_TOLERANCE_M = 0.5
"""A take-off is done within this of the height asked for [m]: PX4 settles where its
barometer-driven height estimate says, tenths of a metre off."""
TAKEOFF_CLIMB_M_S = 1.5  # PX4's default take-off climb rate (MPC_TKO_SPEED)
_TAKEOFF_SETTLE_S = 2.0  # finished off the height and still for this long: done there
_SETTLED_M_S = 0.2  # climbing or sinking slower than this: settled


class LinkError(RuntimeError):
    """A vehicle-link operation failed.

    Parameters
    ----------
    message : str
        One line saying what failed and why.
    result : str
        Name of the MAVSDK result (or of the link's own reason, e.g. ``"TIMEOUT"``,
        ``"NO_AUTOPILOT"``, ``"NOT_HEALTHY"``, ``"STREAM_CUT"``) that caused the failure.
    """

    def __init__(self, message: str, result: str) -> None:
        super().__init__(message)
        self.result = result


@dataclass(frozen=True)
class GeodeticPoint:
    """A point on the globe, as PX4 and MAVLink give it (e.g. PX4's home).

    Attributes
    ----------
    lat_deg, lon_deg : float
        WGS-84 latitude in [-90, 90] and longitude in [-180, 180], degrees.
    alt_amsl_m : float
        Altitude above mean sea level, metres.
    """

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float

    def __post_init__(self) -> None:
        values = (self.lat_deg, self.lon_deg, self.alt_amsl_m)
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in values) or not (
            -90.0 <= self.lat_deg <= 90.0 and -180.0 <= self.lon_deg <= 180.0
        ):
            raise ValueError(
                "expected finite latitude in [-90, 90] deg, longitude in [-180, 180] deg and "
                f"altitude [m], got {values}"
            )


@dataclass(frozen=True)
class VehicleTelemetry:
    """A snapshot of the vehicle state, in world ENU.

    Values are MAVSDK's latest cached ones; before any data arrived they are NaN / False.

    Attributes
    ----------
    position_W : ndarray, shape (3,), float64
        Position in world ENU, metres (origin: PX4's local origin, about home).
    velocity_W : ndarray, shape (3,), float64
        Velocity in world ENU, m/s.
    roll_rad : float
        Roll of body FLU about its x axis (forward), radians, right side up = 0.
    pitch_rad : float
        Pitch of body FLU about its y axis (left), radians; nose down is positive.
    yaw_enu_rad : float
        Heading in world ENU, radians, counter-clockwise from east, in ``[-pi, pi)``.
    flight_mode : str
        MAVSDK flight-mode name, e.g. ``"HOLD"``, ``"OFFBOARD"``, ``"LAND"``.
    is_armed : bool
        True when the motors are armed.
    is_in_air : bool
        True when PX4 reports the vehicle in the air.
    landed_state : str
        ``"ON_GROUND"``, ``"TAKING_OFF"``, ``"IN_AIR"``, ``"LANDING"`` or ``"UNKNOWN"``.
    battery_fraction : float
        Remaining battery charge, 0..1 (NaN if unknown).
    relative_altitude_m : float
        Height above home, metres (from the global position).
    """

    position_W: NDArray[np.float64]
    velocity_W: NDArray[np.float64]
    roll_rad: float
    pitch_rad: float
    yaw_enu_rad: float
    flight_mode: str
    is_armed: bool
    is_in_air: bool
    landed_state: str
    battery_fraction: float
    relative_altitude_m: float


def takeoff_timeout_s(altitude_m: float) -> float:
    """The longest a take-off to ``altitude_m`` above home may take [s]: 10 s to arm, spin
    up and settle, plus three times the climb at PX4's default take-off rate."""
    return 10.0 + 3.0 * max(altitude_m, 0.0) / TAKEOFF_CLIMB_M_S


class TakeoffWatch:
    """When a take-off to ``altitude_m`` above home is done: when PX4 says so (landed state
    IN_AIR, its take-off mode finished: holding), with the height above home within
    ``tolerance_m`` of the one asked for.

    It is done, too, when PX4 has been seen taking off, has left its take-off mode and the
    vehicle has stayed still (no climb or sink) off the height for 2 s: PX4 ended the
    take-off where it did (a take-off below its own minimum height goes higher), and the
    flight goes on from there (``off_height`` says so).  The flight-mode telemetry lags: the
    vehicle may be in the air and climbing before it shows TAKEOFF.
    """

    def __init__(self, altitude_m: float, tolerance_m: float = TAKEOFF_TOLERANCE_M) -> None:
        self.altitude_m, self.tolerance_m = altitude_m, tolerance_m
        self._took_off = False
        self._off_since_s: float | None = None
        self.off_height = False

    def done(self, now_s: float, state: VehicleTelemetry) -> bool:
        if state.flight_mode == "TAKEOFF":
            self._took_off = True
        if state.landed_state != "IN_AIR" or state.flight_mode == "TAKEOFF":
            self._off_since_s = None
            return False  # still on the ground or taking off
        height = state.relative_altitude_m
        if abs(height - self.altitude_m) <= self.tolerance_m:
            return True
        if not self._took_off or abs(float(state.velocity_W[2])) > _SETTLED_M_S:
            self._off_since_s = None
            return False  # its take-off not seen yet, or still climbing
        if self._off_since_s is None:
            self._off_since_s = now_s
        elif now_s - self._off_since_s >= _TAKEOFF_SETTLE_S:
            self.off_height = True
            return True
        return False


class Vehicle(Protocol):
    """What the runner asks of a vehicle (world ENU, see
    :class:`outcrop.flight.link.VehicleLink`)."""

    async def wait_healthy(self, timeout_s: float) -> None: ...
    async def home_W(self, timeout_s: float) -> NDArray[np.float64]: ...
    async def home_geodetic(self, timeout_s: float) -> GeodeticPoint: ...
    async def arm(self) -> None: ...
    async def takeoff(self, altitude_m: float, timeout_s: float) -> bool: ...
    async def start_offboard(self, position_W: ArrayLike, yaw_enu_rad: float) -> None: ...
    async def set_position_velocity(
        self, position_W: ArrayLike, velocity_W: ArrayLike, yaw_enu_rad: float
    ) -> None: ...
    async def land(self, timeout_s: float) -> None: ...
    async def return_to_launch(self) -> None: ...
    async def hold(self) -> None: ...
    async def telemetry(self) -> VehicleTelemetry: ...


class Clock(Protocol):
    """Mission time [s]: the wall clock, or the simulator's in lock-step (``simulated``:
    it stands still while the loop works, and jumps ahead when the loop sleeps)."""

    simulated: bool

    def now(self) -> float: ...
    async def sleep_until(self, time_s: float) -> None: ...


class WallClock:
    """Monotonic wall-clock time."""

    simulated = False

    def now(self) -> float:
        return time.monotonic()

    async def sleep_until(self, time_s: float) -> None:
        import asyncio

        await asyncio.sleep(max(0.0, time_s - time.monotonic()))


@dataclass(frozen=True)
class SensorEvent:
    """Something the depth sensor did at ``time_s`` [s] (a fault, a recovery): ``kind``
    (``SENSOR_FAULT``, ``SENSOR_BACK``, ``SENSOR_END``) and the ``cause`` in one line."""

    time_s: float
    kind: str
    cause: str


class DepthSource(Protocol):
    """The on-board depth sensor, asked for a frame at the vehicle's state, and for what
    happened to it since it was last asked (``drain_events``, in mission time)."""

    def due(self, time_s: float) -> bool: ...
    def drain_events(self, time_s: float) -> list[SensorEvent]: ...
    def capture(
        self,
        time_s: float,
        position_W: NDArray[np.float64],
        roll_rad: float,
        pitch_rad: float,
        yaw_rad: float,
    ) -> DepthFrame | None: ...


ClearanceProbe = Callable[[NDArray[np.float64]], float]
"""Distance of a point to the true obstacle surfaces minus the vehicle radius [m] (a
simulated world's: the runner measures the flight's clearance with it)."""
CrashProbe = Callable[[], str | None]
"""The simulator's crash report in one line, None while it has not crashed."""
