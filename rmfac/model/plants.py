"""Follower plants y_i(k+1) = f_i(y_i(k), u_i(k)) + d_i(k).

A plant object describes all N agents at once for the engines
(``initial_state``, ``output``, ``update`` over arrays of shape (N, .)) and
builds one python-control system per agent (:meth:`Plant.system`) with inputs
``u[0..m-1]``, ``d[0..n-1]`` and outputs ``y[0..n-1]``.

Kinds:

- :class:`PaperPlant`: the paper's benchmark agent (n = m = 2).
- :class:`FunctionPlant`: a user function ``f(y, u)`` (disturbance added at
  the output), one for all agents or one per agent.
- :class:`SystemPlant`: any discrete-time python-control system (or one per
  agent) with inputs ``u[j]`` (and optionally ``d[j]``) and outputs ``y[j]``.
- :class:`LinearPlant`: discrete state space x+ = A x + B u + E d, y = C x.
- :data:`CATALOGUE`: published MFAC benchmark plants by TOML name
  (:class:`HouJinPlant`, ``"hou-jin-tv"``).

:func:`plant_from_toml` builds any of the TOML-describable ones from a
``[plant]`` table (no code is evaluated from input files).

Examples
--------
>>> import numpy as np, control as ct
>>> from rmfac.model.plants import paper_agent
>>> sys = paper_agent([2, 1, 2, 2, 1], name="agent0")
>>> sys.input_labels, sys.output_labels
(['u[0]', 'u[1]', 'd[0]', 'd[1]'], ['y[0]', 'y[1]'])
>>> resp = ct.input_output_response(sys, np.arange(3), np.ones((4, 3)), X0=[1.0, 0.5])
>>> np.asarray(resp.outputs[:, 1])      # y1 = 1*1/(1+1) + 1*1 + 1, y2 = 0.5/(1+1+0.25) + 1 + 1
array([2.5       , 2.22222222])
"""
from __future__ import annotations

import numpy as np

from rmfac._checks import brief, check_agents, check_number, key_text, numbers, shape_text, user_array
from rmfac.errors import ScenarioError
from rmfac.kernel import jit, lane

__all__ = ["FunctionPlant", "HouJinPlant", "LinearPlant", "PaperPlant", "SystemPlant", "paper_agent"]


def names(base: str, count: int) -> list[str]:
    """python-control signal names ``base[0] .. base[count-1]``."""
    return [f"{base}[{j}]" for j in range(count)]


@lane
def _pow(a, w):
    """a ** w with the exact square for w = 2 (as NumPy's power does)."""
    if w == 2.0:
        return a * a
    return a ** w


@lane
def paper_plant_lane(y, u, i, w, d, out, pw, W):
    """Agent i of the paper's plant for every variant v of a block: out_i = f(y_i, u_i) + d_i with
    weights w_i = (w1..w5) (compiled); ``y``, ``u``, ``out`` (N, 2, W), ``w`` (N, 5), ``d`` (N, 2), ``pw``
    (3, W) scratch (the powers |y1|^w1, |y1|^w3, |y2|^w4: a vectorised square where the exponent is
    2, else a call of pow per variant); W the number of variants of the block."""
    for r, c, e in ((0, 0, 0), (1, 0, 2), (2, 1, 3)):
        we = w[i, e]
        if we == 2.0:
            for v in range(W):
                a = abs(y[i, c, v])
                pw[r, v] = a * a
        else:
            for v in range(W):
                pw[r, v] = _pow(abs(y[i, c, v]), we)
    w1, w4, d0, d1 = w[i, 1], w[i, 4], d[i, 0], d[i, 1]
    for v in range(W):
        out[i, 0, v] = y[i, 0, v] * u[i, 0, v] / (1.0 + pw[0, v]) + w1 * u[i, 0, v] + d0
        out[i, 1, v] = y[i, 1, v] * u[i, 1, v] / (1.0 + pw[1, v] + pw[2, v]) + w4 * u[i, 1, v] + d1


@jit
def _paper_plant_lanes(y, u, w, d, out):
    """paper_plant_lane with every row of ``y`` (L, 2) an agent of its own (a block of one variant)."""
    L = y.shape[0]
    pw = np.empty((3, 1))
    for i in range(L):
        paper_plant_lane(y.reshape((L, 2, 1)), u.reshape((L, 2, 1)), i, w, d, out.reshape((L, 2, 1)), pw, 1)


def paper_f(y, u, w, d=0.0):
    """The paper's benchmark agent f(y, u) (+ d); broadcasts over leading axes.

    y1+ = y1 u1 / (1 + |y1|^w1) + w2 u1,  y2+ = y2 u2 / (1 + |y1|^w3 + |y2|^w4) + w5 u2.

    Parameters
    ----------
    y : array_like, shape (..., 2)
        The outputs y(k) (n = 2).
    u : array_like, shape (..., 2)
        The inputs u(k) (m = 2).
    w : array_like, shape (..., 5)
        The weights w1 .. w5.
    d : float or array_like, shape (..., 2)
        The disturbance added to the result (default 0.0).

    Returns
    -------
    ndarray, shape (..., 2)
        y(k+1), with the leading axes of the inputs broadcast together.

    Examples
    --------
    >>> float(paper_f([1.0, 0.5], [1.0, 1.0], [2, 1, 2, 2, 1])[1])   # 0.5/(1+1+0.25) + 1
    1.2222222222222223
    >>> paper_f([1.0, 0.5], [1.0, 1.0], [2, 1, 2, 2, 1], d=[0.5, 0.0]).tolist()
    [2.0, 1.2222222222222223]
    >>> paper_f(np.zeros((3, 4, 2)), [1.0, 1.0], [2, 1, 2, 2, 1]).shape   # N = 4 agents, 3 variants
    (3, 4, 2)
    """
    y, u, w, d = (np.asarray(x, dtype=np.float64) for x in (y, u, w, d))
    lead = np.broadcast_shapes(y.shape[:-1], u.shape[:-1], w.shape[:-1], d.shape[:-1] if d.ndim else ())

    def lanes(x, k):
        return np.array(np.broadcast_to(x, lead + (k,)), dtype=np.float64, order="C").reshape(-1, k)

    out = np.empty((int(np.prod(lead, dtype=int)), 2))
    _paper_plant_lanes(lanes(y, 2), lanes(u, 2), lanes(w, 5), lanes(d, 2), out)
    return out.reshape(lead + (2,))


class _FunctionUpdate:
    """y+ = f(y, u) + d: the update of :func:`_function_system` (an object, so that pickle can send it)."""

    def __init__(self, f, m, n, who):
        self.f, self.m, self.n, self.who = f, m, n, who

    def __call__(self, t, x, u, params):
        return user_array(self.f(x, u[:self.m]), (self.n,), f"plant: f(y, u) of {self.who} at step k = {t:g}") \
            + u[self.m:]


