"""The ``outcrop fly`` arguments (kept apart so that ``outcrop --help`` stays fast)."""

from __future__ import annotations

import argparse
from typing import Any

from outcrop.flight.cli.options import number_in
from outcrop.flight.flight_config import ON_INTERRUPT

__all__ = ["FLY_SENSORS", "add_fly_parser", "add_force"]

FLY_SENSORS = ("realsense-d435", "teraranger-evo-64px", "teraranger-evo-60m")


def add_force(parser: argparse.ArgumentParser) -> None:
    """The ``--force`` every command that writes has (see outcrop.output_files)."""
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace an existing output (by default an existing file or non-empty folder "
        "is refused)",
    )


def add_fly_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``fly`` subcommand to ``subparsers`` and return it."""
    fly = subparsers.add_parser(
        "fly",
        help="fly a mission: live mapping, replanning, MAVSDK offboard (the main job)",
        description="Take off, map with the on-board depth sensor, plan and replan around "
        "what it sees, fly to the goal, land. With no arguments it flies the bundled outcrop "
        "scene in the embedded simulator. Exit 0 only when the goal is REACHED.",
    )
    where = fly.add_mutually_exclusive_group()
    where.add_argument(
        "--sim",
        metavar="SCENE",
        help="simulated PX4 in this scene (default: the bundled outcrop face)",
    )
    where.add_argument(
        "--connect",
        metavar="URL",
        help="a PX4 through MAVSDK, e.g. udpin://0.0.0.0:14540 (PX4 SITL's offboard port)",
    )
    fly.add_argument(
        "--synthetic-depth",
        metavar="SCENE",
        help="with --connect: render depth "
        "from this scene at the reported pose; its bounds are the geofence",
    )
    fly.add_argument(
        "--depth",
        metavar="SOURCE",
        help="a live depth sensor instead of the rendered one: realsense[:SERIAL], "
        "bag:FILE.bag (a RealSense recording played as if live), evo64px:PORT, evo60m:PORT "
        "(with --connect and --area, or with --sim over MAVSDK)",
    )
    fly.add_argument(
        "--area",
        metavar="SCENE",
        help="with --connect --depth: the flight area, a scene file whose bounds are the "
        "geofence and whose goal is the default; obstacles in it only measure the flown "
        "clearance (a simulated world's)",
    )
    what = fly.add_mutually_exclusive_group()
    what.add_argument(
        "--goal", metavar="X,Y,Z", help="fly here [m, world ENU] (default: the scene's goal)"
    )
    what.add_argument(
        "--mission",
        metavar="FILE",
        help="mission file (waypoints in world ENU or latitude/longitude, return home, "
        "strategy; see flight/mission.py) or a QGroundControl .plan (flight/qgc_plan.py)",
    )
    fly.add_argument(
        "--sensor",
        choices=FLY_SENSORS,
        default=None,
        help="on-board depth sensor (default realsense-d435; the sidestep "
        "strategy uses teraranger-evo-60m)",
    )
    fly.add_argument(
        "--mount",
        metavar="FILE",
        help="sensor mount (YAML/JSON: frame FRD|FLU, position_m, rpy_deg; see "
        "datasets/mounts/); default forward-looking at the body origin",
    )
    fly.add_argument(
        "--cruise-m-s",
        type=number_in(0, 10, above=True),
        default=None,
        metavar="V",
        help="with --goal: cruise speed [m/s] (default 2; up to 10; a mission file has its own)",
    )
    fly.add_argument(
        "--clearance-m",
        type=number_in(0, 10),
        default=None,
        metavar="M",
        help="distance to keep from obstacle surfaces beyond the vehicle radius "
        "(default: the mission's, else 0.5; 0-10)",
    )
    fly.add_argument(
        "--min-clearance-m",
        type=number_in(0, 10),
        default=None,
        metavar="M",
        help="the clearance floor: where no path keeps --clearance-m, plan with less, down "
        "to this, and fly slowly there; where none keeps this, end UNREACHABLE "
        "(default: the mission's, else 0.2, or --clearance-m if lower)",
    )
    fly.add_argument(
        "--out", metavar="DIR", help="recording folder (default out/flight-<UTC time>)"
    )
    fly.add_argument("--json", metavar="OUT", help="write the summary here (- = stdout)")
    add_force(fly)
    fly.add_argument(
        "--lockstep",
        action="store_true",
        help="with --sim: step the simulator in simulated time, without MAVSDK (fast)",
    )
    fly.add_argument(
        "--time-scale",
        type=number_in(0, 100, above=True),
        metavar="S",
        help="with --sim over MAVSDK (not --lockstep): simulated seconds per wall-clock "
        "second (default 1; up to 100)",
    )
    fly.add_argument(
        "--gust-m-s2",
        type=number_in(0, 20),
        metavar="G",
        help="with --sim: wind-gust strength [m/s^2] (default 0; up to 20)",
    )
    fly.add_argument(
        "--seed",
        type=number_in(0, 2**31 - 2, integer=True),
        default=0,
        help="seed of gusts and sensor noise (default 0)",
    )
    fly.add_argument(
        "--connect-timeout-s",
        type=number_in(0, 600, above=True),
        metavar="T",
        help="with --connect or --sim over MAVSDK: longest wait for the vehicle to answer "
        "[s] (default 10; up to 600)",
    )
    fly.add_argument(
        "--on-interrupt",
        choices=tuple(ON_INTERRUPT),
        default="land",
        help="on Ctrl-C or SIGTERM: brake, then land where it is (default), return to "
        "launch, or hold",
    )
    fly.add_argument(
        "--timeout-s",
        type=number_in(0, 86400, above=True),
        default=None,
        metavar="T",
        help="longest mission time after take-off [s] (default from the distance and the "
        "bounds; up to 86400)",
    )
    return fly
