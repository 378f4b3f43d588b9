"""TeraRanger Evo 64px / Evo 60 m: checksums, commands, acks, frame parsing, replay, serial I/O.

Real captures from Terabee's API tests (../shared/data/terabee_evo64px) give the facts; the
synthetic frames come from ``encode_evo64px_frame``; serial I/O runs over a real
pseudo-terminal pair with a thread playing the sensor, and over pyserial's ``loop://``.
"""

from __future__ import annotations

import itertools
import os
import select
import threading
import tty
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import serial

from outcrop.perception.crc import crc8, crc32_mpeg2
from outcrop.perception.frame import sensor_model
from outcrop.perception.teraranger import (
    Evo60m,
    Evo64px,
    TerarangerError,
    TerarangerSerialConfig,
    replay_evo60m,
    replay_evo64px,
)
from outcrop.perception.teraranger_commands import (
    AckResult,
    AckStatus,
    Evo60mCommand,
    Evo64pxCommand,
    Evo64pxRangeMode,
    build_command,
    parse_ack,
)
from outcrop.perception.teraranger_frames import (
    Evo60mReading,
    Evo64pxFrame,
    Evo64pxLayout,
    PixelStatus,
)
from outcrop.perception.teraranger_protocol import (
    Evo60mParser,
    Evo64pxParser,
    decode_evo60m_frame,
    decode_evo64px_frame,
    encode_evo60m_frame,
    encode_evo64px_frame,
)

CAPTURES = ("normal_range", "close_range", "out_of_range", "garbage")
CODE_OF_STATUS = {
    PixelStatus.TOO_CLOSE: 0,
    PixelStatus.INVALID: 1,
    PixelStatus.OUT_OF_RANGE: 0x3FFF,
}


def capture(shared_data: Path, name: str) -> bytes:
    return (shared_data / "terabee_evo64px" / f"distance_ambient_{name}.bin").read_bytes()


# ------------------------------------------------------------------------ references ----


def crc8_bitwise(data: bytes) -> int:
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def crc32_mpeg2_bitwise(data: bytes) -> int:
    crc = 0xFFFFFFFF
    for byte in data:
        crc ^= byte << 24
        for _ in range(8):
            crc = (
                ((crc << 1) ^ 0x04C11DB7) & 0xFFFFFFFF
                if crc & 0x80000000
                else (crc << 1) & 0xFFFFFFFF
            )
    return crc


def frame_mm(frame: Evo64pxFrame) -> np.ndarray:
    """The raw wire values [mm] back from a decoded frame."""
    mm = np.round(np.nan_to_num(frame.distance_m) * 1000).astype(np.int64)
    for status, code in CODE_OF_STATUS.items():
        mm[frame.status == status] = code
    return mm


def key(frame: Evo64pxFrame) -> tuple[bytes, bytes | None]:
    return frame_mm(frame).tobytes(), None if frame.ambient is None else frame.ambient.tobytes()


def random_mm(rng: np.random.Generator) -> np.ndarray:
    """(8, 8) wire values with every special code likely to appear."""
    mm = rng.integers(2, 0x3FFF, size=(8, 8))
    specials = rng.random((8, 8))
    mm[specials < 0.1] = 0
    mm[(specials >= 0.1) & (specials < 0.15)] = 1
    mm[specials > 0.9] = 0x3FFF
    return mm


def random_frame(rng: np.random.Generator, layout: Evo64pxLayout | None = None) -> bytes:
    if layout is None:
        layout = Evo64pxLayout.DISTANCE if rng.random() < 0.4 else Evo64pxLayout.DISTANCE_AMBIENT
    ambient = (
        rng.integers(0, 4096, size=(8, 8)) if layout is Evo64pxLayout.DISTANCE_AMBIENT else None
    )
    return encode_evo64px_frame(random_mm(rng), ambient)


def corrupt(rng: np.random.Generator, frame: bytes, position: int) -> bytes:
    """Change one byte's meaning (the checksum bytes' upper nibble carries none)."""
    damaged = bytearray(frame)
    is_checksum_byte = len(frame) - 9 <= position < len(frame) - 1
    damaged[position] ^= int(rng.integers(1, 16) if is_checksum_byte else rng.integers(1, 256))
    return bytes(damaged)


