"""Sense → map → plan: the live map, replanning, and the set point along the path.

Depth frames are fused into the live map (``outcrop.flight.live_map``).  Unknown space is
assumed free (optimistic): the sensor looks where the vehicle goes — the yaw follows the
path — and the speed is held below what the vehicle can stop within the sensor's range, so
unknown space is seen before it is entered.

The path is replanned (``outcrop.flight.replanner``: when there is no path, when the map
changed and the rest of the path lost its clearance, and once a second) by the planner
(``outcrop.planning.planner``: safe-zone, the clearance grid, OMPL) on the boxes within
``local_radius_m`` of the vehicle, in the planning process beside the control tick
(``outcrop.flight.plan_worker``) on a snapshot (``outcrop.flight.replan``: the wanted
clearance where it fits, down to the floor where it does not).  Meanwhile the set point
runs on along the current path (``outcrop.flight.path_follower``), holding short of where
the newest map blocks it; with no path yet it holds where it is, and when a goal cannot
be reached (``unreachable``) the runner ends the flight.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import partial

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.flight.blind_look import BlindConfig, BlindLook
from outcrop.flight.landing import LAND_DRIFT_M, LandingRoute, landing_route
from outcrop.flight.live_map import LiveMap
from outcrop.flight.looked_at import LookedAt
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.path_follower import PathFollower
from outcrop.flight.replan import Snapshot, away_from_boxes, warm_up
from outcrop.flight.replanner import Replanner
from outcrop.flight.strategy import Command
from outcrop.flight.vertical_look import LookConfig, VerticalLook
from outcrop.mapping.extract import ObstacleExtractor
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.perception.frame import DepthFrame, SensorModel
from outcrop.perception.mount import FORWARD_CAM2BODY, body_to_world
from outcrop.planning.box_geometry import BoxGeometry
from outcrop.planning.planner import PlannerConfig

__all__ = ["Navigator"]

# at rest at the end of a path to a stand-in for the goal (the goal is too close to rock)
_PARKED_M, _PARKED_M_S, _PARKED_S = 0.3, 0.2, 2.0
_HOLD_M_S = 0.3  # slower than this, the vehicle may hold while a first plan is made
_PUSH_GAIN_1_S, _PUSH_MAX_M_S = 5.0, 1.0  # keeping off rock below the floor
_PUSH_FROM_M = 0.1  # ... and this much above it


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
    blind : BlindConfig, optional
        How a wide sensor backs off to look where a steep path goes into space it has not
        seen (``outcrop.flight.blind_look``).
    """

    def __init__(
        self,
        bounds_min_W: ArrayLike,
        bounds_max_W: ArrayLike,
        sensor: SensorModel,
        config: NavigatorConfig | None = None,
        planner: PlannerConfig | None = None,
        look: LookConfig | None = None,
        blind: BlindConfig | None = None,
    ) -> None:
        self.config = cfg = config or NavigatorConfig()
        self.bounds_min_W = np.asarray(bounds_min_W, dtype=np.float64).reshape(3)
        self.bounds_max_W = np.asarray(bounds_max_W, dtype=np.float64).reshape(3)
        self.sensor = sensor
        intr = sensor.intrinsics
        self.is_narrow = math.degrees(intr.hfov_rad) < cfg.narrow_fov_deg
        self.clearance_m = cfg.clearance_m + (
            cfg.narrow_extra_clearance_m if self.is_narrow else 0.0
        )
        """The clearance wanted round the vehicle's own moves (landing, looks, backing off)
        and below which a path is flown slowly [m]: more for a narrow sensor, which sees
        obstacles late.  Paths are planned with the user's plus a margin
        (``Replanner.margin_m``) and said to keep the user's."""
        self.cruise_speed_m_s = (
            min(cfg.cruise_speed_m_s, cfg.narrow_speed_m_s)
            if self.is_narrow
            else cfg.cruise_speed_m_s
        )
        """The speed flown where nothing else limits it [m/s]."""
        self.floor_m = min(cfg.min_clearance_m, self.clearance_m)
        """The least clearance a path may be planned with where the wanted one fits nowhere [m]."""
        self.mapped_clearance_m = math.nan
        """The vehicle's distance to mapped rock beyond its radius at the last update [m]
        (NaN: no map yet)."""
        self.planner = replace(planner or PlannerConfig(), clearance_m=self.clearance_m)
        around = replace(  # a cheap try: if it fails, over or under
            self.planner,
            fallback_restarts=1,
            ompl=replace(self.planner.ompl, max_checks=cfg.around_checks),
        )
        self.map = LiveMap(sensor, cfg.map_resolution_m, keeps_seen=self.is_narrow)
        self.looked_at = LookedAt(sensor, self.map.occupancy)
        """Where the sensor has looked (a landing goes down a column it has)."""
        self._look = (
            VerticalLook(
                self.map.seen,
                self.bounds_min_W,
                self.bounds_max_W,
                tube_m=cfg.vehicle_radius_m + self.clearance_m,
                keep_m=cfg.vehicle_radius_m + self.clearance_m - 0.1,
                half_vfov_rad=0.5 * intr.vfov_rad,
                config=look,
            )
            if self.map.seen is not None
            else None
        )
        self._blind = (
            None
            if self.is_narrow
            else BlindLook(
                self.map.occupancy,
                self.looked_at.is_looked_at,
                self.bounds_min_W,
                self.bounds_max_W,
                radius_m=cfg.vehicle_radius_m,
                keep_m=cfg.vehicle_radius_m + self.clearance_m,
                half_vfov_rad=0.5 * intr.vfov_rad,
                config=blind,
            )
        )
        self._follower = PathFollower(
            cfg, sensor, self.cruise_speed_m_s, self.is_narrow, self.map, self._look, self._blind
        )
        self._plans = Replanner(
            cfg,
            self.bounds_min_W,
            self.bounds_max_W,
            self.clearance_m,
            self.floor_m,
            self.is_narrow,
            self.planner,
            around,
            self.map,
            self._follower,
        )
        self._parked_since_s: float | None = None
        self._warm_snapshot: Snapshot | None = None  # a plan to warm the planning process
        self._hold_W: NDArray[np.float64] | None = None  # where it waits for a first plan

    # ------------------------------------------------------------------ sense → map
    def fuse(self, frame: DepthFrame) -> None:
        """Fuse one frame into the live map (``outcrop.flight.live_map``)."""
        if self.map.fuse(frame):
            self._plans.map_changed = True
        self.looked_at.add(frame.cam2world)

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
        2 m ahead, flies a few ticks toward a goal past it, asks the map about a point and
        looks for a landing column; this navigator's map, path and counts are untouched,
        and no simulated time passes.
        """
        look = None if self._look is None else self._look.config
        blind = None if self._blind is None else self._blind.config
        other = Navigator(
            [-5.0, -5.0, 0.0], [10.0, 5.0, 5.0], self.sensor, self.config, self.planner, look,
            blind,
        )  # fmt: skip
        intr = self.sensor.intrinsics
        wall_m = min(max(2.0, 1.5 * self.sensor.min_range_m), 0.9 * self.sensor.max_range_m)
        position, dt_s = np.array([0.0, 0.0, 2.0]), 0.05
        cam2world = body_to_world(position, 0.0, 0.0, 0.0) @ FORWARD_CAM2BODY  # facing east
        depth = np.full((intr.height, intr.width), wall_m, dtype=np.float32)
        other.fuse(DepthFrame(depth, intr, cam2world, 0.0, self.sensor.name))
        other.set_goal([8.0, 0.0, 2.0])
        for tick in range(3):  # plans run inline until a flight gives the clock
            other.update(tick * dt_s, position, np.zeros(3), 0.0, dt_s)
        other.landing_route(position, np.array([position - [1.0, 0.0, 0.0], position]))
        other.occupancy.query(position[None, :])  # what a steep descent asks of the map
        self._warm_snapshot = other._plans.last_snapshot  # for the planning process

    def use_clock(self, simulated: bool) -> None:
        """Plan beside the control loop from now on (in the planning process, which this
        starts and warms up), paced against the planner's wall-clock time when mission time
        is ``simulated`` (``outcrop.flight.plan_worker``) unless the configuration's
        ``pace_planning`` is off; until then plans run inline, in the update that starts
        them."""
        worker = self._plans.worker
        if simulated and not self.config.pace_planning:
            return
        worker.mode = "paced" if simulated else "beside"
        warm = self._warm_snapshot
        worker.start(None if warm is None else partial(warm_up, warm))

    def close(self) -> None:
        """Stop planning (a plan still running finishes on its own)."""
        self._plans.worker.close()

    @property
    def goal_W(self) -> NDArray[np.float64] | None:
        """The goal flown to (None before ``set_goal``)."""
        return self._plans.goal_W

    @property
    def goal_note(self) -> str | None:
        """Why the path ends somewhere else than the goal (the map puts it too close to
        rock), if it does."""
        return self._plans.goal_note

    @property
    def n_plans(self) -> int:
        return self._plans.n_plans

    @property
    def n_fallbacks(self) -> int:
        return self._plans.n_fallbacks

    @property
    def n_abandoned(self) -> int:
        """Plans abandoned at their deadline."""
        return self._plans.worker.n_abandoned

    @property
    def planning_wait_s(self) -> float:
        """Wall-clock time the ticks waited in lock-step for the planner to catch up with
        simulated time [s] (pacing: not the ticks' own work)."""
        return self._plans.worker.paced_wait_s

    @property
    def path_clearance_m(self) -> float:
        """The clearance the path being flown keeps from the map [m] (NaN: no path)."""
        return self._plans.path_clearance_m if len(self.path_W) >= 2 else math.nan

    def landing_route(
        self, position_W: NDArray[np.float64], track_W: NDArray[np.float64]
    ) -> LandingRoute:
        """Where to land from ``position_W``, having flown ``track_W`` ((T, 3), oldest
        first): down a column that keeps the wanted clearance from the map with room for
        PX4's drift in its landing mode and that the sensor has looked at, here, level
        nearby, or back along the track (``outcrop.flight.landing``)."""
        here = np.asarray(position_W, dtype=np.float64)
        radius = self.config.vehicle_radius_m
        need = radius + self.clearance_m + LAND_DRIFT_M
        boxes = self.map.extractor.boxes()  # all of them: the track may go far back
        geometry = BoxGeometry(boxes.lo_W, boxes.hi_W, reach_m=2.0 * need)
        return landing_route(
            geometry, here, need, radius + self.floor_m,
            self.bounds_min_W, self.bounds_max_W, self.looked_at.is_looked_at, track_W,
        )  # fmt: skip

    def unreachable(self, now_s: float) -> str | None:
        """Why the goal cannot be reached: no plan kept the clearance floor for
        ``unreachable_after_s``, or the vehicle has stopped at the closest point to a goal
        that the map puts too close to rock; None while there is a way (or hope of one)."""
        parked = self._parked_since_s
        if parked is not None and now_s - parked >= _PARKED_S:
            return f"{self.goal_note}; stopped there"
        return self._plans.unreachable(now_s)

    # ------------------------------------------------------------------ plan → act
    def set_goal(self, goal_W: ArrayLike) -> None:
        """Fly to ``goal_W`` next (the path is replanned at the next update)."""
        # an array of its own: a read-only one (a mission's waypoint) would be another type
        # to numba's kernels, compiled in flight on first use
        self._plans.set_goal(np.array(goal_W, dtype=np.float64).reshape(3))
        self._parked_since_s = None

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
        plan = self._plans.step(now_s, position_W)
        parked = (
            self.goal_note is not None
            and len(self.path_W) >= 2
            and float(np.linalg.norm(self.path_W[-1] - position_W)) < _PARKED_M
            and float(np.linalg.norm(velocity_W)) < _PARKED_M_S
        )
        if not parked:
            self._parked_since_s = None
        elif self._parked_since_s is None:
            self._parked_since_s = now_s
        if len(self.path_W) < 2:
            yaw = self._follower.scan(now_s, yaw_rad)
            # a first plan on its way, the vehicle nearly at rest: holding is safe
            waiting = self._plans.worker.busy and self._plans.failing_since_s is None
            if not waiting or float(np.linalg.norm(velocity_W)) > _HOLD_M_S:
                self._hold_W = None
                return Command(position_W.copy(), np.zeros(3), yaw, False, plan)
            if self._hold_W is None:
                self._hold_W = position_W.copy()
            return Command(self._hold_W.copy(), np.zeros(3), yaw, True, plan)
        self._hold_W = None
        problem = self._plans.problem
        geometry = None if problem is None else problem.geometry
        command = self._follower.follow(
            now_s, position_W, velocity_W, yaw_rad, dt_s, geometry, plan
        )
        return self._kept_off(command, position_W, geometry)

    def _kept_off(
        self, command: Command, position_W: NDArray[np.float64], geometry: BoxGeometry | None
    ) -> Command:
        """The command kept off mapped rock closer than the floor: its set point moved out
        to where it keeps the floor, and the vehicle pushed straight away from rock it is
        closer to than that.  PX4's estimate drifts by tenths of a metre per second and its
        position loop lags; a set point beside rock does not hold the vehicle off it."""
        if geometry is None:
            self.mapped_clearance_m = math.nan
            return command
        radius = self.config.vehicle_radius_m
        self.mapped_clearance_m = float(geometry.nearest_distance(position_W)) - radius
        floor = radius + self.floor_m
        target = command.position_W
        deficit, away = _below(geometry, target, floor)
        target = target + deficit * away
        deficit, away = _below(geometry, position_W, floor + _PUSH_FROM_M)
        push = min(_PUSH_GAIN_1_S * deficit, _PUSH_MAX_M_S) * away
        return replace(command, position_W=target, velocity_W=command.velocity_W + push)

    @property
    def path_W(self) -> NDArray[np.float64]:
        """The path being flown, (N, 3) metres, world ENU (N = 0: none)."""
        return self._follower.path_W

    @property
    def n_nods(self) -> int:
        """How many times a narrow sensor looked above and below an opening."""
        return 0 if self._look is None else self._look.n_nods

    @property
    def n_backoffs(self) -> int:
        """How many times a wide sensor backed off to look where a steep path went."""
        return 0 if self._blind is None else self._blind.n_backoffs

    def distance_to_goal(self, position_W: NDArray[np.float64]) -> float:
        assert self.goal_W is not None
        return float(np.linalg.norm(self.goal_W - position_W))


def _below(
    geometry: BoxGeometry, point_W: NDArray[np.float64], need_m: float
) -> tuple[float, NDArray[np.float64]]:
    """How far ``point_W`` is closer than ``need_m`` to the boxes [m] (0 when it is not),
    and the unit direction straight away from them (zeros where there is none)."""
    gap = geometry.nearest_distance(point_W)
    away = None if gap >= need_m else away_from_boxes(geometry, point_W)
    return (0.0, np.zeros(3)) if away is None else (need_m - gap, away)
