"""The step kernel: the algorithm's steps 2 and 4-10 (neighbourhood error, DoS hold, PPJM estimate,
reset, control law, observers), written once.

The algebra lives in small compiled (numba) functions, the *lanes*, that work on one
agent of a block of W variants at once (the variant axis innermost, so that the
compiler vectorises across variants; one variant is a block of W = 1):
:func:`controller_lane` (steps 5-10), :func:`hold_lane` (step 4),
:func:`neighborhood_lane` (step 2) and :func:`singular_extremes` (the norms).
Everything else calls them:

- the NumPy-level functions below (:func:`controller_step`, :func:`step`,
  :func:`dos_compensate`, :func:`neighborhood_error`, :func:`matrix_norm`),
  pure and over arbitrary leading batch axes (scenario, agent, ...), used by
  the python-control blocks and the tests;
- the batched engine (:mod:`rmfac.batch`), which calls the lane functions
  from its compiled loops.

A vector quantity has shape ``(..., n)``, the PPJM ``(..., n, m)``, a scalar
gain ``(...)`` (or anything that broadcasts to it), ``l`` ``(..., 8)``.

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

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from . import _jitcache

_jitcache.refresh()

SCHEMES = ("resilient", "mfac", "dos-compensation")
MATRIX_NORMS = ("2", "fro")
ESTIMATORS = ("neighborhood", "output")   # MFAC_FAMILY: what the PPJM explains (chi or the agent's own y)
FORMS = ("cfdl", "pfdl", "ffdl")
SCHEME_CODE = {s: j for j, s in enumerate(SCHEMES)}      # resilient 0, mfac 1, dos-compensation 2
NORM_CODE = {s: j for j, s in enumerate(MATRIX_NORMS)}   # "2" 0, "fro" 1

jit = nb.njit(cache=True, nogil=True)
lane = nb.njit(cache=True, nogil=True, inline="always")
# The batched engine's loops: compiled without numba's reference counting (``_nrt=False``), which
# would otherwise cost most of a step (an atomic update per array per lane call); they allocate
# nothing, every buffer comes from the caller.
hot = nb.njit(cache=True, nogil=True, _nrt=False)
hot_parallel = nb.njit(cache=True, parallel=True, _nrt=False)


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
    estimator: str = "neighborhood"
    Ly: int = 0
    Lu: int = 1


class State(NamedTuple):
    """What the controller of an agent stores between steps.

    ``u``, ``du``, ``phi``, ``chi`` are u(k-1), du(k-1), Phi(k-1), chi(k-1);
    ``chih``, ``thh``, ``dh``, ``deh`` are the observer values to be used at
    step k (hats of chi, theta, d and delta). For the PFDL/FFDL forms
    (MFAC_FAMILY) ``phi`` is ``(..., n, n Ly + m Lu)`` and three more fields
    hold the older increments: ``du_past`` du(k-2) .. du(k-Lu) ``(..., Lu-1, m)``,
    ``dy`` dy(k-1) .. dy(k-Ly) ``(..., Ly, n)`` and ``y_prev`` the measured output
    y(k-1) ``(..., n)`` (NaN before step 0: "not measured yet", so that y(-1) = y(0)).
    They may be None for CFDL with the neighbourhood estimator (the paper's scheme).
    """

    u: np.ndarray
    du: np.ndarray
    phi: np.ndarray
    chi: np.ndarray
    chih: np.ndarray
    thh: np.ndarray
    dh: np.ndarray
    deh: np.ndarray
    du_past: np.ndarray | None = None
    dy: np.ndarray | None = None
    y_prev: np.ndarray | None = None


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


# ============================================================================ compiled lanes
#
# The lanes work on a *block* of W variants at once: every state array carries a trailing
# variant axis of length W (innermost and contiguous), and every statement is a loop over the
# W variants in the same order of operations as for one variant, so that the compiler can
# vectorise across variants and a variant's figures do not depend on the block it runs in
# (tests/test_lanes.py). One variant is a block of W = 1 (the python-control blocks, the
# NumPy-level API below). The lanes index the arrays in place (``c.u[i, q, v]``): a view made
# inside a compiled loop costs a reference-count update on every call.

class Ctl(NamedTuple):
    """The controller states of the N agents of a block of W variants (:class:`State`, agent
    axis first, variant axis last): u(k-1), du(k-1) ``(N, m, W)``, du(k-2)..du(k-Lu)
    ``(N, Lu-1, m, W)``, dy(k-1)..dy(k-Ly) ``(N, Ly, n, W)``, y(k-1), Phi(k-1) ``(N, n, L, W)``,
    chi(k-1) and the observer hats used at step k ``(N, n, W)``. The batched engine stores
    the blocks along a leading axis."""

    u: np.ndarray
    du: np.ndarray
    du_past: np.ndarray
    dy: np.ndarray
    y_prev: np.ndarray
    phi: np.ndarray
    chi_prev: np.ndarray
    chih: np.ndarray
    thh: np.ndarray
    dh: np.ndarray
    deh: np.ndarray


class Params(NamedTuple):
    """The gains of a block of W variants: ``eta`` (Ly+Lu, W), ``rho`` .. ``eps2`` (W,), ``l`` (8, W),
    ``phi0`` (n, L, W)."""

    eta: np.ndarray
    rho: np.ndarray
    lam: np.ndarray
    mu: np.ndarray
    l: np.ndarray  # noqa: E741
    phi0: np.ndarray
    eps1: np.ndarray
    eps2: np.ndarray


# rows of the per-variant scratch ``t`` (NT, W) of the lanes
(T_VV, T_DEN, T_PV, T_RES, T_FLIP, T_NRM, T_RST, T_PN, T_DD, T_ACC, T_TMP, T_SS, T_GA, T_GB, T_GC, T_DET,
 T_SMIN, NT) = range(18)


@lane
def singular_extremes(phi, i, c0, m, work, t, smax, smin, want_min):
    """``smax[v]`` (and with ``want_min`` ``smin[v]``): the largest (smallest of the min(n, m))
    singular value of the n x m block ``phi[i, :, c0:c0 + m, v]``, for every variant v. Closed
    forms for min(n, m) <= 2 (free of cancellation where the two values are close), one-sided
    Jacobi otherwise (``work``: scratch of at least n m entries); NaN for a non-finite block.
    ``t``: the lanes' scratch rows (:data:`NT`, W)."""
    n, W = phi.shape[1], phi.shape[3]
    ss = t[T_SS]
    for v in range(W):
        ss[v] = 0.0
    for p in range(n):
        for q in range(m):
            for v in range(W):
                ss[v] += phi[i, p, c0 + q, v] * phi[i, p, c0 + q, v]
    if n == 1 or m == 1:
        for v in range(W):
            s = math.sqrt(ss[v]) if math.isfinite(ss[v]) else math.nan
            smax[v] = s
            if want_min:
                smin[v] = s
        return
    if n == 2 or m == 2:
        # the Gram matrix G (2 x 2) of the side of size 2
        a, bb, cc = t[T_GA], t[T_GB], t[T_GC]
        for v in range(W):
            a[v] = 0.0
            bb[v] = 0.0
            cc[v] = 0.0
        for r in range(m if n == 2 else n):
            for v in range(W):
                if n == 2:
                    x0, x1 = phi[i, 0, c0 + r, v], phi[i, 1, c0 + r, v]
                else:
                    x0, x1 = phi[i, r, c0, v], phi[i, r, c0 + 1, v]
                a[v] += x0 * x0
                bb[v] += x1 * x1
                cc[v] += x0 * x1
        for v in range(W):
            lmax = 0.5 * (a[v] + bb[v]) + math.hypot(0.5 * (a[v] - bb[v]), cc[v])
            a[v] = lmax
            smax[v] = math.sqrt(lmax) if math.isfinite(ss[v]) else math.nan
        if want_min:
            det2 = t[T_DET]        # Cauchy-Binet: det G = the sum of the squared 2 x 2 minors
            for v in range(W):
                det2[v] = 0.0
            k = max(n, m)
            for r in range(k):
                for s in range(r + 1, k):
                    for v in range(W):
                        if n == 2:
                            mnr = (phi[i, 0, c0 + r, v] * phi[i, 1, c0 + s, v]
                                   - phi[i, 0, c0 + s, v] * phi[i, 1, c0 + r, v])
                        else:
                            mnr = phi[i, r, c0, v] * phi[i, s, c0 + 1, v] - phi[i, s, c0, v] * phi[i, r, c0 + 1, v]
                        det2[v] += mnr * mnr
            for v in range(W):
                lmax = a[v]
                s = math.sqrt(det2[v] / lmax) if lmax > 0.0 else 0.0
                smin[v] = s if math.isfinite(ss[v]) else math.nan
        return
    for v in range(W):
        if math.isfinite(ss[v]):
            hi, lo = _jacobi_extremes(phi, i, v, c0, m, work)
        else:
            hi, lo = math.nan, math.nan
        smax[v] = hi
        if want_min:
            smin[v] = lo


@lane
def _jacobi_extremes(phi, i, v, c0, m, work):
    """Singular extremes of the block of variant v by one-sided Jacobi (Hestenes): the
    k = min(n, m) columns of the block (or of its transpose), stored column by column in
    ``work``, are rotated pairwise until orthogonal; the singular values are their norms."""
    n = phi.shape[1]
    tr = m > n                      # orthogonalise the k = min(n, m) columns of the block or its transpose
    k = n if tr else m
    h = m if tr else n              # column length
    for col in range(k):
        for r in range(h):
            work[col * h + r] = phi[i, col, c0 + r, v] if tr else phi[i, r, c0 + col, v]
    for _ in range(60):
        rotated = False
        for j in range(k - 1):
            for q in range(j + 1, k):
                al = be = ga = 0.0
                for r in range(h):
                    x, y = work[j * h + r], work[q * h + r]
                    al += x * x
                    be += y * y
                    ga += x * y
                if ga != 0.0 and abs(ga) > 1e-15 * math.sqrt(al * be):
                    rotated = True
                    zeta = (be - al) / (2.0 * ga)
                    tt = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                    cs = 1.0 / math.sqrt(1.0 + tt * tt)
                    sn = cs * tt
                    for r in range(h):
                        x, y = work[j * h + r], work[q * h + r]
                        work[j * h + r] = cs * x - sn * y
                        work[q * h + r] = sn * x + cs * y
        if not rotated:
            break
    smax, smin = 0.0, math.inf
    for col in range(k):
        nn = 0.0
        for r in range(h):
            nn += work[col * h + r] * work[col * h + r]
        nn = math.sqrt(nn)
        smax = max(smax, nn)
        smin = min(smin, nn)
    return smax, smin


@lane
def norm_lane(phi, i, c0, m, norm_kind, work, t, out):
    """``out[v]`` = ||phi[i, :, c0:c0 + m, v]||: the 2-norm (``norm_kind`` 0) or the Frobenius norm (1)."""
    if norm_kind == 1:
        W = phi.shape[3]
        for v in range(W):
            out[v] = 0.0
        for p in range(phi.shape[1]):
            for q in range(m):
                for v in range(W):
                    out[v] += phi[i, p, c0 + q, v] * phi[i, p, c0 + q, v]
        for v in range(W):
            out[v] = math.sqrt(out[v])
        return
    singular_extremes(phi, i, c0, m, work, t, out, out, False)


@lane
def hold_lane(chi_prev, i, xa, h, hold, out):
    """Step 4 (eq. 9) for agent i: out_i = H xa_i + (I - H) chi(k-1) (``hold``), or H xa_i;
    ``chi_prev`` (chi(k-1)), ``xa``, ``h``, ``out``: (N, n, W)."""
    for q in range(xa.shape[1]):
        for v in range(xa.shape[2]):
            r = h[i, q, v] * xa[i, q, v]
            out[i, q, v] = r + (1.0 - h[i, q, v]) * chi_prev[i, q, v] if hold else r


@lane
def neighborhood_lane(indptr, nbr, w, g, y, y0, leader, out):
    """Step 2 (eq. 3) for all agents: out_i = sum_j a_ij (y_j - y_i) + g_i (y0 - y_i), the sum
    over the neighbour list (CSR: row i holds the j with a_ij > 0 in ascending order,
    ``nbr[indptr[i]:indptr[i+1]]`` with weights ``w``, see :func:`neighbor_lists`); ``y``, ``out``
    (N, n, W), ``y0`` (n,) (the variants share the leader); the pinning term only when ``leader``."""
    N, n, W = y.shape
    for i in range(N):
        for q in range(n):
            for v in range(W):
                out[i, q, v] = 0.0
            for e in range(indptr[i], indptr[i + 1]):
                j, a = nbr[e], w[e]
                for v in range(W):
                    out[i, q, v] += a * (y[j, q, v] - y[i, q, v])
            if leader and g[i] != 0.0:
                for v in range(W):
                    out[i, q, v] += g[i] * (y0[q] - y[i, q, v])


@lane
def controller_lane(c, p, i, chi, yk, chit, hv, t, work, reset, norm_kind, scheme, output):
    """Steps 5-10 for agent i of a block of W variants at one step, given chi(k) = ``chi[i]``
    (and, for the output estimator, the agent's measured output y(k) = ``yk[i]``).

    ``c`` (:class:`Ctl`) holds the state (u(k-1), du(k-1), the older increments
    ``du_past`` and ``dy``, ``y_prev``, Phi(k-1), chi(k-1) and the observer hats),
    updated in place to the values stored for step k+1; ``p`` (:class:`Params`) the
    gains; ``chit[i]`` receives chi-tilde(k) and ``reset[i, v]`` whether the reset fired;
    ``chi``, ``yk``, ``chit`` (N, n, W), ``reset`` (N, W). Scratch: ``hv`` (L, W) (receives
    H(k-1)), ``t`` (:data:`NT`, W), ``work`` (n L,).
    ``scheme``: 0 resilient, 1 mfac, 2 dos-compensation (no observers: the law uses chi(k)).
    ``output``: the output estimator of the MFAC family (s(k) = dy(k), u(k) = u(k-1) +
    P^T [...] / (mu + ||P||^2)) instead of the paper's neighbourhood estimator.
    ``p.eta`` holds eta_1 .. eta_{Ly+Lu}. With Ly = 0, Lu = 1 and the neighbourhood
    estimator this is the paper's scheme, equations (11)-(14) and (8).
    """
    n, L, W = c.phi.shape[1], c.phi.shape[2], c.phi.shape[3]
    m = c.u.shape[1]
    Ly = c.dy.shape[1]
    Lu = c.du_past.shape[1] + 1
    c0 = n * Ly                     # first column of the block Phi_{Ly+1} (the one multiplying du)
    u, du, phi, y_prev = c.u, c.du, c.phi, c.y_prev
    vv, den, pv, res, flip, nrm, rst, pn, dd, acc, tmp = (t[T_VV], t[T_DEN], t[T_PV], t[T_RES], t[T_FLIP],
                                                         t[T_NRM], t[T_RST], t[T_PN], t[T_DD], t[T_ACC], t[T_TMP])
    if output:                      # y(k-1) NaN: step 0, y(-1) = y(0)
        for v in range(W):
            if y_prev[i, 0, v] != y_prev[i, 0, v]:
                for r in range(n):
                    y_prev[i, r, v] = yk[i, r, v]
    # step 5, eq. (11): PPJM estimate from H(k-1) = [dy(k-1) .. dy(k-Ly), du(k-1) .. du(k-Lu)]
    for j in range(Ly):
        for r in range(n):
            for v in range(W):
                hv[j * n + r, v] = c.dy[i, j, r, v]
    for q in range(m):
        for v in range(W):
            hv[c0 + q, v] = du[i, q, v]
    for j in range(Lu - 1):
        for q in range(m):
            for v in range(W):
                hv[c0 + (j + 1) * m + q, v] = c.du_past[i, j, q, v]
    for v in range(W):
        vv[v] = 0.0
    for col in range(L):
        for v in range(W):
            vv[v] += hv[col, v] * hv[col, v]
    for v in range(W):
        den[v] = p.lam[v] + vv[v]
    for r in range(n):
        for v in range(W):
            pv[v] = 0.0
        for col in range(L):
            for v in range(W):
                pv[v] += phi[i, r, col, v] * hv[col, v]
        for v in range(W):
            s = (yk[i, r, v] - y_prev[i, r, v]) if output else (chi[i, r, v] - c.chi_prev[i, r, v])
            res[v] = s - pv[v]
        for col in range(L):
            for v in range(W):
                phi[i, r, col, v] = phi[i, r, col, v] + p.rho[v] * res[v] * hv[col, v] / den[v]
    # step 6, eq. (12): reset rule; the sign test (on the Ly+1 block only) as a comparison:
    # sign(x) != sign(f0) for f0 != 0 is "x not on f0's side of zero" (x = 0 or NaN included)
    for v in range(W):
        flip[v] = 0.0
    for r in range(n):
        for q in range(m):
            for v in range(W):
                f0 = p.phi0[r, c0 + q, v]
                x = phi[i, r, c0 + q, v]
                same = (x > 0.0) if f0 > 0.0 else (x < 0.0)
                flip[v] = 1.0 if (f0 != 0.0 and not same) else flip[v]
    norm_lane(phi, i, 0, L, norm_kind, work, t, nrm)
    fired = 0.0
    for v in range(W):
        rs = nrm[v] < p.eps1[v] or math.sqrt(vv[v]) < p.eps2[v] or flip[v] != 0.0
        rst[v] = 1.0 if rs else 0.0
        fired += rst[v]
    if fired > 0.0:
        for r in range(n):
            for col in range(L):
                for v in range(W):
                    phi[i, r, col, v] = p.phi0[r, col, v] if rst[v] != 0.0 else phi[i, r, col, v]
        norm_lane(phi, i, 0, L, norm_kind, work, t, tmp)
        for v in range(W):
            nrm[v] = tmp[v] if rst[v] != 0.0 else nrm[v]
    if L == m:
        for v in range(W):
            pn[v] = nrm[v]
    else:
        norm_lane(phi, i, c0, m, norm_kind, work, t, pn)      # ||P||, P = Phi_{Ly+1}
    for v in range(W):
        reset[i, v] = rst[v] != 0.0
    # steps 7-8, eqs. (13) and (8): observer error and control law
    resilient = scheme == 0
    for r in range(n):
        for v in range(W):
            chit[i, r, v] = chi[i, r, v] - c.chih[i, r, v] if resilient else 0.0
    for v in range(W):
        dd[v] = p.mu[v] + pn[v] * pn[v]
    if output:
        # w = eta_{Ly+1} xi(k) - sum_j<=Ly eta_j Phi_j dy(k-j+1) - sum_j>=Ly+2 eta_j Phi_j du(k+Ly-j+1);
        # chit (zero for these schemes) is reused as scratch for w, then cleared
        for r in range(n):
            for v in range(W):
                acc[v] = p.eta[Ly, v] * chi[i, r, v]
            for j in range(Ly):             # Phi_{j+1} dy(k-j): dy(k) = yk - y_prev, then dy[j-1]
                for v in range(W):
                    tmp[v] = 0.0
                for q in range(n):
                    for v in range(W):
                        dyc = (yk[i, q, v] - y_prev[i, q, v]) if j == 0 else c.dy[i, j - 1, q, v]
                        tmp[v] += phi[i, r, j * n + q, v] * dyc
                for v in range(W):
                    acc[v] -= p.eta[j, v] * tmp[v]
            for j in range(1, Lu):          # Phi_{Ly+1+j} du(k-j): du(k-1) = du, then du_past[j-2]
                for v in range(W):
                    tmp[v] = 0.0
                for q in range(m):
                    for v in range(W):
                        duq = du[i, q, v] if j == 1 else c.du_past[i, j - 2, q, v]
                        tmp[v] += phi[i, r, c0 + j * m + q, v] * duq
                for v in range(W):
                    acc[v] -= p.eta[Ly + j, v] * tmp[v]
            for v in range(W):
                chit[i, r, v] = acc[v]
        for j in range(Lu - 2, 0, -1):
            for q in range(m):
                for v in range(W):
                    c.du_past[i, j, q, v] = c.du_past[i, j - 1, q, v]
        if Lu > 1:
            for q in range(m):
                for v in range(W):
                    c.du_past[i, 0, q, v] = du[i, q, v]
        for q in range(m):
            for v in range(W):
                acc[v] = 0.0
            for r in range(n):
                for v in range(W):
                    acc[v] += phi[i, r, c0 + q, v] * chit[i, r, v]
            for v in range(W):
                unew = u[i, q, v] + acc[v] / dd[v]
                du[i, q, v] = unew - u[i, q, v]
                u[i, q, v] = unew
        for r in range(n):
            for v in range(W):
                chit[i, r, v] = 0.0
        for j in range(Ly - 1, 0, -1):
            for r in range(n):
                for v in range(W):
                    c.dy[i, j, r, v] = c.dy[i, j - 1, r, v]
        if Ly > 0:
            for r in range(n):
                for v in range(W):
                    c.dy[i, 0, r, v] = yk[i, r, v] - y_prev[i, r, v]
        for r in range(n):
            for v in range(W):
                y_prev[i, r, v] = yk[i, r, v]
    else:
        for q in range(m):
            for v in range(W):
                acc[v] = 0.0
            for r in range(n):
                for v in range(W):
                    if resilient:
                        bracket = (c.chih[i, r, v] + p.l[2, v] * chit[i, r, v] + p.l[0, v] * c.deh[i, r, v]
                                   + p.l[1, v] * c.dh[i, r, v])
                    else:
                        bracket = chi[i, r, v]
                    acc[v] += phi[i, r, q, v] * bracket
            for v in range(W):
                unew = u[i, q, v] - p.eta[0, v] * (acc[v] / dd[v])
                du[i, q, v] = unew - u[i, q, v]
                u[i, q, v] = unew
    # step 9, eq. (14): observer group (simultaneous update from the values at step k; CFDL only)
    if resilient:
        for r in range(n):
            for v in range(W):
                acc[v] = 0.0
            for q in range(m):
                for v in range(W):
                    acc[v] += phi[i, r, q, v] * du[i, q, v]
            for v in range(W):
                pr = acc[v] + c.thh[i, r, v]
                c0_, t0, d0, e0_ = c.chih[i, r, v], c.thh[i, r, v], c.dh[i, r, v], c.deh[i, r, v]
                c.chih[i, r, v] = c0_ + pr + p.l[0, v] * e0_ + p.l[1, v] * d0 + p.l[2, v] * chit[i, r, v]
                c.thh[i, r, v] = t0 + p.l[3, v] * d0 + p.l[4, v] * e0_ + p.l[5, v] * chit[i, r, v]
                c.dh[i, r, v] = d0 + p.l[6, v] * pr
                c.deh[i, r, v] = e0_ + p.l[7, v] * pr
    # step 10: store chi(k)
    for r in range(n):
        for v in range(W):
            c.chi_prev[i, r, v] = chi[i, r, v]


def one_variant(x):
    """``x`` as a block of one variant: a trailing axis of length 1 (a view when possible)."""
    return x.reshape(x.shape + (1,))


@jit
def _controller_lanes(c, p, chi, yk, norm_kind, scheme, output, chit, reset):
    """:func:`controller_lane` for every lane b, one block of one agent and one variant each
    (``c``, ``p``, ``chi``, ``yk``, ``chit``, ``reset``: a leading lane axis, then the block's axes)."""
    hv, t, work = np.zeros((c.phi.shape[3], 1)), np.zeros((NT, 1)), np.zeros(c.phi.shape[2] * c.phi.shape[3])
    for b in range(c.u.shape[0]):
        cb = Ctl(c.u[b], c.du[b], c.du_past[b], c.dy[b], c.y_prev[b], c.phi[b], c.chi_prev[b], c.chih[b], c.thh[b],
                 c.dh[b], c.deh[b])
        pb = Params(p.eta[b], p.rho[b], p.lam[b], p.mu[b], p.l[b], p.phi0[b], p.eps1[b], p.eps2[b])
        controller_lane(cb, pb, 0, chi[b], yk[b], chit[b], hv, t, work, reset[b], norm_kind, scheme, output)


@jit
def _hold_lanes(chi_prev, xa, h, hold, out):
    for b in range(xa.shape[0]):
        hold_lane(chi_prev[b], 0, xa[b], h[b], hold, out[b])


@jit
def _neighborhood_lanes(indptr, nbr, w, g, y, y0, leader, out):
    for b in range(y.shape[0]):
        neighborhood_lane(indptr, nbr, w, g, y[b], y0[b], leader, out[b])


@jit
def _norm_lanes(phi, norm_kind, out):
    t, work = np.zeros((NT, 1)), np.zeros(phi.shape[2] * phi.shape[3])
    for b in range(phi.shape[0]):
        norm_lane(phi[b], 0, 0, phi.shape[3], norm_kind, work, t, out[b])


def neighbor_lists(adjacency):
    """The CSR neighbour lists ``(indptr, nbr, w)`` of a dense adjacency: row i holds the
    j with a_ij != 0 in ascending order (summing over them gives the dense sum exactly).

    >>> import numpy as np
    >>> neighbor_lists(np.array([[0.0, 2.0, 0.5], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    (array([0, 2, 2, 3]), array([1, 2, 0]), array([2. , 0.5, 1. ]))
    """
    a = np.asarray(adjacency, dtype=np.float64)
    rows, cols = np.nonzero(a)
    indptr = np.zeros(a.shape[0] + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=a.shape[0]), out=indptr[1:])
    return indptr, cols.astype(np.int64), np.ascontiguousarray(a[rows, cols])