def parse_all(parser: Evo64pxParser | Evo60mParser, stream: bytes, chunks: list[int]) -> list[Any]:
    frames: list[Any] = []
    start = 0
    for end in [*chunks, len(stream)]:
        frames += parser.feed(stream[start:end])
        start = end
    parser.finish()
    return frames


# ------------------------------------------------------------------------- checksums ----


def test_crc_check_values() -> None:
    assert crc8(b"123456789") == 0xF4  # CRC-8/SMBUS
    assert crc32_mpeg2(b"123456789") == 0x0376E6E7
    assert crc8(b"") == 0 and crc32_mpeg2(b"") == 0xFFFFFFFF


def test_crcs_match_bitwise_references() -> None:
    rng = np.random.default_rng(0)
    for length in [0, 1, 2, 3, 4, 5, 31, 132, 260, 1000]:
        data = rng.integers(0, 256, size=length).astype(np.uint8).tobytes()
        assert crc8(data) == crc8_bitwise(data)
        assert crc32_mpeg2(data) == crc32_mpeg2_bitwise(data)
        assert crc32_mpeg2(bytearray(data)) == crc32_mpeg2(memoryview(data))


# -------------------------------------------------------------------------- commands ----

DOCUMENTED = {
    Evo64pxCommand.OUTPUT_DISTANCE: "00 11 02 4C",
    Evo64pxCommand.OUTPUT_DISTANCE_AMBIENT: "00 11 03 4B",
    Evo64pxCommand.CLOSE_RANGE_MODE: "00 21 01 BC",
    Evo64pxCommand.FAST_MODE: "00 21 02 B5",
    Evo64pxCommand.START_OUTPUT: "00 52 02 01 DF",
    Evo64pxCommand.STOP_OUTPUT: "00 52 02 00 D8",
    Evo60mCommand.BINARY_MODE: "00 11 02 4C",
    Evo60mCommand.TEXT_MODE: "00 11 01 45",
}


@pytest.mark.parametrize("command", list(DOCUMENTED), ids=lambda c: c.name)
def test_commands_reproduce_the_documented_bytes(command: Evo64pxCommand | Evo60mCommand) -> None:
    assert command.encode() == bytes.fromhex(DOCUMENTED[command])
    assert crc8(command.encode()[:-1]) == command.encode()[-1]


def test_build_command_from_address_nibble_and_data() -> None:
    assert build_command(0x1, b"\x02") == bytes.fromhex("00 11 02 4C")
    assert build_command(0x5, b"\x02\x01") == bytes.fromhex("00 52 02 01 DF")
    with_address = build_command(0x2, b"\x01", address=0x31)
    assert with_address[:3] == bytes([0x31, 0x21, 0x01]) and with_address[3] == crc8(
        with_address[:3]
    )
    with pytest.raises(ValueError, match=r"command nibble must be in \[0, 15\], got 16"):
        build_command(16)
    with pytest.raises(ValueError, match="at most 15 data bytes, got 16"):
        build_command(1, bytes(16))
    with pytest.raises(ValueError, match=r"address must be in \[0, 255\], got -1"):
        build_command(1, address=-1)


def ack_reply(command: bytes, status: int = 0x00) -> bytes:
    body = bytes([0x14, command[1] >> 4, status])
    return body + bytes([crc8(body)])


@pytest.mark.parametrize("command", list(Evo64pxCommand), ids=lambda c: c.name)
def test_ack_parsing(command: Evo64pxCommand) -> None:
    payload = command.encode()
    ok = parse_ack(ack_reply(payload), payload)
    assert ok.status is AckStatus.ACK and ok.is_ack and ok.reply == ack_reply(payload)
    refused = parse_ack(ack_reply(payload, 0xFF), payload)
    assert refused.status is AckStatus.REFUSED and not refused.is_ack
    bad = bytearray(ack_reply(payload))
    bad[3] ^= 0x01
    result = parse_ack(bytes(bad), payload)
    assert result.status is AckStatus.BAD_CHECKSUM and "CRC-8" in result.reason


