"""Contraction checks on gamma_i(k) (paper eq18-eq21, Lemmas 2-3).

gamma_i(k) = I - eta Phi_i(k) Phi_i(k)^T / (mu + ||Phi_i(k)||^2) is the matrix that maps
chi-hat_i(k) to chi-hat_i(k+1) in eq18. The paper bounds its spectral radius through the
Gershgorin discs (Lemma 2), then picks an induced norm with ||gamma||_v <= s(gamma) + kappa
(Lemma 3) and uses one such norm for every k (eq21-eq22). This module computes those
quantities instead of assuming them:

- :func:`gamma_matrices`: the matrices themselves, over any leading axes;
- :func:`gamma_checks`: spectral radius, 2-norm and Gershgorin discs along a run;
- :func:`induced_norm`: Lemma 3 made explicit (a matrix S with ||S^-1 A S||_2 <= s(A) + kappa);
- :func:`common_norm`: one quadratic norm x^T P x for a whole set of gammas, with the smallest
  contraction factor eps2 found by bisection over an SDP (cvxpy + Clarabel), re-verified with numpy.

Examples
--------
>>> import numpy as np
>>> from rmfac.analysis.checks.gamma import gamma_matrices
>>> g = gamma_matrices(-np.eye(2), eta=0.1, mu=1.0)
>>> np.round(g, 3).tolist()
[[0.95, 0.0], [0.0, 0.95]]
"""
from __future__ import annotations

import numpy as np
import scipy.linalg
from rmfac.analysis.checks.arrays import controller_record, finite_rows, is_result, live_steps, phi_norm, solve_clarabel

from rmfac._checks import check_float_array, check_matrix_norm, check_real

__all__ = ["common_norm", "gamma_checks", "gamma_matrices", "induced_norm"]


# ---------------------------------------------------------------------------------------------- helpers
def _spectral_radius(mats):
    if mats.shape[0] == 0:
        return np.zeros(0)
    return np.max(np.abs(np.linalg.eigvals(mats)), axis=-1)


def _norm2(mats):
    if mats.shape[0] == 0:
        return np.zeros(0)
    return np.linalg.svd(mats, compute_uv=False)[..., 0]


# ---------------------------------------------------------------------------------------------- gamma
def gamma_matrices(phi, eta, mu, matrix_norm="2"):
    """The matrices gamma = I - eta Phi Phi^T / (mu + ||Phi||^2) of eq18.

    Parameters
    ----------
    phi : array_like, shape (..., n, m)
        PPJM estimates; the leading axes are batch axes (steps, agents, samples).
        Stacks with a non-finite entry give NaN matrices.
    eta, mu : float or array_like
        Controller gains; arrays broadcast against ``phi.shape[:-2]``. ``mu + ||Phi||^2`` must be > 0.
    matrix_norm : {"2", "fro"}
        ||Phi||: the largest singular value (the paper's notation) or the Frobenius norm.

    Returns
    -------
    ndarray, shape (..., n, n)

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac.analysis.checks.gamma import gamma_matrices
    >>> phi = np.array([[[2.0]], [[1.0]]])            # two 1x1 PPJMs
    >>> gamma_matrices(phi, eta=0.5, mu=1.0).ravel().round(4).tolist()   # 1 - 0.5 phi^2/(1 + phi^2)
    [0.6, 0.75]
    """
    matrix_norm = check_matrix_norm(matrix_norm)
    phi = check_float_array(phi, "phi", min_ndim=2)
    eta_a = check_float_array(eta, "eta")
    mu_a = check_float_array(mu, "mu")
    lead = phi.shape[:-2]
    n = phi.shape[-2]
    try:
        eta_b = np.broadcast_to(eta_a, lead)
        mu_b = np.broadcast_to(mu_a, lead)
    except ValueError:
        raise ValueError(f"eta, mu: shapes {eta_a.shape} and {mu_a.shape} do not broadcast against the leading "
                         f"axes {lead} of phi") from None
    out = np.full(lead + (n, n), np.nan)
    ok = finite_rows(phi, 2) & np.isfinite(eta_b) & np.isfinite(mu_b)
    if np.any(ok):
        p = phi[ok]
        den = mu_b[ok] + phi_norm(p, matrix_norm) ** 2
        if np.any(den <= 0):
            raise ValueError(f"mu: mu + ||Phi||^2 must be > 0, got min {float(den.min())!r} "
                             f"(mu = {float(np.min(mu_b[ok]))!r})")
        pp = p @ np.swapaxes(p, -1, -2)
        out[ok] = np.eye(n) - (eta_b[ok] / den)[:, None, None] * pp
    return out


