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
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from outcrop import strict_json
from outcrop.flight.bench.flight_figures import KEPT_FRACTION, bench_flight_setup, flight_figures
from outcrop.flight.bench.lockstep_flight import fly_scene_lockstep
from outcrop.flight.sim.dynamics import DynamicsConfig
from outcrop.output_files import write_file
from outcrop.planning.scenarios import generate
from outcrop.planning.scene import scene_from_dict

__all__ = ["FLIGHT_FAMILIES", "FLIGHT_SENSORS", "fly_bench_scene", "run_flight_bench"]

FLIGHT_FAMILIES = (
    "forest", "window", "u-trap", "outcrop", "wall-opening", "tall-face", "standoff",
    "forest-dense",
)  # fmt: skip
FLIGHT_SENSORS = ("realsense-d435", "teraranger-evo-64px")
TARGET_SUCCESS = {"realsense-d435": 0.98, "teraranger-evo-64px": 0.90}
TICK_P99_MS, TICK_MAX_MS = 60.0, 100.0  # the control tick's own work, wall clock
GUST_M_S2 = 0.2


def fly_bench_scene(family: str, seed: int, sensor: str) -> dict:
    """One closed-loop flight of the bench; its figures as a JSON-ready dict."""
    scene = scene_from_dict(generate(family, seed), name=f"{family}-{seed:03d}")
    depth, navigator, mission = bench_flight_setup(scene, sensor, seed)
    dynamics = DynamicsConfig(gust_std_m_s2=GUST_M_S2, seed=seed)
    t0 = time.perf_counter()
    result, sim = asyncio.run(
        fly_scene_lockstep(scene, depth, navigator, mission, dynamics=dynamics)
    )
    wall_s = time.perf_counter() - t0
    crashed = sim.crash is not None
    return flight_figures(family, seed, sensor, scene, navigator, result, crashed, wall_s)


def run_flight_bench(
    seeds: int,
    out_dir: Path,
    families: Sequence[str] | None,
    sensors: Sequence[str] | None,
    px4: Path | None = None,
) -> int:
    """Run the bench (with ``px4``, a PX4 SITL build folder: each flight also on PX4 SITL,
    ``outcrop.flight.bench.px4_flights``); returns 0 when it completed (whatever the
    figures)."""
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
    if px4 is not None:
        from outcrop.flight.px4_sitl import check_build

        why = check_build(px4)
        if why is not None:
            raise ValueError(f"--px4 {why}")
    out_dir.mkdir(parents=True, exist_ok=True)
    runs: list[dict] = []
    px4_runs: list[dict] = []
    bar = tqdm(
        total=len(fams) * len(sens) * seeds, desc="bench flight", unit="flight", file=sys.stderr
    )
    for sensor in sens:
        for family in fams:
            for seed in range(seeds):
                bar.set_postfix_str(f"{sensor} {family} {seed}")
                runs.append(fly_bench_scene(family, seed, sensor))
                write_file(out_dir / "flight.json", strict_json.dumps(runs) + "\n")
                if px4 is not None:
                    from outcrop.flight.bench.px4_flights import fly_px4_bench_scene

                    px4_runs.append(fly_px4_bench_scene(family, seed, sensor, px4))
                    write_file(out_dir / "flight_px4.json", strict_json.dumps(px4_runs) + "\n")
                bar.update()
    bar.close()
    print(format_table(runs))
    print(f"wrote {out_dir / 'flight.json'}")
    if px4 is not None:
        from outcrop.flight.bench.px4_flights import side_by_side

        print("\nPX4 SITL (SIH quadrotor, real time):")
        print(format_table(px4_runs))
        print("\nthe embedded simulator (sim) against PX4 SITL (px4):")
        print(side_by_side(runs, px4_runs))
        print(f"wrote {out_dir / 'flight_px4.json'}")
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
