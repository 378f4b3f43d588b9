"""outcrop.perception.dataset on the real data in ../shared/data: the 7-Scenes kitchen, TUM
frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from outcrop.perception.dataset import DatasetSummary, read_dataset, read_depth_png
from outcrop.perception.frame import DepthFrame, Intrinsics

Kitchen = tuple[list[DepthFrame], DatasetSummary]


@pytest.fixture
def kitchen(shared_data: Path) -> Kitchen:
    return read_dataset(shared_data / "kitchen_7scenes")


def test_kitchen_replays_50_frames(kitchen: Kitchen) -> None:
    frames, summary = kitchen
    assert len(frames) == 50 and summary.n_skipped == 0 and not summary.incomplete
    assert frames[0].intrinsics == Intrinsics(640, 480, 585.0, 585.0, 320.0, 240.0)
    assert frames[1].timestamp_s - frames[0].timestamp_s == pytest.approx(1 / 30, abs=1e-5)
    depth = np.concatenate([f.depth_m[f.depth_m > 0] for f in frames])
    assert depth.min() >= 0.5 and np.percentile(depth, 99.9) <= 2.95 and depth.max() < 3.1
    holes = np.mean([np.mean(f.depth_m == 0) for f in frames])
    assert 0.05 < holes < 0.2  # "~10 % holes"


def test_kitchen_camera_motion_and_cloud_extent(kitchen: Kitchen) -> None:
    frames, _ = kitchen
    origins = np.array([f.origin_W for f in frames])
    path_m = np.linalg.norm(np.diff(origins, axis=0), axis=1).sum()
    assert path_m == pytest.approx(0.25, abs=0.03)
    cloud = np.concatenate([f.points_W() for f in frames[::5]])
    extent = np.percentile(cloud, 99.9, axis=0) - np.percentile(cloud, 0.1, axis=0)
    np.testing.assert_allclose(extent, [2.5, 2.3, 2.2], rtol=0.15)


def covisible_nn_median(a: DepthFrame, b: DepthFrame, b2world: np.ndarray) -> float:
    """Median distance from a's points that b sees (in b's image, with a reading) to b's."""
    pts = a.points_W()[::7]
    world2b = np.linalg.inv(b2world)
    pc = pts @ world2b[:3, :3].T + world2b[:3, 3]
    i = b.intrinsics
    z = np.where(pc[:, 2] > 1e-6, pc[:, 2], np.nan)
    u = np.rint(pc[:, 0] / z * i.fx + i.cx)
    v = np.rint(pc[:, 1] / z * i.fy + i.cy)
    inside = (u >= 0) & (u < i.width) & (v >= 0) & (v < i.height)
    seen = np.zeros(len(pts), bool)
    seen[inside] = b.depth_m[v[inside].astype(int), u[inside].astype(int)] > 0
    assert seen.mean() > 0.2
    b_pts = b.points_C() @ b2world[:3, :3].T + b2world[:3, 3]
    dist, _ = cKDTree(b_pts, balanced_tree=False, compact_nodes=False).query(pts[seen])
    return float(np.median(dist))


def test_kitchen_frames_agree(kitchen: Kitchen) -> None:
    frames, _ = kitchen
    first, last = frames[0], frames[-1]
    assert covisible_nn_median(first, last, last.cam2world) < 0.03
    # Control: the same test with frame 0's pose given to frame 49 fails clearly.
    assert covisible_nn_median(first, last, first.cam2world) > 0.06


def test_tum_frame_holes(shared_data: Path) -> None:
    depth = read_depth_png(shared_data / "tum_frames" / "tum_fr1_depth_a.png", 5000, (480, 640))
    assert depth.dtype == np.float32
    assert np.mean(depth == 0) == pytest.approx(0.19, abs=0.01)
    assert 0.3 < depth[depth > 0].min() and depth.max() < 10.0
