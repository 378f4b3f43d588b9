"""``outcrop fly`` end to end: MAVSDK over UDP loopback against the simulated PX4.

The process-kill and stalled-loop tests check that PX4's own offboard-loss failsafe takes
over when the companion side stops (MAVSDK's 20 Hz re-sending must not hide it).
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from loopback import free_udp_port, wait_within

from outcrop.flight.sim.state import Px4Mode, SimVehicleConfig
from outcrop.flight.sim.vehicle import SimVehicle
from outcrop.perception.dataset import DepthDataset
from outcrop.perception.dataset_format import INCOMPLETE_MARKER

pytest.importorskip("mavsdk.asyncio")

from outcrop.flight.link import VehicleLink  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
OUTCROP = str(Path(sys.executable).with_name("outcrop"))
SHORT_HOP = {
    "bounds": {"min": [-3, -6, 0], "max": [16, 6, 6]},
    "start": [0, 0, 2],
    "goal": [12, 0, 2],
    "vehicle": {"radius_m": 0.3},
    "obstacles": [{"type": "box", "center": [6, 0, 2], "size": [1, 3, 4]}],
}


@pytest.fixture
def hop_scene(tmp_path: Path) -> Path:
    path = tmp_path / "hop.json"
    path.write_text(json.dumps(SHORT_HOP))
    return path


def outcrop(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [OUTCROP, *args], capture_output=True, text=True, timeout=timeout_s, check=False, cwd=REPO
    )


def test_fly_sim_over_mavsdk_records_a_replayable_flight(tmp_path: Path, hop_scene: Path) -> None:
    out = tmp_path / "rec"
    run = outcrop(
        "fly",
        "--sim",
        str(hop_scene),
        "--time-scale",
        "2",
        "--out",
        str(out),
        "--json",
        str(tmp_path / "summary.json"),
    )
    assert run.returncode == 0, run.stderr[-2000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "REACHED" and summary["reason"] is None
    assert set(summary) == {
        "status",
        "reason",
        "time_s",
        "distance_m",
        "min_clearance_m",
        "replans",
        "fallbacks",
        "failsafes",
        "recording",
        "goal_error_m",
        "clearance_m",
        "clearance_floor_m",
        "time_below_clearance_s",
        "low_clearance_legs",
        "abandoned_plans",
        "tick_ms",
        "tick_period_ms",
        "depth",
    }
    assert summary["depth"] is None  # a rendered sensor: no live sensor's counts
    assert summary["min_clearance_m"] >= 0.4 and summary["replans"] >= 1
    assert summary["clearance_m"] == 0.5 and summary["clearance_floor_m"] == 0.2
    assert summary["goal_error_m"] < 0.5 and summary["time_s"] > 0
    # real time: the tick's own work and the time between set points are measured
    assert 0 < summary["tick_ms"]["p50"] <= summary["tick_ms"]["max"]
    assert 0 < summary["tick_period_ms"]["p50"] <= summary["tick_period_ms"]["max"]
    assert summary["recording"] == str(out)
    assert json.loads((out / "flight.json").read_text()) == summary
    assert not (out / INCOMPLETE_MARKER).exists()
    header = (out / "telemetry.csv").read_text().splitlines()[0]
    assert header == (
        "t_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,roll_deg,pitch_deg,yaw_deg,sp_x_m,sp_y_m,sp_z_m,mode"
    )
    for name in (
        "map.bt",
        "plans.jsonl",
        "flight_path.png",
        "flight_xyz.png",
        "flight_attitude.png",
    ):
        assert (out / name).stat().st_size > 0, name
    frames = list(DepthDataset.open(out))
    assert len(frames) > 20
    assert "waiting for the vehicle" in run.stderr and "REACHED" in run.stderr
    replay = outcrop("replay", str(out), "--out", str(tmp_path / "replayed"))
    assert replay.returncode == 0, replay.stderr[-1000:]


def test_killed_mission_process_hands_over_to_px4_failsafe(tmp_path: Path, hop_scene: Path) -> None:
    port = free_udp_port()
    out = tmp_path / "rec"
    with SimVehicle(SimVehicleConfig(gcs_port=port, vehicle_radius_m=0.3)) as sim:
        sim.start(time_scale=1.0)
        proc = subprocess.Popen(
            [
                OUTCROP,
                "fly",
                "--connect",
                f"udpin://127.0.0.1:{port}",
                "--synthetic-depth",
                str(hop_scene),
                "--out",
                str(out),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            cwd=REPO,
        )
        try:
            deadline = time.monotonic() + 60.0
            while sim.mode != Px4Mode.OFFBOARD and time.monotonic() < deadline:
                time.sleep(0.05)
            assert sim.mode == Px4Mode.OFFBOARD, "the mission never reached offboard"
            time.sleep(1.5)
            assert sim.mode == Px4Mode.OFFBOARD
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
            deadline = time.monotonic() + 5.0
            while sim.mode == Px4Mode.OFFBOARD and time.monotonic() < deadline:
                time.sleep(0.01)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert sim.mode != Px4Mode.OFFBOARD
        event = sim.failsafes[-1]
        assert event.reason == "OFFBOARD_LOSS_HOLD"
        # PX4 fails safe COM_OF_LOSS_T (1 s) after the last set point, not later
        assert event.time_s - sim.last_offboard_setpoint_s <= 1.0 + 0.05
        assert sim.crash is None
    assert (out / INCOMPLETE_MARKER).exists()  # a killed recording says so


@contextmanager
def flying_in_offboard(
    scene: Path, out: Path, *extra: str
) -> Iterator[tuple[SimVehicle, subprocess.Popen[str]]]:
    """``outcrop fly --connect`` on a simulated vehicle, once the mission is in OFFBOARD."""
    port = free_udp_port()
    with SimVehicle(SimVehicleConfig(gcs_port=port, vehicle_radius_m=0.3)) as sim:
        sim.start(time_scale=1.0)
        cmd = ["fly", "--connect", f"udpin://127.0.0.1:{port}", "--synthetic-depth"]
        proc = subprocess.Popen(
            [OUTCROP, *cmd, str(scene), "--out", str(out), *extra],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
        )  # fmt: skip
        try:
            deadline = time.monotonic() + 60.0
            while sim.mode != Px4Mode.OFFBOARD and time.monotonic() < deadline:
                time.sleep(0.05)
            assert sim.mode == Px4Mode.OFFBOARD, "the mission never reached offboard"
            yield sim, proc
        finally:
            if proc.poll() is None:
                proc.kill()


def test_an_autopilot_gone_silent_ends_the_flight_as_link_lost(
    tmp_path: Path, hop_scene: Path
) -> None:
    out = tmp_path / "rec"
    with flying_in_offboard(hop_scene, out) as (sim, proc):
        time.sleep(1.0)
        sim.stop()  # no more heartbeats (nor anything else) from the autopilot
        stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 1 and json.loads(stdout)["status"] == "LINK_LOST"
    last = stderr.strip().splitlines()[-1]
    assert last.startswith("outcrop fly: LINK_LOST: no heartbeat from the autopilot for 3 s")
    assert "Traceback" not in stderr
    rows = np.loadtxt(out / "telemetry.csv", delimiter=",", skiprows=1, usecols=(0, 1, 2, 3))
    moving = np.flatnonzero(np.any(rows[:, 1:] != rows[-1, 1:], axis=1))
    stale_s = rows[-1, 0] - rows[moving[-1] + 1, 0]  # ticks on the frozen last state
    assert 2.0 < stale_s < 3.0 + 0.5  # MAVSDK's 3 s without a heartbeat, then it ends
    assert not (out / INCOMPLETE_MARKER).exists()  # closed, not cut off
    assert len(list(DepthDataset.open(out))) > 0


@pytest.mark.parametrize(
    ("how", "mode"), [("land", Px4Mode.AUTO_LAND), ("hold", Px4Mode.AUTO_LOITER)]
)
def test_ctrl_c_brakes_then_lands_or_holds_and_keeps_the_recording(
    tmp_path: Path, hop_scene: Path, how: str, mode: Px4Mode
) -> None:
    out = tmp_path / "rec"
    with flying_in_offboard(hop_scene, out, "--on-interrupt", how) as (sim, proc):
        time.sleep(2.0)
        assert float(np.linalg.norm(sim.snapshot().velocity_W)) > 0.3  # on its way
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
        assert sim.mode == mode and sim.crash is None and not sim.failsafes
        assert (how == "land") == (sim.snapshot().landed_state.name == "ON_GROUND")
    summary = json.loads(stdout)
    assert proc.returncode == 1 and summary["status"] == "INTERRUPTED"
    last = stderr.strip().splitlines()[-1]
    assert last.startswith("outcrop fly: INTERRUPTED: interrupted (SIGINT): braked")
    assert "Traceback" not in stderr
    assert not (out / INCOMPLETE_MARKER).exists() and (out / "flight.json").exists()
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assert any(e.get("kind") == "INTERRUPTED" for e in events)


def test_stalled_control_loop_is_cut_by_the_watchdog() -> None:
    async def fly() -> tuple[float, float]:
        port = free_udp_port()
        with SimVehicle(SimVehicleConfig(gcs_port=port)) as sim:
            sim.start(time_scale=1.0)
            link = await wait_within(VehicleLink.connect(f"udpin://127.0.0.1:{port}", 10.0), 20)
            async with link:
                await wait_within(link.wait_healthy(10.0), 20)
                await wait_within(link.arm(), 20)
                await wait_within(link.takeoff(2.0, 15.0), 30)
                position = (await link.telemetry()).position_W
                await wait_within(link.start_offboard(position, 0.0), 20)
                link.start_watchdog(0.5)
                for _ in range(10):
                    link.feed()
                    await link.set_position(position, 0.0)
                    await asyncio.sleep(0.05)
                stalled_at = sim.time_s
                time.sleep(2.5)  # the loop hangs: nothing feeds the watchdog
                assert link.watchdog_fired
                assert sim.mode != Px4Mode.OFFBOARD
                return stalled_at, sim.failsafes[-1].time_s

    stalled_at, failsafe_at = asyncio.run(fly())
    # watchdog 0.5 s (+ its 0.1 s polling) + COM_OF_LOSS_T 1 s after the stall
    assert failsafe_at - stalled_at <= 0.5 + 0.1 + 1.0 + 0.1


def test_a_url_nobody_answers_is_link_lost_in_one_line(tmp_path: Path, hop_scene: Path) -> None:
    port = free_udp_port()
    run = outcrop(
        "fly",
        "--connect",
        f"udpin://127.0.0.1:{port}",
        "--synthetic-depth",
        str(hop_scene),
        "--connect-timeout-s",
        "1",
        "--out",
        str(tmp_path / "r"),
    )
    assert run.returncode == 1
    assert json.loads(run.stdout)["status"] == "LINK_LOST"
    last = run.stderr.strip().splitlines()[-1]
    assert last.startswith("outcrop fly: LINK_LOST: no autopilot answered")
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--mission", "missing.json"], "cannot read"),
        (["--goal", "1,2"], "--goal expects X,Y,Z"),
        (["--sim", "nope.json"], "nope.json"),
        (["--synthetic-depth", "x.json"], "--synthetic-depth goes with --connect"),
        (["--connect", "udpin://127.0.0.1:1"], "--connect needs a depth sensor: --depth"),
        (
            ["--mission", "datasets/missions/thesis_sidestep.json", "--cruise-m-s", "3"],
            "--cruise-m-s goes with --goal",
        ),
        (["--cruise-m-s", "0"], "--cruise-m-s: expected a number in (0, 10]"),
        (
            ["--clearance-m", "0.3", "--min-clearance-m", "0.4"],
            "--min-clearance-m 0.4 is above --clearance-m 0.3",
        ),
        (["--min-clearance-m", "-1"], "--min-clearance-m: expected a number in [0, 10]"),
    ],
)
def test_bad_arguments_exit_with_one_line(tmp_path: Path, args: list[str], message: str) -> None:
    run = outcrop("fly", *args, "--lockstep", "--out", str(tmp_path / "r"))
    assert run.returncode != 0
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], run.stderr
    assert not (tmp_path / "r").exists()


def test_goal_in_an_obstacle_refused_before_take_off(tmp_path: Path, hop_scene: Path) -> None:
    run = outcrop(
        "fly",
        "--sim",
        str(hop_scene),
        "--lockstep",
        "--goal",
        "6,0,2",
        "--out",
        str(tmp_path / "r"),
    )
    assert run.returncode == 1
    summary = json.loads(run.stdout)
    assert summary["status"] == "REFUSED" and "inside an obstacle" in summary["reason"]
    assert "arming" not in run.stderr
    np.testing.assert_equal(json.loads((tmp_path / "r" / "flight.json").read_text()), summary)


def test_thesis_sidestep_mission_from_the_command_line(tmp_path: Path) -> None:
    from outcrop.flight.recording import read_telemetry

    out = tmp_path / "r"
    run = outcrop(
        "fly",
        "--sim",
        "datasets/scenes/thesis_field_test.json",
        "--mission",
        "datasets/missions/thesis_sidestep.json",
        "--lockstep",
        "--out",
        str(out),
    )
    assert run.returncode == 0, run.stderr[-1000:]
    summary = json.loads(run.stdout)
    assert summary["status"] == "REACHED" and summary["replans"] >= 1  # sidesteps
    log = read_telemetry(out / "telemetry.csv")
    beside = np.abs(log.position_W[:, 0] - 5.5) < 0.3
    assert np.all(log.position_W[beside, 1] > 1.8)  # passed the sheet on its left
    assert json.loads((out / "sensor.json").read_text())["model"] == "teraranger-evo-60m"
