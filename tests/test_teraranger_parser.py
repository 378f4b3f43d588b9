"""TeraRanger Evo 64px / Evo 60 m stream parsers on damaged streams (fuzzing): garbage,
corrupted and truncated frames, any chunking; every valid frame is recovered and every
byte accounted for.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from evo_wire import key, random_frame

from outcrop.perception.teraranger_frames import Evo64pxLayout
from outcrop.perception.teraranger_protocol import (
    Evo60mParser,
    Evo64pxParser,
    decode_evo60m_frame,
    decode_evo64px_frame,
    encode_evo60m_frame,
)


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
