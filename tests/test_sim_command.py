"""``outcrop sim SCENE`` in a subprocess: it sends PX4 heartbeats to the given UDP port,
stops after --duration-s, exits 2 on a crash and 1 on a bad scene file."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

REPO = Path(__file__).resolve().parents[1]
OUTCROP = str(Path(sys.executable).with_name("outcrop"))
PILLARS = str(REPO / "datasets" / "scenes" / "pillars.json")


def run_outcrop(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [OUTCROP, *args], capture_output=True, text=True, timeout=timeout_s, check=False
    )


def received(sock: socket.socket) -> list[Any]:
    parser = mavlink.MAVLink(None)
    messages: list[Any] = []
    sock.setblocking(False)
    while True:
        try:
            data = sock.recv(65535)
        except BlockingIOError:
            return messages
        messages.extend(parser.parse_buffer(data) or [])


def test_sim_sends_px4_heartbeats_and_stops_after_the_duration() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))  # a port nobody else can take before the sim starts
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        port = int(sock.getsockname()[1])
        done = run_outcrop(
            "sim", PILLARS, "--port", str(port), "--duration-s", "2", "--time-scale", "4"
        )
        messages = received(sock)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    lines = done.stdout.splitlines()
    assert lines[0] == (
        f"outcrop sim: scene 'pillars', spawn (0.00, 0.00, 0.00) m ENU, sending MAVLink to "
        f"127.0.0.1:{port}; connect MAVSDK with udpin://0.0.0.0:{port}"
    )
    assert lines[-1] == "stopped after 2.00 s of simulated time"
    beats = [m for m in messages if m.get_type() == "HEARTBEAT"]
    assert len(beats) >= 2  # 1 Hz over 2 simulated seconds
    assert all(b.autopilot == mavlink.MAV_AUTOPILOT_PX4 for b in beats)
    assert all(b.type == mavlink.MAV_TYPE_QUADROTOR for b in beats)
    assert beats[0].custom_mode == 4 << 16 | 3 << 24  # boots in HOLD


def test_spawn_inside_an_obstacle_crashes_at_once(tmp_path: Path) -> None:
    scene = {
        "bounds": {"min": [-5.0, -5.0, 0.0], "max": [5.0, 5.0, 5.0]},
        "start": [1.0, 2.0, 1.0],
        "goal": [4.0, 4.0, 1.0],
        "obstacles": [{"type": "box", "center": [1.0, 2.0, 1.0], "size": [1.0, 1.0, 2.0]}],
    }
    path = tmp_path / "inside.json"
    path.write_text(json.dumps(scene))
    done = run_outcrop("sim", str(path), "--port", "9", "--duration-s", "1")
    assert done.returncode == 2, done.stderr
    assert done.stdout.splitlines()[-1].startswith("CRASHED at 1.00,2.00,0.00 (t=0.01s): ")


def test_ctrl_c_stops_cleanly() -> None:
    with subprocess.Popen(
        [OUTCROP, "sim", PILLARS, "--port", "9"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a child of a non-interactive shell may inherit SIGINT ignored: restore Ctrl-C
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    ) as process:
        assert process.stdout is not None
        assert process.stdout.readline().startswith("outcrop sim: scene 'pillars'")
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=30.0)
    assert process.returncode == 0, stderr
    assert stderr == ""
    assert stdout.startswith("stopped by Ctrl-C at t=")


def test_bad_scene_exits_1_with_one_line() -> None:
    done = run_outcrop("sim", str(REPO / "no-such-scene.json"))
    assert done.returncode == 1
    assert done.stdout == ""
    assert len(done.stderr.splitlines()) == 1
    assert done.stderr.startswith("outcrop sim: ")
    assert "no-such-scene.json" in done.stderr
