"""The step kernel: the algorithm's steps 2 and 4-10 (neighbourhood error eq3, DoS hold eq4, PPJM
estimate eq10, reset eq11, control law eq12, observers eq6-eq9; docs/algorithm.rst), written once.

The algebra lives in small compiled (numba) functions that work on one agent
(a *lane*): :func:`controller_lane` (steps 5-10), :func:`hold_lane` (step 4),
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
ESTIMATORS = ("neighborhood", "output")   # docs/family.rst: what the PPJM explains (chi or the agent's own y)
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
    """Controller parameters (docs/algorithm.rst notation).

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
    (docs/family.rst) ``phi`` is ``(..., n, n Ly + m Lu)`` and three more fields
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
# The lanes index the state arrays in place (``c.u[b, i, q]``) instead of taking per-agent
# views: a view made inside a compiled loop costs a reference-count update on every call,
# which was most of the time of a step.

class Ctl(NamedTuple):
    """The controller states of variants b and agents i (:class:`State`, leading axes (B, N)):
    u(k-1), du(k-1), du(k-2)..du(k-Lu) ``(B, N, Lu-1, m)``, dy(k-1)..dy(k-Ly) ``(B, N, Ly, n)``,
    y(k-1), Phi(k-1) ``(B, N, n, L)``, chi(k-1) and the observer hats used at step k."""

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
    """Per-variant gains: ``eta`` (B, Ly+Lu), ``rho`` .. ``eps2`` (B,), ``l`` (B, 8), ``phi0`` (B, n, L)."""

    eta: np.ndarray
    rho: np.ndarray
    lam: np.ndarray
    mu: np.ndarray
    l: np.ndarray  # noqa: E741
    phi0: np.ndarray
    eps1: np.ndarray
    eps2: np.ndarray


@lane
def singular_extremes(phi, b, i, c0, m, work):
    """(largest, smallest) singular value of the n x m block ``phi[b, i, :, c0:c0 + m]`` (the
    smallest of its min(n, m) singular values). Closed forms for min(n, m) <= 2 (free of
    cancellation where the two values are close), one-sided Jacobi otherwise (in ``work``,
    scratch of at least n m entries); NaN for a non-finite matrix."""
    n = phi.shape[2]
    ss = 0.0
    for p in range(n):
        for q in range(m):
            ss += phi[b, i, p, c0 + q] * phi[b, i, p, c0 + q]
    if not math.isfinite(ss):
        return math.nan, math.nan
    if n == 1 or m == 1:
        s = math.sqrt(ss)
        return s, s
    if n == 2 or m == 2:
        # Gram matrix G (2 x 2) of the side of size 2
        a = bb = cc = 0.0
        if n == 2:
            for q in range(m):
                x0, x1 = phi[b, i, 0, c0 + q], phi[b, i, 1, c0 + q]
                a += x0 * x0
                bb += x1 * x1
                cc += x0 * x1
        else:
            for p in range(n):
                x0, x1 = phi[b, i, p, c0], phi[b, i, p, c0 + 1]
                a += x0 * x0
                bb += x1 * x1
                cc += x0 * x1
        lmax = 0.5 * (a + bb) + math.hypot(0.5 * (a - bb), cc)
        if n == 2 and m == 2:
            det = phi[b, i, 0, c0] * phi[b, i, 1, c0 + 1] - phi[b, i, 0, c0 + 1] * phi[b, i, 1, c0]
            det2 = det * det
        else:  # Cauchy-Binet: det G = sum of the squared 2 x 2 minors
            det2 = 0.0
            k = max(n, m)
            for r in range(k):
                for s in range(r + 1, k):
                    if n == 2:
                        mnr = phi[b, i, 0, c0 + r] * phi[b, i, 1, c0 + s] - phi[b, i, 0, c0 + s] * phi[b, i, 1, c0 + r]
                    else:
                        mnr = phi[b, i, r, c0] * phi[b, i, s, c0 + 1] - phi[b, i, s, c0] * phi[b, i, r, c0 + 1]
                    det2 += mnr * mnr
        smax = math.sqrt(lmax)
        smin = math.sqrt(det2 / lmax) if lmax > 0.0 else 0.0
        return smax, smin
    return _jacobi_extremes(phi, b, i, c0, m, work)


