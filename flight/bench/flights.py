"""``outcrop bench flight``: closed-loop flights with the map unknown at take-off.

For each scene family and seed, and for each sensor model (RealSense D435, TeraRanger
Evo 64px), the simulated PX4 takes off under the scene's start and flies to its goal
knowing only what its own sensor sees (``outcrop.flight.bench.lockstep_flight``: the same
runner, navigator and supervisor as ``outcrop fly``, the simulator stepped in simulated
time, seeded gusts; planning runs on its thread beside the tick, simulated time paced
against it).  The families (``outcrop.planning.scenarios``): pillar forests (``forest``,
and ``forest-dense`` with 3× the pillars), walls with a window, U-traps, outcrop faces,
faces whose top is above the bounds (``tall-face``: no way over), and goals at a photo
stand-off 0.6–1.0 m from a buttress or under an overhang (``standoff``, flown with the
clearance lowered to fit the goal, :func:`bench_clearance_m`).  Per flight:

- success: REACHED, no crash, at every tick the true clearance ≥ ``KEPT_FRACTION`` × the
  clearance the path being flown was planned with, and stopped within ``GOAL_ERROR_M``
  of the goal;
- time to goal against the straight-line distance over the cruise speed flown (2 m/s; the
  navigator holds a narrow sensor such as the Evo 64px to 1 m/s);
- replans, fallbacks, plans abandoned at their deadline, failsafes, the Evo's looks above
  and below openings (``outcrop.flight.vertical_look``), the RealSense's back-offs to look
  where a steep path goes (``outcrop.flight.blind_look``); loop latency (frame in → set
  point out, wall clock) and the control tick's own wall-clock work (its period in real
  time, when above 50 ms), both without lock-step's waits for the planner; the tick's
  work leaves out the simulated sensor's rendering (a live sensor's driver delivers
  frames), not the fusion of the frame.

Writes ``flight.json`` (every flight) and prints a table with the targets.
"""
from __future__ import annotations

import asyncio
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from outcrop.flight.bench.lockstep_flight import fly_scene_lockstep
from outcrop.flight.depth_sensor import DepthSensorConfig, SceneDepthSensor
from outcrop.flight.mission import Mission
from outcrop.flight.navigator import Navigator
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.sim.dynamics import DynamicsConfig
from outcrop.planning.scenarios import generate
from outcrop.planning.scene import Scene, scene_from_dict

__all__ = ["FLIGHT_FAMILIES", "FLIGHT_SENSORS", "fly_bench_scene", "run_flight_bench"]

FLIGHT_FAMILIES = (
    "forest", "window", "u-trap", "outcrop", "wall-opening", "tall-face", "standoff",
    "forest-dense",
)  # fmt: skip
FLIGHT_SENSORS = ("realsense-d435", "teraranger-evo-64px")
TARGET_SUCCESS = {"realsense-d435": 0.98, "teraranger-evo-64px": 0.90}
CLEARANCE_M = 0.5
FLOOR_M = NavigatorConfig().min_clearance_m
KEPT_FRACTION = 0.8  # a flight keeps >= this share of the clearance each path was planned with
GOAL_ERROR_M = 0.3  # and stops this close to the goal
TICK_P99_MS, TICK_MAX_MS = 60.0, 100.0  # the control tick's own work, wall clock
CRUISE_M_S = 2.0
GUST_M_S2 = 0.2


