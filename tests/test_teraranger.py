"""outcrop.perception.teraranger: the Evo 64px and Evo 60 m over a serial port.

Serial I/O runs over a real pseudo-terminal pair with a thread playing the sensor, and over
pyserial's ``loop://``; the frames it streams come from ``encode_evo64px_frame``.
"""

from __future__ import annotations

import itertools
import os
import select
import threading
import tty
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import serial
from evo_wire import ack_reply, key, random_frame

from outcrop.perception.teraranger import Evo60m, Evo64px, TerarangerError, TerarangerSerialConfig
from outcrop.perception.teraranger_commands import (
    AckResult,
    AckStatus,
    Evo60mCommand,
    Evo64pxCommand,
    Evo64pxRangeMode,
)
from outcrop.perception.teraranger_frames import Evo64pxLayout, PixelStatus
from outcrop.perception.teraranger_protocol import decode_evo64px_frame, encode_evo60m_frame

# ------------------------------------------------------------------------- serial I/O ----


class FakeSensor(threading.Thread):
    """Plays an Evo on the master side of a pseudo-terminal: reads commands, answers them
    (``reply``: "ack", "silent", "bad-crc"; ``refuse``: commands answered 0xFF), and streams
    ``frames`` one per poll while output is started (from the start when ``streaming``)."""

    def __init__(
        self,
        master_fd: int,
        frames: list[bytes],
        reply: str = "ack",
        refuse: tuple[Evo64pxCommand, ...] = (),
        streaming: bool = False,
    ) -> None:
        super().__init__(daemon=True)
        self.fd, self.frames, self.reply, self.streaming = master_fd, list(frames), reply, streaming
        self.refuse = {c.encode() for c in refuse}
        self.received: list[bytes] = []
        self.done = threading.Event()

    def _answer(self, command: bytes) -> None:
        self.received.append(command)
        if command == Evo64pxCommand.START_OUTPUT.encode():
            self.streaming = True
        if command == Evo64pxCommand.STOP_OUTPUT.encode():
            self.streaming = False
        if self.reply == "silent":
            return
        reply = bytearray(ack_reply(command, 0xFF if command in self.refuse else 0x00))
        if self.reply == "bad-crc":
            reply[3] ^= 0x01
        os.write(self.fd, bytes(reply))

    def run(self) -> None:
        buf = bytearray()
        for _ in range(20_000):  # at most ~100 s, far beyond any test
            if self.done.is_set():
                return
            readable, _, _ = select.select([self.fd], [], [], 0.005)
            if readable:
                try:
                    buf += os.read(self.fd, 4096)
                except OSError:
                    return
            while len(buf) >= 3 and len(buf) >= 3 + (buf[1] & 0xF):
                size = 3 + (buf[1] & 0xF)
                self._answer(bytes(buf[:size]))
                del buf[:size]
            if self.streaming and self.frames:
                os.write(self.fd, self.frames.pop(0))


@pytest.fixture
def pty() -> Iterator[tuple[int, str]]:
    """(master fd, slave path); the slave is raw from the start, as a real USB serial port
    is: no echo of what the sensor sends before the device configures the port."""
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        yield master, os.ttyname(slave)
    finally:
        os.close(master)
        os.close(slave)


def run_sensor(sensor: FakeSensor) -> FakeSensor:
    sensor.start()
    return sensor


def stop_sensor(sensor: FakeSensor) -> None:
    sensor.done.set()
    sensor.join(timeout=5.0)
    assert not sensor.is_alive()


# Generous timeouts where the fake sensor must answer, short ones where nothing will come.
PATIENT = TerarangerSerialConfig(ack_timeout_s=2.0, frame_timeout_s=2.0, poll_s=0.01)


SHORT = TerarangerSerialConfig(ack_timeout_s=0.1, frame_timeout_s=0.1, poll_s=0.01)


NO_FRAMES = TerarangerSerialConfig(ack_timeout_s=2.0, frame_timeout_s=0.1, poll_s=0.01)