def _state_output(t, x, u, params):
    return x


def _function_system(f, n, m, name, upd=None, agent=None):
    """y+ = f(y, u) + d as a python-control system (``upd(t, x, u, params)`` replaces the default update;
    ``agent`` is named by the error of an ``f`` returning the wrong shape)."""
    import control as ct

    if upd is None:
        upd = _FunctionUpdate(f, m, n, f"agent {agent}" if agent is not None else (name or "an agent"))
    return ct.nlsys(upd, _state_output, inputs=names("u", m) + names("d", n),
                    outputs=names("y", n), states=names("y", n), dt=True, name=name)


class _PaperUpdate:
    """The update of :func:`paper_agent` (the compiled lane, with the agent's weights)."""

    def __init__(self, weights):
        self.w = np.ascontiguousarray(weights, dtype=np.float64)

    def __call__(self, t, x, u, params):
        u = np.ascontiguousarray(u, dtype=np.float64)
        out = np.empty(2)
        x = np.ascontiguousarray(x, dtype=np.float64)
        _paper_plant_lanes(x[None], u[None, :2], self.w[None], np.ascontiguousarray(u[None, 2:]), out[None])
        return out


def paper_agent(weights, name=None):
    """The paper's benchmark agent as a python-control system (dt=True).

    The update calls the compiled ``rmfac.model.plants.paper_plant_lane`` (the batched engine's).

    Parameters
    ----------
    weights : array_like, shape (5,)
        The agent's weights w1..w5 (a row of :meth:`PaperPlant.default_weights`).
    name : str, optional
        The system's name (python-control's default ``sys[k]`` when None).

    Returns
    -------
    control.NonlinearIOSystem
        States and outputs ``y[0]``, ``y[1]``; inputs ``u[0]``, ``u[1]``, ``d[0]``, ``d[1]``.

    Examples
    --------
    >>> import numpy as np
    >>> sys = paper_agent([2, 1, 2, 2, 1], name="agent0")
    >>> sys.nstates, sys.input_labels
    (2, ['u[0]', 'u[1]', 'd[0]', 'd[1]'])
    >>> sys.dynamics(0, np.array([1.0, 0.5]), np.array([1.0, 1.0, 0.0, 0.0]))   # as paper_f
    array([1.5       , 1.22222222])
    """
    return _function_system(None, 2, 2, name, upd=_PaperUpdate(weights))


class Plant:
    """Interface of the N-agent plant used by the engines.

    A plant has the attributes ``n`` (outputs), ``m`` (inputs) and ``n_agents``
    (N), and the methods below; a subclass implements at least :meth:`update`
    and :meth:`system`.

    Examples
    --------
    >>> p = PaperPlant(PaperPlant.default_weights(3))
    >>> isinstance(p, Plant), (p.n, p.m, p.n_agents)
    (True, (2, 2, 3))
    """

    n: int
    m: int
    n_agents: int

    @property
    def takes_disturbance(self) -> bool:
        """Whether d(k) enters the plant (False: ``update`` ignores ``d``, the
        systems have no ``d[j]`` inputs, and a scenario refuses a disturbance model).

        Examples
        --------
        >>> PaperPlant(PaperPlant.default_weights(2)).takes_disturbance
        True
        >>> LinearPlant([[0.5]], [[1.0]], [[1.0]], n_agents=2).takes_disturbance     # no E
        False
        """
        return True

    def initial_output(self):
        """The initial outputs that the plant's own initial state fixes.

        Returns
        -------
        ndarray, shape (N, n), or None
            y(0) when the plant's own initial state determines it, else None
            (then the scenario's ``initial_output`` gives y(0)).

        Examples
        --------
        >>> print(PaperPlant(PaperPlant.default_weights(2)).initial_output())
        None
        >>> HouJinPlant(x0=[[0.5, 0.0]]).initial_output()
        array([[0.5]])
        """
        return None

    def initial_state(self, y_init):
        """The plant state at k = 0.

        Parameters
        ----------
        y_init : array_like, shape (N, n)
            The scenario's initial outputs y(0) (ignored by plants with their own initial state).

        Returns
        -------
        ndarray or list of ndarray
            The engines' state: here y(0) itself as a new float array (N, n), since
            the state of the base plant is its output.

        Examples
        --------
        >>> PaperPlant(PaperPlant.default_weights(2)).initial_state([[1, 0.5], [3, 2]])
        array([[1. , 0.5],
               [3. , 2. ]])
        """
        return np.array(y_init, dtype=float)

    def output(self, k, x):
        """The outputs y(k) from the state.

        Parameters
        ----------
        k : int
            The step.
        x : ndarray or list of ndarray
            The state at step k, as :meth:`initial_state` and :meth:`update` give it.

        Returns
        -------
        ndarray, shape (N, n)
            y(k) (here the state itself).

        Examples
        --------
        >>> import numpy as np
        >>> PaperPlant(PaperPlant.default_weights(1)).output(0, np.array([[1.0, 2.0]]))
        array([[1., 2.]])
        """
        return x

    def update(self, k, x, u, d):
        """One step of every agent.

        Parameters
        ----------
        k : int
            The step whose input is applied.
        x : ndarray or list of ndarray
            The state at step k.
        u : ndarray, shape (N, m)
            u(k).
        d : ndarray, shape (N, n)
            d(k) (ignored when ``takes_disturbance`` is False).

        Returns
        -------
        ndarray or list of ndarray
            The state at k+1.

        Examples
        --------
        >>> import numpy as np
        >>> p = PaperPlant([[2, 1, 2, 2, 1]])
        >>> p.update(0, np.array([[1.0, 0.5]]), np.ones((1, 2)), np.zeros((1, 2)))  # paper_f
        array([[1.5       , 1.22222222]])
        """
        raise NotImplementedError

    def system(self, i, name):
        """Agent i as a python-control system.

        Parameters
        ----------
        i : int
            The agent, 0..N-1.
        name : str or None
            The system's name (e.g. ``"agent0"``; None: python-control's default).

        Returns
        -------
        control.InputOutputSystem
            Discrete time (dt=True), with inputs ``u[j]`` (and ``d[j]`` when
            ``takes_disturbance``) and outputs ``y[j]``.

        Examples
        --------
        >>> sys = FunctionPlant(lambda y, u: 0.5 * y + u, n=1, m=1, n_agents=2).system(1, "agent1")
        >>> sys.name, sys.input_labels, sys.output_labels, sys.isdtime(strict=True)
        ('agent1', ['u[0]', 'd[0]'], ['y[0]'], True)
        """
        raise NotImplementedError

    def describe(self):
        """The ``[plant]`` table of a scenario file (for the result's meta too).

        Returns
        -------
        dict
            ``{"model": ...}`` and the model's keys; plants given by Python code (no
            TOML form) say ``"callable"``.

        Examples
        --------
        >>> FunctionPlant(lambda y, u: y + u, n=1, m=1, n_agents=1).describe()
        {'model': 'callable'}
        >>> PaperPlant([[2, 1, 2, 2, 1]]).describe()
        {'model': 'paper', 'weights': [[2.0, 1.0, 2.0, 2.0, 1.0]]}
        """
        return {"model": "callable"}


