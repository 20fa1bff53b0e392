"""The cost of checking ``params`` given at simulation time (issue 19, item 1).

``control.input_output_response(loop, t, U, params=...)`` hands the dict to every controller block; the
blocks check it with the gain registry when they first see it (once per block and distinct dict) and
convert the gains once. This script times, side by side in one process, the paper's leader-follower
closed loop (6 agents, :func:`rmfac.build_closed_loop`) and one controller block alone
(:func:`rmfac.resilient_controller`):

- ``no params``: the block's own gains;
- ``params, new dict``: ``params={"eta": 0.2, "rho": 0.3}``, a new dict every run (checked once per run
  and block: the content is remembered, so a repeated content costs a lookup);
- ``params, new content``: a new content every run (``eta`` stepped by 1e-9), so every run pays the full
  check (:func:`rmfac.sim.blocks.apply_params` in each block).

It prints the best of ``--repeat`` interleaved runs per case as microseconds per step, and the one-off cost
of the check itself (:meth:`_Step.check` on a new content, per block).

    python benchmarks/params_check.py [--steps T] [--repeat R]
"""
import argparse
import time

import control as ct
import numpy as np

import rmfac
from rmfac.sim.network import input_signals


def _time(sys, t, U, x0, params):
    """Seconds of one input_output_response."""
    t0 = time.perf_counter()
    ct.input_output_response(sys, t, U, X0=x0, params=params)
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    T = args.steps

    sc = rmfac.paper_scenario("leader-follower", steps=T)
    loop = rmfac.build_closed_loop(sc)
    t, U = input_signals(sc)
    ctrl = rmfac.resilient_controller(2, 2, rmfac.Controller(), name="ctrl0")
    tc = np.arange(T + 1)
    Uc = np.random.default_rng(0).uniform(-1, 1, (ctrl.ninputs, T + 1))
    counter = [0]

    def new_content():
        counter[0] += 1
        return {"eta": 0.2 + 1e-9 * counter[0], "rho": 0.3}

    cases = {
        "no params": lambda: None,
        "params, new dict": lambda: {"eta": 0.2, "rho": 0.3},
        "params, new content": new_content,
    }
    systems = {"closed loop (6 agents)": (loop, t, U, loop.x0), "one controller block": (ctrl, tc, Uc, ctrl.x0)}
    for sys, tt, UU, x0 in systems.values():           # compile and warm the caches
        ct.input_output_response(sys, tt, UU, X0=x0)
    best = {}
    for _ in range(args.repeat):                       # interleaved: machine noise hits every case alike
        for sname, (sys, tt, UU, x0) in systems.items():
            for cname, make in cases.items():
                dt = _time(sys, tt, UU, x0, make())
                best[sname, cname] = min(best.get((sname, cname), np.inf), dt)
    print(f"input_output_response, {T} steps, best of {args.repeat} (microseconds per step)")
    print(f"{'':26s}" + "".join(f"{c:>22s}" for c in cases))
    for sname in systems:
        print(f"{sname:26s}" + "".join(f"{1e6 * best[sname, c] / (T + 1):22.1f}" for c in cases))
    step = ctrl.updfcn.step
    n = 200
    t0 = time.perf_counter()
    for j in range(n):
        step.check({"eta": 0.3 + 1e-9 * j})
    print(f"the check of a new params content: {1e6 * (time.perf_counter() - t0) / n:.0f} microseconds per block "
          "(once per run and block, never per step)")


if __name__ == "__main__":
    main()
