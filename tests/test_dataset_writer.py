"""outcrop.perception.dataset_writer: recordings read back as written, crashed ones as
incomplete."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from synthetic_dataset import INTR, N_FRAMES, SENSOR, make_frames, png_of, random_pose

from outcrop.perception.dataset import DepthDataset, read_dataset
from outcrop.perception.dataset_format import INCOMPLETE_MARKER, DatasetError
from outcrop.perception.dataset_writer import DatasetWriter
from outcrop.perception.frame import DepthFrame, Intrinsics
from outcrop.perception.poses import matrix_to_quat_xyzw, quat_xyzw_to_matrix


def test_writer_round_trip(dataset_dir: Path) -> None:
    frames, summary = read_dataset(dataset_dir)
    assert summary.n_read == N_FRAMES and summary.n_skipped == 0 and not summary.incomplete
    assert not (dataset_dir / INCOMPLETE_MARKER).exists()
    for got, want in zip(frames, make_frames(), strict=True):
        assert got.intrinsics == INTR and got.sensor == "test-cam"
        assert got.timestamp_s == pytest.approx(want.timestamp_s, abs=1e-6)
        np.testing.assert_allclose(got.cam2world, want.cam2world, atol=1e-8)
        np.testing.assert_allclose(got.depth_m, want.depth_m, atol=0.5e-3)  # 1 mm units
        np.testing.assert_array_equal(got.depth_m == 0, want.depth_m == 0)
    sensor = json.loads((dataset_dir / "sensor.json").read_text())
    assert sensor["depth_units_per_m"] == 1000 and sensor["depth_is_radial"] is False
    png = cv2.imread(str(png_of(dataset_dir, 0)), cv2.IMREAD_UNCHANGED)
    assert png is not None and png.dtype == np.uint16 and png.shape == (12, 16)


def test_writer_tum_units_cam2body_nan_and_far(tmp_path: Path) -> None:
    cam2body = np.eye(4)
    cam2body[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]  # optical -> FLU
    depth = np.full((12, 16), 2.0, np.float32)
    depth[0, 0], depth[0, 1] = np.nan, 20.0  # 20 m does not fit at 5000 units/m
    with DatasetWriter(tmp_path / "s", SENSOR, depth_units_per_m=5000, cam2body=cam2body) as w:
        w.write(DepthFrame(depth, INTR, np.eye(4), 0.0, "test-cam"))
    ds = DepthDataset.open(tmp_path / "s")
    assert ds.sensor.depth_units_per_m == 5000
    np.testing.assert_array_equal(ds.sensor.cam2body, cam2body)
    (frame,) = list(ds)
    assert frame.depth_m[0, 0] == 0 and frame.depth_m[0, 1] == 0 and frame.depth_m[5, 5] == 2.0


def test_crash_leaves_marker_and_reader_reports_incomplete(tmp_path: Path) -> None:
    root = tmp_path / "crashed"
    with pytest.raises(RuntimeError, match="link lost"), DatasetWriter(root, SENSOR) as writer:
        for f in make_frames()[:3]:
            writer.write(f)
        raise RuntimeError("link lost")
    assert (root / INCOMPLETE_MARKER).exists()
    frames, summary = read_dataset(root)
    assert len(frames) == 3 and summary.incomplete
    assert "recording INCOMPLETE" in summary.describe()


def test_writer_rejects_bad_use(tmp_path: Path) -> None:
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(DatasetError, match="not an empty folder; refusing to write"):
        DatasetWriter(tmp_path / "full", SENSOR)
    w = DatasetWriter(tmp_path / "w", SENSOR)
    assert (tmp_path / "w" / INCOMPLETE_MARKER).exists()  # while recording
    f0 = make_frames()[0]
    w.write(f0)
    with pytest.raises(ValueError, match="timestamps must increase"):
        w.write(f0)
    other = Intrinsics(16, 12, 21.0, 20.0, 7.5, 5.5)
    with pytest.raises(ValueError, match="frame intrinsics .* differ from the sensor's"):
        w.write(DepthFrame(f0.depth_m, other, np.eye(4), 99.0, "x"))
    w.close()
    assert not (tmp_path / "w" / INCOMPLETE_MARKER).exists()
    with pytest.raises(RuntimeError, match="DatasetWriter is closed"):
        w.write(f0)
    with pytest.raises(DatasetError, match="cam2body must be a rigid transform"):
        DatasetWriter(tmp_path / "c", SENSOR, cam2body=2 * np.eye(4))


def test_quaternion_round_trip() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        rot = random_pose(rng)[:3, :3]
        q = matrix_to_quat_xyzw(rot)
        assert q[3] >= 0 and np.linalg.norm(q) == pytest.approx(1.0)
        np.testing.assert_allclose(quat_xyzw_to_matrix(q), rot, atol=1e-12)
    # 180° about x: the branch where w = 0
    np.testing.assert_allclose(matrix_to_quat_xyzw(np.diag([1.0, -1.0, -1.0])), [1, 0, 0, 0])
