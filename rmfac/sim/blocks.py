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
  ``lambda``, ``mu``, ``l1``..``l8``, ``eps1``, ``eps2``, ``hold_decay``, ``du_limit``), so
  ``input_output_response(..., params=...)`` can override them (the same
  for :func:`agent_controller`).
- :func:`dos_observer`: the DoS compensation observer (step 4; ``params``
  ``hold_decay``). Inputs ``xa[c]``, ``h[c]``; output ``chi[c]``.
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
import difflib
import math
import sys

import numpy as np

from rmfac import kernel
from rmfac._checks import brief, user_array
from rmfac.kernel import (
    NORM_CODE,
    SCHEME_CODE,
    WORK_ROWS,
    Ctl,
    Params,
    controller_lane,
    hold_lane,
    jit,
    neighborhood_lane,
)
from rmfac.model import gains as gains_mod
from rmfac.model.gains import GAINS, NAMES, OBSERVER, PAPER_L, REMEDIES, SCALAR
from rmfac.model.plants import names, picklable, portable_dumps

__all__ = ["agent_controller", "attacked_agent", "dos_observer", "fdi_channel", "neighborhood_block",
           "resilient_controller"]

GAIN_DEFAULTS = {name: g.default for name, g in GAINS.items()}
OBSERVER_OUTPUTS = ("chi_hat", "chi_tilde", "theta_hat", "d_hat", "delta_hat")


def gain_params(gains: kernel.Gains) -> dict:
    """The python-control ``params`` dict of a :class:`~rmfac.kernel.Gains` (``eta`` is a list
    eta_1 .. eta_{Ly+Lu} for PFDL/FFDL, ``du_limit`` a list when given per input component)."""
    l = np.asarray(gains.l, dtype=float)  # noqa: E741
    eta = np.asarray(gains.eta, dtype=float)
    dul = np.asarray(gains.du_limit, dtype=float)
    p = {"eta": float(eta) if eta.ndim == 0 else eta.tolist()}
    p.update({name: float(getattr(gains, GAINS[name].field)) for name in SCALAR if name != "eta"})
    p.update({f"l{j + 1}": float(l[j]) for j in range(8)})
    p.update(hold_decay=float(gains.hold_decay), du_limit=float(dul) if dul.ndim == 0 else dul.tolist())
    return p


