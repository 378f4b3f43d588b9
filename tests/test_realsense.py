"""perception.realsense: what can be tested without a camera or a recorded .bag.

Untested here (no hardware, no .bag file, none can be written without a camera): reading
frames out of a real bag (RSBagSource iteration past ``open``), pose association on bag
timestamps, and everything of RealSenseCamera after device discovery.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

o3d = pytest.importorskip("open3d")

from perception.realsense import (  # noqa: E402
    RealSenseCamera,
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


def test_no_camera_is_a_one_line_error() -> None:
    if o3d.t.io.RealSenseSensor.enumerate_devices():
        pytest.skip("a RealSense camera is connected")
    with pytest.raises(RealSenseError, match=r"^no RealSense camera connected$"):
        RealSenseCamera()
