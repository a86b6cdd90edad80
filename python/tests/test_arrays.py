"""Arrays have the documented dtypes and lengths; scenarios round-trip."""

from __future__ import annotations

import copy
import json
import pickle
import pydoc

import numpy as np
import pytest

import stickslip
from stickslip import Scenario

MODES = {"stick", "slip_forward", "slip_backward"}
KINDS = {"impulse", "stick_to_slip", "slip_to_stick", "reversal"}


def dtypes(c):
    return {k: v.dtype.str[1:] if v.dtype.kind == "U" else str(v.dtype) for k, v in c.items()}


def test_report_columns():
    s = Scenario.table1().update({"model": "compliant", "drive.cycles": 7})
    r = stickslip.run(s, trajectory=True)
    assert r.cycle_count == 7 == len(r.cycles)
    assert dtypes(r.cycles) == {
        "index": "int64", "t_start": "float64", "x2_start": "float64", "step": "float64",
    }
    assert r.cycles["index"].tolist() == list(range(7))
    assert r.cycles["step"][-1] == r.steady_step
    assert len(r.events) == r.stats["events"] > 0
    assert dtypes(r.events) == {
        "t": "float64", "cycle": "int64", "t_cycle": "float64", "kind": "U13",
        "mode": "U13", "x1": "float64", "v1": "float64", "x2": "float64", "v2": "float64",
    }
    assert set(r.events["kind"].tolist()) <= KINDS
    assert set(r.events["mode"].tolist()) <= MODES
    assert np.all(np.diff(r.events["t"]) > 0)
    t = r.trajectory
    assert list(t) == ["t", "u", "V", "xp", "x1", "x2", "v1", "v2", "mode"]
    assert all(len(v) == len(t) for v in t.values()) and len(t) > 100
    assert {k for k, v in dtypes(t).items() if v == "float64"} == set(t) - {"mode"}
    assert dtypes(t)["mode"] == "U13" and set(t["mode"].tolist()) <= MODES
    assert np.all(np.diff(t["t"]) >= 0)
    assert t["t"][-1] == pytest.approx(7 * s.period)
    # The masks and the columns plot directly.
    stick = t.where(t["mode"] == "stick")
    assert np.all(stick["v2"] == 0.0)
    assert r.final_mode in MODES and set(r.final_state) == {"x1", "v1", "x2", "v2"}
    assert stickslip.run(s).trajectory is None
    assert r.cycles["step"] is r.cycles["step"]  # built once


def test_pandas_frames():
    pd = pytest.importorskip("pandas")
    r = stickslip.run(Scenario.table1().set("drive.cycles", 3), trajectory=True)
    frames = r.to_pandas()
    assert set(frames) == {"cycles", "events", "trajectory"}
    ev = frames["events"]
    assert len(ev) == len(r.events) and isinstance(ev["kind"].dtype, pd.CategoricalDtype)
    assert ev["t"].dtype == np.float64
    t = stickslip.sweep(Scenario.table1().set("drive.cycles", 3), {"masses.m1": [1e-3, 2e-3]})
    df = t.to_pandas()
    assert list(df.columns) == t.keys() and len(df) == 2


def test_table_columns():
    s = Scenario.table1().set("drive.cycles", 3)
    t = stickslip.sweep(
        s, {"masses.m1": [1e-3, 2e-3], "model": ["rigid", "compliant"], "drive.cycles": [3, 4]},
        directions=["forward", "backward"],
    )
    assert len(t) == 16
    assert dtypes(t.columns) == {
        "masses.m1": "float64", "model": "U9", "drive.cycles": "int64", "direction": "U8",
        "steady_step": "float64", "steady_velocity": "float64", "mean_velocity": "float64",
        "settled": "bool", "transient_cycles": "int64", "events_per_cycle": "float64",
        "error": "U1",
    }
    assert t["direction"].tolist()[:2] == ["forward", "backward"]
    assert t["model"].tolist()[:4] == ["rigid"] * 4
    assert t.keys() == list(t.columns)
    one = stickslip.sweep(s, {"masses.m1": 2e-3})  # one value, one point
    assert len(one) == 1 and one["masses.m1"][0] == 2e-3
    with pytest.raises(KeyError, match="no such column"):
        t["velocity"]