# ============================================================================ NumPy-level API

def _f64(x):
    return np.asarray(x, dtype=np.float64)


def _lanes(x, lead, tail):
    """A fresh C-contiguous float copy of ``x`` broadcast to ``lead + tail``, as lanes."""
    count = int(np.prod(lead, dtype=int))
    return np.array(np.broadcast_to(_f64(x), lead + tail), dtype=np.float64, order="C").reshape((count,) + tail)


def form_sizes(gains: Gains):
    """(Ly, Lu, n, m) of the gains: Phi0 is n x (n Ly + m Lu)."""
    phi0 = np.shape(gains.phi0)
    Ly, Lu = int(gains.Ly), int(gains.Lu)
    n, L = phi0[-2:]
    m, rest = divmod(L - n * Ly, Lu)
    if rest or m < 1:
        raise ValueError(f"phi0: shape {phi0} does not fit Ly = {Ly}, Lu = {Lu} (expected n x (n Ly + m Lu))")
    return Ly, Lu, n, m


def initial_state(gains: Gains, u_init, batch_shape=()) -> State:
    """The state before step 0: u(-1) = u_init, du(-1) = 0 (and every older
    increment 0), Phi(-1) = Phi0, chi(-1) = 0, all observer hats 0 and, for the
    output estimator, y(-1) "not measured yet" (NaN; the first step takes y(-1) = y(0)).

    ``u_init`` has shape ``(..., m)``; the result broadcasts ``batch_shape``
    with the shapes of ``u_init`` and ``gains.phi0``.
    """
    phi0 = _f64(gains.phi0)
    Ly, Lu, n, m = form_sizes(gains)
    L = phi0.shape[-1]
    u_init = _f64(u_init)
    lead = np.broadcast_shapes(tuple(batch_shape), u_init.shape[:-1], phi0.shape[:-2])
    zn = np.zeros(lead + (n,))
    return State(
        u=np.broadcast_to(u_init, lead + (m,)).copy(),
        du=np.zeros(lead + (m,)),
        phi=np.broadcast_to(phi0, lead + (n, L)).copy(),
        chi=zn.copy(), chih=zn.copy(), thh=zn.copy(), dh=zn.copy(), deh=zn.copy(),
        du_past=np.zeros(lead + (Lu - 1, m)), dy=np.zeros(lead + (Ly, n)), y_prev=np.full(lead + (n,), np.nan),
    )


