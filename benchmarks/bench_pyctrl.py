"""rmfac's python-control closed loop against a plain python-control implementation of the same loop.

The plain implementation below is written from docs/algorithm.rst alone (the resilient scheme on the
paper's benchmark agents with the paper's FDI), with no rmfac code inside its blocks: one plant block
``agent{i}`` per agent (state y_i; output the true y_i and the attacked measurement yt_i = y_i + delta_i,
both functions of the state only) and one controller block ``ctrl{i}`` per agent (the measured
neighbourhood error from its neighbours' yt, the DoS hold, the PPJM estimate and reset, the control law
and the observer group, in NumPy). rmfac is used outside the blocks only, for the scenario's numbers
(graph, gains, weights, initial values, leader trajectory, disturbance and DoS flags).

The script checks that the plain loop gives rmfac's y and u (``rmfac.simulate(sc, engine="batch")``)
to 1e-12, then times the plain loop and ``rmfac.simulate(sc, engine="control")`` side by side in this
process (best of ``--repeat`` runs each, interleaved; each run builds its loop) and prints both times
and their ratio. ``simulate_plain`` is importable (benchmarks/bench_engines.py uses it).

    python benchmarks/bench_pyctrl.py [--quick] [--repeat R] [--steps T] [--out FILE.json]

``--quick`` runs 300 steps instead of the scenario's 1500.
"""
import argparse
import json
import math
import os
import time

import control as ct
import numpy as np

import rmfac

HERE = os.path.dirname(os.path.abspath(__file__))


# ============================================================================ the plain implementation

def _paper_fdi(k, y, period):
    """docs/algorithm.rst's FDI on one agent's y (n = 2)."""
    c5 = math.cos(5 * math.pi * k / period)
    s1 = math.sin(y[0])
    s1c2 = s1 * math.cos(y[1])
    return np.array([0.5 * c5 * s1 + 0.5 * math.cos(4 * math.pi * k / period) * s1c2,
                     0.5 * c5 * math.cos(y[0]) + 0.5 * math.sin(2 * math.pi * k / period) * s1c2])


def plain_agent(i, w, fdi_period, name):
    """Agent i: y(k+1) = f(y(k), u(k)) + d(k) (the paper's benchmark agent), outputs y and yt = y + delta."""
    w1, w2, w3, w4, w5 = (float(v) for v in w)

    def update(t, x, u, params):
        y1, y2 = x
        return np.array([y1 * u[0] / (1.0 + abs(y1) ** w1) + w2 * u[0] + u[2],
                         y2 * u[1] / (1.0 + abs(y1) ** w3 + abs(y2) ** w4) + w5 * u[1] + u[3]])

    def output(t, x, u, params):
        return np.concatenate([x, x + _paper_fdi(t, x, fdi_period)])

    return ct.nlsys(update, output, inputs=["u[0]", "u[1]", "d[0]", "d[1]"],
                    outputs=["y[0]", "y[1]", "yt[0]", "yt[1]"], states=["y[0]", "y[1]"], dt=True, name=name)


