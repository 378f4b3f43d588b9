"""Whole flights over the live depth paths, in real time, without hardware:

- the Evo 64px read over a pseudo-terminal from its emulator reaches the goal as the
  rendered Evo does, on the same scene (``outcrop bench serial`` compares more scenes);
- the thesis's sidestep mission flies with ``--depth evo60m:PTY`` from ``outcrop sim
  --evo60m-pty``, two processes as a user runs them;
- a ``bag:`` flight plays a recorded RealSense bag through the loop, and ``outcrop replay``
  maps its recording again into the same map.
"""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from loopback import free_udp_port
from software_bag import write_software_bag

from outcrop.flight.bench.flight_figures import bench_flight_setup
from outcrop.flight.bench.lockstep_flight import fly_scene_lockstep
from outcrop.flight.bench.serial_flights import SENSOR, fly_serial_scene
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.planning.scene import scene_from_dict

pytest.importorskip("mavsdk.asyncio")

REPO = Path(__file__).resolve().parents[1]
OUTCROP = str(Path(sys.executable).with_name("outcrop"))
PILLAR = {
    "bounds": {"min": [-3, -6, 0], "max": [12, 6, 5]},
    "start": [0, 0, 2],
    "goal": [7.5, 0, 2],
    "vehicle": {"radius_m": 0.3},
    "obstacles": [{"type": "cylinder", "center": [4.5, 0.3, 2.5], "radius": 0.4, "height": 5}],
}


def test_the_serial_path_reaches_the_goal_as_the_rendered_one() -> None:
    """The rendered flight in lock-step here (fast: ``outcrop bench serial`` flies both in
    real time over MAVSDK), the serial one in real time."""
    scene = scene_from_dict(PILLAR, name="pillar")
    depth, navigator, mission = bench_flight_setup(scene, SENSOR, 0)
    rendered, _ = asyncio.run(fly_scene_lockstep(scene, depth, navigator, mission))
    assert rendered.status == "REACHED", rendered.reason
    serial = fly_serial_scene(scene, "pillar", 0, "serial")
    assert serial["status"] == "REACHED" and serial["success"], serial
    assert serial["min_clearance_m"] > 0.0
    counts = serial["depth"]
    assert counts["source"].startswith("evo64px:/dev/pts/") and counts["faults"] == 0
    # ~65 frames/s, every one placed by time (those of the take-off, before the cruise takes
    # any, are superseded by newer ones)
    assert counts["fused"] > 500 and counts["no_pose"] <= 0.02 * counts["fused"]


def test_the_thesis_sidestep_mission_flies_over_a_serial_evo60m(tmp_path: Path) -> None:
    port, pty_file = free_udp_port(), tmp_path / "pty.txt"
    scene = REPO / "datasets" / "scenes" / "thesis_field_test.json"
    sim = subprocess.Popen(
        [OUTCROP, "sim", str(scene), "--port", str(port), "--evo60m-pty", "--pty-file",
         str(pty_file)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        for _ in range(200):  # written before the emulator's line is printed
            if pty_file.exists() and pty_file.read_text().strip():
                break
            time.sleep(0.05)
        source = pty_file.read_text().strip()
        assert source.startswith("evo60m:/dev/pts/")
        fly = subprocess.run(
            [OUTCROP, "fly", "--connect", f"udpin://127.0.0.1:{port}", "--depth", source,
             "--area", str(scene), "--mission", "datasets/missions/thesis_sidestep.json",
             "--out", str(tmp_path / "rec"), "--json", str(tmp_path / "s.json")],
            capture_output=True, text=True, timeout=150, check=False, cwd=REPO,
        )  # fmt: skip
    finally:
        sim.terminate()
        sim.wait(timeout=10)
    summary = json.loads((tmp_path / "s.json").read_text())
    assert fly.returncode == 0 and summary["status"] == "REACHED", fly.stderr[-1500:]
    assert summary["min_clearance_m"] > 0.0
    assert summary["depth"]["frames"] > 1000 and summary["depth"]["faults"] == 0  # 240/s
    assert summary["replans"] >= 1  # the sidestep strategy counts its sidesteps there


def test_an_evo64px_unplugged_mid_flight_brakes_holds_and_flies_on(tmp_path: Path) -> None:
    """Two processes, as a user runs them: ``outcrop sim --evo64px-pty`` unplugs its emulator
    9 s in for 1.5 s (it comes back on a new node; the link follows it) and ``outcrop fly
    --depth evo64px:LINK`` brakes on the stale depth, reopens the sensor and flies on."""
    port, links, scene = free_udp_port(), tmp_path / "links", tmp_path / "pillar.json"
    scene.write_text(json.dumps(PILLAR))
    sim = subprocess.Popen(
        [OUTCROP, "sim", str(scene), "--port", str(port), "--evo64px-pty", "--pty-links",
         str(links), "--evo-fault", "unplug:9:1.5"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        for _ in range(200):
            if (links / "evo64px").exists():
                break
            time.sleep(0.05)
        fly = subprocess.run(
            [OUTCROP, "fly", "--connect", f"udpin://127.0.0.1:{port}", "--depth",
             f"evo64px:{links / 'evo64px'}", "--area", str(scene), "--out", str(tmp_path / "rec"),
             "--json", str(tmp_path / "s.json")],
            capture_output=True, text=True, timeout=150, check=False, cwd=REPO,
        )  # fmt: skip
    finally:
        sim.terminate()
        said = sim.communicate(timeout=10)[0]
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["status"] == "REACHED", fly.stderr[-1500:]
    assert "unplugged" in said and "replugged on /dev/pts/" in said, said[-1000:]
    events = [
        json.loads(line) for line in (tmp_path / "rec" / "events.jsonl").read_text().splitlines()
    ]
    kinds = [e["kind"] for e in events]
    fault, back = kinds.index("SENSOR_FAULT"), kinds.index("SENSOR_BACK")
    assert fault < back, kinds
    assert any(e["kind"] == "BRAKE" and "depth stale" in e["cause"] for e in events), events
    assert summary["depth"]["faults"] == 1 and summary["min_clearance_m"] > 0.0


def test_a_bag_flight_plays_the_recording_through_the_loop(tmp_path: Path) -> None:
    bag = tmp_path / "wall.bag"
    write_software_bag(bag, 15)  # 1.5 s of a plane 2 m ahead of the camera
    out, scene = tmp_path / "rec", tmp_path / "scene.json"
    scene.write_text(json.dumps({**PILLAR, "obstacles": []}))
    fly = subprocess.run(
        [OUTCROP, "fly", "--sim", str(scene), "--depth", f"bag:{bag}", "--out", str(out),
         "--timeout-s", "6", "--json", str(tmp_path / "s.json")],
        capture_output=True, text=True, timeout=120, check=False, cwd=REPO,
    )  # fmt: skip
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["status"] == "TIMEOUT", fly.stderr[-1500:]  # it brakes when the bag ends
    counts = summary["depth"]
    assert counts["source"] == f"bag:{bag}" and counts["fused"] >= 12 and counts["faults"] == 0
    kinds = [json.loads(line)["kind"] for line in (out / "events.jsonl").read_text().splitlines()]
    assert "SENSOR_END" in kinds and kinds.index("SENSOR_END") < len(kinds) - 1  # then BRAKE
    assert "BRAKE" in kinds[kinds.index("SENSOR_END") :]
    frames = (out / "depth.txt").read_text().splitlines()
    assert len([f for f in frames if not f.startswith("#")]) == counts["fused"]
    replay = subprocess.run(
        [OUTCROP, "replay", str(out), "--out", str(tmp_path / "again"), "--resolution-m",
         "0.2"],
        capture_output=True, text=True, timeout=120, check=False, cwd=REPO,
    )  # fmt: skip
    assert replay.returncode == 0, replay.stderr[-1000:]
    flown, again = (OccupancyMap.load(p / "map.bt") for p in (out, tmp_path / "again"))
    a, b = (
        set(map(tuple, np.round(m.occupied_voxels()[0] / 0.2).astype(int))) for m in (flown, again)
    )
    assert len(a) > 20 and len(a & b) / len(a | b) > 0.9
