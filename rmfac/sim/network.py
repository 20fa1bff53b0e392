"""Network assembly: the whole closed loop as one ``control.InterconnectedSystem``.

Two blocks per agent, so that python-control's static solver settles in three
passes (the fewest for a loop whose controllers read the current outputs):

- ``agent{i}`` (:func:`~rmfac.sim.blocks.attacked_agent`): the plant with its FDI
  channel; outputs ``y[c]``, ``yt[c]`` = y + delta(k, y) and ``delta[c]``
  (and ``alive`` with the engines' guard), functions of the state only;
- ``ctrl{i}`` (:func:`~rmfac.sim.blocks.agent_controller`): the measured
  neighbourhood error from the ``yt`` of the agent and the agents it hears,
  the DoS hold (its state keeps chi(k-1)) and the controller; inputs
  ``yt{j}[c]``, ``yref[c]`` (pinned agents), ``h[c]``; outputs ``u[j]``, ...,
  ``chi[c]``, ``xa[c]``.

The true neighbourhood errors ``xi{i}[c]`` (a metric; no block uses them) are
linear in the outputs and are formed by the interconnection's output map:
xi_i = sum_j a_ij y_j - (sum_j a_ij + g_i) y_i + g_i yref.

External inputs: ``yref[c]`` (leader-follower only), ``d{i}[c]`` (disturbance
of agent i, for plants that have a ``d[c]`` input), ``h{i}[c]`` (DoS flags of agent i). Outputs, by
default (:data:`DEFAULT_OUTPUTS`): ``y{i}[c]``, ``u{i}[j]`` and ``xi{i}[c]`` (true) per agent, so that
``resp.plot()`` draws a few panels. ``outputs="all"`` adds ``xa{i}[c]`` (measured), ``delta{i}[c]`` (the
injected FDI), ``chi{i}[c]``, ``phi{i}[p*m+q]``, ``reset{i}`` (``alive{i}`` with the guard) and, for the
resilient scheme, ``chi_hat{i}[c]``, ``chi_tilde{i}[c]``, ``theta_hat{i}[c]``, ``d_hat{i}[c]``,
``delta_hat{i}[c]`` (:data:`SIGNALS`, the engine's set); a list of those names picks some.

The fine-grained blocks (:func:`~rmfac.sim.blocks.fdi_channel`,
:func:`~rmfac.sim.blocks.neighborhood_block`, :func:`~rmfac.sim.blocks.dos_observer`,
:func:`~rmfac.sim.blocks.resilient_controller`) wire to the same loop by hand, with
more feedthrough stages (and python-control passes per step).

Examples
--------
>>> import numpy as np, control as ct, rmfac
>>> sc = rmfac.paper_scenario("leaderless", steps=20)
>>> sys = rmfac.build_closed_loop(sc)
>>> [s.name for s in sys.syslist]
['agent0', 'agent1', 'agent2', 'ctrl0', 'ctrl1', 'ctrl2']
>>> sys.ninputs, len(sys.x0)
(12, 60)
>>> t, U = rmfac.sim.network.input_signals(sc)
>>> resp = ct.input_output_response(sys, t, U, X0=sys.x0)
>>> resp.outputs.shape      # y, u and xi: 6 outputs per agent, at k = 0..T
(18, 21)
>>> rmfac.build_closed_loop(sc, outputs="all").noutputs      # 27 per agent
81
"""
from __future__ import annotations

import numpy as np

from rmfac._checks import brief
from rmfac.model.plants import names
from rmfac.sim.blocks import OBSERVER_OUTPUTS, agent_controller, attacked_agent, gain_params

__all__ = ["build_closed_loop"]

OBSERVER_SIGNALS = OBSERVER_OUTPUTS
#: the output signals of the closed loop per agent, in their order (``alive`` with the guard; the observer
#: signals for the resilient scheme)
SIGNALS = ("y", "u", "xi", "xa", "delta", "chi", "phi", "reset", "alive") + OBSERVER_SIGNALS
#: the signals of the default output set
DEFAULT_OUTPUTS = ("y", "u", "xi")


