"""Ctrl-C and SIGTERM during ``outcrop fly``, in lock-step and in real time: acted on at the
next control tick, and the recording kept and closed (``outcrop.flight.interruption``).

The signals go to the flight's whole process group, as a terminal's Ctrl-C does (the
planning process beside the tick must leave it to the flight).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from loopback import free_udp_port

from outcrop.perception.dataset_format import INCOMPLETE_MARKER

REPO = Path(__file__).resolve().parents[1]
OUTCROP = str(Path(sys.executable).with_name("outcrop"))
HOP = {  # the smallest scene that needs a plan: a wall across a 12 m hop
    "bounds": {"min": [-3, -6, 0], "max": [16, 6, 6]},
    "start": [0, 0, 2],
    "goal": [12, 0, 2],
    "vehicle": {"radius_m": 0.3},
    "obstacles": [{"type": "box", "center": [6, 0, 2], "size": [1, 3, 4]}],
}
PICTURES = ("flight_path.png", "flight_xyz.png", "flight_attitude.png")


class Flight:
    """``outcrop fly`` in its own process group, its stderr lines timed as they come."""

    def __init__(self, tmp_path: Path, *args: str, sim: bool = True) -> None:
        scene = tmp_path / "hop.json"
        scene.write_text(json.dumps(HOP))
        self.out, self.stdout = tmp_path / "rec", tmp_path / "stdout.json"
        where = ["--sim", str(scene)] if sim else []
        with self.stdout.open("w") as stdout:
            self.proc = subprocess.Popen(
                [OUTCROP, "fly", *where, "--out", str(self.out), *args],
                stdout=stdout, stderr=subprocess.PIPE, text=True, cwd=REPO,
                start_new_session=True,
            )  # fmt: skip
        self.lines: list[tuple[float, str]] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append((time.monotonic(), line.rstrip()))

    def wait_for(self, text: str, timeout_s: float = 60.0) -> float:
        """When a stderr line with ``text`` came (monotonic time)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for t, line in list(self.lines):
                if text in line:
                    return t
            assert self.proc.poll() is None, f"ended before {text!r}: {self.stderr[-2000:]}"
            time.sleep(0.005)
        raise AssertionError(f"no {text!r} within {timeout_s} s: {self.stderr[-2000:]}")

    def wait_flying(self, timeout_s: float = 60.0) -> None:
        """Until telemetry.csv has rows: it took off and cruises."""
        deadline = time.monotonic() + timeout_s
        telemetry = self.out / "telemetry.csv"
        while not (telemetry.exists() and len(telemetry.read_text().splitlines()) > 3):
            assert time.monotonic() < deadline, "it never took off"
            assert self.proc.poll() is None, self.stderr[-2000:]
            time.sleep(0.01)

    def send(self, sig: signal.Signals) -> float:
        os.killpg(self.proc.pid, sig)
        return time.monotonic()

    def end(self, timeout_s: float) -> tuple[int, dict, float]:
        """Exit code, summary (stdout) and when it exited; kills it after ``timeout_s``."""
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            raise
        ended = time.monotonic()
        self._reader.join(timeout=5.0)
        stdout = self.stdout.read_text()
        return self.proc.returncode, json.loads(stdout) if stdout.strip() else {}, ended

    @property
    def stderr(self) -> str:
        return "\n".join(line for _, line in self.lines)

    def kept(self) -> dict:
        """The recording is complete: summary, map, pictures, no INCOMPLETE marker."""
        assert not (self.out / INCOMPLETE_MARKER).exists()
        for name in ("map.bt", *PICTURES):
            assert (self.out / name).stat().st_size > 0, name
        events = [json.loads(x) for x in (self.out / "events.jsonl").read_text().splitlines()]
        assert any(e["kind"] == "INTERRUPTED" for e in events)
        return dict(json.loads((self.out / "flight.json").read_text()))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_lockstep_flight_stops_at_the_next_tick_and_keeps_its_recording(
    tmp_path: Path, sig: signal.Signals
) -> None:
    flight = Flight(tmp_path, "--lockstep")
    flight.wait_flying()
    sent = flight.send(sig)
    seen = flight.wait_for("INTERRUPTED:", timeout_s=10.0)
    code, summary, ended = flight.end(timeout_s=30.0)
    assert seen - sent < 1.5  # a lock-step tick: at most a paced plan's wait (1 s)
    assert ended - sent < 10.0, f"exited {ended - sent:.1f} s after the signal"
    assert code == 1 and summary["status"] == "INTERRUPTED"
    assert summary["reason"] == f"interrupted ({sig.name}): braked and landed where it was"
    assert flight.kept() == summary
    assert "Traceback" not in flight.stderr  # the planning process was not hit either
    last = flight.stderr.splitlines()[-1]
    assert last == f"outcrop fly: INTERRUPTED: {summary['reason']}"


