"""The paper's leaderless consensus example (Section IV, first numerical example).

Three followers on a directed ring reach consensus under the paper's FDI
attack, DoS intervals and disturbance; the script runs the three schemes and
writes their figures (the "tracking error" printed is the disagreement
||y_i - mean_j y_j||).

    python examples/leaderless.py [--out out/leaderless] [--steps 1500]
"""
import argparse
import os

import rmfac
from rmfac.reproduce import compare_schemes

SCENARIO = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scenarios", "leaderless.toml")


def main(steps=None, out="out/leaderless", engine="batch"):
    sc = rmfac.load_scenario(SCENARIO)
    return compare_schemes(sc if steps is None else sc.replace(steps=steps), out, "leaderless", engine)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/leaderless")
    ap.add_argument("--steps", type=int, default=None)
    a = ap.parse_args()
    main(a.steps, a.out)
