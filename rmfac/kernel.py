"""The step kernel: the algorithm's steps 2 and 4-10 (neighbourhood error eq3, DoS hold eq4, PPJM
estimate eq10, reset eq11, control law eq12, observers eq6-eq9; docs/algorithm.rst), written once.

The algebra lives in small compiled (numba) functions that work on one agent
(a *lane*) of a block of W variants, the variant axis last: :func:`controller_lane`
(steps 5-10), :func:`hold_lane` (step 4), :func:`neighborhood_lane` (step 2) and
:func:`singular_extremes` (the norms). A single run is a block of W = 1.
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
           "neighborhood_lane", "controller_lane", "neighbor_lists", "form_sizes", "initial_state",
           "matrix_norm", "neighborhood_error", "dos_compensate", "eta_lanes", "controller_step", "step"]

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
# nothing, every buffer comes from the caller. NumPy's error model: a division is a plain IEEE
# division (no test for a zero divisor around it, which would keep the loops over the variants
# from being vectorised; the divisors of the algorithm are positive gains plus squares).
hot = nb.njit(cache=True, nogil=True, _nrt=False, error_model="numpy")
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
# The variant axis is the last one, contiguous: a lane works on agent i of a *block* of W
# variants (``c.u[i, q, v]``, v = 0..W-1), and each of its statements is a loop over v
# innermost, which the compiler turns into vector instructions across the variants where that is
# exact under IEEE arithmetic (+, -, *, /, sqrt, abs, comparisons and selections); the
# transcendental functions (hypot, pow, sin, cos) stay calls, one per variant. A single run is a
# block of W = 1. The lanes index the arrays in place instead of taking views: a view made inside
# a compiled loop costs a reference-count update on every call.

# rows of the per-agent work array ``t`` (N, WORK_ROWS, W) of controller_lane and singular_extremes
(_VV, _DEN, _PV, _RES, _FLIP, _NRM, _PN, _DD, _ACC, _PR, _LIM, _SMAX, _SMIN, _FRO, _FSMAX, _FSMIN, _FFRO, _SS, _GA,
 _GB, _GC, _HYP, _DET, WORK_ROWS) = range(24)
EXTREMES = _SMAX   # t[i, EXTREMES: EXTREMES + 3] after controller_lane: smax, smin, ||.||_F of Phi_{Ly+1}
PNORM = _PN        # t[i, PNORM] after controller_lane: ||Phi_{Ly+1}|| (the norm of the control law)


class Ctl(NamedTuple):
    """The controller states of agents i and a block of W variants v (:class:`State`, variant axis
    last): u(k-1), du(k-1), du(k-2)..du(k-Lu) ``(N, Lu-1, m, W)``, dy(k-1)..dy(k-Ly) ``(N, Ly, n, W)``,
    y(k-1), Phi(k-1) ``(N, n, L, W)``, chi(k-1) and the observer hats used at step k.

    N is the number of agents, n the output and m the input dimension, ``L = n Ly + m Lu``, W the
    number of variants (scenarios run side by side; 1 for a single run). Every field is a
    C-contiguous float64 array; :func:`controller_lane` updates agent i of every variant in place
    to the values stored for step k+1.

    Parameters
    ----------
    u : ndarray, shape (N, m, W)
        u(k-1).
    du : ndarray, shape (N, m, W)
        du(k-1) = u(k-1) - u(k-2).
    du_past : ndarray, shape (N, Lu - 1, m, W)
        du(k-2) .. du(k-Lu).
    dy : ndarray, shape (N, Ly, n, W)
        dy(k-1) .. dy(k-Ly).
    y_prev : ndarray, shape (N, n, W)
        y(k-1) (output estimator; NaN before step 0: not measured yet).
    phi : ndarray, shape (N, n, L, W)
        Phi(k-1).
    chi_prev : ndarray, shape (N, n, W)
        chi(k-1).
    chih : ndarray, shape (N, n, W)
        chi-hat(k).
    thh : ndarray, shape (N, n, W)
        theta-hat(k).
    dh : ndarray, shape (N, n, W)
        d-hat(k).
    deh : ndarray, shape (N, n, W)
        delta-hat(k).

    See Also
    --------
    State : the same values for the NumPy-level functions.
    Params : the gains that go with it.

    Examples
    --------
    The initial state of N = 3 agents with n = m = 1 (CFDL) for a block of W = 2 variants:

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> N, n, m, Ly, Lu, W = 3, 1, 1, 0, 1, 2
    >>> L = n * Ly + m * Lu
    >>> z = np.zeros((N, n, W))
    >>> c = kernel.Ctl(u=np.zeros((N, m, W)), du=np.zeros((N, m, W)),
    ...                du_past=np.zeros((N, Lu - 1, m, W)), dy=np.zeros((N, Ly, n, W)),
    ...                y_prev=np.full((N, n, W), np.nan), phi=np.full((N, n, L, W), -1.0),
    ...                chi_prev=z.copy(), chih=z.copy(), thh=z.copy(), dh=z.copy(), deh=z.copy())
    >>> c.phi.shape, c.du_past.shape
    ((3, 1, 1, 2), (3, 0, 1, 2))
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
    """Per-variant gains of a block of W variants (variant axis last): ``eta`` (Ly+Lu, W), ``rho`` ..
    ``eps2`` (W,), ``l`` (8, W), ``phi0`` (n, L, W), ``hold_decay`` (W,), ``du_limit`` (m, W).

    The fields of :class:`Gains` as C-contiguous float64 arrays, one column per
    variant v (n the output dimension, ``L = n Ly + m Lu``); the
    options of :class:`Gains` (norm, estimator) are arguments of
    :func:`controller_lane`, and Ly, Lu are read from the shapes of :class:`Ctl`.

    Parameters
    ----------
    eta : ndarray, shape (Ly + Lu, W)
        Control-law steps eta_1 .. eta_{Ly+Lu} (eq12; CFDL: eta).
    rho : ndarray, shape (W,)
        Estimator step (eq10).
    lam : ndarray, shape (W,)
        Estimator weight lambda (eq10).
    mu : ndarray, shape (W,)
        Control-law weight (eq12).
    l : ndarray, shape (8, W)
        Observer gains l1 .. l8 (eq6-eq9, eq12).
    phi0 : ndarray, shape (n, L, W)
        Initial PPJM and reset value (eq11).
    eps1 : ndarray, shape (W,)
        Reset threshold on ||Phi(k)|| (eq11).
    eps2 : ndarray, shape (W,)
        Reset threshold on |H(k-1)| (CFDL: |du(k-1)|; eq11).
    hold_decay : ndarray, shape (W,)
        DoS hold decay of step 4 (1: the paper's hold); read by the callers of
        :func:`hold_lane`, not by :func:`controller_lane`.
    du_limit : ndarray, shape (m, W)
        Limit on each component of the control increment (step 8); all inf: no limit.

    Examples
    --------
    The gains of one variant (W = 1) of the paper's scheme with n = m = 1:

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> W = 1
    >>> p = kernel.Params(eta=np.full((1, W), 0.1), rho=np.full(W, 0.1), lam=np.ones(W),
    ...                   mu=np.ones(W), l=np.zeros((8, W)), phi0=np.full((1, 1, W), -1.0),
    ...                   eps1=np.full(W, 1e-5), eps2=np.full(W, 1e-5),
    ...                   hold_decay=np.ones(W), du_limit=np.full((1, W), np.inf))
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


@hot   # not inlined (numba): compiled once, not into each of its callers; LLVM still inlines it where it pays
def singular_extremes(phi, i, c0, m, t, r0, extremes, work, W):
    """Largest and smallest singular values and the Frobenius norm of the n x m blocks
    ``phi[i, :, c0:c0 + m, v]`` of every variant v, into ``t[r0]``, ``t[r0 + 1]``, ``t[r0 + 2]``.

    The smallest of the min(n, m) singular values. Closed forms for min(n, m) <= 2 (free of
    cancellation where the two values are close), one-sided Jacobi otherwise (per variant, in
    ``work``, scratch of at least n m entries); NaN for a non-finite matrix (the Frobenius norm
    is then that of the entries, inf or NaN). With ``extremes`` False only the Frobenius norm is
    computed.

    Compiled (numba) once, not inlined into its callers; callable from Python too.

    Parameters
    ----------
    phi : ndarray, shape (N, n, L, W)
        PPJM estimates of N agents and W variants (the layout of :class:`Ctl`), float64.
    i : int
        Agent.
    c0 : int
        First column of the block (``c0 + m <= L``).
    m : int
        Number of columns of the block.
    t : ndarray, shape (WORK_ROWS, W)
        float64 work rows (agent i's of the controller's scratch); rows r0 .. r0 + 2 receive the
        results, the rows of the closed forms are overwritten.
    r0 : int
        First result row.
    extremes : bool
        Compute the singular values (else only the Frobenius norm).
    work : ndarray, shape (n m,) or longer
        float64 scratch, overwritten (only when min(n, m) > 2).
    W : int
        The number of variants of the block (the length of the variant axis).

    See Also
    --------
    norm_lane, matrix_norm

    Examples
    --------
    Two variants (W = 2) of one agent's 2 x 2 matrix:

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> phi = np.stack([np.array([[3.0, 0.0], [0.0, -4.0]]), np.ones((2, 2))], axis=-1)[None]
    >>> phi.shape                                   # (N, n, m, W)
    (1, 2, 2, 2)
    >>> t = np.zeros((kernel.WORK_ROWS, 2))
    >>> kernel.singular_extremes(phi, 0, 0, 2, t, 0, True, np.empty(4), 2)
    >>> t[0], t[1], t[2]                            # smax, smin, Frobenius
    (array([4., 2.]), array([3., 0.]), array([5., 2.]))

    A 3 x 3 block (one-sided Jacobi), and the first column alone (3 x 1):

    >>> phi = np.diag([1.0, -2.0, 0.5]).reshape(1, 3, 3, 1)
    >>> t1 = np.zeros((kernel.WORK_ROWS, 1))
    >>> kernel.singular_extremes(phi, 0, 0, 3, t1, 0, True, np.empty(9), 1)
    >>> float(t1[0, 0]), float(t1[1, 0])
    (2.0, 0.5)
    >>> kernel.singular_extremes(phi, 0, 0, 1, t1, 0, True, np.empty(9), 1)
    >>> float(t1[0, 0]), float(t1[1, 0])
    (1.0, 1.0)
    """
    n = phi.shape[1]
    ss, fro = t[_SS], t[r0 + 2]
    for v in range(W):
        ss[v] = 0.0
    for p in range(n):
        for q in range(m):
            for v in range(W):
                x = phi[i, p, c0 + q, v]
                ss[v] += x * x
    for v in range(W):
        fro[v] = math.sqrt(ss[v])
    if not extremes:
        return
    smax, smin = t[r0], t[r0 + 1]
    if n == 1 or m == 1:
        for v in range(W):
            s = fro[v] if math.isfinite(ss[v]) else math.nan
            smax[v] = s
            smin[v] = s
        return
    if n == 2 or m == 2:
        # Gram matrix G (2 x 2) of the side of size 2
        a, bb, cc, hyp, det2 = t[_GA], t[_GB], t[_GC], t[_HYP], t[_DET]
        for v in range(W):
            a[v] = 0.0
            bb[v] = 0.0
            cc[v] = 0.0
        if n == 2:
            for q in range(m):
                for v in range(W):
                    x0, x1 = phi[i, 0, c0 + q, v], phi[i, 1, c0 + q, v]
                    a[v] += x0 * x0
                    bb[v] += x1 * x1
                    cc[v] += x0 * x1
        else:
            for p in range(n):
                for v in range(W):
                    x0, x1 = phi[i, p, c0, v], phi[i, p, c0 + 1, v]
                    a[v] += x0 * x0
                    bb[v] += x1 * x1
                    cc[v] += x0 * x1
        for v in range(W):      # a call per variant (hypot is not vectorised: its last bit would change)
            hyp[v] = math.hypot(0.5 * (a[v] - bb[v]), cc[v])
        if n == 2 and m == 2:
            for v in range(W):
                det = phi[i, 0, c0, v] * phi[i, 1, c0 + 1, v] - phi[i, 0, c0 + 1, v] * phi[i, 1, c0, v]
                det2[v] = det * det
        else:  # Cauchy-Binet: det G = sum of the squared 2 x 2 minors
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
            lmax = 0.5 * (a[v] + bb[v]) + hyp[v]
            big = math.sqrt(lmax)
            small = math.sqrt(det2[v] / lmax) if lmax > 0.0 else 0.0
            ok = math.isfinite(ss[v])
            smax[v] = big if ok else math.nan
            smin[v] = small if ok else math.nan
        return
    for v in range(W):
        if math.isfinite(ss[v]):
            smax[v], smin[v] = _jacobi_extremes(phi, i, v, c0, m, work)
        else:
            smax[v] = smin[v] = math.nan


@hot   # not inlined: only blocks with min(n, m) > 2 run it, and inlined it would be compiled into every caller
def _jacobi_extremes(phi, i, v, c0, m, work):
    """Singular extremes of the block of variant v by one-sided Jacobi (Hestenes): the k = min(n, m)
    columns of the block (or of its transpose), stored column by column in ``work``, are
    rotated pairwise until orthogonal; the singular values are then their norms."""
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
def norm_lane(phi, i, c0, m, norm_kind, t, r0, extremes, work, out, W):
    """||phi[i, :, c0:c0 + m, v]|| of every variant v into ``out`` (W,): the 2-norm (``norm_kind`` 0)
    or the Frobenius norm (1), steps 6 and 8, through :func:`singular_extremes`, whose rows r0 .. r0 + 2
    of ``t`` keep smax, smin and the Frobenius norm (``extremes``: the singular values are computed
    for the Frobenius norm too).

    Compiled (numba) and inlined into the compiled loops.

    Parameters
    ----------
    phi : ndarray, shape (N, n, L, W)
        PPJM estimates (the layout of :class:`Ctl`).
    i : int
        Agent.
    c0 : int
        First column of the block (``c0 + m <= L``).
    m : int
        Number of columns of the block.
    norm_kind : int
        0 for the 2-norm, 1 for the Frobenius norm (``NORM_CODE`` of ``"2"``, ``"fro"``).
    t : ndarray, shape (WORK_ROWS, W)
        Work rows, as for :func:`singular_extremes`.
    r0 : int
        First result row of :func:`singular_extremes`.
    extremes : bool
        Also compute the singular values when ``norm_kind`` is 1.
    work : ndarray, shape (n m,) or longer
        Scratch of the Jacobi method.
    out : ndarray, shape (W,)
        Receives the norms (NaN where a block is not finite, for the 2-norm); not a row r0 .. r0 + 2
        of ``t``.
    W : int
        The number of variants of the block.

    See Also
    --------
    matrix_norm : the same over any batch axes.

    Examples
    --------
    Through the compiled loop of :func:`matrix_norm`, ``_norm_lanes`` (this lane on one agent,
    the matrices of a block of W = 2 variants):

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> phi = np.stack([np.array([[3.0, 0.0], [0.0, -4.0]]), np.ones((2, 2))], axis=-1)[None]
    >>> out = np.empty(2)
    >>> kernel._norm_lanes(phi, 0, out)             # norm_kind 0: the 2-norm
    >>> out
    array([4., 2.])
    >>> kernel._norm_lanes(phi, 1, out)             # norm_kind 1: Frobenius
    >>> out
    array([5., 2.])
    """
    # int64 and bool values, not literals: one compiled singular_extremes for every caller (and W)
    ext = (np.int64(extremes) + np.int64(norm_kind == 0)) > 0
    singular_extremes(phi, i, np.int64(c0), np.int64(m), t, np.int64(r0), ext, work, W)
    src = t[r0] if norm_kind == 0 else t[r0 + 2]
    for v in range(W):
        out[v] = src[v]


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
def hold_lane(chi_prev, i, xa, h, hold, decay, out, W):
    """Step 4 (eq4, read as a hold) for agent i of every variant v: out_i = H xa_i + decay (I - H) chi(k-1)
    (``hold``), or H xa_i. ``chi_prev``, ``xa``, ``h``, ``out``: (N, n, W), ``decay`` (W,).
    Evaluated component-wise as ``h xa + decay * ((1 - h) chi(k-1))``: with ``decay`` = 1
    (the paper's hold) exactly ``h xa + (1 - h) chi(k-1)``.

    Compiled (numba) and inlined into the compiled loops; callable from Python too.
    N is the number of agents, n the output dimension, W the number of variants.

    Parameters
    ----------
    chi_prev : ndarray, shape (N, n, W)
        chi(k-1) of every agent and variant (read only with ``hold``).
    i : int
        Agent of the lane.
    xa : ndarray, shape (N, n, W)
        The measured neighbourhood errors xi^a(k) (step 2).
    h : ndarray, shape (N, n, W)
        The DoS flags h(k) of step 3, one per component: 1 received, 0 jammed.
    hold : bool
        Hold the last received value (eq4; schemes ``resilient`` and
        ``dos-compensation``), or read a jammed component as 0 (``mfac``).
    decay : ndarray, shape (W,)
        The hold decay in [0, 1] of every variant (``hold_decay``; 1: the paper's hold, 0: a jammed
        component reads 0 as without the hold); not read without ``hold``.
    out : ndarray, shape (N, n, W)
        Row i receives chi_i(k); the other rows are not touched.
    W : int
        The number of variants of the block.

    See Also
    --------
    dos_compensate : the same over any batch axes.

    Examples
    --------
    One agent with n = 2, the second component jammed, one variant (W = 1):

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> chi_prev = np.array([[[1.0], [2.0]]])          # (N, n, W) = (1, 2, 1)
    >>> xa, h = np.array([[[5.0], [6.0]]]), np.array([[[1.0], [0.0]]])
    >>> out = np.empty((1, 2, 1))
    >>> kernel.hold_lane(chi_prev, 0, xa, h, True, np.ones(1), out, 1)
    >>> out[0, :, 0]                                  # held: chi(k-1)
    array([5., 2.])
    >>> kernel.hold_lane(chi_prev, 0, xa, h, True, np.full(1, 0.25), out, 1)
    >>> out[0, :, 0]                                  # hold decay 0.25: 0.25 chi(k-1)
    array([5. , 0.5])
    >>> kernel.hold_lane(chi_prev, 0, xa, h, False, np.ones(1), out, 1)
    >>> out[0, :, 0]                                  # mfac baseline: lost reads 0
    array([5., 0.])
    """
    for q in range(xa.shape[1]):
        if hold:
            for v in range(W):
                r = h[i, q, v] * xa[i, q, v]
                out[i, q, v] = r + decay[v] * ((1.0 - h[i, q, v]) * chi_prev[i, q, v])
        else:
            for v in range(W):
                out[i, q, v] = h[i, q, v] * xa[i, q, v]


@lane
def neighborhood_lane(indptr, nbr, w, g, y, y0, leader, out, W):
    """Step 2 (eq3, signs of its global form) for all agents of a block of variants: out_i = sum_j a_ij
    (y_j - y_i) + g_i (y0 - y_i), the sum over the neighbour list (CSR: row i holds the j with a_ij > 0
    in ascending order, ``nbr[indptr[i]:indptr[i+1]]`` with weights ``w``, see
    :func:`neighbor_lists`); ``y`` (N, n, W); the pinning term only when ``leader``.

    Compiled (numba) and inlined into the compiled loops; callable from Python too.
    N is the number of agents, n the output dimension, W the number of variants, nnz the number
    of edges.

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
    y : ndarray, shape (N, n, W)
        The outputs y_j(k) (true or measured).
    y0 : ndarray, shape (n, W)
        The leader's output y0(k) (read only when ``leader``).
    leader : bool
        Whether to add the pinning term (False: leaderless).
    out : ndarray, shape (N, n, W)
        Receives xi_i(k) for every agent (must not be ``y``).
    W : int
        The number of variants of the block.

    See Also
    --------
    neighborhood_error : the same over any batch axes, from a dense adjacency.

    Examples
    --------
    Agent 0 hears agent 1, agent 1 hears the leader (one variant, W = 1):

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> indptr, nbr, w = kernel.neighbor_lists(np.array([[0.0, 1.0], [0.0, 0.0]]))
    >>> out = np.empty((2, 1, 1))
    >>> kernel.neighborhood_lane(indptr, nbr, w, np.array([0.0, 1.0]),
    ...                          np.array([[[1.0]], [[3.0]]]), np.array([[5.0]]), True, out, 1)
    >>> out[:, :, 0]
    array([[2.],
           [2.]])
    """
    N, n = y.shape[0], y.shape[1]
    for i in range(N):
        for q in range(n):
            for v in range(W):
                out[i, q, v] = 0.0
            for e in range(indptr[i], indptr[i + 1]):
                j, we = nbr[e], w[e]
                for v in range(W):
                    out[i, q, v] += we * (y[j, q, v] - y[i, q, v])
            if leader and g[i] != 0.0:
                gi = g[i]
                for v in range(W):
                    out[i, q, v] += gi * (y0[q, v] - y[i, q, v])


@lane
def controller_lane(c, p, i, chi, yk, chit, reset, hv, t, work, norm_kind, scheme, output, W):
    """Steps 5-10 for agent i of every variant v of a block at one step, given chi(k) = ``chi[i]``
    (and, for the output estimator, the agent's measured output y(k) = ``yk[i]``).

    ``c`` (:class:`Ctl`) holds the state (u(k-1), du(k-1), the older increments
    ``du_past`` and ``dy``, ``y_prev``, Phi(k-1), chi(k-1) and the observer hats),
    updated in place to the values stored for step k+1; ``p`` (:class:`Params`) the
    gains; ``chit[i]`` receives chi-tilde(k) and ``reset[i]`` whether the reset fired; ``hv``
    (L, W) is scratch (receives H(k-1)), ``t[i]`` the work rows (``t[i, EXTREMES:EXTREMES + 3]``
    receive smax, smin and the Frobenius norm of the block Phi_{Ly+1} of Phi(k), the values
    the metrics use), ``work`` the Jacobi method's scratch.
    ``scheme``: 0 resilient, 1 mfac, 2 dos-compensation (no observers: the law uses chi(k)).
    ``output``: the output estimator of the MFAC family (s(k) = dy(k), u(k) = u(k-1) +
    P^T [...] / (mu + ||P||^2)) instead of the paper's neighbourhood estimator.
    ``p.eta`` holds eta_1 .. eta_{Ly+Lu}. With Ly = 0, Lu = 1 and the neighbourhood
    estimator this is the paper's scheme: eq10 (step 5), eq11 (step 6), eq12 (step 8), eq6-eq9 (step 9).
    The increment limit ``p.du_limit[:, v]`` (one value per input component) applies to the law of
    either estimator: for a variant with some finite component, du = clip(u_law - u(k-1), -du_limit, du_limit)
    and u(k) = u(k-1) + du in every component; when all are inf, u(k) = u_law exactly. Steps 9
    and 10 use this du.

    Every statement is a loop over the variants v innermost (vectorised by the compiler where that
    is exact). Compiled (numba) and inlined into the compiled loops (the batched engine's
    ``rmfac.sim.batch.variant_step``, the python-control blocks, W = 1, and the loop of
    :func:`controller_step`). N is the number of agents, n the output and m the input dimension,
    ``L = n Ly + m Lu``, W the number of variants; Ly and Lu are read from the shapes of ``c.dy``
    and ``c.du_past``.

    Parameters
    ----------
    c : Ctl
        The controller states (leading axis N, variant axis W last); agent i is updated in place.
    p : Params
        The gains (variant axis W last).
    i : int
        Agent of the lane.
    chi : ndarray, shape (N, n, W)
        chi(k) (after step 4); row i is read.
    yk : ndarray, shape (N, n, W)
        The measured outputs y(k); row i is read by the output estimator only.
    chit : ndarray, shape (N, n, W)
        Row i receives chi-tilde(k) (0 unless ``scheme`` is 0).
    reset : ndarray of bool, shape (N, W)
        Row i receives whether the reset (eq11) fired.
    hv : ndarray, shape (L, W)
        float64 scratch; receives H(k-1).
    t : ndarray, shape (N, WORK_ROWS, W)
        float64 work rows (``WORK_ROWS`` of them per agent); row i is written.
    work : ndarray, shape (n L,)
        float64 scratch for the Jacobi method (:func:`singular_extremes`).
    norm_kind : int
        0 for the matrix 2-norm, 1 for the Frobenius norm (``NORM_CODE``).
    scheme : int
        0 ``resilient``, 1 ``mfac``, 2 ``dos-compensation`` (``SCHEME_CODE``).
    output : bool
        The output estimator (docs/family.rst) instead of the neighbourhood estimator.
    W : int
        The number of variants of the block (1 for a single run; a constant where the caller knows
        it, so that the loops over the variants are compiled for that length).

    See Also
    --------
    controller_step : the same over any batch axes, on a :class:`State`.

    Examples
    --------
    Calling the lane from Python compiles it as a function of its own (about
    half a minute); the example runs it through the compiled loop of
    :func:`controller_step`, ``_controller_lanes`` (this lane on one agent, the
    variants as the block), which any call of :func:`controller_step` has
    compiled already. One agent, n = m = 1, scheme ``mfac``, a block of W = 1:

    >>> import numpy as np
    >>> from rmfac import kernel
    >>> N, n, m, W = 1, 1, 1, 1
    >>> z = np.zeros((N, n, W))
    >>> c = kernel.Ctl(u=np.zeros((N, m, W)), du=np.zeros((N, m, W)),
    ...                du_past=np.zeros((N, 0, m, W)), dy=np.zeros((N, 0, n, W)),
    ...                y_prev=np.full((N, n, W), np.nan), phi=np.full((N, n, m, W), -1.0),
    ...                chi_prev=z.copy(), chih=z.copy(), thh=z.copy(), dh=z.copy(), deh=z.copy())
    >>> p = kernel.Params(eta=np.full((1, W), 0.1), rho=np.full(W, 0.1), lam=np.ones(W),
    ...                   mu=np.ones(W), l=np.zeros((8, W)), phi0=np.full((n, m, W), -1.0),
    ...                   eps1=np.full(W, 1e-5), eps2=np.full(W, 1e-5),
    ...                   hold_decay=np.ones(W), du_limit=np.full((m, W), np.inf))
    >>> chi, yk, chit = np.full((N, n, W), 2.0), np.zeros((N, n, W)), np.zeros((N, n, W))
    >>> reset = np.zeros((N, W), dtype=bool)
    >>> kernel._controller_lanes(c, p, chi, yk, 0, 1, False, chit, reset)
    >>> bool(reset[0, 0]), float(c.u[0, 0, 0]), float(c.chi_prev[0, 0, 0])   # u(0) = 0 - 0.1 * (-1) * 2 / (1 + 1)
    (True, 0.1, 2.0)

    The same step with the increment limit du_limit = 0.04: du(0) = clip(0.1, -0.04, 0.04):

    >>> c.u[:], c.du[:], c.chi_prev[:] = 0.0, 0.0, 0.0
    >>> c.phi[:] = -1.0
    >>> kernel._controller_lanes(c, p._replace(du_limit=np.full((m, W), 0.04)), chi, yk, 0, 1, False, chit, reset)
    >>> float(c.u[0, 0, 0]), float(c.du[0, 0, 0])
    (0.04, 0.04)
    """
    n, L = c.phi.shape[1], c.phi.shape[2]
    m = c.u.shape[1]
    Ly = c.dy.shape[1]
    Lu = c.du_past.shape[1] + 1
    c0 = n * Ly                     # first column of the block Phi_{Ly+1} (the one multiplying du)
    u, du, phi, ti = c.u, c.du, c.phi, t[i]
    if output:
        for v in range(W):
            if c.y_prev[i, 0, v] != c.y_prev[i, 0, v]:   # NaN: step 0, y(-1) = y(0)
                for r in range(n):
                    c.y_prev[i, r, v] = yk[i, r, v]
    # step 5, eq10: PPJM estimate from H(k-1) = [dy(k-1) .. dy(k-Ly), du(k-1) .. du(k-Lu)] (CFDL: H(k-1) = du(k-1))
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
    vv, den, pv, res = ti[_VV], ti[_DEN], ti[_PV], ti[_RES]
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
        if output:
            for v in range(W):
                res[v] = (yk[i, r, v] - c.y_prev[i, r, v]) - pv[v]
        else:
            for v in range(W):
                res[v] = (chi[i, r, v] - c.chi_prev[i, r, v]) - pv[v]
        for col in range(L):
            for v in range(W):
                phi[i, r, col, v] = phi[i, r, col, v] + p.rho[v] * res[v] * hv[col, v] / den[v]
    # step 6, eq11: reset rule (sign test on the Ly+1 block only, entries with nonzero Phi0)
    flip = ti[_FLIP]
    for v in range(W):
        flip[v] = 0.0
    for r in range(n):
        for q in range(m):
            for v in range(W):
                f0 = p.phi0[r, c0 + q, v]
                bad = (f0 != 0.0) & (_sign(phi[i, r, c0 + q, v]) != _sign(f0))
                flip[v] = 1.0 if bad else flip[v]
    whole = L == m                  # Phi is its block Phi_{Ly+1}: its norms are the block's
    r0 = _SMAX if whole else _FSMAX
    nrm = ti[_NRM]
    norm_lane(phi, i, 0, L, norm_kind, ti, r0, whole, work, nrm, W)
    fired = False
    for v in range(W):
        rs = (nrm[v] < p.eps1[v]) | (math.sqrt(vv[v]) < p.eps2[v]) | (flip[v] != 0.0)
        reset[i, v] = rs
        fired |= rs
    if fired:
        for r in range(n):
            for col in range(L):
                for v in range(W):
                    phi[i, r, col, v] = p.phi0[r, col, v] if reset[i, v] else phi[i, r, col, v]
        # again for every variant: those without a reset get the same values
        norm_lane(phi, i, 0, L, norm_kind, ti, r0, whole, work, nrm, W)
    pn, dd, acc, lim = ti[_PN], ti[_DD], ti[_ACC], ti[_LIM]        # ||P||, P = Phi_{Ly+1}
    if not whole:
        norm_lane(phi, i, c0, m, norm_kind, ti, _SMAX, True, work, pn, W)
    for v in range(W):
        pn[v] = nrm[v] if whole else pn[v]
        dd[v] = p.mu[v] + pn[v] * pn[v]
        lim[v] = 0.0
    # step 8's increment limit (docs/algorithm.rst, "Remedies"): on for a variant when some component is finite
    for q in range(m):
        for v in range(W):
            lim[v] = 1.0 if p.du_limit[q, v] < math.inf else lim[v]
    # steps 7-8: observer error chi-tilde (defined below eq9) and control law eq12
    resilient = scheme == 0
    lv = p.l
    l1, l2, l3 = lv[0], lv[1], lv[2]
    for r in range(n):
        if resilient:
            for v in range(W):
                chit[i, r, v] = chi[i, r, v] - c.chih[i, r, v]
        else:
            for v in range(W):
                chit[i, r, v] = 0.0
    if output:
        # w = eta_{Ly+1} xi(k) - sum_j<=Ly eta_j Phi_j dy(k-j+1) - sum_j>=Ly+2 eta_j Phi_j du(k+Ly-j+1)
        # (docs/family.rst, the output estimator's law); chit (zero for these schemes) is reused as
        # scratch for w, then cleared
        for v in range(W):
            for r in range(n):
                wv = p.eta[Ly, v] * chi[i, r, v]
                for j in range(Ly):             # Phi_{j+1} dy(k-j): dy(k) = yk - y_prev, then dy[j-1]
                    a = 0.0
                    for q in range(n):
                        dyc = (yk[i, q, v] - c.y_prev[i, q, v]) if j == 0 else c.dy[i, j - 1, q, v]
                        a += phi[i, r, j * n + q, v] * dyc
                    wv -= p.eta[j, v] * a
                for j in range(1, Lu):          # Phi_{Ly+1+j} du(k-j): du(k-1) = du, then du_past[j-2]
                    a = 0.0
                    for q in range(m):
                        duq = du[i, q, v] if j == 1 else c.du_past[i, j - 2, q, v]
                        a += phi[i, r, c0 + j * m + q, v] * duq
                    wv -= p.eta[Ly + j, v] * a
                chit[i, r, v] = wv
            for j in range(Lu - 2, 0, -1):
                for q in range(m):
                    c.du_past[i, j, q, v] = c.du_past[i, j - 1, q, v]
            if Lu > 1:
                for q in range(m):
                    c.du_past[i, 0, q, v] = du[i, q, v]
            for q in range(m):
                a = 0.0
                for r in range(n):
                    a += phi[i, r, c0 + q, v] * chit[i, r, v]
                _increment(u, du, i, q, v, u[i, q, v] + a / dd[v], lim[v] != 0.0, p.du_limit[q, v])
            for r in range(n):
                chit[i, r, v] = 0.0
            for j in range(Ly - 1, 0, -1):
                for r in range(n):
                    c.dy[i, j, r, v] = c.dy[i, j - 1, r, v]
            if Ly > 0:
                for r in range(n):
                    c.dy[i, 0, r, v] = yk[i, r, v] - c.y_prev[i, r, v]
            for r in range(n):
                c.y_prev[i, r, v] = yk[i, r, v]
    else:
        e0 = p.eta[0]
        for q in range(m):
            for v in range(W):
                acc[v] = 0.0
            for r in range(n):
                if resilient:
                    for v in range(W):
                        bracket = (c.chih[i, r, v] + l3[v] * chit[i, r, v] + l1[v] * c.deh[i, r, v]
                                   + l2[v] * c.dh[i, r, v])
                        acc[v] += phi[i, r, q, v] * bracket
                else:
                    for v in range(W):
                        acc[v] += phi[i, r, q, v] * chi[i, r, v]
            for v in range(W):
                _increment(u, du, i, q, v, u[i, q, v] - e0[v] * (acc[v] / dd[v]), lim[v] != 0.0, p.du_limit[q, v])
    # step 9, eq6-eq9: observer group (simultaneous update from the values at step k; CFDL only;
    # l1 with delta-hat and l2 with d-hat, as in eq12)
    if resilient:
        l4, l5, l6, l7, l8 = lv[3], lv[4], lv[5], lv[6], lv[7]
        pr = ti[_PR]
        for r in range(n):
            for v in range(W):
                pr[v] = 0.0
            for q in range(m):
                for v in range(W):
                    pr[v] += phi[i, r, q, v] * du[i, q, v]
            for v in range(W):      # each from the values at step k (the ones after it do not change)
                prv = pr[v] + c.thh[i, r, v]
                c0_, t0, d0, e0_ = c.chih[i, r, v], c.thh[i, r, v], c.dh[i, r, v], c.deh[i, r, v]
                c.chih[i, r, v] = c0_ + prv + l1[v] * e0_ + l2[v] * d0 + l3[v] * chit[i, r, v]
                c.thh[i, r, v] = t0 + l4[v] * d0 + l5[v] * e0_ + l6[v] * chit[i, r, v]
                c.dh[i, r, v] = d0 + l7[v] * prv
                c.deh[i, r, v] = e0_ + l8[v] * prv
    # step 10: store chi(k) (u(k), du(k) and Phi(k) are already in place)
    for r in range(n):
        for v in range(W):
            c.chi_prev[i, r, v] = chi[i, r, v]


@lane
def _increment(u, du, i, q, v, u_law, limited, lim):
    """Step 8's last part for component q of agent i, variant v: du = u_law - u(k-1), clipped to
    [-lim, lim] and u(k) = u(k-1) + du when ``limited``; else u(k) = u_law exactly (the paper's).
    Written with selections (no branch), so that the loop over the variants stays one vector loop."""
    d = u_law - u[i, q, v]
    dc = lim if d > lim else (-lim if d < -lim else d)
    u[i, q, v] = u[i, q, v] + dc if limited else u_law
    du[i, q, v] = dc if limited else d


@jit
def _controller_lanes(c, p, chi, yk, norm_kind, scheme, output, chit, reset):
    """controller_lane for every agent of the block; ``chi``, ``yk``, ``chit`` (N, n, W), ``reset`` (N, W)."""
    N, n, L, W = c.phi.shape
    hv = np.empty((L, W))
    t = np.empty((N, WORK_ROWS, W))
    work = np.empty(n * L)
    for i in range(N):
        controller_lane(c, p, i, chi, yk, chit, reset, hv, t, work, norm_kind, scheme, output, W)


@jit
def _hold_lanes(chi_prev, xa, h, hold, decay, out):
    for i in range(xa.shape[0]):
        hold_lane(chi_prev, i, xa, h, hold, decay, out, xa.shape[2])


@jit
def _neighborhood_lanes(indptr, nbr, w, g, y, y0, leader, out):
    neighborhood_lane(indptr, nbr, w, g, y, y0, leader, out, y.shape[2])


@jit
def _norm_lanes(phi, norm_kind, out):
    """norm_lane of agent 0 of ``phi`` (1, n, m, W) for every variant, into ``out`` (W,)."""
    t = np.empty((WORK_ROWS, phi.shape[3]))
    work = np.empty(phi.shape[1] * phi.shape[2])
    norm_lane(phi, 0, 0, phi.shape[2], norm_kind, t, 0, False, work, out, phi.shape[3])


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


def _blocks(lanes):
    """Lanes (count, ...) as one block of variants (..., count): the variant axis last, contiguous."""
    return np.ascontiguousarray(np.moveaxis(lanes, 0, -1))


def _unblock(block):
    """The inverse of :func:`_blocks`: (..., count) back to lanes (count, ...)."""
    return np.ascontiguousarray(np.moveaxis(block, -1, 0))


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
    lanes = _blocks(_lanes(phi, lead, tail))[None]
    out = np.empty(lanes.shape[-1])
    _norm_lanes(lanes, code, out)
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
    ys = _blocks(_lanes(y, lead, (N, n)))
    y0s = _blocks(_lanes(np.zeros(n) if y0 is None else y0, lead, (n,)))
    out = np.empty_like(ys)
    _neighborhood_lanes(indptr, nbr, w, g, ys, y0s, leader, out)
    return _unblock(out).reshape(lead + (N, n))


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
    blk = [_blocks(_lanes(x, lead, tail))[None] for x in (chi_prev, xa, h)]
    out = np.empty_like(blk[0])
    _hold_lanes(*blk, bool(hold), _lanes(decay, lead, ()), out)
    return _unblock(out[0]).reshape(shape)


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
    # the lanes as one block of variants (variant axis last, one agent)
    ctl = Ctl(*(_blocks(x)[None] for x in (u, du, du_past, dy, y_prev, phi, chi_prev, chih, thh, dh, deh)))
    prm = Params(eta=_blocks(eta_lanes(eta_a, lead, Ly + Lu)), rho=rho, lam=lam, mu=mu,
                 l=_blocks(_lanes(lvec, lead, (8,))), phi0=_blocks(_lanes(phi0, lead, (n, L))), eps1=eps1, eps2=eps2,
                 hold_decay=decay, du_limit=_blocks(_lanes(dul, lead, (m,))))
    chit = np.empty_like(ctl.chih)
    reset = np.empty((1, chih.shape[0]), dtype=np.bool_)
    _controller_lanes(ctl, prm, _blocks(_lanes(chi, lead, vec_n))[None], _blocks(yk)[None], code, SCHEME_CODE[scheme],
                      output, chit, reset)
    u, du, du_past, dy, y_prev, phi, chi_prev, chih, thh, dh, deh = (_unblock(x[0]) for x in ctl)
    chit, reset = _unblock(chit[0]), reset[0]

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
