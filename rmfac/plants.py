"""Follower plants y_i(k+1) = f_i(y_i(k), u_i(k)) + d_i(k).

A plant object describes all N agents at once for the engines
(``initial_state``, ``output``, ``update`` over arrays of shape (N, .)) and
builds one python-control system per agent (:meth:`Plant.system`) with inputs
``u[0..m-1]``, ``d[0..n-1]`` and outputs ``y[0..n-1]``.

Three kinds:

- :class:`PaperPlant`: the paper's benchmark agent (n = m = 2).
- :class:`FunctionPlant`: a user function ``f(y, u)`` (disturbance added at
  the output), one for all agents or one per agent.
- :class:`SystemPlant`: any discrete-time python-control system (or one per
  agent) with inputs ``u[j]`` (and optionally ``d[j]``) and outputs ``y[j]``.

Examples
--------
>>> import numpy as np, control as ct
>>> from rmfac.plants import paper_agent
>>> sys = paper_agent([2, 1, 2, 2, 1], name="agent0")
>>> sys.input_labels, sys.output_labels
(['u[0]', 'u[1]', 'd[0]', 'd[1]'], ['y[0]', 'y[1]'])
>>> resp = ct.input_output_response(sys, np.arange(3), np.ones((4, 3)), X0=[1.0, 0.5])
>>> np.asarray(resp.outputs[:, 1])      # y1 = 1*1/(1+1) + 1*1 + 1, y2 = 0.5/(1+1+0.25) + 1 + 1
array([2.5       , 2.22222222])
"""
from __future__ import annotations

import control as ct
import numpy as np

from .errors import ScenarioError
from .kernel import jit


def names(base: str, count: int) -> list[str]:
    """python-control signal names ``base[0] .. base[count-1]``."""
    return [f"{base}[{j}]" for j in range(count)]


@jit
def _pow(a, w):
    """a ** w with the exact square for w = 2 (as NumPy's power does)."""
    if w == 2.0:
        return a * a
    return a ** w


@jit
def paper_plant_lane(y, u, w, d, out):
    """One paper agent: out = f(y, u) + d with weights w = (w1..w5) (compiled)."""
    a1 = abs(y[0])
    out[0] = y[0] * u[0] / (1.0 + _pow(a1, w[0])) + w[1] * u[0] + d[0]
    out[1] = y[1] * u[1] / (1.0 + _pow(a1, w[2]) + _pow(abs(y[1]), w[3])) + w[4] * u[1] + d[1]


@jit
def _paper_plant_lanes(y, u, w, d, out):
    for i in range(y.shape[0]):
        paper_plant_lane(y[i], u[i], w[i], d[i], out[i])


def paper_f(y, u, w, d=0.0):
    """The paper's benchmark agent f(y, u) (+ d); broadcasts over leading axes.

    y1+ = y1 u1 / (1 + |y1|^w1) + w2 u1,  y2+ = y2 u2 / (1 + |y1|^w3 + |y2|^w4) + w5 u2.

    >>> float(paper_f([1.0, 0.5], [1.0, 1.0], [2, 1, 2, 2, 1])[1])   # 0.5/(1+1+0.25) + 1
    1.2222222222222223
    """
    y, u, w, d = (np.asarray(x, dtype=np.float64) for x in (y, u, w, d))
    lead = np.broadcast_shapes(y.shape[:-1], u.shape[:-1], w.shape[:-1], d.shape[:-1] if d.ndim else ())

    def lanes(x, k):
        return np.array(np.broadcast_to(x, lead + (k,)), dtype=np.float64, order="C").reshape(-1, k)

    out = np.empty((int(np.prod(lead, dtype=int)), 2))
    _paper_plant_lanes(lanes(y, 2), lanes(u, 2), lanes(w, 5), lanes(d, 2), out)
    return out.reshape(lead + (2,))


def _function_system(f, n, m, name):
    def upd(t, x, u, params):
        return np.asarray(f(x, u[:m]), dtype=float).reshape(n) + u[m:]

    return ct.nlsys(upd, lambda t, x, u, params: x, inputs=names("u", m) + names("d", n),
                    outputs=names("y", n), states=names("y", n), dt=True, name=name)


def paper_agent(weights, name=None):
    """The paper's benchmark agent as a python-control system (dt=True).

    States and outputs ``y[0]``, ``y[1]``; inputs ``u[0]``, ``u[1]``, ``d[0]``,
    ``d[1]``; ``weights`` = (w1..w5).
    """
    w = np.asarray(weights, dtype=float)
    return _function_system(lambda y, u: paper_f(y, u, w), 2, 2, name)


class Plant:
    """Interface of the N-agent plant used by the engines."""

    n: int
    m: int
    n_agents: int

    def initial_state(self, y_init):
        """Plant state at k = 0 from the scenario's initial outputs (N, n)."""
        return np.array(y_init, dtype=float)

    def output(self, k, x):
        """y(k) (N, n) from the state."""
        return x

    def update(self, k, x, u, d):
        """The state at k+1 from the state, u(k) (N, m) and d(k) (N, n)."""
        raise NotImplementedError

    def system(self, i, name):
        """Agent i as a python-control system (inputs u[j], d[j]; outputs y[j])."""
        raise NotImplementedError

    def describe(self):
        return {"model": "callable"}


