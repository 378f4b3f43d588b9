"""The TeraRanger Evo wire protocol of the frames: encoders, decoders, incremental parsers.

Evo 64px (8 × 8 pixels) and single-beam Evo 60 m, after the Terabee datasheets and
Terabee/terabee_api (``shared/data/README.md`` has the 64px spec):

- Evo 64px frame, 269 bytes: ``0x11``, 64 distances × 2 bytes, ``0x13``, 64 ambient × 2
  bytes, 2 padding bytes, 8 checksum bytes, ``0x0A``; distance-only, 141 bytes: ``0x11``,
  64 × 2 bytes, 3 padding bytes, 8 checksum bytes, ``0x0A``.  Values are 14 bits sent as
  two bytes of 7 bits with the top bit set: ``((hi << 7) | (lo & 0x7F)) & 0x3FFF`` [mm],
  row-major 8 × 8; 0 = too close, 1 = invalid, 0x3FFF = out of range.  The checksum is
  CRC-32/MPEG-2 of every byte before it, one nibble per byte (low 4 bits), MSN first.
- Evo 60 m binary frame, 4 bytes: ``'T'`` (0x54), distance [mm] high byte, low byte,
  CRC-8 of the first three; 0x0000 = too close, 0x0001 = unable to measure, 0xFFFF = too
  far (Evo 60 m user manual, section 4.4.3; terabee_api ``TerarangerBasicCommon``).

Plain Python and numpy; the frames decode to the values of
:mod:`outcrop.perception.teraranger_frames`. The commands and acks are in
:mod:`outcrop.perception.teraranger_commands`, the serial devices and replay in
:mod:`outcrop.perception.teraranger`.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.perception.crc import crc8, crc32_mpeg2
from outcrop.perception.teraranger_frames import (
    Evo60mReading,
    Evo64pxFrame,
    Evo64pxLayout,
    PixelStatus,
)

F = TypeVar("F")

# ----------------------------------------------------------------------------- frames ----


def _status_and_metres(
    raw_mm: NDArray[np.int64], too_close: int, invalid: int, too_far: int
) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
    status = np.full(raw_mm.shape, PixelStatus.OK, dtype=np.uint8)
    status[raw_mm == too_close] = PixelStatus.TOO_CLOSE
    status[raw_mm == invalid] = PixelStatus.INVALID
    status[raw_mm == too_far] = PixelStatus.OUT_OF_RANGE
    metres = np.where(status == PixelStatus.OK, raw_mm / 1000.0, np.nan).astype(np.float32)
    return status, metres


def _values_14bit(data: bytes, offset: int) -> NDArray[np.int64]:
    pairs = np.frombuffer(data, dtype=np.uint8, count=128, offset=offset).astype(np.int64)
    hi, lo = pairs[0::2], pairs[1::2]
    return (((hi << 7) | (lo & 0x7F)) & 0x3FFF).reshape(8, 8)


def _decode_evo64px(data: bytes, timestamp_s: float) -> Evo64pxFrame:
    status, metres = _status_and_metres(_values_14bit(data, 1), 0, 1, 0x3FFF)
    ambient = _values_14bit(data, 130).astype(np.uint16) if len(data) == 269 else None
    return Evo64pxFrame(metres, status, ambient, timestamp_s)


def encode_evo64px_frame(distance_mm: ArrayLike, ambient: ArrayLike | None = None) -> bytes:
    """Encode an Evo 64px frame as the sensor sends it (for simulators and tests).

    Parameters
    ----------
    distance_mm : (8, 8) integers in [0, 0x3FFF], row-major, distance along the ray [mm];
        0 = too close, 1 = invalid, 0x3FFF = out of range.
    ambient : (8, 8) integers in [0, 0x3FFF] or None (distance-only frame)

    Returns
    -------
    269 bytes (with ambient) or 141 bytes; padding 0x80, checksum bytes ``0x80 | nibble``
    as in real captures.
    """

    def wire(name: str, values: ArrayLike) -> bytes:
        v = np.asarray(values)
        if v.shape != (8, 8) or not np.issubdtype(v.dtype, np.integer):
            raise ValueError(f"{name} must be (8, 8) integers, got {v.shape} {v.dtype}")
        if v.min() < 0 or v.max() > 0x3FFF:
            raise ValueError(f"{name} must lie in [0, 16383], got [{v.min()}, {v.max()}]")
        flat = v.astype(np.int64).ravel()
        return (
            np.stack([0x80 | (flat >> 7), 0x80 | (flat & 0x7F)], axis=1).astype(np.uint8).tobytes()
        )

    body = b"\x11" + wire("distance_mm", distance_mm)
    body += b"\x80" * 3 if ambient is None else b"\x13" + wire("ambient", ambient) + b"\x80" * 2
    crc = crc32_mpeg2(body)
    return body + bytes(0x80 | (crc >> shift) & 0xF for shift in range(28, -4, -4)) + b"\n"


def _decode_evo60m(data: bytes, timestamp_s: float) -> Evo60mReading:
    raw_mm = (data[1] << 8) | data[2]
    special = {0x0000: PixelStatus.TOO_CLOSE, 0x0001: PixelStatus.INVALID}
    status = PixelStatus.OUT_OF_RANGE if raw_mm == 0xFFFF else special.get(raw_mm, PixelStatus.OK)
    metres = raw_mm / 1000.0 if status is PixelStatus.OK else math.nan
    return Evo60mReading(metres, status, timestamp_s)


def encode_evo60m_frame(distance_mm: int) -> bytes:
    """The 4-byte binary frame ``'T', hi, lo, CRC-8`` for a distance in [0, 0xFFFF] mm."""
    if not isinstance(distance_mm, int | np.integer) or not 0 <= distance_mm <= 0xFFFF:
        raise ValueError(f"distance_mm must be an integer in [0, 65535], got {distance_mm!r}")
    body = b"T" + int(distance_mm).to_bytes(2, "big")
    return body + bytes([crc8(body)])


# ---------------------------------------------------------------------------- parsers ----


@dataclass(frozen=True)
class ParserStats:
    """What a parser accepted and skipped, since it was made.

    ``frames`` were accepted; ``bad_checksum``, ``bad_framing`` (no trailing 0x0A where the
    layout puts it) and ``truncated`` (a new header inside a frame, or a frame
    cut by the end of the stream) count rejected frames; ``garbage_bytes`` counts every byte
    dropped (the bytes of rejected frames included): bytes fed = accepted frames' bytes +
    garbage_bytes + bytes still pending.
    """

    frames: int = 0
    bad_checksum: int = 0
    bad_framing: int = 0
    truncated: int = 0
    garbage_bytes: int = 0

    @property
    def rejected(self) -> int:
        """Frames rejected for any reason."""
        return self.bad_checksum + self.bad_framing + self.truncated

    def summary(self) -> str:
        """One line, e.g. ``"2 frames, 269 bytes skipped: 1 bad checksum, 0 bad framing, ..."``."""
        return (
            f"{self.frames} frames, {self.garbage_bytes} bytes skipped: {self.bad_checksum} bad "
            f"checksum, {self.bad_framing} bad framing, {self.truncated} truncated"
        )


class _Verdict(enum.Enum):
    NEED_MORE = "need more"
    OK = "frames"
    BAD_CHECKSUM = "bad_checksum"
    BAD_FRAMING = "bad_framing"
    TRUNCATED = "truncated"


class StreamParser(Generic[F]):
    """Incremental parser: find the header byte, judge the candidate, on failure skip one
    byte and search again (so a valid frame right after garbage is never lost)."""

    _header: int

    def __init__(self) -> None:
        self._buf = bytearray()
        self._stats = ParserStats()

    def _check(self, buf: bytearray) -> tuple[_Verdict, int]:
        raise NotImplementedError

    def _decode(self, frame: bytes, timestamp_s: float) -> F:
        raise NotImplementedError

    def _count(self, field: str, n: int = 1) -> None:
        self._stats = dataclasses.replace(self._stats, **{field: getattr(self._stats, field) + n})

    def _drop(self, n: int) -> None:
        del self._buf[:n]
        self._count("garbage_bytes", n)

    @property
    def stats(self) -> ParserStats:
        """Counters since construction."""
        return self._stats

    @property
    def pending_bytes(self) -> int:
        """Bytes kept for a frame not complete yet."""
        return len(self._buf)

    def feed(self, data: bytes, timestamp_s: float = 0.0) -> list[F]:
        """Add received bytes; return the frames they complete, stamped ``timestamp_s`` [s]."""
        if not math.isfinite(timestamp_s):
            raise ValueError(f"timestamp_s must be finite, got {timestamp_s!r}")
        self._buf += data
        frames: list[F] = []
        while self._buf:
            start = self._buf.find(self._header)
            if start != 0:
                self._drop(len(self._buf) if start < 0 else start)
                continue
            verdict, length = self._check(self._buf)
            if verdict is _Verdict.NEED_MORE:
                break
            if verdict is _Verdict.OK:
                frames.append(self._decode(bytes(self._buf[:length]), timestamp_s))
                del self._buf[:length]
            else:
                self._drop(1)
            self._count(verdict.value)
        return frames

    def finish(self) -> None:
        """End of stream: a pending partial frame is counted as truncated and dropped."""
        if self._buf:
            self._count("truncated")
            self._drop(len(self._buf))


class Evo64pxParser(StreamParser[Evo64pxFrame]):
    """Incremental Evo 64px frame parser for both layouts, told apart by the byte after the
    distances (0x13 = ambient follows).  ``feed`` never raises on any input bytes.

    0x11 never occurs inside a valid frame (value bytes have their top bit set, padding is
    0x80, checksum bytes are ``0x80 | nibble``), so a 0x11 inside a candidate means that frame
    was cut and the next one began: it is rejected at once, which is why a garbage 0x11 can
    never hold back a valid frame behind it.  The checksum bytes' upper nibble carries no data
    and is not checked (as in Terabee's driver); every other byte is covered by the CRC-32
    or, for the trailing 0x0A, checked.
    """

    _header = 0x11

    def _check(self, buf: bytearray) -> tuple[_Verdict, int]:
        n = len(buf)
        length = 129  # until byte 129 tells the layout
        if n > 129:
            ambient = buf[129] == 0x13
            layout = Evo64pxLayout.DISTANCE_AMBIENT if ambient else Evo64pxLayout.DISTANCE
            length = layout.value
        if buf.find(self._header, 1, min(n, length)) != -1:
            return _Verdict.TRUNCATED, 0  # the next frame started inside this one
        if n < length or n < 130:
            return _Verdict.NEED_MORE, 0
        if buf[length - 1] != 0x0A:
            return _Verdict.BAD_FRAMING, length
        received = 0
        for byte in buf[length - 9 : length - 1]:
            received = (received << 4) | (byte & 0xF)
        if crc32_mpeg2(memoryview(buf)[: length - 9]) != received:
            return _Verdict.BAD_CHECKSUM, length
        return _Verdict.OK, length

    def _decode(self, frame: bytes, timestamp_s: float) -> Evo64pxFrame:
        return _decode_evo64px(frame, timestamp_s)


class Evo60mParser(StreamParser[Evo60mReading]):
    """Incremental Evo 60 m binary-frame parser.  ``feed`` never raises on any input bytes.

    The header 'T' may also occur inside distances and the CRC is 8 bits, so after garbage a
    misaligned candidate passes with probability 1/256 (and may swallow the next frame); an
    aligned stream is never misread.
    """

    _header = 0x54

    def _check(self, buf: bytearray) -> tuple[_Verdict, int]:
        if len(buf) < 4:
            return _Verdict.NEED_MORE, 0
        return (_Verdict.OK if crc8(buf[:3]) == buf[3] else _Verdict.BAD_CHECKSUM), 4

    def _decode(self, frame: bytes, timestamp_s: float) -> Evo60mReading:
        return _decode_evo60m(frame, timestamp_s)


def _decode_one(parser: StreamParser[F], data: bytes, timestamp_s: float, what: str) -> F:
    frames = parser.feed(bytes(data), timestamp_s)
    parser.finish()
    s = parser.stats
    if len(frames) != 1 or s.garbage_bytes:
        raise ValueError(f"not exactly one {what} frame in {len(data)} bytes ({s.summary()})")
    return frames[0]


def decode_evo64px_frame(data: bytes, timestamp_s: float = 0.0) -> Evo64pxFrame:
    """Decode exactly one Evo 64px frame (269 or 141 bytes); ValueError saying why not."""
    return _decode_one(Evo64pxParser(), data, timestamp_s, "Evo 64px")


def decode_evo60m_frame(data: bytes, timestamp_s: float = 0.0) -> Evo60mReading:
    """Decode exactly one 4-byte Evo 60 m frame; ValueError saying why not."""
    return _decode_one(Evo60mParser(), data, timestamp_s, "Evo 60 m")


__all__ = [
    "Evo60mParser",
    "Evo64pxParser",
    "ParserStats",
    "StreamParser",
    "decode_evo60m_frame",
    "decode_evo64px_frame",
    "encode_evo60m_frame",
    "encode_evo64px_frame",
]
