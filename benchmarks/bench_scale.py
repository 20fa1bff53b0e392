"""Cost of the batched engine as the network grows: 10, 100, 1,000 and 10,000 agents.

One variant of the leader-follower paper setting (the paper plant, the paper's disturbance, FDI
and DoS, the resilient scheme, 1500 steps) on a sparse graph (``random_digraph`` with mean
in-degree 3, agent 0 pinned; or ``ring_lattice`` with k = 3), run with
``rmfac.simulate_batch(sc, metrics_only=True)``. The per-agent plant weights and initial outputs
repeat those of the paper's six agents (``PaperPlant.default_weights(6)``): the default weights
for N agents grow as w2 = 1 + 0.1 (i - 1), and with them the closed loop diverges within a few
steps from about a thousand agents on, which would end the run early and time nothing.

Each size runs in its own subprocess, so that its peak resident memory (ru_maxrss) is its own.
The timed run (best of 3; of 1 when a run takes over 2 s) follows a short warm-up run of the same
scenario (10 steps), so compilation and loading the compiled code are not timed. Printed per
size: wall time, time per agent-step (ns), its ratio to the 10-agent figure, peak RSS, and whether
the run diverged.

Goals reported against: cost per agent-step within 2x from 10 to 10,000 agents; 10,000 agents x
1500 steps under 10 s and 1 GiB.

    python benchmarks/bench_scale.py [--max-agents 10000] [--graph random_digraph] [--steps 1500]
                                     [--timeout 900] [--out FILE.json]
"""
import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time

SIZES = (10, 100, 1000, 10000)
GOAL_RATIO, GOAL_TIME_S, GOAL_RSS_MIB = 2.0, 10.0, 1024.0


def scenario(n_agents, graph="random_digraph", steps=1500):
    """The benchmark scenario with ``n_agents`` agents (see the module docstring)."""
    import dataclasses

    import numpy as np

    import rmfac
    from rmfac.model.graph import random_digraph, ring_lattice

    base = rmfac.paper_scenario("leader-follower", steps=steps)
    if graph == "random_digraph":
        g = random_digraph(n_agents, mean_degree=min(3.0, n_agents - 1), seed=1, pinned=[0])
    else:
        g = ring_lattice(n_agents, k=min(3, max(1, n_agents - 1)), pinned=[0])
    weights = np.resize(rmfac.PaperPlant.default_weights(6), (n_agents, 5))   # the paper's six, repeated
    return base.replace(graph=g, plant=rmfac.PaperPlant(weights),
                        initial_output=np.resize(np.asarray(base.initial_output), (n_agents, 2)),
                        controller=dataclasses.replace(base.controller, u_init=None))


def worker(cfg):
    import numpy as np

    import rmfac

    N, T = cfg["agents"], cfg["steps"]
    sc = scenario(N, cfg["graph"], T)
    rmfac.simulate_batch(sc.replace(steps=10), metrics_only=True)      # warm-up: compiled code loaded
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    dt = None
    for _ in range(3):                                  # best of 3, or of 1 when a run takes over 2 s
        res = None
        t = time.perf_counter()
        res = rmfac.simulate_batch(sc, metrics_only=True)
        dt = min(dt or math.inf, time.perf_counter() - t)
        if dt > 2.0:
            break
    div = res.metrics["diverged_at"][0]
    print(json.dumps({"agents": N, "steps": T, "edges": sc.graph.n_edges, "time_s": dt,
                      "ns_per_agent_step": dt / (N * T) * 1e9,
                      "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      "peak_rss_before_run_mib": rss_before,
                      "diverged_at": None if np.isnan(div) else int(div)}))


def run(cfg, timeout):
    try:
        p = subprocess.run([sys.executable, __file__, "--worker", json.dumps(cfg)], capture_output=True, text=True,
                           timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"agents": cfg["agents"], "steps": cfg["steps"], "timed_out_after_s": timeout}
    if p.returncode != 0:
        return {"agents": cfg["agents"], "steps": cfg["steps"], "failed": p.stderr.strip().splitlines()[-1:]}
    return json.loads(p.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-agents", type=int, default=SIZES[-1], help="largest size to run (default 10000)")
    ap.add_argument("--graph", choices=("random_digraph", "ring_lattice"), default="random_digraph")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds allowed per size (default 900)")
    ap.add_argument("--out", help="also write the rows as JSON to this file")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        return worker(json.loads(a.worker))

    sizes = [n for n in SIZES if n <= a.max_agents]
    print(f"leader-follower paper setting, {a.graph} graph, {a.steps} steps, one variant, metrics only, "
          f"resilient scheme with FDI + DoS; cpu_count {os.cpu_count()}", flush=True)
    print(f"{'agents':>7} {'edges':>7} {'time s':>9} {'ns/agent-step':>14} {'x 10 agents':>12} "
          f"{'peak RSS MiB':>13}  note")
    rows, ref = [], None
    for n in sizes:
        r = run({"agents": n, "steps": a.steps, "graph": a.graph}, a.timeout)
        rows.append(r)
        if "time_s" not in r:
            why = (f"timed out after {r['timed_out_after_s']:.0f} s" if "timed_out_after_s" in r
                   else f"failed: {r['failed']}")
            print(f"{n:>7} {'':>7} {'':>9} {'':>14} {'':>12} {'':>13}  {why}", flush=True)
            continue
        if ref is None and n == SIZES[0]:
            ref = r["ns_per_agent_step"]
        r["ratio_to_10"] = None if ref is None else r["ns_per_agent_step"] / ref
        ratio = "" if ref is None else f"{r['ratio_to_10']:.2f}"
        note = "" if r["diverged_at"] is None else f"diverged at k = {r['diverged_at']}"
        print(f"{n:>7} {r['edges']:>7} {r['time_s']:>9.3f} {r['ns_per_agent_step']:>14.1f} {ratio:>12} "
              f"{r['peak_rss_mib']:>13.0f}  {note}", flush=True)

    print("goals:")
    done = {r["agents"]: r for r in rows if "time_s" in r}
    big = max(sizes)
    if ref is not None and big in done and big > SIZES[0]:
        q = done[big]["ratio_to_10"]
        print(f"  cost per agent-step, {big} vs 10 agents: {q:.2f}x (goal <= {GOAL_RATIO:g}x): "
              f"{'met' if q <= GOAL_RATIO else 'NOT met'}")
    if 10000 in done:
        r = done[10000]
        ok_t, ok_m = r["time_s"] < GOAL_TIME_S, r["peak_rss_mib"] < GOAL_RSS_MIB
        print(f"  10,000 agents x {a.steps} steps: {r['time_s']:.2f} s (goal < {GOAL_TIME_S:g} s): "
              f"{'met' if ok_t else 'NOT met'}; peak RSS {r['peak_rss_mib']:.0f} MiB (goal < 1 GiB): "
              f"{'met' if ok_m else 'NOT met'}")
    elif 10000 in sizes:
        print("  10,000 agents: no measurement (see above): goals NOT met")
    else:
        print(f"  10,000 agents not run (--max-agents {a.max_agents})")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump({"graph": a.graph, "steps": a.steps, "cpu_count": os.cpu_count(), "rows": rows}, fh, indent=2)
        print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
