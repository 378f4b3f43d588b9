"""Path metrics: the thesis's Table 5 and the clearance / length figures of the project.

Table 5 of the thesis compares planners by convergence, the number of regions of unstable
oscillation, the largest change of direction between consecutive segments and the number
of direction changes above 30°.  Clearance is always measured against the true geometry
(a signed-distance function), never the potential field.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class PathMetrics:
    """Figures of one path.

    Attributes
    ----------
    length_m : float
    min_clearance_m : float
        Smallest distance from the vehicle surface (centre distance − radius) to the true
        geometry along the whole path, sampled every ``sample_m`` [m]; negative = collision.
    max_turn_deg : float
        Largest change of direction between consecutive segments [deg].
    turns_over_30deg : int
    oscillation_regions : int
        Runs of at least three consecutive turns over 10° that alternate in direction.
    """

    length_m: float
    min_clearance_m: float
    max_turn_deg: float
    turns_over_30deg: int
    oscillation_regions: int

    @property
    def is_collision_free(self) -> bool:
        return self.min_clearance_m >= 0.0


def path_length(path_W: NDArray[np.float64]) -> float:
    """Sum of segment lengths of an (N, 3) path [m]."""
    if len(path_W) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(path_W, axis=0), axis=1).sum())


def sample_path(path_W: NDArray[np.float64], spacing_m: float) -> NDArray[np.float64]:
    """Points along the polyline at most ``spacing_m`` apart, vertices included, (M, 3)."""
    if len(path_W) < 2:
        return np.asarray(path_W, dtype=np.float64).reshape(-1, 3)
    pieces = []
    for a, b in zip(path_W[:-1], path_W[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing_m)))
        pieces.append(a + np.linspace(0.0, 1.0, n, endpoint=False)[:, None] * (b - a))
    pieces.append(path_W[-1:])
    return np.vstack(pieces)


def turn_angles_deg(path_W: NDArray[np.float64]) -> NDArray[np.float64]:
    """Change of direction at each interior vertex [deg], zero-length segments skipped."""
    seg = np.diff(np.asarray(path_W, dtype=np.float64), axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    seg = seg[lengths > 1e-9] / lengths[lengths > 1e-9, None]
    if len(seg) < 2:
        return np.zeros(0)
    cos = np.clip(np.sum(seg[:-1] * seg[1:], axis=1), -1.0, 1.0)
    return np.degrees(np.arccos(cos))


def oscillation_regions(path_W: NDArray[np.float64], min_turn_deg: float = 10.0) -> int:
    """Runs of >= 3 consecutive turns over ``min_turn_deg`` whose turning sense alternates."""
    seg = np.diff(np.asarray(path_W, dtype=np.float64), axis=0)
    seg = seg[np.linalg.norm(seg, axis=1) > 1e-9]
    if len(seg) < 3:
        return 0
    axes = np.cross(seg[:-1], seg[1:])
    angles = turn_angles_deg(path_W)
    regions, run = 0, 0
    for i in range(1, len(axes)):
        zigzag = (
            angles[i] > min_turn_deg
            and angles[i - 1] > min_turn_deg
            and float(np.dot(axes[i], axes[i - 1])) < 0.0
        )
        run = run + 1 if zigzag else 0
        if run == 2:  # three consecutive sharp turns, alternating sense
            regions += 1
    return regions


def path_metrics(
    path_W: NDArray[np.float64],
    signed_distance: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    vehicle_radius_m: float,
    sample_m: float = 0.05,
) -> PathMetrics:
    """Length, true clearance and the Table 5 figures of a path.

    Parameters
    ----------
    path_W : (N, 3) float64, metres, world ENU
    signed_distance : callable (M, 3) -> (M,)
        True distance to the obstacle surfaces [m], negative inside.
    vehicle_radius_m : float
    sample_m : float
        Spacing of the clearance samples along the path [m].
    """
    path = np.asarray(path_W, dtype=np.float64).reshape(-1, 3)
    if len(path) == 0:
        return PathMetrics(0.0, float("nan"), 0.0, 0, 0)
    clearance = float(np.min(signed_distance(sample_path(path, sample_m)))) - vehicle_radius_m
    turns = turn_angles_deg(path)
    return PathMetrics(
        length_m=path_length(path),
        min_clearance_m=clearance,
        max_turn_deg=float(turns.max()) if len(turns) else 0.0,
        turns_over_30deg=int(np.sum(turns > 30.0)),
        oscillation_regions=oscillation_regions(path),
    )
