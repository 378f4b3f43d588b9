"""Mission files: what can be flown, and one-line errors for what cannot."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from outcrop.flight.flight_config import FlightConfig
from outcrop.flight.mission import Mission, MissionError, load_mission


def write(tmp_path: Path, data: object) -> Path:
    path = tmp_path / "mission.json"
    path.write_text(json.dumps(data))
    return path


def test_a_full_mission_file_reads_back(tmp_path: Path) -> None:
    mission = load_mission(
        write(
            tmp_path,
            {
                "waypoints": [[10, 0, 3], [10, 10, 3.5]],
                "return_home": True,
                "strategy": "sidestep",
                "cruise_speed_m_s": 1.5,
                "sidestep": {"safety_distance_m": 1.0, "step_m": 3.5, "side": "right"},
            },
        )
    )
    np.testing.assert_array_equal(mission.waypoints_W, [[10, 0, 3], [10, 10, 3.5]])
    assert mission.return_home and mission.strategy == "sidestep"
    assert mission.cruise_speed_m_s == 1.5 and mission.sidestep.side == "right"
    legs = mission.legs(np.array([1.0, 2.0, 0.0]))
    np.testing.assert_array_equal(legs[-1], [1.0, 2.0, 3.0])  # home at the first height


def test_defaults_and_no_return_home(tmp_path: Path) -> None:
    mission = load_mission(write(tmp_path, {"waypoints": [[5, 0, 2]]}))
    assert mission.strategy == "planner" and not mission.return_home
    assert len(mission.legs(np.zeros(3))) == 1


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"waypoints": [[1, 2, 3]], "speed": 2}, "unknown key 'speed'"),
        ({}, "missing key 'waypoints'"),
        ({"waypoints": []}, "waypoints: expected a list of"),
        ({"waypoints": [[1, 2]]}, "waypoints: expected a list of"),
        ({"waypoints": [[1, 2, "x"]]}, "waypoints: expected a list of"),
        ({"waypoints": [[1, 2, 0]]}, "above the ground"),
        ({"waypoints": [[1, 2, 3]], "strategy": "teleport"}, "strategy: expected one of"),
        ({"waypoints": [[1, 2, 3]], "return_home": "yes"}, "return_home: expected true or false"),
        ({"waypoints": [[1, 2, 3]], "cruise_speed_m_s": 0}, "cruise_speed_m_s"),
        ({"waypoints": [[1, 2, 3]], "strategy": "sidestep", "sidestep": {"side": "up"}},
         "sidestep.side"),
        ({"waypoints": [[1, 2, 3]], "strategy": "sidestep", "sidestep": {"k": 3}},
         "sidestep: unknown key 'k'"),
        ({"waypoints": [[1, 2, 3]], "strategy": "sidestep", "sidestep": {"step_m": -1}},
         "sidestep.step_m"),
        ({"waypoints": [[1, 2, 3]], "sidestep": {"side": "left"}},
         "sidestep: applies to the sidestep strategy only, and this mission's is 'planner'"),
        ({"waypoints": [[1, 2, 3]] * 10_001}, "waypoints: 10001 points, more than the 10000"),
        ([1, 2, 3], "expected a JSON object"),
        ({"waypoints": [[1, 2, 3]], "clearance_m": "wide"}, "clearance_m: expected a number"),
        ({"waypoints": [[1, 2, 3]], "min_clearance_m": -0.1}, "min_clearance_m: expected a"),
        (
            {"waypoints": [[1, 2, 3]], "clearance_m": 0.3, "min_clearance_m": 0.4},
            "min_clearance_m 0.4 is above clearance_m 0.3",
        ),
    ],
)
def test_bad_mission_files_name_the_problem(tmp_path: Path, data: object, message: str) -> None:
    with pytest.raises(MissionError, match=message) as info:
        load_mission(write(tmp_path, data))
    assert "\n" not in str(info.value)
    assert str(tmp_path / "mission.json") in str(info.value)


def test_unreadable_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(MissionError, match="cannot read"):
        load_mission(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{waypoints: [1, 2, 3]")
    with pytest.raises(MissionError, match="invalid JSON at line 1 column 2"):
        load_mission(bad)
    for text, message in (
        ('{"waypoints": [[1, 2, 3]], "waypoints": [[4, 5, 6]]}', "duplicate key 'waypoints'"),
        ('{"waypoints": [[1, NaN, 3]]}', "NaN at line 1 column 20 is not JSON"),
    ):
        bad.write_text(text)
        with pytest.raises(MissionError, match=message):
            load_mission(bad)


def test_to_goal() -> None:
    mission = Mission.to_goal(np.array([3.0, 4.0, 5.0]), 2.5)
    np.testing.assert_array_equal(mission.waypoints_W, [[3.0, 4.0, 5.0]])
    assert mission.cruise_speed_m_s == 2.5


def test_the_mission_may_set_the_wanted_clearance_and_the_floor(tmp_path: Path) -> None:
    data = {"waypoints": [[5, 0, 2]], "clearance_m": 0.3, "min_clearance_m": 0.15}
    mission = load_mission(write(tmp_path, data))
    assert mission.clearance_m == 0.3 and mission.min_clearance_m == 0.15
    plain = load_mission(write(tmp_path, {"waypoints": [[5, 0, 2]]}))
    assert plain.clearance_m is None and plain.min_clearance_m is None  # the options decide


def test_the_default_time_limit_leaves_room_to_search_the_bounds() -> None:
    legs = np.array([[6.0, 0.0, 2.0], [6.0, 8.0, 2.0]])  # 6 m then 8 m
    lo, hi = np.array([-1.0, -2.0, 0.0]), np.array([11.0, 7.0, 5.0])  # 12 m × 9 m: 15 m across
    t = FlightConfig().mission_time_s([0.0, 0.0, 2.0], legs, lo, hi, 2.0)
    assert t == pytest.approx(30.0 + 3.0 * (14.0 + 15.0) / 2.0)
    assert FlightConfig().mission_time_s([0.0, 0.0, 2.0], legs, lo, hi, 1.0) > t  # slower
    assert FlightConfig(timeout_s=12.0).mission_time_s([0.0, 0.0, 2.0], legs, lo, hi, 2.0) == 12.0
