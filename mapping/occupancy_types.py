"""Parameters, states and reports of the occupancy map (``outcrop.mapping.occupancy``).

Plain dataclasses and key conversions, no octomap: ``MappingConfig`` (validated on
construction, physical units), the three voxel states, and the typed results of
insertions, crops and size queries. Metric arrays are in the world (ENU) frame, metres;
voxel keys are OctoMap's integer addresses, ``floor(x / resolution_m) + 32768``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from outcrop.mapping import packed_keys as pk

Float64Array = npt.NDArray[np.float64]
Int64Array = npt.NDArray[np.int64]

KEY_OFFSET = pk.KEY_OFFSET


class Occupancy(IntEnum):
    """State of a voxel. Unknown (never observed, or forgotten by a crop) is not free."""

    FREE = 0
    OCCUPIED = 1
    UNKNOWN = 2


class MapFileError(OSError):
    """An OctoMap file could not be read or written; the message names the file."""


def is_number(x: object) -> bool:
    """True for an int or float that is not a bool."""
    return isinstance(x, (int, float)) and not isinstance(x, bool)


@dataclass(frozen=True)
class MappingConfig:
    """Parameters of the occupancy map, in physical units; validated on construction.

    Attributes
    ----------
    resolution_m : float
        Voxel edge [m], in [0.001, 10].
    max_range_m : float
        Beams longer than this [m] are cut: free space up to it, no occupied endpoint.
        ``math.inf`` integrates whole beams.
    prob_hit, prob_miss : float
        Sensor model: probability that a voxel is occupied given a hit (> 0.5) or a miss
        (< 0.5) in it.
    clamping_min, clamping_max : float
        Occupancy probabilities at which a voxel's belief stops moving, so that the map
        stays able to change (0 < min < threshold < max < 1).
    occupancy_threshold : float
        Probability at or above which a voxel is OCCUPIED (else FREE).
    keep_half_size_m : float or None
        If set, the map keeps only the cube of this half-size [m] around the sensor and
        forgets the rest (bounded memory over long flights): ``insert_points`` crops when
        the sensor has moved ``recrop_distance_m`` from the last crop centre. Must be at
        least ``max_range_m``, so that nothing just seen is forgotten.
    recrop_distance_m : float
        Sensor displacement [m] that triggers a new crop (only with ``keep_half_size_m``).
    change_block_voxels : int
        Edge, in voxels, of the coarse blocks reported by ``ChangedRegion`` (power of two).
    ray_to_voxel_centre : bool
        The fast path traces one ray per endpoint voxel, to the first point that fell in
        it (False: identical to OctoMap when every voxel holds one point, as with sparse
        sensors) or to its centre (True).
    sync_octree_every_scan : bool
        Write each scan's updates into the OctoMap tree at once (True), or only when the
        tree is read: ``save``, ``crop``, ``prune``, ``stats``, ``occupied_voxels``,
        ``bounds_W``, plain insertion (False, faster: a voxel updated by several scans is
        written once). Queries never wait for it: they read the index.
    """

    resolution_m: float = 0.1
    max_range_m: float = 5.0
    prob_hit: float = 0.7
    prob_miss: float = 0.4
    clamping_min: float = 0.1192
    clamping_max: float = 0.971
    occupancy_threshold: float = 0.5
    keep_half_size_m: float | None = None
    recrop_distance_m: float = 1.0
    change_block_voxels: int = 8
    ray_to_voxel_centre: bool = False
    sync_octree_every_scan: bool = False

    def __post_init__(self) -> None:
        for name in ("resolution_m", "max_range_m", "prob_hit", "prob_miss", "clamping_min",
                     "clamping_max", "occupancy_threshold", "recrop_distance_m"):
            value = getattr(self, name)
            if not is_number(value) or math.isnan(value):
                raise ValueError(f"{name} must be a number, got {value!r}")
        if not 0.001 <= self.resolution_m <= 10.0:
            raise ValueError(f"resolution_m must be in [0.001, 10] m, got {self.resolution_m}")
        if not self.max_range_m > 0.0:
            raise ValueError(f"max_range_m must be > 0 (inf = unlimited), got {self.max_range_m}")
        if not 0.5 < self.prob_hit < 1.0:
            raise ValueError(f"prob_hit must be in (0.5, 1), got {self.prob_hit}")
        if not 0.0 < self.prob_miss < 0.5:
            raise ValueError(f"prob_miss must be in (0, 0.5), got {self.prob_miss}")
        if not 0.0 < self.clamping_min < self.occupancy_threshold < self.clamping_max < 1.0:
            raise ValueError(
                "need 0 < clamping_min < occupancy_threshold < clamping_max < 1, got "
                f"{self.clamping_min}, {self.occupancy_threshold}, {self.clamping_max}"
            )
        if self.keep_half_size_m is not None:
            keep = self.keep_half_size_m
            if not is_number(keep) or not math.isfinite(keep) or keep <= 0.0:
                raise ValueError(f"keep_half_size_m must be a finite number > 0, got {keep!r}")
            if keep < self.max_range_m:
                raise ValueError(
                    f"keep_half_size_m ({keep} m) must be >= max_range_m "
                    f"({self.max_range_m} m): the map would forget what it just saw"
                )
            if not 0.0 < self.recrop_distance_m < keep:
                raise ValueError(
                    f"recrop_distance_m must be in (0, keep_half_size_m={keep}) m, "
                    f"got {self.recrop_distance_m}"
                )
        b = self.change_block_voxels
        if not isinstance(b, int) or isinstance(b, bool) or b < 1 or b > 1 << 15 or b & (b - 1):
            raise ValueError(f"change_block_voxels must be a power of two in [1, 32768], got {b!r}")
        for flag in ("ray_to_voxel_centre", "sync_octree_every_scan"):
            if not isinstance(getattr(self, flag), bool):
                raise ValueError(f"{flag} must be a bool, got {getattr(self, flag)!r}")


@dataclass(frozen=True, eq=False)
class ChangedRegion:
    """Where one insertion changed voxel states (FREE / OCCUPIED / UNKNOWN).

    Attributes
    ----------
    keys : (C, 3) int64
        Voxel keys whose state changed (empty when ``exact`` is False: not known).
    key_min, key_max : (3,) int64
        Inclusive bounding box of those keys; meaningless when ``is_empty``.
    blocks : (B, 3) int64
        Indices ``key // block_voxels`` of the coarse blocks holding changed voxels; after a
        keep-region crop (``InsertionReport.cropped``) also the blocks whose occupied
        voxels the crop forgot (their voxels are not in ``keys``).
    block_voxels : int
        Block edge in voxels.
    resolution_m : float
        Voxel edge [m].
    exact : bool
        True when the region is exactly the changed voxels (fast path); False when it is
        a conservative cover (plain OctoMap insertion: the bounding box of the beams).
    """

    keys: Int64Array
    key_min: Int64Array
    key_max: Int64Array
    blocks: Int64Array
    block_voxels: int
    resolution_m: float
    exact: bool

    @property
    def is_empty(self) -> bool:
        """True when no voxel changed state."""
        return bool(self.blocks.shape[0] == 0)

    @property
    def box_min_W(self) -> Float64Array:
        """(3,) float64 [m]: lower corner of the key bounding box, world frame."""
        return (self.key_min - KEY_OFFSET).astype(np.float64) * self.resolution_m

    @property
    def box_max_W(self) -> Float64Array:
        """(3,) float64 [m]: upper corner of the key bounding box, world frame."""
        return (self.key_max - KEY_OFFSET + 1).astype(np.float64) * self.resolution_m

    def block_boxes_W(self) -> tuple[Float64Array, Float64Array]:
        """Corners of every changed block: (mins (B, 3), maxs (B, 3)) float64 [m], world."""
        edge = self.block_voxels * self.resolution_m
        lo = (self.blocks * self.block_voxels - KEY_OFFSET).astype(np.float64) * self.resolution_m
        return lo, lo + edge


@dataclass(frozen=True)
class InsertionReport:
    """What one insertion did.

    ``n_occupied_updates`` / ``n_free_updates`` count the hits and misses applied to the
    map; ``n_skipped_updates`` the no-op updates of voxels already clamped (fast path only);
    ``n_rays`` the beams traced (fast path: one per distinct endpoint voxel; plain: one
    per point). ``cropped`` tells that the keep region was applied after this insertion:
    everything outside it is UNKNOWN now and ``changed.blocks`` includes the blocks whose
    occupied voxels it forgot.
    """

    n_points: int
    n_ignored: int
    n_rays: int
    n_occupied_updates: int
    n_free_updates: int
    n_skipped_updates: int
    changed: ChangedRegion
    cropped: bool = False


@dataclass(frozen=True)
class CropReport:
    """Outcome of ``OccupancyMap.crop``.

    Attributes
    ----------
    n_deleted_nodes, n_leaves_before, n_leaves_after : int
    forgotten_occupied_blocks : (B, 3) int64
        Change blocks (``key // change_block_voxels``) that held occupied voxels the crop
        forgot: where obstacles must be dropped. Everything outside the kept cube is
        UNKNOWN now (free voxels forgotten are not listed).
    """

    n_deleted_nodes: int
    n_leaves_before: int
    n_leaves_after: int
    forgotten_occupied_blocks: Int64Array = field(
        default_factory=lambda: np.zeros((0, 3), dtype=np.int64))


@dataclass(frozen=True)
class MapStats:
    """Size of the map. Leaves: OctoMap leaves (a pruned leaf spans several voxels)."""

    n_nodes: int
    n_leaves: int
    n_occupied_leaves: int
    n_free_leaves: int
    octree_bytes: int
    index_bytes: int
    index_entries: int
    scratch_bytes: int

    @property
    def memory_bytes(self) -> int:
        """Octree, index and scratch buffers of the fast path [bytes]."""
        return self.octree_bytes + self.index_bytes + self.scratch_bytes


# ------------------------------------------------------------------ keys and checks


def check_points(points_W: object, name: str = "points_W") -> Float64Array:
    """``points_W`` as a C-contiguous (N, 3) float64 array; ValueError quoting its shape."""
    arr = np.asarray(points_W, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    return np.ascontiguousarray(arr)


def check_vector(v: object, name: str) -> Float64Array:
    """``v`` as a finite (3,) float64 array; ValueError quoting what was received."""
    arr = np.asarray(v, dtype=np.float64)
    if arr.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return np.ascontiguousarray(arr)


def coords_to_keys(points_W: npt.ArrayLike, resolution_m: float) -> Int64Array:
    """OctoMap keys of the voxels holding some points.

    Parameters
    ----------
    points_W : (N, 3) float, metres, world frame
    resolution_m : float, voxel edge [m]

    Returns
    -------
    (N, 3) int64 keys, ``floor(x / resolution_m) + 32768`` (coordinates rounded to float32
    first, as OctoMap does). Raises ``ValueError`` for a point outside the key range.
    """
    p = check_points(points_W).astype(np.float32).astype(np.float64)
    keys = np.floor(p * (1.0 / resolution_m)).astype(np.int64) + KEY_OFFSET
    if keys.size and (keys.min() < 0 or keys.max() >= pk.KEY_LIMIT):
        raise ValueError(
            f"points outside the key range of ±{KEY_OFFSET * resolution_m:g} m at "
            f"resolution {resolution_m} m"
        )
    return keys


def keys_to_coords(keys: npt.ArrayLike, resolution_m: float) -> Float64Array:
    """Centres of voxels: keys (N, 3) int -> (N, 3) float64 [m], world frame."""
    k = np.asarray(keys, dtype=np.int64)
    if k.ndim != 2 or k.shape[1] != 3:
        raise ValueError(f"keys must have shape (N, 3), got {k.shape}")
    return ((k - KEY_OFFSET).astype(np.float64) + 0.5) * resolution_m
