"""Sense → map → plan: the live map, replanning, and the set point along the path.

Depth frames are filtered and fused into the OctoMap; the obstacle boxes of the blocks each
frame changed are merged again (``mapping.extract``).  Unknown space is assumed free
(optimistic): the sensor looks where the vehicle goes — the yaw follows the path — and the
speed is held below what the vehicle can stop within the sensor's range, so unknown space
is seen before it is entered.

The path is replanned (``planning.planner``, safe-zone with OMPL fallback, on the boxes
within ``local_radius_m`` of the vehicle) when

- there is no path, or the goal changed;
- the map changed and the rest of the path no longer keeps the clearance (new obstacles);
- ``refresh_s`` passed since the last plan (a shorter way may have opened);

at most every ``min_replan_interval_s`` (10 Hz by default) unless the path is blocked.

The set point follows a reference point that runs along the path at a speed limited by
the cruise speed, braking for the goal and for turns (lateral acceleration), and the
heading error (the sensor must look where the vehicle goes); it leads the vehicle's own
projection on the path by at most ``lead_m``.  Position plus velocity feed-forward is what
PX4's offboard position control tracks best.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.flight.path_track import (
    arc_lengths,
    level,
    point_at,
    project,
    tangent,
    turn_speed_limit,
)
from outcrop.flight.strategy import Command, PlanEvent
from outcrop.flight.vertical_look import LookConfig, Nod, VerticalLook
from outcrop.mapping.extract import ExtractionConfig, ObstacleExtractor
from outcrop.mapping.occupancy import MappingConfig, Occupancy, OccupancyMap
from outcrop.mapping.unseen_pad import grow_into_unseen
from outcrop.perception.filters import DepthFilterConfig, filter_depth
from outcrop.perception.frame import DepthFrame, SensorModel
from outcrop.planning.box_geometry import BoxGeometry, BoxProblem
from outcrop.planning.field import SigmoidField, segments_clear
from outcrop.planning.planner import PlannerConfig, PlanOutcome, build_field, plan_scene
from outcrop.planning.result import PlanStatus

__all__ = ["Navigator", "NavigatorConfig"]

_GATE_STEP_M = 0.2  # spacing of the path samples searched for openings


@dataclass(frozen=True)
class NavigatorConfig:
    """How the vehicle maps, plans and follows, in physical units.

    Attributes
    ----------
    cruise_speed_m_s : float
        Speed along the path where nothing limits it [m/s].
    vehicle_radius_m, clearance_m : float
        Vehicle size and the distance to keep from every obstacle surface beyond it [m].
    map_resolution_m : float
        OctoMap voxel edge [m].
    accel_m_s2 : float
        Acceleration and braking the reference assumes [m/s²] (below the vehicle's limit).
    lateral_accel_m_s2 : float
        Lateral acceleration allowed in turns [m/s²].
    lead_m : float
        How far the reference may run ahead of the vehicle's projection on the path [m].
    min_replan_interval_s, refresh_s : float
        Shortest time between two plans (unless blocked), longest time without a plan [s].
    switch_gain : float
        Narrow sensors only: a refresh (not a blocked path) switches to the new path only
        if it is shorter than the rest of the current one by this fraction.  Switching
        between ways round an obstacle about as long as each other makes a vehicle that
        crawls into what it has not seen dither; a wide sensor sees the corridor, and takes
        the newest plan, which also keeps re-centring the path on what it maps.
    local_radius_m : float
        Boxes within this distance of the vehicle are planned around [m].
    stop_margin_m : float
        Distance short of the sensor's range at which the vehicle must be able to stop [m].
    narrow_fov_deg, narrow_speed_m_s, narrow_extra_clearance_m : float
        A sensor whose horizontal field of view is below ``narrow_fov_deg`` (the Evo 64px:
        15°) sees too little of the corridor ahead: the vehicle flies at most
        ``narrow_speed_m_s``, plans with ``narrow_extra_clearance_m`` more clearance (it
        sees obstacles late, and partly), goes around obstacles before it tries over or
        under (it barely sees above and below), and sweeps its yaw to widen what it sees.
    scan_amplitude_deg, scan_period_s : float
        That sweep: yaw = heading + amplitude · sin(2π t / period) (narrow sensors only).
    look_ahead_m, crawl_speed_m_s : float
        Narrow sensors only: the path up to ``look_ahead_m`` ahead must have been seen
        free for the vehicle to fly faster than it can stop before the first unseen point
        of it (never slower than ``crawl_speed_m_s``); the sensor turns to that point.
    unseen_pad_m : float
        Narrow sensors only: a mapped obstacle is planned as going on this far up (down)
        where the sensor has not looked above (below) it (``mapping.unseen_pad``) [m].
    around_checks : int
        Narrow sensors only: the OMPL budget (validity checks, one run) of the try at
        going around; a way round that is not found that cheaply (a wall across the whole
        bounds) gives way to a plan over or under.
    """

    cruise_speed_m_s: float = 2.0
    vehicle_radius_m: float = 0.35
    clearance_m: float = 0.5
    map_resolution_m: float = 0.2
    accel_m_s2: float = 2.0
    lateral_accel_m_s2: float = 1.5
    lead_m: float = 1.0
    min_replan_interval_s: float = 0.1
    refresh_s: float = 1.0
    switch_gain: float = 0.05
    local_radius_m: float = 15.0
    stop_margin_m: float = 1.5
    narrow_fov_deg: float = 30.0
    narrow_speed_m_s: float = 1.0
    narrow_extra_clearance_m: float = 0.15
    scan_amplitude_deg: float = 40.0
    scan_period_s: float = 3.0
    look_ahead_m: float = 3.0
    crawl_speed_m_s: float = 0.25
    unseen_pad_m: float = 0.4
    around_checks: int = 3000

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")


class Navigator:
    """The live map and the path to one goal at a time.

    Parameters
    ----------
    bounds_min_W, bounds_max_W : (3,) metres, world ENU
        Where the vehicle may fly (the geofence); the planner keeps its clearance from them.
    sensor : SensorModel
        The depth sensor (its range limits the speed and the map's rays).
    config : NavigatorConfig
    planner : PlannerConfig, optional
    look : LookConfig, optional
        How a narrow sensor looks above and below an opening (``flight.vertical_look``).
    """

    def __init__(
        self,
        bounds_min_W: ArrayLike,
        bounds_max_W: ArrayLike,
        sensor: SensorModel,
        config: NavigatorConfig | None = None,
        planner: PlannerConfig | None = None,
        look: LookConfig | None = None,
    ) -> None:
        self.config = cfg = config or NavigatorConfig()
        self.bounds_min_W = np.asarray(bounds_min_W, dtype=np.float64).reshape(3)
        self.bounds_max_W = np.asarray(bounds_max_W, dtype=np.float64).reshape(3)
        self.sensor = sensor
        intr = sensor.intrinsics
        hfov_deg = math.degrees(2.0 * math.atan(intr.width / (2.0 * intr.fx)))
        self.is_narrow = hfov_deg < cfg.narrow_fov_deg
        self.clearance_m = cfg.clearance_m + (
            cfg.narrow_extra_clearance_m if self.is_narrow else 0.0
        )
        """The clearance planned with [m]: more for a narrow sensor, which sees obstacles late."""
        self.cruise_speed_m_s = (
            min(cfg.cruise_speed_m_s, cfg.narrow_speed_m_s)
            if self.is_narrow
            else cfg.cruise_speed_m_s
        )
        """The speed flown where nothing else limits it [m/s]."""
        self.planner = replace(planner or PlannerConfig(), clearance_m=self.clearance_m)
        self._around_planner = replace(  # a cheap try: if it fails, over or under
            self.planner,
            fallback_restarts=1,
            ompl=replace(self.planner.ompl, max_checks=cfg.around_checks),
        )
        self.occupancy = OccupancyMap(
            MappingConfig(resolution_m=cfg.map_resolution_m, max_range_m=sensor.max_range_m)
        )
        self.extractor = ObstacleExtractor(self.occupancy, ExtractionConfig(unknown="free"))
        self._seen = OccupancyMap(self.occupancy.config) if self.is_narrow else None
        self._look = (
            VerticalLook(
                self._seen,
                self.bounds_min_W,
                self.bounds_max_W,
                tube_m=cfg.vehicle_radius_m + self.clearance_m,
                keep_m=cfg.vehicle_radius_m + self.clearance_m - 0.1,
                half_vfov_rad=math.atan(intr.height / (2.0 * intr.fy)),
                config=look,
            )
            if self._seen is not None
            else None
        )
        self._gate: tuple[float, NDArray[np.float64]] | None = None  # arc length, run
        self._nod: Nod | None = None
        self.filters = DepthFilterConfig(
            min_range_m=sensor.min_range_m, max_range_m=sensor.max_range_m
        )
        self.goal_W: NDArray[np.float64] | None = None
        self.path_W = np.zeros((0, 3))
        self._s = np.zeros(0)
        self._s_ref = 0.0
        self._s_proj = 0.0
        self._v_ref = 0.0
        self._heading = 0.0
        self._unseen_W: NDArray[np.float64] | None = None
        self._path_clearance_m = self.clearance_m
        self._last_plan_s = -math.inf
        self._map_changed = False
        self._field: SigmoidField | None = None
        self._problem: BoxProblem | None = None
        self._flat: tuple[BoxProblem, SigmoidField] | None = None
        self.n_plans = 0
        self.n_fallbacks = 0
        self.n_frames = 0

    # ------------------------------------------------------------------ sense → map
    def fuse(self, frame: DepthFrame) -> None:
        """Filter one frame, insert it into the map, re-merge the boxes it changed.

        A narrow sensor's frame also goes into a second map of what has been looked at,
        where a pixel without a reading (nothing within range) counts as free space up to
        the range, so that the look-ahead can tell space seen free from space never looked
        at.  Those rays stay out of the obstacle map: passing close to an obstacle's edge
        they would wear its voxels away.
        """
        depth = filter_depth(frame.depth_m, self.filters)
        points = replace(frame, depth_m=depth).points_W(
            self.sensor.min_range_m, self.sensor.max_range_m
        )
        report = self.occupancy.insert_points(points, frame.origin_W)
        if self.extractor.update(report.changed):
            self._map_changed = True
        if self._seen is not None:
            beyond = np.float32(self.sensor.max_range_m + 1.0)
            looked = np.where(np.isfinite(depth) & (depth > 0), depth, beyond).astype(np.float32)
            rays = replace(frame, depth_m=looked).points_W(self.sensor.min_range_m, math.inf)
            self._seen.insert_points(rays, frame.origin_W)
        self.n_frames += 1

    # ------------------------------------------------------------------ plan → act
    def set_goal(self, goal_W: ArrayLike) -> None:
        """Fly to ``goal_W`` next (the path is replanned at the next update)."""
        self.goal_W = np.asarray(goal_W, dtype=np.float64).reshape(3)
        self.path_W = np.zeros((0, 3))
        self._s = np.zeros(0)

    def brake(self) -> None:
        """Forget the reference speed (after braking the vehicle starts again from rest)."""
        self._v_ref = 0.0

    def update(
        self,
        now_s: float,
        position_W: NDArray[np.float64],
        velocity_W: NDArray[np.float64],
        yaw_rad: float,
        dt_s: float,
    ) -> Command:
        """Replan if needed, then the set point for the next ``dt_s`` seconds."""
        if self.goal_W is None:
            raise RuntimeError("Navigator.update before set_goal")
        plan = self._maybe_replan(now_s, position_W)
        if len(self.path_W) < 2:
            return Command(position_W.copy(), np.zeros(3), self._scan(now_s, yaw_rad), False, plan)
        return self._follow(now_s, position_W, velocity_W, yaw_rad, dt_s, plan)

    @property
    def n_nods(self) -> int:
        """How many times a narrow sensor looked above and below an opening."""
        return 0 if self._look is None else self._look.n_nods

    def distance_to_goal(self, position_W: NDArray[np.float64]) -> float:
        assert self.goal_W is not None
        return float(np.linalg.norm(self.goal_W - position_W))

    # ------------------------------------------------------------------ planning
    def _local_field(
        self, position_W: NDArray[np.float64], extrude: bool = False
    ) -> tuple[BoxProblem, SigmoidField]:
        """The planning problem and field of the boxes near the vehicle; ``extrude`` makes
        every box span the bounds' whole height (plans that go around, never over or
        under: what a sensor with a narrow vertical view can check)."""
        assert self.goal_W is not None
        cfg = self.config
        boxes = self.extractor.boxes(centre_W=position_W, radius_m=cfg.local_radius_m)
        lo, hi = boxes.lo_W.copy(), boxes.hi_W.copy()
        if extrude:
            lo[:, 2], hi[:, 2] = self.bounds_min_W[2], self.bounds_max_W[2]
        elif self._seen is not None:  # obstacles go on where a narrow sensor has not looked
            lo, hi = grow_into_unseen(
                lo, hi, self._seen, self.config.unseen_pad_m, self.bounds_min_W, self.bounds_max_W
            )
        reach = cfg.vehicle_radius_m + self.clearance_m + 1.0
        problem = BoxProblem(
            self.bounds_min_W,
            self.bounds_max_W,
            position_W.copy(),
            self.goal_W,
            cfg.vehicle_radius_m,
            BoxGeometry(lo, hi, reach),
        )
        return problem, build_field(problem, self.planner)

    def _blocked(self, position_W: NDArray[np.float64]) -> bool:
        """Does the rest of the path lose its clearance in the current map?"""
        assert self._field is not None
        rest = self._rest_of_path(position_W)
        need = self.config.vehicle_radius_m + self._path_clearance_m - self.planner.tolerance_m
        return bool(len(rest) >= 2 and not np.all(segments_clear(self._field, rest, need)))

    def _rest_of_path(self, position_W: NDArray[np.float64]) -> NDArray[np.float64]:
        i = int(np.searchsorted(self._s, self._s_proj, side="right"))
        return np.vstack([position_W, self.path_W[i:]])

    def _maybe_replan(self, now_s: float, position_W: NDArray[np.float64]) -> PlanEvent | None:
        cfg = self.config
        since = now_s - self._last_plan_s
        trigger = None
        if len(self.path_W) < 2:
            trigger = "no path"
        if self._map_changed or self._field is None:
            self._problem, self._field = self._local_field(position_W)
            self._flat = None  # built when a narrow sensor's replan first needs it
            self._map_changed = False
            if trigger is None and self._blocked(position_W):
                trigger = "blocked"
        if trigger is None and since >= cfg.refresh_s:
            trigger = "refresh"
        if trigger is None or (trigger == "no path" and since < cfg.min_replan_interval_s):
            return None
        return self._replan(now_s, position_W, trigger)

    def _replan(self, now_s: float, position_W: NDArray[np.float64], trigger: str) -> PlanEvent:
        assert self._problem is not None and self.goal_W is not None
        cfg = self.config
        t0 = time.perf_counter()
        problem, outcome = self._plan_from(position_W)
        clearance = self.clearance_m
        if outcome.result.status == PlanStatus.START_IN_COLLISION:
            # too close already (an obstacle seen late): leave with what clearance there is
            d = problem.geometry.nearest_distance(position_W) - cfg.vehicle_radius_m
            clearance = max(0.0, d - 0.1)
            reduced = replace(self.planner, clearance_m=clearance)
            outcome = plan_scene(problem, reduced, build_field(problem, reduced))
        result = outcome.result
        reason = result.reason
        self._last_plan_s = now_s
        self.n_plans += 1
        if result.fallback is not None:
            self.n_fallbacks += 1
        path_W = result.path_W
        keep = self.is_narrow and trigger == "refresh" and not self._shorter(position_W, path_W)
        if outcome.is_success and keep:
            path_W = self._rest_of_path(position_W)  # no better way: keep to the current one
            reason = "kept the current path (the new one is not shorter)"
        elif outcome.is_success:
            self._set_path(path_W, clearance)
        elif (
            result.status == PlanStatus.START_IN_COLLISION or not outcome.metrics.is_collision_free
        ):
            # even that failed: back away from the nearest obstacle, then plan again
            self._set_path(self._escape_path(problem.geometry, position_W), 0.0)
            reason = f"{reason or 'the path touches the map'}; backing away"
        elif trigger == "blocked" or trigger == "no path":
            self.path_W = np.zeros((0, 3))  # the old path is unsafe: none until one is found
            self._s = np.zeros(0)
        if result.is_exact and not outcome.is_success and reason is None:
            reason = f"the path passes {outcome.metrics.min_clearance_m:.2f} m from the map"
        return PlanEvent(
            now_s,
            position_W.copy(),
            self.goal_W.copy(),
            path_W,
            result.status.value,
            result.fallback,
            (time.perf_counter() - t0) * 1e3,
            reason,
            trigger,
        )

    def _shorter(self, position_W: NDArray[np.float64], path_W: NDArray[np.float64]) -> bool:
        """Is ``path_W`` shorter than the rest of the current path by ``switch_gain``?
        (A refresh that found a way no shorter keeps the current one: switching between
        equally good ways round an obstacle makes the vehicle dither.)"""
        assert self.goal_W is not None
        if len(self.path_W) < 2 or not np.allclose(self.path_W[-1], self.goal_W):
            return True  # the current path does not go there (backing away)
        current = arc_lengths(self._rest_of_path(position_W))[-1]
        return arc_lengths(path_W)[-1] < current * (1.0 - self.config.switch_gain)

    def _plan_from(self, start_W: NDArray[np.float64]) -> tuple[BoxProblem, PlanOutcome]:
        """Plan from ``start_W`` to the goal in the local map; a narrow sensor tries around
        first (it barely sees above and below)."""
        assert self._problem is not None and self._field is not None and self.goal_W is not None
        problem = replace(self._problem, start_W=start_W.copy(), goal_W=self.goal_W)
        if self.is_narrow:
            if self._flat is None:
                self._flat = self._local_field(self._problem.start_W, extrude=True)
            flat, flat_field = self._flat
            flat = replace(flat, start_W=start_W.copy(), goal_W=self.goal_W)
            outcome = plan_scene(flat, self._around_planner, flat_field)
            if outcome.is_success:
                return problem, _level(outcome)
        return problem, plan_scene(problem, self.planner, self._field)

    def _escape_path(self, geometry: BoxGeometry, position_W: NDArray[np.float64]) -> NDArray:
        """A short straight path directly away from the nearest box, to where the vehicle
        keeps radius + clearance (the distance's gradient, by central differences)."""
        cfg = self.config
        h = 0.05
        grad = np.array(
            [
                geometry.nearest_distance(position_W + h * e)
                - geometry.nearest_distance(position_W - h * e)
                for e in np.eye(3)
            ]
        )
        n = float(np.linalg.norm(grad))
        away = grad / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])
        need = cfg.vehicle_radius_m + self.clearance_m - geometry.nearest_distance(position_W)
        target = np.clip(position_W + away * max(need, 0.2), self.bounds_min_W, self.bounds_max_W)
        return np.vstack([position_W, target])

    def _set_path(self, path_W: NDArray[np.float64], clearance_m: float) -> None:
        self.path_W = path_W
        self._s = arc_lengths(path_W)
        self._s_ref = 0.0
        self._s_proj = 0.0
        self._path_clearance_m = clearance_m

    # ------------------------------------------------------------------ following
    def _point_at(self, s: float) -> NDArray[np.float64]:
        return point_at(self.path_W, self._s, s)

    def _tangent(self, s: float) -> NDArray[np.float64]:
        return tangent(self.path_W, self._s, s)

    def _speed_limit(self, yaw_rad: float) -> float:
        cfg = self.config
        s_end = float(self._s[-1])
        a = cfg.accel_m_s2
        limit = min(self.cruise_speed_m_s, math.sqrt(2.0 * a * max(s_end - self._s_ref, 0.0)))
        sensing = max(self.sensor.max_range_m - cfg.stop_margin_m, 0.5)
        limit = min(limit, math.sqrt(2.0 * a * sensing))
        # turns ahead: v_i <= sqrt(a_lat / curvature_i), reachable by braking from here
        turns = turn_speed_limit(self.path_W, self._s, self._s_ref, a, cfg.lateral_accel_m_s2)
        limit = min(limit, turns)
        if self.is_narrow:  # only as fast as the seen-free path ahead allows stopping
            seen = self._seen_free_ahead_m()
            limit = min(limit, max(cfg.crawl_speed_m_s, math.sqrt(2.0 * a * max(seen - 0.5, 0.0))))
            if self._gate is not None:  # stop short of an opening not looked at
                assert self._look is not None
                short = self._gate[0] - self._look.config.standoff_m - self._s_ref
                limit = min(limit, math.sqrt(2.0 * a * max(short, 0.0)))
        # the sensor must look where the vehicle goes
        heading = self._tangent(self._s_ref)
        if float(np.linalg.norm(heading[:2])) > 0.2:
            error = abs(_wrap(math.atan2(heading[1], heading[0]) - yaw_rad))
            if self.is_narrow:  # the sweep looks that far to either side anyway
                error = max(0.0, error - math.radians(cfg.scan_amplitude_deg))
            limit *= max(0.15, math.cos(min(error, math.pi / 2)))
        return limit

    def _seen_free_ahead_m(self) -> float:
        """Path length from the vehicle to the first point of the path the map has not
        seen free (up to ``look_ahead_m``); also remembers where that point is."""
        cfg = self.config
        offsets = np.arange(0.0, cfg.look_ahead_m + 1e-9, 0.5 * cfg.map_resolution_m)
        points = np.array([self._point_at(self._s_proj + d) for d in offsets])
        assert self._seen is not None
        unknown = self._seen.query(points) == int(Occupancy.UNKNOWN)
        if not np.any(unknown):
            self._unseen_W = None
            return cfg.look_ahead_m
        i = int(np.argmax(unknown))
        self._unseen_W = points[i]
        return float(offsets[i])

    def _next_gate(self) -> tuple[float, NDArray[np.float64]] | None:
        """Arc length and points of the next opening ahead whose sill and lintel the
        sensor has not seen (``flight.vertical_look``), if any."""
        assert self._look is not None and self._problem is not None
        look = self._look.config
        offsets = np.arange(look.min_ahead_m, look.search_m + 1e-9, _GATE_STEP_M)
        offsets = offsets[self._s_proj + offsets < self._s[-1]]
        s = self._s_proj + offsets
        points = np.array([self._point_at(v) for v in s]).reshape(-1, 3)
        tangents = np.array([self._tangent(v) for v in s]).reshape(-1, 3)
        gate = self._look.find_gate(points, tangents, self._problem.geometry)
        return None if gate is None else (float(s[gate[0]]), gate[1])

    def _scan(self, now_s: float, heading_rad: float) -> float:
        """The yaw set point about ``heading_rad``: swept for a narrow sensor."""
        if not self.is_narrow:
            return heading_rad
        cfg = self.config
        sweep = math.radians(cfg.scan_amplitude_deg) * math.sin(
            2.0 * math.pi * now_s / cfg.scan_period_s
        )
        return _wrap(heading_rad + sweep)

    def _follow(
        self,
        now_s: float,
        position_W: NDArray[np.float64],
        velocity_W: NDArray[np.float64],
        yaw_rad: float,
        dt_s: float,
        plan: PlanEvent | None,
    ) -> Command:
        cfg = self.config
        if self._nod is not None:
            return self._nodding(now_s, position_W, plan)
        self._s_proj = project(self.path_W, self._s, position_W, self._s_proj)
        self._s_ref = max(self._s_ref, self._s_proj)
        self._gate = self._next_gate() if self.is_narrow else None
        limit = self._speed_limit(yaw_rad)
        self._v_ref = min(limit, self._v_ref + cfg.accel_m_s2 * dt_s)
        self._s_ref = min(self._s_ref + self._v_ref * dt_s, self._s_proj + cfg.lead_m, self._s[-1])
        target = self._point_at(self._s_ref)
        if (
            self._gate is not None
            and self._v_ref < 0.05
            and float(np.linalg.norm(velocity_W)) < 0.3
        ):
            assert self._look is not None and self._problem is not None
            self._nod = self._look.plan_nod(now_s, target, self._gate[1], self._problem.geometry)
            self._gate = None
            if self._nod is not None:
                return self._nodding(now_s, position_W, plan)
        tangent = self._tangent(self._s_ref)
        velocity = self._v_ref * tangent
        look = self._point_at(self._s_ref + 2.0) - position_W
        if float(np.linalg.norm(look[:2])) > 0.5:
            self._heading = math.atan2(look[1], look[0])
        yaw = self._scan(now_s, self._heading)
        unseen = self._gate[1][0] if self._gate is not None else self._unseen_W
        if unseen is not None:  # a narrow sensor looks at the opening, or the unseen path
            to_unseen = unseen - position_W
            if float(np.linalg.norm(to_unseen[:2])) > 0.3:
                yaw = math.atan2(to_unseen[1], to_unseen[0])
        return Command(target, velocity, yaw, True, plan)

    def _nodding(
        self, now_s: float, position_W: NDArray[np.float64], plan: PlanEvent | None
    ) -> Command:
        """Hold over the nod's anchor, rising and sinking, looking at the opening."""
        nod = self._nod
        assert nod is not None
        dz, vz = nod.offset(now_s)
        if nod.is_done(now_s):
            self._nod = None
            self._v_ref = 0.0
        to_gate = nod.gate_W - position_W
        yaw = math.atan2(to_gate[1], to_gate[0])
        up = np.array([0.0, 0.0, 1.0])
        return Command(nod.anchor_W + dz * up, vz * up, yaw, True, plan)


def _level(outcome: PlanOutcome) -> PlanOutcome:
    """An around-only path (among boxes of full height, where any height is as good) at
    the height running straight from its start to its goal: a narrow sensor sees little
    above and below, so it should not climb or sink on the way."""
    return replace(outcome, result=replace(outcome.result, path_W=level(outcome.result.path_W)))


def _wrap(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi
