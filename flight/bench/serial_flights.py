"""``outcrop bench serial``: the same flights with the depth rendered, or read over a serial port.

Each scene is flown twice in real time over MAVSDK against the in-process simulated PX4,
with the TeraRanger Evo 64px: once with its frames rendered at the pose the vehicle
reports (``synthetic``, as ``outcrop fly --sim``), once through the whole live path
(``serial``): the emulator (:mod:`outcrop.flight.sim.evo_emulator`) renders the scene at
the vehicle's *true* pose on a real pseudo-terminal at the sensor's own rate and wire
protocol, ``LiveDepth`` reads it with the real reader, placing each frame by its time from
the 50 Hz telemetry history, as ``outcrop fly --depth evo64px:PORT`` does.  The serial path
should reach the goal as often as the synthetic one; the report puts them side by side.
"""

from __future__ import annotations

import asyncio
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from outcrop import strict_json
from outcrop.flight.bench.flight_figures import bench_flight_setup, flight_figures
from outcrop.flight.bench.flights import FLIGHT_FAMILIES, GUST_M_S2
from outcrop.flight.bench.px4_flights import side_by_side
from outcrop.flight.depth_devices import DepthDevice
from outcrop.flight.flight_config import FlightConfig
from outcrop.flight.link_flight import fly_over_link
from outcrop.flight.live_depth import LiveDepth
from outcrop.flight.mavsdk_session import quiet_mavsdk_log
from outcrop.flight.pose_history import PoseHistory
from outcrop.flight.sim.dynamics import DynamicsConfig
from outcrop.flight.sim.evo_emulator import Evo64pxEmulator, Evo64pxEmulatorConfig
from outcrop.flight.sim.lockstep import (
    SimClock,
    free_udp_port,
    scene_clearance,
    sim_config_for,
    sim_crash_probe,
)
from outcrop.flight.sim.vehicle import SimVehicle
from outcrop.output_files import write_file
from outcrop.planning.scenarios import generate
from outcrop.planning.scene import Scene, scene_from_dict

__all__ = ["DEPTH_PATHS", "fly_serial_scene", "run_serial_bench"]

DEPTH_PATHS = ("synthetic", "serial")
SENSOR = "teraranger-evo-64px"
SERIAL_FAMILIES = ("forest", "window", "u-trap", "outcrop")


def fly_serial_scene(scene: Scene, family: str, seed: int, path: str) -> dict:
    """Fly ``scene`` in real time with the depth on ``path`` (:data:`DEPTH_PATHS`); the
    flight's figures, as the flight bench's (``sensor`` says the path)."""
    if path not in DEPTH_PATHS:
        raise ValueError(f"path must be one of {', '.join(DEPTH_PATHS)}, got {path!r}")
    depth, navigator, mission = bench_flight_setup(scene, SENSOR, seed)
    dynamics = DynamicsConfig(gust_std_m_s2=GUST_M_S2, seed=seed)
    config = sim_config_for(scene, True, free_udp_port(), dynamics=dynamics)
    quiet_mavsdk_log()
    t0 = time.perf_counter()
    with SimVehicle(config, signed_distance=scene.geometry.signed_distance) as sim:
        emulator, live, history = None, None, None
        try:
            if path == "serial":
                emulator = Evo64pxEmulator(
                    scene, sim.snapshot, depth.cam2body, Evo64pxEmulatorConfig(seed=seed)
                ).start()
                history = PoseHistory()
                live = LiveDepth(DepthDevice("evo64px", emulator.path), history, depth.cam2body)
                live.open()
            sim.start(1.0)
            result = asyncio.run(fly_over_link(
                f"udpin://127.0.0.1:{config.gcs_port}", 10.0, SimClock(sim, 1.0),
                live or depth, navigator, mission, FlightConfig(),
                clearance_probe=scene_clearance(scene), crash_probe=sim_crash_probe(sim),
                progress=None, pose_history=history,
            ))  # fmt: skip
        finally:
            if live is not None:
                live.close()
            if emulator is not None:
                emulator.close()
        crashed = sim.crash is not None
    result.depth = None if live is None else live.counts()
    figures = flight_figures(
        family, seed, SENSOR, scene, navigator, result, crashed, time.perf_counter() - t0
    )
    figures["depth_path"], figures["depth"] = path, result.depth
    return figures


def run_serial_bench(seeds: int, out_dir: Path, families: Sequence[str] | None) -> int:
    """Fly every family × seed on both paths; print them side by side, write serial.json."""
    fams = tuple(families) if families else SERIAL_FAMILIES
    bad = [f for f in fams if f not in FLIGHT_FAMILIES]
    if bad:
        raise ValueError(f"unknown family {bad[0]!r}; known: {', '.join(FLIGHT_FAMILIES)}")
    out_dir.mkdir(parents=True, exist_ok=True)
    runs: dict[str, list[dict]] = {p: [] for p in DEPTH_PATHS}
    bar = tqdm(total=len(fams) * seeds * 2, desc="bench serial", unit="flight", file=sys.stderr)
    for family in fams:
        for seed in range(seeds):
            scene = scene_from_dict(generate(family, seed), name=f"{family}-{seed:03d}")
            for path in DEPTH_PATHS:
                bar.set_postfix_str(f"{family} {seed} {path}")
                runs[path].append(fly_serial_scene(scene, family, seed, path))
                write_file(out_dir / "serial.json", strict_json.dumps(runs) + "\n")
                bar.update()
    bar.close()
    print("Evo 64px in real time: rendered at the reported pose (syn) against the emulator on")
    print("a pseudo-terminal read through the live path (ser):")
    print(side_by_side(runs["synthetic"], runs["serial"], ("syn", "ser")))
    print(f"wrote {out_dir / 'serial.json'}")
    return 0
