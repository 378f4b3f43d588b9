"""Property-based tests of the TeraRanger Evo 64px / Evo 60 m parsers (hypothesis).

Byte streams of random bytes, and of valid frames mixed with garbage, corrupted frames
(one byte changed where it carries meaning, so the CRC must catch it), truncated frames and
any chunking.  The parsers only return valid frames and count what they drop (every byte
accounted for), never raise; the valid frames inside the garbage are all found, in order,
and nothing else is (Evo 64px; Evo 60 m where its 8-bit CRC and 'T' header allow it, see
``Evo60mParser``).  The one-frame decoders raise only ValueError, the recording replays only
TerarangerError, a device on a scripted port only TerarangerError.  Runs are reproducible
(``derandomize=True``) and leave no example database behind.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from evo_wire import ack_reply, key
from hypothesis import given, settings
from hypothesis import strategies as st
from property_settings import PROPERTY_SETTINGS

from outcrop.perception.teraranger import (
    Evo60m,
    Evo64px,
    TerarangerError,
    TerarangerSerialConfig,
    replay_evo60m,
    replay_evo64px,
)
from outcrop.perception.teraranger_commands import AckResult, AckStatus, Evo64pxCommand
from outcrop.perception.teraranger_frames import Evo60mReading, Evo64pxFrame, PixelStatus
from outcrop.perception.teraranger_protocol import (
    Evo60mParser,
    Evo64pxParser,
    StreamParser,
    decode_evo60m_frame,
    decode_evo64px_frame,
    encode_evo60m_frame,
    encode_evo64px_frame,
)

SETTINGS = PROPERTY_SETTINGS
N_BYTES = 400
N_STREAMS = 300
N_DECODE = 300
N_DEVICE = 60

# Bytes with a meaning on the wire: headers (0x11 frame, 0x13 ambient, 0x54 'T', 0x14 ack),
# the trailing 0x0A, padding 0x80.
SPECIAL = [0x11, 0x13, 0x0A, 0x80, 0x54, 0x14, 0x00, 0xFF, 0x8F]


# --------------------------------------------------------------------------- strategies ----


def weighted(*choices: tuple[int, st.SearchStrategy[Any]]) -> st.SearchStrategy[Any]:
    """One of the strategies, each ``n`` times as likely as a strategy of weight 1."""
    return st.one_of([strategy for n, strategy in choices for _ in range(n)])


@st.composite
def garbage(draw: st.DrawFn, max_size: int = 80, avoid: int | None = None) -> bytes:
    """Random bytes with some of the protocol's special bytes put in; without ``avoid``."""
    data = bytearray(draw(st.binary(max_size=max_size)))
    if data:
        for _ in range(draw(st.integers(0, min(len(data), 8)))):
            data[draw(st.integers(0, len(data) - 1))] = draw(st.sampled_from(SPECIAL))
    if avoid is not None:
        data = data.replace(bytes([avoid]), bytes([avoid ^ 0x01]))
    return bytes(data)


@st.composite
def evo64px_frame(draw: st.DrawFn) -> bytes:
    """A valid frame of either layout, with some special distance codes (0, 1, 0x3FFF)."""
    raw = draw(st.binary(min_size=128, max_size=128))
    mm = (np.frombuffer(raw, np.uint16) & 0x3FFF).astype(np.int64)
    for _ in range(draw(st.integers(0, 6))):
        mm[draw(st.integers(0, 63))] = draw(st.sampled_from([0, 1, 2, 0x3FFE, 0x3FFF]))
    ambient = None
    if draw(st.booleans()):
        raw = draw(st.binary(min_size=128, max_size=128))
        ambient = (np.frombuffer(raw, np.uint16) & 0x3FFF).reshape(8, 8).astype(np.int64)
    return encode_evo64px_frame(mm.reshape(8, 8), ambient)


@st.composite
def corrupted(draw: st.DrawFn, frame: bytes) -> bytes:
    """``frame`` with one byte changed where it carries meaning (the checksum bytes' upper
    nibble carries none), so that the CRC or the framing must reject it."""
    damaged = bytearray(frame)
    position = draw(st.integers(0, len(frame) - 1))
    is_checksum_byte = len(frame) - 9 <= position < len(frame) - 1
    damaged[position] ^= draw(st.integers(1, 15) if is_checksum_byte else st.integers(1, 255))
    return bytes(damaged)


