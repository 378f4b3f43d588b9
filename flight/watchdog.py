"""A watchdog thread: calls its action once when it has not been fed for a while."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

__all__ = ["Watchdog"]


class Watchdog:
    """Runs ``action`` (on its own thread) once :meth:`feed` has not been called for
    ``timeout_s``; checks five times per timeout.  :meth:`stop` ends it unfired."""

    def __init__(self, timeout_s: float, action: Callable[[], None]) -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s must be finite and > 0, got {timeout_s}")
        self.timeout_s, self.fired, self._action = timeout_s, False, action
        self._fed_s = time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="watchdog", daemon=True)
        self._thread.start()

    def feed(self) -> None:
        self._fed_s = time.monotonic()

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _watch(self) -> None:
        while not self._stop.wait(self.timeout_s / 5.0):
            if time.monotonic() - self._fed_s > self.timeout_s:
                self.fired = True
                self._action()
                return
