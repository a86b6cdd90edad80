"""The dense trajectory `run(..., trajectory=True)` holds is capped
(`max_rows`, default the library's 2,000,000 rows, some 160 MB): past the
cap the run raises TrajectoryTooLong saying what to change, rather than
filling the memory (an exact compliant run at 0.1 Hz held 25M rows, 4.7 GB)."""

from __future__ import annotations

import pytest

import stickslip
from stickslip import Scenario, SimulationError, TrajectoryTooLong

DEFAULT_MAX_ROWS = 2_000_000


def compliant(cycles):
    return Scenario.table1().update({"model": "compliant", "drive.cycles": cycles})


def test_the_exception_is_exported_and_typed():
    assert "TrajectoryTooLong" in stickslip.__all__
    assert issubclass(TrajectoryTooLong, SimulationError)
    assert issubclass(TrajectoryTooLong, RuntimeError)
    assert stickslip.TrajectoryTooLong is stickslip._stickslip.TrajectoryTooLong
    assert "max_rows" in (TrajectoryTooLong.__doc__ or "")
    assert "max_rows" in (stickslip.run.__doc__ or "")


def test_a_small_cap_raises_with_where_and_what_to_change():
    s = compliant(5)
    whole = stickslip.run(s, trajectory=True)
    n = len(whole.trajectory)
    assert n > 100
    # The cap holds exactly max_rows rows: n fit in n, not in n - 1.
    held = stickslip.run(s, trajectory=True, max_rows=n).trajectory
    assert held["x2"].tobytes() == whole.trajectory["x2"].tobytes()
    with pytest.raises(TrajectoryTooLong) as e:
        stickslip.run(s, trajectory=True, max_rows=n - 1)
    err = e.value
    assert err.kind == "trajectory_too_long"
    assert err.max_rows == n - 1
    assert err.time == whole.trajectory["t"][n - 1]
    assert err.cycle == 4  # the last row: the first 4 cycles fit whole
    assert err.estimated_rows == pytest.approx(n, rel=0.01)
    assert err.mode is None and err.state is None
    # The run itself finished: its report is kept, without the trajectory.
    assert err.report.trajectory is None
    assert err.report.steady_step == whole.steady_step
    message = str(err)
    assert f"max_rows = {n - 1}" in message
    assert 'set("drive.cycles", 4)' in message
    assert "trajectory=False" in message and "--trajectory" in message


def test_a_cap_inside_the_first_cycle_says_so():
    with pytest.raises(TrajectoryTooLong) as e:
        stickslip.run(compliant(2), trajectory=True, max_rows=50)
    err = e.value
    assert err.cycle == 0 and err.max_rows == 50
    assert "first cycle" in str(err) and "drive.frequency" in str(err)
    assert "drive.cycles\", 0" not in str(err)


def test_bad_caps_are_refused():
    s = compliant(1)
    for bad in (0, -5):
        with pytest.raises(ValueError, match="max_rows"):
            stickslip.run(s, trajectory=True, max_rows=bad)
    with pytest.raises(TypeError):
        stickslip.run(s, trajectory=True, max_rows=1.5)
    with pytest.raises(TypeError):
        stickslip.run(s, True, 10)  # keyword only


def test_the_default_cap_holds_table1():
    s = Scenario.table1()
    r = stickslip.run(s, trajectory=True)
    assert 0 < len(r.trajectory) < DEFAULT_MAX_ROWS
    held = stickslip.run(s, trajectory=True, max_rows=DEFAULT_MAX_ROWS).trajectory
    assert held["x2"].tobytes() == r.trajectory["x2"].tobytes()
    assert stickslip.run(s).steady_step == r.steady_step


def test_check_beyond_its_cap_is_a_trajectory_too_long():
    # check holds the whole trajectory (the library's MAX_ROWS): 10 s
    # cycles of the exact compliant engine write more rows than that in
    # the first one. It was a bare RuntimeError.
    s = Scenario.table1().update(
        {"model": "compliant", "solver.engine": "exact", "drive.frequency": 0.1,
         "drive.cycles": 1}
    )
    with pytest.raises(TrajectoryTooLong) as e:
        stickslip.check(s)
    err = e.value
    assert err.max_rows == DEFAULT_MAX_ROWS and err.cycle == 0
    assert err.estimated_rows is None and err.report is None
    assert "2000000 rows" in str(err) and "first cycle" in str(err)
    assert "drive.cycles=0" not in str(err)
