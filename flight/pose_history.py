"""The vehicle's recent poses by host time, so that a depth frame is placed where it was taken.

A live sensor's frame reaches the host after the vehicle has moved on: fusing it at the
latest pose smears a wall over the distance flown, or the angle turned, during the
latency.  :class:`PoseHistory` keeps the last seconds of telemetry — positions and attitudes
as separate streams, as MAVSDK delivers them (``LOCAL_POSITION_NED`` and
``ATTITUDE_QUATERNION``, each at >= 50 Hz when asked for) — and gives the body pose at any
moment inside it: positions interpolated linearly, attitudes by SLERP.  A moment with no
sample of either stream within ``tolerance_s`` has no pose (the frame is dropped and
counted); a moment just after the newest samples (a frame that overtook the telemetry) is
carried on from the last two, a moment just before the first gets the first.  Times are
the host's monotonic clock [s]; poses world ENU, body FLU.
"""

from __future__ import annotations

import bisect
import math
import threading
from collections import deque

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.perception.mount import body_to_world

__all__ = ["PoseHistory", "quaternion_from_matrix", "slerp"]

DEFAULT_SPAN_S = 10.0


def quaternion_from_matrix(rotation: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion (w, x, y, z), w >= 0, of a 3 × 3 rotation matrix."""
    m = np.asarray(rotation, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    out = np.array(q) / np.linalg.norm(q)
    return -out if out[0] < 0.0 else out


def matrix_from_quaternion(q: ArrayLike) -> NDArray[np.float64]:
    """3 × 3 rotation matrix of a quaternion (w, x, y, z) (normalised first)."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def _multiply(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hamilton product of two quaternions (w, x, y, z)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ])  # fmt: skip


def slerp(q0: ArrayLike, q1: ArrayLike, fraction: float) -> NDArray[np.float64]:
    """Spherical linear interpolation from ``q0`` (fraction 0) to ``q1`` (1), the short way;
    a fraction beyond 1 carries the turn on at the same rate."""
    a, b = np.asarray(q0, dtype=np.float64), np.asarray(q1, dtype=np.float64)
    if float(np.dot(a, b)) < 0.0:  # q and -q are one rotation: take the shorter arc
        b = -b
    turn = _multiply(a * np.array([1.0, -1.0, -1.0, -1.0]), b)  # a⁻¹ b
    half = math.atan2(float(np.linalg.norm(turn[1:])), float(turn[0]))  # half the angle
    if half < 1e-12:
        return a / np.linalg.norm(a)
    axis = turn[1:] / math.sin(half)
    step = np.concatenate([[math.cos(fraction * half)], math.sin(fraction * half) * axis])
    out = _multiply(a, step)
    return np.asarray(out / np.linalg.norm(out))


class _Stream:
    """Timed samples, oldest first, kept for ``span_s`` behind the newest."""

    def __init__(self, span_s: float) -> None:
        self.span_s = span_s
        self.times: deque[float] = deque()
        self.values: deque[NDArray[np.float64]] = deque()

    def add(self, t_s: float, value: NDArray[np.float64]) -> None:
        if self.times and t_s <= self.times[-1]:
            return  # out of order or repeated: the history only moves forward
        self.times.append(t_s)
        self.values.append(value)
        while self.times and self.times[0] < t_s - self.span_s:
            self.times.popleft()
            self.values.popleft()

    def around(
        self, t_s: float, tolerance_s: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], float] | None:
        """The samples either side of ``t_s`` and the fraction between them; None when the
        nearest sample is farther than ``tolerance_s`` (outside the history or in a gap)."""
        times = self.times
        if not times:
            return None
        k = bisect.bisect_left(times, t_s)
        if k == 0 or k == len(times):  # outside: within the tolerance of an end
            j = 0 if k == 0 else len(times) - 1
            if abs(times[j] - t_s) > tolerance_s:
                return None
            if k == 0 or j == 0:  # before the first (or a single sample): held
                return self.values[j], self.values[j], 0.0
            t0, t1 = times[j - 1], times[j]  # after the newest: carried on from the last two
            return self.values[j - 1], self.values[j], (t_s - t0) / (t1 - t0)
        t0, t1 = times[k - 1], times[k]
        if min(t_s - t0, t1 - t_s) > tolerance_s:
            return None
        return self.values[k - 1], self.values[k], (t_s - t0) / (t1 - t0)


class PoseHistory:
    """The body pose (world ENU, body FLU) over the last ``span_s`` seconds of host time.

    Thread-safe: telemetry arrives on the asyncio loop while frames are placed on a sensor
    thread.
    """

    def __init__(self, span_s: float = DEFAULT_SPAN_S) -> None:
        if not (math.isfinite(span_s) and span_s > 0):
            raise ValueError(f"span_s must be finite and > 0, got {span_s!r}")
        self._positions, self._attitudes = _Stream(span_s), _Stream(span_s)
        self._lock = threading.Lock()

    def add_position(self, t_s: float, position_W: ArrayLike) -> None:
        p = np.asarray(position_W, dtype=np.float64)
        if p.shape == (3,) and np.all(np.isfinite(p)) and math.isfinite(t_s):
            with self._lock:
                self._positions.add(t_s, p.copy())

    def add_attitude(self, t_s: float, roll_rad: float, pitch_rad: float, yaw_rad: float) -> None:
        """An attitude sample: body FLU roll and pitch, ENU yaw (as the link reports them)."""
        if all(math.isfinite(v) for v in (t_s, roll_rad, pitch_rad, yaw_rad)):
            rotation = body_to_world(np.zeros(3), roll_rad, pitch_rad, yaw_rad)[:3, :3]
            with self._lock:
                self._attitudes.add(t_s, quaternion_from_matrix(rotation))

    def add(self, t_s: float, position_W: ArrayLike, roll_rad: float, pitch_rad: float,
            yaw_rad: float) -> None:  # fmt: skip
        """Position and attitude sampled at one moment."""
        self.add_position(t_s, position_W)
        self.add_attitude(t_s, roll_rad, pitch_rad, yaw_rad)

    def newest_s(self) -> float:
        """Time of the newest sample of both streams (-inf before both have one)."""
        with self._lock:
            if not (self._positions.times and self._attitudes.times):
                return -math.inf
            return min(self._positions.times[-1], self._attitudes.times[-1])

    def body_to_world(self, t_s: float, tolerance_s: float) -> NDArray[np.float64] | None:
        """The body pose (4, 4) at ``t_s``, interpolated; None without samples near it."""
        with self._lock:
            p = self._positions.around(t_s, tolerance_s)
            q = self._attitudes.around(t_s, tolerance_s)
        if p is None or q is None:
            return None
        pose = np.eye(4)
        pose[:3, :3] = matrix_from_quaternion(slerp(q[0], q[1], q[2]))
        pose[:3, 3] = p[0] + p[2] * (p[1] - p[0])
        return pose
