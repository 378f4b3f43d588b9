"""TeraRanger Evo 64px / Evo 60 m wire protocol: checksums, commands, acks, frame encoding and
decoding, depth frames.

The synthetic frames come from ``encode_evo64px_frame``; the checksums are checked against
bitwise references.
"""

from __future__ import annotations

import numpy as np
import pytest
from evo_wire import ack_reply, frame_mm, random_mm

from outcrop.perception.crc import crc8, crc32_mpeg2
from outcrop.perception.frame import sensor_model
from outcrop.perception.teraranger_commands import (
    AckStatus,
    Evo60mCommand,
    Evo64pxCommand,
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
    decode_evo60m_frame,
    decode_evo64px_frame,
    encode_evo60m_frame,
    encode_evo64px_frame,
)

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
