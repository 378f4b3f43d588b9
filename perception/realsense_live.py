"""A live Intel RealSense camera, or a ``.bag`` played as if live, through ``pyrealsense2``.

The only module that imports ``pyrealsense2`` (``pip install outcrop[realsense]``; on a
Jetson build it from source, see the README), the library a Jetson user has: Open3D's
aarch64 wheels have no RealSense support, so Open3D stays for reading recordings
(:mod:`outcrop.perception.realsense`).  A bag goes through the same pipeline as the camera,
played at its recorded rate (``set_real_time``), so that what flies with a bag is what
flies with the camera.

Depth is librealsense's own depth stream (not aligned to colour: no colour is needed),
post-processed by librealsense where its filters do what outcrop's would: decimation
(factor 2 by default: 424 × 240 from the D435's 848 × 480, the resolution outcrop maps
with), a range threshold (the sensor model's 0.2–10 m), and the edge-preserving spatial
and temporal filters (off by default: outcrop's own filters run on the map side).  The
intrinsics come from each processed frame's profile.

Times.  Each frame's ``timestamp_s`` is the host's monotonic time at which it was taken:
for a camera in librealsense's global time domain (host-synchronised) the frame's own
timestamp mapped from the wall clock to the monotonic one; otherwise (hardware or system
clock domains, and every bag, whose timestamps are the recording's) the time it arrived
minus :data:`ARRIVAL_LATENCY_S`.  Poses are the caller's: frames come with the identity
``cam2world``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from outcrop.perception.frame import DepthFrame, Intrinsics

__all__ = [
    "ARRIVAL_LATENCY_S",
    "RealSenseLiveError",
    "RealSenseStream",
    "RealSenseStreamConfig",
    "realsense_available",
]

ARRIVAL_LATENCY_S = 0.03
"""Exposure to arrival of a D435 depth frame over USB 3 [s] (about half a frame at 15 fps
plus transfer); used when the frame carries no host-synchronised time."""


class RealSenseLiveError(RuntimeError):
    """The camera or bag cannot be streamed; the message is one line."""


def realsense_available() -> str | None:
    """None when pyrealsense2 can be imported, else the one-line reason it cannot."""
    try:
        import pyrealsense2  # noqa: F401
    except ImportError as exc:
        return f"pyrealsense2 is not installed ({exc}): pip install 'outcrop[realsense]'"
    return None


@dataclass(frozen=True)
class RealSenseStreamConfig:
    """What to stream and how to post-process it.

    Attributes
    ----------
    width, height, fps : the depth stream asked of a camera (a bag plays what it holds)
    decimation : librealsense's decimation factor (1 = off)
    min_m, max_m : threshold filter [m]: depth outside is no reading
    spatial, temporal : librealsense's spatial and temporal filters
    """

    width: int = 848
    height: int = 480
    fps: int = 15
    decimation: int = 2
    min_m: float = 0.2
    max_m: float = 10.0
    spatial: bool = False
    temporal: bool = False


class RealSenseStream:
    """Depth frames of a camera (``serial``, or the first one when None) or of ``bag``.

    :meth:`frames` starts the pipeline and yields frames until :meth:`close` (or the end
    of the bag); RealSenseLiveError (one line) when the camera is gone, the bag cannot be
    played or no frame came within ``timeout_s``.
    """

    def __init__(
        self,
        serial: str | None = None,
        bag: str | Path | None = None,
        config: RealSenseStreamConfig | None = None,
        timeout_s: float = 1.0,
    ) -> None:
        why = realsense_available()
        if why is not None:
            raise RealSenseLiveError(why)
        if bag is not None and not Path(bag).is_file():
            raise RealSenseLiveError(f"{bag}: no such file")
        self.serial, self.bag = serial, None if bag is None else Path(bag)
        self.config = config or RealSenseStreamConfig()
        self.timeout_s = timeout_s
        self.name = "realsense"
        self._pipeline: Any = None

    def frames(self) -> Iterator[DepthFrame]:
        import pyrealsense2 as rs

        self._start(rs)
        filters = self._filters(rs)
        scale = self._depth_scale()
        last_number = -1
        while self._pipeline is not None:
            try:
                ok, frames = self._pipeline.try_wait_for_frames(int(self.timeout_s * 1000))
            except RuntimeError as exc:
                raise RealSenseLiveError(f"{self._what()}: {_one_line(exc)}") from None
            arrived = time.monotonic()
            if not ok:
                if self.bag is not None and self._playback_stopped(rs):
                    return  # the end of the recording
                raise RealSenseLiveError(f"{self._what()}: no frame within {self.timeout_s:g} s")
            depth = frames.get_depth_frame()
            if not depth or depth.get_frame_number() == last_number:
                continue
            last_number = depth.get_frame_number()
            yield self._depth_frame(rs, depth, filters, scale, arrived)

    def close(self) -> None:
        if self._pipeline is not None:
            pipeline, self._pipeline = self._pipeline, None
            try:
                pipeline.stop()
            except RuntimeError:
                pass  # never started, or the camera is gone already

    def _what(self) -> str:
        if self.bag is not None:
            return str(self.bag)
        return f"RealSense {self.serial}" if self.serial else "RealSense camera"

    def _start(self, rs: Any) -> None:
        cfg, c = rs.config(), self.config
        if self.bag is not None:
            cfg.enable_device_from_file(str(self.bag), repeat_playback=False)
            cfg.enable_stream(rs.stream.depth)
        else:
            if self.serial:
                cfg.enable_device(self.serial)
            cfg.enable_stream(rs.stream.depth, c.width, c.height, rs.format.z16, c.fps)
        pipeline = rs.pipeline()
        try:
            profile = pipeline.start(cfg)
        except RuntimeError as exc:
            raise RealSenseLiveError(f"{self._what()}: {_one_line(exc)}") from None
        self._pipeline, self._profile = pipeline, profile
        device = profile.get_device()
        if self.bag is not None:
            device.as_playback().set_real_time(True)
        if device.supports(rs.camera_info.name):
            self.name = str(device.get_info(rs.camera_info.name))

    def _depth_scale(self) -> float:
        sensor = self._profile.get_device().first_depth_sensor()
        return float(sensor.get_depth_scale())

    def _playback_stopped(self, rs: Any) -> bool:
        playback = self._profile.get_device().as_playback()
        return bool(playback.current_status() == rs.playback_status.stopped)

    def _filters(self, rs: Any) -> list[Any]:
        c, out = self.config, []
        if c.decimation > 1:
            decimation = rs.decimation_filter()
            decimation.set_option(rs.option.filter_magnitude, c.decimation)
            out.append(decimation)
        threshold = rs.threshold_filter()
        threshold.set_option(rs.option.min_distance, c.min_m)
        threshold.set_option(rs.option.max_distance, c.max_m)
        out.append(threshold)
        if c.spatial:
            out.append(rs.spatial_filter())
        if c.temporal:
            out.append(rs.temporal_filter())
        return out

    def _depth_frame(
        self, rs: Any, depth: Any, filters: list[Any], scale: float, arrived_s: float
    ) -> DepthFrame:
        taken_s = arrived_s - ARRIVAL_LATENCY_S
        domain = depth.get_frame_timestamp_domain()
        if self.bag is None and domain == rs.timestamp_domain.global_time:
            # global time is the host's wall clock [ms]: onto the monotonic clock
            taken_s = depth.get_timestamp() / 1e3 - (time.time() - time.monotonic())
        for f in filters:
            depth = f.process(depth)
        depth = depth.as_depth_frame()
        i = depth.profile.as_video_stream_profile().get_intrinsics()
        intrinsics = Intrinsics(int(i.width), int(i.height), i.fx, i.fy, i.ppx, i.ppy)
        z = np.asanyarray(depth.get_data()).astype(np.float32) * np.float32(scale)
        return DepthFrame(z, intrinsics, np.eye(4), taken_s, self.name)


def _one_line(exc: BaseException) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return lines[-1] if lines else type(exc).__name__
