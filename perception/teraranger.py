"""TeraRanger Evo 64px and Evo 60 m sensors: serial devices (pyserial) and recorded replay.

:class:`Evo64px` configures the sensor with acknowledged commands and streams :class:`Evo64pxFrame`;
:class:`Evo60m` streams :class:`Evo60mReading`.  ``replay_evo64px`` / ``replay_evo60m`` turn a raw
capture (bytes exactly as read from the port) into timestamped frames.  Failures raise
:class:`TerarangerError` with a one-line reason.  The wire protocol is in
:mod:`outcrop.perception.teraranger_commands` (commands, acks),
:mod:`outcrop.perception.teraranger_frames` (the frames as values) and
:mod:`outcrop.perception.teraranger_protocol` (the frames' bytes, parsers); this is the only module
that imports pyserial.

The single-beam Evo's replies to commands are not documented (Terabee's own driver sends
the binary-mode command and reads no reply), so :meth:`Evo60m.start` awaits none.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

import serial

from outcrop.perception.teraranger_commands import (
    AckResult,
    AckStatus,
    Evo60mCommand,
    Evo64pxCommand,
    Evo64pxRangeMode,
    parse_ack,
)
from outcrop.perception.teraranger_frames import Evo60mReading, Evo64pxFrame, Evo64pxLayout
from outcrop.perception.teraranger_protocol import (
    Evo60mParser,
    Evo64pxParser,
    ParserStats,
    StreamParser,
)

F = TypeVar("F")
D = TypeVar("D", bound="_SerialDevice[Any]")


class TerarangerError(Exception):
    """A TeraRanger device or recording failed; the message is one line naming the cause.

    ``ack`` holds the :class:`AckResult` when a command was refused or went unanswered.
    """

    def __init__(self, message: str, *, ack: AckResult | None = None) -> None:
        super().__init__(" ".join(message.split()))
        self.ack = ack


# ----------------------------------------------------------------------------- replay ----


@dataclass(frozen=True, eq=False)
class Replay(Generic[F]):
    """A recorded byte stream, parsed: ``frames`` stamped ``start_s + k / rate_hz`` for the
    k-th accepted frame, and the parser's counters."""

    frames: tuple[F, ...]
    stats: ParserStats

    def __iter__(self) -> Iterator[F]:
        return iter(self.frames)

    def __len__(self) -> int:
        return len(self.frames)


def _replay(path: str | Path, parser: StreamParser[F], rate_hz: float, start_s: float) -> Replay[F]:
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be a positive frame rate, got {rate_hz!r}")
    if not math.isfinite(start_s):
        raise ValueError(f"start_s must be finite, got {start_s!r}")
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise TerarangerError(
            f"cannot read TeraRanger recording {str(path)!r}: {exc.strerror or exc}"
        ) from None
    frames = parser.feed(data)
    parser.finish()
    if not frames:
        s = parser.stats
        raise TerarangerError(
            f"no valid frame in TeraRanger recording {str(path)!r} "
            f"({len(data)} bytes; {s.summary()})"
        )
    stamped = [
        dataclasses.replace(f, timestamp_s=start_s + k / rate_hz)  # type: ignore[type-var]
        for k, f in enumerate(frames)
    ]
    return Replay(tuple(stamped), parser.stats)


def replay_evo64px(
    path: str | Path, *, rate_hz: float, start_s: float = 0.0
) -> Replay[Evo64pxFrame]:
    """Replay a raw Evo 64px capture (frames as read from the port, concatenated)."""
    return _replay(path, Evo64pxParser(), rate_hz, start_s)


def replay_evo60m(
    path: str | Path, *, rate_hz: float, start_s: float = 0.0
) -> Replay[Evo60mReading]:
    """Replay a raw Evo 60 m binary capture (4-byte frames, concatenated)."""
    return _replay(path, Evo60mParser(), rate_hz, start_s)


# ---------------------------------------------------------------------------- devices ----


