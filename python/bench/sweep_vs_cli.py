"""A Python sweep against the CLI's on the same grid, side by side: the
prototype over m1 (2 to 16 g, 15 values), both directions, one thread per
core; alternating, best of five each. The rows are the same bytes.

    python python/bench/sweep_vs_cli.py [CYCLES]
"""
import pathlib
import subprocess
import sys
import tempfile
import time

import stickslip

cycles = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
root = pathlib.Path(__file__).resolve().parents[2]
cli = root / "target" / "release" / "stickslip"
values = "2e-3:16e-3:15"
scenario = stickslip.Scenario.from_file(root / "fixtures" / "prototype.json").set("drive.cycles", cycles)

best_cli = best_py = float("inf")
with tempfile.TemporaryDirectory() as d:
    out = pathlib.Path(d) / "sweep.csv"
    for _ in range(5):
        t = time.perf_counter()
        subprocess.run([str(cli), "sweep", str(root / "fixtures" / "prototype.json"), "--quiet",
                        "--set", f"drive.cycles={cycles}", "--param", f"masses.m1={values}",
                        "--directions", "forward,backward", "--out", str(out)], check=True)
        best_cli = min(best_cli, time.perf_counter() - t)
        t = time.perf_counter()
        rows = stickslip.sweep(scenario, {"masses.m1": values}, directions="forward,backward")
        best_py = min(best_py, time.perf_counter() - t)
    assert rows.to_csv() == out.read_text(), "the rows differ"
print(f"sweep of {len(rows)} rows x {cycles} cycles: CLI {best_cli:.3f} s, Python {best_py:.3f} s, "
      f"Python / CLI = {best_py / best_cli:.3f} (rows identical)")