class GammaChecks:
    """Spectral radius, 2-norm and Gershgorin discs of gamma_i(k) along a run (see :func:`gamma_checks`).

    Attributes
    ----------
    gammas : ndarray (T, N, n, n)
        The matrices (NaN where excluded).
    spectral_radius, norm2, gershgorin_radius : ndarray (T, N)
        s(gamma); ||gamma||_2; max_p |g_pp| + sum_{q != p} |g_pq| (NaN where excluded).
    gershgorin_holds : ndarray (T, N) of bool
        Every Gershgorin disc lies strictly inside the unit circle (gershgorin_radius < 1), which by
        Lemma 2 proves |z| < 1 for every eigenvalue z. False where excluded.
    centers, radii : ndarray (T, N, n)
        Disc centres g_pp and radii R_p = sum_{q != p} |g_pq|.
    valid : ndarray (T, N) of bool
        Steps that count: finite Phi and before the divergence step.
    eta, mu, matrix_norm
        The gains used.
    notes : list of str
        What the computation found that the paper's argument glosses over.
    """

    def __init__(self, gammas, valid, eta, mu, matrix_norm, m=None):
        self.m = m
        self.gammas = gammas
        self.valid = valid
        self.eta, self.mu, self.matrix_norm = eta, mu, matrix_norm
        T, N = valid.shape
        n = gammas.shape[-1]
        self.spectral_radius = np.full((T, N), np.nan)
        self.norm2 = np.full((T, N), np.nan)
        self.gershgorin_radius = np.full((T, N), np.nan)
        self.centers = np.full((T, N, n), np.nan)
        self.radii = np.full((T, N, n), np.nan)
        g = gammas[valid]
        self.spectral_radius[valid] = _spectral_radius(g)
        self.norm2[valid] = _norm2(g)
        diag = np.diagonal(g, axis1=-2, axis2=-1)
        rad = np.sum(np.abs(g), axis=-1) - np.abs(diag)
        self.centers[valid] = diag
        self.radii[valid] = rad
        self.gershgorin_radius[valid] = np.max(np.abs(diag) + rad, axis=-1) if n else 0.0
        self.gershgorin_holds = np.zeros((T, N), dtype=bool)
        self.gershgorin_holds[valid] = self.gershgorin_radius[valid] < 1.0
        self.notes = self._notes(g, n)

    def _notes(self, g, n):
        notes = []
        if g.shape[0] == 0:
            return ["no valid step (every Phi non-finite or the run diverged at once)"]
        asym = float(np.max(np.abs(g - np.swapaxes(g, -1, -2))))
        gap = float(np.max(np.abs(self.norm2[self.valid] - self.spectral_radius[self.valid])))
        notes.append(f"gamma is symmetric (max |g - g^T| = {asym:.1e}), so ||gamma||_2 = s(gamma) "
                     f"(computed max | ||gamma||_2 - s | = {gap:.1e}); Lemma 3's induced norm is not needed "
                     f"for a single step: the 2-norm already gives s.")
        if self.m is not None and n > self.m:
            notes.append(f"n = {n} > m = {self.m}: Phi Phi^T has rank <= m < n, so gamma has the eigenvalue 1 at "
                         f"every step and s(gamma) < 1 (eq21) cannot hold.")
        frac_g = self.fraction_gershgorin_holds
        frac_s = self.fraction_spectral_holds
        if frac_g < frac_s:
            notes.append(f"Gershgorin (Lemma 2, eq20) proves contraction at fewer steps ({frac_g:.4f}) than the "
                         f"spectral radius ({frac_s:.4f}): the discs are a sufficient test, not an equivalent one.")
        notes.append("eq20 prints the disc centre as |1 - alpha| and alpha, beta with rho; the centre is "
                     "g_pp = 1 - eta (Phi Phi^T)_pp/(mu + ||Phi||^2) (eta, not rho) and |z| <= |g_pp| + R_p is what "
                     "is computed here.")
        return notes

    # ------------------------------------------------------------------ summaries
    @property
    def steps(self):
        """Number of (k, i) pairs that count."""
        return int(self.valid.sum())

    @property
    def fraction_gershgorin_holds(self):
        """Fraction of valid (k, i) whose Gershgorin discs all lie strictly inside the unit circle."""
        return float(self.gershgorin_holds[self.valid].mean()) if self.steps else float("nan")

    @property
    def fraction_spectral_holds(self):
        """Fraction of valid (k, i) with s(gamma_i(k)) < 1."""
        return float((self.spectral_radius[self.valid] < 1).mean()) if self.steps else float("nan")

    @property
    def worst_step(self):
        """(k, i) with the largest spectral radius (None without valid steps)."""
        if not self.steps:
            return None
        s = np.where(self.valid, self.spectral_radius, -np.inf)
        k, i = np.unravel_index(int(np.argmax(s)), s.shape)
        return int(k), int(i)

    @property
    def worst_spectral_radius(self):
        """max over valid (k, i) of s(gamma_i(k))."""
        return float(np.max(self.spectral_radius[self.valid])) if self.steps else float("nan")

    @property
    def worst_margin(self):
        """1 - max s(gamma): the contraction margin left at the worst step (negative: no contraction)."""
        return 1.0 - self.worst_spectral_radius

    @property
    def worst_gershgorin_radius(self):
        """max over valid (k, i) of max_p |g_pp| + R_p."""
        return float(np.max(self.gershgorin_radius[self.valid])) if self.steps else float("nan")

    @property
    def gershgorin_margin(self):
        """1 - the worst Gershgorin bound."""
        return 1.0 - self.worst_gershgorin_radius

    def summary(self):
        """The figures above as a plain dict (JSON-friendly).

        Examples
        --------
        >>> import numpy as np
        >>> from rmfac.analysis.checks.gamma import gamma_checks
        >>> phi = -np.ones((3, 1, 1, 1))
        >>> gamma_checks(phi, eta=1.0, mu=1.0).summary()["worst_spectral_radius"]
        0.5
        """
        return {"steps": self.steps, "fraction_gershgorin_holds": self.fraction_gershgorin_holds,
                "fraction_spectral_holds": self.fraction_spectral_holds,
                "worst_step": self.worst_step, "worst_spectral_radius": self.worst_spectral_radius,
                "worst_margin": self.worst_margin, "worst_gershgorin_radius": self.worst_gershgorin_radius,
                "gershgorin_margin": self.gershgorin_margin}

    def __repr__(self):
        return (f"<GammaChecks steps={self.steps} worst s={self.worst_spectral_radius:.6g} at {self.worst_step} "
                f"gershgorin holds={self.fraction_gershgorin_holds:.4f}>")


