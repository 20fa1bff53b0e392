"""rmfac controllers around your own python-control plant
========================================================

The controller structure of the paper's Section III (DoS compensation observer eq4, observer group
eq6-eq9, PPJM estimator eq10-eq11 and control law eq12, see :doc:`/algorithm`) as rmfac's
python-control blocks, wired to a user-written plant and simulated with plain python-control
calls (``control.interconnect`` by signal name, ``control.input_output_response``).

Three agents, each the scalar nonlinear plant ``y(k+1) = 0.6 y(k) + 0.3 sin(y(k)) + u(k) + d(k)``,
on the chain leader -> 0 -> 1 -> 2, with agent 1's channel jammed for steps 50 <= k < 80. The
leader steps from 1 to 2 half-way. The tests check that this hand-wired loop gives exactly the
numbers of ``rmfac.simulate`` on the same scenario.

Run it as a script::

    python examples/custom_plant.py [--steps 300]
"""
import argparse

import control as ct
import numpy as np

import rmfac


def user_agent(name):
    """The user's own plant: states = outputs y[0], inputs u[0] and d[0]."""
    return ct.nlsys(lambda t, x, u, p: 0.6 * x + 0.3 * np.sin(x) + u[0] + u[1],
                    lambda t, x, u, p: x, inputs=["u[0]", "d[0]"], outputs=["y[0]"], states=["y[0]"],
                    dt=True, name=name)


GRAPH = rmfac.Graph([[0, 0, 0], [1, 0, 0], [0, 1, 0]], pinning=[1, 0, 0])
GAINS = {"eta": 0.3, "rho": 0.2, "lambda": 1.0, "mu": 1.0,
         **{f"l{j + 1}": v for j, v in enumerate(rmfac.model.scenario.PAPER_L)}}
Y_INIT = [0.5, -0.3, 1.0]


def closed_loop():
    """Wire plants, FDI channels (none here), neighborhood errors, DoS observers
    and controllers by signal name with control.interconnect."""
    N = GRAPH.n_agents
    plants = [user_agent(f"agent{i}") for i in range(N)]
    fdis = [rmfac.fdi_channel(lambda k, y: np.zeros(1), 1, name=f"fdi{i}") for i in range(N)]
    nbhd = rmfac.neighborhood_block(GRAPH, 1, name="nbhd")
    doss = [rmfac.dos_observer(1, name=f"dos{i}") for i in range(N)]
    ctrls = [rmfac.resilient_controller(1, 1, params=GAINS, name=f"ctrl{i}") for i in range(N)]
    conns = []
    for i in range(N):
        conns += [[f"agent{i}.u[0]", f"ctrl{i}.u[0]"], [f"fdi{i}.y[0]", f"agent{i}.y[0]"],
                  [f"nbhd.y{i}[0]", f"fdi{i}.yt[0]"], [f"dos{i}.xa[0]", f"nbhd.xi{i}[0]"],
                  [f"ctrl{i}.chi[0]", f"dos{i}.chi[0]"]]
    inplist = ["nbhd.yref[0]"] + [f"agent{i}.d[0]" for i in range(N)] + [f"dos{i}.h[0]" for i in range(N)]
    inputs = ["yref[0]"] + [f"d{i}[0]" for i in range(N)] + [f"h{i}[0]" for i in range(N)]
    outlist = [f"agent{i}.y[0]" for i in range(N)] + [f"ctrl{i}.u[0]" for i in range(N)]
    outputs = [f"y{i}[0]" for i in range(N)] + [f"u{i}[0]" for i in range(N)]
    sys = ct.interconnect(plants + fdis + [nbhd] + doss + ctrls, connections=conns, inplist=inplist,
                          outlist=outlist, inputs=inputs, outputs=outputs, dt=True, check_unused=False,
                          name="custom_loop")
    x0 = np.concatenate([Y_INIT, np.zeros(N)] + [c.x0 for c in ctrls])
    return sys, x0


def inputs(steps):
    """yref = 1 then 2, a small disturbance, and agent 1 jammed in [50, 80)."""
    k = np.arange(steps + 1)
    yref = np.where(k < steps // 2, 1.0, 2.0)
    d = 0.02 * np.sin(0.05 * k)
    h1 = np.where((k >= 50) & (k < 80), 0.0, 1.0)
    return k, np.vstack([yref, d, d, d, np.ones_like(k), h1, np.ones_like(k)])


def main(steps=300):
    sys, x0 = closed_loop()
    t, U = inputs(steps)
    resp = ct.input_output_response(sys, t, U, X0=x0)
    y = np.asarray(resp.outputs[:3])
    err = np.abs(y[:, -20:] - U[0, -20:]).max()
    print(f"{sys.name}: {sys.nstates} states, {sys.ninputs} inputs; after {steps} steps the largest "
          f"tracking error over the last 20 steps is {err:.3g}")
    return resp


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--steps", type=int, default=300)
    main(ap.parse_args().steps)
