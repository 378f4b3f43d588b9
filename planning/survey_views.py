"""Viewpoints: where the camera stands for each photo target, clear of the rock.

See :mod:`outcrop.planning.survey_plan` (steps 4 and 5) for the rules; this module applies
them to arrays of targets.  The rock is queried through Open3D's adapters: distances with
:class:`outcrop.planning.mesh_io.MeshDistance` (unsigned for an open mesh, signed for a
closed one) and lines of sight with :class:`outcrop.planning.mesh_rays.MeshRaycaster`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["ViewpointChecks", "Viewpoints", "place_viewpoints"]


class ViewpointChecks:
    """Is a camera position clear of the rock?

    Parameters
    ----------
    vertices_W : (V, 3) float64 [m]
    triangles : (T, 3) int64
        The rock, oriented out of it (:func:`outcrop.planning.survey_face.orient_mesh`).
    vehicle_radius_m, min_clearance_m : float
        The floor [m]: a viewpoint keeps their sum from the rock, plus ``margin_m`` (so that
        the legs from it, checked on samples ``margin_m`` apart, can pass).
    """

    def __init__(
        self,
        vertices_W: NDArray[np.float64],
        triangles: NDArray[np.int64],
        vehicle_radius_m: float,
        min_clearance_m: float,
        margin_m: float,
    ) -> None:
        from outcrop.planning.mesh_io import MeshDistance  # open3d: ~1 s, only when planning
        from outcrop.planning.mesh_rays import MeshRaycaster

        self._distance = MeshDistance(vertices_W, triangles)
        self._rays = MeshRaycaster([(vertices_W, triangles)])
        normals = np.zeros((len(triangles), 3))
        cross = np.cross(vertices_W[triangles[:, 1]] - vertices_W[triangles[:, 0]],
                         vertices_W[triangles[:, 2]] - vertices_W[triangles[:, 0]])  # fmt: skip
        length = np.linalg.norm(cross, axis=1)
        ok = length > 1e-12
        normals[ok] = cross[ok] / length[ok, None]
        self._normals = normals
        self.required_m = vehicle_radius_m + min_clearance_m + margin_m

    def distance(self, points_W: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N,) distance [m] from each point (N, 3) to the rock (negative inside a closed
        rock)."""
        return self._distance.signed_distance(points_W)

    def is_inside(
        self, points_W: NDArray[np.float64], looks_W: NDArray[np.float64]
    ) -> NDArray[np.bool_]:
        """(N,) True where the first surface along the unit ``looks_W`` (N, 3) from
        ``points_W`` (N, 3) is the back of a triangle: the point is inside the rock."""
        hits = self._rays.first_hits(points_W, looks_W)
        found = hits.triangle >= 0
        inside = np.zeros(len(points_W), dtype=bool)
        n = self._normals[hits.triangle[found]]
        inside[found] = np.einsum("ij,ij->i", n, looks_W[found]) > 0.0
        return inside

    def is_clear(
        self, points_W: NDArray[np.float64], looks_W: NDArray[np.float64]
    ) -> NDArray[np.bool_]:
        """(N,) True where a camera at ``points_W`` looking along ``looks_W`` keeps the floor
        and is not inside the rock."""
        if len(points_W) == 0:
            return np.zeros(0, dtype=bool)
        return (self.distance(points_W) >= self.required_m) & ~self.is_inside(points_W, looks_W)


@dataclass(frozen=True)
class Viewpoints:
    """One camera pose per target; ``valid`` False where it was dropped.

    Attributes
    ----------
    positions_W : (N, 3) float64 [m]
    yaw_rad, pitch_rad : (N,) float64
        Vehicle yaw (ENU) and gimbal pitch (0 level, + up).
    distance_m : (N,) float64
        From the camera to its target along the optical axis [m].
    valid : (N,) bool
    counts : dict of str to int
        ``pitch_clamped``, ``raised``, ``moved``, ``dropped_in_rock``,
        ``dropped_below_ground``.
    """

    positions_W: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]
    pitch_rad: NDArray[np.float64]
    distance_m: NDArray[np.float64]
    valid: NDArray[np.bool_]
    counts: dict[str, int]


