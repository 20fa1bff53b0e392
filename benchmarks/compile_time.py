"""numba's compile time on a first run (empty on-disk cache), per compiled function and per specialisation.

    python benchmarks/compile_time.py [--jobs reproduce,batch,attack,tests] [--top 25] [--source DIR]
                                      [--out FILE.json]
    python benchmarks/compile_time.py --walls 3 [--source DIR] [--against DIR]

Each job runs in a fresh subprocess with ``NUMBA_CACHE_DIR`` pointed at a new empty folder, so numba
compiles everything it needs (nothing of rmfac's own cache, rmfac/**/__pycache__, is read or
written). A listener on numba's ``"numba:compile"`` event records the start and end of every
compilation of a dispatcher for one signature; a compilation that triggers others (a compiled
function calling another) is nested, so each one's *own* time is its span minus its children's.
Functions compiled with ``inline="always"`` are inlined into their callers' IR and compiled (and
timed) as part of each caller.

The jobs:

- ``reproduce``: ``rmfac reproduce --out TMP`` (the main job of a first run);
- ``batch``: ``rmfac.simulate_batch`` on the leader-follower paper scenario, 64 variants, metrics only;
- ``attack``: one ``rmfac attack`` search (the leader-follower example, the resilient scheme, CMA-ES with
  random search beside it, 64 evaluations, no baseline);
- ``tests``: ``pytest tests/test_batch.py -m 'not slow'`` (the test suite's first file that compiles).

For each job it prints the wall time, the total compile time, the top specialisations with their own
seconds, and per function how many specialisations it got; for the other jobs it marks the functions
``rmfac reproduce`` needs too (``R``). ``--source DIR`` puts DIR first on PYTHONPATH (an unpacked
``git archive`` of another revision, to compare). The machine's load average is printed with the
figures: they vary with it.

``--walls N`` instead times the whole command ``rmfac reproduce --out TMP`` N times cold (an empty
cache, compilation included) and then N times warm (on the cache the cold run filled), and prints the
medians; with ``--against DIR`` it does the same for DIR (another revision), the two alternating run
by run, so that both see the same machine state.
"""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
JOBS = ("reproduce", "batch", "attack", "tests")


# ------------------------------------------------------------------ inside the worker process
def _listener():
    from numba.core import event

    class Recorder(event.Listener):
        """Start/end of every dispatcher compilation; the own time excludes nested compilations."""

        def __init__(self):
            self.stack = []      # [name, signature, start, children's seconds, start CPU, children's CPU]
            self.rows = []

        def on_start(self, ev):
            d = ev.data
            disp = d["dispatcher"]
            name = f"{disp.py_func.__module__}.{disp.py_func.__qualname__}"
            sig = "(" + ", ".join(str(a) for a in d["args"]) + ")"
            self.stack.append([name, sig, time.perf_counter(), 0.0, time.thread_time(), 0.0])

        def on_end(self, ev):
            name, sig, t0, children, c0, cpu_children = self.stack.pop()
            span, cpu = time.perf_counter() - t0, time.thread_time() - c0
            if self.stack:
                self.stack[-1][3] += span
                self.stack[-1][5] += cpu
            self.rows.append({"function": name, "signature": sig, "span_s": span, "own_s": span - children,
                              "cpu_s": cpu - cpu_children, "depth": len(self.stack)})

    rec = Recorder()
    event.register("numba:compile", rec)
    return rec


def _job(name, tmp, root):
    if name == "reproduce":
        from rmfac.cli.commands import main
        return main(["reproduce", "--out", os.path.join(tmp, "out")])
    if name == "batch":
        import numpy as np

        import rmfac
        sc = rmfac.paper_scenario("leader-follower")
        rmfac.simulate_batch(sc, overrides={"eta": np.linspace(0.05, 0.3, 64)}, metrics_only=True)
        return 0
    if name == "attack":
        from rmfac.cli.commands import main
        return main(["attack", os.path.join(root, "examples", "scenarios", "leader_follower.toml"), "--out",
                     os.path.join(tmp, "attack"), "--evaluations", "64", "--schemes", "resilient",
                     "--no-baseline"])
    if name == "tests":
        import pytest
        return pytest.main([os.path.join(root, "tests", "test_batch.py"), "-q", "-x", "-m", "not slow",
                            "-p", "no:cacheprovider"])
    raise ValueError(name)


