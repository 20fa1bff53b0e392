r"""The observer group's error dynamics as a linear map (docs/algorithm.rst step 9, paper eq5-eq9, eq16).

Derivation
----------
Per output component (the gains l1..l8 are scalars, so the n components of
chi, theta, d, delta decouple) the observer group of docs/algorithm.rst step 9 is,
with ``p = Phi_hat du + thh`` (the predicted increment),

.. code-block:: text

    chih+ = chih + p + l1 deh + l2 dh + l3 chit          (eq6, l1 with delta-hat)
    thh+  = thh + l4 dh + l5 deh + l6 chit               (eq7)
    dh+   = dh + l7 p                                    (eq8)
    deh+  = deh + l8 p                                   (eq9)

and the true consensus error obeys eq5, ``chi+ = chi + w`` with the true
increment ``w = Phi du + theta``.  Take the errors with the paper's signs
(eq16): ``chit = chi - chih`` and ``thetat = thh - theta``.  Freeze the PPJM
estimate at the truth (``Phi_hat = Phi``, i.e. ``Phi_tilde = 0``) and hold
theta constant.  Then ``p = Phi du + theta + thetat = w + thetat``, so

.. code-block:: text

    chit+   = chi + w - chih - p - l1 deh - l2 dh - l3 chit
            = (1 - l3) chit - thetat - l2 dh - l1 deh          (eq16 with Phi_tilde = 0)
    thetat+ = thh+ - theta = l6 chit + thetat + l4 dh + l5 deh
    dh+     = l7 thetat + dh + l7 w
    deh+    = l8 thetat + deh + l8 w

so ``x+ = M x + b w`` with ``x = (chit, thetat, dh, deh)`` and

.. code-block:: text

        [ 1-l3  -1   -l2  -l1 ]        [ 0  ]
    M = [  l6    1    l4   l5 ]    b = [ 0  ]
        [  0     l7   1    0  ]        [ l7 ]
        [  0     l8   0    1  ]        [ l8 ]

(checked symbolically and against the kernel in tests/test_analysis_observer.py).
For n components the map is ``kron(M, I_n)`` on the state ordered as
``(chit[0..n-1], thetat[0..n-1], dh[0..n-1], deh[0..n-1])``.

The rows of ``M - I`` for dh and deh are ``l7 (0, 1, 0, 0)`` and
``l8 (0, 1, 0, 0)``: proportional.  Hence ``v = (0, 0, l8, -l7)`` satisfies
``v^T M = v^T`` and ``v^T b = 0``: the combination ``l8 dh - l7 deh`` is
conserved by the dynamics *and* untouched by the input, for every gain choice
(eigenvalue 1 of M, which no gain can move).  The subspace ``ker v^T`` is
invariant; with ``dh = l7 r``, ``deh = l8 r`` (the map ``T: (chit, thetat, r)
-> (chit, thetat, l7 r, l8 r)`` satisfies ``M T = T R``) the reduced map is

.. code-block:: text

        [ 1-l3  -1  -(l1 l8 + l2 l7) ]           [ 0 ]
    R = [  l6    1    l4 l7 + l5 l8  ]     b_r = [ 0 ]      (r+ = r + thetat + w)
        [  0     1         1         ]           [ 1 ]

and ``spec(M) = spec(R) + {1}`` as multisets (also when l7 = l8 = 0, where T is
not injective and both dh and deh are conserved).  With ``s = z - 1``,
``a = l1 l8 + l2 l7`` and ``b = l4 l7 + l5 l8`` the characteristic polynomial
of R is ``s^3 + l3 s^2 + (l6 - b) s + (a l6 - l3 b)``.  Its trace gives a
gain-independent floor: the three eigenvalues sum to ``trace R = 3 - l3``, so
``s(R) >= |3 - l3| / 3`` (1/3 on the paper's range l3 in (1, 2]).

Consequences (each checked numerically in the tests):

- ``l8 dh - l7 deh`` is conserved by the implemented observer for *any* data
  (any Phi_hat, du, theta): both hats integrate the same innovation p.  From the
  default zero initial values, ``deh = (l8 / l7) dh`` at every step, so d-hat and
  delta-hat cannot estimate two different signals.
- ``det(I - R) = a l6 - l3 b`` must be positive for R to be Schur (a necessary
  condition the paper's ranges do not imply); it is the factor that limits how far
  gains may move (see :mod:`rmfac.analysis.checks.gainbox`).
- For a constant increment w the reduced state settles at ``(I - R)^{-1} b_r w``:
  ``thetat -> -w`` (thh tends to -Phi du, not to theta) and
  ``chit -> -b w / (a l6 - l3 b)``; chi-tilde has a steady offset unless w = 0.
  A nonzero conserved value ``l8 dh - l7 deh`` adds a further constant offset
  along the right eigenvector of the eigenvalue 1, whose chi-tilde entry is not 0.

Everything below is computed from the matrices (eigen-decompositions, null
spaces, random gain samples), not from these formulas; the formulas are the
documentation and the tests' oracle.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize

from rmfac._checks import check_count, check_real

__all__ = ["best_gains", "observer_error_map", "reduced_map", "reduced_spectral_radius"]

GAIN_NAMES = ("l1", "l2", "l3", "l4", "l5", "l6", "l7", "l8")
STATE_NAMES = ("chi_tilde", "theta_tilde", "d_hat", "delta_hat")
REDUCED_STATE_NAMES = ("chi_tilde", "theta_tilde", "r")
#: Theorem 3's ranges, (lower, upper] per gain: l1, l2, l4, l5, l7, l8 in (0, 1], l3, l6 in (1, 2].
PAPER_RANGES = np.array([[0.0, 1.0], [0.0, 1.0], [1.0, 2.0], [0.0, 1.0],
                         [0.0, 1.0], [1.0, 2.0], [0.0, 1.0], [0.0, 1.0]])


# ============================================================================ validation

def as_gains(l, name="l"):
    """Validate observer gains: a sequence of 8 finite real numbers (l1..l8).

    Parameters
    ----------
    l : sequence of 8 float
        The gains l1..l8.
    name : str
        The argument name used in error messages.

    Returns
    -------
    numpy.ndarray
        A float array of shape (8,).

    Raises
    ------
    ValueError
        If ``l`` is not 8 finite real numbers.

    Examples
    --------
    >>> as_gains([0.1] * 8).shape
    (8,)
    >>> as_gains([1, 2, 3])
    Traceback (most recent call last):
    ...
    ValueError: l: expected 8 gains l1..l8, got 3 values
    """
    try:
        arr = np.asarray(l, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a sequence of 8 real numbers (l1..l8), got {l!r}") from exc
    if arr.ndim == 0:
        raise ValueError(f"{name}: expected a sequence of 8 real numbers (l1..l8), got {l!r}")
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a flat sequence of 8 gains l1..l8, got an array of shape {arr.shape}")
    if arr.shape[0] != 8:
        raise ValueError(f"{name}: expected 8 gains l1..l8, got {arr.shape[0]} values")
    bad = [GAIN_NAMES[j] for j in range(8) if not np.isfinite(arr[j])]
    if bad:
        raise ValueError(f"{name}: gains {', '.join(bad)} are not finite: {arr.tolist()}")
    return arr


def _gain_array(gains, name="gains"):
    arr = np.asarray(gains, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 8:
        raise ValueError(f"{name}: expected an array of shape (..., 8) holding l1..l8, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains non-finite gains")
    return arr


def _ranges(ranges, name="ranges"):
    if ranges is None:
        return PAPER_RANGES.copy()
    arr = np.asarray(ranges, dtype=np.float64)
    if arr.shape != (8, 2) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected 8 finite (lower, upper) pairs for l1..l8, got shape {arr.shape}")
    bad = [GAIN_NAMES[j] for j in range(8) if not arr[j, 0] <= arr[j, 1]]
    if bad:
        raise ValueError(f"{name}: lower > upper for {', '.join(bad)}")
    return arr


# ============================================================================ the matrices

def _stack_M(L):
    """The 4 x 4 error maps for gains ``L`` of shape (..., 8)."""
    l1, l2, l3, l4, l5, l6, l7, l8 = np.moveaxis(L, -1, 0)
    M = np.zeros(L.shape[:-1] + (4, 4))
    M[..., 0, 0] = 1.0 - l3
    M[..., 0, 1] = -1.0
    M[..., 0, 2] = -l2
    M[..., 0, 3] = -l1
    M[..., 1, 0] = l6
    M[..., 1, 1] = 1.0
    M[..., 1, 2] = l4
    M[..., 1, 3] = l5
    M[..., 2, 1] = l7
    M[..., 2, 2] = 1.0
    M[..., 3, 1] = l8
    M[..., 3, 3] = 1.0
    return M


def stack_R(L):
    """The 3 x 3 reduced maps for gains ``L`` of shape (..., 8)."""
    l1, l2, l3, l4, l5, l6, l7, l8 = np.moveaxis(L, -1, 0)
    R = np.zeros(L.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1.0 - l3
    R[..., 0, 1] = -1.0
    R[..., 0, 2] = -(l1 * l8 + l2 * l7)
    R[..., 1, 0] = l6
    R[..., 1, 1] = 1.0
    R[..., 1, 2] = l4 * l7 + l5 * l8
    R[..., 2, 1] = 1.0
    R[..., 2, 2] = 1.0
    return R


def error_matrix(l):
    """The per-component error map M (4 x 4) and its input vector b.

    ``x+ = M x + b w`` for ``x = (chi_tilde, theta_tilde, d_hat, delta_hat)``,
    Phi_tilde = 0, constant theta and ``w = Phi du + theta`` (see the module
    docstring for the derivation).

    Parameters
    ----------
    l : sequence of 8 float
        Observer gains l1..l8.

    Returns
    -------
    M : numpy.ndarray, shape (4, 4)
    b : numpy.ndarray, shape (4,)

    Examples
    --------
    >>> M, b = error_matrix([0.1, 0.2, 1.5, 0.3, 0.4, 1.2, 0.5, 0.6])
    >>> M[0].tolist(), b.tolist()
    ([-0.5, -1.0, -0.2, -0.1], [0.0, 0.0, 0.5, 0.6])
    """
    L = as_gains(l)
    return _stack_M(L), np.array([0.0, 0.0, L[6], L[7]])


def reduced_map(l):
    """The reduced error map R (3 x 3) on the invariant subspace l8 d_hat = l7 delta_hat.

    Coordinates ``(chi_tilde, theta_tilde, r)`` with ``d_hat = l7 r``,
    ``delta_hat = l8 r``; ``M T = T R`` for ``T(c, t, r) = (c, t, l7 r, l8 r)``.

    Parameters
    ----------
    l : sequence of 8 float
        Observer gains l1..l8.

    Returns
    -------
    numpy.ndarray, shape (3, 3)

    Examples
    --------
    >>> reduced_map([0.1, 0.2, 1.5, 0.3, 0.4, 1.2, 0.5, 0.6]).round(2).tolist()
    [[-0.5, -1.0, -0.16], [1.2, 1.0, 0.39], [0.0, 1.0, 1.0]]
    """
    return stack_R(as_gains(l))


def _radius(mats):
    return np.max(np.abs(np.linalg.eigvals(mats)), axis=-1)


def reduced_spectral_radius(l):
    """Spectral radius of the reduced error map R(l).

    Parameters
    ----------
    l : sequence of 8 float
        Observer gains l1..l8.

    Returns
    -------
    float

    Examples
    --------
    >>> round(reduced_spectral_radius([0.14, 0.97, 1.98, 0.53, 0.25, 1.90, 0.64, 0.80]), 4)
    0.4244
    """
    return float(_radius(reduced_map(l)))


def spectral_radius_over(gains, reduced=True):
    """Spectral radius as a function of the gains, vectorized.

    Parameters
    ----------
    gains : array_like, shape (..., 8)
        Rows of gains l1..l8 (for instance a (K, 8) grid).
    reduced : bool
        True (default): the radius of the reduced map R; False: of the full
        map M (always >= 1 because of the conserved mode).

    Returns
    -------
    numpy.ndarray, shape (...)

    Examples
    --------
    >>> import numpy as np
    >>> g = np.tile([0.14, 0.97, 1.98, 0.53, 0.25, 1.90, 0.64, 0.80], (3, 1))
    >>> g[:, 2] = [1.2, 1.6, 1.98]                  # sweep l3
    >>> spectral_radius_over(g).round(3).tolist()
    [1.245, 0.925, 0.424]
    >>> spectral_radius_over(g, reduced=False).round(3).tolist()
    [1.245, 1.0, 1.0]
    """
    L = _gain_array(gains)
    return _radius(stack_R(L) if reduced else _stack_M(L))


# ============================================================================ invariant modes

@dataclass(frozen=True)
class InvariantMode:
    """A mode of the per-component error map M with |eigenvalue| >= 1 - tol.

    Attributes
    ----------
    eigenvalue : complex
        The eigenvalue (rounded to 1.0 exactly when within tol of 1).
    left : numpy.ndarray, shape (4,)
        A unit left eigenvector (``left @ M = eigenvalue * left``), sign fixed
        so that its largest-magnitude entry is positive.  For eigenvalue 1,
        ``left @ x`` is a conserved combination of the state.
    right : numpy.ndarray, shape (4,)
        A unit right eigenvector.
    algebraic_multiplicity : int
        How many eigenvalues of M (per component) lie in this cluster.
    geometric_multiplicity : int
        Dimension of the left null space of ``M - eigenvalue I``.
    input_coupling : float
        ``|left @ b|``: 0 means the mode is untouched by the input w.
    persistent : bool
        Whether the eigenvalue is an eigenvalue of M at every one of the
        random gain samples tried (it cannot be moved by the gains).
    depends_on : tuple of str
        The gains whose change (one at a time) breaks ``left`` as a left
        eigenvector; ``left`` is a left eigenvector for every value of the
        others.
    """

    eigenvalue: complex
    left: np.ndarray
    right: np.ndarray
    algebraic_multiplicity: int
    geometric_multiplicity: int
    input_coupling: float
    persistent: bool
    depends_on: tuple

    @property
    def conserved(self):
        """True if the mode is a conserved, input-free combination (eigenvalue 1, ``left @ b = 0``)."""
        return bool(self.eigenvalue == 1.0 and self.input_coupling < 1e-9)

    def describe(self):
        """The mode's left eigenvector as a combination of the named states.

        Returns
        -------
        str

        Examples
        --------
        >>> m = observer_error_map([0.1, 0.2, 1.5, 0.3, 0.4, 1.2, 0.6, 0.8]).invariant_modes[0]
        >>> m.describe()
        'eigenvalue 1: +0.8 d_hat -0.6 delta_hat (conserved, untouched by w; depends on l7, l8)'
        """
        terms = " ".join(f"{c:+.4g} {s}" for c, s in zip(np.real_if_close(self.left), STATE_NAMES)
                         if abs(c) > 1e-12)
        lam = self.eigenvalue
        lam_s = f"{lam.real:.6g}" if np.imag(lam) == 0 else f"{lam:.6g}"
        tags = []
        if self.conserved:
            tags.append("conserved, untouched by w")
        elif self.persistent:
            tags.append("persistent")
        if self.depends_on:
            tags.append("depends on " + ", ".join(self.depends_on))
        return f"eigenvalue {lam_s}: {terms}" + (f" ({'; '.join(tags)})" if tags else "")


def _fix_sign(v):
    v = np.asarray(v)
    j = int(np.argmax(np.abs(v)))
    ph = v[j] / abs(v[j]) if abs(v[j]) > 0 else 1.0
    v = v / ph
    return np.real_if_close(v, tol=1000)


def _null_left(A, tol):
    """Orthonormal basis (rows) of the left null space of A (``y A = 0``)."""
    U, s, _ = np.linalg.svd(A)
    scale = max(1.0, float(s[0]) if s.size else 1.0)
    k = int(np.sum(s <= tol * scale))
    return U[:, A.shape[0] - k:].conj().T if k else np.zeros((0, A.shape[0]))


def _null_right(A, tol):
    _, s, Vh = np.linalg.svd(A)
    scale = max(1.0, float(s[0]) if s.size else 1.0)
    k = int(np.sum(s <= tol * scale))
    return Vh[A.shape[1] - k:] if k else np.zeros((0, A.shape[1]))


def _invariant_modes(L, tol, samples, seed):
    M, b = _stack_M(L), np.array([0.0, 0.0, L[6], L[7]])
    ev = np.linalg.eigvals(M)
    big = ev[np.abs(ev) >= 1.0 - tol]
    # cluster (a defective eigenvalue splits by ~sqrt(eps) in floating point)
    clusters = []
    for lam in big:
        for c in clusters:
            if abs(lam - c[0]) < 1e-6:
                c[1].append(lam)
                break
        else:
            clusters.append([lam, [lam]])
    rng = np.random.default_rng(seed)
    sample_gains = rng.uniform(0.05, 2.0, size=(samples, 8))
    sample_ev = np.linalg.eigvals(_stack_M(sample_gains))
    modes = []
    for _, members in clusters:
        lam = complex(np.mean(members))
        if abs(lam - 1.0) < 1e-6:
            lam = 1.0 + 0.0j
        elif abs(lam.imag) < 1e-12:
            lam = complex(lam.real)
        A = M - lam * np.eye(4)
        lefts = _null_left(A, 1e-7)
        rights = _null_right(A, 1e-7)
        if lefts.shape[0] == 0:                      # numerically defective: take the smallest singular vectors
            U, _, Vh = np.linalg.svd(A)
            lefts, rights = U[:, -1:].conj().T, Vh[-1:]
        if lefts.shape[0] > 1:                       # order the basis: input-free combinations first
            nb = lefts @ b
            if np.linalg.norm(nb) > 1e-12:
                _, _, vh = np.linalg.svd(nb[None, :])
                free = vh[1:].conj() @ lefts
                coupled = (nb.conj() / np.linalg.norm(nb)) @ lefts
                lefts = np.vstack([free, coupled[None, :]])
        persistent = bool(np.all(np.min(np.abs(sample_ev - lam), axis=-1) < 1e-6))
        for k in range(lefts.shape[0]):
            left = _fix_sign(lefts[k])
            right = _fix_sign(rights[min(k, rights.shape[0] - 1)]) if rights.shape[0] else np.full(4, np.nan)
            # which gains does this left eigenvector depend on? perturb one gain at a time
            dep = []
            for j in range(8):
                Lp = L.copy()
                Lp[j] += 0.37 + 0.5 * abs(L[j])
                resid = left @ _stack_M(Lp) - lam * left
                if np.linalg.norm(resid) > 1e-9:
                    dep.append(GAIN_NAMES[j])
            modes.append(InvariantMode(eigenvalue=lam, left=left, right=right,
                                       algebraic_multiplicity=len(members),
                                       geometric_multiplicity=int(lefts.shape[0]),
                                       input_coupling=float(abs(left @ b)), persistent=persistent,
                                       depends_on=tuple(dep)))
    modes.sort(key=lambda m: (not m.conserved, -abs(m.eigenvalue)))
    return tuple(modes)


# ============================================================================ the map object

@dataclass(frozen=True)
class ObserverErrorMap:
    """The observer group's error map at given gains (see :func:`observer_error_map`).

    Attributes
    ----------
    gains : numpy.ndarray, shape (8,)
        l1..l8.
    n : int
        Number of output components.
    matrix : numpy.ndarray, shape (4n, 4n)
        ``kron(M, I_n)`` on ``(chit[0..n-1], thetat[0..n-1], dh[0..n-1], deh[0..n-1])``.
    input : numpy.ndarray, shape (4n, n)
        ``kron(b, I_n)``: ``x+ = matrix @ x + input @ w``, ``w`` in R^n.
    component, component_input : numpy.ndarray
        The per-component M (4 x 4) and b (4,).
    eigenvalues : numpy.ndarray, shape (4n,)
        Eigenvalues of ``matrix`` (each per-component eigenvalue n times).
    spectral_radius : float
        Of ``matrix`` (>= 1 for every gain choice: the conserved mode).
    invariant_modes : tuple of InvariantMode
        Per-component modes with |eigenvalue| >= 1 - tol, conserved ones first.
    reduced : numpy.ndarray, shape (3n, 3n)
        ``kron(R, I_n)`` on ``(chit, thetat, r)``, the map restricted to the
        invariant subspace ``l8 dh = l7 deh`` (``dh = l7 r``, ``deh = l8 r``).
    reduced_component, reduced_input : numpy.ndarray
        The per-component R (3 x 3) and its input (0, 0, 1).
    reduced_eigenvalues : numpy.ndarray, shape (3n,)
    reduced_spectral_radius : float
    tol : float
        The tolerance used to select the invariant modes.
    """

    gains: np.ndarray
    n: int
    matrix: np.ndarray
    input: np.ndarray
    component: np.ndarray
    component_input: np.ndarray
    eigenvalues: np.ndarray
    spectral_radius: float
    invariant_modes: tuple
    reduced: np.ndarray
    reduced_component: np.ndarray
    reduced_input: np.ndarray
    reduced_eigenvalues: np.ndarray
    reduced_spectral_radius: float
    tol: float = 1e-6
    state_names: tuple = field(default=STATE_NAMES)

    @property
    def is_contraction(self):
        """Whether the reduced map is a contraction (spectral radius < 1 - tol).

        The full map never is (eigenvalue 1 of the conserved mode).  The
        tolerance keeps a unit eigenvalue computed as 1 - 1e-16 from counting.

        Examples
        --------
        >>> observer_error_map([0.14, 0.97, 1.98, 0.53, 0.25, 1.90, 0.64, 0.80]).is_contraction
        True
        """
        return bool(self.reduced_spectral_radius < 1.0 - self.tol)

    def simulate(self, x0, w):
        """Iterate ``x+ = matrix @ x + input @ w(k)``.

        Parameters
        ----------
        x0 : array_like, shape (4n,)
            Initial error state.
        w : array_like, shape (K, n)
            The true increments w(k) = Phi du(k) + theta.

        Returns
        -------
        numpy.ndarray, shape (K + 1, 4n)

        Examples
        --------
        >>> import numpy as np
        >>> m = observer_error_map([0.1, 0.2, 1.5, 0.3, 0.4, 1.2, 0.5, 0.6])
        >>> x = m.simulate([1.0, 0.0, 1.0, 0.0], np.ones((5, 1)))
        >>> (0.6 * x[:, 2] - 0.5 * x[:, 3]).round(12).tolist()     # l8 dh - l7 deh
        [0.6, 0.6, 0.6, 0.6, 0.6, 0.6]
        """
        x = np.asarray(x0, dtype=np.float64)
        if x.shape != (4 * self.n,):
            raise ValueError(f"x0: expected shape ({4 * self.n},), got {x.shape}")
        w = np.asarray(w, dtype=np.float64)
        if w.ndim != 2 or w.shape[1] != self.n:
            raise ValueError(f"w: expected shape (K, {self.n}), got {w.shape}")
        out = np.empty((w.shape[0] + 1, 4 * self.n))
        out[0] = x
        for k in range(w.shape[0]):
            x = self.matrix @ x + self.input @ w[k]
            out[k + 1] = x
        return out

    def conserved(self, x):
        """Values of the conserved combinations ``left @ x`` per component.

        Parameters
        ----------
        x : array_like, shape (..., 4n)

        Returns
        -------
        numpy.ndarray, shape (..., n_conserved, n)

        Examples
        --------
        >>> m = observer_error_map([0.1, 0.2, 1.5, 0.3, 0.4, 1.2, 0.6, 0.8])
        >>> m.conserved([0.0, 0.0, 1.0, 0.0]).round(3).tolist()
        [[0.8]]
        """
        x = np.asarray(x, dtype=np.float64)
        if x.shape[-1] != 4 * self.n:
            raise ValueError(f"x: expected last axis {4 * self.n}, got shape {x.shape}")
        xs = x.reshape(x.shape[:-1] + (4, self.n))
        vs = [np.real(m.left) for m in self.invariant_modes if m.conserved]
        if not vs:
            return np.zeros(x.shape[:-1] + (0, self.n))
        return np.einsum("cj,...jn->...cn", np.array(vs), xs)


def observer_error_map(l, n=1, tol=1e-6, samples=32, seed=0):
    """The observer group's error map x+ = M x + b w for frozen Phi (Phi_tilde = 0), constant theta.

    Parameters
    ----------
    l : sequence of 8 float
        Observer gains l1..l8 (l1 pairs with delta-hat, l2 with d-hat).
    n : int
        Number of output components (the map is ``kron(M, I_n)``).
    tol : float
        Modes with ``|eigenvalue| >= 1 - tol`` are reported in ``invariant_modes``.
    samples : int
        Random gain samples (in [0.05, 2]^8) on which each mode's eigenvalue
        is tested for persistence.
    seed : int
        Seed of those samples.

    Returns
    -------
    ObserverErrorMap

    Raises
    ------
    ValueError
        If ``l`` is not 8 finite numbers or ``n`` is not a positive integer.

    Examples
    --------
    >>> m = observer_error_map([0.14, 0.97, 1.98, 0.53, 0.25, 1.90, 0.64, 0.80], n=2)
    >>> m.matrix.shape, m.reduced.shape
    ((8, 8), (6, 6))
    >>> round(m.spectral_radius, 6), round(m.reduced_spectral_radius, 4)
    (1.0, 0.4244)
    >>> print(m.invariant_modes[0].describe())
    eigenvalue 1: +0.7809 d_hat -0.6247 delta_hat (conserved, untouched by w; depends on l7, l8)
    """
    L = as_gains(l)
    n = check_count(n, "n", 1, "a positive integer (number of output components)")
    check_real(tol, "tol", 0, 1, hi_open=True)
    M = _stack_M(L)
    b = np.array([0.0, 0.0, L[6], L[7]])
    R = stack_R(L)
    br = np.array([0.0, 0.0, 1.0])
    eye = np.eye(n)
    ev = np.linalg.eigvals(M)
    rev = np.linalg.eigvals(R)
    ev = ev[np.argsort(-np.abs(ev), kind="stable")]
    rev = rev[np.argsort(-np.abs(rev), kind="stable")]
    return ObserverErrorMap(
        gains=L, n=n, matrix=np.kron(M, eye), input=np.kron(b[:, None], eye),
        component=M, component_input=b,
        eigenvalues=np.repeat(ev, n), spectral_radius=float(np.max(np.abs(ev))),
        invariant_modes=_invariant_modes(L, tol, int(samples), seed),
        reduced=np.kron(R, eye), reduced_component=R, reduced_input=br,
        reduced_eigenvalues=np.repeat(rev, n), reduced_spectral_radius=float(np.max(np.abs(rev))),
        tol=float(tol),
    )


# ============================================================================ gain search

@dataclass(frozen=True)
class BestGains:
    """Result of :func:`best_gains`.

    Attributes
    ----------
    gains : numpy.ndarray, shape (8,)
        The best l1..l8 found.
    radius : float
        Reduced spectral radius there.
    ranges : numpy.ndarray, shape (8, 2)
        The (lower, upper] ranges searched.
    bounds : numpy.ndarray, shape (8, 2)
        The closed bounds actually used (ranges shrunk by ``margin``).
    lower_bound : float
        A floor no gains in ``bounds`` can beat: ``min |trace R| / 3 =
        min |3 - l3| / 3`` over the l3 bounds (the eigenvalues sum to the trace).
    contraction_possible : bool
        Whether some gains in the ranges make the reduced map a contraction
        (radius < 1, shown by the gains found).
    starts : numpy.ndarray, shape (K, 8)
        The starting points; ``start_radii`` the radius each start ended at.
    """

    gains: np.ndarray
    radius: float
    ranges: np.ndarray
    bounds: np.ndarray
    lower_bound: float
    contraction_possible: bool
    starts: np.ndarray
    start_radii: np.ndarray


def best_gains(ranges=None, margin=1e-6, starts=6, seed=0, restarts=6, polish=True):
    """Search l1..l8 in the given ranges minimizing the reduced spectral radius.

    SLSQP (scipy.optimize) from ``starts`` random points (deterministic
    ``seed``), each restarted from its end point while that improves (at most
    ``restarts`` times); the best end point is then polished by Nelder-Mead.
    The spectral radius is not smooth where eigenvalues coincide (and the
    optimum is such a point), so the result is a good point, not a proven
    optimum; ``lower_bound`` says how far from optimal it can be.

    Parameters
    ----------
    ranges : array_like, shape (8, 2), optional
        (lower, upper) per gain; default Theorem 3's ranges ``rmfac.analysis.checks.observer.PAPER_RANGES``
        (l1, l2, l4, l5, l7, l8 in (0, 1], l3, l6 in (1, 2]).
    margin : float
        Distance kept from both ends of every range (so open lower ends are
        excluded and a box of this half-width around the result stays inside).
    starts : int
        Number of random starting points.
    seed : int
        Seed of the starting points.
    restarts : int
        Maximum SLSQP runs per start.
    polish : bool
        Whether to polish the best point with Nelder-Mead.

    Returns
    -------
    BestGains

    Examples
    --------
    >>> res = best_gains(starts=2)
    >>> bool(res.contraction_possible), round(res.lower_bound, 4)
    (True, 0.3333)
    >>> bool(res.lower_bound <= res.radius < 0.34)
    True
    """
    rng_ = _ranges(ranges)
    if not (isinstance(margin, (int, float)) and margin >= 0):
        raise ValueError(f"margin: expected a number >= 0, got {margin!r}")
    bounds = np.column_stack([rng_[:, 0] + margin, rng_[:, 1] - margin])
    bad = [GAIN_NAMES[j] for j in range(8) if bounds[j, 0] > bounds[j, 1]]
    if bad:
        raise ValueError(f"margin: {margin} leaves no room in the range of {', '.join(bad)}")
    for nm, v in (("starts", starts), ("restarts", restarts)):
        check_count(v, nm)
    lo, hi = bounds[:, 0], bounds[:, 1]
    box = list(zip(lo, hi))

    def f(x):
        return float(_radius(stack_R(np.clip(x, lo, hi))))

    rng = np.random.default_rng(seed)
    x0s = rng.uniform(lo, hi, size=(int(starts), 8))
    ends, radii = [], []
    for x0 in x0s:
        x, fx = x0, f(x0)
        for _ in range(int(restarts)):
            res = scipy.optimize.minimize(f, x, method="SLSQP", bounds=box, options={"maxiter": 300, "ftol": 1e-14})
            xn = np.clip(res.x, lo, hi)
            fn = f(xn)
            improved = fn < fx - 1e-9
            if fn < fx:
                x, fx = xn, fn
            if not improved:
                break
        ends.append(x)
        radii.append(fx)
    k = int(np.argmin(radii))
    x, fx = ends[k], radii[k]
    if polish:
        res = scipy.optimize.minimize(f, x, method="Nelder-Mead", bounds=box,
                                      options={"maxiter": 1000, "xatol": 1e-12, "fatol": 1e-14, "adaptive": True})
        xn = np.clip(res.x, lo, hi)
        if f(xn) < fx:
            x, fx = xn, f(xn)
    t3 = 3.0 - bounds[2]
    lower = 0.0 if t3[0] * t3[1] <= 0 else float(np.min(np.abs(t3))) / 3.0
    return BestGains(gains=x, radius=fx, ranges=rng_, bounds=bounds, lower_bound=lower,
                     contraction_possible=bool(fx < 1.0), starts=x0s, start_radii=np.array(radii))