def gamma_checks(source, *, eta=None, mu=None, matrix_norm=None):
    """Gershgorin discs (Lemma 2), spectral radius and 2-norm of gamma_i(k) along a run.

    Parameters
    ----------
    source : rmfac.Result or array_like (T, N, n, m)
        A run (its ``phi_hat`` array and controller gains are used) or PPJM estimates directly.
    eta, mu : float, optional
        Gains; default: the run's. Required when ``source`` is an array.
    matrix_norm : {"2", "fro"}, optional
        Default: the run's (``"2"`` for arrays).

    Returns
    -------
    GammaChecks
        Arrays (T, N): ``spectral_radius``, ``norm2``, ``gershgorin_radius``, ``gershgorin_holds``;
        (T, N, n): ``centers``, ``radii``; summaries ``fraction_gershgorin_holds``,
        ``fraction_spectral_holds``, ``worst_step``, ``worst_margin``, ``notes``. Steps with a
        non-finite Phi and steps from the divergence step on are excluded (``valid`` is False there).

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac.analysis.checks.gamma import gamma_checks
    >>> phi = np.zeros((2, 1, 2, 2)); phi[:, 0] = np.diag([1.0, 2.0])
    >>> chk = gamma_checks(phi, eta=0.5, mu=0.0)        # gamma = diag(1 - 0.5/4, 1 - 0.5)
    >>> float(chk.spectral_radius[0, 0]), bool(chk.gershgorin_holds[0, 0])
    (0.875, True)
    """
    if is_result(source):
        c = controller_record(source)
        phi = check_float_array(source.arrays["phi_hat"], "source.arrays['phi_hat']")
        if phi.ndim != 4:
            raise ValueError(f"source: phi_hat has shape {phi.shape}, expected (T, N, n, m)")
        eta = c["eta"] if eta is None else eta
        mu = c["mu"] if mu is None else mu
        matrix_norm = c.get("matrix_norm", "2") if matrix_norm is None else matrix_norm
        live = live_steps(source, phi.shape[0])
    else:
        phi = check_float_array(source, "source")
        if phi.ndim != 4:
            raise ValueError(f"source: got an array of shape {phi.shape}, expected phi_hat of shape (T, N, n, m) "
                             f"or an rmfac.Result")
        if eta is None or mu is None:
            raise TypeError("eta, mu: required when source is an array (got "
                            f"eta={eta!r}, mu={mu!r})")
        matrix_norm = "2" if matrix_norm is None else matrix_norm
        live = phi.shape[0]
    from rmfac.model import gains

    accepted = gains.GAINS["eta"].accepted
    eta = check_real(eta, "eta", *accepted, what=f"a number in {gains.interval_text(accepted)} (the interval the "
                                                 "simulator accepts)")
    mu = check_real(mu, "mu", 0)      # 0 is allowed here: gamma is defined when ||Phi|| > 0
    matrix_norm = check_matrix_norm(matrix_norm)
    valid = finite_rows(phi, 2)
    valid[live:] = False
    phi = np.where(valid[..., None, None], phi, np.nan)
    gam = gamma_matrices(phi, eta, mu, matrix_norm)
    return GammaChecks(gam, valid, eta, mu, matrix_norm, m=phi.shape[-1])