@lane
def _jacobi_extremes(phi, b, i, c0, m, work):
    """Singular extremes of the block by one-sided Jacobi (Hestenes): the k = min(n, m)
    columns of the block (or of its transpose), stored column by column in ``work``, are
    rotated pairwise until orthogonal; the singular values are then their norms."""
    n = phi.shape[2]
    tr = m > n                      # orthogonalise the k = min(n, m) columns of the block or its transpose
    k = n if tr else m
    h = m if tr else n              # column length
    for col in range(k):
        for r in range(h):
            work[col * h + r] = phi[b, i, col, c0 + r] if tr else phi[b, i, r, c0 + col]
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
                    t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                    cs = 1.0 / math.sqrt(1.0 + t * t)
                    sn = cs * t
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
def norm_lane(phi, b, i, c0, m, norm_kind, work):
    """||phi[b, i, :, c0:c0 + m]||: the 2-norm (``norm_kind`` 0) or the Frobenius norm (1), steps 6 and 8."""
    if norm_kind == 1:
        ss = 0.0
        for p in range(phi.shape[2]):
            for q in range(m):
                ss += phi[b, i, p, c0 + q] * phi[b, i, p, c0 + q]
        return math.sqrt(ss)
    return singular_extremes(phi, b, i, c0, m, work)[0]


@lane
def _sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    if x == 0.0:
        return 0.0
    return math.nan


@lane
def hold_lane(chi_prev, b, i, xa, h, hold, out):
    """Step 4 (eq4, read as a hold) for agent i of variant b: out_i = H xa_i + (I - H) chi(k-1) (``hold``), or H xa_i.
    ``chi_prev``: chi(k-1) (B, N, n); ``xa``, ``h``, ``out``: (N, n)."""
    for q in range(xa.shape[1]):
        r = h[i, q] * xa[i, q]
        out[i, q] = r + (1.0 - h[i, q]) * chi_prev[b, i, q] if hold else r


@lane
def neighborhood_lane(indptr, nbr, w, g, y, y0, leader, out):
    """Step 2 (eq3, signs of its global form) for all agents of one scenario: out_i = sum_j a_ij (y_j - y_i) +
    g_i (y0 - y_i), the sum over the neighbour list (CSR: row i holds the j with a_ij > 0
    in ascending order, ``nbr[indptr[i]:indptr[i+1]]`` with weights ``w``, see
    :func:`neighbor_lists`); ``y`` (N, n); the pinning term only when ``leader``."""
    N, n = y.shape
    for i in range(N):
        for q in range(n):
            acc = 0.0
            for e in range(indptr[i], indptr[i + 1]):
                acc += w[e] * (y[nbr[e], q] - y[i, q])
            if leader and g[i] != 0.0:
                acc += g[i] * (y0[q] - y[i, q])
            out[i, q] = acc


