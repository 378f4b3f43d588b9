"""The ``outcrop`` command line: one entry point with subcommands.

    outcrop fly [--sim SCENE | --connect URL (--synthetic-depth SCENE | --depth SRC --area SCENE)]
                [--goal X,Y,Z | --mission F]
    outcrop sim SCENE [--port N]
    outcrop plan SCENE --json OUT [--planner …] [--clearance-m M] [--plot PNG]
    outcrop replay DATASET --out DIR [--goal X,Y,Z]
    outcrop survey FACE --out DIR [--camera F] [--gsd-cm G | --standoff-m D] [--overlap F,S]
    outcrop bench planners|mapping|flight [--seeds N] [--out DIR]
    outcrop bench response [--px4 BUILD_DIR] [--traces DIR]
    outcrop bench timesync [--out DIR]
    outcrop bench serial [--seeds N] [--families F …] [--out DIR]

Failures exit ≠ 0 with one line on stderr naming the reason, never a traceback for a
user's mistake.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from outcrop import __version__
from outcrop.flight.cli.fly_args import add_fly_parser, add_force
from outcrop.flight.cli.options import OneLineParser, joined_negative_points, number_in
from outcrop.flight.cli.sim import add_sim_parser, run_sim
from outcrop.flight.cli.survey import add_survey_parser
from outcrop.planning.ompl_planner import PLANNER_NAMES
from outcrop.planning.planner import PLANNERS

_SEEDS = number_in(1, 1000, integer=True)
# what each benchmark writes in --out, refused there unless --force
_BENCH_OUTPUTS = {
    "planners": ("planners.json",),
    "flight": ("flight.json", "flight_px4.json"),
    "mapping": ("mapping.json",),
    "timesync": ("timesync.json",),
    "serial": ("serial.json",),
}


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="outcrop",
        description="Plan and fly close to rock faces without hitting them. "
        "Units: metres, world ENU (x east, y north, z up).",
    )
    parser.add_argument("--version", action="version", version=f"outcrop {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    plan = sub.add_parser(
        "plan",
        help="plan a path through a scene file",
        description="Plan from the scene's start to its goal with the obstacles known in "
        "advance. Writes one JSON object; exit 0 only when the goal is reached (EXACT).",
    )
    plan.add_argument(
        "scene", nargs="?", help="scene file (JSON or YAML, see ARCHITECTURE.md); or use --map"
    )
    plan.add_argument("--map", metavar="MAP.bt", help="plan on a saved OctoMap instead of a scene")
    plan.add_argument("--start", metavar="X,Y,Z", help="with --map: start [m, world]")
    plan.add_argument("--goal", metavar="X,Y,Z", help="with --map: goal [m, world]")
    plan.add_argument(
        "--radius-m",
        type=number_in(0, 5, above=True),
        metavar="R",
        help="with --map: vehicle radius [m] (default 0.35; up to 5)",
    )
    plan.add_argument(
        "--unknown",
        choices=("obstacle-in-range", "free"),
        help="with --map: unknown space within 5 m of the start is an obstacle (default), or free",
    )
    plan.add_argument(
        "--json", required=True, metavar="OUT", help="write the result here; - = stdout"
    )
    add_force(plan)
    plan.add_argument(
        "--planner",
        choices=PLANNERS,
        default="safe-zone",
        help="safe-zone (default: falls back to a clearance grid, then OMPL, when stuck), "
        "moving-points, gradient (the thesis's baseline) or ompl",
    )
    plan.add_argument(
        "--clearance-m",
        type=number_in(0, 10),
        default=0.5,
        metavar="M",
        help="distance to keep from every obstacle surface beyond the vehicle "
        "radius [m] (default 0.5; 0-10)",
    )
    plan.add_argument("--plot", metavar="PNG", help="also draw the path from above and the side")
    plan.add_argument(
        "--ompl-planner",
        choices=PLANNER_NAMES,
        default="rrt-connect",
        help="OMPL planner for --planner ompl and for the fallback",
    )
    plan.add_argument(
        "--seed",
        type=number_in(0, 2**31 - 2, integer=True),
        default=0,
        help="seed of the sampling planners (default 0)",
    )
    plan.add_argument(
        "--resolution-m",
        type=number_in(0.01, 10),
        metavar="R",
        help="voxel size of the field's obstacle boxes [m] (default: from the "
        "scene's size, 0.1-1.0; at least 0.01 and at most 1e9 voxels in the bounds)",
    )

    replay = sub.add_parser(
        "replay",
        help="replay a recorded dataset into a map (and plan on it)",
        description="Filter, fuse into an OctoMap and extract obstacle boxes from every frame "
        "of a dataset directory (ARCHITECTURE.md); write map.bt, obstacles.json, timings.json, "
        "map.png and, with --goal, plan.json from the last camera position.",
    )
    replay.add_argument("dataset", help="dataset directory (TUM compatible)")
    replay.add_argument("--out", required=True, metavar="DIR", help="output folder")
    replay.add_argument("--goal", metavar="X,Y,Z", help="plan to this point [m, world]")
    replay.add_argument(
        "--resolution-m",
        type=number_in(0.01, 1),
        default=0.05,
        metavar="R",
        help="voxel size [m] (default 0.05; 0.01-1)",
    )
    replay.add_argument(
        "--clearance-m",
        type=number_in(0, 10),
        metavar="M",
        help="with --goal: clearance of the plan [m] (default 0.2; 0-10)",
    )
    replay.add_argument(
        "--radius-m",
        type=number_in(0, 5, above=True),
        metavar="R",
        help="with --goal: vehicle radius of the plan [m] (default 0.35; up to 5)",
    )
    replay.add_argument(
        "--no-filter",
        action="store_true",
        help="fuse the frames as recorded (no range clipping, edge-flyer, speckle or median "
        "filter), e.g. to compare the map with another OctoMap fusion of the same frames",
    )
    add_force(replay)

    add_sim_parser(sub)
    add_fly_parser(sub)
    add_survey_parser(sub)
    bench = sub.add_parser("bench", help="benchmarks")
    bench_sub = bench.add_subparsers(dest="bench", required=True, metavar="WHAT")
    bp = bench_sub.add_parser(
        "planners",
        help="every planner on seeded scenario families",
        description="Run every planner on every scene of the scenario families; print a "
        "table and write JSON and one plot per family.",
    )
    bp.add_argument("--seeds", type=_SEEDS, default=20, help="scenes per family (default 20)")
    bp.add_argument("--out", default="out/bench", metavar="DIR", help="output folder")
    add_force(bp)
    bp.add_argument("--families", nargs="+", metavar="F", help="only these families")
    bp.add_argument(
        "--clearance-m",
        type=number_in(0, 10),
        default=0.5,
        metavar="M",
        help="clearance beyond the vehicle radius [m]; wall-opening is planned with at most "
        "0.3 m (its narrowest opening, 1.6 m, leaves 0.45 m beside the radius)",
    )
    bf = bench_sub.add_parser(
        "flight",
        help="closed-loop flights with the map unknown at take-off",
        description="Fly the simulated vehicle (lock-step) through pillar forests, windows, "
        "U-traps and outcrop faces with the RealSense and the Evo 64px sensor models: success, "
        "time to goal, replans, loop latency; a table with the targets and flight.json.",
    )
    bf.add_argument("--seeds", type=_SEEDS, default=20, help="scenes per family (default 20)")
    bf.add_argument("--out", default="out/bench", metavar="DIR", help="output folder")
    add_force(bf)
    bf.add_argument("--families", nargs="+", metavar="F", help="only these families")
    bf.add_argument("--sensors", nargs="+", metavar="S", help="only these sensor models")
    bf.add_argument(
        "--px4",
        metavar="BUILD_DIR",
        help="also fly every flight on PX4 SITL (a fresh SIH quadrotor each, real time) from "
        "this build folder (holding bin/px4 and etc/); the two side by side",
    )
    bs = bench_sub.add_parser(
        "serial",
        help="the Evo 64px rendered, or read over a pseudo-terminal from its emulator",
        description="Fly the simulated vehicle over MAVSDK in real time through the same "
        "scenes twice with the Evo 64px: its frames rendered at the reported pose, and "
        "through the live path (the emulator on a pseudo-terminal, the real reader, frames "
        "placed by time); the two side by side and serial.json.",
    )
    bs.add_argument("--seeds", type=_SEEDS, default=2, help="scenes per family (default 2)")
    bs.add_argument("--out", default="out/bench", metavar="DIR", help="output folder")
    add_force(bs)
    bs.add_argument(
        "--families", nargs="+", metavar="F",
        help="only these families (default forest, window, u-trap, outcrop)",
    )  # fmt: skip
    br = bench_sub.add_parser(
        "response",
        help="the embedded simulator's answer to set points against PX4 SITL's",
        description="Replay PX4 SITL's recorded answers to set-point scripts (steps, a 90° "
        "corner, stops from 1 and 2 m/s, a curve, yaw steps) through the embedded "
        "simulator and print the position error per script, with the targets; with --px4, "
        "first record the traces on PX4 SITL.",
    )
    br.add_argument(
        "--px4",
        metavar="BUILD_DIR",
        help="record the traces on PX4 SITL from this build folder (a fresh PX4 per "
        "script) into --out, then compare",
    )
    br.add_argument(
        "--traces",
        metavar="DIR",
        help="compare against the traces in DIR (default: the committed datasets/px4_response)",
    )
    br.add_argument(
        "--out", default="out/bench/px4_response", metavar="DIR", help="where --px4 writes"
    )
    add_force(br)
    bt = bench_sub.add_parser(
        "timesync",
        help="the map of a wall seen during a 60°/s yaw sweep, frames placed by time or not",
        description="A RealSense frame reaches the host 30-100 ms after it was taken; during a "
        "yaw sweep at 60°/s the wall it sees is fused at the pose of its arrival, of the "
        "telemetry sample nearest its capture, or interpolated at its capture (what outcrop "
        "fly does): the wall's thickness in the map for each; timesync.json.",
    )
    bt.add_argument("--out", default="out/bench", metavar="DIR", help="output folder")
    add_force(bt)
    bm = bench_sub.add_parser(
        "mapping",
        help="OctoMap fusion speed and accuracy per sensor model",
        description="Milliseconds per frame of the fast and the plain OctoMap insertion for "
        "every sensor model at 0.05 / 0.1 / 0.2 m, occupied-voxel accuracy after a synthetic "
        "fly-by of bundled scenes, and the real kitchen replay; a table with the targets and "
        "mapping.json.",
    )
    bm.add_argument(
        "--frames",
        type=number_in(1, 1000, integer=True),
        default=20,
        help="frames per camera sequence (default 20)",
    )
    bm.add_argument("--out", default="out/bench", metavar="DIR", help="output folder")
    add_force(bm)
    bm.add_argument("--quick", action="store_true", help="a few frames, one resolution")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(joined_negative_points(sys.argv[1:] if argv is None else argv))
    try:
        if args.command == "plan":
            from outcrop.flight.cli.plan import run_plan

            return run_plan(args)
        if args.command == "replay":
            from outcrop.flight.cli.replay import run_replay

            return run_replay(args)
        if args.command == "sim":
            return run_sim(args)
        if args.command == "fly":
            from outcrop.flight.cli.fly import run_fly

            return run_fly(args)
        if args.command == "survey":
            from outcrop.flight.cli.survey import run_survey

            return run_survey(args)
        _claim_bench_outputs(args)
        if args.bench == "flight":
            from outcrop.flight.bench.flights import run_flight_bench

            px4 = Path(args.px4) if args.px4 else None
            return run_flight_bench(args.seeds, Path(args.out), args.families, args.sensors, px4)
        if args.bench == "response":
            from outcrop.flight.bench.px4_response import run_response_bench

            return run_response_bench(
                Path(args.out),
                Path(args.px4) if args.px4 else None,
                Path(args.traces) if args.traces else None,
            )
        if args.bench == "serial":
            from outcrop.flight.bench.serial_flights import run_serial_bench

            return run_serial_bench(args.seeds, Path(args.out), args.families)
        if args.bench == "timesync":
            from outcrop.flight.bench.time_sync import run_time_sync_bench

            return run_time_sync_bench(Path(args.out))
        if args.bench == "mapping":
            from outcrop.flight.bench.mapping import run_mapping_bench

            return run_mapping_bench(Path(args.out), args.frames, args.quick)
        from outcrop.flight.bench.planners import run_planner_bench

        return run_planner_bench(args.seeds, Path(args.out), args.families, args.clearance_m)
    except KeyboardInterrupt:
        print("outcrop: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as exc:
        print(f"outcrop {args.command}: {exc}", file=sys.stderr)
        return 2


def _claim_bench_outputs(args: argparse.Namespace) -> None:
    from outcrop.output_files import claim_dir, claim_file

    if args.bench == "response":
        if args.px4:
            claim_dir(args.out, "--out", args.force)
        return
    for name in _BENCH_OUTPUTS[args.bench]:
        claim_file(Path(args.out) / name, f"--out {args.out}:", args.force)


if __name__ == "__main__":
    sys.exit(main())
