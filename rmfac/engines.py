"""Engines: drivers of the one kernel.

- ``engine="control"``: the closed loop of :func:`rmfac.build_closed_loop`,
  run with ``control.input_output_response``.
- ``engine="batch"``: a direct loop over time applying :mod:`rmfac.kernel` to
  all agents at once (the batched engine).

Both return a :class:`~rmfac.results.Result` with the arrays of SCENARIO.md.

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

import control as ct
import numpy as np

from . import kernel
from .network import OBSERVER_SIGNALS, build_closed_loop, input_signals
from .results import OBSERVER_ARRAYS, Result, divergence_step, mask_divergence

ENGINES = ("control", "batch")


def _allocate(sc):
    T, N, n, m = sc.steps, sc.n_agents, sc.n, sc.m
    nan = np.nan
    a = {"y": np.full((T + 1, N, n), nan), "u": np.full((T, N, m), nan)}
    if not sc.leaderless:
        a["y0"] = sc.reference().astype(float)
    for k in ("xi", "xi_measured", "chi"):
        a[k] = np.full((T, N, n), nan)
    a["dos"] = sc.dos_flags()
    a["phi_hat"] = np.full((T, N, n, m), nan)
    a["reset"] = np.zeros((T, N), dtype=bool)
    if sc.controller.scheme == "resilient":
        for k in OBSERVER_ARRAYS:
            a[k] = np.full((T, N, n), nan)
    return a


def _run_batch(sc, progress=None):
    a = _allocate(sc)
    T = sc.steps
    gains = sc.controller.gains()
    scheme = sc.controller.scheme
    A, g = sc.graph.adjacency, sc.graph.pinning
    y0 = sc.reference()
    d = sc.disturbance_array()
    h = a["dos"]
    x = sc.plant.initial_state(sc.initial_output)
    state = kernel.initial_state(gains, sc.controller.u_init)
    observers = scheme == "resilient"
    for k in range(T + 1):
        yk = np.asarray(sc.plant.output(k, x), dtype=float)
        a["y"][k] = yk
        if divergence_step(yk[None]) is not None or k == T:
            break
        ref = None if y0 is None else y0[k]
        yt = yk + sc.fdi(k, yk)
        a["xi"][k] = kernel.neighborhood_error(A, g, yk, ref)
        xa = kernel.neighborhood_error(A, g, yt, ref)
        a["xi_measured"][k] = xa
        state, out, chi = kernel.step(state, xa, h[k], gains, scheme)
        a["chi"][k], a["u"][k], a["phi_hat"][k], a["reset"][k] = chi, out.u, out.phi, out.reset
        if observers:
            for name in OBSERVER_ARRAYS:
                a[name][k] = getattr(out, name)
        x = sc.plant.update(k, x, out.u, d[k])
        if progress is not None:
            progress(k + 1, T)
    return a, divergence_step(a["y"])


def _run_control(sc, progress=None):
    a = _allocate(sc)
    T, N, n, m = sc.steps, sc.n_agents, sc.n, sc.m
    sys = build_closed_loop(sc, guard=True)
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
        a["chi"][:, i] = sig("chi", i, n)[:T]
        a["phi_hat"][:, i] = sig("phi", i, n * m)[:T].reshape(T, n, m)
        a["reset"][:, i] = Y[idx[f"reset{i}"], :T] != 0
        if sc.controller.scheme == "resilient":
            for arr, nm in zip(OBSERVER_ARRAYS, OBSERVER_SIGNALS):
                a[arr][:, i] = sig(nm, i, n)[:T]
    dead = np.flatnonzero(np.any(alive == 0, axis=1))
    return a, (int(dead[0]) if dead.size else None)


def simulate(scenario, engine="control", progress=None):
    """Simulate a scenario.

    Parameters
    ----------
    scenario : Scenario
        For example from :func:`rmfac.load_scenario` or :func:`rmfac.paper_scenario`.
    engine : {"control", "batch"}
        ``control``: the python-control closed loop; ``batch``: the direct
        loop over the kernel. They agree to 1e-12.
    progress : callable(done, total), optional
        Called after each step by the batch engine.

    Returns
    -------
    Result
        A run that blows up (non-finite y or |y| > 1e6) stops at that step:
        ``diverged_at`` is set, every array holds NaN from there on, and a
        ``RuntimeWarning`` says so.
    """
    from . import __version__
    from .scenario import Scenario

    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario: expected an rmfac.Scenario, got {type(scenario).__name__}")
    if engine not in ENGINES:
        raise ValueError(f"engine: got {engine!r}, expected one of {ENGINES}")
    run = _run_control if engine == "control" else _run_batch
    with np.errstate(all="ignore"):
        arrays, diverged = run(scenario, progress)
    mask_divergence(arrays, diverged)
    if diverged is not None:
        warnings.warn(f"the run diverged at step k = {diverged} (non-finite y or |y| > 1e6); "
                      "arrays hold NaN from there on", RuntimeWarning, stacklevel=2)
    meta = {"scenario": scenario.to_dict(), "source": scenario.source, "version": __version__,
            "engine": engine, "diverged_at": diverged}
    return Result(arrays, meta)
