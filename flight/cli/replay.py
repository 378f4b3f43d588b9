"""``outcrop replay DATASET --out DIR [--goal X,Y,Z]``: a recorded sequence → map, obstacles, plan.

Each frame is filtered (range clipping, edge flyers, speckles, median; not with
``--no-filter``), back-projected,
fused into the OctoMap (fast path) and the obstacle boxes of the blocks it changed are
merged again.  Writes ``map.bt``, ``obstacles.json``, ``timings.json``, ``map.png`` (the
occupied voxels from above and from the side, with the path) and, with ``--goal``,
``plan.json`` (the ``outcrop plan`` JSON) planned from the last camera position.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from outcrop import strict_json
from outcrop.flight.cli.options import parse_point, write_json
from outcrop.mapping.extract import ExtractionConfig, ObstacleExtractor
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import MappingConfig
from outcrop.output_files import claim_dir, staged_dir
from outcrop.perception.dataset import DepthDataset
from outcrop.perception.dataset_format import DatasetError
from outcrop.perception.filters import DepthFilterConfig, filter_depth
from outcrop.planning.map_scene import scene_from_map
from outcrop.planning.obstacles import SceneError
from outcrop.planning.planner import PlannerConfig, build_field, plan_scene
from outcrop.planning.plot import plot_map


def _stats_ms(values: list[float]) -> dict:
    a = np.asarray(values) * 1e3
    if not len(a):
        return {"median": None, "p95": None, "total": 0.0}
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
            "total": float(a.sum())}  # fmt: skip


def run_replay(args: argparse.Namespace) -> int:
    """Run ``outcrop replay``: every option checked and the output claimed before the first
    frame; the outputs are built in a temporary folder that becomes ``--out`` when complete
    (a failed or interrupted replay leaves nothing); returns the exit code."""
    if args.goal is None:
        for attr, option in (("clearance_m", "--clearance-m"), ("radius_m", "--radius-m")):
            if getattr(args, attr) is not None:
                raise ValueError(f"{option} goes with --goal (it is a setting of the plan)")
    goal = parse_point(args.goal, "--goal") if args.goal else None
    dataset, out_dir = Path(args.dataset), Path(args.out)
    claim_dir(out_dir, "--out", args.force, [dataset])
    try:
        source = DepthDataset.open(dataset)
    except DatasetError as exc:
        print(f"outcrop replay: {exc}", file=sys.stderr)
        return 1
    clearance_m = 0.2 if args.clearance_m is None else args.clearance_m
    radius_m = 0.35 if args.radius_m is None else args.radius_m
    try:
        with staged_dir(out_dir) as building:
            code = _replay(source, dataset.name, building, goal, args.resolution_m,
                           clearance_m, radius_m, not args.no_filter)  # fmt: skip
    except _ReplayFailed as exc:
        print(f"outcrop replay: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {out_dir}")
    return code


class _ReplayFailed(Exception):
    """A replay that produced nothing to keep; the message is the reason."""


def _replay(
    source: DepthDataset, name: str, out_dir: Path, goal: Sequence[float] | None,
    resolution_m: float, clearance_m: float, radius_m: float, filtered: bool,
) -> int:  # fmt: skip
    model = source.sensor.model
    mapping = MappingConfig(resolution_m=resolution_m, max_range_m=model.max_range_m)
    occupancy = OccupancyMap(mapping)
    extractor = ObstacleExtractor(occupancy, ExtractionConfig(unknown="free"))
    filters = DepthFilterConfig(min_range_m=model.min_range_m, max_range_m=model.max_range_m)
    stages: dict[str, list[float]] = {"read": [], "filter": [], "fuse": [], "extract": []}
    poses = []
    t_start = time.perf_counter()
    frames = iter(source)
    bar = tqdm(desc="replay", unit="frame", file=sys.stderr, total=source.summary.n_listed)
    while True:
        t0 = time.perf_counter()
        try:
            frame = next(frames)
        except StopIteration:
            break
        except DatasetError as exc:
            bar.close()
            raise _ReplayFailed(str(exc)) from None
        t1 = time.perf_counter()
        if filtered:
            frame = replace(frame, depth_m=filter_depth(frame.depth_m, filters))
        points_W = frame.points_W()
        t2 = time.perf_counter()
        report = occupancy.insert_points(points_W, frame.origin_W)
        t3 = time.perf_counter()
        extractor.update(report.changed)
        t4 = time.perf_counter()
        for key, a, b in (
            ("read", t0, t1),
            ("filter", t1, t2),
            ("fuse", t2, t3),
            ("extract", t3, t4),
        ):
            stages[key].append(b - a)
        poses.append(frame.origin_W)
        bar.update()
    bar.close()
    processing_s = time.perf_counter() - t_start
    summary = source.summary
    if not poses:
        raise _ReplayFailed(f"no frame could be used ({summary.describe()})")
    occupancy.save(out_dir / "map.bt")
    boxes = extractor.boxes()
    (out_dir / "obstacles.json").write_text(strict_json.dumps({
        "resolution_m": resolution_m, "frame": "world",
        "n_boxes": int(len(boxes.lo_W)),
        "boxes": [{"lo": [round(float(v), 4) for v in a], "hi": [round(float(v), 4) for v in b]}
                  for a, b in zip(boxes.lo_W, boxes.hi_W, strict=True)],
    }) + "\n")  # fmt: skip
    timings = {
        "frames_used": len(poses), "frames_listed": summary.n_listed,
        "skipped": {reason.name: n for reason, n in summary.skipped.items()},
        "incomplete_recording": summary.incomplete, "filtered": filtered,
        "processing_s": processing_s, "stages_ms": {k: _stats_ms(v) for k, v in stages.items()},
        "occupied_boxes": int(len(boxes.lo_W)),
    }  # fmt: skip
    path = np.zeros((0, 3))
    code = 0
    if goal is not None:
        code, path = _plan(occupancy, poses[-1], goal, clearance_m, radius_m, out_dir)
    (out_dir / "timings.json").write_text(strict_json.dumps(timings, indent=1) + "\n")
    plot_map(boxes.lo_W, boxes.hi_W, np.array(poses), path, out_dir / "map.png", name)
    print(f"replayed {len(poses)} frames in {processing_s:.2f} s ({summary.describe()}); "
          f"{len(boxes.lo_W)} obstacle boxes")  # fmt: skip
    return code


def _plan(
    occupancy: OccupancyMap, start: np.ndarray, goal: Sequence[float], clearance_m: float,
    radius_m: float, out_dir: Path,
) -> tuple[int, np.ndarray]:  # fmt: skip
    from outcrop.flight.cli.plan import invalid_json

    try:
        scene, report = scene_from_map(occupancy, start, goal, radius_m, name="replay")
    except SceneError as exc:
        write_json(invalid_json("safe-zone", exc.status, str(exc)), str(out_dir / "plan.json"))
        print(f"outcrop replay: {exc.status.value}: {exc}", file=sys.stderr)
        return 1, np.zeros((0, 3))
    config = PlannerConfig(clearance_m=clearance_m)
    outcome = plan_scene(scene, config, build_field(scene, config))
    result = outcome.to_json()
    result["metrics"]["unknown_policy"] = report.unknown_policy
    result["metrics"]["unknown_boxes"] = report.n_unknown_boxes
    write_json(result, str(out_dir / "plan.json"))
    if not outcome.is_success:
        print(f"outcrop replay: plan {outcome.result.status.value}: {outcome.result.reason}",
              file=sys.stderr)  # fmt: skip
        return 1, outcome.result.path_W
    return 0, outcome.result.path_W
