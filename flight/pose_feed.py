"""MAVSDK's position and attitude streams into a :class:`~outcrop.flight.pose_history.PoseHistory`.

Each sample is stamped with the host's monotonic clock when it arrives (over a loopback or
a companion computer's serial link that is within a few milliseconds of PX4's own time),
the clock the live sensors stamp their frames with.  The telemetry plugin is passed in,
so this module does not import ``mavsdk`` (:mod:`outcrop.flight.link` does).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any

from outcrop.flight.ned import attitude_quaternion_ned2enu_rad, ned2enu
from outcrop.flight.pose_history import PoseHistory

__all__ = ["POSE_RATE_HZ", "feed_pose_history"]

POSE_RATE_HZ = 50.0
"""Position and attitude telemetry rate asked of PX4 when frames are placed by time [Hz]."""


async def feed_pose_history(
    telemetry: Any, history: PoseHistory, clock: Callable[[], float] = time.monotonic
) -> None:
    """Feed ``history`` from ``telemetry`` (MAVSDK's ``TelemetryAsync``) until cancelled."""

    async def positions() -> None:
        async for sample in telemetry.subscribe_position_velocity_ned():
            p = sample.position
            history.add_position(clock(), ned2enu((p.north_m, p.east_m, p.down_m)))

    async def attitudes() -> None:
        async for q in telemetry.subscribe_attitude_quaternion():
            history.add_attitude(clock(), *attitude_quaternion_ned2enu_rad(q.w, q.x, q.y, q.z))

    await asyncio.gather(positions(), attitudes())
