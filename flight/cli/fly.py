"""``outcrop fly``: the project's main job — fly a mission with live mapping and replanning.

    outcrop fly [--sim SCENE | --connect URL [--synthetic-depth SCENE]]
                [--goal X,Y,Z | --mission FILE] [--sensor MODEL] [--out DIR] [--json OUT]

- ``--sim SCENE`` (the default, with the bundled outcrop face): a simulated PX4 vehicle
  runs in this process on UDP loopback and MAVSDK flies it, exactly as it would fly PX4;
  the on-board depth sensor renders the scene at the vehicle's pose.  ``--lockstep``
  drives the same simulator in simulated time without MAVSDK (fast, for quick looks).
- ``--connect URL``: a real PX4 (SITL or aircraft) through MAVSDK; ``--synthetic-depth
  SCENE`` renders depth from the scene at the pose the vehicle reports (PX4 SITL simulates
  no depth camera), and the scene's bounds are the geofence.

The vehicle knows nothing in advance but what its own sensor sees.  Every flight writes a
recording (``--out``, default ``out/flight-<UTC time>``): depth frames and poses
(TUM), ``telemetry.csv``, ``plans.jsonl``, ``events.jsonl``, ``map.bt``, ``flight.json``
and the pictures.  Exit 0 only for REACHED; otherwise one line naming the reason.
"""

from __future__ import annotations

import argparse
import asyncio
import datetime
import json
import math
import signal
import socket
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from outcrop.flight.cli.flight_plots import plot_recording
from outcrop.flight.cli.options import parse_point, write_json
from outcrop.flight.depth_sensor import DepthSensorConfig, SceneDepthSensor
from outcrop.flight.flight_config import FlightConfig
from outcrop.flight.flight_result import FlightResult
from outcrop.flight.link_flight import fly_over_link
from outcrop.flight.mavsdk_session import quiet_mavsdk_log
from outcrop.flight.mission import Mission, MissionError, load_mission
from outcrop.flight.navigator import Navigator
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.recording import FlightRecorder
from outcrop.flight.runner import print_progress
from outcrop.flight.strategy import Strategy
from outcrop.flight.vehicle import Clock, WallClock
from outcrop.planning.obstacles import SceneError
from outcrop.planning.scene import Scene, load_scene

__all__ = ["run_fly"]

BUNDLED_SCENE = Path(__file__).resolve().parents[2] / "datasets" / "scenes" / "outcrop_face.json"


@dataclass
class _Setup:
    scene: Scene
    mission: Mission
    sensor: SceneDepthSensor
    navigator: Strategy
    out_dir: Path
    config: FlightConfig


def run_fly(args: argparse.Namespace) -> int:
    """Run ``outcrop fly``; return the exit code (0 only for REACHED)."""
    try:
        setup = _prepare(args)
    except (SceneError, MissionError) as exc:
        print(f"outcrop fly: {exc}", file=sys.stderr)
        return 1
    quiet_mavsdk_log()
    recorder = FlightRecorder(setup.out_dir, setup.sensor.model, setup.sensor.cam2body)
    try:
        result = asyncio.run(_fly(args, setup, recorder))
    except BaseException:
        recorder.abort()
        raise
    result.recording = str(setup.out_dir)
    summary = result.to_json()
    boxes = setup.navigator.extractor.boxes() if hasattr(setup.navigator, "extractor") else None
    lo = boxes.lo_W if boxes is not None else np.zeros((0, 3))
    hi = boxes.hi_W if boxes is not None else np.zeros((0, 3))
    occupancy = getattr(setup.navigator, "occupancy", None)
    if occupancy is None:  # the reactive mode keeps no map: an empty one is recorded
        from outcrop.mapping.occupancy import OccupancyMap
        from outcrop.mapping.occupancy_types import MappingConfig

        occupancy = OccupancyMap(MappingConfig())
    legs = result.legs_W if len(result.legs_W) else setup.mission.waypoints_W
    wanted = result.clearance_m if result.clearance_m is not None else math.inf
    below = np.asarray(result.track_true_clearance_m) < wanted - 0.01
    draw = lambda root: plot_recording(root, lo, hi, legs, below)  # noqa: E731
    recorder.finish(summary, occupancy, draw=draw)
    if args.json:
        write_json(summary, args.json)
    if args.json != "-":
        print(json.dumps(summary))
    if result.status != "REACHED":
        print(f"outcrop fly: {result.status}: {result.reason}", file=sys.stderr)
        return 1
    return 0


def _prepare(args: argparse.Namespace) -> _Setup:
    if args.connect is None and args.synthetic_depth is not None:
        raise MissionError(
            "--synthetic-depth goes with --connect (with --sim the scene is the sim's)"
        )
    if args.connect is not None and args.synthetic_depth is None:
        raise MissionError(
            "--connect needs --synthetic-depth SCENE: no live depth sensor is "
            "wired into outcrop fly yet"
        )
    scene_path = args.synthetic_depth if args.connect else (args.sim or BUNDLED_SCENE)
    scene = load_scene(scene_path)
    if args.mission:
        if args.cruise_m_s is not None:
            raise MissionError(
                "--cruise-m-s goes with --goal; a mission file sets cruise_speed_m_s"
            )
        mission = load_mission(args.mission)
    else:
        try:
            goal = np.array(parse_point(args.goal, "--goal")) if args.goal else scene.goal_W
        except ValueError as exc:
            raise MissionError(str(exc)) from None
        mission = Mission.to_goal(goal, 2.0 if args.cruise_m_s is None else args.cruise_m_s)
    model = args.sensor or (
        "teraranger-evo-60m" if mission.strategy == "sidestep" else "realsense-d435"
    )
    sensor = SceneDepthSensor(scene, DepthSensorConfig(model=model, seed=args.seed))
    clearance, floor = _clearances(args, mission)
    navigator = _navigator(scene, mission, sensor, clearance, floor)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H-%M-%S")
    out_dir = Path(args.out) if args.out else Path("out") / f"flight-{stamp}"
    if out_dir.exists() and any(out_dir.iterdir()):
        raise MissionError(f"--out {out_dir}: exists and is not empty; refusing to overwrite")
    config = FlightConfig(timeout_s=args.timeout_s, on_interrupt=args.on_interrupt)
    return _Setup(scene, mission, sensor, navigator, out_dir, config)


