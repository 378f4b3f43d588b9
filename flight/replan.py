"""One replanning job of the navigator, run beside the control loop on a map snapshot.

The job (:func:`plan_snapshot`) is a pure function of what the tick handed over (the
boxes near the vehicle, the start, the goal): it touches neither the live map nor the
path being flown, so it can run in the planning process (``outcrop.flight.plan_worker``).

The clearance floor: the path keeps the wanted clearance where it can.  When no path does
(an opening narrower than the vehicle plus twice the clearance), the job plans again
with less, in steps of at most ``LEVEL_STEP_M`` down to the floor; the levels between the
wanted clearance and the floor get a cheap OMPL budget (an opening that is too narrow
for them should not cost a full fallback each).  When the map puts the goal closer to an
obstacle than the floor allows (voxels coarser than a photo stand-off), the job flies to
the closest point that keeps the floor instead, and says so.  A goal closer to a surface
than the wanted clearance is approached along the surface normal: the last leg runs
straight in from where the wanted clearance holds; a start closer than that (PX4 drifts,
rock is mapped late) leaves the same way, straight out along the normal first.

The tracking margin: each level is planned with ``margin_m`` more than the clearance the
path is said to keep, down to the floor, which is planned as it is.  PX4 tracks a path
within a few tenths of a metre (lag round corners, its estimate's drift), and a planner's
path grazes its clearance wherever it turns round an obstacle.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.path_track import arc_lengths, level, point_at
from outcrop.planning.box_geometry import BoxGeometry, BoxProblem
from outcrop.planning.metrics import sample_path
from outcrop.planning.planner import PlannerConfig, PlanOutcome, build_field, plan_scene
from outcrop.planning.result import PlanStatus

__all__ = [
    "LEVEL_STEP_M",
    "JobResult",
    "Snapshot",
    "away_from_boxes",
    "clearance_levels",
    "extruded",
    "plan_snapshot",
    "warm_up",
]

LEVEL_STEP_M = 0.15
"""Largest step between two clearances tried [m]."""
_SEARCH_M = 2.0  # how far from the goal the closest point keeping the floor is looked for
_SEARCH_STEP_M = 0.05
_MARGIN_M = 0.02  # the substitute goal keeps the floor by this much more
_MIN_RUN_S = 0.02  # OMPL gets at least this per run, whatever is left of the budget


def _fibonacci_sphere(n: int) -> NDArray[np.float64]:
    """``n`` directions spread evenly over the unit sphere."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + 5.0**0.5) * i
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


_DIRECTIONS = _fibonacci_sphere(400)  # where the closest point keeping the floor is sought


@dataclass(frozen=True)
class Snapshot:
    """What a job plans in: the boxes near the vehicle, from ``problem.start_W`` to
    ``problem.goal_W``, with ``planner`` (the wanted clearance); a ``narrow`` sensor's job
    first tries going around, with ``around`` on the same boxes extruded to the bounds'
    height.  The job builds its fields itself: the tick hands over boxes only."""

    problem: BoxProblem
    narrow: bool
    planner: PlannerConfig
    around: PlannerConfig
    floor_m: float
    margin_m: float = 0.0
    """Each level is planned with this much more clearance than the path is said to keep
    (but the floor's): what PX4's tracking may take of it [m]."""
    budget_s: float = math.inf
    """Wall-clock time the job may take [s] (it bounds OMPL's runs; the grid and safe-zone
    stages are fast by construction)."""


@dataclass(frozen=True)
class JobResult:
    """A job's plan: the outcome (``problem`` as planned, with the goal it flew to), the
    clearance the path keeps (it was planned with ``Snapshot.margin_m`` more, but at the
    floor), and why the goal was moved, if it was."""

    problem: BoxProblem
    outcome: PlanOutcome
    clearance_m: float
    goal_note: str | None
    time_ms: float


