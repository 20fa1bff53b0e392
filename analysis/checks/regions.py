"""Gain regions with cvxpy (Clarabel) and numpy re-verification.

Two planar gain regions, both derived exactly where the algebra allows it:

- :func:`eta_mu_region`: the (eta, mu) where s(gamma(Phi_k)) <= 1 - c for every given PPJM Phi_k
  (eq18, eq21). The eigenvalues of gamma = I - eta Phi Phi^T/D, D = mu + ||Phi||^2, are
  1 - eta sigma_j^2/D (sigma_j the singular values of Phi) and 1 when n > m. Multiplying
  -(1 - c) <= 1 - eta sigma_j^2/D <= 1 - c by D > 0 gives two *linear* inequalities per Phi:

      eta sigma_low^2 >= c (mu + ||Phi||^2)        eta sigma_max^2 <= (2 - c)(mu + ||Phi||^2)

  The Gershgorin variant (Lemma 2) asks |g_pp| + R_p <= 1 - c for every row p; times D and with
  the absolute value split, with M = Phi Phi^T and r_p = sum_{q != p} |M_pq|:

      eta (M_pp - r_p) >= c (mu + ||Phi||^2)       eta (M_pp + r_p) <= (2 - c)(mu + ||Phi||^2)

  It is a subset of the spectral region (the discs bound the spectrum).
- :func:`rho_lambda_region`: the (rho, lambda) where the windowed PPJM factor
  ||A(k) ... A(k-W+1)||_2 <= 1 - c (eq13-eq14) for every window of given increments. Exact LP for
  W = 1 (empty for m >= 2 and c > 0: the one-step factor is 1); sampled on a grid for W > 1.

Every region is a :class:`Region`: halfplanes ``A x <= b`` (x = the two gains; the last four rows are
the box), ``status``, ``reason``, ``margin``, ``contains``, a Chebyshev centre from an LP,
``vertices`` for plotting and ``Region.verify()``, which recomputes the actual matrices with numpy
at every vertex and at random interior points (or, for an empty region, checks a Farkas certificate).

Examples
--------
>>> import numpy as np
>>> from rmfac.analysis.checks.regions import eta_mu_region
>>> reg = eta_mu_region(np.array([[[1.0]]]), margin=0.1, eta_bounds=(0, 1), mu_bounds=(0.5, 2))
>>> reg.status, reg.contains([0.5, 1.0]), reg.contains([0.1, 1.0])
('solved', True, False)
>>> reg.verify()["ok"]
True
"""
from __future__ import annotations

import numpy as np
from rmfac.analysis.checks.arrays import finite_rows, phi_norm, solve_clarabel
from rmfac.analysis.checks.gamma import gamma_matrices
from rmfac.analysis.checks.ppjm import window_factor
from rmfac.analysis.errors import SolverFailure

from rmfac._checks import check_count, check_float_array, check_matrix_norm, check_real

__all__ = ["eta_mu_region", "largest_margin", "rho_lambda_region"]


# ---------------------------------------------------------------------------------------------- helpers
def _bounds(name, value, *, positive_lo=False):
    try:
        lo, hi = value
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: got {value!r}, expected a pair (low, high) of numbers") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"{name}: got {value!r}, expected finite low < high")
    if positive_lo and not lo > 0:
        raise ValueError(f"{name}: got {value!r}, expected low > 0")
    return lo, hi


def _margin(margin):
    return check_real(margin, "margin", 0, 1.0, hi_open=True)


def _box_rows(b0, b1):
    A = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
    b = np.array([-b0[0], b0[1], -b1[0], b1[1]])
    return A, b


def _two_sided_rows(a, bb, P, c):
    """Rows of  x0 a >= c (x1 + P)  and  x0 bb <= (2 - c)(x1 + P), interleaved (lower, upper)."""
    K = a.shape[0]
    A = np.empty((2 * K, 2))
    b = np.empty(2 * K)
    A[0::2, 0], A[0::2, 1], b[0::2] = -a, c, -c * P
    A[1::2, 0], A[1::2, 1], b[1::2] = bb, -(2.0 - c), (2.0 - c) * P
    return A, b


def _solve(prob, what):
    st = solve_clarabel(prob, what)
    if st in ("optimal", "optimal_inaccurate", "infeasible", "infeasible_inaccurate"):
        return st
    raise SolverFailure(f"{what}: solver status {st!r} (expected optimal or infeasible)")


def _normalized(A, b, lo, scale):
    """Rows of A x <= b in z = (x - lo)/scale, unit-norm; zero rows dropped. Also: a zero row with b < 0."""
    An = A * scale[None, :]
    bn = b - A @ lo
    nr = np.linalg.norm(An, axis=1)
    zero = nr <= 1e-300
    contradiction = bool(np.any(zero & (bn < 0)))
    keep = ~zero
    return An[keep] / nr[keep, None], bn[keep] / nr[keep], contradiction


def _chebyshev_lp(A, b, lo, scale, tol=1e-9):
    """(status, centre in x, radius in z-units) of the largest ball in box-normalized coordinates.

    The LP  max r  s.t.  A_n z + r <= b_n,  -1 <= r <= 1  (unit rows) always has a solution, so the
    solver never has to detect infeasibility: r* > tol is a region with interior ("solved"),
    r* < -tol an empty one ("infeasible"), anything between "degenerate" (no interior).
    """
    import cvxpy as cp
    An, bn, contra = _normalized(A, b, lo, scale)
    if contra:
        return "infeasible", None, None
    z = cp.Variable(2)
    r = cp.Variable()
    prob = cp.Problem(cp.Maximize(r), [An @ z + r <= bn, r >= -1, r <= 1])
    st = _solve(prob, "Chebyshev centre LP")
    if not st.startswith("optimal") or r.value is None:
        raise SolverFailure(f"Chebyshev centre LP: status {st!r} for a problem that always has a solution")
    rv = float(r.value)
    if rv < -tol:
        return "infeasible", None, None
    return ("solved" if rv > tol else "degenerate"), lo + scale * np.asarray(z.value, dtype=float), max(rv, 0.0)


