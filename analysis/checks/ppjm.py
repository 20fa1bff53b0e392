"""Contraction of the PPJM estimation error (paper eq13-eq15).

eq13: Phi-tilde_i(k) = Phi-tilde_i(k-1) A_i(k) + Phi_i(k-1) - Phi_i(k), with
A_i(k) = I - rho v v^T / (lambda + |v|^2) and v = du_i(k-1) (m x m, symmetric). The paper
bounds ||A_i(k)|| by the scalar 1 - rho eps2^2 / (lambda + eps2^2) < 1. As a matrix, A_i(k)
has the eigenvalue 1 - rho |v|^2/(lambda + |v|^2) along v and the eigenvalue 1 on the m - 1
directions orthogonal to v, so for m >= 2 its 2-norm is exactly 1: one step never contracts.
Over a window of W steps the error is multiplied by A(k-W+1) ... A(k) (or, in norm, by its
transpose A(k) ... A(k-W+1)); that product contracts when the W increments span R^m. This module
computes the one-step and windowed factors along a run.

Examples
--------
>>> import numpy as np
>>> from rmfac.analysis.checks.ppjm import ppjm_matrices
>>> a = ppjm_matrices(np.array([1.0, 0.0]), rho=0.5, lam=1.0)
>>> a.round(3).tolist(), float(np.linalg.norm(a, 2))
([[0.75, 0.0], [0.0, 1.0]], 1.0)
"""
from __future__ import annotations

import numpy as np
from rmfac.analysis.checks.arrays import controller_record, is_result, live_steps

from rmfac._checks import check_count, check_float_array, check_real

__all__ = ["ppjm_contraction"]


def increments(result):
    """du_i(k) = u_i(k) - u_i(k-1), k = 0..T-1, with u_i(-1) = u_init.

    Parameters
    ----------
    result : rmfac.Result

    Returns
    -------
    ndarray (T, N, m)

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis.checks.ppjm import increments
    >>> res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=5), engine="batch")
    >>> increments(res).shape
    (5, 6, 2)
    """
    if not is_result(result):
        raise TypeError(f"result: got {type(result).__name__}, expected an rmfac.Result")
    c = controller_record(result)
    u = check_float_array(result.arrays["u"], "result.arrays['u']")
    if u.ndim != 3:
        raise ValueError(f"result: u has shape {u.shape}, expected (T, N, m)")
    u0 = np.broadcast_to(np.asarray(c.get("u_init", 0.0), dtype=float), u.shape[1:])
    prev = np.concatenate([u0[None], u[:-1]], axis=0)
    return u - prev


def regressors(result):
    """The PPJM regressor v_i(k) = du_i(k-1) at every step (v_i(0) = du_i(-1) = 0).

    Parameters
    ----------
    result : rmfac.Result

    Returns
    -------
    ndarray (T, N, m)

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis.checks.ppjm import regressors
    >>> res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=5), engine="batch")
    >>> float(abs(regressors(res)[0]).max())
    0.0
    """
    du = increments(result)
    return np.concatenate([np.zeros_like(du[:1]), du[:-1]], axis=0)


def ppjm_matrices(v, rho, lam):
    """A = I - rho v v^T / (lambda + |v|^2) (eq13-eq14) over leading axes.

    Parameters
    ----------
    v : array_like (..., m)
        Regressors (non-finite rows give NaN matrices).
    rho, lam : float or array_like
        Gains, broadcast against ``v.shape[:-1]``; ``lam + |v|^2`` must be > 0.

    Returns
    -------
    ndarray (..., m, m)

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac.analysis.checks.ppjm import ppjm_matrices
    >>> ppjm_matrices(np.array([[2.0]]), rho=0.5, lam=1.0).ravel().tolist()   # 1 - 0.5*4/5
    [0.6]
    """
    v = check_float_array(v, "v", min_ndim=1)
    rho = check_float_array(rho, "rho")
    lam = check_float_array(lam, "lam")
    lead, m = v.shape[:-1], v.shape[-1]
    try:
        rho_b = np.broadcast_to(rho, lead)
        lam_b = np.broadcast_to(lam, lead)
    except ValueError:
        raise ValueError(f"rho, lam: shapes {rho.shape} and {lam.shape} do not broadcast against the leading axes "
                         f"{lead} of v") from None
    den = lam_b + np.sum(v ** 2, axis=-1)
    if np.any(den <= 0):
        raise ValueError(f"lam: lambda + |v|^2 must be > 0, got min {float(np.nanmin(den))!r}")
    return np.eye(m) - (rho_b / den)[..., None, None] * (v[..., :, None] * v[..., None, :])


