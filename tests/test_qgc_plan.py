"""QGroundControl plans: what is flown of one, one-line errors naming the item for what
cannot be, and the flown path written back as a plan and as KML."""

from __future__ import annotations

import copy
import json
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from outcrop.flight.flown_path import FLOWN_KML, FLOWN_PLAN, thin_track, write_flown_path
from outcrop.flight.geodetic import enu2lat_lon_alt
from outcrop.flight.mission import MissionError
from outcrop.flight.qgc_plan import plan_json, read_mission
from outcrop.flight.vehicle import GeodeticPoint

HOME = GeodeticPoint(47.3977419, 8.545594, 487.989)
HOME_W = np.array([2.0, 1.0, 0.0])


def at(east_m: float, north_m: float) -> tuple[float, float]:
    lat, lon, _ = enu2lat_lon_alt([[east_m, north_m, 0.0]], HOME)[0]
    return float(lat), float(lon)


def item(command: int, frame: int, params: list[Any], **extra: Any) -> dict[str, Any]:
    return {"AMSLAltAboveTerrain": None, "Altitude": params[6], "AltitudeMode": 1,
            "autoContinue": True, "command": command, "doJumpId": 1, "frame": frame,
            "params": params, "type": "SimpleItem", **extra}  # fmt: skip


def waypoint(east_m: float, north_m: float, height_m: float, frame: int = 3) -> dict[str, Any]:
    return item(16, frame, [0, 0, 0, None, *at(east_m, north_m), height_m])


TAKEOFF = item(22, 3, [15, 0, 0, None, *at(0.0, 0.0), 4.0])
SPEED = item(178, 2, [1, 3.0, -1, 0, 0, 0, 0])
RTL = item(20, 2, [0, 0, 0, 0, 0, 0, 0])


def plan(items: list[dict[str, Any]], **top: Any) -> dict[str, Any]:
    return {
        "fileType": "Plan", "groundStation": "QGroundControl", "version": 1,
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
        "mission": {"cruiseSpeed": 15, "firmwareType": 12, "globalPlanAltitudeMode": 1,
                    "hoverSpeed": 5, "items": items, "vehicleType": 2, "version": 2,
                    "plannedHomePosition": [HOME.lat_deg, HOME.lon_deg, HOME.alt_amsl_m]},
        **top,
    }  # fmt: skip


def write(tmp_path: Path, data: object, name: str = "mission.plan") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


def test_take_off_speed_waypoints_and_return(tmp_path: Path) -> None:
    amsl = waypoint(30.0, 40.0, HOME.alt_amsl_m + 6.0, frame=0)
    items = [TAKEOFF, SPEED, waypoint(30.0, 0.0, 5.0), amsl, waypoint(0.0, 40.0, 5.5, frame=6),
             RTL]  # fmt: skip
    mission = read_mission(write(tmp_path, plan(items)))
    assert mission.cruise_speed_m_s == 3.0 and mission.return_home
    assert mission.waypoints_geodetic is not None
    assert mission.waypoints_geodetic.names == ("item 1 (take-off)", "item 3", "item 4", "item 5")
    legs = mission.legs(HOME_W, HOME)
    expected = [[0, 0, 4], [30, 0, 5], [30, 40, 6], [0, 40, 5.5], [0, 0, 4]]
    np.testing.assert_allclose(legs, HOME_W + np.array(expected), atol=1e-6)


def test_a_take_off_without_a_position_is_above_home_and_the_speed_defaults(
    tmp_path: Path,
) -> None:
    takeoff = item(22, 3, [0, 0, 0, None, None, None, 3.0])
    mission = read_mission(write(tmp_path, plan([takeoff, waypoint(10.0, 0.0, 3.0)])))
    assert mission.cruise_speed_m_s == 2.0 and not mission.return_home  # not the hoverSpeed
    np.testing.assert_allclose(mission.legs(HOME_W, HOME), HOME_W + [[0, 0, 3], [10, 0, 3]],
                               atol=1e-6)  # fmt: skip


def test_a_landing_place_is_flown_to_at_the_height_before(tmp_path: Path) -> None:
    land = item(21, 3, [0, 0, 0, None, *at(-5.0, 8.0), 0.0])
    mission = read_mission(write(tmp_path, plan([waypoint(10.0, 0.0, 3.5), land])))
    np.testing.assert_allclose(mission.legs(HOME_W, HOME), HOME_W + [[10, 0, 3.5], [-5, 8, 3.5]],
                               atol=1e-6)  # fmt: skip
    here = item(21, 2, [0, 0, 0, None, None, None, 0.0])  # land where it is
    mission = read_mission(write(tmp_path, plan([waypoint(10.0, 0.0, 3.5), here])))
    assert len(mission.legs(HOME_W, HOME)) == 1


