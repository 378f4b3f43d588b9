"""TUM trajectory files ("timestamp tx ty tz qx qy qz qw") and pose lookup by timestamp.

A line gives the pose of the camera (optical frame) in the world: translation [m] and the
unit quaternion (x, y, z, w) of ``cam2world``'s rotation (TUM RGB-D order).  Used by the
dataset reader and writer and by the RealSense ``.bag`` reader.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "PoseMatch",
    "PoseProblem",
    "PoseTable",
    "format_pose_line",
    "matrix_to_quat_xyzw",
    "quat_xyzw_to_matrix",
    "read_groundtruth",
]


class PoseProblem(enum.Enum):
    """Why a timestamp has no usable pose."""

    NO_POSE = "no pose within tolerance"
    NON_UNIT_QUATERNION = "non-unit quaternion"
    NON_FINITE_POSE = "non-finite pose"


def quat_xyzw_to_matrix(q_xyzw: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix (3, 3) of a unit quaternion (x, y, z, w) (Hamilton, active)."""
    x, y, z, w = np.asarray(q_xyzw, dtype=np.float64)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat_xyzw(rot: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion (x, y, z, w) with w >= 0 of a rotation matrix (3, 3) (Shepperd)."""
    m = np.asarray(rot, dtype=np.float64)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    i = int(np.argmax([tr, m[0, 0], m[1, 1], m[2, 2]]))
    if i == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif i == 1:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif i == 2:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    out = np.asarray(q) / np.linalg.norm(q)
    return -out if out[3] < 0 else out


def format_pose_line(timestamp_s: float, cam2world: ArrayLike) -> str:
    """One groundtruth.txt line (with newline) for a (4, 4) camera-to-world pose."""
    pose = np.asarray(cam2world, dtype=np.float64)
    t, q = pose[:3, 3], matrix_to_quat_xyzw(pose[:3, :3])
    return f"{timestamp_s:.6f} " + " ".join(f"{v:.9f}" for v in (*t, *q)) + "\n"


@dataclass(frozen=True)
class PoseMatch:
    """Result of :meth:`PoseTable.lookup`.

    Attributes
    ----------
    cam2world : (4, 4) float64 or None
        The pose, or None when ``problem`` says why there is none.
    problem : PoseProblem or None
    detail : str
        One line for logs ("" when found).
    """

    cam2world: NDArray[np.float64] | None
    problem: PoseProblem | None
    detail: str = ""


@dataclass(frozen=True, eq=False)
class PoseTable:
    """Poses of a groundtruth file, sorted by time.

    Attributes
    ----------
    timestamps_s : (N,) float64, increasing (ties keep file order)
    cam2world : (N, 4, 4) float64; rows with a problem hold the identity
    problems : tuple of (PoseProblem or None), one per row
    n_malformed : int
        Lines that did not parse (wrong field count, not numbers, non-finite timestamp).
    """

    timestamps_s: NDArray[np.float64]
    cam2world: NDArray[np.float64]
    problems: tuple[PoseProblem | None, ...]
    n_malformed: int

    def __len__(self) -> int:
        return int(self.timestamps_s.size)

    def lookup(self, timestamp_s: float, tolerance_s: float) -> PoseMatch:
        """The pose nearest in time, if within ``tolerance_s`` [s] (earlier one on a tie)."""
        ts = self.timestamps_s
        if ts.size == 0:
            return PoseMatch(None, PoseProblem.NO_POSE, "groundtruth has no pose")
        i = int(np.searchsorted(ts, timestamp_s))
        candidates = [j for j in (i - 1, i) if 0 <= j < ts.size]
        j = min(candidates, key=lambda k: (abs(ts[k] - timestamp_s), k))
        dt = abs(ts[j] - timestamp_s)
        if dt > tolerance_s:
            return PoseMatch(
                None,
                PoseProblem.NO_POSE,
                f"nearest pose {dt:.3f} s away (tolerance {tolerance_s} s)",
            )
        problem = self.problems[j]
        if problem is not None:
            return PoseMatch(None, problem, f"pose at {ts[j]:.6f} s: {problem.value}")
        return PoseMatch(self.cam2world[j].copy(), None)


def read_groundtruth(path: str | Path, quat_norm_tol: float = 0.01) -> PoseTable:
    """Parse a TUM trajectory file; "#" comments and blank lines are skipped.

    Quaternions with ``| |q| - 1 | <= quat_norm_tol`` are normalised; others, and lines
    with non-finite values, are kept with a :class:`PoseProblem` so that a frame matched to
    them is reported with that reason.  Raises OSError when the file cannot be read.
    """
    stamps: list[float] = []
    poses: list[NDArray[np.float64]] = []
    problems: list[PoseProblem | None] = []
    n_malformed = 0
    for text in Path(path).read_text().splitlines():
        text = text.strip()
        if not text or text.startswith("#"):
            continue
        fields = text.split()
        try:
            values = [float(f) for f in fields] if len(fields) == 8 else []
        except ValueError:
            values = []
        if not values or not math.isfinite(values[0]):
            n_malformed += 1
            continue
        pose, problem = np.eye(4), None
        t_xyz, q = np.array(values[1:4]), np.array(values[4:8])
        norm = float(np.linalg.norm(q))
        if not (np.all(np.isfinite(t_xyz)) and np.all(np.isfinite(q))):
            problem = PoseProblem.NON_FINITE_POSE
        elif abs(norm - 1.0) > quat_norm_tol:
            problem = PoseProblem.NON_UNIT_QUATERNION
        else:
            pose[:3, :3] = quat_xyzw_to_matrix(q / norm)
            pose[:3, 3] = t_xyz
        stamps.append(values[0])
        poses.append(pose)
        problems.append(problem)
    order = np.argsort(np.asarray(stamps, dtype=np.float64), kind="stable")
    return PoseTable(
        np.asarray(stamps, dtype=np.float64)[order],
        np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)[order],
        tuple(problems[k] for k in order),
        n_malformed,
    )