def test_ack_for_another_command_or_not_an_ack_is_unexpected() -> None:
    fast = Evo64pxCommand.FAST_MODE.encode()
    other = parse_ack(ack_reply(Evo64pxCommand.START_OUTPUT.encode()), fast)
    assert other.status is AckStatus.UNEXPECTED and "command 0x5, not 0x2" in other.reason
    assert (
        parse_ack(b"\x11\x02\x00" + bytes([crc8(b"\x11\x02\x00")]), fast).status
        is AckStatus.UNEXPECTED
    )
    odd = b"\x14\x02\x07" + bytes([crc8(b"\x14\x02\x07")])
    assert "0x07 is neither" in parse_ack(odd, fast).reason
    with pytest.raises(ValueError, match="an ack is 4 bytes, got 3"):
        parse_ack(b"\x14\x02\x00", fast)
    with pytest.raises(ValueError, match="a command is at least 3 bytes"):
        parse_ack(ack_reply(fast), b"\x00\x21")


# --------------------------------------------------------------------- real captures ----


def test_real_normal_range_capture(shared_data: Path) -> None:
    frame = decode_evo64px_frame(capture(shared_data, "normal_range"), timestamp_s=3.5)
    assert frame.layout is Evo64pxLayout.DISTANCE_AMBIENT and frame.timestamp_s == 3.5
    assert frame.distance_m.shape == (8, 8) and frame.distance_m.dtype == np.float32
    ok = frame.status == PixelStatus.OK
    mm = frame_mm(frame)[ok]
    assert ok.any() and mm.min() == 500 and mm.max() == 725
    assert frame.distance_m.ravel()[62] == pytest.approx(0.600)
    assert frame.ambient is not None and frame.ambient.dtype == np.uint16
    assert frame.ambient.ravel()[0] == 9
    assert np.isnan(frame.distance_m[~ok]).all()


def test_real_close_range_capture_is_all_too_close(shared_data: Path) -> None:
    frame = decode_evo64px_frame(capture(shared_data, "close_range"))
    assert (frame.status == PixelStatus.TOO_CLOSE).all() and np.isnan(frame.distance_m).all()


def test_real_out_of_range_capture_is_all_out_of_range(shared_data: Path) -> None:
    frame = decode_evo64px_frame(capture(shared_data, "out_of_range"))
    assert (frame.status == PixelStatus.OUT_OF_RANGE).all() and np.isnan(frame.distance_m).all()


def test_real_garbage_capture_fails_the_checksum_and_is_counted(shared_data: Path) -> None:
    data = capture(shared_data, "garbage")
    received = int("".join(f"{b & 0xF:X}" for b in data[260:268]), 16)
    assert crc32_mpeg2(data[:260]) != received
    parser = Evo64pxParser()
    assert parser.feed(data) == []
    assert parser.stats.bad_checksum == 1 and parser.stats.frames == 0
    assert parser.stats.garbage_bytes == 269 and parser.pending_bytes == 0
    with pytest.raises(ValueError, match="1 bad checksum"):
        decode_evo64px_frame(data)


def test_encoder_reproduces_the_real_captures_byte_for_byte(shared_data: Path) -> None:
    for name in ("normal_range", "close_range", "out_of_range"):
        data = capture(shared_data, name)
        frame = decode_evo64px_frame(data)
        assert encode_evo64px_frame(frame_mm(frame), frame.ambient) == data


def test_real_captures_in_one_stream_and_replay(shared_data: Path, tmp_path: Path) -> None:
    stream = b"".join(capture(shared_data, name) for name in CAPTURES)
    path = tmp_path / "evo64px.bin"
    path.write_bytes(stream)
    replay = replay_evo64px(path, rate_hz=10.0, start_s=100.0)
    assert len(replay) == 3
    assert [f.timestamp_s for f in replay] == pytest.approx([100.0, 100.1, 100.2])
    expected = [decode_evo64px_frame(capture(shared_data, n)) for n in CAPTURES[:3]]
    assert [key(f) for f in replay] == [key(f) for f in expected]
    assert replay.stats.frames == 3 and replay.stats.bad_checksum == 1
    assert replay.stats.garbage_bytes == 269 and replay.stats.rejected == 1