def _output_set(outputs, guard, scheme):
    """The signals of ``outputs`` (``"default"``, ``"all"`` or a list of :data:`SIGNALS`) that the loop has."""
    have = [s for s in SIGNALS if (s != "alive" or guard) and (s not in OBSERVER_SIGNALS or scheme == "resilient")]
    if isinstance(outputs, str) and outputs in ("default", "all"):
        return set(DEFAULT_OUTPUTS if outputs == "default" else have)
    items = [outputs] if isinstance(outputs, str) else outputs
    try:
        items = list(items)
    except TypeError:
        items = None
    if items is None or not items or any(not isinstance(x, str) or x not in have for x in items):
        raise ValueError(f"outputs: got {brief(outputs)}, expected \"default\", \"all\" or a list of signals "
                         f"from {have}")
    return set(items)


def _xi_spec(graph, i, q):
    """The output-map terms of the true xi_i[q]: (system, signal, gain) triples summed by the interconnection
    (the leader's reference is read at the input ``yref`` of the pinned agent's controller)."""
    a, g = graph.adjacency[i], float(graph.pinning[i])
    terms = [(f"agent{j}", f"y[{q}]", float(a[j])) for j in range(graph.n_agents) if j != i and a[j] != 0]
    terms.append((f"agent{i}", f"y[{q}]", -(float(np.sum(a)) + g)))
    if g != 0:
        terms.append((f"ctrl{i}", f"yref[{q}]", g))
    return terms


