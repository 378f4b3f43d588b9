"""Live depth sources: a real RealSense bag through pyrealsense2's pipeline, placed by time;
sensors that do not answer refused in one line; the ``--depth`` source names."""

from __future__ import annotations

import os
import threading
import time
import tty
from pathlib import Path

import numpy as np
import pytest
from software_bag import BAG_FPS, bag_depth_mm, write_software_bag

from outcrop.flight.depth_devices import (
    DepthDevice,
    DepthDeviceError,
    open_device,
    parse_depth_source,
)
from outcrop.flight.live_depth import LiveDepth
from outcrop.flight.pose_history import PoseHistory
from outcrop.perception.mount import FORWARD_CAM2BODY

pytest.importorskip("pyrealsense2")

N_FRAMES = 12


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("live") / "wall.bag"
    write_software_bag(path, N_FRAMES)
    return path


class Flying:
    """Telemetry at 100 Hz on its own thread: the vehicle flies east at 1 m/s from x = 0
    at ``t0`` (host time), level, facing east."""

    def __init__(self, history: PoseHistory) -> None:
        self.history, self.t0 = history, time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.01):
            t = time.monotonic()
            self.history.add(t, [t - self.t0, 0.0, 2.0], 0.0, 0.0, 0.0)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def test_source_names_parse_or_say_what_is_wrong(bag: Path) -> None:
    assert parse_depth_source("realsense") == DepthDevice("realsense", None)
    assert parse_depth_source("realsense:0123") == DepthDevice("realsense", "0123")
    assert parse_depth_source("evo64px:/dev/ttyACM0").model == "teraranger-evo-64px"
    assert parse_depth_source("evo60m:/dev/ttyUSB0").model == "teraranger-evo-60m"
    assert str(parse_depth_source(f"bag:{bag}")) == f"bag:{bag}"
    for text, message in (
        ("kinect", "expected realsense"),
        ("evo64px", "needs a PORT"),
        ("bag:", "needs a FILE"),
        ("bag:/no/such.bag", "no such file"),
    ):
        with pytest.raises(ValueError, match=message):
            parse_depth_source(text)


def test_a_bag_plays_through_the_pipeline_placed_at_the_pose_it_was_taken(bag: Path) -> None:
    history = PoseHistory()
    live = LiveDepth(parse_depth_source(f"bag:{bag}"), history, FORWARD_CAM2BODY)
    flying = Flying(history)  # telemetry from before the first frame on
    live.open()
    assert (live.model.intrinsics.width, live.model.intrinsics.height) == (32, 24)  # decimated
    frames, events = [], []
    try:
        deadline = time.monotonic() + N_FRAMES / BAG_FPS + 5.0
        while time.monotonic() < deadline and not any(e.kind == "SENSOR_END" for e in events):
            now = time.monotonic()
            if live.due(now):
                frame = live.capture(now, np.zeros(3), 0.0, 0.0, 0.0)
                if frame is not None:
                    frames.append(frame)
            events += live.drain_events(time.monotonic())
            time.sleep(0.02)
    finally:
        flying.stop()
        live.close()
    assert [e.kind for e in events] == ["SENSOR_END"]
    counts = live.counts()
    # a loaded machine can starve the telemetry thread past the 50 ms tolerance once or twice
    assert counts["frames"] >= N_FRAMES - 1 and counts["faults"] == 0 and counts["no_pose"] <= 2
    assert len(frames) == counts["fused"] >= N_FRAMES - 3
    depths = [round(float(f.depth_m[12, 16]) * 1000) for f in frames]
    assert depths == sorted(depths) and set(depths) <= {
        bag_depth_mm(k) for k in range(-1, N_FRAMES)
    }
    for f in frames:  # placed where the vehicle was when it was taken (1 m/s east)
        assert f.cam2world[0, 3] == pytest.approx(f.timestamp_s - flying.t0, abs=0.011)
        np.testing.assert_allclose(f.cam2world[:3, :3], FORWARD_CAM2BODY[:3, :3], atol=1e-12)


def test_a_file_that_is_not_a_bag_is_refused_in_one_line(tmp_path: Path) -> None:
    fake = tmp_path / "fake.bag"
    fake.write_bytes(b"not a bag at all\n" * 10)
    with pytest.raises(DepthDeviceError) as info:
        open_device(DepthDevice("bag", str(fake)))
    assert "\n" not in str(info.value) and str(fake) in str(info.value)


def test_a_port_where_no_teraranger_answers_is_refused_in_one_line() -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        with pytest.raises(DepthDeviceError) as info:
            open_device(DepthDevice("evo64px", os.ttyname(slave)))
        message = str(info.value)
        assert "\n" not in message and "no ack" in message and os.ttyname(slave) in message
        with pytest.raises(DepthDeviceError, match="cannot open serial port"):
            open_device(DepthDevice("evo64px", "/dev/outcrop-no-such-port"))
    finally:
        os.close(master)
        os.close(slave)
