"""Shared test helpers."""
import importlib

import numpy as np
from rmfac.analysis.attack.budget import AttackBudget, DosBudget

#: an attack budget with every kind of bound: two DoS groups (onsets, durations, an interval count, one
#: component only), FDI amplitude per component, a rate bound, on two agents
RICH = AttackBudget(dos=[DosBudget(agents=[0, 1, 2], kappa=1.5, tau_d=50, xi0=20, t_a=5, max_intervals=3),
                         DosBudget(agents=[3, 4, 5], components=[0], xi0=30)],
                    fdi_amplitude=[0.3, 0.2], fdi_rate=0.25, fdi_agents=[1, 4])


def assert_results_equal(a, b, rtol=1e-12):
    """Every array of two results equal to ``rtol`` relative to the array's scale
    (NaN in the same places)."""
    assert sorted(a.arrays) == sorted(b.arrays)
    for name in a.arrays:
        x, y = np.asarray(a.arrays[name], dtype=float), np.asarray(b.arrays[name], dtype=float)
        assert x.shape == y.shape, name
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)
        fin = ~np.isnan(x)
        scale = max(1.0, float(np.max(np.abs(x[fin]), initial=0.0)))
        np.testing.assert_allclose(x[fin], y[fin], rtol=0, atol=rtol * scale, err_msg=name)
    assert a.diverged_at == b.diverged_at


def random_graph(draw, N):
    """A hypothesis-drawn valid graph: a random spanning tree (each agent but the root hears an agent
    earlier in a random order), extra edges added on top, and the root pinned to a leader or not.
    Returns (adjacency, pinning)."""
    from hypothesis import strategies as st

    A = np.zeros((N, N))
    order = draw(st.permutations(range(N)))
    for pos in range(1, N):
        A[order[pos], order[draw(st.integers(0, pos - 1))]] = draw(st.floats(0.2, 2.0))
    for _ in range(draw(st.integers(0, N))):
        i, j = draw(st.integers(0, N - 1)), draw(st.integers(0, N - 1))
        if i != j:
            A[i, j] += draw(st.floats(0.0, 1.5))
    g = np.zeros(N)
    if draw(st.booleans()):
        g[order[0]] = draw(st.floats(0.5, 2.0))
    return A, g


def resolve_dotted(dotted):
    """The object named ``pkg.module.name``: the longest importable module prefix, then attributes."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for part in parts[cut:]:
            obj = getattr(obj, part)
        return obj
    raise ImportError(dotted)


def system_plant_scenario(steps=40):
    """The leaderless paper scenario (mfac scheme) whose agents are a python-control ``ss`` system built in
    Python (a SystemPlant: what a user without a scenario file sends to workers), with a bias FDI."""
    import control as ct

    import rmfac
    from rmfac.model.attacks import BiasFDI
    from rmfac.model.plants import SystemPlant

    sc = rmfac.paper_scenario("leaderless", scheme="mfac", steps=steps)
    lag = ct.ss([[0.5, 0.0], [0.0, 0.6]], [[1.0, 0.0, 1.0, 0.0], [0.1, 0.4, 0.0, 1.0]], np.eye(2), np.zeros((2, 4)),
                dt=True, inputs=["u[0]", "u[1]", "d[0]", "d[1]"], outputs=["y[0]", "y[1]"], name="lag")
    return sc.replace(plant=SystemPlant(lag, sc.n_agents), fdi=BiasFDI(value=[0.05, 0.0], during=[[5, 20]]))


def alive(pid):
    """Whether process ``pid`` runs (a zombie does not): read from /proc."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