def build_closed_loop(scenario, guard=False, progress=None, outputs="default"):
    """The scenario's closed loop built with ``control.interconnect``.

    Parameters
    ----------
    scenario : Scenario
        The scenario to wire: two blocks per agent (``agent{i}``, ``ctrl{i}``).
    guard : bool
        Used by ``simulate(engine="control")``: plants read 0 after they
        diverge and controllers clip non-finite outputs, so that a diverging
        run finishes and is masked from its divergence step on.
    progress : callable(done, total), optional
        Called once per simulated step (by agent 0's update).
    outputs : "default", "all" or list of str
        The loop's outputs: ``"default"`` is ``y{i}[c]``, ``u{i}[j]`` and ``xi{i}[c]`` of every agent;
        ``"all"`` every signal (the ``engine="control"`` set); a list names signals (``["y", "chi"]``)
        from ``y``, ``u``, ``xi``, ``xa``, ``delta``, ``chi``, ``phi``, ``reset``, ``alive`` (with the
        guard) and the observer signals (resilient scheme). The simulation is the same whatever the set.

    Returns
    -------
    control.InterconnectedSystem
        dt=True, with the controller gains as ``params`` and the initial
        state vector as the attribute ``x0``. It pickles (every block's functions are module-level
        objects) when the scenario does.

    Raises
    ------
    ValueError
        An ``outputs`` that is none of these.

    Examples
    --------
    >>> import rmfac
    >>> sys = build_closed_loop(rmfac.paper_scenario("leader-follower", steps=20))
    >>> len(sys.syslist), sys.input_labels[:2], sys.params["eta"]
    (12, ['yref[0]', 'yref[1]'], 0.1)
    >>> sys.output_labels[:3]
    ['y0[0]', 'y0[1]', 'u0[0]']
    >>> build_closed_loop(rmfac.paper_scenario("leaderless", steps=5), outputs=["y", "chi"]).output_labels[:4]
    ['y0[0]', 'y0[1]', 'chi0[0]', 'chi0[1]']
    """
    import control as ct

    from rmfac.model.plants import picklable

    sc = scenario
    keep = _output_set(outputs, guard, sc.controller.scheme)
    N, n, m = sc.n_agents, sc.n, sc.m
    c = sc.controller
    scheme = c.scheme
    params = gain_params(c.gains())
    x_plant = sc.plant.initial_state(sc.initial_output)
    agents, ctrls = [], []
    for i in range(N):
        agents.append(attacked_agent(sc.plant.system(i, None), sc.fdi, n, agent=i, x0=x_plant[i], name=f"agent{i}",
                                     guard=guard, progress=progress if i == 0 else None, steps=sc.steps))
        ctrls.append(agent_controller(sc.graph, i, n, m, c, name=f"ctrl{i}", guard=guard, warn=False))

    conns = []
    for i in range(N):
        conns += [[f"agent{i}.u[{j}]", f"ctrl{i}.u[{j}]"] for j in range(m)]
        for lbl in ctrls[i].input_labels:
            if lbl.startswith("yt"):
                j, q = lbl[2:-1].split("[")
                conns.append([f"ctrl{i}.{lbl}", f"agent{j}.yt[{q}]"])

    pinned = [i for i in range(N) if sc.graph.pinning[i] != 0]
    inplist, inputs = [], []
    if pinned:
        inplist += [[f"ctrl{i}.yref[{q}]" for i in pinned] for q in range(n)]
        inputs += names("yref", n)
    for i in range(N):
        for q in range(n):
            if agents[i].find_input(f"d[{q}]") is not None:
                inplist.append(f"agent{i}.d[{q}]")
                inputs.append(f"d{i}[{q}]")
    for i in range(N):
        inplist += [f"ctrl{i}.h[{q}]" for q in range(n)]
        inputs += names(f"h{i}", n)

    outlist, outputs = [], []

    def add(spec, signal, name):
        if signal in keep:
            outlist.append(spec)
            outputs.append(name)

    L = n * (n * c.Ly + m * c.Lu)
    for i in range(N):
        for q in range(n):
            add(f"agent{i}.y[{q}]", "y", f"y{i}[{q}]")
        for j in range(m):
            add(f"ctrl{i}.u[{j}]", "u", f"u{i}[{j}]")
        for q in range(n):
            add(_xi_spec(sc.graph, i, q), "xi", f"xi{i}[{q}]")
        for q in range(n):
            add(f"ctrl{i}.xa[{q}]", "xa", f"xa{i}[{q}]")
        for q in range(n):
            add(f"agent{i}.delta[{q}]", "delta", f"delta{i}[{q}]")
        for q in range(n):
            add(f"ctrl{i}.chi[{q}]", "chi", f"chi{i}[{q}]")
        for j in range(L):
            add(f"ctrl{i}.phi[{j}]", "phi", f"phi{i}[{j}]")
        add(f"ctrl{i}.reset", "reset", f"reset{i}")
        if guard:
            add(f"agent{i}.alive", "alive", f"alive{i}")
        if scheme == "resilient":
            for nm in OBSERVER_SIGNALS:
                for q in range(n):
                    add(f"ctrl{i}.{nm}[{q}]", nm, f"{nm}{i}[{q}]")

    sys = ct.interconnect(agents + ctrls, connections=conns, inplist=inplist, outlist=outlist, inputs=inputs,
                          outputs=outputs, dt=True, name="closed_loop", params=params, check_unused=False)
    picklable(sys)
    sys.x0 = np.concatenate([s.x0 for s in agents + ctrls])
    return sys


def input_signals(scenario):
    """``(timepts, U)`` for ``control.input_output_response`` of the closed
    loop: timepts = 0..T and U of shape (ninputs, T+1) (the last column, at
    k = T, repeats k = T-1; only the outputs at k = T are read there)."""
    sc = scenario
    T = sc.steps
    cols = []
    y0 = sc.reference()
    if y0 is not None:
        cols.append(y0)
    d = sc.disturbance_array()
    h = sc.dos_flags()
    has_d = [[sc.plant.system(i, None).find_input(f"d[{q}]") is not None for q in range(sc.n)]
             for i in range(sc.n_agents)]
    cols += [d[:, np.asarray(has_d)], h.reshape(T, -1)]
    U = np.concatenate(cols, axis=1).T
    return np.arange(T + 1), np.concatenate([U, U[:, -1:]], axis=1)