class PaperPlant(Plant):
    """The paper's benchmark agents with weights (N, 5)."""

    n = m = 2

    def __init__(self, weights):
        w = np.array(weights, dtype=float)
        if w.ndim != 2 or w.shape[1] != 5:
            raise ScenarioError(f"plant.weights: expected one row of 5 weights (w1..w5) per agent, got shape {w.shape}")
        bad = np.argwhere(~np.isfinite(w) | (w <= 0))
        if bad.size:
            raise ScenarioError(f"plant.weights: entries {bad.tolist()} are not finite positive numbers")
        self.weights = w
        self.n_agents = w.shape[0]

    @staticmethod
    def default_weights(n_agents):
        """ALGORITHM.md: w_i = (2, 1 + 0.1 (i-1), 2, 2, 1 + 0.05 (i-1)), i = 1..N."""
        i = np.arange(n_agents)
        return np.stack([np.full(n_agents, 2.0), 1 + 0.1 * i, np.full(n_agents, 2.0),
                         np.full(n_agents, 2.0), 1 + 0.05 * i], axis=1)

    def update(self, k, x, u, d):
        return paper_f(x, u, self.weights, d)

    def system(self, i, name):
        return paper_agent(self.weights[i], name=name)

    def describe(self):
        return {"model": "paper", "weights": self.weights.tolist()}


class FunctionPlant(Plant):
    """A user plant y+ = f(y, u) + d; ``f`` is one callable for every agent or
    a list of N callables. With ``vectorized=True`` one call
    ``f(y (N, n), u (N, m))`` handles all agents.

    >>> import numpy as np
    >>> p = FunctionPlant(lambda y, u: 0.5 * y + u, n=1, m=1, n_agents=2)
    >>> p.update(0, np.array([[2.0], [4.0]]), np.ones((2, 1)), np.zeros((2, 1)))
    array([[2.],
           [3.]])
    """

    def __init__(self, f, n, m, n_agents, vectorized=False):
        fs = list(f) if isinstance(f, (list, tuple)) else [f] * n_agents
        if len(fs) != n_agents or not all(callable(g) for g in fs):
            raise TypeError(f"plant: expected a callable f(y, u) or a list of {n_agents} callables, got {f!r}")
        for nm, v in (("n", n), ("m", m), ("n_agents", n_agents)):
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"plant: {nm} must be a positive integer, got {v!r}")
        self.f, self.fs, self.vectorized = f, fs, vectorized
        self.n, self.m, self.n_agents = int(n), int(m), int(n_agents)

    def update(self, k, x, u, d):
        if self.vectorized:
            return np.asarray(self.f(x, u), dtype=float).reshape(x.shape) + d
        fx = np.stack([np.asarray(g(x[i], u[i]), dtype=float).reshape(self.n) for i, g in enumerate(self.fs)])
        return fx + d

    def system(self, i, name):
        return _function_system(self.fs[i], self.n, self.m, name)


class SystemPlant(Plant):
    """Agents given as discrete-time python-control systems.

    ``systems`` is one system (used for every agent) or a list of N. Each
    needs inputs ``u[0..m-1]`` and outputs ``y[0..n-1]``; inputs ``d[j]``
    are optional (without them the disturbance is not applied). The output
    must not depend on the input (no feedthrough), since u(k) depends on y(k).
    ``x0`` gives each agent's initial state (N, nstates); by default the
    scenario's initial outputs are used, which needs nstates == n.
    """

    def __init__(self, systems, n_agents, x0=None):
        sl = list(systems) if isinstance(systems, (list, tuple)) else [systems] * n_agents
        if len(sl) != n_agents:
            raise ValueError(f"plant: expected {n_agents} systems, got {len(sl)}")
        first = None
        for i, s in enumerate(sl):
            if not isinstance(s, ct.InputOutputSystem) or not s.isdtime(strict=True):
                raise TypeError(f"plant: system {i} must be a discrete-time python-control system, got {s!r}")
            outs = [lbl for lbl in s.output_labels]
            n = sum(1 for lbl in outs if lbl.startswith("y["))
            m = sum(1 for lbl in s.input_labels if lbl.startswith("u["))
            if n == 0 or m == 0 or outs != names("y", n) or any(s.find_input(x) is None for x in names("u", m)):
                raise ValueError(f"plant: system {i} needs outputs y[0..n-1] and inputs u[0..m-1], "
                                 f"got inputs {s.input_labels} and outputs {s.output_labels}")
            if first is None:
                first = (n, m)
            elif (n, m) != first:
                raise ValueError(f"plant: system {i} has (n, m) = {(n, m)}, system 0 has {first}")
        self.systems = sl
        self.n, self.m = first
        self.n_agents = n_agents
        self.x0 = None if x0 is None else [np.asarray(v, dtype=float).reshape(-1) for v in x0]
        self._uidx = [[s.find_input(x) for x in names("u", self.m)] for s in sl]
        self._didx = [[s.find_input(x) for x in names("d", self.n)] for s in sl]

    def initial_state(self, y_init):
        if self.x0 is not None:
            return [v.copy() for v in self.x0]
        for i, s in enumerate(self.systems):
            if s.nstates != self.n:
                raise ValueError(f"plant: system {i} has {s.nstates} states; give x0 (its initial state)")
        return [np.array(r, dtype=float) for r in np.asarray(y_init, dtype=float)]

    def _inputs(self, i, u, d):
        s = self.systems[i]
        vec = np.zeros(s.ninputs)
        vec[self._uidx[i]] = u[i]
        for j, idx in enumerate(self._didx[i]):
            if idx is not None:
                vec[idx] = d[i, j]
        return vec

    def output(self, k, x):
        return np.stack([np.asarray(s._out(k, x[i], np.zeros(s.ninputs)), dtype=float).reshape(self.n)
                         for i, s in enumerate(self.systems)])

    def update(self, k, x, u, d):
        return [np.asarray(s._rhs(k, x[i], self._inputs(i, u, d)), dtype=float).reshape(-1)
                for i, s in enumerate(self.systems)]

    def system(self, i, name):
        return self.systems[i].copy(name=name)