def plain_controller(i, a_row, g_i, gains, name):
    """The resilient controller of agent i (docs/algorithm.rst steps 2-10), n = m = 2.

    Inputs: ``yt{j}[c]`` for agent i itself and every neighbour j (a_ij != 0), ``yref[c]`` when g_i != 0,
    ``h[c]``. State: u(k-1), du(k-1), Phi(k-1) (row-major), chi(k-1), chih, thh, dh, deh. Output: u(k).
    """
    n = m = 2
    nbrs = [j for j in range(len(a_row)) if a_row[j] != 0 and j != i]
    a = np.array([a_row[j] for j in nbrs])
    pinned = g_i != 0
    eta, rho, lam, mu = gains["eta"], gains["rho"], gains["lambda"], gains["mu"]
    l1, l2, l3, l4, l5, l6, l7, l8 = gains["l"]
    phi0, eps1, eps2 = gains["phi0"], gains["eps1"], gains["eps2"]
    signed = phi0 != 0
    sign0 = np.sign(phi0[signed])
    svd = np.linalg.svd
    nrm0 = svd(phi0, compute_uv=False)[0]
    K = len(nbrs)
    inputs = [f"yt{i}[{c}]" for c in range(n)] + [f"yt{j}[{c}]" for j in nbrs for c in range(n)]
    if pinned:
        inputs += [f"yref[{c}]" for c in range(n)]
    inputs += [f"h[{c}]" for c in range(n)]

    def step(x, inp):
        u, du, phi = x[0:2], x[2:4], x[4:8].reshape(n, m)
        chi_prev, chih, thh, dh, deh = x[8:10], x[10:12], x[12:14], x[14:16], x[16:18]
        yi = inp[0:2]
        ynb = inp[2:2 + 2 * K].reshape(K, n)
        xa = a @ (ynb - yi)                                      # step 2, measured
        if pinned:
            xa = xa + g_i * (inp[2 + 2 * K:4 + 2 * K] - yi)
        h = inp[-2:]
        chi = h * xa + (1.0 - h) * chi_prev                      # step 4, the hold
        P = phi + rho * np.outer(chi - chi_prev - phi @ du, du) / (lam + du @ du)     # step 5
        nrm = svd(P, compute_uv=False)[0]                        # ||P||, the 2-norm
        if nrm < eps1 or math.sqrt(du @ du) < eps2 or np.any(np.sign(P[signed]) != sign0):    # step 6
            P = phi0
            nrm = nrm0
        chit = chi - chih                                        # step 7
        unew = u - eta * (P.T @ (chih + l3 * chit + l1 * deh + l2 * dh)) / (mu + nrm * nrm)   # step 8
        dunew = unew - u
        p = P @ dunew + thh                                      # step 9
        xnext = np.concatenate([unew, dunew, P.reshape(-1), chi,
                                chih + p + l1 * deh + l2 * dh + l3 * chit, thh + l4 * dh + l5 * deh + l6 * chit,
                                dh + l7 * p, deh + l8 * p])
        return unew, xnext

    def update(t, x, inp, params):
        return step(x, inp)[1]

    def output(t, x, inp, params):
        return step(x, inp)[0]

    states = (["u[0]", "u[1]", "du[0]", "du[1]"] + [f"phi[{j}]" for j in range(4)]
              + [f"{s}[{c}]" for s in ("chi", "chih", "thh", "dh", "deh") for c in range(n)])
    return ct.nlsys(update, output, inputs=inputs, outputs=["u[0]", "u[1]"], states=states, dt=True, name=name)


def plain_loop(sc):
    """The plain closed loop of a paper-plant, paper-FDI, resilient scenario.

    Returns ``(sys, X0, timepts, U)`` for ``control.input_output_response``; the outputs are
    ``y{i}[c]`` then ``u{i}[j]``.
    """
    c = sc.controller
    if c.scheme != "resilient" or not isinstance(sc.plant, rmfac.PaperPlant) or c.matrix_norm != "2":
        raise ValueError("the plain implementation covers the resilient scheme on the paper plant (2-norm)")
    N, n, T = sc.n_agents, 2, sc.steps
    A, g = sc.graph.adjacency, sc.graph.pinning
    period = sc.fdi.period if isinstance(sc.fdi, rmfac.PaperFDI) else None
    gains = {"eta": float(c.eta), "rho": c.rho, "lambda": c.lam, "mu": c.mu, "l": [float(v) for v in c.l],
             "phi0": np.array(c.phi0, dtype=float), "eps1": c.eps1, "eps2": c.eps2}
    if period is None:
        raise ValueError("the plain implementation covers the paper's FDI")
    agents = [plain_agent(i, sc.plant.weights[i], period, f"agent{i}") for i in range(N)]
    ctrls = [plain_controller(i, A[i], g[i], gains, f"ctrl{i}") for i in range(N)]
    conns, inplist, inputs = [], [], []
    for i in range(N):
        conns += [[f"agent{i}.u[{q}]", f"ctrl{i}.u[{q}]"] for q in range(2)]
        for lbl in ctrls[i].input_labels:
            if lbl.startswith("yt"):
                j, q = lbl[2:].split("[")
                conns.append([f"ctrl{i}.{lbl}", f"agent{j}.yt[{q}"])
    leader = not sc.leaderless
    if leader:
        inplist += [[f"ctrl{i}.yref[{q}]" for i in range(N) if g[i] != 0] for q in range(n)]
        inputs += [f"yref[{q}]" for q in range(n)]
    for i in range(N):
        inplist += [f"agent{i}.d[{q}]" for q in range(n)]
        inputs += [f"d{i}[{q}]" for q in range(n)]
    for i in range(N):
        inplist += [f"ctrl{i}.h[{q}]" for q in range(n)]
        inputs += [f"h{i}[{q}]" for q in range(n)]
    outlist = [f"agent{i}.y[{q}]" for i in range(N) for q in range(n)]
    outlist += [f"ctrl{i}.u[{q}]" for i in range(N) for q in range(2)]
    sys = ct.interconnect(agents + ctrls, connections=conns, inplist=inplist, inputs=inputs, outlist=outlist,
                          outputs=[f"y{i}[{q}]" for i in range(N) for q in range(n)]
                          + [f"u{i}[{q}]" for i in range(N) for q in range(2)], dt=True, check_unused=False)
    X0 = [np.asarray(sc.initial_output[i], dtype=float) for i in range(N)]
    for i in range(N):
        X0.append(np.concatenate([np.asarray(c.u_init[i], dtype=float), np.zeros(2), gains["phi0"].reshape(-1),
                                  np.zeros(10)]))
    cols = ([sc.reference()] if leader else []) + [sc.disturbance_array().reshape(T, -1),
                                                   sc.dos_flags().reshape(T, -1).astype(float)]
    U = np.concatenate(cols, axis=1).T
    U = np.concatenate([U, U[:, -1:]], axis=1)          # k = T: only the outputs y(T) are read there
    return sys, np.concatenate(X0), np.arange(T + 1), U


