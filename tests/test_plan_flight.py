"""QGroundControl plans flown in lock-step against the simulated PX4: a plan made on the globe
through the simulator's own geodetic origin reaches its points; one that cannot be placed
is refused before take-off; ``outcrop fly`` records the path flown as a plan and as KML."""

from __future__ import annotations

import asyncio
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from outcrop.flight.bench.lockstep_flight import fly_scene_lockstep
from outcrop.flight.depth_sensor import DepthSensorConfig, SceneDepthSensor
from outcrop.flight.flight_config import FlightConfig
from outcrop.flight.flight_result import FlightResult
from outcrop.flight.geodetic import enu2lat_lon_alt
from outcrop.flight.mission import Mission
from outcrop.flight.navigator import Navigator
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.qgc_plan import read_mission
from outcrop.flight.recording import read_telemetry
from outcrop.flight.sim.state import GeodeticOrigin, SimVehicleConfig
from outcrop.flight.sim.vehicle import SimVehicle
from outcrop.flight.vehicle import GeodeticPoint
from outcrop.planning.scene import Scene, scene_from_dict

SCENE = {
    "bounds": {"min": [-4, -4, 0], "max": [12, 10, 8]},
    "start": [2, 1, 2.5],  # the simulated PX4 boots below it: its home is not the origin
    "goal": [8, 5, 3],
    "vehicle": {"radius_m": 0.3},
    "obstacles": [{"type": "box", "center": [10, 8, 3], "size": [1, 1, 6]}],
}
DEFAULTS = SimVehicleConfig(gcs_port=0, link_enabled=False)
ORIGIN = GeodeticOrigin(DEFAULTS.home_lat_deg, DEFAULTS.home_lon_deg, DEFAULTS.home_alt_amsl_m)


def on_globe(point_W: list[float], amsl: bool) -> list[float]:
    """Latitude, longitude and altitude of a world ENU point, by the simulator's own map
    projection (its MAVLink units), the altitude AMSL or above home (z = 0)."""
    lat_e7, lon_e7, alt_mm = ORIGIN.to_geodetic(np.array(point_W))
    return [lat_e7 / 1e7, lon_e7 / 1e7, alt_mm / 1e3 if amsl else point_W[2]]


def item(command: int, frame: int, params: list[Any]) -> dict[str, Any]:
    return {"autoContinue": True, "command": command, "doJumpId": 1, "frame": frame,
            "params": params, "type": "SimpleItem"}  # fmt: skip


def plan_file(tmp_path: Path, points_W: list[list[float]], speed_m_s: float = 2.5) -> Path:
    """Take-off to 2.5 m, the speed, the points (the second one AMSL), return to launch."""
    items = [item(22, 3, [0, 0, 0, None, None, None, 2.5]),
             item(178, 2, [1, speed_m_s, -1, 0, 0, 0, 0])]  # fmt: skip
    for i, p in enumerate(points_W):
        amsl = i == 1
        items.append(item(16, 0 if amsl else 3, [0, 0, 0, None, *on_globe(p, amsl)]))
    items.append(item(20, 2, [0, 0, 0, 0, 0, 0, 0]))
    home = on_globe([2.0, 1.0, 0.0], amsl=True)
    mission = {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15,
               "hoverSpeed": 5, "plannedHomePosition": home, "items": items}  # fmt: skip
    path = tmp_path / "mission.plan"
    path.write_text(json.dumps({"fileType": "Plan", "version": 1, "mission": mission}))
    return path


def fly(scene: Scene, mission: Mission) -> tuple[FlightResult, SimVehicle]:
    sensor = SceneDepthSensor(scene, DepthSensorConfig(seed=1))
    config = NavigatorConfig(vehicle_radius_m=scene.vehicle_radius_m, pace_planning=False,
                             cruise_speed_m_s=mission.cruise_speed_m_s)  # fmt: skip
    nav = Navigator(scene.bounds_min_W, scene.bounds_max_W, sensor.model, config)
    return asyncio.run(fly_scene_lockstep(scene, sensor, nav, mission, FlightConfig()))


@pytest.fixture(scope="module")
def scene() -> Scene:
    return scene_from_dict(SCENE, name="hop")


