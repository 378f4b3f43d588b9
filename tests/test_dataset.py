"""perception.dataset / dataset_writer: the dataset directory, on synthetic and real data."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from outcrop.perception.dataset import (
    DatasetReadConfig,
    DatasetSummary,
    DepthDataset,
    DepthImageError,
    SkipReason,
    read_dataset,
    read_depth_png,
)
from outcrop.perception.dataset_format import INCOMPLETE_MARKER, DatasetError
from outcrop.perception.dataset_writer import DatasetWriter
from outcrop.perception.frame import DepthFrame, Intrinsics, SensorModel
from outcrop.perception.poses import matrix_to_quat_xyzw, quat_xyzw_to_matrix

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


@pytest.fixture
def dataset_dir(tmp_path: Path) -> Path:
    root = tmp_path / "seq"
    with DatasetWriter(root, SENSOR) as writer:
        for f in make_frames():
            writer.write(f)
    return root


def depth_lines(root: Path) -> list[str]:
    return [ln for ln in (root / "depth.txt").read_text().splitlines() if not ln.startswith("#")]


def png_of(root: Path, i: int) -> Path:
    return root / depth_lines(root)[i].split()[1]


def edit_lines(path: Path, fn: Callable[[list[str]], list[str]]) -> None:
    lines = path.read_text().splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    data = [ln for ln in lines if not ln.startswith("#")]
    path.write_text("\n".join(comments + fn(data)) + "\n")


def only_skip(root: Path, reason: SkipReason, n: int = 1) -> None:
    frames, summary = read_dataset(root)
    assert dict(summary.skipped) == {reason: n}, summary.describe()
    assert summary.n_read == len(frames) == N_FRAMES - n
    assert summary.n_listed == N_FRAMES
    assert reason.value in summary.describe()


# --- writer round trip -------------------------------------------------------------------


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


# --- bad frames: skipped, counted, the run goes on ---------------------------------------


def test_truncated_png(dataset_dir: Path) -> None:
    p = png_of(dataset_dir, 2)
    p.write_bytes(p.read_bytes()[:100])
    only_skip(dataset_dir, SkipReason.UNREADABLE_PNG)


def test_corrupt_png_data(dataset_dir: Path) -> None:
    p = png_of(dataset_dir, 2)
    data = bytearray(p.read_bytes())
    data[40:80] = bytes(40)  # inside the image data, IEND intact
    p.write_bytes(bytes(data))
    only_skip(dataset_dir, SkipReason.UNREADABLE_PNG)


def test_not_a_png(dataset_dir: Path) -> None:
    png_of(dataset_dir, 0).write_bytes(b"hello")
    only_skip(dataset_dir, SkipReason.UNREADABLE_PNG)


def test_missing_png(dataset_dir: Path) -> None:
    png_of(dataset_dir, 1).unlink()
    only_skip(dataset_dir, SkipReason.MISSING_FILE)


def test_8_bit_and_16_bit_rgb_png(dataset_dir: Path) -> None:
    cv2.imwrite(str(png_of(dataset_dir, 1)), np.full((12, 16), 9, np.uint8))
    cv2.imwrite(str(png_of(dataset_dir, 3)), np.full((12, 16, 3), 900, np.uint16))
    only_skip(dataset_dir, SkipReason.WRONG_PIXEL_FORMAT, 2)


def test_wrong_size_png(dataset_dir: Path) -> None:
    cv2.imwrite(str(png_of(dataset_dir, 4)), np.full((13, 16), 900, np.uint16))
    only_skip(dataset_dir, SkipReason.WRONG_SIZE)
    with pytest.raises(DepthImageError, match=r"got 16x13, sensor.json says 16x12"):
        read_depth_png(png_of(dataset_dir, 4), 1000, (12, 16))


def test_unordered_timestamps(dataset_dir: Path) -> None:
    edit_lines(dataset_dir / "depth.txt", lambda d: [d[0], d[2], d[1], *d[3:]])
    only_skip(dataset_dir, SkipReason.UNORDERED_TIMESTAMP)
    frames, summary = read_dataset(dataset_dir)
    assert summary.skipped_frames[0].line == 5  # 2 comment lines, then the 3rd entry


def test_malformed_and_missing_timestamps(dataset_dir: Path) -> None:
    edit_lines(dataset_dir / "depth.txt", lambda d: [d[0].split()[1], "nan x.png", *d[2:]])
    only_skip(dataset_dir, SkipReason.MALFORMED_LINE, 2)


def test_non_unit_quaternion(dataset_dir: Path) -> None:
    def scale_q(d: list[str]) -> list[str]:
        f = d[2].split()
        f[4:8] = [str(2 * float(v)) for v in f[4:8]]
        return [*d[:2], " ".join(f), *d[3:]]

    edit_lines(dataset_dir / "groundtruth.txt", scale_q)
    only_skip(dataset_dir, SkipReason.NON_UNIT_QUATERNION)


def test_slightly_off_quaternion_is_normalised(dataset_dir: Path) -> None:
    def scale_q(d: list[str]) -> list[str]:
        f = d[2].split()
        f[4:8] = [str(1.005 * float(v)) for v in f[4:8]]
        return [*d[:2], " ".join(f), *d[3:]]

    edit_lines(dataset_dir / "groundtruth.txt", scale_q)
    frames, summary = read_dataset(dataset_dir)
    assert summary.n_skipped == 0
    np.testing.assert_allclose(frames[2].cam2world, make_frames()[2].cam2world, atol=1e-8)


def test_nan_in_pose(dataset_dir: Path) -> None:
    edit_lines(
        dataset_dir / "groundtruth.txt", lambda d: [d[0].replace(d[0].split()[1], "nan", 1), *d[1:]]
    )
    only_skip(dataset_dir, SkipReason.NON_FINITE_POSE)


def test_pose_file_shorter_than_depth_list(dataset_dir: Path) -> None:
    edit_lines(dataset_dir / "groundtruth.txt", lambda d: d[:-2])
    only_skip(dataset_dir, SkipReason.NO_POSE, 2)


def test_poses_may_be_unordered_and_malformed_lines_are_counted(dataset_dir: Path) -> None:
    edit_lines(dataset_dir / "groundtruth.txt", lambda d: [*d[::-1], "1 2 3", "x y"])
    frames, summary = read_dataset(dataset_dir)
    assert summary.n_skipped == 0 and summary.n_bad_pose_lines == 2
    assert "2 malformed groundtruth lines ignored" in summary.describe()
    np.testing.assert_allclose(frames[0].cam2world, make_frames()[0].cam2world, atol=1e-8)


def test_pose_association_tolerance(dataset_dir: Path) -> None:
    def shift(dt: float) -> Callable[[list[str]], list[str]]:
        return lambda d: [
            " ".join([f"{float(ln.split()[0]) + dt:.6f}", *ln.split()[1:]]) for ln in d
        ]

    edit_lines(dataset_dir / "groundtruth.txt", shift(0.015))  # within 0.02 s: nearest
    frames, summary = read_dataset(dataset_dir)
    assert summary.n_skipped == 0
    np.testing.assert_allclose(frames[3].cam2world, make_frames()[3].cam2world, atol=1e-8)
    with pytest.raises(DatasetError, match="no readable frame"):
        read_dataset(dataset_dir, DatasetReadConfig(pose_tolerance_s=0.0))
    edit_lines(dataset_dir / "groundtruth.txt", shift(1.0))  # every pose 1.015 s late
    with pytest.raises(DatasetError, match=r"no readable frame .*no pose within tolerance: 6"):
        read_dataset(dataset_dir)


def test_radial_depth_is_converted_to_z(tmp_path: Path) -> None:
    root = tmp_path / "tof"
    with DatasetWriter(root, SENSOR) as w:
        w.write(DepthFrame(np.full((12, 16), 2.0, np.float32), INTR, np.eye(4), 0.0, "t"))
    sensor = json.loads((root / "sensor.json").read_text())
    (root / "sensor.json").write_text(json.dumps({**sensor, "depth_is_radial": True}))
    (frame,) = list(DepthDataset.open(root))
    norm = np.linalg.norm(INTR.rays_C(), axis=-1)
    np.testing.assert_allclose(frame.depth_m, 2.0 / norm, rtol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(frame.points_C(), axis=1), 2.0, rtol=1e-6)


def test_65535_means_no_reading(tmp_path: Path) -> None:
    img = np.full((12, 16), 1500, np.uint16)
    img[0, :3] = 65535
    cv2.imwrite(str(tmp_path / "d.png"), img)
    depth = read_depth_png(tmp_path / "d.png", 1000)
    assert np.count_nonzero(depth == 0) == 3 and depth[5, 5] == 1.5


# --- datasets that cannot be read at all -------------------------------------------------


def write_sensor(root: Path, **changes: object) -> None:
    sensor = json.loads((root / "sensor.json").read_text())
    sensor.update(changes)
    (root / "sensor.json").write_text(json.dumps({k: v for k, v in sensor.items() if v != "DEL"}))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"colour": "red"}, r"unknown key 'colour'"),
        ({"fx": "DEL"}, r"missing key 'fx'"),
        ({"width": "16"}, r"'width' must be an integer, got '16'"),
        ({"width": 16.0}, r"'width' must be an integer"),
        ({"fy": -3}, r"focal lengths must be > 0"),
        ({"depth_units_per_m": 0}, r"'depth_units_per_m' must be > 0"),
        ({"depth_is_radial": "no"}, r"'depth_is_radial' must be true or false"),
        ({"max_range_m": 0.05}, r"need 0 <= min_range_m < max_range_m"),
        ({"model": ""}, r"'model' must be a non-empty string"),
        ({"cam2body": [[1, 0], [0, 1]]}, r"'cam2body' must be a finite 4x4 matrix"),
    ],
)
def test_invalid_sensor_json(dataset_dir: Path, changes: dict[str, object], message: str) -> None:
    write_sensor(dataset_dir, **changes)
    with pytest.raises(DatasetError, match=message):
        DepthDataset.open(dataset_dir)


def test_unreadable_datasets(dataset_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="dataset folder does not exist"):
        DepthDataset.open(tmp_path / "nowhere")
    (dataset_dir / "sensor.json").write_text("{not json")
    with pytest.raises(DatasetError, match="sensor.json.*not readable JSON"):
        DepthDataset.open(dataset_dir)
    (dataset_dir / "sensor.json").unlink()
    with pytest.raises(DatasetError, match="sensor.json is missing"):
        DepthDataset.open(dataset_dir)


def test_missing_text_files_and_no_frames(dataset_dir: Path) -> None:
    (dataset_dir / "depth.txt").write_text("# nothing\n\n")
    with pytest.raises(DatasetError, match="depth.txt lists no frames"):
        DepthDataset.open(dataset_dir)
    (dataset_dir / "groundtruth.txt").unlink()
    with pytest.raises(DatasetError, match="groundtruth.txt is missing"):
        DepthDataset.open(dataset_dir)
    (dataset_dir / "depth.txt").unlink()
    with pytest.raises(DatasetError, match="depth.txt is missing"):
        DepthDataset.open(dataset_dir)


def test_no_readable_frame(dataset_dir: Path) -> None:
    for p in (dataset_dir / "depth").glob("*.png"):
        p.write_bytes(b"\x89PNG\r\n\x1a\n")
    with pytest.raises(DatasetError, match=r"no readable frame .*truncated PNG: 6\)\)$"):
        read_dataset(dataset_dir)


def test_read_config_validation(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"pose_tolerance_s must be finite and >= 0, got -1"):
        DatasetReadConfig(pose_tolerance_s=-1)
    with pytest.raises(ValueError, match=r"quat_norm_tol must be in \(0, 0.5\), got 0.7"):
        DatasetReadConfig(quat_norm_tol=0.7)
    with pytest.raises(ValueError, match=r"depth_units_per_m must be finite and > 0, got 0"):
        read_depth_png(tmp_path / "x.png", 0)


def test_error_messages_are_one_line(dataset_dir: Path) -> None:
    write_sensor(dataset_dir, extra=1)
    with pytest.raises(DatasetError) as info:
        DepthDataset.open(dataset_dir)
    assert "\n" not in str(info.value)


# --- real data ---------------------------------------------------------------------------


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