def test_evo64px_over_a_pseudo_terminal(pty: tuple[int, str]) -> None:
    rng = np.random.default_rng(0)
    frames = [random_frame(rng, Evo64pxLayout.DISTANCE_AMBIENT) for _ in range(4)]
    sent = [frames[0], b"\x01\x11garbage", frames[1], frames[2][:100], frames[3]]
    sensor = run_sensor(FakeSensor(pty[0], sent))
    ticks = itertools.count()
    try:
        with Evo64px(pty[1], PATIENT, clock=lambda: float(next(ticks))) as evo:
            evo.start()
            got = list(evo.frames(max_frames=3))
            assert evo.is_open
        assert not evo.is_open
    finally:
        stop_sensor(sensor)
    assert [key(f) for f in got] == [
        key(decode_evo64px_frame(f)) for f in (frames[0], frames[1], frames[3])
    ]
    stamps = [f.timestamp_s for f in got]
    assert stamps == sorted(stamps) and all(s == int(s) for s in stamps)
    assert evo.stats.frames == 3 and evo.stats.truncated >= 1
    assert sensor.received == [
        Evo64pxCommand.STOP_OUTPUT.encode(),
        Evo64pxCommand.OUTPUT_DISTANCE_AMBIENT.encode(),
        Evo64pxCommand.CLOSE_RANGE_MODE.encode(),
        Evo64pxCommand.START_OUTPUT.encode(),
        Evo64pxCommand.STOP_OUTPUT.encode(),
    ]


def test_evo64px_distance_only_fast_mode_at_3_mbaud(pty: tuple[int, str]) -> None:
    rng = np.random.default_rng(0)
    frames = [random_frame(rng, Evo64pxLayout.DISTANCE) for _ in range(3)]
    sensor = run_sensor(FakeSensor(pty[0], frames))
    config = TerarangerSerialConfig(baudrate=3_000_000, ack_timeout_s=2.0, frame_timeout_s=2.0)
    try:
        with Evo64px(pty[1], config) as evo:
            evo.start(Evo64pxLayout.DISTANCE, Evo64pxRangeMode.FAST)
            got = list(evo.frames(max_frames=3))
            evo.stop()
    finally:
        stop_sensor(sensor)
    assert [f.layout for f in got] == [Evo64pxLayout.DISTANCE] * 3
    assert [key(f) for f in got] == [key(decode_evo64px_frame(f)) for f in frames]
    assert Evo64pxCommand.OUTPUT_DISTANCE.encode() in sensor.received
    assert Evo64pxCommand.FAST_MODE.encode() in sensor.received
    assert sensor.received[-1] == Evo64pxCommand.STOP_OUTPUT.encode()


def test_refused_command_is_a_one_line_error_naming_it(pty: tuple[int, str]) -> None:
    sensor = run_sensor(FakeSensor(pty[0], [], refuse=(Evo64pxCommand.FAST_MODE,)))
    try:
        with (
            Evo64px(pty[1], PATIENT) as evo,
            pytest.raises(TerarangerError, match="FAST_MODE .*refused") as info,
        ):
            evo.start(mode=Evo64pxRangeMode.FAST)
    finally:
        stop_sensor(sensor)
    assert info.value.ack is not None and info.value.ack.status is AckStatus.REFUSED
    assert "\n" not in str(info.value) and "00 21 02 B5" in str(info.value)


def test_silent_sensor_times_out_naming_the_command(pty: tuple[int, str]) -> None:
    sensor = run_sensor(FakeSensor(pty[0], [], reply="silent"))
    try:
        with Evo64px(pty[1], SHORT) as evo:
            with pytest.raises(
                TerarangerError, match="OUTPUT_DISTANCE .*no reply: no ack within 0.1 s"
            ):
                evo.send_command(Evo64pxCommand.OUTPUT_DISTANCE)
            result = evo.send_command(Evo64pxCommand.STOP_OUTPUT, check=False)
    finally:
        stop_sensor(sensor)
    assert isinstance(result, AckResult) and result.status is AckStatus.NO_REPLY


def test_ack_with_a_bad_checksum_is_an_error(pty: tuple[int, str]) -> None:
    sensor = run_sensor(FakeSensor(pty[0], [], reply="bad-crc"))
    try:
        with (
            Evo64px(pty[1], PATIENT) as evo,
            pytest.raises(TerarangerError, match="START_OUTPUT .*bad checksum"),
        ):
            evo.send_command(Evo64pxCommand.START_OUTPUT)
    finally:
        stop_sensor(sensor)


