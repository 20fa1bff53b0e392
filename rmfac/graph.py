"""Communication graph: adjacency, pinning, Laplacian and Assumption 1.

a_ij >= 0 is the weight with which agent i hears agent j (edge j -> i);
g_i >= 0 is the pinning gain with which agent i hears the leader.

Examples
--------
>>> from rmfac.graph import Graph
>>> ring = Graph([[0, 0, 1], [1, 0, 0], [0, 1, 0]])
>>> ring.laplacian()
array([[ 1.,  0., -1.],
       [-1.,  1.,  0.],
       [ 0., -1.,  1.]])
>>> ring.leaderless
True
>>> Graph([[0, 0], [0, 0]], pinning=[1, 0])  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
rmfac.errors.GraphError: graph: agents [1] are not reachable from the leader (Assumption 1: ...)
"""
from __future__ import annotations

import numpy as np

from .errors import GraphError


def validate_arrays(adjacency, pinning=None, key="graph"):
    """Check adjacency (N x N, finite, >= 0, zero diagonal) and pinning (N, finite, >= 0);
    return them as float arrays or raise :class:`GraphError` naming ``key`` and the entries."""
    try:
        a = np.array(adjacency, dtype=float)
    except (TypeError, ValueError):
        raise GraphError(f"{key}.adjacency: expected a square matrix of numbers, got {adjacency!r}") from None
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] == 0:
        raise GraphError(f"{key}.adjacency: expected a non-empty square N x N matrix, got shape {a.shape}")
    n = a.shape[0]
    if pinning is None:
        g = np.zeros(n)
    else:
        try:
            g = np.array(pinning, dtype=float)
        except (TypeError, ValueError):
            raise GraphError(f"{key}.pinning: expected {n} numbers, got {pinning!r}") from None
        if g.shape != (n,):
            raise GraphError(f"{key}.pinning: expected {n} numbers (one per agent), got shape {g.shape}")
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        raise GraphError(f"{key}.adjacency: non-finite entries at {bad.tolist()}")
    bad = np.argwhere(a < 0)
    if bad.size:
        raise GraphError(f"{key}.adjacency: negative weights at {bad.tolist()} (expected a_ij >= 0)")
    bad = np.flatnonzero(np.diag(a) != 0)
    if bad.size:
        raise GraphError(f"{key}.adjacency: self-loops at agents {bad.tolist()} (expected a_ii = 0)")
    bad = np.flatnonzero(~np.isfinite(g) | (g < 0))
    if bad.size:
        raise GraphError(f"{key}.pinning: agents {bad.tolist()} have invalid gains "
                         f"{g[bad].tolist()} (expected finite g_i >= 0)")
    return a, g


def reachable(adjacency: np.ndarray, sources) -> np.ndarray:
    """Boolean mask of nodes reachable from ``sources`` along edges j -> i (a_ij > 0)."""
    n = adjacency.shape[0]
    seen = np.zeros(n, dtype=bool)
    stack = list(sources)
    seen[stack] = True
    while stack:
        j = stack.pop()
        for i in np.flatnonzero(adjacency[:, j] > 0):
            if not seen[i]:
                seen[i] = True
                stack.append(i)
    return seen


class Graph:
    """A directed graph of N followers with optional leader pinning.

    Parameters
    ----------
    adjacency : array_like, shape (N, N)
        a_ij >= 0, zero diagonal; row i hears column j.
    pinning : array_like, shape (N,), optional
        g_i >= 0; default all zero (leaderless).
    key : str
        Name used in error messages (the TOML table, by default ``graph``).

    Raises
    ------
    GraphError
        Wrong shapes, non-finite or negative weights, self-loops, or a graph
        that breaks Assumption 1 (the message names the agents concerned).
    """

    def __init__(self, adjacency, pinning=None, key: str = "graph"):
        a, g = validate_arrays(adjacency, pinning, key)
        self.adjacency = a
        self.pinning = g
        self.key = key
        self.check_spanning_tree()

    @property
    def n_agents(self) -> int:
        return self.adjacency.shape[0]

    @property
    def leaderless(self) -> bool:
        """True when no agent is pinned to the leader."""
        return not np.any(self.pinning > 0)

    def laplacian(self) -> np.ndarray:
        """L = D - A with D = diag(sum_j a_ij)."""
        return np.diag(self.adjacency.sum(axis=1)) - self.adjacency

    def unreachable(self) -> list[int]:
        """Agents that break Assumption 1 (empty when it holds).

        Leader-follower: agents not reachable from the leader. Leaderless:
        if no agent is the root of a directed spanning tree, the agents not
        reachable from the best root candidate (the one reaching most agents).
        """
        a = self.adjacency
        if not self.leaderless:
            seen = reachable(a, list(np.flatnonzero(self.pinning > 0)))
            return np.flatnonzero(~seen).tolist()
        best = None
        for r in range(self.n_agents):
            seen = reachable(a, [r])
            if seen.all():
                return []
            if best is None or seen.sum() > best.sum():
                best = seen
        return np.flatnonzero(~best).tolist()

    def check_spanning_tree(self) -> None:
        """Raise :class:`GraphError` unless Assumption 1 holds."""
        bad = self.unreachable()
        if not bad:
            return
        if self.leaderless:
            raise GraphError(
                f"{self.key}: the digraph has no directed spanning tree (leaderless consensus needs one); "
                f"from the best root, agents {bad} are not reachable")
        raise GraphError(
            f"{self.key}: agents {bad} are not reachable from the leader (Assumption 1: every agent must be "
            "reachable from the leader through the edges j -> i with a_ij > 0 and leader -> i with g_i > 0)")

    def __repr__(self) -> str:
        return f"Graph(adjacency={self.adjacency.tolist()}, pinning={self.pinning.tolist()})"