def _gains(params, phi0, matrix_norm, estimator="neighborhood", Ly=0, Lu=1):
    p = {**GAIN_DEFAULTS, **(params or {})}
    return kernel.Gains(eta=p["eta"], rho=p["rho"], lam=p["lambda"], mu=p["mu"],
                        l=np.array([p[f"l{j}"] for j in range(1, 9)], dtype=float), phi0=phi0,
                        eps1=p["eps1"], eps2=p["eps2"], matrix_norm=matrix_norm, estimator=estimator, Ly=Ly, Lu=Lu,
                        hold_decay=p["hold_decay"], du_limit=p["du_limit"])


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
def _block_step(x, inp, eta, gs, l, phi0, dul, opts, nbrs, g, out, xn, work):  # noqa: E741
    """One controller block at one step on python-control's flat vectors (docs/algorithm.rst steps 2 and
    4-10 through the kernel's lanes).

    ``x``: the state (:class:`_Layout`); ``inp``: the inputs, ``chi[c]`` (and ``y[c]`` for the output
    estimator) or, with ``opts[_NETWORK]``, ``yt`` of the K local agents (the agent first, then its
    neighbours in increasing order), ``yref`` (with ``opts[_LEADER]``) and ``h``; ``nbrs`` (the
    neighbour lists of :func:`rmfac.kernel.neighbor_lists`) and ``g`` (K,) are the local graph (only
    row 0, the agent's, has neighbours). ``gs`` = (rho, lambda, mu, eps1, eps2, hold_decay); ``dul``
    (m,) is the increment limit du_limit. Writes the outputs to ``out`` (u, phi, reset, the observer
    values used at step k and chi-tilde, then chi and xa with the network) and the next state to
    ``xn``; ``work`` is scratch.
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
    w += n * L
    t = work[w:w + WORK_ROWS].reshape((1, WORK_ROWS, 1))
    if network:
        for j in range(K):
            for c in range(n):
                yl[j, c] = inp[j * n + c]
        leader = opts[_LEADER] != 0
        y0 = inp[K * n:(K + 1) * n] if leader else yl[0]
        h0 = (K + 1) * n if leader else K * n
        neighborhood_lane(nbrs[0], nbrs[1], nbrs[2], g, yl.reshape((K, n, 1)), y0.reshape((n, 1)), leader,
                          xl.reshape((K, n, 1)), 1)
        hold_lane(chi_prev.reshape((1, n, 1)), 0, xl.reshape((K, n, 1)), inp[h0:h0 + n].reshape((1, n, 1)),
                  opts[_HOLD] != 0, gs[5:6], chi.reshape((1, n, 1)), 1)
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
    # one agent, a block of one variant (the variant axis last)
    c = Ctl(u.reshape((1, m, 1)), du.reshape((1, m, 1)), du_past.reshape((1, Lu - 1, m, 1)),
            dy.reshape((1, Ly, n, 1)), y_prev.reshape((1, n, 1)), phi.reshape((1, n, L, 1)),
            chi_prev.reshape((1, n, 1)), hats[0].reshape((1, n, 1)), hats[1].reshape((1, n, 1)),
            hats[2].reshape((1, n, 1)), hats[3].reshape((1, n, 1)))
    p = Params(eta.reshape((eta.shape[0], 1)), gs[0:1], gs[1:2], gs[2:3], l.reshape((8, 1)), phi0.reshape((n, L, 1)),
               gs[3:4], gs[4:5], gs[5:6], dul.reshape((m, 1)))
    fired = np.zeros((1, 1), dtype=np.bool_)
    controller_lane(c, p, 0, chi.reshape((1, n, 1)), yk.reshape((1, n, 1)), chit.reshape((1, n, 1)), fired,
                    hv.reshape((L, 1)), t, svw, norm_kind, scheme, output, 1)
    reset = fired[0, 0]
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

    A ``params`` dict other than the block's defaults is checked when it is first seen (:meth:`check`:
    the build-time check, :func:`apply_params`), and its content remembered, so a run pays the check
    once per block and nothing per step.
    """

    def __init__(self, spec, lay, noutputs, ninputs, defaults, local=None, guard=False):
        n = self.n = lay.n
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
        self.work = np.zeros(lay.L + 7 * n + 2 * self.g.shape[0] * n + n * lay.L + WORK_ROWS)
        self.spec, self.n_agents = spec, spec.u_init.shape[0]
        self.params = self.snapshot = None
        self.cache = {}
        self.checked = {_content(self.defaults)}
        self.gains(self.defaults)

    def __getstate__(self):
        state = dict(self.__dict__, params=None, snapshot=None, cache={})
        return state

    def check(self, params):
        """Check a ``params`` dict met at simulation time, once per content: its unknown names
        (:func:`unknown_gains`; the parameters that the other systems of an interconnection declare are
        accepted), then the gains that differ from the block's defaults (:func:`apply_params`, the
        build-time check: a value outside the accepted interval is a ValueError, one outside the theorem's
        interval one :class:`rmfac.errors.GainRangeWarning`)."""
        key = _content(params)
        if key in self.checked:
            return
        loops = _interconnections()
        if any(k not in GAIN_DEFAULTS for k in params):
            unknown_gains(params, known=_declared_params(loops))
        changed = {k: v for k, v in params.items() if k in GAIN_DEFAULTS and _content({k: v}) !=
                   _content({k: self.defaults[k]})}
        if changed:
            # one warning per run: the blocks of one interconnection share it
            seen = (id(loops[-1]) if loops else id(self), _content(changed))
            apply_params(self.spec, changed, self.n_agents, self.n, self.opts[_M], warn=seen not in _WARNED,
                         stacklevel=3 + _outside_depth())
            if len(_WARNED) >= 64:
                _WARNED.clear()
            _WARNED.add(seen)
        if len(self.checked) >= 16:
            self.checked = {_content(self.defaults)}
        self.checked.add(key)

    def gains(self, params):
        """Convert a params dict (missing gains take the block's defaults)."""
        if params is not None and params is not self.defaults:
            self.check(params)
        p = {**self.defaults, **(params or {})}
        eta = np.asarray(p["eta"], dtype=float).reshape(-1)
        self.eta = np.ascontiguousarray(np.broadcast_to(eta, (self.n_eta,)) if eta.size == 1 else eta)
        if self.eta.shape != (self.n_eta,):
            raise ValueError(f"params: eta has {eta.size} entries, expected 1 or Ly + Lu = {self.n_eta}")
        self.gs = np.array([p["rho"], p["lambda"], p["mu"], p["eps1"], p["eps2"], p["hold_decay"]], dtype=float)
        self.l = np.array([p[f"l{j}"] for j in range(1, 9)], dtype=float)
        m = int(self.opts[_M])
        dul = np.asarray(p["du_limit"], dtype=float).reshape(-1)
        if dul.size not in (1, m):
            raise ValueError(f"params: du_limit has {dul.size} entries, expected 1 or m = {m} (one per input)")
        self.dul = np.ascontiguousarray(np.broadcast_to(dul, (m,)))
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
                        self.dul, self.opts, self.nbrs, self.g, out, xn, self.work)
            if len(self.cache) >= 4:
                self.cache.clear()
            hit = self.cache[key] = (out, xn)
        return hit