@st.composite
def evo64px_stream(draw: st.DrawFn) -> tuple[bytes, list[bytes], int]:
    """Valid, corrupted and truncated frames with garbage between them.

    Returns the stream, the valid frames in order and the damaged frames that kept their
    header (each must be rejected and counted)."""
    pieces, valid, damaged = [], [], 0
    for _ in range(draw(st.integers(0, 6))):
        pieces.append(draw(garbage(max_size=40)))
        frame = draw(evo64px_frame())
        kind = draw(st.sampled_from(["valid", "valid", "corrupt", "cut"]))
        if kind == "valid":
            pieces.append(frame)
            valid.append(frame)
            continue
        if kind == "corrupt":
            bad = draw(corrupted(frame))
        else:
            bad = frame[: draw(st.integers(1, len(frame) - 1))]
        pieces.append(bad)
        damaged += bad[0] == 0x11
    pieces.append(draw(garbage(max_size=40)))
    return b"".join(pieces), valid, damaged


def cuts(stream: bytes) -> st.SearchStrategy[list[int]]:
    """Sorted positions at which the stream is split into chunks."""
    return st.lists(st.integers(0, len(stream)), max_size=12).map(sorted)


def feed_in_chunks(
    parser: StreamParser[Any], stream: bytes, chunk_ends: list[int], finish: bool = True
) -> list[Any]:
    frames: list[Any] = []
    start = 0
    for end in [*chunk_ends, len(stream)]:
        frames += parser.feed(stream[start:end], timestamp_s=float(end))
        start = end
    if finish:
        parser.finish()
    return frames


def check_evo64px(frame: Any) -> None:
    assert isinstance(frame, Evo64pxFrame)
    assert frame.distance_m.shape == (8, 8) and frame.status.shape == (8, 8)
    ok = frame.status == PixelStatus.OK
    assert np.all(np.isfinite(frame.distance_m[ok])) and np.all(np.isnan(frame.distance_m[~ok]))
    assert np.all(frame.distance_m[ok] >= 0.002) and np.all(frame.distance_m[ok] <= 16.382)


def check_accounting(parser: StreamParser[Any], stream: bytes, accepted_bytes: int) -> None:
    s = parser.stats
    assert len(stream) == accepted_bytes + s.garbage_bytes + parser.pending_bytes
    assert min(s.frames, s.bad_checksum, s.bad_framing, s.truncated, s.garbage_bytes) >= 0
    assert "\n" not in s.summary()


# ------------------------------------------------------------------------ Evo 64px ----


@settings(SETTINGS, max_examples=N_BYTES)
@given(data=st.data(), stream=garbage(max_size=600))
def test_evo64px_parser_on_random_bytes(data: st.DataObject, stream: bytes) -> None:
    parser = Evo64pxParser()
    frames = feed_in_chunks(parser, stream, data.draw(cuts(stream)))
    for frame in frames:
        check_evo64px(frame)
    assert parser.stats.frames == len(frames) and parser.pending_bytes == 0
    check_accounting(parser, stream, sum(f.layout.value for f in frames))


@settings(SETTINGS, max_examples=N_STREAMS)
@given(data=st.data(), made=evo64px_stream())
def test_evo64px_finds_every_valid_frame_in_damaged_streams(
    data: st.DataObject, made: tuple[bytes, list[bytes], int]
) -> None:
    stream, valid, damaged = made
    parser = Evo64pxParser()
    frames = feed_in_chunks(parser, stream, data.draw(cuts(stream)))
    assert [key(f) for f in frames] == [key(decode_evo64px_frame(v)) for v in valid]
    for frame in frames:
        check_evo64px(frame)
    assert parser.stats.frames == len(valid) and parser.stats.rejected >= damaged
    check_accounting(parser, stream, sum(len(v) for v in valid))
    assert parser.pending_bytes == 0


@settings(SETTINGS, max_examples=N_STREAMS)
@given(data=st.data(), made=evo64px_stream())
def test_evo64px_chunking_changes_nothing(
    data: st.DataObject, made: tuple[bytes, list[bytes], int]
) -> None:
    stream = made[0]
    whole, chunked = Evo64pxParser(), Evo64pxParser()
    expected = [key(f) for f in feed_in_chunks(whole, stream, [])]
    assert [key(f) for f in feed_in_chunks(chunked, stream, data.draw(cuts(stream)))] == expected
    assert chunked.stats == whole.stats


