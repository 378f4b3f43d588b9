"""``outcrop plan``: plan a scene file and report it as the ARCHITECTURE.md JSON."""

from __future__ import annotations

import argparse
import sys

from planning.ompl_planner import OmplConfig
from planning.planner import PlannerConfig, PlanOutcome, build_field, obstacle_boxes, plan_scene
from planning.result import PlanStatus
from planning.scene import SceneError, load_scene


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


def run_plan(args: argparse.Namespace) -> int:
    from flight.cli import write_json

    try:
        config = PlannerConfig(
            planner=args.planner,
            clearance_m=args.clearance_m,
            resolution_m=args.resolution_m,
            ompl=OmplConfig(planner=args.ompl_planner, seed=args.seed),
        )
    except ValueError as exc:
        print(f"outcrop plan: {exc}", file=sys.stderr)
        return 2
    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        write_json(invalid_json(args.planner, exc.status, str(exc)), args.json)
        print(f"outcrop plan: {exc.status.value}: {exc}", file=sys.stderr)
        return 1
    field = build_field(scene, config)
    outcome = plan_scene(scene, config, field)
    write_json(outcome.to_json(), args.json)
    if args.plot:
        from planning.plot import plot_paths

        plot_paths(
            scene,
            obstacle_boxes(field),
            [(_label(outcome), outcome.result.path_W)],
            args.plot,
            f"{scene.name}: {_summary(outcome)}",
        )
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