@lane
def controller_lane(c, p, b, i, chi, yk, chit, hv, work, norm_kind, scheme, output):
    """Steps 5-10 for agent i of variant b at one step, given chi(k) = ``chi[i]`` (and, for the
    output estimator, the agent's measured output y(k) = ``yk[i]``).

    ``c`` (:class:`Ctl`) holds the state (u(k-1), du(k-1), the older increments
    ``du_past`` and ``dy``, ``y_prev``, Phi(k-1), chi(k-1) and the observer hats),
    updated in place to the values stored for step k+1; ``p`` (:class:`Params`) the
    gains of variant b; ``chit[i]`` receives chi-tilde(k); ``hv`` is scratch of length
    n Ly + m Lu (receives H(k-1)), ``work`` of length n (n Ly + m Lu) (the norms).
    Returns whether the reset fired. ``scheme``: 0 resilient, 1 mfac, 2 dos-compensation
    (no observers: the law uses chi(k)).
    ``output``: the output estimator of the MFAC family (s(k) = dy(k), u(k) = u(k-1) +
    P^T [...] / (mu + ||P||^2)) instead of the paper's neighbourhood estimator.
    ``p.eta[b]`` holds eta_1 .. eta_{Ly+Lu}. With Ly = 0, Lu = 1 and the neighbourhood
    estimator this is the paper's scheme: eq10 (step 5), eq11 (step 6), eq12 (step 8), eq6-eq9 (step 9).
    """
    n, L = c.phi.shape[2], c.phi.shape[3]
    m = c.u.shape[2]
    Ly = c.dy.shape[2]
    Lu = c.du_past.shape[2] + 1
    c0 = n * Ly                     # first column of the block Phi_{Ly+1} (the one multiplying du)
    u, du, phi = c.u, c.du, c.phi
    if output and c.y_prev[b, i, 0] != c.y_prev[b, i, 0]:   # NaN: step 0, y(-1) = y(0)
        for r in range(n):
            c.y_prev[b, i, r] = yk[i, r]
    # step 5, eq10: PPJM estimate from H(k-1) = [dy(k-1) .. dy(k-Ly), du(k-1) .. du(k-Lu)] (CFDL: H(k-1) = du(k-1))
    for j in range(Ly):
        for r in range(n):
            hv[j * n + r] = c.dy[b, i, j, r]
    for q in range(m):
        hv[c0 + q] = du[b, i, q]
    for j in range(Lu - 1):
        for q in range(m):
            hv[c0 + (j + 1) * m + q] = c.du_past[b, i, j, q]
    vv = 0.0
    for col in range(L):
        vv += hv[col] * hv[col]
    den = p.lam[b] + vv
    rho = p.rho[b]
    for r in range(n):
        pv = 0.0
        for col in range(L):
            pv += phi[b, i, r, col] * hv[col]
        s = (yk[i, r] - c.y_prev[b, i, r]) if output else (chi[i, r] - c.chi_prev[b, i, r])
        resid = s - pv
        for col in range(L):
            phi[b, i, r, col] = phi[b, i, r, col] + rho * resid * hv[col] / den
    # step 6, eq11: reset rule (sign test on the Ly+1 block only, entries with nonzero Phi0)
    flip = False
    for r in range(n):
        for q in range(m):
            f0 = p.phi0[b, r, c0 + q]
            if f0 != 0.0 and _sign(phi[b, i, r, c0 + q]) != _sign(f0):
                flip = True
    nrm = norm_lane(phi, b, i, 0, L, norm_kind, work)
    reset = nrm < p.eps1[b] or math.sqrt(vv) < p.eps2[b] or flip
    if reset:
        for r in range(n):
            for col in range(L):
                phi[b, i, r, col] = p.phi0[b, r, col]
        nrm = norm_lane(phi, b, i, 0, L, norm_kind, work)
    pn = nrm if L == m else norm_lane(phi, b, i, c0, m, norm_kind, work)   # ||P||, P = Phi_{Ly+1}
    # steps 7-8: observer error chi-tilde (defined below eq9) and control law eq12
    resilient = scheme == 0
    lv = p.l
    l1, l2, l3 = lv[b, 0], lv[b, 1], lv[b, 2]
    for r in range(n):
        chit[i, r] = chi[i, r] - c.chih[b, i, r] if resilient else 0.0
    dd = p.mu[b] + pn * pn
    if output:
        # w = eta_{Ly+1} xi(k) - sum_j<=Ly eta_j Phi_j dy(k-j+1) - sum_j>=Ly+2 eta_j Phi_j du(k+Ly-j+1)
        # (docs/family.rst, the output estimator's law); chit (zero for these schemes) is reused as
        # scratch for w, then cleared
        for r in range(n):
            wv = p.eta[b, Ly] * chi[i, r]
            for j in range(Ly):             # Phi_{j+1} dy(k-j): dy(k) = yk - y_prev, then dy[j-1]
                acc = 0.0
                for q in range(n):
                    dyc = (yk[i, q] - c.y_prev[b, i, q]) if j == 0 else c.dy[b, i, j - 1, q]
                    acc += phi[b, i, r, j * n + q] * dyc
                wv -= p.eta[b, j] * acc
            for j in range(1, Lu):          # Phi_{Ly+1+j} du(k-j): du(k-1) = du, then du_past[j-2]
                acc = 0.0
                for q in range(m):
                    duq = du[b, i, q] if j == 1 else c.du_past[b, i, j - 2, q]
                    acc += phi[b, i, r, c0 + j * m + q] * duq
                wv -= p.eta[b, Ly + j] * acc
            chit[i, r] = wv
        for j in range(Lu - 2, 0, -1):
            for q in range(m):
                c.du_past[b, i, j, q] = c.du_past[b, i, j - 1, q]
        if Lu > 1:
            for q in range(m):
                c.du_past[b, i, 0, q] = du[b, i, q]
        for q in range(m):
            acc = 0.0
            for r in range(n):
                acc += phi[b, i, r, c0 + q] * chit[i, r]
            unew = u[b, i, q] + acc / dd
            du[b, i, q] = unew - u[b, i, q]
            u[b, i, q] = unew
        for r in range(n):
            chit[i, r] = 0.0
        for j in range(Ly - 1, 0, -1):
            for r in range(n):
                c.dy[b, i, j, r] = c.dy[b, i, j - 1, r]
        if Ly > 0:
            for r in range(n):
                c.dy[b, i, 0, r] = yk[i, r] - c.y_prev[b, i, r]
        for r in range(n):
            c.y_prev[b, i, r] = yk[i, r]
    else:
        e0 = p.eta[b, 0]
        for q in range(m):
            acc = 0.0
            for r in range(n):
                if resilient:
                    bracket = c.chih[b, i, r] + l3 * chit[i, r] + l1 * c.deh[b, i, r] + l2 * c.dh[b, i, r]
                else:
                    bracket = chi[i, r]
                acc += phi[b, i, r, q] * bracket
            unew = u[b, i, q] - e0 * (acc / dd)
            du[b, i, q] = unew - u[b, i, q]
            u[b, i, q] = unew
    # step 9, eq6-eq9: observer group (simultaneous update from the values at step k; CFDL only;
    # l1 with delta-hat and l2 with d-hat, as in eq12)
    if resilient:
        l4, l5, l6, l7, l8 = lv[b, 3], lv[b, 4], lv[b, 5], lv[b, 6], lv[b, 7]
        for r in range(n):
            pr = 0.0
            for q in range(m):
                pr += phi[b, i, r, q] * du[b, i, q]
            pr = pr + c.thh[b, i, r]
            c0_, t0, d0, e0_ = c.chih[b, i, r], c.thh[b, i, r], c.dh[b, i, r], c.deh[b, i, r]
            c.chih[b, i, r] = c0_ + pr + l1 * e0_ + l2 * d0 + l3 * chit[i, r]
            c.thh[b, i, r] = t0 + l4 * d0 + l5 * e0_ + l6 * chit[i, r]
            c.dh[b, i, r] = d0 + l7 * pr
            c.deh[b, i, r] = e0_ + l8 * pr
    # step 10: store chi(k) (u(k), du(k) and Phi(k) are already in place)
    for r in range(n):
        c.chi_prev[b, i, r] = chi[i, r]
    return reset


