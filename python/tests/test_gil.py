"""Simulations run with the GIL released: threads run in parallel."""

from __future__ import annotations

import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

import stickslip

# About 0.4 s a run: long against thread start-up, short for a test.
SCENARIO = stickslip.Scenario.table1().update({"model": "compliant", "drive.cycles": 3000})


def wall(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def one() -> float:
    return min(wall(lambda: stickslip.run(SCENARIO)) for _ in range(2))


def cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


@pytest.mark.skipif(cores() < 2, reason="two threads in parallel need two cores")
def test_two_threads_take_about_the_time_of_one_run():
    t1 = one()
    threads = [threading.Thread(target=stickslip.run, args=(SCENARIO,)) for _ in range(2)]

    def both():
        for t in threads:
            t.start()
        for t in threads:
            t.join()

    t2 = wall(both)
    for _ in range(2):  # a busy machine may slow one attempt: the best of three
        if t2 < 1.6 * t1:
            break
        threads = [threading.Thread(target=stickslip.run, args=(SCENARIO,)) for _ in range(2)]
        t2 = min(t2, wall(both))
    # Serialised by the GIL they would take 2 x t1.
    assert t2 < 1.6 * t1, f"two threads {t2:.3f} s, one run {t1:.3f} s"


@pytest.mark.skipif(cores() < 2, reason="two threads in parallel need two cores")
def test_a_thread_pool_runs_in_parallel():
    t1 = one()
    with ThreadPoolExecutor(2) as pool:
        t2 = min(
            wall(lambda: list(pool.map(stickslip.run, [SCENARIO, SCENARIO]))) for _ in range(2)
        )
    assert t2 < 1.6 * t1, f"pool of two {t2:.3f} s, one run {t1:.3f} s"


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
