"""Missions: where to fly, as given on the command line or in a mission file.

A mission file is JSON (world ENU metres)::

    {"waypoints": [[10, 0, 3], [10, 10, 3]],
     "return_home": true,
     "strategy": "planner",
     "cruise_speed_m_s": 2.0,
     "clearance_m": 0.5, "min_clearance_m": 0.2,
     "sidestep": {"safety_distance_m": 1.0, "step_m": 3.5, "side": "left"}}

- ``waypoints`` (required): one or more points, flown in order;
- ``return_home`` (default false): fly back above the take-off point and land there
  (the thesis's "4 points" test);
- ``strategy``: ``"planner"`` (default: map, plan and replan) or ``"sidestep"`` (the
  thesis's reactive mode for a single-beam rangefinder, ``outcrop.flight.sidestep``);
- ``cruise_speed_m_s`` (default 2.0);
- ``clearance_m``, ``min_clearance_m``: the clearance wanted from every obstacle surface
  beyond the vehicle radius, and the floor the planner may go down to where the wanted
  one fits nowhere [m] (``outcrop fly``'s ``--clearance-m`` and ``--min-clearance-m``
  override them; defaults 0.5 and 0.2);
- ``sidestep``: the reactive mode's safety distance, sidestep length and side (only with
  ``"strategy": "sidestep"``).

Unknown keys, keys given twice, NaN/Infinity and keys that do not apply to the strategy are
errors that name the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from outcrop import strict_json

__all__ = ["STRATEGIES", "Mission", "MissionError", "SidestepConfig", "load_mission"]

STRATEGIES = ("planner", "sidestep")
MAX_MISSION_BYTES = 4_000_000
"""Largest mission file read [bytes]."""
MAX_WAYPOINTS = 10_000


class MissionError(ValueError):
    """A mission file or mission argument that cannot be flown; the message is one line."""


@dataclass(frozen=True)
class SidestepConfig:
    """The thesis's reactive mode (§9.4): hold and shift sideways while the beam reads close.

    Attributes
    ----------
    safety_distance_m : float
        A reading at or below this is an obstacle ahead [m] (the thesis: 1 m).
    step_m : float
        How far to shift sideways each time [m] (the thesis: k = 3.5 m).
    side : str
        ``"left"`` or ``"right"`` of the direction of travel (fixed by the user).
    """

    safety_distance_m: float = 1.0
    step_m: float = 3.5
    side: str = "left"

    def __post_init__(self) -> None:
        for name in ("safety_distance_m", "step_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise MissionError(f"sidestep.{name}: expected a number > 0, got {value!r}")
        if self.side not in ("left", "right"):
            raise MissionError(f"sidestep.side: expected 'left' or 'right', got {self.side!r}")


@dataclass(frozen=True)
class Mission:
    """Waypoints in world ENU [m], flown in order, and how."""

    waypoints_W: NDArray[np.float64]
    return_home: bool = False
    strategy: str = "planner"
    cruise_speed_m_s: float = 2.0
    sidestep: SidestepConfig = field(default_factory=SidestepConfig)
    clearance_m: float | None = None
    min_clearance_m: float | None = None

    def __post_init__(self) -> None:
        w = np.asarray(self.waypoints_W, dtype=np.float64)
        if w.ndim != 2 or w.shape[1] != 3 or len(w) == 0 or not np.all(np.isfinite(w)):
            raise MissionError(f"waypoints: expected a list of [x, y, z] points, got {w.tolist()}")
        if np.any(w[:, 2] <= 0.0):
            raise MissionError(
                f"waypoints: every z must be above the ground (> 0), got {w.tolist()}"
            )
        if self.strategy not in STRATEGIES:
            raise MissionError(
                f"strategy: expected one of {', '.join(STRATEGIES)}, got {self.strategy!r}"
            )
        v = self.cruise_speed_m_s
        if not (math.isfinite(v) and 0 < v <= 10):
            raise MissionError(f"cruise_speed_m_s: expected a number in (0, 10], got {v!r}")
        for name in ("clearance_m", "min_clearance_m"):
            c = getattr(self, name)
            if c is not None and not (math.isfinite(c) and 0 <= c <= 10):
                raise MissionError(f"{name}: expected a number in [0, 10], got {c!r}")
        if None not in (self.clearance_m, self.min_clearance_m):
            assert self.clearance_m is not None and self.min_clearance_m is not None
            if self.min_clearance_m > self.clearance_m:
                raise MissionError(
                    f"min_clearance_m {self.min_clearance_m:g} is above clearance_m "
                    f"{self.clearance_m:g}: the floor must not be above the wanted clearance"
                )
        w.flags.writeable = False
        object.__setattr__(self, "waypoints_W", w)

    @classmethod
    def to_goal(cls, goal_W: NDArray[np.float64], cruise_speed_m_s: float = 2.0) -> Mission:
        return cls(
            np.asarray(goal_W, dtype=np.float64).reshape(1, 3), False, "planner", cruise_speed_m_s
        )

    def legs(self, home_W: NDArray[np.float64]) -> NDArray[np.float64]:
        """The points to fly to in order, home (at the first waypoint's height) last if asked."""
        if not self.return_home:
            return self.waypoints_W
        home = np.array([home_W[0], home_W[1], self.waypoints_W[0, 2]])
        return np.vstack([self.waypoints_W, home])


_KEYS = {
    "waypoints", "return_home", "strategy", "cruise_speed_m_s", "sidestep", "clearance_m",
    "min_clearance_m",
}  # fmt: skip
_SIDESTEP_KEYS = {"safety_distance_m", "step_m", "side"}


def load_mission(path: str | Path) -> Mission:
    """Read a mission file; MissionError (one line) for anything that cannot be flown."""
    p = Path(path)
    try:
        data: Any = strict_json.read_json(p, MAX_MISSION_BYTES, "mission file")
    except strict_json.JsonInputError as exc:
        raise MissionError(str(exc)) from None
    try:
        return mission_from_dict(data)
    except MissionError as exc:
        raise MissionError(f"{p}: {exc}") from None


def mission_from_dict(data: Any) -> Mission:
    if not isinstance(data, dict):
        raise MissionError("expected a JSON object with 'waypoints'")
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise MissionError(f"unknown key {unknown[0]!r} (known: {', '.join(sorted(_KEYS))})")
    if "waypoints" not in data:
        raise MissionError("missing key 'waypoints'")
    raw = data["waypoints"]
    if isinstance(raw, list) and len(raw) > MAX_WAYPOINTS:
        raise MissionError(
            f"waypoints: {len(raw)} points, more than the {MAX_WAYPOINTS} a mission may hold"
        )
    if not isinstance(raw, list) or not all(
        isinstance(p, list) and len(p) == 3 and all(_is_number(v) for v in p) for p in raw
    ):
        raise MissionError(f"waypoints: expected a list of [x, y, z] numbers, got {raw!r}")
    side = data.get("sidestep", {})
    if not isinstance(side, dict):
        raise MissionError(f"sidestep: expected an object, got {side!r}")
    unknown = sorted(set(side) - _SIDESTEP_KEYS)
    if unknown:
        raise MissionError(f"sidestep: unknown key {unknown[0]!r}")
    strategy = data.get("strategy", "planner")
    if not isinstance(strategy, str) or strategy not in STRATEGIES:
        raise MissionError(f"strategy: expected one of {', '.join(STRATEGIES)}, got {strategy!r}")
    if "sidestep" in data and strategy != "sidestep":
        raise MissionError(
            f"sidestep: applies to the sidestep strategy only, and this mission's is {strategy!r}"
        )
    return_home = data.get("return_home", False)
    if not isinstance(return_home, bool):
        raise MissionError(f"return_home: expected true or false, got {return_home!r}")
    speed = data.get("cruise_speed_m_s", 2.0)
    if not _is_number(speed):
        raise MissionError(f"cruise_speed_m_s: expected a number, got {speed!r}")
    clearances = [data.get(k) for k in ("clearance_m", "min_clearance_m")]
    for name, value in zip(("clearance_m", "min_clearance_m"), clearances, strict=True):
        if value is not None and not _is_number(value):
            raise MissionError(f"{name}: expected a number, got {value!r}")
    return Mission(
        np.array(raw, dtype=np.float64).reshape(-1, 3),
        return_home,
        strategy,
        float(speed),
        SidestepConfig(**side),
        *(None if c is None else float(c) for c in clearances),
    )


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
