"""The MAVLink side of the simulated PX4 vehicle: the UDP link and telemetry encoding.

:class:`TelemetryLink` owns the vehicle's loopback UDP socket (it sends to one ground
station address, ``udpout``) and the pymavlink encoder. It reads the vehicle's state
through :class:`~outcrop.flight.sim.state.VehicleState` and sends each telemetry stream at
its own rate, in simulation time; the PX4 behaviour lives in :mod:`outcrop.flight.sim.px4`,
the decoding of what arrives in :mod:`outcrop.flight.sim.commands`.

Frames: the state is world ENU (metres, yaw counter-clockwise from east) and is converted
to PX4 local NED here, whose origin is the world origin (``GeodeticOrigin``), not
necessarily home.
"""

from __future__ import annotations

import math
import socket
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from outcrop.flight.ned import enu2ned, yaw_enu_rad2ned_deg
from outcrop.flight.sim.commands import param_name
from outcrop.flight.sim.dynamics import PointMassQuad
from outcrop.flight.sim.state import GeodeticOrigin, VehicleState

__all__ = ["DEFAULT_RATES_HZ", "TelemetryLink", "message_name", "telemetry_command"]

# Telemetry streams: message name -> default rate [Hz] (close to PX4's on a UDP link).
DEFAULT_RATES_HZ = {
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
_PX4_V1_15 = (1 << 24) | (15 << 16) | (0 << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL
def message_name(msg_id: int) -> str | None:
    """Name of a message the vehicle can send (e.g. ``"HOME_POSITION"``), None if unknown."""
    return _NAME_BY_ID.get(msg_id)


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


class TelemetryLink:
    """The vehicle's MAVLink 2 UDP link: receives, replies and streams telemetry.

    Parameters
    ----------
    gcs_address : (host, port)
        Where the ground station listens (MAVSDK ``udpin``).
    system_id, component_id : int
        MAVLink source ids of the vehicle.
    origin : GeodeticOrigin
        Geodetic coordinates of the world ENU origin.
    """

    def __init__(
        self,
        gcs_address: tuple[str, int],
        system_id: int,
        component_id: int,
        origin: GeodeticOrigin,
    ) -> None:
        self.origin = origin
        self.system_id = system_id
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.setblocking(False)
        self.mav = mavlink.MAVLink(
            _UdpWriter(self._sock, gcs_address), srcSystem=system_id, srcComponent=component_id
        )
        self.mav.robust_parsing = True
        self._periods_s = {name: 1.0 / hz for name, hz in DEFAULT_RATES_HZ.items()}
        self._next_send_s = dict.fromkeys(self._periods_s, 0.0)

    @property
    def local_address(self) -> tuple[str, int]:
        """(host, port) of the vehicle's own UDP socket (where it receives)."""
        host, port = self._sock.getsockname()
        return str(host), int(port)

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()

    def receive(self) -> list[Any]:
        """Every MAVLink message waiting on the socket (pymavlink message objects)."""
        messages: list[Any] = []
        while True:
            try:
                data = self._sock.recv(65535)
            except OSError:  # BlockingIOError: nothing more waiting
                return messages
            try:
                messages.extend(self.mav.parse_buffer(data) or [])
            except mavlink.MAVError:
                continue

    def set_interval(self, name: str, interval_us: float, now_s: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL: 0 = default rate, < 0 = off, else the period [us].
        False when ``name`` is not a stream."""
        if name not in self._periods_s:
            return False
        if interval_us == 0:
            self._periods_s[name] = 1.0 / DEFAULT_RATES_HZ[name]
        elif interval_us < 0:
            self._periods_s[name] = math.inf
        else:
            self._periods_s[name] = interval_us * 1e-6
        self._next_send_s[name] = now_s
        return True

    def send_due(self, state: VehicleState) -> None:
        """Send every stream whose next send time has come."""
        now_s = state.time_s
        for name, period_s in self._periods_s.items():
            if now_s >= self._next_send_s[name] and math.isfinite(period_s):
                self.send(name, state)
                self._next_send_s[name] = max(self._next_send_s[name] + period_s, now_s)

    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT, cut to its 50 bytes."""
        self.mav.statustext_send(severity, text.encode()[:50])

    def ack(self, msg: Any, command: int, result: int) -> None:
        """COMMAND_ACK of ``command`` with ``result`` (MAV_RESULT) to the sender of ``msg``."""
        self.mav.command_ack_send(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )

    def answer(self, msg: Any, now_s: float, params: dict[str, float]) -> None:
        """Reply to PING, TIMESYNC, PARAM_REQUEST_READ and PARAM_REQUEST_LIST; ignore the
        rest. ``now_s`` is the simulation time [s], ``params`` the vehicle's parameters."""
        kind = msg.get_type()
        for_me = int(getattr(msg, "target_system", 0)) in (0, self.system_id)
        if kind == "PING" and msg.target_system == 0:
            self.mav.ping_send(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent())
        elif kind == "TIMESYNC" and msg.tc1 == 0:
            self.mav.timesync_send(int(now_s * 1e9) + 1, msg.ts1)
        elif kind == "PARAM_REQUEST_READ" and for_me:
            names = list(params)
            name = param_name(msg.param_id)
            if 0 <= msg.param_index < len(names):
                name = names[msg.param_index]
            self.send_param(params, name)
        elif kind == "PARAM_REQUEST_LIST" and for_me:
            for name in params:
                self.send_param(params, name)

    def send_param(self, params: dict[str, float], name: str) -> None:
        """PARAM_VALUE of ``name``; nothing for an unknown parameter (as PX4)."""
        names = list(params)
        if name in params:
            self.mav.param_value_send(
                name.encode(),
                params[name],
                mavlink.MAV_PARAM_TYPE_REAL32,
                len(names),
                names.index(name),
            )

    def send(self, name: str, state: VehicleState) -> None:
        """Encode and send one message by name (a stream or an on-request message)."""
        getattr(self, f"_send_{name.lower()}")(state)

    # ------------------------------------------------------------------ encoders
    def _send_heartbeat(self, state: VehicleState) -> None:
        base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if state.armed:
            base_mode |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        system_state = mavlink.MAV_STATE_ACTIVE if state.armed else mavlink.MAV_STATE_STANDBY
        if state.crash is not None:
            system_state = mavlink.MAV_STATE_EMERGENCY
        self.mav.heartbeat_send(
            mavlink.MAV_TYPE_QUADROTOR,
            mavlink.MAV_AUTOPILOT_PX4,
            base_mode,
            int(state.mode),
            system_state,
        )

    def _send_sys_status(self, state: VehicleState) -> None:
        healthy = _SENSORS if state.gps_fix_ok else _SENSORS & ~mavlink.MAV_SYS_STATUS_SENSOR_GPS
        if state.crash is None and state.gps_fix_ok:
            healthy |= mavlink.MAV_SYS_STATUS_PREARM_CHECK
        present = _SENSORS | mavlink.MAV_SYS_STATUS_PREARM_CHECK
        voltage_v, current_a = _battery(state)
        self.mav.sys_status_send(
            present,
            present,
            healthy,
            200,
            int(voltage_v * 1000.0),
            int(current_a * 100.0),
            int(state.battery_pct),
            *(0,) * 6,
        )

    def _send_gps_raw_int(self, state: VehicleState) -> None:
        fix = mavlink.GPS_FIX_TYPE_3D_FIX if state.gps_fix_ok else mavlink.GPS_FIX_TYPE_NO_FIX
        lat, lon, alt_mm = self.origin.to_geodetic(state.dynamics.position_W)
        velocity_W = state.dynamics.velocity_W
        speed_cm_s = int(np.hypot(velocity_W[0], velocity_W[1]) * 100.0)
        self.mav.gps_raw_int_send(
            _usec(state), fix, lat, lon, alt_mm, 80, 120, speed_cm_s, 65535, 14
        )

    def _send_global_position_int(self, state: VehicleState) -> None:
        dyn = state.dynamics
        lat, lon, alt_mm = self.origin.to_geodetic(dyn.position_W)
        relative_mm = int(round((dyn.position_W[2] - state.home_W[2]) * 1000.0))
        yaw_ned_deg = float(yaw_enu_rad2ned_deg(dyn.yaw_rad))
        self.mav.global_position_int_send(
            _boot_ms(state),
            lat,
            lon,
            alt_mm,
            relative_mm,
            *(int(round(v * 100.0)) for v in enu2ned(dyn.velocity_W)),
            int(round(yaw_ned_deg * 100.0)) % 36000,
        )

    def _send_local_position_ned(self, state: VehicleState) -> None:
        dyn = state.dynamics
        self.mav.local_position_ned_send(
            _boot_ms(state), *enu2ned(dyn.position_W).tolist(), *enu2ned(dyn.velocity_W).tolist()
        )

    def _send_attitude(self, state: VehicleState) -> None:
        roll, pitch, yaw, yaw_rate = _attitude_frd(state.dynamics)
        self.mav.attitude_send(_boot_ms(state), roll, pitch, yaw, 0.0, 0.0, yaw_rate)

    def _send_attitude_quaternion(self, state: VehicleState) -> None:
        roll, pitch, yaw, yaw_rate = _attitude_frd(state.dynamics)
        self.mav.attitude_quaternion_send(
            _boot_ms(state), *_quaternion(roll, pitch, yaw), 0.0, 0.0, yaw_rate
        )

    def _send_home_position(self, state: VehicleState) -> None:
        lat, lon, alt_mm = self.origin.to_geodetic(state.home_W)
        home_ned = enu2ned(state.home_W).tolist()
        self.mav.home_position_send(
            lat, lon, alt_mm, *home_ned, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, _usec(state)
        )

    def _send_gps_global_origin(self, state: VehicleState) -> None:
        lat, lon, alt_mm = self.origin.to_geodetic(np.zeros(3))
        self.mav.gps_global_origin_send(lat, lon, alt_mm, _usec(state))

    def _send_battery_status(self, state: VehicleState) -> None:
        voltage_v, current_a = _battery(state)
        cells_mv = [int(voltage_v * 250.0)] * 4 + [65535] * 6
        self.mav.battery_status_send(
            0,
            mavlink.MAV_BATTERY_FUNCTION_ALL,
            mavlink.MAV_BATTERY_TYPE_LIPO,
            32767,
            cells_mv,
            int(current_a * 100.0),
            -1,
            -1,
            int(state.battery_pct),
        )

    def _send_extended_sys_state(self, state: VehicleState) -> None:
        self.mav.extended_sys_state_send(mavlink.MAV_VTOL_STATE_UNDEFINED, int(state.landed_state))

    def _send_altitude(self, state: VehicleState) -> None:
        z = float(state.dynamics.position_W[2])
        amsl = self.origin.alt_amsl_m + z
        relative = z - float(state.home_W[2])
        self.mav.altitude_send(_usec(state), amsl, amsl, z, relative, math.nan, z)

    def _send_autopilot_version(self, state: VehicleState) -> None:
        self.mav.autopilot_version_send(
            _CAPABILITIES,
            _PX4_V1_15,
            _PX4_V1_15,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0,
            0,
            0x5EED_0000_0000_0001,
        )


def telemetry_command(
    link: TelemetryLink | None, command: int, params: tuple[float, ...], state: VehicleState
) -> int | None:
    """MAV_RESULT of a command about telemetry, carried out on ``link``.

    REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES and GET_HOME_POSITION send the message
    once; SET_MESSAGE_INTERVAL changes a stream's rate. Without a link (None) the result is
    the same and nothing is sent. None for any other command.
    """
    if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
        name = message_name(int(params[0]))
        if name not in DEFAULT_RATES_HZ:
            return mavlink.MAV_RESULT_DENIED
        if link is not None:
            link.set_interval(name, params[1], state.time_s)
        return mavlink.MAV_RESULT_ACCEPTED
    if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
        name = message_name(int(params[0]))
    elif command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        name = "AUTOPILOT_VERSION"
    elif command == mavlink.MAV_CMD_GET_HOME_POSITION:
        name = "HOME_POSITION"
    else:
        return None
    if name is None:
        return mavlink.MAV_RESULT_DENIED
    if link is not None:
        link.send(name, state)
    return mavlink.MAV_RESULT_ACCEPTED


def _boot_ms(state: VehicleState) -> int:
    return int(state.time_s * 1000.0) & 0xFFFFFFFF


def _usec(state: VehicleState) -> int:
    return int(state.time_s * 1e6)


def _battery(state: VehicleState) -> tuple[float, float]:
    """(voltage [V], current [A]) of the 4S pack."""
    return 14.0 + 2.8 * state.battery_pct / 100.0, 12.0 if state.armed else 0.5


def _attitude_frd(dyn: PointMassQuad) -> tuple[float, float, float, float]:
    """(roll, pitch, yaw, yaw rate) [rad, rad/s] of body FRD in NED, as ATTITUDE sends."""
    roll, pitch = dyn.roll_pitch_rad()
    yaw = math.radians(float(yaw_enu_rad2ned_deg(dyn.yaw_rad)))
    return roll, pitch, yaw, -dyn.yaw_rate_rad_s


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