def _norm_code(kind):
    if kind not in NORM_CODE:
        raise ValueError(f"matrix_norm: got {kind!r}, expected one of {MATRIX_NORMS}")
    return NORM_CODE[kind]


def matrix_norm(phi, kind: str = "2"):
    """||Phi|| over the last two axes: the 2-norm (largest singular value) or
    the Frobenius norm. Non-finite matrices give NaN instead of an exception.

    >>> import numpy as np
    >>> float(matrix_norm(np.array([[3.0, 0.0], [0.0, -4.0]])))
    4.0
    >>> float(matrix_norm(np.array([[3.0, 0.0], [0.0, -4.0]]), "fro"))
    5.0
    """
    code = _norm_code(kind)
    phi = _f64(phi)
    lead, tail = phi.shape[:-2], phi.shape[-2:]
    lanes = _lanes(phi, lead, tail)
    out = np.empty((lanes.shape[0], 1))
    _norm_lanes(lanes.reshape((lanes.shape[0], 1) + tail + (1,)), code, out)
    return out.reshape(lead)


def neighborhood_error(adjacency, pinning, y, y0=None):
    """xi_i = sum_j a_ij (y_j - y_i) + g_i (y0 - y_i) (ALGORITHM.md step 2).

    ``y`` has shape ``(..., N, n)``; ``y0`` ``(..., n)`` or None (leaderless).

    >>> import numpy as np
    >>> A = np.array([[0.0, 1.0], [0.0, 0.0]]); g = np.array([0.0, 1.0])
    >>> neighborhood_error(A, g, np.array([[1.0], [3.0]]), np.array([5.0]))
    array([[2.],
           [2.]])
    """
    indptr, nbr, w = neighbor_lists(adjacency)
    g = np.ascontiguousarray(_f64(pinning))
    y = _f64(y)
    N, n = y.shape[-2:]
    leader = y0 is not None and bool(np.any(g != 0))
    lead = y.shape[:-2] if y0 is None else np.broadcast_shapes(y.shape[:-2], _f64(y0).shape[:-1])
    ys = _lanes(y, lead, (N, n))
    y0s = _lanes(np.zeros(n) if y0 is None else y0, lead, (n,))
    out = np.empty_like(ys)
    _neighborhood_lanes(indptr, nbr, w, g, one_variant(ys), y0s, leader, one_variant(out))
    return out.reshape(lead + (N, n))


