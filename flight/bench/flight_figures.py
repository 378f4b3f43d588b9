"""A flight of the flight bench, embedded or on PX4 SITL: its sensor, navigator and
mission (:func:`bench_flight_setup`), the clearance it wants (:func:`bench_clearance_m`),
and its figures (:func:`flight_figures`; success as ``outcrop.flight.bench.flights``
defines it)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from outcrop.flight.depth_sensor import DepthSensorConfig, SceneDepthSensor
from outcrop.flight.flight_result import FlightResult
from outcrop.flight.mission import Mission
from outcrop.flight.navigator import Navigator
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.planning.scene import Scene

__all__ = [
    "CRUISE_M_S", "GOAL_ERROR_M", "KEPT_FRACTION", "bench_clearance_m", "bench_flight_setup",
    "flight_figures", "flown_to_planned",
]  # fmt: skip

CLEARANCE_M = 0.5
FLOOR_M = NavigatorConfig().min_clearance_m
KEPT_FRACTION = 0.8  # a flight keeps >= this share of the clearance each path was planned with
GOAL_ERROR_M = 0.3  # and stops this close to the goal
CRUISE_M_S = 2.0


def bench_flight_setup(
    scene: Scene, sensor: str, seed: int
) -> tuple[SceneDepthSensor, Navigator, Mission]:
    """A bench flight's depth sensor, navigator and mission in ``scene``."""
    depth = SceneDepthSensor(scene, DepthSensorConfig(model=sensor, seed=seed))
    nav_cfg = NavigatorConfig(
        cruise_speed_m_s=CRUISE_M_S,
        vehicle_radius_m=scene.vehicle_radius_m,
        clearance_m=bench_clearance_m(scene),
    )
    navigator = Navigator(scene.bounds_min_W, scene.bounds_max_W, depth.model, nav_cfg)
    return depth, navigator, Mission.to_goal(scene.goal_W, CRUISE_M_S)


def flight_figures(
    family: str,
    seed: int,
    sensor: str,
    scene: Scene,
    navigator: Navigator,
    result: FlightResult,
    crashed: bool,
    wall_s: float,
) -> dict:
    """A bench flight's figures as a JSON-ready dict (see the module docstring)."""
    cruise_start = result.track_W[0] if result.track_W else scene.start_W
    straight = float(np.linalg.norm(scene.goal_W - cruise_start))
    clearance = result.min_clearance_m
    kept = flown_to_planned(result.track_true_clearance_m, result.track_clearance_m)
    success = (
        result.status == "REACHED"
        and not crashed
        and clearance is not None
        and kept >= KEPT_FRACTION
        and (result.goal_error_m or 0.0) <= GOAL_ERROR_M
    )
    lat = np.asarray(result.latencies_s) * 1e3
    tick = np.asarray(result.tick_ms)
    track_clr = np.asarray(result.track_true_clearance_m, dtype=float)
    return {
        "family": family,
        "seed": seed,
        "sensor": sensor,
        "status": result.status,
        "reason": result.reason,
        "success": bool(success),
        "crashed": crashed,
        "time_s": round(result.time_s, 2),
        "cruise_m_s": navigator.cruise_speed_m_s,
        "time_ratio": round(result.time_s / (straight / navigator.cruise_speed_m_s), 3),
        "min_clearance_m": None if clearance is None else round(clearance, 3),
        "clearance_p5_m": round(float(np.percentile(track_clr, 5)), 3) if len(track_clr) else None,
        "clearance_m": navigator.config.clearance_m,
        "flown_to_planned": round(kept, 3),
        "time_below_clearance_s": round(result.time_below_clearance_s, 2),
        "low_clearance_legs": result.low_clearance_legs,
        "goal_error_m": None if result.goal_error_m is None else round(result.goal_error_m, 3),
        "replans": result.replans,
        "fallbacks": result.fallbacks,
        "abandoned": result.abandoned_plans,
        "tick_p99_ms": round(float(np.percentile(tick, 99)), 2) if len(tick) else None,
        "tick_max_ms": round(float(tick.max()), 2) if len(tick) else None,
        "nods": navigator.n_nods,
        "backoffs": navigator.n_backoffs,
        "failsafes": len(result.failsafes),
        "latency_ms": [round(float(v), 2) for v in lat],
        "plan_ms": [round(float(v), 2) for v in result.plan_ms],
        "wall_s": round(wall_s, 2),
    }


def bench_clearance_m(scene: Scene) -> float:
    """The clearance a bench flight wants: ``CLEARANCE_M``, lowered to fit a goal at a
    photo stand-off (as a user would: 5 cm less than the goal has beyond the vehicle
    radius), never below the navigator's 0.2 m floor."""
    room = scene.geometry.nearest_distance(scene.goal_W) - scene.vehicle_radius_m - 0.05
    return float(np.clip(room, FLOOR_M, CLEARANCE_M))


def flown_to_planned(flown_m: Sequence[float], planned_m: Sequence[float]) -> float:
    """The smallest ratio, over the ticks, of the clearance flown (the world's) to the
    clearance of the path being flown (what it was planned with); 1 with no such tick.
    Ticks with no path, or backing away (planned with none), do not count."""
    flown, planned = np.asarray(flown_m, dtype=float), np.asarray(planned_m, dtype=float)
    n = min(len(flown), len(planned))
    flown, planned = flown[:n], planned[:n]
    use = np.isfinite(planned) & (planned > 0.0)
    return float(np.min(flown[use] / planned[use], initial=1.0)) if np.any(use) else 1.0