def fly_bench_scene(family: str, seed: int, sensor: str) -> dict:
    """One closed-loop flight of the bench; its figures as a JSON-ready dict."""
    scene = scene_from_dict(generate(family, seed), name=f"{family}-{seed:03d}")
    depth = SceneDepthSensor(scene, DepthSensorConfig(model=sensor, seed=seed))
    nav_cfg = NavigatorConfig(
        cruise_speed_m_s=CRUISE_M_S,
        vehicle_radius_m=scene.vehicle_radius_m,
        clearance_m=bench_clearance_m(scene),
    )
    navigator = Navigator(scene.bounds_min_W, scene.bounds_max_W, depth.model, nav_cfg)
    mission = Mission.to_goal(scene.goal_W, CRUISE_M_S)
    dynamics = DynamicsConfig(gust_std_m_s2=GUST_M_S2, seed=seed)
    t0 = time.perf_counter()
    result, sim = asyncio.run(
        fly_scene_lockstep(scene, depth, navigator, mission, dynamics=dynamics)
    )
    wall_s = time.perf_counter() - t0
    cruise_start = result.track_W[0] if result.track_W else scene.start_W
    straight = float(np.linalg.norm(scene.goal_W - cruise_start))
    clearance = result.min_clearance_m
    kept = flown_to_planned(result.track_true_clearance_m, result.track_clearance_m)
    success = (
        result.status == "REACHED"
        and sim.crash is None
        and clearance is not None
        and kept >= KEPT_FRACTION
        and (result.goal_error_m or 0.0) <= GOAL_ERROR_M
    )
    lat = np.asarray(result.latencies_s) * 1e3
    tick = np.asarray(result.tick_ms)
    return {
        "family": family,
        "seed": seed,
        "sensor": sensor,
        "status": result.status,
        "reason": result.reason,
        "success": bool(success),
        "crashed": sim.crash is not None,
        "time_s": round(result.time_s, 2),
        "cruise_m_s": navigator.cruise_speed_m_s,
        "time_ratio": round(result.time_s / (straight / navigator.cruise_speed_m_s), 3),
        "min_clearance_m": None if clearance is None else round(clearance, 3),
        "clearance_m": nav_cfg.clearance_m,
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


def run_flight_bench(
    seeds: int, out_dir: Path, families: Sequence[str] | None, sensors: Sequence[str] | None
) -> int:
    """Run the bench; returns 0 when it completed (whatever the figures)."""
    fams = tuple(families) if families else FLIGHT_FAMILIES
    sens = tuple(sensors) if sensors else FLIGHT_SENSORS
    for name, values, known in (
        ("family", fams, FLIGHT_FAMILIES),
        ("sensor", sens, FLIGHT_SENSORS),
    ):
        bad = [v for v in values if v not in known]
        if bad:
            raise ValueError(f"unknown {name} {bad[0]!r}; known: {', '.join(known)}")
    if seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {seeds}")
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = []
    bar = tqdm(
        total=len(fams) * len(sens) * seeds, desc="bench flight", unit="flight", file=sys.stderr
    )
    for sensor in sens:
        for family in fams:
            for seed in range(seeds):
                bar.set_postfix_str(f"{sensor} {family} {seed}")
                runs.append(fly_bench_scene(family, seed, sensor))
                bar.update()
                (out_dir / "flight.json").write_text(json.dumps(runs) + "\n")
    bar.close()
    print(format_table(runs))
    print(f"wrote {out_dir / 'flight.json'}")
    return 0


def format_table(runs: list[dict]) -> str:
    """Per sensor and family: success, time ratio, replans, latency; then the targets."""
    lines = [
        f"{'sensor':22s} {'family':12s} {'success':>8s} {'crash':>5s} {'t/t0 med':>8s} "
        f"{'t/t0 max':>8s} {'clr min':>7s} {'kept min':>8s} {'replans':>7s} {'abandon':>7s} "
        f"{'tick p99':>8s}"
    ]
    for sensor in dict.fromkeys(r["sensor"] for r in runs):
        for family in dict.fromkeys(r["family"] for r in runs):
            group = [r for r in runs if r["sensor"] == sensor and r["family"] == family]
            if group:
                lines.append(_row(sensor, family, group))
        group = [r for r in runs if r["sensor"] == sensor]
        lines.append(_row(sensor, "all", group))
    lines.append("")
    for sensor, target in TARGET_SUCCESS.items():
        group = [r for r in runs if r["sensor"] == sensor]
        if group:
            rate = np.mean([r["success"] for r in group])
            verdict = "PASS" if rate >= target else "FAIL"
            lines.append(f"success {sensor}: {rate:.1%} (target >= {target:.0%}) {verdict}")
    forest = [r["time_ratio"] for r in runs if r["family"] == "forest" and r["success"]]
    if forest:
        worst = max(forest)
        verdict = "PASS" if worst <= 1.3 else "FAIL"
        lines.append(
            f"forest time to goal / (distance / cruise): median {np.median(forest):.2f}, "
            f"max {worst:.2f} (target <= 1.3) {verdict}"
        )
    plans = [v for r in runs for v in r["plan_ms"]]
    if plans:
        p95 = float(np.percentile(plans, 95))
        lines.append(
            f"replanning: p95 {p95:.1f} ms per plan over {len(plans)} plans, "
            f"{1e3 / p95:.0f} Hz at p95 (target >= 10 Hz)"
        )
    kept = [r["flown_to_planned"] for r in runs]
    if kept:
        worst = min(kept)
        verdict = "PASS" if worst >= KEPT_FRACTION else "FAIL"
        lines.append(
            f"clearance flown / clearance planned: min {worst:.2f} over {len(kept)} flights "
            f"(target >= {KEPT_FRACTION:g}) {verdict}"
        )
    ticks = [r for r in runs if r["tick_p99_ms"] is not None]
    if ticks:
        p99 = max(r["tick_p99_ms"] for r in ticks)
        top = max(r["tick_max_ms"] for r in ticks)
        verdict = "PASS" if p99 <= TICK_P99_MS and top <= TICK_MAX_MS else "FAIL"
        lines.append(
            f"control tick (its own work, planning beside it): worst p99 {p99:.1f} ms, max "
            f"{top:.1f} ms; {sum(r['abandoned'] for r in runs)} plans abandoned "
            f"(target p99 <= {TICK_P99_MS:g} ms, max <= {TICK_MAX_MS:g} ms) {verdict}"
        )
    lat = [v for r in runs for v in r["latency_ms"]]
    if lat:
        p95 = float(np.percentile(lat, 95))
        verdict = "PASS" if p95 <= 50.0 else "FAIL"
        lines.append(
            f"loop latency p95: {p95:.1f} ms over {len(lat)} frames (target <= 50 ms) {verdict}"
        )
    return "\n".join(lines)


def _row(sensor: str, family: str, group: list[dict]) -> str:
    ok = [r for r in group if r["success"]]
    ratios = [r["time_ratio"] for r in ok]
    clr = [r["min_clearance_m"] for r in group if r["min_clearance_m"] is not None]
    ticks = [r["tick_p99_ms"] for r in group if r["tick_p99_ms"] is not None]
    return (
        f"{sensor:22s} {family:12s} {len(ok):>3d}/{len(group):<4d} "
        f"{sum(r['crashed'] for r in group):>5d} "
        f"{np.median(ratios) if ratios else float('nan'):8.2f} "
        f"{max(ratios) if ratios else float('nan'):8.2f} "
        f"{min(clr) if clr else float('nan'):7.3f} "
        f"{min(r['flown_to_planned'] for r in group):8.2f} "
        f"{np.median([r['replans'] for r in group]):7.0f} "
        f"{sum(r['abandoned'] for r in group):7d} "
        f"{max(ticks) if ticks else float('nan'):8.1f}"
    )