# ---------------------------------------------------------------------------------------------- Lemma 3
class InducedNorm:
    """An induced norm ||X||_v = ||S^-1 X S||_2 built for one matrix A (see :func:`induced_norm`).

    Attributes
    ----------
    S : ndarray (n, n)
        Invertible (real when A has a real triangular Schur form, complex otherwise).
    value : float
        ||A||_v, computed as ||solve(S, A S)||_2.
    spectral_radius, kappa : float
        s(A) and the requested slack.
    scale : float
        The t of D = diag(1, t, t^2, ...).
    condition : float
        cond(S): the price of a tight norm (||x||_v and |x|_2 differ by up to this factor).
    ok : bool
        value <= spectral_radius + kappa.
    """

    def __init__(self, S, value, spectral_radius, kappa, scale, ok):
        self.S, self.value, self.spectral_radius, self.kappa, self.scale, self.ok = (
            S, value, spectral_radius, kappa, scale, ok)
        self.condition = float(np.linalg.cond(S))

    def norm(self, X):
        """||X||_v = ||S^-1 X S||_2 for a square matrix X of the same size."""
        X = np.asarray(X)
        return float(np.linalg.norm(np.linalg.solve(self.S, X @ self.S), 2))

    def vector_norm(self, x):
        """|x|_v = |S^-1 x|_2, the vector norm that induces :meth:`norm`."""
        return float(np.linalg.norm(np.linalg.solve(self.S, np.asarray(x))))

    def __repr__(self):
        return (f"<InducedNorm ||A||_v={self.value:.6g} s(A)={self.spectral_radius:.6g} kappa={self.kappa:g} "
                f"cond(S)={self.condition:.3g} ok={self.ok}>")


