"""Where the depth sensor has looked, from the poses of the frames fused.

The obstacle map takes unknown space for free (the planner has to, to explore), so what
the map has no rock in is not yet known to be empty.  A landing descends a column that a
forward-looking sensor may never have had in view: the rock beside and under a goal at a
stand-off, below the vehicle's height, is missing from the map, not absent from the world.

A point was *looked at* when it lay in a fused frame's view — inside the image, between
the sensor's minimum and maximum range — and the map holds nothing occupied on the way
from that frame's camera to it: what stood in the way would have been seen and mapped.  A
pixel without a reading counts as free up to the sensor's range (as for the narrow
sensor's map of what was seen, ``outcrop.flight.live_map``).  The camera poses are kept
every ``spacing_m`` of travel or ``turn_deg`` of turn; each point is judged from the
nearest pose that had it in view.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import Occupancy
from outcrop.perception.frame import SensorModel

__all__ = ["LookedAt"]

_CHUNK = 2048  # points whose segments are sampled at once


class LookedAt:
    """The camera poses of a flight's fused frames, and what they had in view.

    Parameters
    ----------
    sensor : SensorModel
        The depth sensor (its image and range).
    occupancy : OccupancyMap
        The live map (what stood between a camera and a point).
    spacing_m, turn_deg : float
        A pose is kept when the camera has moved this far [m] or turned this much [deg]
        since the last one kept.
    """

    def __init__(
        self,
        sensor: SensorModel,
        occupancy: OccupancyMap,
        spacing_m: float = 0.3,
        turn_deg: float = 10.0,
    ) -> None:
        if not (spacing_m > 0.0 and turn_deg > 0.0):
            raise ValueError(f"need spacing_m > 0 and turn_deg > 0, got {spacing_m}, {turn_deg}")
        self.sensor = sensor
        self.occupancy = occupancy
        self.spacing_m = spacing_m
        self._cos_turn = math.cos(math.radians(turn_deg))
        self._poses: list[NDArray[np.float64]] = []
        self._stacked: NDArray[np.float64] | None = None  # the poses as one (K, 4, 4) array

    @property
    def n_poses(self) -> int:
        """Camera poses kept."""
        return len(self._poses)

    def add(self, cam2world: NDArray[np.float64]) -> None:
        """Keep a fused frame's camera pose, (4, 4) camera optical to world ENU, when it
        has moved or turned enough since the last one kept."""
        pose = np.asarray(cam2world, dtype=np.float64)
        if self._poses:
            last = self._poses[-1]
            moved = float(np.linalg.norm(pose[:3, 3] - last[:3, 3]))
            facing = float(pose[:3, 2] @ last[:3, 2])
            if moved < self.spacing_m and facing > self._cos_turn:
                return
        self._poses.append(pose.copy())
        self._stacked = None

    def is_looked_at(self, points_W: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(N,) True where a point (N, 3) [m, world ENU] was in a kept frame's view with
        nothing occupied in the map between that frame's camera and it."""
        points = np.ascontiguousarray(points_W, dtype=np.float64).reshape(-1, 3)
        if not self._poses or len(points) == 0:
            return np.zeros(len(points), dtype=bool)
        if self._stacked is None:
            self._stacked = np.stack(self._poses)
        poses = self._stacked
        intr, s = self.sensor.intrinsics, self.sensor
        view = _nearest_view(
            points, np.ascontiguousarray(poses[:, :3, :3]), np.ascontiguousarray(poses[:, :3, 3]),
            intr.fx, intr.fy, intr.cx, intr.cy, intr.width, intr.height, s.min_range_m,
            s.max_range_m, s.depth_is_radial,
        )  # fmt: skip
        looked = view >= 0
        idx = np.flatnonzero(looked)
        for chunk in np.array_split(idx, max(1, len(idx) // _CHUNK)):  # bounded memory
            if len(chunk):
                looked[chunk] = self._unblocked(poses[view[chunk], :3, 3], points[chunk])
        return looked

    def _unblocked(
        self, origins_W: NDArray[np.float64], points_W: NDArray[np.float64]
    ) -> NDArray[np.bool_]:
        """(N,) True where no occupied voxel lies on the segment from each origin to its
        point (the point's own voxel and the one before it do not count)."""
        step = self.occupancy.config.resolution_m
        length = np.linalg.norm(points_W - origins_W, axis=1)
        n = int(np.ceil(float(length.max()) / step)) + 1
        t = np.linspace(0.0, 1.0, n)[None, :]  # (1, n) fractions along each segment
        samples = origins_W[:, None, :] + t[..., None] * (points_W - origins_W)[:, None, :]
        near_end = (1.0 - t) * length[:, None] < 2.0 * step  # the point's own voxels
        state = self.occupancy.query(samples.reshape(-1, 3)).reshape(len(points_W), n)
        blocked = (state == int(Occupancy.OCCUPIED)) & ~near_end
        return np.asarray(~np.any(blocked, axis=1))


@njit(cache=True)
def _nearest_view(
    points, rot, origin, fx, fy, cx, cy, width, height, min_range, max_range, radial
):  # pragma: no cover - compiled
    """For each point, the index of the nearest pose whose image holds it within range;
    -1 where none does."""
    out = np.full(points.shape[0], -1, dtype=np.int64)
    for i in range(points.shape[0]):
        best = np.inf
        for k in range(rot.shape[0]):
            dx = points[i, 0] - origin[k, 0]
            dy = points[i, 1] - origin[k, 1]
            dz = points[i, 2] - origin[k, 2]
            # camera coordinates: cam2world's rotation transposed
            xc = rot[k, 0, 0] * dx + rot[k, 1, 0] * dy + rot[k, 2, 0] * dz
            yc = rot[k, 0, 1] * dx + rot[k, 1, 1] * dy + rot[k, 2, 1] * dz
            zc = rot[k, 0, 2] * dx + rot[k, 1, 2] * dy + rot[k, 2, 2] * dz
            if zc <= 0.0:
                continue
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            reading = dist if radial else zc
            if reading < min_range or reading > max_range or dist >= best:
                continue
            u = fx * xc / zc + cx
            v = fy * yc / zc + cy
            if -0.5 <= u <= width - 0.5 and -0.5 <= v <= height - 0.5:
                best = dist
                out[i] = k
    return out
