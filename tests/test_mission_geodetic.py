"""Mission files with waypoints on the globe: placed about PX4's home once it is known, and
one-line errors for what cannot be flown."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from outcrop.flight.geodetic import enu2lat_lon_alt
from outcrop.flight.mission import GeodeticWaypoints, Mission, MissionError, load_mission
from outcrop.flight.vehicle import GeodeticPoint

HOME = GeodeticPoint(-25.3444, 131.0369, 863.0)
HOME_W = np.array([5.0, -3.0, 0.2])  # PX4's home is not its local origin


def write(tmp_path: Path, data: object) -> Path:
    path = tmp_path / "mission.json"
    path.write_text(json.dumps(data))
    return path


def lla_of(offsets: list[list[float]]) -> list[list[float]]:
    """Latitude, longitude and height above home of points at ``offsets`` from home [m]."""
    lla = enu2lat_lon_alt(np.array(offsets, dtype=np.float64), HOME)
    lla[:, 2] -= HOME.alt_amsl_m
    return lla.tolist()


def test_waypoints_on_the_globe_are_placed_about_home(tmp_path: Path) -> None:
    offsets = [[10.0, 0.0, 3.0], [10.0, 10.0, 3.5], [-250.0, 400.0, 12.0]]
    mission = load_mission(write(tmp_path, {"waypoints_lla": lla_of(offsets),
                                            "return_home": True}))  # fmt: skip
    assert mission.waypoints_W.shape == (0, 3)  # nothing in world ENU before home is known
    legs = mission.legs(HOME_W, HOME)
    np.testing.assert_allclose(legs[:3], HOME_W + np.array(offsets), atol=1e-6)
    np.testing.assert_allclose(legs[3], [HOME_W[0], HOME_W[1], HOME_W[2] + 3.0], atol=1e-6)


def test_altitudes_above_mean_sea_level(tmp_path: Path) -> None:
    lla = lla_of([[0.0, 20.0, 0.0]])
    lla[0][2] = 870.5  # AMSL: 7.5 m above home
    mission = load_mission(write(tmp_path, {"waypoints_lla": lla, "altitude": "amsl"}))
    np.testing.assert_allclose(mission.legs(HOME_W, HOME), [HOME_W + [0.0, 20.0, 7.5]], atol=1e-6)


def test_the_default_altitude_is_above_home(tmp_path: Path) -> None:
    lla = lla_of([[0.0, 20.0, 4.0]])
    home_first = load_mission(write(tmp_path, {"waypoints_lla": lla}))
    explicit = load_mission(write(tmp_path, {"waypoints_lla": lla, "altitude": "home"}))
    np.testing.assert_array_equal(home_first.legs(HOME_W, HOME), explicit.legs(HOME_W, HOME))


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"waypoints": [[1, 2, 3]], "waypoints_lla": [[0, 0, 3]]},
         "waypoints and waypoints_lla: give one of the two, not both"),
        ({"return_home": True}, "missing key 'waypoints' \\(or 'waypoints_lla', on the globe\\)"),
        ({"waypoints": [[1, 2, 3]], "altitude": "amsl"}, "altitude: goes with waypoints_lla"),
        ({"waypoints_lla": [[0, 0, 3]], "altitude": "agl"},
         "altitude: expected 'home' or 'amsl', got 'agl'"),
        ({"waypoints_lla": [[0, 0, 3]], "altitude": 1}, "altitude: expected 'home' or 'amsl'"),
        ({"waypoints_lla": [[-91, 0, 3]]}, "waypoints_lla\\[0\\]: expected latitude in"),
        ({"waypoints_lla": [[0, 0, 3], [0, 180.5, 3]]},
         "waypoints_lla\\[1\\]: expected latitude in \\[-90, 90\\] deg, longitude in"),
        ({"waypoints_lla": []}, "geodetic waypoints: expected shape \\(N, 3\\), got \\(0, 3\\)"),
        ({"waypoints_lla": [[0, 0]]}, "waypoints_lla: expected a list of \\[latitude, longitude"),
        ({"waypoints_lla": [[0, "north", 3]]}, "waypoints_lla: expected a list of"),
        ({"waypoints_lla": "here"}, "waypoints_lla: expected a list of"),
        ({"waypoints_lla": [[0, 0, 3]] * 10_001}, "waypoints_lla: 10001 points, more than"),
        ({"waypoints_lla": [[0, 0, 3]], "alt": "home"}, "unknown key 'alt'"),
    ],
)
def test_bad_geodetic_missions_name_the_problem(tmp_path: Path, data: object, message: str) -> None:
    with pytest.raises(MissionError, match=message) as info:
        load_mission(write(tmp_path, data))
    assert "\n" not in str(info.value)
    assert str(tmp_path / "mission.json") in str(info.value)


def test_a_waypoint_not_above_home_is_refused_once_home_is_known(tmp_path: Path) -> None:
    lla = lla_of([[0.0, 20.0, 4.0], [0.0, 30.0, 4.0]])
    lla[0][2], lla[1][2] = 867.0, 850.0  # AMSL: 4 m above home, then 13 m below
    mission = load_mission(write(tmp_path, {"waypoints_lla": lla, "altitude": "amsl"}))
    with pytest.raises(MissionError, match=r"waypoints_lla\[1\] \[.*\] is -13.00 m above PX4's "
                       r"home \(at 863.00 m AMSL\): every waypoint must be above the ground"):
        mission.legs(HOME_W, HOME)
    with pytest.raises(MissionError, match="waypoints on the globe need PX4's home on the globe"):
        mission.legs(HOME_W)


def test_geodetic_waypoints_check_what_they_are_given() -> None:
    with pytest.raises(MissionError, match="3 points, 2 altitude references and 3 names"):
        GeodeticWaypoints(np.zeros((3, 3)), np.zeros(2, dtype=bool), ("a", "b", "c"))
    with pytest.raises(MissionError, match="b: expected latitude"):
        GeodeticWaypoints(np.array([[0, 0, 1], [np.nan, 0, 1]]), np.zeros(2, dtype=bool),
                          ("a", "b"))  # fmt: skip
    above_home = GeodeticWaypoints(np.array([[np.nan, np.nan, 2.5]]), np.zeros(1, dtype=bool),
                                   ("take-off",))  # fmt: skip
    np.testing.assert_allclose(above_home.to_world(HOME_W, HOME), [HOME_W + [0, 0, 2.5]])
    with pytest.raises(MissionError, match="give one of the two, not both"):
        Mission(np.array([[1.0, 2.0, 3.0]]), waypoints_geodetic=above_home)
