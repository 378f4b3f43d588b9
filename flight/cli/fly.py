"""``outcrop fly``: the project's main job — fly a mission with live mapping and replanning.

    outcrop fly [--sim SCENE | --connect URL [--synthetic-depth SCENE | --area SCENE]]
                [--depth SOURCE]
                [--goal X,Y,Z | --mission FILE] [--sensor MODEL] [--out DIR] [--json OUT]

- ``--sim SCENE`` (the default, with the bundled outcrop face): a simulated PX4 vehicle
  runs in this process on UDP loopback and MAVSDK flies it, exactly as it would fly PX4;
  the on-board depth sensor renders the scene at the vehicle's pose.  ``--lockstep``
  drives the same simulator in simulated time without MAVSDK (fast, for quick looks).
- ``--connect URL``: a real PX4 (SITL or aircraft) through MAVSDK; ``--synthetic-depth
  SCENE`` renders depth from the scene at the pose the vehicle reports (PX4 SITL simulates
  no depth camera), and the scene's bounds are the geofence.
- ``--depth SOURCE``: the aircraft's own sensor instead (``realsense[:SERIAL]``,
  ``bag:FILE``, ``evo64px:PORT``, ``evo60m:PORT``; ``outcrop.flight.cli.fly_depth``), its
  frames placed by their time; with ``--connect``, ``--area SCENE`` is the geofence.
- ``--mission FILE``: a mission file (waypoints in world ENU or on the globe:
  ``outcrop.flight.mission``) or a QGroundControl ``.plan`` (``outcrop.flight.qgc_plan``).

The vehicle knows nothing in advance but what its own sensor sees.  Every flight writes a
recording (``--out``, default ``out/flight-<UTC time>``): depth frames and poses
(TUM), ``telemetry.csv``, ``plans.jsonl``, ``events.jsonl``, ``map.bt``, ``flight.json``,
the pictures, and the path flown on the globe (``flown.plan`` for QGroundControl,
``flown.kml``).  Exit 0 only for REACHED; otherwise one line naming the reason.
"""

from __future__ import annotations

import argparse
import asyncio
import datetime
import math
import re
import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from outcrop import strict_json
from outcrop.flight.cli.flight_plots import plot_recording
from outcrop.flight.cli.fly_depth import check_depth_options, live_depth, scene_option
from outcrop.flight.cli.options import parse_point, write_json
from outcrop.flight.depth_devices import DepthDeviceError
from outcrop.flight.depth_sensor import DepthSensorConfig, SceneDepthSensor
from outcrop.flight.flight_config import FlightConfig
from outcrop.flight.flight_result import FlightResult
from outcrop.flight.flown_path import write_flown_path
from outcrop.flight.link_flight import fly_over_link
from outcrop.flight.live_depth import LiveDepth
from outcrop.flight.mavsdk_session import quiet_mavsdk_log
from outcrop.flight.mission import Mission, MissionError
from outcrop.flight.navigator import Navigator
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.qgc_plan import read_mission
from outcrop.flight.recording import FlightRecorder
from outcrop.flight.runner import print_progress
from outcrop.flight.strategy import Strategy
from outcrop.flight.vehicle import Clock, WallClock
from outcrop.output_files import OutputError, claim_dir, claim_file
from outcrop.perception.mount import FORWARD_CAM2BODY, MountError, load_mount
from outcrop.planning.obstacles import SceneError
from outcrop.planning.scene import Scene, is_inside_bounds, load_scene

__all__ = ["run_fly"]

BUNDLED_SCENE = Path(__file__).resolve().parents[2] / "datasets" / "scenes" / "outcrop_face.json"


@dataclass
class _Setup:
    scene: Scene
    mission: Mission
    sensor: SceneDepthSensor | LiveDepth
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
    live = setup.sensor if isinstance(setup.sensor, LiveDepth) else None
    try:
        if live is not None:
            live.open()  # before take-off: a sensor that does not answer flies nowhere
    except DepthDeviceError as exc:
        print(f"outcrop fly: --depth {args.depth}: {exc}", file=sys.stderr)
        return 1
    recorder = FlightRecorder(setup.out_dir, setup.sensor.model, setup.sensor.cam2body)
    interrupt = _Interrupted(recorder)  # until the recording is closed
    try:
        result = asyncio.run(_fly(args, setup, recorder, interrupt))
        result.depth = None if live is None else live.counts()
    except BaseException as exc:  # stopped at once, or a bug: what is known is kept
        hard = isinstance(exc, KeyboardInterrupt)
        why = "stopped at once" if hard else " ".join(f"{type(exc).__name__}: {exc}".split())
        stopped = {"status": "INTERRUPTED" if hard else "ERROR", "reason": why}
        recorder.abort(stopped, getattr(setup.navigator, "occupancy", None))
        raise
    finally:
        if live is not None:
            live.close()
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

    def draw(root: Path) -> None:  # the pictures, and the path flown on the globe
        plot_recording(root, lo, hi, legs, below)
        track, cruise = result.track_W, setup.mission.cruise_speed_m_s
        write_flown_path(root, track, result.home_W, result.home_geodetic, cruise)

    recorder.finish(summary, occupancy, draw=draw)
    interrupt.close()
    if args.json:
        write_json(summary, args.json)
    if args.json != "-":
        print(strict_json.dumps(summary))
    if result.status != "REACHED":
        print(f"outcrop fly: {result.status}: {result.reason}", file=sys.stderr)
        return 1
    return 0