def _clip_polygon(An, bn):
    """Intersection of halfplanes An z <= bn (unit rows) with a large square, as an ordered vertex list."""
    poly = [np.array(p, dtype=float) for p in ((-1e3, -1e3), (1e3 + 1, -1e3), (1e3 + 1, 1e3 + 1), (-1e3, 1e3 + 1))]
    for a, bi in zip(An, bn):
        if not poly:
            break
        out = []
        L = len(poly)
        for j in range(L):
            p, q = poly[j], poly[(j + 1) % L]
            fp, fq = float(a @ p - bi), float(a @ q - bi)
            if fp <= 0:
                out.append(p)
            if (fp < 0 < fq) or (fq < 0 < fp):
                out.append(p + (fp / (fp - fq)) * (q - p))
        dedup = []
        for p in out:
            if not dedup or np.max(np.abs(p - dedup[-1])) > 1e-13:
                dedup.append(p)
        if len(dedup) > 1 and np.max(np.abs(dedup[0] - dedup[-1])) <= 1e-13:
            dedup.pop()
        poly = dedup
    return np.array(poly).reshape(-1, 2)


def _random_in_polygon(V, k, rng):
    """k uniform points in the convex polygon with ordered vertices V (fan triangulation)."""
    if V.shape[0] == 0 or k <= 0:
        return np.zeros((0, 2))
    if V.shape[0] < 3:
        t = rng.random((k, 1))
        return V[0] + t * (V[-1] - V[0])
    tri = [(V[0], V[j], V[j + 1]) for j in range(1, V.shape[0] - 1)]
    area = np.array([abs((q - p)[0] * (r - p)[1] - (q - p)[1] * (r - p)[0]) / 2 for p, q, r in tri])
    if area.sum() <= 0:
        t = rng.random((k, 1))
        return V[0] + t * (V[-1] - V[0])
    pick = rng.choice(len(tri), size=k, p=area / area.sum())
    u, w = rng.random(k), rng.random(k)
    flip = u + w > 1
    u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
    P0 = np.array([tri[j][0] for j in pick])
    P1 = np.array([tri[j][1] for j in pick])
    P2 = np.array([tri[j][2] for j in pick])
    return P0 + u[:, None] * (P1 - P0) + w[:, None] * (P2 - P0)


