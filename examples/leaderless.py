"""The paper's leaderless consensus example
==========================================

Section IV-A of the paper ("Leaderless Consensus Control"). Three followers on the directed ring
1 -> 2 -> 3 -> 1 (agents 0 -> 1 -> 2 -> 0 in the code) reach consensus under the paper's FDI attack,
DoS intervals and disturbance. The scenario is ``examples/scenarios/leaderless.toml``: the values
of :ref:`paper-scenarios`. The script runs it under the three schemes (``resilient``,
``dos-compensation`` and ``mfac``), prints each run's tail metrics (a leaderless run has no
reference: its "tracking error" is the disagreement ``||y_i - mean_j y_j||``) and writes each run's
figures (outputs, errors, attacks and, for ``resilient``, the observer's estimation error) to the
output folder.

Run it as a script::

    python examples/leaderless.py [--out out/leaderless] [--steps 1500]
"""
import argparse
import os

import rmfac
from rmfac.cli.reproduce import compare_schemes

SCENARIO = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scenarios", "leaderless.toml")


def main(steps=None, out="out/leaderless", engine="batch"):
    sc = rmfac.load_scenario(SCENARIO)
    return compare_schemes(sc if steps is None else sc.replace(steps=steps), out, "leaderless", engine)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--out", default="out/leaderless")
    ap.add_argument("--steps", type=int, default=None)
    a = ap.parse_args()
    main(a.steps, a.out)