def _frozen(v):
    """A hashable stand-in of a params value (type and value: 1, 1.0 and True are told apart)."""
    try:
        hash(v)
        return type(v).__name__, v
    except TypeError:
        a = np.asarray(v)
        if a.dtype == object:
            return "repr", repr(v)
        return "array", a.dtype.str, a.shape, a.tobytes()


def _content(params):
    """The hashable content of a params dict: its gains by value, the other names by name only."""
    return frozenset((k, _frozen(v)) if k in GAIN_DEFAULTS else (k, None) for k, v in params.items())


def _outside_depth():
    """How many frames above its caller's the first frame outside rmfac and python-control is (the
    caller of ``input_output_response``, for a warning's stacklevel)."""
    import os

    import control as ct

    inside = (os.path.dirname(os.path.dirname(os.path.abspath(__file__))), os.path.dirname(ct.__file__))
    f, d = sys._getframe(2), 1
    while f is not None and f.f_code.co_filename.startswith(inside):
        f, d = f.f_back, d + 1
    return d


#: (interconnection or block id, gains) already warned about (the blocks of one loop warn once)
_WARNED = set()


def _interconnections():
    """The interconnections now being simulated, innermost first: the ``InterconnectedSystem`` objects
    whose methods are on the call stack (python-control calls a subsystem from them); empty for a block
    simulated alone."""
    import control as ct

    found = []
    f = sys._getframe(1)
    while f is not None:
        obj = f.f_locals.get("self")
        if isinstance(obj, ct.InterconnectedSystem) and (not found or found[-1] is not obj):
            found.append(obj)
        f = f.f_back
    return found


def _declared_params(loops):
    """The parameter names that the systems of ``loops`` declare (their ``params``, recursively):
    python-control hands every parameter of an interconnection to every subsystem, so a plant's
    parameter reaches the controllers."""
    import control as ct

    found = set()
    todo = list(loops)
    while todo:
        s = todo.pop()
        found.update(s.params)
        if isinstance(s, ct.InterconnectedSystem):
            todo.extend(s.syslist)
    return found