@dataclass(frozen=True)
class TerarangerSerialConfig:
    """Serial link parameters (always 8 data bits, no parity, 1 stop bit, no flow control).

    Attributes
    ----------
    baudrate : int
        115 200 over USB; 3 000 000 on the UART backboard [bit/s].
    ack_timeout_s : float
        Longest wait for a command's ack [s].
    frame_timeout_s : float
        Longest wait for the next valid frame before giving up [s].
    poll_s : float
        Longest single blocking read, the granularity of both timeouts [s].
    """

    baudrate: int = 115_200
    ack_timeout_s: float = 1.0
    frame_timeout_s: float = 1.0
    poll_s: float = 0.02

    def __post_init__(self) -> None:
        if not isinstance(self.baudrate, int) or self.baudrate <= 0:
            raise ValueError(f"baudrate must be a positive integer, got {self.baudrate!r}")
        for name in ("ack_timeout_s", "frame_timeout_s", "poll_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")


class _SerialDevice(Generic[F]):
    _what = "TeraRanger"

    def __init__(
        self,
        port: str | serial.SerialBase,
        parser: StreamParser[F],
        config: TerarangerSerialConfig | None,
        clock: Callable[[], float],
    ) -> None:
        self.config = config or TerarangerSerialConfig()
        self._parser = parser
        self._clock = clock
        self._ready: deque[F] = deque()
        self._owns_port = isinstance(port, str)
        if isinstance(port, str):
            try:
                self._serial = serial.serial_for_url(
                    port,
                    baudrate=self.config.baudrate,
                    bytesize=serial.EIGHTBITS,
                    parity=serial.PARITY_NONE,
                    stopbits=serial.STOPBITS_ONE,
                    timeout=self.config.poll_s,
                    write_timeout=self.config.ack_timeout_s,
                )
            except (serial.SerialException, OSError, ValueError) as exc:
                raise TerarangerError(
                    f"cannot open serial port {port!r} for the {self._what}: {exc}"
                ) from None
            self.port = port
        else:
            self._serial = port
            self.port = str(getattr(port, "name", None) or getattr(port, "port", None) or port)

    @property
    def stats(self) -> ParserStats:
        """The frame parser's counters."""
        return self._parser.stats

    def _fail(self, action: str, exc: BaseException) -> TerarangerError:
        return TerarangerError(f"{self._what} on {self.port}: {action} failed: {exc}")

    def _write(self, data: bytes) -> None:
        try:
            self._serial.write(data)
            self._serial.flush()
        except (serial.SerialException, OSError) as exc:
            raise self._fail(f"writing {data.hex(' ').upper()}", exc) from None

    def _read_chunk(self) -> bytes:
        try:
            return bytes(self._serial.read(max(1, self._serial.in_waiting)))
        except (serial.SerialException, OSError) as exc:
            raise self._fail("reading", exc) from None

    def _feed(self, data: bytes) -> None:
        if data:
            self._ready.extend(self._parser.feed(data, self._clock()))

    def _stream(self, limit: int | None) -> Iterator[F]:
        if limit is not None and limit < 0:
            raise ValueError(f"the number of frames must be >= 0, got {limit}")
        return self._frames_until(limit)

    def _frames_until(self, limit: int | None) -> Iterator[F]:
        count = 0
        deadline = time.monotonic() + self.config.frame_timeout_s
        while limit is None or count < limit:
            if self._ready:
                yield self._ready.popleft()
                count += 1
                deadline = time.monotonic() + self.config.frame_timeout_s
                continue
            self._feed(self._read_chunk())
            if not self._ready and time.monotonic() > deadline:
                s = self.stats
                raise TerarangerError(
                    f"{self._what} on {self.port}: no valid frame within "
                    f"{self.config.frame_timeout_s} s ({s.summary()})"
                )

    @property
    def is_open(self) -> bool:
        """True while the serial port is open."""
        return bool(self._serial.is_open)

    def close(self) -> None:
        """Close the port if this device opened it (idempotent)."""
        if self._owns_port and self._serial.is_open:
            self._serial.close()

    def __enter__(self: D) -> D:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


