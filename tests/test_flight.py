"""Closed-loop flights in lock-step: the runner, navigator and supervisor against the simulator.

Seeded and deterministic (simulated time, plans inline in the tick: ``pace_planning`` off);
the vehicle knows only what its sensor sees.
"""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest
from conftest import SCENES

from outcrop.flight.bench.flight_figures import KEPT_FRACTION, flown_to_planned
from outcrop.flight.bench.lockstep_flight import fly_scene_lockstep
from outcrop.flight.depth_sensor import DepthSensorConfig, SceneDepthSensor
from outcrop.flight.flight_config import FlightConfig
from outcrop.flight.flight_result import FlightResult
from outcrop.flight.mission import Mission
from outcrop.flight.navigator import Navigator
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.sim.state import LandedState, Px4Mode
from outcrop.flight.sim.vehicle import SimVehicle
from outcrop.perception.frame import DepthFrame
from outcrop.planning.scene import Scene, load_scene, scene_from_dict


def navigator_for(scene: Scene, sensor: SceneDepthSensor) -> Navigator:
    config = NavigatorConfig(vehicle_radius_m=scene.vehicle_radius_m, pace_planning=False)
    return Navigator(scene.bounds_min_W, scene.bounds_max_W, sensor.model, config)


def fly(
    scene: Scene, mission: Mission, depth: object | None = None, **sim_kw: object
) -> tuple[FlightResult, SimVehicle]:
    sensor = SceneDepthSensor(scene, DepthSensorConfig(seed=1))
    nav = navigator_for(scene, sensor)
    return asyncio.run(
        fly_scene_lockstep(scene, depth or sensor, nav, mission, FlightConfig(), **sim_kw)  # type: ignore[arg-type]
    )


@pytest.fixture(scope="module")
def pillars() -> Scene:
    return load_scene(SCENES / "pillars.json")


def test_flies_through_unknown_pillars_to_the_goal(pillars: Scene) -> None:
    result, sim = fly(pillars, Mission.to_goal(pillars.goal_W))
    assert result.status == "REACHED", result.reason
    assert sim.crash is None
    # PX4 drifts and lags: the flight keeps 0.8 × the clearance each path was planned with
    # (the flight bench's measure), and never less than 0.8 × the floor
    kept = flown_to_planned(result.track_true_clearance_m, result.track_clearance_m)
    assert kept >= KEPT_FRACTION
    assert result.min_clearance_m is not None and result.min_clearance_m >= 0.8 * 0.2
    assert result.replans >= 2  # the pillars come into view one after the other
    assert result.failsafes == []
    assert np.linalg.norm(result.track_W[-1] - pillars.goal_W) < 0.5
    assert sim.landed_state == LandedState.ON_GROUND  # landed at the goal


def test_goal_inside_an_obstacle_is_refused_before_take_off(pillars: Scene) -> None:
    pillar = pillars.obstacles[0]
    goal = np.array([pillar.center_W[0], pillar.center_W[1], 2.0])  # type: ignore[attr-defined]
    result, sim = fly(pillars, Mission.to_goal(goal))
    assert result.status == "REFUSED"
    assert "inside an obstacle" in (result.reason or "")
    assert not sim.armed and sim.position_W[2] == 0.0


class StallingDepth:
    """The real sensor, silent for ``silent_s`` once the vehicle passes x = ``after_x_m``."""

    def __init__(
        self, sensor: SceneDepthSensor, sim_ref: list[SimVehicle], after_x_m: float, silent_s: float
    ) -> None:
        self.sensor, self.sim_ref = sensor, sim_ref
        self.after_x_m, self.silent_s = after_x_m, silent_s
        self.stalled_at_s: float | None = None
        self.speeds: list[tuple[float, float]] = []

    def due(self, time_s: float) -> bool:
        return self.sensor.due(time_s)

    def drain_events(self, time_s: float) -> list:
        return []

    def capture(
        self, time_s: float, position_W: np.ndarray, roll: float, pitch: float, yaw: float
    ) -> DepthFrame | None:
        if self.stalled_at_s is None and position_W[0] > self.after_x_m:
            self.stalled_at_s = time_s
        if self.stalled_at_s is not None and time_s < self.stalled_at_s + self.silent_s:
            return None
        return self.sensor.capture(time_s, position_W, roll, pitch, yaw)