class _StepFunction:
    """The update (``which=1``) or output (``which=0``) function of a controller block: a copy of the
    shared :class:`_Step`'s cached result (an object, so that pickle can send the block)."""

    def __init__(self, step, which, count=None):
        self.step, self.which, self.count = step, which, count

    def __call__(self, t, x, u, p):
        v = self.step(x, u, p)[self.which]
        return v.copy() if self.count is None else v[:self.count].copy()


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


def unknown_gains(params, where="params", known=()):
    """Refuse the names of ``params`` that are neither gains of the registry nor in ``known``.

    Parameters
    ----------
    params : dict
    where : str
        What the message names (``"params"``).
    known : iterable of str
        Other accepted names (the parameters of the other systems of an interconnection).

    Raises
    ------
    TypeError
        Naming each unknown name with its close matches among the gains (:mod:`difflib`).

    Examples
    --------
    >>> try:
    ...     unknown_gains({"eta": 0.2, "etaa": 0.9})
    ... except TypeError as e:
    ...     print(str(e)[:70])
    params: got 'etaa' (did you mean 'eta'?), expected gain names from ['e
    """
    known = set(known)
    bad = [k for k in params if k not in GAIN_DEFAULTS and k not in known]
    if not bad:
        return
    parts = []
    for k in sorted(bad, key=str):
        text = str(k)
        close = difflib.get_close_matches(text, NAMES, n=3) or difflib.get_close_matches(text.lower(), NAMES, n=3)
        parts.append(repr(k) + (f" (did you mean {' or '.join(map(repr, close))}?)" if close else ""))
    also = " or parameters that another system of the interconnection declares (its params)" if known else ""
    raise TypeError(f"{where}: got {', '.join(parts)}, expected gain names from {list(NAMES)}{also}")


def apply_params(spec, params, n_agents, n, m, warn, key="params", stacklevel=5):
    """The copy of the validated :class:`rmfac.Controller` ``spec`` with the gains of ``params`` (registry
    names; other names are ignored) in it, checked by :meth:`rmfac.Controller.validate` (its messages name
    ``key.<gain>``): the one check of gains given to a block, when it is built and when a simulation passes
    other ``params``.

    Parameters
    ----------
    spec : rmfac.Controller
        Validated for (n_agents, n, m).
    params : dict
    n_agents, n, m : int
    warn : bool
        Warn (:class:`rmfac.errors.GainRangeWarning`, once) about the gains of ``params`` outside the
        theorem's intervals (the observer gains l1..l8 with the ``resilient`` scheme only: the others
        do not read them).
    key : str
        The name in the messages (default ``params``).
    stacklevel : int
        As for :func:`rmfac.model.gains.warn_outside_theorem`.

    Returns
    -------
    rmfac.Controller

    Raises
    ------
    ScenarioError
        A value outside the accepted interval (a ValueError).

    Examples
    --------
    >>> import rmfac
    >>> spec = rmfac.Controller(scheme="mfac")
    >>> spec.validate(1, 1, 1)
    >>> apply_params(spec, {"eta": 0.3}, 1, 1, 1, warn=True).eta
    0.3
    >>> apply_params(spec, {"rho": 5}, 1, 1, 1, warn=True)
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: params.rho = 5: expected a finite number in (0, 2]
    """
    spec = copy.deepcopy(spec)
    for k, v in params.items():
        if k in SCALAR or k in REMEDIES:
            setattr(spec, GAINS[k].field, v)
    spec.validate(n_agents, n, m, key=key, warn=False)
    given_l = [j for j, k in enumerate(OBSERVER) if k in params]
    if given_l:                            # the observer gains, as numbers (the controller's l, one entry each)
        chk = copy.deepcopy(spec)
        lv = list(PAPER_L if chk.l is None else chk.l)
        for j in given_l:
            lv[j] = params[OBSERVER[j]]
        chk.l = lv
        chk.validate(n_agents, n, m, key=key, warn=False)
    if warn:       # l1..l8 (hold_decay) only where the observers (the hold) read them, as for a scenario
        gains_mod.warn_outside_theorem({k: v for k, v in params.items() if (k != "eta" or np.ndim(v) == 0) and
                                        (k not in OBSERVER or spec.scheme == "resilient") and
                                        (k != "hold_decay" or spec.scheme != "mfac")},
                                       key, stacklevel=stacklevel)
    return spec


def controller_spec(controller, params, n_agents, n, m, warn):
    """``(spec, defaults)``: the validated copy of ``controller`` (an :class:`rmfac.Controller`, or None for
    the defaults) with the scalar gains of ``params`` (registry names) in it, and the block's default
    python-control ``params`` (its gains; l1..l8 the registry's when the controller gives no ``l``).
    :meth:`rmfac.Controller.validate` checks the controller (naming ``controller.<setting>``), then
    :func:`apply_params` the gains of ``params`` (naming ``params.<gain>``); an unknown name in ``params``
    is a TypeError naming it (:func:`unknown_gains`).
    """
    from rmfac.model.scenario import Controller

    if controller is None:
        controller = Controller()
    elif not isinstance(controller, Controller):
        raise TypeError(f"controller: got {brief(controller)}, expected an rmfac.Controller or None")
    unknown_gains(params or {})
    spec = copy.deepcopy(controller)
    own_l = spec.l is not None            # else the block's l1..l8 default to the registry's
    spec.validate(n_agents, n, m, warn=False)
    spec = apply_params(spec, params or {}, n_agents, n, m, warn, stacklevel=5)
    defaults = {**gain_params(spec.gains()), **({} if own_l else {k: v for k, v in GAIN_DEFAULTS.items()
                                                                  if k in OBSERVER})}
    return spec, defaults


def _controller_system(spec, defaults, n, m, params, name, guard, inputs, u_init, local=None, u_only=False):
    """The python-control system of a controller block (:func:`resilient_controller`, :func:`agent_controller`):
    its default ``params`` are ``defaults`` with ``params`` over them; ``u_only``: the outputs ``u[j]`` only."""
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
    upd, out = _StepFunction(step, 1), _StepFunction(step, 0, m if u_only else None)
    sys = ct.nlsys(upd, out, inputs=inputs, outputs=outputs[:m] if u_only else outputs, states=lay.labels, dt=True,
                   name=name, params=defaults)
    form_kw = {"estimator": spec.estimator, "Ly": spec.Ly, "Lu": spec.Lu}
    sys.x0 = lay.pack(kernel.initial_state(_gains(params, spec.phi0, spec.matrix_norm, **form_kw), u_init))
    return sys


def resilient_controller(n, m, controller=None, params=None, name=None, guard=False, warn=True, outputs="all"):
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
        ``eps1``, ``eps2``, ``hold_decay``, ``du_limit``; :mod:`rmfac.model.gains`): the system's
        default ``params``. ``eta`` may be a list eta_1 .. eta_{Ly+Lu}, ``du_limit`` a list of one
        limit per input component. This block has no DoS hold (its input is chi already):
        ``hold_decay`` is accepted and not read; it acts in :func:`agent_controller` and
        :func:`dos_observer`.
    name : str, optional
    guard : bool
        Replace non-finite outputs by +-1e300 (used by the engines so that a
        diverging run reaches the plant instead of poisoning the interconnection).
    warn : bool
        Warn (:class:`rmfac.errors.GainRangeWarning`) about gains outside the
        theorem's intervals (the closed loop of a scenario passes False: the
        scenario has warned already).
    outputs : {"all", "u"}
        ``"u"``: the outputs ``u[j]`` only, a plain chi -> u block for ``control.series``,
        ``control.feedback`` and ``plant * ctrl`` (SISO for n = m = 1 with the neighbourhood
        estimator; for one agent pinned to the leader with g = 1, chi is the tracking error
        e = yref - y, so ``control.feedback(plant * ctrl, 1)`` closes the single-agent loop).

    Returns
    -------
    control.NonlinearIOSystem
        With an extra attribute ``x0`` (the initial state vector).

    Raises
    ------
    ValueError
        An ``outputs`` other than ``"all"`` and ``"u"``.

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
    if not isinstance(outputs, str) or outputs not in ("all", "u"):
        raise ValueError(f"outputs: got {brief(outputs)}, expected \"all\" or \"u\"")
    spec, defaults = controller_spec(controller, params, 1, n, m, warn)
    inputs = names("chi", n) + (names("y", n) if spec.estimator == "output" else [])
    return _controller_system(spec, defaults, n, m, params, name, guard, inputs, spec.u_init[0],
                              u_only=outputs == "u")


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
def _hold_block(chi_prev, u, hold, decay, out):
    n = out.shape[0]
    hold_lane(chi_prev.reshape((1, n, 1)), 0, u[:n].reshape((1, n, 1)), u[n:2 * n].reshape((1, n, 1)), hold,
              np.full(1, decay), out.reshape((1, n, 1)), 1)


