"""``outcrop bench flight --px4 BUILD``: the flight bench's families flown on real PX4 SITL.

Each flight starts a fresh PX4 (the SIH quadrotor, default parameters, loopback only;
:class:`outcrop.flight.px4_sitl.Px4Sitl`), connects MAVSDK and flies the scene in real
time with the same navigator as the embedded bench; the synthetic depth is rendered at
the pose PX4 reports.  PX4's local frame starts where the vehicle stands, so each scene is
shifted to put its start there (:func:`at_px4_origin`).  PX4 SITL simulates no obstacles:
a contact is a tick whose true clearance (distance to the scene's surfaces minus the
vehicle radius) is below zero.  The same seeds are flown in the embedded simulator, and
the report puts the two side by side.
"""

from __future__ import annotations

import asyncio
import copy
import time
from pathlib import Path
from typing import Any

import numpy as np

from outcrop.flight.bench.flight_figures import bench_flight_setup, flight_figures
from outcrop.flight.flight_config import FlightConfig
from outcrop.flight.link_flight import fly_over_link
from outcrop.flight.mavsdk_session import quiet_mavsdk_log
from outcrop.flight.px4_sitl import Px4Sitl
from outcrop.flight.sim.lockstep import scene_clearance
from outcrop.flight.vehicle import WallClock
from outcrop.planning.scenarios import generate
from outcrop.planning.scene import scene_from_dict

__all__ = ["at_px4_origin", "fly_px4_bench_scene", "side_by_side"]


def at_px4_origin(scene: dict[str, Any]) -> dict[str, Any]:
    """The scene dict shifted horizontally so that its start lies over (0, 0)."""
    shift = np.array([scene["start"][0], scene["start"][1], 0.0])
    out = copy.deepcopy(scene)

    def moved(point: list[float]) -> list[float]:
        return (np.asarray(point, dtype=float) - shift).tolist()

    out["bounds"] = {"min": moved(scene["bounds"]["min"]), "max": moved(scene["bounds"]["max"])}
    out["start"], out["goal"] = moved(scene["start"]), moved(scene["goal"])
    for obstacle in out["obstacles"]:
        obstacle["center"] = moved(obstacle["center"])
    return out


def fly_px4_bench_scene(family: str, seed: int, sensor: str, build_dir: Path) -> dict:
    """One flight of the bench on a fresh PX4 SITL; its figures (as the embedded bench's)."""
    scene = scene_from_dict(at_px4_origin(generate(family, seed)), name=f"{family}-{seed:03d}")
    depth, navigator, mission = bench_flight_setup(scene, sensor, seed)
    quiet_mavsdk_log()
    t0 = time.perf_counter()
    with Px4Sitl(build_dir) as px4:
        result = asyncio.run(
            fly_over_link(
                px4.url, 30.0, WallClock(), depth, navigator, mission, FlightConfig(),
                clearance_probe=scene_clearance(scene), progress=None,
            )  # fmt: skip
        )
    wall_s = time.perf_counter() - t0
    contact = result.min_clearance_m is not None and result.min_clearance_m < 0.0
    return flight_figures(family, seed, sensor, scene, navigator, result, contact, wall_s)


def side_by_side(
    embedded: list[dict], px4: list[dict], names: tuple[str, str] = ("sim", "px4")
) -> str:
    """Per sensor and family, the embedded simulator against PX4 SITL (or any two sets of
    the same flights, ``names`` in the third column): reached, clearance p5 / min, time to
    goal (median), loop latency p95."""
    head = (
        f"{'sensor':22s} {'family':12s} {'':3s} {'reached':>8s} {'clr p5':>7s} {'clr min':>7s} "
        f"{'time med':>8s} {'lat p95':>7s}"
    )
    lines = [head]
    keys = dict.fromkeys((r["sensor"], r["family"]) for r in px4)
    for sensor, family in keys:
        for name, runs in zip(names, (embedded, px4), strict=True):
            group = [r for r in runs if r["sensor"] == sensor and r["family"] == family]
            if group:
                lines.append(_side_row(sensor, family, name, group))
    return "\n".join(lines)


def _side_row(sensor: str, family: str, name: str, group: list[dict]) -> str:
    reached = sum(r["status"] == "REACHED" for r in group)
    p5 = [r["clearance_p5_m"] for r in group if r.get("clearance_p5_m") is not None]
    low = [r["min_clearance_m"] for r in group if r["min_clearance_m"] is not None]
    times = [r["time_s"] for r in group if r["status"] == "REACHED"]
    lat = [v for r in group for v in r["latency_ms"]]
    nan = float("nan")
    return (
        f"{sensor:22s} {family:12s} {name:3s} {reached:>3d}/{len(group):<4d} "
        f"{min(p5) if p5 else nan:7.3f} {min(low) if low else nan:7.3f} "
        f"{np.median(times) if times else nan:8.1f} "
        f"{np.percentile(lat, 95) if lat else nan:7.1f}"
    )
