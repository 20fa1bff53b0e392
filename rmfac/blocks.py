"""python-control blocks: factories returning ``control.NonlinearIOSystem``
objects (dt=True) with named signals. Each calls the one kernel
(:mod:`rmfac.kernel`); output functions are pure.

- :func:`resilient_controller`: PPJM estimator + reset + control law, with the
  observer group for scheme ``resilient`` (ALGORITHM.md steps 5-10). Input
  ``chi[c]``; outputs ``u[j]``, ``phi[p*m+q]``, ``reset`` and, for
  ``resilient``, ``chi_hat[c]``, ``chi_tilde[c]``, ``theta_hat[c]``,
  ``d_hat[c]``, ``delta_hat[c]``. Gains are ``params`` (``eta``, ``rho``,
  ``lambda``, ``mu``, ``l1``..``l8``, ``eps1``, ``eps2``), so
  ``input_output_response(..., params=...)`` can override them.
- :func:`dos_observer`: the DoS compensation observer (step 4). Inputs
  ``xa[c]``, ``h[c]``; output ``chi[c]``.
- :func:`fdi_channel`: y -> y + delta(k, y). Inputs ``y[c]``; outputs ``yt[c]``.
- :func:`neighborhood_block`: the graph's neighborhood errors. Inputs
  ``y{j}[c]`` for every agent j (and ``yref[c]`` with a leader); outputs
  ``xi{i}[c]``.

Examples
--------
A controller alone, driven by a constant chi = 1 (n = m = 1, scheme mfac):

>>> import numpy as np, control as ct
>>> from rmfac.blocks import resilient_controller
>>> ctrl = resilient_controller(1, 1, scheme="mfac", name="ctrl0")
>>> ctrl.input_labels, ctrl.output_labels
(['chi[0]'], ['u[0]', 'phi[0]', 'reset'])
>>> resp = ct.input_output_response(ctrl, np.arange(2), np.ones((1, 2)))
>>> np.asarray(resp.outputs[0])     # u(0) = 0 + 0.1 * 1 / 2, then chi is unchanged
array([0.05, 0.1 ])
"""
from __future__ import annotations

import control as ct
import numpy as np

from . import kernel
from .plants import names

GAIN_DEFAULTS = {"eta": 0.1, "rho": 0.1, "lambda": 1.0, "mu": 1.0, "eps1": 1e-5, "eps2": 1e-5,
                 **{f"l{j}": 0.0 for j in range(1, 9)}}


def gain_params(gains: kernel.Gains) -> dict:
    """The python-control ``params`` dict of a :class:`~rmfac.kernel.Gains`."""
    l = np.asarray(gains.l, dtype=float)  # noqa: E741
    p = {"eta": float(gains.eta), "rho": float(gains.rho), "lambda": float(gains.lam), "mu": float(gains.mu),
         "eps1": float(gains.eps1), "eps2": float(gains.eps2)}
    p.update({f"l{j + 1}": float(l[j]) for j in range(8)})
    return p


def _gains(params, phi0, matrix_norm):
    p = {**GAIN_DEFAULTS, **(params or {})}
    return kernel.Gains(eta=p["eta"], rho=p["rho"], lam=p["lambda"], mu=p["mu"],
                        l=np.array([p[f"l{j}"] for j in range(1, 9)], dtype=float), phi0=phi0,
                        eps1=p["eps1"], eps2=p["eps2"], matrix_norm=matrix_norm)


class _Layout:
    """Packing of :class:`kernel.State` into a flat python-control state vector."""

    def __init__(self, n, m, observers):
        sizes = [("u", m), ("du", m), ("phi", n * m), ("chi", n)]
        if observers:
            sizes += [("chih", n), ("thh", n), ("dh", n), ("deh", n)]
        self.n, self.m, self.sizes = n, m, sizes
        self.size = sum(s for _, s in sizes)
        self.labels = [f"{nm}[{j}]" for nm, s in sizes for j in range(s)]

    def pack(self, st: kernel.State):
        return np.concatenate([np.asarray(getattr(st, nm), dtype=float).reshape(-1) for nm, _ in self.sizes])

    def unpack(self, x):
        parts, i = {}, 0
        for nm, s in self.sizes:
            parts[nm] = x[i:i + s]
            i += s
        parts["phi"] = parts["phi"].reshape(self.n, self.m)
        zero = np.zeros(self.n)
        for nm in ("chih", "thh", "dh", "deh"):
            parts.setdefault(nm, zero)
        return kernel.State(**parts)