def test_speed_items_that_change_nothing_mid_mission_are_flown(tmp_path: Path) -> None:
    same = item(178, 2, [0, 3.0, -1, 0, 0, 0, 0])
    unchanged = item(178, 2, [1, -1, -1, 0, 0, 0, 0])
    items = [SPEED, waypoint(5.0, 0.0, 3.0), same, unchanged, waypoint(5.0, 5.0, 3.0)]
    assert read_mission(write(tmp_path, plan(items))).cruise_speed_m_s == 3.0


def test_the_reader_is_chosen_by_suffix_or_file_type(tmp_path: Path) -> None:
    as_json = write(tmp_path, plan([waypoint(5.0, 0.0, 3.0)]), "qgc.json")
    assert read_mission(as_json).waypoints_geodetic is not None
    local = write(tmp_path, {"waypoints": [[5, 0, 3]]}, "m.json")
    np.testing.assert_array_equal(read_mission(local).waypoints_W, [[5, 0, 3]])
    with pytest.raises(MissionError, match="m.plan: the plan: unknown key 'waypoints'"):
        read_mission(write(tmp_path, {"waypoints": [[5, 0, 3]]}, "m.plan"))  # read as a plan


def _edit(path: str, value: Any) -> dict[str, Any]:
    """The good plan with the value at ``path`` ("mission.items.1.frame") replaced."""
    data = copy.deepcopy(plan([TAKEOFF, SPEED, waypoint(10.0, 0.0, 4.0), RTL]))
    *parents, last = path.split(".")
    target: Any = data
    for key in parents:
        target = target[int(key)] if isinstance(target, list) else target[key]
    if value is _DELETE:
        del target[last]
    elif isinstance(target, list):
        target[int(last)] = value
    else:
        target[last] = value
    return data


_DELETE = object()
_WP = "mission.items.2"
COMPLEX = {"type": "ComplexItem", "complexItemType": "survey", "version": 5, "polygon": []}


