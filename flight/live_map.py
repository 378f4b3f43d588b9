"""What the vehicle has seen, fused frame by frame: its OctoMap and the obstacle boxes in it.

Depth frames are filtered and fused into the OctoMap; the obstacle boxes of the blocks each
frame changed are merged again (``outcrop.mapping.extract``).  Unknown space counts as free
(optimistic: the navigator keeps the sensor looking where the vehicle goes).  A narrow
sensor's frames also go into a second map of what has been looked at (:attr:`LiveMap.seen`),
so that the navigator can tell space seen free from space never looked at.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from outcrop.mapping.extract import ExtractionConfig, ObstacleExtractor
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import MappingConfig, Occupancy
from outcrop.mapping.unseen_pad import grow_into_unseen
from outcrop.perception.filters import DepthFilterConfig, filter_depth
from outcrop.perception.frame import DepthFrame, SensorModel

__all__ = ["LiveMap"]


class LiveMap:
    """The live map of one flight.

    Parameters
    ----------
    sensor : SensorModel
        The depth sensor (its range limits the map's rays and the depth filter).
    resolution_m : float
        Voxel size of the map [m].
    keeps_seen : bool
        Also keep the map of what has been looked at (for a narrow sensor).

    Attributes
    ----------
    occupancy : OccupancyMap
        The obstacle map.
    extractor : ObstacleExtractor
        Its obstacle boxes, unknown space free.
    seen : OccupancyMap or None
        What has been looked at, where a pixel without a reading counts as free space up to
        the sensor's range; None unless ``keeps_seen``.
    """

    def __init__(self, sensor: SensorModel, resolution_m: float, keeps_seen: bool) -> None:
        self.sensor = sensor
        self.occupancy = OccupancyMap(
            MappingConfig(resolution_m=resolution_m, max_range_m=sensor.max_range_m)
        )
        self.extractor = ObstacleExtractor(self.occupancy, ExtractionConfig(unknown="free"))
        self.seen = OccupancyMap(self.occupancy.config) if keeps_seen else None
        self.filters = DepthFilterConfig(
            min_range_m=sensor.min_range_m, max_range_m=sensor.max_range_m
        )

    def fuse(self, frame: DepthFrame) -> bool:
        """Filter one frame, insert it into the map, re-merge the boxes it changed.

        Returns True when boxes were merged again (the obstacles may have changed).  A
        narrow sensor's frame also goes into :attr:`seen`; those rays stay out of the
        obstacle map: passing close to an obstacle's edge they would wear its voxels away.
        """
        depth = filter_depth(frame.depth_m, self.filters)
        points = replace(frame, depth_m=depth).points_W(
            self.sensor.min_range_m, self.sensor.max_range_m
        )
        report = self.occupancy.insert_points(points, frame.origin_W)
        changed = self.extractor.update(report.changed)
        if self.seen is not None:
            beyond = np.float32(self.sensor.max_range_m + 1.0)
            looked = np.where(np.isfinite(depth) & (depth > 0), depth, beyond).astype(np.float32)
            rays = replace(frame, depth_m=looked).points_W(self.sensor.min_range_m, math.inf)
            self.seen.insert_points(rays, frame.origin_W)
        return bool(changed)

    def local_boxes(
        self,
        centre_W: NDArray[np.float64],
        radius_m: float,
        bounds_min_W: NDArray[np.float64],
        bounds_max_W: NDArray[np.float64],
        unseen_pad_m: float,
        shadow_pad_m: float,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Corners (K, 3) [m, world ENU] of the obstacle boxes within ``radius_m`` of
        ``centre_W``; with a map of what was seen, each goes on ``unseen_pad_m`` up and down
        and ``shadow_pad_m`` behind its sides hidden from ``centre_W``, where the sensor has
        not looked (``outcrop.mapping.unseen_pad``)."""
        boxes = self.extractor.boxes(centre_W=centre_W, radius_m=radius_m)
        lo, hi = boxes.lo_W.copy(), boxes.hi_W.copy()
        if self.seen is not None:  # obstacles go on where a narrow sensor has not looked
            lo, hi = grow_into_unseen(
                lo, hi, self.seen, unseen_pad_m, bounds_min_W, bounds_max_W,
                centre_W, shadow_pad_m,
            )  # fmt: skip
        return lo, hi

    def is_unseen(self, points_W: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(N,) True where a point (N, 3) [m, world ENU] has not been looked at."""
        assert self.seen is not None
        return np.asarray(self.seen.query(points_W) == int(Occupancy.UNKNOWN))
