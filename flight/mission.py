"""Missions: where to fly, as given on the command line, in a mission file or in a
QGroundControl plan (``outcrop.flight.qgc_plan``).

A mission file is JSON (world ENU metres)::

    {"waypoints": [[10, 0, 3], [10, 10, 3]],
     "return_home": true,
     "strategy": "planner",
     "cruise_speed_m_s": 2.0,
     "clearance_m": 0.5, "min_clearance_m": 0.2,
     "sidestep": {"safety_distance_m": 1.0, "step_m": 3.5, "side": "left"}}

or, on the globe, ``"waypoints_lla": [[-25.34436, 131.03700, 3], ...], "altitude": "home"``
in place of ``waypoints``:

- ``waypoints`` (one of the two forms is required): one or more points, flown in order;
- ``waypoints_lla``: the points as WGS-84 latitude and longitude [deg] and altitude [m],
  placed in world ENU about PX4's home as PX4 places them (``outcrop.flight.geodetic``)
  once the vehicle has reported its home, before take-off;
- ``altitude`` (with ``waypoints_lla`` only): ``"home"`` (default: above home) or
  ``"amsl"`` (above mean sea level);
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
  ``"strategy": "sidestep"``);
- ``survey`` (with ``waypoints`` only): the photo points of a survey that ``outcrop survey``
  planned (:mod:`outcrop.flight.survey_mission`), kept on the mission as
  :attr:`Mission.survey`; the waypoints are flown as any others (triggering the camera at
  the photo points is a later step).

Unknown keys, keys given twice, NaN/Infinity and keys that do not apply to the strategy are
errors that name the key.  A waypoint on the globe that is not above home, or that lies
outside the scene's bounds once placed, refuses the flight before take-off (REFUSED).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from outcrop import strict_json
from outcrop.flight.geodetic import lat_lon_alt2enu
from outcrop.flight.survey_mission import SurveyPoints, survey_from_dict
from outcrop.flight.vehicle import GeodeticPoint

__all__ = [
    "ALTITUDES", "STRATEGIES", "GeodeticWaypoints", "Mission", "MissionError", "SidestepConfig",
    "load_mission", "mission_from_dict",
]  # fmt: skip

STRATEGIES = ("planner", "sidestep")
ALTITUDES = ("home", "amsl")
"""What a geodetic waypoint's altitude is above: home, or mean sea level."""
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
class GeodeticWaypoints:
    """Waypoints on the globe, placed in world ENU once PX4's home is known
    (:meth:`Mission.legs`).

    Attributes
    ----------
    lat_lon_alt : ndarray, shape (N, 3), float64
        WGS-84 latitude and longitude [deg] and altitude [m] of each waypoint; latitude and
        longitude both NaN: straight above home (a take-off item without a position).
    is_amsl : ndarray, shape (N,), bool
        True: the altitude is above mean sea level; False: above home.
    names : tuple of str
        What each waypoint is called in errors (``"waypoints_lla[2]"``, ``"item 4"``).
    """

    lat_lon_alt: NDArray[np.float64]
    is_amsl: NDArray[np.bool_]
    names: tuple[str, ...]

    def __post_init__(self) -> None:
        lla = np.array(self.lat_lon_alt, dtype=np.float64)
        if lla.ndim != 2 or lla.shape[1] != 3 or len(lla) == 0:
            raise MissionError(f"geodetic waypoints: expected shape (N, 3), got {lla.shape}")
        amsl = np.array(self.is_amsl, dtype=bool).reshape(-1)
        if len(amsl) != len(lla) or len(self.names) != len(lla):
            raise MissionError(
                f"geodetic waypoints: {len(lla)} points, {len(amsl)} altitude references and "
                f"{len(self.names)} names"
            )
        for name, (lat, lon, alt) in zip(self.names, lla.tolist(), strict=True):
            above_home = math.isnan(lat) and math.isnan(lon)
            if not (math.isfinite(alt) and (above_home or (abs(lat) <= 90 and abs(lon) <= 180))):
                raise MissionError(
                    f"{name}: expected latitude in [-90, 90] deg, longitude in [-180, 180] deg "
                    f"and a finite altitude [m], got {[lat, lon, alt]}"
                )
        for array in (lla, amsl):
            array.flags.writeable = False
        object.__setattr__(self, "lat_lon_alt", lla)
        object.__setattr__(self, "is_amsl", amsl)

    def to_world(self, home_W: NDArray[np.float64], home: GeodeticPoint) -> NDArray[np.float64]:
        """The waypoints in world ENU [m], (N, 3): about PX4's home, which is at ``home_W``
        [m] in world ENU and at ``home`` on the globe.  MissionError naming the first
        waypoint that is not above home."""
        lla = self.lat_lon_alt
        above_home = np.isnan(lla[:, 0])
        amsl = np.where(self.is_amsl, lla[:, 2], home.alt_amsl_m + lla[:, 2])
        points = np.column_stack([np.where(above_home, home.lat_deg, lla[:, 0]),
                                  np.where(above_home, home.lon_deg, lla[:, 1]), amsl])  # fmt: skip
        offsets = lat_lon_alt2enu(points, home)
        low = np.flatnonzero(offsets[:, 2] <= 0.0)
        if len(low):
            i = int(low[0])
            raise MissionError(
                f"{self.names[i]} {lla[i].tolist()} is {offsets[i, 2]:.2f} m above PX4's home "
                f"(at {home.alt_amsl_m:.2f} m AMSL): every waypoint must be above the ground"
            )
        return np.asarray(home_W, dtype=np.float64) + offsets


