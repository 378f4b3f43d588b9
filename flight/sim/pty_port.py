"""The device's end of a pseudo-terminal pair: where a simulated serial sensor is plugged in.

A USB serial sensor (a TeraRanger on its USB backboard is a ``/dev/ttyACM*`` node) is
stood in for by a pseudo-terminal: the emulator holds the master side, a reader opens the
slave's path (``/dev/pts/N``) as it would open the real device, with pyserial or anything
else.  The slave is put in raw mode (no echo, no line editing, 8 bits through) once, and
the emulator keeps its own slave descriptor open while plugged, so the mode survives a
reader closing and reopening the port, exactly as a real device keeps its settings.

Writes never block: the master is non-blocking and the bytes the terminal does not take
wait in :attr:`PtyPort.pending_bytes`.  A *droppable* write (a sensor frame) is dropped
whole while earlier bytes are still waiting — a sensor whose host does not read loses its
frames, it does not stall — and an acknowledgement is always queued.

Unplugging closes the master (and the emulator's slave descriptor): a reader that still
has the port open gets an I/O error on its next read or write, as after a USB unplug.
:meth:`PtyPort.replug` opens a *fresh* pair, whose slave path is a new ``/dev/pts/N``
while a reader still holds the old one open (the kernel hands out the lowest free pty
number, so with no reader left it is often the old path again) — as a real replug may or
may not give the same ``ttyACMn``.  A reader finds the device again through
:attr:`PtyPort.path`, or
through ``link_path``: a symbolic link that always points at the current slave while
plugged and is removed while unplugged, like udev's ``/dev/serial/by-id/…`` links.

Only the thread that owns the port may call :meth:`PtyPort.read`, :meth:`PtyPort.flush`,
:meth:`PtyPort.unplug` and :meth:`PtyPort.replug` (they change or use the descriptors).
"""

from __future__ import annotations

import math
import os
import select
import time
import tty
from pathlib import Path

__all__ = ["PtyPort"]


class PtyPort:
    """A pseudo-terminal pair standing in for one USB serial device.

    Parameters
    ----------
    link_path : str or Path, optional
        A symbolic link kept pointing at the current slave path (made at once, re-pointed
        by :meth:`replug`, removed by :meth:`unplug` and :meth:`close`).  An existing file
        there that is not a symbolic link is an error (ValueError), never overwritten.
    """

    def __init__(self, link_path: str | Path | None = None) -> None:
        self.link_path = None if link_path is None else Path(link_path)
        if self.link_path is not None and not self.link_path.is_symlink():
            if os.path.lexists(self.link_path):
                raise ValueError(f"{self.link_path} exists and is not a symbolic link")
        self._master = -1
        self._slave = -1
        self._path = ""
        self._pending = bytearray()
        self.dropped_writes = 0
        self._open()

    @property
    def path(self) -> str:
        """The slave's path (``/dev/pts/N``) of the current pair; the last one while
        unplugged."""
        return self._path

    @property
    def is_plugged(self) -> bool:
        """True while the pair is open (a reader can open :attr:`path`)."""
        return self._master >= 0

    @property
    def pending_bytes(self) -> int:
        """Bytes queued that the terminal has not taken yet."""
        return len(self._pending)

    def read(self, timeout_s: float) -> bytes:
        """What the reader wrote, waiting at most ``timeout_s`` [s]; b"" if nothing came
        (and after sleeping ``timeout_s`` while unplugged)."""
        if not (math.isfinite(timeout_s) and timeout_s >= 0):
            raise ValueError(f"timeout_s must be finite and >= 0, got {timeout_s!r}")
        if not self.is_plugged:
            time.sleep(timeout_s)
            return b""
        readable, _, _ = select.select([self._master], [], [], timeout_s)
        if not readable:
            return b""
        try:
            return os.read(self._master, 4096)
        except (BlockingIOError, InterruptedError):
            return b""

    def send(self, data: bytes, *, droppable: bool) -> bool:
        """Queue ``data`` for the reader; True if queued.  A droppable write is dropped
        (False, counted in :attr:`dropped_writes`) while unplugged or while earlier bytes
        still wait; any other write is dropped only while unplugged."""
        if not self.is_plugged or (droppable and self._pending):
            self.dropped_writes += 1
            return False
        self._pending += data
        return True

    def flush(self) -> None:
        """Hand the terminal as many queued bytes as it takes now (never blocks)."""
        while self._pending and self.is_plugged:
            try:
                written = os.write(self._master, self._pending)
            except (BlockingIOError, InterruptedError):
                return
            del self._pending[:written]

    def unplug(self) -> None:
        """Close the pair (a reader's next read or write fails); idempotent."""
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1
        self._pending.clear()
        if self.link_path is not None and self.link_path.is_symlink():
            self.link_path.unlink()

    def replug(self) -> str:
        """Open a fresh pair (after :meth:`unplug`, else a no-op); return its slave path."""
        if not self.is_plugged:
            self._open()
        return self._path

    def close(self) -> None:
        """Unplug for good (idempotent)."""
        self.unplug()

    def _open(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._path = os.ttyname(slave)
        if self.link_path is not None:
            staging = self.link_path.with_name(f".{self.link_path.name}.{os.getpid()}")
            staging.unlink(missing_ok=True)
            staging.symlink_to(self._path)
            staging.replace(self.link_path)
