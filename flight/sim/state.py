"""What the simulated PX4 is and reports: its configuration, PX4's modes and landed states,
its state as the telemetry reads it and as a snapshot, crash and failsafe records.

Frames: world ENU (metres, yaw counter-clockwise from east), whose origin is the geodetic
point of :class:`GeodeticOrigin` and PX4's local NED origin too.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.sim.dynamics import DynamicsConfig, PointMassQuad

__all__ = [
    "EARTH_RADIUS_M",
    "CrashRecord",
    "FailsafeEvent",
    "GeodeticOrigin",
    "LandedState",
    "Px4Mode",
    "SimSnapshot",
    "SimVehicleConfig",
    "SimVehicleStatus",
    "VehicleState",
    "take_snapshot",
]

EARTH_RADIUS_M = 6_371_000.0
"""The sphere of PX4's map projection (``CONSTANTS_RADIUS_OF_EARTH`` of its geo library)."""


class Px4Mode(enum.IntEnum):
    """PX4 custom_mode values: ``main_mode << 16 | sub_mode << 24``."""

    MANUAL = 1 << 16
    ALTCTL = 2 << 16
    POSCTL = 3 << 16
    AUTO_READY = 4 << 16 | 1 << 24
    AUTO_TAKEOFF = 4 << 16 | 2 << 24
    AUTO_LOITER = 4 << 16 | 3 << 24
    AUTO_MISSION = 4 << 16 | 4 << 24
    AUTO_RTL = 4 << 16 | 5 << 24
    AUTO_LAND = 4 << 16 | 6 << 24
    ACRO = 5 << 16
    OFFBOARD = 6 << 16
    STABILIZED = 7 << 16