class _HoldFunction:
    """chi = H xa + hold_decay (I - H) chi(k-1) of :func:`dos_observer` (update and output); the decay
    is the ``params`` entry ``hold_decay`` (checked once per value: a number in [0, 1])."""

    def __init__(self, n, hold):
        self.n, self.hold, self.empty = n, bool(hold), np.zeros(n)
        self.checked = {1.0}

    def decay(self, p):
        v = (p or {}).get("hold_decay", 1.0)
        try:
            known = v in self.checked
        except TypeError:           # unhashable: an array or a list
            known = False
        if not known:
            from rmfac._checks import check_interval

            v = check_interval(v, "params.hold_decay", GAINS["hold_decay"].accepted)
            gains_mod.warn_outside_theorem({"hold_decay": v}, "params", stacklevel=4)
            if len(self.checked) < 16:
                self.checked.add(v)
        return float(v)

    def __call__(self, t, x, u, p):
        out = np.empty(self.n)
        _hold_block(np.ascontiguousarray(x, dtype=np.float64) if self.hold else self.empty,
                    np.ascontiguousarray(u, dtype=np.float64), self.hold, self.decay(p) if self.hold else 1.0, out)
        return out


def dos_observer(n, hold=True, name=None, hold_decay=1.0):
    """The DoS compensation observer chi(k) = H xa + hold_decay (I - H) chi(k-1)
    (eq4 as a hold; hold_decay = 1: the paper's hold). Its initial state
    chi(-1) = 0 is the zero vector.

    Parameters
    ----------
    n : int
        The number of components of the error.
    hold : bool
        True (default): the hold above, with state ``chi_prev[c]``; False: chi = H xa
        (no state), the ``mfac`` baseline.
    name : str, optional
        The system's name.
    hold_decay : float in [0, 1]
        The hold decay (docs/algorithm.rst, "Remedies"): the system's default ``params``
        entry ``hold_decay``, which ``input_output_response(..., params=...)`` can
        override. Default 1: the paper's hold.

    Returns
    -------
    control.NonlinearIOSystem
        dt=True; inputs ``xa[c]`` (the measured error) then ``h[c]`` (1 received,
        0 jammed); outputs ``chi[c]``.

    Raises
    ------
    rmfac.errors.ScenarioError
        A ``hold_decay`` outside [0, 1] (a ValueError), named ``params.hold_decay``.

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> obs = dos_observer(1, name="dos0")
    >>> U = np.array([[1.0, 2.0, 3.0], [1.0, 0.0, 1.0]])   # xa, then h
    >>> np.asarray(ct.input_output_response(obs, np.arange(3), U).outputs).ravel()
    array([1., 1., 3.])

    With the hold decay 0.5 a jammed component keeps half of its last value:

    >>> import warnings
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore")           # outside the theorem's {1}: a warning
    ...     out = ct.input_output_response(obs, np.arange(3), U, params={"hold_decay": 0.5}).outputs
    >>> np.asarray(out).ravel()
    array([1. , 0.5, 3. ])
    """
    import control as ct

    inputs = names("xa", n) + names("h", n)
    chi = _HoldFunction(n, hold)
    if hold:
        chi.decay({"hold_decay": hold_decay})         # checked (and warned about) when built
        return ct.nlsys(chi, chi, inputs=inputs, outputs=names("chi", n), states=names("chi_prev", n),
                        dt=True, name=name, params={"hold_decay": float(hold_decay)})
    return picklable(ct.nlsys(None, chi, inputs=inputs, outputs=names("chi", n), dt=True, name=name))