class PaperPlant(Plant):
    """The paper's benchmark agents (n = m = 2), agent i with weights w_i = (w1..w5):

    y1+ = y1 u1 / (1 + |y1|^w1) + w2 u1 + d1,  y2+ = y2 u2 / (1 + |y1|^w3 + |y2|^w4) + w5 u2 + d2.

    Parameters
    ----------
    weights : array_like, shape (N, 5)
        One row of finite positive weights per agent (:meth:`default_weights`: the paper's).

    Raises
    ------
    ScenarioError
        Naming ``plant.weights``.

    Examples
    --------
    >>> import numpy as np
    >>> p = PaperPlant(PaperPlant.default_weights(3))
    >>> p.n_agents, p.n, p.m
    (3, 2, 2)
    >>> p.update(0, np.ones((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)))    # u = 0, d = 0: y+ = 0
    array([[0., 0.],
           [0., 0.],
           [0., 0.]])
    """

    n = m = 2

    def __init__(self, weights):
        numeric = isinstance(weights, np.ndarray) and weights.dtype.kind in "iuf"
        w = np.array(weights, dtype=float) if numeric else numbers(weights, "plant.weights")
        if w.ndim != 2 or w.shape[1] != 5:
            raise ScenarioError(f"plant.weights: expected one row of 5 weights (w1..w5) per agent, got shape {w.shape}")
        bad = np.argwhere(~np.isfinite(w) | (w <= 0))
        if bad.size:
            raise ScenarioError(f"plant.weights: entries {brief(bad.tolist())} are not finite positive numbers")
        self.weights = w
        self.n_agents = w.shape[0]

    @staticmethod
    def default_weights(n_agents):
        """The paper's weights (docs/algorithm.rst): w_i = (2, 1 + 0.1 (i-1), 2, 2, 1 + 0.05 (i-1)), i = 1..N.

        Parameters
        ----------
        n_agents : int
            N.

        Returns
        -------
        ndarray, shape (N, 5)

        Examples
        --------
        >>> PaperPlant.default_weights(3)
        array([[2.  , 1.  , 2.  , 2.  , 1.  ],
               [2.  , 1.1 , 2.  , 2.  , 1.05],
               [2.  , 1.2 , 2.  , 2.  , 1.1 ]])
        """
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
    """A user plant y+ = f(y, u) + d (the disturbance added at the output).

    Parameters
    ----------
    f : callable or list of callable
        ``f(y (n,), u (m,)) -> (n,)``, one for every agent or a list of N; with
        ``vectorized=True`` one call ``f(y (N, n), u (N, m)) -> (N, n)`` handles all agents.
    n, m : int
        The numbers of outputs and inputs of an agent (>= 1).
    n_agents : int
        N >= 1.
    vectorized : bool
        Whether ``f`` takes all agents at once (default False).

    Raises
    ------
    TypeError
        ``f`` is not a callable or a list of N callables.
    ValueError
        A size that is not a positive integer.

    Examples
    --------
    >>> import numpy as np
    >>> p = FunctionPlant(lambda y, u: 0.5 * y + u, n=1, m=1, n_agents=2)
    >>> p.update(0, np.array([[2.0], [4.0]]), np.ones((2, 1)), np.zeros((2, 1)))
    array([[2.],
           [3.]])
    """

    def __init__(self, f, n, m, n_agents, vectorized=False):
        fs = list(f) if isinstance(f, (list, tuple)) else [f] * n_agents
        if len(fs) != n_agents or not all(callable(g) for g in fs):
            raise TypeError(f"plant: expected a callable f(y, u) or a list of {n_agents} callables, got {brief(f)}")
        for nm, v in (("n", n), ("m", m), ("n_agents", n_agents)):
            check_number(v, f"plant.{nm}", 1, integer=True, error=ValueError)
        self.f, self.fs, self.vectorized = f, fs, vectorized
        self.n, self.m, self.n_agents = int(n), int(m), int(n_agents)

    def __getstate__(self):
        """The state for pickle, after checking that the functions can be sent (a clear error naming the
        function otherwise)."""
        import pickle

        for j, g in enumerate([self.f] if self.vectorized or not isinstance(self.f, (list, tuple)) else self.fs):
            try:
                pickle.dumps(g)
            except Exception as e:       # pickle raises PicklingError, AttributeError or TypeError
                why = _why(g)
                which = "f" if not isinstance(self.f, (list, tuple)) else f"f[{j}]"
                raise pickle.PicklingError(
                    f"FunctionPlant: its {which} {getattr(g, '__qualname__', brief(g))} is {why}"
                    f"{'' if why != 'not picklable' else f' ({e})'}; define it at module level to send this "
                    "scenario to other processes") from None
        return self.__dict__

    def update(self, k, x, u, d):
        if self.vectorized:
            return user_array(self.f(x, u), x.shape, f"plant: f(y, u) (vectorized, all agents) at step k = {k}") + d
        fx = np.stack([user_array(g(x[i], u[i]), (self.n,), f"plant: f(y, u) of agent {i} at step k = {k}")
                       for i, g in enumerate(self.fs)])
        return fx + d

    def system(self, i, name):
        return _function_system(self.fs[i], self.n, self.m, name, agent=i)