def resilient_controller(n, m, scheme="resilient", params=None, phi0=None, u_init=None, matrix_norm="2",
                         name=None, guard=False):
    """The controller of one agent as a python-control system.

    Parameters
    ----------
    n, m : int
        Output and input sizes (the PPJM is n x m).
    scheme : {"resilient", "mfac", "dos-compensation"}
    params : dict, optional
        Default gains (``eta``, ``rho``, ``lambda``, ``mu``, ``l1``..``l8``,
        ``eps1``, ``eps2``); missing ones take :data:`GAIN_DEFAULTS`.
    phi0 : array_like (n, m), optional
        Initial PPJM and reset value; default -I.
    u_init : array_like (m,), optional
        u(-1); default 0. It is also the initial state (``X0``) the system
        carries in its :attr:`x0` attribute.
    matrix_norm : {"2", "fro"}
    name : str, optional
    guard : bool
        Replace non-finite outputs by +-1e300 (used by the engines so that a
        diverging run reaches the plant instead of poisoning the interconnection).

    Returns
    -------
    control.NonlinearIOSystem
        With an extra attribute ``x0`` (the initial state vector).
    """
    if scheme not in kernel.SCHEMES:
        raise ValueError(f"scheme: got {scheme!r}, expected one of {kernel.SCHEMES}")
    if matrix_norm not in kernel.MATRIX_NORMS:
        raise ValueError(f"matrix_norm: got {matrix_norm!r}, expected one of {kernel.MATRIX_NORMS}")
    unknown = set(params or {}) - set(GAIN_DEFAULTS)
    if unknown:
        raise TypeError(f"params: unknown gains {sorted(unknown)} (expected names from {sorted(GAIN_DEFAULTS)})")
    phi0 = -np.eye(n, m) if phi0 is None else np.asarray(phi0, dtype=float)
    if phi0.shape != (n, m):
        raise ValueError(f"phi0: expected shape {(n, m)}, got {phi0.shape}")
    observers = scheme == "resilient"
    lay = _Layout(n, m, observers)

    def run(t, x, u, p):
        gains = _gains(p, phi0, matrix_norm)
        return kernel.controller_step(lay.unpack(x), u, gains, scheme)

    def upd(t, x, u, p):
        return lay.pack(run(t, x, u, p)[0])

    obs_names = ("chi_hat", "chi_tilde", "theta_hat", "d_hat", "delta_hat")

    def out(t, x, u, p):
        o = run(t, x, u, p)[1]
        parts = [o.u, o.phi.reshape(-1), [float(o.reset)]]
        if observers:
            parts += [getattr(o, nm) for nm in obs_names]
        y = np.concatenate([np.asarray(v, dtype=float).reshape(-1) for v in parts])
        return np.nan_to_num(y, nan=1e300, posinf=1e300, neginf=-1e300) if guard else y

    outputs = names("u", m) + names("phi", n * m) + ["reset"]
    if observers:
        for nm in obs_names:
            outputs += names(nm, n)
    sys = ct.nlsys(upd, out, inputs=names("chi", n), outputs=outputs, states=lay.labels, dt=True,
                   name=name, params={**GAIN_DEFAULTS, **(params or {})})
    u0 = np.zeros(m) if u_init is None else np.asarray(u_init, dtype=float).reshape(m)
    sys.x0 = lay.pack(kernel.initial_state(_gains(params, phi0, matrix_norm), u0))
    return sys


def dos_observer(n, hold=True, name=None):
    """The DoS compensation observer chi(k) = H xa + (I - H) chi(k-1) (eq4 as a
    hold). ``hold=False`` gives chi = H xa (no state), the ``mfac`` baseline.
    Its initial state chi(-1) = 0 is the zero vector.

    >>> import numpy as np, control as ct
    >>> obs = dos_observer(1, name="dos0")
    >>> U = np.array([[1.0, 2.0, 3.0], [1.0, 0.0, 1.0]])   # xa, then h
    >>> np.asarray(ct.input_output_response(obs, np.arange(3), U).outputs).ravel()
    array([1., 1., 3.])
    """
    inputs = names("xa", n) + names("h", n)

    def chi(t, x, u, p):
        return kernel.dos_compensate(x, u[:n], u[n:], hold=hold)

    if hold:
        return ct.nlsys(chi, chi, inputs=inputs, outputs=names("chi", n), states=names("chi_prev", n),
                        dt=True, name=name)
    return ct.nlsys(None, chi, inputs=inputs, outputs=names("chi", n), dt=True, name=name)


def fdi_channel(delta, n, name=None):
    """The FDI channel of one agent: yt = y + delta(k, y); ``delta`` maps
    (k, y (n,)) to (n,) (for example ``PaperFDI().for_agent(i)``)."""
    return ct.nlsys(None, lambda t, x, u, p: u + np.asarray(delta(t, u), dtype=float).reshape(n),
                    inputs=names("y", n), outputs=names("yt", n), dt=True, name=name)


def neighborhood_block(graph, n, name=None):
    """The neighborhood errors of every agent from the agents' outputs (and the
    leader's reference when some agent is pinned), ALGORITHM.md step 2."""
    N = graph.n_agents
    a, g = graph.adjacency, graph.pinning
    leader = not graph.leaderless
    inputs = [s for j in range(N) for s in names(f"y{j}", n)] + (names("yref", n) if leader else [])

    def out(t, x, u, p):
        y = u[:N * n].reshape(N, n)
        y0 = u[N * n:] if leader else None
        return kernel.neighborhood_error(a, g, y, y0).reshape(-1)

    outputs = [s for i in range(N) for s in names(f"xi{i}", n)]
    return ct.nlsys(None, out, inputs=inputs, outputs=outputs, dt=True, name=name)
