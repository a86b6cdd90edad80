"""A sweep spread over a Dask cluster: one task per grid point, the rows
joined in grid order -- the same rows as `stickslip.sweep` on one machine.

    python examples/dask_sweep.py                 # a LocalCluster of processes
    python examples/dask_sweep.py tcp://host:8786 # a running scheduler

A Scenario and a Table pickle (as JSON and as their CSV, which holds every
number exactly), so tasks and results cross processes and machines.
"""
from __future__ import annotations

import itertools
import sys
from typing import Any, Mapping, Optional, Sequence

import stickslip


def grid_points(params: Mapping[str, Sequence[Any]]) -> list:
    """The points of a grid in `sweep`'s order: the first path outermost."""
    paths = list(params)
    return [dict(zip(paths, values)) for values in itertools.product(*params.values())]


def dask_sweep(client, scenario: stickslip.Scenario, params: Mapping[str, Sequence[Any]],
               directions: Optional[Sequence[str]] = None) -> stickslip.Table:
    """`stickslip.sweep(scenario, params, directions=...)`, one Dask task a point.

    Each task is a one-point sweep on one thread (the cluster supplies the
    parallelism); the tables come back in grid order and are joined."""
    futures = [
        client.submit(stickslip.sweep, scenario, {p: [v] for p, v in point.items()},
                      directions=directions, jobs=1, pure=False)
        for point in grid_points(params)
    ]
    return stickslip.Table.concat(client.gather(futures))


def main() -> None:
    from dask.distributed import Client, LocalCluster

    scenario = stickslip.Scenario.prototype().set("drive.cycles", 20)
    params = {"masses.m1": [2e-3, 4e-3, 8e-3, 16e-3], "drive.amplitude": [60.0, 90.0]}
    directions = ["forward", "backward"]
    if len(sys.argv) > 1:
        client = Client(sys.argv[1])
    else:
        client = Client(LocalCluster(n_workers=2, threads_per_worker=1))
    with client:
        rows = dask_sweep(client, scenario, params, directions)
    assert rows == stickslip.sweep(scenario, params, directions=directions)
    print(rows.to_csv(), end="")


if __name__ == "__main__":
    main()