class SystemPlant(Plant):
    """Agents given as discrete-time python-control systems.

    ``systems`` is one system (used for every agent) or a list of N. Each
    needs inputs ``u[0..m-1]`` and outputs ``y[0..n-1]``; inputs ``d[j]``
    are optional (without them the disturbance is not applied). The output
    must not depend on the input (no feedthrough), since u(k) depends on y(k).
    ``x0`` gives each agent's initial state (N, nstates); by default the
    scenario's initial outputs are used, which needs nstates == n. With
    ``x0``, y(0) is the systems' output at x0 (:meth:`initial_output`).
    ``takes_disturbance`` is True iff every agent's system has all the
    inputs ``d[0..n-1]``.

    Parameters
    ----------
    systems : control.InputOutputSystem or list of them
        Discrete-time systems (dt=True or a sampling time), one for every agent or a list of N,
        all with the same n and m.
    n_agents : int
        N.
    x0 : array_like, optional
        One initial state per agent (rows of each system's nstates entries).

    Raises
    ------
    TypeError
        A system that is not a discrete-time python-control system.
    ValueError
        Missing or misnamed inputs/outputs, systems of different sizes, a wrong number of systems.
    ScenarioError
        An invalid ``x0`` (naming ``plant.x0[i]``).

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> lag = ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=True, inputs=["u[0]"], outputs=["y[0]"])
    >>> p = SystemPlant(lag, n_agents=2)
    >>> p.n, p.m, p.takes_disturbance, p.initial_output() is None
    (1, 1, False, True)
    >>> x = p.initial_state([[1.0], [2.0]])
    >>> p.output(1, p.update(0, x, np.array([[1.0], [0.0]]), np.zeros((2, 1))))     # 0.5 x + u
    array([[1.5],
           [1. ]])
    """

    def __init__(self, systems, n_agents, x0=None):
        import control as ct

        sl = list(systems) if isinstance(systems, (list, tuple)) else [systems] * n_agents
        if len(sl) != n_agents:
            raise ValueError(f"plant: expected {n_agents} systems, got {len(sl)}")
        first = None
        for i, s in enumerate(sl):
            if not isinstance(s, ct.InputOutputSystem) or not s.isdtime(strict=True):
                raise TypeError(f"plant: system {i} must be a discrete-time python-control system, got {brief(s)}")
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
        self.x0 = None if x0 is None else self._check_x0(x0, sl)
        self._uidx = [[s.find_input(x) for x in names("u", self.m)] for s in sl]
        self._didx = [[s.find_input(x) for x in names("d", self.n)] for s in sl]

    def __getstate__(self):
        """The state for pickle: the systems as :func:`portable_dumps` bytes (python-control's own
        lambdas left out and rebuilt on loading; a clear error naming a user function pickle cannot send)."""
        state = dict(self.__dict__)
        state["systems"] = portable_dumps(self.systems, "SystemPlant", list({id(s): s for s in self.systems}.values()))
        return state

    def __setstate__(self, state):
        import pickle

        self.__dict__.update(state, systems=pickle.loads(state["systems"]))

    @staticmethod
    def _check_x0(x0, systems):
        rows = list(x0) if isinstance(x0, (list, tuple, np.ndarray)) else None
        if rows is None or len(rows) != len(systems):
            raise ScenarioError(f"plant.x0: expected one initial state per agent ({len(systems)}), got {brief(x0)}")
        out = []
        for i, (v, s) in enumerate(zip(rows, systems)):
            a = numbers(v, f"plant.x0[{i}]").reshape(-1)
            if a.size != s.nstates:
                raise ScenarioError(f"plant.x0[{i}]: expected {s.nstates} entries (the states of system {i}), "
                                    f"got {a.size}")
            out.append(a)
        return out

    @property
    def takes_disturbance(self) -> bool:
        return all(idx is not None for row in self._didx for idx in row)

    def initial_output(self):
        """The systems' outputs at ``x0``.

        Returns
        -------
        ndarray, shape (N, n), or None
            y(0) at ``x0``; None without ``x0``.

        Examples
        --------
        >>> import control as ct
        >>> sys = ct.ss([[1, 0], [0, 1]], [[1], [0]], [[2, 1]], [[0]], dt=True, inputs=["u[0]"], outputs=["y[0]"])
        >>> SystemPlant(sys, n_agents=1, x0=[[1.0, 3.0]]).initial_output()     # 2 x1 + x2
        array([[5.]])
        """
        return None if self.x0 is None else self.output(0, self.x0)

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
        return np.stack([np.asarray(s.output(k, x[i], np.zeros(s.ninputs)), dtype=float).reshape(self.n)
                         for i, s in enumerate(self.systems)])

    def update(self, k, x, u, d):
        return [np.asarray(s.dynamics(k, x[i], self._inputs(i, u, d)), dtype=float).reshape(-1)
                for i, s in enumerate(self.systems)]

    def system(self, i, name):
        return picklable(self.systems[i].copy(name=name))

    def describe(self):
        """What ran: python-control systems have no TOML form, so the meta names them and records x0.

        Returns
        -------
        dict
            ``{"model": "callable", "systems": [names], "x0": ...}`` (``x0`` when given).

        Examples
        --------
        >>> import control as ct
        >>> sys = ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=True, inputs=["u[0]"], outputs=["y[0]"], name="lag")
        >>> SystemPlant(sys, n_agents=2, x0=[[0.0], [1.0]]).describe()
        {'model': 'callable', 'systems': ['lag', 'lag'], 'x0': [[0.0], [1.0]]}
        """
        d = {"model": "callable", "systems": [s.name for s in self.systems]}
        if self.x0 is not None:
            d["x0"] = [np.asarray(v, dtype=float).tolist() for v in self.x0]
        return d


# ----------------------------------------------------------------------------- validation helpers

def _count(value, key):
    """A number of agents: a positive integer (this message), at most :data:`rmfac._checks.MAX_AGENTS`."""
    return check_agents(value, key)


def _agents(sources, n_agents, key):
    """The number of agents agreed by ``sources`` [(name, count)] and ``n_agents`` (None if nothing gives it)."""
    if n_agents is not None:
        sources = [("n_agents", _count(n_agents, f"{key}.n_agents"))] + sources
    if not sources:
        return None
    name0, N = sources[0]
    for name, c in sources[1:]:
        if c != N:
            raise ScenarioError(f"{name}: describes {c} agents (first axis), {name0} gives {N}")
    return N


def _apply(M, x):
    """M x for every agent: M shared (r, c) or per agent (N, r, c); x (N, c) -> (N, r)."""
    return x @ M.T if M.ndim == 2 else np.einsum("nij,nj->ni", M, x)


def _agent(M, i):
    return M if M.ndim == 2 else M[i]


# ----------------------------------------------------------------------------- linear plants