def _prepare(args: argparse.Namespace) -> _Setup:
    _check_mode(args)
    scene_path = scene_option(args) or BUNDLED_SCENE
    scene = load_scene(scene_path)
    if not args.connect:
        _check_take_off(scene)
    if args.mission:
        if args.cruise_m_s is not None:
            raise MissionError(
                "--cruise-m-s goes with --goal; a mission file sets cruise_speed_m_s"
            )
        mission = read_mission(args.mission)
    else:
        try:
            goal = np.array(parse_point(args.goal, "--goal")) if args.goal else scene.goal_W
        except ValueError as exc:
            raise MissionError(str(exc)) from None
        mission = Mission.to_goal(goal, 2.0 if args.cruise_m_s is None else args.cruise_m_s)
    _check_inside(scene, mission, "--goal" if args.goal else "waypoints")
    model = args.sensor or (
        "teraranger-evo-60m" if mission.strategy == "sidestep" else "realsense-d435"
    )
    try:
        cam2body = load_mount(args.mount) if args.mount else FORWARD_CAM2BODY
    except MountError as exc:
        raise MissionError(str(exc)) from None
    sensor: SceneDepthSensor | LiveDepth = (
        live_depth(args, cam2body)
        if args.depth
        else SceneDepthSensor(scene, DepthSensorConfig(model=model, seed=args.seed), cam2body)
    )
    clearance, floor = _clearances(args, mission)
    navigator = _navigator(scene, mission, sensor, clearance, floor)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H-%M-%S")
    out_dir = Path(args.out) if args.out else Path("out") / f"flight-{stamp}"
    inputs = [p for p in (scene_path, args.mission, args.mount) if p is not None]
    try:
        if args.json:
            claim_file(args.json, "--json", args.force, inputs)
        claim_dir(out_dir, "--out", args.force, inputs)
    except OutputError as exc:
        raise MissionError(str(exc)) from None
    config = FlightConfig(timeout_s=args.timeout_s, on_interrupt=args.on_interrupt)
    return _Setup(scene, mission, sensor, navigator, out_dir, config)


_NOT_WITH_CONNECT = (
    ("lockstep", "--lockstep"), ("time_scale", "--time-scale"), ("gust_m_s2", "--gust-m-s2"),
)  # fmt: skip
_NOT_WITH_LOCKSTEP = (("time_scale", "--time-scale"), ("connect_timeout_s", "--connect-timeout-s"))


def _check_mode(args: argparse.Namespace) -> None:
    """Options that do not apply to the chosen mode are errors naming the option; then the
    defaults of those left unset."""
    if args.connect is None and args.synthetic_depth is not None:
        raise MissionError(
            "--synthetic-depth goes with --connect (with --sim the scene is the sim's)"
        )
    check_depth_options(args)
    if args.connect is not None:
        _check_link_url(args.connect)
        for attr, option in _NOT_WITH_CONNECT:
            if getattr(args, attr) not in (None, False):
                raise MissionError(
                    f"{option} goes with --sim: with --connect the vehicle is a real PX4"
                )
    if args.lockstep:
        for attr, option in _NOT_WITH_LOCKSTEP:
            if getattr(args, attr) is not None:
                raise MissionError(
                    f"{option} does not apply to --lockstep (simulated time, no MAVLink link)"
                )
    args.time_scale = 1.0 if args.time_scale is None else args.time_scale
    args.gust_m_s2 = 0.0 if args.gust_m_s2 is None else args.gust_m_s2
    args.connect_timeout_s = 10.0 if args.connect_timeout_s is None else args.connect_timeout_s


_URL = re.compile(
    r"^(?:(?:udpin|udpout|tcpin|tcpout)://[^:/\s]+:(?P<port>\d+)|serial://[^:\s]+(?::\d+)?)$"
)


def _check_link_url(url: str) -> None:
    """MissionError before anything starts when ``url`` is not a MAVSDK connection URL."""
    match = _URL.match(url)
    port = match.group("port") if match else None
    if match is None or (port is not None and not 1 <= int(port) <= 65535):
        raise MissionError(
            f"--connect {url!r}: expected a MAVSDK URL such as udpin://0.0.0.0:14540, "
            "udpout://HOST:PORT, tcpout://HOST:PORT or serial:///dev/ttyACM0:57600"
        )


