"""The numbers from Python are the CLI's, bit for bit."""

from __future__ import annotations

import json

import pytest

import stickslip
from conftest import run_cli


def cli_report(cli, tmp_path, *sets: str) -> dict:
    out = tmp_path / "report.json"
    args = ["run", "--quiet", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    run_cli(cli, *args)
    # Python's float() reads the shortest round-trip digits back exactly.
    return json.loads(out.read_text())


def test_table1_steady_step_is_the_clis_bit_for_bit(cli, tmp_path):
    ref = cli_report(cli, tmp_path)
    r = stickslip.run(stickslip.Scenario.table1())
    assert r.steady_step.hex() == float(ref["steady_step"]).hex()
    assert r.steady_velocity.hex() == float(ref["steady_velocity"]).hex()
    assert r.mean_velocity.hex() == float(ref["mean_velocity"]).hex()
    assert r.settled == ref["settled"]
    assert r.transient_cycles == ref["transient_cycles"]
    steps = r.cycles["step"]
    assert [s.hex() for s in steps.tolist()] == [
        float(c["step"]).hex() for c in ref["cycles"]
    ]
    assert r.events["t"].tolist() == [e["t"] for e in ref["events"]]
    assert r.events["kind"].tolist() == [e["kind"] for e in ref["events"]]


@pytest.mark.parametrize(
    "sets",
    [
        ("model=compliant", "drive.cycles=20"),
        ("model=compliant", "solver.engine=exact", "drive.cycles=5"),
        ("drive.direction=backward", "drive.rise_fraction=0.1"),
    ],
)
def test_other_scenarios_are_the_clis_bit_for_bit(cli, tmp_path, sets):
    ref = cli_report(cli, tmp_path, *sets)
    s = stickslip.Scenario.table1().update(dict(x.split("=", 1) for x in sets))
    r = stickslip.run(s)
    assert r.steady_step.hex() == float(ref["steady_step"]).hex()
    assert r.mean_velocity.hex() == float(ref["mean_velocity"]).hex()
    assert r.events["x2"].tolist() == [e["x2"] for e in ref["events"]]


def test_the_trajectory_is_the_clis_csv(cli, tmp_path):
    out, traj = tmp_path / "r.json", tmp_path / "t.csv"
    run_cli(cli, "run", "--quiet", "--set", "drive.cycles=2", "--out", str(out),
            "--trajectory", str(traj))
    lines = traj.read_text().splitlines()
    r = stickslip.run(stickslip.Scenario.table1().set("drive.cycles", 2), trajectory=True)
    t = r.trajectory
    assert lines[0].split(",") == list(t.keys())
    assert len(lines) - 1 == len(t)
    for i in (0, 1, len(t) // 2, len(t) - 1):
        fields = lines[i + 1].split(",")
        for name, text in zip(list(t.keys())[:-1], fields[:-1]):
            assert float(t[name][i]).hex() == float(text).hex(), (i, name)
        assert t["mode"][i] == fields[-1]


def test_a_report_written_from_python_is_the_clis_to_compare(cli, tmp_path):
    out = tmp_path / "cli.json"
    run_cli(cli, "run", "--quiet", "--out", str(out))
    mine = tmp_path / "py.json"
    stickslip.run(stickslip.Scenario.table1()).write(mine)
    run_cli(cli, "compare", str(out), str(mine), "--step-rtol", "0", "--event-tol", "0")
    c = stickslip.compare(out, stickslip.run(stickslip.Scenario.table1()),
                          event_tol=0, step_rtol=0)
    assert c.within and c.max_event_dt == 0.0
