"""OMPL fallback planner: RRT-Connect or Informed RRT* in an axis-aligned box of world ENU.

The only module that imports ``ompl`` (STYLE.md §8).  A state x (world ENU, metres) is
valid iff it lies inside the bounds and its clearance d(x) ≥ ``min_clearance_m``, where d
is the caller's signed distance to the nearest obstacle surface.  A straight segment
a → b is valid iff the n + 1 points

    p_k = a + (k / n) (b − a),   k = 0 … n,   n = ⌈|b − a| / resolution_m⌉

are valid (the same points :func:`outcrop.planning.validity.segment_points` returns, used for the
final re-check).

Speed.  OMPL calls back into Python for every validity query; the
:class:`outcrop.planning.validity.Oracle` answers them with few clearance evaluations (see there).

Determinism.  Every OMPL sampler draws its seed from one process-wide seed generator.
``RNG.setSeed`` can be called again after sampling started: OMPL then logs "Random number
generation already started", keeps reporting the first seed from ``getSeed`` but does
re-seed the generator, so setting it right before the space, planner and simplifier are
created gives the same samples for the same seed in one process (tested).  The run ends
after ``max_checks`` validity queries, not after a time; the wall-clock limit is only a
safety net, and a result it cut short says so in its reason.

References: Kuffner & LaValle, "RRT-Connect", ICRA 2000; Gammell et al., "Informed RRT*",
IROS 2014; Sucan, Moll & Kavraki, "The Open Motion Planning Library", IEEE RAM 2012;
Hart, "Sphere tracing", The Visual Computer 1996 (the Lipschitz march).
"""

from __future__ import annotations

import math
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from outcrop.planning.result import PlanResult, PlanStatus
from outcrop.planning.validity import ClearanceFn, Oracle, PointClearanceFn, path_is_valid

__all__ = ["PLANNER_NAMES", "OmplConfig", "plan_ompl"]

PLANNER_NAMES: tuple[str, ...] = ("rrt-connect", "informed-rrt-star")
"""Planners :class:`OmplConfig` accepts: RRT-Connect (fast, first solution) and Informed
RRT* (asymptotically optimal in path length, runs until the check budget is spent)."""

# OMPL's seed generator and log level are process-wide: one planning query at a time.
_OMPL_LOCK = threading.Lock()


@dataclass(frozen=True)
class OmplConfig:
    """Parameters of one OMPL query.

    Attributes
    ----------
    planner : str
        One of :data:`PLANNER_NAMES`.  ``"rrt-connect"`` stops at its first exact
        solution; ``"informed-rrt-star"`` keeps improving until ``max_checks`` is spent.
    max_checks : int
        Budget of validity queries (one state check or one segment check each, planner and
        simplifier together): the deterministic termination.  RRT-Connect needs a few
        hundred in a forest and up to ~15 000 through a 2 m window; Informed RRT* uses all
        of it (≈ 10 µs per query with a fast point function).
    time_limit_s : float
        Wall-clock safety net [s]; a run it stops is no longer reproducible (the reason
        says so).
    seed : int
        Seed of OMPL's random number generator, 0 ≤ seed < 2**31 − 1.
    simplify : bool
        Shorten an exact path with OMPL's path simplifier (shortcuts, vertex reduction,
        B-spline smoothing); the result is re-checked and dropped if it fails.
    resolution_m : float
        Spacing of the points checked along a segment [m].
    range_m : float or None
        Longest tree extension [m]; None keeps OMPL's default (20 % of the bounds'
        diagonal).
    assume_lipschitz : bool
        Let a point's clearance prove its neighbours (valid when ``clearance_fn`` is a
        true distance, |d(x) − d(y)| ≤ |x − y|).  False checks every point.
    """

    planner: str = "rrt-connect"
    max_checks: int = 50_000
    time_limit_s: float = 5.0
    seed: int = 0
    simplify: bool = True
    resolution_m: float = 0.1
    range_m: float | None = None
    assume_lipschitz: bool = True

    def __post_init__(self) -> None:
        if self.planner not in PLANNER_NAMES:
            raise ValueError(
                f"OmplConfig.planner must be one of {', '.join(PLANNER_NAMES)}; "
                f"got {self.planner!r}"
            )
        if isinstance(self.max_checks, bool) or not isinstance(self.max_checks, (int, np.integer)):
            raise ValueError(f"OmplConfig.max_checks must be an int, got {self.max_checks!r}")
        if self.max_checks < 1:
            raise ValueError(f"OmplConfig.max_checks must be >= 1, got {self.max_checks}")
        if not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise ValueError(
                f"OmplConfig.time_limit_s must be finite and > 0, got {self.time_limit_s!r}"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise ValueError(f"OmplConfig.seed must be an int, got {self.seed!r}")
        if not 0 <= self.seed < 2**31 - 1:
            raise ValueError(f"OmplConfig.seed must be in [0, 2**31 - 1), got {self.seed}")
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0):
            raise ValueError(
                f"OmplConfig.resolution_m must be finite and > 0, got {self.resolution_m!r}"
            )
        if self.range_m is not None and not (math.isfinite(self.range_m) and self.range_m > 0):
            raise ValueError(
                f"OmplConfig.range_m must be None or finite and > 0, got {self.range_m!r}"
            )


