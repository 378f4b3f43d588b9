"""Intel RealSense ``.bag`` recordings through Open3D (a live camera, and a bag played as
if live in a flight, go through pyrealsense2: :mod:`outcrop.perception.realsense_live`).

The only module that uses Open3D's RealSense API (``open3d.t.io.RSBagReader``).  It gives
colour + depth pairs with the depth *aligned
to the colour camera* (Open3D always aligns), so the intrinsics are the colour stream's
(``metadata.intrinsics``) and depth is z in ``1 / metadata.depth_scale`` metres, 0 = no
reading.  Frames come out as :class:`~outcrop.perception.frame.DepthFrame` s.

Poses.  A bag carries no pose.  :class:`RSBagSource` reads a TUM ``groundtruth.txt``
beside the bag (same folder, or the path given) and gives each frame the pose nearest in
time within ``pose_tolerance_s`` (frames without one are skipped and counted).  The frame
timestamp is Open3D's playback position: microseconds since the *start of the bag*, so
the groundtruth timestamps must be seconds since the start of the recording too.  Without
a groundtruth file every frame gets the identity pose (camera frame = world frame) — fine
for looking at single frames, wrong for mapping a moving camera.

Failures (no file, not a bag, a bag Open3D cannot play) raise
:class:`RealSenseError` with a one-line message; Open3D's own warnings are silenced.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import open3d as o3d
from numpy.typing import ArrayLike, NDArray

from outcrop.perception.frame import DepthFrame, Intrinsics
from outcrop.perception.poses import PoseTable, read_groundtruth

__all__ = ["RSBagSource", "RealSenseError", "depth_frame_from_rgbd"]

_ROSBAG_MAGIC = b"#ROSBAG V2.0"


class RealSenseError(RuntimeError):
    """A RealSense recording or camera cannot be used; the message is one line."""


def _quiet() -> o3d.utility.VerbosityContextManager:
    """Silence Open3D's warnings: our exceptions say what went wrong."""
    return o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error)


def _one_line(exc: BaseException) -> str:
    """Open3D errors carry ANSI colours and a C++ signature: keep the last meaningful line."""
    text = str(exc).replace("\x1b[1;31m", "").replace("\x1b[0;m", "").strip()
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1] if lines else type(exc).__name__


def depth_frame_from_rgbd(
    rgbd: o3d.t.geometry.RGBDImage,
    metadata: o3d.t.io.RGBDVideoMetadata,
    timestamp_s: float,
    cam2world: ArrayLike | None = None,
    sensor: str = "realsense",
) -> DepthFrame:
    """Convert one Open3D RGBD image and its stream metadata into a DepthFrame.

    Parameters
    ----------
    rgbd : open3d.t.geometry.RGBDImage
        Its depth: (H, W) or (H, W, 1) uint16, z in ``1 / metadata.depth_scale`` m, 0 = none.
    metadata : open3d.t.io.RGBDVideoMetadata
        ``intrinsics`` (a PinholeCameraIntrinsic of size W × H) and ``depth_scale``
        [units per metre].
    timestamp_s : float
    cam2world : (4, 4) float64 or None
        Camera (optical frame) pose in the world; identity when None.
    sensor : str
        Name stored in the frame (default ``"realsense"``; the device name is in
        ``metadata.device_name``).

    Raises
    ------
    RealSenseError
        Empty image, depth not uint16, no depth scale, or a size that is not the
        intrinsics'.
    """
    if rgbd.depth.is_empty():
        raise RealSenseError("RGBD image has no depth")
    depth = np.asarray(rgbd.depth.as_tensor().numpy())
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    if depth.dtype != np.uint16 or depth.ndim != 2:
        raise RealSenseError(f"depth must be uint16 (H, W), got {depth.dtype} {depth.shape}")
    scale = float(metadata.depth_scale)
    if not (math.isfinite(scale) and scale > 0):
        raise RealSenseError(f"metadata.depth_scale must be > 0 units per metre, got {scale}")
    pinhole = metadata.intrinsics
    k = np.asarray(pinhole.intrinsic_matrix, dtype=np.float64)
    if (pinhole.height, pinhole.width) != depth.shape:
        raise RealSenseError(
            f"depth is {depth.shape[1]}x{depth.shape[0]} but the intrinsics are "
            f"{pinhole.width}x{pinhole.height}"
        )
    try:
        intr = Intrinsics(
            int(pinhole.width),
            int(pinhole.height),
            float(k[0, 0]),
            float(k[1, 1]),
            float(k[0, 2]),
            float(k[1, 2]),
        )
    except ValueError as exc:
        raise RealSenseError(f"bad intrinsics in metadata: {exc}") from None
    pose = np.eye(4) if cam2world is None else np.asarray(cam2world, dtype=np.float64)
    depth_m = depth.astype(np.float32) / np.float32(scale)
    return DepthFrame(depth_m, intr, pose, float(timestamp_s), sensor)


