"""Every error path raises the right exception, naming the field."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import stickslip
from stickslip import Scenario, ScenarioError, SimulationError


def raises_on(field, fn, *args, **kwargs):
    with pytest.raises(ScenarioError) as e:
        fn(*args, **kwargs)
    assert isinstance(e.value, ValueError)
    assert e.value.field == field, (e.value, e.value.field)
    if field is not None:
        assert field in str(e.value)
    return e.value


def test_scenario_errors_name_the_field():
    raises_on("masses.m1", Scenario.from_dict, {"model": "rigid", "masses": {"m1": -1}})
    raises_on("masses.m1", Scenario, {"model": "rigid", "masses": {"m1": -1}})
    e = raises_on("drive.cycles", Scenario.from_dict, {"model": "rigid", "drive": {"cycles": "x"}})
    assert "drive.cycles" in str(e)
    raises_on("masses.m3", Scenario.from_dict, {"model": "rigid", "masses": {"m3": 1}})
    raises_on("model", Scenario.from_dict, {"model": "floppy"})
    e = raises_on(None, Scenario.from_dict, {"masses": {"m1": 1e-3}})
    assert "missing field `model`" in str(e)
    raises_on("drive.frequency", Scenario.table1().set, "drive.frequency", 0)
    raises_on("drive.shape", Scenario.table1().set, "drive.shape", "square")
    raises_on("masses.mass", Scenario.table1().set, "masses.mass", 1)
    raises_on("friction.mu_static", Scenario.table1().update,
              {"friction.mu_static": 0.1, "friction.mu_kinetic": 0.2})


def test_malformed_and_missing_files(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"model": "rigid",')
    e = raises_on(None, Scenario.from_file, bad)
    assert "bad.json" in str(e) and "line" in str(e)
    e = raises_on(None, Scenario, tmp_path / "missing.json")
    assert "missing.json" in str(e)
    with pytest.raises(ScenarioError):
        Scenario.from_json("[1, 2]")
    with pytest.raises(TypeError):
        Scenario(42)
    with pytest.raises(KeyError, match="drive.speed"):
        Scenario.table1()["drive.speed"]


def test_simulation_errors_say_where():
    s = Scenario.table1().set("solver.max_steps", 50)
    with pytest.raises(SimulationError) as e:
        stickslip.run(s)
    err = e.value
    assert isinstance(err, RuntimeError)
    assert err.kind == "too_many_steps"
    assert err.time == pytest.approx(2e-3)
    assert err.mode == "slip_forward"
    assert set(err.state) == {"x1", "v1", "x2", "v2"}
    assert "solver.max_steps" in str(err)


def test_a_refusal_before_the_run_has_no_point():
    s = Scenario.table1().update(
        {"model": "compliant", "solver.engine": "exact", "solver.max_steps": 100}
    )
    with pytest.raises(SimulationError) as e:
        stickslip.run(s)
    assert e.value.kind == "work_estimate"
    assert e.value.time is None and e.value.mode is None and e.value.state is None
    assert "solver.max_steps" in str(e.value)


def test_sweep_errors():
    s = Scenario.table1()
    raises_on("masses.m1", stickslip.sweep, s, {"masses.m1": [-1, 1e-3]})
    raises_on("masses.mx", stickslip.sweep, s, {"masses.mx": [1]})
    with pytest.raises(ValueError, match="no values"):
        stickslip.sweep(s, {"masses.m1": []})
    with pytest.raises(ValueError, match="directions"):
        stickslip.sweep(s, {"drive.direction": ["forward"]})
    with pytest.raises(ValueError, match="twice"):
        stickslip.sweep(s, {"masses.m1": [1e-3, 1e-3]})
    with pytest.raises(ValueError, match="zip"):
        stickslip.sweep(s, {"masses.m1": [1e-3, 2e-3], "masses.m2": [1e-3]}, zip=True)
    with pytest.raises(ValueError, match="start:stop:count"):
        stickslip.sweep(s, {"masses.m1": "1:2"})
    with pytest.raises(ValueError, match="directions: `sideways`"):
        stickslip.sweep(s, None, directions="sideways")
    with pytest.raises(ValueError, match="jobs"):
        stickslip.sweep(s, {"masses.m1": [1e-3]}, jobs=0)


def test_a_failed_point_is_a_row_not_an_exception():
    s = Scenario.table1().set("drive.cycles", 5)
    t = stickslip.sweep(s, {"solver.max_steps": [50, 100000]})
    assert t.failed == 1
    assert "too many steps" in t["error"][0] and t["error"][1] == ""
    assert t["steady_step"][0] != t["steady_step"][0]  # NaN
    assert t["transient_cycles"][0] == -1 and not t["settled"][0]


def test_study_option_errors_name_the_option():
    s = Scenario.table1().set("drive.cycles", 3)
    with pytest.raises(ValueError, match="tol"):
        stickslip.thrust(s, tol=2)
    with pytest.raises(ValueError, match="points"):
        stickslip.thrust(s, points=1)
    with pytest.raises(ValueError, match="max_cycles"):
        stickslip.thrust(s, max_cycles=0)
    with pytest.raises(ValueError, match="nothing to do"):
        stickslip.response(s)
    raises_on("drive.frequency", stickslip.response, s, frequency=[-1.0])
    with pytest.raises(ValueError, match="frequency"):
        stickslip.response(s, frequency="a,b")


def test_verification_errors(tmp_path):
    s = Scenario.table1().set("drive.cycles", 3)
    r = stickslip.run(s)
    with pytest.raises(ValueError, match="event_tol"):
        stickslip.compare(r, r, event_tol=-1)
    with pytest.raises(ValueError, match="step_rtol"):
        stickslip.compare(r, r, step_rtol=float("nan"))
    with pytest.raises(ValueError, match="event_tol"):
        stickslip.compare(r, r, event_tol=1.0)
    with pytest.raises(ValueError, match="trajectory"):
        stickslip.check(s, r)
    with pytest.raises(ValueError, match="another run"):
        stickslip.check(s.set("drive.cycles", 4), stickslip.run(s, trajectory=True))
    with pytest.raises(ValueError, match="cannot read"):
        stickslip.read_report(tmp_path / "none.json")
    with pytest.raises(TypeError):
        stickslip.compare(r, 3)
    with pytest.raises(AttributeError, match="trajectory=True"):
        r.write(tmp_path / "r.json", tmp_path / "t.csv")


def test_to_pandas_without_pandas_says_so(monkeypatch):
    r = stickslip.run(Scenario.table1().set("drive.cycles", 2))
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="pip install pandas"):
        r.cycles.to_pandas()


def test_study_run_and_search_errors():
    s = Scenario.table1().set("drive.cycles", 3)
    with pytest.raises(stickslip.StudyError, match="slips with no drive"):
        stickslip.response(s.set("environment.incline", 1.0), threshold=True)
    with pytest.raises(SimulationError) as e:
        stickslip.thrust(s.set("solver.max_steps", 20))
    # The failed point is named, and where its run stopped is kept.
    assert str(e.value).startswith("environment.load = 0.0: too many steps")
    assert e.value.kind == "too_many_steps" and e.value.time > 0 and e.value.mode
    with pytest.raises(SimulationError, match="too many steps") as e:
        stickslip.check(s.set("solver.max_steps", 20))
    assert e.value.state is not None


NON_FINITE = (float("nan"), float("inf"), -float("inf"), np.float64("nan"), np.float32("inf"))


@pytest.mark.parametrize("v", NON_FINITE, ids=repr)
def test_non_finite_values_are_refused_naming_the_field(v):
    # JSON has no NaN or infinity: a set() of one read as the string "nan"
    # ("invalid type: string"), a dict's as malformed JSON naming no field.
    s = Scenario.table1()
    assert "finite" in str(raises_on("masses.m1", s.set, "masses.m1", v))
    e = raises_on("drive.amplitude", s.update, {"drive.cycles": 3, "drive.amplitude": v})
    assert "finite" in str(e)
    d = s.to_dict()
    d["masses"]["m1"] = v
    assert "finite" in str(raises_on("masses.m1", Scenario, d))
    assert "finite" in str(raises_on("masses.m1", Scenario.from_dict, d))
    raises_on("masses.m1", stickslip.sweep, s.set("drive.cycles", 2), {"masses.m1": [1e-3, v]})


def test_finite_numbers_still_set():
    s = Scenario.table1()
    assert s.set("masses.m1", np.float32(0.5))["masses.m1"] == 0.5
    d = s.to_dict()
    d["masses"]["m1"] = np.float64(2e-3)
    assert Scenario(d)["masses.m1"] == 2e-3


@pytest.mark.parametrize("jobs", [0, -1, -8, 1.5, 2.0, "2", True, [2]], ids=repr)
def test_bad_jobs_are_value_errors(jobs):
    s = Scenario.table1().set("drive.cycles", 2)
    with pytest.raises(ValueError, match=r"^jobs = .*: the threads to run on, an int >= 1"):
        stickslip.sweep(s, {"masses.m1": [1e-3]}, jobs=jobs)


def test_good_jobs_run():
    s = Scenario.table1().set("drive.cycles", 2)
    t = stickslip.sweep(s, {"masses.m1": [1e-3, 2e-3]})
    for jobs in (1, 3, np.int64(2), None):
        assert stickslip.sweep(s, {"masses.m1": [1e-3, 2e-3]}, jobs=jobs) == t
