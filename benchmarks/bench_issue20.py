"""The attack-search figures of issue 20, side by side in one run: the engine's own rate on the
leader-follower paper scenario, the search's rate at it, and the wall time of the two ``rmfac attack``
commands of the goals.

    python benchmarks/bench_issue20.py [--evaluations 20000] [--against DIR] [--repeat 1] [--skip-study]
                                       [--out FILE.json] [--all]

Printed, each measured in its own subprocess on the compiled code already cached (a first run
compiles first; ``benchmarks/compile_time.py`` times that):

- ``engine``: ``rmfac.simulate_batch`` of B = 2,048 variants of the scenario (1500 steps, the paper's own
  attack), metrics only, as evaluations per second: the rate the search is measured against;
- ``search``: ``rmfac attack examples/scenarios/leader_follower.toml --evaluations E --schemes resilient
  --no-baseline`` (CMA-ES and random search beside it, 2 E evaluations): the wall time of the command
  and the searches' evaluations per second (their own elapsed times, from result.json);
- ``study``: ``rmfac attack examples/scenarios/leader_follower.toml --evaluations E`` (every scheme and
  the constant-bias baseline): the wall time and the evaluations of its plan.

``--against DIR`` runs the same in DIR (an unpacked ``git archive`` of another revision: it is put
first on PYTHONPATH), the two alternating command by command so both see the same machine; with
``--repeat N`` each figure is the median of N runs. The machine's load average is printed beside
each figure: on a shared machine the wall times vary with it; the CPU seconds per evaluation
(the command's own, start-up and report included, against the engine's) vary less. The other
figures of issue 20 come from ``benchmarks/bench_engines.py`` (the batched engine against the plain
python-control loop) and ``benchmarks/compile_time.py`` (a first run's compilation); ``--all`` runs
them after these figures, in the same run (``bench_engines.py --quick`` and ``compile_time.py --walls 1``,
with ``--against DIR`` for the latter too).
"""
import argparse
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SCENARIO = os.path.join(ROOT, "examples", "scenarios", "leader_follower.toml")
ENGINE_B = 2048

ENGINE_CODE = f"""
import json, sys, time, warnings
import numpy as np, rmfac
sc = rmfac.paper_scenario("leader-follower")
rmfac.simulate_batch(sc.replace(steps=20), metrics_only=True)          # load the compiled code
eta = np.full({ENGINE_B}, sc.controller.eta)
with warnings.catch_warnings():
    warnings.simplefilter("ignore", RuntimeWarning)
    t, c = time.perf_counter(), time.process_time()
    rmfac.simulate_batch(sc, overrides={{"eta": eta}}, metrics_only=True)
    dt, dc = time.perf_counter() - t, time.process_time() - c
print(json.dumps({{"seconds": dt, "cpu_seconds": dc, "evaluations": {ENGINE_B}}}))
"""


