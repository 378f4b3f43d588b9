"""outcrop.perception.realsense: what can be tested without a camera or a recorded .bag.

A real ``.bag`` is recorded from librealsense's software device (pyrealsense2, ``dev``
extra; the tests using it skip without it) to test RSBagSource end to end.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

o3d = pytest.importorskip("open3d")

from software_bag import (  # noqa: E402
    BAG_FPS,
    BAG_FRAMES,
    BAG_H,
    BAG_W,
    COLOUR_K,
    bag_depth_mm,
    write_software_bag,
)

from outcrop.perception.realsense import (  # noqa: E402
    RealSenseError,
    RSBagSource,
    depth_frame_from_rgbd,
)


def rgbd(depth: np.ndarray) -> Any:
    colour = o3d.t.geometry.Image(np.zeros((*depth.shape[:2], 3), np.uint8))
    return o3d.t.geometry.RGBDImage(colour, o3d.t.geometry.Image(depth))


def metadata(width: int, height: int, scale: float = 1000.0) -> Any:
    m = o3d.t.io.RGBDVideoMetadata()
    m.depth_scale = scale
    m.intrinsics = o3d.camera.PinholeCameraIntrinsic(width, height, 600.0, 601.0, 2.5, 1.5)
    return m


def test_rgbd_image_to_depth_frame() -> None:
    depth = np.zeros((4, 6), np.uint16)
    depth[1, 2], depth[3, 5] = 1500, 4321
    frame = depth_frame_from_rgbd(rgbd(depth), metadata(6, 4), 12.5)
    assert frame.depth_m.dtype == np.float32 and frame.depth_m.shape == (4, 6)
    assert frame.depth_m[1, 2] == np.float32(1.5) and frame.depth_m[3, 5] == np.float32(4.321)
    assert np.count_nonzero(frame.depth_m) == 2
    i = frame.intrinsics
    assert (i.width, i.height, i.fx, i.fy, i.cx, i.cy) == (6, 4, 600.0, 601.0, 2.5, 1.5)
    np.testing.assert_array_equal(frame.cam2world, np.eye(4))
    assert frame.timestamp_s == 12.5 and frame.sensor == "realsense"
    # The pixel (u=2, v=1) at 1.5 m back-projects through the metadata's pinhole model.
    np.testing.assert_allclose(
        frame.points_C()[0], [(2 - 2.5) / 600 * 1.5, (1 - 1.5) / 601 * 1.5, 1.5]
    )


def test_rgbd_with_pose_and_tum_scale() -> None:
    pose = np.eye(4)
    pose[:3, 3] = [1.0, 2.0, 3.0]
    depth = np.full((4, 6, 1), 5000, np.uint16)  # (H, W, 1) as Open3D hands it out
    frame = depth_frame_from_rgbd(rgbd(depth), metadata(6, 4, 5000.0), 0.0, pose, "d435")
    np.testing.assert_array_equal(frame.depth_m, 1.0)
    np.testing.assert_array_equal(frame.origin_W, [1.0, 2.0, 3.0])
    assert frame.sensor == "d435"


def test_rgbd_conversion_errors() -> None:
    with pytest.raises(RealSenseError, match="depth is 6x4 but the intrinsics are 7x4"):
        depth_frame_from_rgbd(rgbd(np.zeros((4, 6), np.uint16)), metadata(7, 4), 0.0)
    with pytest.raises(RealSenseError, match="depth_scale must be > 0 units per metre, got 0.0"):
        depth_frame_from_rgbd(rgbd(np.zeros((4, 6), np.uint16)), metadata(6, 4, 0.0), 0.0)
    with pytest.raises(RealSenseError, match="depth must be uint16"):
        depth_frame_from_rgbd(rgbd(np.zeros((4, 6), np.float32)), metadata(6, 4), 0.0)
    with pytest.raises(RealSenseError, match="RGBD image has no depth"):
        depth_frame_from_rgbd(o3d.t.geometry.RGBDImage(), metadata(6, 4), 0.0)


def test_missing_bag(tmp_path: Path) -> None:
    with pytest.raises(RealSenseError, match=r"nope.bag: no such file$"):
        RSBagSource(tmp_path / "nope.bag")


def test_file_that_is_not_a_bag(tmp_path: Path) -> None:
    bag = tmp_path / "flight.bag"
    bag.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    with pytest.raises(RealSenseError, match=r"not a ROS bag \(no '#ROSBAG V2.0' header\)$"):
        RSBagSource(bag)


def test_bag_header_without_content_cannot_be_played(tmp_path: Path) -> None:
    bag = tmp_path / "flight.bag"
    bag.write_bytes(b"#ROSBAG V2.0\n" + bytes(4096))
    (tmp_path / "groundtruth.txt").write_text("0.0 0 0 0 0 0 0 1\n0.1 1 0 0 0 0 0 1\n")
    source = RSBagSource(bag)
    assert source.poses is not None and len(source.poses) == 2  # found beside the bag
    level = o3d.utility.get_verbosity_level()
    with pytest.raises(RealSenseError, match="Open3D/librealsense cannot play this bag") as info:
        list(source)
    assert "\n" not in str(info.value)
    assert o3d.utility.get_verbosity_level() == level  # warnings silenced only meanwhile


def test_bag_without_groundtruth_uses_identity(tmp_path: Path) -> None:
    bag = tmp_path / "flight.bag"
    bag.write_bytes(b"#ROSBAG V2.0\n")
    assert RSBagSource(bag).poses is None
    with pytest.raises(RealSenseError, match="cannot read groundtruth"):
        RSBagSource(bag, tmp_path / "missing.txt")


# --- A real .bag, recorded from librealsense's software device (tests/software_bag.py) -----


@pytest.fixture(scope="module")
def software_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("rsbag") / "software.bag"
    write_software_bag(bag)
    return bag


@pytest.fixture
def bag_copy(software_bag: Path, tmp_path: Path) -> Path:
    """The recorded bag alone in a fresh folder (room for a groundtruth.txt beside it)."""
    bag = tmp_path / "flight.bag"
    bag.write_bytes(software_bag.read_bytes())
    return bag


def test_software_bag_frames(software_bag: Path) -> None:
    source = RSBagSource(software_bag)
    assert source.poses is None  # no groundtruth.txt beside it
    frames = list(source)
    # Open3D's playback runs on its own thread, in real time: now and then (a few % of runs on
    # a busy machine) one frame is lost in a race, at the start or mid-sequence. Each frame
    # says which it is (its plane's depth): they come in order, none twice, at most one lost.
    index = [
        round(float(f.depth_m[BAG_H // 2, BAG_W // 2]) * 1000) - bag_depth_mm(0) for f in frames
    ]
    assert index == sorted(set(index)) and set(index) <= set(range(BAG_FRAMES))
    assert len(frames) >= BAG_FRAMES - 1, index
    assert source.n_skipped_no_pose == 0
    fx, fy, cx, cy = COLOUR_K  # depth is aligned to colour: the colour intrinsics
    for k, frame in zip(index, frames, strict=True):
        i = frame.intrinsics
        assert (i.width, i.height, i.fx, i.fy, i.cx, i.cy) == (BAG_W, BAG_H, fx, fy, cx, cy)
        assert frame.sensor == "outcrop software camera"
        assert frame.depth_m.dtype == np.float32 and frame.depth_m.shape == (BAG_H, BAG_W)
        np.testing.assert_array_equal(frame.cam2world, np.eye(4))
        # Reprojecting a fronto-parallel plane keeps z; the colour camera's wider footprint
        # (larger fx) leaves only an empty (0) border.
        valid = frame.depth_m[frame.depth_m > 0]
        assert valid.size > 0.8 * BAG_W * BAG_H and frame.depth_m[BAG_H // 2, BAG_W // 2] > 0
        np.testing.assert_allclose(valid, bag_depth_mm(k) / 1000, rtol=1e-6)
    stamps = [f.timestamp_s for f in frames]
    # Open3D's playback position when the frame was read: non-decreasing, within the bag's
    # duration (BAG_FRAMES frames at BAG_FPS), but not the frame's own time (it can run ahead).
    assert stamps == sorted(stamps) and 0 <= stamps[0] and stamps[-1] > 0
    assert stamps[-1] <= (BAG_FRAMES + 2) / BAG_FPS


def test_software_bag_poses_from_groundtruth_beside_it(bag_copy: Path) -> None:
    # Pose at t [s] is a translation x = t: a frame's pose says which time it was matched at.
    lines = [f"{t / 1000:.3f} {t / 1000:.3f} 0 0 0 0 0 1" for t in range(0, 1001)]
    (bag_copy.parent / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    source = RSBagSource(bag_copy, pose_tolerance_s=0.001)
    assert source.poses is not None and len(source.poses) == 1001
    frames = list(source)
    assert len(frames) in (BAG_FRAMES - 1, BAG_FRAMES)  # one can be lost: see above
    assert source.n_skipped_no_pose == 0
    for frame in frames:
        assert abs(frame.cam2world[0, 3] - frame.timestamp_s) <= 0.0005
        np.testing.assert_array_equal(frame.cam2world[:3, :3], np.eye(3))
        np.testing.assert_array_equal(frame.origin_W[1:], [0.0, 0.0])


def test_software_bag_frames_without_pose_are_skipped(bag_copy: Path) -> None:
    gt = bag_copy.parent / "late.txt"
    gt.write_text("10.0 0 0 0 0 0 0 1\n")  # long after the bag ends
    source = RSBagSource(bag_copy, gt)
    assert list(source) == [] and source.n_skipped_no_pose in (BAG_FRAMES - 1, BAG_FRAMES)