def _fdi_functions(delta, n, agent):
    """(memory size, initial memory, delta(k, y, mem), record(k, y, mem) or None) of an FDI model or a callable."""
    from rmfac.model.attacks import FDI

    if delta is None:
        delta = FDI()
    if not isinstance(delta, FDI):
        return 0, np.zeros(0), _UserDelta(delta), None
    fdi, i = delta, int(agent)
    size = fdi.memory_size(n)
    return (size, np.asarray(fdi.initial_memory(n), dtype=float), _ModelDelta(fdi, i, "delta_agent"),
            _ModelDelta(fdi, i, "record") if size else None)


class _UserDelta:
    """delta(k, y, mem) of a user's callable delta(k, y)."""

    def __init__(self, delta):
        self.delta = delta

    def __call__(self, k, y, mem):
        return self.delta(k, y)


class _ModelDelta:
    """delta(k, y, mem) (``method="delta_agent"``) or the memory update (``"record"``) of agent ``i``'s
    entries of an FDI model."""

    def __init__(self, fdi, i, method):
        self.fdi, self.i, self.method = fdi, i, method

    def __call__(self, k, y, mem):
        return getattr(self.fdi, self.method)(k, self.i, y, mem)


class _ChannelOut:
    """[y + delta, delta]: the output of :func:`fdi_channel`."""

    def __init__(self, dfun, n, name):
        self.dfun, self.n, self.name = dfun, n, name

    def __call__(self, t, x, u, p):
        dl = user_array(self.dfun(int(round(t)), u, x), (self.n,),
                        f"fdi{' ' + self.name if self.name else ''}: delta(k, y) at step k = {t:g}")
        return np.concatenate([u + dl, dl])


class _ChannelUpdate:
    """The memory update of :func:`fdi_channel` (models with memory)."""

    def __init__(self, record):
        self.record = record

    def __call__(self, t, x, u, p):
        return np.asarray(self.record(int(round(t)), u, x), dtype=float)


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
    out = _ChannelOut(dfun, n, name)
    if size == 0:
        return picklable(ct.nlsys(None, out, inputs=names("y", n), outputs=outputs, dt=True, name=name))
    sys = ct.nlsys(_ChannelUpdate(record), out, inputs=names("y", n), outputs=outputs, states=names("mem", size),
                   dt=True, name=name)
    sys.x0 = mem0
    return sys


@jit
def _neighborhood_block(nbrs, g, u, leader, out):
    N, n = out.shape
    y = u[:N * n].reshape((N, n))
    y0 = u[N * n:(N + 1) * n] if leader else u[:n]
    neighborhood_lane(nbrs[0], nbrs[1], nbrs[2], g, y.reshape((N, n, 1)), y0.reshape((n, 1)), leader,
                      out.reshape((N, n, 1)), 1)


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
    outputs = [s for i in range(N) for s in names(f"xi{i}", n)]
    return picklable(ct.nlsys(None, _NeighborhoodOut(nbrs, g, leader, N, n), inputs=inputs, outputs=outputs,
                              dt=True, name=name))