class LandedState(enum.IntEnum):
    """MAV_LANDED_STATE values."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


@dataclass(frozen=True)
class GeodeticOrigin:
    """Geodetic coordinates of the world ENU origin (= PX4's local NED origin).

    lat_deg, lon_deg : WGS-84 latitude and longitude, degrees
    alt_amsl_m : altitude above mean sea level, metres
    """

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float

    def to_geodetic(self, position_W: NDArray[np.float64]) -> tuple[int, int, int]:
        """Latitude and longitude [degE7] and altitude AMSL [mm] of a world ENU point [m],
        as PX4 relates its local frame to the globe: the inverse of its map projection
        (azimuthal equidistant about the origin on a sphere of :data:`EARTH_RADIUS_M`,
        ``MapProjection::reproject``), so that the global position the simulator reports
        is where PX4 would put the same local position."""
        east, north, z = (float(v) for v in position_W)
        x, y = north / EARTH_RADIUS_M, east / EARTH_RADIUS_M  # angles on the sphere [rad]
        lat0, lon0 = math.radians(self.lat_deg), math.radians(self.lon_deg)
        c = math.hypot(x, y)
        if c > 0.0:
            sin_c, cos_c = math.sin(c), math.cos(c)
            lat_rad = math.asin(cos_c * math.sin(lat0) + x * sin_c * math.cos(lat0) / c)
            lon_rad = lon0 + math.atan2(
                y * sin_c, c * math.cos(lat0) * cos_c - x * math.sin(lat0) * sin_c
            )
        else:
            lat_rad, lon_rad = lat0, lon0
        lat, lon = math.degrees(lat_rad), math.degrees(lon_rad)
        return (
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            int(round((self.alt_amsl_m + z) * 1000.0)),
        )


@dataclass(frozen=True)
class SimSnapshot:
    """The vehicle's true state at one instant, for an in-process driver.

    Attributes
    ----------
    time_s : float
        Simulation time, seconds.
    position_W, velocity_W : ndarray, shape (3,), float64, read-only
        Position [m] and velocity [m/s] in world ENU.
    roll_rad : float
        Roll of body FLU about its x axis (forward), radians, right side up = 0.
    pitch_rad : float
        Pitch of body FLU about its y axis (left), radians; nose down is positive.
    yaw_rad : float
        Heading in world ENU, radians, counter-clockwise from east.
    mode : Px4Mode
    armed : bool
    landed_state : LandedState
    battery_pct : float
        Remaining charge, percent (0..100).
    crashed : bool
        True once the vehicle touched an obstacle.
    """

    time_s: float
    position_W: NDArray[np.float64]
    velocity_W: NDArray[np.float64]
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    mode: Px4Mode
    armed: bool
    landed_state: LandedState
    battery_pct: float
    crashed: bool


class VehicleState(Protocol):
    """What the telemetry reads from the vehicle (world ENU, simulation seconds)."""

    @property
    def time_s(self) -> float: ...
    @property
    def dynamics(self) -> PointMassQuad: ...
    @property
    def home_W(self) -> NDArray[np.float64]: ...
    @property
    def mode(self) -> int: ...
    @property
    def armed(self) -> bool: ...
    @property
    def gps_fix_ok(self) -> bool: ...
    @property
    def crash(self) -> object | None: ...
    @property
    def battery_pct(self) -> float: ...
    @property
    def landed_state(self) -> int: ...


class SimVehicleStatus(enum.Enum):
    """Overall outcome of the simulated flight so far."""

    OK = "OK"
    CRASHED = "CRASHED"


@dataclass(frozen=True)
class CrashRecord:
    """Where and when the vehicle touched an obstacle (world ENU metres)."""

    time_s: float
    position_W: tuple[float, float, float]
    distance_m: float


@dataclass(frozen=True)
class FailsafeEvent:
    """A failsafe the vehicle took: ``reason`` is e.g. ``OFFBOARD_LOSS_HOLD``."""

    time_s: float
    reason: str


@dataclass(frozen=True)
class SimVehicleConfig:
    """Configuration of the simulated PX4 vehicle, in physical units.

    ``gcs_port`` is the loopback UDP port the ground station (MAVSDK ``udpin``) listens on;
    with ``link_enabled=False`` no socket exists and it may be 0. ``home_lat_deg``,
    ``home_lon_deg`` and ``home_alt_amsl_m`` are the geodetic coordinates of the world ENU
    origin (default: Uluru (Ayers Rock), 863 m AMSL); the vehicle boots on the ground at
    world ENU ``(spawn_xy_m[0], spawn_xy_m[1], 0)`` [m], which is its home.
    """

    gcs_port: int
    gcs_host: str = "127.0.0.1"
    system_id: int = 1
    component_id: int = 1
    link_enabled: bool = True
    home_lat_deg: float = -25.3444
    home_lon_deg: float = 131.0369
    home_alt_amsl_m: float = 863.0
    spawn_xy_m: tuple[float, float] = (0.0, 0.0)
    vehicle_radius_m: float = 0.3
    dynamics: DynamicsConfig = field(default_factory=DynamicsConfig)
    takeoff_alt_m: float = 2.5
    rtl_return_alt_m: float = 10.0
    land_speed_m_s: float = 0.7
    offboard_loss_timeout_s: float = 1.0
    offboard_fresh_s: float = 0.5
    failsafe_land_after_s: float = 5.0
    disarm_after_land_s: float = 2.0
    disarm_preflight_s: float = 10.0
    battery_drain_pct_s: float = 0.05
    battery_start_pct: float = 100.0

    def __post_init__(self) -> None:
        lowest_port = 1 if self.link_enabled else 0
        if not lowest_port <= self.gcs_port < 65536:
            raise ValueError(f"gcs_port must be in {lowest_port}..65535, got {self.gcs_port}")
        for name in (
            "vehicle_radius_m",
            "takeoff_alt_m",
            "rtl_return_alt_m",
            "land_speed_m_s",
            "offboard_loss_timeout_s",
            "offboard_fresh_s",
            "failsafe_land_after_s",
            "disarm_after_land_s",
            "disarm_preflight_s",
        ):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        geodetic = (self.home_lat_deg, self.home_lon_deg, self.home_alt_amsl_m)
        if not all(math.isfinite(v) for v in geodetic) or abs(self.home_lat_deg) >= 90.0:
            raise ValueError(f"home must be finite with |lat| < 90 deg, got {geodetic}")
        if len(self.spawn_xy_m) != 2 or not all(math.isfinite(v) for v in self.spawn_xy_m):
            raise ValueError(f"spawn_xy_m must be 2 finite numbers, got {self.spawn_xy_m}")
        if not 0.0 < self.battery_start_pct <= 100.0:
            raise ValueError(f"battery_start_pct must be in (0, 100], got {self.battery_start_pct}")
        if not math.isfinite(self.battery_drain_pct_s) or self.battery_drain_pct_s < 0.0:
            raise ValueError(
                f"battery_drain_pct_s must be finite and >= 0, got {self.battery_drain_pct_s}"
            )


def take_snapshot(state: VehicleState) -> SimSnapshot:
    """A :class:`SimSnapshot` of ``state`` (copies; FRD attitude turned into FLU)."""
    dyn = state.dynamics
    roll_frd, pitch_frd = dyn.roll_pitch_rad()
    return SimSnapshot(
        time_s=state.time_s,
        position_W=_read_only(dyn.position_W),
        velocity_W=_read_only(dyn.velocity_W),
        roll_rad=roll_frd,  # FRD -> FLU: roll keeps its sign, pitch flips
        pitch_rad=-pitch_frd,
        yaw_rad=float(dyn.yaw_rad),
        mode=Px4Mode(state.mode),
        armed=state.armed,
        landed_state=LandedState(state.landed_state),
        battery_pct=state.battery_pct,
        crashed=state.crash is not None,
    )


def _read_only(array: NDArray[np.float64]) -> NDArray[np.float64]:
    copy = np.array(array, dtype=np.float64)
    copy.flags.writeable = False
    return copy
