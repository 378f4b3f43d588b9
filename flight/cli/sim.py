"""``outcrop sim SCENE``: a simulated PX4 quadrotor in a scene, for MAVSDK on UDP.

The vehicle boots on the ground below the scene's start (world ENU x, y), crashes on
touching an obstacle of the scene, and sends MAVLink 2 to ``127.0.0.1:PORT``, so a client
connects with ``udpin://0.0.0.0:PORT`` exactly as to PX4 SITL (default port 14540).

Prints one line on start, one per flight-mode change and per failsafe; a crash ends the
run (exit 2), Ctrl-C or ``--duration-s`` stops it cleanly (exit 0), and a bad scene file
exits 1 with one line on stderr.

``--evo64px-pty`` / ``--evo60m-pty`` add TeraRanger emulators on pseudo-terminals that see
the scene from the vehicle's true pose, with faults on a schedule
(:mod:`outcrop.flight.cli.sim_sensors`); each prints ``Evo 64px emulator on /dev/pts/N``
for ``outcrop fly --connect … --depth evo64px:/dev/pts/N``.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

from outcrop.flight.cli.options import number_in
from outcrop.flight.cli.sim_sensors import SimSensors, add_sensor_options, sensors_requested

if TYPE_CHECKING:  # the simulator (pymavlink) is imported only when ``sim`` runs
    from outcrop.flight.sim.state import CrashRecord, Px4Mode
    from outcrop.flight.sim.vehicle import SimVehicle
    from outcrop.planning.scene import Scene

__all__ = ["add_sim_parser", "run_sim"]

PX4_SITL_PORT = 14540
EXIT_CRASHED = 2


def add_sim_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``sim`` subcommand to ``subparsers`` (from ``add_subparsers``) and return it."""
    sim = subparsers.add_parser(
        "sim",
        help="run a simulated PX4 vehicle in a scene (MAVLink for MAVSDK)",
        description="Simulate a PX4 quadrotor on the ground below the scene's start; it "
        "crashes on touching an obstacle. It sends MAVLink 2 to 127.0.0.1:PORT: connect "
        "MAVSDK with udpin://0.0.0.0:PORT, as to PX4 SITL. Exit 0 when stopped (Ctrl-C or "
        "--duration-s), 2 on a crash, 1 on a bad scene file.",
    )
    sim.add_argument("scene", help="scene file (JSON or YAML, see ARCHITECTURE.md)")
    sim.add_argument(
        "--port",
        type=number_in(1, 65535, integer=True),
        default=PX4_SITL_PORT,
        metavar="N",
        help=f"UDP port on 127.0.0.1 the vehicle sends to (default {PX4_SITL_PORT})",
    )
    sim.add_argument(
        "--time-scale",
        type=number_in(0, 100, above=True),
        default=1.0,
        metavar="S",
        help="simulated seconds per wall-clock second (default 1; up to 100)",
    )
    sim.add_argument(
        "--gust-m-s2",
        type=number_in(0, 20),
        default=0.0,
        metavar="G",
        help="standard deviation of the wind-gust acceleration [m/s^2] (default 0; up to 20)",
    )
    sim.add_argument(
        "--seed",
        type=number_in(0, 2**31 - 2, integer=True),
        default=0,
        help="seed of the gusts and of the emulated sensors' noise (default 0)",
    )
    sim.add_argument(
        "--duration-s",
        type=number_in(0, 1e7, above=True),
        metavar="T",
        help="stop after T simulated seconds (default: run until Ctrl-C)",
    )
    add_sensor_options(sim)
    return sim


