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
- the batched engine (:mod:`rmfac.sim.batch`), which calls the lane functions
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

from rmfac import jitcache

__all__ = ["Gains", "State", "StepOutput", "Ctl", "Params", "singular_extremes", "norm_lane", "hold_lane",
           "neighborhood_lane", "controller_lane", "neighbor_lists", "form_sizes", "initial_state", "matrix_norm",
           "neighborhood_error", "dos_compensate", "eta_lanes", "controller_step", "step"]

jitcache.refresh()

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
    Here n is the output dimension and m the input dimension of an agent; the
    MFAC family (docs/family.rst) widens the PPJM to ``n x L`` with
    ``L = n Ly + m Lu``.

    Parameters
    ----------
    eta : float or array_like
        Control-law step eta (eq12), shape ``(...)``. For ``Ly + Lu > 1`` (PFDL,
        FFDL) the last axis may hold eta_1 .. eta_{Ly+Lu}, shape ``(..., Ly + Lu)``;
        a scalar means the same value for every j.
    rho : float or array_like
        Estimator step rho of the PPJM estimate (eq10), shape ``(...)``.
    lam : float or array_like
        Estimator weight lambda (eq10), shape ``(...)``.
    mu : float or array_like
        Control-law weight mu (eq12), shape ``(...)``.
    l : array_like
        Observer gains l1 .. l8, shape ``(..., 8)``: l1, l2, l3 in the control law
        (eq12) and eq6, l4 .. l6 in eq7, l7 in eq8, l8 in eq9. Only the
        ``resilient`` scheme uses them.
    phi0 : array_like
        Initial PPJM Phi0, also the value of the reset (eq11), shape
        ``(..., n, m)``; ``(..., n, n Ly + m Lu)`` for PFDL and FFDL.
    eps1 : float or array_like, default 1e-5
        Reset threshold on ||Phi(k)|| (eq11).
    eps2 : float or array_like, default 1e-5
        Reset threshold on |du(k-1)| (on |H(k-1)| for PFDL and FFDL; eq11).
    matrix_norm : {"2", "fro"}, default "2"
        The matrix norm ||Phi|| of the reset test and of the control law: the
        2-norm (largest singular value) or the Frobenius norm.
    estimator : {"neighborhood", "output"}, default "neighborhood"
        What the PPJM explains: the neighbourhood error chi (the paper's
        estimator) or the agent's own output y (docs/family.rst).
    Ly : int, default 0
        Output pseudo-order of the dynamic linearisation (0 for CFDL and PFDL).
    Lu : int, default 1
        Input pseudo-order (1 for CFDL, the paper's form).
    hold_decay : float or array_like, default 1.0
        The DoS hold decay of step 4, in [0, 1]: a jammed component of chi keeps
        ``hold_decay`` times its last value (1: the paper's hold; 0: read as 0).
        Used by :func:`step` (and :func:`dos_compensate`), not by :func:`controller_step`.
    du_limit : float or array_like, default inf
        The limit of step 8 on each component of the control increment, > 0:
        ``du = clip(u_law - u(k-1), -du_limit, du_limit)``; a scalar or one value per
        input component, shape ``(..., m)``. All inf (the default): no limit, u(k) is the
        control law's value exactly.

    See Also
    --------
    form_sizes : (Ly, Lu, n, m) of the gains.
    initial_state : the state before step 0 for these gains.

    Examples
    --------
    The paper's scheme (CFDL, neighbourhood estimator) for n = m = 2:

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> gains = kernel.Gains(eta=0.1, rho=0.1, lam=1.0, mu=1.0, l=np.zeros(8),
    ...                      phi0=-np.eye(2))
    >>> gains.eps1, gains.matrix_norm, gains.estimator, gains.Ly, gains.Lu
    (1e-05, '2', 'neighborhood', 0, 1)
    >>> gains.hold_decay, gains.du_limit          # the paper's scheme: no remedy
    (1.0, inf)

    FFDL with Ly = 1, Lu = 2 for one output and one input (Phi0 is 1 x 3):

    >>> ffdl = kernel.Gains(eta=np.array([1.0, 1.0, 0.5]), rho=1.0, lam=1.0, mu=1.0,
    ...                     l=np.zeros(8), phi0=np.array([[0.0, 1.0, 0.0]]),
    ...                     estimator="output", Ly=1, Lu=2)
    >>> kernel.form_sizes(ffdl)          # (Ly, Lu, n, m)
    (1, 2, 1, 1)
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
    hold_decay: object = 1.0
    du_limit: object = math.inf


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

    Shapes: ``...`` are any leading batch axes, n the output and m the input
    dimension, ``L = n Ly + m Lu`` (``L = m`` for CFDL).

    Parameters
    ----------
    u : ndarray, shape (..., m)
        u(k-1), the input applied at the last step.
    du : ndarray, shape (..., m)
        du(k-1) = u(k-1) - u(k-2).
    phi : ndarray, shape (..., n, L)
        Phi(k-1), the PPJM estimate of the last step (after its reset test).
    chi : ndarray, shape (..., n)
        chi(k-1), the neighbourhood error that the controller received at the
        last step (after the DoS compensation of eq4).
    chih : ndarray, shape (..., n)
        chi-hat(k), the observer's estimate of chi for step k (eq6).
    thh : ndarray, shape (..., n)
        theta-hat(k), the estimate of the lumped disturbance (eq7).
    dh : ndarray, shape (..., n)
        d-hat(k), the estimate of the external disturbance (eq8).
    deh : ndarray, shape (..., n)
        delta-hat(k), the estimate of the FDI signal (eq9).
    du_past : ndarray, shape (..., Lu - 1, m), optional
        du(k-2) .. du(k-Lu); None reads as zeros.
    dy : ndarray, shape (..., Ly, n), optional
        dy(k-1) .. dy(k-Ly); None reads as zeros.
    y_prev : ndarray, shape (..., n), optional
        y(k-1), used by the output estimator only; NaN or None: not measured yet.

    See Also
    --------
    initial_state : the state before step 0.
    controller_step : returns the state for the next step.

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac import kernel
    >>> gains = kernel.Gains(eta=0.1, rho=0.1, lam=1.0, mu=1.0, l=np.zeros(8),
    ...                      phi0=-np.eye(2))
    >>> state = kernel.initial_state(gains, u_init=np.array([1.0, 2.0]))
    >>> state.u, state.phi.shape, float(state.phi[0, 0])
    (array([1., 2.]), (2, 2), -1.0)
    >>> state.du_past.shape, state.dy.shape       # CFDL: no older increments
    ((0, 2), (0, 2))

    The paper's scheme built by hand, without the PFDL/FFDL fields:

    >>> z = np.zeros(2)
    >>> state = kernel.State(u=z, du=z, phi=-np.eye(2), chi=np.array([0.5, -0.5]),
    ...                      chih=z, thh=z, dh=z, deh=z)
    >>> state.du_past is None
    True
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
    """What one controller step produces at step k (recorded by the drivers).

    Shapes as in :class:`State`: ``...`` are the leading batch axes, n the
    output and m the input dimension, ``L = n Ly + m Lu``. The observer values
    are those used at step k, before the update of step 9; for the baselines
    (``mfac``, ``dos-compensation``) ``chi_tilde`` is 0 and the hats keep the
    values of the state.

    Parameters
    ----------
    u : ndarray, shape (..., m)
        u(k), the input of the control law (eq12).
    phi : ndarray, shape (..., n, L)
        Phi(k), the PPJM estimate after the reset test (eq10, eq11).
    reset : ndarray of bool, shape (...)
        Whether the reset (eq11) fired at step k.
    chi_hat : ndarray, shape (..., n)
        chi-hat(k).
    chi_tilde : ndarray, shape (..., n)
        chi-tilde(k) = chi(k) - chi-hat(k), the observer error.
    theta_hat : ndarray, shape (..., n)
        theta-hat(k).
    d_hat : ndarray, shape (..., n)
        d-hat(k).
    delta_hat : ndarray, shape (..., n)
        delta-hat(k).

    See Also
    --------
    controller_step, step : return one.

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac import kernel
    >>> gains = kernel.Gains(eta=0.1, rho=0.1, lam=1.0, mu=1.0, l=np.zeros(8),
    ...                      phi0=-np.eye(1))
    >>> state = kernel.initial_state(gains, u_init=np.zeros(1))
    >>> _, out = kernel.controller_step(state, np.array([2.0]), gains)
    >>> out.u, out.reset, out.chi_hat, out.chi_tilde
    (array([0.]), array(True), array([0.]), array([2.]))
    """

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
    y(k-1), Phi(k-1) ``(B, N, n, L)``, chi(k-1) and the observer hats used at step k.

    B is the number of variants (scenarios run side by side), N of agents, n the
    output and m the input dimension, ``L = n Ly + m Lu``. Every field is a
    C-contiguous float64 array; :func:`controller_lane` updates lane (b, i) in
    place to the values stored for step k+1.

    Parameters
    ----------
    u : ndarray, shape (B, N, m)
        u(k-1).
    du : ndarray, shape (B, N, m)
        du(k-1) = u(k-1) - u(k-2).
    du_past : ndarray, shape (B, N, Lu - 1, m)
        du(k-2) .. du(k-Lu).
    dy : ndarray, shape (B, N, Ly, n)
        dy(k-1) .. dy(k-Ly).
    y_prev : ndarray, shape (B, N, n)
        y(k-1) (output estimator; NaN before step 0: not measured yet).
    phi : ndarray, shape (B, N, n, L)
        Phi(k-1).
    chi_prev : ndarray, shape (B, N, n)
        chi(k-1).
    chih : ndarray, shape (B, N, n)
        chi-hat(k).
    thh : ndarray, shape (B, N, n)
        theta-hat(k).
    dh : ndarray, shape (B, N, n)
        d-hat(k).
    deh : ndarray, shape (B, N, n)
        delta-hat(k).

    See Also
    --------
    State : the same values for the NumPy-level functions.
    Params : the gains that go with it.

    Examples
    --------
    The initial state of B = 2 variants of N = 3 agents with n = m = 1 (CFDL):

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> B, N, n, m, Ly, Lu = 2, 3, 1, 1, 0, 1
    >>> L = n * Ly + m * Lu
    >>> z = np.zeros((B, N, n))
    >>> c = kernel.Ctl(u=np.zeros((B, N, m)), du=np.zeros((B, N, m)),
    ...                du_past=np.zeros((B, N, Lu - 1, m)), dy=np.zeros((B, N, Ly, n)),
    ...                y_prev=np.full((B, N, n), np.nan), phi=np.full((B, N, n, L), -1.0),
    ...                chi_prev=z.copy(), chih=z.copy(), thh=z.copy(), dh=z.copy(), deh=z.copy())
    >>> c.phi.shape, c.du_past.shape
    ((2, 3, 1, 1), (2, 3, 0, 1))
    """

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
    """Per-variant gains: ``eta`` (B, Ly+Lu), ``rho`` .. ``eps2`` (B,), ``l`` (B, 8), ``phi0`` (B, n, L),
    ``hold_decay`` (B,), ``du_limit`` (B, m).

    The fields of :class:`Gains` as C-contiguous float64 arrays, one row per
    variant b (B variants, n the output dimension, ``L = n Ly + m Lu``); the
    options of :class:`Gains` (norm, estimator) are arguments of
    :func:`controller_lane`, and Ly, Lu are read from the shapes of :class:`Ctl`.

    Parameters
    ----------
    eta : ndarray, shape (B, Ly + Lu)
        Control-law steps eta_1 .. eta_{Ly+Lu} (eq12; CFDL: eta).
    rho : ndarray, shape (B,)
        Estimator step (eq10).
    lam : ndarray, shape (B,)
        Estimator weight lambda (eq10).
    mu : ndarray, shape (B,)
        Control-law weight (eq12).
    l : ndarray, shape (B, 8)
        Observer gains l1 .. l8 (eq6-eq9, eq12).
    phi0 : ndarray, shape (B, n, L)
        Initial PPJM and reset value (eq11).
    eps1 : ndarray, shape (B,)
        Reset threshold on ||Phi(k)|| (eq11).
    eps2 : ndarray, shape (B,)
        Reset threshold on |H(k-1)| (CFDL: |du(k-1)|; eq11).
    hold_decay : ndarray, shape (B,)
        DoS hold decay of step 4 (1: the paper's hold); read by the callers of
        :func:`hold_lane`, not by :func:`controller_lane`.
    du_limit : ndarray, shape (B, m)
        Limit on each component of the control increment (step 8); all inf: no limit.

    Examples
    --------
    The gains of one variant (B = 1) of the paper's scheme with n = m = 1:

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> B = 1
    >>> p = kernel.Params(eta=np.full((B, 1), 0.1), rho=np.full(B, 0.1), lam=np.ones(B),
    ...                   mu=np.ones(B), l=np.zeros((B, 8)), phi0=np.full((B, 1, 1), -1.0),
    ...                   eps1=np.full(B, 1e-5), eps2=np.full(B, 1e-5),
    ...                   hold_decay=np.ones(B), du_limit=np.full((B, 1), np.inf))
    >>> p.phi0.shape, float(p.eta[0, 0]), p.du_limit.shape
    ((1, 1, 1), 0.1, (1, 1))
    """

    eta: np.ndarray
    rho: np.ndarray
    lam: np.ndarray
    mu: np.ndarray
    l: np.ndarray  # noqa: E741
    phi0: np.ndarray
    eps1: np.ndarray
    eps2: np.ndarray
    hold_decay: np.ndarray
    du_limit: np.ndarray


@lane
def singular_extremes(phi, b, i, c0, m, work):
    """(largest, smallest) singular value of the n x m block ``phi[b, i, :, c0:c0 + m]`` (the
    smallest of its min(n, m) singular values). Closed forms for min(n, m) <= 2 (free of
    cancellation where the two values are close), one-sided Jacobi otherwise (in ``work``,
    scratch of at least n m entries); NaN for a non-finite matrix.

    Compiled (numba): a call inlined into the compiled loops of a body compiled once (inlined, the body
    was compiled again into every caller, a third of the first run's compile time); callable from Python too.

    Parameters
    ----------
    phi : ndarray, shape (B, N, n, L)
        PPJM estimates of B variants and N agents (the layout of :class:`Ctl`), float64.
    b : int
        Variant of the lane.
    i : int
        Agent of the lane.
    c0 : int
        First column of the block (``c0 + m <= L``).
    m : int
        Number of columns of the block.
    work : ndarray, shape (n m,) or longer
        float64 scratch, overwritten (only when min(n, m) > 2).

    Returns
    -------
    smax : float
        The largest singular value of the block (its 2-norm); NaN if the block is not finite.
    smin : float
        The smallest of its min(n, m) singular values; NaN if the block is not finite.

    See Also
    --------
    norm_lane, matrix_norm

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac import kernel
    >>> phi = np.array([[3.0, 0.0], [0.0, -4.0]]).reshape(1, 1, 2, 2)   # B = N = 1, n = m = 2
    >>> kernel.singular_extremes(phi, 0, 0, 0, 2, np.empty(4))
    (4.0, 3.0)

    A 3 x 3 block (one-sided Jacobi), and the first column alone (3 x 1):

    >>> phi = np.diag([1.0, -2.0, 0.5]).reshape(1, 1, 3, 3)
    >>> kernel.singular_extremes(phi, 0, 0, 0, 3, np.empty(9))
    (2.0, 0.5)
    >>> kernel.singular_extremes(phi, 0, 0, 0, 1, np.empty(9))
    (1.0, 1.0)
    """
    return _extremes(phi, np.int64(b), np.int64(i), np.int64(c0), np.int64(m), work)   # one signature (no literals)


@hot   # not inlined (numba): compiled once, not into each of its callers; LLVM still inlines it where it pays
def _extremes(phi, b, i, c0, m, work):
    """The body of :func:`singular_extremes` (int64 indices)."""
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


@hot   # not inlined: only blocks with min(n, m) > 2 run it, and inlined it would be compiled into every caller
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
    """||phi[b, i, :, c0:c0 + m]||: the 2-norm (``norm_kind`` 0) or the Frobenius norm (1), steps 6 and 8.

    Compiled (numba) and inlined into the compiled loops; callable from Python too.

    Parameters
    ----------
    phi : ndarray, shape (B, N, n, L)
        PPJM estimates of B variants and N agents (the layout of :class:`Ctl`), float64.
    b : int
        Variant of the lane.
    i : int
        Agent of the lane.
    c0 : int
        First column of the block (``c0 + m <= L``).
    m : int
        Number of columns of the block.
    norm_kind : int
        0 for the 2-norm, 1 for the Frobenius norm (``NORM_CODE`` of ``"2"``, ``"fro"``).
    work : ndarray, shape (n m,) or longer
        float64 scratch for :func:`singular_extremes`, overwritten.

    Returns
    -------
    float
        The norm of the block; NaN if the block is not finite.

    See Also
    --------
    matrix_norm : the same over any batch axes.

    Examples
    --------
    Calling the lane from Python compiles it as a function of its own (a few
    seconds); the example runs it through the compiled loop of
    :func:`matrix_norm`, ``_norm_lanes`` (this lane on the whole matrix of every
    variant b, agent axis of length 1), which any call of :func:`matrix_norm` has
    compiled already. Two variants (B = 2) of a 2 x 2 matrix:

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> phi = np.array([[[3.0, 0.0], [0.0, -4.0]], [[1.0, 1.0], [1.0, 1.0]]])[:, None]
    >>> phi.shape                                   # (B, N, n, m)
    (2, 1, 2, 2)
    >>> out = np.empty(2)
    >>> kernel._norm_lanes(phi, 0, out)             # norm_kind 0: the 2-norm
    >>> out
    array([4., 2.])
    >>> kernel._norm_lanes(phi, 1, out)             # norm_kind 1: Frobenius
    >>> out
    array([5., 2.])
    """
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
def hold_lane(chi_prev, b, i, xa, h, hold, decay, out):
    """Step 4 (eq4, read as a hold) for agent i of variant b: out_i = H xa_i + decay (I - H) chi(k-1)
    (``hold``), or H xa_i. ``chi_prev``: chi(k-1) (B, N, n); ``xa``, ``h``, ``out``: (N, n).
    Evaluated component-wise as ``h xa + decay * ((1 - h) chi(k-1))``: with ``decay`` = 1
    (the paper's hold) exactly ``h xa + (1 - h) chi(k-1)``.

    Compiled (numba) and inlined into the compiled loops; callable from Python too.
    B is the number of variants, N of agents, n the output dimension.

    Parameters
    ----------
    chi_prev : ndarray, shape (B, N, n)
        chi(k-1) of every variant and agent (read only with ``hold``).
    b : int
        Variant of the lane.
    i : int
        Agent of the lane.
    xa : ndarray, shape (N, n)
        The measured neighbourhood errors xi^a(k) of the agents of variant b (step 2).
    h : ndarray, shape (N, n)
        The DoS flags h(k) of step 3, one per component: 1 received, 0 jammed.
    hold : bool
        Hold the last received value (eq4; schemes ``resilient`` and
        ``dos-compensation``), or read a jammed component as 0 (``mfac``).
    decay : float
        The hold decay in [0, 1] (``hold_decay``; 1: the paper's hold, 0: a jammed
        component reads 0 as without the hold); not read without ``hold``.
    out : ndarray, shape (N, n)
        Row i receives chi_i(k); the other rows are not touched.

    See Also
    --------
    dos_compensate : the same over any batch axes.

    Examples
    --------
    One variant of one agent with n = 2, the second component jammed:

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> chi_prev = np.array([[[1.0, 2.0]]])           # (B, N, n) = (1, 1, 2)
    >>> xa, h = np.array([[5.0, 6.0]]), np.array([[1.0, 0.0]])
    >>> out = np.empty((1, 2))
    >>> kernel.hold_lane(chi_prev, 0, 0, xa, h, True, 1.0, out)
    >>> out                                           # held: chi(k-1)
    array([[5., 2.]])
    >>> kernel.hold_lane(chi_prev, 0, 0, xa, h, True, 0.25, out)
    >>> out                                           # hold decay 0.25: 0.25 chi(k-1)
    array([[5. , 0.5]])
    >>> kernel.hold_lane(chi_prev, 0, 0, xa, h, False, 1.0, out)
    >>> out                                           # mfac baseline: lost reads 0
    array([[5., 0.]])
    """
    for q in range(xa.shape[1]):
        r = h[i, q] * xa[i, q]
        out[i, q] = r + decay * ((1.0 - h[i, q]) * chi_prev[b, i, q]) if hold else r


@lane
def neighborhood_lane(indptr, nbr, w, g, y, y0, leader, out):
    """Step 2 (eq3, signs of its global form) for all agents of one scenario: out_i = sum_j a_ij (y_j - y_i) +
    g_i (y0 - y_i), the sum over the neighbour list (CSR: row i holds the j with a_ij > 0
    in ascending order, ``nbr[indptr[i]:indptr[i+1]]`` with weights ``w``, see
    :func:`neighbor_lists`); ``y`` (N, n); the pinning term only when ``leader``.

    Compiled (numba) and inlined into the compiled loops; callable from Python too.
    N is the number of agents, n the output dimension, nnz the number of edges.

    Parameters
    ----------
    indptr : ndarray of int64, shape (N + 1,)
        Row pointers: the neighbours of agent i are ``nbr[indptr[i]:indptr[i + 1]]``.
    nbr : ndarray of int64, shape (nnz,)
        Neighbour indices j.
    w : ndarray, shape (nnz,)
        Edge weights a_ij.
    g : ndarray, shape (N,)
        Pinning gains g_i.
    y : ndarray, shape (N, n)
        The outputs y_j(k) (true or measured).
    y0 : ndarray, shape (n,)
        The leader's output y0(k) (read only when ``leader``).
    leader : bool
        Whether to add the pinning term (False: leaderless).
    out : ndarray, shape (N, n)
        Receives xi_i(k) for every agent.

    See Also
    --------
    neighborhood_error : the same over any batch axes, from a dense adjacency.

    Examples
    --------
    Agent 0 hears agent 1, agent 1 hears the leader:

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> indptr, nbr, w = kernel.neighbor_lists(np.array([[0.0, 1.0], [0.0, 0.0]]))
    >>> out = np.empty((2, 1))
    >>> kernel.neighborhood_lane(indptr, nbr, w, np.array([0.0, 1.0]),
    ...                          np.array([[1.0], [3.0]]), np.array([5.0]), True, out)
    >>> out
    array([[2.],
           [2.]])
    """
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
    The increment limit ``p.du_limit[b]`` (one value per input component) applies to the law of
    either estimator: when some component is finite, du = clip(u_law - u(k-1), -du_limit, du_limit)
    and u(k) = u(k-1) + du in every component; when all are inf, u(k) = u_law exactly. Steps 9
    and 10 use this du.

    Compiled (numba) and inlined into the compiled loops (the batched engine's
    ``rmfac.sim.batch.variant_step``, the python-control blocks and the loop of
    :func:`controller_step`). B is the number of variants, N of agents, n the
    output and m the input dimension, ``L = n Ly + m Lu``; Ly and Lu are read
    from the shapes of ``c.dy`` and ``c.du_past``.

    Parameters
    ----------
    c : Ctl
        The controller states (leading axes (B, N)); lane (b, i) is updated in place.
    p : Params
        The gains (leading axis B); row b is read.
    b : int
        Variant of the lane.
    i : int
        Agent of the lane.
    chi : ndarray, shape (N, n)
        chi(k) of the agents of variant b (after step 4); row i is read.
    yk : ndarray, shape (N, n)
        The measured outputs y(k); row i is read by the output estimator only.
    chit : ndarray, shape (N, n)
        Row i receives chi-tilde(k) (0 unless ``scheme`` is 0).
    hv : ndarray, shape (L,)
        float64 scratch; receives H(k-1).
    work : ndarray, shape (n L,)
        float64 scratch for the norms (:func:`norm_lane`).
    norm_kind : int
        0 for the matrix 2-norm, 1 for the Frobenius norm (``NORM_CODE``).
    scheme : int
        0 ``resilient``, 1 ``mfac``, 2 ``dos-compensation`` (``SCHEME_CODE``).
    output : bool
        The output estimator (docs/family.rst) instead of the neighbourhood estimator.

    Returns
    -------
    bool
        Whether the reset (eq11) fired.

    See Also
    --------
    controller_step : the same over any batch axes, on a :class:`State`.

    Examples
    --------
    Calling the lane from Python compiles it as a function of its own (about
    half a minute); the example runs it through the compiled loop of
    :func:`controller_step`, ``_controller_lanes`` (this lane for every variant b,
    agent axis of length 1), which any call of :func:`controller_step` has
    compiled already. One variant of one agent, n = m = 1, scheme ``mfac``:

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> B, N, n, m = 1, 1, 1, 1
    >>> z = np.zeros((B, N, n))
    >>> c = kernel.Ctl(u=np.zeros((B, N, m)), du=np.zeros((B, N, m)),
    ...                du_past=np.zeros((B, N, 0, m)), dy=np.zeros((B, N, 0, n)),
    ...                y_prev=np.full((B, N, n), np.nan), phi=np.full((B, N, n, m), -1.0),
    ...                chi_prev=z.copy(), chih=z.copy(), thh=z.copy(), dh=z.copy(), deh=z.copy())
    >>> p = kernel.Params(eta=np.full((B, 1), 0.1), rho=np.full(B, 0.1), lam=np.ones(B),
    ...                   mu=np.ones(B), l=np.zeros((B, 8)), phi0=np.full((B, n, m), -1.0),
    ...                   eps1=np.full(B, 1e-5), eps2=np.full(B, 1e-5),
    ...                   hold_decay=np.ones(B), du_limit=np.full((B, m), np.inf))
    >>> chi, yk, chit = np.array([[2.0]]), np.zeros((B, n)), np.zeros((B, n))
    >>> reset = np.zeros(B, dtype=bool)
    >>> kernel._controller_lanes(c, p, chi, yk, 0, 1, False, chit, reset)
    >>> bool(reset[0]), c.u, c.chi_prev       # u(0) = 0 - 0.1 * (-1) * 2 / (1 + 1)
    (True, array([[[0.1]]]), array([[[2.]]]))

    The same step with the increment limit du_limit = 0.04: du(0) = clip(0.1, -0.04, 0.04):

    >>> c.u[:], c.du[:], c.chi_prev[:] = 0.0, 0.0, 0.0
    >>> c.phi[:] = -1.0
    >>> kernel._controller_lanes(c, p._replace(du_limit=np.full((B, m), 0.04)), chi, yk, 0, 1, False, chit, reset)
    >>> c.u, c.du
    (array([[[0.04]]]), array([[[0.04]]]))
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
    # step 8's increment limit (docs/algorithm.rst, "Remedies"): on when some component is finite
    limited = False
    for q in range(m):
        if p.du_limit[b, q] < math.inf:
            limited = True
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
            _increment(u, du, b, i, q, u[b, i, q] + acc / dd, limited, p.du_limit[b, q])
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
            _increment(u, du, b, i, q, u[b, i, q] - e0 * (acc / dd), limited, p.du_limit[b, q])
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


@lane
def _increment(u, du, b, i, q, u_law, limited, lim):
    """Step 8's last part for component q of lane (b, i): du = u_law - u(k-1), clipped to
    [-lim, lim] and u(k) = u(k-1) + du when ``limited``; else u(k) = u_law exactly (the paper's)."""
    d = u_law - u[b, i, q]
    if limited:
        if d > lim:
            d = lim
        elif d < -lim:
            d = -lim
        u[b, i, q] = u[b, i, q] + d
    else:
        u[b, i, q] = u_law
    du[b, i, q] = d


@jit
def _controller_lanes(c, p, chi, yk, norm_kind, scheme, output, chit, reset):
    """controller_lane for every lane b (agent axis of length 1); ``chi``, ``yk``, ``chit`` (B, n)."""
    hv = np.empty(c.phi.shape[3])
    work = np.empty(c.phi.shape[2] * c.phi.shape[3])
    for b in range(c.u.shape[0]):
        reset[b] = controller_lane(c, p, b, 0, chi[b:b + 1], yk[b:b + 1], chit[b:b + 1], hv, work, norm_kind,
                                   scheme, output)


@jit
def _hold_lanes(chi_prev, xa, h, hold, decay, out):
    for b in range(xa.shape[0]):
        hold_lane(chi_prev, b, 0, xa[b:b + 1], h[b:b + 1], hold, decay[b], out[b:b + 1])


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

    Parameters
    ----------
    adjacency : array_like, shape (N, N)
        The adjacency matrix [a_ij] of N agents: a_ij is the weight with which
        agent i hears agent j.

    Returns
    -------
    indptr : ndarray of int64, shape (N + 1,)
        Row pointers: the neighbours of agent i are ``nbr[indptr[i]:indptr[i + 1]]``.
    nbr : ndarray of int64, shape (nnz,)
        The neighbours j, row by row, ascending in each row.
    w : ndarray of float64, shape (nnz,)
        Their weights a_ij.

    See Also
    --------
    neighborhood_lane : uses them.

    Examples
    --------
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
    """(Ly, Lu, n, m) of the gains: Phi0 is n x (n Ly + m Lu).

    Parameters
    ----------
    gains : Gains
        The controller parameters; ``gains.phi0`` (its last two axes),
        ``gains.Ly`` and ``gains.Lu`` are read.

    Returns
    -------
    Ly : int
        Output pseudo-order.
    Lu : int
        Input pseudo-order.
    n : int
        Output dimension (rows of Phi0).
    m : int
        Input dimension.

    Raises
    ------
    ValueError
        If the columns of Phi0 are not n Ly + m Lu for some m >= 1.

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac import kernel
    >>> gains = kernel.Gains(eta=0.1, rho=0.1, lam=1.0, mu=1.0, l=np.zeros(8),
    ...                      phi0=-np.eye(2, 3))
    >>> kernel.form_sizes(gains)                     # CFDL, n = 2, m = 3
    (0, 1, 2, 3)
    >>> kernel.form_sizes(gains._replace(Lu=3))      # PFDL: 3 = m Lu, m = 1
    (0, 3, 2, 1)
    """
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

    Parameters
    ----------
    gains : Gains
        The controller parameters; Phi0 and the form (Ly, Lu) are read.
    u_init : array_like, shape (..., m)
        u(-1), the input before step 0.
    batch_shape : tuple of int, default ()
        Leading batch axes of the state, broadcast with those of ``u_init`` and
        ``gains.phi0``.

    Returns
    -------
    State
        Fresh arrays with the leading axes ``...`` of the broadcast: ``u``
        ``(..., m)``, ``phi`` ``(..., n, n Ly + m Lu)``, the others as in :class:`State`.

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac import kernel
    >>> gains = kernel.Gains(eta=0.1, rho=0.1, lam=1.0, mu=1.0, l=np.zeros(8),
    ...                      phi0=-np.eye(2))
    >>> state = kernel.initial_state(gains, u_init=np.array([0.5, 1.0]), batch_shape=(3,))
    >>> state.u.shape, state.phi.shape, state.chih.shape
    ((3, 2), (3, 2, 2), (3, 2))
    >>> state.u[0], state.du[0], state.y_prev[0]
    (array([0.5, 1. ]), array([0., 0.]), array([nan, nan]))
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

    Parameters
    ----------
    phi : array_like, shape (..., n, m)
        Matrices over any leading batch axes.
    kind : {"2", "fro"}, default "2"
        The 2-norm (largest singular value) or the Frobenius norm.

    Returns
    -------
    ndarray, shape (...)
        The norms (a 0-d array for a single matrix).

    Raises
    ------
    ValueError
        For an unknown ``kind``.

    See Also
    --------
    norm_lane, singular_extremes : the compiled lanes it runs.

    Examples
    --------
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

    Parameters
    ----------
    adjacency : array_like, shape (N, N)
        The adjacency matrix [a_ij]: a_ij is the weight with which agent i hears agent j.
    pinning : array_like, shape (N,)
        The pinning gains g_i (the weight with which agent i hears the leader).
    y : array_like, shape (..., N, n)
        The outputs of the N agents (true or measured), over any leading batch axes.
    y0 : array_like, shape (..., n), optional
        The leader's output y0(k); None (or all g_i = 0) drops the pinning term.

    Returns
    -------
    ndarray, shape (..., N, n)
        xi_i(k) of every agent; the leading axes broadcast those of ``y`` and ``y0``.

    See Also
    --------
    neighborhood_lane : the compiled lane it runs.

    Examples
    --------
    Agent 0 hears agent 1, agent 1 hears the leader:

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


def dos_compensate(chi_prev, xa, h, hold: bool, decay=1.0):
    """Step 4 (eq4): chi(k) = H xa + decay (I - H) chi(k-1) with the hold (``hold=True``),
    or chi(k) = H xa without compensation (the ``mfac`` baseline).

    ``h`` holds the per-component flags (1 received, 0 jammed); without the
    hold ``chi_prev`` is not used. ``decay`` is the hold decay ``hold_decay``
    (1, the default: the paper's hold), evaluated as ``h xa + decay * ((1 - h) chi(k-1))``.

    Parameters
    ----------
    chi_prev : array_like, shape (..., n)
        chi(k-1) (chi(-1) = 0 before step 0).
    xa : array_like, shape (..., n)
        The measured neighbourhood error xi^a(k) (step 2).
    h : array_like, shape (..., n)
        The DoS flags h(k) of step 3, one per component: 1 received, 0 jammed.
    hold : bool
        Hold the last received value (schemes ``resilient`` and
        ``dos-compensation``) or not (``mfac``).
    decay : float or array_like, shape (...), default 1.0
        The hold decay in [0, 1] (``hold_decay``), one per lane of the leading axes
        or one for all; not used without the hold.

    Returns
    -------
    ndarray, shape (..., n)
        chi(k); the leading axes broadcast those of the inputs.

    See Also
    --------
    hold_lane : the compiled lane it runs.

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac import kernel
    >>> chi_prev, xa, h = np.array([1.0, 2.0]), np.array([5.0, 6.0]), np.array([1.0, 0.0])
    >>> kernel.dos_compensate(chi_prev, xa, h, hold=True)     # second component held
    array([5., 2.])
    >>> kernel.dos_compensate(chi_prev, xa, h, hold=False)    # lost reads 0
    array([5., 0.])
    >>> kernel.dos_compensate(chi_prev, xa, h, hold=True, decay=0.5)   # held at half
    array([5., 1.])
    """
    xa, h = _f64(xa), _f64(h)
    chi_prev = _f64(chi_prev) if hold else np.zeros(xa.shape[-1:])
    decay = _f64(decay)
    shape = np.broadcast_shapes(xa.shape, h.shape, chi_prev.shape, decay.shape + (1,))
    lead, tail = shape[:-1], shape[-1:]
    out = np.empty((int(np.prod(lead, dtype=int)),) + tail)
    _hold_lanes(_lanes(chi_prev, lead, tail)[:, None], _lanes(xa, lead, tail), _lanes(h, lead, tail), bool(hold),
                _lanes(decay, lead, ()), out)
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
    MFAC form (:mod:`rmfac.model.gains`); the paper's scheme is the default
    (neighbourhood estimator, CFDL). ``gains.du_limit`` (default inf: none) limits
    each component of the increment du(k) = u(k) - u(k-1).

    Parameters
    ----------
    state : State
        The stored values of step k-1 (:func:`initial_state` before step 0), over
        any leading batch axes ``...``.
    chi : array_like, shape (..., n)
        chi(k), the neighbourhood error after the DoS compensation of step 4.
    gains : Gains
        The controller parameters; their leading axes broadcast with the state's.
    scheme : {"resilient", "mfac", "dos-compensation"}, default "resilient"
        The paper's observer-based scheme or one of the two baselines.
    y : array_like, shape (..., n), optional
        The agent's measured output y(k); required by the output estimator
        (``gains.estimator == "output"``), not used otherwise.

    Returns
    -------
    next_state : State
        The values stored for step k+1 (u(k), du(k), Phi(k), chi(k), the updated
        observer hats, ...), over the broadcast leading axes.
    output : StepOutput
        u(k), Phi(k), whether the reset fired and the observer values used at step k.

    Raises
    ------
    ValueError
        For an unknown ``scheme``, ``gains.estimator`` or ``gains.matrix_norm``, a
        Phi0 that does not fit ``gains.Ly``, ``gains.Lu``, or the output estimator
        without ``y``.

    See Also
    --------
    step : steps 4-10.
    controller_lane : the compiled lane it runs.

    Examples
    --------
    Step 0 of one agent (n = m = 1), scheme ``mfac``, from the default initial values:

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> gains = kernel.Gains(eta=0.1, rho=0.1, lam=1.0, mu=1.0, l=np.zeros(8),
    ...                      phi0=-np.eye(1))
    >>> state = kernel.initial_state(gains, u_init=np.zeros(1))
    >>> nxt, out = kernel.controller_step(state, np.array([2.0]), gains, scheme="mfac")
    >>> out.u, bool(out.reset), nxt.chi          # u = 0 - 0.1 * (-1) * 2 / (1 + 1)
    (array([0.1]), True, array([2.]))

    Two variants side by side, the gain eta as a batch axis:

    >>> gains2 = gains._replace(eta=np.array([0.1, 0.2]))
    >>> _, out = kernel.controller_step(state, np.array([2.0]), gains2, scheme="mfac")
    >>> out.u
    array([[0.1],
           [0.2]])

    The increment limit du_limit = 0.04 clips du(0) = 0.1:

    >>> nxt, out = kernel.controller_step(state, np.array([2.0]), gains._replace(du_limit=0.04), scheme="mfac")
    >>> out.u, nxt.du
    (array([0.04]), array([0.04]))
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
    scal = [_f64(x) for x in (gains.rho, gains.lam, gains.mu, gains.eps1, gains.eps2, gains.hold_decay)]
    eta_a = _f64(gains.eta)
    lvec, phi0 = _f64(gains.l), _f64(gains.phi0)
    dul = _f64(gains.du_limit)
    dul = dul[..., None] if dul.ndim == 0 else dul        # (..., m): a scalar means every component
    lead = np.broadcast_shapes(state.u.shape[:-1], phi_in.shape[:-2], chi.shape[:-1], lvec.shape[:-1],
                               phi0.shape[:-2], (eta_a.shape if Ly + Lu == 1 else eta_a.shape[:-1]),
                               dul.shape[:-1], *(s.shape for s in scal))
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
    rho, lam, mu, eps1, eps2, decay = (_lanes(s, lead, ()) for s in scal)
    chit = np.empty_like(chih)
    reset = np.empty(chih.shape[0], dtype=np.bool_)
    ctl = Ctl(*(x[:, None] for x in (u, du, du_past, dy, y_prev, phi, chi_prev, chih, thh, dh, deh)))
    prm = Params(eta=eta_lanes(eta_a, lead, Ly + Lu), rho=rho, lam=lam, mu=mu, l=_lanes(lvec, lead, (8,)),
                 phi0=_lanes(phi0, lead, (n, L)), eps1=eps1, eps2=eps2, hold_decay=decay,
                 du_limit=_lanes(dul, lead, (m,)))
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

    The hold of step 4 is on for ``resilient`` and ``dos-compensation``, off for
    ``mfac``; ``gains.hold_decay`` is its decay (1: the paper's hold).

    Parameters
    ----------
    state : State
        The stored values of step k-1 (:func:`initial_state` before step 0), over
        any leading batch axes ``...``.
    xa : array_like, shape (..., n)
        The measured neighbourhood error xi^a(k) (step 2).
    h : array_like, shape (..., n)
        The DoS flags h(k) of step 3, one per component: 1 received, 0 jammed.
    gains : Gains
        The controller parameters.
    scheme : {"resilient", "mfac", "dos-compensation"}, default "resilient"
        The paper's observer-based scheme or one of the two baselines.
    y : array_like, shape (..., n), optional
        The agent's measured output y(k), for the output estimator.

    Returns
    -------
    next_state : State
        The values stored for step k+1.
    output : StepOutput
        What the controller produced at step k.
    chi : ndarray, shape (..., n)
        chi(k), the neighbourhood error after the DoS compensation.

    See Also
    --------
    dos_compensate, controller_step : the two halves.

    Examples
    --------
    Two steps of one agent (n = m = 1) with the ``resilient`` scheme (l3 = 0.5);
    at step 1 the only component is jammed and chi holds its value:

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> gains = kernel.Gains(eta=0.1, rho=0.1, lam=1.0, mu=1.0,
    ...                      l=np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]),
    ...                      phi0=-np.eye(1))
    >>> state = kernel.initial_state(gains, u_init=np.zeros(1))
    >>> state, out, chi = kernel.step(state, np.array([2.0]), np.ones(1), gains)
    >>> chi, out.u, out.chi_tilde, state.chih    # u = 0.1 * 0.5 * 2 / 2
    (array([2.]), array([0.05]), array([2.]), array([0.95]))
    >>> state, out, chi = kernel.step(state, np.array([1.5]), np.zeros(1), gains)
    >>> chi, np.round(out.u, 6), bool(out.reset)
    (array([2.]), array([0.12375]), False)
    """
    chi = dos_compensate(state.chi, xa, h, hold=(scheme != "mfac"), decay=gains.hold_decay)
    nxt, out = controller_step(state, chi, gains, scheme, y=y)
    return nxt, out, chi
