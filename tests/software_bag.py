"""A real RealSense ``.bag`` recorded through librealsense's software device (no camera).

Used by the tests of the Open3D reader (tests/test_realsense.py) and of the live pipeline
(tests/test_live_depth.py).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

# pyrealsense2 >= 2.58 records ROS2 ``.db3`` only ("Output file must have .db3 extension"),
# which Open3D's RSBagReader (librealsense 2.5x inside) cannot play: the ``dev`` extra pins
# pyrealsense2 < 2.58.  The recorder never writes the first frame it is given (seen with
# 2.57.7), so a lead-in frame is injected first.  RSBagReader needs a colour stream as well
# as depth (it aligns depth to colour and reads the intrinsics from colour), with the
# same frame rate.

BAG_W, BAG_H, BAG_FPS, BAG_FRAMES = 64, 48, 10, 5
DEPTH_K = (60.0, 61.0, 31.5, 23.5)  # fx, fy, cx, cy of the depth stream
COLOUR_K = (70.0, 71.0, 32.0, 24.0)  # ... of the colour stream: the ones RSBagReader reports


def bag_depth_mm(k: int) -> int:
    """Frame k of the bag sees a fronto-parallel plane at 2 m + k mm (a camera backing away)."""
    return 2000 + k


def write_software_bag(path: Path, n_frames: int = BAG_FRAMES) -> None:
    """Record ``n_frames`` depth (z16, 1 mm units; frame k at :func:`bag_depth_mm`) +
    colour (rgb8) frames at BAG_FPS through a virtual RealSense (``rs.software_device``)
    into a ROS1 ``.bag``, in real time; skips when it cannot."""
    import time

    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        pytest.skip(f"pyrealsense2 (dev extra) is not importable: {exc}")

    def stream(kind: Any, uid: int, fmt: Any, bpp: int, k: tuple[float, ...]) -> Any:
        intr = rs.intrinsics()
        intr.width, intr.height = BAG_W, BAG_H
        intr.fx, intr.fy, intr.ppx, intr.ppy = k
        intr.model, intr.coeffs = rs.distortion.none, [0.0] * 5
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid, vs.fmt, vs.bpp = kind, 0, uid, fmt, bpp
        vs.width, vs.height, vs.fps, vs.intrinsics = BAG_W, BAG_H, BAG_FPS, intr
        return vs

    dev = rs.software_device()
    dev.register_info(rs.camera_info.name, "outcrop software camera")
    dev.register_info(rs.camera_info.serial_number, "0123456789")
    depth_sensor, colour_sensor = dev.add_sensor("Depth"), dev.add_sensor("Color")
    depth_profile = depth_sensor.add_video_stream(
        stream(rs.stream.depth, 0, rs.format.z16, 2, DEPTH_K)
    )
    colour_profile = colour_sensor.add_video_stream(
        stream(rs.stream.color, 1, rs.format.rgb8, 3, COLOUR_K)
    )
    depth_sensor.add_read_only_option(rs.option.depth_units, 0.001)
    identity = rs.extrinsics()
    identity.rotation, identity.translation = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], [0.0] * 3
    depth_profile.register_extrinsics_to(colour_profile, identity)
    dev.create_matcher(rs.matchers.dlr_c)
    try:
        recorder = rs.recorder(str(path), dev)
    except RuntimeError as exc:
        pytest.skip(f"pyrealsense2 {rs.__version__} cannot record a ROS1 .bag: {exc}")
    depth_sensor.open(depth_profile)
    colour_sensor.open(colour_profile)
    depth_sensor.start(lambda f: None)
    colour_sensor.start(lambda f: None)
    colour = np.full((BAG_H, BAG_W, 3), 128, np.uint8)
    start = time.monotonic()
    for k in range(-1, n_frames):  # k = -1: the lead-in frame, not recorded
        t_s = (k + 1) / BAG_FPS
        time.sleep(max(0.0, start + t_s - time.monotonic()))  # the bag's clock is arrival
        for sensor, profile, pixels, bpp in (
            (depth_sensor, depth_profile, np.full((BAG_H, BAG_W), bag_depth_mm(k), np.uint16), 2),
            (colour_sensor, colour_profile, colour, 3),
        ):
            f = rs.software_video_frame()
            f.pixels, f.bpp, f.stride = pixels, bpp, BAG_W * bpp
            f.timestamp, f.domain = t_s * 1e3, rs.timestamp_domain.hardware_clock
            f.frame_number, f.profile = k + 2, profile.as_video_stream_profile()
            if bpp == 2:
                f.depth_units = 0.001
            sensor.on_video_frame(f)
    for sensor in (depth_sensor, colour_sensor):
        sensor.stop()
        sensor.close()
    del recorder  # closes and finalises the bag
