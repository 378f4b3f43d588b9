"""A simulated PX4 quadrotor that speaks MAVLink 2 over UDP (pymavlink), for MAVSDK.

The vehicle sends to one ground station address (``udpout``: MAVSDK listens with
``udpin://127.0.0.1:PORT``) from its own ephemeral loopback socket and answers on it.

Time is simulation time. :meth:`SimVehicle.step` advances it by ``dt_s`` and pumps the
MAVLink I/O in the same call, so a test can drive it lock-step; :meth:`SimVehicle.start`
runs the same loop in a thread paced against the wall clock (optionally sped up).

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
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import common as mavlink

from flight.ned import enu2ned, ned2enu, yaw_enu_rad2ned_deg, yaw_ned_deg2enu_rad
from flight.sim_dynamics import DynamicsConfig, PointMassQuad, Setpoint

__all__ = [
    "CrashRecord",
    "FailsafeEvent",
    "LandedState",
    "Px4Mode",
    "SimVehicle",
    "SimVehicleConfig",
    "SimVehicleStatus",
]

SignedDistance = Callable[[NDArray[np.float64]], NDArray[np.float64]]
EARTH_RADIUS_M = 6_378_137.0
FORCE_MAGIC = 21196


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

    ``gcs_port`` is the loopback UDP port the ground station (MAVSDK ``udpin``) listens on.
    The geodetic home defaults to Uluru (Ayers Rock), 863 m AMSL; the world ENU origin is
    the home position.
    """

    gcs_port: int
    gcs_host: str = "127.0.0.1"
    system_id: int = 1
    component_id: int = 1
    home_lat_deg: float = -25.3444
    home_lon_deg: float = 131.0369
    home_alt_amsl_m: float = 863.0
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

    def __post_init__(self) -> None:
        if not 0 < self.gcs_port < 65536:
            raise ValueError(f"gcs_port must be in 1..65535, got {self.gcs_port}")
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


class _UdpWriter:
    """File-like object that pymavlink writes packed messages into."""

    def __init__(self, sock: socket.socket, address: tuple[str, int]) -> None:
        self.sock = sock
        self.address = address

    def write(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.address)
        except OSError:
            pass  # nobody listening yet (ICMP port unreachable); UDP is fire-and-forget


# Telemetry streams: message name -> default rate [Hz] (close to PX4's on a UDP link).
_DEFAULT_RATES_HZ = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 2.0,
    "GPS_RAW_INT": 5.0,
    "GLOBAL_POSITION_INT": 10.0,
    "LOCAL_POSITION_NED": 10.0,
    "ATTITUDE": 20.0,
    "ATTITUDE_QUATERNION": 20.0,
    "HOME_POSITION": 0.5,
    "BATTERY_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 2.0,
    "ALTITUDE": 5.0,
}
_MSG_IDS = {
    "HEARTBEAT": mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": mavlink.MAVLINK_MSG_ID_SYS_STATUS,
    "GPS_RAW_INT": mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
    "GLOBAL_POSITION_INT": mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "LOCAL_POSITION_NED": mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
    "ATTITUDE_QUATERNION": mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    "HOME_POSITION": mavlink.MAVLINK_MSG_ID_HOME_POSITION,
    "BATTERY_STATUS": mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,
    "EXTENDED_SYS_STATE": mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "ALTITUDE": mavlink.MAVLINK_MSG_ID_ALTITUDE,
    "AUTOPILOT_VERSION": mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    "GPS_GLOBAL_ORIGIN": mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
}
_NAME_BY_ID = {msg_id: name for name, msg_id in _MSG_IDS.items()}