def induced_norm(A, kappa, *, check=True, max_halvings=60):
    """Lemma 3 made explicit: an induced norm with ||A||_v <= s(A) + kappa.

    Schur form A = Q T Q^H (real if T comes out triangular, complex otherwise), then
    D = diag(1, t, ..., t^(n-1)) with t = min(1, kappa / (2 ||N||_F)), N the strictly upper part of
    T: D^-1 T D = diag(T) + N_t with ||N_t||_2 <= t ||N||_F, so S = Q D gives
    ||S^-1 A S||_2 <= s(A) + kappa / 2. The value is then recomputed with numpy
    (solve(S, A S)); if rounding spoils it, t is halved until it holds.

    Parameters
    ----------
    A : array_like (n, n)
    kappa : float > 0
    check : bool
        Raise ``ArithmeticError`` if the bound is not met numerically (else report ``ok=False``).
    max_halvings : int
        How often t may be halved after the first choice.

    Returns
    -------
    InducedNorm

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac.analysis.checks.gamma import induced_norm
    >>> A = np.array([[0.5, 10.0], [0.0, 0.5]])        # ||A||_2 ~ 10.05, s(A) = 0.5
    >>> nv = induced_norm(A, kappa=0.01)
    >>> nv.ok, nv.value <= 0.51
    (True, True)
    """
    A = check_float_array(A, "A") if not np.iscomplexobj(A) else np.asarray(A)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"A: got shape {A.shape}, expected a non-empty square matrix")
    if not np.all(np.isfinite(A)):
        raise ValueError("A: got non-finite entries, expected a finite matrix")
    kappa = check_real(kappa, "kappa", 0, lo_open=True)
    n = A.shape[0]
    T, Q = scipy.linalg.schur(A, output="real") if not np.iscomplexobj(A) else (None, None)
    if T is None or (n > 1 and np.any(np.abs(np.diag(T, -1)) > 0)):
        T, Q = scipy.linalg.schur(A, output="complex")
    s = float(np.max(np.abs(np.linalg.eigvals(A))))
    nN = float(np.linalg.norm(np.triu(T, 1)))
    t = 1.0 if nN == 0 else min(1.0, 0.5 * kappa / nN)
    for _ in range(max_halvings + 1):
        S = Q * (t ** np.arange(n))[None, :]
        value = float(np.linalg.norm(np.linalg.solve(S, A @ S), 2))
        if value <= s + kappa:
            break
        t *= 0.5
    ok = value <= s + kappa
    if check and not ok:
        raise ArithmeticError(f"induced_norm: could not reach ||A||_v <= s(A) + kappa = {s + kappa:.6g} "
                              f"numerically (best {value:.6g}, t = {t:.3g}); try a larger kappa")
    return InducedNorm(S, value, s, kappa, t, ok)