@jit
def _controller_lanes(c, p, chi, yk, norm_kind, scheme, output, chit, reset):
    """controller_lane for every lane b (agent axis of length 1); ``chi``, ``yk``, ``chit`` (B, n)."""
    hv = np.empty(c.phi.shape[3])
    work = np.empty(c.phi.shape[2] * c.phi.shape[3])
    for b in range(c.u.shape[0]):
        reset[b] = controller_lane(c, p, b, 0, chi[b:b + 1], yk[b:b + 1], chit[b:b + 1], hv, work, norm_kind,
                                   scheme, output)


@jit
def _hold_lanes(chi_prev, xa, h, hold, out):
    for b in range(xa.shape[0]):
        hold_lane(chi_prev, b, 0, xa[b:b + 1], h[b:b + 1], hold, out[b:b + 1])


@jit
def _neighborhood_lanes(indptr, nbr, w, g, y, y0, leader, out):
    for b in range(y.shape[0]):
        neighborhood_lane(indptr, nbr, w, g, y[b], y0[b], leader, out[b])


@jit
def _norm_lanes(phi, norm_kind, out):
    work = np.empty(phi.shape[2] * phi.shape[3])
    for b in range(phi.shape[0]):
        out[b] = norm_lane(phi, b, 0, 0, phi.shape[3], norm_kind, work)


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
    out = np.empty(lanes.shape[0])
    _norm_lanes(lanes[:, None], code, out)
    return out.reshape(lead)


