"""outcrop.flight.sim.evo_emulator: TeraRanger emulators on real pseudo-terminals, read by the
real readers of outcrop.perception.teraranger.

The scene is a wall whose face is at x = 3 m (or nearer), the vehicle parked at (0, 0, 2)
looking east: a pixel's distance along its ray is 3 m times the ray's length for z = 1.
Rates are checked as counts over half a second of the readers' own timestamps: never more
than the sensor's rate allows (+10 %, +2), and at least a third of it (a loaded machine
starves the emulator's thread of CPU: the count falls, it never rises); a faster mode must
beat the slower mode's ceiling.  Every wait is bounded by an iteration limit.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import serial

from outcrop.flight.sim.evo_emulator import (
    Evo60mEmulator,
    Evo60mEmulatorConfig,
    Evo64pxEmulator,
    Evo64pxEmulatorConfig,
    PoseSample,
    wire_distance_mm,
)
from outcrop.flight.sim.serial_emulator import split_commands
from outcrop.perception.frame import sensor_model
from outcrop.perception.mount import mount_cam2body
from outcrop.perception.synthetic import NoiseConfig
from outcrop.perception.teraranger import Evo60m, Evo64px, TerarangerError, TerarangerSerialConfig
from outcrop.perception.teraranger_commands import (
    AckStatus,
    Evo60mCommand,
    Evo64pxCommand,
    Evo64pxRangeMode,
    build_command,
    parse_ack,
)
from outcrop.perception.teraranger_frames import Evo64pxLayout, PixelStatus
from outcrop.planning.scene import Scene, scene_from_dict

PATIENT = TerarangerSerialConfig(ack_timeout_s=2.0, frame_timeout_s=2.0, poll_s=0.01)
QUIET = TerarangerSerialConfig(ack_timeout_s=0.3, frame_timeout_s=0.3, poll_s=0.01)
EXACT = NoiseConfig(kind="none")
PARKED = PoseSample(0.0, np.array([0.0, 0.0, 2.0]))
SIGMA_M = NoiseConfig().range_sigma_m


def wall(face_x_m: float = 3.0) -> Scene:
    return scene_from_dict(
        {
            "bounds": {"min": [-10, -10, 0], "max": [10, 10, 6]},
            "start": [0, 0, 2],
            "goal": [-5, 0, 2],
            "obstacles": [{"type": "box", "center": [face_x_m + 0.5, 0, 3], "size": [1, 20, 6]}],
        }
    )


def ray_lengths(model: str) -> np.ndarray:
    return np.linalg.norm(sensor_model(model).intrinsics.rays_C(), axis=-1)


def wall_mm(face_m: float) -> np.ndarray:
    return np.round(face_m * ray_lengths("teraranger-evo-64px") * 1000).astype(np.int64)


def parked() -> PoseSample:
    return PARKED


@pytest.fixture
def evo64px() -> Iterator[Evo64pxEmulator]:
    with Evo64pxEmulator(wall(), parked, config=Evo64pxEmulatorConfig(noise=EXACT)) as emu:
        yield emu.start()


def most_frames(rate_hz: float, window_s: float = 0.5) -> float:
    return rate_hz * window_s * 1.1 + 2


def fewest_frames(rate_hz: float, window_s: float = 0.5) -> float:
    return rate_hz * window_s * 0.3


def frames_for(evo: Evo64px, window_s: float, limit: int = 2000) -> int:
    """How many frames the reader stamps within ``window_s`` after the first one."""
    stamps = []
    for frame in evo.frames(limit):
        stamps.append(frame.timestamp_s)
        if stamps[-1] - stamps[0] >= window_s:
            break
    return sum(1 for t in stamps if t - stamps[0] < window_s)


def eventually(predicate: Callable[[], bool], tries: int = 500) -> bool:
    for _ in range(tries):
        if predicate():
            return True
        time.sleep(0.01)
    return False


# ----------------------------------------------------------------------------- Evo 64px ----


def test_evo64px_acks_the_start_and_streams_the_wall_to_the_millimetre(
    evo64px: Evo64pxEmulator,
) -> None:
    assert evo64px.path.startswith("/dev/pts/") and not evo64px.is_streaming
    with Evo64px(evo64px.path, PATIENT) as evo:
        evo.start()  # every command acknowledged, or this raises
        frames = list(evo.frames(10))
        assert evo64px.is_streaming and evo64px.mode is Evo64pxRangeMode.CLOSE_RANGE
    for frame in frames:
        assert frame.layout is Evo64pxLayout.DISTANCE_AMBIENT
        assert np.all(frame.status == PixelStatus.OK)
        np.testing.assert_array_equal(np.round(frame.distance_m * 1000), wall_mm(3.0))
        assert frame.ambient is not None and frame.ambient.max() <= 75
    assert evo.stats.frames == 10 and evo.stats.rejected == 0 and evo.stats.garbage_bytes == 0
    assert eventually(lambda: not evo64px.is_streaming)  # close() sent STOP_OUTPUT
    stats = evo64px.stats
    assert stats.commands == 5 and stats.refused == 0 and stats.ignored_bytes == 0


def test_evo64px_noisy_wall_stays_within_the_noise_model() -> None:
    with Evo64pxEmulator(wall(), parked).start() as emu, Evo64px(emu.path, PATIENT) as evo:
        evo.start()
        frames = list(evo.frames(30))
    status = np.stack([f.status for f in frames])
    error_m = np.stack([f.distance_m for f in frames]) - wall_mm(3.0) / 1000.0
    ok = status == PixelStatus.OK
    assert set(np.unique(status)) <= {PixelStatus.OK, PixelStatus.INVALID}
    assert ok.mean() > 0.95  # 1 % dropouts in the noise model
    assert np.abs(error_m[ok]).max() <= 5 * SIGMA_M + 0.001
    assert abs(float(error_m[ok].mean())) < 0.005
    assert 0.5 * SIGMA_M < float(error_m[ok].std()) < 2 * SIGMA_M


def test_evo64px_rates_follow_the_mode(evo64px: Evo64pxEmulator) -> None:
    with Evo64px(evo64px.path, PATIENT) as evo:
        evo.start()
        close_range = frames_for(evo, 0.5)
        evo.start(mode=Evo64pxRangeMode.FAST)
        fast = frames_for(evo, 0.5)
    assert fewest_frames(65) <= close_range <= most_frames(65)
    assert most_frames(65) < fast <= most_frames(130)


def test_evo64px_time_scale_speeds_the_frames_up() -> None:
    config = Evo64pxEmulatorConfig(noise=EXACT, time_scale=2.0)
    with Evo64pxEmulator(wall(), parked, config=config).start() as emu:
        with Evo64px(emu.path, PATIENT) as evo:
            evo.start()
            count = frames_for(evo, 0.5)
    # close range: 65 frames per simulated second, so 130 per wall-clock second
    assert most_frames(65) < count <= most_frames(130)


def test_evo64px_layouts_and_modes_near_and_far() -> None:
    pose = [PARKED]
    config = Evo64pxEmulatorConfig(noise=EXACT)
    with Evo64pxEmulator(wall(0.3), lambda: pose[0], config=config).start() as emu:
        with Evo64px(emu.path, PATIENT) as evo:
            evo.start(Evo64pxLayout.DISTANCE, Evo64pxRangeMode.FAST)
            fast = list(evo.frames(5))[-1]  # the last: frames of the old mode may lead
            assert emu.layout is Evo64pxLayout.DISTANCE
            evo.start(Evo64pxLayout.DISTANCE, Evo64pxRangeMode.CLOSE_RANGE)
            close = list(evo.frames(5))[-1]
            pose[0] = PoseSample(0.0, np.array([0.0, 0.0, 2.0]), yaw_rad=math.pi)
            away = list(evo.frames(5))[-1]
    assert fast.layout is Evo64pxLayout.DISTANCE and fast.ambient is None
    assert np.all(fast.status == PixelStatus.TOO_CLOSE)  # fast mode reads from 0.5 m
    assert np.all(close.status == PixelStatus.OK)  # close range from 0.1 m
    np.testing.assert_array_equal(np.round(close.distance_m * 1000), wall_mm(0.3))
    assert np.all(away.status == PixelStatus.OUT_OF_RANGE)  # nothing within 5 m


def test_usb_backboard_waits_for_activation_uart_streams_at_power_on() -> None:
    scene = wall()
    usb = Evo64pxEmulator(scene, parked, config=Evo64pxEmulatorConfig(noise=EXACT))
    uart = Evo64pxEmulator(scene, parked, config=Evo64pxEmulatorConfig(noise=EXACT, usb=False))
    with usb.start(), uart.start():
        with Evo64px(usb.path, QUIET) as evo:
            with pytest.raises(TerarangerError, match="no valid frame within 0.3 s"):
                next(evo.frames())
        with Evo64px(uart.path, PATIENT) as evo:
            frames = list(evo.frames(3))  # no command sent at all
    assert usb.stats.frames_sent == 0 and uart.stats.commands == 0
    assert all(np.all(f.status == PixelStatus.OK) for f in frames)


def test_unknown_commands_are_refused_and_garbage_is_ignored(evo64px: Evo64pxEmulator) -> None:
    with serial.serial_for_url(evo64px.path, baudrate=115_200, timeout=2.0) as port:
        unknown = build_command(0x3, b"\x01")
        port.write(b"\x07\x99" + unknown)
        assert parse_ack(port.read(4), unknown).status is AckStatus.REFUSED
        bad_crc = bytearray(Evo64pxCommand.FAST_MODE.encode())
        bad_crc[-1] ^= 0xFF
        command = Evo64pxCommand.OUTPUT_DISTANCE.encode()
        port.write(bytes(bad_crc) + command)
        assert parse_ack(port.read(4), command).status is AckStatus.ACK
        start = Evo64pxCommand.START_OUTPUT.encode()
        port.write(b"\x00\x5f\x01" + start)  # a command announced 15 data bytes, then stalled
        assert parse_ack(port.read(4), start).status is AckStatus.ACK
    assert evo64px.layout is Evo64pxLayout.DISTANCE
    assert evo64px.mode is Evo64pxRangeMode.CLOSE_RANGE  # the bad-CRC FAST_MODE was ignored
    stats = evo64px.stats
    assert stats.commands == 3 and stats.refused == 1 and stats.ignored_bytes == 2 + 4 + 3


def test_silent_sensor_sends_nothing_until_it_speaks(evo64px: Evo64pxEmulator) -> None:
    config = TerarangerSerialConfig(ack_timeout_s=0.5, frame_timeout_s=0.3, poll_s=0.01)
    with Evo64px(evo64px.path, config) as evo:
        evo.start()
        list(evo.frames(3))
        evo64px.go_silent()
        late = 0
        with pytest.raises(TerarangerError, match="no valid frame within 0.3 s"):
            for _ in evo.frames(50):
                late += 1  # frames already on their way when the sensor fell silent
        assert late <= 3
        unanswered = evo.send_command(Evo64pxCommand.START_OUTPUT, check=False)
        assert unanswered.status is AckStatus.NO_REPLY
        evo64px.speak()
        assert len(list(evo.frames(3))) == 3
    assert evo64px.path == evo.port  # silence never closes the port


def test_crc_errors_at_the_fraction_asked_for(evo64px: Evo64pxEmulator) -> None:
    with Evo64px(evo64px.path, PATIENT) as evo:
        evo.start()
        evo64px.corrupt_crc(0.25)
        list(evo.frames(60))
        evo64px.corrupt_crc(0.0)
        stats = evo.stats
    assert evo64px.crc_error_fraction == 0.0
    assert 0.18 <= stats.bad_checksum / (stats.bad_checksum + stats.frames) <= 0.32
    assert stats.bad_framing == 0 and stats.truncated == 0
    assert abs(evo64px.stats.frames_corrupted - stats.bad_checksum) <= 2


def test_unplug_fails_the_reader_and_the_replugged_path_works(tmp_path: Path) -> None:
    link = tmp_path / "evo64px"
    config = Evo64pxEmulatorConfig(noise=EXACT)
    with Evo64pxEmulator(wall(), parked, config=config, link_path=link).start() as emu:
        old = emu.path
        assert link.resolve() == Path(old).resolve()
        with Evo64px(str(link), PATIENT) as evo:
            evo.start(Evo64pxLayout.DISTANCE)
            list(evo.frames(3))
            emu.unplug()
            with pytest.raises(TerarangerError, match="Evo 64px on .*: reading failed"):
                list(evo.frames(100))
            assert not emu.is_plugged and not link.is_symlink()
            new = emu.replug()  # the reader still holds the old node: a new one
        assert new == emu.path != old and link.resolve() == Path(new).resolve()
        assert emu.layout is Evo64pxLayout.DISTANCE_AMBIENT and not emu.is_streaming
        with Evo64px(new, PATIENT) as evo:
            evo.start()
            frames = list(evo.frames(3))
        with Evo64px(str(link), PATIENT) as evo:
            evo.start()
            frames += list(evo.frames(3))
    assert emu.stats.unplugs == 1 and not link.is_symlink()
    assert all(np.all(f.status == PixelStatus.OK) for f in frames)


def test_the_mount_places_the_sensor() -> None:
    ahead = mount_cam2body([0.5, 0.0, 0.0], [0.0, 0.0, 0.0], "FRD")
    config = Evo64pxEmulatorConfig(noise=EXACT)
    with Evo64pxEmulator(wall(), parked, ahead, config).start() as emu:
        with Evo64px(emu.path, PATIENT) as evo:
            evo.start()
            frame = next(evo.frames())
    np.testing.assert_array_equal(np.round(frame.distance_m * 1000), wall_mm(2.5))


# ------------------------------------------------------------------------------ Evo 60 m ----


def test_evo60m_streams_from_power_on_at_its_rate() -> None:
    config = Evo60mEmulatorConfig(noise=EXACT)
    with Evo60mEmulator(wall(), parked, config=config).start() as emu:
        with Evo60m(emu.path, PATIENT) as evo:
            readings = list(evo.readings(5))  # free running: no command needed
            evo.start()
            stamps = [r.timestamp_s for r in evo.readings(200)]
    assert [r.distance_m for r in readings] == [3.0] * 5
    assert all(r.status is PixelStatus.OK for r in readings)
    count = sum(1 for t in stamps if t - stamps[0] < 0.5)
    assert fewest_frames(240) <= count <= most_frames(240)
    assert evo.stats.rejected == 0 and emu.stats.commands == 1


def test_evo60m_text_mode_and_the_special_codes() -> None:
    pose = [PARKED]
    config = Evo60mEmulatorConfig(noise=EXACT)
    with Evo60mEmulator(wall(0.3), lambda: pose[0], config=config).start() as emu:
        with Evo60m(emu.path, PATIENT) as evo:
            assert next(evo.readings()).status is PixelStatus.TOO_CLOSE  # below 0.5 m
            pose[0] = PoseSample(0.0, np.array([0.0, 0.0, 2.0]), yaw_rad=math.pi)
            assert list(evo.readings(10))[-1].status is PixelStatus.OUT_OF_RANGE
        pose[0] = PoseSample(0.0, np.array([-2.0, 0.0, 2.0]))
        with serial.serial_for_url(emu.path, baudrate=115_200, timeout=2.0) as port:
            port.write(Evo60mCommand.TEXT_MODE.encode())
            assert eventually(lambda: not emu.is_binary)
            port.reset_input_buffer()
            port.readline()  # perhaps cut by the flush
            assert [port.readline() for _ in range(3)] == [b"2300\n"] * 3
            port.write(Evo60mCommand.BINARY_MODE.encode())
            assert eventually(lambda: emu.is_binary)
    assert emu.stats.commands == 2 and emu.stats.refused == 0  # never a reply


def test_evo60m_crc_errors() -> None:
    config = Evo60mEmulatorConfig(noise=EXACT)
    with Evo60mEmulator(wall(), parked, config=config).start() as emu:
        emu.corrupt_crc(0.1)
        with Evo60m(emu.path, PATIENT) as evo:
            readings = list(evo.readings(300))
            stats = evo.stats
    assert all(r.distance_m == 3.0 for r in readings)
    assert 0.05 <= stats.bad_checksum / (stats.bad_checksum + stats.frames) <= 0.15


# ------------------------------------------------------------------------ the pure parts ----


def test_wire_distance_codes() -> None:
    measured = np.array([[0.5, 0.0, 0.0, 0.0, np.nan, 0.09, 5.0]])
    truth = np.array([[0.5, 0.05, np.inf, 7.0, 2.0, 0.09, 5.0]])
    codes = wire_distance_mm(measured, truth, min_range_m=0.1, max_range_m=5.0, too_far_code=0x3FFF)
    assert codes.tolist() == [[500, 0, 0x3FFF, 0x3FFF, 1, 0, 5000]]
    with pytest.raises(ValueError, match=r"range_m \(1, 7\) and true_range_m \(7,\) differ"):
        wire_distance_mm(measured, truth[0], min_range_m=0, max_range_m=5, too_far_code=0xFFFF)


def test_split_commands_finds_commands_after_garbage() -> None:
    start, stop = Evo64pxCommand.START_OUTPUT.encode(), Evo64pxCommand.STOP_OUTPUT.encode()
    buf = bytearray(b"\x55\x00\x11\x02\x00" + start + b"\x01\x21" + stop + b"\x00\x52\x02")
    commands, ignored = split_commands(buf)
    assert commands == [start, stop] and buf == bytearray(b"\x00\x52\x02")
    assert ignored == 5 + 2


def test_validation_is_one_line_naming_the_value(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="fast_rate_hz must be a positive rate"):
        Evo64pxEmulatorConfig(fast_rate_hz=0.0)
    with pytest.raises(ValueError, match=r"fast_min_range_m must lie in \[0, 5\) m"):
        Evo64pxEmulatorConfig(fast_min_range_m=6.0)
    with pytest.raises(ValueError, match="rate_hz must be a positive rate .*nan"):
        Evo60mEmulatorConfig(rate_hz=math.nan)
    with pytest.raises(ValueError, match="position_W must be 3 finite numbers"):
        PoseSample(0.0, np.zeros(2))
    with pytest.raises(ValueError, match="time_scale must be finite and > 0, got -1"):
        Evo60mEmulator(wall(), parked, config=Evo60mEmulatorConfig(time_scale=-1.0))
    occupied = tmp_path / "taken"
    occupied.write_text("")
    with pytest.raises(ValueError, match="taken exists and is not a symbolic link"):
        Evo60mEmulator(wall(), parked, link_path=occupied)
    with Evo60mEmulator(wall(), parked) as emu:
        with pytest.raises(ValueError, match=r"CRC error fraction must lie in \[0, 1\], got 2"):
            emu.corrupt_crc(2.0)
        with pytest.raises(RuntimeError, match="Evo 60 m emulator is already running"):
            emu.start().start()


def test_a_failing_pose_is_recorded_and_the_sensor_keeps_its_pace() -> None:
    def broken() -> PoseSample:
        raise RuntimeError("no pose yet")

    config = Evo64pxEmulatorConfig(usb=False)
    with Evo64pxEmulator(wall(), broken, config=config).start() as emu:
        assert eventually(lambda: len(emu.errors) >= 3)
        assert emu.errors[0] == "RuntimeError: no pose yet"
        with Evo64px(emu.path, QUIET) as evo:
            with pytest.raises(TerarangerError, match="no valid frame within 0.3 s"):
                next(evo.frames())
    assert len(emu.errors) < 100 and emu.stats.frames_sent == 0