_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
)
_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
# type_mask bits of SET_POSITION_TARGET_LOCAL_NED: set = ignore that field.
_IGNORE_POS = (1, 2, 4)
_IGNORE_VEL = (8, 16, 32)
_IGNORE_YAW = 1024
_IGNORE_YAW_RATE = 2048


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

    Use as a context manager (or call :meth:`close`) to release the socket and thread.
    """

    def __init__(
        self, config: SimVehicleConfig, signed_distance: SignedDistance | None = None
    ) -> None:
        self.config = config
        self.signed_distance = signed_distance
        self.dynamics = PointMassQuad(config.dynamics)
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
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.setblocking(False)
        self._mav = mavlink.MAVLink(
            _UdpWriter(self._sock, (config.gcs_host, config.gcs_port)),
            srcSystem=config.system_id,
            srcComponent=config.component_id,
        )
        self._mav.robust_parsing = True
        self._periods_s = {name: 1.0 / hz for name, hz in _DEFAULT_RATES_HZ.items()}
        self._next_send_s = dict.fromkeys(self._periods_s, 0.0)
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
        self._battery_pct = 100.0

    # ------------------------------------------------------------------ public API
    @property
    def status(self) -> SimVehicleStatus:
        """CRASHED once the vehicle touched an obstacle, else OK."""
        return SimVehicleStatus.CRASHED if self.crash is not None else SimVehicleStatus.OK

    @property
    def local_address(self) -> tuple[str, int]:
        """(host, port) of the vehicle's own UDP socket (where it receives)."""
        host, port = self._sock.getsockname()
        return str(host), int(port)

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

    def step(self, dt_s: float) -> None:
        """Advance simulation time by ``dt_s`` seconds: read MAVLink, run the flight modes
        and the dynamics, check for a crash, send the telemetry that is due."""
        if not math.isfinite(dt_s) or dt_s <= 0.0:
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s}")
        with self._lock:
            self._receive()
            self.time_s += dt_s
            self._update_modes()
            if self.crash is None:
                motors_on = self.armed and not (
                    self.dynamics.is_on_ground and self._setpoint_wants_ground()
                )
                self.dynamics.step(dt_s, self._setpoint, motors_on)
                self._check_crash()
            if self.armed:
                self._battery_pct = max(
                    0.0, self._battery_pct - self.config.battery_drain_pct_s * dt_s
                )
            self._send_due()

    def start(self, time_scale: float = 1.0, dt_s: float = 0.01) -> None:
        """Run :meth:`step` in a background thread, ``time_scale`` simulated seconds per
        wall-clock second."""
        if self._thread is not None:
            raise RuntimeError("SimVehicle is already running")
        if not math.isfinite(time_scale) or time_scale <= 0.0:
            raise ValueError(f"time_scale must be finite and > 0, got {time_scale}")
        self._stop.clear()
        self._thread = threading.Thread(
            target=self._run, args=(time_scale, dt_s), name="sim-vehicle", daemon=True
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
        self._sock.close()

    def __enter__(self) -> SimVehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ loop
    def _run(self, time_scale: float, dt_s: float) -> None:
        start_wall = time.monotonic()
        start_sim = self.time_s
        while not self._stop.is_set():
            self.step(dt_s)
            lag_s = (self.time_s - start_sim) / time_scale - (time.monotonic() - start_wall)
            if lag_s > 0.0:
                time.sleep(lag_s)

    def _receive(self) -> None:
        while True:
            try:
                data = self._sock.recv(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            try:
                messages = self._mav.parse_buffer(data) or []
            except mavlink.MAVError:
                continue
            for msg in messages:
                try:
                    self._handle(msg)
                except Exception as error:  # noqa: BLE001 - keep the vehicle alive, record it
                    self.errors.append(f"{msg.get_type()}: {error!r}")

    # ------------------------------------------------------------------ handlers
    def _is_for_me(self, msg: Any) -> bool:
        return int(getattr(msg, "target_system", 0)) in (0, self.config.system_id)

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT") and self._is_for_me(msg):
            params = (msg.param1, msg.param2, msg.param3, msg.param4)
            tail = (
                (msg.param5, msg.param6, msg.param7)
                if kind == "COMMAND_LONG"
                else (float(msg.x), float(msg.y), msg.z)
            )
            self.received_commands.append((self.time_s, int(msg.command), params + tail))
            try:
                result = self._command(int(msg.command), params + tail)
            except Exception:
                self._mav.command_ack_send(
                    msg.command,
                    mavlink.MAV_RESULT_FAILED,
                    0,
                    0,
                    msg.get_srcSystem(),
                    msg.get_srcComponent(),
                )
                raise
            self._mav.command_ack_send(
                msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        elif kind == "SET_POSITION_TARGET_LOCAL_NED" and self._is_for_me(msg):
            self._offboard_setpoint(msg)
        elif kind == "PING" and msg.target_system == 0:
            self._mav.ping_send(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent())
        elif kind == "TIMESYNC" and msg.tc1 == 0:
            self._mav.timesync_send(int(self.time_s * 1e9) + 1, msg.ts1)
        elif kind == "PARAM_SET" and self._is_for_me(msg):
            name = _param_name(msg.param_id)
            if name in self.params:
                self.params[name] = float(msg.param_value)
            self._send_param(name)
        elif kind == "PARAM_REQUEST_READ" and self._is_for_me(msg):
            names = list(self.params)
            name = _param_name(msg.param_id)
            if msg.param_index >= 0 and msg.param_index < len(names):
                name = names[msg.param_index]
            self._send_param(name)
        elif kind == "PARAM_REQUEST_LIST" and self._is_for_me(msg):
            for name in self.params:
                self._send_param(name)

    def _send_param(self, name: str) -> None:
        names = list(self.params)
        if name not in self.params:
            return  # PX4 stays silent about unknown parameters
        self._mav.param_value_send(
            name.encode(),
            self.params[name],
            mavlink.MAV_PARAM_TYPE_REAL32,
            len(names),
            names.index(name),
        )

    def _command(self, command: int, p: tuple[float, ...]) -> int:
        accepted = mavlink.MAV_RESULT_ACCEPTED
        denied = mavlink.MAV_RESULT_DENIED
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            name = _NAME_BY_ID.get(int(p[0]))
            if name is None:
                return denied
            self._send(name)
            return accepted
        if command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._send("AUTOPILOT_VERSION")
            return accepted
        if command == mavlink.MAV_CMD_GET_HOME_POSITION:
            self._send("HOME_POSITION")
            return accepted
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = _NAME_BY_ID.get(int(p[0]))
            if name is None or name not in self._periods_s:
                return denied
            interval_us = p[1]
            if interval_us == 0:
                self._periods_s[name] = 1.0 / _DEFAULT_RATES_HZ[name]
            elif interval_us < 0:
                self._periods_s[name] = math.inf
            else:
                self._periods_s[name] = interval_us * 1e-6
            self._next_send_s[name] = self.time_s
            return accepted
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p[0] > 0.5, p[1] == FORCE_MAGIC)
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            if not self.armed or self.crash is not None:
                return denied
            altitude_m = (
                p[6] - self.config.home_alt_amsl_m
                if math.isfinite(p[6])
                else self.params["MIS_TAKEOFF_ALT"]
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
        mask = int(msg.type_mask)
        frame = int(msg.coordinate_frame)
        if frame not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_NED):
            return
        position_ned = np.array(
            [
                v if not mask & bit else math.nan
                for v, bit in zip((msg.x, msg.y, msg.z), _IGNORE_POS, strict=True)
            ]
        )
        velocity_ned = np.array(
            [
                v if not mask & bit else math.nan
                for v, bit in zip((msg.vx, msg.vy, msg.vz), _IGNORE_VEL, strict=True)
            ]
        )
        yaw = self.dynamics.yaw_rad
        if frame == mavlink.MAV_FRAME_BODY_NED:
            # Body-frame (forward, right, down) velocity: rotate by the current heading.
            heading_ned_rad = math.radians(float(yaw_enu_rad2ned_deg(yaw)))
            forward, right = velocity_ned[0], velocity_ned[1]
            velocity_ned[0] = forward * math.cos(heading_ned_rad) - right * math.sin(
                heading_ned_rad
            )
            velocity_ned[1] = forward * math.sin(heading_ned_rad) + right * math.cos(
                heading_ned_rad
            )
            position_ned[:] = math.nan
        position_W = ned2enu(position_ned)
        velocity_W = ned2enu(velocity_ned)
        yaw_rad: float | None = None
        yaw_rate_rad_s: float | None = None
        if not mask & _IGNORE_YAW and math.isfinite(msg.yaw):
            yaw_rad = float(yaw_ned_deg2enu_rad(math.degrees(msg.yaw)))
        elif not mask & _IGNORE_YAW_RATE and math.isfinite(msg.yaw_rate):
            yaw_rate_rad_s = -float(msg.yaw_rate)  # NED clockwise -> ENU counter-clockwise
        self._offboard_sp = Setpoint(
            None if np.all(np.isnan(position_W)) else position_W,
            None if np.all(np.isnan(velocity_W)) else velocity_W,
            yaw_rad,
            yaw_rate_rad_s,
        )
        self._last_offboard_sp_s = self.time_s
        if self.mode == Px4Mode.OFFBOARD:
            self._setpoint = self._offboard_sp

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
            self._setpoint = Setpoint(np.array([0.0, 0.0, self._rtl_alt_m]), None, yaw)
            if math.hypot(x, y) < 0.3:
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

    # ------------------------------------------------------------------ telemetry
    def _statustext(self, severity: int, text: str) -> None:
        self._mav.statustext_send(severity, text.encode()[:50])

    def _send_due(self) -> None:
        for name, period_s in self._periods_s.items():
            if self.time_s >= self._next_send_s[name] and math.isfinite(period_s):
                self._send(name)
                self._next_send_s[name] = max(self._next_send_s[name] + period_s, self.time_s)

    def _geodetic(self) -> tuple[int, int, int, int]:
        cfg = self.config
        x, y, z = self.dynamics.position_W
        lat = cfg.home_lat_deg + math.degrees(y / EARTH_RADIUS_M)
        lon = cfg.home_lon_deg + math.degrees(
            x / (EARTH_RADIUS_M * math.cos(math.radians(cfg.home_lat_deg)))
        )
        return (
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            int(round((cfg.home_alt_amsl_m + z) * 1000.0)),
            int(round(z * 1000.0)),
        )

    def _send(self, name: str) -> None:
        cfg = self.config
        dyn = self.dynamics
        mav = self._mav
        boot_ms = int(self.time_s * 1000.0) & 0xFFFFFFFF
        usec = int(self.time_s * 1e6)
        position_ned = enu2ned(dyn.position_W)
        velocity_ned = enu2ned(dyn.velocity_W)
        yaw_ned_deg = float(yaw_enu_rad2ned_deg(dyn.yaw_rad))
        lat, lon, alt_mm, rel_mm = self._geodetic()
        voltage_v = 14.0 + 2.8 * self._battery_pct / 100.0
        current_a = 12.0 if self.armed else 0.5
        if name == "HEARTBEAT":
            base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            if self.armed:
                base_mode |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            state = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
            if self.crash is not None:
                state = mavlink.MAV_STATE_EMERGENCY
            mav.heartbeat_send(
                mavlink.MAV_TYPE_QUADROTOR,
                mavlink.MAV_AUTOPILOT_PX4,
                base_mode,
                int(self.mode),
                state,
            )
        elif name == "SYS_STATUS":
            healthy = _SENSORS if self.gps_fix_ok else _SENSORS & ~mavlink.MAV_SYS_STATUS_SENSOR_GPS
            if self.crash is None and self.gps_fix_ok:
                healthy |= mavlink.MAV_SYS_STATUS_PREARM_CHECK
            present = _SENSORS | mavlink.MAV_SYS_STATUS_PREARM_CHECK
            mav.sys_status_send(
                present,
                present,
                healthy,
                200,
                int(voltage_v * 1000.0),
                int(current_a * 100.0),
                int(self._battery_pct),
                0,
                0,
                0,
                0,
                0,
                0,
            )
        elif name == "GPS_RAW_INT":
            fix = mavlink.GPS_FIX_TYPE_3D_FIX if self.gps_fix_ok else mavlink.GPS_FIX_TYPE_NO_FIX
            speed_cm_s = int(np.hypot(velocity_ned[0], velocity_ned[1]) * 100.0)
            mav.gps_raw_int_send(usec, fix, lat, lon, alt_mm, 80, 120, speed_cm_s, 65535, 14)
        elif name == "GLOBAL_POSITION_INT":
            mav.global_position_int_send(
                boot_ms,
                lat,
                lon,
                alt_mm,
                rel_mm,
                *(int(round(v * 100.0)) for v in velocity_ned),
                int(round(yaw_ned_deg * 100.0)) % 36000,
            )
        elif name == "LOCAL_POSITION_NED":
            mav.local_position_ned_send(boot_ms, *position_ned.tolist(), *velocity_ned.tolist())
        elif name in ("ATTITUDE", "ATTITUDE_QUATERNION"):
            roll, pitch = dyn.roll_pitch_rad()
            yaw = math.radians(yaw_ned_deg)
            yaw_rate = -dyn.yaw_rate_rad_s
            if name == "ATTITUDE":
                mav.attitude_send(boot_ms, roll, pitch, yaw, 0.0, 0.0, yaw_rate)
            else:
                mav.attitude_quaternion_send(
                    boot_ms, *_quaternion(roll, pitch, yaw), 0.0, 0.0, yaw_rate
                )
        elif name == "HOME_POSITION":
            mav.home_position_send(
                int(round(cfg.home_lat_deg * 1e7)),
                int(round(cfg.home_lon_deg * 1e7)),
                int(round(cfg.home_alt_amsl_m * 1000.0)),
                0.0,
                0.0,
                0.0,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
                usec,
            )
        elif name == "GPS_GLOBAL_ORIGIN":
            mav.gps_global_origin_send(
                int(round(cfg.home_lat_deg * 1e7)),
                int(round(cfg.home_lon_deg * 1e7)),
                int(round(cfg.home_alt_amsl_m * 1000.0)),
                usec,
            )
        elif name == "BATTERY_STATUS":
            cells_mv = [int(voltage_v * 250.0)] * 4 + [65535] * 6
            mav.battery_status_send(
                0,
                mavlink.MAV_BATTERY_FUNCTION_ALL,
                mavlink.MAV_BATTERY_TYPE_LIPO,
                32767,
                cells_mv,
                int(current_a * 100.0),
                -1,
                -1,
                int(self._battery_pct),
            )
        elif name == "EXTENDED_SYS_STATE":
            mav.extended_sys_state_send(mavlink.MAV_VTOL_STATE_UNDEFINED, int(self.landed_state))
        elif name == "ALTITUDE":
            z = float(dyn.position_W[2])
            amsl = cfg.home_alt_amsl_m + z
            mav.altitude_send(usec, amsl, amsl, -float(position_ned[2]), z, math.nan, z)
        elif name == "AUTOPILOT_VERSION":
            px4_v1_15 = (1 << 24) | (15 << 16) | (0 << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL
            mav.autopilot_version_send(
                _CAPABILITIES,
                px4_v1_15,
                px4_v1_15,
                0,
                0,
                [0] * 8,
                [0] * 8,
                [0] * 8,
                0,
                0,
                0x5EED_0000_0000_0001,
            )


def _descend(x: float, y: float, speed_m_s: float, yaw_rad: float) -> Setpoint:
    return Setpoint(np.array([x, y, math.nan]), np.array([0.0, 0.0, -speed_m_s]), yaw_rad)


def _param_name(raw: str | bytes) -> str:
    text = raw.decode(errors="replace") if isinstance(raw, bytes) else raw
    return text.rstrip("\x00")


def _quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the ZYX Euler angles (FRD body to NED)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )
