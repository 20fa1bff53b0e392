"""python-control blocks: factories returning ``control.NonlinearIOSystem``
objects (dt=True) with named signals. Each calls the one kernel
(:mod:`rmfac.kernel`, its compiled lanes); output functions are pure.

The two blocks per agent of :func:`rmfac.build_closed_loop` (the fewest feedthrough stages:
python-control's static solver settles in three passes):

- :func:`attacked_agent`: the plant with its FDI channel. Outputs ``y[c]``,
  ``yt[c]`` = y + delta(k, y) and ``delta[c]``, functions of the state only.
- :func:`agent_controller`: the measured neighbourhood error, the DoS hold
  and the controller of one agent (docs/algorithm.rst steps 2 and 4-10). Inputs
  ``yt{j}[c]`` (the agent and its neighbours), ``yref[c]`` (if pinned),
  ``h[c]``; outputs those of :func:`resilient_controller` plus ``chi[c]`` and ``xa[c]``.

The fine-grained blocks, for loops wired by hand:

- :func:`resilient_controller`: PPJM estimator + reset + control law, with the
  observer group for scheme ``resilient`` (docs/algorithm.rst steps 5-10). Input
  ``chi[c]``; outputs ``u[j]``, ``phi[p*m+q]``, ``reset`` and, for
  ``resilient``, ``chi_hat[c]``, ``chi_tilde[c]``, ``theta_hat[c]``,
  ``d_hat[c]``, ``delta_hat[c]``. Gains are ``params`` (``eta``, ``rho``,
  ``lambda``, ``mu``, ``l1``..``l8``, ``eps1``, ``eps2``), so
  ``input_output_response(..., params=...)`` can override them (the same
  for :func:`agent_controller`).
- :func:`dos_observer`: the DoS compensation observer (step 4). Inputs
  ``xa[c]``, ``h[c]``; output ``chi[c]``.
- :func:`fdi_channel`: y -> y + delta(k, y). Inputs ``y[c]``; outputs ``yt[c]``, ``delta[c]``.
- :func:`neighborhood_block`: the graph's neighborhood errors. Inputs
  ``y{j}[c]`` for every agent j (and ``yref[c]`` with a leader); outputs
  ``xi{i}[c]``.

Examples
--------
A controller alone, driven by a constant chi = 1 (n = m = 1, scheme mfac):

>>> import numpy as np, control as ct, rmfac
>>> from rmfac.sim.blocks import resilient_controller
>>> ctrl = resilient_controller(1, 1, rmfac.Controller(scheme="mfac"), name="ctrl0")
>>> ctrl.input_labels, ctrl.output_labels
(['chi[0]'], ['u[0]', 'phi[0]', 'reset'])
>>> resp = ct.input_output_response(ctrl, np.arange(2), np.ones((1, 2)))
>>> np.asarray(resp.outputs[0])     # u(0) = 0 + 0.1 * 1 / 2, then chi is unchanged
array([0.05, 0.1 ])
"""
from __future__ import annotations

import copy
import math

import numpy as np

from rmfac import kernel
from rmfac._checks import brief, user_array
from rmfac.kernel import NORM_CODE, SCHEME_CODE, Ctl, Params, controller_lane, hold_lane, jit, neighborhood_lane
from rmfac.model.gains import GAINS, SCALAR
from rmfac.model.plants import names

__all__ = ["agent_controller", "attacked_agent", "dos_observer", "fdi_channel", "neighborhood_block",
           "resilient_controller"]

GAIN_DEFAULTS = {name: g.default for name, g in GAINS.items()}
OBSERVER_OUTPUTS = ("chi_hat", "chi_tilde", "theta_hat", "d_hat", "delta_hat")


def gain_params(gains: kernel.Gains) -> dict:
    """The python-control ``params`` dict of a :class:`~rmfac.kernel.Gains` (``eta`` is a list
    eta_1 .. eta_{Ly+Lu} for PFDL/FFDL)."""
    l = np.asarray(gains.l, dtype=float)  # noqa: E741
    eta = np.asarray(gains.eta, dtype=float)
    p = {"eta": float(eta) if eta.ndim == 0 else eta.tolist()}
    p.update({name: float(getattr(gains, GAINS[name].field)) for name in SCALAR if name != "eta"})
    p.update({f"l{j + 1}": float(l[j]) for j in range(8)})
    return p


def _gains(params, phi0, matrix_norm, estimator="neighborhood", Ly=0, Lu=1):
    p = {**GAIN_DEFAULTS, **(params or {})}
    return kernel.Gains(eta=p["eta"], rho=p["rho"], lam=p["lambda"], mu=p["mu"],
                        l=np.array([p[f"l{j}"] for j in range(1, 9)], dtype=float), phi0=phi0,
                        eps1=p["eps1"], eps2=p["eps2"], matrix_norm=matrix_norm, estimator=estimator, Ly=Ly, Lu=Lu)