def test_a_plan_on_the_globe_flies_to_its_points_and_home(tmp_path: Path, scene: Scene) -> None:
    points = [[7.0, 1.0, 3.0], [7.0, 5.0, 3.5]]
    mission = read_mission(plan_file(tmp_path, points))
    assert mission.cruise_speed_m_s == 2.5 and mission.return_home
    result, sim = fly(scene, mission)
    assert result.status == "REACHED", result.reason
    assert sim.crash is None
    home = [2.0, 1.0, 0.0]
    expected = np.array([[2.0, 1.0, 2.5], *points, [2.0, 1.0, 2.5]])  # take-off ... home
    # the point's and home's latitude and longitude, each in steps of 1e-7 deg (1.1 cm)
    np.testing.assert_allclose(result.legs_W, expected, atol=0.016)
    np.testing.assert_allclose(result.home_W, home)
    track = np.array(result.track_W)
    for p in points:
        assert np.min(np.linalg.norm(track - p, axis=1)) < 0.5
    assert math.hypot(sim.position_W[0] - 2.0, sim.position_W[1] - 1.0) < 0.5  # landed home


def test_a_point_that_cannot_be_placed_is_refused_before_take_off(
    tmp_path: Path, scene: Scene
) -> None:
    outside = read_mission(plan_file(tmp_path, [[7.0, 1.0, 3.0], [30.0, 8.0, 3.0]]))
    result, sim = fly(scene, outside)
    assert result.status == "REFUSED" and not sim.armed
    assert "waypoint 2 [29.99" in str(result.reason) and "outside the bounds" in str(result.reason)
    path = plan_file(tmp_path, [[7.0, 1.0, 3.0], [7.0, 5.0, 3.0]])
    data = json.loads(path.read_text())
    data["mission"]["items"][3]["params"][6] = DEFAULTS.home_alt_amsl_m - 1.0  # AMSL: below
    path.write_text(json.dumps(data))
    result, sim = fly(scene, read_mission(path))
    assert result.status == "REFUSED" and not sim.armed
    assert str(result.reason).startswith("item 4 [")
    assert "is -1.00 m above PX4's home" in str(result.reason)


def test_fly_records_the_flown_path_as_a_plan_and_kml(tmp_path: Path, capsys) -> None:
    from outcrop.flight.cli.main import main

    scene_path = tmp_path / "hop.json"
    scene_path.write_text(json.dumps(SCENE))
    out = tmp_path / "flight"
    plan = plan_file(tmp_path, [[7.0, 1.0, 3.0]])
    code = main(["fly", "--lockstep", "--sim", str(scene_path), "--mission", str(plan),
                 "--out", str(out)])  # fmt: skip
    summary = json.loads((out / "flight.json").read_text())
    assert code == 0, summary["reason"]
    capsys.readouterr()
    flown = read_mission(out / "flown.plan")  # back through the reader: it can be flown
    home = json.loads((out / "flown.plan").read_text())["mission"]["plannedHomePosition"]
    np.testing.assert_allclose(home, on_globe([2.0, 1.0, 0.0], amsl=True), atol=1e-9)
    assert flown.cruise_speed_m_s == 2.5
    assert flown.waypoints_geodetic is not None
    track = read_telemetry(out / "telemetry.csv").position_W
    legs = flown.legs(np.array([2.0, 1.0, 0.0]), GeodeticPoint(*home))
    np.testing.assert_allclose(legs[0], track[0], atol=2e-3)  # telemetry.csv: to the mm
    np.testing.assert_allclose(legs[-1], track[-1], atol=2e-3)
    gaps = np.linalg.norm(np.diff(legs, axis=0), axis=1)
    assert np.all(gaps[:-1] >= 2.0 - 1e-6) and np.all(gaps < 2.5)  # every 2 m, or so
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    kml = ET.parse(out / "flown.kml").getroot()
    coordinates = kml.find("k:Document/k:Placemark/k:LineString/k:coordinates", ns)
    assert coordinates is not None and coordinates.text is not None
    lon_lat_alt = np.array([[float(v) for v in c.split(",")] for c in coordinates.text.split()])
    moved = np.any(np.diff(track, axis=0) != 0.0, axis=1)  # to the mm: telemetry.csv's
    assert 1 + np.count_nonzero(moved) <= len(lon_lat_alt) <= len(track)  # each position once
    ends = enu2lat_lon_alt(track[[0, -1]] - [2.0, 1.0, 0.0], GeodeticPoint(*home))
    np.testing.assert_allclose(lon_lat_alt[[0, -1]][:, [1, 0]], ends[:, :2], atol=2e-8)  # 2 mm