def clearance_levels(wanted_m: float, floor_m: float) -> NDArray[np.float64]:
    """The clearances tried, from ``wanted_m`` down to ``floor_m`` in equal steps of at most
    ``LEVEL_STEP_M`` (just ``wanted_m`` when the floor is not below it)."""
    if floor_m >= wanted_m:
        return np.array([wanted_m])
    n = math.ceil((wanted_m - floor_m) / LEVEL_STEP_M - 1e-9) + 1
    return np.linspace(wanted_m, floor_m, n)


def plan_snapshot(snap: Snapshot) -> JobResult:
    """Plan from the snapshot's start to its goal, keeping the wanted clearance where it
    can and never less than the floor; see the module docstring."""
    t0 = time.perf_counter()
    problem, wanted = snap.problem, snap.planner.clearance_m
    geometry, radius = problem.geometry, problem.vehicle_radius_m
    goal, note = _reachable_goal(problem, snap.floor_m)
    problem = replace(problem, goal_W=goal)
    flat = extruded(problem) if snap.narrow else None
    d_start = geometry.nearest_distance(problem.start_W) - radius
    levels = clearance_levels(wanted + snap.margin_m, snap.floor_m)
    outcome: PlanOutcome | None = None
    last = len(levels) - 1
    for i, clearance in enumerate(levels):  # a start closer than a level leaves along the normal
        cheap = 0 < i < last  # the first level (wanted + margin) and the floor get the full budget
        full_left = 2 if i == 0 < last else 1  # full-budget levels left: this one, the floor
        left_s = snap.budget_s - (time.perf_counter() - t0)
        budget = _ompl_budget(snap.planner, left_s / full_left)
        outcome = _plan_level(snap, problem, flat, float(clearance), cheap, budget)
        if outcome.is_success:  # the clearance it keeps, with the margin to spare
            kept = max(float(clearance) - snap.margin_m, snap.floor_m)
            return JobResult(problem, outcome, kept, note, _ms(t0))
    assert outcome is not None
    if outcome.result.status == PlanStatus.START_IN_COLLISION:
        # too close already (an obstacle seen late): plan with what clearance there is, but
        # fly that path only as a way out, to where it keeps the floor again (planned with
        # none: the next plan, from there, keeps the floor)
        clearance = max(0.0, d_start - 0.1)
        left_s = snap.budget_s - (time.perf_counter() - t0)
        ompl = replace(snap.planner.ompl, time_limit_s=_ompl_budget(snap.planner, left_s))
        reduced = replace(snap.planner, clearance_m=clearance, ompl=ompl)
        outcome = plan_scene(problem, reduced, build_field(problem, reduced))
        if outcome.is_success:
            outcome = _way_out(outcome, geometry, radius + snap.floor_m + _MARGIN_M, d_start)
        return JobResult(problem, outcome, 0.0, note, _ms(t0))
    return JobResult(problem, outcome, float(levels[-1]), note, _ms(t0))


def _way_out(
    outcome: PlanOutcome, geometry: BoxGeometry, need_m: float, d_start_m: float
) -> PlanOutcome:
    """``outcome``'s path cut where it first keeps ``need_m`` from the boxes (whole, if it
    never does), and why."""
    path = outcome.result.path_W
    samples = sample_path(path, 0.05)
    keeps = np.flatnonzero(geometry.signed_distance(samples) >= need_m)
    if len(keeps):
        s = arc_lengths(path)
        at = float(arc_lengths(samples)[keeps[0]])
        head = path[: int(np.searchsorted(s, at, side="right"))]
        path = np.vstack([head, point_at(path, s, at)]) if at > s[len(head) - 1] else head
    why = (
        f"the start is {d_start_m:.2f} m from an obstacle (beyond the vehicle radius), "
        "below the clearance floor: leaving along a path planned with less"
    )
    return replace(outcome, result=replace(outcome.result, path_W=path, reason=why))


def _ompl_budget(planner: PlannerConfig, level_s: float) -> float:
    """OMPL's wall-clock limit per run when a level may take ``level_s`` [s] (a fallback
    runs OMPL up to ``fallback_restarts`` + 1 times)."""
    runs = planner.fallback_restarts + 1
    return max(_MIN_RUN_S, min(planner.ompl.time_limit_s, level_s / runs))


