"""What a ground station sends the simulated PX4, decoded: commands and offboard set points.

MAVLink is PX4 local NED; what comes out is world ENU (metres, yaw counter-clockwise from
east), converted with :mod:`outcrop.flight.ned`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import common as mavlink

from outcrop.flight.ned import ned2enu, yaw_enu_rad2ned_deg, yaw_ned_deg2enu_rad
from outcrop.flight.sim.dynamics import Setpoint

__all__ = ["decode_command", "decode_setpoint", "param_name"]

# type_mask bits of SET_POSITION_TARGET_LOCAL_NED: set = ignore that field.
_IGNORE_POS = (1, 2, 4)
_IGNORE_VEL = (8, 16, 32)
_IGNORE_YAW = 1024
_IGNORE_YAW_RATE = 2048


def decode_command(msg: Any) -> tuple[int, tuple[float, ...]]:
    """(MAV_CMD, its 7 parameters) of a COMMAND_LONG, a COMMAND_INT (x, y as floats) or a
    SET_MODE, which PX4 handles as MAV_CMD_DO_SET_MODE (base mode, main mode, sub mode)."""
    kind = msg.get_type()
    if kind == "SET_MODE":
        custom = int(msg.custom_mode)
        main_mode, sub_mode = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
        tail = (math.nan,) * 4
        return mavlink.MAV_CMD_DO_SET_MODE, (float(msg.base_mode), main_mode, sub_mode, *tail)
    params = (msg.param1, msg.param2, msg.param3, msg.param4)
    if kind == "COMMAND_LONG":
        return int(msg.command), (*params, msg.param5, msg.param6, msg.param7)
    return int(msg.command), (*params, float(msg.x), float(msg.y), msg.z)


def param_name(raw: str | bytes) -> str:
    """A MAVLink param_id as text, without its NUL padding."""
    text = raw.decode(errors="replace") if isinstance(raw, bytes) else raw
    return text.rstrip("\x00")


def decode_setpoint(msg: Any, yaw_rad: float) -> Setpoint | None:
    """World ENU set point of a SET_POSITION_TARGET_LOCAL_NED, honouring its type_mask.

    Parameters
    ----------
    msg : pymavlink SET_POSITION_TARGET_LOCAL_NED
        Frame LOCAL_NED (position, velocity) or BODY_NED (velocity forward, right, down;
        its position is ignored).
    yaw_rad : float
        Current ENU heading [rad], which rotates a BODY_NED velocity into the world.

    Returns
    -------
    Setpoint or None
        None for any other coordinate frame.
    """
    mask = int(msg.type_mask)
    frame = int(msg.coordinate_frame)
    if frame not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_NED):
        return None
    position_ned = _masked((msg.x, msg.y, msg.z), mask, _IGNORE_POS)
    velocity_ned = _masked((msg.vx, msg.vy, msg.vz), mask, _IGNORE_VEL)
    if frame == mavlink.MAV_FRAME_BODY_NED:
        heading_ned_rad = math.radians(float(yaw_enu_rad2ned_deg(yaw_rad)))
        cos_h, sin_h = math.cos(heading_ned_rad), math.sin(heading_ned_rad)
        forward, right = velocity_ned[0], velocity_ned[1]
        velocity_ned[0] = forward * cos_h - right * sin_h
        velocity_ned[1] = forward * sin_h + right * cos_h
        position_ned[:] = math.nan
    position_W = ned2enu(position_ned)
    velocity_W = ned2enu(velocity_ned)
    yaw_sp_rad: float | None = None
    yaw_rate_rad_s: float | None = None
    if not mask & _IGNORE_YAW and math.isfinite(msg.yaw):
        yaw_sp_rad = float(yaw_ned_deg2enu_rad(math.degrees(msg.yaw)))
    elif not mask & _IGNORE_YAW_RATE and math.isfinite(msg.yaw_rate):
        yaw_rate_rad_s = -float(msg.yaw_rate)  # NED clockwise -> ENU counter-clockwise
    return Setpoint(
        None if np.all(np.isnan(position_W)) else position_W,
        None if np.all(np.isnan(velocity_W)) else velocity_W,
        yaw_sp_rad,
        yaw_rate_rad_s,
    )


def _masked(
    values: tuple[float, float, float], mask: int, bits: tuple[int, ...]
) -> NDArray[np.float64]:
    """``values`` with the axes whose ignore bit is set in ``mask`` replaced by NaN."""
    return np.array(
        [v if not mask & bit else math.nan for v, bit in zip(values, bits, strict=True)]
    )
