"""A flight over MAVSDK: connect to the vehicle's URL and fly a mission, the set-point
watchdog fed every tick; what ``outcrop fly`` and the PX4 flight bench share."""

from __future__ import annotations

from outcrop.flight.flight_config import FlightConfig
from outcrop.flight.flight_result import FlightResult
from outcrop.flight.interruption import unless_interrupted
from outcrop.flight.link import VehicleLink
from outcrop.flight.mission import Mission
from outcrop.flight.pose_history import PoseHistory
from outcrop.flight.recording import FlightRecorder
from outcrop.flight.runner import Interrupt, Progress, fly_mission, print_progress
from outcrop.flight.strategy import Strategy
from outcrop.flight.vehicle import ClearanceProbe, Clock, CrashProbe, DepthSource, LinkError

__all__ = ["WATCHDOG_S", "fly_over_link"]

WATCHDOG_S = 0.5
"""A control loop silent this long has its set-point stream cut (PX4's offboard-loss
failsafe then takes over) [s]."""


async def fly_over_link(
    url: str,
    connect_timeout_s: float,
    clock: Clock,
    depth: DepthSource,
    navigator: Strategy,
    mission: Mission,
    config: FlightConfig,
    *,
    recorder: FlightRecorder | None = None,
    clearance_probe: ClearanceProbe | None = None,
    crash_probe: CrashProbe | None = None,
    interrupt: Interrupt | None = None,
    progress: Progress | None = print_progress,
    pose_history: PoseHistory | None = None,
) -> FlightResult:
    """Connect MAVSDK to ``url`` and fly ``mission`` (see :func:`fly_mission`); LINK_LOST
    when nobody answers within ``connect_timeout_s``, INTERRUPTED when ``interrupt`` says
    so meanwhile.  ``pose_history``, when given, is fed from PX4's position and attitude
    streams (a live sensor's frames are placed by it)."""
    connecting = VehicleLink.connect(url, connect_timeout_s)
    try:
        link, why = await unless_interrupted(
            connecting, interrupt or _never, 1.0 / config.control_rate_hz
        )
    except LinkError as exc:
        return FlightResult("LINK_LOST", str(exc))
    if link is None:
        return FlightResult("INTERRUPTED", f"{why} before take-off")

    def tick(_now_s: float) -> None:  # the watchdog runs from the first offboard tick on
        if link.watchdog_running:
            link.feed()
        else:
            link.start_watchdog(WATCHDOG_S)

    try:
        if pose_history is not None:
            await link.track_poses(pose_history)
        return await fly_mission(
            link, clock, depth, navigator, mission, config, recorder=recorder,
            clearance_probe=clearance_probe, crash_probe=crash_probe, progress=progress,
            tick_hook=tick, interrupt=interrupt,
        )  # fmt: skip
    finally:
        await link.close()


def _never() -> None:
    """No interrupt."""