def _plan_level(
    snap: Snapshot,
    problem: BoxProblem,
    flat: BoxProblem | None,
    clearance_m: float,
    cheap: bool,
    run_s: float,
) -> PlanOutcome:
    """A plan keeping ``clearance_m`` (``cheap``: on the OMPL budget of a try; ``run_s``:
    OMPL's wall-clock limit per run); a goal closer to a surface than that is approached
    straight along the surface normal from where the clearance holds."""
    planner = replace(snap.planner, clearance_m=clearance_m)
    planner = replace(planner, ompl=replace(planner.ompl, time_limit_s=run_s))
    if cheap:
        ompl = replace(snap.around.ompl, time_limit_s=run_s)
        planner = replace(planner, fallback_restarts=1, ompl=ompl)
    departure = _out_along_normal(problem, problem.start_W, clearance_m, snap.floor_m)
    approach = _out_along_normal(problem, problem.goal_W, clearance_m, snap.floor_m)
    leg = replace(
        problem,
        start_W=problem.start_W if departure is None else departure,
        goal_W=problem.goal_W if approach is None else approach,
    )
    outcome = _plan(snap, leg, flat, planner)
    if not outcome.is_success or (departure is None and approach is None):
        return outcome
    path, reason = outcome.result.path_W, outcome.result.reason
    if departure is not None:
        path = np.vstack([problem.start_W, path])
        gap = problem.geometry.nearest_distance(problem.start_W) - problem.vehicle_radius_m
        reason = (
            f"the start is {max(gap, 0.0):.2f} m from an obstacle (beyond the vehicle radius): "
            f"leaving straight away from it to where {clearance_m:.2f} m holds"
        )
    path = path if approach is None else np.vstack([path, problem.goal_W])
    return replace(outcome, result=replace(outcome.result, path_W=path, reason=reason))


def _plan(
    snap: Snapshot, problem: BoxProblem, flat: BoxProblem | None, planner: PlannerConfig
) -> PlanOutcome:
    """The planner on ``problem``; a narrow sensor tries around first (it barely sees above
    and below), on the ``flat`` boxes (the bounds' full height), at the height of a
    straight line."""
    if flat is not None:
        flat = replace(flat, start_W=problem.start_W, goal_W=problem.goal_W)
        around = replace(snap.around, clearance_m=planner.clearance_m)
        outcome = plan_scene(flat, around, build_field(flat, around))
        if outcome.is_success:
            path = level(outcome.result.path_W)
            return replace(outcome, result=replace(outcome.result, path_W=path))
    return plan_scene(problem, planner, build_field(problem, planner))


def extruded(problem: BoxProblem) -> BoxProblem:
    """``problem`` with every box spanning the bounds' whole height (plans that go around,
    never over or under: what a sensor with a narrow vertical view can check)."""
    lo, hi = (b.copy() for b in problem.geometry.boxes)
    lo[:, 2], hi[:, 2] = problem.bounds_min_W[2], problem.bounds_max_W[2]
    return replace(problem, geometry=BoxGeometry(lo, hi, problem.geometry.reach_m))


def _reachable_goal(problem: BoxProblem, floor_m: float) -> tuple[NDArray[np.float64], str | None]:
    """The goal, or, when the map puts it closer to an obstacle than radius + floor, the
    closest point within ``_SEARCH_M`` that keeps the floor (and why)."""
    geometry, goal = problem.geometry, problem.goal_W
    need = problem.vehicle_radius_m + floor_m
    d = geometry.nearest_distance(goal)
    if d >= need:
        return goal, None
    where = f"the map puts the goal {max(d - problem.vehicle_radius_m, 0.0):.2f} m from an obstacle"
    best = None
    for r in np.arange(_SEARCH_STEP_M, _SEARCH_M + 1e-9, _SEARCH_STEP_M):  # shells outward
        points = goal + r * _DIRECTIONS
        inside = np.all(
            (points >= problem.bounds_min_W + need) & (points <= problem.bounds_max_W - need),
            axis=1,
        )
        d_shell = np.where(inside, geometry.signed_distance(points), -np.inf)
        if np.max(d_shell) >= need + _MARGIN_M:
            best = points[int(np.argmax(d_shell))]  # the roomiest point of the nearest shell
            break
    if best is None:
        return goal, f"{where}; no point within {_SEARCH_M:g} m keeps the {floor_m:g} m floor"
    gap = float(np.linalg.norm(best - goal))
    return best, (
        f"{where} (beyond the vehicle radius), below the {floor_m:g} m clearance floor: "
        f"flying to the closest point that keeps it, {gap:.2f} m from the goal"
    )


