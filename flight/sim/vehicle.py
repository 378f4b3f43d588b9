"""A simulated PX4 quadrotor that speaks MAVLink 2 over UDP (pymavlink), for MAVSDK.

The vehicle sends to one ground station address (``udpout``: MAVSDK listens with
``udpin://127.0.0.1:PORT``) from its own ephemeral loopback socket and answers on it; the
encoding lives in :mod:`flight.sim_telemetry`. With ``link_enabled=False`` there is no
socket at all: a lock-step driver hands messages to :meth:`SimVehicle.deliver` and reads
:meth:`SimVehicle.snapshot`.

Time is simulation time. :meth:`SimVehicle.step` advances it by ``dt_s`` and pumps the
MAVLink I/O in the same call, so a test can drive it lock-step; :meth:`SimVehicle.run`
paces the same loop against the wall clock (optionally sped up) and :meth:`SimVehicle.start`
runs it in a thread.

Frames: world ENU, whose origin is the geodetic point ``home_lat_deg`` / ``home_lon_deg`` /
``home_alt_amsl_m`` and is PX4's local NED origin too; the vehicle boots on the ground at
``spawn_xy_m``, which is its home (HOME_POSITION, RTL, relative altitude).

PX4 behaviour modelled (times in simulation seconds):

- Modes are PX4 custom modes ``main << 16 | sub << 24``; boot mode is HOLD (AUTO/LOITER).
- Arming is refused (MAV_RESULT_DENIED) in the air, after a crash, or without a 3D GPS
  fix; disarming in the air is refused unless forced (param2 = 21196). The vehicle
  disarms itself ``COM_DISARM_LAND`` s after landing and ``COM_DISARM_PRFLT`` s after
  arming when it never took off.
- NAV_TAKEOFF climbs to param7 (AMSL) or, when that is NaN, to ``MIS_TAKEOFF_ALT`` above
  home, then switches to HOLD. NAV_LAND descends at ``MPC_LAND_SPEED``; RTL climbs to
  ``RTL_RETURN_ALT`` (if lower), flies home and lands.
- OFFBOARD is accepted only when a SET_POSITION_TARGET_LOCAL_NED arrived within
  ``offboard_fresh_s`` (0.5 s). In OFFBOARD, no set point for longer than ``COM_OF_LOSS_T``
  (1 s) triggers the failsafe: HOLD at once, then LAND after ``failsafe_land_after_s``
  (5 s) unless the mode was changed meanwhile.
- With a ``signed_distance`` scene callable, a distance below ``vehicle_radius_m`` is a
  crash: the vehicle freezes where it touched, disarms, and :attr:`SimVehicle.crash` holds
  the record.
"""

from __future__ import annotations

import enum
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import common as mavlink

from outcrop.flight.sim.dynamics import DynamicsConfig, PointMassQuad, Setpoint
from outcrop.flight.sim.telemetry import (
    GeodeticOrigin,
    LandedState,
    Px4Mode,
    SimSnapshot,
    TelemetryLink,
    decode_command,
    decode_setpoint,
    param_name,
    take_snapshot,
    telemetry_command,
)

__all__ = [
    "CrashRecord",
    "FailsafeEvent",
    "LandedState",
    "Px4Mode",
    "SimSnapshot",
    "SimVehicle",
    "SimVehicleConfig",
    "SimVehicleStatus",
]

SignedDistance = Callable[[NDArray[np.float64]], NDArray[np.float64]]
FORCE_MAGIC = 21196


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