class LinearPlant(Plant):
    """Discrete state-space agents x(k+1) = A x(k) + B u(k) + E d(k), y(k) = C x(k).

    Parameters
    ----------
    A : array_like, shape (nx, nx) or (N, nx, nx)
    B : array_like, shape (nx, m) or (N, nx, m)
    C : array_like, shape (n, nx) or (N, n, nx)
        Shared by all agents (2-D) or one per agent (3-D, leading axis N).
        There is no feedthrough (D = 0): u(k) depends on y(k).
    x0 : array_like, shape (N, nx), optional
        Initial states (default zeros); y(0) = C x0 (:meth:`initial_output`).
    E : array_like, shape (nx, n) or (N, nx, n), optional
        How d(k) enters the state. Default None: the disturbance is not
        applied (``takes_disturbance`` is False, the systems have no
        ``d[j]`` inputs). With C E = I, d(k) adds to y(k+1) one to one, the
        project's "added at the output" convention.
    n_agents : int, optional
        N; needed only if neither a 3-D matrix nor ``x0`` gives it. All
        sources must agree.
    key : str
        Prefix of the keys named in error messages.

    Raises
    ------
    ScenarioError
        Naming ``plant.A``, ``plant.B``, ``plant.C``, ``plant.E``,
        ``plant.x0``: non-numbers, non-finite entries, wrong shapes,
        inconsistent numbers of agents.

    Examples
    --------
    A double integrator with position output, two agents sharing the matrices:

    >>> import numpy as np
    >>> p = LinearPlant([[1, 1], [0, 1]], [[0], [1]], [[1, 0]], x0=[[0, 1], [2, 0]])
    >>> p.n_agents, p.nx, p.n, p.m, p.takes_disturbance
    (2, 2, 1, 1, False)
    >>> p.initial_output()
    array([[0.],
           [2.]])
    >>> x = p.update(0, p.initial_state(None), np.array([[1.0], [-1.0]]), np.zeros((2, 1)))
    >>> x                       # [x1 + x2, x2 + u]
    array([[ 1.,  2.],
           [ 2., -1.]])
    >>> p.output(1, x)
    array([[1.],
           [2.]])
    """

    def __init__(self, A, B, C, x0=None, E=None, n_agents=None, *, key="plant"):
        A = numbers(A, f"{key}.A")
        if A.ndim not in (2, 3) or A.shape[-1] != A.shape[-2] or A.shape[-1] == 0:
            raise ScenarioError(f"{key}.A: expected shape (nx, nx) or (N, nx, nx), got {A.shape}")
        nx = A.shape[-1]
        B = numbers(B, f"{key}.B")
        if B.ndim not in (2, 3) or B.shape[-2] != nx or B.shape[-1] == 0:
            raise ScenarioError(f"{key}.B: expected shape {shape_text((nx, 'm'))} or {shape_text(('N', nx, 'm'))} "
                                f"(nx = {nx} from {key}.A), got {B.shape}")
        C = numbers(C, f"{key}.C")
        if C.ndim not in (2, 3) or C.shape[-1] != nx or C.shape[-2] == 0:
            raise ScenarioError(f"{key}.C: expected shape {shape_text(('n', nx))} or {shape_text(('N', 'n', nx))} "
                                f"(nx = {nx} from {key}.A), got {C.shape}")
        n, m = C.shape[-2], B.shape[-1]
        if E is not None:
            E = numbers(E, f"{key}.E")
            if E.ndim not in (2, 3) or E.shape[-2:] != (nx, n):
                raise ScenarioError(f"{key}.E: expected shape {shape_text((nx, n))} or {shape_text(('N', nx, n))} "
                                    f"(nx = {nx} from {key}.A, n = {n} from {key}.C), got {E.shape}")
        mats = [(f"{key}.{nm}", M) for nm, M in (("A", A), ("B", B), ("C", C), ("E", E)) if M is not None]
        sources = [(nm, M.shape[0]) for nm, M in mats if M.ndim == 3]
        if x0 is not None:
            x0 = numbers(x0, f"{key}.x0")
            if x0.ndim != 2 or x0.shape[1] != nx:
                raise ScenarioError(f"{key}.x0: expected shape {shape_text(('N', nx))} (one row of nx = {nx} "
                                    f"states per agent), got {x0.shape}")
            sources.append((f"{key}.x0", x0.shape[0]))
        N = _agents(sources, n_agents, key)
        if N is None:
            raise ScenarioError(f"{key}: give n_agents (or {key}.x0): the matrices are shared (2-D) "
                                "and do not tell the number of agents")
        self.A, self.B, self.C, self.E = A, B, C, E
        self.nx, self.n, self.m, self.n_agents = nx, n, m, N
        self.x0 = np.zeros((N, nx)) if x0 is None else x0

    @property
    def takes_disturbance(self) -> bool:
        return self.E is not None

    def initial_output(self):
        """y(0) = C x0.

        Returns
        -------
        ndarray, shape (N, n)

        Examples
        --------
        >>> LinearPlant([[1, 0], [0, 1]], [[1], [1]], [[1, 1]], x0=[[1, 2], [3, 4]]).initial_output()
        array([[3.],
               [7.]])
        """
        return _apply(self.C, self.x0)

    def initial_state(self, y_init):
        """The initial states x0.

        Parameters
        ----------
        y_init : array_like or None
            Ignored: y(0) = C x0.

        Returns
        -------
        ndarray, shape (N, nx)
            A copy of x0 (zeros by default).

        Examples
        --------
        >>> LinearPlant([[1, 1], [0, 1]], [[0], [1]], [[1, 0]], n_agents=2).initial_state(None)
        array([[0., 0.],
               [0., 0.]])
        """
        return self.x0.copy()

    def output(self, k, x):
        return _apply(self.C, np.asarray(x, dtype=float))

    def update(self, k, x, u, d):
        x = np.asarray(x, dtype=float)
        xn = _apply(self.A, x) + _apply(self.B, np.asarray(u, dtype=float))
        if self.E is not None:
            xn += _apply(self.E, np.asarray(d, dtype=float))
        return xn

    def system(self, i, name):
        """Agent i as a python-control state-space system.

        Parameters
        ----------
        i : int
            The agent, 0..N-1 (its own matrices when they are given per agent).
        name : str or None
            The system's name.

        Returns
        -------
        control.StateSpace
            dt=True, D = 0; inputs ``u[j]`` (and ``d[j]`` with E, B extended by E),
            outputs ``y[j]``, states ``x[j]``.

        Examples
        --------
        >>> p = LinearPlant([[1, 1], [0, 1]], [[0], [1]], [[1, 0]], E=[[1], [0]], n_agents=2)
        >>> sys = p.system(0, "agent0")
        >>> sys.input_labels, sys.state_labels, sys.B.tolist()
        (['u[0]', 'd[0]'], ['x[0]', 'x[1]'], [[0.0, 1.0], [1.0, 0.0]])
        """
        import control as ct

        A, B, C = _agent(self.A, i), _agent(self.B, i), _agent(self.C, i)
        inputs = names("u", self.m)
        if self.E is not None:
            B = np.hstack([B, _agent(self.E, i)])
            inputs += names("d", self.n)
        return picklable(ct.ss(A, B, C, np.zeros((self.n, B.shape[1])), dt=True, inputs=inputs,
                               outputs=names("y", self.n), states=names("x", self.nx), name=name))

    def describe(self):
        d = {"model": "linear", "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist()}
        if self.E is not None:
            d["E"] = self.E.tolist()
        d["x0"] = self.x0.tolist()
        return d


# ----------------------------------------------------------------------------- catalogue of benchmark plants

def hou_jin_step(k, x1, x2, u, d=0.0):
    """One step of :class:`HouJinPlant` (broadcasts): returns (x1(k+1), x2(k+1)).

    ``k`` is the step whose input u(k) is applied.

    >>> [float(v) for v in hou_jin_step(0, 0.0, 0.0, 128.0)]     # x2(1) = u(0)/128
    [0.0, 1.0]
    """
    x1n = x2 + d
    x2n = -(1.0 / 64.0) * (1.7 * np.sin((k + 1) * np.pi / 10) * x2 + (np.exp(-(k + 1)) + 3.0) * x2 ** 3) + u / 128.0
    return x1n, x2n


class HouJinPlant(Plant):
    """The time-varying second-order SISO benchmark of Hou and Jin (TOML ``model = "hou-jin-tv"``).

    Source: Z. Hou and S. Jin, *Model Free Adaptive Control: Theory and
    Applications*, CRC Press, 2013 (the time-varying nonlinear example
    system, also used by the MATLAB Data-Driven Control Toolbox examples).
    The formula rmfac implements is, per agent (n = m = 1, states x1, x2)::

        x1(k+1) = x2(k) + d(k)
        x2(k+1) = -(1/64) (1.7 sin((k+1) pi/10) x2(k) + (exp(-(k+1)) + 3) x2(k)^3) + u(k)/128
        y(k)    = x1(k)

    The disturbance enters x1, so y(k+1) = x2(k) + d(k): it is added at the
    output as everywhere in rmfac.

    Parameters
    ----------
    x0 : array_like, shape (N, 2), optional
        Initial states (x1, x2); then y(0) = x1(0) (:meth:`initial_output`).
        Default: x1(0) = the scenario's initial output, x2(0) = 0.
    n_agents : int, optional
        N, if ``x0`` is not given (both must agree if both are).
    key : str
        Prefix of the keys named in error messages.

    Examples
    --------
    >>> import numpy as np
    >>> p = HouJinPlant(n_agents=2)
    >>> x = p.initial_state(np.array([[0.5], [1.0]]))
    >>> x
    array([[0.5, 0. ],
           [1. , 0. ]])
    >>> x = p.update(0, x, np.array([[128.0], [64.0]]), np.array([[0.25], [0.0]]))
    >>> x                       # x1 = x2 + d, x2 = u/128 (x2 was 0)
    array([[0.25, 1.  ],
           [0.  , 0.5 ]])
    >>> p.output(1, x)
    array([[0.25],
           [0.  ]])
    """

    n = m = 1
    nx = 2
    model = "hou-jin-tv"
    TOML_KEYS = ("x0",)

    def __init__(self, x0=None, n_agents=None, *, key="plant"):
        sources = []
        if x0 is not None:
            x0 = numbers(x0, f"{key}.x0")
            if x0.ndim != 2 or x0.shape[1] != 2:
                raise ScenarioError(f"{key}.x0: expected shape (N, 2) (one row x1, x2 per agent), got {x0.shape}")
            sources.append((f"{key}.x0", x0.shape[0]))
        N = _agents(sources, n_agents, key)
        if N is None:
            raise ScenarioError(f"{key}: give n_agents or {key}.x0 (the number of agents)")
        self.x0, self.n_agents = x0, N

    def initial_output(self):
        """x1(0), the initial outputs that ``x0`` fixes.

        Returns
        -------
        ndarray, shape (N, 1), or None
            x1(0) from ``x0``; None without it.

        Examples
        --------
        >>> HouJinPlant(x0=[[0.5, 1.0], [2.0, 0.0]]).initial_output()
        array([[0.5],
               [2. ]])
        >>> print(HouJinPlant(n_agents=2).initial_output())
        None
        """
        return None if self.x0 is None else self.x0[:, :1].copy()

    def initial_state(self, y_init):
        """The initial states (x1, x2).

        Parameters
        ----------
        y_init : array_like, shape (N, 1)
            The scenario's initial outputs, used as x1(0) when there is no ``x0``.

        Returns
        -------
        ndarray, shape (N, 2)
            ``x0`` (a copy), or else x1 = ``y_init`` and x2 = 0.

        Examples
        --------
        >>> HouJinPlant(n_agents=1).initial_state([[0.5]])
        array([[0.5, 0. ]])
        >>> HouJinPlant(x0=[[1.0, 2.0]]).initial_state([[0.5]])
        array([[1., 2.]])
        """
        if self.x0 is not None:
            return self.x0.copy()
        y = np.asarray(y_init, dtype=float).reshape(self.n_agents, 1)
        return np.hstack([y, np.zeros_like(y)])

    def output(self, k, x):
        return np.asarray(x, dtype=float)[:, :1].copy()

    def update(self, k, x, u, d):
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float).reshape(-1)
        d = np.asarray(d, dtype=float).reshape(-1)
        return np.stack(hou_jin_step(k, x[:, 0], x[:, 1], u, d), axis=1)

    def system(self, i, name):
        """Agent i as a python-control nonlinear system.

        Parameters
        ----------
        i : int
            The agent (every agent has the same dynamics).
        name : str or None
            The system's name.

        Returns
        -------
        control.NonlinearIOSystem
            dt=True; inputs ``u[0]``, ``d[0]``, output ``y[0]``, states ``x[0]`` = x1, ``x[1]`` = x2.

        Examples
        --------
        >>> import numpy as np
        >>> sys = HouJinPlant(n_agents=1).system(0, "agent0")
        >>> sys.input_labels, sys.state_labels
        (['u[0]', 'd[0]'], ['x[0]', 'x[1]'])
        >>> sys.dynamics(0, np.array([0.0, 0.0]), np.array([128.0, 0.0]))     # x2(1) = u(0)/128
        array([0., 1.])
        """
        import control as ct

        return ct.nlsys(_hou_jin_update, _first_state, inputs=names("u", 1) + names("d", 1), outputs=names("y", 1),
                        states=names("x", 2), dt=True, name=name)

    def describe(self):
        d = {"model": self.model}
        if self.x0 is not None:
            d["x0"] = self.x0.tolist()
        return d


