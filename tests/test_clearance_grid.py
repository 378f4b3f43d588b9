"""The clearance grid (planning/clearance_grid.py): proven edges, its coarse-to-fine
distances, statuses and validation, on walls with analytic distances."""

from __future__ import annotations

import numpy as np
import pytest

from outcrop.planning.box_geometry import BoxGeometry
from outcrop.planning.clearance_grid import GridConfig, _node_distances, plan_grid
from outcrop.planning.metrics import sample_path
from outcrop.planning.result import PlanStatus

BOUNDS = (np.array([0.0, 0.0, 0.0]), np.array([10.0, 8.0, 5.0]))
START, GOAL = np.array([1.5, 1.5, 1.5]), np.array([8.5, 6.5, 3.5])
M = 0.625  # centre distance: radius 0.35 m + clearance 0.3 m − half the 0.05 m tolerance


def wall(hole_y: tuple[float, float] | None, hole_z: tuple[float, float] = (2.0, 3.6)):
    """A wall x ∈ [4.5, 5.5] across the bounds, with a hole y ∈ hole_y, z ∈ hole_z [m]."""
    if hole_y is None:
        return np.array([[4.5, 0.0, 0.0]]), np.array([[5.5, 8.0, 5.0]])
    (y0, y1), (z0, z1) = hole_y, hole_z
    lo = [[4.5, 0.0, 0.0], [4.5, y1, 0.0], [4.5, y0, 0.0], [4.5, y0, z1]]
    hi = [[5.5, y0, 5.0], [5.5, 8.0, 5.0], [5.5, y1, z0], [5.5, y1, 5.0]]
    return np.array(lo), np.array(hi)


def exact(lo, hi):
    return BoxGeometry(lo, hi, reach_m=50.0).signed_distance  # exact within the bounds


def test_a_1_6_m_hole_is_found_and_every_segment_keeps_the_distance():
    dist = exact(*wall((1.0, 2.6)))  # 1.6 m × 1.6 m, far from the straight line
    r = plan_grid(dist, START, GOAL, *BOUNDS, M)
    assert r.status is PlanStatus.EXACT and r.planner == "grid"
    np.testing.assert_allclose(r.path_W[[0, -1]], [START, GOAL])
    assert dist(sample_path(r.path_W, 0.005)).min() >= M - 1e-9
    through = sample_path(r.path_W, 0.05)
    inside = through[(through[:, 0] > 4.5) & (through[:, 0] < 5.5)]
    assert len(inside) and np.all((inside[:, 1] > 1.0) & (inside[:, 1] < 2.6))


def test_a_closed_wall_and_a_too_narrow_hole_have_no_grid_path():
    assert plan_grid(exact(*wall(None)), START, GOAL, *BOUNDS, M).status is (
        PlanStatus.LOCAL_MINIMUM
    )
    narrow = plan_grid(exact(*wall((1.0, 2.2))), START, GOAL, *BOUNDS, M)  # 1.2 m < 2 M
    assert narrow.status is PlanStatus.LOCAL_MINIMUM
    assert "no grid path" in narrow.reason and len(narrow.path_W) == 1


def test_the_expansion_budget_ends_in_timeout():
    cfg = GridConfig(max_expansions=10)
    r = plan_grid(exact(*wall((1.0, 2.6))), START, GOAL, *BOUNDS, M, cfg)
    assert r.status is PlanStatus.TIMEOUT and "10 grid expansions" in r.reason


def test_the_chord_bound_holds_for_random_segments():
    # ends at least r from an obstacle point q: the segment passes √(r² − ℓ²/4) from it
    rng = np.random.default_rng(0)
    q = np.zeros(3)
    for _ in range(2000):
        a, b = rng.uniform(-1.0, 1.0, (2, 3))
        r = min(np.linalg.norm(a - q), np.linalg.norm(b - q))
        ell = np.linalg.norm(b - a)
        if ell > 2 * r:
            continue
        t = np.linspace(0.0, 1.0, 201)[:, None]
        closest = np.linalg.norm(a + t * (b - a) - q, axis=1).min()
        assert closest >= np.sqrt(r * r - ell * ell / 4) - 1e-9


@pytest.mark.parametrize("levels", [0, 1, 3, 5])
def test_coarse_to_fine_distances_decide_every_edge_as_the_exact_ones(levels):
    dist = exact(*wall((1.0, 2.6)))
    lo, cell = BOUNDS[0] + M, 0.25
    shape = (35, 27, 15)
    coarse = _node_distances(dist, lo, cell, shape, M, levels)
    grid = np.stack(np.meshgrid(*[lo[a] + cell * np.arange(shape[a]) for a in range(3)],
                                indexing="ij"), axis=-1)  # fmt: skip
    true = dist(grid.reshape(-1, 3)).reshape(shape)
    assert np.all(coarse <= true + 1e-12)  # lower bounds
    for k in (1.0, 2.0, 3.0):
        threshold = np.sqrt(M * M + k * cell * cell / 4)
        np.testing.assert_array_equal(coarse >= threshold, true >= threshold)


def test_the_grid_covers_only_the_obstacles_extent_and_the_ends():
    lo, hi = wall((1.0, 2.6))
    far = (BOUNDS[0] - 100.0, BOUNDS[1] + 100.0)  # a geofence far larger than the map
    calls = []

    def dist(points):
        calls.append(len(points))
        return exact(lo, hi)(points)

    r = plan_grid(dist, START, GOAL, *far, M, extent_W=(lo.min(axis=0), hi.max(axis=0)))
    assert r.is_exact
    assert sum(calls) < 50_000  # the geofence at 0.25 m would be 10⁸ nodes


def test_grid_config_validates():
    with pytest.raises(ValueError, match="cells_m"):
        GridConfig(cells_m=(0.5, 0.0))
    with pytest.raises(ValueError, match="cells_m"):
        GridConfig(cells_m=())
    with pytest.raises(ValueError, match="heuristic_weight"):
        GridConfig(heuristic_weight=0.5)
    with pytest.raises(ValueError, match="max_expansions"):
        GridConfig(max_expansions=0)
    with pytest.raises(ValueError, match="levels"):
        GridConfig(levels=-1)