class Evo64px(_SerialDevice[Evo64pxFrame]):
    """A TeraRanger Evo 64px on a serial port.

    Parameters
    ----------
    port : device path or pyserial URL (``"/dev/ttyACM0"``, ``"loop://"``), or an open
        pyserial port (left open by :meth:`close`)
    config : TerarangerSerialConfig, default 115 200 baud
    clock : time source for frame timestamps [s], default :func:`time.monotonic`

    Use as a context manager: ``with Evo64px(port) as evo: evo.start(); for f in evo.frames(): ...``
    """

    _what = "Evo 64px"

    def __init__(
        self,
        port: str | serial.SerialBase,
        config: TerarangerSerialConfig | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(port, Evo64pxParser(), config, clock)
        self._streaming = False

    def send_command(
        self, command: Evo64pxCommand, *, check: bool = True, address: int = 0x00
    ) -> AckResult:
        """Send ``command`` and wait for its ack (at most ``config.ack_timeout_s``).

        Frame bytes that arrive meanwhile go to the frame parser.  With ``check`` (default)
        anything but ACK raises :class:`TerarangerError` naming the command; otherwise the
        result (possibly NO_REPLY) is returned.
        """
        payload = command.encode(address)
        self._write(payload)
        buf = bytearray()
        scan = 0
        deadline = time.monotonic() + self.config.ack_timeout_s
        result: AckResult | None = None
        while result is None:
            buf += self._read_chunk()
            while (i := buf.find(0x14, scan)) != -1 and len(buf) - i >= 4:
                candidate = parse_ack(bytes(buf[i : i + 4]), payload)
                if candidate.status is AckStatus.UNEXPECTED:
                    scan = i + 1
                    continue
                result = candidate
                del buf[i : i + 4]
                break
            if result is None and time.monotonic() > deadline:
                result = AckResult(
                    AckStatus.NO_REPLY,
                    payload,
                    bytes(buf[-4:]),
                    f"no ack within {self.config.ack_timeout_s} s",
                )
        self._feed(bytes(buf))
        if check and not result.is_ack:
            raise TerarangerError(
                f"{self._what} on {self.port}: {command.name} "
                f"({payload.hex(' ').upper()}) {result.status.value}: {result.reason}",
                ack=result,
            )
        return result

    def start(
        self,
        layout: Evo64pxLayout = Evo64pxLayout.DISTANCE_AMBIENT,
        mode: Evo64pxRangeMode = Evo64pxRangeMode.CLOSE_RANGE,
    ) -> None:
        """Stop output (its ack is not required), set layout and mode, start output."""
        self.send_command(Evo64pxCommand.STOP_OUTPUT, check=False)
        self._streaming = False
        self.send_command(
            Evo64pxCommand.OUTPUT_DISTANCE
            if layout is Evo64pxLayout.DISTANCE
            else Evo64pxCommand.OUTPUT_DISTANCE_AMBIENT
        )
        self.send_command(
            Evo64pxCommand.FAST_MODE
            if mode is Evo64pxRangeMode.FAST
            else Evo64pxCommand.CLOSE_RANGE_MODE
        )
        self.send_command(Evo64pxCommand.START_OUTPUT)
        self._streaming = True

    def stop(self) -> None:
        """Stop the sensor's output."""
        self.send_command(Evo64pxCommand.STOP_OUTPUT)
        self._streaming = False

    def frames(self, max_frames: int | None = None) -> Iterator[Evo64pxFrame]:
        """Valid frames as they arrive (timestamps from ``clock``), at most ``max_frames``;
        TerarangerError when none arrives within ``config.frame_timeout_s``."""
        return self._stream(max_frames)

    def close(self) -> None:
        """Stop the output if this device started it (best effort), then close the port."""
        if self._streaming and self._serial.is_open:
            self._streaming = False
            try:
                self.send_command(Evo64pxCommand.STOP_OUTPUT, check=False)
            except TerarangerError:
                pass
        super().close()


class Evo60m(_SerialDevice[Evo60mReading]):
    """A single-beam TeraRanger Evo 60 m on a serial port (same parameters as :class:`Evo64px`)."""

    _what = "Evo 60 m"

    def __init__(
        self,
        port: str | serial.SerialBase,
        config: TerarangerSerialConfig | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(port, Evo60mParser(), config, clock)

    def start(self) -> None:
        """Select binary output (no reply is awaited: the parser skips whatever comes back)."""
        self._write(Evo60mCommand.BINARY_MODE.encode())

    def readings(self, max_readings: int | None = None) -> Iterator[Evo60mReading]:
        """Valid readings as they arrive, at most ``max_readings``; TerarangerError when
        none arrives within ``config.frame_timeout_s``."""
        return self._stream(max_readings)


__all__ = [
    "Evo60m",
    "Evo64px",
    "Replay",
    "replay_evo60m",
    "replay_evo64px",
    "TerarangerError",
    "TerarangerSerialConfig",
]
