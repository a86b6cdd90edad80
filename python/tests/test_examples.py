"""The examples run: the notebook's figures, and the Dask sweep's rows
equal `sweep`'s (on a LocalCluster, where Dask is installed)."""

from __future__ import annotations

import importlib.util
import pickle
import subprocess
import sys

import pytest

import stickslip
from conftest import ROOT

EXAMPLES = ROOT / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_notebook_draws_fig4_and_fig8(tmp_path):
    pytest.importorskip("matplotlib", reason="matplotlib is not installed")
    env = {"MPLBACKEND": "Agg"}
    import os

    p = subprocess.run([sys.executable, str(EXAMPLES / "notebook.py"), str(tmp_path)],
                       capture_output=True, text=True, env={**os.environ, **env})
    assert p.returncode == 0, p.stderr
    for name in ("fig4.png", "fig8.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_tables_and_scenarios_cross_processes():
    s = stickslip.Scenario.table1().set("drive.cycles", 3)
    t = stickslip.sweep(s, {"masses.m1": [1e-3, 2e-3], "model": ["rigid", "compliant"]})
    back = pickle.loads(pickle.dumps(t))
    assert back == t and back.to_csv() == t.to_csv()
    assert stickslip.Table.concat([t, t]).to_csv().count("\n") == 9
    with pytest.raises(ValueError, match="different paths"):
        stickslip.Table.concat([t, stickslip.sweep(s, {"masses.m2": [1e-3]})])


def test_reports_cross_processes():
    s = stickslip.Scenario.table1().update({"model": "compliant", "drive.cycles": 3})
    r = stickslip.run(s, trajectory=True)
    back = pickle.loads(pickle.dumps(r))
    assert back == r and back.trajectory["x2"].tobytes() == r.trajectory["x2"].tobytes()
    plain = stickslip.run(s)
    assert pickle.loads(pickle.dumps(plain)).trajectory is None
    assert stickslip.Report.from_json(plain.to_json()).steady_step == plain.steady_step


def test_a_sweep_over_a_dask_local_cluster_is_sweeps():
    pytest.importorskip("dask", reason="dask is not installed")
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed")
    example = load("dask_sweep")
    scenario = stickslip.Scenario.prototype().set("drive.cycles", 5)
    params = {"masses.m1": [2e-3, 4e-3, 8e-3], "drive.amplitude": [60.0, 90.0]}
    directions = ["forward", "backward"]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            rows = example.dask_sweep(client, scenario, params, directions)
    expected = stickslip.sweep(scenario, params, directions=directions)
    assert rows == expected and len(rows) == 12
    assert rows.to_csv() == expected.to_csv()


TYPED_USE = '''
import stickslip
s: stickslip.Scenario = stickslip.Scenario({"model": "rigid"})
try:
    r = stickslip.run(s, trajectory=True, max_rows=1000)
except stickslip.TrajectoryTooLong as e:
    rows: int = e.max_rows
    cycle: int = e.cycle
    estimated: int | None = e.estimated_rows
    at: float | None = e.time
    kept: stickslip.Report | None = e.report
t = stickslip.sweep(s, {"masses.m1": [1e-3]}, jobs=2)
'''


def test_the_notebook_and_the_api_type_check(tmp_path):
    # The notebook indexed `Report.trajectory`, an Optional: mypy refused it.
    pytest.importorskip("matplotlib", reason="matplotlib is not installed")
    mypy = pytest.importorskip("mypy.api", reason="mypy is not installed")
    use = tmp_path / "typed_use.py"
    use.write_text(TYPED_USE)
    out, err, status = mypy.run(
        ["--cache-dir", str(tmp_path / "cache"), "--python-version", "3.10",
         str(EXAMPLES / "notebook.py"), str(use)]
    )
    assert status == 0, out + err