def _out_along_normal(
    problem: BoxProblem, point_W: NDArray[np.float64], clearance_m: float, floor_m: float
) -> NDArray[np.float64] | None:
    """Out from ``point_W`` (closer to a surface than ``clearance_m``) along the surface
    normal to where that clearance holds, if the straight leg between them keeps the floor
    (or, from a point below it, never comes closer); None when ``point_W`` keeps the
    clearance (or there is no such point within 2 m)."""
    geometry, radius = problem.geometry, problem.vehicle_radius_m
    d_point = geometry.nearest_distance(point_W)
    if d_point >= radius + clearance_m:
        return None
    normal = away_from_boxes(geometry, point_W)
    if normal is None:
        return None
    for out_m in np.arange(radius + clearance_m - d_point + 0.1, 2.0 + 1e-9, 0.1):
        point = point_W + out_m * normal
        if np.any(point < problem.bounds_min_W + radius + clearance_m) or np.any(
            point > problem.bounds_max_W - radius - clearance_m
        ):
            return None
        if geometry.nearest_distance(point) >= radius + clearance_m:
            leg = sample_path(np.vstack([point, point_W]), 0.05)
            ok = np.min(geometry.signed_distance(leg)) >= min(radius + floor_m, d_point) - 1e-6
            return point if ok else None
    return None


def away_from_boxes(
    geometry: BoxGeometry, point_W: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """The direction in which the distance to the boxes grows fastest at ``point_W``."""
    h = 0.05
    grad = np.array(
        [
            geometry.nearest_distance(point_W + h * e) - geometry.nearest_distance(point_W - h * e)
            for e in np.eye(3)
        ]
    )
    n = float(np.linalg.norm(grad))
    return grad / n if n > 1e-9 else None


def _ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3


def warm_up(snap: Snapshot) -> None:
    """Run every planning stage once, so that their kernels are compiled (or loaded from
    numba's cache) before a flight needs them: ``snap`` (the navigator's own warm-up
    plan), then the same planners through a wall across the bounds with one opening too
    narrow for the wanted clearance (safe-zone gets stuck; the clearance grid, the lower
    levels and OMPL run)."""
    plan_snapshot(snap)
    p = snap.problem
    lo, hi = p.bounds_min_W, p.bounds_max_W
    mid = 0.5 * (lo + hi)
    half = p.vehicle_radius_m + 0.5 * (snap.floor_m + snap.planner.clearance_m)
    x0, x1 = mid[0] - 0.2, mid[0] + 0.2
    (y0, z0), (y1, z1) = mid[1:] - half, mid[1:] + half
    wall_lo = np.array([[x0, lo[1], lo[2]], [x0, y1, lo[2]], [x0, y0, lo[2]], [x0, y0, z1]])
    wall_hi = np.array([[x1, y0, hi[2]], [x1, hi[1], hi[2]], [x1, y1, z0], [x1, y1, hi[2]]])
    start = np.array([lo[0] + 1.0, mid[1] + 1.0, mid[2]])
    goal = np.array([hi[0] - 1.0, mid[1] - 1.0, mid[2]])
    reach = p.vehicle_radius_m + snap.planner.clearance_m + 1.0
    wall = BoxProblem(lo, hi, start, goal, p.vehicle_radius_m, BoxGeometry(wall_lo, wall_hi, reach))
    plan_snapshot(replace(snap, problem=wall, narrow=False))