class _Layout:
    """Packing of :class:`kernel.State` into a flat python-control state vector
    (the order :func:`_block_step` reads it in)."""

    def __init__(self, n, m, observers, Ly=0, Lu=1, output=False):
        L = n * Ly + m * Lu
        sizes = [("u", m), ("du", m), ("phi", n * L), ("chi", n)]
        if Lu > 1:
            sizes.append(("du_past", (Lu - 1) * m))
        if Ly > 0:
            sizes.append(("dy", Ly * n))
        if output:
            sizes.append(("y_prev", n))
        if observers:
            sizes += [("chih", n), ("thh", n), ("dh", n), ("deh", n)]
        self.n, self.m, self.L, self.Ly, self.Lu, self.sizes = n, m, L, Ly, Lu, sizes
        self.size = sum(s for _, s in sizes)
        self.labels = [f"{nm}[{j}]" for nm, s in sizes for j in range(s)]

    def pack(self, st: kernel.State):
        return np.concatenate([np.asarray(getattr(st, nm), dtype=float).reshape(-1) for nm, _ in self.sizes])


# ============================================================================ the compiled step of one block

# opts[...] of _block_step
_M, _LY, _NORM, _SCHEME, _OUTPUT, _OBSERVERS, _NETWORK, _HOLD, _LEADER, _GUARD = range(10)


@jit
def _block_step(x, inp, eta, gs, l, phi0, opts, nbrs, g, out, xn, work):  # noqa: E741
    """One controller block at one step on python-control's flat vectors (docs/algorithm.rst steps 2 and
    4-10 through the kernel's lanes).

    ``x``: the state (:class:`_Layout`); ``inp``: the inputs, ``chi[c]`` (and ``y[c]`` for the output
    estimator) or, with ``opts[_NETWORK]``, ``yt`` of the K local agents (the agent first, then its
    neighbours in increasing order), ``yref`` (with ``opts[_LEADER]``) and ``h``; ``nbrs`` (the
    neighbour lists of :func:`rmfac.kernel.neighbor_lists`) and ``g`` (K,) are the local graph (only
    row 0, the agent's, has neighbours). ``gs`` = (rho, lambda, mu, eps1,
    eps2). Writes the outputs to ``out`` (u, phi, reset, the observer values used at step k and
    chi-tilde, then chi and xa with the network) and the next state to ``xn``; ``work`` is scratch.
    """
    m, Ly, norm_kind, scheme = opts[_M], opts[_LY], opts[_NORM], opts[_SCHEME]
    output, observers, network = opts[_OUTPUT] != 0, opts[_OBSERVERS] != 0, opts[_NETWORK] != 0
    n, L = phi0.shape
    Lu = eta.shape[0] - Ly
    K = g.shape[0]
    xn[:] = x
    o = 0
    u = xn[o:o + m]
    o += m
    du = xn[o:o + m]
    o += m
    phi = xn[o:o + n * L].reshape((n, L))
    o += n * L
    chi_prev = xn[o:o + n]
    o += n
    du_past = xn[o:o + (Lu - 1) * m].reshape((Lu - 1, m))
    o += (Lu - 1) * m
    dy = xn[o:o + Ly * n].reshape((Ly, n))
    o += Ly * n
    w = 0
    hv = work[w:w + L]
    w += L
    chi = work[w:w + n]
    w += n
    chit = work[w:w + n]
    w += n
    if output:
        y_prev = xn[o:o + n]
        o += n
    else:
        y_prev = work[w:w + n]
        w += n
    if observers:
        hats = xn[o:o + 4 * n].reshape((4, n))
    else:
        hats = work[w:w + 4 * n].reshape((4, n))
        w += 4 * n
    yl = work[w:w + K * n].reshape((K, n))
    w += K * n
    xl = work[w:w + K * n].reshape((K, n))
    w += K * n
    svw = work[w:w + n * L]
    if network:
        for j in range(K):
            for c in range(n):
                yl[j, c] = inp[j * n + c]
        leader = opts[_LEADER] != 0
        y0 = inp[K * n:(K + 1) * n] if leader else yl[0]
        h0 = (K + 1) * n if leader else K * n
        neighborhood_lane(nbrs[0], nbrs[1], nbrs[2], g, yl, y0, leader, xl)
        hold_lane(chi_prev.reshape((1, 1, n)), 0, 0, xl, inp[h0:h0 + n].reshape((1, n)), opts[_HOLD] != 0,
                  chi.reshape((1, n)))
        yk = yl[0]
    else:
        for c in range(n):
            chi[c] = inp[c]
        yk = inp[n:2 * n] if output else chi
    # the observer values used at step k, before the update
    q = m + n * L + 1
    if observers:
        for c in range(n):
            out[q + c] = hats[0, c]
            out[q + 2 * n + c] = hats[1, c]
            out[q + 3 * n + c] = hats[2, c]
            out[q + 4 * n + c] = hats[3, c]
    c = Ctl(u.reshape((1, 1, m)), du.reshape((1, 1, m)), du_past.reshape((1, 1, Lu - 1, m)),
            dy.reshape((1, 1, Ly, n)), y_prev.reshape((1, 1, n)), phi.reshape((1, 1, n, L)),
            chi_prev.reshape((1, 1, n)), hats[0].reshape((1, 1, n)), hats[1].reshape((1, 1, n)),
            hats[2].reshape((1, 1, n)), hats[3].reshape((1, 1, n)))
    p = Params(eta.reshape((1, eta.shape[0])), gs[0:1], gs[1:2], gs[2:3], l.reshape((1, 8)), phi0.reshape((1, n, L)),
               gs[3:4], gs[4:5])
    reset = controller_lane(c, p, 0, 0, chi.reshape((1, n)), yk.reshape((1, n)), chit.reshape((1, n)), hv, svw,
                            norm_kind, scheme, output)
    for j in range(m):
        out[j] = u[j]
    for p in range(n):
        for c in range(L):
            out[m + p * L + c] = phi[p, c]
    out[m + n * L] = 1.0 if reset else 0.0
    if observers:
        for c in range(n):
            out[q + n + c] = chit[c]
        q += 5 * n
    if network:
        for c in range(n):
            out[q + c] = chi[c]
            out[q + n + c] = xl[0, c]
    if opts[_GUARD] != 0:      # +-1e300 for non-finite outputs (what np.nan_to_num(..., 1e300) gives)
        for j in range(out.shape[0]):
            v = out[j]
            if not math.isfinite(v):
                out[j] = -1e300 if v == -math.inf else 1e300


class _Step:
    """The controller step of one block as python-control calls it.

    The gains are converted once per ``params`` dict (python-control passes the same dict on every
    call of a run), the buffers are preallocated, and the last few results are kept by the exact bytes
    of (x, u): python-control's static solver calls each output function several times per step at
    the same (x, u), then the update function at that (x, u) again, and the compiled step runs once.
    """

    def __init__(self, spec, lay, noutputs, ninputs, defaults, local=None, guard=False):
        n = lay.n
        if local is None:               # no graph: the block reads chi itself
            nbrs, g, leader = kernel.neighbor_lists(np.zeros((1, 1))), np.zeros(1), False
        else:
            nbrs, g = local
            leader = bool(g[0] != 0)
        self.nbrs, self.g = nbrs, np.ascontiguousarray(g, dtype=float)
        self.phi0 = np.ascontiguousarray(spec.phi0, dtype=float)
        opts = np.zeros(10, dtype=np.int64)
        opts[[_M, _LY, _NORM, _SCHEME]] = lay.m, spec.Ly, NORM_CODE[spec.matrix_norm], SCHEME_CODE[spec.scheme]
        opts[[_OUTPUT, _OBSERVERS, _NETWORK, _HOLD, _LEADER, _GUARD]] = (
            spec.estimator == "output", spec.scheme == "resilient", local is not None, spec.scheme != "mfac", leader,
            guard)
        self.opts = opts
        self.n_eta = spec.Ly + spec.Lu
        self.defaults = dict(defaults)
        self.noutputs, self.ninputs, self.nstates = noutputs, ninputs, lay.size
        self.work = np.zeros(lay.L + 7 * n + 2 * self.g.shape[0] * n + n * lay.L)
        self.params = self.snapshot = None
        self.cache = {}
        self.gains(self.defaults)

    def gains(self, params):
        """Convert a params dict (missing gains take the block's defaults)."""
        p = {**self.defaults, **(params or {})}
        eta = np.asarray(p["eta"], dtype=float).reshape(-1)
        self.eta = np.ascontiguousarray(np.broadcast_to(eta, (self.n_eta,)) if eta.size == 1 else eta)
        if self.eta.shape != (self.n_eta,):
            raise ValueError(f"params: eta has {eta.size} entries, expected 1 or Ly + Lu = {self.n_eta}")
        self.gs = np.array([p["rho"], p["lambda"], p["mu"], p["eps1"], p["eps2"]], dtype=float)
        self.l = np.array([p[f"l{j}"] for j in range(1, 9)], dtype=float)
        self.params, self.snapshot = params, copy.deepcopy(params)
        self.cache.clear()

    def __call__(self, x, u, params):
        """The cached (outputs, next state) at (x, u): read-only to the caller (copy before changing)."""
        if not _unchanged(params, self.params, self.snapshot):
            self.gains(params)
        x, u = _floats(x), _floats(u)
        key = x.tobytes() + u.tobytes()
        hit = self.cache.get(key)
        if hit is None:
            if x.shape != (self.nstates,) or u.shape != (self.ninputs,):
                raise ValueError(f"expected a state of shape ({self.nstates},) and an input of shape "
                                 f"({self.ninputs},), got {x.shape} and {u.shape}")
            out, xn = np.empty(self.noutputs), np.empty(self.nstates)
            _block_step(np.ascontiguousarray(x), np.ascontiguousarray(u), self.eta, self.gs, self.l, self.phi0,
                        self.opts, self.nbrs, self.g, out, xn, self.work)
            if len(self.cache) >= 4:
                self.cache.clear()
            hit = self.cache[key] = (out, xn)
        return hit


