"""Flights at the edge: an opening narrower than the wanted clearance, a goal at a photo
stand-off, a goal that cannot be reached (lock-step, the vehicle knows only what it sees)."""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest

from outcrop.flight.bench.lockstep_flight import fly_scene_lockstep
from outcrop.flight.depth_sensor import DepthSensorConfig, SceneDepthSensor
from outcrop.flight.flight_result import FlightResult
from outcrop.flight.mission import Mission
from outcrop.flight.navigator import Navigator
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.recording import FlightRecorder
from outcrop.flight.sim.vehicle import SimVehicle
from outcrop.planning.scene import Scene, scene_from_dict

RADIUS_M = 0.35


def wall_scene(
    opening_m: float | None,
    goal: tuple = (10.0, -1.0, 2.0),
    opening_z_m: float = 2.0,
    start: tuple = (0.0, 1.0, 2.5),
) -> Scene:
    """A wall across the bounds at x = 6 (0.5 m thick), with one square opening of
    ``opening_m`` centred at (y, z) = (0, ``opening_z_m``), or none."""
    obstacles = []
    if opening_m is None:
        obstacles.append({"type": "box", "center": [6.0, 0.0, 2.5], "size": [0.5, 8.0, 5.0]})
    else:
        h, z = opening_m / 2, opening_z_m
        for cy, sy, cz, sz in (
            ((-4 - h) / 2, 4 - h, 2.5, 5.0),
            ((4 + h) / 2, 4 - h, 2.5, 5.0),
            (0.0, 2 * h, (z - h) / 2, z - h),
            (0.0, 2 * h, (5 + z + h) / 2, 5 - z - h),
        ):
            obstacles.append({"type": "box", "center": [6.0, cy, cz], "size": [0.5, sy, sz]})
    return scene_from_dict(
        {
            "bounds": {"min": [-2.0, -4.0, 0.0], "max": [12.0, 4.0, 5.0]},
            "start": list(start),
            "goal": list(goal),
            "vehicle": {"radius_m": RADIUS_M},
            "obstacles": obstacles,
        },
        name="wall",
    )


def fly(
    scene: Scene, goal: np.ndarray, clearance_m: float = 0.5, record: Path | None = None
) -> tuple[FlightResult, SimVehicle, Navigator]:
    """Fly to ``goal``; with ``record``, a recording there too."""
    sensor = SceneDepthSensor(scene, DepthSensorConfig(seed=2))
    config = NavigatorConfig(
        vehicle_radius_m=RADIUS_M, clearance_m=clearance_m, pace_planning=False
    )  # plans inline: reproducible whatever the machine's load
    nav = Navigator(scene.bounds_min_W, scene.bounds_max_W, sensor.model, config)
    recorder = None if record is None else FlightRecorder(record, sensor.model, sensor.cam2body)
    result, sim = asyncio.run(
        fly_scene_lockstep(scene, sensor, nav, Mission.to_goal(goal), recorder=recorder)
    )
    if recorder is not None:
        recorder.finish(result.to_json(), nav.occupancy)
    return result, sim, nav


def test_an_opening_too_narrow_for_the_wanted_clearance_is_flown_at_less_and_said(
    tmp_path: Path,
) -> None:
    scene = wall_scene(1.5)  # 1.5 m: room for 0.4 m beyond the radius, not the wanted 0.5
    result, sim, _ = fly(scene, scene.goal_W, record=tmp_path / "rec")
    assert result.status == "REACHED", result.reason
    assert sim.crash is None and result.min_clearance_m is not None
    assert 0.2 * 0.8 <= result.min_clearance_m < 0.5
    assert result.low_clearance_legs >= 1 and result.time_below_clearance_s > 0
    summary = result.to_json()
    assert summary["clearance_m"] == 0.5 and summary["clearance_floor_m"] == 0.2
    assert summary["goal_error_m"] < 0.3
    events = (tmp_path / "rec" / "events.jsonl").read_text()
    assert "LOW_CLEARANCE" in events and "below the wanted 0.50 m" in events


