"""How the vehicle gets to a goal, as the mission runner sees it: a :class:`Strategy`.

A strategy fuses depth frames and, every control tick, turns the vehicle's state into a
:class:`Command` (the set point to send, and the planning call made, if any, as a
:class:`PlanEvent`).  Two exist: :class:`outcrop.flight.navigator.Navigator` (map and plan)
and :class:`outcrop.flight.sidestep.SidestepNavigator` (the thesis's reactive mode).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.flight.landing import LandingRoute
from outcrop.perception.frame import DepthFrame

__all__ = ["Command", "PlanEvent", "Strategy", "StrategyConfig"]


@dataclass(frozen=True)
class PlanEvent:
    """One planning call: when, from where, its result."""

    time_s: float
    start_W: NDArray[np.float64]
    goal_W: NDArray[np.float64]
    path_W: NDArray[np.float64]
    status: str
    fallback: str | None
    time_ms: float
    reason: str | None
    trigger: str
    clearance_m: float = math.nan
    """The clearance the path keeps from the map [m] (NaN: no path)."""


@dataclass(frozen=True)
class Command:
    """What to send now, world ENU: position set point, velocity feed-forward, yaw.

    ``path_ok`` is False when no usable path exists (the supervisor brakes);
    ``plan`` is the planning call made in this update, if any.
    """

    position_W: NDArray[np.float64]
    velocity_W: NDArray[np.float64]
    yaw_rad: float
    path_ok: bool
    plan: PlanEvent | None = None


class StrategyConfig(Protocol):
    @property
    def vehicle_radius_m(self) -> float: ...
    @property
    def clearance_m(self) -> float: ...


class Strategy(Protocol):
    """How the vehicle gets to a goal: :class:`outcrop.flight.navigator.Navigator` (map and
    plan) or :class:`outcrop.flight.sidestep.SidestepNavigator` (the thesis's reactive mode)."""

    bounds_min_W: NDArray[np.float64]
    bounds_max_W: NDArray[np.float64]
    cruise_speed_m_s: float

    @property
    def n_plans(self) -> int: ...
    @property
    def n_fallbacks(self) -> int: ...
    @property
    def goal_note(self) -> str | None: ...

    @property
    def config(self) -> StrategyConfig: ...
    def warm_up(self) -> None: ...
    def use_clock(self, simulated: bool) -> None: ...
    def close(self) -> None: ...
    def unreachable(self, now_s: float) -> str | None: ...
    @property
    def path_clearance_m(self) -> float: ...
    @property
    def floor_m(self) -> float | None: ...
    def landing_route(
        self, position_W: NDArray[np.float64], track_W: NDArray[np.float64]
    ) -> LandingRoute: ...
    @property
    def planning_wait_s(self) -> float: ...
    @property
    def n_abandoned(self) -> int: ...
    def fuse(self, frame: DepthFrame) -> None: ...
    def set_goal(self, goal_W: ArrayLike) -> None: ...
    def brake(self) -> None: ...
    def distance_to_goal(self, position_W: NDArray[np.float64]) -> float: ...
    def update(
        self,
        now_s: float,
        position_W: NDArray[np.float64],
        velocity_W: NDArray[np.float64],
        yaw_rad: float,
        dt_s: float,
    ) -> Command: ...