class RSBagSource:
    """Depth frames of a RealSense ``.bag`` recording, with poses (module docstring).

    Parameters
    ----------
    bag_path : the recording
    groundtruth : TUM trajectory, seconds since the start of the bag; default
        ``groundtruth.txt`` beside the bag when it exists, else identity poses.
    pose_tolerance_s : largest time difference between a frame and its pose [s]
    quat_norm_tol : see :func:`outcrop.perception.poses.read_groundtruth`

    Iterating opens the bag, yields its frames and closes it.  ``n_skipped_no_pose``
    counts the frames of the last iteration dropped for want of a pose, and
    ``n_skipped_time`` those whose timestamp went backwards: Open3D reports the playback
    position when its reader thread took the frame, which jitters by about a frame period
    and can jump back to 0 at the end of the bag, so such a frame would get a wrong pose.
    """

    def __init__(
        self,
        bag_path: str | Path,
        groundtruth: str | Path | None = None,
        *,
        pose_tolerance_s: float = 0.02,
        quat_norm_tol: float = 0.01,
    ) -> None:
        self.bag_path = Path(bag_path)
        if not self.bag_path.is_file():
            raise RealSenseError(f"{self.bag_path}: no such file")
        with open(self.bag_path, "rb") as f:
            if f.read(len(_ROSBAG_MAGIC)) != _ROSBAG_MAGIC:
                raise RealSenseError(f"{self.bag_path}: not a ROS bag (no '#ROSBAG V2.0' header)")
        if not (math.isfinite(pose_tolerance_s) and pose_tolerance_s >= 0):
            raise ValueError(f"pose_tolerance_s must be finite and >= 0, got {pose_tolerance_s!r}")
        self.pose_tolerance_s = pose_tolerance_s
        gt = Path(groundtruth) if groundtruth else self.bag_path.with_name("groundtruth.txt")
        self.poses: PoseTable | None = None
        if groundtruth is not None or gt.is_file():
            try:
                self.poses = read_groundtruth(gt, quat_norm_tol)
            except OSError as exc:
                raise RealSenseError(f"{gt}: cannot read groundtruth ({exc.strerror})") from None
        self.n_skipped_no_pose = 0
        self.n_skipped_time = 0

    def __iter__(self) -> Iterator[DepthFrame]:
        self.n_skipped_no_pose = 0
        self.n_skipped_time = 0
        last_t_s = -math.inf
        reader = o3d.t.io.RSBagReader()
        with _quiet():
            try:
                opened = reader.open(str(self.bag_path))
            except RuntimeError as exc:
                raise RealSenseError(f"{self.bag_path}: {_one_line(exc)}") from None
        if not opened:
            raise RealSenseError(f"{self.bag_path}: Open3D/librealsense cannot play this bag")
        try:
            metadata = reader.metadata
            name = str(metadata.device_name) or "realsense"
            while not reader.is_eof():
                with _quiet():
                    rgbd = reader.next_frame()
                if rgbd.depth.is_empty():  # returned once at the end of the stream
                    break
                t_s = reader.get_timestamp() * 1e-6
                if t_s < last_t_s:
                    self.n_skipped_time += 1
                    continue
                last_t_s = t_s
                pose: NDArray[np.float64] | None = None
                if self.poses is not None:
                    match = self.poses.lookup(t_s, self.pose_tolerance_s)
                    if match.cam2world is None:
                        self.n_skipped_no_pose += 1
                        continue
                    pose = match.cam2world
                yield depth_frame_from_rgbd(rgbd, metadata, t_s, pose, name)
        except RuntimeError as exc:
            raise RealSenseError(f"{self.bag_path}: {_one_line(exc)}") from None
        finally:
            reader.close()
