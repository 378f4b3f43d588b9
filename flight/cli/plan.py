"""``outcrop plan``: plan a scene file and report it as the ARCHITECTURE.md JSON."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from outcrop.flight.cli.options import parse_point, write_json
from outcrop.output_files import claim_file, temporary_sibling
from outcrop.planning.limits import check_resolution_fits
from outcrop.planning.obstacles import SceneError
from outcrop.planning.ompl_planner import OmplConfig
from outcrop.planning.planner import (
    PlannerConfig,
    PlanOutcome,
    build_field,
    obstacle_boxes,
    plan_scene,
)
from outcrop.planning.result import PlanStatus
from outcrop.planning.scene import Scene, load_scene

# map voxels are boxes already: the field takes them as they are (any resolution finer
# than the voxels keeps each box whole)
_MAP_BOX_RESOLUTION_M = 0.01


def invalid_json(planner: str, status: PlanStatus, reason: str) -> dict:
    """The plan JSON for a query that could not be planned at all."""
    return {
        "status": status.value,
        "planner": planner,
        "fallback": None,
        "path": [],
        "length_m": 0.0,
        "min_clearance_m": None,
        "time_ms": 0.0,
        "metrics": {
            "max_turn_deg": 0.0,
            "turns_over_30deg": 0,
            "oscillation_regions": 0,
            "converged": False,
            "reason": reason,
        },
    }


_MAP_ONLY = (("start", "--start"), ("goal", "--goal"), ("radius_m", "--radius-m"),
             ("unknown", "--unknown"))  # fmt: skip


def run_plan(args: argparse.Namespace) -> int:
    if (args.scene is None) == (args.map is None):
        print("outcrop plan: give either a scene file or --map MAP.bt", file=sys.stderr)
        return 2
    if args.map is None:
        given = [option for attr, option in _MAP_ONLY if getattr(args, attr) is not None]
        if given:
            print(f"outcrop plan: {given[0]} goes with --map (a scene file has its own)",
                  file=sys.stderr)  # fmt: skip
            return 2
    inputs = [p for p in (args.scene, args.map) if p is not None]
    claim_file(args.json, "--json", args.force, inputs)
    if args.plot:
        claim_file(args.plot, "--plot", args.force, inputs + [args.json])
    config = PlannerConfig(
        planner=args.planner,
        clearance_m=args.clearance_m,
        resolution_m=args.resolution_m,
        ompl=OmplConfig(planner=args.ompl_planner, seed=args.seed),
    )
    if args.map is not None and args.resolution_m is None:
        config = replace(config, resolution_m=_MAP_BOX_RESOLUTION_M)
    extra: dict = {}
    try:
        if args.map is None:
            scene = load_scene(args.scene)
            if args.resolution_m is not None:
                check_resolution_fits(
                    args.resolution_m, scene.bounds_min_W, scene.bounds_max_W, "--resolution-m"
                )
        else:
            scene, extra = _map_scene(args)
    except SceneError as exc:
        write_json(invalid_json(args.planner, exc.status, str(exc)), args.json)
        print(f"outcrop plan: {exc.status.value}: {exc}", file=sys.stderr)
        return 1
    field = build_field(scene, config)
    outcome = plan_scene(scene, config, field)
    result = outcome.to_json()
    result["metrics"].update(extra)
    if args.plot:
        from outcrop.planning.plot import plot_paths

        plot = Path(args.plot)
        building = temporary_sibling(plot)
        try:
            plot_paths(
                scene,
                obstacle_boxes(field),
                [(_label(outcome), outcome.result.path_W)],
                building,
                f"{scene.name}: {_summary(outcome)}",
            )
            building.replace(plot)
        finally:
            building.unlink(missing_ok=True)
    write_json(result, args.json)
    line = _summary(outcome)
    stream = sys.stderr if args.json == "-" else sys.stdout
    if not outcome.result.is_exact:
        print(f"outcrop plan: {line}", file=sys.stderr)
        return 1
    if not outcome.metrics.is_collision_free:
        print(f"outcrop plan: {line}: the path collides", file=sys.stderr)
        return 1
    print(line, file=stream)
    return 0


def _map_scene(args: argparse.Namespace) -> tuple[Scene, dict]:
    """The scene of ``outcrop plan --map``; SceneError (INVALID_SCENE) for bad input."""
    from outcrop.mapping.extract import ExtractionConfig
    from outcrop.mapping.occupancy import OccupancyMap
    from outcrop.mapping.occupancy_types import MapFileError
    from outcrop.planning.map_scene import scene_from_map

    if not (args.start and args.goal):
        raise SceneError("--map needs --start X,Y,Z and --goal X,Y,Z")
    try:
        start, goal = parse_point(args.start, "--start"), parse_point(args.goal, "--goal")
        occupancy = OccupancyMap.load(args.map)
    except (ValueError, MapFileError, OSError) as exc:
        raise SceneError(f"{args.map}: {exc}") from None
    radius_m = 0.35 if args.radius_m is None else args.radius_m
    unknown = args.unknown or "obstacle-in-range"
    scene, report = scene_from_map(
        occupancy, start, goal, radius_m, ExtractionConfig(unknown=unknown),
        name=Path(args.map).stem,
    )  # fmt: skip
    return scene, {
        "map_resolution_m": report.resolution_m,
        "unknown_policy": report.unknown_policy,
        "occupied_boxes": report.n_occupied_boxes,
        "unknown_boxes": report.n_unknown_boxes,
    }


def _label(outcome: PlanOutcome) -> str:
    r = outcome.result
    return r.planner + (f" + {r.fallback}" if r.fallback else "")


def _summary(outcome: PlanOutcome) -> str:
    r, m = outcome.result, outcome.metrics
    if not len(r.path_W) or r.status in (
        PlanStatus.START_IN_COLLISION,
        PlanStatus.GOAL_IN_COLLISION,
    ):
        return f"{r.status.value}: {r.reason}"
    text = (
        f"{r.status.value} {_label(outcome)}: {m.length_m:.1f} m, min clearance "
        f"{m.min_clearance_m:.2f} m, {r.time_ms:.1f} ms"
    )
    return text + (f" ({r.reason})" if r.reason else "")