@settings(SETTINGS, max_examples=N_DECODE)
@given(frame=evo64px_frame(), data=st.data())
def test_evo64px_decode_one_frame_or_value_error(frame: bytes, data: st.DataObject) -> None:
    decoded = decode_evo64px_frame(frame, timestamp_s=1.5)
    assert decoded.timestamp_s == 1.5 and len(frame) == decoded.layout.value
    mm = np.round(np.nan_to_num(decoded.distance_m) * 1000).astype(np.int64)
    raw = np.frombuffer(frame, np.uint8, count=128, offset=1).astype(np.int64)
    wire = (((raw[0::2] << 7) | (raw[1::2] & 0x7F)) & 0x3FFF).reshape(8, 8)
    ok = decoded.status == PixelStatus.OK
    np.testing.assert_array_equal(mm[ok], wire[ok])
    other = data.draw(
        weighted((1, corrupted(frame)), (1, st.just(frame[:-1])), (1, garbage(max_size=300)))
    )
    try:
        check_evo64px(decode_evo64px_frame(other))
    except ValueError as exc:
        assert "\n" not in str(exc)


# ------------------------------------------------------------------------- Evo 60 m ----


def check_evo60m(reading: Any) -> None:
    assert isinstance(reading, Evo60mReading)
    assert (reading.status is PixelStatus.OK) == (reading.distance_m == reading.distance_m)


def reading_key(reading: Evo60mReading) -> tuple[PixelStatus, float | None]:
    """What a reading says (NaN != NaN, so readings without a distance compare by status)."""
    return reading.status, reading.distance_m if reading.status is PixelStatus.OK else None


def expected_readings(distances: list[int]) -> list[tuple[PixelStatus, float | None]]:
    return [reading_key(decode_evo60m_frame(encode_evo60m_frame(mm))) for mm in distances]


@settings(SETTINGS, max_examples=N_BYTES)
@given(data=st.data(), stream=garbage(max_size=400))
def test_evo60m_parser_on_random_bytes(data: st.DataObject, stream: bytes) -> None:
    parser = Evo60mParser()
    readings = feed_in_chunks(parser, stream, data.draw(cuts(stream)))
    for reading in readings:
        check_evo60m(reading)
    assert parser.stats.frames == len(readings) and parser.pending_bytes == 0
    check_accounting(parser, stream, 4 * len(readings))


@st.composite
def evo60m_stream(draw: st.DrawFn) -> tuple[bytes, list[int]]:
    """Valid frames, frames with a wrong CRC, and garbage between them, none holding a 'T'
    but at a frame's start: the stream the parser must resynchronise on exactly."""
    pieces, valid = [], []
    for _ in range(draw(st.integers(0, 12))):
        pieces.append(draw(garbage(max_size=8, avoid=0x54)))
        mm = draw(st.integers(0, 0xFFFF).filter(lambda v: 0x54 not in v.to_bytes(2, "big")))
        frame = encode_evo60m_frame(mm)
        if 0x54 in frame[1:]:
            continue  # a CRC byte 'T' would start a misaligned candidate
        if draw(st.booleans()):
            pieces.append(frame)
            valid.append(mm)
        else:
            wrong = draw(st.sampled_from([c for c in range(256) if c not in (frame[3], 0x54)]))
            pieces.append(frame[:3] + bytes([wrong]))
    return b"".join(pieces), valid


@settings(SETTINGS, max_examples=N_STREAMS)
@given(data=st.data(), made=evo60m_stream())
def test_evo60m_resynchronises_exactly_after_header_free_damage(
    data: st.DataObject, made: tuple[bytes, list[int]]
) -> None:
    stream, valid = made
    parser = Evo60mParser()
    readings = feed_in_chunks(parser, stream, data.draw(cuts(stream)))
    assert [reading_key(r) for r in readings] == expected_readings(valid)
    check_accounting(parser, stream, 4 * len(valid))


@settings(SETTINGS, max_examples=N_DECODE)
@given(distances=st.lists(st.integers(0, 0xFFFF), max_size=30), data=st.data())
def test_evo60m_aligned_stream_is_never_misread(distances: list[int], data: st.DataObject) -> None:
    stream = b"".join(encode_evo60m_frame(mm) for mm in distances)
    readings = feed_in_chunks(Evo60mParser(), stream, data.draw(cuts(stream)))
    assert [reading_key(r) for r in readings] == expected_readings(distances)
    for reading, mm in zip(readings, distances, strict=True):
        special = {
            0: PixelStatus.TOO_CLOSE,
            1: PixelStatus.INVALID,
            0xFFFF: PixelStatus.OUT_OF_RANGE,
        }
        assert reading.status is special.get(mm, PixelStatus.OK)
        assert reading.status is not PixelStatus.OK or reading.distance_m == mm / 1000
    other = data.draw(garbage(max_size=6))
    try:
        check_evo60m(decode_evo60m_frame(other))
    except ValueError as exc:
        assert "\n" not in str(exc)