def neighborhood_error(adjacency, pinning, y, y0=None):
    """xi_i = sum_j a_ij (y_j - y_i) + g_i (y0 - y_i) (docs/algorithm.rst step 2, eq3).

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
    _neighborhood_lanes(indptr, nbr, w, g, ys, y0s, leader, out)
    return out.reshape(lead + (N, n))


def dos_compensate(chi_prev, xa, h, hold: bool):
    """Step 4 (eq4): chi(k) = H xa + (I - H) chi(k-1) with the hold (``hold=True``),
    or chi(k) = H xa without compensation (the ``mfac`` baseline).

    ``h`` holds the per-component flags (1 received, 0 jammed); without the
    hold ``chi_prev`` is not used.
    """
    xa, h = _f64(xa), _f64(h)
    chi_prev = _f64(chi_prev) if hold else np.zeros(xa.shape[-1:])
    shape = np.broadcast_shapes(xa.shape, h.shape, chi_prev.shape)
    lead, tail = shape[:-1], shape[-1:]
    out = np.empty((int(np.prod(lead, dtype=int)),) + tail)
    _hold_lanes(_lanes(chi_prev, lead, tail)[:, None], _lanes(xa, lead, tail), _lanes(h, lead, tail), bool(hold), out)
    return out.reshape(shape)


def eta_lanes(eta, lead, L):
    """eta as lanes (len, L), L = Ly + Lu: a per-lane scalar broadcasts to eta_1 .. eta_L; for
    L > 1 the last axis of an array holds eta_1 .. eta_L."""
    eta = _f64(eta)
    if L == 1 or eta.ndim == 0:
        eta = eta[..., None]
    return _lanes(eta, lead, (L,))


def controller_step(state: State, chi, gains: Gains, scheme: str = "resilient", y=None):
    """Steps 5-10 (eq10, eq11, eq12, eq6-eq9) for one step k, given chi(k) from :func:`dos_compensate`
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
    ctl = Ctl(*(x[:, None] for x in (u, du, du_past, dy, y_prev, phi, chi_prev, chih, thh, dh, deh)))
    prm = Params(eta=eta_lanes(eta_a, lead, Ly + Lu), rho=rho, lam=lam, mu=mu, l=_lanes(lvec, lead, (8,)),
                 phi0=_lanes(phi0, lead, (n, L)), eps1=eps1, eps2=eps2)
    _controller_lanes(ctl, prm, _lanes(chi, lead, vec_n), yk, code, SCHEME_CODE[scheme], output, chit, reset)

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
