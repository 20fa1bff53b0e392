"""The step kernel: shared/spec/ALGORITHM.md steps 4-10, written once.

Every function here is pure and works over arbitrary leading batch axes
(scenario, agent, ...): a vector quantity has shape ``(..., n)``, the PPJM
``(..., n, m)``, a scalar gain ``(...)`` (or anything that broadcasts to it).
Both drivers (the python-control blocks and the batched engine) call these
functions; no other module repeats the algebra.

Examples
--------
One step of a single agent (n = m = 1) from the default initial values:

>>> import numpy as np
>>> from rmfac import kernel
>>> gains = kernel.Gains(eta=0.1, rho=0.1, lam=1.0, mu=1.0, l=np.zeros(8),
...                      phi0=-np.eye(1))
>>> state = kernel.initial_state(gains, u_init=np.zeros(1))
>>> chi = kernel.dos_compensate(state.chi, xa=np.array([2.0]), h=np.ones(1),
...                             hold=True)
>>> new, out = kernel.controller_step(state, chi, gains, scheme="mfac")
>>> float(out.u[0])        # u = 0 - 0.1 * (-1) * 2 / (1 + 1)
0.1
>>> bool(out.reset)        # |du(-1)| = 0 < eps2: the reset fires at k = 0
True
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

SCHEMES = ("resilient", "mfac", "dos-compensation")
MATRIX_NORMS = ("2", "fro")


class Gains(NamedTuple):
    """Controller parameters (ALGORITHM.md notation).

    Scalars may be arrays that broadcast against the leading batch axes;
    ``l`` has shape ``(..., 8)`` holding l1..l8; ``phi0`` is ``(..., n, m)``.
    """

    eta: object
    rho: object
    lam: object
    mu: object
    l: object  # noqa: E741  (the paper's name)
    phi0: object
    eps1: object = 1e-5
    eps2: object = 1e-5
    matrix_norm: str = "2"


class State(NamedTuple):
    """What the controller of an agent stores between steps.

    ``u``, ``du``, ``phi``, ``chi`` are u(k-1), du(k-1), Phi(k-1), chi(k-1);
    ``chih``, ``thh``, ``dh``, ``deh`` are the observer values to be used at
    step k (hats of chi, theta, d and delta).
    """

    u: np.ndarray
    du: np.ndarray
    phi: np.ndarray
    chi: np.ndarray
    chih: np.ndarray
    thh: np.ndarray
    dh: np.ndarray
    deh: np.ndarray


class StepOutput(NamedTuple):
    """What one controller step produces at step k (recorded by the drivers)."""

    u: np.ndarray       # u(k)
    phi: np.ndarray     # Phi(k) after the reset test
    reset: np.ndarray   # bool, whether the reset fired
    chi_hat: np.ndarray
    chi_tilde: np.ndarray
    theta_hat: np.ndarray
    d_hat: np.ndarray
    delta_hat: np.ndarray


def _s(x):
    """A scalar gain as an array with two trailing unit axes ready."""
    return np.asarray(x, dtype=float)


def initial_state(gains: Gains, u_init, batch_shape=()) -> State:
    """The state before step 0: u(-1) = u_init, du(-1) = 0, Phi(-1) = Phi0,
    chi(-1) = 0 and all observer hats 0.

    ``u_init`` has shape ``(..., m)``; the result broadcasts ``batch_shape``
    with the shapes of ``u_init`` and ``gains.phi0``.
    """
    phi0 = np.asarray(gains.phi0, dtype=float)
    n, m = phi0.shape[-2:]
    u_init = np.asarray(u_init, dtype=float)
    lead = np.broadcast_shapes(tuple(batch_shape), u_init.shape[:-1], phi0.shape[:-2])
    zn = np.zeros(lead + (n,))
    return State(
        u=np.broadcast_to(u_init, lead + (m,)).copy(),
        du=np.zeros(lead + (m,)),
        phi=np.broadcast_to(phi0, lead + (n, m)).copy(),
        chi=zn.copy(), chih=zn.copy(), thh=zn.copy(), dh=zn.copy(), deh=zn.copy(),
    )


def matrix_norm(phi, kind: str = "2"):
    """||Phi|| over the last two axes: the 2-norm (largest singular value) or
    the Frobenius norm. Non-finite matrices give NaN instead of an exception.

    >>> import numpy as np
    >>> float(matrix_norm(np.array([[3.0, 0.0], [0.0, -4.0]])))
    4.0
    >>> float(matrix_norm(np.array([[3.0, 0.0], [0.0, -4.0]]), "fro"))
    5.0
    """
    phi = np.asarray(phi, dtype=float)
    if kind == "fro":
        return np.sqrt(np.sum(phi * phi, axis=(-2, -1)))
    if kind != "2":
        raise ValueError(f"matrix_norm: got {kind!r}, expected one of {MATRIX_NORMS}")
    finite = np.all(np.isfinite(phi), axis=(-2, -1))
    if np.all(finite):
        return np.linalg.norm(phi, ord=2, axis=(-2, -1))
    safe = np.where(finite[..., None, None], phi, 0.0)
    return np.where(finite, np.linalg.norm(safe, ord=2, axis=(-2, -1)), np.nan)


def neighborhood_error(adjacency, pinning, y, y0=None):
    """xi_i = sum_j a_ij (y_j - y_i) + g_i (y0 - y_i) (ALGORITHM.md step 2).

    ``y`` has shape ``(..., N, n)``; ``y0`` ``(..., n)`` or None (leaderless).

    >>> import numpy as np
    >>> A = np.array([[0.0, 1.0], [0.0, 0.0]]); g = np.array([0.0, 1.0])
    >>> neighborhood_error(A, g, np.array([[1.0], [3.0]]), np.array([5.0]))
    array([[2.],
           [2.]])
    """
    a = np.asarray(adjacency, dtype=float)
    g = np.asarray(pinning, dtype=float)
    y = np.asarray(y, dtype=float)
    xi = np.einsum("ij,...jc->...ic", a, y) - a.sum(axis=1)[:, None] * y
    if y0 is not None and np.any(g != 0):
        xi = xi + g[:, None] * (np.asarray(y0, dtype=float)[..., None, :] - y)
    return xi


def dos_compensate(chi_prev, xa, h, hold: bool):
    """Step 4: chi(k) = H xa + (I - H) chi(k-1) with the hold (``hold=True``),
    or chi(k) = H xa without compensation (the ``mfac`` baseline).

    ``h`` holds the per-component flags (1 received, 0 jammed).
    """
    h = np.asarray(h, dtype=float)
    received = h * np.asarray(xa, dtype=float)
    if not hold:
        return received
    return received + (1.0 - h) * np.asarray(chi_prev, dtype=float)


def estimate_phi(phi_prev, dchi, v, gains: Gains):
    """Steps 5-6: the PPJM update (eq10) and the reset rule (eq11).

    Returns ``(phi, reset)``; ``v`` is du(k-1) and ``dchi`` chi(k) - chi(k-1).
    """
    rho = _s(gains.rho)[..., None, None]
    lam = _s(gains.lam)
    vv = np.sum(v * v, axis=-1)
    resid = dchi - np.einsum("...nm,...m->...n", phi_prev, v)
    phi = phi_prev + rho * resid[..., :, None] * v[..., None, :] / (lam + vv)[..., None, None]
    phi0 = np.asarray(gains.phi0, dtype=float)
    sign_flip = np.any((phi0 != 0) & (np.sign(phi) != np.sign(phi0)), axis=(-2, -1))
    reset = (
        (matrix_norm(phi, gains.matrix_norm) < _s(gains.eps1))
        | (np.sqrt(vv) < _s(gains.eps2))
        | sign_flip
    )
    phi = np.where(reset[..., None, None], phi0, phi)
    return phi, reset


def controller_step(state: State, chi, gains: Gains, scheme: str = "resilient"):
    """Steps 5-10 for one step k, given chi(k) from :func:`dos_compensate`.

    Returns ``(next_state, output)``. For the baselines (``mfac``,
    ``dos-compensation``) there are no observers: the control law uses chi(k)
    in place of the bracket and the observer fields stay zero.
    """
    if scheme not in SCHEMES:
        raise ValueError(f"scheme: got {scheme!r}, expected one of {SCHEMES}")
    chi = np.asarray(chi, dtype=float)
    phi, reset = estimate_phi(state.phi, chi - state.chi, state.du, gains)
    nrm = matrix_norm(phi, gains.matrix_norm)
    eta = _s(gains.eta)[..., None]
    mu = _s(gains.mu)
    if scheme == "resilient":
        l = np.asarray(gains.l, dtype=float)  # noqa: E741
        l1, l2, l3, l4, l5, l6, l7, l8 = (l[..., j, None] for j in range(8))
        chit = chi - state.chih
        bracket = state.chih + l3 * chit + l1 * state.deh + l2 * state.dh
    else:
        chit = np.zeros_like(chi)
        bracket = chi
    step = np.einsum("...nm,...n->...m", phi, bracket) / (mu + nrm * nrm)[..., None]
    u = state.u - eta * step
    du = u - state.u
    if scheme == "resilient":
        p = np.einsum("...nm,...m->...n", phi, du) + state.thh
        chih = state.chih + p + l1 * state.deh + l2 * state.dh + l3 * chit
        thh = state.thh + l4 * state.dh + l5 * state.deh + l6 * chit
        dh = state.dh + l7 * p
        deh = state.deh + l8 * p
    else:
        chih, thh, dh, deh = state.chih, state.thh, state.dh, state.deh
    out = StepOutput(u=u, phi=phi, reset=reset, chi_hat=state.chih, chi_tilde=chit,
                     theta_hat=state.thh, d_hat=state.dh, delta_hat=state.deh)
    nxt = State(u=u, du=du, phi=phi, chi=chi, chih=chih, thh=thh, dh=dh, deh=deh)
    return nxt, out


def step(state: State, xa, h, gains: Gains, scheme: str = "resilient"):
    """Steps 4-10: DoS compensation, then the controller.

    Returns ``(next_state, output, chi)``.
    """
    chi = dos_compensate(state.chi, xa, h, hold=(scheme != "mfac"))
    nxt, out = controller_step(state, chi, gains, scheme)
    return nxt, out, chi
