"""Tests of the OMPL adapter on synthetic scenes with analytic clearance functions.

The scenes are plain numpy signed distances (1-Lipschitz, as the planner assumes):
vertical capped cylinders over a ground plane, boxes (a wall with a window) and a hollow
sphere around the goal.  Every run is seeded and ends on a validity-check budget.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
from numpy.typing import NDArray

from outcrop.planning.ompl_planner import PLANNER_NAMES, OmplConfig, plan_ompl
from outcrop.planning.result import PlanStatus
from outcrop.planning.validity import segment_points

MIN_CLEARANCE_M = 0.5


# -- scenes -----------------------------------------------------------------------------
def pillars_fn(
    centres_xy: NDArray[np.float64], radii: NDArray[np.float64], heights: NDArray[np.float64]
):
    """Signed distance to vertical cylinders standing on z = 0, and to the ground plane."""

    def fn(points: NDArray[np.float64]) -> NDArray[np.float64]:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        q_r = np.hypot(p[:, :1] - centres_xy[:, 0], p[:, 1:2] - centres_xy[:, 1]) - radii
        q_z = np.abs(p[:, 2:3] - heights / 2) - heights / 2
        outside = np.hypot(np.maximum(q_r, 0.0), np.maximum(q_z, 0.0))
        inside = np.minimum(np.maximum(q_r, q_z), 0.0)
        return np.minimum((outside + inside).min(axis=1), p[:, 2])

    return fn


def boxes_fn(lo: list[list[float]], hi: list[list[float]]):
    """Signed distance to a union of axis-aligned boxes."""
    centre = (np.asarray(lo) + np.asarray(hi)) / 2
    half = (np.asarray(hi) - np.asarray(lo)) / 2

    def fn(points: NDArray[np.float64]) -> NDArray[np.float64]:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        q = np.abs(p[:, None, :] - centre) - half
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=2)
        inside = np.minimum(q.max(axis=2), 0.0)
        return (outside + inside).min(axis=1)

    return fn


def point_version(fn):
    """The single-point signature plan_ompl accepts as ``point_clearance_fn``."""
    return lambda x, y, z: float(fn(np.array([[x, y, z]]))[0])


@pytest.fixture(scope="module")
def forest() -> dict:
    """20 m x 20 m x 6 m with 12 pillars, none near the start (1, 10, 1.5) or goal (19, 10, 1.5)."""
    rng = np.random.default_rng(0)
    start, goal = np.array([1.0, 10.0, 1.5]), np.array([19.0, 10.0, 1.5])
    centres: list[NDArray[np.float64]] = []
    radii: list[float] = []
    while len(centres) < 12:
        c, r = rng.uniform(2.0, 18.0, 2), float(rng.uniform(0.3, 0.8))
        if min(np.linalg.norm(c - start[:2]), np.linalg.norm(c - goal[:2])) < r + 2.0:
            continue
        if any(np.linalg.norm(c - o) < r + ro + 1.0 for o, ro in zip(centres, radii, strict=True)):
            continue
        centres.append(c)
        radii.append(r)
    # one pillar on the straight line so that the planner has to go around it
    centres[0], radii[0] = np.array([10.0, 10.0]), 0.8
    fn = pillars_fn(np.array(centres), np.array(radii), rng.uniform(3.0, 7.0, 12))
    return dict(start=start, goal=goal, lo=np.zeros(3), hi=np.array([20.0, 20.0, 6.0]), fn=fn)


@pytest.fixture(scope="module")
def window() -> dict:
    """A floor-to-ceiling wall at x = 7.5 m with one 2 m x 2 m window centred at y = 6, z = 3."""
    big = 10.0
    lo = [[7.35, -big, -big], [7.35, 7.0, -big], [7.35, 5.0, -big], [7.35, 5.0, 4.0]]
    hi = [[7.65, 5.0, big], [7.65, big, big], [7.65, 7.0, 2.0], [7.65, 7.0, big]]
    return dict(
        start=np.array([2.0, 2.0, 1.5]),
        goal=np.array([13.0, 8.0, 4.0]),
        lo=np.zeros(3),
        hi=np.array([15.0, 10.0, 6.0]),
        fn=boxes_fn(lo, hi),
    )


def plan(scene: dict, config: OmplConfig = OmplConfig(), point: bool = False):  # noqa: B008
    return plan_ompl(
        scene["start"],
        scene["goal"],
        scene["lo"],
        scene["hi"],
        scene["fn"],
        MIN_CLEARANCE_M,
        config,
        point_clearance_fn=point_version(scene["fn"]) if point else None,
    )


def assert_valid_path(scene: dict, path_W: NDArray[np.float64], resolution_m: float) -> None:
    """Every segment point at resolution_m is inside the bounds and clear by MIN_CLEARANCE_M."""
    assert path_W.ndim == 2 and path_W.shape[1] == 3 and path_W.shape[0] >= 2
    np.testing.assert_array_equal(path_W[0], scene["start"])
    np.testing.assert_array_equal(path_W[-1], scene["goal"])
    for a, b in zip(path_W[:-1], path_W[1:], strict=True):
        pts = segment_points(a, b, resolution_m)
        assert np.all(np.linalg.norm(np.diff(pts, axis=0), axis=1) <= resolution_m + 1e-12)
        assert np.all(pts >= scene["lo"]) and np.all(pts <= scene["hi"])
        assert np.all(scene["fn"](pts) >= MIN_CLEARANCE_M), f"segment {a} -> {b} collides"


# -- exact paths --------------------------------------------------------------------------
@pytest.mark.parametrize("point", [False, True], ids=["vectorised", "point-fn"])
@pytest.mark.parametrize("planner", PLANNER_NAMES)
def test_forest_gives_a_valid_exact_path(forest, planner, point):
    config = OmplConfig(planner=planner, max_checks=1500, seed=3)
    result = plan(forest, config, point=point)
    assert result.status is PlanStatus.EXACT, result.reason
    assert result.is_exact and result.reason is None
    assert result.planner == planner
    assert result.iterations > 0 and result.time_ms > 0
    assert_valid_path(forest, result.path_W, config.resolution_m)
    straight = np.linalg.norm(forest["goal"] - forest["start"])
    assert np.linalg.norm(np.diff(result.path_W, axis=0), axis=1).sum() < 1.2 * straight


@pytest.mark.parametrize(
    "config",
    [
        OmplConfig(seed=1),
        OmplConfig(seed=2, resolution_m=0.05),
        OmplConfig(seed=1, assume_lipschitz=False),
        OmplConfig(seed=4, simplify=False),
    ],
    ids=["default", "fine-resolution", "no-lipschitz", "unsimplified"],
)
def test_window_paths_are_valid_along_every_segment(window, config):
    result = plan(window, config)
    assert result.status is PlanStatus.EXACT, result.reason
    assert_valid_path(window, result.path_W, config.resolution_m)
    crossing = np.flatnonzero(np.diff(np.sign(result.path_W[:, 0] - 7.5)))
    assert crossing.size >= 1  # it goes through the wall's window, there is no other way


def test_lipschitz_shortcuts_give_the_same_answers_as_checking_every_point(window):
    # Same seed, same validity answers => OMPL takes the same path, whichever way the
    # segment checks are computed (point march, two-pass batch, every point).
    config = OmplConfig(seed=5)
    batch = plan(window, config)
    march = plan(window, config, point=True)
    dense = plan(window, OmplConfig(seed=5, assume_lipschitz=False))
    assert batch.status is PlanStatus.EXACT
    np.testing.assert_array_equal(batch.path_W, march.path_W)
    np.testing.assert_array_equal(batch.path_W, dense.path_W)
    assert batch.iterations == march.iterations == dense.iterations


def test_free_straight_line_is_returned_without_planning():
    def free(points):
        return np.full(np.asarray(points).reshape(-1, 3).shape[0], 2.0)

    result = plan_ompl([1, 1, 1], [9, 8, 2], np.zeros(3), np.full(3, 10.0), free, 0.5)
    assert result.status is PlanStatus.EXACT
    np.testing.assert_array_equal(result.path_W, [[1, 1, 1], [9, 8, 2]])
    assert result.iterations == 1


# -- determinism ----------------------------------------------------------------------------
@pytest.mark.parametrize("planner", PLANNER_NAMES)
def test_same_seed_gives_the_same_path_in_one_process(window, planner):
    config = OmplConfig(planner=planner, seed=11, max_checks=1500)
    first = plan(window, config)
    other = plan(window, OmplConfig(planner=planner, seed=12, max_checks=1500))
    again = plan(window, config)
    assert first.status is PlanStatus.EXACT
    np.testing.assert_array_equal(first.path_W, again.path_W)
    assert first.iterations == again.iterations
    assert not np.array_equal(first.path_W, other.path_W)  # the seed does reach OMPL


# -- failures -------------------------------------------------------------------------------
def test_start_in_collision(forest):
    scene = dict(forest, start=np.array([10.0, 10.0, 1.0]))  # inside the centre pillar
    result = plan(scene)
    assert result.status is PlanStatus.START_IN_COLLISION
    assert result.path_W.shape == (0, 3)
    assert result.reason is not None
    assert "start clearance -0.800 m < required 0.500 m" in result.reason


def test_goal_in_collision(forest):
    scene = dict(forest, goal=np.array([19.0, 10.0, 0.2]))  # 0.2 m above the ground
    result = plan(scene)
    assert result.status is PlanStatus.GOAL_IN_COLLISION
    assert result.reason is not None and "goal clearance 0.200 m < required" in result.reason


def test_start_outside_bounds(forest):
    result = plan(dict(forest, start=np.array([-1.0, 10.0, 1.5])))
    assert result.status is PlanStatus.START_IN_COLLISION
    assert result.reason is not None and "outside the bounds" in result.reason


def test_enclosed_goal_is_not_exact():
    goal = np.array([7.0, 5.0, 3.0])

    def shell(points):  # hollow sphere (radius 2 m, 0.4 m thick) around the goal
        r = np.linalg.norm(np.asarray(points).reshape(-1, 3) - goal, axis=1)
        return np.abs(r - 2.0) - 0.2

    result = plan_ompl(
        [1.0, 1.0, 1.0],
        goal,
        np.zeros(3),
        np.array([10.0, 10.0, 6.0]),
        shell,
        0.3,
        OmplConfig(max_checks=800, seed=2),
    )
    assert result.status in (PlanStatus.APPROXIMATE, PlanStatus.TIMEOUT)
    assert not result.is_exact
    assert result.reason is not None and "800 validity checks" in result.reason
    if result.status is PlanStatus.APPROXIMATE:
        assert np.linalg.norm(result.path_W[-1] - goal) > 1.5


def test_non_lipschitz_clearance_is_caught_by_the_recheck():
    # A wall with no window, its distance scaled by 10: the march "proves" points across
    # the wall; the batched re-check at resolution_m rejects the path.
    wall = boxes_fn([[4.9, -10.0, -10.0]], [[5.1, 20.0, 20.0]])

    def steep(points):
        return 10.0 * wall(points)

    args = ([1.0, 5.0, 2.0], [9.0, 5.0, 2.0], np.zeros(3), np.array([10.0, 10.0, 5.0]), steep, 0.5)
    result = plan_ompl(*args, OmplConfig(max_checks=300))
    assert result.status is PlanStatus.INVALID_SCENE
    assert result.reason is not None and "assume_lipschitz=False" in result.reason
    honest = plan_ompl(*args, OmplConfig(max_checks=300, assume_lipschitz=False))
    assert not honest.is_exact


def test_error_in_clearance_fn_propagates(forest):
    calls = [0]

    def failing(x, y, z):
        calls[0] += 1
        if calls[0] > 20:
            raise RuntimeError("distance field unavailable")
        return float(forest["fn"](np.array([[x, y, z]]))[0])

    with pytest.raises(RuntimeError, match="distance field unavailable"):
        plan_ompl(
            forest["start"],
            forest["goal"],
            forest["lo"],
            forest["hi"],
            forest["fn"],
            MIN_CLEARANCE_M,
            point_clearance_fn=failing,
        )


# -- validation -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(planner="prm"), "planner must be one of rrt-connect, informed-rrt-star"),
        (dict(max_checks=0), "max_checks must be >= 1"),
        (dict(max_checks=10.5), "max_checks must be an int"),
        (dict(time_limit_s=0.0), "time_limit_s must be finite and > 0"),
        (dict(seed=-1), r"seed must be in \[0, 2\*\*31 - 1\)"),
        (dict(resolution_m=float("nan")), "resolution_m must be finite and > 0"),
        (dict(range_m=-2.0), "range_m must be None or finite and > 0"),
    ],
)
def test_invalid_config_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        OmplConfig(**kwargs)


def test_invalid_inputs_raise(forest):
    s, g, lo, hi, fn = (forest[k] for k in ("start", "goal", "lo", "hi", "fn"))
    with pytest.raises(ValueError, match=r"start_W must be a finite array of shape \(3,\)"):
        plan_ompl(s[:2], g, lo, hi, fn, 0.5)
    with pytest.raises(ValueError, match="bounds_min_W must be < bounds_max_W"):
        plan_ompl(s, g, hi, lo, fn, 0.5)
    with pytest.raises(ValueError, match="min_clearance_m must be finite and >= 0"):
        plan_ompl(s, g, lo, hi, fn, -0.1)
    with pytest.raises(ValueError, match=r"clearance_fn must map \(N, 3\) points to shape"):
        plan_ompl(s, g, lo, hi, lambda p: fn(p)[:, None], 0.5)
    with pytest.raises(ValueError, match="point_clearance_fn gives"):
        plan_ompl(s, g, lo, hi, fn, 0.5, point_clearance_fn=lambda x, y, z: 0.0)


def test_segment_points_cover_the_segment_at_the_resolution():
    pts = segment_points([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.3)
    np.testing.assert_allclose(pts[:, 0], [0.0, 0.25, 0.5, 0.75, 1.0])
    assert segment_points([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], 0.1).shape == (2, 3)


def test_no_nanobind_leak_report_at_exit():
    script = textwrap.dedent("""
        import numpy as np
        from outcrop.planning.ompl_planner import OmplConfig, plan_ompl

        def fn(p):
            p = np.asarray(p).reshape(-1, 3)
            return np.hypot(p[:, 0] - 5.0, p[:, 1] - 5.0) - 1.0

        r = plan_ompl([1, 5, 1], [9, 5, 1], [0, 0, 0], [10, 10, 3], fn, 0.3,
                      OmplConfig(max_checks=2000))
        print(r.status.name)
    """)
    done = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=str(__import__("pathlib").Path(__file__).parents[1]),
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "EXACT"
    assert "leak" not in done.stderr and done.stderr.strip() == ""