def _hou_jin_update(t, x, u, params):
    return np.array(hou_jin_step(t, x[0], x[1], u[0], u[1]), dtype=float)


def _first_state(t, x, u, params):
    return x[:1]


#: Benchmark plants by TOML ``model`` name. A class here takes the keyword
#: arguments named in its ``TOML_KEYS`` plus ``n_agents`` and ``key``.
CATALOGUE = {
    "hou-jin-tv": HouJinPlant,
}


# ----------------------------------------------------------------------------- TOML

_PLANT_KEYS = {"paper": ("model", "weights", "initial_output"),
               "linear": ("model", "A", "B", "C", "E", "x0")}


def _plant_keys(model):
    if model in _PLANT_KEYS:
        return _PLANT_KEYS[model]
    return ("model",) + tuple(CATALOGUE[model].TOML_KEYS) + ("initial_output",)


def plant_from_toml(table, n_agents, key="plant"):
    """Build the plant of a ``[plant]`` table (a TOML-shaped dict).

    Models and their keys:

    - ``"paper"`` (the default): ``weights`` (N, 5) (default
      :meth:`PaperPlant.default_weights`), ``initial_output`` (N, 2), required; either may be
      one row (5, resp. 2 numbers) that every agent takes.
    - ``"linear"``: ``A``, ``B``, ``C`` (required), ``E``, ``x0``
      (see :class:`LinearPlant`); ``initial_output`` is refused since
      y(0) = C x0.
    - every :data:`CATALOGUE` name (``"hou-jin-tv"``): ``x0`` or else
      ``initial_output`` (N, n), exactly one of them.

    Nothing in the table is ever evaluated as code.

    Parameters
    ----------
    table : dict
    n_agents : int
        N (from the graph); every array must agree with it.
    key : str
        The table's key, used in error messages (``plant.A`` ...).

    Returns
    -------
    plant : Plant
    initial_output : ndarray, shape (N, n), or None
        The table's ``initial_output`` validated (finite floats of shape
        (N, n)); None exactly when ``plant.initial_output()`` is not None
        (the plant's own initial state gives y(0)).

    Raises
    ------
    ScenarioError
        Unknown model (listing the choices), unknown key for the model
        (naming the allowed ones), missing or invalid values (naming the key).

    Examples
    --------
    >>> p, y0 = plant_from_toml({"model": "linear", "A": [[0.5]], "B": [[1]], "C": [[2]], "x0": [[1], [3]]}, 2)
    >>> type(p).__name__, y0, p.initial_output().ravel().tolist()
    ('LinearPlant', None, [2.0, 6.0])
    >>> p, y0 = plant_from_toml({"model": "hou-jin-tv", "initial_output": [[0.1], [0.2]]}, 2)
    >>> type(p).__name__, y0.tolist()
    ('HouJinPlant', [[0.1], [0.2]])
    >>> plant_from_toml(dict(p.describe(), initial_output=y0.tolist()), 2)[0].describe()
    {'model': 'hou-jin-tv'}
    """
    if not isinstance(table, dict):
        raise ScenarioError(f"{key}: expected a table, got {brief(table)}")
    N = _count(n_agents, "n_agents")
    model = table.get("model", "paper")
    choices = list(_PLANT_KEYS) + list(CATALOGUE)
    if isinstance(model, str) and model == "callable":
        raise ScenarioError(f"{key}.model = 'callable': a plant given by Python code (FunctionPlant, SystemPlant) has "
                            "no file form (pass it in Python, e.g. Scenario(plant=...))")
    if not isinstance(model, str) or model not in choices:
        raise ScenarioError(f"{key}.model = {brief(model)}: expected one of {choices}")
    if model == "linear" and "initial_output" in table:
        raise ScenarioError(f'{key}.initial_output: not allowed for model "linear": y(0) = C x0 (give {key}.x0)')
    allowed = _plant_keys(model)
    unknown = sorted(set(table) - set(allowed), key=str)
    if unknown:
        raise ScenarioError(f"{key}.{key_text(unknown[0])}: unknown key in [{key}] for model {model!r} "
                            f"(expected one of {sorted(allowed)})")

    def require(k):
        if k not in table:
            raise ScenarioError(f"{key}.{k}: required key is missing")
        return table[k]

    if model == "linear":
        plant = LinearPlant(require("A"), require("B"), require("C"), x0=table.get("x0"), E=table.get("E"),
                            n_agents=N, key=key)
        return plant, None
    if model == "paper":
        w = numbers(table.get("weights", PaperPlant.default_weights(N)), f"{key}.weights")
        if w.shape == (5,):         # one row for every agent (large generated graphs)
            w = np.tile(w, (N, 1))
        if w.shape != (N, 5):
            raise ScenarioError(f"{key}.weights: expected shape {shape_text((N, 5))}, got {w.shape} (or one row of 5 "
                                "weights that every agent takes)")
        bad = np.argwhere(w <= 0)
        if bad.size:
            raise ScenarioError(f"{key}.weights: entries {brief(bad.tolist())} are not finite positive numbers")
        plant = PaperPlant(w)
    else:
        cls = CATALOGUE[model]
        plant = cls(n_agents=N, key=key, **{k: table[k] for k in cls.TOML_KEYS if k in table})
    if plant.initial_output() is not None:
        if "initial_output" in table:
            raise ScenarioError(f"{key}.initial_output: not allowed for model {model!r} with {key}.x0: "
                                "y(0) is given by x0")
        return plant, None
    y = numbers(require("initial_output"), f"{key}.initial_output")
    if y.shape == (plant.n,):       # one y(0) for every agent (large generated graphs)
        y = np.tile(y, (N, 1))
    if y.shape != (N, plant.n):
        raise ScenarioError(f"{key}.initial_output: expected shape {shape_text((N, plant.n))}, got {y.shape} (or one "
                            f"row of {plant.n} that every agent takes)")
    return plant, y