def _unchanged(params, last, snapshot):
    """Whether ``params`` is the dict seen last with the values it had then (an in-place change counts as
    a change)."""
    if params is not last:
        return False
    try:
        return bool(params == snapshot)
    except (TypeError, ValueError):       # array values
        return params.keys() == snapshot.keys() and all(np.array_equal(v, snapshot[k]) for k, v in params.items())


def _floats(v):
    """``v`` as a float64 array (without a copy when it is one)."""
    return v if type(v) is np.ndarray and v.dtype.char == "d" else np.asarray(v, dtype=np.float64)


def controller_spec(controller, params, n_agents, n, m, warn):
    """``(spec, defaults)``: the validated copy of ``controller`` (an :class:`rmfac.Controller`, or None for
    the defaults) with the scalar gains of ``params`` (registry names) in it, and the block's default
    python-control ``params`` (its gains; l1..l8 the registry's when the controller gives no ``l``).
    :meth:`rmfac.Controller.validate` checks the copy and raises with its own messages (naming
    ``controller.<setting>``); an unknown name in ``params`` is a TypeError naming it.
    """
    from rmfac.model.scenario import Controller

    if controller is None:
        controller = Controller()
    elif not isinstance(controller, Controller):
        raise TypeError(f"controller: got {brief(controller)}, expected an rmfac.Controller or None")
    unknown = set(params or {}) - set(GAIN_DEFAULTS)
    if unknown:
        raise TypeError(f"params: unknown gains {sorted(unknown)} (expected names from {sorted(GAIN_DEFAULTS)})")
    spec = copy.deepcopy(controller)
    for k, v in (params or {}).items():
        if k in SCALAR:
            setattr(spec, GAINS[k].field, v)
    own_l = spec.l is not None            # else the block's l1..l8 default to the registry's
    spec.validate(n_agents, n, m, warn=False)
    defaults = {**gain_params(spec.gains()), **({} if own_l else {k: v for k, v in GAIN_DEFAULTS.items()
                                                                  if k not in SCALAR})}
    if warn:
        from rmfac.model import gains as gains_mod

        gains_mod.warn_outside_theorem({k: v for k, v in (params or {}).items() if k != "eta" or np.ndim(v) == 0},
                                       "params", stacklevel=4)
    return spec, defaults


def _controller_system(spec, defaults, n, m, params, name, guard, inputs, u_init, local=None):
    """The python-control system of a controller block (:func:`resilient_controller`, :func:`agent_controller`):
    its default ``params`` are ``defaults`` with ``params`` over them."""
    import control as ct

    params = {**defaults, **(params or {})}
    observers = spec.scheme == "resilient"
    lay = _Layout(n, m, observers, spec.Ly, spec.Lu, spec.estimator == "output")
    outputs = names("u", m) + names("phi", n * lay.L) + ["reset"]
    if observers:
        for nm in OBSERVER_OUTPUTS:
            outputs += names(nm, n)
    if local is not None:
        outputs += names("chi", n) + names("xa", n)
    defaults = {**GAIN_DEFAULTS, **(params or {})}
    step = _Step(spec, lay, len(outputs), len(inputs), defaults, local=local, guard=guard)

    def upd(t, x, u, p):
        return step(x, u, p)[1].copy()

    def out(t, x, u, p):
        return step(x, u, p)[0].copy()

    sys = ct.nlsys(upd, out, inputs=inputs, outputs=outputs, states=lay.labels, dt=True, name=name, params=defaults)
    form_kw = {"estimator": spec.estimator, "Ly": spec.Ly, "Lu": spec.Lu}
    sys.x0 = lay.pack(kernel.initial_state(_gains(params, spec.phi0, spec.matrix_norm, **form_kw), u_init))
    return sys


