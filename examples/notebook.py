"""The paper's Fig. 4 and Fig. 8 from Python: `python examples/notebook.py [DIR]`
writes fig4.png and fig8.png (cell by cell, it is a notebook's)."""
import sys

import matplotlib.pyplot as plt
import stickslip

out = sys.argv[1] if len(sys.argv) > 1 else "."

# Fig. 4: Table 1, three cycles: displacement and velocity of PZT, inertial mass, slider.
t = stickslip.run(stickslip.Scenario.table1().set("drive.cycles", 3), trajectory=True).trajectory
assert t is not None  # a Report's trajectory is Optional: None without trajectory=True
fig, (x, v) = plt.subplots(2, sharex=True)
for c in ("xp", "x1", "x2"): x.plot(t["t"] * 1e3, t[c] * 1e6, label=c)
for c in ("v1", "v2"): v.plot(t["t"] * 1e3, t[c], label=c)
x.set(ylabel="displacement (um)"), v.set(xlabel="t (ms)", ylabel="velocity (m/s)"), x.legend(), v.legend()
fig.savefig(f"{out}/fig4.png")

# Fig. 8: steady velocity against m1 (the prototype, 1 kHz, 90 V), forward and backward.
rows = stickslip.sweep(stickslip.Scenario.prototype().set("drive.cycles", 20),
                       {"masses.m1": "2e-3:16e-3:15"}, directions="forward,backward").columns
fig, ax = plt.subplots()
for d in ("forward", "backward"):
    r = rows.where(rows["direction"] == d)
    ax.plot(r["masses.m1"] * 1e3, abs(r["steady_velocity"]) * 1e3, "o-", label=d)
ax.set(xlabel="m1 (g)", ylabel="|steady velocity| (mm/s)", title="Fig. 8"), ax.legend()
fig.savefig(f"{out}/fig8.png")
