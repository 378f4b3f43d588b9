"""Planning beside the control loop: one planning job at a time on a worker thread.

The control tick submits a job (a function of snapshots: the map's boxes, the start, the
goal) and polls for its result on later ticks; it never waits for a plan.  A job that has
not finished ``deadline_s`` after it was submitted is abandoned: its result, when it
comes, is dropped, and the next job waits until the thread is free.

A thread, not a process: the planner's numba kernels release the GIL (``nogil``), OMPL's
validity checks are Python callbacks, which give the GIL up between bytecodes, and the jobs
need the boxes only (no map to copy to another process).

Mission time is the clock's: the wall clock in flight, the simulator's in lock-step.  In
lock-step (``paced``) simulated time would otherwise run ahead of the planner, which takes
wall-clock time: a poll then waits until the job has had as much wall-clock time as
simulated time passed since it was submitted, and a result counts as arrived only once
simulated time has caught up with the wall-clock time it took.  So a lock-step flight flies
on its old path for as long as the plan really took, as a real-time flight would.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Generic, TypeVar

__all__ = ["MODES", "Abandoned", "PlanWorker"]

MODES = ("inline", "thread", "paced")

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
    """Runs one job at a time on a worker thread; see the module docstring.

    Parameters
    ----------
    deadline_s : float
        A job not finished this long after it was submitted (mission time) is abandoned.
    mode : {"inline", "thread", "paced"}
        ``thread``: beside the loop, in real time; ``paced``: beside the loop, mission time
        simulated (lock-step) and paced against the job's wall-clock time; ``inline``: the
        job runs in ``submit`` and its result is there at the next poll (no thread: for
        a navigator driven by hand, as in tests, and the warm-up before a flight).
    """

    def __init__(self, deadline_s: float, mode: str = "inline") -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.deadline_s = deadline_s
        self.mode = mode
        self.n_abandoned = 0
        self.paced_wait_s = 0.0
        """Wall-clock time polls waited for a job in lock-step (pacing, not work) [s]."""
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="outcrop-plan")
        self._job: _Job[T] | None = None

    @property
    def busy(self) -> bool:
        """A job (perhaps abandoned) still holds the thread."""
        return self._job is not None and not (self._job.abandoned and self._job.future.done())

    def submit(self, now_s: float, job: Callable[[], T]) -> None:
        """Start ``job`` (the thread must be free: see ``busy``)."""
        if self.busy:
            raise RuntimeError("PlanWorker.submit while a job is running")
        if self.mode == "inline":
            future: Future[tuple[T, float]] = Future()
            future.set_result((job(), 0.0))
        else:
            future = self._pool.submit(_timed, job)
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

    def wait(self) -> T | None:
        """Block until the running job ends; its result (None if none or abandoned)."""
        job, self._job = self._job, None
        if job is None:
            return None
        result, _ = job.future.result()
        return None if job.abandoned else result

    def close(self) -> None:
        """Stop taking jobs; a running job finishes on its own (its result is dropped)."""
        self._pool.shutdown(wait=False, cancel_futures=True)


def _timed(job: Callable[[], T]) -> tuple[T, float]:
    t0 = time.perf_counter()
    result = job()
    return result, time.perf_counter() - t0
