"""The replanning job: the clearance floor, goals too close to rock, the approach to them."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from outcrop.flight.replan import Snapshot, clearance_levels, extruded, plan_snapshot
from outcrop.planning.box_geometry import BoxGeometry, BoxProblem
from outcrop.planning.metrics import sample_path
from outcrop.planning.ompl_planner import OmplConfig
from outcrop.planning.planner import PlannerConfig

RADIUS_M = 0.35
LO, HI = np.array([0.0, 0.0, 0.0]), np.array([10.0, 6.0, 4.0])


def wall_with_opening(width_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A wall at x ∈ [5, 5.4] across the bounds, one square opening of ``width_m`` about
    (y, z) = (3, 2)."""
    y0, y1, z0, z1 = 3 - width_m / 2, 3 + width_m / 2, 2 - width_m / 2, 2 + width_m / 2
    lo = [[5, 0, 0], [5, y1, 0], [5, y0, 0], [5, y0, z1]]
    hi = [[5.4, y0, 4], [5.4, 6, 4], [5.4, y1, z0], [5.4, y1, 4]]
    return np.array(lo, dtype=float), np.array(hi, dtype=float)


def snapshot(
    boxes: tuple[np.ndarray, np.ndarray], start: list, goal: list, wanted_m: float = 0.5
) -> Snapshot:
    problem = BoxProblem(
        LO, HI, np.array(start, float), np.array(goal, float), RADIUS_M,
        BoxGeometry(*boxes, reach_m=RADIUS_M + wanted_m + 1.0),
    )  # fmt: skip
    planner = PlannerConfig(clearance_m=wanted_m, ompl=OmplConfig(seed=3))
    around = replace(planner, fallback_restarts=1, ompl=replace(planner.ompl, max_checks=3000))
    return Snapshot(problem, False, planner, around, 0.2)


def test_levels_run_from_the_wanted_clearance_to_the_floor_in_small_steps() -> None:
    np.testing.assert_allclose(clearance_levels(0.5, 0.2), [0.5, 0.35, 0.2])
    np.testing.assert_allclose(clearance_levels(0.5, 0.5), [0.5])
    levels = clearance_levels(0.8, 0.0)
    assert levels[0] == 0.8 and levels[-1] == 0.0 and np.all(-np.diff(levels) <= 0.15 + 1e-9)


def test_an_opening_too_narrow_for_the_wanted_clearance_is_passed_at_a_lower_one() -> None:
    snap = snapshot(wall_with_opening(1.4), [1.5, 2.0, 1.5], [8.5, 4.0, 2.5])
    job = plan_snapshot(snap)
    assert job.outcome.is_success, job.outcome.result.reason
    assert 0.2 <= job.clearance_m < 0.5 and job.goal_note is None
    inside = sample_path(job.outcome.result.path_W, 0.02)
    inside = inside[(inside[:, 0] >= 5.0) & (inside[:, 0] <= 5.4)]
    assert len(inside) and np.all(np.abs(inside[:, 1:] - [3.0, 2.0]) < 0.7)  # through it
    wide = plan_snapshot(snapshot(wall_with_opening(2.4), [1.5, 2.0, 1.5], [8.5, 4.0, 2.5]))
    assert wide.outcome.is_success and wide.clearance_m == 0.5  # where it fits, the wanted one


def test_a_path_is_planned_with_the_tracking_margin_where_it_fits() -> None:
    margin = 0.15
    wide = replace(snapshot(wall_with_opening(2.4), [1.5, 2.0, 1.5], [8.5, 4.0, 2.5]),
                   margin_m=margin)  # fmt: skip
    job = plan_snapshot(wide)  # room for 0.5 + the margin: said to keep 0.5, planned with more
    assert job.outcome.is_success and job.clearance_m == pytest.approx(0.5)
    flown = wide.problem.geometry.signed_distance(sample_path(job.outcome.result.path_W, 0.02))
    tolerance = wide.planner.tolerance_m
    assert np.min(flown) - RADIUS_M >= 0.5 + margin - tolerance
    # room for 0.5 but not with the margin: 0.5 is planned, a level less is said to be kept
    snug = replace(snapshot(wall_with_opening(1.95), [1.5, 2.0, 1.5], [8.5, 4.0, 2.5]),
                   margin_m=margin)  # fmt: skip
    job = plan_snapshot(snug)
    assert job.outcome.is_success and job.clearance_m == pytest.approx(0.5 - margin)
    flown = snug.problem.geometry.signed_distance(sample_path(job.outcome.result.path_W, 0.02))
    assert np.min(flown) - RADIUS_M >= 0.5 - tolerance