def _clearances(args: argparse.Namespace, mission: Mission) -> tuple[float, float]:
    """The wanted clearance and the floor: the options', else the mission's, else 0.5 and
    0.2 (the floor no higher than the wanted clearance unless asked)."""
    wanted = args.clearance_m if args.clearance_m is not None else mission.clearance_m
    wanted = 0.5 if wanted is None else wanted
    floor = args.min_clearance_m if args.min_clearance_m is not None else mission.min_clearance_m
    floor = min(0.2, wanted) if floor is None else floor
    for option, value in (("--clearance-m", wanted), ("--min-clearance-m", floor)):
        if not (math.isfinite(value) and 0.0 <= value <= 10.0):
            raise MissionError(f"{option}: expected a number in [0, 10], got {value:g}")
    if floor > wanted:
        raise MissionError(
            f"--min-clearance-m {floor:g} is above --clearance-m {wanted:g}: the floor must "
            "not be above the wanted clearance"
        )
    return wanted, floor


def _navigator(
    scene: Scene, mission: Mission, sensor: SceneDepthSensor, clearance_m: float, floor_m: float
) -> Strategy:
    config = NavigatorConfig(
        cruise_speed_m_s=mission.cruise_speed_m_s,
        vehicle_radius_m=scene.vehicle_radius_m,
        clearance_m=clearance_m,
        min_clearance_m=floor_m,
    )
    if mission.strategy == "sidestep":
        from outcrop.flight.sidestep import SidestepNavigator

        return SidestepNavigator(
            scene.bounds_min_W,
            scene.bounds_max_W,
            sensor.model,
            mission.sidestep,
            mission.cruise_speed_m_s,
            scene.vehicle_radius_m,
            clearance_m,
        )
    return Navigator(scene.bounds_min_W, scene.bounds_max_W, sensor.model, config)


class _Interrupted:
    """Ctrl-C and SIGTERM, caught while the flight runs: the runner brakes and ends the
    flight its way (a second one stops the program at once, as usual)."""

    def __init__(self) -> None:
        self.why: str | None = None
        self._previous = {sig: signal.signal(sig, self._caught) for sig in _SIGNALS}

    def _caught(self, signum: int, _frame: object) -> None:
        self.why = f"interrupted ({signal.Signals(signum).name})"
        self.close()

    def __call__(self) -> str | None:
        return self.why

    def close(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


_SIGNALS = (signal.SIGINT, signal.SIGTERM)


async def _fly(args: argparse.Namespace, s: _Setup, recorder: FlightRecorder) -> FlightResult:
    interrupt = _Interrupted()
    try:
        return await _fly_with(args, s, recorder, interrupt)
    finally:
        interrupt.close()


async def _fly_with(
    args: argparse.Namespace, s: _Setup, recorder: FlightRecorder, interrupt: _Interrupted
) -> FlightResult:
    from outcrop.flight.bench.lockstep_flight import fly_scene_lockstep
    from outcrop.flight.sim.dynamics import DynamicsConfig
    from outcrop.flight.sim.lockstep import scene_clearance, sim_config_for, sim_crash_probe
    from outcrop.flight.sim.vehicle import SimVehicle

    scene = s.scene
    dynamics = DynamicsConfig(gust_std_m_s2=args.gust_m_s2, seed=args.seed)

    async def over_link(url: str, clock: Clock, sim: SimVehicle | None) -> FlightResult:
        return await fly_over_link(
            url, args.connect_timeout_s, clock, s.sensor, s.navigator, s.mission, s.config,
            recorder=recorder, clearance_probe=scene_clearance(scene),
            crash_probe=None if sim is None else sim_crash_probe(sim), interrupt=interrupt,
        )  # fmt: skip

    if args.lockstep:
        result, _ = await fly_scene_lockstep(
            scene,
            s.sensor,
            s.navigator,
            s.mission,
            s.config,
            recorder=recorder,
            progress=print_progress,
            interrupt=interrupt,
            dynamics=dynamics,
        )
        return result
    if args.connect:
        return await over_link(args.connect, WallClock(), None)
    config = sim_config_for(scene, True, _free_udp_port(), dynamics=dynamics)
    with SimVehicle(config, signed_distance=scene.geometry.signed_distance) as sim:
        sim.start(args.time_scale)
        url = f"udpin://127.0.0.1:{config.gcs_port}"
        return await over_link(url, _SimClock(sim, args.time_scale), sim)


class _SimClock:
    """The in-process simulator's time, waited on in wall-clock time (``time_scale``)."""

    simulated = False  # it runs on while the loop works

    def __init__(self, sim: Any, time_scale: float) -> None:
        self.sim, self.time_scale = sim, time_scale

    def now(self) -> float:
        return float(self.sim.time_s)

    async def sleep_until(self, time_s: float) -> None:
        await asyncio.sleep(max(0.0, (time_s - self.sim.time_s) / self.time_scale))


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])