# -------------------------------------------------------------- replay and devices ----


@settings(SETTINGS, max_examples=N_DECODE)
@given(
    made=evo64px_stream(),
    rate_hz=st.floats(0.1, 1000.0),
    start_s=st.floats(-1e6, 1e6),
    sensor=st.sampled_from(["64px", "60m"]),
)
def test_replay_gives_stamped_frames_or_a_teraranger_error(
    made: tuple[bytes, list[bytes], int], rate_hz: float, start_s: float, sensor: str
) -> None:
    stream, valid, _ = made
    replay: Callable[..., Any] = replay_evo64px if sensor == "64px" else replay_evo60m
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "capture.bin"
        path.write_bytes(stream)
        try:
            result = replay(path, rate_hz=rate_hz, start_s=start_s)
        except TerarangerError as exc:
            assert "no valid frame in TeraRanger recording" in str(exc) and "\n" not in str(exc)
            assert sensor == "60m" or not valid
            return
    if sensor == "64px":
        assert [key(f) for f in result] == [key(decode_evo64px_frame(v)) for v in valid]
    for k, frame in enumerate(result):
        assert frame.timestamp_s == start_s + k / rate_hz
    assert result.stats.frames == len(result)


class ScriptedPort:
    """A pyserial stand-in whose reads return ``chunks`` one by one, then nothing."""

    name = "scripted"

    def __init__(self, chunks: list[bytes]) -> None:
        self._chunks = [c for c in chunks if c]
        self.written = bytearray()
        self.is_open = True

    @property
    def in_waiting(self) -> int:
        return len(self._chunks[0]) if self._chunks else 0

    def read(self, n: int) -> bytes:
        if not self._chunks:
            return b""
        chunk = self._chunks.pop(0)
        if len(chunk) > n:
            self._chunks.insert(0, chunk[n:])
        return chunk[:n]

    def write(self, data: bytes) -> int:
        self.written += data
        return len(data)

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self.is_open = False


QUICK = TerarangerSerialConfig(ack_timeout_s=0.01, frame_timeout_s=0.01, poll_s=0.001)


def split(stream: bytes, ends: list[int]) -> list[bytes]:
    bounds = [0, *ends, len(stream)]
    return [stream[a:b] for a, b in zip(bounds, bounds[1:], strict=False)]


@settings(SETTINGS, max_examples=N_DEVICE)
@given(data=st.data(), before=st.lists(evo64px_frame(), max_size=2), noise=garbage(max_size=30))
def test_evo64px_device_finds_ack_and_frames_among_noise(
    data: st.DataObject, before: list[bytes], noise: bytes
) -> None:
    """Frames (which never hold 0x14) and 0x14-free noise around the ack: the command is
    acknowledged and every frame that came meanwhile is delivered afterwards."""
    noise = noise.replace(b"\x14", b"")
    after = data.draw(st.lists(evo64px_frame(), max_size=2))
    command = Evo64pxCommand.START_OUTPUT
    stream = noise + b"".join(before) + ack_reply(command.encode()) + b"".join(after) + noise
    port = ScriptedPort(split(stream, data.draw(cuts(stream))))
    evo = Evo64px(port, QUICK)
    assert evo.send_command(command).status is AckStatus.ACK
    assert port.written == command.encode()
    valid = before + after
    frames = list(evo.frames(len(valid)))
    assert [key(f) for f in frames] == [key(decode_evo64px_frame(v)) for v in valid]


@settings(SETTINGS, max_examples=N_DEVICE)
@given(data=st.data(), stream=garbage(max_size=300), check=st.booleans())
def test_devices_on_random_bytes_raise_only_teraranger_errors(
    data: st.DataObject, stream: bytes, check: bool
) -> None:
    chunks = split(stream, data.draw(cuts(stream)))
    evo = Evo64px(ScriptedPort(chunks), QUICK)
    try:
        result = evo.send_command(Evo64pxCommand.FAST_MODE, check=check)
        assert isinstance(result, AckResult) and (result.is_ack or not check)
        for frame in evo.frames(3):
            check_evo64px(frame)
    except TerarangerError as exc:
        assert str(exc) and "\n" not in str(exc)
    beam = Evo60m(ScriptedPort(chunks), QUICK)
    beam.start()
    try:
        for reading in beam.readings(3):
            check_evo60m(reading)
    except TerarangerError as exc:
        assert "no valid frame within" in str(exc) and "\n" not in str(exc)