# ---------------------------------------------------------------------------------------------- common norm
class CommonNorm:
    """A common quadratic norm |x|_P = sqrt(x^T P x) for a set of gammas (see :func:`common_norm`).

    Attributes
    ----------
    P : ndarray (n, n)
        Symmetric positive definite.
    eps2 : float
        max_k ||P^(1/2) g_k P^(-1/2)||_2, computed with numpy over *all* matrices: the contraction
        factor of eq21 in this norm (the paper's epsilon_2, not the reset threshold ``eps2``).
    verified : bool
        P > 0 and eps2^2 P - g_k^T P g_k >= 0 for every k, both checked with numpy eigenvalues.
    contraction : bool
        verified and eps2 < 1.
    lower, upper : float
        max_k s(g_k) (no common norm can do better) and max_k ||g_k||_2 (what P = I gives).
    eps2_identity : float
        The factor for P = I.
    sdp_eps2 : float or None
        The last feasible level of the SDP bisection (None if no SDP was solved).
    notes : list of str
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)

    @property
    def contraction(self):
        return bool(self.verified and self.eps2 < 1)

    def __repr__(self):
        return (f"<CommonNorm eps2={self.eps2:.6g} verified={self.verified} lower={self.lower:.6g} "
                f"upper={self.upper:.6g} matrices={self.matrices}>")


def _verify_common(P, gams, tol):
    """(verified, eps2, min eig of P, min over k of min eig(eps2^2 P - g^T P g) / ||P||)."""
    P = 0.5 * (P + P.T)
    w, V = np.linalg.eigh(P)
    if not np.all(np.isfinite(w)) or w[0] <= 0:
        return False, float("inf"), float(w[0]) if np.all(np.isfinite(w)) else float("nan"), float("nan")
    half = (V * np.sqrt(w)) @ V.T
    ihalf = (V / np.sqrt(w)) @ V.T
    eps = float(np.max(np.linalg.svd(half @ gams @ ihalf, compute_uv=False)[..., 0]))
    lmi = eps ** 2 * P - np.swapaxes(gams, -1, -2) @ P @ gams
    lmi = 0.5 * (lmi + np.swapaxes(lmi, -1, -2))
    worst = float(np.min(np.linalg.eigvalsh(lmi))) / float(w[-1])
    return worst >= -tol, eps, float(w[0]), worst


def common_norm(gammas, *, tol=1e-6, cond_max=1e6, verify_tol=1e-9, working_set=64, max_rounds=6,
                symmetric_shortcut=False):
    """One P > 0 with g_k^T P g_k <= eps2^2 P for every k, eps2 as small as found.

    The paper applies one induced norm ||.||_v to gamma_i(k) at every k (eq19-eq22); Lemma 3 gives
    a norm per matrix, not one for all. This searches a quadratic norm common to all gammas: bisection
    on eps2 in [max_k s(g_k), max_k ||g_k||_2]; each level is an SDP feasibility problem
    (I <= P <= cond_max I, eps2^2 P - g_k^T P g_k >= 0) solved with cvxpy and Clarabel on a working set
    of the ``working_set`` largest-norm matrices; the answer is re-verified with numpy on *every*
    matrix and violators join the working set (at most ``max_rounds`` rounds). The reported eps2 is
    the numpy figure max_k ||P^(1/2) g_k P^(-1/2)||_2, never the solver's. P = I is always tried too.

    Parameters
    ----------
    gammas : array_like (..., n, n) or GammaChecks
        Matrices over any leading axes; non-finite ones are dropped. A ``rmfac.analysis.checks.gamma.GammaChecks``
        gives its
        valid gammas.
    tol : float
        Bisection stops when the interval is shorter than this.
    cond_max : float
        Upper bound on cond(P) in the SDP.
    verify_tol : float
        Tolerance (relative to ||P||) of the numpy eigenvalue check.
    working_set, max_rounds : int
        Constraint-generation controls (see above).
    symmetric_shortcut : bool
        When every gamma is symmetric and P = I passes the numpy check, return P = I without any SDP:
        then eps2 = max_k ||g_k||_2 = max_k s(g_k), the lower bound, so no P does better (the SDP
        would only move eps2 in its last bits). Default False (the SDP is always run); certify
        uses it for large networks, where the SDP per agent dominates the time.

    Returns
    -------
    CommonNorm

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac.analysis.checks.gamma import common_norm
    >>> g = np.array([[[0.9, 0.0], [0.0, 0.5]], [[0.6, 0.1], [0.1, 0.7]]])
    >>> cn = common_norm(g)
    >>> cn.verified, round(cn.eps2, 6)
    (True, 0.9)
    """
    import cvxpy as cp

    if isinstance(gammas, GammaChecks):
        gams = gammas.gammas[gammas.valid]
    else:
        gams = check_float_array(gammas, "gammas", min_ndim=2)
    if gams.shape[-1] != gams.shape[-2] or gams.shape[-1] == 0:
        raise ValueError(f"gammas: got shape {gams.shape}, expected (..., n, n) square matrices")
    n = gams.shape[-1]
    gams = gams.reshape(-1, n, n)
    gams = gams[finite_rows(gams, 2)]
    if gams.shape[0] == 0:
        raise ValueError("gammas: no finite matrix to work with")
    tol = check_real(tol, "tol", 0, lo_open=True)
    cond_max = check_real(cond_max, "cond_max", 0, lo_open=True)
    if cond_max < 1:
        raise ValueError(f"cond_max: got {cond_max!r}, expected a number >= 1")
    verify_tol = check_real(verify_tol, "verify_tol", 0)

    lower = float(np.max(_spectral_radius(gams)))
    norms = _norm2(gams)
    upper = float(np.max(norms))
    notes = []
    ok_I, eps_I, _, _ = _verify_common(np.eye(n), gams, verify_tol)
    best = (eps_I, np.eye(n)) if ok_I else (float("inf"), None)
    asym = float(np.max(np.abs(gams - np.swapaxes(gams, -1, -2))))
    if asym <= 1e-12 * max(1.0, upper):
        notes.append(f"every gamma is symmetric (max |g - g^T| = {asym:.1e}), so ||g||_2 = s(g) and P = I is a "
                     f"common norm with eps2 = max_k s(g_k) = {lower:.12g}; computed: P = I gives "
                     f"{eps_I:.12g}, and no P can go below max_k s(g_k).")

    statuses = []
    sdp_eps = None
    order = np.argsort(-norms)
    work = list(order[:max(1, int(working_set))])
    if symmetric_shortcut and ok_I and asym <= 1e-12 * max(1.0, upper):
        notes.append("symmetric shortcut: no SDP; P = I is optimal up to rounding.")
        notes.append(f"P = I gives eps2 = {eps_I:.6g}; lower bound max_k s(g_k) = {lower:.6g}.")
        if eps_I >= 1:
            notes.append(f"eps2 = {eps_I:.6g} >= 1: no common contraction; eq21's eps2 < 1 does not hold for this "
                         "set.")
        else:
            notes.append(f"eps2 = {eps_I:.6g} < 1: x^T P x contracts by eps2 at every k (eq21-eq22 with one norm).")
        return CommonNorm(P=np.eye(n), eps2=float(eps_I), verified=True, lower=lower, upper=upper,
                          eps2_identity=float(eps_I), sdp_eps2=None, matrices=int(gams.shape[0]), notes=notes,
                          statuses=statuses)
    if upper - lower > tol:
        for _ in range(max(1, int(max_rounds))):
            Pv = cp.Variable((n, n), symmetric=True)
            e2 = cp.Parameter(nonneg=True)
            cons = [Pv >> np.eye(n), Pv << cond_max * np.eye(n)]
            cons += [e2 * Pv - gams[j].T @ Pv @ gams[j] >> 0 for j in work]
            prob = cp.Problem(cp.Minimize(0), cons)
            lo, hi = lower, upper
            found = None
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                e2.value = mid ** 2
                statuses.append(solve_clarabel(prob, f"common_norm at eps2 = {mid:.6g}"))
                if prob.status in ("optimal", "optimal_inaccurate") and Pv.value is not None:
                    found = (mid, np.array(Pv.value))
                    hi = mid
                else:
                    lo = mid
            if found is None:
                break
            sdp_eps = found[0]
            okP, epsP, _, _ = _verify_common(found[1], gams, verify_tol)
            if okP and epsP < best[0]:
                best = (epsP, found[1])
            # constraint generation: add the matrices that violate the SDP level under this P
            P = 0.5 * (found[1] + found[1].T)
            w, V = np.linalg.eigh(P)
            if w[0] <= 0:
                break
            half, ihalf = (V * np.sqrt(w)) @ V.T, (V / np.sqrt(w)) @ V.T
            per = np.linalg.svd(half @ gams @ ihalf, compute_uv=False)[:, 0]
            viol = [int(j) for j in np.argsort(-per) if per[j] > sdp_eps * (1 + 1e-7) + tol and j not in work]
            if not viol:
                break
            work.extend(viol[:max(1, int(working_set))])
        notes.append(f"SDP bisection (cvxpy/Clarabel) over [{lower:.6g}, {upper:.6g}] on {len(work)} of "
                     f"{gams.shape[0]} matrices; last feasible level {sdp_eps}; statuses seen: "
                     f"{sorted(set(statuses))}.")
    else:
        Pv = cp.Variable((n, n), symmetric=True)
        level = upper * (1 + 1e-9) + 1e-12
        cons = [Pv >> np.eye(n), Pv << cond_max * np.eye(n)]
        cons += [level ** 2 * Pv - gams[j].T @ Pv @ gams[j] >> 0 for j in work]
        prob = cp.Problem(cp.Minimize(cp.trace(Pv)), cons)
        statuses.append(solve_clarabel(prob, f"common_norm at eps2 = {level:.6g}"))
        if prob.status in ("optimal", "optimal_inaccurate") and Pv.value is not None:
            sdp_eps = level
            okP, epsP, _, _ = _verify_common(np.array(Pv.value), gams, verify_tol)
            if okP and epsP < best[0]:
                best = (epsP, np.array(Pv.value))
        notes.append(f"max s = {lower:.12g} and max ||g||_2 = {upper:.12g} differ by less than tol = {tol:g}: "
                     f"no bisection; one SDP at eps2 = {level:.12g} (status {prob.status}) on {len(work)} of "
                     f"{gams.shape[0]} matrices, re-verified with numpy on all.")

    eps2, P = best
    if P is None:
        verified, P, eps2 = False, np.eye(n), eps_I
    else:
        P = 0.5 * (P + P.T)
        P = P / float(np.linalg.eigvalsh(P)[0])      # scale-free: report P with smallest eigenvalue 1
        verified, eps2, _, _ = _verify_common(P, gams, verify_tol)
    notes.append(f"P = I gives eps2 = {eps_I:.6g}; lower bound max_k s(g_k) = {lower:.6g}.")
    if verified and eps2 >= 1:
        notes.append(f"eps2 = {eps2:.6g} >= 1: no common contraction; eq21's eps2 < 1 does not hold for this set.")
    elif verified:
        notes.append(f"eps2 = {eps2:.6g} < 1: x^T P x contracts by eps2 at every k (eq21-eq22 with one norm).")
    return CommonNorm(P=P, eps2=float(eps2), verified=bool(verified), lower=lower, upper=upper,
                      eps2_identity=float(eps_I), sdp_eps2=sdp_eps, matrices=int(gams.shape[0]), notes=notes,
                      statuses=statuses)
