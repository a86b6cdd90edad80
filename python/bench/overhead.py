"""The call overhead of `stickslip.run` beyond the simulation: a 1-cycle
Table 1 run from Python in a tight loop against the same through the Rust
library (`python/examples/run_loop.rs`), best of five loops each.

    python python/bench/overhead.py [CYCLES] [RUNS]
"""
import pathlib
import subprocess
import sys
import time

import stickslip

cycles = int(sys.argv[1]) if len(sys.argv) > 1 else 1
runs = int(sys.argv[2]) if len(sys.argv) > 2 else 20_000
here = pathlib.Path(__file__).resolve().parents[1]

scenario = stickslip.Scenario.table1().set("drive.cycles", cycles)
run = stickslip.run
for _ in range(runs // 10):
    run(scenario)
best = float("inf")
for _ in range(5):
    t = time.perf_counter()
    for _ in range(runs):
        run(scenario)
    best = min(best, (time.perf_counter() - t) / runs)
py_us = best * 1e6

rust = subprocess.run(
    ["cargo", "run", "--release", "--quiet", "--example", "run_loop", "--", str(cycles), str(runs)],
    cwd=here, capture_output=True, text=True, check=True,
)
rust_us = float(rust.stdout.strip())
print(f"{cycles}-cycle run: Python {py_us:.2f} us, Rust {rust_us:.2f} us, "
      f"overhead {py_us - rust_us:.2f} us a call")