def run_sim(args: argparse.Namespace) -> int:
    """Run ``outcrop sim`` with the parsed ``args``; return the exit code."""
    from outcrop.flight.sim.dynamics import DynamicsConfig
    from outcrop.flight.sim.state import SimVehicleConfig
    from outcrop.flight.sim.vehicle import SimVehicle
    from outcrop.planning.obstacles import SceneError
    from outcrop.planning.scene import load_scene

    needs = [o for o, v in _EMULATOR_ONLY if getattr(args, v)]
    if needs and not sensors_requested(args):
        print(f"outcrop sim: {needs[0]} needs --evo64px-pty or --evo60m-pty", file=sys.stderr)
        return 1
    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(f"outcrop sim: {exc}", file=sys.stderr)
        return 1
    config = SimVehicleConfig(
        gcs_port=args.port,
        vehicle_radius_m=scene.vehicle_radius_m,
        spawn_xy_m=(float(scene.start_W[0]), float(scene.start_W[1])),
        dynamics=DynamicsConfig(gust_std_m_s2=args.gust_m_s2, seed=args.seed),
    )
    with SimVehicle(config, signed_distance=scene.geometry.signed_distance) as sim:
        try:
            sensors = (
                SimSensors(args, scene, sim.snapshot, _say) if sensors_requested(args) else None
            )
        except (ValueError, OSError) as exc:
            print(f"outcrop sim: {exc}", file=sys.stderr)
            return 1
        reporter = _Reporter(sim, args.duration_s, sensors)
        try:
            print(_started_line(scene, sim), flush=True)
            if sensors is not None:
                sensors.start()
            sim.run(args.time_scale, keep_going=reporter.keep_going)
        except KeyboardInterrupt:
            print(f"stopped by Ctrl-C at t={sim.time_s:.2f}s", flush=True)
            return 0
        finally:
            if sensors is not None:
                sensors.close()
        if sim.crash is not None:
            print(_crash_line(sim.crash, config.vehicle_radius_m), flush=True)
            return EXIT_CRASHED
        print(f"stopped after {sim.time_s:.2f} s of simulated time", flush=True)
        return 0


_EMULATOR_ONLY = (
    ("--mount", "mount"), ("--pty-file", "pty_file"), ("--pty-links", "pty_links"),
    ("--evo-fault", "evo_fault"),
)  # fmt: skip


def _say(line: str) -> None:
    print(line, flush=True)


class _Reporter:
    """Prints mode changes and failsafes after each step; says when the run is over."""

    def __init__(
        self, sim: SimVehicle, duration_s: float | None, sensors: SimSensors | None = None
    ) -> None:
        self.sim = sim
        self.duration_s = duration_s
        self.sensors = sensors
        self.mode: Px4Mode = sim.mode
        self.failsafes_seen = 0

    def keep_going(self) -> bool:
        sim = self.sim
        for event in sim.failsafes[self.failsafes_seen :]:
            print(f"t={event.time_s:.2f}s failsafe {event.reason}", flush=True)
        self.failsafes_seen = len(sim.failsafes)
        if sim.mode != self.mode:
            self.mode = sim.mode
            print(f"t={sim.time_s:.2f}s mode {self.mode.name}", flush=True)
        if self.sensors is not None:
            self.sensors.poll(sim.time_s)
        if sim.crash is not None:
            return False
        return self.duration_s is None or sim.time_s < self.duration_s - 1e-9


def _started_line(scene: Scene, sim: SimVehicle) -> str:
    x, y, z = sim.home_W
    cfg = sim.config
    return (
        f"outcrop sim: scene {scene.name!r}, spawn ({x:.2f}, {y:.2f}, {z:.2f}) m ENU, "
        f"sending MAVLink to {cfg.gcs_host}:{cfg.gcs_port}; connect MAVSDK with "
        f"udpin://0.0.0.0:{cfg.gcs_port}"
    )


def _crash_line(crash: CrashRecord, vehicle_radius_m: float) -> str:
    x, y, z = crash.position_W
    return (
        f"CRASHED at {x:.2f},{y:.2f},{z:.2f} (t={crash.time_s:.2f}s): obstacle surface "
        f"{crash.distance_m:.2f} m from the vehicle centre, closer than its radius "
        f"{vehicle_radius_m:.2f} m"
    )
