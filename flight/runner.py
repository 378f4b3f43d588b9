"""The mission runner: take off, then sense → map → plan → act at the control rate, land.

One asyncio loop drives any vehicle with the :class:`~outcrop.flight.vehicle.Vehicle`
methods (the MAVSDK :class:`outcrop.flight.link.VehicleLink`, or the simulator's
:class:`outcrop.flight.sim.lockstep.LockstepVehicle`, which steps it in simulated time) on
any :class:`~outcrop.flight.vehicle.Clock`.  Each tick (``control_rate_hz``,
20 Hz by default):

1. read the vehicle state;
2. if the depth sensor has a frame due, take it and fuse it into the map;
3. the supervisor's verdict (``outcrop.flight.supervisor``);
4. the set point: the navigator's (replanning as needed), or the brake point;
5. send it; record the tick; check for the goal, a crash, the timeout.

The loop latency is the wall-clock time from a frame's arrival (step 2) to its set point
going out (step 5): fusing, extracting, replanning and following.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.flight_result import FlightResult
from outcrop.flight.mission import Mission
from outcrop.flight.recording import FlightRecorder, TelemetryRow
from outcrop.flight.strategy import Command, Strategy
from outcrop.flight.supervisor import Supervisor, SupervisorConfig, Verdict
from outcrop.flight.vehicle import (
    ClearanceProbe,
    Clock,
    CrashProbe,
    DepthSource,
    LinkError,
    Vehicle,
    VehicleTelemetry,
)
from outcrop.planning.box_geometry import BoxGeometry

__all__ = ["FlightConfig", "fly_mission"]


@dataclass(frozen=True)
class FlightConfig:
    """Timing and tolerances of a flight.

    Attributes
    ----------
    control_rate_hz : float
        Set points per second (PX4 needs more than 2; 20 is MAVSDK's own rate).
    goal_tolerance_m : float
        A waypoint is reached within this distance [m].
    health_timeout_s, takeoff_timeout_s, land_timeout_s : float
        Longest waits for the vehicle [s].
    timeout_s : float or None
        Longest mission time after take-off [s]; None: 30 s + 3 × the legs' length over
        the strategy's cruise speed.
    land_at_end : bool
        Land at the last waypoint (else hover there).
    """

    control_rate_hz: float = 20.0
    goal_tolerance_m: float = 0.5
    health_timeout_s: float = 30.0
    takeoff_timeout_s: float = 30.0
    land_timeout_s: float = 60.0
    timeout_s: float | None = None
    land_at_end: bool = True
    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)


Progress = Callable[[str], None]


def print_progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


async def fly_mission(
    vehicle: Vehicle,
    clock: Clock,
    depth: DepthSource,
    navigator: Strategy,
    mission: Mission,
    config: FlightConfig | None = None,
    *,
    recorder: FlightRecorder | None = None,
    clearance_probe: ClearanceProbe | None = None,
    crash_probe: CrashProbe | None = None,
    progress: Progress | None = print_progress,
    tick_hook: Callable[[float], None] | None = None,
) -> FlightResult:
    """Fly ``mission``; never raises for what the vehicle does (see FlightResult.status).

    Parameters
    ----------
    clearance_probe : callable, optional
        Distance of a point to the true obstacle surfaces minus the vehicle radius (a
        simulated world's), for the summary's ``min_clearance_m``; without it the map's.
    crash_probe : callable, optional
        The simulator's crash report (None while flying).
    tick_hook : callable, optional
        Called with the mission time every tick (the link's watchdog is fed there).
    """
    cfg = config or FlightConfig()
    run = _Run(
        vehicle,
        clock,
        depth,
        navigator,
        mission,
        cfg,
        recorder,
        clearance_probe,
        crash_probe,
        progress,
        tick_hook,
    )
    return await run.fly()


class _Run:
    def __init__(
        self,
        vehicle: Vehicle,
        clock: Clock,
        depth: DepthSource,
        navigator: Strategy,
        mission: Mission,
        cfg: FlightConfig,
        recorder: FlightRecorder | None,
        clearance_probe: ClearanceProbe | None,
        crash_probe: CrashProbe | None,
        progress: Progress | None,
        tick_hook: Callable[[float], None] | None,
    ) -> None:
        self.vehicle, self.clock, self.depth, self.nav = vehicle, clock, depth, navigator
        self.mission, self.cfg, self.recorder = mission, cfg, recorder
        self.clearance_probe, self.crash_probe = clearance_probe, crash_probe
        self.progress, self.tick_hook = progress, tick_hook
        self.supervisor = Supervisor(navigator.bounds_min_W, navigator.bounds_max_W, cfg.supervisor)
        self.result = FlightResult("TIMEOUT", None)
        self.last_frame_s = -math.inf
        self.fuse_s = 0.0
        self.path_reason = "no plan yet"

    def _say(self, line: str) -> None:
        if self.progress is not None:
            self.progress(line)

    async def fly(self) -> FlightResult:
        r = self.result
        try:
            state = await self._take_off()
        except LinkError as exc:
            status = "LINK_LOST" if exc.result == "NO_AUTOPILOT" else "REFUSED"
            r.status, r.reason = status, str(exc)
            return r
        if state is None:
            return r
        try:
            await self._cruise(state)
        except LinkError as exc:
            r.status = "FAILSAFE" if exc.result == "STREAM_CUT" else "LINK_LOST"
            r.reason = (
                str(exc)
                if exc.result != "STREAM_CUT"
                else (
                    "the control loop stalled; the set point stream was cut so PX4's offboard-loss "
                    "failsafe took over"
                )
            )
        r.replans, r.fallbacks = self.nav.n_plans, self.nav.n_fallbacks
        r.failsafes = [e.to_json() for e in self.supervisor.events]
        r.min_clearance_m = self._min_clearance()
        return r

    async def _take_off(self) -> VehicleTelemetry | None:
        cfg, v = self.cfg, self.vehicle
        self._say("compiling the map and planner kernels (long only on a cold numba cache)")
        self.nav.warm_up()  # before take-off, so that no control tick waits for a compiler
        self._say("waiting for the vehicle to be healthy")
        await v.wait_healthy(cfg.health_timeout_s)
        state = await v.telemetry()
        self.home_W = np.asarray(state.position_W, dtype=np.float64).copy()
        self.legs = self.mission.legs(self.home_W)
        self.result.legs_W = self.legs
        refusal = self._refusal(self.legs)
        if refusal is not None:
            self.result.status, self.result.reason = "REFUSED", refusal
            return None
        altitude = float(self.legs[0, 2] - self.home_W[2])
        self._say(f"arming; taking off to {altitude:.1f} m")
        await v.arm()
        await v.takeoff(altitude, cfg.takeoff_timeout_s)
        state = await v.telemetry()
        await v.start_offboard(state.position_W, state.yaw_enu_rad)
        return state

    def _refusal(self, legs: NDArray[np.float64]) -> str | None:
        lo, hi = self.nav.bounds_min_W, self.nav.bounds_max_W
        for i, p in enumerate(legs):
            if np.any(p < lo) or np.any(p > hi):
                return (
                    f"waypoint {i} {p.tolist()} is outside the bounds {lo.tolist()}..{hi.tolist()}"
                )
            if self.clearance_probe is not None:
                d = self.clearance_probe(p)
                need = self.nav.config.clearance_m
                if d < need:
                    where = (
                        "inside an obstacle"
                        if d < -self.nav.config.vehicle_radius_m
                        else (
                            f"{d + self.nav.config.vehicle_radius_m:.2f} m from an obstacle surface"
                        )
                    )
                    return (
                        f"waypoint {i} {p.tolist()} is {where}; the vehicle needs radius "
                        f"{self.nav.config.vehicle_radius_m:g} m + clearance {need:g} m"
                    )
        return None

    def _timeout_s(self, start_W: NDArray[np.float64]) -> float:
        if self.cfg.timeout_s is not None:
            return self.cfg.timeout_s
        points = np.vstack([start_W, self.legs])
        length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
        return 30.0 + 3.0 * length / self.nav.cruise_speed_m_s

    async def _cruise(self, state: VehicleTelemetry) -> None:
        r, cfg, nav, clock = self.result, self.cfg, self.nav, self.clock
        dt = 1.0 / cfg.control_rate_hz
        t_start = clock.now()
        deadline = t_start + self._timeout_s(np.asarray(state.position_W))
        leg = 0
        nav.set_goal(self.legs[leg])
        next_tick = t_start
        last_say = -math.inf
        previous = np.asarray(state.position_W, dtype=np.float64).copy()
        while True:
            now = clock.now()
            if self.tick_hook is not None:
                self.tick_hook(now)
            state = await self.vehicle.telemetry()
            position = np.asarray(state.position_W, dtype=np.float64)
            r.distance_m += float(np.linalg.norm(position - previous))
            previous = position.copy()
            r.track_W.append(position.copy())
            frame_wall = self._sense(now, state)
            crash = self.crash_probe() if self.crash_probe is not None else None
            if crash is not None or (not state.is_armed):
                r.status = "CRASHED"
                r.reason = crash or "the vehicle disarmed in flight"
                r.time_s = now - t_start
                return
            command, verdict = self._decide(now, state, dt)
            if verdict in (Verdict.LAND, Verdict.RTL):
                r.status, r.reason, r.time_s = "FAILSAFE", self.supervisor.cause, now - t_start
                await self._end(verdict)
                return
            await self.vehicle.set_position_velocity(
                command.position_W, command.velocity_W, command.yaw_rad
            )
            if frame_wall is not None:
                r.latencies_s.append(time.perf_counter() - frame_wall)
            if self.recorder is not None:
                self.recorder.add_telemetry(
                    TelemetryRow(
                        now,
                        state.position_W,
                        state.velocity_W,
                        state.roll_rad,
                        state.pitch_rad,
                        state.yaw_enu_rad,
                        command.position_W,
                        state.flight_mode,
                    )
                )
            if nav.distance_to_goal(position) < cfg.goal_tolerance_m:
                leg += 1
                if leg == len(self.legs):
                    r.status, r.reason, r.time_s = "REACHED", None, now - t_start
                    self._say(f"{now - t_start:6.1f} s  REACHED the goal")
                    if cfg.land_at_end:
                        await self._end(Verdict.LAND)
                    return
                self._say(f"{now - t_start:6.1f} s  waypoint {leg} reached")
                nav.set_goal(self.legs[leg])
            if now >= deadline:
                r.status, r.time_s = "TIMEOUT", now - t_start
                r.reason = f"goal not reached within {deadline - t_start:.0f} s"
                await self._end(Verdict.LAND)
                return
            if now - last_say >= 1.0:
                last_say = now
                phase = "BRAKE" if verdict == Verdict.BRAKE else "CRUISE"
                self._say(
                    f"{now - t_start:6.1f} s  {phase:6s} {nav.distance_to_goal(position):6.1f} m "
                    f"to waypoint {leg + 1}/{len(self.legs)}  replans {nav.n_plans}"
                )
            next_tick += dt
            await clock.sleep_until(next_tick)

    def _sense(self, now: float, state: VehicleTelemetry) -> float | None:
        """Take and fuse a frame if one is due; its wall-clock arrival time, else None."""
        if not self.depth.due(now):
            return None
        frame = self.depth.capture(
            now, np.asarray(state.position_W), state.roll_rad, state.pitch_rad, state.yaw_enu_rad
        )
        if frame is None:
            return None
        arrival = time.perf_counter()
        self.nav.fuse(frame)
        self.fuse_s = time.perf_counter() - arrival
        self.last_frame_s = now
        if self.recorder is not None:
            self.recorder.add_frame(frame)
        return arrival

    def _decide(self, now: float, state: VehicleTelemetry, dt: float) -> tuple[Command, Verdict]:
        position = np.asarray(state.position_W, dtype=np.float64)
        velocity = np.asarray(state.velocity_W, dtype=np.float64)
        command = self.nav.update(now, position, velocity, state.yaw_enu_rad, dt)
        if command.plan is not None:
            self.result.plan_ms.append(command.plan.time_ms)
            if not command.path_ok:
                self.path_reason = f"{command.plan.status}: {command.plan.reason}"
            if self.recorder is not None:
                p = command.plan
                self.recorder.add_plan(
                    p.time_s,
                    p.start_W,
                    p.goal_W,
                    p.path_W,
                    p.status,
                    p.fallback,
                    p.time_ms,
                    p.reason,
                )
        n_events = len(self.supervisor.events)
        verdict = self.supervisor.check(
            now,
            position,
            velocity,
            state.battery_fraction,
            self.last_frame_s,
            self.fuse_s,
            command.path_ok,
            self.path_reason,
        )
        for event in self.supervisor.events[n_events:]:
            self._say(f"failsafe: {event.kind}: {event.cause}")
            if self.recorder is not None:
                self.recorder.add_event(event.time_s, event.kind, event.cause)
        if verdict == Verdict.BRAKE:
            self.nav.brake()
            stop = self.supervisor.stop_point_W
            assert stop is not None
            command = Command(stop, np.zeros(3), state.yaw_enu_rad, False)
        return command, verdict

    async def _end(self, verdict: Verdict) -> None:
        try:
            if verdict == Verdict.RTL:
                await self.vehicle.return_to_launch()
            else:
                self._say("landing")
                await self.vehicle.land(self.cfg.land_timeout_s)
        except LinkError as exc:
            self._say(f"landing: {exc}")

    def _min_clearance(self) -> float | None:
        if not self.result.track_W:
            return None
        track = np.array(self.result.track_W)
        if self.clearance_probe is not None:
            d = float(min(self.clearance_probe(p) for p in track))
            return d if math.isfinite(d) else None  # nothing to be near
        extractor = getattr(self.nav, "extractor", None)  # a map-building strategy's
        if extractor is None:
            return None
        boxes = extractor.boxes()
        if len(boxes.lo_W) == 0:
            return None
        geometry = BoxGeometry(boxes.lo_W, boxes.hi_W, reach_m=50.0)
        return float(np.min(geometry.signed_distance(track))) - self.nav.config.vehicle_radius_m