def _spec_norm(mats):
    """Largest singular value over the two trailing axes; NaN for non-finite stacks."""
    out = np.full(mats.shape[:-2], np.nan)
    ok = np.all(np.isfinite(mats), axis=(-2, -1))
    if np.any(ok):
        out[ok] = np.linalg.svd(mats[ok], compute_uv=False)[..., 0]
    return out


def window_factor(vs, rho, lam):
    """||A(v_W) ... A(v_1)||_2 for windows of regressors (the first row is applied first).

    Each A is symmetric, so this equals the norm of the product in the other order,
    A(v_1) ... A(v_W), the one that multiplies Phi-tilde from the right in eq13.

    Parameters
    ----------
    vs : array_like (..., W, m)
        Windows of consecutive regressors.
    rho, lam : float or array_like
        Gains, broadcast against ``vs.shape[:-2]``.

    Returns
    -------
    ndarray (...)

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac.analysis.checks.ppjm import window_factor
    >>> vs = np.array([[1.0, 0.0], [0.0, 2.0]])         # two orthogonal increments
    >>> round(float(window_factor(vs, rho=0.5, lam=1.0)), 6)   # max(1 - 0.5/2, 1 - 0.5*4/5)
    0.75
    """
    vs = check_float_array(vs, "vs", min_ndim=2)
    lead = vs.shape[:-2]
    rho = np.broadcast_to(check_float_array(rho, "rho"), lead)
    lam = np.broadcast_to(check_float_array(lam, "lam"), lead)
    W, m = vs.shape[-2], vs.shape[-1]
    prod = np.broadcast_to(np.eye(m), lead + (m, m)).copy()
    for j in range(W):
        prod = ppjm_matrices(vs[..., j, :], rho, lam) @ prod
    return _spec_norm(prod)


