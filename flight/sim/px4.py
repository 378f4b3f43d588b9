"""PX4's behaviour, simulated: commands, flight modes, offboard rules, failsafes, crash.

:class:`Px4Model` is the simulated autopilot without its I/O: commands arrive decoded
(``MAV_CMD`` and its parameters, set points in world ENU), and it answers with MAV_RESULT
codes; :class:`outcrop.flight.sim.vehicle.SimVehicle` puts it on a MAVLink link.

PX4 behaviour modelled (times in simulation seconds):

- Modes are PX4 custom modes ``main << 16 | sub << 24``; boot mode is HOLD (AUTO/LOITER).
- Arming is refused (MAV_RESULT_DENIED) in the air, after a crash, or without a 3D GPS
  fix; disarming in the air is refused unless forced (param2 = 21196). The vehicle
  disarms itself ``COM_DISARM_LAND`` s after landing and ``COM_DISARM_PRFLT`` s after
  arming when it never took off.
- NAV_TAKEOFF climbs to param7 (AMSL) or, when that is NaN, to ``MIS_TAKEOFF_ALT`` above
  home, then switches to HOLD. NAV_LAND descends at ``MPC_LAND_SPEED`` over where it was
  commanded (the vehicle brakes back to that spot); RTL climbs to ``RTL_RETURN_ALT`` (if
  lower), flies home and lands there.
- OFFBOARD is accepted only when a SET_POSITION_TARGET_LOCAL_NED arrived within
  ``offboard_fresh_s`` (0.5 s). In OFFBOARD, no set point for longer than ``COM_OF_LOSS_T``
  (1 s) triggers the failsafe: HOLD at once, then LAND after ``failsafe_land_after_s``
  (5 s) unless the mode was changed meanwhile.
- With a ``signed_distance`` scene callable, a distance below ``vehicle_radius_m`` is a
  crash: the vehicle freezes where it touched, disarms, and :attr:`SimVehicle.crash` holds
  the record.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import common as mavlink

from outcrop.flight.sim.dynamics import PointMassQuad, Setpoint
from outcrop.flight.sim.state import (
    CrashRecord,
    FailsafeEvent,
    LandedState,
    Px4Mode,
    SimVehicleConfig,
    SimVehicleStatus,
)

__all__ = ["FORCE_MAGIC", "Px4Model", "SignedDistance"]

SignedDistance = Callable[[NDArray[np.float64]], NDArray[np.float64]]
FORCE_MAGIC = 21196


class Px4Model:
    """The simulated PX4's state and flight logic, in simulation time, with no I/O.

    Parameters
    ----------
    config : SimVehicleConfig
        Home, limits and PX4 timings.
    signed_distance : callable, optional
        ``signed_distance(points_W: (N, 3) float64, metres, world ENU) -> (N,) float64``
        metres to the nearest obstacle surface (negative inside). The ground plane z = 0
        is handled separately and must not be part of it.

    Attributes
    ----------
    home_W : ndarray, shape (3,), float64, read-only
        Home = the spawn point on the ground, metres, world ENU.
    battery_pct : float
        Remaining battery charge, percent; drains at ``battery_drain_pct_s`` while armed.
    """

    def __init__(
        self, config: SimVehicleConfig, signed_distance: SignedDistance | None = None
    ) -> None:
        self.config = config
        self.signed_distance = signed_distance
        self.home_W = np.array([*config.spawn_xy_m, 0.0])
        self.home_W.flags.writeable = False
        self.dynamics = PointMassQuad(config.dynamics, position_W=self.home_W.copy())
        self.time_s = 0.0
        self.mode = Px4Mode.AUTO_LOITER
        self.armed = False
        self.gps_fix_ok = True
        self.crash: CrashRecord | None = None
        self.failsafes: list[FailsafeEvent] = []
        self.params: dict[str, float] = {
            "MIS_TAKEOFF_ALT": config.takeoff_alt_m,
            "RTL_RETURN_ALT": config.rtl_return_alt_m,
            "MPC_LAND_SPEED": config.land_speed_m_s,
            "COM_OF_LOSS_T": config.offboard_loss_timeout_s,
            "COM_DISARM_LAND": config.disarm_after_land_s,
            "COM_DISARM_PRFLT": config.disarm_preflight_s,
            "MPC_TKO_SPEED": 1.5,
            "MPC_Z_V_AUTO_UP": 3.0,
            "MPC_XY_CRUISE": 5.0,
        }
        self._glide: _Glide | None = None  # the set point of an auto mode's climb or return
        self._setpoint: Setpoint | None = None
        self._offboard_sp: Setpoint | None = None
        self._last_offboard_sp_s = -math.inf
        self._mode_since_s = 0.0
        self._failsafe_hold = False
        self._armed_since_s = 0.0
        self._has_flown = False
        self._on_ground_since_s: float | None = 0.0
        self._rtl_phase = "climb"
        self._rtl_alt_m = config.rtl_return_alt_m
        self._land_xy = (0.0, 0.0)  # where a landing descends: held from its start, as PX4
        self.battery_pct = config.battery_start_pct

    @property
    def status(self) -> SimVehicleStatus:
        """CRASHED once the vehicle touched an obstacle, else OK."""
        return SimVehicleStatus.CRASHED if self.crash is not None else SimVehicleStatus.OK

    @property
    def last_offboard_setpoint_s(self) -> float:
        """Simulation time [s] of the last SET_POSITION_TARGET_LOCAL_NED (-inf if none)."""
        return self._last_offboard_sp_s

    @property
    def landed_state(self) -> LandedState:
        """MAV_LANDED_STATE as PX4 would report it."""
        if self.dynamics.is_on_ground:
            return LandedState.ON_GROUND
        if self.mode == Px4Mode.AUTO_TAKEOFF:
            return LandedState.TAKEOFF
        if self.mode == Px4Mode.AUTO_LAND or (
            self.mode == Px4Mode.AUTO_RTL and self._rtl_phase == "land"
        ):
            return LandedState.LANDING
        return LandedState.IN_AIR

    def _advance(self, dt_s: float) -> None:
        """Simulation time on by ``dt_s`` seconds: the flight modes, the dynamics, a crash,
        the battery."""
        self.time_s += dt_s
        self._update_modes()
        if self.crash is None:
            motors_on = self.armed and not (
                self.dynamics.is_on_ground and self._setpoint_wants_ground()
            )
            self.dynamics.step(dt_s, self._setpoint, motors_on)
            self._check_crash()
        if self.armed:
            self.battery_pct = max(
                0.0, self.battery_pct - self.config.battery_drain_pct_s * dt_s
            )

    # ------------------------------------------------------------------ hooks for the link
    def _statustext(self, severity: int, text: str) -> None:
        """Tell the ground station (the vehicle on a link sends STATUSTEXT)."""

    def _telemetry_command(self, command: int, p: tuple[float, ...]) -> int | None:
        """MAV_RESULT of a command about telemetry, None for any other (the link's)."""
        return None

    # ------------------------------------------------------------------ commands
    def _command(self, command: int, p: tuple[float, ...]) -> int:
        accepted = mavlink.MAV_RESULT_ACCEPTED
        denied = mavlink.MAV_RESULT_DENIED
        result = self._telemetry_command(command, p)
        if result is not None:
            return result
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p[0] > 0.5, p[1] == FORCE_MAGIC)
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            if not self.armed or self.crash is not None:
                return denied
            altitude_m = (
                p[6] - self.config.home_alt_amsl_m
                if math.isfinite(p[6])
                else self.home_W[2] + self.params["MIS_TAKEOFF_ALT"]
            )
            self._set_mode(Px4Mode.AUTO_TAKEOFF)
            x, y, _ = self.dynamics.position_W
            self._glide = _Glide(
                self.dynamics.position_W.copy(), np.array([x, y, altitude_m]),
                self.params["MPC_TKO_SPEED"], self.time_s,
            )  # fmt: skip
            self._setpoint = self._glide.setpoint(self.time_s, self.dynamics.yaw_rad)
            return accepted
        if command == mavlink.MAV_CMD_NAV_LAND:
            if self.crash is not None:
                return denied
            self._set_mode(Px4Mode.AUTO_LAND)
            return accepted
        if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if self.crash is not None or self.dynamics.is_on_ground:
                return denied
            self._set_mode(Px4Mode.AUTO_RTL)
            return accepted
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            if not int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return denied
            return self._request_mode(int(p[1]) << 16 | int(p[2]) << 24)
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _arm_disarm(self, arm: bool, force: bool) -> int:
        if arm:
            if self.armed:
                return mavlink.MAV_RESULT_ACCEPTED
            if self.crash is not None or not self.gps_fix_ok:
                return mavlink.MAV_RESULT_DENIED
            if not self.dynamics.is_on_ground and not force:
                return mavlink.MAV_RESULT_DENIED
            self.armed = True
            self._armed_since_s = self.time_s
            self._has_flown = False
            self._setpoint = None
            self._statustext(mavlink.MAV_SEVERITY_INFO, "Armed by external command")
            return mavlink.MAV_RESULT_ACCEPTED
        if not self.armed:
            return mavlink.MAV_RESULT_ACCEPTED
        if not self.dynamics.is_on_ground and not force:
            return mavlink.MAV_RESULT_DENIED
        self._disarm("external command")
        return mavlink.MAV_RESULT_ACCEPTED

    def _disarm(self, reason: str) -> None:
        self.armed = False
        self._setpoint = None
        self._statustext(mavlink.MAV_SEVERITY_INFO, f"Disarmed by {reason}")

    def _request_mode(self, custom_mode: int) -> int:
        try:
            mode = Px4Mode(custom_mode)
        except ValueError:
            return mavlink.MAV_RESULT_UNSUPPORTED
        if self.crash is not None:
            return mavlink.MAV_RESULT_DENIED
        if mode == Px4Mode.OFFBOARD:
            if self.time_s - self._last_offboard_sp_s > self.config.offboard_fresh_s:
                return mavlink.MAV_RESULT_DENIED
        elif mode == Px4Mode.AUTO_RTL:
            return self._command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, (math.nan,) * 7)
        elif mode not in (Px4Mode.POSCTL, Px4Mode.AUTO_LOITER, Px4Mode.AUTO_LAND):
            if mode != Px4Mode.AUTO_TAKEOFF:
                return mavlink.MAV_RESULT_UNSUPPORTED  # manual modes need an RC link
        if mode == Px4Mode.AUTO_TAKEOFF:
            return self._command(mavlink.MAV_CMD_NAV_TAKEOFF, (math.nan,) * 7)
        self._set_mode(mode)
        return mavlink.MAV_RESULT_ACCEPTED

    def _set_mode(self, mode: Px4Mode) -> None:
        self.mode = mode
        self._mode_since_s = self.time_s
        self._failsafe_hold = False
        x, y, z = self.dynamics.position_W
        if mode in (Px4Mode.AUTO_LOITER, Px4Mode.POSCTL):
            self._setpoint = Setpoint(np.array([x, y, z]), None, self.dynamics.yaw_rad)
        elif mode == Px4Mode.AUTO_LAND:
            self._land_xy = (float(x), float(y))
        elif mode == Px4Mode.AUTO_RTL:
            self._rtl_phase = "climb"
        elif mode == Px4Mode.OFFBOARD:
            self._setpoint = self._offboard_sp
        self._glide = None

    def _offboard_setpoint(self, setpoint: Setpoint | None) -> None:
        """A decoded offboard set point arrived (None: one PX4 ignores)."""
        if setpoint is None:
            return
        self._offboard_sp = setpoint
        self._last_offboard_sp_s = self.time_s
        if self.mode == Px4Mode.OFFBOARD:
            self._setpoint = setpoint

    # ------------------------------------------------------------------ modes
    def _setpoint_wants_ground(self) -> bool:
        sp = self._setpoint
        if sp is None:
            return True
        if self.mode in (Px4Mode.AUTO_LAND,) or (
            self.mode == Px4Mode.AUTO_RTL and self._rtl_phase == "land"
        ):
            return True
        if self.mode != Px4Mode.OFFBOARD and self.mode != Px4Mode.AUTO_TAKEOFF:
            return not self._has_flown or self.dynamics.is_on_ground
        up = (sp.position_W is not None and sp.position_W[2] > 0.05) or (
            sp.velocity_W is not None and sp.velocity_W[2] > 0.0
        )
        return not up

    def _update_modes(self) -> None:
        cfg = self.config
        now = self.time_s
        dyn = self.dynamics
        on_ground = dyn.is_on_ground
        if not on_ground:
            self._has_flown = True
            self._on_ground_since_s = None
        elif self._on_ground_since_s is None:
            self._on_ground_since_s = now
        if self.armed and on_ground:
            grounded_s = now - (self._on_ground_since_s or now)
            if self._has_flown and grounded_s > self.params["COM_DISARM_LAND"]:
                self._disarm("auto disarm on land")
            elif (
                not self._has_flown
                and now - self._armed_since_s > self.params["COM_DISARM_PRFLT"]
                and self.mode != Px4Mode.AUTO_TAKEOFF
            ):
                self._disarm("auto disarm preflight")
        x, y, z = dyn.position_W
        if self.mode == Px4Mode.OFFBOARD:
            if now - self._last_offboard_sp_s > self.params["COM_OF_LOSS_T"]:
                self._set_mode(Px4Mode.AUTO_LOITER)
                self._failsafe_hold = True
                self.failsafes.append(FailsafeEvent(now, "OFFBOARD_LOSS_HOLD"))
                self._statustext(mavlink.MAV_SEVERITY_WARNING, "Failsafe: offboard lost, hold")
        elif self.mode == Px4Mode.AUTO_LOITER and self._failsafe_hold:
            if now - self._mode_since_s > cfg.failsafe_land_after_s:
                self._set_mode(Px4Mode.AUTO_LAND)
                self.failsafes.append(FailsafeEvent(now, "OFFBOARD_LOSS_LAND"))
                self._statustext(mavlink.MAV_SEVERITY_WARNING, "Failsafe: landing")
        elif self.mode == Px4Mode.AUTO_TAKEOFF and self._glide is not None:
            self._setpoint = self._glide.setpoint(now, dyn.yaw_rad)
            target = self._glide.target_W
            if abs(z - target[2]) < 0.1 and abs(dyn.velocity_W[2]) < 0.5:
                self._set_mode(Px4Mode.AUTO_LOITER)
                self._setpoint = Setpoint(target, None, dyn.yaw_rad)  # hold the take-off point
        elif self.mode == Px4Mode.AUTO_LAND:
            self._setpoint = _descend(*self._land_xy, self.params["MPC_LAND_SPEED"], dyn.yaw_rad)
        elif self.mode == Px4Mode.AUTO_RTL:
            self._update_rtl(x, y, z)

    def _update_rtl(self, x: float, y: float, z: float) -> None:
        yaw, now = self.dynamics.yaw_rad, self.time_s
        return_alt_m = max(z, self.params["RTL_RETURN_ALT"])
        if self._rtl_phase == "climb":
            if self._glide is None:
                self._glide = _Glide(
                    self.dynamics.position_W.copy(), np.array([x, y, return_alt_m]),
                    self.params["MPC_Z_V_AUTO_UP"], now,
                )  # fmt: skip
            self._setpoint = self._glide.setpoint(now, yaw)
            if z >= self.params["RTL_RETURN_ALT"] - 0.2:
                self._rtl_phase = "return"
                self._rtl_alt_m = return_alt_m
                self._glide = None
        if self._rtl_phase == "return":
            home_x, home_y, _ = self.home_W
            if self._glide is None:
                self._glide = _Glide(
                    np.array([x, y, self._rtl_alt_m]), np.array([home_x, home_y, self._rtl_alt_m]),
                    self.params["MPC_XY_CRUISE"], now,
                )  # fmt: skip
            self._setpoint = self._glide.setpoint(now, yaw)
            if math.hypot(x - home_x, y - home_y) < 0.3:
                self._rtl_phase = "land"
                self._land_xy = (float(home_x), float(home_y))
        if self._rtl_phase == "land":
            self._setpoint = _descend(*self._land_xy, self.params["MPC_LAND_SPEED"], yaw)

    def _check_crash(self) -> None:
        if self.signed_distance is None or self.crash is not None:
            return
        point_W = self.dynamics.position_W.reshape(1, 3)
        distance_m = float(np.asarray(self.signed_distance(point_W)).reshape(-1)[0])
        if distance_m < self.config.vehicle_radius_m:
            x, y, z = (float(v) for v in point_W[0])
            self.crash = CrashRecord(self.time_s, (x, y, z), distance_m)
            self.dynamics.freeze()
            self.armed = False
            self._setpoint = None
            self._statustext(
                mavlink.MAV_SEVERITY_CRITICAL, f"CRASH at ENU ({x:.1f}, {y:.1f}, {z:.1f})"
            )


@dataclass(frozen=True)
class _Glide:
    """A set point moving from ``start_W`` to ``target_W`` at ``speed_m_s`` from ``t0_s``,
    as PX4's auto modes fly (its trajectory, without the jerk limit)."""

    start_W: NDArray[np.float64]
    target_W: NDArray[np.float64]
    speed_m_s: float
    t0_s: float

    def setpoint(self, now_s: float, yaw_rad: float) -> Setpoint:
        way = self.target_W - self.start_W
        length = float(np.linalg.norm(way))
        done = min(self.speed_m_s * max(now_s - self.t0_s, 0.0), length)
        if length < 1e-6 or done >= length:
            return Setpoint(self.target_W.copy(), None, yaw_rad)
        unit = way / length
        return Setpoint(self.start_W + done * unit, self.speed_m_s * unit, yaw_rad)


def _descend(x: float, y: float, speed_m_s: float, yaw_rad: float) -> Setpoint:
    return Setpoint(np.array([x, y, math.nan]), np.array([0.0, 0.0, -speed_m_s]), yaw_rad)
