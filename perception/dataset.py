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
- Files stay inside the dataset folder: a depth.txt entry that resolves (symlinks followed)
  outside the resolved folder — ``../x.png``, ``/etc/passwd``, a symlink pointing out — is
  skipped as OUTSIDE_DATASET, its detail naming the depth.txt line and the file.
- What a file makes the reader allocate is bounded: depth.txt and groundtruth.txt at most
  :data:`MAX_LIST_BYTES` and :data:`MAX_FRAMES` frame lines, the image size by sensor.json's
  limits (see :func:`~outcrop.perception.dataset_format.parse_sensor_json`), a PNG's size in
  bytes and the size in its header before it is decoded (see :func:`read_depth_png`).  Only
  regular files are read (a FIFO or device in the folder is not waited on).

The writer (flights record with it, tests build datasets with it) is
:class:`outcrop.perception.dataset_writer.DatasetWriter`; what both share (sensor.json, the
INCOMPLETE marker, :class:`DatasetError`) is in :mod:`outcrop.perception.dataset_format`.
"""

from __future__ import annotations

import errno
import math
import stat
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from outcrop.perception.dataset_format import (
    INCOMPLETE_MARKER,
    DatasetError,
    DatasetSensor,
    read_sensor_json,
)
from outcrop.perception.depth_png import (
    DepthImageError,
    SkipReason,
    read_depth_png,
    read_regular_file,
)
from outcrop.perception.frame import DepthFrame, radial_to_depth
from outcrop.perception.poses import PoseTable, read_groundtruth

__all__ = [
    "MAX_FRAMES",
    "MAX_LIST_BYTES",
    "DatasetReadConfig",
    "DatasetSummary",
    "DepthDataset",
    "DepthImageError",
    "SkipReason",
    "SkippedFrame",
    "read_dataset",
    "read_depth_png",
]

MAX_LIST_BYTES = 32_000_000
"""Largest depth.txt and groundtruth.txt read [bytes] (a 1-hour recording at 30 Hz: ~4 MB)."""
MAX_FRAMES = 1_000_000
"""Most frame lines in depth.txt (9 hours at 30 Hz)."""
_MAX_PATH_CHARS = 4096  # PATH_MAX of Linux; a longer depth.txt path is a malformed line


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
        """One line, e.g. ``"48 of 50 frames read; skipped 2 (no pose within tolerance: 2)"``.

        A path outside the dataset folder is named (the first one): a dataset that points
        elsewhere is worth a look.
        """
        text = f"{self.n_read} of {self.n_listed} frames read"
        if self.skipped:
            parts = ", ".join(f"{r.value}: {n}" for r, n in self.skipped.items())
            text += f"; skipped {self.n_skipped} ({parts})"
        outside = [s for s in self.skipped_frames if s.reason is SkipReason.OUTSIDE_DATASET]
        if outside:
            more = f" (and {len(outside) - 1} more)" if len(outside) > 1 else ""
            text += f"; not read: {outside[0].detail}{more}"
        if self.n_bad_pose_lines:
            text += f"; {self.n_bad_pose_lines} malformed groundtruth lines ignored"
        if self.incomplete:
            text += f"; recording INCOMPLETE ({INCOMPLETE_MARKER} marker present)"
        return text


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
    Iterating raises :class:`DatasetError` at the end when not a single frame was read (or
    at the start when the folder itself can no longer be resolved).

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
        depth_lines = _read_depth_list(root)
        poses = _read_poses(root, config)
        entries, skips, n_listed = _parse_depth_list(root, depth_lines, poses, config)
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
        inside = _resolved_folder(self.root)
        for e in self._entries:
            try:
                path = _confined(inside, e)
                depth = read_depth_png(path, self.sensor.depth_units_per_m, shape)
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


def _read_depth_list(root: Path) -> list[str]:
    """The lines of ``root``/depth.txt; DatasetError when missing, unreadable or too large."""
    try:
        data = read_regular_file(root / "depth.txt", MAX_LIST_BYTES)
        if data is None:
            raise DatasetError(f"{root}: depth.txt is {_too_large()}")
        return data.decode("utf-8").splitlines()
    except FileNotFoundError:
        raise DatasetError(f"{root}: depth.txt is missing") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{root}: depth.txt is not readable text ({_reason(exc)})") from None


def _read_poses(root: Path, config: DatasetReadConfig) -> PoseTable:
    """``root``/groundtruth.txt parsed; DatasetError when missing, unreadable or too large."""
    path = root / "groundtruth.txt"
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise OSError(errno.EINVAL, "not a regular file", str(path))
        if info.st_size > MAX_LIST_BYTES:
            raise DatasetError(f"{root}: groundtruth.txt is {_too_large()}")
        return read_groundtruth(path, config.quat_norm_tol)
    except FileNotFoundError:
        raise DatasetError(f"{root}: groundtruth.txt is missing") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(
            f"{root}: groundtruth.txt is not readable text ({_reason(exc)})"
        ) from None


def _too_large() -> str:
    return f"larger than the {MAX_LIST_BYTES / 1e6:g} MB that outcrop reads"


def _reason(exc: OSError | UnicodeDecodeError) -> str:
    if isinstance(exc, UnicodeDecodeError):
        return f"not UTF-8: {exc.reason} at byte {exc.start}"
    return str(exc.strerror or exc)


def _resolved_folder(root: Path) -> Path:
    """``root`` with every symlink resolved; DatasetError if that fails (a symlink loop)."""
    try:
        return root.resolve()
    except (OSError, RuntimeError) as exc:
        raise DatasetError(f"{root}: dataset folder cannot be resolved ({exc})") from None


def _confined(folder: Path, entry: _Entry) -> Path:
    """The file of ``entry`` resolved (symlinks followed); DepthImageError unless it lies
    inside ``folder`` (itself resolved)."""
    shown = repr(entry.path) if len(entry.path) <= 80 else repr(entry.path[:77] + "...")
    where = f"depth.txt line {entry.line}: {shown}"
    try:
        path = (folder / entry.path).resolve()
    except (OSError, RuntimeError, ValueError) as exc:  # RuntimeError: a symlink loop
        detail = f"{where} cannot be resolved ({exc})"
        raise DepthImageError(SkipReason.MISSING_FILE, detail) from None
    if not path.is_relative_to(folder):
        raise DepthImageError(
            SkipReason.OUTSIDE_DATASET, f"{where} is {path}, outside the dataset folder {folder}"
        )
    return path


def _usable_name(path: str) -> bool:
    """False for what no file can be called: a NUL inside, longer than the OS allows."""
    return "\x00" not in path and len(path) <= _MAX_PATH_CHARS


def _parse_depth_list(
    root: Path, lines: list[str], poses: PoseTable, config: DatasetReadConfig
) -> tuple[list[_Entry], list[SkippedFrame], int]:
    entries: list[_Entry] = []
    skips: list[SkippedFrame] = []
    n_listed, latest = 0, -math.inf
    for number, text in enumerate(lines, start=1):
        text = text.strip()
        if not text or text.startswith("#"):
            continue
        n_listed += 1
        if n_listed > MAX_FRAMES:
            raise DatasetError(
                f"{root}: depth.txt lists more than {MAX_FRAMES} frames, the most outcrop reads"
            )
        fields = text.split()
        try:
            named = len(fields) == 2 and _usable_name(fields[1])
            t = float(fields[0]) if named else math.nan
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