def test_replay_of_nothing_but_garbage_is_an_error(shared_data: Path, tmp_path: Path) -> None:
    path = tmp_path / "garbage.bin"
    path.write_bytes(capture(shared_data, "garbage"))
    with pytest.raises(TerarangerError, match="no valid frame .* 1 bad checksum"):
        replay_evo64px(path, rate_hz=10.0)


# -------------------------------------------------------------- synthetic round trips ----


@pytest.mark.parametrize("layout", list(Evo64pxLayout), ids=lambda layout: layout.name)
def test_round_trip_of_both_layouts(layout: Evo64pxLayout) -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        mm = random_mm(rng)
        ambient = (
            rng.integers(0, 0x4000, size=(8, 8))
            if layout is Evo64pxLayout.DISTANCE_AMBIENT
            else None
        )
        data = encode_evo64px_frame(mm, ambient)
        assert len(data) == layout.value and data[0] == 0x11 and data[-1] == 0x0A
        frame = decode_evo64px_frame(data)
        assert frame.layout is layout
        np.testing.assert_array_equal(frame_mm(frame), mm)
        ok = mm > 1
        ok &= mm != 0x3FFF
        np.testing.assert_allclose(frame.distance_m[ok], mm[ok] / 1000.0, rtol=1e-6)
        assert ((frame.status == PixelStatus.OK) == ok).all()
        assert (frame.status[mm == 0] == PixelStatus.TOO_CLOSE).all()
        assert (frame.status[mm == 1] == PixelStatus.INVALID).all()
        assert (frame.status[mm == 0x3FFF] == PixelStatus.OUT_OF_RANGE).all()
        if ambient is None:
            assert frame.ambient is None
        else:
            np.testing.assert_array_equal(frame.ambient, ambient)


def test_encoder_and_frame_validation() -> None:
    with pytest.raises(ValueError, match=r"distance_mm must be \(8, 8\) integers, got \(8, 7\)"):
        encode_evo64px_frame(np.zeros((8, 7), dtype=int))
    with pytest.raises(ValueError, match="distance_mm must be .* integers, got .* float64"):
        encode_evo64px_frame(np.zeros((8, 8)))
    with pytest.raises(ValueError, match=r"ambient must lie in \[0, 16383\], got \[16384, 16384\]"):
        encode_evo64px_frame(np.zeros((8, 8), dtype=int), np.full((8, 8), 0x4000))
    ok = np.zeros((8, 8), dtype=np.uint8)
    one = np.ones((8, 8), dtype=np.float32)
    with pytest.raises(ValueError, match=r"distance_m must have shape \(8, 8\), got \(64,\)"):
        Evo64pxFrame(one.ravel(), ok)
    with pytest.raises(ValueError, match="NaN exactly where status is not OK"):
        Evo64pxFrame(np.full((8, 8), np.nan, dtype=np.float32), ok)
    with pytest.raises(ValueError, match="must not be negative"):
        Evo64pxFrame(-one, ok)
    with pytest.raises(ValueError, match="PixelStatus codes"):
        Evo64pxFrame(one, np.full((8, 8), 7, dtype=np.uint8))
    with pytest.raises(ValueError, match="timestamp_s must be finite"):
        Evo64pxFrame(one, ok, timestamp_s=float("nan"))
    frame = Evo64pxFrame(one, ok)
    with pytest.raises(ValueError):
        frame.distance_m[0, 0] = 2.0  # read-only
    with pytest.raises(ValueError, match=r"cam2world must have shape \(4, 4\), got \(3, 3\)"):
        frame.to_depth_frame(np.eye(3))


