"""How the default observer gains l1..l8 were chosen
==================================================

The paper gives no values for the observer gains; its Theorem 3 gives ranges (l1, l2, l4, l5, l7,
l8 in (0, 1] and l3, l6 in (1, 2]). This script picks the defaults of
``rmfac.model.gains.PAPER_L`` (:ref:`default-observer-gains`):

1. search the paper's ranges, with l3 and l6 kept at most 1.9 so that eq17's factor ``|1 - l3|``
   stays below 1, for the gains with the smallest spectral radius of the reduced observer error
   map (eq16 with eq7-eq9, frozen PPJM): ``rmfac.analysis.best_gains``;
2. round them to two decimals;
3. accept them only if a box of gains around them is verified at margin 0.05 by one common
   quadratic Lyapunov function (``rmfac.analysis.observer_gain_box``, an SDP whose answer is checked
   again with numpy), and both paper scenarios stay bounded under all three schemes.

Run it as a script::

    python examples/choose_gains.py
"""
import numpy as np
from rmfac.analysis.checks.observer import PAPER_RANGES

import rmfac


def main(starts=6, steps=1500):
    ranges = np.array(PAPER_RANGES, dtype=float)
    ranges[[2, 5], 1] = 1.9
    best = rmfac.analysis.best_gains(ranges=ranges, starts=starts)
    l = np.round(best.gains, 2)  # noqa: E741
    radius = rmfac.analysis.reduced_spectral_radius(l)
    box = rmfac.analysis.observer_gain_box(l, margin=0.05)
    box.verify()
    print(f"best gains {np.round(best.gains, 4).tolist()} (reduced radius {best.radius:.4f})")
    print(f"rounded    {l.tolist()} (reduced radius {radius:.4f}); gain box at margin 0.05: {box.status}, "
          f"half-width {box.halfwidth:.4f}, verified by numpy: {box.verified}")
    bounded = True
    for name in ("leaderless", "leader-follower"):
        for scheme in ("resilient", "mfac", "dos-compensation"):
            res = rmfac.simulate(rmfac.paper_scenario(name, scheme=scheme, l=l, steps=steps), engine="batch")
            bounded &= res.diverged_at is None
    print(f"both paper scenarios bounded under the three schemes: {bounded}")
    return l, radius, box, bounded


if __name__ == "__main__":
    import argparse

    argparse.ArgumentParser(description=__doc__.partition("\n")[0]).parse_args()   # --help, and no stray options
    main()
