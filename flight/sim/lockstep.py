"""The simulated vehicle driven in simulated time, in process: fast, deterministic flights.

:class:`LockstepVehicle` has the methods of :class:`outcrop.flight.link.VehicleLink` that the
mission runner uses, and is its clock too: waiting means stepping the simulator.  Commands
and set points are the same MAVLink messages MAVSDK would send (COMMAND_LONG,
SET_POSITION_TARGET_LOCAL_NED), handed to the simulator's own message handler, so the
simulated PX4 behaves exactly as it does on the UDP link; telemetry is the simulator's
true state.  The benchmark and most flight tests fly it
(:func:`outcrop.flight.bench.lockstep_flight.fly_scene_lockstep`); ``outcrop fly`` flies the
simulator through MAVSDK on loopback instead.

A set point computed at one control tick reaches the simulated vehicle at the next one
(one tick of latency, at least what the compute time costs a real companion computer).
"""

from __future__ import annotations

import asyncio
import math
import socket
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pymavlink.dialects.v20 import common as mavlink

from outcrop.flight.ned import enu2ned, yaw_enu_rad2ned_deg
from outcrop.flight.sim.state import GeodeticOrigin, LandedState, Px4Mode, SimVehicleConfig
from outcrop.flight.sim.vehicle import SimVehicle
from outcrop.flight.vehicle import (
    ClearanceProbe,
    CrashProbe,
    GeodeticPoint,
    LinkError,
    TakeoffWatch,
    VehicleTelemetry,
)
from outcrop.planning.scene import Scene

__all__ = [
    "LockstepVehicle",
    "SimClock",
    "free_udp_port",
    "scene_clearance",
    "sim_config_for",
    "sim_crash_probe",
]

_MODE_NAMES = {
    Px4Mode.AUTO_LOITER: "HOLD",
    Px4Mode.AUTO_TAKEOFF: "TAKEOFF",
    Px4Mode.AUTO_LAND: "LAND",
    Px4Mode.AUTO_RTL: "RETURN_TO_LAUNCH",
    Px4Mode.OFFBOARD: "OFFBOARD",
    Px4Mode.POSCTL: "POSCTL",
}
_LANDED_NAMES = {
    LandedState.ON_GROUND: "ON_GROUND",
    LandedState.IN_AIR: "IN_AIR",
    LandedState.TAKEOFF: "TAKING_OFF",
    LandedState.LANDING: "LANDING",
}
_RESULTS = {
    mavlink.MAV_RESULT_ACCEPTED: "SUCCESS",
    mavlink.MAV_RESULT_DENIED: "COMMAND_DENIED",
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "COMMAND_DENIED",
    mavlink.MAV_RESULT_UNSUPPORTED: "UNSUPPORTED",
    mavlink.MAV_RESULT_FAILED: "FAILED",
}
# POSITION_TARGET_TYPEMASK: position, velocity and yaw used; acceleration and yaw rate not
_POS_VEL_YAW_MASK = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


