"""The worst-case attack search of issue 3-5 on the leader-follower paper scenario (1500 steps) with the
budget of its own attack (tau_D = 100, T_a = 10): CMA-ES and random search at equal evaluations, the paper
attack's value and the constant-bias baseline (every sign pattern at full amplitude). Prints evaluations per
second, best value vs evaluations, the ratios and the wall time; writes benchmarks/bench_attack.json.

    python benchmarks/bench_attack.py [--evaluations 20000] [--quick] [--seed 0] [--out benchmarks/bench_attack.json]
"""
import argparse
import json
import math
import os
import resource
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def best_at(history, evaluations):
    """(evaluations reached, best so far) of the last history entry with at most ``evaluations``."""
    done = [(e, v) for e, v in history if e <= evaluations]
    return done[-1] if done else (0, math.nan)


def _num(v):
    return None if v is None or not math.isfinite(v) else float(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--evaluations", type=int, default=20000, help="evaluations per optimiser (default 20000)")
    ap.add_argument("--quick", action="store_true", help="2000 evaluations (a quick check, not the figures)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=os.path.join(HERE, "bench_attack.json"))
    a = ap.parse_args()
    E = 2000 if a.quick else a.evaluations
    if E < 1:
        ap.error(f"--evaluations {E}: expected an integer >= 1")
    t_all = time.perf_counter()
    from rmfac.analysis.attack.baselines import constant_bias_baseline
    from rmfac.analysis.attack.budget import AttackBudget
    from rmfac.analysis.attack.evaluate import evaluate_attacks
    from rmfac.analysis.attack.search import AttackSearch
    from rmfac.analysis.attack.space import AttackSpace

    import rmfac

    sc = rmfac.paper_scenario("leader-follower")
    budget = AttackBudget.of(sc, tau_d=100, t_a=10)
    space = AttackSpace(sc, budget)
    evaluate_attacks(sc.replace(steps=20), [AttackSpace(sc.replace(steps=20), budget).empty()])  # load the code
    startup = time.perf_counter() - t_all
    t = time.perf_counter()
    res = AttackSearch(budget, evaluations=E, optimizer="cmaes", seed=a.seed, compare=True).run(sc)
    search_s = time.perf_counter() - t
    t = time.perf_counter()
    base = constant_bias_baseline(sc, budget)
    base_s = time.perf_counter() - t
    wall = time.perf_counter() - t_all
    runs = res.settings["runs"]
    paper = res.comparisons["own_value"]
    checkpoints = sorted({c for c in (1000, 5000, 10000, 20000) if c <= E} | {E})
    if a.quick:
        checkpoints = sorted({500, 1000, E})
    rows = []
    for c in checkpoints:
        ec, vc = best_at(res.history["cmaes"], c)
        er, vr = best_at(res.history["random"], c)
        rows.append({"evaluations": c, "cmaes_evaluations": ec, "cmaes_best": vc, "random_evaluations": er,
                     "random_best": vr})
    best = res.best_value
    ratios = {"best_over_paper": best / paper, "best_over_constant_bias": best / base.best_value,
              "random_over_paper": res.comparisons["random_value"] / paper}
    print(f"leader-follower paper scenario, {sc.steps} steps; budget of its own attack (tau_D = 100, T_a = 10): "
          f"kappa = {budget.dos[0].kappa:g}, Xi0 = {budget.dos[0].xi0:g}, a = "
          f"{[round(x, 4) for x in budget.fdi_amplitude]}; search space dimension {space.dim}")
    for opt in ("cmaes", "random"):
        r = runs[opt]
        print(f"{opt:>6}: {r['evaluations']} evaluations in {r['elapsed_s']:.1f} s = "
              f"{r['evaluations'] / r['elapsed_s']:.0f} evaluations/s"
              + (f" ({r.get('restarts')} restarts, population {r.get('population')})" if opt == "cmaes" else ""))
    print(f"{'evaluations':>12} {'CMA-ES best':>14} {'random best':>14}")
    for r in rows:
        print(f"{r['evaluations']:>12} {r['cmaes_best']:>14.5g} {r['random_best']:>14.5g}"
              f"   (at {r['cmaes_evaluations']} / {r['random_evaluations']})")
    print(f"paper attack (the scenario's own): {paper:.5g}; no attack: {res.comparisons['clean_value']:.5g}")
    print(f"constant-bias baseline: {base.patterns.shape[0]} sign patterns at full amplitude in {base_s:.1f} s: "
          f"{base.best_value:.5g} (signs {base.signs.tolist()})")
    print(f"worst attack found (CMA-ES, {E} evaluations): {best:.5g}; within the budget: {res.budget_check['ok']}, "
          f"replayed value {res.budget_check['replay_value']:.5g}")
    print(f"ratios: best / paper = {ratios['best_over_paper']:.4g}, best / constant bias = "
          f"{ratios['best_over_constant_bias']:.4g}, random / paper = {ratios['random_over_paper']:.4g}")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"wall time {wall:.1f} s (searches {search_s:.1f} s, baseline {base_s:.1f} s, start-up {startup:.1f} s); "
          f"peak RSS {rss:.0f} MiB")
    data = {"scenario": "leader-follower", "steps": sc.steps, "budget": budget.describe(), "dim": space.dim,
            "evaluations": E, "seed": a.seed, "quick": a.quick,
            "evaluations_per_s": {k: runs[k]["evaluations"] / runs[k]["elapsed_s"] for k in ("cmaes", "random")},
            "elapsed_s": {k: runs[k]["elapsed_s"] for k in ("cmaes", "random")},
            "cmaes_restarts": runs["cmaes"].get("restarts"), "cmaes_population": runs["cmaes"].get("population"),
            "best_vs_evaluations": [{k: (_num(v) if isinstance(v, float) else v) for k, v in r.items()} for r in rows],
            "best_value": _num(best), "random_value": _num(res.comparisons["random_value"]), "paper_value": paper,
            "clean_value": res.comparisons["clean_value"], "constant_bias_value": _num(base.best_value),
            "constant_bias_signs": base.signs.tolist(), "constant_bias_patterns": int(base.patterns.shape[0]),
            "constant_bias_s": base_s, "ratios": {k: _num(v) for k, v in ratios.items()},
            "budget_check_ok": res.budget_check["ok"], "replay_value": _num(res.budget_check["replay_value"]),
            "wall_s": wall, "search_s": search_s, "startup_s": startup, "peak_rss_mib": rss,
            "cpu_count": os.cpu_count(), "version": rmfac.__version__}
    with open(a.out, "w") as fh:
        json.dump(data, fh, indent=2)
        fh.write("\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