def worker(name, out, root):
    tmp = tempfile.mkdtemp(prefix=f"rmfac-compile-{name}-")
    rec = _listener()
    t = time.perf_counter()
    status = _job(name, tmp, root)
    wall = time.perf_counter() - t
    shutil.rmtree(tmp, ignore_errors=True)
    with open(out, "w") as fh:
        json.dump({"job": name, "status": int(status or 0), "wall_s": wall, "rows": rec.rows}, fh)


# ------------------------------------------------------------------ the driver
def run_job(name, source):
    env = dict(os.environ)
    cache = tempfile.mkdtemp(prefix="rmfac-numba-cache-")
    env["NUMBA_CACHE_DIR"] = cache
    if source:
        env["PYTHONPATH"] = os.pathsep.join([os.path.abspath(source)] + ([env["PYTHONPATH"]]
                                                                         if env.get("PYTHONPATH") else []))
    fd, out = tempfile.mkstemp(suffix=".json", prefix=f"rmfac-compile-{name}-")
    os.close(fd)
    t = time.perf_counter()
    argv = [sys.executable, os.path.abspath(__file__), "--worker", name, out, os.path.abspath(source or ROOT)]
    p = subprocess.run(argv, env=env, cwd=tempfile.gettempdir(), capture_output=True, text=True)
    total = time.perf_counter() - t
    shutil.rmtree(cache, ignore_errors=True)
    if p.returncode != 0:
        raise RuntimeError(f"job {name} failed (status {p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
    with open(out) as fh:
        res = json.load(fh)
    os.unlink(out)
    res["process_s"] = total
    return res


def reproduce_wall(source, cache):
    """Wall seconds of ``rmfac reproduce --out TMP`` on ``source`` (default: this checkout), caching in ``cache``."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    env["PYTHONPATH"] = os.pathsep.join([os.path.abspath(source or ROOT)] + ([env["PYTHONPATH"]]
                                                                            if env.get("PYTHONPATH") else []))
    out = tempfile.mkdtemp(prefix="rmfac-compile-reproduce-")
    code = "import sys; from rmfac.cli.console import run; sys.exit(run(sys.argv[1:]))"
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", code, "reproduce", "--out", os.path.join(out, "out")], env=env,
                       cwd=tempfile.gettempdir(), capture_output=True, text=True)
    dt = time.perf_counter() - t
    shutil.rmtree(out, ignore_errors=True)
    if p.returncode != 0:
        raise RuntimeError(f"rmfac reproduce failed (status {p.returncode}):\n{p.stderr[-3000:]}")
    return dt


def walls(n, sources):
    """Cold and warm wall times of rmfac reproduce, n of each per source, the sources alternating."""
    caches = {s: [] for s in sources}
    cold = {s: [] for s in sources}
    warm = {s: [] for s in sources}
    for j in range(n):
        for s in sources:
            cache = tempfile.mkdtemp(prefix="rmfac-numba-cache-")
            caches[s].append(cache)
            cold[s].append(reproduce_wall(s, cache))
            print(f"   cold run {j + 1}: {s or ROOT}: {cold[s][-1]:.1f} s (load {os.getloadavg()[0]:.2f})", flush=True)
    for j in range(n):
        for s in sources:
            warm[s].append(reproduce_wall(s, caches[s][0]))
            print(f"   warm run {j + 1}: {s or ROOT}: {warm[s][-1]:.1f} s (load {os.getloadavg()[0]:.2f})", flush=True)
    for s in sources:
        for cache in caches[s]:
            shutil.rmtree(cache, ignore_errors=True)
    print("\n   rmfac reproduce --out TMP, wall s (medians)   cold (compiling)   warm")
    for s in sources:
        print(f"   {s or ROOT:<40} {statistics.median(cold[s]):17.1f}   {statistics.median(warm[s]):5.1f}"
              f"   (cold {', '.join(f'{x:.1f}' for x in cold[s])}; warm {', '.join(f'{x:.1f}' for x in warm[s])})")
    return {s or ROOT: {"cold_s": cold[s], "warm_s": warm[s]} for s in sources}


def short(fn):
    return fn.replace("rmfac.", "", 1)


def report(res, top, needed):
    rows = res["rows"]
    tot, cpu = sum(r["own_s"] for r in rows), sum(r["cpu_s"] for r in rows)
    print(f"\n== {res['job']}: {res['process_s']:.1f} s wall (the job itself {res['wall_s']:.1f} s), "
          f"compile {tot:.1f} s wall / {cpu:.1f} s CPU in {len(rows)} compilations, load {os.getloadavg()[0]:.2f}")
    print(f"   top {top} specialisations (own seconds, nested compilations excluded; wall, CPU):")
    for r in sorted(rows, key=lambda r: -r["own_s"])[:top]:
        mark = "R" if needed is not None and r["function"] in needed else " "
        sig = r["signature"] if len(r["signature"]) <= 100 else r["signature"][:97] + "..."
        print(f"   {r['own_s']:7.2f} {r['cpu_s']:7.2f} {mark} {short(r['function'])} {sig}")
    per = {}
    for r in rows:
        f = per.setdefault(r["function"], [0, 0.0, 0.0])
        f[0] += 1
        f[1] += r["own_s"]
        f[2] += r["cpu_s"]
    print("   per function: specialisations, own seconds (wall, CPU)"
          + ("" if needed is None else "  (R: rmfac reproduce needs it)"))
    for fn, (count, s, c) in sorted(per.items(), key=lambda kv: -kv[1][1]):
        mark = "R" if needed is not None and fn in needed else " "
        print(f"   {count:3d} {s:7.2f} {c:7.2f} {mark} {short(fn)}")
    return tot, cpu


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--jobs", default=",".join(JOBS), help="comma-separated jobs: " + ", ".join(JOBS))
    ap.add_argument("--top", type=int, default=25, help="specialisations listed per job")
    ap.add_argument("--source", metavar="DIR", help="put DIR first on PYTHONPATH (another checkout)")
    ap.add_argument("--out", metavar="FILE.json", help="also write every compilation as JSON")
    ap.add_argument("--walls", type=int, metavar="N", help="time rmfac reproduce N times cold and N times warm")
    ap.add_argument("--against", metavar="DIR", help="with --walls: also time DIR, alternating")
    ap.add_argument("--worker", nargs=3, metavar=("JOB", "OUT", "ROOT"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        return worker(*a.worker)
    if a.walls:
        print(f"{os.cpu_count()} CPUs, load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
        res = walls(a.walls, [a.source] + ([a.against] if a.against else []))
        if a.out:
            with open(a.out, "w") as fh:
                json.dump(res, fh, indent=1)
        return None
    jobs = [j for j in a.jobs.split(",") if j]
    bad = [j for j in jobs if j not in JOBS]
    if bad:
        ap.error(f"--jobs: got {','.join(bad)}, expected some of {','.join(JOBS)}")
    print(f"{os.cpu_count()} CPUs, load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}, "
          f"{sys.executable}" + (f", PYTHONPATH={a.source}" if a.source else ""), flush=True)
    results, needed = {}, None
    if "reproduce" in jobs:     # first: the others are marked with what it needs
        jobs = ["reproduce"] + [j for j in jobs if j != "reproduce"]
    summary = []
    for j in jobs:
        res = run_job(j, a.source)
        results[j] = res
        tot, cpu = report(res, a.top, needed if j != "reproduce" else None)
        if j == "reproduce":
            needed = {r["function"] for r in res["rows"]}
        summary.append((j, res["process_s"], tot, cpu, len(res["rows"])))
        sys.stdout.flush()
    print("\n   job          wall s   compile s (wall)   compile s (CPU)   compilations")
    for j, w, c, cpu, n in summary:
        print(f"   {j:<12} {w:7.1f}   {c:16.1f}   {cpu:15.1f}   {n:12d}")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump({"load": os.getloadavg(), "jobs": results}, fh, indent=1)
        print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
