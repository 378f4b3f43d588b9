"""Obstacle extraction: the occupancy map → merged boxes, the planning field's sources.

Occupied voxels are merged into boxes per block of the map's change grid
(:class:`outcrop.mapping.boxes.BlockBoxes`), so after each insertion only the blocks that the
insertion changed are merged again.  Unknown space is handled as configured:

- ``"free"``: unknown space is assumed free (optimistic);
- ``"obstacle-in-range"`` (the default for planning): unknown space within the sensor's
  range of the vehicle is not assumed free — the sensor would have seen it free had it
  looked — so it becomes obstacle boxes too, on a coarser grid (``unknown_cell_m``);
  farther away unknown space is free, to be looked at when the vehicle gets there.  The
  cells around the vehicle itself (``keep_clear_m``) are never made obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.mapping.boxes import BlockBoxes, ijk_to_boxes
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import KEY_OFFSET, ChangedRegion, Occupancy

UNKNOWN_POLICIES = ("free", "obstacle-in-range")


@dataclass(frozen=True)
class ExtractionConfig:
    """How the map becomes obstacle boxes.

    Attributes
    ----------
    unknown : str
        ``"free"`` or ``"obstacle-in-range"`` (see the module docstring).
    sensor_range_m : float
        Range within which unknown space counts as obstacle [m].
    unknown_cell_m : float
        Cell edge of the unknown-space grid [m] (a multiple of the map resolution is best).
    keep_clear_m : float
        Radius around the vehicle never made an unknown obstacle [m].
    """

    unknown: str = "obstacle-in-range"
    sensor_range_m: float = 5.0
    unknown_cell_m: float = 0.4
    keep_clear_m: float = 1.0

    def __post_init__(self) -> None:
        if self.unknown not in UNKNOWN_POLICIES:
            raise ValueError(
                f"ExtractionConfig.unknown must be one of {UNKNOWN_POLICIES}, got {self.unknown!r}"
            )
        for name in ("sensor_range_m", "unknown_cell_m", "keep_clear_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ExtractionConfig.{name} must be finite and > 0, got {v!r}")


@dataclass(frozen=True, eq=False)
class ObstacleBoxes:
    """Boxes extracted around the vehicle.

    Attributes
    ----------
    lo_W, hi_W : (K, 3) float64, metres, world ENU
        All box corners: occupied boxes first, then unknown-space boxes.
    n_occupied : int
        How many of them come from occupied voxels.
    """

    lo_W: NDArray[np.float64]
    hi_W: NDArray[np.float64]
    n_occupied: int

    @property
    def n_unknown(self) -> int:
        return int(len(self.lo_W)) - self.n_occupied


class ObstacleExtractor:
    """Keeps the occupied boxes of an :class:`OccupancyMap` up to date, block by block.

    Parameters
    ----------
    occupancy : OccupancyMap
    config : ExtractionConfig, optional
    """

    def __init__(self, occupancy: OccupancyMap, config: ExtractionConfig | None = None) -> None:
        self.occupancy = occupancy
        self.config = config or ExtractionConfig()
        self._block_voxels = occupancy.config.change_block_voxels
        self._blocks = BlockBoxes(occupancy.resolution_m, self._block_voxels)
        self._origin_block = KEY_OFFSET // self._block_voxels
        self.update(None)

    def update(self, changed: ChangedRegion | None) -> int:
        """Merge again the blocks an insertion changed (all blocks when ``changed`` is None).

        Returns the number of blocks merged.
        """
        ijk = self.occupancy.occupied_keys() - KEY_OFFSET
        if changed is None:
            blocks = self._blocks.blocks_of(ijk)
            self._blocks = BlockBoxes(self.occupancy.resolution_m, self._block_voxels)
        elif changed.is_empty:
            return 0
        else:
            blocks = changed.blocks - self._origin_block
        if len(blocks) == 0:
            return 0
        self._blocks.update(blocks, _in_blocks(ijk, blocks, self._block_voxels))
        return int(len(blocks))

    def boxes(
        self, centre_W: ArrayLike | None = None, radius_m: float | None = None
    ) -> ObstacleBoxes:
        """Obstacle boxes (all, or within ``radius_m`` of ``centre_W``), unknown space added
        around ``centre_W`` when the policy is ``obstacle-in-range``."""
        lo, hi = self._blocks.boxes(centre_W, radius_m)
        n_occupied = len(lo)
        if self.config.unknown == "obstacle-in-range" and centre_W is not None:
            ulo, uhi = self.unknown_boxes(centre_W)
            lo, hi = np.vstack([lo, ulo]), np.vstack([hi, uhi])
        return ObstacleBoxes(lo, hi, n_occupied)

    def unknown_boxes(self, centre_W: ArrayLike) -> tuple[NDArray, NDArray]:
        """Boxes of the unknown cells within the sensor range of ``centre_W``."""
        cfg = self.config
        c = np.asarray(centre_W, dtype=np.float64).reshape(3)
        cell = cfg.unknown_cell_m
        n = int(math.ceil(cfg.sensor_range_m / cell))
        base = np.floor(c / cell).astype(np.int64)
        offsets = np.stack(np.meshgrid(*[np.arange(-n, n + 1)] * 3, indexing="ij"), -1).reshape(
            -1, 3
        )
        ijk = base + offsets
        centres = (ijk + 0.5) * cell
        dist = np.linalg.norm(centres - c, axis=1)
        ijk, centres = ijk[dist <= cfg.sensor_range_m], centres[dist <= cfg.sensor_range_m]
        far = np.linalg.norm(centres - c, axis=1) > cfg.keep_clear_m + cell
        ijk, centres = ijk[far], centres[far]
        unknown = self.occupancy.query(centres) == int(Occupancy.UNKNOWN)
        return ijk_to_boxes(ijk[unknown], cell)

    @property
    def n_boxes(self) -> int:
        return self._blocks.n_boxes


def _in_blocks(ijk: NDArray[np.int64], blocks: NDArray[np.int64], block_voxels: int) -> NDArray:
    """The voxels of ``ijk`` that lie in one of ``blocks``."""
    if len(ijk) == 0:
        return ijk
    owner = np.floor_divide(ijk, block_voxels)
    lo = np.minimum(owner.min(axis=0), blocks.min(axis=0))
    span = np.maximum(owner.max(axis=0), blocks.max(axis=0)) - lo + 1

    def pack(b: NDArray[np.int64]) -> NDArray[np.int64]:
        b = b - lo
        return (b[:, 0] * span[1] + b[:, 1]) * span[2] + b[:, 2]

    return ijk[np.isin(pack(owner), pack(blocks))]
