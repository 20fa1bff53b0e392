"""Assumption 1 and the spectrum of L + G, from raw adjacency / pinning arrays.

:class:`rmfac.Graph` refuses a graph that breaks Assumption 1; :func:`graph_checks` reports on
any graph instead (the agents that break it, the eigenvalues), so it also works on a graph that
could not be built.

Leader-follower (some g_i > 0): Assumption 1 holds iff every agent is reachable from the leader,
iff every eigenvalue of L + G has a positive real part (L + G is then a nonsingular M-matrix).
Leaderless (g = 0): it holds iff the digraph has a directed spanning tree, iff 0 is a simple
eigenvalue of L. Both sides are computed: the reachability search decides ``holds``, the
spectrum is reported and cross-checked, up to N = :data:`EIG_LIMIT` agents (the dense
eigenvalues cost O(N^3) time and N^2 memory; a larger graph is decided by the search alone, O(N + E)).

Examples
--------
>>> from rmfac.analysis.checks.graph import graph_checks
>>> chk = graph_checks([[0, 0], [1, 0]], pinning=[1, 0])   # leader -> 0 -> 1
>>> chk.holds, chk.eigenvalues.real.tolist()
(True, [1.0, 1.0])
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from rmfac.model.graph import Graph, canonical_arrays, edge_csr, out_csr, reachable, spanning_roots

__all__ = ["graph_checks"]


@dataclass(frozen=True)
class GraphChecks:
    """Result of :func:`graph_checks`.

    Attributes
    ----------
    holds : bool
        Assumption 1 (combinatorial test).
    leaderless : bool
        True when no agent is pinned (all g_i = 0).
    unreachable : list of int
        0-based agents not reachable from the leader (leader-follower) or, leaderless and
        without a spanning tree, from the root candidate that reaches most agents.
    roots : list of int
        Leaderless: agents that are roots of a directed spanning tree (empty when none).
        Leader-follower: the pinned agents.
    eigenvalues : ndarray of complex, shape (N,)
        Eigenvalues of L + G (L when leaderless), sorted by real part, then imaginary part; empty
        (shape (0,)) when N > :data:`EIG_LIMIT` (the dense spectrum is not computed, the reachability
        search decides ``holds`` on its own; the message says so).
    min_real : float
        Smallest real part of those eigenvalues (NaN when not computed).
    zero_multiplicity : int or None
        Number of zero eigenvalues of L + G (N - rank, with numpy's rank tolerance; 0 is a
        semisimple eigenvalue of a Laplacian, so this is also its algebraic multiplicity); None when
        N > :data:`EIG_LIMIT`.
    spectral_holds : bool or None
        Spectral form of Assumption 1: all real parts > 0 (leader-follower), or a simple zero
        eigenvalue of L (leaderless); None when N > :data:`EIG_LIMIT`.
    laplacian : ndarray, shape (N, N), or scipy.sparse.csr_array
        L = D - A (sparse when N > :data:`EIG_LIMIT`).
    message : str
        One plain sentence on the outcome (names the agents when it fails).
    """

    holds: bool
    leaderless: bool
    unreachable: list
    roots: list
    eigenvalues: np.ndarray
    min_real: float
    zero_multiplicity: int
    spectral_holds: bool
    laplacian: np.ndarray
    message: str

    def summary(self) -> dict:
        """Plain values (JSON-friendly).

        Examples
        --------
        >>> graph_checks([[0, 1], [1, 0]]).summary()["holds"]
        True
        """
        return {"holds": self.holds, "leaderless": self.leaderless, "unreachable": list(self.unreachable),
                "roots": list(self.roots), "min_real": self.min_real,
                "zero_multiplicity": self.zero_multiplicity, "spectral_holds": self.spectral_holds,
                "eigenvalues": [[float(z.real), float(z.imag)] for z in self.eigenvalues],
                "eigenvalues_computed": self.zero_multiplicity is not None,
                "message": self.message}


#: the largest N for which the dense spectrum of L + G is computed (O(N^3) time, N^2 memory, one
#: uninterruptible LAPACK call: seconds at N = 1000, about 15 s at 2000 with the rank); above it
#: the reachability search (O(N + E)) alone decides Assumption 1
EIG_LIMIT = 1000


def _arrays(adjacency, pinning):
    """(csr adjacency, dense adjacency or None, pinning), without making a large sparse graph dense
    (an rmfac.Graph's ``adjacency`` property builds the dense N x N array: not read for a Graph)."""
    graph = getattr(adjacency, "graph", None)  # an rmfac.Scenario
    if isinstance(graph, Graph) or (graph is not None and hasattr(graph, "adjacency")):
        adjacency = graph
    if isinstance(adjacency, Graph) or (hasattr(adjacency, "adjacency") and hasattr(adjacency, "pinning")):
        if pinning is not None:
            raise TypeError("pinning: give it only with a raw adjacency matrix, not with a Graph or Scenario")
        pinning = adjacency.pinning
        adjacency = adjacency.sparse_adjacency() if isinstance(adjacency, Graph) else adjacency.adjacency
    return canonical_arrays(adjacency, pinning, key="graph")


def graph_checks(adjacency, pinning=None) -> GraphChecks:
    """Check Assumption 1 and compute the spectrum of L + G.

    Parameters
    ----------
    adjacency : array_like (N, N), rmfac.Graph or rmfac.Scenario
        a_ij >= 0 is the weight with which agent i hears agent j (edge j -> i), a_ii = 0.
    pinning : array_like (N,), optional
        g_i >= 0 (default all 0: leaderless). Only with a raw adjacency matrix.

    Returns
    -------
    GraphChecks
        ``.holds``, ``.unreachable`` (0-based agents), ``.eigenvalues`` (sorted), ``.min_real``,
        ``.spectral_holds``, ``.message`` and more.

    Raises
    ------
    ValueError
        Wrong shapes, non-finite or negative weights, self-loops, bad pinning gains (the message
        names the entries). A graph that breaks Assumption 1 is a result, not an error.
    TypeError
        Non-numeric input, or ``pinning`` given together with a Graph or Scenario.

    Examples
    --------
    >>> ring = [[0, 0, 1], [1, 0, 0], [0, 1, 0]]        # 0 -> 1 -> 2 -> 0, leaderless
    >>> chk = graph_checks(ring)
    >>> chk.holds, chk.zero_multiplicity, chk.roots
    (True, 1, [0, 1, 2])
    >>> bad = graph_checks([[0, 0, 0], [1, 0, 0], [0, 0, 0]], pinning=[1, 0, 0])
    >>> bad.holds, bad.unreachable
    (False, [2])
    >>> print(bad.message)  # doctest: +ELLIPSIS
    Assumption 1 fails: agents [2] (0-based) are not reachable from the leader; ...
    """
    csr, dense, g = _arrays(adjacency, pinning)
    n = csr.shape[0]
    leaderless = not np.any(g > 0)
    if leaderless:
        roots, unreachable = spanning_roots(csr, out_csr(edge_csr(csr)))
        holds = bool(roots)
    else:
        roots = np.flatnonzero(g > 0).tolist()
        seen = reachable(csr, roots)
        unreachable = np.flatnonzero(~seen).tolist()
        holds = not unreachable
    if n <= EIG_LIMIT:
        a = csr.toarray() if dense is None else dense
        lap = np.diag(a.sum(axis=1)) - a
        m = lap + np.diag(g)
        ev = np.linalg.eigvals(m)
        ev = ev[np.lexsort((ev.imag, ev.real))]
        scale = max(1.0, float(np.max(np.abs(m))))
        ev = np.where(np.abs(ev.real) < 1e-13 * scale, 0.0, ev.real) + 1j * np.where(
            np.abs(ev.imag) < 1e-13 * scale, 0.0, ev.imag)
        min_real = float(np.min(ev.real))
        zero_mult = int(n - np.linalg.matrix_rank(m))
        spectral = zero_mult == 1 if leaderless else bool(min_real > 0) and zero_mult == 0
        eig_txt = f"min Re eig(L + G) = {min_real:.6g}" if not leaderless else \
            f"L has {zero_mult} zero eigenvalue{'s' if zero_mult != 1 else ''}"
    else:
        lap = sp.diags_array(np.asarray(csr.sum(axis=1)).ravel()).tocsr() - csr
        ev, min_real, zero_mult, spectral = np.zeros(0, dtype=complex), float("nan"), None, None
        eig_txt = f"eigenvalues not computed for N > {EIG_LIMIT}; the reachability test decides"
    if holds:
        kind = ("the digraph has a directed spanning tree (roots: agents "
                f"{roots}, 0-based)") if leaderless else "every agent is reachable from the leader"
        message = f"Assumption 1 holds: {kind}; {eig_txt}."
    elif leaderless:
        message = (f"Assumption 1 fails: the digraph has no directed spanning tree; from the best root candidate, "
                   f"agents {unreachable} (0-based) are not reachable; {eig_txt}.")
    else:
        message = (f"Assumption 1 fails: agents {unreachable} (0-based) are not reachable from the leader; "
                   f"{eig_txt}.")
    if spectral is not None and spectral != holds:
        message += (" Warning: the spectral test disagrees with the reachability test (ill-conditioned weights?).")
    return GraphChecks(holds=holds, leaderless=leaderless, unreachable=unreachable, roots=roots, eigenvalues=ev,
                       min_real=min_real, zero_multiplicity=zero_mult, spectral_holds=spectral, laplacian=lap,
                       message=message)
