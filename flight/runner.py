"""The mission runner: take off, then sense → map → plan → act at the control rate, land.

One asyncio loop drives any vehicle with the :class:`~outcrop.flight.vehicle.Vehicle`
methods (the MAVSDK :class:`outcrop.flight.link.VehicleLink`, or the simulator's
:class:`outcrop.flight.sim.lockstep.LockstepVehicle`, which steps it in simulated time) on
any :class:`~outcrop.flight.vehicle.Clock`.  Each tick (``control_rate_hz``,
20 Hz by default):

1. read the vehicle state;
2. take the depth frames due (a live sensor's since the last tick) and fuse them;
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

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.arrival import Arrival
from outcrop.flight.flight_config import ON_INTERRUPT, FlightConfig
from outcrop.flight.flight_result import FlightResult
from outcrop.flight.interruption import Interrupt, Interruptions, sigint_held
from outcrop.flight.landing import LandingRoute, end_flight
from outcrop.flight.mission import Mission, MissionError
from outcrop.flight.position_assist import PositionAssist
from outcrop.flight.recording import FlightRecorder, TelemetryRow
from outcrop.flight.strategy import Command, PlanEvent, Strategy
from outcrop.flight.supervisor import Supervisor, Verdict
from outcrop.flight.takeoff import LOST, refusal, take_off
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

__all__ = ["Interrupt", "fly_mission"]

Progress = Callable[[str], None]
MAX_FRAMES_PER_TICK = 8
_STALLED = (
    "the control loop stalled; the set point stream was cut so PX4's offboard-loss "
    "failsafe took over"
)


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
    interrupt: Interrupt | None = None,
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
    interrupt : callable, optional
        Asked every tick, and as often while waiting for the vehicle: a reason ends the
        flight as INTERRUPTED, the vehicle braked, then landed, returned or holding
        (``config.on_interrupt``); another while the flight ends cuts the ending short
        (``outcrop.flight.interruption``).
    """
    cfg = config or FlightConfig()
    run = _Run(
        vehicle, clock, depth, navigator, mission, cfg, recorder, clearance_probe, crash_probe,
        progress, tick_hook, interrupt,
    )  # fmt: skip
    return await run.fly()