def test_lockstep_second_ctrl_c_while_it_ends_still_closes_the_recording(
    tmp_path: Path,
) -> None:
    flight = Flight(tmp_path, "--lockstep")
    flight.wait_flying()
    sent = flight.send(signal.SIGINT)
    flight.wait_for("INTERRUPTED:", timeout_s=10.0)
    flight.send(signal.SIGINT)  # landing, or already writing the recording
    code, summary, ended = flight.end(timeout_s=30.0)
    assert ended - sent < 10.0
    assert code == 1 and summary["status"] == "INTERRUPTED"
    assert summary["reason"].startswith("interrupted (SIGINT): braked and landed where it was")
    assert flight.kept() == summary
    assert "Traceback" not in flight.stderr


def test_lockstep_third_ctrl_c_stops_at_once_and_keeps_what_it_has(tmp_path: Path) -> None:
    flight = Flight(tmp_path, "--lockstep")
    flight.wait_flying()
    for _ in range(3):
        flight.send(signal.SIGINT)
        time.sleep(0.03)
    code, _, _ = flight.end(timeout_s=30.0)
    assert code == 130  # outcrop: interrupted
    assert (flight.out / INCOMPLETE_MARKER).exists()  # says the recording is incomplete
    assert (flight.out / "map.bt").exists()
    assert json.loads((flight.out / "flight.json").read_text())["status"] == "INTERRUPTED"


def test_second_ctrl_c_during_a_real_time_landing_ends_the_wait(tmp_path: Path) -> None:
    flight = Flight(tmp_path, "--time-scale", "2")  # MAVSDK on the in-process simulated PX4
    flight.wait_flying()
    first = flight.send(signal.SIGINT)
    seen = flight.wait_for("INTERRUPTED:", timeout_s=10.0)
    time.sleep(1.0)  # braking and landing take seconds
    second = flight.send(signal.SIGINT)
    cut = flight.wait_for("interrupted again (SIGINT): PX4 lands on its own", timeout_s=10.0)
    code, summary, ended = flight.end(timeout_s=30.0)
    # within a tick (50 ms) when the machine is idle; the bound leaves room for a busy one and
    # is still far below the seconds a landing that ignored it would take
    assert seen - first < 1.5
    assert cut - second < 1.5
    assert ended - second < 8.0, f"exited {ended - second:.1f} s after the second Ctrl-C"
    assert code == 1 and summary["status"] == "INTERRUPTED"
    assert summary["reason"] == (
        "interrupted (SIGINT): braked and landed where it was; then interrupted again "
        "(SIGINT): PX4 lands on its own, not waited for"
    )
    assert flight.kept() == summary


def test_ctrl_c_during_a_real_time_take_off_holds_at_once(tmp_path: Path) -> None:
    flight = Flight(tmp_path, "--on-interrupt", "hold")  # real time: a climb of seconds
    flight.wait_for("arming; taking off")
    time.sleep(0.5)  # climbing under PX4's take-off (at 2x it was over within 1.5 s)
    sent = flight.send(signal.SIGINT)
    seen = flight.wait_for("INTERRUPTED:", timeout_s=10.0)
    code, summary, ended = flight.end(timeout_s=30.0)
    assert seen - sent < 1.5 and ended - sent < 8.0
    assert code == 1 and summary["status"] == "INTERRUPTED"
    assert summary["reason"] == "interrupted (SIGINT) during the take-off: braked; PX4 holds there"
    assert not (flight.out / INCOMPLETE_MARKER).exists()
    assert (flight.out / "flight.json").exists() and (flight.out / "map.bt").exists()


def test_ctrl_c_while_connecting_does_not_wait_for_the_link(tmp_path: Path) -> None:
    url = f"udpin://127.0.0.1:{free_udp_port()}"  # nobody answers there
    scene = str(tmp_path / "hop.json")
    flight = Flight(tmp_path, "--connect", url, "--synthetic-depth", scene, sim=False)
    while not (flight.out / "telemetry.csv").exists():  # the recording is open: connecting
        assert flight.proc.poll() is None, flight.stderr[-2000:]
        time.sleep(0.01)
    time.sleep(0.5)
    sent = flight.send(signal.SIGINT)
    code, summary, ended = flight.end(timeout_s=30.0)
    assert ended - sent < 3.0  # not the 10 s connection timeout
    assert code == 1 and summary["status"] == "INTERRUPTED"
    assert summary["reason"] == "interrupted (SIGINT) before take-off"
    assert not (flight.out / INCOMPLETE_MARKER).exists()