# ---------------------------------------------------------------------------------------------- Region
class Region:
    """A planar gain region ``{x : A x <= b}`` (or a union of grid cells) with its checks.

    Attributes
    ----------
    kind : str
        ``"eta-mu"`` or ``"rho-lambda"``.
    names : tuple of str
        Names of the two coordinates (x[0], x[1]).
    A, b : ndarray
        Halfplanes A x <= b; the last four rows are the box ``bounds``. For a sampled region: the
        bounding box of the accepted cells (membership is by :attr:`cells`).
    status : str
        ``"solved"`` (exact, with interior), ``"degenerate"`` (non-empty, numerically no interior),
        ``"infeasible"`` (proved empty), ``"sampled"`` (grid cells) or ``"none sampled"`` (no grid cell
        passed: evidence, not a proof of emptiness); see :data:`rmfac.analysis.verdicts.STATUSES`.
    reason : str
        Why the region is empty, or how a sampled one was made ('' for an exact non-empty region).
    margin : float
        The c of the condition "factor <= 1 - c".
    bounds : tuple of two (low, high)
    method : str
    cells : ndarray (C, 4) or None
        Sampled regions: accepted cells (x0_low, x0_high, x1_low, x1_high).
    chebyshev_radius : float or None
        Radius of the Chebyshev ball, in box-normalized units (each coordinate scaled to [0, 1]).
    notes : list of str
    """

    def __init__(self, *, kind, names, A, b, status, reason, margin, bounds, method, measure, notes=(),
                 cells=None, grid=None, farkas=True):
        self.kind, self.names, self.method = kind, tuple(names), method
        self.A = np.asarray(A, dtype=float)
        self.b = np.asarray(b, dtype=float)
        self.status, self.reason, self.margin = status, reason, float(margin)
        self.bounds = tuple(tuple(map(float, x)) for x in bounds)
        self._measure = measure
        self.notes = list(notes)
        self.cells = None if cells is None else np.asarray(cells, dtype=float).reshape(-1, 4)
        self.grid = grid
        self._farkas = farkas
        self._cheb_key = None
        self._cheb = (None, None)

    # ------------------------------------------------------------------ geometry
    @property
    def _lo(self):
        return np.array([self.bounds[0][0], self.bounds[1][0]])

    @property
    def _scale(self):
        return np.array([self.bounds[0][1] - self.bounds[0][0], self.bounds[1][1] - self.bounds[1][0]])

    @property
    def threshold(self):
        """1 - margin: the largest factor allowed inside."""
        return 1.0 - self.margin

    @property
    def sampled(self):
        return self.cells is not None

    def contains(self, point, tol=1e-9):
        """Whether point(s) lie in the region.

        Parameters
        ----------
        point : array_like (2,) or (P, 2)
        tol : float
            Slack on each halfplane, relative to 1 + |b|.

        Returns
        -------
        bool or ndarray of bool

        Examples
        --------
        >>> import numpy as np
        >>> from rmfac.analysis.checks.regions import eta_mu_region
        >>> reg = eta_mu_region(np.array([[[1.0]]]), margin=0.5, mu_bounds=(1.0, 2.0))
        >>> reg.contains([[1.0, 1.0], [0.9, 1.0]]).tolist()   # eta/(mu + 1) >= 0.5
        [True, False]
        """
        p = check_float_array(point, "point")
        single = p.ndim == 1
        p = np.atleast_2d(p)
        if p.shape[-1] != 2:
            raise ValueError(f"point: got shape {np.shape(point)}, expected (2,) or (P, 2)")
        if self.sampled:
            c = self.cells
            t = tol * np.maximum(1.0, np.abs(c))
            inside = ((p[:, None, 0] >= c[None, :, 0] - t[None, :, 0])
                      & (p[:, None, 0] <= c[None, :, 1] + t[None, :, 1])
                      & (p[:, None, 1] >= c[None, :, 2] - t[None, :, 2])
                      & (p[:, None, 1] <= c[None, :, 3] + t[None, :, 3]))
            out = np.any(inside, axis=1) if c.shape[0] else np.zeros(p.shape[0], dtype=bool)
        else:
            out = np.all(p @ self.A.T <= self.b + tol * (1.0 + np.abs(self.b)), axis=1)
        return bool(out[0]) if single else out

    def _chebyshev(self):
        key = (self.A.tobytes(), self.b.tobytes())
        if key != self._cheb_key:
            if self.sampled:
                self._cheb = self._cell_center()
            else:
                st, x, r = _chebyshev_lp(self.A, self.b, self._lo, self._scale)
                self._cheb = (x, r)
            self._cheb_key = key
        return self._cheb

    def _cell_center(self):
        if self.cells.shape[0] == 0:
            return None, None
        # the accepted cell whose centre is farthest (in box-normalized units) from every rejected node
        g0, g1, ok = self.grid
        lo, sc = self._lo, self._scale
        G0, G1 = np.meshgrid((g0 - lo[0]) / sc[0], (g1 - lo[1]) / sc[1], indexing="ij")
        bad = np.column_stack([G0[~ok], G1[~ok]])
        ctr = np.column_stack([(self.cells[:, 0] + self.cells[:, 1]) / 2, (self.cells[:, 2] + self.cells[:, 3]) / 2])
        z = (ctr - lo) / sc
        border = np.minimum.reduce([z[:, 0], 1 - z[:, 0], z[:, 1], 1 - z[:, 1]])
        if bad.shape[0]:
            d = np.min(np.linalg.norm(z[:, None, :] - bad[None], axis=-1), axis=1)
            d = np.minimum(d, border)
        else:
            d = border
        j = int(np.argmax(d))
        return ctr[j], float(d[j])

    @property
    def chebyshev_center(self):
        """Centre of the largest ball inside the region (box-normalized metric), from an LP solved with
        cvxpy/Clarabel; None if empty. Sampled regions: the accepted cell centre farthest from any
        rejected grid node (no LP).

        Examples
        --------
        >>> import numpy as np
        >>> from rmfac.analysis.checks.regions import eta_mu_region
        >>> reg = eta_mu_region(np.array([[[1.0]]]), margin=0.0, eta_bounds=(0, 1), mu_bounds=(1, 3))
        >>> np.round(reg.chebyshev_center, 4).tolist()        # c = 0: the whole box
        [0.5, 2.0]
        """
        return self._chebyshev()[0]

    @property
    def chebyshev_radius(self):
        """Radius of that ball in box-normalized units (None if empty)."""
        return self._chebyshev()[1]

    @property
    def vertices(self):
        """Polygon vertices (V, 2) in order, recomputed from the current A, b (empty array if empty).
        Sampled regions: the corners of every accepted cell, shape (C, 4, 2).

        Examples
        --------
        >>> import numpy as np
        >>> from rmfac.analysis.checks.regions import eta_mu_region
        >>> reg = eta_mu_region(np.array([[[1.0]]]), margin=0.0, eta_bounds=(0, 1), mu_bounds=(1, 3))
        >>> reg.vertices.shape
        (4, 2)
        """
        if self.sampled:
            c = self.cells
            return np.stack([np.column_stack([c[:, 0], c[:, 2]]), np.column_stack([c[:, 1], c[:, 2]]),
                             np.column_stack([c[:, 1], c[:, 3]]), np.column_stack([c[:, 0], c[:, 3]])], axis=1)
        An, bn, contra = _normalized(self.A, self.b, self._lo, self._scale)
        if contra:
            return np.zeros((0, 2))
        Z = _clip_polygon(An, bn)
        return self._lo + Z * self._scale

    @property
    def polygons(self):
        """A list of (V, 2) vertex arrays: one polygon, or one rectangle per accepted cell."""
        V = self.vertices
        return list(V) if self.sampled else ([V] if V.shape[0] else [])

    # ------------------------------------------------------------------ verification
    def verify(self, n_random=100, seed=0, tol=1e-9):
        """Re-check the region with plain numpy.

        Non-empty regions: assemble the actual matrices (gamma, or the PPJM window products) at every
        vertex (cell corner), the Chebyshev centre and ``n_random`` random points inside, and check
        "factor <= 1 - margin". Empty polyhedral regions: find a Farkas vector y >= 0 (an LP) and check
        with numpy that b^T y + ||A_n^T y||_1 < 0 in box-normalized coordinates, which proves
        A x <= b has no solution in the box.

        Parameters
        ----------
        n_random : int
        seed : int
        tol : float
            Allowed excess of the factor over 1 - margin (rounding).

        Returns
        -------
        dict
            ``ok`` (bool), ``points`` (number of points checked), ``worst`` (the largest
            factor - (1 - margin) seen; for an emptiness certificate, b^T y + ||A^T y||_1),
            ``violations`` and ``kind`` ("points", "farkas" or "grid").

        Examples
        --------
        >>> import numpy as np
        >>> from rmfac.analysis.checks.regions import eta_mu_region
        >>> reg = eta_mu_region(np.array([[[1.0]]]), margin=0.2, mu_bounds=(0.5, 2.0))
        >>> reg.verify()["ok"]
        True
        >>> reg.b[0] += 0.5                       # tamper: widen the lower halfplane
        >>> reg.verify()["ok"]
        False
        """
        rng = np.random.default_rng(seed)
        if self.status in ("infeasible", "none sampled"):
            return self._verify_empty(rng)
        if self.sampled:
            c = self.cells
            corners = self.vertices.reshape(-1, 2)
            pick = rng.integers(0, c.shape[0], size=n_random)
            u = rng.random((n_random, 2))
            rand = np.column_stack([c[pick, 0] + u[:, 0] * (c[pick, 1] - c[pick, 0]),
                                    c[pick, 2] + u[:, 1] * (c[pick, 3] - c[pick, 2])])
            pts = np.vstack([np.unique(corners, axis=0), rand])
        else:
            V = self.vertices
            ctr = self.chebyshev_center
            pts = np.vstack([V, _random_in_polygon(V, n_random, rng)] + ([ctr[None]] if ctr is not None else []))
        if pts.shape[0] == 0:
            return {"ok": False, "points": 0, "worst": float("inf"), "violations": 0, "kind": "points"}
        val = self._measure(pts) - self.threshold
        worst = float(np.max(val))
        return {"ok": bool(worst <= tol), "points": int(pts.shape[0]), "worst": worst,
                "violations": int(np.sum(val > tol)), "kind": "points"}

    def _verify_empty(self, rng):
        if self.sampled or not self._farkas:
            # recompute the factor at every grid node with an independent code path and redo the cell test
            g0, g1, ok_stored = self.grid
            G0, G1 = np.meshgrid(g0, g1, indexing="ij")
            pts = np.column_stack([G0.ravel(), G1.ravel()])
            val = (self._measure(pts) - self.threshold).reshape(G0.shape)
            ok = val <= 0
            cells = ok[:-1, :-1] & ok[1:, :-1] & ok[:-1, 1:] & ok[1:, 1:]
            return {"ok": bool(not cells.any()), "points": int(pts.shape[0]), "worst": float(np.min(val)),
                    "violations": int(cells.sum()), "kind": "grid",
                    "grid_agrees": bool(np.array_equal(ok, ok_stored))}
        import cvxpy as cp
        An, bn, contra = _normalized(self.A, self.b, self._lo, self._scale)
        An_full = self.A * self._scale[None, :]
        bn_full = self.b - self.A @ self._lo
        y = cp.Variable(An_full.shape[0], nonneg=True)
        prob = cp.Problem(cp.Minimize(cp.sum(y)), [An_full.T @ y == 0, bn_full @ y == -1])
        st = _solve(prob, "Farkas certificate LP")
        if st.startswith("infeasible") or y.value is None:
            return {"ok": False, "points": 0, "worst": float("inf"), "violations": 0, "kind": "farkas"}
        yv = np.maximum(np.asarray(y.value, dtype=float), 0.0)
        # if A x <= b had a solution z in the box [0, 1]^2: y^T b >= y^T A z >= -||A^T y||_1 (|z|_inf <= 1)
        bound = float(bn_full @ yv + np.sum(np.abs(An_full.T @ yv)))
        return {"ok": bool(bound < 0), "points": 0, "worst": bound, "violations": 0, "kind": "farkas",
                "certificate": yv}

    def __repr__(self):
        extra = f" cells={self.cells.shape[0]}" if self.sampled else f" rows={self.A.shape[0]}"
        return (f"<Region {self.kind} method={self.method!r} status={self.status!r} margin={self.margin:g}{extra}>")


# ---------------------------------------------------------------------------------------------- eta-mu
def _phis(phi_hats):
    phi = check_float_array(phi_hats, "phi_hats", min_ndim=2)
    n, m = phi.shape[-2], phi.shape[-1]
    if n == 0 or m == 0:
        raise ValueError(f"phi_hats: got shape {phi.shape}, expected (K, n, m) with n, m >= 1")
    phi = phi.reshape(-1, n, m)
    phi = phi[finite_rows(phi, 2)]
    if phi.shape[0] == 0:
        raise ValueError("phi_hats: no finite PPJM in the input")
    return phi


def _method(method):
    if method not in ("spectral", "gershgorin"):
        raise ValueError(f"method: got {method!r}, expected 'spectral' or 'gershgorin'")
    return method


def _eta_mu_coefficients(phi, method, matrix_norm):
    """(a, bb, P, labels) of the rows  eta a >= c (mu + P),  eta bb <= (2 - c)(mu + P)."""
    K, n, m = phi.shape
    P = phi_norm(phi, matrix_norm) ** 2
    if method == "spectral":
        sv = np.linalg.svd(phi, compute_uv=False)
        smax2 = sv[:, 0] ** 2
        slow2 = sv[:, -1] ** 2 if n <= m else np.zeros(K)
        def labels(k):
            return f"Phi_{k} (sigma_min^2 = {slow2[k]:.6g}, sigma_max^2 = {smax2[k]:.6g}, ||Phi||^2 = {P[k]:.6g})"
        return slow2, smax2, P, labels, "sigma_min^2"
    M = phi @ np.swapaxes(phi, -1, -2)
    d = np.diagonal(M, axis1=-2, axis2=-1)
    r = np.sum(np.abs(M), axis=-1) - np.abs(d)
    a = (d - r).reshape(-1)
    bb = (d + r).reshape(-1)
    PP = np.repeat(P, n)
    def labels(j):
        k, p = divmod(j, n)
        return (f"Phi_{k} row {p} ((Phi Phi^T)_pp = {d[k, p]:.6g}, off-diagonal sum {r[k, p]:.6g}, "
                f"||Phi||^2 = {P[k]:.6g})")
    return a, bb, PP, labels, "((Phi Phi^T)_pp - R_p)"


def _two_sided_reason(a, bb, P, labels, c, b0, b1, names, aname):
    """Why  x0 a >= c (x1 + P), x0 bb <= (2 - c)(x1 + P)  has no point in the box."""
    x0, x1 = names
    if c > 0:
        bad = np.flatnonzero(a <= 0)
        if bad.size:
            j = int(bad[0])
            return (f"{labels(j)}: needs {x0} * {aname} >= c ({x1} + ||.||^2) > 0 but {aname} = {a[j]:.6g} <= 0, "
                    f"so no {x0} >= 0 reaches factor <= 1 - c = {1 - c:.10g}")
        req = c * (b1[0] + P) / a
        j = int(np.argmax(req))
        if req[j] > b0[1]:
            return (f"{labels(j)}: factor <= 1 - c = {1 - c:.10g} needs {x0} >= c ({x1} + ||.||^2)/{aname} >= "
                    f"{req[j]:.6g} even at the smallest {x1} = {b1[0]:g}, above the largest {x0} = {b0[1]:g}")
    cap = np.where(bb > 0, (2 - c) * (b1[1] + P) / np.where(bb > 0, bb, 1.0), np.inf)
    j = int(np.argmin(cap))
    if cap[j] < b0[0]:
        return (f"{labels(j)}: the factor stays >= -(1 - c) only for {x0} <= (2 - c)({x1} + ||.||^2)/... <= "
                f"{cap[j]:.6g} even at the largest {x1} = {b1[1]:g}, below the smallest {x0} = {b0[0]:g}")
    grid = np.geomspace(b1[0], b1[1], 401) if b1[0] > 0 and b1[1] / b1[0] > 100 else np.linspace(b1[0], b1[1], 401)
    lower = np.maximum(b0[0], np.max(c * (grid[:, None] + P[None]) / np.where(a > 0, a, np.inf)[None], axis=1))
    upper = np.minimum(b0[1], np.min((2 - c) * (grid[:, None] + P[None]) / np.where(bb > 0, bb, np.inf)[None],
                                     axis=1))
    g = int(np.argmin(lower - upper))
    return (f"for every {x1} in [{b1[0]:g}, {b1[1]:g}] the largest lower bound on {x0} (from the samples' "
            f"factor <= 1 - c = {1 - c:.10g}) exceeds the smallest upper bound; closest at {x1} = {grid[g]:.6g}: "
            f"{x0} >= {lower[g]:.6g} but <= {upper[g]:.6g}")


def _gamma_measure(phi, method, matrix_norm):
    def measure(points):
        out = np.empty(points.shape[0])
        for j, (eta, mu) in enumerate(points):
            try:
                g = gamma_matrices(phi, eta, mu, matrix_norm)
            except ValueError:          # mu + ||Phi||^2 <= 0: outside any meaningful region
                out[j] = np.inf
                continue
            if method == "spectral":
                out[j] = float(np.max(np.abs(np.linalg.eigvals(g))))
            else:
                out[j] = float(np.max(np.sum(np.abs(g), axis=-1)))  # |g_pp| + R_p = row sum of |g|
        return out
    return measure


def eta_mu_region(phi_hats, margin=0.0, *, eta_bounds=(0.0, 1.0), mu_bounds=(1e-6, 1e3), method="spectral",
                  matrix_norm="2"):
    """The (eta, mu) with s(gamma(Phi_k)) <= 1 - margin for every given Phi_k (exact LP region).

    Parameters
    ----------
    phi_hats : array_like (K, n, m) (or any (..., n, m); non-finite matrices are dropped)
        PPJM estimates, e.g. ``res.arrays["phi_hat"][:, i]`` or the whole (T, N, n, m) array.
    margin : float in [0, 1)
        c in "s(gamma) <= 1 - c".
    eta_bounds, mu_bounds : (low, high)
        The box; mu low must be > 0.
    method : {"spectral", "gershgorin"}
        The exact spectral condition, or the Gershgorin sufficient condition of Lemma 2
        (max_p |g_pp| + R_p <= 1 - c).
    matrix_norm : {"2", "fro"}
        ||Phi|| in the denominator.

    Returns
    -------
    Region
        Rows: per Phi (spectral) or per (Phi, row p) (Gershgorin) a lower row
        ``[-a, c] x <= -c ||Phi||^2`` and an upper row ``[bb, -(2 - c)] x <= (2 - c) ||Phi||^2`` with
        a = sigma_min^2 (0 if n > m) resp. M_pp - R_p and bb = sigma_max^2 resp. M_pp + R_p; then the
        four box rows. Empty: status "infeasible" and the reason.

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac.analysis.checks.regions import eta_mu_region
    >>> phi = np.array([[[2.0]]])                   # gamma = 1 - 4 eta/(mu + 4)
    >>> reg = eta_mu_region(phi, margin=0.5, eta_bounds=(0, 1), mu_bounds=(1e-6, 10))
    >>> reg.A[:2].tolist(), reg.b[:2].tolist()
    ([[-4.0, 0.5], [4.0, -1.5]], [-2.0, 6.0])
    >>> eta_mu_region(-np.ones((1, 3, 2)) / 2, margin=0.1).reason[:10]   # n > m: eigenvalue 1
    'n = 3 > m '
    """
    phi = _phis(phi_hats)
    c = _margin(margin)
    b0 = _bounds("eta_bounds", eta_bounds)
    b1 = _bounds("mu_bounds", mu_bounds, positive_lo=True)
    method = _method(method)
    matrix_norm = check_matrix_norm(matrix_norm)
    K, n, m = phi.shape
    a, bb, P, labels, aname = _eta_mu_coefficients(phi, method, matrix_norm)
    A, b = _two_sided_rows(a, bb, P, c)
    Ab, bbx = _box_rows(b0, b1)
    A, b = np.vstack([A, Ab]), np.concatenate([b, bbx])
    lo = np.array([b0[0], b1[0]])
    scale = np.array([b0[1] - b0[0], b1[1] - b1[0]])
    st, x, r = _chebyshev_lp(A, b, lo, scale)
    notes = [f"{K} PPJM matrices ({n} x {m}), {A.shape[0] - 4} halfplanes + 4 box rows; method {method}, "
             f"||Phi|| = {matrix_norm}-norm."]
    reason = ""
    if st.startswith("infeasible"):
        if method == "spectral" and n > m and c > 0:
            reason = (f"n = {n} > m = {m}: Phi Phi^T has rank <= m, so gamma has the eigenvalue 1 for every "
                      f"(eta, mu) and s(gamma) <= 1 - c = {1 - c:.10g} is impossible for c > 0")
        else:
            reason = _two_sided_reason(a, bb, P, labels, c, b0, b1, ("eta", "mu"), aname)
    elif st == "degenerate":
        notes.append("the region is non-empty but has (numerically) no interior: Chebyshev radius ~ 0")
    reg = Region(kind="eta-mu", names=("eta", "mu"), A=A, b=b, status=st, reason=reason, margin=c,
                 bounds=(b0, b1), method=method, measure=_gamma_measure(phi, method, matrix_norm), notes=notes)
    reg._cheb_key, reg._cheb = (A.tobytes(), b.tobytes()), (x, r)
    return reg