def simulate_plain(sc, loop=None):
    """Run the plain loop: ``(y (T+1, N, 2), u (T, N, 2))``. ``loop``: a prebuilt :func:`plain_loop`."""
    sys, X0, t, U = plain_loop(sc) if loop is None else loop
    Y = np.asarray(ct.input_output_response(sys, t, U, X0=X0).outputs)
    N, T = sc.n_agents, sc.steps
    return Y[:2 * N].T.reshape(T + 1, N, 2), Y[2 * N:, :T].T.reshape(T, N, 2)


# ============================================================================ check and timing

def check(sc, tol=1e-12):
    """The plain loop's y and u against rmfac's batched engine; returns the largest relative differences."""
    y, u = simulate_plain(sc)
    ref = rmfac.simulate(sc, engine="batch")
    dy = float(np.max(np.abs(y - ref.y)) / max(1.0, np.max(np.abs(ref.y))))
    du = float(np.max(np.abs(u - ref.u)) / max(1.0, np.max(np.abs(ref.u))))
    if not (dy <= tol and du <= tol):
        raise AssertionError(f"the plain loop differs from rmfac: max |dy| = {dy:.3g}, max |du| = {du:.3g} "
                             f"(relative to the largest value), expected <= {tol:g}")
    return dy, du


def timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="300 steps instead of 1500")
    ap.add_argument("--steps", type=int, default=None, help="number of steps (default 1500, 300 with --quick)")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions of each (best is reported)")
    ap.add_argument("--out", default=None, help="write the figures as JSON")
    a = ap.parse_args()
    steps = a.steps or (300 if a.quick else 1500)
    sc = rmfac.paper_scenario("leader-follower", steps=steps)
    print(f"leader-follower paper scenario, {steps} steps, 6 agents, resilient, FDI + DoS", flush=True)
    rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=5), engine="control")   # load compiled code
    dy, du = check(sc)
    print(f"plain loop = rmfac batch engine: max relative |dy| = {dy:.2g}, |du| = {du:.2g}", flush=True)
    plain, mine = [], []
    for r in range(a.repeat):       # interleaved, so that both see the same machine load
        plain.append(timed(lambda: simulate_plain(sc)))
        mine.append(timed(lambda: rmfac.simulate(sc, engine="control")))
        print(f"  run {r + 1}: plain {plain[-1]:.3f} s, rmfac {mine[-1]:.3f} s, ratio {mine[-1] / plain[-1]:.3f}",
              flush=True)
    tp, tm = min(plain), min(mine)
    ratios = [b / p for p, b in zip(plain, mine)]
    print(f"plain python-control loop:          {tp:.3f} s  (best of {a.repeat}; builds the loop and runs it)")
    print(f"rmfac.simulate(engine='control'):   {tm:.3f} s  (best of {a.repeat}; builds the loop, runs it and "
          "fills the full Result)")
    print(f"ratio rmfac / plain:                {tm / tp:.3f}  (best / best; per-run ratios "
          f"{', '.join(f'{x:.3f}' for x in ratios)})")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump({"steps": steps, "plain_s": plain, "rmfac_control_s": mine, "best_plain_s": tp,
                       "best_rmfac_s": tm, "ratio": tm / tp, "max_rel_dy": dy, "max_rel_du": du,
                       "cpu_count": os.cpu_count()}, fh, indent=2)
        print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
