"""Set-point scripts that probe how a vehicle answers offboard set points.

Each script is a set point as a function of time since the script started, relative to
where the vehicle hovered then (offset in world ENU metres, velocity feed-forward in m/s,
yaw offset in radians): position steps, a 90° corner and a curve flown with velocity
feed-forward (as the path follower streams them), stops from 1 and 2 m/s, and yaw steps
and a yaw sweep.  :mod:`outcrop.flight.bench.px4_response` flies them on PX4 SITL and
records the traces; the embedded simulator is checked against those traces.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["SCRIPTS", "Script", "ScriptSetpoint"]

START_S = 1.0
"""Every script holds the start point this long first [s]."""

ScriptSetpoint = tuple[NDArray[np.float64], NDArray[np.float64], float]
"""(position offset (3,) m, velocity feed-forward (3,) m/s, yaw offset rad)."""

_EAST = np.array([1.0, 0.0, 0.0])
_NORTH = np.array([0.0, 1.0, 0.0])
_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Script:
    """One set-point script: ``setpoint(t)`` for ``0 <= t <= duration_s``."""

    name: str
    duration_s: float
    setpoint: Callable[[float], ScriptSetpoint]


def _hold(offset: NDArray[np.float64], yaw: float = 0.0) -> ScriptSetpoint:
    return offset.astype(np.float64), np.zeros(3), yaw


def _step(t: float, offset: NDArray[np.float64], back_s: float | None = None) -> ScriptSetpoint:
    """The start point, then ``offset`` from START_S on (and the start again from back_s)."""
    stepped = START_S <= t and (back_s is None or t < back_s)
    return _hold(offset if stepped else np.zeros(3))


def _legs(
    t: float, speed_m_s: float, legs: list[tuple[NDArray[np.float64], float]]
) -> ScriptSetpoint:
    """A set point moving at ``speed_m_s`` along straight legs (direction, length) from
    START_S on, with the leg's velocity as feed-forward; it stops at the end."""
    offset = np.zeros(3)
    if t < START_S:
        return _hold(offset)
    travelled = (t - START_S) * speed_m_s
    for direction, length in legs:
        if travelled < length:
            return offset + direction * travelled, direction * speed_m_s, 0.0
        offset = offset + direction * length
        travelled -= length
    return _hold(offset)


def _arc(t: float, radius_m: float, speed_m_s: float, angle_rad: float) -> ScriptSetpoint:
    """Half a circle to the left, starting east-bound, at ``speed_m_s`` from START_S on."""
    swept = min(max(t - START_S, 0.0) * speed_m_s / radius_m, angle_rad)
    offset = radius_m * np.array([math.sin(swept), 1.0 - math.cos(swept), 0.0])
    moving = START_S <= t and swept < angle_rad
    velocity = (
        speed_m_s * np.array([math.cos(swept), math.sin(swept), 0.0]) if moving else np.zeros(3)
    )
    return offset, velocity, 0.0


def _yaw(t: float) -> ScriptSetpoint:
    """Yaw +90° at START_S, back at 4 s, then a sweep through 180° at 45°/s from 7 s."""
    if t < START_S:
        yaw = 0.0
    elif t < 4.0:
        yaw = math.pi / 2.0
    elif t < 7.0:
        yaw = 0.0
    else:
        yaw = min((t - 7.0) * math.radians(45.0), math.pi)
    return np.zeros(3), np.zeros(3), yaw


SCRIPTS: tuple[Script, ...] = (
    Script("step-north-5m", 9.0, lambda t: _step(t, 5.0 * _NORTH)),
    Script("step-up-down-2m", 13.0, lambda t: _step(t, 2.0 * _UP, back_s=7.0)),
    Script("corner-90-2ms", 11.0, lambda t: _legs(t, 2.0, [(_EAST, 5.0), (_NORTH, 5.0)])),
    Script("stop-from-1ms", 10.0, lambda t: _legs(t, 1.0, [(_EAST, 5.0)])),
    Script("stop-from-2ms", 10.0, lambda t: _legs(t, 2.0, [(_EAST, 8.0)])),
    Script("curve-r3m-1.5ms", 11.0, lambda t: _arc(t, 3.0, 1.5, math.pi)),
    Script("yaw-steps-sweep", 13.0, _yaw),
)
"""The scripts, in the order they are recorded."""