@pytest.mark.parametrize(
    ("data", "message"),
    [
        # what cannot be flown: items and their settings
        (_edit("mission.items.2", COMPLEX), "item 3: a complex item \\(survey\\) cannot be flown"),
        (_edit("mission.items.2", {**COMPLEX, "complexItemType": "StructureScan"}),
         "item 3: a complex item \\(StructureScan\\)"),
        (_edit(f"{_WP}.command", 177), "item 3 \\(MAV_CMD_DO_JUMP \\(177\\)\\) cannot be flown"),
        (_edit(f"{_WP}.command", 19), "item 3 \\(MAV_CMD_NAV_LOITER_TIME \\(19\\)\\) cannot"),
        (_edit(f"{_WP}.command", 17), "MAV_CMD_NAV_LOITER_UNLIM \\(17\\)\\) cannot be flown"),
        (_edit(f"{_WP}.command", 201), "MAV_CMD_DO_SET_ROI \\(201\\)\\) cannot be flown"),
        (_edit(f"{_WP}.command", 206), "MAV_CMD_DO_SET_CAM_TRIGG_DIST \\(206\\)\\) cannot be"),
        (_edit(f"{_WP}.command", 65000), "item 3 \\(command 65000\\) cannot be flown"),
        (_edit(f"{_WP}.frame", 10), "item 3 \\(MAV_CMD_NAV_WAYPOINT \\(16\\)\\): frame "
                                    "MAV_FRAME_GLOBAL_TERRAIN_ALT \\(10\\) cannot be flown"),
        (_edit(f"{_WP}.frame", 11), "frame MAV_FRAME_GLOBAL_TERRAIN_ALT_INT \\(11\\) cannot"),
        (_edit(f"{_WP}.frame", 1), "frame MAV_FRAME_LOCAL_NED \\(1\\) cannot be flown"),
        (_edit(f"{_WP}.params.0", 5), "item 3 .*: a hold of 5 s cannot be flown"),
        (_edit(f"{_WP}.params.3", 90), "item 3 .*: a heading of 90 deg cannot be flown"),
        (_edit("mission.items.0.params.3", 45), "item 1 .*: a heading of 45 deg"),
        (_edit(f"{_WP}.autoContinue", False), "item 3 .*: autoContinue false waits for the"),
        (_edit(f"{_WP}.params.4", None), "item 3 .*: expected a latitude, longitude and"),
        (_edit(f"{_WP}.params.6", None), "item 3 .*: expected a latitude, longitude and"),
        (_edit(f"{_WP}.params.4", 95.0), "item 3 .*: latitude 95.0 and longitude"),
        (_edit(_WP, copy.deepcopy(TAKEOFF)), "item 3 .*TAKEOFF.*: a take-off must come first"),
        (_edit("mission.items.3", waypoint(0.0, 1.0, 3.0)), None),  # no return: fine
        (_edit("mission.items.1.params.1", 12), "item 2 .*: speed 12 m/s: expected one in "
                                                "\\(0, 10\\] m/s, or -1"),
        (_edit("mission.items.1.params.1", -2), "item 2 .*: speed -2 m/s"),
        (_edit("mission.items.1.params.0", 2), "item 2 .*: speed type 2 \\(climb or descent"),
        (_edit("mission.items.3", {**SPEED, "params": [1, 4.0, -1, 0, 0, 0, 0]}),
         "item 4 \\(MAV_CMD_DO_CHANGE_SPEED \\(178\\)\\): a change of speed to 4 m/s after the "
         "first waypoint cannot be flown: a mission flies one cruise speed \\(3 m/s here\\)"),
        (plan([TAKEOFF, RTL, waypoint(1.0, 1.0, 3.0)]),
         "item 3 \\(MAV_CMD_NAV_WAYPOINT \\(16\\)\\) comes after item 2 "
         "\\(MAV_CMD_NAV_RETURN_TO_LAUNCH \\(20\\)\\), which ends the mission"),
        (plan([waypoint(1, 1, 3), item(21, 3, [0, 0, 0, None, None, None, 0]), RTL]),
         "item 3 .* comes after item 2 \\(MAV_CMD_NAV_LAND \\(21\\)\\)"),
        (plan([item(21, 3, [0, 0, 0, None, *at(1.0, 1.0), 0])]),
         "item 1 .*LAND.*: a landing place before any waypoint"),
        (plan([SPEED, RTL]), "mission.items: no take-off, waypoint or landing place to fly to"),
        # fence and rally points
        (_edit("geoFence.polygons", [{"polygon": [[0, 0], [0, 1], [1, 1]], "inclusion": True}]),
         "geoFence.polygons: cannot be flown \\(the scene's bounds are outcrop fly's geofence"),
        (_edit("geoFence.circles", [{"circle": {"center": [0, 0], "radius": 5}}]),
         "geoFence.circles: cannot be flown"),
        (_edit("rallyPoints.points", [[47.39, 8.54, 500]]),
         "rallyPoints.points: cannot be flown \\(outcrop fly returns home\\)"),
        # the file's shape
        (_edit("fileType", "Mission"), "fileType: expected 'Plan', got 'Mission'"),
        (_edit("version", 2), "version: expected 1, got 2"),
        (_edit("mission.version", 3), "mission.version: expected 2, got 3"),
        (_edit("author", "me"), "the plan: unknown key 'author'"),
        (_edit("mission.speed", 3), "mission: unknown key 'speed'"),
        (_edit(f"{_WP}.note", "x"), "item 3: unknown key 'note'"),
        (_edit("mission", _DELETE), "missing key 'mission'"),
        (_edit("mission", []), "mission: expected a JSON object"),
        (_edit("mission.items", []), "mission.items: expected a list of one or more"),
        (_edit("mission.items", {}), "mission.items: expected a list of one or more"),
        (_edit("mission.items", [waypoint(1, 0, 3)] * 10_001), "10001 items, more than the 10000"),
        (_edit("mission.plannedHomePosition", [47.0, 8.0]), "mission.plannedHomePosition: "
                                                            "expected \\[latitude, longitude"),
        (_edit("mission.items.2", [16, 3]), "item 3: expected a JSON object"),
        (_edit(f"{_WP}.type", "MissionItem"), "item 3: type: expected 'SimpleItem'"),
        (_edit(f"{_WP}.params", _DELETE), "item 3: missing key 'params'"),
        (_edit(f"{_WP}.autoContinue", _DELETE), "item 3: missing key 'autoContinue'"),
        (_edit(f"{_WP}.params", [0, 0, 0, None, 47.0, 8.0]), "item 3: params: expected 7 numbers"),
        (_edit(f"{_WP}.params.0", "x"), "item 3: params: expected 7 numbers or nulls"),
        (_edit(f"{_WP}.command", 16.5), "item 3: command and frame: expected integers"),
        (_edit(f"{_WP}.frame", True), "item 3: command and frame: expected integers"),
        ([1, 2], "the plan: expected a JSON object"),
    ],
)
def test_what_cannot_be_flown_is_one_line_naming_it(
    tmp_path: Path, data: Any, message: str | None
) -> None:
    path = write(tmp_path, data)
    if message is None:
        assert read_mission(path).legs(HOME_W, HOME).shape == (3, 3)
        return
    with pytest.raises(MissionError, match=message) as info:
        read_mission(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_strict_json_and_size(tmp_path: Path) -> None:
    path = tmp_path / "nan.plan"
    path.write_text(json.dumps(plan([waypoint(1.0, 0.0, 3.0)])).replace("null", "NaN", 1))
    with pytest.raises(MissionError, match="NaN at line 1 column .* is not JSON"):
        read_mission(path)
    with pytest.raises(MissionError, match="cannot read"):
        read_mission(tmp_path / "absent.plan")


def test_a_written_plan_reads_back_to_its_points(tmp_path: Path) -> None:
    offsets = np.array([[0.0, 0.0, 2.5], [12.0, -3.0, 2.5], [40.0, 25.0, 6.0]])
    data = plan_json(enu2lat_lon_alt(offsets, HOME), HOME, 1.5)
    mission = read_mission(write(tmp_path, data))
    assert mission.cruise_speed_m_s == 1.5
    np.testing.assert_allclose(mission.legs(HOME_W, HOME), HOME_W + offsets, atol=1e-6)
    assert data["mission"]["plannedHomePosition"] == [HOME.lat_deg, HOME.lon_deg, 487.989]
    with pytest.raises(ValueError, match="at least one point"):
        plan_json(np.zeros((0, 3)), HOME, 1.5)
    with pytest.raises(ValueError, match="cruise_speed_m_s must be in \\(0, 10\\]"):
        plan_json(enu2lat_lon_alt(offsets, HOME), HOME, 0.0)


def test_thinning_keeps_the_ends_and_a_few_metres_between() -> None:
    track = np.column_stack([np.linspace(0.0, 10.0, 101), np.zeros(101), np.full(101, 3.0)])
    thin = thin_track(track, 2.0)
    np.testing.assert_allclose(thin[:, 0], [0, 2, 4, 6, 8, 10], atol=1e-9)
    assert len(thin_track(track[:1], 2.0)) == 1
    np.testing.assert_array_equal(thin_track(track[:5], 2.0), track[[0, 4]])  # 0.4 m: the ends
    with pytest.raises(ValueError, match="track_W must have shape \\(N, 3\\) with N >= 1"):
        thin_track(np.zeros((0, 3)), 2.0)
    with pytest.raises(ValueError, match="spacing_m must be finite and > 0"):
        thin_track(track, 0.0)


def test_the_flown_path_loads_as_a_plan_and_as_kml(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 2 * np.pi, 400)
    track = HOME_W + np.column_stack([20 * np.cos(t), 20 * np.sin(t), 3 + 0.5 * np.sin(3 * t)])
    track += rng.normal(0.0, 0.01, track.shape)
    written = write_flown_path(tmp_path, track, HOME_W, HOME, 2.5)
    assert written == [tmp_path / FLOWN_PLAN, tmp_path / FLOWN_KML]
    mission = read_mission(tmp_path / FLOWN_PLAN)
    legs = mission.legs(HOME_W, HOME)
    np.testing.assert_allclose(legs, thin_track(track - HOME_W, 2.0) + HOME_W, atol=1e-6)
    assert 55 <= len(legs) <= 70 and mission.cruise_speed_m_s == 2.5  # 125 m every 2 m
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    root = ET.parse(tmp_path / FLOWN_KML).getroot()
    line = root.find("k:Document/k:Placemark/k:LineString/k:coordinates", ns)
    assert line is not None and line.text is not None
    lon_lat_alt = np.array([[float(v) for v in c.split(",")] for c in line.text.split()])
    expected = enu2lat_lon_alt(track - HOME_W, HOME)
    np.testing.assert_allclose(lon_lat_alt[:, [1, 0]], expected[:, :2], atol=1e-9)
    np.testing.assert_allclose(lon_lat_alt[:, 2], expected[:, 2], atol=1e-3)
    mode = root.find("k:Document/k:Placemark/k:LineString/k:altitudeMode", ns)
    assert mode is not None and mode.text == "absolute"


def test_no_flown_path_without_a_track_or_a_home(tmp_path: Path) -> None:
    assert write_flown_path(tmp_path, np.zeros((0, 3)), HOME_W, HOME, 2.0) == []
    assert write_flown_path(tmp_path, np.ones((3, 3)), None, None, 2.0) == []
    assert list(tmp_path.iterdir()) == []