@dataclass(frozen=True)
class Mission:
    """Waypoints, flown in order, and how: in world ENU [m] (``waypoints_W``), or on the
    globe (``waypoints_geodetic``, with ``waypoints_W`` of shape (0, 3))."""

    waypoints_W: NDArray[np.float64]
    return_home: bool = False
    strategy: str = "planner"
    cruise_speed_m_s: float = 2.0
    sidestep: SidestepConfig = field(default_factory=SidestepConfig)
    clearance_m: float | None = None
    min_clearance_m: float | None = None
    waypoints_geodetic: GeodeticWaypoints | None = None
    survey: SurveyPoints | None = None

    def __post_init__(self) -> None:
        w = np.asarray(self.waypoints_W, dtype=np.float64)
        if self.waypoints_geodetic is not None:
            if w.size:
                raise MissionError("waypoints and waypoints_lla: give one of the two, not both")
            w = w.reshape(0, 3)
        elif w.ndim != 2 or w.shape[1] != 3 or len(w) == 0 or not np.all(np.isfinite(w)):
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
        if self.survey is not None and (
            self.waypoints_geodetic is not None or self.survey.waypoint.max() >= len(w)
        ):
            raise MissionError("survey: its photos must be at waypoints in world ENU")
        w.flags.writeable = False
        object.__setattr__(self, "waypoints_W", w)

    @classmethod
    def to_goal(cls, goal_W: NDArray[np.float64], cruise_speed_m_s: float = 2.0) -> Mission:
        return cls(
            np.asarray(goal_W, dtype=np.float64).reshape(1, 3), False, "planner", cruise_speed_m_s
        )

    def legs(
        self, home_W: NDArray[np.float64], home: GeodeticPoint | None = None
    ) -> NDArray[np.float64]:
        """The points to fly to in order, world ENU [m], (K, 3): the waypoints, then home
        (at the first waypoint's height) if asked.

        Parameters
        ----------
        home_W : ndarray, shape (3,), float64
            PX4's home in world ENU [m].
        home : GeodeticPoint, optional
            PX4's home on the globe: geodetic waypoints are placed about it (MissionError
            without it, or for a waypoint that is not above home).
        """
        waypoints = self.waypoints_W
        if self.waypoints_geodetic is not None:
            if home is None:
                raise MissionError("waypoints on the globe need PX4's home on the globe")
            waypoints = self.waypoints_geodetic.to_world(home_W, home)
        if not self.return_home:
            return waypoints
        back = np.array([home_W[0], home_W[1], waypoints[0, 2]])
        return np.vstack([waypoints, back])


_KEYS = {
    "waypoints", "waypoints_lla", "altitude", "return_home", "strategy", "cruise_speed_m_s",
    "sidestep", "clearance_m", "min_clearance_m", "survey",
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
    local, geodetic = _waypoints(data)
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
    wanted, floor = (None if c is None else float(c) for c in clearances)
    survey = None
    if "survey" in data:
        if geodetic is not None:
            raise MissionError("survey: goes with waypoints (world ENU), not waypoints_lla")
        try:
            survey = survey_from_dict(data["survey"], local)
        except ValueError as exc:
            raise MissionError(f"survey: {exc}") from None
    return Mission(
        local, return_home, strategy, float(speed), SidestepConfig(**side), wanted, floor,
        geodetic, survey,
    )  # fmt: skip


def _waypoints(data: dict) -> tuple[NDArray[np.float64], GeodeticWaypoints | None]:
    """The mission file's waypoints: in world ENU, or on the globe (then none in world ENU)."""
    forms = [key for key in ("waypoints", "waypoints_lla") if key in data]
    if not forms:
        raise MissionError("missing key 'waypoints' (or 'waypoints_lla', on the globe)")
    if len(forms) == 2:
        raise MissionError("waypoints and waypoints_lla: give one of the two, not both")
    key = forms[0]
    if "altitude" in data and key == "waypoints":
        raise MissionError("altitude: goes with waypoints_lla (waypoints are world ENU metres)")
    raw = data[key]
    if isinstance(raw, list) and len(raw) > MAX_WAYPOINTS:
        raise MissionError(
            f"{key}: {len(raw)} points, more than the {MAX_WAYPOINTS} a mission may hold"
        )
    if not isinstance(raw, list) or not all(
        isinstance(p, list) and len(p) == 3 and all(_is_number(v) for v in p) for p in raw
    ):
        what = "[x, y, z]" if key == "waypoints" else "[latitude, longitude, altitude]"
        raise MissionError(f"{key}: expected a list of {what} numbers, got {raw!r}")
    points = np.array(raw, dtype=np.float64).reshape(-1, 3)
    if key == "waypoints":
        return points, None
    altitude = data.get("altitude", "home")
    if not isinstance(altitude, str) or altitude not in ALTITUDES:
        raise MissionError(f"altitude: expected 'home' or 'amsl', got {altitude!r}")
    names = tuple(f"waypoints_lla[{i}]" for i in range(len(points)))
    amsl = np.full(len(points), altitude == "amsl")
    return np.zeros((0, 3)), GeodeticWaypoints(points, amsl, names)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
