"""``outcrop bench timesync``: what placing frames by their capture time does to the map.

A vehicle hovers 4 m in front of a flat wall and sweeps its yaw back and forth at 60°/s
(±35°), the RealSense D435 (decimated, 15 Hz) on its nose.  Each frame is rendered at the
true pose of its capture time and reaches the host ``latency`` later; PX4's telemetry comes
at 50 Hz.  The frames are fused into the flight's own map (:class:`LiveMap`, the
navigator's resolution) three ways:

- ``at_arrival``: the newest telemetry when the frame arrives (no time sync: the pose the
  control tick has);
- ``nearest``: the telemetry sample nearest the capture time (time sync, no interpolation);
- ``interpolated``: the pose at the capture time from the history, SLERP for attitude
  (what ``outcrop fly --depth`` does, :class:`~outcrop.flight.pose_history.PoseHistory`).

A yaw error δ turns the wall about the vehicle: a point ``y`` metres along the wall moves
about ``y·δ`` across it, so the wall thickens.  The measure is the wall's thickness in the
map: the spread (2nd to 98th percentile, plus one voxel) of the occupied voxels' distance
from the wall plane, and their mean distance from it.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from outcrop import strict_json
from outcrop.flight.depth_sensor import DepthSensorConfig, SceneDepthSensor
from outcrop.flight.live_map import LiveMap
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.pose_history import PoseHistory
from outcrop.perception.mount import FORWARD_CAM2BODY, body_to_world
from outcrop.planning.obstacles import BoxObstacle
from outcrop.planning.scene import Scene

__all__ = ["METHODS", "run_time_sync_bench", "sweep_thickness"]

METHODS = ("at_arrival", "nearest", "interpolated")
LATENCIES_S = (0.03, 0.06, 0.1)
WALL_X_M = 4.03  # the face off the voxel grid's boundaries, as a real one is
SWEEP_RATE_DEG_S, SWEEP_HALF_DEG = 60.0, 35.0
TELEMETRY_HZ, DURATION_S = 50.0, 6.0


def _yaw_rad(t_s: float) -> float:
    """A triangle wave: ±SWEEP_HALF_DEG at SWEEP_RATE_DEG_S."""
    period = 4.0 * SWEEP_HALF_DEG / SWEEP_RATE_DEG_S
    phase = (t_s / period) % 1.0
    tri = 4.0 * phase - 1.0 if phase < 0.5 else 3.0 - 4.0 * phase  # -1 .. 1 .. -1
    return math.radians(SWEEP_HALF_DEG * tri)


def _scene() -> Scene:
    wall = BoxObstacle(np.array([WALL_X_M + 0.5, 0.0, 3.0]), np.array([1.0, 16.0, 6.0]))
    return Scene(
        np.array([-2.0, -9.0, 0.0]), np.array([8.0, 9.0, 7.0]), np.array([0.0, 0.0, 2.0]),
        np.array([1.0, 0.0, 2.0]), obstacles=(wall,),
    )  # fmt: skip


def sweep_thickness(
    latency_s: float, resolution_m: float, duration_s: float = DURATION_S, seed: int = 0
) -> dict[str, Any]:
    """The wall's thickness and offset in the map for each of :data:`METHODS` [m], after
    ``duration_s`` of sweeping."""
    sensor = SceneDepthSensor(_scene(), DepthSensorConfig(seed=seed))
    position = np.array([0.0, 0.0, 2.0])
    history = PoseHistory(span_s=duration_s + 1.0)
    telemetry_t = np.arange(0.0, duration_s + 1.0, 1.0 / TELEMETRY_HZ)
    for t in telemetry_t:
        history.add(float(t), position, 0.0, 0.0, _yaw_rad(float(t)))
    maps = {m: LiveMap(sensor.model, resolution_m, keeps_seen=False) for m in METHODS}
    for t_capture in np.arange(0.1, duration_s, sensor.period_s):
        frame = sensor.capture(float(t_capture), position, 0.0, 0.0, _yaw_rad(float(t_capture)))
        if frame is None:
            continue
        arrival = float(t_capture) + latency_s
        newest = float(telemetry_t[telemetry_t <= arrival][-1])
        nearest = float(telemetry_t[np.argmin(np.abs(telemetry_t - t_capture))])
        poses = {
            "at_arrival": body_to_world(position, 0.0, 0.0, _yaw_rad(newest)),
            "nearest": body_to_world(position, 0.0, 0.0, _yaw_rad(nearest)),
            "interpolated": history.body_to_world(float(t_capture), 0.05),
        }
        for method, body in poses.items():
            assert body is not None
            maps[method].fuse(dataclasses.replace(frame, cam2world=body @ FORWARD_CAM2BODY))
    return {method: _wall_measure(maps[method], resolution_m) for method in METHODS}


def _wall_measure(live: LiveMap, resolution_m: float) -> dict[str, float]:
    centres, sizes = live.occupancy.occupied_voxels()
    # each pruned leaf counts for the voxels it holds along x
    keep = (np.abs(centres[:, 1]) < 3.5) & (centres[:, 2] > 0.5) & (centres[:, 2] < 3.5)
    depth = centres[keep, 0] - WALL_X_M  # + behind the wall face
    weights = (sizes[keep] / resolution_m) ** 2
    if depth.size == 0:
        return {"thickness_m": math.nan, "mean_offset_m": math.nan, "voxels": 0}
    lo, hi = _weighted_percentiles(depth, weights, (2.0, 98.0))
    return {
        "thickness_m": round(float(hi - lo) + resolution_m, 3),
        "mean_offset_m": round(float(np.average(np.abs(depth), weights=weights)), 3),
        "voxels": int(depth.size),
    }


def _weighted_percentiles(
    values: NDArray[np.float64], weights: NDArray[np.float64], q: tuple[float, float]
) -> tuple[float, float]:
    order = np.argsort(values)
    cumulative = np.cumsum(weights[order])
    cumulative /= cumulative[-1]
    lo, hi = (float(values[order][np.searchsorted(cumulative, p / 100.0)]) for p in q)
    return lo, hi


def run_time_sync_bench(out_dir: Path) -> int:
    """Print the table and write ``timesync.json``; 0 when interpolation is never worse."""
    resolution = NavigatorConfig().map_resolution_m
    rows = []
    print(f"yaw sweep at {SWEEP_RATE_DEG_S:g}°/s, wall {WALL_X_M:g} m ahead, "
          f"{resolution:g} m voxels; wall thickness in the map [m] (mean offset)")  # fmt: skip
    print(f"{'latency':>8s}  " + "  ".join(f"{m:>20s}" for m in METHODS))
    ok = True
    for latency in LATENCIES_S:
        for res in (resolution, resolution / 2):
            result = sweep_thickness(latency, res)
            rows.append({"latency_s": latency, "resolution_m": res, **result})
            cells = [f"{result[m]['thickness_m']:.2f} ({result[m]['mean_offset_m']:.3f})"
                     for m in METHODS]  # fmt: skip
            print(f"{latency * 1e3:6.0f}ms  " + "  ".join(f"{c:>20s}" for c in cells)
                  + f"   at {res:g} m")  # fmt: skip
            ok &= result["interpolated"]["thickness_m"] <= result["at_arrival"]["thickness_m"]
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "timesync.json").write_text(strict_json.dumps({"rows": rows}, indent=1) + "\n")
    print(f"wrote {out_dir / 'timesync.json'}")
    return 0 if ok else 1