class _PyMotionValidator(ob.MotionValidator):
    """Forwards OMPL's segment checks to one Python callable (one call per segment)."""

    def __init__(self, si: Any, check: Callable[[Any, Any], bool]) -> None:
        super().__init__(si)
        self._check = check

    def checkMotion(self, s1: Any, s2: Any) -> bool:  # OMPL's (camel-case) name
        return self._check(s1, s2)


def _check_vector(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """Convert to a finite (3,) float64 array or raise ValueError quoting what came in."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite array of shape (3,), got {arr!r}")
    return arr


def _path_array(path: Any) -> NDArray[np.float64]:
    """Copy an OMPL PathGeometric's states into an (N, 3) array."""
    states = path.getStates()
    out = np.empty((len(states), 3), dtype=np.float64)
    for i, s in enumerate(states):
        out[i] = (s[0], s[1], s[2])
    return out


def _detached(error: BaseException) -> BaseException:
    """The error raised in a callback, its frames' locals cleared.

    A callback's frame links (``f_back``) to the finished frames that called OMPL, whose
    locals own the OMPL objects; a caller keeping the traceback would keep them alive to
    interpreter exit, where nanobind reports them as leaks.  File and line stay.
    """
    tb = error.__traceback__
    frame = tb.tb_frame if tb is not None else None
    traceback.clear_frames(tb)
    while frame is not None:
        try:
            frame.clear()
        except RuntimeError:  # still executing: plan_ompl itself, which owns no OMPL object
            break
        frame = frame.f_back
    return error


@dataclass(frozen=True)
class _Outcome:
    """What one OMPL run produced, as plain Python data (no OMPL object survives)."""

    status: str  # OMPL's PlannerStatus string
    raw_W: NDArray[np.float64]
    simplified_W: NDArray[np.float64] | None
    goal_gap_m: float


def _run_ompl(
    start_W: NDArray[np.float64],
    goal_W: NDArray[np.float64],
    lo_W: NDArray[np.float64],
    hi_W: NDArray[np.float64],
    oracle: Oracle,
    config: OmplConfig,
) -> _Outcome:
    """Build the OMPL problem, solve and simplify it; every OMPL object dies on return."""
    ou.RNG.setSeed(int(config.seed) + 1)  # OMPL seeds must be > 0; before any OMPL object
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i in range(3):
        bounds.setLow(i, float(lo_W[i]))
        bounds.setHigh(i, float(hi_W[i]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(oracle.is_state_valid)
    si.setMotionValidator(_PyMotionValidator(si, oracle.is_motion_valid))
    ss = og.SimpleSetup(si)
    start, goal = si.allocState(), si.allocState()
    for i in range(3):
        start[i] = float(start_W[i])
        goal[i] = float(goal_W[i])
    ss.setStartAndGoalStates(start, goal)
    planner: Any
    if config.planner == "rrt-connect":
        planner = og.RRTConnect(si)
    else:
        planner = og.InformedRRTstar(si)
        ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    if config.range_m is not None:
        planner.setRange(config.range_m)
    ss.setPlanner(planner)
    ptc = ob.PlannerTerminationCondition(oracle.should_stop)
    status = ss.solve(ptc).asString()
    raw = np.empty((0, 3))
    simplified = None
    gap = math.inf
    if ss.haveSolutionPath() and oracle.error is None:
        raw = _path_array(ss.getSolutionPath())
        gap = float(np.linalg.norm(raw[-1] - goal_W)) if raw.size else math.inf
        if config.simplify and status == "Exact solution" and raw.shape[0] > 2:
            ss.simplifySolution(ptc)  # at least one full round, then while budget is left
            simplified = _path_array(ss.getSolutionPath())
    return _Outcome(status=status, raw_W=raw, simplified_W=simplified, goal_gap_m=gap)


def plan_ompl(
    start_W: ArrayLike,
    goal_W: ArrayLike,
    bounds_min_W: ArrayLike,
    bounds_max_W: ArrayLike,
    clearance_fn: ClearanceFn,
    min_clearance_m: float,
    config: OmplConfig = OmplConfig(),  # noqa: B008 - frozen, hence safe to share
    point_clearance_fn: PointClearanceFn | None = None,
) -> PlanResult:
    """Plan a collision-free straight-segment path with OMPL.

    When the straight segment start → goal is valid it is returned at once (it is the
    shortest path; OMPL is not run).  Otherwise OMPL plans with ``config.planner`` until
    an exact solution (RRT-Connect) or until ``config.max_checks`` validity queries are
    spent, and an exact path is simplified and re-checked.

    Parameters
    ----------
    start_W, goal_W : array-like, shape (3,), metres, world ENU
        Start and goal positions.
    bounds_min_W, bounds_max_W : array-like, shape (3,), metres, world ENU
        Corners of the axis-aligned box the path must stay in (min < max on every axis).
    clearance_fn : callable, (N, 3) float64 -> (N,) float64 [m]
        Signed distance from each point (world ENU) to the nearest obstacle surface,
        vectorised.  With ``config.assume_lipschitz`` it must be 1-Lipschitz (a true
        distance, possibly capped).
    min_clearance_m : float
        A state is valid iff its clearance is ≥ this [m] and it lies inside the bounds.
    config : OmplConfig
        Planner, budget, seed, simplification and resolution.
    point_clearance_fn : callable (x, y, z) -> float, optional
        A fast single-point version of ``clearance_fn`` (e.g. a numba function): with it
        state checks and the Lipschitz march run on single points, which is much faster.

    Returns
    -------
    PlanResult
        ``status`` EXACT with ``path_W`` (N, 3) from start to goal, every segment valid at
        ``config.resolution_m`` (re-checked with ``clearance_fn``); APPROXIMATE with the
        path OMPL got closest with (not re-checked); TIMEOUT with an empty path when
        nothing was found; START_IN_COLLISION / GOAL_IN_COLLISION when an end point is
        invalid; INVALID_SCENE when the exact path fails the re-check (``clearance_fn``
        is then not 1-Lipschitz).  ``iterations`` counts the validity queries.

    Raises
    ------
    ValueError
        On malformed inputs (shapes, non-finite values, empty bounds, a clearance function
        returning the wrong shape or disagreeing with ``point_clearance_fn``), or an error
        raised inside ``clearance_fn`` while OMPL was running (re-raised as is).
    """
    t0 = time.perf_counter()
    start = _check_vector(start_W, "start_W")
    goal = _check_vector(goal_W, "goal_W")
    lo = _check_vector(bounds_min_W, "bounds_min_W")
    hi = _check_vector(bounds_max_W, "bounds_max_W")
    if not np.all(lo < hi):
        raise ValueError(f"bounds_min_W must be < bounds_max_W on every axis, got {lo} / {hi}")
    if not (math.isfinite(min_clearance_m) and min_clearance_m >= 0):
        raise ValueError(f"min_clearance_m must be finite and >= 0, got {min_clearance_m!r}")
    ends = np.asarray(clearance_fn(np.stack([start, goal])), dtype=np.float64)
    if ends.shape != (2,):
        raise ValueError(
            f"clearance_fn must map (N, 3) points to shape (N,); got {ends.shape} for N = 2"
        )
    if point_clearance_fn is not None:
        d_start = float(point_clearance_fn(*start))
        if not (d_start == ends[0] or abs(d_start - ends[0]) <= 1e-6):
            raise ValueError(
                f"point_clearance_fn gives {d_start!r} m at the start, clearance_fn "
                f"{ends[0]!r} m: they must be the same function"
            )

    def result(
        status: PlanStatus, path: NDArray[np.float64], reason: str | None, queries: int = 0
    ) -> PlanResult:
        return PlanResult(
            status=status,
            planner=config.planner,
            path_W=np.ascontiguousarray(path, dtype=np.float64).reshape(-1, 3),
            reason=reason,
            time_ms=(time.perf_counter() - t0) * 1e3,
            iterations=queries,
        )

    empty = np.empty((0, 3))
    for name, point, d, status in (
        ("start", start, ends[0], PlanStatus.START_IN_COLLISION),
        ("goal", goal, ends[1], PlanStatus.GOAL_IN_COLLISION),
    ):
        if np.any(point < lo) or np.any(point > hi):
            return result(
                status,
                empty,
                f"{name} {point.tolist()} lies outside the bounds {lo.tolist()} .. {hi.tolist()}",
            )
        if not d >= min_clearance_m:
            return result(
                status, empty, f"{name} clearance {d:.3f} m < required {min_clearance_m:.3f} m"
            )

    oracle = Oracle(
        clearance_fn,
        point_clearance_fn,
        min_clearance_m,
        config.resolution_m,
        lo,
        hi,
        lipschitz=config.assume_lipschitz,
        max_queries=int(config.max_checks),
        deadline_s=t0 + config.time_limit_s,
    )
    direct = oracle.is_motion_valid(start, goal)
    if oracle.error is not None:
        raise _detached(oracle.error)
    if direct:  # the straight line is valid, hence optimal: OMPL is not needed
        return result(PlanStatus.EXACT, np.stack([start, goal]), None, oracle.queries)
    with _OMPL_LOCK:
        previous_level = ou.getLogLevel()
        ou.setLogLevel(ou.LOG_NONE)  # OMPL's console chatter stays out of the CLI output
        try:
            outcome = _run_ompl(start, goal, lo, hi, oracle, config)
        finally:
            ou.setLogLevel(previous_level)
    if oracle.error is not None:
        raise _detached(oracle.error)
    q = oracle.queries
    cut = (
        f"the {config.time_limit_s:g} s wall-clock safety net"
        if oracle.timed_out
        else f"{q} of {config.max_checks} validity checks"
    )

    if outcome.status == "Exact solution":
        args = (clearance_fn, min_clearance_m, config.resolution_m, lo, hi)
        if outcome.simplified_W is not None and path_is_valid(outcome.simplified_W, *args):
            return result(PlanStatus.EXACT, outcome.simplified_W, None, q)
        if path_is_valid(outcome.raw_W, *args):
            return result(PlanStatus.EXACT, outcome.raw_W, None, q)
        return result(
            PlanStatus.INVALID_SCENE,
            empty,
            "the exact path fails the re-check at resolution_m: clearance_fn is "
            "not 1-Lipschitz; use OmplConfig(assume_lipschitz=False)",
            q,
        )
    if outcome.status == "Approximate solution" and outcome.raw_W.shape[0] > 0:
        return result(
            PlanStatus.APPROXIMATE,
            outcome.raw_W,
            f"approximate path ends {outcome.goal_gap_m:.2f} m from the goal after {cut}",
            q,
        )
    return result(PlanStatus.TIMEOUT, empty, f"no path after {cut} (OMPL: {outcome.status})", q)