def test_scenario_round_trips():
    s = Scenario.table1().set("drive.cycles", 12)
    assert Scenario.from_dict(s.to_dict()) == s
    assert Scenario.from_json(s.to_json()) == s
    assert pickle.loads(pickle.dumps(s)) == s
    assert copy.deepcopy(s) == s
    assert s["drive.cycles"] == 12 and s.cycles == 12
    assert Scenario.table1()["drive.cycles"] != 12  # set returns a new scenario
    assert s.set("drive.direction", "backward").direction == "backward"
    assert s.set("drive.cycles", "20").cycles == 20  # a str as --set reads it
    assert s.set("drive.cycles", np.int64(21)).cycles == 21
    assert s.set("masses.m1", np.float64(2e-3))["masses.m1"] == 2e-3
    assert Scenario() == Scenario.table1()
    p = Scenario.prototype()
    assert p["masses.m1"] == 4.18e-3 and p["drive.amplitude"] == 90.0
    assert "rigid" in repr(s) and "12 cycles" in repr(s)


def every_table(r, t):
    return {"cycles": r.cycles, "events": r.events, "trajectory": r.trajectory,
            "sweep": t.columns}


def test_columns_are_read_only():
    s = Scenario.table1().update({"model": "compliant", "drive.cycles": 3})
    r = stickslip.run(s, trajectory=True)
    t = stickslip.sweep(s, {"masses.m1": [1e-3, 2e-3]})
    for table, cols in every_table(r, t).items():
        for name, a in cols.items():
            assert len(a) > 0 and not a.flags.writeable, (table, name)
            with pytest.raises(ValueError, match="read-only"):
                a[0] = a[-1]
    with pytest.raises(ValueError, match="read-only"):
        t["steady_step"][:] = 0.0
    with pytest.raises(ValueError, match="read-only"):
        r.cycles["step"] *= 2
    # What is taken from them is the user's: copies, masks, frames.
    step = np.array(r.cycles["step"])
    step[0] = 1.0
    assert r.cycles["step"][0] != 1.0
    stick = r.trajectory.where(r.trajectory["mode"] == "stick")
    stick["x2"][:] = 0.0


def test_columns_are_not_shared_between_calls():
    r = stickslip.run(Scenario.table1().set("drive.cycles", 3))
    first = r.cycles
    steps = first["step"].copy()
    first["step"] = np.zeros(3)
    del first["index"]
    again = r.cycles
    assert again is not first and list(again) == ["index", "t_start", "x2_start", "step"]
    assert np.array_equal(again["step"], steps)
    t = stickslip.sweep(Scenario.table1().set("drive.cycles", 2), {"masses.m1": [1e-3]})
    t.columns.pop("steady_step")
    assert "steady_step" in t.columns and t["steady_step"][0] == t.columns["steady_step"][0]


def test_frames_of_read_only_columns_are_writable():
    pytest.importorskip("pandas")
    r = stickslip.run(Scenario.table1().set("drive.cycles", 3))
    steps = r.cycles["step"].copy()
    df = r.to_pandas()["cycles"]
    df.loc[0, "step"] = 1.0
    df["step"] *= 2
    assert df["step"][0] == 2.0
    assert np.array_equal(r.cycles["step"], steps)


def test_reports_of_one_scenario_are_equal():
    # wall_time_s is the one field that varies between runs: not compared.
    s = Scenario.table1().set("drive.cycles", 3)
    a = stickslip.run(s)
    b = stickslip.run(s)
    assert a == b and not (a != b)
    d = json.loads(a.to_json())
    d["stats"]["wall_time_s"] = a.stats["wall_time_s"] + 1.0
    later = stickslip.Report.from_json(json.dumps(d))
    assert later == a and later.stats["wall_time_s"] != a.stats["wall_time_s"]
    d["stats"]["events"] += 1
    assert stickslip.Report.from_json(json.dumps(d)) != a
    d = json.loads(a.to_json())
    d["steady_step"] = a.steady_step * (1 + 1e-15)
    assert stickslip.Report.from_json(json.dumps(d)) != a
    c = Scenario.table1().update({"model": "compliant", "drive.cycles": 3})
    assert stickslip.run(c, trajectory=True) == stickslip.run(c, trajectory=True)
    assert stickslip.run(c, trajectory=True) != stickslip.run(c)
    assert a != stickslip.run(s.set("drive.cycles", 4)) and a != "a report"


def test_help_of_scenario_says_what_source_takes():
    doc = Scenario.__doc__ or ""
    for said in ("source", "dict", "os.PathLike", "None", "table1", "ScenarioError"):
        assert said in doc, said
    assert "os.PathLike" in pydoc.render_doc(Scenario, renderer=pydoc.plaintext)