def dos_compensate(chi_prev, xa, h, hold: bool):
    """Step 4: chi(k) = H xa + (I - H) chi(k-1) with the hold (``hold=True``),
    or chi(k) = H xa without compensation (the ``mfac`` baseline).

    ``h`` holds the per-component flags (1 received, 0 jammed); without the
    hold ``chi_prev`` is not used.
    """
    xa, h = _f64(xa), _f64(h)
    chi_prev = _f64(chi_prev) if hold else np.zeros(xa.shape[-1:])
    shape = np.broadcast_shapes(xa.shape, h.shape, chi_prev.shape)
    lead, tail = shape[:-1], shape[-1:]
    out = np.empty((int(np.prod(lead, dtype=int)),) + tail)
    lanes = [one_variant(_lanes(x, lead, tail)[:, None]) for x in (chi_prev, xa, h)]
    _hold_lanes(*lanes, bool(hold), one_variant(out[:, None]))
    return out.reshape(shape)


def eta_lanes(eta, lead, L):
    """eta as lanes (len, L), L = Ly + Lu: a per-lane scalar broadcasts to eta_1 .. eta_L; for
    L > 1 the last axis of an array holds eta_1 .. eta_L."""
    eta = _f64(eta)
    if L == 1 or eta.ndim == 0:
        eta = eta[..., None]
    return _lanes(eta, lead, (L,))


