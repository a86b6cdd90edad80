"""The studies from Python give the CLI's rows, byte for byte."""

from __future__ import annotations

import numpy as np

import stickslip
from conftest import run_cli

def g(x: float) -> str:
    """A number as the CLI prints it (Rust's shortest `{:e}`, `e0` dropped)."""
    m, e = np.format_float_scientific(x, unique=True, trim="-").split("e")
    return f"{m}e{int(e)}".replace("e0", "")


BASE = stickslip.Scenario.table1().set("drive.cycles", 5)


def test_sweep_is_the_clis_csv(cli, tmp_path):
    out = tmp_path / "sweep.csv"
    run_cli(cli, "sweep", "--quiet", "--set", "drive.cycles=5",
            "--param", "masses.m1=1e-3:4e-3:4", "--param", "model=rigid,compliant",
            "--directions", "forward,backward", "--out", str(out))
    t = stickslip.sweep(BASE, {"masses.m1": "1e-3:4e-3:4", "model": "rigid,compliant"},
                        directions="forward,backward")
    assert t.to_csv() == out.read_text()
    # The same grid as Python values: the same numbers, bit for bit.
    u = stickslip.sweep(BASE, {"masses.m1": [1e-3, 2e-3, 3e-3, 4e-3],
                               "model": ["rigid", "compliant"]},
                        directions=["forward", "backward"], jobs=1)
    assert u.to_csv() == t.to_csv()
    for name in ("steady_step", "steady_velocity", "mean_velocity", "events_per_cycle"):
        assert u[name].tobytes() == t[name].tobytes()


def test_sweep_with_zip_and_a_failed_point_is_the_clis(cli, tmp_path):
    out = tmp_path / "zip.csv"
    run_cli(cli, "sweep", "--quiet", "--set", "drive.cycles=5", "--zip",
            "--param", "masses.m1=1e-3,2e-3", "--param", "solver.max_steps=50,100000",
            "--out", str(out))
    t = stickslip.sweep(BASE, {"masses.m1": ["1e-3", "2e-3"], "solver.max_steps": [50, 100000]},
                        zip=True)
    assert t.to_csv() == out.read_text()
    assert t.failed == 1


def test_thrust_is_the_clis(cli, tmp_path):
    out = tmp_path / "thrust.csv"
    p = run_cli(cli, "thrust", "--set", "drive.cycles=5", "--points", "4", "--tol", "1e-4",
                "--directions", "forward,backward", "--out", str(out))
    r = stickslip.thrust(BASE, points=4, tol=1e-4, directions="forward,backward")
    assert r.rows.to_csv() == out.read_text()
    assert [s.direction for s in r.stalls] == ["forward", "backward"]
    lines = p.stdout.splitlines()
    assert len(lines) == 2
    for stall, line in zip(r.stalls, lines):
        lo, hi = stall.bracket
        assert line.startswith(f"{stall.direction}: stall force {g(stall.force)} N "
                               f"in [{g(lo)}, {g(hi)}] N"), line
        assert f"{stall.runs} runs" in line


def test_response_is_the_clis(cli, tmp_path):
    out = tmp_path / "response.csv"
    p = run_cli(cli, "response", "--set", "drive.cycles=5", "--frequency", "500,1000,2000",
                "--amplitude", "100:150:2", "--threshold", "--tol", "1e-3",
                "--out", str(out))
    r = stickslip.response(BASE, frequency=[500, 1000, 2000], amplitude="100:150:2",
                           threshold=True, tol=1e-3)
    assert r.rows.to_csv() == out.read_text()
    assert len(r.thresholds) == 1 and f"{r.thresholds[0].runs} runs" in p.stdout
    v = r.rows["steady_velocity"]
    assert v.dtype == np.float64 and len(v) == 6


def test_check_and_compare_agree_with_the_cli(cli, tmp_path):
    s = BASE.set("model", "compliant")
    c = stickslip.check(s)
    assert c.holds and not c.failed and c.line("momentum")["status"] == "ok"
    report, traj = tmp_path / "r.json", tmp_path / "t.csv"
    run_cli(cli, "run", "--quiet", "--set", "drive.cycles=5", "--set", "model=compliant",
            "--out", str(report), "--trajectory", str(traj))
    assert stickslip.check(s, report, traj).holds
    assert stickslip.check(s, stickslip.run(s, trajectory=True)).holds
    exact = stickslip.run(s.set("solver.engine", "exact"))
    cmp = stickslip.compare(report, exact)
    assert cmp.within and cmp.reference_cycles == 5 and len(cmp.matched) > 0
    assert cmp.tolerances["event_tol"] == 1e-9
