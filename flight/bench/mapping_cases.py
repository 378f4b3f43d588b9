"""Measurement cases of ``outcrop bench mapping``: sensors, fly-bys, accuracy, kitchen replay.

What :func:`outcrop.flight.bench.mapping.run_mapping_bench` measures, without the orchestration
(progress bar, report, ``mapping.json``) or the tables.

Notes
-----
- sensors and fly-bys: :func:`bench_sensors` (with :data:`VGA_SENSOR`), :func:`bench_noise`,
  :class:`Flyby`, :func:`flyby_for_scene`, :func:`flyby_poses`, :func:`render_flyby`;
- accuracy: ``_accuracy_of_flyby`` (fuse a rendered fly-by, score it with
  :mod:`outcrop.flight.bench.surface_accuracy`);
- real-data replay: :func:`replay_kitchen`, the staged timing of the Kinect frames.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.flight.bench.surface_accuracy import surface_accuracy, thin_points, voxel_tolerance_m
from outcrop.mapping.extract import ExtractionConfig, ObstacleExtractor
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import MappingConfig, keys_to_coords
from outcrop.perception.dataset import DepthDataset
from outcrop.perception.filters import DepthFilterConfig, filter_depth
from outcrop.perception.frame import SENSORS, DepthFrame, Intrinsics, SensorModel
from outcrop.perception.synthetic import NoiseConfig, SyntheticDepthCamera, look_at
from outcrop.planning.scene import Scene

__all__ = [
    "VGA_SENSOR",
    "Flyby",
    "RenderedFlyby",
    "bench_noise",
    "bench_sensors",
    "flyby_for_scene",
    "flyby_poses",
    "render_flyby",
    "replay_kitchen",
]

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
