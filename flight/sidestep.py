"""The thesis's reactive mode (§9.4): a single beam ahead, hold and shift sideways when close.

With one forward range reading (the TeraRanger Evo 60 m) there is no map to plan in; the
vehicle flies a small state machine toward each goal, in world ENU:

- CLIMB: to the goal's altitude above where it is;
- TURN: hold there and yaw toward the goal until within ``yaw_tolerance_rad``;
- ADVANCE: a reference point runs toward the goal at the cruise speed, at most ``lead_m``
  ahead of the vehicle; the set point is the reference, with its velocity as
  feed-forward, and the yaw looks at the goal (so the beam does);
- HOLD: the beam reads at or below the safety distance: stop where the vehicle is;
- SIDESTEP: once stopped, the reference runs ``step_m`` to the left (counter-clockwise)
  or right of the horizontal goal direction, the yaw still on the goal; there, with a
  reading taken after arriving, a clear beam (above the safety distance) means ADVANCE
  again, a blocked one another SIDESTEP.

One addition to the thesis's logic: in ADVANCE the speed is also held to what stops the
vehicle just before the safety distance from the beam's reading (``accel_m_s2``, then
``creep_speed_m_s`` over the last ``creep_m``), so that the reading that crosses the
safety distance leaves room to stop; at the cruise speed a 1 m safety distance does not.
The sidestep itself is blind (the beam looks at the goal, not along the step).

:class:`SidestepNavigator` has the interface the mission runner drives
(:class:`outcrop.flight.navigator.Navigator`'s): ``fuse``, ``set_goal``, ``update``, ``brake``,
``distance_to_goal``; ``n_plans`` counts the sidesteps.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.flight.landing import LandingRoute
from outcrop.flight.mission import SidestepConfig
from outcrop.flight.ned import wrap_rad
from outcrop.flight.strategy import Command
from outcrop.perception.frame import DepthFrame, SensorModel

__all__ = ["Phase", "SidestepNavigator", "SidestepNavigatorConfig"]


class Phase(enum.Enum):
    """Where the state machine is on the way to the current goal."""

    CLIMB = "CLIMB"
    TURN = "TURN"
    ADVANCE = "ADVANCE"
    HOLD = "HOLD"
    SIDESTEP = "SIDESTEP"


@dataclass(frozen=True)
class SidestepNavigatorConfig:
    """How the reactive mode flies, in physical units.

    Attributes
    ----------
    cruise_speed_m_s : float
        Speed of the reference where nothing limits it [m/s].
    vehicle_radius_m, clearance_m : float
        Vehicle size and the clearance asked of waypoints (the runner checks them) [m].
    accel_m_s2 : float
        Acceleration and braking of the reference [m/s²].
    lead_m : float
        Farthest the reference runs ahead of the vehicle [m].
    creep_speed_m_s, creep_m : float
        The approach brakes to ``creep_speed_m_s`` [m/s] ``creep_m`` [m] before the safety
        distance and creeps on from there (it must reach the safety distance; creeping,
        the reading that crosses it comes early enough to stop close to it).
    yaw_tolerance_rad : float
        TURN ends within this heading error [rad].
    altitude_tolerance_m : float
        CLIMB ends within this height error [m].
    arrive_tolerance_m : float
        A sidestep is done within this distance of its end [m].
    still_speed_m_s : float
        HOLD ends below this speed [m/s].
    """

    cruise_speed_m_s: float
    vehicle_radius_m: float
    clearance_m: float
    accel_m_s2: float = 1.0
    lead_m: float = 1.0
    creep_speed_m_s: float = 0.3
    creep_m: float = 0.3
    yaw_tolerance_rad: float = math.radians(10.0)
    altitude_tolerance_m: float = 0.2
    arrive_tolerance_m: float = 0.3
    still_speed_m_s: float = 0.2

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


class SidestepNavigator:
    """The reactive mode toward one goal at a time; a drop-in for ``Navigator``.

    Parameters
    ----------
    bounds_min_W, bounds_max_W : (3,) metres, world ENU
        The geofence; sidesteps end inside it by the vehicle radius.
    sensor : SensorModel
        The rangefinder (a single beam; a wider image's nearest pixel is used).
    config : SidestepConfig
        Safety distance, sidestep length and side (kept as ``sidestep``).
    cruise_speed_m_s, vehicle_radius_m, clearance_m : float
        See :class:`SidestepNavigatorConfig` (kept as ``config``).
    """

    def __init__(
        self,
        bounds_min_W: ArrayLike,
        bounds_max_W: ArrayLike,
        sensor: SensorModel,
        config: SidestepConfig,
        cruise_speed_m_s: float,
        vehicle_radius_m: float,
        clearance_m: float,
    ) -> None:
        self.bounds_min_W = np.asarray(bounds_min_W, dtype=np.float64).reshape(3)
        self.bounds_max_W = np.asarray(bounds_max_W, dtype=np.float64).reshape(3)
        self.sensor = sensor
        self.sidestep = config
        self.config = SidestepNavigatorConfig(cruise_speed_m_s, vehicle_radius_m, clearance_m)
        self.cruise_speed_m_s = cruise_speed_m_s
        self.range_m = math.inf
        self.reading_s = -math.inf
        self.goal_W: NDArray[np.float64] | None = None
        self.phase = Phase.CLIMB
        self.n_plans = 0
        self.n_fallbacks = 0
        self._anchor_W = np.zeros(3)
        self._arrived_s: float | None = None
        self._ref_W: NDArray[np.float64] | None = None
        self._v_ref = 0.0

    # ------------------------------------------------------------------ sense
    def warm_up(self) -> None:
        """Nothing to compile before the flight: the reactive mode reads ranges with NumPy."""

    def use_clock(self, simulated: bool) -> None:
        """Nothing runs beside the tick: any clock will do."""

    def close(self) -> None:
        """Nothing to stop."""

    def unreachable(self, now_s: float) -> str | None:
        """Never: the reactive mode has no map to tell."""
        return None

    def landing_route(
        self, position_W: NDArray[np.float64], track_W: NDArray[np.float64]
    ) -> LandingRoute:
        """A stop where it is: the reactive mode lands there (it keeps no map to choose by)."""
        return LandingRoute.stop(position_W)

    path_clearance_m = math.nan  # no path is planned
    floor_m: float | None = None  # nor any clearance below the wanted one
    goal_note: str | None = None
    planning_wait_s = 0.0
    n_abandoned = 0

    def fuse(self, frame: DepthFrame) -> None:
        """Keep the beam's reading: the nearest valid pixel [m]; none (NaN, 0) is clear."""
        valid = frame.depth_m[frame.valid_mask()]
        self.range_m = float(valid.min()) if valid.size else math.inf
        self.reading_s = frame.timestamp_s

    @property
    def blocked(self) -> bool:
        """Is the latest reading at or within the safety distance?"""
        return self.range_m <= self.sidestep.safety_distance_m

    # ------------------------------------------------------------------ goal
    def set_goal(self, goal_W: ArrayLike) -> None:
        """Fly to ``goal_W`` next, from CLIMB."""
        self.goal_W = np.asarray(goal_W, dtype=np.float64).reshape(3)
        self.phase = Phase.CLIMB
        self._ref_W = None
        self._v_ref = 0.0

    def brake(self) -> None:
        """The supervisor braked: start the reference again from the vehicle, at rest."""
        self._ref_W = None
        self._v_ref = 0.0

    def distance_to_goal(self, position_W: NDArray[np.float64]) -> float:
        assert self.goal_W is not None
        return float(np.linalg.norm(self.goal_W - position_W))

    # ------------------------------------------------------------------ act
    def update(
        self, now_s: float, position_W: NDArray[np.float64], velocity_W: NDArray[np.float64],
        yaw_rad: float, dt_s: float,
    ) -> Command:  # fmt: skip
        """Step the state machine; the set point for the next ``dt_s`` seconds.

        ``path_ok`` is False until the first reading (the supervisor holds the vehicle).
        """
        if self.goal_W is None:
            raise RuntimeError("SidestepNavigator.update before set_goal")
        if self._ref_W is None:  # a new goal, or after a brake
            self._ref_W = position_W.copy()
            if self.phase == Phase.CLIMB:
                self._anchor_W = position_W.copy()
        self._transition(now_s, position_W, velocity_W, yaw_rad)
        command = self._command(position_W, yaw_rad, dt_s)
        if not math.isfinite(self.reading_s):
            return Command(command.position_W, command.velocity_W, command.yaw_rad, False)
        return command

    def _transition(
        self, now_s: float, position_W: NDArray[np.float64], velocity_W: NDArray[np.float64],
        yaw_rad: float,
    ) -> None:  # fmt: skip
        """Move to the next phase if this one is done."""
        assert self.goal_W is not None
        cfg = self.config
        if self.phase == Phase.CLIMB:
            if abs(position_W[2] - self.goal_W[2]) < cfg.altitude_tolerance_m:
                self._enter(Phase.TURN, position_W)
        elif self.phase == Phase.TURN:
            error = abs(float(wrap_rad(self._bearing(position_W, yaw_rad) - yaw_rad)))
            if error < cfg.yaw_tolerance_rad:
                self._enter(Phase.ADVANCE, position_W)
        elif self.phase == Phase.ADVANCE:
            if self.blocked:
                self._enter(Phase.HOLD, position_W)
        elif self.phase == Phase.HOLD:
            if float(np.linalg.norm(velocity_W)) < cfg.still_speed_m_s:
                self._enter(Phase.SIDESTEP, position_W)
        elif self._arrived(now_s, position_W) and self.reading_s >= self._arrived_s_or_inf():
            self._enter(Phase.SIDESTEP if self.blocked else Phase.ADVANCE, position_W)

    def _enter(self, phase: Phase, position_W: NDArray[np.float64]) -> None:
        """Start ``phase`` where the vehicle is (TURN and HOLD hold there)."""
        assert self.goal_W is not None
        self.phase = phase
        self._arrived_s = None
        if phase in (Phase.TURN, Phase.HOLD):
            self._anchor_W = position_W.copy()
            self._ref_W = position_W.copy()
            self._v_ref = 0.0
        if phase == Phase.TURN:
            self._anchor_W[2] = self.goal_W[2]
        if phase == Phase.SIDESTEP:
            self.n_plans += 1
            self._anchor_W = self._sidestep_end(position_W)

    def _sidestep_end(self, position_W: NDArray[np.float64]) -> NDArray[np.float64]:
        """``step_m`` left or right of the goal direction from here, at the goal's height."""
        assert self.goal_W is not None
        ahead = self.goal_W[:2] - position_W[:2]
        n = float(np.linalg.norm(ahead))
        ahead = ahead / n if n > 1e-6 else np.array([1.0, 0.0])
        left = np.array([-ahead[1], ahead[0]])
        sign = 1.0 if self.sidestep.side == "left" else -1.0
        end = np.array([*(position_W[:2] + sign * self.sidestep.step_m * left), self.goal_W[2]])
        margin = self.config.vehicle_radius_m
        return np.clip(end, self.bounds_min_W + margin, self.bounds_max_W - margin)

    def _arrived(self, now_s: float, position_W: NDArray[np.float64]) -> bool:
        """Is the vehicle at the sidestep's end (remembering since when)?"""
        near = float(np.linalg.norm(position_W - self._anchor_W)) < self.config.arrive_tolerance_m
        if near and self._arrived_s is None:
            self._arrived_s = now_s
        return near

    def _arrived_s_or_inf(self) -> float:
        return math.inf if self._arrived_s is None else self._arrived_s

    def _command(self, position_W: NDArray[np.float64], yaw_rad: float, dt_s: float) -> Command:
        """The set point of the current phase."""
        assert self.goal_W is not None and self._ref_W is not None
        look = self._bearing(position_W, yaw_rad)
        if self.phase == Phase.CLIMB:
            hold = np.array([self._anchor_W[0], self._anchor_W[1], self.goal_W[2]])
            return Command(hold, np.zeros(3), yaw_rad, True)
        if self.phase in (Phase.TURN, Phase.HOLD):
            return Command(self._anchor_W.copy(), np.zeros(3), look, True)
        if self.phase == Phase.ADVANCE:
            velocity = self._run_ref(position_W, self.goal_W, self._approach_limit(), dt_s)
        else:
            velocity = self._run_ref(position_W, self._anchor_W, self.config.cruise_speed_m_s, dt_s)
        return Command(self._ref_W.copy(), velocity, look, True)

    def _approach_limit(self) -> float:
        """Speed that stops the vehicle at the safety distance from the reading [m/s]."""
        cfg = self.config
        room = max(self.range_m - self.sidestep.safety_distance_m - cfg.creep_m, 0.0)
        stop = max(math.sqrt(2.0 * cfg.accel_m_s2 * room), cfg.creep_speed_m_s)
        return min(cfg.cruise_speed_m_s, stop)

    def _run_ref(
        self, position_W: NDArray[np.float64], target_W: NDArray[np.float64], limit_m_s: float,
        dt_s: float,
    ) -> NDArray[np.float64]:  # fmt: skip
        """Move the reference toward ``target_W``; its velocity [m/s], world ENU.

        The reference speeds up at ``accel_m_s2`` to ``limit_m_s``, brakes for the target,
        and waits while it would be more than ``lead_m`` ahead of the vehicle.
        """
        assert self._ref_W is not None
        cfg = self.config
        to_target = target_W - self._ref_W
        dist = float(np.linalg.norm(to_target))
        if dist < 1e-6:
            self._v_ref = 0.0
            return np.zeros(3)
        limit = min(limit_m_s, math.sqrt(2.0 * cfg.accel_m_s2 * dist))
        self._v_ref = min(limit, self._v_ref + cfg.accel_m_s2 * dt_s)
        direction = to_target / dist
        moved = self._ref_W + direction * min(self._v_ref * dt_s, dist)
        if float(np.linalg.norm(moved - position_W)) <= cfg.lead_m:
            self._ref_W = moved
        return self._v_ref * direction

    def _bearing(self, position_W: NDArray[np.float64], yaw_rad: float) -> float:
        """ENU yaw toward the goal [rad]; ``yaw_rad`` when the goal is straight above/below."""
        assert self.goal_W is not None
        d = self.goal_W[:2] - position_W[:2]
        if float(np.linalg.norm(d)) < 0.5:
            return yaw_rad
        return math.atan2(d[1], d[0])
