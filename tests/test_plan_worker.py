"""The planning process: results later, never a wait in real time, deadlines, lock-step pacing."""

from __future__ import annotations

import time
from functools import partial

import pytest

from outcrop.flight.plan_worker import Abandoned, PlanWorker


def slow(seconds: float, value: str) -> str:
    time.sleep(seconds)
    return value


def broken() -> int:
    raise ValueError("bug")


def wait_for(worker: PlanWorker[str], now_s: float) -> str | Abandoned | None:
    deadline = time.perf_counter() + 30.0
    while (result := worker.poll(now_s)) is None and time.perf_counter() < deadline:
        time.sleep(0.01)
    return result


@pytest.fixture(scope="module", autouse=True)
def process_started() -> None:
    PlanWorker(1.0, "beside").start()  # spawned and imported once, before the timings


def test_inline_job_is_done_at_the_next_poll() -> None:
    worker: PlanWorker[int] = PlanWorker(1.0)
    worker.submit(0.0, lambda: 7)
    assert worker.poll(0.0) == 7
    assert worker.poll(0.05) is None and not worker.busy


def test_a_job_beside_the_loop_never_makes_the_poll_wait() -> None:
    worker: PlanWorker[str] = PlanWorker(5.0, "beside")
    worker.submit(0.0, partial(slow, 0.5, "path"))
    t0 = time.perf_counter()
    assert worker.poll(0.05) is None and worker.busy
    assert time.perf_counter() - t0 < 0.05  # the tick went on
    assert wait_for(worker, 0.1) == "path" and not worker.busy


def test_a_job_past_its_deadline_is_abandoned_once_and_its_result_dropped() -> None:
    worker: PlanWorker[str] = PlanWorker(0.2, "beside")
    worker.submit(1.0, partial(slow, 1.0, "late"))
    assert worker.poll(1.1) is None
    late = worker.poll(1.3)
    assert isinstance(late, Abandoned) and late.submitted_s == 1.0 and late.deadline_s == 0.2
    assert worker.n_abandoned == 1
    assert worker.poll(1.4) is None and worker.busy  # the process is still held
    with pytest.raises(RuntimeError):
        worker.submit(1.4, partial(slow, 0.0, "next"))
    deadline = time.perf_counter() + 30.0
    while worker.busy and time.perf_counter() < deadline:
        time.sleep(0.01)
    assert worker.poll(1.5) is None and not worker.busy  # "late" was dropped
    worker.submit(1.5, partial(slow, 0.0, "next"))
    assert wait_for(worker, 1.6) == "next" and worker.n_abandoned == 1


def test_paced_result_arrives_once_simulated_time_caught_up_with_its_wall_time() -> None:
    worker: PlanWorker[str] = PlanWorker(2.0, "paced")
    worker.submit(0.0, partial(slow, 0.3, "path"))
    t0 = time.perf_counter()
    assert worker.poll(0.1) is None  # 0.1 s of simulated time: it waited that long for the job
    assert 0.08 < time.perf_counter() - t0 < 0.25
    assert worker.poll(0.2) is None
    assert worker.poll(0.5) == "path"  # the job took 0.3 s: there by 0.5 s of simulated time
    assert worker.paced_wait_s > 0.2


def test_a_planner_error_is_raised_not_swallowed() -> None:
    worker: PlanWorker[int] = PlanWorker(1.0, "beside")
    worker.submit(0.0, broken)
    with pytest.raises(ValueError, match="bug"):
        worker.wait()
    with pytest.raises(ValueError, match="mode"):
        PlanWorker(1.0, "thread")