def test_depth_stopping_mid_flight_brakes_holds_and_resumes(pillars: Scene) -> None:
    sensor = SceneDepthSensor(pillars, DepthSensorConfig(seed=1))
    nav = navigator_for(pillars, sensor)
    depth = StallingDepth(sensor, [], after_x_m=5.0, silent_s=4.0)
    speeds: list[tuple[float, float]] = []
    places: list[np.ndarray] = []

    async def run() -> tuple[FlightResult, SimVehicle]:
        from outcrop.flight.runner import fly_mission
        from outcrop.flight.sim.lockstep import (
            LockstepVehicle,
            scene_clearance,
            sim_config_for,
            sim_crash_probe,
        )

        sim = SimVehicle(sim_config_for(pillars, False), pillars.geometry.signed_distance)
        vehicle = LockstepVehicle(sim)

        def hook(now_s: float) -> None:
            snap = sim.snapshot()
            speeds.append((now_s, float(np.linalg.norm(snap.velocity_W))))
            places.append(snap.position_W.copy())

        result = await fly_mission(
            vehicle,
            vehicle,
            depth,
            nav,
            Mission.to_goal(pillars.goal_W),
            FlightConfig(),
            clearance_probe=scene_clearance(pillars),
            crash_probe=sim_crash_probe(sim),
            progress=None,
            tick_hook=hook,
        )
        return result, sim

    result, sim = asyncio.run(run())
    assert sim.crash is None
    assert depth.stalled_at_s is not None
    brakes = [e for e in result.failsafes if e["kind"] == "BRAKE"]
    assert brakes and "depth stale" in brakes[0]["cause"]
    # the last frame came at most one sensor period before the stall; the brake follows
    # 0.5 s (the staleness limit) after it, within one control tick (failsafe times count
    # from take-off, the first control tick)
    t_brake = speeds[0][0] + brakes[0]["time_s"]
    delay = t_brake - depth.stalled_at_s
    assert 0.5 - sensor.period_s <= delay <= 0.5 + 0.05 + 1e-6
    assert 0.0 < brakes[0]["time_s"] < result.time_s
    # holding: in place from 1.5 s after the brake (2 m/s at 2.5 m/s^2 needs 0.8 s), as far
    # as PX4's drifting estimate lets it (held with the navigator's assist: p99 0.4 m; the
    # velocity PX4 reports does not show the drift)
    window = (t_brake + 1.5, depth.stalled_at_s + 4.0)
    held = [p for (t, _), p in zip(speeds, places, strict=True) if window[0] <= t < window[1]]
    assert held and max(float(np.linalg.norm(p - held[0])) for p in held) < 0.5
    assert any(e["kind"] == "RESUME" for e in result.failsafes)
    assert result.status == "REACHED", result.reason


def test_low_battery_returns_to_launch(pillars: Scene) -> None:
    result, sim = fly(pillars, Mission.to_goal(pillars.goal_W), battery_start_pct=20.4)
    assert result.status == "FAILSAFE"
    assert "battery" in (result.reason or "")
    assert [e["kind"] for e in result.failsafes] == ["RTL"]
    assert sim.mode == Px4Mode.AUTO_RTL


def test_waypoints_with_return_home_in_open_space() -> None:
    scene = scene_from_dict(
        {
            "bounds": {"min": [-5, -5, 0], "max": [15, 15, 8]},
            "start": [0, 0, 2],
            "goal": [10, 10, 2],
            "vehicle": {"radius_m": 0.3},
            "obstacles": [],
        },
        name="open",
    )
    square = np.array([[6.0, 0.0, 2.5], [6.0, 6.0, 2.5], [0.0, 6.0, 2.5], [0.0, 0.0, 2.5]])
    mission = Mission(square, return_home=True)
    result, sim = fly(scene, mission)
    assert result.status == "REACHED", result.reason
    track = np.array(result.track_W)
    for p in square:
        assert np.min(np.linalg.norm(track - p, axis=1)) < 0.5
    assert math.hypot(*sim.position_W[:2]) < 0.5  # landed back home
    # PX4 overshoots the square's corners and its estimate wanders: a fifth more, no detour
    assert result.distance_m == pytest.approx(24.0, rel=0.2)