def place_viewpoints(
    targets_W: NDArray[np.float64],
    normals_W: NDArray[np.float64],
    standoff_m: float,
    gimbal_deg: tuple[float, float],
    checks: ViewpointChecks,
    ground_z_m: float | None,
    max_move_m: float,
    move_step_m: float,
) -> Viewpoints:
    """Camera poses for ``targets_W`` (N, 3) [m] with smoothed normals ``normals_W`` (N, 3)
    (out of the rock), at ``standoff_m`` [m] (steps 4–5 of
    :mod:`outcrop.planning.survey_plan`).

    Parameters
    ----------
    gimbal_deg : (float, float)
        The gimbal's pitch range [deg] (0 level, + up).
    checks : ViewpointChecks
        The rock and the floor.
    ground_z_m : float or None
        Viewpoints lower than this + the floor are raised (None: no ground).
    max_move_m, move_step_m : float
        How far a viewpoint too close to the rock may be moved out, in which steps [m].
    """
    look = -normals_W
    horizontal = np.hypot(look[:, 0], look[:, 1])
    yaw = np.where(horizontal > 1e-9, np.arctan2(look[:, 1], look[:, 0]), 0.0)
    pitch = np.arctan2(look[:, 2], horizontal)
    lo, hi = math.radians(gimbal_deg[0]), math.radians(gimbal_deg[1])
    clamped = (pitch < lo) | (pitch > hi)
    pitch = np.clip(pitch, lo, hi)
    d = np.full(len(targets_W), float(standoff_m))
    floor_z = -np.inf if ground_z_m is None else ground_z_m + checks.required_m
    position = targets_W - d[:, None] * _axes(yaw, pitch)
    low = position[:, 2] < floor_z
    sin_needed = (targets_W[:, 2] - floor_z) / d
    below = low & (sin_needed < math.sin(lo))  # the gimbal cannot look down far enough
    raised = low & ~below
    pitch[raised] = np.arcsin(np.clip(sin_needed[raised], -1.0, 1.0))
    axes = _axes(yaw, pitch)
    position = targets_W - d[:, None] * axes
    position[raised, 2] = floor_z  # exactly at the floor height (no rounding below it)
    valid = ~below
    ok = np.zeros(len(targets_W), dtype=bool)
    ok[valid] = checks.is_clear(position[valid], axes[valid])
    bad = np.flatnonzero(valid & ~ok)
    steps = int(math.floor(max_move_m / move_step_m + 1e-9))
    moved = np.zeros(len(targets_W), dtype=bool)
    if len(bad) and steps:
        extra = move_step_m * np.arange(1, steps + 1)
        tries = (targets_W[bad, None, :]
                 - (d[bad, None, None] + extra[None, :, None]) * axes[bad, None, :])  # fmt: skip
        flat = tries.reshape(-1, 3)
        clear = checks.is_clear(flat, np.repeat(axes[bad], steps, axis=0))
        clear &= flat[:, 2] >= floor_z - 1e-9
        clear = clear.reshape(len(bad), steps)
        found = clear.any(axis=1)
        first = np.argmax(clear, axis=1)
        which = bad[found]
        position[which] = tries[found, first[found]]
        d[which] += extra[first[found]]
        moved[which] = True
    dropped_rock = valid & ~ok & ~moved
    valid &= ~dropped_rock
    counts = {
        "pitch_clamped": int(np.count_nonzero(clamped & valid)),
        "raised": int(np.count_nonzero(raised & valid)),
        "moved": int(np.count_nonzero(moved)),
        "dropped_in_rock": int(np.count_nonzero(dropped_rock)),
        "dropped_below_ground": int(np.count_nonzero(below)),
    }
    return Viewpoints(position, yaw, pitch, d, valid, counts)


def _axes(yaw: NDArray[np.float64], pitch: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 3) unit optical axes for yaw and pitch [rad] (as ``SurveyPhotos.directions_W``)."""
    cp = np.cos(pitch)
    return np.column_stack([cp * np.cos(yaw), cp * np.sin(yaw), np.sin(pitch)])
