"""The paper's leader-follower consensus example
===============================================

Section IV-B of the paper ("Leader-Follower Tracking Control"). Six followers, agents 0 and 3
pinned to a piecewise-constant leader, track it under the paper's FDI attack, DoS intervals and
disturbance. The scenario is ``examples/scenarios/leader_follower.toml``: the values of
:ref:`paper-scenarios`. The script runs it under the three schemes (``resilient``,
``dos-compensation`` and ``mfac``; the paper's last figure is conventional MFAC under attack),
prints each run's tail metrics and writes each run's figures to the output folder.

Run it as a script::

    python examples/leader_follower.py [--out out/leader_follower] [--steps 1500]
"""
import argparse
import os

import rmfac
from rmfac.cli.reproduce import compare_schemes

SCENARIO = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scenarios", "leader_follower.toml")


def main(steps=None, out="out/leader_follower", engine="batch"):
    sc = rmfac.load_scenario(SCENARIO)
    return compare_schemes(sc if steps is None else sc.replace(steps=steps), out, "leader-follower", engine)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--out", default="out/leader_follower")
    ap.add_argument("--steps", type=int, default=None)
    a = ap.parse_args()
    main(a.steps, a.out)
