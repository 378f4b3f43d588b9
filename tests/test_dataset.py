"""outcrop.perception.dataset: reading the dataset directory; bad frames are skipped and counted, a
dataset that cannot be read at all is an error.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
from synthetic_dataset import INTR, N_FRAMES, SENSOR, make_frames, png_of

from outcrop.perception.dataset import (
    DatasetReadConfig,
    DepthDataset,
    DepthImageError,
    SkipReason,
    read_dataset,
    read_depth_png,
)
from outcrop.perception.dataset_format import DatasetError
from outcrop.perception.dataset_writer import DatasetWriter
from outcrop.perception.frame import DepthFrame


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


NESTED_40: list[object] = [1]
for _ in range(39):
    NESTED_40 = [NESTED_40]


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
        # strict JSON and bounded numbers
        ({"fx": float("nan")}, r"sensor.json: NaN( at line 1 column \d+)? is not JSON"),
        (
            {"max_range_m": float("inf")},
            r"sensor.json: Infinity( at line 1 column \d+)? is not JSON",
        ),
        ({"width": 9000}, r"'width' must be in \[1, 8192\] pixels, got 9000"),
        ({"height": 0}, r"'height' must be in \[1, 8192\] pixels, got 0"),
        ({"width": 10**400}, r"'width' must be in \[1, 8192\] pixels, got 1000000000"),
        ({"width": 8192, "height": 4096}, r"a 8192x4096 image has 33554432 pixels, more than the"),
        ({"fx": 10**400}, r"'fx' must be a finite number, got 10000000000000000000000000"),
        ({"cam2body": [[10**400] * 4] * 4}, r"'cam2body' must be a 4x4 matrix of numbers"),
        ({"model": "a\nb"}, r"'model' must be a non-empty string of printable characters"),
        ({"cam2body": NESTED_40}, r"nested 41 deep, more than the 32 levels outcrop reads"),
        ({"model": "x" * 1_100_000}, r"sensor.json is 1.1 MB, more than the 1 MB that outcrop"),
    ],
)
def test_invalid_sensor_json(dataset_dir: Path, changes: dict[str, object], message: str) -> None:
    write_sensor(dataset_dir, **changes)
    with pytest.raises(DatasetError, match=message):
        DepthDataset.open(dataset_dir)


@pytest.mark.parametrize(
    ("replace", "message"),
    [
        (('"fx": 20.0', '"fx": 20.0, "fx": 30.0'), r"duplicate key 'fx' \(which one was meant\?\)"),
        (('"fx": 20.0', '"fx": 1e400'), r"'fx' must be a finite number, got inf|1e400"),
        (('"width": 16', '"width": ' + "1" * 5000), r"invalid JSON.*(integer too long|digits)"),
    ],
)
def test_sensor_json_text(dataset_dir: Path, replace: tuple[str, str], message: str) -> None:
    path = dataset_dir / "sensor.json"
    text = json.dumps(json.loads(path.read_text()))
    assert replace[0] in text
    path.write_text(text.replace(*replace))
    with pytest.raises(DatasetError, match=message) as info:
        DepthDataset.open(dataset_dir)
    assert str(info.value).startswith(f"{path}: ") and "\n" not in str(info.value)


def test_unreadable_datasets(dataset_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="dataset folder does not exist"):
        DepthDataset.open(tmp_path / "nowhere")
    (dataset_dir / "sensor.json").write_text("{not json")
    with pytest.raises(DatasetError, match=r"sensor.json: invalid JSON at line 1 column 2"):
        DepthDataset.open(dataset_dir)
    (dataset_dir / "sensor.json").unlink()
    with pytest.raises(DatasetError, match="sensor.json is missing"):
        DepthDataset.open(dataset_dir)
    (dataset_dir / "sensor.json").mkdir()
    with pytest.raises(DatasetError, match="sensor.json is not a regular file"):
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