def test_depth_frame_of_a_wall_facing_the_sensor() -> None:
    """A plane at z = 2 m: the Evo reports 2 m × |ray| per pixel; depth must come back 2 m."""
    intr = sensor_model("teraranger-evo-64px").intrinsics
    ray_norm = np.linalg.norm(intr.rays_C(), axis=-1)
    mm = np.round(2000.0 * ray_norm).astype(int)
    mm[0, 0] = 0x3FFF
    cam2world = np.eye(4)
    cam2world[:3, 3] = [1.0, 2.0, 3.0]
    depth = decode_evo64px_frame(encode_evo64px_frame(mm), timestamp_s=7.0).to_depth_frame(
        cam2world
    )
    assert depth.depth_m.shape == (8, 8) and depth.sensor == "teraranger-evo-64px"
    assert depth.timestamp_s == 7.0 and np.isnan(depth.depth_m[0, 0])
    valid = depth.valid_mask()
    assert valid.sum() == 63
    np.testing.assert_allclose(depth.depth_m[valid], 2.0, atol=0.5e-3)
    assert (mm[valid] > 2000).all()  # the corners see the wall further along their rays
    np.testing.assert_allclose(depth.points_W()[:, 2], 3.0 + 2.0, atol=0.5e-3)


# ---------------------------------------------------------------------------- fuzzing ----


def fuzz_stream(rng: np.random.Generator, n_frames: int) -> tuple[bytes, list[bytes], int]:
    """Valid, corrupted and truncated frames with random garbage between them.

    Returns the stream, the valid frames in order, and how many damaged frames kept their
    header (each must be rejected and counted)."""
    pieces: list[bytes] = []
    valid: list[bytes] = []
    damaged_with_header = 0
    for _ in range(n_frames):
        pieces.append(
            rng.integers(0, 256, size=int(rng.integers(0, 60))).astype(np.uint8).tobytes()
        )
        frame = random_frame(rng)
        kind = rng.random()
        if kind < 0.6:
            pieces.append(frame)
            valid.append(frame)
            continue
        if kind < 0.8:
            position = int(rng.integers(0, len(frame)))
            damaged = corrupt(rng, frame, position)
        else:
            damaged = frame[: int(rng.integers(1, len(frame)))]
        pieces.append(damaged)
        damaged_with_header += damaged[0] == 0x11
    return b"".join(pieces), valid, damaged_with_header


def check_recovery(
    parser: Evo64pxParser, frames: list, stream: bytes, valid: list[bytes], damaged: int
) -> None:
    assert [key(f) for f in frames] == [key(decode_evo64px_frame(v)) for v in valid]
    stats = parser.stats
    assert stats.frames == len(valid) and stats.rejected >= damaged
    assert len(stream) == sum(len(v) for v in valid) + stats.garbage_bytes + parser.pending_bytes


def test_fuzz_garbage_corruption_truncation_random_chunks() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        stream, valid, damaged = fuzz_stream(rng, n_frames=15)
        chunks = sorted(rng.integers(0, len(stream), size=int(rng.integers(0, 40))).tolist())
        parser = Evo64pxParser()
        frames = parse_all(parser, stream, chunks)
        check_recovery(parser, frames, stream, valid, damaged)
        assert parser.pending_bytes == 0


def test_every_single_byte_corruption_is_rejected() -> None:
    rng = np.random.default_rng(0)
    before, after = random_frame(rng), random_frame(rng)
    for layout in Evo64pxLayout:
        frame = random_frame(rng, layout)
        for position in range(len(frame)):
            parser = Evo64pxParser()
            frames = parser.feed(before + corrupt(rng, frame, position) + after)
            assert [key(f) for f in frames] == [
                key(decode_evo64px_frame(v)) for v in (before, after)
            ]
            assert parser.stats.rejected >= (position != 0)


def test_split_at_every_position_gives_the_same_result() -> None:
    rng = np.random.default_rng(0)
    stream, valid, damaged = fuzz_stream(rng, n_frames=5)
    reference = Evo64pxParser()
    expected = [key(f) for f in parse_all(reference, stream, [])]
    for split in range(len(stream) + 1):
        parser = Evo64pxParser()
        frames = parse_all(parser, stream, [split])
        assert [key(f) for f in frames] == expected
        assert parser.stats == reference.stats
    check_recovery(reference, [decode_evo64px_frame(v) for v in valid], stream, valid, damaged)