# ----------------------------------------------------------------------------- sending systems to other processes

def no_state(t, x, u, params):
    """The update function of a system without states (python-control's own default is a lambda, which
    pickle cannot send to another process).

    Examples
    --------
    >>> no_state(0, [], [1.0], {}).shape
    (0,)
    """
    return np.zeros(0)


class StateSpaceMap:
    """``A x + B u`` (``which="update"``) or ``C x + D u`` (``"output"``) of a python-control
    ``StateSpace`` ``sys``: the expressions of python-control's own update and output lambdas, as an
    object pickle can send (it reads the matrices of ``sys`` at every call, as they do).

    Parameters
    ----------
    sys : control.StateSpace
    which : {"update", "output"}

    Examples
    --------
    >>> import pickle, control as ct
    >>> lag = picklable(ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=True))
    >>> copy = pickle.loads(pickle.dumps(lag))
    >>> copy.dynamics(0, [2.0], [1.0]), copy.output(0, [2.0], [1.0])
    (array([2.]), array([2.]))
    """

    def __init__(self, sys, which):
        self.sys, self.which = sys, which

    def __call__(self, t, x, u, params):
        s = self.sys
        if self.which == "update":
            return s.A @ np.atleast_1d(x) + s.B @ np.atleast_1d(u)
        return s.C @ np.atleast_1d(x) + s.D @ np.atleast_1d(u)