def resilient_controller(n, m, controller=None, params=None, name=None, guard=False, warn=True):
    """The controller of one agent as a python-control system (docs/algorithm.rst steps 5-10).

    Parameters
    ----------
    n, m : int
        Output and input sizes (the PPJM is n x (n Ly + m Lu); n x m for CFDL).
    controller : rmfac.Controller, optional
        The scheme, the MFAC form (``estimator``, ``form``, ``Ly``, ``Lu``), ``matrix_norm``,
        ``phi0`` (initial PPJM and reset value) and ``u_init`` (u(-1), shape (1, m); it is also the
        initial state the system carries in its ``x0`` attribute) and the default gains; default
        ``rmfac.Controller()``. :meth:`rmfac.Controller.validate` checks it, with its own messages.
        With ``estimator="output"`` the system has the extra inputs ``y[c]``: the agent's measured
        output y(k).
    params : dict, optional
        Gains over those of ``controller`` (``eta``, ``rho``, ``lambda``, ``mu``, ``l1``..``l8``,
        ``eps1``, ``eps2``; :mod:`rmfac.model.gains`): the system's default ``params``.
        ``eta`` may be a list eta_1 .. eta_{Ly+Lu}.
    name : str, optional
    guard : bool
        Replace non-finite outputs by +-1e300 (used by the engines so that a
        diverging run reaches the plant instead of poisoning the interconnection).
    warn : bool
        Warn (:class:`rmfac.errors.GainRangeWarning`) about gains outside the
        theorem's intervals (the closed loop of a scenario passes False: the
        scenario has warned already).

    Returns
    -------
    control.NonlinearIOSystem
        With an extra attribute ``x0`` (the initial state vector).

    Notes
    -----
    The input is chi(k), the DoS-compensated neighbourhood error (from
    :func:`dos_observer`); :func:`agent_controller` is the same controller
    with the neighbourhood error and the DoS hold inside. The update and
    output functions share one compiled step per (x, u): python-control's
    repeated calls at the same point cost a lookup.

    Examples
    --------
    The textbook CFDL law on one agent, driven by chi = 1 and y = 0:

    >>> import numpy as np, control as ct
    >>> from rmfac import Controller
    >>> c = Controller(scheme="mfac", estimator="output")
    >>> ctrl = resilient_controller(1, 1, c, params={"eta": 1.0, "rho": 1.0})
    >>> ctrl.input_labels
    ['chi[0]', 'y[0]']
    >>> resp = ct.input_output_response(ctrl, np.arange(2), np.array([[1.0, 1.0], [0.0, 0.0]]), X0=ctrl.x0)
    >>> float(resp.outputs[0, 0])      # u(0) = 0 + 1 * 1 * 1 / (1 + 1)
    0.5
    """
    spec, defaults = controller_spec(controller, params, 1, n, m, warn)
    inputs = names("chi", n) + (names("y", n) if spec.estimator == "output" else [])
    return _controller_system(spec, defaults, n, m, params, name, guard, inputs, spec.u_init[0])


