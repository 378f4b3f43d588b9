"""Helpers of the dataset tests: a small synthetic camera, frames with random poses, their PNGs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from outcrop.perception.frame import DepthFrame, Intrinsics, SensorModel
from outcrop.perception.poses import quat_xyzw_to_matrix

INTR = Intrinsics(16, 12, 20.0, 20.0, 7.5, 5.5)


SENSOR = SensorModel("test-cam", INTR, 0.1, 10.0, False)


N_FRAMES = 6


def random_pose(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    pose = np.eye(4)
    pose[:3, :3] = quat_xyzw_to_matrix(q / np.linalg.norm(q))
    pose[:3, 3] = rng.uniform(-5, 5, 3)
    return pose


def make_frames(seed: int = 0, n: int = N_FRAMES) -> list[DepthFrame]:
    rng = np.random.default_rng(seed)
    frames = []
    for i in range(n):
        depth = rng.uniform(0.5, 4.0, (INTR.height, INTR.width)).astype(np.float32)
        depth[rng.random(depth.shape) < 0.1] = 0.0
        frames.append(DepthFrame(depth, INTR, random_pose(rng), 10.0 + i / 30, SENSOR.name))
    return frames


def depth_lines(root: Path) -> list[str]:
    return [ln for ln in (root / "depth.txt").read_text().splitlines() if not ln.startswith("#")]


def png_of(root: Path, i: int) -> Path:
    return root / depth_lines(root)[i].split()[1]
