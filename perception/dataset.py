"""Read and write the dataset directory of ARCHITECTURE.md (TUM RGB-D compatible).

::

    sequence/
      sensor.json      model, width, height, fx, fy, cx, cy, depth_units_per_m,
                       min_range_m, max_range_m, depth_is_radial, cam2body (optional 4×4)
      depth.txt        "timestamp depth/<file>.png" per line, "#" comments (TUM)
      depth/*.png      uint16 depth, 0 = no reading
      groundtruth.txt  "timestamp tx ty tz qx qy qz qw" per line: camera (optical frame)
                       pose in the world, quaternion in TUM order (x, y, z, w)
      INCOMPLETE       present while a recording is being written (DatasetWriter)

Reading is forgiving about single frames and strict about the dataset: a frame that cannot
be used is skipped and counted by :class:`SkipReason` in the :class:`DatasetSummary`, and
the replay goes on; a dataset that cannot be read at all (missing folder, missing or
invalid sensor.json, missing depth.txt or groundtruth.txt, no readable frame) raises
:class:`DatasetError` with a one-line reason.

Decisions (see :class:`DatasetReadConfig` for the numbers):

- Poses: each depth frame takes the groundtruth line nearest in time, if it is within
  ``pose_tolerance_s`` (0.02 s, the default ``max_difference`` of TUM's ``associate.py``);
  otherwise the frame is skipped as NO_POSE — this also covers a groundtruth file shorter
  than the depth list.  No interpolation.  Malformed groundtruth lines are ignored and
  counted; a frame whose nearest pose line has a bad quaternion or a non-finite value is
  skipped with that reason (a neighbouring good pose is *not* used instead).
- Quaternions within ``quat_norm_tol`` (0.01) of unit length are normalised (files printed
  with 4–7 decimals are off by ~1e-4); further off is NON_UNIT_QUATERNION.
- Timestamps of depth.txt must increase strictly; a frame not after the latest earlier
  timestamp is skipped as UNORDERED_TIMESTAMP.  Groundtruth lines may be in any order.
- Depth is converted to metres (``value / depth_units_per_m``; 0 and 65535 = no reading,
  see :func:`read_depth_png`) and, when
  ``depth_is_radial``, from distance along the ray to z.  Range limits are *not* applied
  here: the frame holds what the sensor reported (see ``outcrop.perception.filters``).
- A uint16 PNG cannot hold NaN or negative depth; any image that is not single-channel
  16-bit (an 8-bit PNG, a 16-bit RGB PNG) is WRONG_PIXEL_FORMAT.

The writer (flights record with it, tests build datasets with it) is
:class:`outcrop.perception.dataset_writer.DatasetWriter`; what both share (sensor.json, the
INCOMPLETE marker, :class:`DatasetError`) is in :mod:`outcrop.perception.dataset_format`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import cv2
import numpy as np
from numpy.typing import NDArray

from outcrop.perception.dataset_format import (
    INCOMPLETE_MARKER,
    DatasetError,
    DatasetSensor,
    read_sensor_json,
)
from outcrop.perception.frame import DepthFrame, radial_to_depth
from outcrop.perception.poses import PoseTable, read_groundtruth

__all__ = [
    "DatasetReadConfig",
    "DatasetSummary",
    "DepthDataset",
    "DepthImageError",
    "SkipReason",
    "SkippedFrame",
    "read_dataset",
    "read_depth_png",
]

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_UINT16_NO_READING = 65535  # saturated / invalid marker (7-Scenes, some Kinect tools)


class SkipReason(enum.Enum):
    """Why one depth frame was skipped; the value is a short human-readable phrase."""

    MALFORMED_LINE = "malformed depth.txt line"
    UNORDERED_TIMESTAMP = "timestamp not after an earlier frame's"
    NO_POSE = "no pose within tolerance"
    NON_UNIT_QUATERNION = "non-unit quaternion"
    NON_FINITE_POSE = "non-finite pose"
    MISSING_FILE = "depth file missing"
    UNREADABLE_PNG = "unreadable or truncated PNG"
    WRONG_PIXEL_FORMAT = "not a single-channel 16-bit image"
    WRONG_SIZE = "image size differs from sensor.json"


class DepthImageError(ValueError):
    """One depth image cannot be used; ``reason`` says why (a :class:`SkipReason`)."""

    def __init__(self, reason: SkipReason, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class DatasetReadConfig:
    """How a dataset is read.

    Attributes
    ----------
    pose_tolerance_s : float
        Largest time difference between a depth frame and its pose [s] (default 0.02,
        TUM ``associate.py``); 0 = exact timestamps only.
    quat_norm_tol : float
        Quaternions with ``| |q| - 1 | <= quat_norm_tol`` are normalised, others rejected.
    """

    pose_tolerance_s: float = 0.02
    quat_norm_tol: float = 0.01

    def __post_init__(self) -> None:
        if not (math.isfinite(self.pose_tolerance_s) and self.pose_tolerance_s >= 0):
            raise ValueError(
                f"pose_tolerance_s must be finite and >= 0, got {self.pose_tolerance_s!r}"
            )
        if not 0 < self.quat_norm_tol < 0.5:
            raise ValueError(f"quat_norm_tol must be in (0, 0.5), got {self.quat_norm_tol!r}")


@dataclass(frozen=True)
class SkippedFrame:
    """One skipped depth.txt entry: its line number (1-based), timestamp and file if known."""

    line: int
    timestamp_s: float | None
    path: str | None
    reason: SkipReason
    detail: str


@dataclass(frozen=True)
class DatasetSummary:
    """What a replay read and skipped.

    Attributes
    ----------
    root : Path
    n_listed : int
        Frame lines in depth.txt (comments and blank lines excluded).
    n_read : int
        Frames yielded.
    skipped : Mapping[SkipReason, int]
        Skipped frames by reason (only reasons that occurred).
    skipped_frames : tuple of SkippedFrame
    n_bad_pose_lines : int
        Malformed groundtruth.txt lines (ignored).
    incomplete : bool
        The INCOMPLETE marker is present: the recording was not closed cleanly.
    """

    root: Path
    n_listed: int
    n_read: int
    skipped: Mapping[SkipReason, int]
    skipped_frames: tuple[SkippedFrame, ...]
    n_bad_pose_lines: int
    incomplete: bool

    @property
    def n_skipped(self) -> int:
        return len(self.skipped_frames)

    def describe(self) -> str:
        """One line, e.g. ``"48 of 50 frames read; skipped 2 (no pose within tolerance: 2)"``."""
        text = f"{self.n_read} of {self.n_listed} frames read"
        if self.skipped:
            parts = ", ".join(f"{r.value}: {n}" for r, n in self.skipped.items())
            text += f"; skipped {self.n_skipped} ({parts})"
        if self.n_bad_pose_lines:
            text += f"; {self.n_bad_pose_lines} malformed groundtruth lines ignored"
        if self.incomplete:
            text += f"; recording INCOMPLETE ({INCOMPLETE_MARKER} marker present)"
        return text


def read_depth_png(
    path: str | Path, depth_units_per_m: float, expected_shape: tuple[int, int] | None = None
) -> NDArray[np.float32]:
    """Read one uint16 depth PNG and convert it to metres.

    Parameters
    ----------
    path : PNG file, single channel, 16 bit, 0 = no reading
    depth_units_per_m : PNG value of one metre (TUM 5000, outcrop 1000)
    expected_shape : (height, width) the image must have, or None

    Returns
    -------
    (H, W) float32, metres (0 = no reading); distance as stored (z or along the ray).
    The value 65535 is also "no reading": Microsoft 7-Scenes and other Kinect tools mark
    invalid pixels with it (the real kitchen sequence holds 38 such pixels).

    Raises
    ------
    DepthImageError
        With ``reason`` MISSING_FILE, UNREADABLE_PNG (not a PNG, truncated, corrupt),
        WRONG_PIXEL_FORMAT or WRONG_SIZE.
    """
    if not (math.isfinite(depth_units_per_m) and depth_units_per_m > 0):
        raise ValueError(f"depth_units_per_m must be finite and > 0, got {depth_units_per_m!r}")
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise DepthImageError(SkipReason.MISSING_FILE, f"{path}: {exc.strerror}") from None
    if not data.startswith(_PNG_SIGNATURE):
        raise DepthImageError(SkipReason.UNREADABLE_PNG, f"{path}: not a PNG file")
    if b"IEND" not in data[-64:]:
        raise DepthImageError(SkipReason.UNREADABLE_PNG, f"{path}: truncated (no IEND chunk)")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DepthImageError(SkipReason.UNREADABLE_PNG, f"{path}: corrupt PNG data")
    if image.dtype != np.uint16 or image.ndim != 2:
        raise DepthImageError(
            SkipReason.WRONG_PIXEL_FORMAT,
            f"{path}: got {image.dtype} with shape {image.shape}, need uint16 (H, W)",
        )
    if expected_shape is not None and image.shape != tuple(expected_shape):
        raise DepthImageError(
            SkipReason.WRONG_SIZE,
            f"{path}: got {image.shape[1]}x{image.shape[0]}, "
            f"sensor.json says {expected_shape[1]}x{expected_shape[0]}",
        )
    depth = image.astype(np.float32) / np.float32(depth_units_per_m)
    depth[image == _UINT16_NO_READING] = 0.0
    return depth


@dataclass(frozen=True)
class _Entry:
    line: int
    timestamp_s: float
    path: str
    cam2world: NDArray[np.float64]


@dataclass(eq=False)
class DepthDataset:
    """A dataset directory, opened: sensor.json, depth.txt and groundtruth.txt parsed.

    Iterating yields :class:`DepthFrame` s (depth in metres along z, camera pose in the
    world) in depth.txt order; PNGs are read lazily.  :attr:`summary` is complete once an
    iteration has finished; each new iteration starts counting PNG problems afresh.
    Iterating raises :class:`DatasetError` at the end when not a single frame was read.

    Use :meth:`open` (or :func:`read_dataset`) rather than the constructor.
    """

    root: Path
    sensor: DatasetSensor
    config: DatasetReadConfig
    incomplete: bool
    _entries: list[_Entry] = field(repr=False)
    _text_skips: list[SkippedFrame] = field(repr=False)
    _n_listed: int = 0
    _n_bad_pose_lines: int = 0
    _image_skips: list[SkippedFrame] = field(default_factory=list, repr=False)
    _n_read: int = 0

    @classmethod
    def open(cls, root: str | Path, config: DatasetReadConfig | None = None) -> DepthDataset:
        """Parse the text files of the dataset at ``root``; DatasetError if unreadable."""
        config = config or DatasetReadConfig()
        root = Path(root)
        if not root.is_dir():
            raise DatasetError(f"{root}: dataset folder does not exist")
        sensor = read_sensor_json(root / "sensor.json")
        try:
            depth_lines = (root / "depth.txt").read_text().splitlines()
        except FileNotFoundError:
            raise DatasetError(f"{root}: depth.txt is missing") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise DatasetError(f"{root}: depth.txt is not readable text ({exc})") from None
        try:
            poses = read_groundtruth(root / "groundtruth.txt", config.quat_norm_tol)
        except FileNotFoundError:
            raise DatasetError(f"{root}: groundtruth.txt is missing") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise DatasetError(f"{root}: groundtruth.txt is not readable text ({exc})") from None
        entries, skips, n_listed = _parse_depth_list(depth_lines, poses, config)
        if n_listed == 0:
            raise DatasetError(f"{root}: depth.txt lists no frames")
        return cls(
            root,
            sensor,
            config,
            (root / INCOMPLETE_MARKER).exists(),
            entries,
            skips,
            n_listed,
            poses.n_malformed,
        )

    def __iter__(self) -> Iterator[DepthFrame]:
        self._image_skips, self._n_read = [], 0
        intr = self.sensor.model.intrinsics
        shape = (intr.height, intr.width)
        for e in self._entries:
            try:
                depth = read_depth_png(self.root / e.path, self.sensor.depth_units_per_m, shape)
            except DepthImageError as exc:
                self._image_skips.append(
                    SkippedFrame(e.line, e.timestamp_s, e.path, exc.reason, exc.detail)
                )
                continue
            if self.sensor.model.depth_is_radial:
                depth = radial_to_depth(depth, intr)
            self._n_read += 1
            yield DepthFrame(depth, intr, e.cam2world, e.timestamp_s, self.sensor.model.name)
        if self._n_read == 0:
            raise DatasetError(f"{self.root}: no readable frame ({self.summary.describe()})")

    def __len__(self) -> int:
        """Frames that passed the text checks (an upper bound on the frames yielded)."""
        return len(self._entries)

    @property
    def summary(self) -> DatasetSummary:
        skips = sorted(self._text_skips + self._image_skips, key=lambda s: s.line)
        counts: dict[SkipReason, int] = {}
        for s in skips:
            counts[s.reason] = counts.get(s.reason, 0) + 1
        return DatasetSummary(
            self.root,
            self._n_listed,
            self._n_read,
            MappingProxyType(counts),
            tuple(skips),
            self._n_bad_pose_lines,
            self.incomplete,
        )


def _parse_depth_list(
    lines: list[str], poses: PoseTable, config: DatasetReadConfig
) -> tuple[list[_Entry], list[SkippedFrame], int]:
    entries: list[_Entry] = []
    skips: list[SkippedFrame] = []
    n_listed, latest = 0, -math.inf
    for number, text in enumerate(lines, start=1):
        text = text.strip()
        if not text or text.startswith("#"):
            continue
        n_listed += 1
        fields = text.split()
        try:
            t = float(fields[0]) if len(fields) == 2 else math.nan
        except ValueError:
            t = math.nan
        if not math.isfinite(t):
            skips.append(
                SkippedFrame(
                    number, None, None, SkipReason.MALFORMED_LINE, f"line {number}: {text[:60]!r}"
                )
            )
            continue
        path = fields[1]
        if t <= latest:
            skips.append(
                SkippedFrame(
                    number,
                    t,
                    path,
                    SkipReason.UNORDERED_TIMESTAMP,
                    f"{t:.6f} s after {latest:.6f} s",
                )
            )
            continue
        latest = t
        match = poses.lookup(t, config.pose_tolerance_s)
        if match.cam2world is None:
            reason = SkipReason[match.problem.name] if match.problem else SkipReason.NO_POSE
            skips.append(SkippedFrame(number, t, path, reason, match.detail))
            continue
        entries.append(_Entry(number, t, path, match.cam2world))
    return entries, skips, n_listed


def read_dataset(
    root: str | Path, config: DatasetReadConfig | None = None
) -> tuple[list[DepthFrame], DatasetSummary]:
    """Read every usable frame of a dataset; DatasetError if it cannot be read at all."""
    dataset = DepthDataset.open(root, config)
    frames = list(dataset)
    return frames, dataset.summary