class SimVehicle:
    """Simulated PX4 quadrotor on a MAVLink 2 UDP link.

    Parameters
    ----------
    config : SimVehicleConfig
        Link, home, limits and PX4 timings.
    signed_distance : callable, optional
        ``signed_distance(points_W: (N, 3) float64, metres, world ENU) -> (N,) float64``
        metres to the nearest obstacle surface (negative inside). The ground plane z = 0
        is handled separately and must not be part of it.

    Attributes
    ----------
    home_W : ndarray, shape (3,), float64, read-only
        Home = the spawn point on the ground, metres, world ENU.
    battery_pct : float
        Remaining battery charge, percent; drains at ``battery_drain_pct_s`` while armed.

    Use as a context manager (or call :meth:`close`) to release the socket and thread.
    """

    def __init__(
        self, config: SimVehicleConfig, signed_distance: SignedDistance | None = None
    ) -> None:
        self.config = config
        self.signed_distance = signed_distance
        self.home_W = np.array([*config.spawn_xy_m, 0.0])
        self.home_W.flags.writeable = False
        self.dynamics = PointMassQuad(config.dynamics, position_W=self.home_W.copy())
        self.time_s = 0.0
        self.mode = Px4Mode.AUTO_LOITER
        self.armed = False
        self.gps_fix_ok = True
        self.crash: CrashRecord | None = None
        self.failsafes: list[FailsafeEvent] = []
        self.received_commands: list[tuple[float, int, tuple[float, ...]]] = []
        self.errors: list[str] = []
        self.params: dict[str, float] = {
            "MIS_TAKEOFF_ALT": config.takeoff_alt_m,
            "RTL_RETURN_ALT": config.rtl_return_alt_m,
            "MPC_LAND_SPEED": config.land_speed_m_s,
            "COM_OF_LOSS_T": config.offboard_loss_timeout_s,
            "COM_DISARM_LAND": config.disarm_after_land_s,
            "COM_DISARM_PRFLT": config.disarm_preflight_s,
        }
        self._lock = threading.RLock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._link: TelemetryLink | None = None
        if config.link_enabled:
            origin = GeodeticOrigin(
                config.home_lat_deg, config.home_lon_deg, config.home_alt_amsl_m
            )
            self._link = TelemetryLink(
                (config.gcs_host, config.gcs_port), config.system_id, config.component_id, origin
            )
        self._setpoint: Setpoint | None = None
        self._offboard_sp: Setpoint | None = None
        self._last_offboard_sp_s = -math.inf
        self._mode_since_s = 0.0
        self._failsafe_hold = False
        self._armed_since_s = 0.0
        self._has_flown = False
        self._on_ground_since_s: float | None = 0.0
        self._rtl_phase = "climb"
        self._rtl_alt_m = config.rtl_return_alt_m
        self.battery_pct = config.battery_start_pct

    # ------------------------------------------------------------------ public API
    @property
    def status(self) -> SimVehicleStatus:
        """CRASHED once the vehicle touched an obstacle, else OK."""
        return SimVehicleStatus.CRASHED if self.crash is not None else SimVehicleStatus.OK

    @property
    def local_address(self) -> tuple[str, int]:
        """(host, port) of the vehicle's own UDP socket (where it receives)."""
        if self._link is None:
            raise RuntimeError("the MAVLink link is disabled (link_enabled=False)")
        return self._link.local_address

    @property
    def last_offboard_setpoint_s(self) -> float:
        """Simulation time [s] of the last SET_POSITION_TARGET_LOCAL_NED (-inf if none)."""
        return self._last_offboard_sp_s

    @property
    def position_W(self) -> NDArray[np.float64]:
        """True position, (3,) float64, metres, world ENU."""
        with self._lock:
            return self.dynamics.position_W.copy()

    @property
    def landed_state(self) -> LandedState:
        """MAV_LANDED_STATE as PX4 would report it."""
        if self.dynamics.is_on_ground:
            return LandedState.ON_GROUND
        if self.mode == Px4Mode.AUTO_TAKEOFF:
            return LandedState.TAKEOFF
        if self.mode == Px4Mode.AUTO_LAND or (
            self.mode == Px4Mode.AUTO_RTL and self._rtl_phase == "land"
        ):
            return LandedState.LANDING
        return LandedState.IN_AIR

    def snapshot(self) -> SimSnapshot:
        """The true state now (world ENU, body FLU), taken under the lock."""
        with self._lock:
            return take_snapshot(self)

    def deliver(self, msg: Any) -> int | None:
        """Handle one pymavlink message object as if it had arrived on the link.

        Returns
        -------
        int or None
            The MAV_RESULT of a COMMAND_LONG / COMMAND_INT / SET_MODE (also sent as
            COMMAND_ACK when the link is enabled), None for any other message.
        """
        with self._lock:
            return self._handle_safely(msg)

    def step(self, dt_s: float) -> None:
        """Advance simulation time by ``dt_s`` seconds: read MAVLink, run the flight modes
        and the dynamics, check for a crash, send the telemetry that is due."""
        if not math.isfinite(dt_s) or dt_s <= 0.0:
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s}")
        with self._lock:
            if self._link is not None:
                for msg in self._link.receive():
                    self._handle_safely(msg)
            self.time_s += dt_s
            self._update_modes()
            if self.crash is None:
                motors_on = self.armed and not (
                    self.dynamics.is_on_ground and self._setpoint_wants_ground()
                )
                self.dynamics.step(dt_s, self._setpoint, motors_on)
                self._check_crash()
            if self.armed:
                self.battery_pct = max(
                    0.0, self.battery_pct - self.config.battery_drain_pct_s * dt_s
                )
            if self._link is not None:
                self._link.send_due(self)

    def run(
        self,
        time_scale: float = 1.0,
        dt_s: float = 0.01,
        keep_going: Callable[[], bool] | None = None,
    ) -> None:
        """Call :meth:`step` in this thread, ``time_scale`` simulated seconds per
        wall-clock second, until :meth:`stop` is called or ``keep_going()`` (asked after
        every step) returns False."""
        if not math.isfinite(time_scale) or time_scale <= 0.0:
            raise ValueError(f"time_scale must be finite and > 0, got {time_scale}")
        start_wall = time.monotonic()
        start_sim = self.time_s
        while not self._stop.is_set():
            self.step(dt_s)
            if keep_going is not None and not keep_going():
                return
            lag_s = (self.time_s - start_sim) / time_scale - (time.monotonic() - start_wall)
            if lag_s > 0.0:
                time.sleep(lag_s)

    def start(self, time_scale: float = 1.0, dt_s: float = 0.01) -> None:
        """Run :meth:`run` in a background thread."""
        if self._thread is not None:
            raise RuntimeError("SimVehicle is already running")
        if not math.isfinite(time_scale) or time_scale <= 0.0:
            raise ValueError(f"time_scale must be finite and > 0, got {time_scale}")
        self._stop.clear()
        self._thread = threading.Thread(
            target=self.run, args=(time_scale, dt_s), name="sim-vehicle", daemon=True
        )
        self._thread.start()

    def stop(self) -> None:
        """Stop the background thread (if any)."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout=5.0)
            self._thread = None

    def close(self) -> None:
        """Stop the thread and close the socket."""
        self.stop()
        if self._link is not None:
            self._link.close()

    def __enter__(self) -> SimVehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ handlers
    def _handle_safely(self, msg: Any) -> int | None:
        try:
            return self._handle(msg)
        except Exception as error:  # noqa: BLE001 - keep the vehicle alive, record it
            self.errors.append(f"{msg.get_type()}: {error!r}")
            return None

    def _is_for_me(self, msg: Any) -> bool:
        return int(getattr(msg, "target_system", 0)) in (0, self.config.system_id)

    def _handle(self, msg: Any) -> int | None:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT", "SET_MODE") and self._is_for_me(msg):
            command, params = decode_command(msg)
            self.received_commands.append((self.time_s, command, params))
            result = mavlink.MAV_RESULT_FAILED
            try:
                result = self._command(command, params)
            finally:
                if self._link is not None:
                    self._link.ack(msg, command, result)
            return result
        if kind == "SET_POSITION_TARGET_LOCAL_NED" and self._is_for_me(msg):
            self._offboard_setpoint(msg)
        elif kind == "PARAM_SET" and self._is_for_me(msg):
            name = param_name(msg.param_id)
            if name in self.params:
                self.params[name] = float(msg.param_value)
            if self._link is not None:
                self._link.send_param(self.params, name)
        elif self._link is not None:
            self._link.answer(msg, self.time_s, self.params)
        return None

    def _statustext(self, severity: int, text: str) -> None:
        if self._link is not None:
            self._link.statustext(severity, text)

    def _command(self, command: int, p: tuple[float, ...]) -> int:
        accepted = mavlink.MAV_RESULT_ACCEPTED
        denied = mavlink.MAV_RESULT_DENIED
        result = telemetry_command(self._link, command, p, self)
        if result is not None:
            return result
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p[0] > 0.5, p[1] == FORCE_MAGIC)
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            if not self.armed or self.crash is not None:
                return denied
            altitude_m = (
                p[6] - self.config.home_alt_amsl_m
                if math.isfinite(p[6])
                else self.home_W[2] + self.params["MIS_TAKEOFF_ALT"]
            )
            self._set_mode(Px4Mode.AUTO_TAKEOFF)
            x, y, _ = self.dynamics.position_W
            self._setpoint = Setpoint(np.array([x, y, altitude_m]), None, self.dynamics.yaw_rad)
            return accepted
        if command == mavlink.MAV_CMD_NAV_LAND:
            if self.crash is not None:
                return denied
            self._set_mode(Px4Mode.AUTO_LAND)
            return accepted
        if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if self.crash is not None or self.dynamics.is_on_ground:
                return denied
            self._set_mode(Px4Mode.AUTO_RTL)
            return accepted
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            if not int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return denied
            return self._request_mode(int(p[1]) << 16 | int(p[2]) << 24)
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _arm_disarm(self, arm: bool, force: bool) -> int:
        if arm:
            if self.armed:
                return mavlink.MAV_RESULT_ACCEPTED
            if self.crash is not None or not self.gps_fix_ok:
                return mavlink.MAV_RESULT_DENIED
            if not self.dynamics.is_on_ground and not force:
                return mavlink.MAV_RESULT_DENIED
            self.armed = True
            self._armed_since_s = self.time_s
            self._has_flown = False
            self._setpoint = None
            self._statustext(mavlink.MAV_SEVERITY_INFO, "Armed by external command")
            return mavlink.MAV_RESULT_ACCEPTED
        if not self.armed:
            return mavlink.MAV_RESULT_ACCEPTED
        if not self.dynamics.is_on_ground and not force:
            return mavlink.MAV_RESULT_DENIED
        self._disarm("external command")
        return mavlink.MAV_RESULT_ACCEPTED

    def _disarm(self, reason: str) -> None:
        self.armed = False
        self._setpoint = None
        self._statustext(mavlink.MAV_SEVERITY_INFO, f"Disarmed by {reason}")

    def _request_mode(self, custom_mode: int) -> int:
        try:
            mode = Px4Mode(custom_mode)
        except ValueError:
            return mavlink.MAV_RESULT_UNSUPPORTED
        if self.crash is not None:
            return mavlink.MAV_RESULT_DENIED
        if mode == Px4Mode.OFFBOARD:
            if self.time_s - self._last_offboard_sp_s > self.config.offboard_fresh_s:
                return mavlink.MAV_RESULT_DENIED
        elif mode == Px4Mode.AUTO_RTL:
            return self._command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, (math.nan,) * 7)
        elif mode not in (Px4Mode.POSCTL, Px4Mode.AUTO_LOITER, Px4Mode.AUTO_LAND):
            if mode != Px4Mode.AUTO_TAKEOFF:
                return mavlink.MAV_RESULT_UNSUPPORTED  # manual modes need an RC link
        if mode == Px4Mode.AUTO_TAKEOFF:
            return self._command(mavlink.MAV_CMD_NAV_TAKEOFF, (math.nan,) * 7)
        self._set_mode(mode)
        return mavlink.MAV_RESULT_ACCEPTED

    def _set_mode(self, mode: Px4Mode) -> None:
        self.mode = mode
        self._mode_since_s = self.time_s
        self._failsafe_hold = False
        x, y, z = self.dynamics.position_W
        if mode in (Px4Mode.AUTO_LOITER, Px4Mode.POSCTL):
            self._setpoint = Setpoint(np.array([x, y, z]), None, self.dynamics.yaw_rad)
        elif mode == Px4Mode.AUTO_RTL:
            self._rtl_phase = "climb"
        elif mode == Px4Mode.OFFBOARD:
            self._setpoint = self._offboard_sp

    def _offboard_setpoint(self, msg: Any) -> None:
        setpoint = decode_setpoint(msg, self.dynamics.yaw_rad)
        if setpoint is None:
            return
        self._offboard_sp = setpoint
        self._last_offboard_sp_s = self.time_s
        if self.mode == Px4Mode.OFFBOARD:
            self._setpoint = setpoint

    # ------------------------------------------------------------------ modes
    def _setpoint_wants_ground(self) -> bool:
        sp = self._setpoint
        if sp is None:
            return True
        if self.mode in (Px4Mode.AUTO_LAND,) or (
            self.mode == Px4Mode.AUTO_RTL and self._rtl_phase == "land"
        ):
            return True
        if self.mode != Px4Mode.OFFBOARD and self.mode != Px4Mode.AUTO_TAKEOFF:
            return not self._has_flown or self.dynamics.is_on_ground
        up = (sp.position_W is not None and sp.position_W[2] > 0.05) or (
            sp.velocity_W is not None and sp.velocity_W[2] > 0.0
        )
        return not up

    def _update_modes(self) -> None:
        cfg = self.config
        now = self.time_s
        dyn = self.dynamics
        on_ground = dyn.is_on_ground
        if not on_ground:
            self._has_flown = True
            self._on_ground_since_s = None
        elif self._on_ground_since_s is None:
            self._on_ground_since_s = now
        if self.armed and on_ground:
            grounded_s = now - (self._on_ground_since_s or now)
            if self._has_flown and grounded_s > self.params["COM_DISARM_LAND"]:
                self._disarm("auto disarm on land")
            elif (
                not self._has_flown
                and now - self._armed_since_s > self.params["COM_DISARM_PRFLT"]
                and self.mode != Px4Mode.AUTO_TAKEOFF
            ):
                self._disarm("auto disarm preflight")
        x, y, z = dyn.position_W
        if self.mode == Px4Mode.OFFBOARD:
            if now - self._last_offboard_sp_s > self.params["COM_OF_LOSS_T"]:
                self._set_mode(Px4Mode.AUTO_LOITER)
                self._failsafe_hold = True
                self.failsafes.append(FailsafeEvent(now, "OFFBOARD_LOSS_HOLD"))
                self._statustext(mavlink.MAV_SEVERITY_WARNING, "Failsafe: offboard lost, hold")
        elif self.mode == Px4Mode.AUTO_LOITER and self._failsafe_hold:
            if now - self._mode_since_s > cfg.failsafe_land_after_s:
                self._set_mode(Px4Mode.AUTO_LAND)
                self.failsafes.append(FailsafeEvent(now, "OFFBOARD_LOSS_LAND"))
                self._statustext(mavlink.MAV_SEVERITY_WARNING, "Failsafe: landing")
        elif self.mode == Px4Mode.AUTO_TAKEOFF and self._setpoint is not None:
            target = self._setpoint.position_W
            if target is not None and abs(z - target[2]) < 0.1:
                self._set_mode(Px4Mode.AUTO_LOITER)
                self._setpoint = Setpoint(target, None, dyn.yaw_rad)  # hold the take-off point
        elif self.mode == Px4Mode.AUTO_LAND:
            self._setpoint = _descend(x, y, self.params["MPC_LAND_SPEED"], dyn.yaw_rad)
        elif self.mode == Px4Mode.AUTO_RTL:
            self._update_rtl(x, y, z)

    def _update_rtl(self, x: float, y: float, z: float) -> None:
        yaw = self.dynamics.yaw_rad
        return_alt_m = max(z, self.params["RTL_RETURN_ALT"])
        if self._rtl_phase == "climb":
            self._setpoint = Setpoint(np.array([x, y, return_alt_m]), None, yaw)
            if z >= self.params["RTL_RETURN_ALT"] - 0.2:
                self._rtl_phase = "return"
                self._rtl_alt_m = return_alt_m
        if self._rtl_phase == "return":
            home_x, home_y, _ = self.home_W
            self._setpoint = Setpoint(np.array([home_x, home_y, self._rtl_alt_m]), None, yaw)
            if math.hypot(x - home_x, y - home_y) < 0.3:
                self._rtl_phase = "land"
        if self._rtl_phase == "land":
            self._setpoint = _descend(x, y, self.params["MPC_LAND_SPEED"], yaw)

    def _check_crash(self) -> None:
        if self.signed_distance is None or self.crash is not None:
            return
        point_W = self.dynamics.position_W.reshape(1, 3)
        distance_m = float(np.asarray(self.signed_distance(point_W)).reshape(-1)[0])
        if distance_m < self.config.vehicle_radius_m:
            x, y, z = (float(v) for v in point_W[0])
            self.crash = CrashRecord(self.time_s, (x, y, z), distance_m)
            self.dynamics.freeze()
            self.armed = False
            self._setpoint = None
            self._statustext(
                mavlink.MAV_SEVERITY_CRITICAL, f"CRASH at ENU ({x:.1f}, {y:.1f}, {z:.1f})"
            )


def _descend(x: float, y: float, speed_m_s: float, yaw_rad: float) -> Setpoint:
    return Setpoint(np.array([x, y, math.nan]), np.array([0.0, 0.0, -speed_m_s]), yaw_rad)