def largest_margin(phi_hats, *, eta_bounds=(0.0, 1.0), mu_bounds=(1e-6, 1e3), method="spectral", matrix_norm="2",
                   tol=1e-4):
    """The largest c for which :func:`eta_mu_region` is non-empty, by bisection over LP feasibility.

    Each bisection step solves the feasibility LP "A(c) x <= b(c)" with cvxpy/Clarabel (c enters as a
    DPP parameter, so the problem is compiled once). The returned region is the one at the last
    feasible c; it is re-verified with numpy (``Region.verify()``) and the result is in
    ``region.verification``.

    Parameters
    ----------
    phi_hats, eta_bounds, mu_bounds, method, matrix_norm
        As in :func:`eta_mu_region`.
    tol : float
        Width of the final bisection interval.

    Returns
    -------
    Region
        ``margin`` is the largest c for which the region is non-empty (status "infeasible" at c = 0 if
        even s <= 1 fails).

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac.analysis.checks.regions import largest_margin
    >>> reg = largest_margin(np.array([[[1.0]]]), eta_bounds=(0, 0.5), mu_bounds=(1, 10), tol=1e-6)
    >>> round(reg.margin, 4)                        # eta_max phi^2/(mu_min + phi^2) = 0.5/2
    0.25
    """
    import cvxpy as cp

    phi = _phis(phi_hats)
    b0 = _bounds("eta_bounds", eta_bounds)
    b1 = _bounds("mu_bounds", mu_bounds, positive_lo=True)
    method = _method(method)
    matrix_norm = check_matrix_norm(matrix_norm)
    tol = check_real(tol, "tol", 0, lo_open=True)
    a, bb, P, _, _ = _eta_mu_coefficients(phi, method, matrix_norm)
    # A(c) = A0 + c A1, b(c) = b0 + c b1 (see _two_sided_rows)
    A0, bz = _two_sided_rows(a, bb, P, 0.0)
    A1 = np.tile([0.0, 1.0], (A0.shape[0], 1))
    b1v = -np.repeat(P, 2)
    lo = np.array([b0[0], b1[0]])
    scale = np.array([b0[1] - b0[0], b1[1] - b1[0]])
    s = max(1.0, float(np.max(np.abs(A0 * scale))), float(np.max(np.abs(bz))))
    z = cp.Variable(2)
    t = cp.Variable()
    cpar = cp.Parameter(nonneg=True)
    cons = [(A0 * scale / s) @ z + cpar * ((A1 * scale / s) @ z) + t
            <= (bz - A0 @ lo) / s + cpar * ((b1v - A1 @ lo) / s),
            z >= 0, z <= 1, t >= -1, t <= 1]
    prob = cp.Problem(cp.Maximize(t), cons)      # largest common slack: always solvable

    def feasible(cv):
        cpar.value = cv
        st = _solve(prob, f"largest_margin slack LP at c = {cv:.6g}")
        if not st.startswith("optimal") or t.value is None:
            raise SolverFailure(f"largest_margin slack LP at c = {cv:.6g}: status {st!r}")
        return float(t.value) > 1e-10          # strict interior: conservative at the edge

    if not feasible(0.0):
        reg = eta_mu_region(phi, 0.0, eta_bounds=b0, mu_bounds=b1, method=method, matrix_norm=matrix_norm)
        reg.notes.append("largest_margin: infeasible already at c = 0")
        reg.verification = reg.verify()
        return reg
    lo_c, hi_c = 0.0, 1.0
    while hi_c - lo_c > tol:
        mid = 0.5 * (lo_c + hi_c)
        if feasible(mid):
            lo_c = mid
        else:
            hi_c = mid
    reg = eta_mu_region(phi, lo_c, eta_bounds=b0, mu_bounds=b1, method=method, matrix_norm=matrix_norm)
    while reg.status != "solved" and lo_c > 0:          # at the edge (no interior): step back inside
        lo_c = max(0.0, lo_c - tol)
        reg = eta_mu_region(phi, lo_c, eta_bounds=b0, mu_bounds=b1, method=method, matrix_norm=matrix_norm)
    reg.verification = reg.verify()
    reg.notes.append(f"largest_margin: bisection (tol {tol:g}) feasible at c = {lo_c:.8g}, infeasible at "
                     f"c = {hi_c:.8g}; numpy verify: {reg.verification['ok']} (worst excess "
                     f"{reg.verification['worst']:.3g} over {reg.verification['points']} points)")
    return reg