def _check_inside(scene: Scene, mission: Mission, what: str) -> None:
    """MissionError naming ``what`` when a point to fly to leaves less than the vehicle's
    radius inside the scene's bounds (the geofence)."""
    r = scene.vehicle_radius_m
    lo, hi = scene.bounds_min_W + r, scene.bounds_max_W - r
    for point in mission.waypoints_W:
        if not is_inside_bounds(point, lo, hi):  # the scene's own test of start and goal
            raise MissionError(
                f"{what}: {point.tolist()} leaves less than the vehicle's radius ({r:g} m) "
                f"inside the bounds min {scene.bounds_min_W.tolist()} max "
                f"{scene.bounds_max_W.tolist()} of {scene.name}"
            )


def _check_take_off(scene: Scene) -> None:
    """The simulated vehicle boots on the ground below the scene's start and climbs to it:
    MissionError when that column comes within the vehicle's radius of an obstacle."""
    start = scene.start_W
    heights = np.linspace(0.0, start[2], max(2, int(math.ceil(start[2] / 0.05)) + 1))
    column = np.column_stack([np.full_like(heights, start[0]), np.full_like(heights, start[1]),
                              heights])  # fmt: skip
    clearance = scene.geometry.signed_distance(column)
    worst = int(np.argmin(clearance))
    if clearance[worst] <= scene.vehicle_radius_m:
        raise MissionError(
            f"{scene.name}: the climb from the ground to the start {start.tolist()} passes "
            f"{max(clearance[worst], 0.0):.2f} m from an obstacle at height "
            f"{heights[worst]:.2f} m, within the vehicle's radius "
            f"({scene.vehicle_radius_m:g} m): the vehicle cannot take off there"
        )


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
    scene: Scene, mission: Mission, sensor: SceneDepthSensor | LiveDepth, clearance_m: float,
    floor_m: float,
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
    """Ctrl-C and SIGTERM, caught while the flight runs and its recording is written: at
    the first the runner brakes and ends the flight its way; a second cuts that ending
    short (no waiting for the landing: ``outcrop.flight.interruption``), the recording
    still closed.  A third, or one once the recording is closed, is passed on: it stops
    the program at once, as usual."""

    def __init__(self, recorder: FlightRecorder) -> None:
        self.why: str | None = None
        self._recorder = recorder
        self._previous = {sig: signal.signal(sig, self._caught) for sig in _SIGNALS}

    def _caught(self, signum: int, frame: Any) -> None:
        name = signal.Signals(signum).name
        if self._recorder.closed:
            self._pass_on(signum, frame)
        elif self.why is None:
            self.why = f"interrupted ({name})"
        else:
            self.why = f"interrupted again ({name})"
            self.close()

    def _pass_on(self, signum: int, frame: Any) -> None:
        """The handler that was there before has it."""
        previous = self._previous[signal.Signals(signum)]
        self.close()
        if callable(previous):
            previous(signum, frame)
        elif previous == signal.SIG_DFL:
            signal.raise_signal(signum)

    def __call__(self) -> str | None:
        return self.why

    def close(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


_SIGNALS = (signal.SIGINT, signal.SIGTERM)


async def _fly(
    args: argparse.Namespace, s: _Setup, recorder: FlightRecorder, interrupt: _Interrupted
) -> FlightResult:
    from outcrop.flight.bench.lockstep_flight import fly_scene_lockstep
    from outcrop.flight.sim.dynamics import DynamicsConfig
    from outcrop.flight.sim.lockstep import (
        SimClock,
        free_udp_port,
        scene_clearance,
        sim_config_for,
        sim_crash_probe,
    )
    from outcrop.flight.sim.vehicle import SimVehicle

    scene = s.scene
    dynamics = DynamicsConfig(gust_std_m_s2=args.gust_m_s2, seed=args.seed)

    async def over_link(url: str, clock: Clock, sim: SimVehicle | None) -> FlightResult:
        return await fly_over_link(
            url, args.connect_timeout_s, clock, s.sensor, s.navigator, s.mission, s.config,
            recorder=recorder, clearance_probe=scene_clearance(scene) if scene.obstacles else None,
            pose_history=s.sensor.history if isinstance(s.sensor, LiveDepth) else None,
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
    config = sim_config_for(scene, True, free_udp_port(), dynamics=dynamics)
    with SimVehicle(config, signed_distance=scene.geometry.signed_distance) as sim:
        sim.start(args.time_scale)
        url = f"udpin://127.0.0.1:{config.gcs_port}"
        return await over_link(url, SimClock(sim, args.time_scale), sim)
