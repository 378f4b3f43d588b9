"""Sense → map → plan: the live map, replanning, and the set point along the path.

Depth frames are fused into the live map (``outcrop.flight.live_map``).  Unknown space is
assumed free (optimistic): the sensor looks where the vehicle goes — the yaw follows the
path — and the speed is held below what the vehicle can stop within the sensor's range, so
unknown space is seen before it is entered.

The path is replanned (``outcrop.planning.planner``, safe-zone with OMPL fallback, on the
boxes within ``local_radius_m`` of the vehicle) when

- there is no path, or the goal changed;
- the map changed and the rest of the path no longer keeps the clearance (new obstacles);
- ``refresh_s`` passed since the last plan (a shorter way may have opened);

at most every ``min_replan_interval_s`` (10 Hz by default) unless the path is blocked.

The set point runs along the path (``outcrop.flight.path_follower``).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.flight.depth_sensor import FORWARD_CAM2BODY, body_to_world
from outcrop.flight.live_map import LiveMap
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.path_follower import PathFollower
from outcrop.flight.path_track import arc_lengths, level
from outcrop.flight.strategy import Command, PlanEvent
from outcrop.flight.vertical_look import LookConfig, VerticalLook
from outcrop.mapping.extract import ObstacleExtractor
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.perception.frame import DepthFrame, SensorModel
from outcrop.planning.box_geometry import BoxGeometry, BoxProblem
from outcrop.planning.field import SigmoidField, segments_clear
from outcrop.planning.planner import PlannerConfig, PlanOutcome, build_field, plan_scene
from outcrop.planning.result import PlanStatus

__all__ = ["Navigator"]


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
        How a narrow sensor looks above and below an opening (``outcrop.flight.vertical_look``).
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
        self.map = LiveMap(sensor, cfg.map_resolution_m, keeps_seen=self.is_narrow)
        self._look = (
            VerticalLook(
                self.map.seen,
                self.bounds_min_W,
                self.bounds_max_W,
                tube_m=cfg.vehicle_radius_m + self.clearance_m,
                keep_m=cfg.vehicle_radius_m + self.clearance_m - 0.1,
                half_vfov_rad=math.atan(intr.height / (2.0 * intr.fy)),
                config=look,
            )
            if self.map.seen is not None
            else None
        )
        self._follower = PathFollower(
            cfg, sensor, self.cruise_speed_m_s, self.is_narrow, self.map, self._look
        )
        self.goal_W: NDArray[np.float64] | None = None
        self._path_clearance_m = self.clearance_m
        self._last_plan_s = -math.inf
        self._map_changed = False
        self._field: SigmoidField | None = None
        self._problem: BoxProblem | None = None
        self._flat: tuple[BoxProblem, SigmoidField] | None = None
        self.n_plans = 0
        self.n_fallbacks = 0

    # ------------------------------------------------------------------ sense → map
    def fuse(self, frame: DepthFrame) -> None:
        """Fuse one frame into the live map (``outcrop.flight.live_map``)."""
        if self.map.fuse(frame):
            self._map_changed = True

    @property
    def occupancy(self) -> OccupancyMap:
        """The live map's OctoMap."""
        return self.map.occupancy

    @property
    def extractor(self) -> ObstacleExtractor:
        """The live map's obstacle boxes."""
        return self.map.extractor

    def warm_up(self) -> None:
        """Compile the kernels of fusing, planning and following before the flight.

        numba compiles each kernel on its first call (seconds with a cold cache): inside a
        control tick that stalls the loop until the set-point watchdog cuts the stream.  A
        throwaway navigator of the same sensor and parameters fuses one frame of a wall
        2 m ahead and flies a few ticks toward a goal past it; this navigator's map, path
        and counts are untouched, and no simulated time passes.
        """
        look = None if self._look is None else self._look.config
        other = Navigator(
            [-5.0, -5.0, 0.0], [10.0, 5.0, 5.0], self.sensor, self.config, self.planner, look
        )
        intr = self.sensor.intrinsics
        wall_m = min(max(2.0, 1.5 * self.sensor.min_range_m), 0.9 * self.sensor.max_range_m)
        position, dt_s = np.array([0.0, 0.0, 2.0]), 0.05
        cam2world = body_to_world(position, 0.0, 0.0, 0.0) @ FORWARD_CAM2BODY  # facing east
        depth = np.full((intr.height, intr.width), wall_m, dtype=np.float32)
        other.fuse(DepthFrame(depth, intr, cam2world, 0.0, self.sensor.name))
        other.set_goal([8.0, 0.0, 2.0])
        for tick in range(3):
            other.update(tick * dt_s, position, np.zeros(3), 0.0, dt_s)

    # ------------------------------------------------------------------ plan → act
    def set_goal(self, goal_W: ArrayLike) -> None:
        """Fly to ``goal_W`` next (the path is replanned at the next update)."""
        # an array of its own: a read-only one (a mission's waypoint) would be another type
        # to numba's kernels, compiled in flight on first use
        self.goal_W = np.array(goal_W, dtype=np.float64).reshape(3)
        self._follower.clear()

    def brake(self) -> None:
        """Forget the reference speed (after braking the vehicle starts again from rest)."""
        self._follower.brake()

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
        position_W = np.array(position_W, dtype=np.float64)  # its own, as the goal (set_goal)
        plan = self._maybe_replan(now_s, position_W)
        if len(self.path_W) < 2:
            yaw = self._follower.scan(now_s, yaw_rad)
            return Command(position_W.copy(), np.zeros(3), yaw, False, plan)
        geometry = None if self._problem is None else self._problem.geometry
        return self._follower.follow(now_s, position_W, velocity_W, yaw_rad, dt_s, geometry, plan)

    @property
    def path_W(self) -> NDArray[np.float64]:
        """The path being flown, (N, 3) metres, world ENU (N = 0: none)."""
        return self._follower.path_W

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
        lo, hi = self.map.local_boxes(
            position_W,
            cfg.local_radius_m,
            self.bounds_min_W,
            self.bounds_max_W,
            extrude,
            cfg.unseen_pad_m,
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
        rest = self._follower.rest_of_path(position_W)
        need = self.config.vehicle_radius_m + self._path_clearance_m - self.planner.tolerance_m
        return bool(len(rest) >= 2 and not np.all(segments_clear(self._field, rest, need)))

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
            # no better way: keep to the current one
            path_W = self._follower.rest_of_path(position_W)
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
            self._follower.clear()  # the old path is unsafe: none until one is found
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
        current = arc_lengths(self._follower.rest_of_path(position_W))[-1]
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
        self._follower.set_path(path_W)
        self._path_clearance_m = clearance_m



def _level(outcome: PlanOutcome) -> PlanOutcome:
    """An around-only path (among boxes of full height, where any height is as good) at
    the height running straight from its start to its goal: a narrow sensor sees little
    above and below, so it should not climb or sink on the way."""
    return replace(outcome, result=replace(outcome.result, path_W=level(outcome.result.path_W)))