class LockstepVehicle:
    """A :class:`SimVehicle` stepped by whoever waits on it.

    Parameters
    ----------
    sim : SimVehicle
        Usually built with ``link_enabled=False``.
    dt_s : float
        Simulation step [s].
    """

    def __init__(self, sim: SimVehicle, dt_s: float = 0.01) -> None:
        self.sim = sim
        self.dt_s = dt_s
        self._pending: mavlink.MAVLink_message | None = None

    # ------------------------------------------------------------------ clock
    simulated = True

    def now(self) -> float:
        return self.sim.time_s

    async def sleep_until(self, time_s: float) -> None:
        """Step the simulator until ``time_s``; the pending set point goes out first.  The
        event loop gets a turn (whoever watches the flight, e.g. for an interrupt)."""
        if self._pending is not None:
            self.sim.deliver(self._pending)
            self._pending = None
        while self.sim.time_s < time_s - 1e-9:
            self.sim.step(self.dt_s)
        await asyncio.sleep(0)

    async def _wait(self, what: str, timeout_s: float, done: Callable[[], bool]) -> None:
        """Step the simulator until ``done()``, giving the event loop a turn each step (a
        wait can be cancelled); LinkError ``"TIMEOUT"`` after ``timeout_s``."""
        deadline = self.sim.time_s + timeout_s
        while not done():
            if self.sim.time_s >= deadline:
                raise LinkError(f"{what}: not done within {timeout_s:g} s", "TIMEOUT")
            self.sim.step(self.dt_s)
            await asyncio.sleep(0)

    # ------------------------------------------------------------------ commands
    def _command(self, what: str, command: int, *params: float) -> None:
        p = (list(params) + [0.0] * 7)[:7]
        msg = mavlink.MAVLink_command_long_message(1, 1, command, 0, *p)
        result = self.sim.deliver(msg)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            name = _RESULTS.get(int(result or -1), f"RESULT_{result}")
            raise LinkError(f"{what} failed: {name}", name)

    def _set_mode(self, what: str, mode: Px4Mode) -> None:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        main, sub = (int(mode) >> 16) & 0xFF, (int(mode) >> 24) & 0xFF
        self._command(what, mavlink.MAV_CMD_DO_SET_MODE, base, main, sub)

    async def wait_healthy(self, timeout_s: float) -> None:
        try:
            await self._wait("health", timeout_s, lambda: self.sim.gps_fix_ok)
        except LinkError:
            raise LinkError(
                f"vehicle not healthy within {timeout_s:g} s: not OK: global position",
                "NOT_HEALTHY",
            ) from None

    async def arm(self) -> None:
        self._command("arm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)

    async def disarm(self) -> None:
        self._command("disarm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)

    async def takeoff(self, altitude_m: float, timeout_s: float) -> bool:
        amsl = self.sim.config.home_alt_amsl_m + altitude_m
        nan = math.nan
        self._command("takeoff", mavlink.MAV_CMD_NAV_TAKEOFF, nan, 0, 0, nan, nan, nan, amsl)

        watch = TakeoffWatch(altitude_m)
        await self._wait(f"take-off to {altitude_m:.2f} m", timeout_s, lambda: self._done(watch))
        return watch.off_height

    def _done(self, watch: TakeoffWatch) -> bool:
        return watch.done(self.sim.time_s, self._telemetry())

    async def land(self, timeout_s: float) -> None:
        self._command("land", mavlink.MAV_CMD_NAV_LAND)
        await self._wait(
            "landing", timeout_s, lambda: self.sim.snapshot().landed_state == LandedState.ON_GROUND
        )

    async def return_to_launch(self) -> None:
        self._command("return to launch", mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)

    async def hold(self) -> None:
        self._set_mode("hold", Px4Mode.AUTO_LOITER)

    async def start_offboard(self, position_W: ArrayLike, yaw_enu_rad: float) -> None:
        await self.set_position_velocity(position_W, np.zeros(3), yaw_enu_rad)
        self.sim.deliver(self._pending)
        self._pending = None
        self._set_mode("start offboard", Px4Mode.OFFBOARD)

    async def set_position_velocity(
        self, position_W: ArrayLike, velocity_W: ArrayLike, yaw_enu_rad: float
    ) -> None:
        n, e, d = enu2ned(np.asarray(position_W, dtype=np.float64))
        vn, ve, vd = enu2ned(np.asarray(velocity_W, dtype=np.float64))
        yaw = math.radians(float(yaw_enu_rad2ned_deg(yaw_enu_rad)))
        self._pending = mavlink.MAVLink_set_position_target_local_ned_message(
            int(self.sim.time_s * 1000),
            1,
            1,
            mavlink.MAV_FRAME_LOCAL_NED,
            _POS_VEL_YAW_MASK,
            n,
            e,
            d,
            vn,
            ve,
            vd,
            0.0,
            0.0,
            0.0,
            yaw,
            0.0,
        )

    # ------------------------------------------------------------------ telemetry
    async def home_W(self, timeout_s: float) -> NDArray[np.float64]:
        """The simulated PX4's home (its spawn point), world ENU [m]."""
        return self.sim.home_W.copy()

    async def home_geodetic(self, timeout_s: float) -> GeodeticPoint:
        """The simulated PX4's home on the globe, as its HOME_POSITION gives it over MAVLink
        (latitude and longitude in steps of 1e-7 deg, altitude AMSL in mm)."""
        c = self.sim.config
        origin = GeodeticOrigin(c.home_lat_deg, c.home_lon_deg, c.home_alt_amsl_m)
        lat_e7, lon_e7, alt_mm = origin.to_geodetic(self.sim.home_W)
        return GeodeticPoint(lat_e7 / 1e7, lon_e7 / 1e7, alt_mm / 1e3)

    async def telemetry(self) -> VehicleTelemetry:
        return self._telemetry()

    def _telemetry(self) -> VehicleTelemetry:
        s = self.sim.snapshot()
        return VehicleTelemetry(
            position_W=s.position_W,
            velocity_W=s.velocity_W,
            roll_rad=s.roll_rad,
            pitch_rad=s.pitch_rad,
            yaw_enu_rad=s.yaw_rad,
            flight_mode=_MODE_NAMES.get(s.mode, s.mode.name),
            is_armed=s.armed,
            is_in_air=s.landed_state not in (LandedState.ON_GROUND, LandedState.UNDEFINED),
            landed_state=_LANDED_NAMES.get(s.landed_state, "UNKNOWN"),
            battery_fraction=s.battery_pct / 100.0,
            relative_altitude_m=float(s.position_W[2]),
        )


def scene_clearance(scene: Scene) -> ClearanceProbe:
    """Distance of a point to the scene's true obstacle surfaces minus the vehicle radius."""

    def clearance(p: NDArray[np.float64]) -> float:
        return scene.geometry.nearest_distance(p) - scene.vehicle_radius_m

    return clearance


def sim_crash_probe(sim: SimVehicle) -> CrashProbe:
    """The simulator's crash report as one line, None while it has not crashed."""

    def crash() -> str | None:
        c = sim.crash
        if c is None:
            return None
        return f"touched an obstacle at {np.round(c.position_W, 2).tolist()} (t={c.time_s:.1f} s)"

    return crash


def sim_config_for(
    scene: Scene, link_enabled: bool, gcs_port: int = 0, **kw: Any
) -> SimVehicleConfig:
    """A simulated vehicle of the scene's radius on the ground below its start."""
    return SimVehicleConfig(
        gcs_port=gcs_port,
        link_enabled=link_enabled,
        vehicle_radius_m=scene.vehicle_radius_m,
        spawn_xy_m=(float(scene.start_W[0]), float(scene.start_W[1])),
        **kw,
    )


class SimClock:
    """The in-process simulator's time, running on its own (:meth:`SimVehicle.start`), waited
    on in wall-clock time (``time_scale`` simulated seconds per wall-clock second)."""

    simulated = False  # it runs on while the loop works

    def __init__(self, sim: SimVehicle, time_scale: float) -> None:
        self.sim, self.time_scale = sim, time_scale

    def now(self) -> float:
        return float(self.sim.time_s)

    async def sleep_until(self, time_s: float) -> None:
        await asyncio.sleep(max(0.0, (time_s - self.sim.time_s) / self.time_scale))


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nobody uses now (for the simulator's MAVLink)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])
