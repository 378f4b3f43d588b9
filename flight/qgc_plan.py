"""QGroundControl plans (``.plan``): read one as a :class:`~outcrop.flight.mission.Mission`
(:func:`plan_from_dict`), write a track as one (:func:`plan_json`).

The format is QGroundControl's (dev guide, "Plan File Format"; ``MissionItem::load`` and
``save`` in its source), JSON::

    {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
     "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2,
                 "globalPlanAltitudeMode": 1, "cruiseSpeed": 15, "hoverSpeed": 5,
                 "plannedHomePosition": [47.3977419, 8.545594, 487.989],
                 "items": [{"type": "SimpleItem", "command": 22, "frame": 3,
                            "params": [15, 0, 0, null, 47.3985099, 8.5451002, 50],
                            "autoContinue": true, "doJumpId": 1, "AltitudeMode": 1,
                            "Altitude": 50, "AMSLAltAboveTerrain": null}]},
     "geoFence": {"circles": [], "polygons": [], "version": 2},
     "rallyPoints": {"points": [], "version": 2}}

A SimpleItem is one MAVLink MISSION_ITEM: ``params`` are param1..4, latitude, longitude and
altitude (``null``: NaN, "unchanged"), ``frame`` says what the altitude is above.  What
``outcrop fly`` flies of it (items numbered from 1, as QGroundControl shows them):

- MAV_CMD_NAV_TAKEOFF (22): the take-off, to its altitude; when it has a latitude and
  longitude the vehicle flies there next at that height (as PX4 does), else it is straight
  above home.  The pitch (param1) is a fixed-wing setting.
- MAV_CMD_NAV_WAYPOINT (16): a waypoint, passed without holding (hold time 0) and at the
  heading outcrop chooses (heading NaN: the sensor looks where the vehicle flies); its
  acceptance radius gives way to outcrop's own arrival tolerance.
- MAV_CMD_DO_CHANGE_SPEED (178), ground or air speed (param1 1 or 0): param2 [m/s] is the
  cruise speed (-1: unchanged; the throttle, param3, is a fixed-wing setting).  A mission
  flies one cruise speed: a change after the first waypoint is an error.  Without one, the
  cruise speed is outcrop's 2 m/s (the plan's ``hoverSpeed`` and ``cruiseSpeed`` are
  QGroundControl's estimates; PX4 too flies its own speed unless the plan changes it).
- MAV_CMD_NAV_RETURN_TO_LAUNCH (20), last: back home at the first waypoint's height, and
  land there.
- MAV_CMD_NAV_LAND (21), last: land (``outcrop fly`` lands at the end of every mission);
  at its latitude and longitude, when given, flown to at the previous waypoint's height.

Frames: MAV_FRAME_GLOBAL (0) and MAV_FRAME_GLOBAL_INT (5), altitude above mean sea level;
MAV_FRAME_GLOBAL_RELATIVE_ALT (3) and its _INT (6), above home; MAV_FRAME_MISSION (2) for
the speed change and the return.  Waypoints are placed about PX4's home as PX4 places them
(:mod:`outcrop.flight.geodetic`); ``plannedHomePosition`` is QGroundControl's planning
reference, not PX4's home.

Anything else is a one-line MissionError naming the item, before anything starts: complex
items (survey, corridor scan, structure scan), other commands (DO_JUMP, loiters, ROI,
camera ...), terrain frames (10, 11) and local ones, ``autoContinue: false`` (it waits for
the pilot), a fence or rally points (``outcrop fly``'s geofence is the scene's bounds, and
it returns home), and unknown keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from outcrop import strict_json
from outcrop.flight.geodetic import check_lat_lon_alt
from outcrop.flight.mission import (
    MAX_MISSION_BYTES,
    MAX_WAYPOINTS,
    GeodeticWaypoints,
    Mission,
    MissionError,
    mission_from_dict,
)
from outcrop.flight.vehicle import GeodeticPoint

__all__ = ["plan_document", "plan_from_dict", "plan_json", "read_mission"]

NAV_WAYPOINT, NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF = 16, 20, 21, 22
DO_CHANGE_SPEED = 178
FRAME_MISSION = 2
_AMSL_FRAMES, _ABOVE_HOME_FRAMES = (0, 5), (3, 6)  # MAV_FRAME_GLOBAL(_INT), ..._RELATIVE_ALT(_INT)
_MAX_SPEED_M_S = 10.0  # what a Mission flies at most

_TOP_KEYS = {"fileType", "version", "groundStation", "mission", "geoFence", "rallyPoints"}
_MISSION_KEYS = {
    "version", "firmwareType", "vehicleType", "globalPlanAltitudeMode", "cruiseSpeed",
    "hoverSpeed", "items", "plannedHomePosition",
}  # fmt: skip
_ITEM_KEYS = {
    "type", "command", "frame", "params", "autoContinue", "doJumpId", "AltitudeMode",
    "Altitude", "AMSLAltAboveTerrain",
}  # fmt: skip
_FENCE_KEYS = {"circles", "polygons", "version", "polygon", "breachReturn"}
_RALLY_KEYS = {"points", "version"}


def read_mission(path: str | Path) -> Mission:
    """A mission file (``outcrop.flight.mission``) or a QGroundControl plan (a ``.plan``
    file, or JSON with ``fileType``); MissionError in one line naming the file and what in
    it cannot be flown."""
    p = Path(path)
    try:
        data: Any = strict_json.read_json(p, MAX_MISSION_BYTES, "mission file")
    except strict_json.JsonInputError as exc:
        raise MissionError(str(exc)) from None
    is_plan = p.suffix.lower() == ".plan" or (isinstance(data, dict) and "fileType" in data)
    try:
        return plan_from_dict(data) if is_plan else mission_from_dict(data)
    except MissionError as exc:
        raise MissionError(f"{p}: {exc}") from None


@dataclass
class _Reading:
    """The items read so far."""

    points: list[list[float]] = field(default_factory=list)
    is_amsl: list[bool] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    speed_m_s: float | None = None
    seen_waypoint: bool = False
    seen_takeoff: bool = False
    return_home: bool = False
    ended_by: str | None = None  # the item that ends the mission (return or land)


def plan_from_dict(data: Any) -> Mission:
    """The mission of a QGroundControl plan (the JSON object of a ``.plan`` file)."""
    _check_object(data, _TOP_KEYS, "the plan")
    if data.get("fileType") != "Plan":
        raise MissionError(f"fileType: expected 'Plan', got {data.get('fileType')!r}")
    if data.get("version", 1) != 1:
        raise MissionError(f"version: expected 1, got {data['version']!r}")
    for key, keys, lists in (("geoFence", _FENCE_KEYS, ("circles", "polygons", "polygon")),
                             ("rallyPoints", _RALLY_KEYS, ("points",))):  # fmt: skip
        _check_empty(data.get(key, {}), key, keys, lists)
    if "mission" not in data:
        raise MissionError("missing key 'mission'")
    mission = data["mission"]
    _check_object(mission, _MISSION_KEYS, "mission")
    if mission.get("version", 2) != 2:
        raise MissionError(f"mission.version: expected 2, got {mission['version']!r}")
    home = mission.get("plannedHomePosition", [0.0, 0.0, 0.0])
    if not (isinstance(home, list) and len(home) == 3 and all(_is_number(v) for v in home)):
        raise MissionError(
            f"mission.plannedHomePosition: expected [latitude, longitude, altitude], got {home!r}"
        )
    items = mission.get("items")
    if not isinstance(items, list) or not items:
        raise MissionError("mission.items: expected a list of one or more mission items")
    if len(items) > MAX_WAYPOINTS:
        raise MissionError(f"mission.items: {len(items)} items, more than the {MAX_WAYPOINTS}")
    reading = _Reading()
    for number, item in enumerate(items, start=1):
        _read_item(reading, item, number)
    if not reading.points:
        raise MissionError("mission.items: no take-off, waypoint or landing place to fly to")
    geodetic = GeodeticWaypoints(
        np.array(reading.points), np.array(reading.is_amsl), tuple(reading.names)
    )
    speed = 2.0 if reading.speed_m_s is None else reading.speed_m_s
    return Mission(np.zeros((0, 3)), reading.return_home, "planner", speed,
                   waypoints_geodetic=geodetic)  # fmt: skip


def _read_item(r: _Reading, item: Any, number: int) -> None:
    where = f"item {number}"
    if isinstance(item, dict) and item.get("type") == "ComplexItem":
        kind = item.get("complexItemType", "of unknown kind")
        raise MissionError(
            f"{where}: a complex item ({kind}) cannot be flown by outcrop fly: it flies "
            "take-off, waypoints, speed changes, return to launch and land"
        )
    _check_object(item, _ITEM_KEYS, where)
    if item.get("type") != "SimpleItem":
        raise MissionError(f"{where}: type: expected 'SimpleItem', got {item.get('type')!r}")
    for key in ("command", "frame", "params", "autoContinue"):
        if key not in item:
            raise MissionError(f"{where}: missing key {key!r}")
    command, frame, params = item["command"], item["frame"], item["params"]
    if not (_is_int(command) and _is_int(frame)):
        raise MissionError(f"{where}: command and frame: expected integers, got {command!r}, "
                           f"{frame!r}")  # fmt: skip
    command, frame = int(command), int(frame)
    if not (isinstance(params, list) and len(params) == 7
            and all(v is None or _is_number(v) for v in params)):  # fmt: skip
        raise MissionError(f"{where}: params: expected 7 numbers or nulls, got {params!r}")
    p = [math.nan if v is None else float(v) for v in params]
    what = f"{where} ({_command_name(command)})"
    if r.ended_by is not None:
        raise MissionError(f"{what} comes after {r.ended_by}, which ends the mission")
    if item["autoContinue"] is not True:
        raise MissionError(f"{what}: autoContinue false waits for the pilot there, which "
                           "outcrop fly cannot do")  # fmt: skip
    if command == NAV_WAYPOINT:
        if not (math.isnan(p[0]) or p[0] == 0.0):
            raise MissionError(f"{what}: a hold of {p[0]:g} s cannot be flown (hold time 0)")
        _check_heading(p[3], what)
        _add_point(r, p, frame, what, where)
        r.seen_waypoint = True
    elif command == NAV_TAKEOFF:
        if r.seen_takeoff or r.points:
            raise MissionError(f"{what}: a take-off must come first, and once")
        _check_heading(p[3], what)
        _add_point(r, p, frame, what, f"{where} (take-off)", may_be_above_home=True)
        r.seen_takeoff = True
    elif command == DO_CHANGE_SPEED:
        _change_speed(r, p, what)
    elif command == NAV_RETURN_TO_LAUNCH:
        r.return_home, r.ended_by = True, what
    elif command == NAV_LAND:
        if not (math.isnan(p[4]) and math.isnan(p[5])):
            if not r.points:
                raise MissionError(f"{what}: a landing place before any waypoint")
            _check_frame(frame, what)
            p[6] = r.points[-1][2]  # at the height of the waypoint before, in its frame
            _add_point(r, p, _AMSL_FRAMES[0] if r.is_amsl[-1] else _ABOVE_HOME_FRAMES[0],
                       what, f"{where} (land)")  # fmt: skip
        r.ended_by = what
    else:
        raise MissionError(
            f"{what} cannot be flown by outcrop fly: it flies take-off, waypoints, speed "
            "changes, return to launch and land"
        )


def _add_point(
    r: _Reading, p: list[float], frame: int, what: str, name: str, may_be_above_home: bool = False
) -> None:
    _check_frame(frame, what)
    lat, lon, alt = p[4], p[5], p[6]
    above_home = math.isnan(lat) and math.isnan(lon)
    half = math.isnan(lat) != math.isnan(lon)
    if not math.isfinite(alt) or half or (above_home and not may_be_above_home):
        raise MissionError(f"{what}: expected a latitude, longitude and altitude, got "
                           f"{[lat, lon, alt]}")  # fmt: skip
    if not above_home and not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
        raise MissionError(
            f"{what}: latitude {lat} and longitude {lon}: expected [-90, 90] and [-180, 180] deg"
        )
    r.points.append([lat, lon, alt])
    r.is_amsl.append(frame in _AMSL_FRAMES)
    r.names.append(name)


def _check_frame(frame: int, what: str) -> None:
    if frame not in _AMSL_FRAMES + _ABOVE_HOME_FRAMES:
        raise MissionError(
            f"{what}: frame {_frame_name(frame)} cannot be flown: give altitudes above home "
            "(MAV_FRAME_GLOBAL_RELATIVE_ALT) or above mean sea level (MAV_FRAME_GLOBAL)"
        )


def _check_heading(yaw_deg: float, what: str) -> None:
    if not math.isnan(yaw_deg):
        raise MissionError(
            f"{what}: a heading of {yaw_deg:g} deg cannot be flown: outcrop points its sensor "
            "where it flies (leave the heading unset)"
        )


def _change_speed(r: _Reading, p: list[float], what: str) -> None:
    kind, speed = p[0], p[1]
    if kind not in (0.0, 1.0):
        raise MissionError(f"{what}: speed type {kind:g} (climb or descent speed) cannot be "
                           "flown: give a ground speed (1)")  # fmt: skip
    if speed == -1.0:
        return  # unchanged
    if not (0.0 < speed <= _MAX_SPEED_M_S):
        raise MissionError(f"{what}: speed {speed:g} m/s: expected one in (0, "
                           f"{_MAX_SPEED_M_S:g}] m/s, or -1 (unchanged)")  # fmt: skip
    now = 2.0 if r.speed_m_s is None else r.speed_m_s
    if r.seen_waypoint and speed != now:
        raise MissionError(
            f"{what}: a change of speed to {speed:g} m/s after the first waypoint cannot be "
            f"flown: a mission flies one cruise speed ({now:g} m/s here); set it before "
            "the first waypoint"
        )
    r.speed_m_s = speed


def _check_object(value: Any, keys: set[str], where: str) -> None:
    if not isinstance(value, dict):
        raise MissionError(f"{where}: expected a JSON object, got {value!r:.60}")
    unknown = sorted(set(value) - keys)
    if unknown:
        raise MissionError(
            f"{where}: unknown key {unknown[0]!r} (known: {', '.join(sorted(keys))})"
        )


def _check_empty(value: Any, where: str, keys: set[str], lists: tuple[str, ...]) -> None:
    """A plan's fence or rally points: there may be none."""
    _check_object(value, keys, where)
    for key in lists:
        if value.get(key):
            why = ("the scene's bounds are outcrop fly's geofence" if where == "geoFence"
                   else "outcrop fly returns home")  # fmt: skip
            raise MissionError(f"{where}.{key}: cannot be flown ({why}); leave it empty")


