"""The min-max design on the leader-follower example, with the budget of its own attack (tau_D = 100,
T_a = 10) and the default options of ``rmfac design``: prints the time of the whole run (and the
machine's load), the designed gains' worst case (the design's and the verification's), the scenario's
own attack and the nominal run on the designed gains, and the same for the scenario's own gains.

With ``--check E`` it then attacks the designed gains with what the design never saw: a fresh CMA-ES
search of E evaluations with seed ``--check-seed`` (default 777; the design's searches use seeds 1 ..
and 1000), and held-out attacks: every constant bias sign pattern at full amplitude with the
scenario's own DoS (the constant-bias floor), the scenario's own attack, and the worst attack found on
the scenario's own gains replayed on the designed ones. It prints each and the ratio of the worst of
them to the design's reported worst case.

    python benchmarks/bench_design.py [--workers W] [--evaluations E] [--steps T] [--gains eta,rho,...]
                                      [--check 20000] [--check-seed 777] [--out result.json]
"""
import argparse
import json
import os
import time

from rmfac.analysis.attack.budget import AttackBudget

import rmfac


def _load():
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def check(sc, res, budget, evaluations, seed, executor):
    """The designed gains against a search and attacks the design never used.

    Returns the check search's result, its time, the held-out attacks' values on the designed gains
    (name -> value) and the constant-bias floor of the scenario's own gains."""
    import warnings

    from rmfac.analysis.attack.baselines import constant_bias_baseline
    from rmfac.analysis.attack.search import AttackSearch

    t = time.perf_counter()
    found = AttackSearch(budget, evaluations=evaluations, seed=seed, compare=False).run(res.scenario, executor)
    t_search = time.perf_counter() - t
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        held = {"constant bias, every sign pattern": constant_bias_baseline(res.scenario, budget,
                                                                           executor=executor).best_value,
                "the worst attack found on the scenario's gains":
                    rmfac.simulate(res.baseline["result"].scenario.with_gains(res.gains)).metric_values()[res.objective],
                "the scenario's own attack": rmfac.simulate(res.scenario).metric_values()[res.objective]}
        floor = constant_bias_baseline(sc, budget, executor=executor).best_value
    return found, t_search, held, floor


def main():
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--workers", type=int, default=0)
    ap.add_argument("--evaluations", type=int, default=None)
    ap.add_argument("--inner", type=int, default=None)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--gains", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--own-slack", type=float, default=None)
    ap.add_argument("--generations", type=int, default=None, help="CMA-ES generations per round (design())")
    ap.add_argument("--patience", type=int, default=None, help="the stopping rule's patience (design())")
    ap.add_argument("--check", type=int, default=0, help="evaluations of the independent check search (0: none)")
    ap.add_argument("--check-seed", type=int, default=777)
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
    for name in ("own_slack", "generations", "patience"):
        if getattr(a, name) is not None:
            kw[name] = getattr(a, name)
    ex, bad = open_executor(a.workers, None, "design")
    if bad:
        raise SystemExit(bad)
    print(f"load average before: {_load()} ({os.cpu_count()} cores)")
    t = time.perf_counter()
    try:
        res = rmfac.analysis.design(sc, budget, seed=a.seed, executor=ex, **kw)
        el = time.perf_counter() - t
        load = _load()
        b = res.baseline
        s = res.settings
        print(f"whole run: {el:.1f} s (design loop {s['elapsed_design_s']:.1f} s, {s['spent']} simulations spent by "
              f"the loops ({s['evaluations']}) and the selection searches, stopped: {s['stopped']}, archive "
              f"{s['archive']}, workers {a.workers}); load average after: {load}")
        print(f"designed gains: {json.dumps({k: round(v, 4) for k, v in res.gains.items()})}")
        print(f"designed: worst case {res.design_value:.4g} (design), {res.verification['best_value']:.4g} "
              f"(verification, {res.verification['evaluations']} evaluations, seed {res.verification['seed']}); "
              f"own attack {res.own:.4g} (limit {s['own_limit']:.4g}); nominal {res.nominal:.4g}")
        print(f"scenario's gains: worst case {b['design_value']:.4g} (design archive), "
              f"{b['verification']['best_value']:.4g} (verification); own attack {b['own']:.4g}; "
              f"nominal {b['nominal']:.4g}")
        print(f"certify: {res.certificate['verdict']}; outside the theorem: {res.certificate['outside_theorem']}")
        if a.check:
            found, t_search, held, floor = check(sc, res, budget, a.check, a.check_seed, ex)
            print(f"check search ({a.check} CMA-ES evaluations, seed {a.check_seed}, {t_search:.1f} s): "
                  f"{found.best_value:.4g}")
            for name, v in held.items():
                print(f"held-out on the designed gains: {name}: {v:.4g}")
            print(f"constant-bias floor of the scenario's own gains: {floor:.4g}")
            top = max([found.best_value] + list(held.values()))
            print(f"worst of the check: {top:.4g} = {top / res.worst_value:.3f} x the reported worst case "
                  f"{res.worst_value:.4g}")
    finally:
        stop_pool(ex)
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(res.summary(inf_text=True), fh, indent=1)


if __name__ == "__main__":
    main()