def agent_controller(graph, agent, n, m, controller=None, params=None, name=None, guard=False, warn=True):
    """The controller of agent ``agent`` of ``graph`` with its measured neighbourhood error and its
    DoS compensation inside (docs/algorithm.rst steps 2 and 4-10 in one block): the controller of
    :func:`rmfac.build_closed_loop`.

    Parameters
    ----------
    graph : rmfac.Graph
    agent : int
        The agent i (0-based).
    n, m : int
        Output and input sizes.
    controller : rmfac.Controller, optional
        As for :func:`resilient_controller`, except that ``u_init`` has one row per agent of the
        graph (N x m, as in a scenario): the block takes row ``agent``.
    params, name, guard, warn
        As for :func:`resilient_controller`.

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``yt{j}[c]``, the measurements y_j + delta_j of the agent itself and of every agent
        j it hears (a_ij != 0), in that order (the agent first, then its neighbours in increasing
        j); ``yref[c]`` if the agent is pinned (g_i != 0); ``h[c]``, its DoS flags (1 received, 0
        jammed). Outputs: those of :func:`resilient_controller`, then ``chi[c]`` (the compensated
        error chi_i(k)) and ``xa[c]`` (the measured error before DoS). The state holds chi_i(k-1),
        so there is no separate DoS observer; the attribute ``x0`` is the initial state. With the
        output estimator the agent's own ``yt{i}`` is its measured output.

    Examples
    --------
    Agent 1 of a two-agent chain (agent 1 hears agent 0, agent 0 hears the leader):

    >>> import numpy as np, control as ct, rmfac
    >>> g = rmfac.Graph([[0, 0], [1, 0]], [1, 0])
    >>> ctrl = agent_controller(g, 1, 1, 1, rmfac.Controller(scheme="mfac"), name="ctrl1")
    >>> ctrl.input_labels
    ['yt1[0]', 'yt0[0]', 'h[0]']
    >>> U = np.array([[0.0, 0.0], [2.0, 2.0], [1.0, 0.0]])  # yt1 = 0, yt0 = 2; h = 1, then jammed
    >>> resp = ct.input_output_response(ctrl, np.arange(2), U, X0=ctrl.x0)
    >>> np.asarray(resp.outputs[ctrl.output_index["xa[0]"]]), np.asarray(resp.outputs[ctrl.output_index["chi[0]"]])
    (array([2., 2.]), array([2., 0.]))
    """
    i = int(agent)
    spec, defaults = controller_spec(controller, params, graph.n_agents, n, m, warn)
    indptr, nbr, w = graph.neighbors()       # row i of the adjacency, without a dense N x N array
    lo, hi = indptr[i], indptr[i + 1]
    local = [i] + nbr[lo:hi].tolist()
    K = len(local)
    # the local graph's neighbour lists: local agent 0 (agent i) hears local agents 1..K-1
    lists = (np.array([0] + [K - 1] * K, dtype=np.int64), np.arange(1, K, dtype=np.int64),
             np.array(w[lo:hi], dtype=np.float64))      # a writable copy: one compiled signature
    g = np.zeros(K)
    g[0] = float(graph.pinning[i])
    inputs = [s for j in local for s in names(f"yt{j}", n)] + (names("yref", n) if g[0] != 0 else []) + names("h", n)
    return _controller_system(spec, defaults, n, m, params, name, guard, inputs, spec.u_init[i], local=(lists, g))


@jit
def _alive(x, y, limit):
    """Whether x is finite and |y| <= limit (NaN fails)."""
    for v in x:
        if not math.isfinite(v):
            return False
    for v in y:
        if not abs(v) <= limit:
            return False
    return True


@jit
def _hold_block(chi_prev, u, hold, out):
    n = out.shape[0]
    hold_lane(chi_prev.reshape((1, 1, n)), 0, 0, u[:n].reshape((1, n)), u[n:2 * n].reshape((1, n)), hold,
              out.reshape((1, n)))


def dos_observer(n, hold=True, name=None):
    """The DoS compensation observer chi(k) = H xa + (I - H) chi(k-1) (eq4 as a
    hold). Its initial state chi(-1) = 0 is the zero vector.

    Parameters
    ----------
    n : int
        The number of components of the error.
    hold : bool
        True (default): the hold above, with state ``chi_prev[c]``; False: chi = H xa
        (no state), the ``mfac`` baseline.
    name : str, optional
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        dt=True; inputs ``xa[c]`` (the measured error) then ``h[c]`` (1 received,
        0 jammed); outputs ``chi[c]``.

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> obs = dos_observer(1, name="dos0")
    >>> U = np.array([[1.0, 2.0, 3.0], [1.0, 0.0, 1.0]])   # xa, then h
    >>> np.asarray(ct.input_output_response(obs, np.arange(3), U).outputs).ravel()
    array([1., 1., 3.])
    """
    import control as ct

    inputs = names("xa", n) + names("h", n)
    empty = np.zeros(n)

    def chi(t, x, u, p):
        out = np.empty(n)
        _hold_block(np.ascontiguousarray(x, dtype=np.float64) if hold else empty,
                    np.ascontiguousarray(u, dtype=np.float64), hold, out)
        return out

    if hold:
        return ct.nlsys(chi, chi, inputs=inputs, outputs=names("chi", n), states=names("chi_prev", n),
                        dt=True, name=name)
    return ct.nlsys(None, chi, inputs=inputs, outputs=names("chi", n), dt=True, name=name)


def _fdi_functions(delta, n, agent):
    """(memory size, initial memory, delta(k, y, mem), record(k, y, mem) or None) of an FDI model or a callable."""
    from rmfac.model.attacks import FDI

    if delta is None:
        delta = FDI()
    if not isinstance(delta, FDI):
        return 0, np.zeros(0), (lambda k, y, mem: delta(k, y)), None
    fdi, i = delta, int(agent)
    size = fdi.memory_size(n)
    return (size, np.asarray(fdi.initial_memory(n), dtype=float), (lambda k, y, mem: fdi.delta_agent(k, i, y, mem)),
            (lambda k, y, mem: fdi.record(k, i, y, mem)) if size else None)


