"""Frames of the fusion benchmark (``outcrop.flight.bench.fusion_timing``), in plain NumPy.

Depth images rendered analytically from a synthetic room (walls 3-5 m away, a boulder,
holes and noise) and, optionally, the real Kinect frames of the 7-Scenes kitchen,
back-projected with a small pinhole helper. A :data:`Frame` is ``(points_W (N, 3),
origin_W (3,))`` in metres, world frame.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.typing as npt

__all__ = ["Frame", "backproject", "kitchen_sequence", "render_room_depth", "room_sequence"]

Float64Array = npt.NDArray[np.float64]
Frame = tuple[Float64Array, Float64Array]  # (points_W (N, 3), origin_W (3,)), metres

# ------------------------------------------------------------------ frames


def backproject(
    depth_m: npt.ArrayLike,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    cam2world: npt.ArrayLike,
) -> Float64Array:
    """Points of a pinhole depth image in the world frame.

    Parameters
    ----------
    depth_m : (H, W) float, metres along the optical axis (z); 0 or non-finite = no reading
    fx, fy, cx, cy : float, pinhole intrinsics [px]
    cam2world : (4, 4) float, camera optical frame (x right, y down, z forward) -> world

    Returns
    -------
    (N, 3) float64, metres, world frame: one point per valid pixel, row-major order.
    """
    z = np.asarray(depth_m, dtype=np.float64)
    if z.ndim != 2:
        raise ValueError(f"depth_m must have shape (H, W), got {z.shape}")
    t = np.asarray(cam2world, dtype=np.float64)
    if t.shape != (4, 4):
        raise ValueError(f"cam2world must have shape (4, 4), got {t.shape}")
    v, u = np.nonzero(np.isfinite(z) & (z > 0))
    d = z[v, u]
    p_c = np.stack([(u - cx) / fx * d, (v - cy) / fy * d, d], axis=1)
    return np.ascontiguousarray(p_c @ t[:3, :3].T + t[:3, 3])


def _camera_pose(position_W: Float64Array, yaw_rad: float) -> Float64Array:
    """cam2world of a level camera looking along yaw (ENU, counter-clockwise from x)."""
    fwd = np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
    right = np.array([math.sin(yaw_rad), -math.cos(yaw_rad), 0.0])
    down = np.array([0.0, 0.0, -1.0])
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = right, down, fwd, position_W
    return t


def render_room_depth(
    width: int,
    height: int,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    cam2world: Float64Array,
    rng: np.random.Generator,
    *,
    noise_m: float = 0.005,
    hole_fraction: float = 0.05,
) -> Float64Array:
    """Depth image [m] of a synthetic room, shape (H, W); 0 marks a hole.

    The room is the box x ∈ [-3, 4.2], y ∈ [-4, 4], z ∈ [-1.3, 2.2] m (world frame) with a
    boulder (sphere of radius 0.7 m at (2.6, 0.9, -0.6) m). Gaussian depth noise of
    ``noise_m`` and a ``hole_fraction`` of missing pixels, both drawn from ``rng``.
    """
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    dirs_c = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], axis=-1).reshape(-1, 3)
    d = dirs_c @ cam2world[:3, :3].T  # optical z component is 1, so t is the depth
    p = cam2world[:3, 3]
    lo, hi = np.array([-3.0, -4.0, -1.3]), np.array([4.2, 4.0, 2.2])
    with np.errstate(divide="ignore", invalid="ignore"):
        t_axes = np.where(d > 0, (hi - p) / d, np.where(d < 0, (lo - p) / d, np.inf))
    t = t_axes.min(axis=1)
    c, r = np.array([2.6, 0.9, -0.6]), 0.7
    oc = p - c
    b = d @ oc
    a = np.einsum("ij,ij->i", d, d)
    disc = b * b - a * (oc @ oc - r * r)
    hit = disc > 0
    t_s = np.full_like(t, np.inf)
    t_s[hit] = (-b[hit] - np.sqrt(disc[hit])) / a[hit]
    t = np.where((t_s > 0) & (t_s < t), t_s, t)
    t = t + rng.normal(0.0, noise_m, t.shape)
    t[rng.random(t.shape) < hole_fraction] = 0.0
    return t.reshape(height, width)


def room_sequence(
    n_frames: int,
    width: int = 640,
    height: int = 480,
    *,
    fov_x_deg: float | None = None,
    seed: int = 0,
) -> list[Frame]:
    """Frames of a camera sweeping the synthetic room (see ``render_room_depth``).

    The camera slides from y = -0.6 to 0.6 m at x = 0, z = 0.2 m while yawing ±0.3 rad.
    ``fov_x_deg`` None gives a Kinect-like 585 px focal length at 640 px (scaled with
    ``width``); otherwise the horizontal field of view (square pixels).
    """
    rng = np.random.default_rng(seed)
    if fov_x_deg is None:
        f = 585.0 * width / 640.0
    else:
        f = (width / 2.0) / math.tan(math.radians(fov_x_deg) / 2.0)
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    frames: list[Frame] = []
    for i in range(n_frames):
        s = i / max(1, n_frames - 1)
        pos = np.array([0.0, -0.6 + 1.2 * s, 0.2])
        yaw = 0.3 * math.sin(2.0 * math.pi * s)
        pose = _camera_pose(pos, yaw)
        depth = render_room_depth(width, height, f, f, cx, cy, pose, rng)
        frames.append((backproject(depth, f, f, cx, cy, pose), pos))
    return frames


def kitchen_sequence(root: Path, n_frames: int | None = None) -> list[Frame]:
    """Real frames of the 7-Scenes kitchen (a dataset directory, TUM layout).

    Reads ``sensor.json`` intrinsics, ``depth.txt`` and ``groundtruth.txt`` (camera to
    world, matched by line order) and back-projects each uint16 depth PNG.
    """
    import json

    import cv2  # only for the optional real-data benchmark

    sensor = json.loads((root / "sensor.json").read_text())
    units = float(sensor.get("depth_units_per_m", 1000))
    names = [
        ln.split()[1]
        for ln in (root / "depth.txt").read_text().splitlines()
        if ln.strip() and not ln.startswith("#")
    ]
    poses = [
        np.array(ln.split()[1:], dtype=np.float64)
        for ln in (root / "groundtruth.txt").read_text().splitlines()
        if ln.strip() and not ln.startswith("#")
    ]
    frames: list[Frame] = []
    for name, pose in list(zip(names, poses, strict=False))[:n_frames]:
        raw = cv2.imread(str(root / name), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise FileNotFoundError(f"cannot read depth image {root / name}")
        t = np.eye(4)
        t[:3, :3] = _quat_to_matrix(pose[3:7])
        t[:3, 3] = pose[:3]
        pts = backproject(
            raw.astype(np.float64) / units,
            sensor["fx"],
            sensor["fy"],
            sensor["cx"],
            sensor["cy"],
            t,
        )
        frames.append((pts, t[:3, 3].copy()))
    return frames


def _quat_to_matrix(q_xyzw: Float64Array) -> Float64Array:
    x, y, z, w = q_xyzw / np.linalg.norm(q_xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
