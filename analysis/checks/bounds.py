"""The ultimate-bound estimate at the end of the paper's proof, from a measured trajectory.

The proof ends with the set E||chi_i|| <= E||chih_i|| + E||chit_i|| <= Upsilon_i, built from two
scalar recursions:

- eq16-eq17: chit_i(k+1) = (1 - l3) chit_i(k) + f_i(k), ||f_i(k)|| <= psi1, so
  ||chit_i|| -> psi1 / (1 - |1 - l3|) (the paper writes (1 - l3); for the theorem's l3 in (1, 2]
  that factor is negative and only its absolute value bounds the norm);
- eq18-eq22: chih_i(k+1) = gamma_i(k) chih_i(k) + omega_i(k), gamma_i(k) = I - eta Phi Phi^T /
  (mu + ||Phi||^2), ||omega_i(k)|| <= varpi_i, ||gamma_i(k)|| <= eps2, so
  ||chih_i|| -> varpi_i / (1 - eps2).

Here psi1, varpi and eps2 are measured on a run (sups over its steps, or over a tail window), so
Upsilon_i = psi1_i / (1 - |1 - l3|) + varpi_i / (1 - eps2_i) is an a-posteriori estimate for that
run, set beside the measured tail sups of ||chi||, ||chih||, ||chit|| and of the true ||xi||.
E(.) is the value along the one (deterministic) run.

Examples
--------
>>> import rmfac
>>> from rmfac.analysis.checks.bounds import bound_estimate
>>> res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=200), engine="batch")
>>> est = bound_estimate(res)
>>> round(est.full.contraction, 12)          # |1 - l3| with the default l3 = 1.9
0.9
>>> bool(est.within.all())                   # tail sup of ||chi_i|| <= Upsilon_i
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from rmfac.analysis.checks.gamma import gamma_matrices

from rmfac._checks import check_real

__all__ = ["bound_estimate"]


@dataclass(frozen=True)
class BoundTerms:
    """The factors and forcing bounds of eq17 and eq22 over one window of steps.

    Attributes
    ----------
    window : tuple of int
        (k_start, k_stop): the sups run over the transitions k -> k+1 with k_start <= k < k_stop.
    psi1 : ndarray (N,)
        sup_k ||chit_i(k+1) - (1 - l3) chit_i(k)|| (the forcing of eq16-eq17).
    psi1_at : ndarray of int (N,)
        The step k attaining it.
    varpi : ndarray (N,)
        sup_k ||chih_i(k+1) - gamma_i(k) chih_i(k)|| (omega_i of eq18).
    varpi_at : ndarray of int (N,)
    eps2 : ndarray (N,)
        max_k s(gamma_i(k)) (spectral radius).
    eps2_at : ndarray of int (N,)
    gamma_norm : ndarray (N,)
        max_k ||gamma_i(k)||_2 (equal to eps2: gamma is symmetric).
    contraction : float
        |1 - l3|, the factor of eq17.
    upsilon_tilde, upsilon_hat, upsilon : ndarray (N,)
        psi1 / (1 - |1 - l3|), varpi / (1 - eps2) and their sum; inf when a factor is >= 1.
    reasons : tuple of str
        Why an entry is inf (empty when all are finite).
    """

    window: tuple
    psi1: np.ndarray
    psi1_at: np.ndarray
    varpi: np.ndarray
    varpi_at: np.ndarray
    eps2: np.ndarray
    eps2_at: np.ndarray
    gamma_norm: np.ndarray
    contraction: float
    upsilon_tilde: np.ndarray
    upsilon_hat: np.ndarray
    upsilon: np.ndarray
    reasons: tuple

    @property
    def overall(self) -> float:
        """max_i Upsilon_i."""
        return float(np.max(self.upsilon))

    def as_dict(self) -> dict:
        """Per-agent values as lists (JSON-friendly).

        Examples
        --------
        >>> import rmfac
        >>> res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=60), engine="batch")
        >>> sorted(bound_estimate(res).full.as_dict())[:3]
        ['contraction', 'eps2', 'eps2_at']
        """
        out = {}
        for name in ("psi1", "psi1_at", "varpi", "varpi_at", "eps2", "eps2_at", "gamma_norm",
                     "upsilon_tilde", "upsilon_hat", "upsilon"):
            out[name] = np.asarray(getattr(self, name)).tolist()
        out.update(window=list(self.window), contraction=self.contraction, overall=self.overall,
                   reasons=list(self.reasons))
        return out


@dataclass(frozen=True)
class BoundEstimate:
    """Result of :func:`bound_estimate` (per-agent arrays have shape (N,)).

    Attributes
    ----------
    full : BoundTerms
        Sups over every step of the run.
    tail_window : BoundTerms
        Sups over the tail window only (the transient dominates the full sups).
    tail : float
        The tail fraction; the tail is k >= tail_start.
    tail_start, steps : int
    tail_sup_chi, tail_sup_chi_hat, tail_sup_chi_tilde, tail_sup_xi : ndarray (N,)
        Measured sup over the tail of ||chi_i||, ||chih_i||, ||chit_i|| and the true ||xi_i||.
    within : ndarray of bool (N,)
        tail_sup_chi <= full.upsilon.
    within_tail : ndarray of bool (N,)
        tail_sup_chi <= tail_window.upsilon.
    within_xi : ndarray of bool (N,)
        tail_sup_xi <= full.upsilon (the bound is on chi, not on xi).
    recursion_bound : ndarray (N,)
        What the two recursions guarantee over the tail, transient included:
        max(||chit(k1)||, psi1_t / (1 - |1 - l3|)) + max(||chih(k1)||, varpi_t / (1 - g_t)) with the
        tail-window sups (g_t = max ||gamma||_2); always >= tail_sup_chi (a consistency check).
    eq16_residual, eq18_residual : float
        max over steps and agents of the gap between the measured forcing and its closed form
        (eq16: dchi(k+1) - Phi du - theta-hat - l1 delta-hat - l2 d-hat; eq18 with eq6 as read:
        gamma (l1 delta-hat + l2 d-hat + l3 chit) + theta-hat). NaN when the arrays are missing.
    sup_theta_hat : float
        sup ||theta-hat_i(k)||: the term the paper's omega_i leaves out.
    radius_norm_gap : float
        max |s(gamma) - ||gamma||_2| (0 up to rounding: gamma is symmetric).
    notes : tuple of str
        Plain statements where the paper's argument and the computed figures differ.
    """

    full: BoundTerms
    tail_window: BoundTerms
    tail: float
    tail_start: int
    steps: int
    tail_sup_chi: np.ndarray
    tail_sup_chi_hat: np.ndarray
    tail_sup_chi_tilde: np.ndarray
    tail_sup_xi: np.ndarray
    within: np.ndarray
    within_tail: np.ndarray
    within_xi: np.ndarray
    recursion_bound: np.ndarray
    eq16_residual: float
    eq18_residual: float
    sup_theta_hat: float
    radius_norm_gap: float
    notes: tuple

    @property
    def upsilon(self) -> np.ndarray:
        """Upsilon_i from the full-run sups (``full.upsilon``)."""
        return self.full.upsilon

    def summary(self) -> dict:
        """Overall figures (max over agents) as plain numbers.

        Examples
        --------
        >>> import rmfac
        >>> res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=60), engine="batch")
        >>> s = bound_estimate(res).summary()
        >>> round(s["contraction"], 12), s["upsilon"] >= s["upsilon_tilde"]
        (0.9, True)
        """
        f, t = self.full, self.tail_window
        return {
            "steps": self.steps, "tail": self.tail, "tail_start": self.tail_start,
            "contraction": f.contraction,
            "psi1": float(np.max(f.psi1)), "varpi": float(np.max(f.varpi)), "eps2": float(np.max(f.eps2)),
            "upsilon_tilde": float(np.max(f.upsilon_tilde)), "upsilon_hat": float(np.max(f.upsilon_hat)),
            "upsilon": f.overall,
            "tail_psi1": float(np.max(t.psi1)), "tail_varpi": float(np.max(t.varpi)),
            "tail_eps2": float(np.max(t.eps2)), "tail_upsilon": t.overall,
            "tail_sup_chi": float(np.max(self.tail_sup_chi)),
            "tail_sup_chi_hat": float(np.max(self.tail_sup_chi_hat)),
            "tail_sup_chi_tilde": float(np.max(self.tail_sup_chi_tilde)),
            "tail_sup_xi": float(np.max(self.tail_sup_xi)),
            "within": bool(np.all(self.within)), "within_tail": bool(np.all(self.within_tail)),
            "within_xi": bool(np.all(self.within_xi)),
            "recursion_bound": float(np.max(self.recursion_bound)),
            "eq16_residual": self.eq16_residual, "eq18_residual": self.eq18_residual,
            "sup_theta_hat": self.sup_theta_hat, "radius_norm_gap": self.radius_norm_gap,
            "reasons": list(f.reasons) + [r for r in t.reasons if r not in f.reasons],
            "notes": list(self.notes),
        }


def _terms(window, ft, w, s, g2, a, upsilon_rel_tol=0.0):
    """BoundTerms from per-step norms ft (forcing of eq16), w (omega), s (radius), g2 (norm), shape (K, N)."""
    k0, k1 = window
    sl = slice(k0, k1)
    psi1, psi1_at = ft[sl].max(axis=0), ft[sl].argmax(axis=0) + k0
    varpi, varpi_at = w[sl].max(axis=0), w[sl].argmax(axis=0) + k0
    eps2, eps2_at = s[sl].max(axis=0), s[sl].argmax(axis=0) + k0
    gnorm = g2[sl].max(axis=0)
    reasons = []
    if a < 1:
        ut = psi1 / (1.0 - a)
    else:
        ut = np.full_like(psi1, math.inf)
        reasons.append(f"|1 - l3| = {a:.6g} >= 1: eq17 gives no bound on chi-tilde (window k in [{k0}, {k1}))")
    uh = np.full_like(varpi, math.inf)
    ok = eps2 < 1
    uh[ok] = varpi[ok] / (1.0 - eps2[ok])
    for i in np.flatnonzero(~ok):
        reasons.append(f"agent {i}: eps2 = max_k s(gamma_i(k)) = {eps2[i]:.6g} >= 1 at step {eps2_at[i]} "
                       f"(Phi_i(k) Phi_i(k)^T singular): eq22 gives no bound on chi-hat (window k in [{k0}, {k1}))")
    return BoundTerms(window=(k0, k1), psi1=psi1, psi1_at=psi1_at, varpi=varpi, varpi_at=varpi_at, eps2=eps2,
                      eps2_at=eps2_at, gamma_norm=gnorm, contraction=a, upsilon_tilde=ut, upsilon_hat=uh,
                      upsilon=ut + uh, reasons=tuple(reasons))


def _events(arr):
    """Transitions k -> k+1 right after an event at step e (k in {e-1, e, e+1}): a DoS release of agent i
    (h_i(e-1) = 0, h_i(e) = 1 for some component) or a leader switch (y0(e) != y0(e-1))."""
    def near(e):
        e = np.asarray(e, dtype=int)
        return set((e - 1).tolist()) | set(e.tolist()) | set((e + 1).tolist())

    ev = {}
    h = arr.get("dos")
    if h is not None:
        h = np.asarray(h, dtype=float)
        rel = np.any((h[:-1] == 0) & (h[1:] == 1), axis=-1)   # (T-1, N): release at e = index + 1
        ev["release"] = {i: near(np.flatnonzero(rel[:, i]) + 1) for i in range(rel.shape[1])}
    y0 = arr.get("y0")
    if y0 is not None:
        y0 = np.asarray(y0, dtype=float)
        ev["switch"] = near(np.flatnonzero(np.any(y0[1:] != y0[:-1], axis=-1)) + 1)
    return ev


def _fmt(v):
    return f"{v:.4g}"


def bound_estimate(result, tail=0.2) -> BoundEstimate:
    """Ultimate-bound estimate Upsilon_i of the paper's final set, from one resilient run.

    Measures psi1_i = sup_k ||chit_i(k+1) - (1 - l3) chit_i(k)|| (eq16-eq17), varpi_i = sup_k
    ||chih_i(k+1) - gamma_i(k) chih_i(k)|| (eq18), eps2_i = max_k s(gamma_i(k)) (eq21) and forms
    Upsilon_i = psi1_i / (1 - |1 - l3|) + varpi_i / (1 - eps2_i) (inf, with a reason, when a
    factor is >= 1), once with sups over the whole run and once over the tail window only;
    sets them beside the measured tail sups.

    Parameters
    ----------
    result : rmfac.Result
        A run of the ``resilient`` scheme (it has ``chi_hat`` and ``chi_tilde``) that did not
        diverge, with at least 3 steps. ``meta["scenario"]["controller"]`` gives eta, mu, l and
        matrix_norm.
    tail : float in (0, 1)
        The tail is k >= floor(T (1 - tail)) (as in ``Result.metric_values``), at least two steps.

    Returns
    -------
    BoundEstimate
        ``.full`` and ``.tail_window`` (``rmfac.analysis.checks.bounds.BoundTerms``), the measured tail sups, the
        ``within*`` flags, consistency residuals, ``.notes`` and ``.summary()``.

    Raises
    ------
    ValueError
        Not the resilient scheme, a diverged run, too few steps, bad ``tail``.
    TypeError
        ``result`` is not a result object.

    Notes
    -----
    The recursions are exact consequences of the update rules, so with the measured sups the
    estimate is a valid bound for this run whenever both factors are < 1 (up to the decaying
    transient |1 - l3|^k ||chit(0)||); ``BoundEstimate.recursion_bound`` adds that term.

    Examples
    --------
    >>> import rmfac
    >>> res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=100), engine="batch")
    >>> est = bound_estimate(res, tail=0.3)
    >>> est.tail_start, est.full.window, est.tail_window.window
    (70, (0, 99), (70, 99))
    >>> bool(est.eq18_residual < 1e-9), bool(est.radius_norm_gap < 1e-12)
    (True, True)
    """
    if not (hasattr(result, "arrays") and hasattr(result, "meta")):
        raise TypeError(f"result: expected an rmfac.Result, got {type(result).__name__}")
    check_real(tail, "tail", 0, 1, lo_open=True, hi_open=True, what="a fraction in (0, 1)")
    arr = result.arrays
    try:
        ctrl = result.meta["scenario"]["controller"]
    except (KeyError, TypeError):
        raise ValueError("result.meta: expected meta['scenario']['controller'] (eta, mu, l, matrix_norm)") from None
    scheme = ctrl.get("scheme", "resilient")
    missing = [k for k in ("chi", "chi_hat", "chi_tilde", "phi_hat", "xi") if k not in arr]
    if scheme != "resilient" or "chi_hat" in missing or "chi_tilde" in missing:
        raise ValueError(f"result: the bound estimate needs the resilient scheme's observer (chi_hat, chi_tilde); "
                         f"got scheme {scheme!r} with arrays {sorted(arr)}")
    if missing:
        raise ValueError(f"result: missing arrays {missing}")
    div = result.meta.get("diverged_at")
    if div is not None:
        raise ValueError(f"result: the run diverged at step {div}; its trajectory has no ultimate bound to estimate")
    chi = np.asarray(arr["chi"], dtype=float)
    chih = np.asarray(arr["chi_hat"], dtype=float)
    chit = np.asarray(arr["chi_tilde"], dtype=float)
    phi = np.asarray(arr["phi_hat"], dtype=float)
    xi = np.asarray(arr["xi"], dtype=float)
    T, N, n = chi.shape
    if T < 3:
        raise ValueError(f"result: need at least 3 steps for the recursions and a tail, got {T}")
    for name, a in (("chi", chi), ("chi_hat", chih), ("chi_tilde", chit), ("phi_hat", phi), ("xi", xi)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"result.{name}: non-finite values (a diverged or truncated run?)")
    eta, mu = float(ctrl["eta"]), float(ctrl["mu"])
    gains = np.asarray(ctrl["l"], dtype=float)
    l1, l2, l3 = gains[0], gains[1], gains[2]
    matrix_norm = ctrl.get("matrix_norm", "2")
    a = float(abs(1.0 - l3))

    k1 = min(T - 2, int(np.floor(T * (1 - tail))))
    # per-step quantities for the transitions k -> k+1, k = 0..T-2
    ft_vec = chit[1:] - (1.0 - l3) * chit[:-1]
    ft = np.linalg.norm(ft_vec, axis=-1)
    gam = gamma_matrices(phi, eta, mu, matrix_norm)              # (T, N, n, n)
    w_vec = chih[1:] - np.einsum("knij,knj->kni", gam[:-1], chih[:-1])
    w = np.linalg.norm(w_vec, axis=-1)
    s_all = np.max(np.abs(np.linalg.eigvals(gam)), axis=-1)       # (T, N)
    g2_all = np.linalg.norm(gam, ord=2, axis=(-2, -1))
    radius_norm_gap = float(np.max(np.abs(s_all - g2_all)))
    s, g2 = s_all[:-1], g2_all[:-1]
    full = _terms((0, T - 1), ft, w, s, g2, a)
    tw = _terms((k1, T - 1), ft, w, s, g2, a)

    # closed forms of the forcing (consistency with the update rules as read in docs/algorithm.rst)
    eq16_res = eq18_res = sup_thh = math.nan
    if all(k in arr for k in ("theta_hat", "d_hat", "delta_hat")):
        thh = np.asarray(arr["theta_hat"], dtype=float)
        dh = np.asarray(arr["d_hat"], dtype=float)
        deh = np.asarray(arr["delta_hat"], dtype=float)
        sup_thh = float(np.max(np.linalg.norm(thh, axis=-1)))
        om = np.einsum("knij,knj->kni", gam[:-1], (l1 * deh + l2 * dh + l3 * chit)[:-1]) + thh[:-1]
        eq18_res = float(np.max(np.abs(w_vec - om)))
        if "u" in arr:
            u = np.asarray(arr["u"], dtype=float)
            u_init = np.asarray(ctrl.get("u_init", np.zeros(u.shape[1:])), dtype=float)
            du = u - np.concatenate([u_init[None], u[:-1]])
            f16 = ((chi[1:] - chi[:-1]) - np.einsum("knij,knj->kni", phi[:-1], du[:-1])
                   - thh[:-1] - l1 * deh[:-1] - l2 * dh[:-1])
            eq16_res = float(np.max(np.abs(ft_vec - f16)))

    tail_norm = lambda x: np.linalg.norm(x[k1:], axis=-1).max(axis=0)  # noqa: E731
    sup_chi, sup_chih, sup_chit, sup_xi = (tail_norm(x) for x in (chi, chih, chit, xi))
    tol = 1e-12
    within = sup_chi <= full.upsilon * (1 + tol)
    within_tail = sup_chi <= tw.upsilon * (1 + tol)
    within_xi = sup_xi <= full.upsilon * (1 + tol)

    x_t0 = np.linalg.norm(chit[k1], axis=-1)
    x_h0 = np.linalg.norm(chih[k1], axis=-1)
    rb_t = np.maximum(x_t0, tw.upsilon_tilde) if a < 1 else np.full(N, math.inf)
    g_t = tw.gamma_norm
    with np.errstate(divide="ignore"):
        rb_h = np.where(g_t < 1, np.maximum(x_h0, tw.varpi / np.where(g_t < 1, 1 - g_t, 1.0)), math.inf)
    recursion_bound = rb_t + rb_h

    notes = _notes(l3, a, eta, full, tw, sup_chi, sup_xi, within, within_tail, within_xi,
                   eq18_res, sup_thh, radius_norm_gap, matrix_norm, k1, _events(arr))
    return BoundEstimate(full=full, tail_window=tw, tail=float(tail), tail_start=k1, steps=T,
                         tail_sup_chi=sup_chi, tail_sup_chi_hat=sup_chih, tail_sup_chi_tilde=sup_chit,
                         tail_sup_xi=sup_xi, within=within, within_tail=within_tail, within_xi=within_xi,
                         recursion_bound=recursion_bound, eq16_residual=eq16_res, eq18_residual=eq18_res,
                         sup_theta_hat=sup_thh, radius_norm_gap=radius_norm_gap, notes=tuple(notes))


def _notes(l3, a, eta, full, tw, sup_chi, sup_xi, within, within_tail, within_xi,
           eq18_res, sup_thh, gap, matrix_norm, k1, events):
    notes = []
    if l3 > 1:
        notes.append(
            f"eq17 uses (1 - l3) = {_fmt(1 - l3)} as a contraction factor; for l3 in the theorem's range (1, 2] it is "
            f"negative, and the norm recursion needs |1 - l3| = {_fmt(a)}, so the limit is psi1 / (2 - l3) "
            f"(here x{_fmt(1 / (1 - a)) if a < 1 else 'inf'}), not the psi1 / l3 that the paper's geometric sum "
            f"gives (x{_fmt(1 / l3)}); l3 = 2, which the theorem allows, gives no contraction at all.")
    elif l3 <= 0 or l3 >= 2:
        notes.append(f"l3 = {_fmt(l3)} is outside (0, 2): |1 - l3| >= 1 and eq17 gives no bound.")
    notes.append(
        f"gamma_i(k) is symmetric, so ||gamma||_2 = s(gamma) (measured gap {gap:.1e}): Lemma 3's kappa can be 0 in "
        f"eq21. Its eigenvalues are 1 - eta sigma_j^2 / (mu + ||Phi||^2), in (1 - eta, 1], so eps2 > 1 - eta = "
        f"{_fmt(1 - eta)} whatever Phi is and 1/(1 - eps2) > 1/eta = {_fmt(1 / eta)}; eq20-eq21 write rho where "
        "gamma has eta.")
    if math.isfinite(eq18_res):
        notes.append(
            f"eq18 expands with l1 theta-hat and its omega_i leaves theta-hat out; with eq6 as read (p = Phi du + "
            f"theta-hat) the exact forcing is omega = gamma (l1 delta-hat + l2 d-hat + l3 chit) + theta-hat "
            f"(matches the trajectory to {eq18_res:.1e}); sup ||theta-hat|| = {_fmt(sup_thh)} is missing from the "
            "paper's omega.")
    def where(steps):
        tags = []
        for i, k in enumerate(np.asarray(steps).tolist()):
            tag = [t for t, hit in (("after a DoS release", k in events.get("release", {}).get(i, ())),
                                    ("after a leader switch", k in events.get("switch", ())),
                                    ("start", k < 5)) if hit]
            tags.append(f"{k}" + (f" ({', '.join(tag)})" if tag else ""))
        return ", ".join(tags)

    notes.append(
        f"The full-run sups come from the transient: psi1_i is attained at k = {where(full.psi1_at)} and varpi_i at "
        f"k = {where(full.varpi_at)}; over the tail window (k >= {k1}; psi1_i at k = {where(tw.psi1_at)}) "
        f"psi1 = {_fmt(np.max(tw.psi1))}, varpi = {_fmt(np.max(tw.varpi))}, eps2 = {_fmt(np.max(tw.eps2))}, "
        f"Upsilon = {_fmt(tw.overall)} against {_fmt(full.overall)} from the full run.")
    verdict = "within" if np.all(within) else f"above it for agents {np.flatnonzero(~within).tolist()}"
    notes.append(f"Measured tail sup of ||chi_i|| (max {_fmt(np.max(sup_chi))}) is {verdict} the full-run estimate "
                 f"(max Upsilon_i {_fmt(full.overall)}); with the tail-window estimate it is "
                 + ("within." if np.all(within_tail) else
                    f"above it for agents {np.flatnonzero(~within_tail).tolist()} (the tail-window forcing does "
                    "not account for the state at the start of the window)."))
    notes.append(
        f"The final set bounds chi (the FDI-corrupted, DoS-held measured error), while the problem statement asks "
        f"for a bound on E||xi_i||; the true tail sup ||xi_i|| (max {_fmt(np.max(sup_xi))}) is "
        + ("within the estimate." if np.all(within_xi) else
           f"above the estimate for agents {np.flatnonzero(~within_xi).tolist()}."))
    if np.any(full.eps2 >= 1):
        notes.append("Some gamma_i(k) has eigenvalue 1 (Phi_i(k) rank-deficient, always so when n > m): eq21's "
                     "eps2 < 1 does not hold along this run.")
    notes.append("psi1 names two different constants in the proof (the forcing bound of eq16-eq17 and later the "
                 "bound of l1 (Phi du + theta-hat)); here psi1 is the first. E(.) is the value along this single "
                 "deterministic run, and the sups are measured on it (a posteriori), not a priori constants.")
    if matrix_norm == "fro":
        notes.append("||Phi|| is the Frobenius norm in gamma (matrix_norm = 'fro').")
    return notes
