"""``outcrop bench planners``: every planner on every scene of the seeded scenario families.

For each family and seed the scene is generated (``outcrop.planning.scenarios``), its field built
once, and every planner runs on it.  Success is EXACT and collision-free against the true
geometry.  The length ratio compares a path with the shortest successful path any planner
found on the same scene.  Every family is planned with ``--clearance-m`` but for those in
:data:`FAMILY_CLEARANCE_M`, which cap it.  Planning time is the best of three identical
seeded runs (one run when it takes over 100 ms), the same rule for every planner, after the
numba kernels were compiled on a throwaway scene (seconds each on a cold cache).  Prints a
table, writes ``planners.json`` and one picture per family (seed 0, every planner's path).
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from outcrop import strict_json
from outcrop.output_files import write_file
from outcrop.planning.clearance_grid import plan_grid
from outcrop.planning.field import FieldConfig, SigmoidField
from outcrop.planning.moving_points import MovingPointsConfig
from outcrop.planning.ompl_planner import PLANNER_NAMES, OmplConfig
from outcrop.planning.planner import PlannerConfig, build_field, obstacle_boxes, plan_scene
from outcrop.planning.safe_zone import SafeZoneConfig
from outcrop.planning.scenarios import FAMILIES, generate
from outcrop.planning.scene import Scene, scene_from_dict

AO_PLANNER = PLANNER_NAMES[1]
BENCH_PLANNERS = (
    "default",
    "safe-zone",
    "gradient",
    "moving-points",
    "moving-points-independent",
    "rrt-connect",
    AO_PLANNER,
)
THESIS_FAMILIES = ("thesis-2d", "thesis-3d")
FAMILY_CLEARANCE_M = {"wall-opening": 0.3}
"""The most clearance a family is planned with [m].  ``wall-opening``: its narrowest
opening, 1.6 m, leaves 0.45 m beside the 0.35 m vehicle radius, too little for the default
0.5 m; 0.3 m is the photo stand-off a user lowers the clearance to for such a passage (the
flight navigator lowers its own clearance toward a floor in narrow places)."""


def family_clearance_m(family: str, clearance_m: float) -> float:
    """The clearance the bench plans ``family`` with: ``clearance_m`` capped by
    :data:`FAMILY_CLEARANCE_M` [m]."""
    return min(clearance_m, FAMILY_CLEARANCE_M.get(family, clearance_m))


def planner_config(label: str, family: str, seed: int, clearance_m: float) -> PlannerConfig:
    """The configuration a bench label stands for."""
    planar = SafeZoneConfig(planar=family.endswith("2d"))
    base = PlannerConfig(
        clearance_m=clearance_m, safe_zone=planar, ompl=OmplConfig(planner="rrt-connect", seed=seed)
    )
    if label == "default":
        return base
    if label == "safe-zone":
        return replace(base, fallback=False, postprocess=False)
    if label == "gradient":
        return replace(base, planner="gradient")
    if label.startswith("moving-points"):
        variant = "independent" if label.endswith("independent") else "ring"
        return replace(
            base, planner="moving-points", moving_points=MovingPointsConfig(variant=variant)
        )
    return replace(base, planner="ompl", ompl=OmplConfig(planner=label, seed=seed))


def run_planner_bench(
    seeds: int, out_dir: Path, families: Sequence[str] | None, clearance_m: float
) -> int:
    """Run the bench; returns the process exit code (0 when every run completed)."""
    fams = tuple(families) if families else FAMILIES
    unknown = [f for f in fams if f not in FAMILIES]
    if unknown:
        raise ValueError(f"unknown family {unknown[0]!r}; families: {', '.join(FAMILIES)}")
    if seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {seeds}")
    out_dir.mkdir(parents=True, exist_ok=True)
    warm_up(clearance_m)
    runs: list[dict] = []
    field_ms: list[float] = []
    bar = tqdm(
        total=len(fams) * seeds * len(BENCH_PLANNERS),
        desc="bench planners",
        unit="plan",
        file=sys.stderr,
    )
    for family in fams:
        family_clr = family_clearance_m(family, clearance_m)
        for seed in range(seeds):
            scene = scene_from_dict(generate(family, seed), name=f"{family}-{seed:03d}")
            t0 = time.perf_counter()
            fld = build_field(scene, PlannerConfig(clearance_m=family_clr))
            field_ms.append((time.perf_counter() - t0) * 1e3)
            paths = []
            for label in BENCH_PLANNERS:
                bar.set_postfix_str(f"{family} {seed} {label}")
                config = planner_config(label, family, seed, family_clr)
                outcome = plan_scene(scene, config, fld)
                r, m = outcome.result, outcome.metrics
                time_ms = best_time_ms(scene, config, fld, r.time_ms)
                runs.append(
                    {
                        "family": family,
                        "seed": seed,
                        "planner": label,
                        "clearance_m": family_clr,
                        "status": r.status.value,
                        "success": outcome.is_success,
                        "collided": not m.is_collision_free,
                        "fallback": r.fallback,
                        "length_m": m.length_m,
                        "min_clearance_m": m.min_clearance_m,
                        "time_ms": time_ms,
                        "max_turn_deg": m.max_turn_deg,
                        "turns_over_30deg": m.turns_over_30deg,
                        "oscillation_regions": m.oscillation_regions,
                    }
                )
                paths.append((label, r.path_W))
                bar.update()
            if seed == 0:
                _plot_family(scene, fld, paths, out_dir / f"{family}.png")
    bar.close()
    _add_length_ratios(runs)
    summary = summarise(runs)
    report = {
        "seeds": seeds,
        "clearance_m": clearance_m,
        "family_clearance_m": {f: family_clearance_m(f, clearance_m) for f in fams},
        "planners": list(BENCH_PLANNERS),
        "summary": summary,
        "speed": speed_comparison(runs),
        "thesis_table": thesis_table(runs),
        "field_build_ms_median": float(np.median(field_ms)),
        "field_scaling": field_scaling(),
        "runs": runs,
    }
    write_file(out_dir / "planners.json", strict_json.dumps(report, indent=1) + "\n")
    print(format_report(report))
    print(f"wrote {out_dir / 'planners.json'} and {len(fams)} plots in {out_dir}")
    return 0


def warm_up(clearance_m: float) -> None:
    """Compile the numba kernels of every planner but OMPL's (and of the clearance grid
    the default planner falls back to) on one wall-opening scene, before anything is timed."""
    family = "wall-opening"
    clr = family_clearance_m(family, clearance_m)
    scene = scene_from_dict(generate(family, 0))
    fld = build_field(scene, PlannerConfig(clearance_m=clr))
    for label in BENCH_PLANNERS:
        if label not in PLANNER_NAMES:
            plan_scene(scene, planner_config(label, family, 0, clr), fld)
    required = scene.vehicle_radius_m + clr
    plan_grid(
        scene.geometry.signed_distance, scene.start_W, scene.goal_W, scene.bounds_min_W,
        scene.bounds_max_W, required,
    )  # fmt: skip


def best_time_ms(
    scene: Scene, config: PlannerConfig, fld: SigmoidField, first_ms: float,
    repeats: int = 3, long_ms: float = 100.0,
) -> float:  # fmt: skip
    """Planning time as the best of ``repeats`` identical (seeded) runs, the way micro-
    benchmarks discount a busy machine; a run longer than ``long_ms`` is not repeated."""
    best = first_ms
    for _ in range(repeats - 1):
        if best > long_ms:
            break
        best = min(best, plan_scene(scene, config, fld).result.time_ms)
    return best


def _add_length_ratios(runs: list[dict]) -> None:
    best: dict[tuple, float] = {}
    for r in runs:
        if r["success"]:
            key = (r["family"], r["seed"])
            best[key] = min(best.get(key, np.inf), r["length_m"])
    for r in runs:
        b = best.get((r["family"], r["seed"]))
        r["length_ratio"] = r["length_m"] / b if r["success"] and b else None


def summarise(runs: list[dict]) -> dict:
    """Per family and planner: success rate, collisions, clearance, length ratio, turns, time."""
    out: dict[str, dict] = {}
    for r in runs:
        out.setdefault(r["family"], {}).setdefault(r["planner"], []).append(r)
    summary: dict[str, dict] = {}
    for family, by_planner in out.items():
        summary[family] = {}
        for planner, rs in by_planner.items():
            ok = [r for r in rs if r["success"]]
            times = np.array([r["time_ms"] for r in rs])
            ratios = [r["length_ratio"] for r in ok]
            summary[family][planner] = {
                "runs": len(rs),
                "success_rate": len(ok) / len(rs),
                "collisions": sum(r["collided"] for r in rs),
                "fallbacks": sum(r["fallback"] is not None for r in rs),
                "min_clearance_m": min((r["min_clearance_m"] for r in ok), default=None),
                "length_ratio_median": float(np.median(ratios)) if ratios else None,
                "length_ratio_max": max(ratios) if ratios else None,
                "max_turn_deg_median": float(np.median([r["max_turn_deg"] for r in ok]))
                if ok
                else None,
                "turns_over_30deg_median": float(np.median([r["turns_over_30deg"] for r in ok]))
                if ok
                else None,
                "time_ms_median": float(np.median(times)),
                "time_ms_p95": float(np.percentile(times, 95)),
            }
    return summary


def speed_comparison(runs: list[dict]) -> dict:
    """Default planner against RRTConnect + simplification, per family, same scenes."""
    out = {}
    for family in dict.fromkeys(r["family"] for r in runs):
        d = [r["time_ms"] for r in runs if r["family"] == family and r["planner"] == "default"]
        o = [r["time_ms"] for r in runs if r["family"] == family and r["planner"] == "rrt-connect"]
        fallen = [
            r
            for r in runs
            if r["family"] == family and r["planner"] == "default" and r["fallback"] is not None
        ]
        fb = [r["time_ms"] for r in fallen]
        by_fallback = [r["fallback"] for r in fallen]
        out[family] = {
            "default_ms_median": float(np.median(d)),
            "rrt_connect_ms_median": float(np.median(o)),
            "speedup": float(np.median(o) / max(np.median(d), 1e-9)),
            "fallback_cases": len(fb),
            "fallback_ms_median": float(np.median(fb)) if fb else None,
            "fallback_planners": dict(sorted(Counter(by_fallback).items())),
        }
    return out


def thesis_table(runs: list[dict]) -> dict:
    """Thesis Table 5 for gradient / safe-zone / moving points on the thesis's layouts."""
    table: dict[str, dict] = {}
    for family in THESIS_FAMILIES:
        for planner in ("gradient", "safe-zone", "moving-points", "moving-points-independent"):
            rs = [r for r in runs if r["family"] == family and r["planner"] == planner]
            if not rs:
                continue
            conv = [r for r in rs if r["status"] == "EXACT"]
            table.setdefault(family, {})[planner] = {
                "converged_rate": len(conv) / len(rs),
                "collision_free_rate": sum(not r["collided"] for r in conv) / len(rs),
                "oscillation_regions_mean": float(np.mean([r["oscillation_regions"] for r in conv]))
                if conv
                else None,
                "max_turn_deg_median": float(np.median([r["max_turn_deg"] for r in conv]))
                if conv
                else None,
                "turns_over_30deg_median": float(np.median([r["turns_over_30deg"] for r in conv]))
                if conv
                else None,
            }
    return table