def _env(source):
    env = dict(os.environ)
    if source:
        src = os.path.abspath(source)
        env["PYTHONPATH"] = os.pathsep.join([src] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    return env


def _run(argv, source):
    """(wall s, CPU s of the child, stdout, stderr) of one command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    p = subprocess.run(argv, env=_env(source), cwd=tempfile.gettempdir(), capture_output=True, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed (status {p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, p.stdout, p.stderr


def _attack(args, source):
    out = tempfile.mkdtemp(prefix="rmfac-bench20-")
    code = "import sys; from rmfac.cli.console import run; sys.exit(run(sys.argv[1:]))"
    try:
        argv = [sys.executable, "-c", code, "attack", SCENARIO, "--out", os.path.join(out, "o")] + args
        wall, cpu, _, err = _run(argv, source)
        with open(os.path.join(out, "o", "result.json")) as fh:
            res = json.load(fh)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    plan = re.search(r"plan: ([0-9,]+) candidate attacks", err)
    res["planned"] = int(plan.group(1).replace(",", "")) if plan else None
    return wall, cpu, res


def engine(source, E):
    wall, cpu, out, _ = _run([sys.executable, "-c", ENGINE_CODE], source)
    r = json.loads(out.strip().splitlines()[-1])
    return {"wall_s": wall, "cpu_s": cpu, "rate": r["evaluations"] / r["seconds"], "seconds": r["seconds"],
            "cpu_ms": r["cpu_seconds"] / r["evaluations"] * 1e3}


def search(source, E):
    wall, cpu, res = _attack(["--evaluations", str(E), "--schemes", "resilient", "--no-baseline"], source)
    runs = res["settings"]["runs"]
    n = sum(r["evaluations"] for r in runs.values())
    s = sum(r["elapsed_s"] for r in runs.values())
    return {"wall_s": wall, "cpu_s": cpu, "evaluations": n, "search_s": s, "rate": n / s,
            "cpu_ms": cpu / n * 1e3, "best_value": res["best_value"]}


def study(source, E):
    wall, cpu, res = _attack(["--evaluations", str(E)], source)
    st = res["settings"]["study"]
    return {"wall_s": wall, "cpu_s": cpu, "evaluations": res["planned"], "study_s": st["elapsed_s"],
            "cpu_ms": cpu / res["planned"] * 1e3, "best_value": res["best_value"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--evaluations", type=int, default=20000, help="evaluations per search (default 20000)")
    ap.add_argument("--against", metavar="DIR", help="another revision's source tree, measured alternately")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each figure (the median is printed)")
    ap.add_argument("--skip-study", action="store_true", help="leave out the whole default study")
    ap.add_argument("--out", help="write the figures as JSON")
    ap.add_argument("--all", action="store_true",
                    help="then run bench_engines.py --quick and compile_time.py --walls 1")
    a = ap.parse_args()
    if a.evaluations < 1 or a.repeat < 1:
        ap.error("--evaluations and --repeat: expected integers >= 1")
    sources = [None] + ([a.against] if a.against else [])
    name = {None: ROOT, **({a.against: a.against} if a.against else {})}
    jobs = [("engine", engine), ("search", search)] + ([] if a.skip_study else [("study", study)])
    results = {name[s]: {} for s in sources}
    # warm the compiled-code cache of each source first (not timed)
    for s in sources:
        _run([sys.executable, "-c", "import rmfac; rmfac.simulate_batch(rmfac.paper_scenario('leader-follower', "
              "steps=20), metrics_only=True)"], s)
        _attack(["--evaluations", "8", "--schemes", "resilient", "--no-baseline", "--steps", "50"], s)
    E = a.evaluations
    print(f"leader-follower paper scenario (1500 steps), {E:,} evaluations per search, {os.cpu_count()} CPUs")
    for job, fn in jobs:
        for _ in range(a.repeat):
            for s in sources:
                r = fn(s, E)
                r["load"] = os.getloadavg()[0]
                results[name[s]].setdefault(job, []).append(r)
                print(f"   {job:>6} run: {name[s]}: {r['wall_s']:.1f} s wall, {r['cpu_s']:.1f} s CPU "
                      f"(load {r['load']:.2f})", flush=True)
    med = lambda rows, k: statistics.median(r[k] for r in rows)  # noqa: E731
    print()
    for s in sources:
        res = results[name[s]]
        print(f"== {name[s]}")
        e = res["engine"]
        print(f"   engine: simulate_batch, B = {ENGINE_B:,}, metrics only: {med(e, 'rate'):,.0f} evaluations/s, "
              f"{med(e, 'cpu_ms'):.2f} ms CPU per evaluation (load {med(e, 'load'):.1f})")
        q = res["search"]
        print(f"   search: rmfac attack --evaluations {E} --schemes resilient --no-baseline: {med(q, 'wall_s'):.1f} s "
              f"wall, {med(q, 'cpu_s'):.1f} s CPU for {q[0]['evaluations']:,} evaluations; the searches "
              f"{med(q, 'rate'):,.0f} evaluations/s = {med(q, 'rate') / med(e, 'rate'):.2f} x the engine's rate; "
              f"the command {med(q, 'cpu_ms'):.2f} ms CPU per evaluation = {med(q, 'cpu_ms') / med(e, 'cpu_ms'):.2f} "
              f"x the engine's (load {med(q, 'load'):.1f})")
        if "study" in res:
            d = res["study"]
            print(f"   study:  rmfac attack --evaluations {E}: {med(d, 'wall_s'):.1f} s wall, {med(d, 'cpu_s'):.1f} s "
                  f"CPU for {d[0]['evaluations']:,} evaluations, {med(d, 'cpu_ms'):.2f} ms CPU per evaluation "
                  f"(load {med(d, 'load'):.1f})")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump({"evaluations": E, "cpu_count": os.cpu_count(), "results": results}, fh, indent=2)
            fh.write("\n")
        print(f"wrote {a.out}")
    if a.all:
        out = tempfile.mkdtemp(prefix="rmfac-bench20-")
        for argv in ([os.path.join(HERE, "bench_engines.py"), "--quick", "--out", os.path.join(out, "engines.json")],
                     [os.path.join(HERE, "compile_time.py"), "--walls", "1"]
                     + (["--against", os.path.abspath(a.against)] if a.against else [])):
            print(f"\n$ python {' '.join(os.path.relpath(x, ROOT) if x.startswith(ROOT) else x for x in argv)}",
                  flush=True)
            subprocess.run([sys.executable] + argv, check=True)
        shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