def fdi_channel(delta, n, name=None, agent=0):
    """The FDI channel of one agent: yt = y + delta(k, y). Inputs ``y[c]``
    (the true output); outputs ``yt[c]`` (the measurement the network sees)
    and ``delta[c]`` (the injected signal).

    Parameters
    ----------
    delta : rmfac.model.attacks.FDI, callable or None
        An FDI model (its entries for agent ``agent``; a model with memory, such as
        ``replay``, makes the channel a system whose state is that memory, with the
        attribute ``x0``), or a callable ``delta(k, y)`` mapping (k, y (n,)) to (n,);
        None: no attack.
    n : int
        The number of output components.
    name : str, optional
        The system's name.
    agent : int
        The agent i whose entries of an FDI model apply (default 0).

    Returns
    -------
    control.NonlinearIOSystem
        dt=True, static for memoryless models.

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> from rmfac.model.attacks import BiasFDI
    >>> ch = fdi_channel(BiasFDI(value=[0.5], during=[[1, 2]]), 1, name="fdi0")
    >>> np.asarray(ct.input_output_response(ch, np.arange(3), np.ones((1, 3))).outputs[0])
    array([1. , 1.5, 1. ])
    """
    import control as ct

    size, mem0, dfun, record = _fdi_functions(delta, n, agent)
    outputs = names("yt", n) + names("delta", n)

    def out(t, x, u, p):
        dl = user_array(dfun(int(round(t)), u, x), (n,),
                        f"fdi{' ' + name if name else ''}: delta(k, y) at step k = {t:g}")
        return np.concatenate([u + dl, dl])

    if size == 0:
        return ct.nlsys(None, out, inputs=names("y", n), outputs=outputs, dt=True, name=name)

    def upd(t, x, u, p):
        return np.asarray(record(int(round(t)), u, x), dtype=float)

    sys = ct.nlsys(upd, out, inputs=names("y", n), outputs=outputs, states=names("mem", size), dt=True, name=name)
    sys.x0 = mem0
    return sys


@jit
def _neighborhood_block(nbrs, g, u, leader, out):
    N, n = out.shape
    y = u[:N * n].reshape((N, n))
    neighborhood_lane(nbrs[0], nbrs[1], nbrs[2], g, y, u[N * n:(N + 1) * n] if leader else y[0], leader, out)


def neighborhood_block(graph, n, name=None):
    """The neighborhood errors of every agent from the agents' outputs (and the
    leader's reference when some agent is pinned), docs/algorithm.rst step 2.

    Parameters
    ----------
    graph : rmfac.Graph
        The communication graph (adjacency and pinning).
    n : int
        The number of output components.
    name : str, optional
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        dt=True, static: inputs ``y{j}[c]`` for every agent j (and ``yref[c]`` with a
        leader); outputs ``xi{i}[c]`` = sum_j a_ij (y_j - y_i) + g_i (yref - y_i).

    Examples
    --------
    >>> import rmfac
    >>> nb = neighborhood_block(rmfac.Graph([[0, 0], [1, 0]], [1, 0]), 1)
    >>> nb.input_labels, nb.output_labels
    (['y0[0]', 'y1[0]', 'yref[0]'], ['xi0[0]', 'xi1[0]'])
    >>> nb.output(0, [], [1.0, 3.0, 5.0])     # xi0 = 5 - 1, xi1 = 1 - 3
    array([ 4., -2.])
    """
    import control as ct

    N = graph.n_agents
    nbrs = graph.neighbors()
    g = np.ascontiguousarray(graph.pinning, dtype=float)
    leader = not graph.leaderless
    inputs = [s for j in range(N) for s in names(f"y{j}", n)] + (names("yref", n) if leader else [])

    def out(t, x, u, p):
        xi = np.empty((N, n))
        _neighborhood_block(nbrs, g, np.ascontiguousarray(u, dtype=np.float64), leader, xi)
        return xi.reshape(-1)

    outputs = [s for i in range(N) for s in names(f"xi{i}", n)]
    return ct.nlsys(None, out, inputs=inputs, outputs=outputs, dt=True, name=name)


