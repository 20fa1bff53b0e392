"""Gains that hold in the worst case: a min-max design on a short horizon
======================================================================

The leader-follower example shortened to 300 steps (the paper's first DoS interval, steps 150 to
190, lies inside), with the budget of its own attack (DoS with tau_D = 100 and T_a = 10, FDI
amplitude of the paper's attack). ``rmfac.analysis.design`` searches every gain of the resilient
scheme and the two remedies against DoS windup for the gains whose worst case within the budget is
smallest, keeping the value under the scenario's own attack within 10 % of the paper gains', then
attacks the chosen gains and the paper gains again with a fresh search (another seed).
The effort here is small (a few hundred simulations per part) so that the page builds quickly;
``rmfac design`` uses 80,000 simulations for its four loops and searches of 20,000 attacks for the
selection and the verification by default (:doc:`/robust`). The script prints the numbers and writes
the folder of ``rmfac design`` (``design.toml``, ``worst.toml``, the report and its figures).

Run it as a script::

    python examples/robust_design.py [--out out/robust_design] [--steps 300]
"""
import argparse
import os
import warnings

from rmfac.analysis import AttackBudget, design
from rmfac.analysis.report.design import answer, write_design

import rmfac

SCENARIO = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scenarios", "leader_follower.toml")


def main(steps=300, out="out/robust_design", evaluations=1200, inner=96, verify=192):
    sc = rmfac.load_scenario(SCENARIO, steps=steps)
    budget = AttackBudget.of(sc, tau_d=100, t_a=10)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rmfac.GainRangeWarning)     # the remedies lie outside the theorem
        res = design(sc, budget, evaluations=evaluations, inner_evaluations=inner, verify_evaluations=verify, seed=0)
        write_design(res, out)
    b = res.baseline
    print(f"{'':28s}{'paper gains':>14s}{'designed':>14s}")
    rows = [("worst case (design search)", b["design_value"], res.design_value),
            ("worst case (verification)", b["verification"]["best_value"], res.verification["best_value"]),
            ("the scenario's own attack", b["own"], res.own), ("no attack", b["nominal"], res.nominal)]
    for name, before, after in rows:
        print(f"{name:28s}{before:14.4g}{after:14.4g}")
    print("designed gains: " + ", ".join(f"{k} = {v:.4g}" for k, v in res.gains.items()))
    print(answer(res))
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--out", default="out/robust_design")
    ap.add_argument("--steps", type=int, default=300)
    a = ap.parse_args()
    main(a.steps, a.out)
