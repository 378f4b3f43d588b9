"""``outcrop bench mapping``: how fast and how true the occupancy map is, on this machine.

Three measurements, each printed beside its target with PASS / FAIL (``mapping.json`` holds
the same numbers and more):

1. **Fusion time per frame** for every sensor model — RealSense D435 (848 × 480), a VGA
   camera (640 × 480, fx = fy = 585 px like the Kinect v1 of the 7-Scenes data), TeraRanger
   Evo 64px (8 × 8), Terabee 3Dcam (80 × 60), Evo 60 m (1 × 1) — at several resolutions:
   the fast path ``OccupancyMap.insert_points`` and OctoMap's own ``insertPointCloud``
   (``insert_points_plain``) are fed the same frames alternately, each into a fresh map,
   in one run (``mapping.occupancy_bench``'s pairing), so machine load hits both alike.
   Only the insertion call is timed; numba compilation is excluded by a warm-up.  The
   frames are rendered by :class:`perception.synthetic.SyntheticDepthCamera` (seeded
   noise) along a scripted fly-by of the bundled outcrop scene and back-projected with
   :meth:`DepthFrame.points_W` up to the *sensor's* range; the map cuts beams at
   ``max_range_m`` (5 m: free space up to it, no endpoint), as a flight would.
2. **Accuracy after a fly-by** of the outcrop scene and of the pillars scene, at 0.1 m:
   occupied voxels against the true surface (see :func:`surface_accuracy` and
   :func:`voxel_tolerance_m` for the "within one voxel" rule), with and without
   :func:`perception.filters.filter_depth` before insertion.
3. **Real-data replay**: the 50 Kinect frames of ``../shared/data/kitchen_7scenes`` read,
   filtered, fused (fast path) and turned into obstacle boxes, with the time of each stage
   (start-up — imports, numba compilation — excluded by a warm-up replay).  Skipped with a
   note when the folder is absent.

Machine note: on this 2-core machine a multi-threaded OpenBLAS makes the (N, 3) @ (3, 3)
product inside ``DepthFrame.points_W`` erratic (5 ms single-threaded, 60-130 ms with its
threads competing with numba's), which shows in the replay's back-projection stage; the
report records ``OPENBLAS_NUM_THREADS`` (set it to 1 for steady numbers).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from tqdm import tqdm

from mapping.extract import ExtractionConfig, ObstacleExtractor
from mapping.occupancy import MappingConfig, OccupancyMap, keys_to_coords
from mapping.occupancy_bench import insert_fast, insert_plain, run_pair, warm_up
from perception.dataset import DepthDataset
from perception.filters import DepthFilterConfig, filter_depth
from perception.frame import SENSORS, DepthFrame, Intrinsics, SensorModel
from perception.synthetic import NoiseConfig, SyntheticDepthCamera, look_at
from planning.scene import Scene, load_scene
from planning.tessellate import scene_triangles

__all__ = [
    "VGA_SENSOR",
    "Flyby",
    "SurfaceAccuracy",
    "bench_noise",
    "bench_sensors",
    "evaluate_targets",
    "flyby_for_scene",
    "flyby_poses",
    "format_accuracy_table",
    "format_report",
    "format_targets_table",
    "format_timing_table",
    "render_flyby",
    "replay_kitchen",
    "run_mapping_bench",
    "surface_accuracy",
    "thin_points",
    "voxel_tolerance_m",
]

REPO = Path(__file__).resolve().parents[1]
SCENES_DIR = REPO / "datasets" / "scenes"
SHARED_DATA = REPO.parent / "shared" / "data"

VGA_SENSOR = "vga-585"
"""Name of the 640 × 480, fx = fy = 585 px camera (Kinect v1 geometry) of this bench."""

Float64Array = NDArray[np.float64]


# ------------------------------------------------------------------ sensors and fly-bys


def bench_sensors() -> dict[str, SensorModel]:
    """The sensor models of the bench, by name: the built-in four plus :data:`VGA_SENSOR`.

    The VGA camera has the Kinect v1 geometry of the 7-Scenes data (640 × 480, fx = fy =
    585 px, principal point (320, 240)) and reads 0.4–8 m (a Kinect v1 returns depth to
    about 8 m, so the map's 5 m beam cut matters, as for the D435).
    """
    vga = SensorModel(VGA_SENSOR, Intrinsics(640, 480, 585.0, 585.0, 320.0, 240.0), 0.4, 8.0, False)
    names = ("realsense-d435", "teraranger-evo-64px", "terabee-3dcam", "teraranger-evo-60m")
    out = {"realsense-d435": SENSORS["realsense-d435"], VGA_SENSOR: vga}
    out.update({n: SENSORS[n] for n in names[1:]})
    return out


def bench_noise(sensor: SensorModel) -> NoiseConfig:
    """Noise of a bench sensor: its default (:meth:`NoiseConfig.for_sensor`), except the VGA
    camera, which gets the Kinect v1 axial noise σ_z ≈ 0.0019 /m · z² (Nguyen, Izadi and
    Lovell, "Modeling Kinect sensor noise for improved 3D reconstruction and tracking",
    3DIMPVT 2012: σ_z = 0.0012 + 0.0019 (z − 0.4)² m) instead of the D435's 0.0037 /m · z²."""
    if sensor.name == VGA_SENSOR:
        return NoiseConfig(kind="realsense", depth_sq_coeff_per_m=0.0019)
    return NoiseConfig.for_sensor(sensor)


def _vec3(value: ArrayLike, name: str) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"Flyby.{name} must be 3 finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class Flyby:
    """A scripted straight pass: camera centres evenly spaced from ``start_W`` to ``end_W``,
    every camera looking along ``look_dir_W`` with the image's up towards world +z.

    Attributes
    ----------
    start_W, end_W : (3,) float, metres, world ENU
        First and last camera centre.
    look_dir_W : (3,) float, world ENU
        Direction of the optical axis (any length > 0, not vertical).
    """

    start_W: tuple[float, float, float]
    end_W: tuple[float, float, float]
    look_dir_W: tuple[float, float, float]

    def __post_init__(self) -> None:
        for name in ("start_W", "end_W", "look_dir_W"):
            object.__setattr__(self, name, _vec3(getattr(self, name), name))
        d = np.asarray(self.look_dir_W)
        n = float(np.linalg.norm(d))
        if n < 1e-9 or float(np.linalg.norm(d[:2])) < 1e-6 * n:
            raise ValueError(
                f"Flyby.look_dir_W must be non-zero and not vertical, got {self.look_dir_W}"
            )


def flyby_for_scene(scene_name: str) -> Flyby:
    """The scripted fly-by of a bundled scene (``outcrop_face`` or ``pillars``).

    - ``outcrop_face``: x = 2 … 38 m at y = −4.5 m, z = 4 m, looking +y at the face: the
      bays of the face are ≈ 4.8 m away (inside the 5 m map range), the buttress noses ≈ 1 m.
    - ``pillars``: x = 0 … 40 m at y = −10.5 m, z = 3 m, looking +y into the southern
      pillars (the nearest ≈ 1 m away, the far ones beyond 5 m).
    """
    table = {
        "outcrop_face": Flyby((2.0, -4.5, 4.0), (38.0, -4.5, 4.0), (0.0, 1.0, 0.0)),
        "pillars": Flyby((0.0, -10.5, 3.0), (40.0, -10.5, 3.0), (0.0, 1.0, 0.0)),
    }
    try:
        return table[scene_name]
    except KeyError:
        raise ValueError(
            f"no scripted fly-by for scene {scene_name!r}; known: {', '.join(table)}"
        ) from None


def flyby_poses(flyby: Flyby, n_frames: int) -> Float64Array:
    """Camera poses along a fly-by.

    Parameters
    ----------
    flyby : Flyby
    n_frames : int
        Number of poses (>= 1); one pose sits at the middle of the pass.

    Returns
    -------
    (n_frames, 4, 4) float64: cam2world (camera optical frame → world ENU, metres).
    """
    if isinstance(n_frames, bool) or not isinstance(n_frames, int) or n_frames < 1:
        raise ValueError(f"n_frames must be an integer >= 1, got {n_frames!r}")
    start, end = np.asarray(flyby.start_W), np.asarray(flyby.end_W)
    s = np.linspace(0.0, 1.0, n_frames) if n_frames > 1 else np.array([0.5])
    look = np.asarray(flyby.look_dir_W)
    return np.stack([look_at(eye, eye + look) for eye in start + s[:, None] * (end - start)])


@dataclass(frozen=True, eq=False)
class RenderedFlyby:
    """Frames of a fly-by and the true surface they saw.

    Attributes
    ----------
    frames : list of DepthFrame
        Noisy frames, as the sensor would report them.
    surface_W : (M, 3) float64, metres, world ENU
        Noise-free hit points of every pixel of every frame whose true range lies within
        the sensor's limits and within the map's ``max_range_m`` (what the map can see).
    """

    frames: list[DepthFrame]
    surface_W: Float64Array


def render_flyby(
    camera: SyntheticDepthCamera, poses: Sequence[Float64Array] | Float64Array, max_range_m: float
) -> RenderedFlyby:
    """Render one noisy frame per pose and collect the noise-free hit points.

    Parameters
    ----------
    camera : SyntheticDepthCamera
    poses : (F, 4, 4) float, cam2world
    max_range_m : float
        The map's beam cut [m]: true hits farther than this are not part of ``surface_W``.
    """
    s = camera.sensor
    rays = s.intrinsics.rays_C()
    norm = np.linalg.norm(rays, axis=-1)
    frames, surface = [], []
    for i, pose in enumerate(poses):
        frames.append(camera.render(pose, timestamp_s=float(i)))
        depth = camera.true_depth(pose).astype(np.float64)
        dist = depth * norm
        measured = dist if s.depth_is_radial else depth
        ok = (
            np.isfinite(depth)
            & (measured >= s.min_range_m)
            & (measured <= s.max_range_m)
            & (dist <= max_range_m)
        )
        pts_C = rays[ok] * depth[ok][:, None]
        surface.append(pts_C @ pose[:3, :3].T + pose[:3, 3])
    return RenderedFlyby(frames, np.vstack(surface) if surface else np.zeros((0, 3)))


# ------------------------------------------------------------------ accuracy


def voxel_tolerance_m(resolution_m: float) -> float:
    """ "Within one voxel" [m]: ``resolution_m · (1 + √3/2)``.

    A voxel that contains a surface point has its centre within half its diagonal,
    √3/2 · res, of the surface; allowing the occupied voxel to be off by one voxel along
    one axis adds res.  The same bound covers recall: a surface point is within
    √(1.5² + 0.5² + 0.5²) · res ≈ 1.66 · res of the centre of its own voxel's face
    neighbours, and within √3/2 · res of its own voxel's centre.
    """
    if not (math.isfinite(resolution_m) and resolution_m > 0):
        raise ValueError(f"resolution_m must be finite and > 0, got {resolution_m!r}")
    return resolution_m * (1.0 + math.sqrt(3.0) / 2.0)


@dataclass(frozen=True)
class SurfaceAccuracy:
    """Occupied voxels against the true surface.

    Attributes
    ----------
    precision : float
        Fraction of occupied voxel centres within ``tolerance_m`` of the true surface
        (NaN when there is no occupied voxel).
    recall : float
        Fraction of surface samples within ``tolerance_m`` of an occupied voxel centre
        (NaN when there is no sample).
    n_occupied, n_surface : int
        Occupied voxels and surface samples counted.
    tolerance_m : float
    """

    precision: float
    recall: float
    n_occupied: int
    n_surface: int
    tolerance_m: float


def surface_accuracy(
    occupied_W: ArrayLike,
    surface_W: ArrayLike,
    signed_distance: Callable[[Float64Array], Float64Array],
    tolerance_m: float,
) -> SurfaceAccuracy:
    """Precision and recall of occupied voxels against a known surface.

    Parameters
    ----------
    occupied_W : (K, 3) float, metres, world ENU
        Centres of the occupied voxels.
    surface_W : (M, 3) float, metres, world ENU
        Sample points on the surfaces the sensor saw.
    signed_distance : callable, (N, 3) float64 [m] -> (N,) float64 [m]
        Distance to the true surface (sign ignored), e.g. ``scene.geometry.signed_distance``.
    tolerance_m : float
        "Within one voxel", see :func:`voxel_tolerance_m`.
    """
    occ = np.asarray(occupied_W, dtype=np.float64)
    surf = np.asarray(surface_W, dtype=np.float64)
    for name, arr in (("occupied_W", occ), ("surface_W", surf)):
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    if not (math.isfinite(tolerance_m) and tolerance_m > 0):
        raise ValueError(f"tolerance_m must be finite and > 0, got {tolerance_m!r}")
    precision = recall = math.nan
    if len(occ):
        d = np.abs(np.asarray(signed_distance(occ), dtype=np.float64)).reshape(-1)
        precision = float(np.count_nonzero(d <= tolerance_m) / len(occ))
    if len(surf):
        recall = 0.0
        if len(occ):
            dist, _ = cKDTree(occ).query(surf, k=1, distance_upper_bound=tolerance_m)
            recall = float(np.count_nonzero(np.isfinite(dist)) / len(surf))
    return SurfaceAccuracy(precision, recall, int(len(occ)), int(len(surf)), float(tolerance_m))


def thin_points(points_W: ArrayLike, cell_m: float) -> Float64Array:
    """One point per cubic cell of edge ``cell_m`` (the first in order), so that a surface
    seen by many pixels or frames counts by its area, not by how often it was seen.

    Parameters
    ----------
    points_W : (N, 3) float, metres
    cell_m : float, cell edge [m]

    Returns
    -------
    (M, 3) float64, M <= N, in the input's order.
    """
    pts = np.asarray(points_W, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_W must have shape (N, 3), got {pts.shape}")
    if not (math.isfinite(cell_m) and cell_m > 0):
        raise ValueError(f"cell_m must be finite and > 0, got {cell_m!r}")
    if len(pts) == 0:
        return pts.copy()
    ijk = np.floor(pts / cell_m).astype(np.int64)
    ijk -= ijk.min(axis=0)
    span = ijk.max(axis=0) + 1
    packed = (ijk[:, 0] * span[1] + ijk[:, 1]) * span[2] + ijk[:, 2]
    _, first = np.unique(packed, return_index=True)
    return pts[np.sort(first)]


def _accuracy_of_flyby(
    rendered: RenderedFlyby,
    scene: Scene,
    config: MappingConfig,
    depth_filter: DepthFilterConfig | None,
) -> dict[str, Any]:
    """Fuse a rendered fly-by (fast path) and score it against the scene's true surface."""
    occ = OccupancyMap(config)
    for frame in rendered.frames:
        if depth_filter is not None:
            frame = replace(frame, depth_m=filter_depth(frame.depth_m, depth_filter))
        occ.insert_points(frame.points_W(), frame.origin_W)
    res = config.resolution_m
    centres = keys_to_coords(occ.occupied_keys(), res)
    surface = thin_points(rendered.surface_W, res / 4.0)
    acc = surface_accuracy(centres, surface, scene.geometry.signed_distance, voxel_tolerance_m(res))
    strict = surface_accuracy(
        centres, surface, scene.geometry.signed_distance, res * math.sqrt(3.0) / 2.0
    )
    return {
        "precision": acc.precision,
        "recall": acc.recall,
        "n_occupied": acc.n_occupied,
        "n_surface_samples": acc.n_surface,
        "tolerance_m": acc.tolerance_m,
        "precision_strict": strict.precision,
        "recall_strict": strict.recall,
        "tolerance_strict_m": strict.tolerance_m,
    }


# ------------------------------------------------------------------ real-data replay


def _replay_once(
    root: Path, config: MappingConfig, depth_filter: DepthFilterConfig, max_frames: int | None
) -> dict[str, Any]:
    stages = {"load": 0.0, "filter": 0.0, "backproject": 0.0, "fuse": 0.0, "extract": 0.0}
    per_frame: list[float] = []
    t_start = time.perf_counter()
    t0 = t_start
    dataset = DepthDataset.open(root)
    occ = OccupancyMap(config)
    extractor = ObstacleExtractor(occ, ExtractionConfig(unknown="free"))
    n = 0
    for frame in dataset:
        t1 = time.perf_counter()
        depth = filter_depth(frame.depth_m, depth_filter)
        t2 = time.perf_counter()
        pts = replace(frame, depth_m=depth).points_W()
        t3 = time.perf_counter()
        report = occ.insert_points(pts, frame.origin_W)
        t4 = time.perf_counter()
        extractor.update(report.changed)
        t5 = time.perf_counter()
        for key, dt in zip(stages, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4), strict=True):
            stages[key] += dt
        per_frame.append(t5 - t0)
        n += 1
        t0 = time.perf_counter()
        if max_frames is not None and n >= max_frames:
            break
    total = time.perf_counter() - t_start
    return {
        "resolution_m": config.resolution_m,
        "n_frames": n,
        "total_s": total,
        "stages_s": stages,
        "frame_ms_median": float(np.median(per_frame) * 1e3),
        "frame_ms_p95": float(np.percentile(per_frame, 95) * 1e3),
        "n_occupied": int(occ.occupied_keys().shape[0]),
        "n_boxes": extractor.n_boxes,
    }


def replay_kitchen(
    root: Path,
    resolutions: Sequence[float] = (0.05, 0.1),
    *,
    max_range_m: float = 5.0,
    max_frames: int | None = None,
) -> list[dict[str, Any]]:
    """Time the replay pipeline on a dataset directory, once per resolution.

    Stages per frame: ``load`` (PNG → DepthFrame, incl. opening the dataset), ``filter``
    (:func:`filter_depth` with the sensor's range limits, defaults otherwise),
    ``backproject`` (:meth:`DepthFrame.points_W`), ``fuse`` (``insert_points``) and
    ``extract`` (``ObstacleExtractor(unknown="free").update``).  A warm-up replay of two
    frames first runs every stage once (numba compilation, OpenCV start-up), so
    ``total_s`` excludes start-up.

    Returns
    -------
    list of dicts, one per resolution: ``total_s``, ``stages_s``, per-frame median / p95
    [ms], occupied voxels and boxes.
    """
    sensor = DepthDataset.open(root).sensor.model
    depth_filter = DepthFilterConfig(min_range_m=sensor.min_range_m, max_range_m=sensor.max_range_m)
    rows = []
    for res in resolutions:
        cfg = MappingConfig(resolution_m=res, max_range_m=max_range_m)
        _replay_once(root, cfg, depth_filter, 2)  # warm-up: start-up costs, not timed
        rows.append(_replay_once(root, cfg, depth_filter, max_frames))
    return rows


# ------------------------------------------------------------------ targets and tables


def _row(rows: Sequence[dict[str, Any]], **match: Any) -> dict[str, Any] | None:
    for r in rows:
        if all(r.get(k) == v for k, v in match.items()):
            return r
    return None


def _target(
    name: str, target: str, measured: float | None, ok: bool | None, note: str = ""
) -> dict[str, Any]:
    if measured is None or ok is None or (isinstance(measured, float) and math.isnan(measured)):
        status = "SKIP"
    else:
        status = "PASS" if ok else "FAIL"
    return {"name": name, "target": target, "measured": measured, "status": status, "note": note}


def evaluate_targets(report: dict[str, Any]) -> list[dict[str, Any]]:
    """The issue's targets against a bench report (the dict written to mapping.json).

    Each target: ``name``, ``target`` (text), ``measured``, ``status`` (PASS, FAIL, or SKIP
    when not measured — e.g. no data, or a quick run too short to count) and ``note``.
    """
    timing = report.get("timing", {}).get("rows", [])
    out = []
    vga = _row(timing, sensor=VGA_SENSOR, resolution_m=0.1)
    fast = vga["fast_ms"]["median"] if vga else None
    out.append(
        _target(
            "VGA 640x480 @ 0.1 m: fast path median",
            "<= 20 ms",
            fast,
            None if fast is None else fast <= 20.0,
        )
    )
    sp = vga["speedup_median"] if vga else None
    out.append(
        _target(
            "VGA 640x480 @ 0.1 m: speed-up over plain insertPointCloud",
            ">= 10x",
            sp,
            None if sp is None else sp >= 10.0,
        )
    )
    iou = vga["iou_occupied"] if vga else None
    out.append(
        _target(
            "VGA 640x480 @ 0.1 m: occupied IoU fast vs plain",
            ">= 0.98",
            iou,
            None if iou is None else iou >= 0.98,
        )
    )
    evo = [r["fast_ms"]["median"] for r in timing if r["sensor"] == "teraranger-evo-64px"]
    worst = max(evo) if evo else None
    out.append(
        _target(
            "Evo 64px: fast path median (worst resolution)",
            "<= 1 ms",
            worst,
            None if worst is None else worst <= 1.0,
        )
    )
    acc = report.get("accuracy", {})
    for sensor in ("realsense-d435", "teraranger-evo-64px"):
        row = _row(
            acc.get("rows", []),
            scene="outcrop_face",
            sensor=sensor,
            filtered=acc.get("pipeline_filtered", {}).get(sensor, False),
        )
        raw = _row(acc.get("rows", []), scene="outcrop_face", sensor=sensor, filtered=False)
        for key, bound in (("precision", 0.95), ("recall", 0.90)):
            v = row[key] if row else None
            ok = None if v is None or math.isnan(v) else v >= bound
            note = "raw input"
            if row and row["filtered"]:
                note = f"filtered input; raw input {_f(raw[key] if raw else None, '.3f')}"
            out.append(
                _target(f"outcrop fly-by @ 0.1 m, {sensor}: {key}", f">= {bound:.2f}", v, ok, note)
            )
    kitchen = report.get("kitchen", {})
    for res in (0.05, 0.1):
        row = _row(kitchen.get("rows", []), resolution_m=res)
        v = row["total_s"] if row else None
        note = kitchen.get("note", "")
        ok = None if v is None else v <= 2.0
        if row and row["n_frames"] < 50:
            ok, note = None, f"only {row['n_frames']} frames (quick run)"
        out.append(_target(f"kitchen replay (50 frames) @ {res} m: total", "<= 2 s", v, ok, note))
    return out


def _f(v: float | None, fmt: str) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def format_timing_table(rows: Sequence[dict[str, Any]]) -> str:
    """Fusion time per frame, one line per sensor and resolution.

    ``rows``: dicts with ``sensor``, ``pixels``, ``resolution_m``, ``n_frames``,
    ``points_per_frame``, ``fast_ms`` / ``plain_ms`` (``median``, ``p95``),
    ``speedup_median`` and ``iou_occupied``.
    """
    head = (
        f"{'sensor':<21}{'pixels':>8}{'res m':>7}{'frames':>7}{'pts/frm':>9}"
        f"{'fast med':>10}{'fast p95':>10}{'plain med':>11}{'plain p95':>11}"
        f"{'speed-up':>9}{'IoU':>7}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['sensor']:<21}{r['pixels']:>8}{r['resolution_m']:>7.2f}{r['n_frames']:>7}"
            f"{r['points_per_frame']:>9}{r['fast_ms']['median']:>8.2f}ms"
            f"{r['fast_ms']['p95']:>8.2f}ms{r['plain_ms']['median']:>9.1f}ms"
            f"{r['plain_ms']['p95']:>9.1f}ms{r['speedup_median']:>8.1f}x"
            f"{r['iou_occupied']:>7.3f}"
        )
    return "\n".join(lines)


def format_accuracy_table(rows: Sequence[dict[str, Any]]) -> str:
    """Fly-by accuracy, one line per scene, sensor and filtering choice."""
    head = (
        f"{'scene':<14}{'sensor':<21}{'input':<10}{'occupied':>9}{'samples':>9}"
        f"{'precision':>10}{'recall':>8}{'prec strict':>12}{'rec strict':>11}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['scene']:<14}{r['sensor']:<21}{'filtered' if r['filtered'] else 'raw':<10}"
            f"{r['n_occupied']:>9}{r['n_surface_samples']:>9}{_f(r['precision'], '.3f'):>10}"
            f"{_f(r['recall'], '.3f'):>8}{_f(r['precision_strict'], '.3f'):>12}"
            f"{_f(r['recall_strict'], '.3f'):>11}"
        )
    return "\n".join(lines)


def format_targets_table(targets: Sequence[dict[str, Any]]) -> str:
    """Targets beside the measured numbers, with PASS / FAIL / SKIP."""
    lines = []
    for t in targets:
        m = t["measured"]
        meas = _f(m, ".3f") if isinstance(m, float) else ("-" if m is None else str(m))
        note = f"  ({t['note']})" if t["note"] else ""
        lines.append(f"  {t['status']:<5} {t['name']:<58} {t['target']:>9}  measured {meas}{note}")
    return "\n".join(lines)


def format_report(report: dict[str, Any]) -> str:
    """The printed report: timing, accuracy, kitchen replay and targets."""
    m = report["machine"]
    lines = [
        f"mapping bench{' (QUICK: numbers not representative)' if report['quick'] else ''}: "
        f"{m['cpu_count']} cores, load {m['load_avg_1min']:.2f} -> "
        f"{report['machine_after']['load_avg_1min']:.2f}; map max range "
        f"{report['max_range_m']} m; frames from the {report['timing']['scene']} fly-by; "
        f"OPENBLAS_NUM_THREADS={m['blas_threads_env']['OPENBLAS_NUM_THREADS'] or 'unset'}",
        "",
        "fusion time per frame (insertion call only; fast = insert_points, plain = OctoMap "
        "insertPointCloud, same frames, fresh maps):",
        format_timing_table(report["timing"]["rows"]),
        "",
        f"fly-by accuracy at {report['accuracy']['resolution_m']} m (tolerance "
        f"{report['accuracy']['tolerance_m']:.3f} m = res·(1+√3/2); strict = res·√3/2):",
        format_accuracy_table(report["accuracy"]["rows"]),
        "",
    ]
    k = report["kitchen"]
    if k["rows"]:
        lines.append("kitchen replay (real Kinect frames; start-up excluded), seconds:")
        for r in k["rows"]:
            st = r["stages_s"]
            lines.append(
                f"  {r['resolution_m']:.2f} m, {r['n_frames']} frames: total {r['total_s']:.2f} s"
                f" = load {st['load']:.2f} + filter {st['filter']:.2f} + back-project "
                f"{st['backproject']:.2f} + fuse {st['fuse']:.2f} + extract {st['extract']:.2f}"
                f"; {r['n_occupied']} occupied voxels, {r['n_boxes']} boxes"
            )
    else:
        lines.append(f"kitchen replay: {k['note']}")
    lines += [
        "",
        "targets:",
        format_targets_table(report["targets"]),
        "",
        f"bench runtime {report['runtime_s']:.0f} s",
    ]
    return "\n".join(lines)


def _json_safe(o: Any) -> Any:
    if isinstance(o, dict):
        return {k: _json_safe(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_json_safe(v) for v in o]
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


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
        "filter": "perception.filters.filter_depth, DepthFilterConfig defaults with the "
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
    (out_dir / "mapping.json").write_text(json.dumps(_json_safe(report), indent=1))
    print(format_report(report))
    print(f"wrote {out_dir / 'mapping.json'}")
    return 0


def _flyby_json(fb: Flyby) -> dict[str, Any]:
    return {"start_W": list(fb.start_W), "end_W": list(fb.end_W), "look_dir_W": list(fb.look_dir_W)}