def test_no_frames_is_a_timeout_error(pty: tuple[int, str]) -> None:
    sensor = run_sensor(FakeSensor(pty[0], [b"\x11" + bytes(range(0x80, 0x90)) * 3]))
    try:
        with Evo64px(pty[1], NO_FRAMES) as evo:
            evo.start()
            with pytest.raises(TerarangerError, match="no valid frame within 0.1 s"):
                next(evo.frames())
    finally:
        stop_sensor(sensor)


def test_sensor_unplugged_while_reading_is_an_error() -> None:
    master, slave = os.openpty()
    evo = Evo64px(os.ttyname(slave), SHORT)
    os.close(slave)
    os.close(master)  # the other end goes away: reads fail
    try:
        with pytest.raises(TerarangerError, match="Evo 64px on .* reading failed"):
            next(evo.frames())
    finally:
        evo.close()


def test_evo60m_over_a_pseudo_terminal(pty: tuple[int, str]) -> None:
    distances = [500, 12345, 0, 60000, 1]
    stream = [b"\x00T"] + [encode_evo60m_frame(mm) for mm in distances]
    sensor = run_sensor(FakeSensor(pty[0], stream, reply="silent", streaming=True))
    try:
        with Evo60m(pty[1], PATIENT) as evo:
            evo.start()
            got = list(evo.readings(max_readings=len(distances)))
    finally:
        stop_sensor(sensor)
    assert sensor.received[0] == Evo60mCommand.BINARY_MODE.encode()
    assert [r.status for r in got] == [
        PixelStatus.OK,
        PixelStatus.OK,
        PixelStatus.TOO_CLOSE,
        PixelStatus.OK,
        PixelStatus.INVALID,
    ]
    assert [r.distance_m for r in got if r.status is PixelStatus.OK] == pytest.approx(
        [0.5, 12.345, 60.0]
    )


def test_loop_url_streams_frames_back() -> None:
    rng = np.random.default_rng(0)
    port = serial.serial_for_url("loop://", timeout=0.01)
    frames = [random_frame(rng) for _ in range(3)]
    port.write(b"noise" + b"".join(frames))
    evo = Evo64px(port, SHORT)
    got = list(evo.frames(max_frames=3))
    assert [key(f) for f in got] == [key(decode_evo64px_frame(f)) for f in frames]
    # A loop answers a command with the command itself: no ack, and its 4 bytes are skipped.
    result = evo.send_command(Evo64pxCommand.CLOSE_RANGE_MODE, check=False)
    assert result.status is AckStatus.NO_REPLY and evo.stats.garbage_bytes == 5 + 4
    evo.close()
    assert port.is_open  # a port handed in stays open
    port.close()
    with pytest.raises(ValueError, match="number of frames must be >= 0, got -1"):
        evo.frames(max_frames=-1)


def test_loop_url_opened_by_the_evo60m() -> None:
    with Evo60m("loop://", SHORT) as evo:
        evo.start()  # loops back as 4 bytes of garbage for the parser
        evo._serial.write(b"".join(encode_evo60m_frame(mm) for mm in (700, 800)))
        got = list(evo.readings(max_readings=2))
    assert [r.distance_m for r in got] == pytest.approx([0.7, 0.8])
    assert evo.stats.garbage_bytes == 4 and not evo.is_open


def test_missing_or_unusable_port_is_a_clear_one_line_error(tmp_path: Path) -> None:
    with pytest.raises(
        TerarangerError, match="cannot open serial port '/dev/outcrop-no-such-tty'"
    ) as info:
        Evo64px("/dev/outcrop-no-such-tty")
    assert "\n" not in str(info.value)
    not_a_tty = tmp_path / "not-a-tty"
    not_a_tty.write_bytes(b"")
    with pytest.raises(TerarangerError, match="cannot open serial port .*not-a-tty"):
        Evo60m(str(not_a_tty))


def test_serial_config_validation() -> None:
    with pytest.raises(ValueError, match="baudrate must be a positive integer, got 0"):
        TerarangerSerialConfig(baudrate=0)
    with pytest.raises(
        ValueError, match="ack_timeout_s must be a positive number of seconds, got -1"
    ):
        TerarangerSerialConfig(ack_timeout_s=-1.0)
    with pytest.raises(ValueError, match="poll_s must be a positive number of seconds, got inf"):
        TerarangerSerialConfig(poll_s=float("inf"))
