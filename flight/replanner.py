"""When and what the navigator plans: triggers, the planning process, and taking its plans.

A plan is due when there is no path (at most every ``min_replan_interval_s``), when the
map changed and the rest of the path lost its clearance (at once), and ``refresh_s``
after the last one (not while the vehicle holds the path's end: a new path from there
would restart the approach, or leave a goal beside rock to come back to it).  It runs
beside the control tick (``outcrop.flight.plan_worker``, one at a time, abandoned at
``plan_deadline_s``) on a snapshot of the boxes near the vehicle
(``outcrop.flight.replan``: the wanted clearance where it fits, down to the floor where
it does not); meanwhile the path follower runs on along the current path, holding short
of where the newest map blocks it.  A finished plan is taken at the next tick: flown,
kept (a refresh does not switch to a way no shorter than the current one: a narrow
sensor's never, a wide sensor's when the new way strays from it), or, when it failed, the
vehicle backs away from an obstacle it is too close to, or has no path (and brakes).
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import partial

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.live_map import LiveMap
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.path_follower import PathFollower
from outcrop.flight.path_track import arc_lengths
from outcrop.flight.plan_worker import Abandoned, PlanWorker
from outcrop.flight.replan import JobResult, Snapshot, away_from_boxes, plan_snapshot
from outcrop.flight.strategy import PlanEvent
from outcrop.planning.box_geometry import BoxGeometry, BoxProblem
from outcrop.planning.metrics import sample_path
from outcrop.planning.planner import PlannerConfig
from outcrop.planning.result import PlanStatus

__all__ = ["Replanner"]

_LOW_STEP_M = 0.1  # spacing of the path samples checked for low clearance
_CLOSER_M = 0.02  # a path leaving rock may come this much closer (the samples' spacing)
_SAME_WAY_M, _SAME_WAY_STEP_M = 2.0, 0.25  # a path farther from the current one is another way
_BUDGET_SHARE = 0.8  # of the deadline, what a plan's OMPL runs may take: it ends in time


class Replanner:
    """The plans of one navigator (see the module docstring).

    Parameters
    ----------
    config : NavigatorConfig
    bounds_min_W, bounds_max_W : (3,) metres, world ENU
    clearance_m, floor_m : float
        The wanted clearance and the clearance floor [m].
    is_narrow : bool
        A narrow sensor (it tries around first, and keeps a path unless a shorter one
        turns up).
    planner, around_planner : PlannerConfig
        The planner at the wanted clearance, and its cheap try.
    live_map : LiveMap
    follower : PathFollower
        Flies the paths taken.
    """

    def __init__(
        self,
        config: NavigatorConfig,
        bounds_min_W: NDArray[np.float64],
        bounds_max_W: NDArray[np.float64],
        clearance_m: float,
        floor_m: float,
        is_narrow: bool,
        planner: PlannerConfig,
        around_planner: PlannerConfig,
        live_map: LiveMap,
        follower: PathFollower,
    ) -> None:
        self.config = config
        self.bounds_min_W, self.bounds_max_W = bounds_min_W, bounds_max_W
        self.clearance_m, self.floor_m, self.is_narrow = clearance_m, floor_m, is_narrow
        self.planner = planner
        extra = config.narrow_extra_clearance_m if is_narrow else 0.0
        self.margin_m = max(config.tracking_margin_m, extra)
        """How much more clearance than the user's each path is planned with (a narrow
        sensor's extra clearance is the same kind of allowance: the larger counts) [m]."""
        # what a job keeps: the user's clearance (it plans with the margin on top)
        self._job_planner = replace(planner, clearance_m=config.clearance_m)
        self._job_around = replace(around_planner, clearance_m=config.clearance_m)
        self.map, self._follower = live_map, follower
        self.worker: PlanWorker[JobResult] = PlanWorker(config.plan_deadline_s)
        self.goal_W: NDArray[np.float64] | None = None
        self.goal_note: str | None = None
        """Why the last plan flies somewhere else than the goal (it is too close to rock)."""
        self.path_clearance_m = clearance_m
        """The clearance the path being flown keeps from the map [m]."""
        self.failing_since_s: float | None = None
        """Since when no plan found a way on [s] (None: the last one did)."""
        self.problem: BoxProblem | None = None
        """The boxes near the vehicle in the newest map."""
        self.map_changed = False
        self.last_snapshot: Snapshot | None = None
        """What the last plan was started on."""
        self._last_plan_s = -math.inf
        self._block_m: float | None = None
        self._trigger = ""
        self._goal_serial = self._job_serial = 0
        self.n_plans = 0
        self.n_fallbacks = 0

    @property
    def path_W(self) -> NDArray[np.float64]:
        return self._follower.path_W

    def set_goal(self, goal_W: NDArray[np.float64]) -> None:
        """Plan to ``goal_W`` from now on (a plan still running for the last goal is dropped)."""
        self.goal_W = goal_W
        self._follower.clear()
        self._goal_serial += 1
        self.failing_since_s = None
        self.goal_note = None

    def _local_problem(self, position_W: NDArray[np.float64]) -> BoxProblem:
        """The planning problem of the boxes near the vehicle (no field: the planning job
        builds its own)."""
        assert self.goal_W is not None
        cfg = self.config
        lo, hi = self.map.local_boxes(
            position_W,
            cfg.local_radius_m,
            self.bounds_min_W,
            self.bounds_max_W,
            cfg.unseen_pad_m,
            cfg.shadow_pad_m,
        )
        reach = cfg.vehicle_radius_m + self.clearance_m + 1.0
        return BoxProblem(
            self.bounds_min_W,
            self.bounds_max_W,
            position_W.copy(),
            self.goal_W,
            cfg.vehicle_radius_m,
            BoxGeometry(lo, hi, reach),
        )

    def _blocked_at_m(self, position_W: NDArray[np.float64]) -> float | None:
        """How far along the rest of the path it first loses its clearance in the current
        map [m]; None when it keeps it."""
        assert self.problem is not None
        rest = self._follower.rest_of_path(position_W)
        if len(rest) < 2:
            return None
        need = self.config.vehicle_radius_m + self.path_clearance_m - self.planner.tolerance_m
        geometry = self.problem.geometry
        clear = geometry.segments_clear(rest, max(need, 0.0))
        if not clear[0]:  # from a vehicle closer than that: blocked if it comes closer still
            leg = sample_path(rest[:2], _LOW_STEP_M)
            gap = geometry.nearest_distance(rest[0]) - _CLOSER_M
            clear[0] = bool(np.min(geometry.signed_distance(leg)) >= gap)
        if np.all(clear):
            return None
        return float(arc_lengths(rest)[int(np.argmin(clear))])

    def step(self, now_s: float, position_W: NDArray[np.float64]) -> PlanEvent | None:
        """Take a finished plan, then start the next one if one is due (see the module
        docstring); never waits for a plan."""
        cfg = self.config
        done = self.worker.poll(now_s)
        fresh = done is not None and self._job_serial == self._goal_serial
        event = self._take(now_s, position_W, done) if fresh and done is not None else None
        if self.map_changed or self.problem is None:
            self.problem = self._local_problem(position_W)
            self.map_changed = False
            self._block_m = self._blocked_at_m(position_W)
            self._follower.hold_short(self._block_m)
        if self.worker.busy:
            return event
        since = now_s - self._last_plan_s
        if len(self.path_W) < 2:
            trigger = "no path" if since >= cfg.min_replan_interval_s else None
        elif self._block_m is not None:
            trigger = "blocked"
        elif self._follower.wants_plan:  # backed off to look where the path went
            trigger = "looked"
        elif self._follower.holding_end:  # arriving: a new path would restart the approach
            trigger = None
        else:
            trigger = "refresh" if since >= cfg.refresh_s else None
        if trigger is not None:
            self._follower.wants_plan = False
            self._submit(now_s, position_W, trigger)
            if self.worker.mode == "inline":  # done already: fly it in this update
                done = self.worker.poll(now_s)
                assert done is not None
                event = self._take(now_s, position_W, done)
        return event

    def _submit(self, now_s: float, position_W: NDArray[np.float64], trigger: str) -> None:
        assert self.problem is not None and self.goal_W is not None
        problem = replace(self.problem, start_W=position_W.copy(), goal_W=self.goal_W)
        snap = Snapshot(
            problem, self.is_narrow, self._job_planner, self._job_around, self.floor_m,
            margin_m=self.margin_m, budget_s=_BUDGET_SHARE * self.config.plan_deadline_s,
        )  # fmt: skip
        self._last_plan_s = now_s
        self._trigger, self._job_serial = trigger, self._goal_serial
        self.last_snapshot = snap
        self.worker.submit(now_s, partial(plan_snapshot, snap))

    def _take(
        self, now_s: float, position_W: NDArray[np.float64], done: JobResult | Abandoned
    ) -> PlanEvent:
        """Fly a finished plan (or not), as a :class:`PlanEvent`."""
        assert self.goal_W is not None
        self.n_plans += 1
        if isinstance(done, Abandoned):
            if self.failing_since_s is None and len(self.path_W) < 2:
                self.failing_since_s = done.submitted_s  # no way on found in time
            why = f"abandoned: not done within its {done.deadline_s:g} s deadline"
            return PlanEvent(
                now_s, position_W.copy(), self.goal_W.copy(), np.zeros((0, 3)), "ABANDONED",
                None, (now_s - done.submitted_s) * 1e3, why, self._trigger, math.nan,
            )  # fmt: skip
        outcome, problem = done.outcome, done.problem
        result = outcome.result
        reason = result.reason
        self.goal_note = done.goal_note
        if result.fallback is not None:
            self.n_fallbacks += 1
        path_W = result.path_W
        keep = (
            self._trigger == "refresh"
            and (self.is_narrow or self._another_way(position_W, path_W))
            and not self._shorter(position_W, path_W)
        )
        clearance = done.clearance_m
        if outcome.is_success and keep:
            # no better way: keep to the current one
            path_W = self._follower.rest_of_path(position_W)
            clearance = self.path_clearance_m
            reason = "kept the current path (the new one is not shorter)"
        elif outcome.is_success:
            clearance = self.set_path(path_W, clearance)
        elif (
            result.status == PlanStatus.START_IN_COLLISION or not outcome.metrics.is_collision_free
        ):
            # even that failed: back away from the nearest obstacle, then plan again
            path_W = self._escape_path(problem.geometry, position_W)
            clearance = self.set_path(path_W, 0.0)
            reason = f"{reason or 'the path touches the map'}; backing away"
        elif self._block_m is not None or len(self.path_W) < 2:
            self._follower.clear()  # the old path is unsafe: none until one is found
        if outcome.is_success:
            self.failing_since_s = None
        elif self.failing_since_s is None and (len(self.path_W) < 2 or clearance == 0.0):
            self.failing_since_s = now_s  # no way on (or only backing away)
        if result.is_exact and not outcome.is_success and reason is None:
            reason = f"the path passes {outcome.metrics.min_clearance_m:.2f} m from the map"
        wanted = self.config.clearance_m
        if outcome.is_success and done.clearance_m < wanted - 1e-9 and reason is None:
            reason = (
                f"no path keeps the wanted {wanted:g} m clearance: "
                f"planned to keep {done.clearance_m:.2f} m"
            )
        return PlanEvent(
            now_s, problem.start_W.copy(), self.goal_W.copy(), path_W, result.status.value,
            result.fallback, done.time_ms, reason, self._trigger, clearance,
        )  # fmt: skip

    def unreachable(self, now_s: float) -> str | None:
        """Why the goal cannot be reached, once no plan has kept the clearance floor for
        ``unreachable_after_s``; None while there is a way (or hope of one)."""
        since = self.failing_since_s
        if since is None or now_s - since < self.config.unreachable_after_s:
            return None
        why = f": {self.goal_note}" if self.goal_note is not None else ""
        return (
            f"no path keeps the {self.floor_m:g} m clearance floor within the bounds "
            f"for {now_s - since:.0f} s{why}"
        )

    def _shorter(self, position_W: NDArray[np.float64], path_W: NDArray[np.float64]) -> bool:
        """Is ``path_W`` shorter than the rest of the current path by ``switch_gain``?
        (A refresh that found a way no shorter keeps the current one: switching between
        equally good ways round an obstacle makes the vehicle dither.)"""
        assert self.goal_W is not None
        if len(self.path_W) < 2 or not np.allclose(self.path_W[-1], self.goal_W):
            return True  # the current path does not go there (backing away)
        current = arc_lengths(self._follower.rest_of_path(position_W))[-1]
        return arc_lengths(path_W)[-1] < current * (1.0 - self.config.switch_gain)

    def _another_way(self, position_W: NDArray[np.float64], path_W: NDArray[np.float64]) -> bool:
        """Does ``path_W`` stray more than ``_SAME_WAY_M`` from the rest of the current path
        (another way round, or through another gap), not just re-centre it?  A wide sensor
        takes a refresh that re-centres its path on what it mapped, but switches to another
        way only when it is shorter: before a wall that it is still mapping, each refresh
        finds another unseen gap, and switching to each in turn dithers in front of it."""
        if len(self.path_W) < 2:
            return True
        rest = self._follower.rest_of_path(position_W)
        if len(rest) < 2 or len(path_W) < 2:
            return True  # the current path is flown to its end
        new = sample_path(path_W, _SAME_WAY_STEP_M)
        old = sample_path(rest, _SAME_WAY_STEP_M)
        gaps = np.min(np.linalg.norm(new[:, None, :] - old[None, :, :], axis=2), axis=1)
        return bool(np.max(gaps) > _SAME_WAY_M)

    def _escape_path(self, geometry: BoxGeometry, position_W: NDArray[np.float64]) -> NDArray:
        """A short straight path directly away from the nearest box, to where the vehicle
        keeps radius + clearance."""
        cfg = self.config
        away = away_from_boxes(geometry, position_W)
        if away is None:
            away = np.array([0.0, 0.0, 1.0])
        need = cfg.vehicle_radius_m + self.clearance_m - geometry.nearest_distance(position_W)
        target = np.clip(position_W + away * max(need, 0.2), self.bounds_min_W, self.bounds_max_W)
        return np.vstack([position_W, target])

    def set_path(self, path_W: NDArray[np.float64], clearance_m: float) -> float:
        """Fly ``path_W``, planned with ``clearance_m``; returns the clearance it keeps
        from the current map [m] (less near a goal closer to rock than that)."""
        assert self.problem is not None
        cfg = self.config
        points = sample_path(path_W, _LOW_STEP_M)
        clearance = self.problem.geometry.signed_distance(points) - cfg.vehicle_radius_m
        low = clearance < self.clearance_m - self.planner.tolerance_m
        self._follower.set_path(path_W, arc_lengths(points)[low], float(clearance[-1]))
        # the path keeps its clearance within the planner's tolerance, but for the
        # departure from a start and the approach to a goal closer to rock than that
        ends = min(float(clearance[0]), float(clearance[-1]))
        self.path_clearance_m = max(0.0, min(clearance_m, ends))
        self._block_m = None
        return self.path_clearance_m