def test_byte_by_byte_feeding_stamps_each_frame_with_its_last_byte() -> None:
    rng = np.random.default_rng(0)
    stream, valid, damaged = fuzz_stream(rng, n_frames=6)
    parser = Evo64pxParser()
    frames = []
    for i in range(len(stream)):
        frames += parser.feed(stream[i : i + 1], timestamp_s=float(i))
    check_recovery(parser, frames, stream, valid, damaged)
    for frame, data in zip(frames, valid, strict=True):
        end = int(frame.timestamp_s) + 1
        assert stream[end - len(data) : end] == data


def test_partial_frame_is_kept_then_counted_as_truncated_at_the_end() -> None:
    frame = random_frame(np.random.default_rng(0), Evo64pxLayout.DISTANCE_AMBIENT)
    parser = Evo64pxParser()
    assert parser.feed(frame[:200]) == [] and parser.pending_bytes == 200
    assert len(parser.feed(frame[200:] + frame[:50])) == 1 and parser.pending_bytes == 50
    parser.finish()
    assert parser.stats.truncated == 1 and parser.stats.garbage_bytes == 50
    with pytest.raises(ValueError, match="timestamp_s must be finite"):
        parser.feed(b"", timestamp_s=float("inf"))


def test_parser_never_raises_on_random_bytes() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        noise = rng.integers(0, 256, size=int(rng.integers(0, 2000))).astype(np.uint8)
        noise[rng.random(noise.size) < 0.05] = 0x11  # plenty of false headers
        parser = Evo64pxParser()
        assert parse_all(parser, noise.tobytes(), [int(noise.size) // 3]) == []
        assert parser.stats.garbage_bytes == noise.size


# ----------------------------------------------------------------------- Evo 60 m ----


def test_evo60m_frames() -> None:
    assert encode_evo60m_frame(1234) == b"T\x04\xd2" + bytes([crc8(b"T\x04\xd2")])
    reading = decode_evo60m_frame(encode_evo60m_frame(1234), timestamp_s=2.0)
    assert reading.distance_m == pytest.approx(1.234) and reading.status is PixelStatus.OK
    assert reading.timestamp_s == 2.0
    for code, status in [
        (0, PixelStatus.TOO_CLOSE),
        (1, PixelStatus.INVALID),
        (0xFFFF, PixelStatus.OUT_OF_RANGE),
    ]:
        special = decode_evo60m_frame(encode_evo60m_frame(code))
        assert special.status is status and np.isnan(special.distance_m)
    assert decode_evo60m_frame(encode_evo60m_frame(60000)).distance_m == pytest.approx(60.0)
    with pytest.raises(ValueError, match=r"integer in \[0, 65535\], got 65536"):
        encode_evo60m_frame(0x10000)
    with pytest.raises(ValueError, match="1 bad checksum"):
        decode_evo60m_frame(b"T\x04\xd2\x00")
    with pytest.raises(
        ValueError, match="NaN exactly when status is not OK, got 1.0 with TOO_CLOSE"
    ):
        Evo60mReading(1.0, PixelStatus.TOO_CLOSE)
    with pytest.raises(ValueError, match="need distance_m >= 0"):
        Evo60mReading(-1.0, PixelStatus.OK)


def test_evo60m_every_single_byte_corruption_is_rejected() -> None:
    frame = encode_evo60m_frame(4321)
    for position in range(4):
        for flip in range(1, 256):
            damaged = bytearray(frame)
            damaged[position] ^= flip
            with pytest.raises(ValueError, match="not exactly one"):
                decode_evo60m_frame(bytes(damaged))


def test_evo60m_depth_frame_is_one_pixel() -> None:
    depth = decode_evo60m_frame(encode_evo60m_frame(25000), 1.0).to_depth_frame(np.eye(4))
    assert depth.depth_m.shape == (1, 1) and depth.sensor == "teraranger-evo-60m"
    assert depth.depth_m[0, 0] == pytest.approx(25.0)
    far = decode_evo60m_frame(encode_evo60m_frame(0xFFFF)).to_depth_frame(np.eye(4))
    assert not far.valid_mask().any()


def evo60m_stream(rng: np.random.Generator, n: int, garbage: str) -> tuple[bytes, list[int]]:
    """Frames with random garbage between them; with ``garbage="any"`` also truncated
    frames, whose leftover distance bytes may hold a 'T' as well."""
    pieces, valid = [], []
    for _ in range(n):
        noise = rng.integers(0, 256, size=int(rng.integers(0, 12))).astype(np.uint8)
        if garbage == "no-header":
            noise[noise == 0x54] = 0x55
        pieces.append(noise.tobytes())
        mm = int(rng.integers(0, 0x10000))
        if garbage == "no-header" or rng.random() < 0.8:
            pieces.append(encode_evo60m_frame(mm))
            valid.append(mm)
        else:
            pieces.append(encode_evo60m_frame(mm)[: int(rng.integers(1, 4))])
    return b"".join(pieces), valid


def test_evo60m_fuzz_recovers_every_frame_after_header_free_garbage() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        stream, valid = evo60m_stream(rng, 40, "no-header")
        chunks = sorted(rng.integers(0, len(stream), size=10).tolist())
        parser = Evo60mParser()
        readings = parse_all(parser, stream, chunks)
        assert [decode_evo60m_frame(encode_evo60m_frame(mm)) for mm in valid] == readings
        assert len(stream) == 4 * len(valid) + parser.stats.garbage_bytes


def test_evo60m_fuzz_with_any_garbage_is_bounded_by_its_8_bit_crc() -> None:
    """'T' can occur in garbage and in distances: resync is right except for 1/256 chances."""
    rng = np.random.default_rng(0)
    stream, valid = evo60m_stream(rng, 2000, "any")
    parser = Evo60mParser()
    readings = parse_all(parser, stream, [len(stream) // 2])
    expected = [decode_evo60m_frame(encode_evo60m_frame(mm)) for mm in valid]
    recovered = sum(1 for r in readings if r in expected)
    assert recovered >= 0.95 * len(valid) and len(readings) <= 1.05 * len(valid)
    assert len(stream) == 4 * len(readings) + parser.stats.garbage_bytes


def test_evo60m_replay(tmp_path: Path) -> None:
    path = tmp_path / "evo60m.bin"
    path.write_bytes(b"xx" + b"".join(encode_evo60m_frame(mm) for mm in (1000, 2000, 0xFFFF)))
    replay = replay_evo60m(path, rate_hz=4.0, start_s=1.0)
    assert [r.timestamp_s for r in replay] == [1.0, 1.25, 1.5]
    assert [r.status for r in replay] == [PixelStatus.OK, PixelStatus.OK, PixelStatus.OUT_OF_RANGE]
    assert replay.stats.garbage_bytes == 2


def test_replay_errors(tmp_path: Path) -> None:
    with pytest.raises(TerarangerError, match="cannot read TeraRanger recording .*missing.bin"):
        replay_evo64px(tmp_path / "missing.bin", rate_hz=10.0)
    with pytest.raises(TerarangerError, match="cannot read TeraRanger recording") as info:
        replay_evo60m(tmp_path, rate_hz=10.0)
    assert "\n" not in str(info.value)
    empty = tmp_path / "empty.bin"
    empty.write_bytes(b"")
    with pytest.raises(TerarangerError, match="no valid frame .* 0 bytes"):
        replay_evo64px(empty, rate_hz=10.0)
    with pytest.raises(ValueError, match="rate_hz must be a positive frame rate, got 0"):
        replay_evo64px(empty, rate_hz=0)
    with pytest.raises(ValueError, match="start_s must be finite"):
        replay_evo64px(empty, rate_hz=1.0, start_s=float("nan"))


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
