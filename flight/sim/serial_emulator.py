"""What every simulated serial sensor shares: a thread on a pseudo-terminal that answers
commands and streams frames at the sensor's rate, and the faults injected into it.

:class:`SerialSensorEmulator` runs one thread per sensor.  It reads what the host wrote,
cuts it into TeraRanger command frames (address, ``(command << 4) | data count``, data,
CRC-8) and hands each well-formed one to the sensor to answer; bytes that form no command
(a bad CRC, another address, a command left unfinished for ``command_gap_s``) are
dropped one at a time, so a command right after garbage is still found — the datasheet
asks for each command "in a continuous stream", so a stalled partial command is dropped,
not waited for.  Between commands it sends the sensor's frames at the rate of its current
mode, as a free-running sensor does.  A frame that finds the reader still behind (the
terminal's buffer full) is lost, never queued; frames that fell due while the host
starved the emulator's thread of CPU are sent late, back to back, as long as the lag stays
within ``max_lag_s`` (a USB serial port delivers in bursts too), and are lost beyond it.

Rates are in the sensor's time: ``time_scale`` simulated seconds pass per wall-clock
second (``outcrop sim --time-scale``), so frames leave ``time_scale`` times as often in
wall-clock time.

Faults (any thread may call them; they act from the next frame on):

- :meth:`~SerialSensorEmulator.go_silent` / :meth:`~SerialSensorEmulator.speak`: no byte
  at all leaves the sensor (commands are swallowed unanswered) until it speaks again; the
  port stays open and its path valid.
- :meth:`~SerialSensorEmulator.unplug` / :meth:`~SerialSensorEmulator.replug`: the
  pseudo-terminal closes (a reader's next read fails with an I/O error); a replug opens a
  new one — see :mod:`outcrop.flight.sim.pty_port` for the path it gets — and is a power
  cycle (the sensor starts in its power-on state).
- :meth:`~SerialSensorEmulator.corrupt_crc`: that fraction of the frames leaves with a
  wrong checksum, spread evenly (with 0.25 every fourth frame), not at random.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, TypeVar

from outcrop.flight.sim.pty_port import PtyPort
from outcrop.perception.crc import crc8

__all__ = ["EmulatorStats", "SerialSensorEmulator", "split_commands"]

E = TypeVar("E", bound="SerialSensorEmulator")
T = TypeVar("T")


@dataclass(frozen=True)
class EmulatorStats:
    """What an emulator did since it was made.

    ``frames_sent`` left the sensor (``frames_corrupted`` of them with a wrong checksum);
    ``frames_dropped`` were due but lost: the reader had not taken the bytes before them,
    the sensor was silent or unplugged, or its thread stalled beyond ``max_lag_s``;
    ``commands`` were well-formed commands received,
    ``refused`` of them answered with a NACK; ``ignored_bytes`` formed no command;
    ``unplugs`` counts :meth:`SerialSensorEmulator.unplug` calls that closed the port.
    """

    frames_sent: int = 0
    frames_corrupted: int = 0
    frames_dropped: int = 0
    commands: int = 0
    refused: int = 0
    ignored_bytes: int = 0
    unplugs: int = 0


def split_commands(buf: bytearray, address: int = 0x00) -> tuple[list[bytes], int]:
    """Take the complete well-formed commands to ``address`` off the front of ``buf``.

    A candidate at the front is ``address, (command << 4) | n, n data bytes, CRC-8``; one
    with a wrong CRC or another address loses its first byte and the search goes on.  An
    incomplete candidate is left in ``buf`` (modified in place).

    Returns
    -------
    (commands, ignored) : the commands in order, and how many bytes were dropped.
    """
    commands: list[bytes] = []
    ignored = 0
    while len(buf) >= 2:
        size = 3 + (buf[1] & 0x0F)
        if buf[0] == address and len(buf) < size:
            break
        if buf[0] == address and crc8(buf[: size - 1]) == buf[size - 1]:
            commands.append(bytes(buf[:size]))
            del buf[:size]
        else:
            del buf[0]
            ignored += 1
    return commands, ignored


def ack_reply(command: bytes, accepted: bool) -> bytes:
    """The Evo's 4-byte answer to ``command``: 0x14, command nibble, 0x00 (ACK) or 0xFF
    (NACK), CRC-8 of the first three."""
    body = bytes([0x14, command[1] >> 4, 0x00 if accepted else 0xFF])
    return body + bytes([crc8(body)])


class SerialSensorEmulator:
    """A serial sensor on a pseudo-terminal, served by its own thread.

    Subclasses say what the sensor does: :meth:`_rate_hz` (None while it sends nothing),
    :meth:`_frame` (the next frame's bytes, good checksum), :meth:`_corrupted`, :meth:`_answer`
    (the reply to one command, or None) and :meth:`_power_on` (reset to power-on state).

    Parameters
    ----------
    time_scale : float
        Simulated seconds per wall-clock second (> 0).
    link_path : str or Path, optional
        A symbolic link kept pointing at the current pseudo-terminal (see
        :class:`outcrop.flight.sim.pty_port.PtyPort`).
    poll_s : float
        Longest wait for the host's bytes between frames [s, wall clock].
    command_gap_s : float
        A partial command with no byte for this long is dropped [s, wall clock].
    max_lag_s : float
        Frames later than this are not sent late but lost [s, wall clock].
    """

    what = "serial sensor"

    def __init__(
        self,
        *,
        time_scale: float = 1.0,
        link_path: str | Path | None = None,
        poll_s: float = 0.005,
        command_gap_s: float = 0.05,
        max_lag_s: float = 0.1,
    ) -> None:
        timings = {"time_scale": time_scale, "poll_s": poll_s, "command_gap_s": command_gap_s}
        for name, value in {**timings, "max_lag_s": max_lag_s}.items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        self.time_scale = float(time_scale)
        self.poll_s = float(poll_s)
        self.command_gap_s = float(command_gap_s)
        self.max_lag_s = float(max_lag_s)
        self.errors: list[str] = []
        self._counts = dict.fromkeys(EmulatorStats.__dataclass_fields__, 0)
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._requests: list[tuple[Callable[[], Any], threading.Event, list[Any]]] = []
        self._silent = False
        self._crc_fraction = Fraction(0)
        self._crc_count = 0
        self._inbox = bytearray()
        self._last_byte_s = 0.0
        self._port = PtyPort(link_path)

    # ------------------------------------------------------------------ public API
    @property
    def path(self) -> str:
        """The pseudo-terminal a reader opens (``/dev/pts/N``); a new one after a replug."""
        return self._port.path

    @property
    def link_path(self) -> Path | None:
        """The symbolic link that follows :attr:`path` across replugs, if one was asked for."""
        return self._port.link_path

    @property
    def is_plugged(self) -> bool:
        """False between :meth:`unplug` and :meth:`replug`."""
        return self._port.is_plugged

    @property
    def is_silent(self) -> bool:
        """True between :meth:`go_silent` and :meth:`speak`."""
        return self._silent

    @property
    def crc_error_fraction(self) -> float:
        """The fraction of frames sent with a wrong checksum (0 = none)."""
        return float(self._crc_fraction)

    @property
    def stats(self) -> EmulatorStats:
        """Counters since construction."""
        with self._lock:
            return EmulatorStats(**self._counts)

    def start(self: E) -> E:
        """Start serving the port in a background thread; returns the emulator."""
        if self._thread is not None:
            raise RuntimeError(f"the {self.what} emulator is already running")
        self._thread = threading.Thread(target=self._run, name=f"{self.what}", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread and close the port (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._port.close()

    def __enter__(self: E) -> E:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def go_silent(self) -> None:
        """Send nothing (no frame, no reply) until :meth:`speak`; the port stays open."""
        with self._lock:
            self._silent = True

    def speak(self) -> None:
        """End a :meth:`go_silent`; frames resume at the sensor's rate."""
        with self._lock:
            self._silent = False

    def unplug(self) -> None:
        """Close the pseudo-terminal, as pulling the USB cable does (idempotent)."""
        self._by_thread(self._unplug_now)

    def replug(self) -> str:
        """Plug back in (a power cycle) on a fresh pseudo-terminal; return its path."""
        return self._by_thread(self._replug_now)

    def corrupt_crc(self, fraction: float) -> None:
        """Send ``fraction`` of the frames (in [0, 1], evenly spread) with a wrong checksum."""
        if not (math.isfinite(fraction) and 0.0 <= fraction <= 1.0):
            raise ValueError(f"the CRC error fraction must lie in [0, 1], got {fraction!r}")
        with self._lock:
            self._crc_fraction = Fraction(fraction).limit_denominator(1_000_000)
            self._crc_count = 0

    # ------------------------------------------------------------------ the sensor
    def _rate_hz(self) -> float | None:
        raise NotImplementedError

    def _frame(self) -> bytes:
        raise NotImplementedError

    def _corrupted(self, frame: bytes) -> bytes:
        raise NotImplementedError

    def _answer(self, command: bytes) -> bytes | None:
        raise NotImplementedError

    def _power_on(self) -> None:
        raise NotImplementedError

    # ------------------------------------------------------------------ the thread
    def _count(self, name: str, n: int = 1) -> None:
        self._counts[name] += n

    def _by_thread(self, action: Callable[[], T]) -> T:
        """Run ``action`` on the thread that owns the port (at once if none runs)."""
        thread = self._thread
        if thread is None or not thread.is_alive() or thread is threading.current_thread():
            with self._lock:
                return action()
        done = threading.Event()
        result: list[Any] = []
        with self._lock:
            self._requests.append((action, done, result))
        if not done.wait(5.0):
            raise RuntimeError(f"the {self.what} emulator thread did not answer within 5 s")
        if isinstance(result[0], BaseException):
            raise result[0]
        return result[0]

    def _unplug_now(self) -> None:
        if self._port.is_plugged:
            self._port.unplug()
            self._inbox.clear()
            self._count("unplugs")

    def _replug_now(self) -> str:
        if not self._port.is_plugged:
            self._power_on()
            self._port.replug()
        return self._port.path

    def _serve_requests(self) -> None:
        with self._lock:
            requests, self._requests = self._requests, []
            for action, done, result in requests:
                try:
                    result.append(action())
                except Exception as exc:  # noqa: BLE001 - handed to the caller's thread
                    result.append(exc)
                done.set()

    def _take_commands(self, data: bytes, now_s: float) -> None:
        if data:
            self._last_byte_s = now_s
            if self._silent:
                self._count("ignored_bytes", len(data))
                return
            self._inbox += data
        commands, ignored = split_commands(self._inbox)
        while self._inbox and not commands and now_s - self._last_byte_s > self.command_gap_s:
            del self._inbox[0]  # a command left unfinished: drop a byte, look again
            commands, more = split_commands(self._inbox)
            ignored += 1 + more
        self._count("ignored_bytes", ignored)
        for command in commands:
            self._count("commands")
            reply = self._answer(command)
            if reply is not None:
                self._count("refused", int(reply[2] == 0xFF))
                self._port.send(reply, droppable=False)

    def _send_frame(self) -> None:
        if self._silent or not self._port.is_plugged:
            self._count("frames_dropped")
            return
        frame = self._frame()
        self._crc_count += 1
        k, f = self._crc_count, self._crc_fraction
        sent = self._corrupted(frame) if math.floor(k * f) > math.floor((k - 1) * f) else frame
        if self._port.send(sent, droppable=True):
            self._count("frames_sent")
            self._count("frames_corrupted", int(sent != frame))
        else:
            self._count("frames_dropped")

    def _send_due(self, due_s: float, period_s: float, now_s: float) -> float:
        """Send the frames due by ``now_s``; return when the next one is due."""
        if now_s - due_s > self.max_lag_s:
            self._count("frames_dropped", int((now_s - due_s) / period_s))
            due_s = now_s  # a stall: what fell due meanwhile is lost
        while now_s >= due_s:
            self._send_frame()
            due_s += period_s
        return due_s

    def _run(self) -> None:
        due_s: float | None = None
        while not self._stop.is_set():
            self._serve_requests()
            wait = self.poll_s if due_s is None else min(self.poll_s, due_s - time.monotonic())
            data = self._port.read(max(0.0, wait))
            with self._lock:
                try:
                    now = time.monotonic()
                    self._take_commands(data, now)
                    rate = self._rate_hz()
                    if rate is None:
                        due_s = None
                    else:
                        period = 1.0 / (rate * self.time_scale)
                        if due_s is None:
                            due_s = now + period  # one measurement after being told to
                        else:
                            due_s = self._send_due(due_s, period, now)
                    self._port.flush()
                except Exception as exc:  # noqa: BLE001 - keep the sensor alive, record it
                    due_s = None  # the next frame a period on, not at once again
                    if len(self.errors) < 100:  # the first ones say what went wrong
                        self.errors.append(f"{type(exc).__name__}: {exc}")
