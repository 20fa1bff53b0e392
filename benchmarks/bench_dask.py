"""A sweep on a dask LocalCluster (2 worker processes, 1 thread each, 127.0.0.1) that loses a worker:
one worker process is killed (SIGKILL) once a quarter of the grid is done. Prints when each chunk
of grid points arrived (seconds from the start), the largest wait between two arrivals after the
kill, the run times with and without the kill and in this process, and whether the CSVs are equal.
Issue 19 item 4: progress and the checkpoint must go on advancing while the lost chunks are
recomputed (before, they stayed where they were until the lost chunk was done).

    python benchmarks/bench_dask.py [--points 80] [--seeds 10] [--steps 1500]
"""
import argparse
import logging
import math
import os
import signal
import tempfile
import time

import numpy as np
from rmfac.analysis.sweeps import sweep

import rmfac

HERE = os.path.dirname(os.path.abspath(__file__))
LF = os.path.join(HERE, "..", "examples", "scenarios", "leader_follower.toml")


def run(sc, grid, seeds, per_task, kill):
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL) as cluster, \
            Client(cluster) as client, tempfile.TemporaryDirectory() as tmp:
        client.wait_for_workers(2)
        client.run(lambda: rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=20)))   # warm the workers
        pids = sorted(client.run(os.getpid).values())
        marks, state = [], {}
        t0 = time.perf_counter()

        def progress(done, total):
            marks.append((time.perf_counter() - t0, done))
            if kill and "killed" not in state and done >= total // 4:
                os.kill(pids[0], signal.SIGKILL)
                state["killed"] = (time.perf_counter() - t0, done)

        sw = sweep(sc, grid, seeds=seeds, executor=client, points_per_task=per_task, progress=progress,
                   checkpoint=os.path.join(tmp, "c"))
        return sw, time.perf_counter() - t0, marks, state.get("killed")


def main():
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--points", type=int, default=80)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--steps", type=int, default=1500)
    a = ap.parse_args()
    sc = rmfac.load_scenario(LF, steps=a.steps)
    grid = {"eta": np.linspace(0.02, 0.3, a.points).tolist()}
    per_task = max(1, math.ceil(a.points / 20))          # the chunks of rmfac sweep
    print(f"{a.points} points x {a.seeds} seeds x {a.steps} steps, {math.ceil(a.points / per_task)} chunks of "
          f"{per_task} points, LocalCluster of 2 worker processes x 1 thread")
    t = time.perf_counter()
    local = sweep(sc, grid, seeds=a.seeds, points_per_task=per_task)
    print(f"this process:             {time.perf_counter() - t:6.1f} s")
    whole, t_whole, _, _ = run(sc, grid, a.seeds, per_task, kill=False)
    print(f"cluster, no worker lost:  {t_whole:6.1f} s, CSV equal: {whole.csv_text() == local.csv_text()}")
    lost, t_lost, marks, killed = run(sc, grid, a.seeds, per_task, kill=True)
    print(f"cluster, a worker killed: {t_lost:6.1f} s, CSV equal: {lost.csv_text() == local.csv_text()}")
    print(f"  killed at {killed[0]:.1f} s with {killed[1]}/{a.points} points done")
    print("  arrivals (s: points done): " + ", ".join(f"{s:.1f}: {d}" for s, d in marks))
    after = [s for s, _ in marks if s >= killed[0]]
    gaps = np.diff(after)
    print(f"  after the kill: {len(after) - 1} arrivals, largest wait between two {gaps.max():.1f} s, "
          f"median {np.median(gaps):.1f} s; monotone: {all(np.diff([d for _, d in marks]) > 0)}")


if __name__ == "__main__":
    main()