class _Run:
    def __init__(
        self, vehicle: Vehicle, clock: Clock, depth: DepthSource, navigator: Strategy,
        mission: Mission, cfg: FlightConfig, recorder: FlightRecorder | None,
        clearance_probe: ClearanceProbe | None, crash_probe: CrashProbe | None,
        progress: Progress | None, tick_hook: Callable[[float], None] | None,
        interrupt: Interrupt | None,
    ) -> None:  # fmt: skip
        self.vehicle, self.clock, self.depth, self.nav = vehicle, clock, depth, navigator
        self.mission, self.cfg, self.recorder = mission, cfg, recorder
        self.clearance_probe, self.crash_probe = clearance_probe, crash_probe
        self.progress, self.tick_hook = progress, tick_hook
        self.stops = Interruptions(interrupt, self._say, cfg.control_rate_hz, clock.simulated)
        self.supervisor = Supervisor(navigator.bounds_min_W, navigator.bounds_max_W, cfg.supervisor,
                                     getattr(navigator, "floor_m", math.nan))  # fmt: skip
        self.assist = PositionAssist(
            cfg.assist_gain_1_s, cfg.assist_limit_m_s, cfg.drift_tau_s, cfg.drift_limit_m_s
        )
        self.result = FlightResult("TIMEOUT", None)
        self.last_frame_s, self.fuse_s = -math.inf, 0.0
        self.capture_s = 0.0  # the depth source's time for this tick's frame [s]
        self.path_reason, self.t_start = "no plan yet", 0.0
        self.leg = 0
        self.low_clearance_m: float | None = None  # the low clearance of the leg flown

    def _say(self, line: str) -> None:
        if self.progress is not None:
            self.progress(line)

    async def fly(self) -> FlightResult:
        r = self.result
        try:
            state = await self._take_off()
        except (LinkError, MissionError) as exc:  # a mission error: placing its waypoints
            status = "LINK_LOST" if getattr(exc, "result", "") in LOST else "REFUSED"
            r.status, r.reason = status, str(exc)
            return r
        if state is None:
            return r
        try:
            await self._cruise(state)
        except LinkError as exc:
            r.time_s = self.clock.now() - self.t_start
            cut = exc.result == "STREAM_CUT"
            r.status, r.reason = ("FAILSAFE", _STALLED) if cut else ("LINK_LOST", str(exc))
        finally:
            self.nav.close()
        r.replans, r.fallbacks = self.nav.n_plans, self.nav.n_fallbacks
        r.abandoned_plans = self.nav.n_abandoned
        r.failsafes = [{**e.to_json(), "time_s": round(e.time_s - self.t_start, 3)}
                       for e in self.supervisor.events]  # since take-off  # fmt: skip
        r.clearance_m, r.clearance_floor_m = self.nav.config.clearance_m, self.nav.floor_m
        self._measure_clearance()
        if r.track_W:
            r.goal_error_m = float(np.linalg.norm(r.track_W[-1] - self.legs[self.leg]))
        return r

    async def _take_off(self) -> VehicleTelemetry | None:
        cfg, v, r, nav = self.cfg, self.vehicle, self.result, self.nav
        self._say("compiling the map and planner kernels (long only on a cold numba cache)")
        nav.warm_up()  # before take-off, so that no control tick waits for a compiler
        with sigint_held():  # the planning process it starts leaves Ctrl-C to the flight
            nav.use_clock(self.clock.simulated)
        self._say("waiting for the vehicle to be healthy")
        _, why = await self.stops.unless(self._ready())
        if why is None:
            need = nav.config.clearance_m if nav.floor_m is None else nav.floor_m
            why_not = refusal(
                self.legs, nav.bounds_min_W, nav.bounds_max_W, nav.config.vehicle_radius_m,
                need, self.clearance_probe,
            )  # fmt: skip
            if why_not is not None:
                r.status, r.reason = "REFUSED", why_not
                return None
            why = self.stops()
        if why is not None:  # before take-off: nothing to land
            r.status, r.reason = "INTERRUPTED", f"{why} before take-off"
            return None
        altitude = float(self.legs[0, 2] - self.home_W[2])
        self._say(f"arming; taking off to {altitude:.1f} m")
        climb = take_off(v, altitude, cfg.takeoff_timeout_s, cfg.land_timeout_s)
        note, why = await self.stops.unless(climb)
        if why is not None:  # PX4 lands, returns or holds from where the climb got to
            self._interrupted(self.clock.now(), why, "during the take-off")
            await self._finish(self.clock, cfg.on_interrupt, None)
            return None
        if note is not None:
            self._say(note)
        state = await v.telemetry()
        await v.start_offboard(state.position_W, state.yaw_enu_rad)
        return state

    async def _ready(self) -> None:
        """Wait for the vehicle's health and its home; the legs from there."""
        v, timeout_s, r = self.vehicle, self.cfg.health_timeout_s, self.result
        await v.wait_healthy(timeout_s)
        self.home_W = r.home_W = np.array(await v.home_W(timeout_s), dtype=np.float64)
        on_globe = self.mission.waypoints_geodetic is not None
        try:  # its global part comes with the local one, if PX4 knows it (not without GPS)
            r.home_geodetic = await v.home_geodetic(timeout_s if on_globe else 1.0)
        except LinkError:
            if on_globe:
                raise
        self.legs = r.legs_W = self.mission.legs(self.home_W, r.home_geodetic)

    def _interrupted(self, now: float, why: str, when: str = "") -> None:
        """The flight is INTERRUPTED by ``why`` (``when``: in the cruise): said, recorded."""
        r, how = self.result, self.cfg.on_interrupt
        self.stops.heard = why
        r.status, r.reason = "INTERRUPTED", f"{' '.join((why, when)).strip()}: {ON_INTERRUPT[how]}"
        self._say(f"{'' if when else f'{now - self.t_start:6.1f} s  '}INTERRUPTED: {r.reason}")
        self._event(now, "INTERRUPTED", r.reason)

    async def _cruise(self, state: VehicleTelemetry) -> None:
        r, cfg, nav, clock = self.result, self.cfg, self.nav, self.clock
        dt = 1.0 / cfg.control_rate_hz
        self.t_start = t_start = clock.now()
        deadline = t_start + cfg.mission_time_s(
            state.position_W, self.legs, nav.bounds_min_W, nav.bounds_max_W, nav.cruise_speed_m_s
        )
        nav.set_goal(self.legs[self.leg])
        next_tick = t_start
        last_say = -math.inf
        last_sent: float | None = None
        arrival = Arrival(cfg.goal_tolerance_m, cfg.settle_speed_m_s, cfg.settle_s)
        previous = np.asarray(state.position_W, dtype=np.float64).copy()
        while True:
            now = clock.now()
            tick_wall, waited = time.perf_counter(), nav.planning_wait_s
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
            r.track_clearance_m.append(nav.path_clearance_m)
            if verdict in (Verdict.LAND, Verdict.RTL):
                r.status, r.reason, r.time_s = "FAILSAFE", self.supervisor.cause, now - t_start
                await self._finish(clock, "rtl" if verdict == Verdict.RTL else "land", None)
                return
            velocity = self.assist.velocity(
                now, command.position_W, command.velocity_W, position,
                np.asarray(state.velocity_W, dtype=np.float64),
            )  # fmt: skip
            await self.vehicle.set_position_velocity(command.position_W, velocity, command.yaw_rad)
            sent = time.perf_counter()
            paced = nav.planning_wait_s - waited  # lock-step's wait for the planner: not work
            r.tick_ms.append((sent - tick_wall - paced - self.capture_s) * 1e3)
            if last_sent is not None and not clock.simulated:
                r.tick_period_ms.append((sent - last_sent) * 1e3)
            last_sent = sent
            if frame_wall is not None:
                r.latencies_s.append(sent - frame_wall - paced)
            if self.recorder is not None:
                self.recorder.add_telemetry(TelemetryRow(
                    now, state.position_W, state.velocity_W, state.roll_rad, state.pitch_rad,
                    state.yaw_enu_rad, command.position_W, state.flight_mode,
                ))  # fmt: skip
            distance = nav.distance_to_goal(position)
            if self.leg == len(self.legs) - 1:  # the timers restart whenever it leaves
                speed = float(np.linalg.norm(state.velocity_W))
                if arrival.update(now, distance, speed):
                    r.status, r.time_s = "REACHED", now - t_start
                    r.reason = nav.goal_note
                    self._say(f"{now - t_start:6.1f} s  REACHED the goal")
                    if cfg.land_at_end:
                        await self._finish(clock, "land", position)
                    return
            elif distance < cfg.goal_tolerance_m:
                self.leg += 1
                self._say(f"{now - t_start:6.1f} s  waypoint {self.leg} reached")
                nav.set_goal(self.legs[self.leg])
                arrival.reset()
            if (unreachable := nav.unreachable(now)) is not None:
                r.status, r.reason, r.time_s = "UNREACHABLE", unreachable, now - t_start
                self._say(f"{now - t_start:6.1f} s  UNREACHABLE: {unreachable}")
                self._event(now, "UNREACHABLE", unreachable)
                await self._finish(clock, "land", position)
                return
            why = self.stops()
            if why is not None:
                r.time_s = now - t_start
                self._interrupted(now, why)
                await self._finish(clock, cfg.on_interrupt, position)
                return
            if now >= deadline:
                r.status, r.time_s = "TIMEOUT", now - t_start
                r.reason = f"goal not reached within {deadline - t_start:.0f} s"
                await self._finish(clock, "land", position)
                return
            if now - last_say >= 1.0:
                last_say = now
                phase = "BRAKE" if verdict == Verdict.BRAKE else "CRUISE"
                self._say(
                    f"{now - t_start:6.1f} s  {phase:6s} {nav.distance_to_goal(position):6.1f} m "
                    f"to waypoint {self.leg + 1}/{len(self.legs)}  replans {nav.n_plans}"
                )
            next_tick += dt
            await clock.sleep_until(next_tick)

    def _sense(self, now: float, state: VehicleTelemetry) -> float | None:
        """Take and fuse the frames due (a live sensor's since the last tick, at most
        MAX_FRAMES_PER_TICK); the wall-clock arrival of the last fused, else None."""
        self.capture_s = 0.0
        for e in self.depth.drain_events(now):  # a live sensor's faults and recoveries
            self._say(f"{e.time_s - self.t_start:6.1f} s  {e.kind}: {e.cause}")
            self._event(e.time_s, e.kind, e.cause)
        fused = None
        for _ in range(MAX_FRAMES_PER_TICK):  # a live sensor's since the last tick
            if not self.depth.due(now):
                break
            asked = time.perf_counter()
            frame = self.depth.capture(now, np.asarray(state.position_W), state.roll_rad,
                                       state.pitch_rad, state.yaw_enu_rad)  # fmt: skip
            arrival = time.perf_counter()
            self.capture_s += arrival - asked
            if frame is None:
                continue
            self.nav.fuse(frame)
            self.fuse_s, fused = time.perf_counter() - arrival, arrival
            self.last_frame_s = now
            if self.recorder is not None:
                self.recorder.add_frame(frame)
        return fused

    def _decide(self, now: float, state: VehicleTelemetry, dt: float) -> tuple[Command, Verdict]:
        position = np.asarray(state.position_W, dtype=np.float64)
        velocity = np.asarray(state.velocity_W, dtype=np.float64)
        command = self.nav.update(now, position, velocity, state.yaw_enu_rad, dt)
        if command.plan is not None:
            self.result.plan_ms.append(command.plan.time_ms)
            self._note_clearance(command.plan)
            if not command.path_ok:
                self.path_reason = f"{command.plan.status}: {command.plan.reason}"
            if self.recorder is not None:
                p = command.plan
                self.recorder.add_plan(
                    p.time_s, p.start_W, p.goal_W, p.path_W, p.status, p.fallback, p.time_ms,
                    p.reason,
                )  # fmt: skip
        n_events = len(self.supervisor.events)
        verdict = self.supervisor.check(
            now, position, velocity, state.battery_fraction, self.last_frame_s, self.fuse_s,
            command.path_ok, self.path_reason, getattr(self.nav, "mapped_clearance_m", math.nan),
        )  # fmt: skip
        for event in self.supervisor.events[n_events:]:
            self._say(f"failsafe: {event.kind}: {event.cause}")
            self._event(event.time_s, event.kind, event.cause)
        if verdict == Verdict.BRAKE:
            self.nav.brake()
            stop = self.supervisor.stop_point_W
            assert stop is not None
            command = Command(stop, np.zeros(3), state.yaw_enu_rad, False)
        return command, verdict

    def _event(self, time_s: float, kind: str, cause: str) -> None:
        if self.recorder is not None:
            self.recorder.add_event(time_s, kind, cause)

    def _note_clearance(self, plan: PlanEvent) -> None:
        """An event for each leg planned below the wanted clearance (when it starts)."""
        wanted = self.nav.config.clearance_m
        low = plan.clearance_m if plan.clearance_m < wanted - 0.01 else None
        if low is not None and (self.low_clearance_m is None or low < self.low_clearance_m - 0.05):
            self.result.low_clearance_legs += 1
            cause = f"planned to keep {low:.2f} m, below the wanted {wanted:.2f} m: {plan.reason}"
            self._say(f"low clearance: {cause}")
            self._event(plan.time_s, "LOW_CLEARANCE", cause)
        if not math.isnan(plan.clearance_m):
            self.low_clearance_m = low

    async def _finish(self, clock: Clock, how: str, position_W: NDArray[np.float64] | None) -> None:
        """End the flight ``how`` (``outcrop.flight.landing.end_flight``): landing by the
        strategy's landing route from ``position_W`` (beside rock, it does not drift onto
        it on the way down), braking there before RTL or hold; at once with None."""
        route = None if position_W is None else LandingRoute.stop(position_W)
        if how == "land" and position_W is not None:
            route = self.nav.landing_route(position_W, np.array(self.result.track_W).reshape(-1, 3))
        cfg = self.cfg
        ending = end_flight(
            self.vehicle, clock, how, route, cfg.control_rate_hz, self._say, cfg.land_timeout_s,
            self.assist, self.tick_hook, float(self.nav.bounds_min_W[2]),
        )  # fmt: skip
        if await self.stops.end(ending, self.vehicle, how, cfg.land_timeout_s, self.result):
            self._event(clock.now(), "INTERRUPTED", str(self.result.reason))
        crash = self.crash_probe() if self.crash_probe is not None else None
        if crash is not None and self.result.status != "CRASHED":  # on the way down
            self.result.status, self.result.reason = "CRASHED", f"{crash} ending the flight"

    def _measure_clearance(self) -> None:
        """The track's clearance, every tick: the smallest, and the time below the wanted."""
        r = self.result
        if not r.track_W:
            return
        track = np.array(r.track_W)
        if self.clearance_probe is not None:
            clearance = np.array([self.clearance_probe(p) for p in track])
        else:
            extractor = getattr(self.nav, "extractor", None)  # a map-building strategy's
            if extractor is None:
                return
            boxes = extractor.boxes()
            if len(boxes.lo_W) == 0:
                return
            geometry = BoxGeometry(boxes.lo_W, boxes.hi_W, reach_m=50.0)
            clearance = geometry.signed_distance(track) - self.nav.config.vehicle_radius_m
        r.record_clearance(clearance, self.nav.config.clearance_m, 1.0 / self.cfg.control_rate_hz)
