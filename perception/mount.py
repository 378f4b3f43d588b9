"""Where the depth sensor sits on the vehicle and where it looks: the mount file, and the
body pose (:func:`body_to_world`) it is composed with.

A mount file (``outcrop fly --mount FILE``, YAML or JSON) gives the sensor's position and
orientation in the body frame, in the axes the user measured them in::

    frame: FRD               # FRD (PX4's forward-right-down) or FLU (forward-left-up)
    position_m: [0.17, 0.0, -0.03]
    rpy_deg: [0.0, 10.0, 0.0]

- ``position_m``: the sensor's optical centre [m] from the body origin (the centre of
  gravity PX4 reports), along the frame's axes;
- ``rpy_deg``: roll, pitch, yaw [deg] of the sensor's looking direction about the frame's
  axes, applied yaw first (``R = Rz(yaw) Ry(pitch) Rx(roll)``, right-handed about that
  frame's axes); all zero is the default forward-looking sensor (it looks along body x,
  image up toward body up).  In FRD a positive pitch looks up (nose-up, as PX4 counts it)
  and a positive yaw to the right; in FLU the same physical tilts have the opposite sign.

Every key is optional (a missing file means the default mount: forward-looking at the
body origin); unknown keys, keys given twice, non-numbers, a position farther than
:data:`MAX_OFFSET_M` from the body or an angle beyond ±360° are :class:`MountError`, one
line naming the file and key.  :func:`load_mount` returns the ``cam2body`` pose (optical
frame x right, y down, z forward, in body FLU) that every frame is fused with, in
simulation as on an aircraft, and that the recording's ``sensor.json`` holds.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from outcrop import strict_json, strict_yaml

__all__ = [
    "FORWARD_CAM2BODY",
    "MAX_OFFSET_M",
    "MountError",
    "body_to_world",
    "load_mount",
    "mount_cam2body",
]

FORWARD_CAM2BODY = np.array(
    [[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
"""Optical frame of a forward-looking sensor at the body origin, in body FLU (4, 4)."""

MAX_OFFSET_M = 2.0
"""Farthest a sensor may sit from the body origin [m]."""
_KEYS = ("frame", "position_m", "rpy_deg")
_FRD_TO_FLU = np.diag([1.0, -1.0, -1.0])


class MountError(ValueError):
    """A mount file that cannot be used; the message is one line naming the key."""


def load_mount(path: str | Path) -> NDArray[np.float64]:
    """The ``cam2body`` (4, 4) of the mount file ``path``; MountError naming the problem."""
    p = Path(path)
    try:
        data = strict_yaml.read_document(p, 1_000_000, "mount file")
    except (strict_json.JsonInputError, strict_yaml.YamlInputError) as exc:
        raise MountError(str(exc)) from None
    try:
        return _from_dict(data)
    except MountError as exc:
        raise MountError(f"{p}: {exc}") from None


def mount_cam2body(position_m: Any, rpy_deg: Any, frame: str = "FLU") -> NDArray[np.float64]:
    """The ``cam2body`` (4, 4, optical frame in body FLU) of a sensor at ``position_m``
    turned by ``rpy_deg`` from forward-looking, both in ``frame`` axes (see the module)."""
    if frame not in ("FLU", "FRD"):
        raise MountError(f"frame: expected FLU or FRD, got {frame!r}")
    position = _vector(position_m, "position_m")
    angles = _vector(rpy_deg, "rpy_deg")
    if float(np.linalg.norm(position)) > MAX_OFFSET_M:
        raise MountError(
            f"position_m: {position.tolist()} is more than {MAX_OFFSET_M:g} m from the body origin"
        )
    if np.any(np.abs(angles) > 360.0):
        raise MountError(f"rpy_deg: {angles.tolist()}: each angle must be within ±360°")
    turn = body_to_world(np.zeros(3), *np.radians(angles))[:3, :3]  # Rz Ry Rx
    if frame == "FRD":  # the same physical offset and turn, expressed in FLU axes
        position, turn = _FRD_TO_FLU @ position, _FRD_TO_FLU @ turn @ _FRD_TO_FLU
    cam2body = np.eye(4)
    cam2body[:3, :3] = turn @ FORWARD_CAM2BODY[:3, :3]
    cam2body[:3, 3] = position
    return cam2body


def _from_dict(data: Any) -> NDArray[np.float64]:
    if not isinstance(data, dict):
        raise MountError(f"expected a mapping with keys {', '.join(_KEYS)}")
    unknown = [k for k in data if k not in _KEYS]
    if unknown:
        raise MountError(f"unknown key {str(unknown[0])!r} (known: {', '.join(_KEYS)})")
    return mount_cam2body(
        data.get("position_m", [0.0, 0.0, 0.0]),
        data.get("rpy_deg", [0.0, 0.0, 0.0]),
        data.get("frame", "FLU"),
    )


def _vector(value: Any, key: str) -> NDArray[np.float64]:
    ok = isinstance(value, list | tuple) and len(value) == 3
    if ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
        out = np.array(value, dtype=np.float64)
        if np.all(np.isfinite(out)):
            return out
    raise MountError(f"{key}: expected three numbers, got {value!r}")


def body_to_world(
    position_W: NDArray[np.float64], roll_rad: float, pitch_rad: float, yaw_rad: float
) -> NDArray[np.float64]:
    """Body (FLU) pose in world ENU, (4, 4), from position and ENU/FLU Euler angles."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    pose = np.eye(4)
    pose[:3, :3] = rz @ ry @ rx
    pose[:3, 3] = position_W
    return pose
