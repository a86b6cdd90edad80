"""Simulations run with the GIL released: threads run in parallel."""

from __future__ import annotations

import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import pytest

import stickslip

# About 0.4 s a run: long against thread start-up, short for a test.
SCENARIO = stickslip.Scenario.table1().update({"model": "compliant", "drive.cycles": 3000})


def steady_step(scenario) -> float:
    """A run in a worker process, returning little (a Report of 3000
    compliant cycles pickles to 47 MB)."""
    return stickslip.run(scenario).steady_step


def wall(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def one() -> float:
    return min(wall(lambda: stickslip.run(SCENARIO)) for _ in range(2))


def cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def two_threads() -> float:
    threads = [threading.Thread(target=stickslip.run, args=(SCENARIO,)) for _ in range(2)]

    def both():
        for t in threads:
            t.start()
        for t in threads:
            t.join()

    return wall(both)


def parallel(measure, attempts: int = 5):
    """`measure()` against one run, until two runs take less than 1.6 runs'
    time (serialised by the GIL they would take 2 x): a busy machine may
    slow an attempt, never a serialised pair below 2 x."""
    seen = []
    for _ in range(attempts):
        t1, t2 = one(), measure()
        seen.append((round(t2, 3), round(t1, 3)))
        if t2 < 1.6 * t1:
            return
    # Two processes share no GIL: if they cannot run two at once either,
    # the machine has no two free cores now (another job), and the test
    # can tell nothing.
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(steady_step, [SCENARIO, SCENARIO]))  # start the workers
        procs = min(
            wall(lambda: list(pool.map(steady_step, [SCENARIO, SCENARIO]))) for _ in range(2)
        )
    if procs >= 1.6 * one():
        pytest.skip(f"no two free cores: two processes took {procs:.3f} s, one run {one():.3f} s")
    pytest.fail(f"two runs in parallel, one run (s): {seen}; two processes {procs:.3f} s")


@pytest.mark.skipif(cores() < 2, reason="two threads in parallel need two cores")
def test_two_threads_take_about_the_time_of_one_run():
    parallel(two_threads)


@pytest.mark.skipif(cores() < 2, reason="two threads in parallel need two cores")
def test_a_thread_pool_runs_in_parallel():
    with ThreadPoolExecutor(2) as pool:
        parallel(lambda: wall(lambda: list(pool.map(stickslip.run, [SCENARIO, SCENARIO]))))


def test_two_runs_overlap_in_time():
    # Whatever the load and the cores: a run holding the GIL would keep
    # the other thread from even entering `run` until it returned.
    spans = [None, None]

    def timed(i):
        t = time.perf_counter()
        stickslip.run(SCENARIO)
        spans[i] = (t, time.perf_counter())

    threads = [threading.Thread(target=timed, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    (a0, a1), (b0, b1) = spans
    overlap = min(a1, b1) - max(a0, b0)
    assert overlap > 0.5 * min(a1 - a0, b1 - b0), spans


def test_python_runs_while_a_simulation_does():
    # Even on one core: a thread holding the GIL throughout would leave
    # the counter at (nearly) nothing.
    stop = threading.Event()
    count = [0]

    def spin():
        while not stop.is_set():
            count[0] += 1

    t = threading.Thread(target=spin)
    t.start()
    try:
        stickslip.run(SCENARIO)
    finally:
        stop.set()
        t.join()
    assert count[0] > 10_000, count[0]
