"""Planning among axis-aligned boxes (a live map's merged voxels) without a SceneGeometry.

A :class:`outcrop.planning.scene.Scene` builds exact distance structures for arbitrary primitives
once, which takes 0.1–0.5 s for a thousand boxes: fine for a scene known in advance, too
slow for replanning ten times a second on a map that grows while flying.  For boxes alone
the field's own uniform-grid index answers the same question exactly within a reach, so
:class:`BoxGeometry` is built in milliseconds, and :class:`BoxProblem` carries what
:func:`outcrop.planning.planner.plan_scene` reads from a scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.planning.field import (
    FieldConfig,
    SigmoidField,
    box_distance_at,
    check_points,
    segments_clear,
)

__all__ = ["BoxGeometry", "BoxProblem"]


class BoxGeometry:
    """Distances to a set of axis-aligned boxes, exact up to ``reach_m``.

    Parameters
    ----------
    lo_W, hi_W : array-like, (K, 3), metres, world ENU
        Box corners.
    reach_m : float
        Distances beyond this are reported as ``reach_m`` (a lower bound), which is all a
        planner asking for a clearance below it needs.

    Distances are 0 inside a box (never negative: a map's boxes have no inside to speak of).
    """

    def __init__(self, lo_W: ArrayLike, hi_W: ArrayLike, reach_m: float) -> None:
        if not (np.isfinite(reach_m) and reach_m > 0):
            raise ValueError(f"reach_m must be finite and > 0, got {reach_m!r}")
        # A field with no dilation whose detection radius is the reach: its index lists,
        # for every cell, the boxes within reach; only its distance kernel is used.
        self._field = SigmoidField(lo_W, hi_W, 0.0, FieldConfig(detection_radius_m=reach_m))
        self._prm = self._field.params()
        self.reach_m = float(reach_m)

    @property
    def boxes(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The boxes, (lo (K, 3), hi (K, 3)) [m]."""
        return self._field.lo_W, self._field.hi_W

    def signed_distance(self, points_W: ArrayLike) -> NDArray[np.float64]:
        """Distance of each point to the nearest box, (N,) [m], capped at ``reach_m``."""
        return self._field.box_distance(check_points(points_W))

    def nearest_distance(self, point_W: ArrayLike) -> float:
        """:meth:`signed_distance` of one point [m]."""
        x, y, z = np.asarray(point_W, dtype=np.float64).reshape(3)
        return float(box_distance_at(float(x), float(y), float(z), self._prm))

    def segments_clear(self, path_W: ArrayLike, min_distance_m: float) -> NDArray[np.bool_]:
        """For each segment of an (N, 3) path: does it keep ``min_distance_m`` (at most
        ``reach_m``) from the boxes?"""
        if min_distance_m > self.reach_m:
            raise ValueError(f"min_distance_m {min_distance_m:g} is beyond reach {self.reach_m:g}")
        return segments_clear(self._field, path_W, min_distance_m)


@dataclass(frozen=True, eq=False)
class BoxProblem:
    """A planning query among boxes: what :func:`outcrop.planning.planner.plan_scene` reads from a
    scene (start, goal, bounds, vehicle radius, distances), nothing else."""

    bounds_min_W: NDArray[np.float64]
    bounds_max_W: NDArray[np.float64]
    start_W: NDArray[np.float64]
    goal_W: NDArray[np.float64]
    vehicle_radius_m: float
    geometry: BoxGeometry
    name: str = "map"
