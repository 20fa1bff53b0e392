"""Speed and memory of the engines on the leader-follower paper scenario
(1500 steps, 6 agents, FDI + DoS, resilient scheme), measured side by side in one run.

The yardstick is the plain python-control implementation of the same closed loop
(benchmarks/bench_pyctrl.py: one plant and one controller block per agent, NumPy
inside, no rmfac code in the blocks): the batched engine's time per scenario
(``rmfac.simulate_batch(sc, overrides={"eta": ...})`` over B variants, divided by B)
is reported against the plain loop's time for one scenario, and so is rmfac's own
python-control engine (``rmfac.simulate(sc, engine="control")``).

Each configuration runs in its own subprocess, so that its peak resident memory
(ru_maxrss) is its own. Times exclude start-up (import) and compilation, which
are reported separately: ``startup_s`` (import + first call, with the compiled
code loaded from numba's cache) and ``compile_s`` (first call with an empty cache).

    python benchmarks/bench_engines.py [--out benchmarks/bench_engines.json] [--quick]

``--quick`` skips the 100,000-variant memory run. Columns: ``/ plain`` is the time per
scenario over the plain loop's time, ``plain /`` its inverse (how many scenarios per plain run).
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def worker(cfg):
    t0 = time.perf_counter()
    import numpy as np

    import rmfac

    sc = rmfac.paper_scenario("leader-follower")
    t_import = time.perf_counter() - t0
    out = {"import_s": t_import}
    if cfg["engine"] == "plain":
        sys.path.insert(0, HERE)
        from bench_pyctrl import check, simulate_plain

        check(rmfac.paper_scenario("leader-follower", steps=50))      # the plain loop is rmfac's loop
        out["time_s"] = min(timed(lambda: simulate_plain(sc)) for _ in range(cfg.get("repeat", 1)))
    elif cfg["engine"] == "control":
        rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=5), engine="control")   # load compiled code
        out["time_s"] = min(timed(lambda: rmfac.simulate(sc, engine="control")) for _ in range(cfg.get("repeat", 1)))
    else:
        B, mo = cfg["B"], cfg["metrics_only"]
        t = time.perf_counter()
        rmfac.simulate_batch(sc, metrics_only=True)     # first call: loads (or compiles) the compiled code
        out["first_call_s"] = time.perf_counter() - t
        eta = np.linspace(0.05, 0.15, B)
        best, res = None, None
        for _ in range(cfg.get("repeat", 1)):
            res = None                                   # free the previous repetition's arrays first
            t = time.perf_counter()
            res = rmfac.simulate_batch(sc, overrides={"eta": eta}, metrics_only=mo)
            dt = time.perf_counter() - t
            best = dt if best is None else min(best, dt)
        out["time_s"] = best
        out["diverged"] = int(np.sum(~np.isnan(res.metrics["diverged_at"])))
    out["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(out))


def timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def run(cfg, env=None):
    p = subprocess.run([sys.executable, __file__, "--worker", json.dumps(cfg)], capture_output=True, text=True,
                       env=env)
    if p.returncode != 0:
        raise RuntimeError(f"worker {cfg} failed:\n{p.stderr}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(HERE, "bench_engines.json"))
    ap.add_argument("--quick", action="store_true", help="skip the 100,000-variant memory run")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        return worker(json.loads(a.worker))

    print("leader-follower paper scenario, 1500 steps, 6 agents, resilient, FDI + DoS", flush=True)
    with tempfile.TemporaryDirectory() as cold:
        env = dict(os.environ, NUMBA_CACHE_DIR=cold)
        compile_run = run({"engine": "batch", "B": 1, "metrics_only": True}, env=env)
    warm = run({"engine": "batch", "B": 1, "metrics_only": True})
    print(f"start-up: import {warm['import_s']:.2f} s; first batch call {warm['first_call_s']:.2f} s with the "
          f"cache, {compile_run['first_call_s']:.1f} s compiling from an empty cache", flush=True)
    plain = run({"engine": "plain", "repeat": 3})
    tp = plain["time_s"]
    print(f"plain python-control loop (bench_pyctrl.py): {tp:.2f} s per scenario (best of 3), "
          f"peak RSS {plain['peak_rss_mib']:.0f} MiB", flush=True)
    control = run({"engine": "control", "repeat": 3})
    tc = control["time_s"]
    print(f"rmfac control engine: {tc:.2f} s per scenario (best of 3), {tc / tp:.3f} x the plain loop's time, "
          f"peak RSS {control['peak_rss_mib']:.0f} MiB", flush=True)
    rows = [{"engine": "plain-python-control", "B": 1, "metrics_only": False, "time_s": tp, "per_scenario_s": tp,
             "time_ratio_to_plain": 1.0, "speedup_over_plain": 1.0, "peak_rss_mib": plain["peak_rss_mib"]},
            {"engine": "control", "B": 1, "metrics_only": False, "time_s": tc, "per_scenario_s": tc,
             "time_ratio_to_plain": tc / tp, "speedup_over_plain": tp / tc, "peak_rss_mib": control["peak_rss_mib"]}]
    print(f"{'B':>7} {'mode':>13} {'total s':>9} {'per scenario':>13} {'/ plain':>9} {'plain /':>9} "
          f"{'peak RSS MiB':>13}")
    configs = [(B, mo) for B in (1, 100, 1000, 10000) for mo in (True, False)]
    if not a.quick:
        configs.append((100000, True))
    traj_per_variant = None
    for B, mo in configs:
        if not mo and B == 10000:
            est = traj_per_variant * B / 2 ** 30
            print(f"{B:>7} {'trajectories':>13}   skipped: the arrays of docs/results.rst for 10,000 variants need "
                  f"about {est:.1f} GiB (measured per variant at B = 1,000)", flush=True)
            rows.append({"engine": "batch", "B": B, "metrics_only": False, "skipped": True,
                         "estimated_gib": est})
            continue
        r = run({"engine": "batch", "B": B, "metrics_only": mo, "repeat": 3 if B <= 1000 else 1})
        per = r["time_s"] / B
        row = {"engine": "batch", "B": B, "metrics_only": mo, "time_s": r["time_s"], "per_scenario_s": per,
               "time_ratio_to_plain": per / tp, "speedup_over_plain": tp / per, "peak_rss_mib": r["peak_rss_mib"],
               "diverged": r["diverged"]}
        rows.append(row)
        if not mo and B == 1000:
            base = next(x for x in rows if x.get("B") == 1000 and x.get("metrics_only"))
            traj_per_variant = (r["peak_rss_mib"] - base["peak_rss_mib"]) * 2 ** 20 / B
        print(f"{B:>7} {'metrics-only' if mo else 'trajectories':>13} {r['time_s']:>9.3f} {per * 1e3:>10.3f} ms "
              f"{per / tp:>9.2e} {tp / per:>9.0f} {r['peak_rss_mib']:>13.0f}", flush=True)
    for B in (1000, 10000):
        row = next((x for x in rows if x.get("B") == B and x.get("metrics_only") and not x.get("skipped")), None)
        if row is not None:
            print(f"batched engine, metrics only, B = {B:,}: {row['per_scenario_s'] * 1e3:.3f} ms per scenario = "
                  f"{row['time_ratio_to_plain']:.2e} x the plain python-control loop's {tp:.2f} s "
                  f"({row['speedup_over_plain']:,.0f} scenarios in the time of one plain run)")
    result = {"scenario": "leader-follower paper, 1500 steps, 6 agents, resilient, FDI + DoS",
              "cpu_count": os.cpu_count(), "startup": {"import_s": warm["import_s"],
                                                        "first_call_cached_s": warm["first_call_s"],
                                                        "first_call_cold_cache_s": compile_run["first_call_s"]},
              "plain_s": tp, "rows": rows}
    with open(a.out, "w") as fh:
        json.dump(result, fh, indent=2)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
