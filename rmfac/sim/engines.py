"""Engines: drivers of the one kernel.

- ``engine="control"``: the closed loop of :func:`rmfac.build_closed_loop`,
  run with ``control.input_output_response``.
- ``engine="batch"``: the batched engine (:mod:`rmfac.sim.batch`) with one variant.

Both return a :class:`~rmfac.sim.result.Result` with the arrays of docs/results.rst.

Examples
--------
>>> import numpy as np, rmfac
>>> sc = rmfac.paper_scenario("leaderless", steps=30)
>>> a = rmfac.simulate(sc, engine="control"); b = rmfac.simulate(sc, engine="batch")
>>> bool(np.allclose(a.y, b.y, rtol=0, atol=1e-12))
True
"""
from __future__ import annotations

import warnings

import numpy as np

from rmfac._checks import brief, check_progress
from rmfac.sim.network import OBSERVER_SIGNALS, build_closed_loop, input_signals
from rmfac.sim.result import OBSERVER_ARRAYS, Result, mask_divergence

__all__ = ["simulate"]

ENGINES = ("control", "batch")


def _run_control(sc, progress=None):
    import control as ct

    from rmfac.sim.batch import allocate

    a = {k: (v if k == "y0" else v[0]) for k, v in allocate(sc, 1).items()}
    a["dos"] = sc.dos_flags()
    T, N, n, m = sc.steps, sc.n_agents, sc.n, sc.m
    sys = build_closed_loop(sc, guard=True, progress=progress, outputs="all")
    t, U = input_signals(sc)
    resp = ct.input_output_response(sys, t, U, X0=sys.x0)
    Y = np.asarray(resp.outputs)
    idx = sys.output_index

    def sig(base, i, count):
        return Y[[idx[f"{base}{i}[{q}]"] for q in range(count)]].T

    alive = np.stack([Y[idx[f"alive{i}"]] for i in range(N)], axis=1)
    for i in range(N):
        a["y"][:, i] = sig("y", i, n)
        a["u"][:, i] = sig("u", i, m)[:T]
        a["xi"][:, i] = sig("xi", i, n)[:T]
        a["xi_measured"][:, i] = sig("xa", i, n)[:T]
        a["delta"][:, i] = sig("delta", i, n)[:T]
        a["chi"][:, i] = sig("chi", i, n)[:T]
        L = a["phi_hat"].shape[-1]
        a["phi_hat"][:, i] = sig("phi", i, n * L)[:T].reshape(T, n, L)
        a["reset"][:, i] = Y[idx[f"reset{i}"], :T] != 0
        if sc.controller.scheme == "resilient":
            for arr, nm in zip(OBSERVER_ARRAYS, OBSERVER_SIGNALS):
                a[arr][:, i] = sig(nm, i, n)[:T]
    dead = np.flatnonzero(np.any(alive == 0, axis=1))
    return a, (int(dead[0]) if dead.size else None)


def simulate(scenario, engine="batch", progress=None):
    """Simulate a scenario.

    Parameters
    ----------
    scenario : Scenario
        For example from :func:`rmfac.load_scenario` or :func:`rmfac.paper_scenario`.
    engine : {"batch", "control"}
        ``batch`` (the default): the batched engine (compiled); ``control``: the
        python-control closed loop (slower). They agree to 1e-12.
    progress : callable(done, total), optional
        Called after each step by the control engine (the batch engine is done in milliseconds).

    Returns
    -------
    Result
        A run that blows up (non-finite y or |y| > 1e6) stops at that step:
        ``diverged_at`` is set, every array holds NaN from there on, and a
        ``RuntimeWarning`` says so.

    Raises
    ------
    TypeError
        ``scenario`` is not an :class:`rmfac.Scenario`, or ``progress`` is neither None nor callable.
    ValueError
        An unknown ``engine``.

    Examples
    --------
    >>> import rmfac
    >>> res = simulate(rmfac.paper_scenario("leader-follower", steps=30))
    >>> res.y.shape, res.meta["engine"], res.diverged_at is None
    ((31, 6, 2), 'batch', True)
    >>> res.y[0, 0].tolist()                  # y_0(0) of the paper's scenario
    [1.0, 0.5]
    """
    from rmfac import __version__
    from rmfac.model.scenario import Scenario

    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario: expected an rmfac.Scenario, got {type(scenario).__name__}")
    if not isinstance(engine, str) or engine not in ENGINES:

        raise ValueError(f"engine: got {brief(engine)}, expected one of {ENGINES}")
    check_progress(progress)
    from rmfac.memory import check_simulate

    check_simulate(scenario, engine)              # the trajectories must fit in memory: refused before the run
    if engine == "batch":
        from rmfac.sim.batch import simulate_batch

        res = simulate_batch(scenario).result(0)
        arrays, diverged = res.arrays, res.diverged_at
    else:
        with np.errstate(all="ignore"):
            arrays, diverged = _run_control(scenario, progress)
        mask_divergence(arrays, diverged)
    if diverged is not None:
        warnings.warn(f"the run diverged at step k = {diverged} (non-finite y or |y| > 1e6); "
                      "arrays hold NaN from there on", RuntimeWarning, stacklevel=2)
    meta = {"scenario": scenario.to_dict(), "source": scenario.source, "version": __version__,
            "engine": engine, "diverged_at": diverged}
    return Result(arrays, meta)