# ---------------------------------------------------------------------------------------------- rho-lambda
def _windows(du, window, min_norm):
    du = check_float_array(du, "du")
    if du.ndim == 2:
        du = du[:, None, :]
    if du.ndim != 3 or du.shape[-1] == 0:
        raise ValueError(f"du: got shape {np.shape(du)}, expected increments (K, m) or (T, N, m)")
    T, N, m = du.shape
    if window > T:
        raise ValueError(f"window: got {window}, longer than the {T} increments given")
    from numpy.lib.stride_tricks import sliding_window_view
    w = sliding_window_view(du, window, axis=0)          # (T-W+1, N, m, W)
    w = np.moveaxis(w, -1, -2).reshape(-1, window, m)    # windows (first row applied first)
    nr = np.linalg.norm(w, axis=-1)
    keep = np.all(np.isfinite(w), axis=(-2, -1))
    keep &= np.all(np.where(np.isfinite(nr), nr, 0) > min_norm, axis=-1) if min_norm > 0 else keep
    dropped = int(w.shape[0] - keep.sum())
    return w[keep], m, dropped


def _factor_measure(wins):
    def measure(points):
        out = np.empty(points.shape[0])
        for j, (rho, lam) in enumerate(points):
            try:
                out[j] = float(np.max(window_factor(wins, rho, lam)))
            except ValueError:          # lambda + |v|^2 <= 0
                out[j] = np.inf
        return out
    return measure