def field_scaling(n_queries: int = 20000) -> dict:
    """Cost of a field query with 10 nearby boxes and 0 … 100 000 boxes far away [µs]."""
    rng = np.random.default_rng(0)
    near_lo = rng.uniform(-3, 3, (10, 3))
    pts = rng.uniform(-3, 3, (n_queries, 3))
    out = {}
    for n_far in (0, 1000, 100000):
        far_lo = rng.uniform(20, 400, (n_far, 3))
        lo = np.vstack([near_lo, far_lo])
        fld = SigmoidField(lo, lo + 1.0, 0.5, FieldConfig())
        fld.value(pts[:10])
        t0 = time.perf_counter()
        fld.value_and_gradient(pts)
        out[str(n_far)] = (time.perf_counter() - t0) / n_queries * 1e6
    return {"far_boxes_to_us_per_query": out}


def format_report(report: dict) -> str:
    capped = {f: c for f, c in report["family_clearance_m"].items() if c != report["clearance_m"]}
    lines = [
        f"planner bench: {report['seeds']} seeds per family, clearance "
        f"{report['clearance_m']} m"
        + "".join(f", {f} {c} m" for f, c in capped.items())
        + " (success = EXACT and collision-free)",
        "",
    ]
    head = (
        f"{'family':<22}{'planner':<27}{'success':>8}{'coll':>5}{'min clr':>8}"
        f"{'len/best':>9}{'max':>6}{'turn°':>6}{'>30°':>5}{'ms med':>8}{'ms p95':>8}"
    )
    lines += [head, "-" * len(head)]
    for family, by_planner in report["summary"].items():
        for planner, s in by_planner.items():
            lines.append(
                f"{family:<22}{planner:<27}{s['success_rate'] * 100:>7.0f}%{s['collisions']:>5}"
                f"{_f(s['min_clearance_m'], 2):>8}{_f(s['length_ratio_median'], 3):>9}"
                f"{_f(s['length_ratio_max'], 2):>6}{_f(s['max_turn_deg_median'], 0):>6}"
                f"{_f(s['turns_over_30deg_median'], 0):>5}{s['time_ms_median']:>8.1f}"
                f"{s['time_ms_p95']:>8.1f}"
            )
    lines += ["", "default planner against OMPL RRTConnect + simplification (same scenes):"]
    for family, s in report["speed"].items():
        fb = (
            f", {s['fallback_cases']} fallbacks ("
            + ", ".join(f"{k} {v}" for k, v in s["fallback_planners"].items())
            + f"), median {s['fallback_ms_median']:.1f} ms"
            if s["fallback_cases"]
            else ", no fallback"
        )
        lines.append(
            f"  {family:<22} default {s['default_ms_median']:7.2f} ms   rrt-connect "
            f"{s['rrt_connect_ms_median']:7.1f} ms   x{s['speedup']:.0f}{fb}"
        )
    lines += [
        "",
        "thesis Table 5 on its layouts (converged / collision-free / oscillation "
        "regions / max turn / turns > 30°):",
    ]
    for family, by_planner in report["thesis_table"].items():
        for planner, t in by_planner.items():
            lines.append(
                f"  {family:<10} {planner:<27} {t['converged_rate'] * 100:4.0f}%  "
                f"{t['collision_free_rate'] * 100:4.0f}%  {_f(t['oscillation_regions_mean'], 1):>5}"
                f"  {_f(t['max_turn_deg_median'], 0):>4}°  {_f(t['turns_over_30deg_median'], 0):>4}"
            )
    scale = report["field_scaling"]["far_boxes_to_us_per_query"]
    lines += [
        "",
        "field query cost with far-away boxes (detection radius + grid): "
        + ", ".join(f"{k} far: {v:.2f} µs" for k, v in scale.items()),
    ]
    lines.append(
        f"field build (voxelise + index) median {report['field_build_ms_median']:.1f} ms "
        "per scene, not counted in planning time"
    )
    return "\n".join(lines)


def _f(v: float | None, digits: int) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def _plot_family(scene: Scene, fld: SigmoidField, paths: list, png: Path) -> None:
    from outcrop.planning.plot import plot_paths

    plot_paths(scene, obstacle_boxes(fld), paths, png, f"{scene.name}: every planner")
