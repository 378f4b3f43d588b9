"""The reactive sidestep mode: its state machine, and the thesis's field test in lock-step."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest
from numpy.typing import NDArray

from outcrop.flight.depth_sensor import DepthSensorConfig, SceneDepthSensor
from outcrop.flight.flight_config import FlightConfig
from outcrop.flight.flight_result import FlightResult
from outcrop.flight.mission import Mission, SidestepConfig
from outcrop.flight.runner import fly_mission
from outcrop.flight.sidestep import Phase, SidestepNavigator
from outcrop.flight.sim.lockstep import LockstepVehicle
from outcrop.flight.sim.state import SimVehicleConfig
from outcrop.flight.sim.vehicle import SimVehicle
from outcrop.flight.strategy import Command
from outcrop.perception.frame import SENSORS, DepthFrame
from outcrop.perception.mount import FORWARD_CAM2BODY, body_to_world
from outcrop.planning.scene import Scene, scene_from_dict

BEAM = SENSORS["teraranger-evo-60m"]
DT_S = 0.05
GOAL_W = np.array([10.0, 0.0, 2.0])


def beam_frame(range_m: float, time_s: float, position_W: NDArray[np.float64]) -> DepthFrame:
    """A 1 × 1 frame of the forward beam reading ``range_m`` (NaN: no reading)."""
    pose = body_to_world(position_W, 0.0, 0.0, 0.0) @ FORWARD_CAM2BODY
    depth = np.full((1, 1), range_m, dtype=np.float32)
    return DepthFrame(depth, BEAM.intrinsics, pose, time_s, BEAM.name)


def make_nav(side: str = "left") -> SidestepNavigator:
    nav = SidestepNavigator(
        [-5.0, -10.0, 0.0], [20.0, 10.0, 8.0], BEAM, SidestepConfig(1.0, 3.5, side),
        cruise_speed_m_s=2.0, vehicle_radius_m=0.3, clearance_m=0.2,
    )  # fmt: skip
    nav.set_goal(GOAL_W)
    return nav


class PerfectVehicle:
    """Sits on every set point at once (kinematic): tests the state machine alone."""

    def __init__(self, position_W: NDArray[np.float64]) -> None:
        self.position_W = position_W.astype(np.float64)
        self.velocity_W = np.zeros(3)
        self.yaw_rad = 0.0
        self.time_s = 0.0

    def step(self, nav: SidestepNavigator, range_m: float) -> Command:
        nav.fuse(beam_frame(range_m, self.time_s, self.position_W))
        command = nav.update(self.time_s, self.position_W, self.velocity_W, self.yaw_rad, DT_S)
        self.velocity_W = (command.position_W - self.position_W) / DT_S
        self.position_W = command.position_W.copy()
        self.yaw_rad = command.yaw_rad
        self.time_s += DT_S
        return command

    def run(self, nav: SidestepNavigator, range_m: float, steps: int) -> Command:
        command = self.step(nav, range_m)
        for _ in range(steps - 1):
            command = self.step(nav, range_m)
        return command


def test_no_reading_yet_is_not_ok() -> None:
    nav = make_nav()
    command = nav.update(0.0, np.array([0.0, 0.0, 2.0]), np.zeros(3), 0.0, DT_S)
    assert not command.path_ok
    nav.fuse(beam_frame(math.nan, 0.0, np.array([0.0, 0.0, 2.0])))
    assert nav.range_m == math.inf and not nav.blocked
    assert nav.update(0.05, np.array([0.0, 0.0, 2.0]), np.zeros(3), 0.0, DT_S).path_ok


def test_climbs_then_turns_toward_the_goal() -> None:
    nav = make_nav()
    nav.set_goal(np.array([0.0, 10.0, 4.0]))  # north, 2 m up
    vehicle = PerfectVehicle(np.array([0.0, 0.0, 2.0]))
    command = vehicle.step(nav, math.nan)
    assert nav.phase == Phase.CLIMB
    np.testing.assert_allclose(command.position_W, [0.0, 0.0, 4.0])
    command = vehicle.step(nav, math.nan)  # at altitude: yaw toward the goal, in place
    assert nav.phase == Phase.TURN
    assert command.yaw_rad == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(command.position_W, [0.0, 0.0, 4.0])
    vehicle.step(nav, math.nan)  # facing the goal
    assert nav.phase == Phase.ADVANCE


def test_advances_toward_the_goal_when_clear() -> None:
    nav = make_nav()
    vehicle = PerfectVehicle(np.array([0.0, 0.0, 2.0]))
    command = vehicle.run(nav, 30.0, 40)
    assert nav.phase == Phase.ADVANCE and nav.n_plans == 0
    assert command.velocity_W[0] > 1.5 and abs(command.velocity_W[1]) < 1e-9
    assert 1.0 < vehicle.position_W[0] < 10.0 and vehicle.position_W[1] == 0.0
    assert command.yaw_rad == pytest.approx(0.0)


def test_slows_down_for_a_close_reading() -> None:
    nav = make_nav()
    vehicle = PerfectVehicle(np.array([0.0, 0.0, 2.0]))
    command = vehicle.run(nav, 1.5, 40)
    assert nav.phase == Phase.ADVANCE
    speed = float(np.linalg.norm(command.velocity_W))
    room = 0.5 - nav.config.creep_m
    assert speed == pytest.approx(math.sqrt(2.0 * nav.config.accel_m_s2 * room))
    command = vehicle.run(nav, 1.1, 40)
    speed = float(np.linalg.norm(command.velocity_W))
    assert speed == pytest.approx(nav.config.creep_speed_m_s)


@pytest.mark.parametrize(("side", "sign"), [("left", 1.0), ("right", -1.0)])
def test_holds_and_sidesteps_when_blocked(side: str, sign: float) -> None:
    nav = make_nav(side)
    vehicle = PerfectVehicle(np.array([0.0, 0.0, 2.0]))
    vehicle.run(nav, 30.0, 20)
    stop_W = vehicle.position_W.copy()
    command = vehicle.step(nav, 0.9)
    assert nav.phase == Phase.HOLD
    np.testing.assert_allclose(command.position_W, stop_W)
    np.testing.assert_allclose(command.velocity_W, 0.0)
    vehicle.run(nav, 0.9, 2)  # stopped: the sidestep starts
    assert nav.phase == Phase.SIDESTEP and nav.n_plans == 1
    command = vehicle.run(nav, 0.9, 10)
    assert sign * command.velocity_W[1] > 0.5 and abs(command.velocity_W[0]) < 1e-9
    assert command.yaw_rad == pytest.approx(0.0, abs=0.5)  # still looking at the goal
    for _ in range(80):  # on to the sidestep's end, the beam clear there
        vehicle.step(nav, 5.0)
        if nav.phase != Phase.SIDESTEP:
            break
    assert nav.phase == Phase.ADVANCE and nav.n_plans == 1
    assert sign * vehicle.position_W[1] > 3.5 - nav.config.arrive_tolerance_m
    command = vehicle.run(nav, 5.0, 20)  # toward the goal again
    assert vehicle.position_W[0] > stop_W[0] + 0.5
    goal_dir = (GOAL_W - vehicle.position_W) / np.linalg.norm(GOAL_W - vehicle.position_W)
    assert float(np.dot(command.velocity_W, goal_dir)) > 0.95 * np.linalg.norm(command.velocity_W)


def test_sidesteps_again_while_still_blocked() -> None:
    nav = make_nav()
    vehicle = PerfectVehicle(np.array([0.0, 0.0, 2.0]))
    vehicle.run(nav, 30.0, 20)
    for _ in range(200):
        vehicle.step(nav, 0.9)
        if nav.n_plans == 2:
            break
    assert nav.phase == Phase.SIDESTEP and nav.n_plans == 2  # from the first one's end
    assert vehicle.position_W[1] == pytest.approx(3.5, abs=nav.config.arrive_tolerance_m)
    vehicle.run(nav, 0.9, 20)
    assert vehicle.position_W[1] > 3.5 + 1.0


def test_sidestep_stays_inside_the_bounds() -> None:
    nav = make_nav("right")
    vehicle = PerfectVehicle(np.array([0.0, -8.0, 2.0]))
    nav.set_goal(np.array([10.0, -8.0, 2.0]))
    vehicle.run(nav, 30.0, 5)
    vehicle.run(nav, 0.9, 120)
    assert vehicle.position_W[1] >= -10.0 + nav.config.vehicle_radius_m - 1e-9


# ---------------------------------------------------------------------- the field test
FIELD_SCENE = {
    "bounds": {"min": [-5.0, -10.0, 0.0], "max": [20.0, 10.0, 8.0]},
    "start": [0.0, 0.0, 2.0],
    "goal": [10.0, 0.0, 2.0],
    "vehicle": {"radius_m": 0.3},
    # the football goal with a sheet, ≈ 5 m down the leg
    "obstacles": [{"type": "box", "center": [5.5, 0.0, 1.2], "size": [0.3, 3.0, 2.4]}],
}


def fly_field_test(scene: Scene) -> tuple[FlightResult, SidestepNavigator, SimVehicle]:
    sim = SimVehicle(
        SimVehicleConfig(gcs_port=0, link_enabled=False, spawn_xy_m=(0.0, 0.0),
                         vehicle_radius_m=0.3),
        signed_distance=scene.geometry.signed_distance,
    )  # fmt: skip
    vehicle = LockstepVehicle(sim)
    sensor = SceneDepthSensor(scene, DepthSensorConfig(model="teraranger-evo-60m"))
    mission = Mission(
        np.array([[10.0, 0.0, 2.0]]), strategy="sidestep", sidestep=SidestepConfig(1.0, 3.5, "left")
    )
    nav = SidestepNavigator(
        scene.bounds_min_W, scene.bounds_max_W, sensor.model, mission.sidestep,
        mission.cruise_speed_m_s, vehicle_radius_m=0.3, clearance_m=0.2,
    )  # fmt: skip
    result = asyncio.run(fly_mission(
        vehicle, vehicle, sensor, nav, mission, FlightConfig(),
        clearance_probe=lambda p: scene.geometry.nearest_distance(p) - 0.3,
        crash_probe=lambda: None if sim.crash is None else "crash", progress=None,
    ))  # fmt: skip
    return result, nav, sim


def test_field_test_sidesteps_left_and_reaches_the_goal() -> None:
    scene = scene_from_dict(FIELD_SCENE)
    result, nav, sim = fly_field_test(scene)
    assert result.status == "REACHED", result.reason
    assert sim.crash is None
    assert nav.n_plans >= 1 and result.replans == nav.n_plans
    assert result.failsafes == []
    track = np.array(result.track_W)
    before = (track[:, 1] < 0.1) & (track[:, 0] < 5.35)  # short of the obstacle, on the line
    stop_x = float(track[before, 0].max())  # held near the safety distance
    # PX4 (and the simulator, without its drift) overshoots a stop from 2 m/s by 0.55 m
    assert 5.35 - 1.0 - 0.05 < stop_x < 5.35 - 1.0 + 0.6
    passing = track[np.abs(track[:, 0] - 5.5) < 0.3]
    assert len(passing) > 0 and np.all(passing[:, 1] > 1.5 + 0.3)
    assert result.min_clearance_m is not None and result.min_clearance_m > 0.3
    print(f"field test: {result.time_s:.1f} s, {result.distance_m:.1f} m flown, "
          f"{nav.n_plans} sidestep(s), min clearance {result.min_clearance_m:.2f} m")  # fmt: skip
