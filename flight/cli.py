"""The ``outcrop`` command line: one entry point with subcommands.

    outcrop plan SCENE --json OUT [--planner …] [--clearance-m M] [--plot PNG]
    outcrop bench planners [--seeds N] [--out DIR]

Failures exit ≠ 0 with one line on stderr naming the reason, never a traceback for a
user's mistake.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from planning.ompl_planner import PLANNER_NAMES
from planning.planner import PLANNERS


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="outcrop",
        description="Plan and fly close to rock faces without hitting them. "
        "Units: metres, world ENU (x east, y north, z up).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    plan = sub.add_parser(
        "plan",
        help="plan a path through a scene file",
        description="Plan from the scene's start to its goal with the obstacles known in "
        "advance. Writes one JSON object; exit 0 only when the goal is reached (EXACT).",
    )
    plan.add_argument("scene", help="scene file (JSON or YAML, see ARCHITECTURE.md)")
    plan.add_argument(
        "--json", required=True, metavar="OUT", help="write the result here; - = stdout"
    )
    plan.add_argument(
        "--planner",
        choices=PLANNERS,
        default="safe-zone",
        help="safe-zone (default: falls back to OMPL when stuck), moving-points, "
        "gradient (the thesis's baseline) or ompl",
    )
    plan.add_argument(
        "--clearance-m",
        type=float,
        default=0.5,
        metavar="M",
        help="distance to keep from every obstacle surface beyond the vehicle "
        "radius [m] (default 0.5)",
    )
    plan.add_argument("--plot", metavar="PNG", help="also draw the path from above and the side")
    plan.add_argument(
        "--ompl-planner",
        choices=PLANNER_NAMES,
        default="rrt-connect",
        help="OMPL planner for --planner ompl and for the fallback",
    )
    plan.add_argument("--seed", type=int, default=0, help="seed of the sampling planners")
    plan.add_argument(
        "--resolution-m",
        type=float,
        metavar="R",
        help="voxel size of the field's obstacle boxes [m] (default: from the "
        "scene's size, 0.1-1.0)",
    )

    bench = sub.add_parser("bench", help="benchmarks")
    bench_sub = bench.add_subparsers(dest="bench", required=True, metavar="WHAT")
    bp = bench_sub.add_parser(
        "planners",
        help="every planner on seeded scenario families",
        description="Run every planner on every scene of the scenario families; print a "
        "table and write JSON and one plot per family.",
    )
    bp.add_argument("--seeds", type=int, default=20, help="scenes per family (default 20)")
    bp.add_argument("--out", default="out/bench", metavar="DIR", help="output folder")
    bp.add_argument("--families", nargs="+", metavar="F", help="only these families")
    bp.add_argument(
        "--clearance-m",
        type=float,
        default=0.5,
        metavar="M",
        help="clearance beyond the vehicle radius [m]",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "plan":
            from flight.plan_command import run_plan

            return run_plan(args)
        from planning.benchmark import run_planner_bench

        return run_planner_bench(args.seeds, Path(args.out), args.families, args.clearance_m)
    except KeyboardInterrupt:
        print("outcrop: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as exc:
        print(f"outcrop {args.command}: {exc}", file=sys.stderr)
        return 2


def write_json(obj: dict, target: str) -> None:
    """Write ``obj`` as JSON to a file, or to stdout for ``-``."""
    text = json.dumps(obj, indent=1)
    if target == "-":
        sys.stdout.write(text + "\n")
        return
    path = Path(target)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text + "\n")


if __name__ == "__main__":
    sys.exit(main())
