"""A planning scene from an occupancy map: its occupied voxels as merged box obstacles.

The boxes are exactly the map's occupied voxels (merged), so the scene's true geometry —
what clearances are measured against — is the map's occupied voxels.  Unknown space is
handled by the extraction policy (``outcrop.mapping.extract``): with ``obstacle-in-range`` the
unknown cells within sensor range of the start become obstacles too, and the report says
how many.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from outcrop.mapping.extract import ExtractionConfig, ObstacleExtractor
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.planning.obstacles import BoxObstacle, SceneError
from outcrop.planning.scene import Scene


@dataclass(frozen=True)
class MapSceneReport:
    """What went into a scene made from a map."""

    n_occupied_boxes: int
    n_unknown_boxes: int
    unknown_policy: str
    resolution_m: float


def scene_from_map(
    occupancy: OccupancyMap,
    start_W: ArrayLike,
    goal_W: ArrayLike,
    vehicle_radius_m: float = 0.35,
    extraction: ExtractionConfig | None = None,
    margin_m: float = 2.0,
    name: str = "map",
) -> tuple[Scene, MapSceneReport]:
    """The scene of planning from ``start_W`` to ``goal_W`` through ``occupancy``.

    Parameters
    ----------
    occupancy : OccupancyMap
    start_W, goal_W : array-like, (3,), metres, world ENU
    vehicle_radius_m : float
    extraction : ExtractionConfig, optional
        Unknown-space policy; unknown cells are looked for around the start.
    margin_m : float
        The scene's bounds are the map's extent and the two points, grown by this [m].
    name : str

    Returns
    -------
    (Scene, MapSceneReport).  Raises SceneError (INVALID_SCENE) for bad points.
    """
    start = np.asarray(start_W, dtype=np.float64).reshape(-1)
    goal = np.asarray(goal_W, dtype=np.float64).reshape(-1)
    for label, p in (("start", start), ("goal", goal)):
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise SceneError(f"{label}: expected 3 finite numbers, got {p.tolist()}")
    cfg = extraction or ExtractionConfig()
    boxes = ObstacleExtractor(occupancy, cfg).boxes(centre_W=start)
    lo, hi = boxes.lo_W, boxes.hi_W
    obstacles = tuple(BoxObstacle((a + b) / 2.0, b - a) for a, b in zip(lo, hi, strict=True))
    points = np.vstack([start, goal, lo, hi]) if len(lo) else np.vstack([start, goal])
    bounds_min = points.min(axis=0) - margin_m
    bounds_max = points.max(axis=0) + margin_m
    scene = Scene(bounds_min, bounds_max, start, goal, vehicle_radius_m, obstacles, name)
    report = MapSceneReport(boxes.n_occupied, boxes.n_unknown, cfg.unknown, occupancy.resolution_m)
    return scene, report