def _command_name(command: int) -> str:
    from pymavlink.dialects.v20 import common as mavlink

    entry = mavlink.enums["MAV_CMD"].get(command)
    return f"{entry.name} ({command})" if entry is not None else f"command {command}"


def _frame_name(frame: int) -> str:
    from pymavlink.dialects.v20 import common as mavlink

    entry = mavlink.enums["MAV_FRAME"].get(frame)
    return f"{entry.name} ({frame})" if entry is not None else f"{frame}"


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _is_int(value: Any) -> bool:
    return _is_number(value) and float(value).is_integer()


def plan_json(
    lat_lon_alt: ArrayLike, home: GeodeticPoint, cruise_speed_m_s: float
) -> dict[str, Any]:
    """A QGroundControl plan that flies through points: a take-off to the first, the cruise
    speed, then waypoints; altitudes above home (MAV_FRAME_GLOBAL_RELATIVE_ALT).

    Parameters
    ----------
    lat_lon_alt : array-like, shape (N, 3), float64, N >= 1
        Latitude, longitude [deg] and altitude above mean sea level [m] of each point.
    home : GeodeticPoint
        PX4's home: the plan's ``plannedHomePosition`` and what altitudes are above.
    cruise_speed_m_s : float
        The speed of its DO_CHANGE_SPEED item [m/s], in (0, 10].
    """
    points = check_lat_lon_alt(lat_lon_alt)
    if len(points) == 0:
        raise ValueError("lat_lon_alt must hold at least one point, got none")
    if not (math.isfinite(cruise_speed_m_s) and 0.0 < cruise_speed_m_s <= _MAX_SPEED_M_S):
        raise ValueError(f"cruise_speed_m_s must be in (0, 10], got {cruise_speed_m_s!r}")
    items: list[dict[str, Any]] = []

    def add(command: int, frame: int, params: list[float | None], height: float | None) -> None:
        item: dict[str, Any] = {"autoContinue": True, "command": command,
                                "doJumpId": len(items) + 1, "frame": frame, "params": params,
                                "type": "SimpleItem"}  # fmt: skip
        if height is not None:  # what QGroundControl shows: the altitude above home
            item.update(AltitudeMode=1, Altitude=height, AMSLAltAboveTerrain=None)
        items.append(item)

    for i, (lat, lon, alt) in enumerate(points.tolist()):
        height = alt - home.alt_amsl_m
        add(NAV_TAKEOFF if i == 0 else NAV_WAYPOINT, _ABOVE_HOME_FRAMES[0],
            [0.0, 0.0, 0.0, None, lat, lon, height], height)  # fmt: skip
        if i == 0:
            add(DO_CHANGE_SPEED, FRAME_MISSION, [1.0, cruise_speed_m_s, -1.0, 0.0, 0, 0, 0], None)
    return plan_document(items, home, cruise_speed_m_s, altitude_mode=1)  # above home


def plan_document(
    items: list[dict[str, Any]], home: GeodeticPoint, cruise_speed_m_s: float, altitude_mode: int
) -> dict[str, Any]:
    """A QGroundControl plan (the module docstring's format) of mission ``items`` for PX4's
    quadrotor, planned about ``home``, no fence nor rally points; ``altitude_mode`` is
    QGroundControl's ``globalPlanAltitudeMode`` (1 above home, 2 above mean sea level)."""
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "outcrop",
        "mission": {
            "version": 2,
            "firmwareType": 12,  # MAV_AUTOPILOT_PX4
            "vehicleType": 2,  # MAV_TYPE_QUADROTOR
            "globalPlanAltitudeMode": altitude_mode,
            "cruiseSpeed": cruise_speed_m_s,
            "hoverSpeed": cruise_speed_m_s,
            "plannedHomePosition": [home.lat_deg, home.lon_deg, home.alt_amsl_m],
            "items": items,
        },
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
    }
