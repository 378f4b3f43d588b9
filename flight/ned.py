"""World ENU <-> PX4 local NED, the one place where the two frames meet.

World ENU: x east, y north, z up, metres; yaw counter-clockwise from east, radians.
PX4 local NED: north, east, down, metres; yaw clockwise from north, degrees.

Both frames share their origin (PX4's local origin, not necessarily home), so positions
and velocities convert by the same axis permutation ``(x, y, z)_ENU = (east, north,
-down)_NED`` (an involution), and yaw by ``yaw_ned_deg = 90 - degrees(yaw_enu_rad)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "attitude_quaternion_ned2enu_rad",
    "enu2ned",
    "ned2enu",
    "wrap_deg",
    "wrap_rad",
    "yaw_enu_rad2ned_deg",
    "yaw_ned_deg2enu_rad",
]


def _check_vectors(vectors: ArrayLike, name: str) -> NDArray[np.float64]:
    array = np.asarray(vectors, dtype=np.float64)
    if array.ndim == 0 or array.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (3,) or (N, 3), got shape {array.shape}")
    return array


def enu2ned(vectors_W: ArrayLike) -> NDArray[np.float64]:
    """Convert positions or velocities from world ENU to PX4 local NED.

    Parameters
    ----------
    vectors_W : array-like, shape (3,) or (N, 3)
        ``(x_m, y_m, z_m)`` (or ``m/s``) in world ENU.

    Returns
    -------
    ndarray, shape like the input, float64
        ``(north, east, down)`` in PX4 local NED, same unit.
    """
    array = _check_vectors(vectors_W, "vectors_W")
    return np.stack([array[..., 1], array[..., 0], -array[..., 2]], axis=-1)


def ned2enu(vectors_ned: ArrayLike) -> NDArray[np.float64]:
    """Convert positions or velocities from PX4 local NED to world ENU.

    Parameters
    ----------
    vectors_ned : array-like, shape (3,) or (N, 3)
        ``(north, east, down)`` in PX4 local NED, metres (or ``m/s``).

    Returns
    -------
    ndarray, shape like the input, float64
        ``(x, y, z)`` in world ENU, same unit.
    """
    array = _check_vectors(vectors_ned, "vectors_ned")
    return np.stack([array[..., 1], array[..., 0], -array[..., 2]], axis=-1)


def wrap_rad(angle_rad: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles to ``[-pi, pi)`` radians."""
    angle = np.asarray(angle_rad, dtype=np.float64)
    return np.asarray((angle + np.pi) % (2.0 * np.pi) - np.pi)


def wrap_deg(angle_deg: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles to ``[-180, 180)`` degrees."""
    angle = np.asarray(angle_deg, dtype=np.float64)
    return np.asarray((angle + 180.0) % 360.0 - 180.0)


def yaw_enu_rad2ned_deg(yaw_enu_rad: ArrayLike) -> NDArray[np.float64]:
    """Convert yaw from world ENU (counter-clockwise from east, rad) to NED (clockwise
    from north, deg), wrapped to ``[-180, 180)``.

    Parameters
    ----------
    yaw_enu_rad : array-like, any shape
        Heading in world ENU, radians (0 = facing east, pi/2 = facing north).

    Returns
    -------
    ndarray, same shape, float64
        Heading in PX4 NED, degrees (0 = facing north, 90 = facing east).
    """
    return wrap_deg(90.0 - np.degrees(np.asarray(yaw_enu_rad, dtype=np.float64)))


def yaw_ned_deg2enu_rad(yaw_ned_deg: ArrayLike) -> NDArray[np.float64]:
    """Convert yaw from NED (clockwise from north, deg) to world ENU (counter-clockwise
    from east, rad), wrapped to ``[-pi, pi)``.

    Parameters
    ----------
    yaw_ned_deg : array-like, any shape
        Heading in PX4 NED, degrees.

    Returns
    -------
    ndarray, same shape, float64
        Heading in world ENU, radians.
    """
    return wrap_rad(np.radians(90.0 - np.asarray(yaw_ned_deg, dtype=np.float64)))


def roll_pitch_frd_deg2flu_rad(roll_deg: float, pitch_deg: float) -> tuple[float, float]:
    """PX4 attitude (body FRD, degrees) → body FLU roll and pitch [rad].

    FRD → FLU is a half turn about x: roll keeps its sign (right wing down is positive in
    both), pitch flips (nose up is positive in FRD, negative about FLU's y axis, which
    points left).
    """
    return math.radians(roll_deg), -math.radians(pitch_deg)


def attitude_quaternion_ned2enu_rad(
    w: float, x: float, y: float, z: float
) -> tuple[float, float, float]:
    """PX4's attitude quaternion (body FRD → local NED, as in ``ATTITUDE_QUATERNION``) → body
    FLU roll, pitch and world ENU yaw [rad], the angles :class:`VehicleTelemetry` holds.

    The quaternion's Euler angles (Z-Y-X: yaw, pitch, roll, as PX4 defines them) are
    converted as the Euler telemetry is (:func:`roll_pitch_frd_deg2flu_rad`,
    :func:`yaw_ned_deg2enu_rad`)."""
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(n) and n > 0):
        return math.nan, math.nan, math.nan
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    roll_flu, pitch_flu = roll_pitch_frd_deg2flu_rad(math.degrees(roll), math.degrees(pitch))
    return roll_flu, pitch_flu, float(yaw_ned_deg2enu_rad(math.degrees(yaw)))
