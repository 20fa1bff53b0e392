"""The min-max design on the leader-follower example, with the budget of its own attack (tau_D = 100,
T_a = 10) and the default options of ``rmfac design``: prints the time of the whole run, the designed
gains' worst case (the design's and the verification's), the scenario's own attack and the nominal run
on the designed gains, and the same for the scenario's own gains.

    python benchmarks/bench_design.py [--workers W] [--evaluations E] [--steps T] [--gains eta,rho,...]
"""
import argparse
import json
import os
import time

import rmfac
from rmfac.analysis.attack.budget import AttackBudget


def main():
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--workers", type=int, default=0)
    ap.add_argument("--evaluations", type=int, default=None)
    ap.add_argument("--inner", type=int, default=None)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--gains", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="write result.json here")
    a = ap.parse_args()
    here = os.path.dirname(os.path.abspath(__file__))
    sc = rmfac.load_scenario(os.path.join(here, "..", "examples", "scenarios", "leader_follower.toml"), steps=a.steps)
    budget = AttackBudget.of(sc, tau_d=100, t_a=10)
    from rmfac.analysis.robust.cli import DEFAULTS
    from rmfac.cli.workers import open_executor, stop_pool

    kw = dict(DEFAULTS)
    if a.evaluations:
        kw["evaluations"] = a.evaluations
    if a.inner:
        kw["inner_evaluations"] = a.inner
    if a.gains:
        kw["gains"] = a.gains.split(",")
    ex, bad = open_executor(a.workers, None, "design")
    if bad:
        raise SystemExit(bad)
    t = time.perf_counter()
    try:
        res = rmfac.analysis.design(sc, budget, seed=a.seed, executor=ex, **kw)
    finally:
        stop_pool(ex)
    el = time.perf_counter() - t
    b = res.baseline
    print(f"whole run: {el:.1f} s ({res.settings['spent']} design evaluations, stopped: {res.settings['stopped']}, "
          f"archive {res.settings['archive']}, workers {a.workers})")
    print(f"designed gains: {json.dumps({k: round(v, 4) for k, v in res.gains.items()})}")
    print(f"designed: worst case {res.design_value:.4g} (design), {res.verification['best_value']:.4g} "
          f"(verification, {res.verification['evaluations']} evaluations, seed {res.verification['seed']}); "
          f"own attack {res.own:.4g}; nominal {res.nominal:.4g}")
    print(f"scenario's gains: worst case {b['design_value']:.4g} (design archive), "
          f"{b['verification']['best_value']:.4g} (verification); own attack {b['own']:.4g}; nominal {b['nominal']:.4g}")
    print(f"certify: {res.certificate['verdict']}; outside the theorem: {res.certificate['outside_theorem']}")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(res.summary(), fh, indent=1)


if __name__ == "__main__":
    main()