def test_a_goal_at_a_photo_stand_off_is_reached_slowly_without_touching() -> None:
    scene = wall_scene(None)
    goal = np.array([6.0 - 0.25 - 0.7, -1.0, 2.0])  # 0.7 m from the wall's face
    result, sim, _ = fly(scene, goal, clearance_m=0.3)
    assert result.status == "REACHED", result.reason
    assert sim.crash is None
    assert result.goal_error_m is not None and result.goal_error_m < 0.3
    track = np.array(result.track_W)
    assert track[:, 0].max() < 6.0 - 0.25 - RADIUS_M  # never touched the wall
    assert result.min_clearance_m is not None and result.min_clearance_m > 0.2


def test_after_a_goal_closer_to_rock_than_wanted_it_lands_where_the_clearance_holds() -> None:
    scene = wall_scene(None)
    face = 6.0 - 0.25
    goal = np.array([face - 0.6, -1.0, 2.0])  # 0.25 m beyond the radius: below the wanted 0.5
    result, sim, _ = fly(scene, goal)
    assert result.status == "REACHED", result.reason
    assert sim.crash is None and sim.position_W[2] < 0.05  # landed, without touching
    assert face - sim.position_W[0] >= RADIUS_M + 0.5 - 0.15  # the wanted clearance, ± drift
    assert abs(sim.position_W[1] - goal[1]) < 0.6  # straight out (PX4 drifts as it lands)


def test_a_goal_behind_a_wall_across_the_bounds_ends_unreachable_with_the_reason() -> None:
    scene = wall_scene(None)
    result, sim, _ = fly(scene, scene.goal_W)
    assert result.status == "UNREACHABLE", result.reason
    assert result.reason is not None and "clearance floor" in result.reason
    assert sim.crash is None and result.time_s > 8.0
    # planning runs beside the loop in wall-clock time, so lock-step flights differ from run
    # to run: mostly it keeps > 0.4 m; once (CI) it searched along the wall at the floor
    # (0.197 m). It never presses on the wall (the trial's 0.147 m of 0.5 m wanted).
    floor = result.clearance_floor_m
    assert floor is not None
    assert result.min_clearance_m is not None and result.min_clearance_m > floor - 0.05


def test_a_wide_sensor_does_not_dive_blind_onto_a_sill() -> None:
    """Taken off 1.35 m in front of a wall at 3.8 m, above an opening 2.1 m across whose
    lintel is at 2.65 m: the plan dives under the lintel toward a sill the camera has not
    seen (flown at speed the vehicle passed 0.21 m from it).  Nothing behind the vehicle
    was seen (it took off there), so it cannot back off there: it stops and crawls down
    (later, with seen space behind it, it may back off a little to look)."""
    scene = wall_scene(2.1, goal=(9.5, 2.0, 3.8), opening_z_m=1.6, start=(4.4, -0.2, 3.8))
    result, sim, _ = fly(scene, scene.goal_W)
    assert result.status == "REACHED", result.reason
    assert sim.crash is None
    # well clear of the dive's 0.21 m, though PX4's drift (here up to 0.66 m/s toward the
    # wall) presses it closer to the wall than the wanted 0.5 m while it crawls down
    assert result.min_clearance_m is not None and result.min_clearance_m >= 0.25


def test_the_bench_compares_the_clearance_flown_with_the_clearance_planned() -> None:
    from outcrop.flight.bench.flight_figures import flown_to_planned

    nan = float("nan")
    # ticks: no path yet, a path planned with 0.5 (flown 0.45), one with 0.2 (flown 0.1),
    # backing away (planned with none)
    assert flown_to_planned([0.9, 0.45, 0.1, 0.05], [nan, 0.5, 0.2, 0.0]) == 0.5
    assert flown_to_planned([0.9, 0.45], [nan, 0.5]) == 0.9
    assert flown_to_planned([0.3], [nan]) == 1.0


def test_the_bench_lowers_the_clearance_to_fit_a_stand_off_goal() -> None:
    from outcrop.flight.bench.flight_figures import bench_clearance_m

    wall = wall_scene(None)
    close = wall_scene(None, goal=(6.0 - 0.25 - 0.75, -1.0, 2.0))
    assert bench_clearance_m(wall) == 0.5  # the goal is 3.75 m from the wall
    assert bench_clearance_m(close) == pytest.approx(0.75 - RADIUS_M - 0.05)
