"""A live Evo 64px through ``LiveDepth``, its faults injected through the emulator on a real
pseudo-terminal: silent, unplugged (back on a new node behind a stable link), CRC errors
above the limit.  Each fault is a SENSOR_FAULT event, the sensor is reopened, and frames
come back with a SENSOR_BACK.  Every wait is bounded by an iteration limit."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from outcrop.flight.depth_devices import DepthDevice
from outcrop.flight.live_depth import CHECK_FRAMES, LiveDepth
from outcrop.flight.pose_history import PoseHistory
from outcrop.flight.sim.evo_emulator import Evo64pxEmulator, PoseSample
from outcrop.perception.mount import FORWARD_CAM2BODY
from outcrop.planning.scene import scene_from_dict

PARKED = PoseSample(0.0, np.array([0.0, 0.0, 2.0]))
WALL = scene_from_dict({
    "bounds": {"min": [-10, -10, 0], "max": [10, 10, 6]}, "start": [0, 0, 2],
    "goal": [-5, 0, 2],
    "obstacles": [{"type": "box", "center": [3.5, 0, 3], "size": [1, 20, 6]}],
})  # fmt: skip


class Reading:
    """The runner's side: take frames and events every 20 ms; telemetry at 100 Hz."""

    def __init__(self, live: LiveDepth) -> None:
        self.live, self.frames, self.events = live, 0, []  # type: list[SensorEvent]
        self._stop = threading.Event()
        self._telemetry = threading.Thread(target=self._feed, daemon=True)
        self._telemetry.start()

    def _feed(self) -> None:
        while not self._stop.wait(0.01):
            self.live.history.add(time.monotonic(), [0.0, 0.0, 2.0], 0.0, 0.0, 0.0)

    def run_until(self, done: Callable[[], bool], limit_s: float = 8.0) -> bool:
        for _ in range(int(limit_s / 0.02)):
            now = time.monotonic()
            while self.live.due(now):
                if self.live.capture(now, np.zeros(3), 0.0, 0.0, 0.0) is not None:
                    self.frames += 1
            self.events += self.live.drain_events(now)
            if done():
                return True
            time.sleep(0.02)
        return False

    def kinds(self) -> list[str]:
        return [e.kind for e in self.events]

    def stop(self) -> None:
        self._stop.set()
        self._telemetry.join()


@pytest.fixture
def sensor(tmp_path: Path) -> Iterator[tuple[Evo64pxEmulator, Reading]]:
    link = tmp_path / "evo64px"  # stable across replugs, as /dev/serial/by-id/... is
    with Evo64pxEmulator(WALL, lambda: PARKED, link_path=link) as emulator:
        emulator.start()
        live = LiveDepth(DepthDevice("evo64px", str(link)), PoseHistory(), FORWARD_CAM2BODY,
                         reopen_s=0.2)  # fmt: skip
        live.open()
        reading = Reading(live)
        try:
            yield emulator, reading
        finally:
            reading.stop()
            live.close()


def test_frames_flow_placed_at_the_pose_of_their_time(sensor: tuple) -> None:
    _, reading = sensor
    assert reading.run_until(lambda: reading.frames >= 20)
    assert reading.events == [] and reading.live.counts()["no_pose"] <= 1


def test_a_silent_sensor_is_a_fault_and_comes_back(sensor: tuple) -> None:
    emulator, reading = sensor
    assert reading.run_until(lambda: reading.frames >= 10)
    emulator.go_silent()
    assert reading.run_until(lambda: "SENSOR_FAULT" in reading.kinds())
    fault = reading.events[0]
    assert "no valid frame within 0.5 s" in fault.cause and "\n" not in fault.cause
    before = reading.frames
    reading.run_until(lambda: False, limit_s=0.6)  # silent: nothing fused meanwhile
    assert reading.frames == before
    emulator.speak()
    assert reading.run_until(lambda: "SENSOR_BACK" in reading.kinds())
    assert reading.run_until(lambda: reading.frames >= before + 10)
    assert reading.live.counts()["faults"] >= 1


def test_an_unplugged_sensor_is_reopened_behind_its_link(sensor: tuple) -> None:
    emulator, reading = sensor
    assert reading.run_until(lambda: reading.frames >= 10)
    old = emulator.path
    emulator.unplug()
    assert reading.run_until(lambda: "SENSOR_FAULT" in reading.kinds())
    assert "reading failed" in reading.events[0].cause or "cannot open" in reading.events[0].cause
    emulator.replug()
    assert reading.run_until(lambda: "SENSOR_BACK" in reading.kinds())
    before = reading.frames
    assert reading.run_until(lambda: reading.frames >= before + 10)
    assert emulator.path != old or emulator.is_plugged


def test_checksum_errors_above_the_limit_reset_the_sensor(sensor: tuple) -> None:
    emulator, reading = sensor
    assert reading.run_until(lambda: reading.frames >= 10)
    emulator.corrupt_crc(0.1)  # below the 20 % limit: no fault
    assert reading.run_until(lambda: reading.frames >= 10 + 3 * CHECK_FRAMES)
    assert "SENSOR_FAULT" not in reading.kinds()
    emulator.corrupt_crc(0.5)
    assert reading.run_until(lambda: "SENSOR_FAULT" in reading.kinds())
    assert "failed their checksum (more than 20%)" in reading.events[-1].cause
    emulator.corrupt_crc(0.0)
    assert reading.run_until(lambda: "SENSOR_BACK" in reading.kinds())