class PPJMContraction:
    """Windowed contraction factors of the eq13 error recursion (see :func:`ppjm_contraction`).

    Attributes
    ----------
    factor : ndarray (T, N)
        ||A(k) A(k-1) ... A(k-W+1)||_2 (NaN where the window does not fit, k < W-1, or where it
        meets a non-finite increment or a step at or after divergence).
    one_step : ndarray (T, N)
        The window-1 factor ||A(k)||_2 (eq14's matrix figure).
    window : int
    rho, lam : float
    tol : float
        Rounding allowance of :attr:`fraction_contracting` (1e-12).
    paper_scalar : float or None
        1 - rho eps2^2 / (lambda + eps2^2) with the scenario's reset threshold eps2 (None if unknown).
    regressor_norm : ndarray (T, N)
        |v_i(k)| = |du_i(k-1)|.
    reset_in_window : ndarray (T, N) of bool or None
        A PPJM reset (eq11) fired inside the window: eq13 does not describe those steps.
    notes : list of str
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)

    @property
    def valid(self):
        """(k, i) where the factor is defined."""
        return np.isfinite(self.factor)

    @property
    def fraction_contracting(self):
        """Fraction of defined (k, i) with factor < 1 - tol (tol = 1e-12 absorbs rounding: a computed
        1 - 1e-16 is not a contraction)."""
        return self.fraction_below(1.0 - self.tol)

    def fraction_below(self, level):
        """Fraction of defined (k, i) with factor < ``level``."""
        f = self.factor[self.valid]
        return float(np.mean(f < level)) if f.size else float("nan")

    @property
    def worst_factor(self):
        """Largest defined factor."""
        f = self.factor[self.valid]
        return float(np.max(f)) if f.size else float("nan")

    @property
    def worst_step(self):
        """(k, i) of the largest factor (None if none is defined)."""
        if not np.any(self.valid):
            return None
        f = np.where(self.valid, self.factor, -np.inf)
        k, i = np.unravel_index(int(np.argmax(f)), f.shape)
        return int(k), int(i)

    def summary(self):
        """The figures as a plain dict.

        Examples
        --------
        >>> import numpy as np
        >>> from rmfac.analysis.checks.ppjm import ppjm_contraction
        >>> du = np.array([[[1.0]], [[1.0]], [[1.0]]])    # T=3, N=1, m=1; v(0) = du(-1) = 0
        >>> s = ppjm_contraction(du, rho=0.5, lam=1.0).summary()
        >>> s["worst_factor"], s["worst_step"], round(s["fraction_contracting"], 3)
        (1.0, (0, 0), 0.667)
        """
        return {"window": self.window, "fraction_contracting": self.fraction_contracting,
                "worst_factor": self.worst_factor, "worst_step": self.worst_step, "paper_scalar": self.paper_scalar}

    def __repr__(self):
        return (f"<PPJMContraction window={self.window} worst={self.worst_factor:.6g} "
                f"contracting={self.fraction_contracting:.4f}>")


def _window_products(A, W):
    """P(k) = A(k) A(k-1) ... A(k-W+1) for k >= W-1 (shape (T-W+1, ...))."""
    T = A.shape[0]
    P = A[W - 1:].copy()
    for j in range(1, W):
        P = P @ A[W - 1 - j:T - j]
    return P


def ppjm_contraction(source, window=1, *, rho=None, lam=None, eps2=None):
    """Windowed contraction factor of the PPJM error (eq13-eq14) along a run.

    factor(k, i) = ||A_i(k) A_i(k-1) ... A_i(k-W+1)||_2 with A_i(j) = I - rho v v^T / (lambda + |v|^2),
    v = du_i(j-1), du_i(-1) = 0. ``window=1`` gives eq14's eps1(k) as a matrix norm.

    Parameters
    ----------
    source : rmfac.Result or array_like (T, N, m)
        A run, or the increments du_i(k) (k = 0..T-1) themselves.
    window : int >= 1
    rho, lam : float, optional
        Gains; default the run's (required for arrays).
    eps2 : float, optional
        Reset threshold for the paper's scalar; default the run's (None for arrays: no scalar).

    Returns
    -------
    PPJMContraction
        ``factor`` (T, N), ``one_step`` (T, N), ``paper_scalar``, ``notes`` and the summaries
        ``fraction_contracting``, ``worst_factor``, ``worst_step``.

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac.analysis.checks.ppjm import ppjm_contraction
    >>> du = np.array([[[1.0, 0.0]], [[0.0, 1.0]], [[1.0, 0.0]]])   # T=3, N=1, m=2
    >>> pc = ppjm_contraction(du, window=2, rho=1.0, lam=1.0)
    >>> pc.factor[:, 0].tolist()                # k=1 has v = du(0), du(-1) = 0: no contraction yet
    [nan, 1.0, 0.5]
    >>> float(np.nanmax(pc.one_step))           # m = 2: one step never contracts
    1.0
    """
    window = check_count(window, "window", 1, "an integer >= 1")
    reset = None
    if is_result(source):
        c = controller_record(source)
        du = increments(source)
        rho = c["rho"] if rho is None else rho
        lam = c["lambda"] if lam is None else lam
        eps2 = c.get("eps2") if eps2 is None else eps2
        live = live_steps(source, du.shape[0])
        du[live:] = np.nan
        if "reset" in source.arrays:
            reset = np.asarray(source.arrays["reset"], dtype=bool).copy()
            reset[live:] = False
    else:
        du = check_float_array(source, "source")
        if du.ndim != 3:
            raise ValueError(f"source: got an array of shape {du.shape}, expected increments du of shape (T, N, m) "
                             f"or an rmfac.Result")
        if rho is None or lam is None:
            raise TypeError(f"rho, lam: required when source is an array (got rho={rho!r}, lam={lam!r})")
    rho = check_real(rho, "rho")
    lam = check_real(lam, "lam", 0, lo_open=True)
    if eps2 is not None:
        eps2 = check_real(eps2, "eps2", 0)
    T, N, m = du.shape
    v = np.concatenate([np.zeros((1, N, m)), du[:-1]], axis=0)
    A = np.full((T, N, m, m), np.nan)
    ok = np.all(np.isfinite(v), axis=-1)
    A[ok] = ppjm_matrices(v[ok], rho, lam)
    one = _spec_norm(A)
    factor = np.full((T, N), np.nan)
    if window <= T:
        factor[window - 1:] = _spec_norm(_window_products(A, window))
    rin = None
    if reset is not None:
        rin = np.zeros((T, N), dtype=bool)
        if window <= T:
            cs = np.concatenate([np.zeros((1, N)), np.cumsum(reset, axis=0)])
            rin[window - 1:] = (cs[window:] - cs[:T - window + 1]) > 0
    paper = None if eps2 is None else 1.0 - rho * eps2 ** 2 / (lam + eps2 ** 2)
    vnorm = np.linalg.norm(v, axis=-1)
    notes = _notes(one, factor, vnorm, m, window, rho, lam, eps2, paper, rin)
    return PPJMContraction(factor=factor, one_step=one, window=window, rho=rho, lam=lam, eps2=eps2, tol=1e-12,
                           paper_scalar=paper, regressor_norm=vnorm, reset_in_window=rin, notes=notes)


def _notes(one, factor, vnorm, m, window, rho, lam, eps2, paper, rin):
    notes = []
    ok1 = np.isfinite(one)
    if np.any(ok1):
        lo, hi = float(np.min(one[ok1])), float(np.max(one[ok1]))
        if m >= 2:
            notes.append(f"m = {m}: the one-step factor ||I - rho v v^T/(lambda + |v|^2)||_2, computed at "
                         f"{int(ok1.sum())} steps, lies in [{lo:.15g}, {hi:.15g}]: it is 1, because v v^T has rank 1 "
                         f"and the {m - 1} direction(s) orthogonal to v are left unchanged. The paper's eps1 = "
                         f"1 - rho eps2^2/(lambda + eps2^2) < 1 (eq14-eq15) is the factor along v only; "
                         f"contraction of Phi-tilde needs windows whose increments span R^{m}.")
        else:
            notes.append(f"m = 1: the one-step factor is |1 - rho v^2/(lambda + v^2)|, computed in "
                         f"[{lo:.6g}, {hi:.6g}]; it is < 1 exactly where v != 0 (rho in (0, 2)).")
    if paper is not None:
        notes.append(f"paper's scalar eps1 = 1 - rho eps2^2/(lambda + eps2^2) = {paper!r} with the reset threshold "
                     f"eps2 = {eps2:g}; its eq15 bound 2 Phi/(1 - eps1) is then {2 / max(1 - paper, 1e-300):.3g} Phi.")
        small = ok1 & (vnorm < (eps2 or 0.0))
        if np.any(small):
            notes.append(f"{int(small.sum())} steps have |v| < eps2 (the reset of eq11 fires there; at k = 0, "
                         f"v = du(-1) = 0): the paper's minimum |v| >= eps2 does not hold at those steps.")
    fin = np.isfinite(factor)
    if window > 1 and np.any(fin):
        f = factor[fin]
        gap = np.quantile(1.0 - f, [0.1, 0.5, 0.9])
        notes.append(f"window {window}: factor < 1 - 1e-12 at {float(np.mean(f < 1 - 1e-12)):.4f} of {f.size} "
                     f"windows; worst {float(f.max()):.15g}, best {float(f.min()):.6g}; 1 - factor has quantiles "
                     f"10/50/90 % = {gap[0]:.2e}/{gap[1]:.2e}/{gap[2]:.2e} (consecutive increments nearly parallel "
                     f"give a factor close to 1).")
    if rin is not None and np.any(rin & fin):
        notes.append(f"{int((rin & fin).sum())} windows contain a PPJM reset (eq11): eq13 does not describe the "
                     f"reset step (Phi-hat jumps to Phi0).")
    return notes
