"""The ``outcrop fly`` arguments (kept apart so that ``outcrop --help`` stays fast)."""

from __future__ import annotations

import argparse
from typing import Any

from outcrop.flight.flight_config import ON_INTERRUPT

__all__ = ["FLY_SENSORS", "add_fly_parser"]

FLY_SENSORS = ("realsense-d435", "teraranger-evo-64px", "teraranger-evo-60m")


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
    what = fly.add_mutually_exclusive_group()
    what.add_argument(
        "--goal", metavar="X,Y,Z", help="fly here [m, world ENU] (default: the scene's goal)"
    )
    what.add_argument(
        "--mission",
        metavar="FILE",
        help="mission file (waypoints, return home, strategy; see flight/mission.py)",
    )
    fly.add_argument(
        "--sensor",
        choices=FLY_SENSORS,
        default=None,
        help="on-board depth sensor (default realsense-d435; the sidestep "
        "strategy uses teraranger-evo-60m)",
    )
    fly.add_argument(
        "--cruise-m-s",
        type=float,
        default=None,
        metavar="V",
        help="with --goal: cruise speed [m/s] (default 2; a mission file has its own)",
    )
    fly.add_argument(
        "--clearance-m",
        type=float,
        default=None,
        metavar="M",
        help="distance to keep from obstacle surfaces beyond the vehicle radius "
        "(default: the mission's, else 0.5)",
    )
    fly.add_argument(
        "--min-clearance-m",
        type=float,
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
    fly.add_argument(
        "--lockstep",
        action="store_true",
        help="with --sim: step the simulator in simulated time, without MAVSDK (fast)",
    )
    fly.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        metavar="S",
        help="with --sim: simulated seconds per wall-clock second",
    )
    fly.add_argument(
        "--gust-m-s2",
        type=float,
        default=0.0,
        metavar="G",
        help="with --sim: wind-gust strength [m/s^2]",
    )
    fly.add_argument("--seed", type=int, default=0, help="seed of gusts and sensor noise")
    fly.add_argument(
        "--connect-timeout-s",
        type=float,
        default=10.0,
        metavar="T",
        help="longest wait for the vehicle to answer",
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
        type=float,
        default=None,
        metavar="T",
        help="longest mission time after take-off (default from the distance and the bounds)",
    )
    return fly
