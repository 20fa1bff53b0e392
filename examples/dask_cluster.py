"""A sweep on a dask cluster that loses a worker
===============================================

:doc:`/dask` shows how to run ``rmfac sweep`` and ``rmfac attack`` on a dask.distributed cluster
(``--scheduler ADDRESS``). This script does the same from Python on a cluster of its own: a
``LocalCluster`` of two worker processes on 127.0.0.1 stands in for ``dask scheduler`` and
``dask worker`` on other machines. It runs a bound-versus-gain sweep of the leader-follower
scenario with ``executor=client``, kills one worker process outright (SIGKILL) as soon as the first
grid point is done, and compares the result with the sweep run in this process.

The scheduler runs the lost worker's tasks again on the other worker (and on the one the
cluster starts in place of the dead one); meanwhile the points that complete are counted and saved
to the checkpoint as they come, so the progress goes up one point at a time to the end, and the
CSV is the same, byte for byte, as the one-process sweep's.

Needs the ``distributed`` extra (``pip install -e ".[distributed]"``). Run it as a script::

    python examples/dask_cluster.py [--steps 600] [--points 12] [--no-kill]
"""
import argparse
import logging
import os
import signal
import tempfile

import numpy as np
from rmfac.analysis import sweep

import rmfac

SCENARIO = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scenarios", "leader_follower.toml")


def main(steps=600, points=12, seeds=4, kill=True):
    from dask.distributed import Client, LocalCluster

    sc = rmfac.load_scenario(SCENARIO, steps=steps)
    grid = {"eta": np.linspace(0.05, 0.3, points).tolist()}
    progress_seen, killed = [], []
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL) as cluster, \
            Client(cluster) as client, tempfile.TemporaryDirectory() as tmp:
        client.wait_for_workers(2)
        pids = client.run(os.getpid)                 # worker address -> process id

        def progress(done, total):
            progress_seen.append(done)
            if kill and done > 0 and not killed:     # the first point is done: kill a worker
                victim = sorted(pids.values())[0]
                os.kill(victim, signal.SIGKILL)
                killed.append(victim)

        on_cluster = sweep(sc, grid, seeds=seeds, executor=client, points_per_task=1, progress=progress,
                           checkpoint=os.path.join(tmp, "sweep.csv.checkpoint"))
    here = sweep(sc, grid, seeds=seeds)
    print(f"{points} grid points x {seeds} seeds on 2 dask workers; worker processes killed: {len(killed)}")
    print(f"progress (points done): {' '.join(map(str, progress_seen))}")
    print(f"CSV equal to the one-process sweep, byte for byte: {on_cluster.csv_text() == here.csv_text()}")
    best = on_cluster.best()
    print(f"best point: eta = {best['eta']:.4g}, tail mean ||xi|| = {best['tail_mean_xi']:.4g}")
    return on_cluster, here, progress_seen, killed


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--points", type=int, default=12)
    ap.add_argument("--no-kill", action="store_true", help="keep both workers")
    a = ap.parse_args()
    main(a.steps, a.points, kill=not a.no_kill)
