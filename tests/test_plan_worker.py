"""The planning thread: results later, never a wait in real time, deadlines, lock-step pacing."""

from __future__ import annotations

import threading
import time

import pytest

from outcrop.flight.plan_worker import Abandoned, PlanWorker


def test_inline_job_is_done_at_the_next_poll() -> None:
    worker: PlanWorker[int] = PlanWorker(1.0)
    worker.submit(0.0, lambda: 7)
    assert worker.poll(0.0) == 7
    assert worker.poll(0.05) is None and not worker.busy


def test_a_thread_job_never_makes_the_poll_wait() -> None:
    release = threading.Event()
    worker: PlanWorker[str] = PlanWorker(5.0, "thread")

    def job() -> str:
        release.wait(5.0)
        return "path"

    worker.submit(0.0, job)
    t0 = time.perf_counter()
    assert worker.poll(0.05) is None and worker.busy
    assert time.perf_counter() - t0 < 0.05  # the tick went on
    release.set()
    deadline = time.perf_counter() + 5.0
    result = None
    while result is None and time.perf_counter() < deadline:
        result = worker.poll(0.1)
        time.sleep(0.005)
    assert result == "path" and not worker.busy
    worker.close()


def test_a_job_past_its_deadline_is_abandoned_once_and_its_result_dropped() -> None:
    release = threading.Event()
    worker: PlanWorker[str] = PlanWorker(0.2, "thread")
    worker.submit(1.0, lambda: "late" if release.wait(5.0) else "never")
    assert worker.poll(1.1) is None
    late = worker.poll(1.3)
    assert isinstance(late, Abandoned) and late.submitted_s == 1.0 and late.deadline_s == 0.2
    assert worker.n_abandoned == 1
    assert worker.poll(1.4) is None and worker.busy  # the thread is still held
    with pytest.raises(RuntimeError):
        worker.submit(1.4, lambda: "next")
    release.set()
    deadline = time.perf_counter() + 5.0
    while worker.busy and time.perf_counter() < deadline:
        time.sleep(0.005)
    assert worker.poll(1.5) is None and not worker.busy  # "late" was dropped
    worker.submit(1.5, lambda: "next")
    while (result := worker.poll(1.6)) is None and time.perf_counter() < deadline:
        time.sleep(0.005)
    assert result == "next" and worker.n_abandoned == 1
    worker.close()


def test_paced_result_arrives_once_simulated_time_caught_up_with_its_wall_time() -> None:
    worker: PlanWorker[str] = PlanWorker(2.0, "paced")
    worker.submit(0.0, lambda: time.sleep(0.3) or "path")
    t0 = time.perf_counter()
    assert worker.poll(0.1) is None  # 0.1 s of simulated time: it waited that long for the job
    assert 0.08 < time.perf_counter() - t0 < 0.25
    assert worker.poll(0.2) is None
    assert worker.poll(0.5) == "path"  # the job took 0.3 s: there by 0.5 s of simulated time
    assert worker.paced_wait_s > 0.2
    worker.close()


def test_a_planner_error_is_raised_not_swallowed() -> None:
    worker: PlanWorker[int] = PlanWorker(1.0, "thread")

    def broken() -> int:
        raise ValueError("bug")

    worker.submit(0.0, broken)
    with pytest.raises(ValueError, match="bug"):
        worker.wait()
    with pytest.raises(ValueError, match="mode"):
        PlanWorker(1.0, "process")
    worker.close()
