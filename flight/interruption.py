"""Interruptions of a flight (Ctrl-C, SIGTERM), acted on at the next control tick, also
while the runner waits for the vehicle.

The runner asks its :data:`Interrupt` every tick of the cruise.  Its waits on the vehicle
(health, PX4's take-off, the end of the flight: seconds in real time) run through
:func:`unless_interrupted`, which asks as often (every turn of the event loop in lock-step,
where the simulator yields one each step) and cancels the wait when told to stop.  The
first interrupt ends the flight its way (``FlightConfig.on_interrupt``); one more while it
ends cuts the ending short: the final command goes at once (:func:`command_at_once`) and is
not waited for, so that the program still closes the recording instead of losing it.

A terminal's Ctrl-C goes to its whole process group: :func:`sigint_held` starts the
planning process with SIGINT blocked, so that Ctrl-C stays with the flight, which stops its
way, instead of killing a planning job, whose KeyboardInterrupt came back through the job's
result and ended the program mid-flight, the recording lost.
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
from collections.abc import Awaitable, Callable, Iterator
from typing import TypeVar

from outcrop.flight.flight_result import FlightResult
from outcrop.flight.vehicle import LinkError, Vehicle

__all__ = [
    "COMMAND_WAIT_S", "CUT_SHORT", "Interrupt", "Interruptions", "command_at_once",
    "cut_reason", "sigint_held", "unless_interrupted",
]  # fmt: skip

T = TypeVar("T")

Interrupt = Callable[[], str | None]
"""Why the flight is to stop now (e.g. ``"interrupted (SIGINT)"``), None while it is not;
another reason later (``"interrupted again (SIGINT)"``) cuts the flight's ending short."""

CUT_SHORT = {
    "land": "PX4 lands on its own, not waited for",
    "rtl": "handed over to PX4's return to launch at once",
    "hold": "PX4 holds where it is",
}
"""What a flight's ending cut short did, by ``FlightConfig.on_interrupt``'s names."""

_MODES = {"land": "LAND", "rtl": "RETURN_TO_LAUNCH", "hold": "HOLD"}  # as telemetry says
COMMAND_WAIT_S = 1.0
"""Longest wait for the final command of an ending cut short (its answer, not its end) [s]."""


class Interruptions:
    """What a flight hears of its :data:`Interrupt`: a stop heard during a wait on the
    vehicle cancels the wait (:meth:`unless`); once the flight ends for a reason
    (:attr:`heard`), another reason cuts the ending short (:meth:`again`).

    Parameters
    ----------
    interrupt : the flight's interrupt (None: it is never interrupted)
    say : where the flight's progress lines go
    rate_hz : the control rate: during a wait it is asked once a tick [Hz of wall clock]
    simulated : mission time is simulated (lock-step): it is asked every turn of the event
        loop instead, which the simulator gives each step
    """

    def __init__(
        self, interrupt: Interrupt | None, say: Callable[[str], None], rate_hz: float,
        simulated: bool,
    ) -> None:  # fmt: skip
        self._interrupt, self._say = interrupt, say
        self.poll_s = 0.0 if simulated else 1.0 / rate_hz
        self.heard: str | None = None
        """The reason the flight is ending for (that one is not heard again)."""

    def __call__(self) -> str | None:
        """The interrupt's reason now, if any."""
        return self._interrupt() if self._interrupt is not None else None

    def again(self) -> str | None:
        """A reason to cut the flight's ending short: one not heard before.  The first one
        heard while a flight ends for another reason is only said: it ends as planned."""
        why = self()
        if why is None or why == self.heard:
            return None
        if self.heard is None:
            self.heard = why
            self._say(f"{why} while the flight ends: it ends as planned (again to stop waiting)")
            return None
        return why

    async def unless(
        self, awaitable: Awaitable[T], ending: bool = False
    ) -> tuple[T | None, str | None]:
        """``awaitable`` run by :func:`unless_interrupted`, stopped by any reason, or while
        the flight is ``ending`` by one from :meth:`again`."""
        return await unless_interrupted(awaitable, self.again if ending else self, self.poll_s)

    async def end(
        self, ending: Awaitable[None], vehicle: Vehicle, how: str, land_timeout_s: float,
        result: FlightResult,
    ) -> bool:  # fmt: skip
        """The flight's ``ending`` (``how``: ``"land"``, ``"rtl"``, ``"hold"``); whether a
        reason from :meth:`again` cut it short: then its final command went at once, not
        waited for (:func:`command_at_once`), and ``result`` is INTERRUPTED, saying so."""
        _, cut = await self.unless(ending, ending=True)
        if cut is None:
            return False
        result.status, result.reason = "INTERRUPTED", cut_reason(result, cut, how)
        self._say(f"{cut}: {CUT_SHORT[how]}")
        await command_at_once(vehicle, how, land_timeout_s)
        return True


def cut_reason(result: FlightResult, why: str, how: str) -> str:
    """The reason of a flight whose ending (``how``: ``"land"``, ``"rtl"``, ``"hold"``)
    ``why`` cut short: what it ended for, then that."""
    status, reason = result.status, result.reason
    was = reason if status == "INTERRUPTED" else ": ".join(s for s in (status, reason) if s)
    return f"{was}; then {why}: {CUT_SHORT[how]}"


async def unless_interrupted(
    awaitable: Awaitable[T], stop: Callable[[], str | None], poll_s: float
) -> tuple[T | None, str | None]:
    """Await ``awaitable``, asking ``stop`` every ``poll_s`` [s of wall clock; 0: every turn
    of the event loop]: (its result, None), or, once ``stop`` gives a reason, the wait
    cancelled, (None, the reason).  Its errors are raised."""
    task = asyncio.ensure_future(awaitable)
    try:
        while not task.done():
            why = stop()
            if why is not None:
                task.cancel()
                await asyncio.wait({task})
                if not task.cancelled() and task.exception() is not None:
                    task.result()  # raise its error
                return None, why
            if poll_s > 0.0:
                await asyncio.wait({task}, timeout=poll_s)
            else:
                await asyncio.sleep(0)
    except asyncio.CancelledError:  # the program stops: so does the wait
        task.cancel()
        raise
    return task.result(), None


async def command_at_once(vehicle: Vehicle, how: str, land_timeout_s: float) -> None:
    """Give the final command of an ending (``"land"``, ``"rtl"``, ``"hold"``) unless PX4
    is in that mode already, waiting no longer than ``COMMAND_WAIT_S`` (not for the
    landing).  A link failure is not raised: the flight is over either way."""
    with contextlib.suppress(LinkError, asyncio.TimeoutError):
        if (await vehicle.telemetry()).flight_mode == _MODES[how]:
            return
        order = {"land": lambda: vehicle.land(land_timeout_s), "rtl": vehicle.return_to_launch}
        await asyncio.wait_for(order.get(how, vehicle.hold)(), COMMAND_WAIT_S)


@contextlib.contextmanager
def sigint_held() -> Iterator[None]:
    """SIGINT blocked in this thread meanwhile: a process started here inherits it blocked
    and leaves a terminal's Ctrl-C to this one (a signal that comes meanwhile is delivered
    at the end, or to another thread, not lost)."""
    if not hasattr(signal, "pthread_sigmask"):  # not POSIX
        yield
        return
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()  # started later, it would unblock SIGINT here
    held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)
