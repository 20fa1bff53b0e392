"""Write every result array of a fixed set of runs to one folder, to compare two commits bit for bit.

Usage: ``python scripts/snapshot_outputs.py OUT`` then ``python scripts/snapshot_outputs.py --compare A B``.

The runs: both paper scenarios x 3 schemes x {no attack, FDI + DoS} x both engines, the example
scenario files on both engines, a seeded batch with overrides and random DoS, and a seeded attack
study (worst.toml, history.csv) through the command line. Only the public API is used, so the same
script runs on commits whose internal layout differs.
"""
import json
import os
import shutil
import subprocess
import sys

import numpy as np


def snapshot(out):
    import rmfac

    os.makedirs(out, exist_ok=True)
    runs = {}
    for name in ("leader-follower", "leaderless"):
        for scheme in ("resilient", "mfac", "dos-compensation"):
            for attacks in ("none", "fdi+dos"):
                sc = rmfac.paper_scenario(name, scheme=scheme, attacks=attacks)
                for engine in ("batch", "control"):
                    runs[f"{name}_{scheme}_{attacks}_{engine}"] = rmfac.simulate(sc, engine=engine)
    here = os.path.join(os.path.dirname(__file__), "..", "examples", "scenarios")
    for f in sorted(os.listdir(here)):
        sc = rmfac.load_scenario(os.path.join(here, f))
        for engine in ("batch", "control"):
            runs[f"file_{f[:-5]}_{engine}"] = rmfac.simulate(sc, engine=engine)
    for key, res in runs.items():
        res.save(os.path.join(out, key + ".npz"))
    sc = rmfac.paper_scenario("leader-follower", steps=600)
    b = rmfac.simulate_batch(sc, overrides={"eta": np.linspace(0.05, 0.3, 16), "l3": np.full(16, 1.8)},
                             seeds=np.arange(16), metrics_only=True)
    np.savez(os.path.join(out, "batch_metrics.npz"), **{k: np.asarray(v) for k, v in b.metrics.items()})
    # the study runs inside OUT on a copy of the file, so that the paths it writes are the same for every checkout
    shutil.copy(os.path.join(here, "leader_follower.toml"), out)
    cli = "import sys, rmfac; sys.exit(rmfac.cli.console.run(sys.argv[1:]))"   # rmfac.console before the layers
    subprocess.run([sys.executable, "-c", cli, "attack", "leader_follower.toml", "--out", "study", "--evaluations",
                    "120", "--seed", "7", "--steps", "300", "--schemes", "resilient", "--no-baseline", "--workers",
                    "1"], check=True, cwd=out)
    print(f"{len(runs)} runs written to {out}")


def _meta(value):
    meta = json.loads(str(value))
    if isinstance(meta.get("source"), str):
        meta["source"] = os.path.basename(meta["source"])
    return meta


def compare(a, b):
    arrays = files = 0
    bad = []
    for root, _, names in os.walk(a):
        for n in sorted(names):
            pa = os.path.join(root, n)
            pb = os.path.join(b, os.path.relpath(pa, a))
            if n.endswith(".npz"):
                with np.load(pa, allow_pickle=False) as x, np.load(pb, allow_pickle=False) as y:
                    if sorted(x.files) != sorted(y.files):
                        bad.append(f"{pa}: keys differ")
                    for k in x.files:
                        arrays += 1
                        if k == "meta":     # JSON; its source path names the checkout: compare the file name
                            same = _meta(x[k]) == _meta(y[k])
                        else:
                            same = np.array_equal(x[k], y[k], equal_nan=x[k].dtype.kind in "fc")
                        if not same:
                            bad.append(f"{pa}:{k}")
            elif n in ("worst.toml", "history.csv"):
                files += 1
                if open(pa, "rb").read() != open(pb, "rb").read():
                    bad.append(pa)
    print(f"compared {arrays} arrays and {files} files: {len(bad)} differ")
    for x in bad:
        print("  differs:", x)
    return 1 if bad or not arrays else 0


if __name__ == "__main__":
    if sys.argv[1] == "--compare":
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    snapshot(sys.argv[1])