def _own_function(fn):
    """Whether ``fn`` is one of python-control's own local functions (a StateSpace's lambdas, a static
    system's update, an interconnection's closures)."""
    return getattr(fn, "__module__", "").startswith("control.") and "<locals>" in getattr(fn, "__qualname__", "")


def picklable(sys):
    """Make a python-control system that rmfac built picklable, in place: python-control's own local
    update and output functions (a ``StateSpace``'s lambdas, a static system's empty update, an
    interconnection's closures) are replaced by module-level equivalents (the same arithmetic).

    Parameters
    ----------
    sys : control.InputOutputSystem

    Returns
    -------
    control.InputOutputSystem
        ``sys`` itself.

    Examples
    --------
    >>> import pickle, control as ct
    >>> sys = picklable(ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=True, name="lag"))
    >>> pickle.loads(pickle.dumps(sys)).name
    'lag'
    """
    return _replace_own(sys, _own_function)


#: what :func:`portable_dumps` stores for python-control's own local functions
OWN = "python-control's own function"


def _replace_own(sys, is_own):
    import control as ct

    if isinstance(sys, ct.InterconnectedSystem):
        # python-control's closures call _update_params and _rhs / _out: dynamics() and output() do the same
        sys.updfcn, sys.outfcn = sys.dynamics, sys.output
    elif isinstance(sys, ct.StateSpace):
        if is_own(sys.updfcn):
            sys.updfcn = StateSpaceMap(sys, "update")
        if is_own(sys.outfcn):
            sys.outfcn = StateSpaceMap(sys, "output")
    elif isinstance(sys, ct.NonlinearIOSystem):   # python-control's own: zeros(0) for no states / no outputs
        if is_own(sys.updfcn):
            sys.updfcn = no_state
        if is_own(sys.outfcn):
            sys.outfcn = no_state
    return sys


def _restore(cls, state):
    """The python-control system of class ``cls`` with the attributes ``state`` (see :func:`portable_dumps`)."""
    obj = cls.__new__(cls)
    obj.__dict__.update(state)
    return _replace_own(obj, lambda fn: isinstance(fn, str) and fn == OWN)


def _why(fn):
    q = getattr(fn, "__qualname__", "")
    if "<lambda>" in q:
        return "a lambda"
    if "<locals>" in q:
        return "a local function"
    if getattr(fn, "__module__", None) == "__main__":
        return "defined in __main__ (a worker started with spawn cannot import it)"
    return "not picklable"


class _SystemPickler:
    """The pickler of :func:`portable_dumps` (built on first use: it subclasses ``pickle.Pickler``)."""

    cls = None

    @classmethod
    def get(cls):
        if cls.cls is None:
            import pickle

            import control as ct

            class Pickler(pickle.Pickler):
                def reducer_override(self, obj):
                    if isinstance(obj, ct.NonlinearIOSystem) and (
                            isinstance(obj, ct.InterconnectedSystem) or _own_function(obj.updfcn)
                            or _own_function(obj.outfcn)):
                        state = dict(obj.__dict__)
                        for k in ("updfcn", "outfcn"):
                            if _own_function(state[k]) or isinstance(obj, ct.InterconnectedSystem):
                                state[k] = OWN
                        return _restore, (type(obj), state)
                    return NotImplemented

            cls.cls = Pickler
        return cls.cls


def _user_functions(sys, path):
    """(path, attribute, function) of the user functions of a python-control system (recursively)."""
    import control as ct

    if isinstance(sys, ct.InterconnectedSystem):
        for sub in sys.syslist:
            yield from _user_functions(sub, f"{path} (its subsystem {sub.name!r})")
    elif isinstance(sys, ct.NonlinearIOSystem):
        for k in ("updfcn", "outfcn"):
            fn = getattr(sys, k)
            if fn is not None and not _own_function(fn) and not isinstance(fn, StateSpaceMap):
                yield path, k, fn


def portable_dumps(obj, who, systems=()):
    """``pickle`` bytes of ``obj`` in which python-control's own local functions (a ``StateSpace``'s
    lambdas, an interconnection's closures) are left out and rebuilt on loading (``pickle.loads``
    restores the systems, with module-level equivalents of those functions).

    Parameters
    ----------
    obj : object
        What to pickle (python-control systems anywhere inside).
    who : str
        The object named by the error (``"SystemPlant"``).
    systems : iterable of control.InputOutputSystem
        The python-control systems of ``obj`` whose own functions are checked first, so that the
        error names the system and the function.

    Returns
    -------
    bytes

    Raises
    ------
    pickle.PicklingError
        A user function that pickle cannot send (a lambda, a local function, one defined in
        ``__main__``), naming ``who``, the system and the function.

    Examples
    --------
    >>> import pickle, control as ct
    >>> lag = ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=True, name="lag")
    >>> pickle.loads(portable_dumps([lag], "example"))[0].dynamics(0, [2.0], [1.0])
    array([2.])
    >>> bad = ct.nlsys(lambda t, x, u, p: x, None, inputs=1, states=1, dt=True, name="mine")
    >>> try:
    ...     portable_dumps([bad], "SystemPlant", [bad])
    ... except pickle.PicklingError as e:
    ...     for part in str(e).split("; "):
    ...         print(part)
    SystemPlant: the updfcn <lambda> of its python-control system 'mine' is a lambda
    define it at module level to send this scenario to other processes
    """
    import io
    import pickle

    pickler = _SystemPickler.get()
    for s in systems:
        for path, attr, fn in _user_functions(s, f"python-control system {s.name!r}"):
            try:
                pickler(io.BytesIO(), protocol=pickle.HIGHEST_PROTOCOL).dump(fn)
            except Exception as e:          # pickle raises PicklingError, AttributeError or TypeError
                why = _why(fn)
                raise pickle.PicklingError(
                    f"{who}: the {attr} {getattr(fn, '__qualname__', brief(fn))} of its {path} is {why}"
                    f"{'' if why != 'not picklable' else f' ({e})'}; define it at module level to send this "
                    f"scenario to other processes") from None
    buf = io.BytesIO()
    pickler(buf, protocol=pickle.HIGHEST_PROTOCOL).dump(obj)
    return buf.getvalue()