def controller_step(state: State, chi, gains: Gains, scheme: str = "resilient", y=None):
    """Steps 5-10 for one step k, given chi(k) from :func:`dos_compensate`
    (and, for the output estimator, the agent's measured output ``y`` = y(k)).

    Returns ``(next_state, output)`` (the inputs are not modified). For the
    baselines (``mfac``, ``dos-compensation``) there are no observers: the
    control law uses chi(k) in place of the bracket and the observer fields
    stay as they are. ``gains.estimator``, ``gains.Ly``, ``gains.Lu`` select the
    MFAC form (:mod:`rmfac.gains`); the paper's scheme is the default
    (neighbourhood estimator, CFDL).
    """
    if scheme not in SCHEMES:
        raise ValueError(f"scheme: got {scheme!r}, expected one of {SCHEMES}")
    if gains.estimator not in ESTIMATORS:
        raise ValueError(f"estimator: got {gains.estimator!r}, expected one of {ESTIMATORS}")
    output = gains.estimator == "output"
    code = _norm_code(gains.matrix_norm)
    Ly, Lu, n, m = form_sizes(gains)
    L = n * Ly + m * Lu
    phi_in = _f64(state.phi)
    chi = _f64(chi)
    if output and y is None:
        raise ValueError("y: the output estimator needs the measured output y(k)")
    scal = [_f64(x) for x in (gains.rho, gains.lam, gains.mu, gains.eps1, gains.eps2)]
    eta_a = _f64(gains.eta)
    lvec, phi0 = _f64(gains.l), _f64(gains.phi0)
    lead = np.broadcast_shapes(state.u.shape[:-1], phi_in.shape[:-2], chi.shape[:-1], lvec.shape[:-1],
                               phi0.shape[:-2], (eta_a.shape if Ly + Lu == 1 else eta_a.shape[:-1]),
                               *(s.shape for s in scal))
    vec_n = (n,)
    u, du = _lanes(state.u, lead, (m,)), _lanes(state.du, lead, (m,))
    du_past = _lanes(np.zeros((Lu - 1, m)) if state.du_past is None else state.du_past, lead, (Lu - 1, m))
    dy = _lanes(np.zeros((Ly, n)) if state.dy is None else state.dy, lead, (Ly, n))
    y_prev = _lanes(np.full(n, np.nan) if state.y_prev is None else state.y_prev, lead, vec_n)
    yk = _lanes(np.zeros(n) if y is None else y, lead, vec_n)
    phi = _lanes(phi_in, lead, (n, L))
    chi_prev, chih, thh, dh, deh = (_lanes(x, lead, vec_n) for x in
                                    (state.chi, state.chih, state.thh, state.dh, state.deh))
    used = (chih.copy(), thh.copy(), dh.copy(), deh.copy())
    rho, lam, mu, eps1, eps2 = (_lanes(s, lead, ()) for s in scal)
    chit = np.empty_like(chih)
    reset = np.empty(chih.shape[0], dtype=np.bool_)
    # every lane a block of one agent and one variant
    ctl = Ctl(*(one_variant(x[:, None]) for x in (u, du, du_past, dy, y_prev, phi, chi_prev, chih, thh, dh, deh)))
    prm = Params(*(one_variant(x) for x in (eta_lanes(eta_a, lead, Ly + Lu), rho, lam, mu, _lanes(lvec, lead, (8,)),
                                             _lanes(phi0, lead, (n, L)), eps1, eps2)))
    vec = lambda x: one_variant(x[:, None])  # noqa: E731
    _controller_lanes(ctl, prm, vec(_lanes(chi, lead, vec_n)), vec(yk), code, SCHEME_CODE[scheme], output, vec(chit),
                      reset[:, None, None])

    def back(x, tail):
        return x.reshape(lead + tail)

    nxt = State(u=back(u, (m,)), du=back(du, (m,)), phi=back(phi, (n, L)), chi=back(chi_prev, vec_n),
                chih=back(chih, vec_n), thh=back(thh, vec_n), dh=back(dh, vec_n), deh=back(deh, vec_n),
                du_past=back(du_past, (Lu - 1, m)), dy=back(dy, (Ly, n)), y_prev=back(y_prev, vec_n))
    out = StepOutput(u=nxt.u.copy(), phi=nxt.phi.copy(), reset=back(reset, ()),
                     chi_hat=back(used[0], vec_n), chi_tilde=back(chit, vec_n), theta_hat=back(used[1], vec_n),
                     d_hat=back(used[2], vec_n), delta_hat=back(used[3], vec_n))
    return nxt, out


def step(state: State, xa, h, gains: Gains, scheme: str = "resilient", y=None):
    """Steps 4-10: DoS compensation, then the controller (``y``: the measured
    own output, for the output estimator).

    Returns ``(next_state, output, chi)``.
    """
    chi = dos_compensate(state.chi, xa, h, hold=(scheme != "mfac"))
    nxt, out = controller_step(state, chi, gains, scheme, y=y)
    return nxt, out, chi
