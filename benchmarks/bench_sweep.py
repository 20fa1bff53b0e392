"""The sweep of issue 5: a 40 x 40 grid over (eta, l3) with 10 random DoS seeds on the leader-follower
paper scenario (16,000 runs of 1500 steps), in one process on the batched engine (numba threads use
both cores). Prints total time and peak resident memory and writes benchmarks/bench_sweep.json.

    python benchmarks/bench_sweep.py [--out benchmarks/bench_sweep.json] [--grid 40] [--seeds 10]
"""
import argparse
import json
import os
import resource
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(HERE, "bench_sweep.json"))
    ap.add_argument("--grid", type=int, default=40)
    ap.add_argument("--seeds", type=int, default=10)
    a = ap.parse_args()
    t = time.perf_counter()
    import numpy as np
    from rmfac.analysis.sweeps import sweep
    from rmfac.analysis.verdicts import SWEEP_PASS

    import rmfac

    sc = rmfac.paper_scenario("leader-follower")
    sweep(sc.replace(steps=10), {"eta": [0.1]}, seeds=1)          # load (or compile) the compiled code
    startup = time.perf_counter() - t
    grid = {"eta": np.linspace(0.02, 0.3, a.grid).tolist(), "l3": np.linspace(1.1, 1.95, a.grid).tolist()}
    t = time.perf_counter()
    sw = sweep(sc, grid, seeds=a.seeds)
    total = time.perf_counter() - t
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    runs = a.grid * a.grid * a.seeds
    passing = sum(r[SWEEP_PASS] for r in sw.rows)
    div = sum(r["diverged"] > 0 for r in sw.rows)
    print(f"{a.grid} x {a.grid} grid over (eta, l3), {a.seeds} seeds: {runs} runs of 1500 steps")
    print(f"total {total:.1f} s ({total / runs * 1e3:.2f} ms per run); start-up {startup:.1f} s; "
          f"peak RSS {rss:.0f} MiB; {passing} of {a.grid * a.grid} points pass the sweep checks, "
          f"{div} with a diverged run")
    with open(a.out, "w") as fh:
        json.dump({"grid": a.grid, "seeds": a.seeds, "runs": runs, "total_s": total, "per_run_ms": total / runs * 1e3,
                   "startup_s": startup, "peak_rss_mib": rss, "points_passing_sweep_checks": passing,
                   "points_with_divergence": div,
                   "cpu_count": os.cpu_count()}, fh, indent=2)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