def attacked_agent(plant, fdi, n, agent=0, x0=None, name=None, guard=False, limit=None, progress=None, steps=None):
    """An agent's plant with its FDI channel in one block: the plant block of :func:`rmfac.build_closed_loop`.

    Parameters
    ----------
    plant : control.InputOutputSystem
        Discrete time, with outputs ``y[0..n-1]`` that depend on the state only (no feedthrough);
        its inputs (``u[j]``, optionally ``d[j]``) and states are the block's, and its ``params``
        the block's default params.
    fdi : rmfac.model.attacks.FDI, callable or None
        As for :func:`fdi_channel` (its entries for agent ``agent``); None: no attack. A model
        with memory (``replay``) adds its memory to the block's state (``mem[j]``, after the plant's).
    n : int
        The number of output components.
    agent : int
        The agent i whose FDI entries apply (default 0).
    x0 : array_like, optional
        The plant's initial state (default zeros); the attribute ``x0`` of the block adds the
        FDI memory's.
    name : str, optional
        The system's name.
    guard : bool
        Add the output ``alive`` (0 once y has a non-finite entry or one beyond ``limit``);
        from then on y, yt and delta read 0, so that a diverged agent stops
        feeding non-finite numbers into the interconnection.
    limit : float, optional
        The divergence threshold on |y| of ``guard`` (default 1e6, as the engines').
    progress : callable(done, total), optional
        Called by the update function once per step k < ``steps``.
    steps : int, optional
        The horizon T for ``progress`` (needed with it).

    Returns
    -------
    control.NonlinearIOSystem
        Outputs ``y[c]`` (the true output), ``yt[c]`` = y + delta(k, y) (the measurement the
        network sees) and ``delta[c]``, all functions of the state: the block is no
        feedthrough stage of the loop, and its outputs are computed once per step.

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> from rmfac.model.attacks import BiasFDI
    >>> from rmfac.model.plants import paper_agent
    >>> ag = attacked_agent(paper_agent([2, 1, 2, 2, 1]), BiasFDI(value=[0.5, 0.0]), 2, x0=[1.0, 0.5])
    >>> ag.output_labels
    ['y[0]', 'y[1]', 'yt[0]', 'yt[1]', 'delta[0]', 'delta[1]']
    >>> ag.output(0, ag.x0, np.zeros(4))
    array([1. , 0.5, 1.5, 0.5, 0.5, 0. ])
    """
    import control as ct

    from rmfac.defaults import DIVERGENCE_LIMIT

    if list(plant.output_labels) != names("y", n):
        raise ValueError(f"plant: expected outputs {names('y', n)}, got {plant.output_labels}")
    limit = DIVERGENCE_LIMIT if limit is None else float(limit)
    size, mem0, dfun, record = _fdi_functions(fdi, n, agent)
    nx = plant.nstates
    zero_u = np.zeros(plant.ninputs)
    own_params = not isinstance(plant, ct.StateSpace)      # a StateSpace warns about (and ignores) params
    memo = {"params": None, "snapshot": None, "cache": {}}

    def measure(t, x, p):
        """[y, yt, delta(, alive)] at (t, x) (cached: read-only to the caller)."""
        if not _unchanged(p, memo["params"], memo["snapshot"]):
            memo.update(params=p, snapshot=copy.deepcopy(p))
            memo["cache"].clear()
        x = _floats(x)
        key = (t, x.tobytes())
        v = memo["cache"].get(key)
        if v is None:
            y = np.asarray(plant.output(t, x[:nx], zero_u, p if own_params else None), dtype=np.float64).reshape(-1)
            v = np.zeros(3 * n + int(guard))
            if not guard or _alive(np.ascontiguousarray(x), np.ascontiguousarray(y), limit):
                d = user_array(dfun(int(round(t)), y, x[nx:]), (n,), f"fdi of {name or 'an agent'}: delta(k, y) at "
                                                                        f"step k = {t:g}")
                v[:n], v[n:2 * n], v[2 * n:3 * n] = y, y + d, d
                v[3 * n:] = 1.0
            if len(memo["cache"]) >= 4:
                memo["cache"].clear()
            memo["cache"][key] = v
        return v

    def out(t, x, u, p):
        return measure(t, x, p).copy()

    def upd(t, x, u, p):
        if progress is not None and t < steps:
            progress(int(t) + 1, steps)
        x = _floats(x)
        xp = np.asarray(plant.dynamics(t, x[:nx], u, p if own_params else None), dtype=float).reshape(-1)
        if record is None:
            return xp
        return np.concatenate([xp, np.asarray(record(int(round(t)), measure(t, x, p)[:n], x[nx:]), dtype=float)])

    outputs = names("y", n) + names("yt", n) + names("delta", n) + (["alive"] if guard else [])
    sys = ct.nlsys(upd, out, inputs=plant.input_labels, outputs=outputs,
                   states=list(plant.state_labels) + names("mem", size), dt=True, name=name, params=plant.params)
    sys.x0 = np.concatenate([np.zeros(nx) if x0 is None else np.asarray(x0, dtype=float).reshape(nx), mem0])
    return sys
