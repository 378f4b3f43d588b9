"""``outcrop bench mapping``: how fast and how true the occupancy map is, on this machine.

Three measurements, each printed beside its target with PASS / FAIL (``mapping.json`` holds
the same numbers and more):

1. **Fusion time per frame** for every sensor model — RealSense D435 (848 × 480), a VGA
   camera (640 × 480, fx = fy = 585 px like the Kinect v1 of the 7-Scenes data), TeraRanger
   Evo 64px (8 × 8), Terabee 3Dcam (80 × 60), Evo 60 m (1 × 1) — at several resolutions:
   the fast path ``OccupancyMap.insert_points`` and OctoMap's own ``insertPointCloud``
   (``insert_points_plain``) are fed the same frames alternately, each into a fresh map,
   in one run (``outcrop.flight.bench.fusion_timing``'s pairing), so machine load hits both alike.
   Only the insertion call is timed; numba compilation is excluded by a warm-up.  The
   frames are rendered by :class:`outcrop.perception.synthetic.SyntheticDepthCamera` (seeded
   noise) along a scripted fly-by of the bundled outcrop scene and back-projected with
   :meth:`DepthFrame.points_W` up to the *sensor's* range; the map cuts beams at
   ``max_range_m`` (5 m: free space up to it, no endpoint), as a flight would.
2. **Accuracy after a fly-by** of the outcrop scene and of the pillars scene, at 0.1 m:
   occupied voxels against the true surface (see :func:`surface_accuracy` and
   :func:`voxel_tolerance_m` for the "within one voxel" rule), with and without
   :func:`outcrop.perception.filters.filter_depth` before insertion.
3. **Real-data replay**: the 50 Kinect frames of ``../shared/data/kitchen_7scenes`` read,
   filtered, fused (fast path) and turned into obstacle boxes, with the time of each stage
   (start-up — imports, numba compilation — excluded by a warm-up replay).  Skipped with a
   note when the folder is absent.

Machine note: on this 2-core machine a multi-threaded OpenBLAS makes the (N, 3) @ (3, 3)
product inside ``DepthFrame.points_W`` erratic (5 ms single-threaded, 60-130 ms with its
threads competing with numba's), which shows in the replay's back-projection stage; the
report records ``OPENBLAS_NUM_THREADS`` (set it to 1 for steady numbers).

This module holds the entry point :func:`run_mapping_bench` (the orchestration: the timing
loop, the accuracy loop, the replay, ``mapping.json``); the measurement cases are in
:mod:`outcrop.flight.bench.mapping_cases`, the tables and targets in
:mod:`outcrop.flight.bench.mapping_report`, the accuracy metrics in
:mod:`outcrop.flight.bench.surface_accuracy`.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from outcrop import strict_json
from outcrop.flight.bench.fusion_timing import insert_fast, insert_plain, run_pair, warm_up
from outcrop.flight.bench.mapping_cases import (
    Flyby,
    RenderedFlyby,
    _accuracy_of_flyby,
    bench_noise,
    bench_sensors,
    flyby_for_scene,
    flyby_poses,
    render_flyby,
    replay_kitchen,
)
from outcrop.flight.bench.mapping_report import (
    evaluate_targets,
    format_report,
)
from outcrop.flight.bench.surface_accuracy import (
    voxel_tolerance_m,
)
from outcrop.mapping.occupancy_types import MappingConfig
from outcrop.output_files import write_file
from outcrop.perception.filters import DepthFilterConfig
from outcrop.perception.frame import SensorModel
from outcrop.perception.synthetic import SyntheticDepthCamera
from outcrop.planning.scene import Scene, load_scene
from outcrop.planning.tessellate import scene_triangles

__all__ = ["run_mapping_bench"]

REPO = Path(__file__).resolve().parents[2]
SCENES_DIR = REPO / "datasets" / "scenes"
SHARED_DATA = REPO.parent / "shared" / "data"


# ------------------------------------------------------------------ the bench


def _camera(scene: Scene, sensor: SensorModel, seed: int) -> SyntheticDepthCamera:
    v, t = scene_triangles(scene)
    return SyntheticDepthCamera(v, t, sensor, bench_noise(sensor), seed)


def _n_frames(sensor: SensorModel, frames: int, quick: bool) -> int:
    """Small sensors (< 10 000 px) cost little: give them more frames for steadier numbers."""
    small = sensor.intrinsics.width * sensor.intrinsics.height < 10_000
    return frames if quick or not small else max(frames, 100)


def run_mapping_bench(out_dir: Path, frames: int = 20, quick: bool = False) -> int:
    """Run the mapping bench, print its report, write ``out_dir/mapping.json``; returns 0.

    Parameters
    ----------
    out_dir : Path
        Output folder (created).
    frames : int
        Frames per fly-by for the large sensors (D435, VGA); sensors under 10 000 pixels
        get at least 100 (they are cheap, and their times are tiny).
    quick : bool
        For tests: 3 frames, one resolution (0.1 m), 3 kitchen frames at 0.1 m.
    """
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 2:
        raise ValueError(f"frames must be an integer >= 2, got {frames!r}")
    t_begin = time.perf_counter()
    if quick:
        frames = 3
    resolutions = (0.1,) if quick else (0.05, 0.1, 0.2)
    max_range_m = 5.0
    acc_res = 0.1
    sensors = bench_sensors()
    scene_names = ("outcrop_face", "pillars")
    kitchen_root = SHARED_DATA / "kitchen_7scenes"
    kitchen_res = (0.1,) if quick else (0.05, 0.1)
    n_steps = (
        len(sensors) * (1 + len(resolutions)) + len(scene_names) * len(sensors) + len(kitchen_res)
    )
    bar = tqdm(total=n_steps, desc="bench mapping", unit="step", file=sys.stderr)
    report: dict[str, Any] = {
        "bench": "mapping",
        "quick": quick,
        "frames": frames,
        "max_range_m": max_range_m,
        "machine": {
            "cpu_count": os.cpu_count(),
            "load_avg_1min": os.getloadavg()[0],
            "blas_threads_env": {
                k: os.environ.get(k)
                for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "NUMBA_NUM_THREADS")
            },
        },
    }

    # 1. timing on the outcrop fly-by
    scenes = {name: load_scene(SCENES_DIR / f"{name}.json") for name in scene_names}
    flyby = flyby_for_scene("outcrop_face")
    timing_rows = []
    rendered: dict[tuple[str, str], RenderedFlyby] = {}
    for s_i, (name, sensor) in enumerate(sensors.items()):
        bar.set_postfix_str(f"render {name}")
        poses = flyby_poses(flyby, _n_frames(sensor, frames, quick))
        seq = render_flyby(_camera(scenes["outcrop_face"], sensor, seed=s_i), poses, max_range_m)
        rendered[("outcrop_face", name)] = seq
        pairs = [(f.points_W(max_range_m=sensor.max_range_m), f.origin_W) for f in seq.frames]
        bar.update()
        for res in resolutions:
            bar.set_postfix_str(f"time {name} {res} m")
            cfg = MappingConfig(resolution_m=res, max_range_m=max_range_m)
            warm_up(cfg)
            row = run_pair(pairs, cfg, insert_fast, insert_plain)
            timing_rows.append(
                {
                    "sensor": name,
                    "pixels": sensor.intrinsics.width * sensor.intrinsics.height,
                    **row,
                }
            )
            bar.update()
    report["timing"] = {
        "scene": "outcrop_face",
        "flyby": _flyby_json(flyby),
        "resolutions_m": resolutions,
        "noise": {n: bench_noise(s).kind for n, s in sensors.items()},
        "rows": timing_rows,
    }

    # 2. accuracy after the fly-bys
    acc_cfg = MappingConfig(resolution_m=acc_res, max_range_m=max_range_m)
    acc_rows = []
    pipeline_filtered: dict[str, bool] = {}
    for sc_i, scene_name in enumerate(scene_names):
        fb = flyby_for_scene(scene_name)
        for s_i, (name, sensor) in enumerate(sensors.items()):
            bar.set_postfix_str(f"accuracy {scene_name} {name}")
            seq = rendered.get((scene_name, name)) or render_flyby(
                _camera(scenes[scene_name], sensor, seed=100 * (sc_i + 1) + s_i),
                flyby_poses(fb, _n_frames(sensor, frames, quick)),
                max_range_m,
            )
            big = sensor.intrinsics.width * sensor.intrinsics.height >= 10_000
            pipeline_filtered[name] = big
            for filtered in (False, True) if big else (False,):
                dfc = (
                    DepthFilterConfig(
                        min_range_m=sensor.min_range_m, max_range_m=sensor.max_range_m
                    )
                    if filtered
                    else None
                )
                acc = _accuracy_of_flyby(seq, scenes[scene_name], acc_cfg, dfc)
                acc_rows.append(
                    {
                        "scene": scene_name,
                        "sensor": name,
                        "filtered": filtered,
                        "n_frames": len(seq.frames),
                        **acc,
                    }
                )
            bar.update()
    report["accuracy"] = {
        "resolution_m": acc_res,
        "tolerance_m": voxel_tolerance_m(acc_res),
        "tolerance_rule": "|d| <= res*(1+sqrt(3)/2): a voxel containing the surface has its "
        "centre within res*sqrt(3)/2 of it; one voxel of slack along one axis adds res",
        "tolerance_strict_m": acc_res * math.sqrt(3.0) / 2.0,
        "surface_samples": "noise-free hit points of the rendered frames within the sensor's "
        "and the map's range, thinned to one per res/4 cell",
        "flybys": {n: _flyby_json(flyby_for_scene(n)) for n in scene_names},
        "filter": "outcrop.perception.filters.filter_depth, DepthFilterConfig defaults with the "
        "sensor's range limits (images < 10 000 px: range clipping only, so not repeated)",
        "pipeline_filtered": pipeline_filtered,
        "mapping_config": {
            "prob_hit": acc_cfg.prob_hit,
            "prob_miss": acc_cfg.prob_miss,
            "clamping_min": acc_cfg.clamping_min,
            "clamping_max": acc_cfg.clamping_max,
        },
        "rows": acc_rows,
    }

    # 3. real-data replay
    rendered.clear()  # the fly-by frames and hit points: hundreds of MB, free them first
    if kitchen_root.is_dir():
        bar.set_postfix_str("kitchen replay")
        rows = replay_kitchen(
            kitchen_root, kitchen_res, max_range_m=max_range_m, max_frames=3 if quick else None
        )
        report["kitchen"] = {"root": str(kitchen_root), "rows": rows, "note": ""}
    else:
        report["kitchen"] = {
            "root": str(kitchen_root),
            "rows": [],
            "note": f"skipped: {kitchen_root} is absent",
        }
    bar.update(len(kitchen_res))
    bar.close()

    report["machine_after"] = {"load_avg_1min": os.getloadavg()[0]}
    report["runtime_s"] = time.perf_counter() - t_begin
    report["targets"] = evaluate_targets(report)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_file(out_dir / "mapping.json", strict_json.dumps(report, indent=1) + "\n")
    print(format_report(report))
    print(f"wrote {out_dir / 'mapping.json'}")
    return 0


def _flyby_json(fb: Flyby) -> dict[str, Any]:
    return {"start_W": list(fb.start_W), "end_W": list(fb.end_W), "look_dir_W": list(fb.look_dir_W)}
