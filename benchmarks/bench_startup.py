"""Start-up time of rmfac: ``import rmfac``, ``rmfac --help``, ``rmfac simulate --help`` and a first
batched simulation, each the best wall time of N fresh subprocesses, against its goal; and numba's
one-off compilation (the first batched simulation with an empty on-disk cache).

    python benchmarks/bench_startup.py [--runs 5] [--no-compile] [--source DIR] [--out FILE.json]

The first simulation is measured with numba's cache warm (one untimed run fills it first). The
compilation is measured with ``NUMBA_CACHE_DIR`` pointed at a fresh temporary folder (numba caches
beside the sources, in rmfac/__pycache__, unless that variable is set; rmfac/jitcache.py only
clears that default folder when the compiled sources change), once: the cold run's wall time, and
that minus the warm run's, the compilation itself. ``--source DIR`` puts DIR first on PYTHONPATH
(e.g. an unpacked ``git archive`` of another revision, to compare).
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

SIMULATE = ("import rmfac; "
            "rmfac.simulate(rmfac.paper_scenario('leader-follower', steps=10), engine='batch')")


def rmfac_exe():
    return shutil.which("rmfac") or os.path.join(os.path.dirname(sys.executable), "rmfac")


CWD = tempfile.mkdtemp(prefix="rmfac-bench-startup-")   # python -c puts the current folder first on sys.path


def wall(argv, env):
    t = time.perf_counter()
    p = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=CWD)
    dt = time.perf_counter() - t
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed (status {p.returncode}):\n{p.stderr}")
    return dt


def best(argv, env, runs):
    return min(wall(argv, env) for _ in range(runs))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--runs", type=int, default=5, help="subprocess runs per command (the best is reported)")
    ap.add_argument("--no-compile", action="store_true", help="skip the run with an empty numba cache")
    ap.add_argument("--source", metavar="DIR", help="put DIR first on PYTHONPATH (another checkout)")
    ap.add_argument("--out", metavar="FILE.json", help="also write the figures as JSON")
    a = ap.parse_args()

    env = dict(os.environ)
    if a.source:
        env["PYTHONPATH"] = os.pathsep.join([os.path.abspath(a.source)] + ([env["PYTHONPATH"]]
                                                                           if env.get("PYTHONPATH") else []))
    exe = rmfac_exe()
    commands = [
        ("python -c 'import rmfac'", [sys.executable, "-c", "import rmfac"], 1.0),
        ("rmfac --help", [exe, "--help"], 0.5),
        ("rmfac simulate --help", [exe, "simulate", "--help"], 0.5),
        ("first batch simulate (warm cache)", [sys.executable, "-c", SIMULATE], None),
    ]
    print(f"best of {a.runs} runs, {os.cpu_count()} CPUs, {sys.executable}"
          + (f", PYTHONPATH={env['PYTHONPATH']}" if a.source else ""), flush=True)
    wall([sys.executable, "-c", SIMULATE], env)          # fill numba's cache (and the OS file cache)
    rows = []
    for label, argv, goal in commands:
        t = best(argv, env, a.runs)
        verdict = "" if goal is None else f"goal {goal:.1f} s: {'met' if t <= goal else 'MISSED'}"
        print(f"  {label:<36} {t:7.3f} s   {verdict}", flush=True)
        rows.append({"command": label, "best_s": t, "goal_s": goal})
    result = {"runs": a.runs, "cpu_count": os.cpu_count(), "rows": rows}
    if not a.no_compile:
        warm = rows[-1]["best_s"]
        with tempfile.TemporaryDirectory(prefix="rmfac-numba-cache-") as cold:
            t = wall([sys.executable, "-c", SIMULATE], dict(env, NUMBA_CACHE_DIR=cold))
        print(f"  first batch simulate, empty numba cache: {t:.1f} s (compilation about {t - warm:.1f} s, "
              f"once per install and change of the compiled sources)", flush=True)
        result["cold_cache_s"] = t
        result["compile_s"] = t - warm
    os.rmdir(CWD)
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(result, fh, indent=2)
        print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