class _NeighborhoodOut:
    """The output of :func:`neighborhood_block`."""

    def __init__(self, nbrs, g, leader, N, n):
        self.nbrs, self.g, self.leader, self.N, self.n = nbrs, g, leader, N, n

    def __call__(self, t, x, u, p):
        xi = np.empty((self.N, self.n))
        _neighborhood_block(self.nbrs, self.g, np.ascontiguousarray(u, dtype=np.float64), self.leader, xi)
        return xi.reshape(-1)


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
    blk = _AgentBlock(plant, n, dfun, record, name, guard, limit, progress, steps,
                      not isinstance(plant, ct.StateSpace))      # a StateSpace warns about (and ignores) params
    outputs = names("y", n) + names("yt", n) + names("delta", n) + (["alive"] if guard else [])
    sys = ct.nlsys(_AgentFunction(blk, "update"), _AgentFunction(blk, "output"), inputs=plant.input_labels,
                   outputs=outputs, states=list(plant.state_labels) + names("mem", size), dt=True, name=name,
                   params=plant.params)
    nx = plant.nstates
    sys.x0 = np.concatenate([np.zeros(nx) if x0 is None else np.asarray(x0, dtype=float).reshape(nx), mem0])
    return sys


class _AgentBlock:
    """The functions of :func:`attacked_agent`: [y, yt, delta(, alive)] of the state (cached by (t, x): the
    outputs are computed once per step) and the update (the plant's, then the FDI memory's). Pickled with
    the plant as :func:`rmfac.model.plants.portable_dumps` bytes (python-control's own lambdas rebuilt)."""

    def __init__(self, plant, n, dfun, record, name, guard, limit, progress, steps, own_params):
        self.plant, self.n, self.dfun, self.record, self.name = plant, n, dfun, record, name
        self.guard, self.limit, self.progress, self.steps, self.own_params = guard, limit, progress, steps, own_params
        self.nx, self.zero_u = plant.nstates, np.zeros(plant.ninputs)
        self.params = self.snapshot = None
        self.cache = {}

    def __getstate__(self):
        state = dict(self.__dict__, params=None, snapshot=None, cache={})
        state["plant"] = portable_dumps(self.plant, f"the plant block {self.name or ''}".rstrip(), [self.plant])
        return state

    def __setstate__(self, state):
        import pickle

        self.__dict__.update(state, plant=pickle.loads(state["plant"]))

    def measure(self, t, x, p):
        """[y, yt, delta(, alive)] at (t, x) (cached: read-only to the caller)."""
        if not _unchanged(p, self.params, self.snapshot):
            self.params, self.snapshot = p, copy.deepcopy(p)
            self.cache.clear()
        n, nx = self.n, self.nx
        x = _floats(x)
        key = (t, x.tobytes())
        v = self.cache.get(key)
        if v is None:
            y = np.asarray(self.plant.output(t, x[:nx], self.zero_u, p if self.own_params else None),
                           dtype=np.float64).reshape(-1)
            v = np.zeros(3 * n + int(self.guard))
            if not self.guard or _alive(np.ascontiguousarray(x), np.ascontiguousarray(y), self.limit):
                d = user_array(self.dfun(int(round(t)), y, x[nx:]), (n,),
                               f"fdi of {self.name or 'an agent'}: delta(k, y) at step k = {t:g}")
                v[:n], v[n:2 * n], v[2 * n:3 * n] = y, y + d, d
                v[3 * n:] = 1.0
            if len(self.cache) >= 4:
                self.cache.clear()
            self.cache[key] = v
        return v

    def output(self, t, x, u, p):
        return self.measure(t, x, p).copy()

    def update(self, t, x, u, p):
        if self.progress is not None and t < self.steps:
            self.progress(int(t) + 1, self.steps)
        x = _floats(x)
        nx = self.nx
        xp = np.asarray(self.plant.dynamics(t, x[:nx], u, p if self.own_params else None), dtype=float).reshape(-1)
        if self.record is None:
            return xp
        return np.concatenate([xp, np.asarray(self.record(int(round(t)), self.measure(t, x, p)[:self.n], x[nx:]),
                                              dtype=float)])


class _AgentFunction:
    """The update (``which="update"``) or output function of an :func:`attacked_agent` block."""

    def __init__(self, blk, which):
        self.blk, self.which = blk, which

    def __call__(self, t, x, u, p):
        return getattr(self.blk, self.which)(t, x, u, p)