def _grid_factor(wins, rho, lam, chunk=200000):
    """max over windows of ||prod A||_2 at the points (rho[j], lam[j]) (eigvalsh of M^T M)."""
    Kw, W, m = wins.shape
    q = np.sum(wins ** 2, axis=-1)                       # (Kw, W)
    outer = wins[..., :, None] * wins[..., None, :]      # (Kw, W, m, m)
    out = np.empty(rho.shape[0])
    step = max(1, chunk // max(1, Kw))
    for s in range(0, rho.shape[0], step):
        r, la = rho[s:s + step], lam[s:s + step]
        beta = r[:, None, None] / (la[:, None, None] + q[None])          # (P, Kw, W)
        M = np.broadcast_to(np.eye(m), (r.shape[0], Kw, m, m)).copy()
        for j in range(W):
            M = (np.eye(m) - beta[..., j, None, None] * outer[None, :, j]) @ M
        ev = np.linalg.eigvalsh(np.swapaxes(M, -1, -2) @ M)[..., -1]
        out[s:s + step] = np.sqrt(np.maximum(np.max(ev, axis=1), 0.0))
    return out


def rho_lambda_region(du, margin=0.0, *, window=1, rho_bounds=(0.0, 1.0), lambda_bounds=(1e-6, 1e3), grid=(41, 41),
                      min_norm=0.0):
    """The (rho, lambda) where the windowed PPJM factor is <= 1 - margin for every window.

    factor = ||A(v_W) ... A(v_1)||_2, A(v) = I - rho v v^T/(lambda + |v|^2) (eq13-eq14), over every run
    of ``window`` consecutive increments.

    - ``window=1``, m = 1: exact LP, rows  rho v^2 >= c (lambda + v^2)  and
      rho v^2 <= (2 - c)(lambda + v^2)  per increment (status "solved" or "infeasible").
    - ``window=1``, m >= 2: the one-step factor is exactly 1 (v v^T has rank 1), so the region is
      empty for c > 0 (status "infeasible", a contradiction row 0 <= -c); for c = 0 only the upper
      rows remain.
    - ``window > 1``: the factor is a nonlinear function of (rho, lambda) and no linear sufficient
      condition is derived here. If some window's increments do not span R^m the factor is 1 for all
      gains (exact; status "infeasible"). Otherwise the exact factor is evaluated on a ``grid``
      (rho linear; lambda geometric when the range exceeds two decades) and a cell is accepted when
      the factor is <= 1 - c at its four corners; status "sampled" (the cells are evidence, not a
      certificate between grid nodes), ``verify`` recomputes the factor at the cell corners and at
      random points inside accepted cells with an independent code path.

    Parameters
    ----------
    du : array_like (K, m) or (T, N, m)
        Increments du(k) in time order (for (T, N, m) windows run along axis 0 for each agent).
        ``rmfac.analysis.checks.ppjm.increments`` gives them for a run.
    margin : float in [0, 1)
    window : int >= 1
    rho_bounds, lambda_bounds : (low, high)
        The box; lambda low must be > 0.
    grid : (int, int)
        Grid nodes per axis for window > 1.
    min_norm : float
        Windows containing an increment with |v| <= min_norm are dropped (e.g. the reset threshold
        eps2: eq11 resets the PPJM there and eq13 does not apply); the count is in ``notes``.

    Returns
    -------
    Region

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac.analysis.checks.regions import rho_lambda_region
    >>> reg = rho_lambda_region(np.array([[1.0], [2.0]]), margin=0.2, lambda_bounds=(0.1, 10))
    >>> reg.status, reg.contains([0.5, 1.0]), reg.contains([0.5, 5.0])   # 0.5 * 1/(1 + 1) >= 0.2
    ('solved', True, False)
    >>> rho_lambda_region(np.array([[1.0, 0.0]]), margin=0.1).status   # m = 2, one step
    'infeasible'
    """
    window = check_count(window, "window", 1, "an integer >= 1")
    c = _margin(margin)
    b0 = _bounds("rho_bounds", rho_bounds)
    b1 = _bounds("lambda_bounds", lambda_bounds, positive_lo=True)
    min_norm = check_real(min_norm, "min_norm", 0)
    try:
        g0n, g1n = (int(x) for x in grid)
    except (TypeError, ValueError):
        raise TypeError(f"grid: got {grid!r}, expected a pair of integers") from None
    if g0n < 2 or g1n < 2:
        raise ValueError(f"grid: got {grid!r}, expected at least 2 nodes per axis")
    wins, m, dropped = _windows(du, window, min_norm)
    if wins.shape[0] == 0:
        raise ValueError(f"du: no window of {window} finite increments with |v| > min_norm = {min_norm:g}")
    names = ("rho", "lambda")
    notes = [f"{wins.shape[0]} windows of {window} increments (m = {m})"
             + (f"; {dropped} dropped (non-finite or |v| <= min_norm)" if dropped else "")]
    Ab, bbx = _box_rows(b0, b1)
    lo = np.array([b0[0], b1[0]])
    scale = np.array([b0[1] - b0[0], b1[1] - b1[0]])
    measure = _factor_measure(wins)
    common = dict(kind="rho-lambda", names=names, margin=c, bounds=(b0, b1), measure=measure)

    if window == 1:
        q = np.sum(wins[:, 0, :] ** 2, axis=-1)
        def labels(j):
            return f"increment {j} (|v|^2 = {q[j]:.6g})"
        A, b = _two_sided_rows(q, q, q, c)
        reason = ""
        if m >= 2:
            A, b = A[1::2], b[1::2]                       # the eigenvalue along v: upper rows only
            if c > 0:
                A, b = np.vstack([A, [[0.0, 0.0]]]), np.append(b, -c)
                reason = (f"m = {m}: the one-step factor ||I - rho v v^T/(lambda + |v|^2)||_2 is exactly 1 for every "
                          f"(rho, lambda) (v v^T has rank 1; the directions orthogonal to v are not contracted), so "
                          f"factor <= 1 - c = {1 - c:.10g} is impossible; use window >= {m}")
        A, b = np.vstack([A, Ab]), np.concatenate([b, bbx])
        st, x, r = _chebyshev_lp(A, b, lo, scale)
        if st.startswith("infeasible") and not reason:
            reason = _two_sided_reason(q, q, q, labels, c, b0, b1, names, "|v|^2")
        notes.append("window 1: exact LP (one row pair per increment)")
        reg = Region(A=A, b=b, status=st, reason=reason, method="exact-lp", notes=notes, **common)
        reg._cheb_key, reg._cheb = (A.tobytes(), b.tobytes()), (x, r)
        return reg

    sv = np.linalg.svd(wins, compute_uv=False)          # (Kw, min(W, m))
    span = (sv.shape[-1] >= m) & (sv[:, -1] > 1e-12 * np.maximum(sv[:, 0], 1e-300)) if m <= window else \
        np.zeros(wins.shape[0], dtype=bool)
    if c > 0 and not np.all(span):
        j = int(np.flatnonzero(~span)[0])
        A, b = np.vstack([[[0.0, 0.0]], Ab]), np.concatenate([[-c], bbx])
        reason = (f"window {j} (increments {np.round(wins[j], 6).tolist()}) does not span R^{m}: a direction "
                  f"orthogonal to all its increments is left unchanged, the factor is 1 for every (rho, lambda), "
                  f"so factor <= 1 - c = {1 - c:.10g} is impossible ({int(np.sum(~span))} such windows)")
        return Region(A=A, b=b, status="infeasible", reason=reason, method="exact", notes=notes, **common)

    g0 = np.linspace(b0[0], b0[1], g0n)
    g1 = np.geomspace(b1[0], b1[1], g1n) if b1[1] / b1[0] > 100 else np.linspace(b1[0], b1[1], g1n)
    R, L = np.meshgrid(g0, g1, indexing="ij")
    F = _grid_factor(wins, R.ravel(), L.ravel()).reshape(R.shape)
    ok = F <= 1 - c
    cell_ok = ok[:-1, :-1] & ok[1:, :-1] & ok[:-1, 1:] & ok[1:, 1:]
    ii, jj = np.nonzero(cell_ok)
    cells = np.column_stack([g0[ii], g0[ii + 1], g1[jj], g1[jj + 1]])
    sampled_note = (f"window {window} > 1: the factor is nonlinear in (rho, lambda); no linear sufficient condition "
                    f"is derived, the exact factor was evaluated on a {g0n} x {g1n} grid (lambda "
                    f"{'geometric' if b1[1] / b1[0] > 100 else 'linear'}); a cell is accepted when all four corners "
                    f"have factor <= 1 - c = {1 - c:.10g} (evidence between nodes, not a certificate)")
    notes.append(sampled_note)
    notes.append(f"grid factor: min {float(F.min()):.12g}, max {float(F.max()):.12g}")
    if cells.shape[0] == 0:
        k = np.unravel_index(int(np.argmin(F)), F.shape)
        reason = (f"no grid cell has factor <= 1 - c = {1 - c:.10g} at all four corners; the smallest factor on the "
                  f"grid is {F[k]:.12g} at rho = {g0[k[0]]:.6g}, lambda = {g1[k[1]]:.6g} (sampled, not proven empty "
                  f"between nodes)")
        return Region(A=Ab, b=bbx, status="none sampled", reason=reason, method="sampled", notes=notes, cells=cells,
                      grid=(g0, g1, ok), farkas=False, **common)
    bb0 = (float(cells[:, 0].min()), float(cells[:, 1].max()))
    bb1 = (float(cells[:, 2].min()), float(cells[:, 3].max()))
    A, b = _box_rows(bb0, bb1)
    return Region(A=A, b=b, status="sampled", reason=sampled_note, method="sampled", notes=notes, cells=cells,
                  grid=(g0, g1, ok), **common)
