"""``outcrop fly --depth SOURCE``: which options go with a live sensor, and the sensor itself.

A live sensor runs in real time and is placed by the telemetry's time, so it flies with
``--connect`` (a PX4; ``--area SCENE`` gives the geofence) or with ``--sim`` over MAVSDK at
the simulator's real-time rate — never with ``--lockstep`` or another ``--time-scale``.
Its model follows from SOURCE; ``--sensor``, when given, must agree.
"""

from __future__ import annotations

import argparse

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.depth_devices import parse_depth_source
from outcrop.flight.live_depth import LiveDepth
from outcrop.flight.mission import MissionError
from outcrop.flight.pose_history import PoseHistory

__all__ = ["check_depth_options", "live_depth", "scene_option"]


def check_depth_options(args: argparse.Namespace) -> None:
    """MissionError naming the option when ``--depth``, ``--area`` or ``--synthetic-depth``
    do not fit the mode."""
    if args.area is not None and not (args.connect and args.depth):
        raise MissionError("--area goes with --connect --depth (with --sim the area is the sim's)")
    if args.connect is not None:
        if args.depth is None and args.synthetic_depth is None:
            raise MissionError(
                "--connect needs a depth sensor: --depth SOURCE with --area SCENE (a live "
                "sensor), or --synthetic-depth SCENE (rendered at the reported pose)"
            )
        if args.depth is not None and args.synthetic_depth is not None:
            raise MissionError("--depth and --synthetic-depth exclude each other: choose one")
        if args.depth is not None and args.area is None:
            raise MissionError(
                "--connect --depth needs --area SCENE: the flight area (its bounds are the "
                "geofence)"
            )
    if args.depth is None:
        return
    if args.lockstep:
        raise MissionError(
            "--depth does not apply to --lockstep: a live sensor runs in real time"
        )
    if args.time_scale not in (None, 1.0):
        raise MissionError(
            f"--depth needs real time: --time-scale {args.time_scale:g} would run the "
            "vehicle faster than the sensor"
        )
    try:
        device = parse_depth_source(args.depth)
    except ValueError as exc:
        raise MissionError(str(exc)) from None
    if args.sensor is not None and args.sensor != device.model:
        raise MissionError(
            f"--sensor {args.sensor} contradicts --depth {args.depth} (a {device.model}): "
            "leave --sensor out"
        )
    args.sensor = device.model


def scene_option(args: argparse.Namespace) -> str | None:
    """The scene file the flight's area comes from (None: the bundled one)."""
    if args.connect:
        return str(args.area if args.depth else args.synthetic_depth)
    return args.sim


def live_depth(args: argparse.Namespace, cam2body: NDArray[np.float64]) -> LiveDepth:
    """The ``--depth`` sensor with its mount, not opened yet."""
    return LiveDepth(parse_depth_source(args.depth), PoseHistory(), cam2body)
