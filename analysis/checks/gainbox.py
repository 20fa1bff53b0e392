r"""Verified boxes of observer gains: one quadratic Lyapunov function for a whole box (an SDP).

The reduced observer error map R(l) (:func:`rmfac.analysis.checks.observer.reduced_map`,
3 x 3 per component on ``(chi_tilde, theta_tilde, r)``) has entries that are
multi-affine in l1..l8 (affine in each gain separately).  Over a box of gains
R therefore lies in the convex hull of its 2^8 = 256 vertex matrices R_v.  The
Schur-complement form

.. code-block:: text

    [[ (1-c) P,   R^T P  ],
     [ P R,       (1-c) P ]]  >= 0          <=>   R^T P R <= (1-c)^2 P   (P > 0)

is affine in R for fixed P, so if one P >= I satisfies it at all 256 vertices
it satisfies it at every R of the box: ``||x+||_P <= (1 - c) ||x||_P`` with the
same P for every gain in the box (even gains that vary with time inside it).
That is a contraction with margin c of the reduced error dynamics; for n
output components ``kron(P, I_n)`` proves it for ``kron(R, I_n)`` the same way.

:func:`observer_gain_box` bisects on the half-width h of the box
``nominal +- h`` (clipped to the allowed domain) and solves the LMIs with cvxpy
and Clarabel.  Every certificate is re-checked by ``GainBox.verify()`` with
plain numpy (eigenvalues of P and of ``(1-c)^2 P - R^T P R`` at the vertices
and at random interior points, spectral radius of R there) before its status
is ``"verified"``.

Examples
--------
>>> from rmfac.analysis.checks.gainbox import observer_gain_box
>>> box = observer_gain_box([0.14, 0.97, 1.98, 0.53, 0.25, 1.90, 0.64, 0.80], margin=0.1,
...                         max_halfwidth=0.02, tol=0.01)
>>> box.status, box.verified, box.halfwidth
('verified', True, 0.02)
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
from rmfac.analysis.checks.arrays import solve_clarabel
from rmfac.analysis.checks.observer import GAIN_NAMES, PAPER_RANGES, as_gains, stack_R
from rmfac.analysis.errors import SolverFailure

from rmfac._checks import check_count, check_flag, check_positive, check_real

__all__ = ["observer_gain_box"]

_MASKS = ((np.arange(256)[:, None] >> np.arange(8)[None, :]) & 1).astype(bool)   # vertex v, gain j: upper?
_TIGHT = 1e-6        # the SDP asks for LMI >= _TIGHT I (strict), so roundoff cannot break the numpy check




def box_vertices(lower, upper):
    """The 256 vertices of the gain box [lower, upper] (rows l1..l8).

    Parameters
    ----------
    lower, upper : sequence of 8 float

    Returns
    -------
    numpy.ndarray, shape (256, 8)
        Row v has gain j at ``upper[j]`` if bit j of v is set, else at ``lower[j]``.

    Examples
    --------
    >>> V = box_vertices([0.0] * 8, [1.0] * 8)
    >>> V.shape, V[0].tolist() == [0.0] * 8, V[255].tolist() == [1.0] * 8
    ((256, 8), True, True)
    """
    lo, hi = as_gains(lower, "lower"), as_gains(upper, "upper")
    return np.where(_MASKS, hi[None, :], lo[None, :])


def _min_lmi_eig(P, R, c):
    """Smallest eigenvalue of (1-c)^2 P - R^T P R for each R of a stack (..., 3, 3)."""
    S = (1.0 - c) ** 2 * P - np.swapaxes(R, -1, -2) @ P @ R
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    return np.linalg.eigvalsh(S)[..., 0]


def _radius(R):
    return np.max(np.abs(np.linalg.eigvals(R)), axis=-1)


def _gain_index(i, name):
    if isinstance(i, str):
        if i not in GAIN_NAMES:
            raise ValueError(f"{name}: expected a gain name in {GAIN_NAMES} or an index 0..7, got {i!r}")
        return GAIN_NAMES.index(i)
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i <= 7:
        raise ValueError(f"{name}: expected a gain index 0..7 (0 = l1) or a name 'l1'..'l8', got {i!r}")
    return int(i)


@dataclass
class GainBox:
    """A box of observer gains and its Lyapunov certificate (see :func:`observer_gain_box`).

    Attributes
    ----------
    nominal : numpy.ndarray, shape (8,)
        The centre l1..l8.
    margin : float
        The contraction margin c: ``R^T P R <= (1 - c)^2 P`` on the box.
    rel : bool
        Whether ``halfwidth`` is relative (gain j in ``nominal_j (1 +- h)``).
    domain : numpy.ndarray, shape (8, 2), or None
        The allowed (lower, upper] per gain the box is clipped to.
    status : str
        ``"verified"`` (SDP solved and re-verified by numpy), ``"infeasible"``
        (not even h = 0 works; see ``reason``), ``"inaccurate"`` (the LMI at
        h = 0 was found infeasible only to low accuracy) or ``"unverified"`` (a
        certificate that :meth:`verify` rejected; see ``reason``).
    reason : str or None
        Why the status is not ``"verified"``.
    lower, upper : numpy.ndarray, shape (8,), or None
        The verified box (None when infeasible).
    P : numpy.ndarray, shape (3, 3), or None
        The Lyapunov matrix (P >= I) on ``(chi_tilde, theta_tilde, r)``.
    halfwidth : float or None
        The half-width h found by the bisection.
    verified : bool
        Whether the last :meth:`verify` passed.
    details : dict
        Figures of the last :meth:`verify` (smallest eigenvalues, radii).
    history : list of (float, bool, str)
        The half-widths tried, whether each was feasible, and why not.
    """

    nominal: np.ndarray
    margin: float
    rel: bool
    domain: np.ndarray | None
    status: str
    reason: str | None = None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    P: np.ndarray | None = None
    halfwidth: float | None = None
    verified: bool = False
    details: dict = field(default_factory=dict)
    history: list = field(default_factory=list)

    @property
    def chebyshev_center(self):
        """The centre of the box (the point deepest inside it; None when there is no box)."""
        if self.lower is None or self.upper is None:
            return None
        return 0.5 * (np.asarray(self.lower, dtype=float) + np.asarray(self.upper, dtype=float))

    def contains(self, l):
        """Whether gains l lie in the verified box (False when there is none).

        Parameters
        ----------
        l : sequence of 8 float

        Returns
        -------
        bool

        Examples
        --------
        >>> box = GainBox(nominal=np.ones(8), margin=0.1, rel=False, domain=None, status="verified",
        ...               lower=np.zeros(8), upper=np.full(8, 2.0), P=np.eye(3), halfwidth=1.0)
        >>> box.contains([1.5] * 8), box.contains([2.5] + [1.0] * 7)
        (True, False)
        """
        x = as_gains(l)
        if self.lower is None or self.upper is None:
            return False
        return bool(np.all(x >= self.lower - 1e-12) and np.all(x <= self.upper + 1e-12))

    def vertex_gains(self):
        """The 256 vertices of the box, shape (256, 8).

        Examples
        --------
        >>> box = GainBox(nominal=np.ones(8), margin=0.1, rel=False, domain=None, status="verified",
        ...               lower=np.zeros(8), upper=np.full(8, 2.0), P=np.eye(3), halfwidth=1.0)
        >>> box.vertex_gains().shape
        (256, 8)
        """
        if self.lower is None:
            raise ValueError(f"this gain box has no vertices (status {self.status!r}: {self.reason})")
        return box_vertices(self.lower, self.upper)

    def vertices(self, i, j):
        """The rectangle of gains i and j (the box's 2-D projection), as a closed polygon for plotting.

        Parameters
        ----------
        i, j : int or str
            Gain indices 0..7 (0 = l1) or names ``"l1"``..``"l8"``.

        Returns
        -------
        numpy.ndarray, shape (5, 2)
            Corners (lower, lower), (upper, lower), (upper, upper), (lower, upper)
            and the first again.

        Examples
        --------
        >>> box = GainBox(nominal=np.ones(8), margin=0.1, rel=False, domain=None, status="verified",
        ...               lower=np.zeros(8), upper=np.arange(1.0, 9.0), P=np.eye(3), halfwidth=1.0)
        >>> box.vertices("l3", 7).tolist()
        [[0.0, 0.0], [3.0, 0.0], [3.0, 8.0], [0.0, 8.0], [0.0, 0.0]]
        """
        a, b = _gain_index(i, "i"), _gain_index(j, "j")
        if self.lower is None:
            raise ValueError(f"this gain box has no vertices (status {self.status!r}: {self.reason})")
        lo, hi = self.lower, self.upper
        return np.array([[lo[a], lo[b]], [hi[a], lo[b]], [hi[a], hi[b]], [lo[a], hi[b]], [lo[a], lo[b]]])

    def verify(self, samples=200, seed=0, tol=1e-9):
        """Re-check the certificate with plain numpy, independently of cvxpy.

        Checks that P is finite and symmetric with eigenvalues >= 1, that
        ``(1-c)^2 P - R^T P R`` is positive semidefinite at all 256 vertices
        and at ``samples`` random points of the box, and that the spectral
        radius of R is <= 1 - c at those points.  Sets :attr:`verified`,
        :attr:`details` and the status (``"verified"`` or ``"unverified"``
        with the failing condition in :attr:`reason`).

        Parameters
        ----------
        samples : int
            Random interior points (uniform in the box, ``seed``).
        seed : int
        tol : float
            Allowed roundoff, relative to ``||P||``.

        Returns
        -------
        bool
            Whether the certificate holds.

        Examples
        --------
        >>> box = observer_gain_box([0.14, 0.97, 1.98, 0.53, 0.25, 1.90, 0.64, 0.80], margin=0.3,
        ...                         max_halfwidth=0.01, tol=0.01)
        >>> box.verify(samples=20)
        True
        >>> box.P = np.eye(3)                      # tampered: not a Lyapunov matrix of R
        >>> box.verify(samples=20), box.status
        (False, 'unverified')
        """
        if self.P is None or self.lower is None:
            self.verified = False
            self.details = {}
            return False
        c = float(self.margin)
        P = np.asarray(self.P, dtype=np.float64)
        fail = []
        det = {}
        if P.shape != (3, 3) or not np.all(np.isfinite(P)):
            fail.append(f"P is not a finite 3 x 3 matrix (shape {P.shape})")
        else:
            scale = max(1.0, float(np.linalg.norm(P, 2)))
            asym = float(np.max(np.abs(P - P.T)))
            det["P_asymmetry"] = asym
            if asym > tol * scale:
                fail.append(f"P is not symmetric (max |P - P^T| = {asym:.3g})")
            Ps = 0.5 * (P + P.T)
            eP = float(np.linalg.eigvalsh(Ps)[0])
            det["P_min_eig"] = eP
            det["P_cond"] = float(np.linalg.cond(Ps)) if eP > 0 else float("inf")
            if eP < 1.0 - tol * scale:
                fail.append(f"P >= I fails: smallest eigenvalue of P is {eP:.6g}")
            Rv = stack_R(self.vertex_gains())
            mv = _min_lmi_eig(Ps, Rv, c)
            kv = int(np.argmin(mv))
            det["vertex_min_eig"] = float(mv[kv])
            det["vertex_max_radius"] = float(np.max(_radius(Rv)))
            if mv[kv] < -tol * scale:
                gv = self.vertex_gains()[kv].round(6).tolist()
                fail.append(f"(1-c)^2 P - R^T P R is not PSD at vertex {kv} (gains {gv}): "
                            f"smallest eigenvalue {mv[kv]:.3g}")
            rng = np.random.default_rng(seed)
            pts = rng.uniform(self.lower, self.upper, size=(int(samples), 8))
            if pts.shape[0]:
                Rs = stack_R(pts)
                ms = _min_lmi_eig(Ps, Rs, c)
                rs = _radius(Rs)
                det["sample_min_eig"] = float(np.min(ms))
                det["sample_max_radius"] = float(np.max(rs))
                if np.min(ms) < -tol * scale:
                    k = int(np.argmin(ms))
                    fail.append(f"(1-c)^2 P - R^T P R is not PSD at sample gains {pts[k].round(6).tolist()}:"
                                f" smallest eigenvalue {ms[k]:.3g}")
                if np.max(rs) > 1.0 - c + 1e-12:
                    k = int(np.argmax(rs))
                    fail.append(f"spectral radius {rs[k]:.6g} > 1 - c = {1.0 - c:.6g} at sample gains "
                                f"{pts[k].round(6).tolist()}")
            det["samples"] = int(samples)
        self.details = det
        self.verified = not fail
        if self.verified:
            self.status, self.reason = "verified", None
        else:
            self.status, self.reason = "unverified", "; ".join(fail)
        return self.verified

    def __repr__(self):
        if self.lower is None:
            return f"GainBox(status={self.status!r}, margin={self.margin}, reason={self.reason!r})"
        kind = "relative" if self.rel else "absolute"
        return (f"GainBox(status={self.status!r}, margin={self.margin}, halfwidth={self.halfwidth:.6g} ({kind}), "
                f"lower={np.round(self.lower, 6).tolist()}, upper={np.round(self.upper, 6).tolist()})")


class _LyapunovSDP:
    """The LMI feasibility problem for 256 vertex matrices, compiled once.

    The vertex matrices and the factor 1 - c are cvxpy parameters (the problem
    is DPP), so cvxpy canonicalizes it once per process (:func:`_sdp`) and
    each later solve only refills the parameters.
    """

    def __init__(self):
        self.P = cp.Variable((3, 3), symmetric=True)
        self.t = cp.Variable()
        self.a = cp.Parameter(nonneg=True)
        self.R = [cp.Parameter((3, 3)) for _ in range(256)]
        P, a = self.P, self.a
        cons = [P >> np.eye(3), P << self.t * np.eye(3)]
        eye6 = np.eye(6)
        for Rv in self.R:
            S = cp.bmat([[a * P, Rv.T @ P], [P @ Rv, a * P]])
            cons.append(0.5 * (S + S.T) >> _TIGHT * eye6)      # cvxpy's >> constrains only the symmetric part
        self.problem = cp.Problem(cp.Minimize(self.t), cons)

    def solve(self, Rv, c):
        self.a.value = 1.0 - c
        for par, val in zip(self.R, Rv):
            par.value = val
        st = solve_clarabel(self.problem, f"the gain-box LMI (margin {c})")
        if st in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            return st, np.array(self.P.value)
        if st in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return st, None
        raise SolverFailure(f"Clarabel returned status {st!r} on the gain-box LMI (margin {c})")


_SDP = []


def _sdp():
    if not _SDP:
        _SDP.append(_LyapunovSDP())
    return _SDP[0]


def _domain(domain):
    if domain is None:
        return None
    if isinstance(domain, str):
        if domain != "paper":
            raise ValueError(f"domain: expected 'paper', None or an (8, 2) array of (lower, upper], got {domain!r}")
        return PAPER_RANGES.copy()
    arr = np.asarray(domain, dtype=np.float64)
    if arr.shape != (8, 2) or np.any(np.isnan(arr)) or np.any(arr[:, 0] > arr[:, 1]):
        raise ValueError(f"domain: expected 8 (lower, upper] pairs with lower <= upper, got {domain!r}")
    return arr


def observer_gain_box(nominal, margin=0.05, max_halfwidth=None, rel=False, tol=1e-3, domain="paper",
                      samples=200, seed=0):
    """The largest box of observer gains around ``nominal`` verified as a contraction with margin c.

    The box is ``nominal +- h`` per gain (absolute half-width h, the same for
    all 8 gains; or ``nominal_j (1 +- h)`` if ``rel``), clipped to ``domain``.
    It is verified if one P >= I (3 x 3) satisfies the LMI
    ``[[(1-c) P, R_v^T P], [P R_v, (1-c) P]] >= 0`` (i.e. ``R_v^T P R_v <=
    (1-c)^2 P``) at all 256 vertices R_v = R(vertex gains); by multi-affinity
    this covers every gain of the box.  h is found by bisection (to ``tol``)
    between 0 and ``max_halfwidth``; a half-width is accepted only if its
    solution also passes a numpy check at the vertices, and the final
    certificate goes through ``GainBox.verify()``.

    Parameters
    ----------
    nominal : sequence of 8 float
        The centre l1..l8.
    margin : float
        Contraction margin c in [0, 1).
    max_halfwidth : float, optional
        Upper end of the bisection.  Default: with a domain, the largest
        distance from the nominal to an end of its range (beyond which the
        clipped box stops growing); without one, 1.0.
    rel : bool
        Relative half-widths (h is a fraction of each |nominal_j|).
    tol : float
        Bisection tolerance on h.
    domain : {"paper"}, array_like of shape (8, 2), or None
        Allowed ranges (lower, upper] per gain: ``"paper"`` is Theorem 3's
        (``rmfac.analysis.checks.observer.PAPER_RANGES``), None means no restriction.
        The nominal must lie in it; the box is clipped to its closure.
    samples : int
        Random interior points for ``GainBox.verify()``.
    seed : int
        Seed of those points.

    Returns
    -------
    GainBox
        ``status`` is ``"verified"``, or ``"infeasible"`` with ``reason`` (the
        nominal outside the domain, its reduced spectral radius >= 1 - c, or no
        P at h = 0), ``"inaccurate"`` (no P at h = 0, but the solver said so only
        to low accuracy), or ``"unverified"`` if numpy rejected the SDP's answer.

    Raises
    ------
    ValueError
        Invalid arguments.
    SolverFailure
        The solver crashed or returned neither a solution nor infeasibility.

    Examples
    --------
    >>> box = observer_gain_box([0.14, 0.97, 1.98, 0.53, 0.25, 1.90, 0.64, 0.80], margin=0.1,
    ...                         max_halfwidth=0.02, tol=0.01, samples=20)
    >>> box.status, box.contains([0.15, 0.97, 1.97, 0.53, 0.25, 1.90, 0.64, 0.80])
    ('verified', True)
    >>> bad = observer_gain_box([0.14, 0.97, 0.0, 0.53, 0.25, 0.0, 0.64, 0.80], domain=None)
    >>> bad.status, bad.reason.startswith("reduced spectral radius")
    ('infeasible', True)
    """
    nom = as_gains(nominal, "nominal")
    c = check_real(margin, "margin", 0, 1, hi_open=True, what="a number c in [0, 1)")
    check_positive(tol, "tol")
    check_flag(rel, "rel")
    check_count(samples, "samples", 0, "a non-negative integer")
    dom = _domain(domain)
    box = GainBox(nominal=nom, margin=c, rel=bool(rel), domain=dom, status="infeasible")

    if dom is not None:
        out = [f"{GAIN_NAMES[j]} = {nom[j]:g} not in ({dom[j, 0]:g}, {dom[j, 1]:g}]"
               for j in range(8) if not (dom[j, 0] < nom[j] <= dom[j, 1])]
        if out:
            box.reason = "nominal gains outside the allowed domain: " + ", ".join(out)
            return box
    if max_halfwidth is None:
        if dom is not None:
            reach = np.maximum(nom - dom[:, 0], dom[:, 1] - nom)
            if rel:
                scale = np.abs(nom)
                reach = np.where(scale > 0, reach / np.where(scale > 0, scale, 1.0), 0.0)
            hmax = float(np.max(reach))
        else:
            hmax = 1.0
    else:
        if not isinstance(max_halfwidth, (int, float, np.floating)) or not max_halfwidth >= 0:
            raise ValueError(f"max_halfwidth: expected a number >= 0, got {max_halfwidth!r}")
        hmax = float(max_halfwidth)

    rho0 = float(_radius(stack_R(nom)))
    if rho0 >= 1.0 - c:
        box.reason = (f"reduced spectral radius {rho0:.6g} at the nominal gains >= 1 - margin = {1.0 - c:.6g}: "
                      f"no quadratic Lyapunov function can give contraction factor 1 - c even at h = 0")
        box.history.append((0.0, False, box.reason))
        return box

    def bounds(h):
        hw = h * np.abs(nom) if rel else np.full(8, h)
        lo, hi = nom - hw, nom + hw
        if dom is not None:
            lo, hi = np.maximum(lo, dom[:, 0]), np.minimum(hi, dom[:, 1])
        return lo, hi

    sdp = _sdp()

    def attempt(h):
        lo, hi = bounds(h)
        Rv = stack_R(box_vertices(lo, hi))
        rv = _radius(Rv)
        if np.max(rv) >= 1.0 - c:
            k = int(np.argmax(rv))
            return None, f"spectral radius {rv[k]:.6g} >= 1 - c at vertex {k}"
        st, P = sdp.solve(Rv, c)
        if P is None:
            inaccurate.append(st == cp.INFEASIBLE_INACCURATE)
            return None, f"LMI infeasible (solver status {st})"
        P = 0.5 * (P + P.T)
        scale = max(1.0, float(np.linalg.norm(P, 2)))
        m = float(np.min(_min_lmi_eig(P, Rv, c)))
        if m < -1e-9 * scale or np.linalg.eigvalsh(P)[0] < 1.0 - 1e-9 * scale:
            return None, f"solver status {st} but the numpy check fails (smallest LMI eigenvalue {m:.3g})"
        return P, ""

    import cvxpy as cp

    inaccurate = []          # per infeasible LMI: whether the solver said so only to low accuracy
    P0, why = attempt(0.0)
    box.history.append((0.0, P0 is not None, why))
    if P0 is None:
        box.reason = f"no common Lyapunov matrix P >= I even at h = 0: {why}"
        if inaccurate and inaccurate[-1]:
            box.status = "inaccurate"
        return box
    best_h, best_P = 0.0, P0
    P, why = attempt(hmax) if hmax > 0 else (None, "max_halfwidth = 0")
    if hmax > 0:
        box.history.append((hmax, P is not None, why))
    if P is not None:
        best_h, best_P = hmax, P
    else:
        lo_h, hi_h = 0.0, hmax
        while hi_h - lo_h > tol:
            mid = 0.5 * (lo_h + hi_h)
            P, why = attempt(mid)
            box.history.append((mid, P is not None, why))
            if P is not None:
                lo_h, best_P = mid, P
            else:
                hi_h = mid
        best_h = lo_h
    box.halfwidth = best_h
    box.lower, box.upper = bounds(best_h)
    box.P = best_P
    box.status = "unverified"
    box.verify(samples=samples, seed=seed)
    return box