def test_no_opening_at_all_fails_at_the_floor() -> None:
    closed = (np.array([[5.0, 0.0, 0.0]]), np.array([[5.4, 6.0, 4.0]]))
    snap = snapshot(closed, [1.5, 2.0, 1.5], [8.5, 4.0, 2.5])
    cheap = replace(snap.planner.ompl, max_checks=3000)
    snap = replace(snap, planner=replace(snap.planner, fallback_restarts=1, ompl=cheap))
    job = plan_snapshot(snap)
    assert not job.outcome.is_success and job.clearance_m == pytest.approx(0.2)


def test_a_goal_the_map_puts_too_close_to_rock_becomes_the_closest_point_at_the_floor() -> None:
    wall = (np.array([[5.0, 0.0, 0.0]]), np.array([[5.4, 6.0, 4.0]]))
    job = plan_snapshot(snapshot(wall, [1.5, 3.0, 2.0], [4.6, 3.0, 2.0]))  # 0.4 m from the face
    assert job.outcome.is_success, job.outcome.result.reason
    end = job.outcome.result.path_W[-1]
    assert end[0] == pytest.approx(5.0 - RADIUS_M - 0.2, abs=0.06)  # at the floor, straight out
    assert abs(end[1] - 3.0) < 0.06 and abs(end[2] - 2.0) < 0.06
    assert job.goal_note is not None and "closest point" in job.goal_note


def test_a_goal_inside_the_wanted_clearance_is_approached_along_the_normal() -> None:
    wall = (np.array([[5.0, 0.0, 0.0]]), np.array([[5.4, 6.0, 4.0]]))
    goal = [5.0 - RADIUS_M - 0.3, 1.5, 2.0]  # 0.3 m beyond the radius: between floor and wanted
    job = plan_snapshot(snapshot(wall, [1.5, 5.0, 2.5], goal))
    assert job.outcome.is_success and job.goal_note is None
    path = job.outcome.result.path_W
    np.testing.assert_allclose(path[-1], goal)
    last = path[-1] - path[-2]
    assert last[0] > 0 and abs(last[1]) < 1e-6 and abs(last[2]) < 1e-6  # straight in along +x
    assert path[-2][0] <= 5.0 - RADIUS_M - 0.5 + 1e-6  # from where the wanted clearance holds


def test_a_narrow_sensor_goes_around_a_low_block_not_over_it() -> None:
    """The narrow sensor's job plans on the boxes extruded to the bounds' height first: a
    block it could fly over is passed beside it, at the height of the straight line."""
    block = (np.array([[4.0, 1.0, 0.0]]), np.array([[6.0, 4.0, 1.0]]))
    snap = snapshot(block, [1.0, 2.5, 1.5], [9.0, 2.5, 1.5])
    flat = extruded(snap.problem)
    lo, hi = flat.geometry.boxes
    assert lo[0, 2] == LO[2] and hi[0, 2] == HI[2]
    assert snap.problem.geometry.boxes[1][0, 2] == 1.0  # the snapshot's own boxes unchanged
    wide = plan_snapshot(snap).outcome.result.path_W
    narrow = plan_snapshot(replace(snap, narrow=True)).outcome.result.path_W
    assert np.max(wide[:, 2]) > 1.8  # over the block (radius + clearance above its top)
    np.testing.assert_allclose(narrow[:, 2], 1.5, atol=1e-9)  # around it, level
    assert np.min(np.abs(narrow[:, 1] - 2.5)) < 0.1 and np.max(np.abs(narrow[:, 1] - 2.5)) > 1.5


def test_a_start_closer_than_the_floor_leaves_along_the_normal_then_goes_on() -> None:
    wall = wall_with_opening(2.4)
    start = [5.0 - RADIUS_M - 0.15, 1.0, 2.0]  # 0.15 m beyond the radius: below the 0.2 m floor
    job = plan_snapshot(snapshot(wall, start, [8.5, 3.0, 2.0]))
    path = job.outcome.result.path_W
    assert job.outcome.is_success and job.clearance_m == 0.5  # the wanted one, once out
    assert "leaving straight away from it" in (job.outcome.result.reason or "")
    np.testing.assert_allclose(path[-1], [8.5, 3.0, 2.0])  # on to the goal, through the opening
    out = path[1] - path[0]
    assert out[0] < -0.4 and np.allclose(out[1:], 0.0, atol=0.05)  # straight away from the wall
    geometry = BoxGeometry(*wall, reach_m=2.0)
    leg = geometry.signed_distance(sample_path(path[:2], 0.02))
    assert np.all(np.diff(leg) >= -1e-6) and leg[-1] >= RADIUS_M + 0.5  # never closer on it
    rest = geometry.signed_distance(sample_path(path[1:], 0.05))
    assert np.min(rest) >= RADIUS_M + 0.5 - 0.05
