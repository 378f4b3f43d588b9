"""Planning beside the control loop: one planning job at a time in a planning process.

The control tick submits a job (a picklable function of snapshots: the map's boxes, the
start, the goal) and polls for its result on later ticks; it never waits for a plan.  A
job that has not finished ``deadline_s`` after it was submitted is abandoned: its result,
when it comes, is dropped, and the next job waits until the process is free (jobs bound
their own time, ``outcrop.flight.replan``).

A process, not a thread: the planner's numba kernels release the GIL (``nogil``), but
OMPL checks validity through Python callbacks and holds the GIL in between, and
octomap's fusion holds it too, so a planning thread slowed the tick's fusion tenfold
(measured: a frame took 0.8 s to fuse beside an OMPL fallback).  A job needs only the
boxes (≈ 100 kB pickled, a third of a millisecond).  The process is started once
(``spawn``: the flight's MAVSDK threads are not forked) and shared by the navigators of
one program; ``start`` waits for it to import and compile its kernels before take-off.

Mission time is the clock's: the wall clock in flight, the simulator's in lock-step.  In
lock-step (``paced``) simulated time would otherwise run ahead of the planner, which takes
wall-clock time: a poll then waits until the job has had as much wall-clock time as
simulated time passed since it was submitted, and a result counts as arrived only once
simulated time has caught up with the wall-clock time it took.  So a lock-step flight flies
on its old path for as long as the plan really took, as a real-time flight would.
"""

from __future__ import annotations

import atexit
import multiprocessing
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Generic, TypeVar

__all__ = ["MODES", "Abandoned", "PlanWorker"]

MODES = ("inline", "beside", "paced")

T = TypeVar("T")


@dataclass(frozen=True)
class Abandoned:
    """A job that overran its deadline (submitted at ``submitted_s``, mission time)."""

    submitted_s: float
    deadline_s: float


@dataclass
class _Job(Generic[T]):
    future: Future[tuple[T, float]]
    submitted_s: float
    wall_start_s: float
    abandoned: bool = False


class PlanWorker(Generic[T]):
    """Runs one job at a time in the planning process; see the module docstring.

    Parameters
    ----------
    deadline_s : float
        A job not finished this long after it was submitted (mission time) is abandoned.
    mode : {"inline", "beside", "paced"}
        ``beside``: in the planning process, in real time; ``paced``: in the planning
        process, mission time simulated (lock-step) and paced against the job's wall-clock
        time; ``inline``: the job runs in ``submit`` and its result is there at the next
        poll (for a navigator driven by hand, as in tests, and the warm-up before a flight).
    """

    def __init__(self, deadline_s: float, mode: str = "inline") -> None:
        self.deadline_s = deadline_s
        self.mode = mode
        self.n_abandoned = 0
        self.paced_wait_s = 0.0
        """Wall-clock time polls waited for a job in lock-step (pacing, not work) [s]."""
        self._job: _Job[T] | None = None

    @property
    def mode(self) -> str:
        return self._mode

    @mode.setter
    def mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        self._mode = mode

    @property
    def busy(self) -> bool:
        """A job (perhaps abandoned) still holds the process."""
        return self._job is not None and not (self._job.abandoned and self._job.future.done())

    def start(self, job: Callable[[], object] | None = None) -> None:
        """Start the planning process (``beside`` and ``paced``) and wait until it has run
        ``job`` (a warm-up: imports, compiled kernels), so that no plan in flight waits."""
        if self.mode != "inline":
            _pool().submit(_timed, job if job is not None else _nothing).result()

    def submit(self, now_s: float, job: Callable[[], T]) -> None:
        """Start ``job`` (the process must be free: see ``busy``)."""
        if self.busy:
            raise RuntimeError("PlanWorker.submit while a job is running")
        if self.mode == "inline":
            future: Future[tuple[T, float]] = Future()
            future.set_result((job(), 0.0))
        else:
            future = _pool().submit(_timed, job)
        self._job = _Job(future, now_s, time.perf_counter())

    def poll(self, now_s: float) -> T | Abandoned | None:
        """The finished job's result, :class:`Abandoned` once when a job overran its
        deadline, or None (nothing new)."""
        job = self._job
        if job is None:
            return None
        if job.abandoned:
            if job.future.done():
                self._job = None
                job.future.result()  # a planner error is a bug: raise it
            return None
        waited_s = now_s - job.submitted_s
        paced = self.mode == "paced"
        if paced and not job.future.done():
            behind_s = min(waited_s, self.deadline_s) - (time.perf_counter() - job.wall_start_s)
            if behind_s > 0.0:
                t0 = time.perf_counter()
                try:
                    job.future.result(timeout=behind_s)
                except TimeoutError:
                    pass
                self.paced_wait_s += time.perf_counter() - t0
        if job.future.done():
            result, took_s = job.future.result()
            if not paced or took_s <= waited_s:
                self._job = None
                return result
        if waited_s > self.deadline_s:
            job.abandoned = True
            self.n_abandoned += 1
            return Abandoned(job.submitted_s, self.deadline_s)
        return None

    def close(self) -> None:
        """Drop the running job, if any (it ends on its own; the process stays for the
        next worker)."""
        self._job = None

    def wait(self) -> T | None:
        """Block until the running job ends; its result (None if none or abandoned)."""
        job, self._job = self._job, None
        if job is None:
            return None
        result, _ = job.future.result()
        return None if job.abandoned else result


_POOL: ProcessPoolExecutor | None = None


def _pool() -> ProcessPoolExecutor:
    """The planning process, started on first use and shared by every worker."""
    global _POOL
    if _POOL is None:
        _POOL = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
        atexit.register(_POOL.shutdown, wait=False, cancel_futures=True)
    return _POOL


def _timed(job: Callable[[], T]) -> tuple[T, float]:
    t0 = time.perf_counter()
    result = job()
    return result, time.perf_counter() - t0


def _nothing() -> None:
    """The default warm-up: the process is up, its imports done."""
