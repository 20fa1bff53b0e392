"""Communication graph: adjacency, pinning, Laplacian, Assumption 1 and generators.

a_ij >= 0 is the weight with which agent i hears agent j (edge j -> i);
g_i >= 0 is the pinning gain with which agent i hears the leader.

A :class:`Graph` stores its adjacency in compressed sparse rows (CSR), so that
its memory grows with the number of edges E, not with N^2; it accepts a dense
array_like or any :mod:`scipy.sparse` matrix or array. Validation and the
Assumption 1 test cost O(N + E). The dense ``adjacency`` is built only when
asked for. The generators :func:`ring_lattice`, :func:`random_digraph`,
:func:`grid`, :func:`line` and :func:`star` build large networks directly in
sparse form and remember how they were made (:attr:`Graph.generator`), so that a
scenario file records them in a few keys (``rmfac.model.graph.graph_from_dict``,
:meth:`Graph.describe`).

Examples
--------
>>> from rmfac.model.graph import Graph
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

A 10,000-agent ring lattice, never stored densely:

>>> big = ring_lattice(10_000, k=2)
>>> big.n_agents, big.n_edges, big.generator["generator"]
(10000, 20000, 'ring_lattice')
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from rmfac._checks import (
    MAX_AGENTS,
    brief,
    check_agents,
    check_bool,
    check_elements,
    check_number,
    first_non_number,
    is_finite,
    is_integer,
    key_text,
)
from rmfac.errors import GraphError, LimitError
from rmfac.memory import check_graph

__all__ = ["Graph"]

#: :meth:`Graph.describe` writes a graph of at most this many agents (not made by a generator) as its
#: dense ``adjacency``/``pinning`` (today's file form); a larger one as ``agents``/``edges``/``pinning``.
DENSE_MAX_AGENTS = 100

_SHOW = 20  # messages list at most this many agents / entries


def _few(items) -> str:
    """``str(list)`` for a message, cut after :data:`_SHOW` items."""
    items = list(items)
    if len(items) <= _SHOW:
        return str(items)
    return str(items[:_SHOW])[:-1] + f", ...] ({len(items)} in all)"


def _refuse_non_number(value, where, expected):
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        return
    got = first_non_number(value, count=True)
    if got is not None:
        idx, v, count = got
        more = f" (and {count - 1} more such entries)" if count > 1 else ""
        raise GraphError(f"{where}: expected {expected}, got {brief(v)} ({type(v).__name__}) at {idx}{more}")


# ----------------------------------------------------------------------------- validation

def _check_pinning(pinning, n, key):
    if pinning is None:
        return np.zeros(n)
    check_elements(pinning, f"{key}.pinning", error=GraphError)
    bad = first_non_number(pinning)
    if bad is not None:                      # strings and booleans are never gains, whatever follows
        idx, v = bad
        raise GraphError(f"{key}.pinning: expected {n} numbers, got {brief(v)} ({type(v).__name__})"
                         + (f" at {idx}" if idx else ""))
    try:
        g = np.array(pinning, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise GraphError(f"{key}.pinning: expected {n} numbers, got {brief(pinning)}") from None
    if g.shape != (n,):
        raise GraphError(f"{key}.pinning: expected {n} numbers (one per agent), got shape {g.shape}")
    bad = np.flatnonzero(~np.isfinite(g) | (g < 0))
    if bad.size:
        raise GraphError(f"{key}.pinning: agents {_few(bad.tolist())} have invalid gains "
                         f"{_few(g[bad].tolist())} (expected finite g_i >= 0)")
    return g


def _check_entries(rows, cols, data, key):
    """The checks on the stored entries (row-major order), shared by the dense and sparse paths."""
    for mask, what in ((~np.isfinite(data), "non-finite entries at {}"),
                       (data < 0, "negative weights at {} (expected a_ij >= 0)")):
        if mask.any():
            raise GraphError(f"{key}.adjacency: " + what.format(_few(np.stack([rows[mask], cols[mask]], 1).tolist())))
    loops = (rows == cols) & (data != 0)
    if loops.any():
        raise GraphError(f"{key}.adjacency: self-loops at agents {_few(rows[loops].tolist())} (expected a_ii = 0)")


def canonical_arrays(adjacency, pinning, key):
    """Check adjacency and pinning; return ``(csr, dense or None, g)``: the adjacency as a canonical
    ``scipy.sparse.csr_array`` (float64, sorted indices, no duplicates, no explicit zeros), the dense
    float array when the input was dense, and the pinning gains."""
    if sp.issparse(adjacency):
        shape = adjacency.shape
        if len(shape) != 2 or shape[0] != shape[1] or shape[0] == 0:
            raise GraphError(f"{key}.adjacency: expected a non-empty square N x N matrix, got shape {shape}")
        kind = adjacency.dtype.kind
        if kind not in "iuf":
            what = "booleans" if kind == "b" else f"dtype {adjacency.dtype}"
            raise GraphError(f"{key}.adjacency: expected a square matrix of numbers, got a sparse matrix of {what}")
        csr = sp.csr_array(adjacency, dtype=np.float64, copy=True)
        csr.sum_duplicates()          # canonical: duplicates summed (scipy's meaning), indices sorted
        n = shape[0]
        rows = np.repeat(np.arange(n), np.diff(csr.indptr))
        _check_entries(rows, csr.indices, csr.data, key)
        csr.eliminate_zeros()
        dense = None
    else:
        check_elements(adjacency, f"{key}.adjacency", error=GraphError)
        try:
            a = np.array(adjacency, dtype=float)
        except (TypeError, ValueError, OverflowError):
            bad = first_non_number(adjacency)          # walks the lists: a ragged value is fine here
            if bad is not None:
                raise GraphError(f"{key}.adjacency: expected a square matrix of numbers, got {brief(bad[1])} "
                                 f"({type(bad[1]).__name__})" + (f" at {bad[0]}" if bad[0] else "")) from None
            raise GraphError(f"{key}.adjacency: expected a square matrix of numbers, got {brief(adjacency)}") \
                from None
        _refuse_non_number(adjacency, f"{key}.adjacency", "a square matrix of numbers")
        if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] == 0:
            raise GraphError(f"{key}.adjacency: expected a non-empty square N x N matrix, got shape {a.shape}")
        n = a.shape[0]
        r, c = np.nonzero(a)          # row-major, as np.argwhere
        _check_entries(r, c, a[r, c], key)
        csr = sp.csr_array(a)
        dense = a
    g = _check_pinning(pinning, n, key)
    return csr, dense, g


def validate_arrays(adjacency, pinning=None, key="graph"):
    """Check adjacency (N x N, numbers, finite, >= 0, zero diagonal) and pinning (N, finite, >= 0);
    return them as dense float arrays or raise :class:`GraphError` naming ``key`` and the entries.

    ``adjacency`` may be array_like or a scipy.sparse matrix (checked in O(edges), then made dense:
    this function serves analyses of small graphs; :class:`Graph` keeps large ones sparse).

    Examples
    --------
    >>> a, g = validate_arrays([[0, 1], [2, 0]])
    >>> a.tolist(), g.tolist()
    ([[0.0, 1.0], [2.0, 0.0]], [0.0, 0.0])
    >>> validate_arrays([[0, "1"], [True, 0]])
    Traceback (most recent call last):
    ...
    rmfac.errors.GraphError: graph.adjacency: expected a square matrix of numbers, got '1' (str) at [0, 1] \
(and 1 more such entries)
    """
    csr, dense, g = canonical_arrays(adjacency, pinning, key)
    return (csr.toarray() if dense is None else dense), g


def edge_csr(adjacency):
    """CSR of the edges (a_ij > 0) of a dense or sparse adjacency, data 1."""
    if sp.issparse(adjacency):
        a = sp.csr_array(adjacency, dtype=np.float64)
        a = sp.csr_array(a > 0, dtype=np.float64)
    else:
        a = sp.csr_array(np.asarray(adjacency, dtype=float) > 0, dtype=np.float64)
    return a


def out_csr(csr):
    """CSR of the transpose: row j lists the agents i that hear j (a_ij > 0), as csgraph wants it."""
    out = sp.csr_array(csr.T, dtype=np.float64)
    out.sum_duplicates()
    if out.indices.dtype != np.int32 and out.shape[0] < 2 ** 31 - 1 and out.nnz < 2 ** 31 - 1:
        out.indices = out.indices.astype(np.int32)
        out.indptr = out.indptr.astype(np.int32)
    return out


def spanning_roots(csr, out):
    """Leaderless Assumption 1, O(N + E): (roots of a directed spanning tree, agents missed by the
    best root candidate); one of the two lists is empty.

    The digraph has a directed spanning tree iff its strongly connected components have exactly one
    source component (none with an edge coming in from another one); its agents are the roots. If
    not, the agent that reaches most agents (the lowest index among ties) lies in a source component:
    one search per source component finds it.

    Parameters
    ----------
    csr : scipy.sparse.csr_array, shape (N, N)
        The adjacency (a_ij: agent i hears agent j).
    out : scipy.sparse.csr_array, shape (N, N)
        Its successor lists (``out_csr(csr)``).

    Returns
    -------
    (list of int, list of int)

    Examples
    --------
    >>> a = sp.csr_array(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0]], dtype=float))
    >>> spanning_roots(a, out_csr(a))
    ([0], [])
    >>> b = sp.csr_array(np.array([[0, 0, 0], [0, 0, 0], [1, 1, 0]], dtype=float))
    >>> spanning_roots(b, out_csr(b))
    ([], [1])
    """
    n = csr.shape[0]
    ncomp, labels = csgraph.connected_components(out, directed=True, connection="strong")
    rows = np.repeat(np.arange(n), np.diff(csr.indptr))
    cross = labels[rows] != labels[csr.indices]          # edge j -> i between components
    has_in = np.zeros(ncomp, dtype=bool)
    has_in[labels[rows[cross]]] = True
    sources = np.flatnonzero(~has_in)
    if sources.size == 1:
        return np.flatnonzero(labels == sources[0]).tolist(), []
    _, first = np.unique(labels, return_index=True)      # lowest agent of each component
    best, best_count = None, -1
    for r in np.sort(first[sources]):
        seen = _reach(out, [r])
        if int(seen.sum()) > best_count:
            best, best_count = seen, int(seen.sum())
    return [], np.flatnonzero(~best).tolist()


def _reach(out, sources) -> np.ndarray:
    """Boolean mask of the nodes reachable from ``sources`` in the graph whose CSR ``out`` lists each
    node's successors; one breadth-first search, O(N + E) (several sources: through a virtual node)."""
    n = out.shape[0]
    seen = np.zeros(n, dtype=bool)
    src = np.unique(np.asarray(sources, dtype=np.int64).reshape(-1))
    if src.size == 0:
        return seen
    if src.size == 1:
        order = csgraph.breadth_first_order(out, int(src[0]), directed=True, return_predecessors=False)
    else:
        ip = out.indptr.astype(np.int64)
        aug = sp.csr_array((np.ones(ip[-1] + src.size), np.concatenate([out.indices.astype(np.int64), src]),
                            np.append(ip, ip[-1] + src.size)), shape=(n + 1, n + 1))
        order = csgraph.breadth_first_order(aug, n, directed=True, return_predecessors=False)
        order = order[order < n]
    seen[order] = True
    return seen


def reachable(adjacency, sources) -> np.ndarray:
    """Boolean mask of nodes reachable from ``sources`` along edges j -> i (a_ij > 0).

    ``adjacency`` may be dense or scipy.sparse; O(N + E) after the conversion to CSR.

    Examples
    --------
    >>> reachable([[0, 0, 0], [1, 0, 0], [0, 0, 0]], [0]).tolist()   # 0 -> 1; 2 is alone
    [True, True, False]
    """
    return _reach(out_csr(edge_csr(adjacency)), sources)


# ----------------------------------------------------------------------------- the graph

class Graph:
    """A directed graph of N followers with optional leader pinning.

    Parameters
    ----------
    adjacency : array_like, shape (N, N), or scipy.sparse matrix / array
        a_ij >= 0, zero diagonal; row i hears column j. Sparse input is stored
        as CSR (duplicate entries summed, as scipy does; explicit zeros are no
        edge) and never made dense unless :attr:`adjacency` is read.
    pinning : array_like, shape (N,), optional
        g_i >= 0; default all zero (leaderless).
    key : str
        Name used in error messages (the TOML table, by default ``graph``).

    Raises
    ------
    GraphError
        Wrong shapes, entries that are not numbers (strings, booleans),
        non-finite or negative weights, self-loops, or a graph that breaks
        Assumption 1 (the message names the agents concerned).

    Notes
    -----
    Two graphs are equal (``==``) when they have the same agents, edges,
    weights and pinning gains, however they were given or made.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> g = Graph(sp.coo_array(([1.0, 2.0], ([1, 2], [0, 1])), shape=(3, 3)), pinning=[1, 0, 0])
    >>> g.n_agents, g.n_edges, g.unreachable()
    (3, 2, [])
    >>> g == Graph([[0, 0, 0], [1, 0, 0], [0, 2, 0]], pinning=[1, 0, 0])
    True
    """

    def __init__(self, adjacency, pinning=None, key: str = "graph"):
        csr, dense, g = canonical_arrays(adjacency, pinning, key)
        self._store(csr, dense)
        self.pinning = g
        self.key = key
        self.check_spanning_tree()

    def _store(self, csr, dense=None):
        self._csr = csr
        self._dense = dense
        self._nb = None
        self._out = None
        self._generator = None

    # -- storage

    @property
    def adjacency(self) -> np.ndarray:
        """The dense N x N adjacency (built from the sparse storage on first use and cached; N^2
        floats: for large graphs use :meth:`neighbors` or :meth:`sparse_adjacency`). Do not modify.

        Assigning an array replaces the adjacency *without* any check (for tools that build an
        unchecked graph by hand).

        Examples
        --------
        >>> Graph([[0, 2], [1, 0]], pinning=[1, 0]).adjacency
        array([[0., 2.],
               [1., 0.]])
        """
        if self._dense is None:
            self._dense = self._csr.toarray()
        return self._dense

    @adjacency.setter
    def adjacency(self, value):
        dense = None if sp.issparse(value) else np.asarray(value, dtype=float)
        csr = sp.csr_array(value if dense is None else dense, dtype=np.float64)
        csr.sum_duplicates()
        csr.eliminate_zeros()
        self._store(csr, dense)

    def sparse_adjacency(self) -> sp.csr_array:
        """A copy of the adjacency as a ``scipy.sparse.csr_array`` (O(E) memory).

        Returns
        -------
        scipy.sparse.csr_array
            N x N, float64, one stored entry per edge (a_ij > 0).

        Examples
        --------
        >>> a = Graph([[0, 0, 2], [1, 0, 0], [0, 3, 0]]).sparse_adjacency()
        >>> a.shape, a.nnz, float(a[0, 2])
        ((3, 3), 3, 2.0)
        """
        return self._csr.copy()

    @property
    def n_agents(self) -> int:
        """N: the number of agents (followers; the leader is not counted).

        Examples
        --------
        >>> Graph([[0, 1, 0], [0, 0, 1], [1, 0, 0]]).n_agents
        3
        """
        return self._csr.shape[0]

    @property
    def n_edges(self) -> int:
        """E: the number of edges (entries a_ij > 0).

        Examples
        --------
        >>> Graph([[0, 1, 0], [0, 0, 1], [1, 0.5, 0]]).n_edges
        4
        """
        return int(self._csr.nnz)

    @property
    def leaderless(self) -> bool:
        """True when no agent is pinned to the leader.

        Examples
        --------
        >>> Graph([[0, 1], [1, 0]]).leaderless, Graph([[0, 1], [1, 0]], pinning=[0, 1]).leaderless
        (True, False)
        """
        return not np.any(self.pinning > 0)

    @property
    def generator(self) -> dict | None:
        """How the graph was made: ``{"generator": name, parameter: value, ...}`` (the keys of the
        ``[graph]`` table, every default filled in), or None for a graph given by its adjacency.

        Examples
        --------
        >>> line(3).generator
        {'generator': 'line', 'agents': 3, 'pinned': [0], 'weight': 1.0, 'gain': 1.0}
        >>> print(Graph([[0, 1], [1, 0]]).generator)
        None
        """
        gen = getattr(self, "_generator", None)
        return None if gen is None else {k: (list(v) if isinstance(v, list) else v) for k, v in gen.items()}

    def neighbors(self):
        """The adjacency in CSR form: ``(indptr, indices, weights)``.

        Agent i hears agents ``indices[indptr[i]:indptr[i+1]]`` (ascending, each with a_ij > 0) with
        weights ``weights[indptr[i]:indptr[i+1]]``. Computed once and cached; the arrays are read-only.

        Returns
        -------
        indptr : ndarray of int64, shape (N+1,)
            Row pointers.
        indices : ndarray of int64, shape (E,)
            The agents j heard, row by row.
        weights : ndarray of float64, shape (E,)
            The weights a_ij of these edges.

        Examples
        --------
        >>> g = Graph([[0, 0, 2], [1, 0, 0.5], [0, 3, 0]])
        >>> indptr, indices, weights = g.neighbors()
        >>> indptr.tolist(), indices.tolist(), weights.tolist()
        ([0, 1, 3, 4], [2, 0, 2, 1], [2.0, 1.0, 0.5, 3.0])
        """
        if getattr(self, "_nb", None) is None:
            c = self._csr
            nb = (np.array(c.indptr, dtype=np.int64), np.array(c.indices, dtype=np.int64),
                  np.array(c.data, dtype=np.float64))
            for x in nb:
                x.flags.writeable = False
            self._nb = nb
        return self._nb

    def _out_edges(self):
        if getattr(self, "_out", None) is None:
            self._out = out_csr(self._csr)
        return self._out

    def laplacian(self, sparse: bool = False):
        """L = D - A with D = diag(sum_j a_ij), the graph Laplacian.

        Parameters
        ----------
        sparse : bool
            False (default): a dense ndarray; True: a ``scipy.sparse.csr_array`` (O(N + E) memory).

        Returns
        -------
        ndarray, shape (N, N), or scipy.sparse.csr_array
            L, with zero row sums.

        Examples
        --------
        >>> g = Graph([[0, 2, 0], [1, 0, 0], [0, 1, 0]])
        >>> g.laplacian()
        array([[ 2., -2.,  0.],
               [-1.,  1.,  0.],
               [ 0., -1.,  1.]])
        >>> g.laplacian(sparse=True).nnz
        6
        """
        if not sparse:
            a = self.adjacency
            return np.diag(a.sum(axis=1)) - a
        a = self._csr
        deg = np.bincount(np.repeat(np.arange(self.n_agents), np.diff(a.indptr)), weights=a.data,
                          minlength=self.n_agents)
        return sp.csr_array(sp.diags_array(deg.astype(np.float64), dtype=np.float64) - self._csr)

    # -- Assumption 1

    def unreachable(self) -> list[int]:
        """Agents that break Assumption 1 (empty when it holds).

        Leader-follower: agents not reachable from the leader (one breadth-first search from the
        pinned agents, O(N + E)). Leaderless: the digraph has a directed spanning tree iff its
        strongly connected components have exactly one source (a component with no edge coming in
        from another one), O(N + E); if not, the agents not reachable from the best root candidate
        (the agent reaching most agents, the lowest index among ties: always in a source component;
        one search per source component).

        Returns
        -------
        list of int
            The agents concerned, ascending; ``[]`` when Assumption 1 holds.

        Examples
        --------
        >>> g = object.__new__(Graph)                 # unchecked, to look at a bad graph
        >>> g.adjacency, g.pinning = [[0, 0, 0], [0, 0, 0], [1, 1, 0]], np.zeros(3)
        >>> g.unreachable()                           # roots 0 and 1 each reach 2 agents
        [1]
        """
        out = self._out_edges()
        if not self.leaderless:
            seen = _reach(out, np.flatnonzero(self.pinning > 0))
            return np.flatnonzero(~seen).tolist()
        return spanning_roots(self._csr, out)[1]

    def check_spanning_tree(self) -> None:
        """Raise :class:`GraphError` unless Assumption 1 holds.

        Raises
        ------
        GraphError
            Naming the agents that :meth:`unreachable` finds.

        Examples
        --------
        >>> g = object.__new__(Graph)                 # unchecked, to look at a bad graph
        >>> g.adjacency, g.pinning, g.key = [[0, 0], [0, 0]], np.array([1.0, 0.0]), "graph"
        >>> g.check_spanning_tree()                   # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        rmfac.errors.GraphError: graph: agents [1] are not reachable from the leader ...
        >>> Graph([[0, 0], [1, 0]], pinning=[1, 0]).check_spanning_tree() is None
        True
        """
        bad = self.unreachable()
        if not bad:
            return
        if self.leaderless:
            raise GraphError(
                f"{self.key}: the digraph has no directed spanning tree (leaderless consensus needs one); "
                f"from the best root, agents {_few(bad)} are not reachable")
        raise GraphError(
            f"{self.key}: agents {_few(bad)} are not reachable from the leader (Assumption 1: every agent must be "
            "reachable from the leader through the edges j -> i with a_ij > 0 and leader -> i with g_i > 0)")

    # -- files

    def describe(self) -> dict:
        """The ``[graph]`` table of a scenario file (``rmfac.model.graph.graph_from_dict`` reads it back).

        - a generated graph: its generator table (:attr:`generator`);
        - otherwise, at most ``rmfac.model.graph.DENSE_MAX_AGENTS`` (100) agents: ``adjacency`` (N x N) and ``pinning``;
        - otherwise: ``agents`` (N), ``edges`` (``[i, j, a_ij]`` for every a_ij > 0, row-major:
          agent i hears agent j) and ``pinning``.

        Returns
        -------
        dict
            Plain Python numbers and lists (TOML-ready).

        Examples
        --------
        >>> Graph([[0, 1], [1, 0]], pinning=[1, 0]).describe()
        {'adjacency': [[0.0, 1.0], [1.0, 0.0]], 'pinning': [1.0, 0.0]}
        >>> ring_lattice(4, pinned=[0]).describe()
        {'generator': 'ring_lattice', 'agents': 4, 'k': 1, 'pinned': [0], 'weight': 1.0, 'gain': 1.0}
        """
        gen = self.generator
        if gen is not None:
            return gen
        if self.n_agents <= DENSE_MAX_AGENTS:
            return {"adjacency": self.adjacency.tolist(), "pinning": self.pinning.tolist()}
        indptr, j, w = self.neighbors()
        i = np.repeat(np.arange(self.n_agents), np.diff(indptr))
        return {"agents": self.n_agents, "edges": [list(e) for e in zip(i.tolist(), j.tolist(), w.tolist())],
                "pinning": self.pinning.tolist()}

    @classmethod
    def from_edges(cls, n_agents: int, edges, pinning=None, key: str = "graph") -> "Graph":
        """A graph from an edge list (the ``agents``/``edges`` form of a ``[graph]`` table).

        Parameters
        ----------
        n_agents : int
            N >= 1.
        edges : list of [i, j] or [i, j, w]
            Agent i hears agent j with weight a_ij = w > 0 (1 for ``[i, j]``); each pair at most once.
        pinning : array_like, shape (N,), optional
            g_i >= 0; default all zero (leaderless).
        key : str
            Name used in error messages (default ``graph``).

        Returns
        -------
        Graph
            Checked like any graph (Assumption 1 included).

        Raises
        ------
        GraphError
            A malformed entry, a self-loop or a repeated pair (naming the entry).

        Examples
        --------
        >>> g = Graph.from_edges(3, [[1, 0], [2, 1, 0.5]], pinning=[1, 0, 0])
        >>> g.adjacency.tolist()
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.5, 0.0]]
        """
        n = _agents_param(n_agents, f"{key}.agents")
        if not isinstance(edges, (list, tuple, np.ndarray)):
            raise GraphError(f"{key}.edges = {brief(edges)}: expected a list of [i, j] or [i, j, w] entries")
        check_elements(edges, f"{key}.edges", error=GraphError)
        m = len(edges)
        try:
            check_graph(n, m, key)
        except LimitError as e:
            raise GraphError(str(e)) from None
        rows, cols, w = np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m)
        for t, e in enumerate(edges):
            ok = isinstance(e, (list, tuple, np.ndarray)) and len(e) in (2, 3)
            if ok:
                i, j = e[0], e[1]
                x = e[2] if len(e) == 3 else 1.0
                ok = (is_integer(i) and is_integer(j)
                      and 0 <= i < n and 0 <= j < n and is_finite(x) and x > 0)
            if not ok:
                raise GraphError(f"{key}.edges[{t}] = {brief(e)}: expected [i, j] or [i, j, w] with agents i, j "
                                 f"in 0..{n - 1} (agent i hears agent j) and a finite weight w > 0")
            if i == j:
                raise GraphError(f"{key}.edges[{t}] = {brief(e)}: a self-loop (expected i != j)")
            rows[t], cols[t], w[t] = i, j, x
        keys = rows * n + cols
        order = np.argsort(keys, kind="stable")
        dup = np.flatnonzero(keys[order][1:] == keys[order][:-1])
        if dup.size:
            t1, t2 = sorted((int(order[dup[0]]), int(order[dup[0] + 1])))
            raise GraphError(f"{key}.edges: edge [{rows[t1]}, {cols[t1]}] is given twice (entries {t1} and {t2})")
        return cls(sp.csr_array((w, (rows, cols)), shape=(n, n)), pinning, key=key)

    def __eq__(self, other):
        if not isinstance(other, Graph):
            return NotImplemented
        return (self.n_agents == other.n_agents and np.array_equal(self.pinning, other.pinning)
                and all(np.array_equal(x, y) for x, y in zip(self.neighbors(), other.neighbors())))

    __hash__ = None

    def __repr__(self) -> str:
        gen = self.generator
        if gen is not None:
            name = gen.pop("generator")
            args = ", ".join(f"{'n_agents' if k == 'agents' else k}={v!r}" for k, v in gen.items())
            return f"{name}({args})"
        if self.n_agents <= _SHOW:
            return f"Graph(adjacency={self.adjacency.tolist()}, pinning={self.pinning.tolist()})"
        pinned = np.flatnonzero(self.pinning > 0).tolist()
        return f"Graph(<{self.n_agents} agents, {self.n_edges} edges>, pinned agents {_few(pinned)})"


# ----------------------------------------------------------------------------- generators

def _agents_param(v, where):
    """A number of agents (or rows, cols) of a generator: an integer in [1, inf), at most :data:`MAX_AGENTS`."""
    return check_agents(check_number(v, where, 1, integer=True, error=GraphError), where, error=GraphError)


def _pinned_param(v, where, n):
    if is_integer(v) and 0 <= v <= n:
        return int(v)
    if isinstance(v, (list, tuple)) or (isinstance(v, np.ndarray) and v.ndim == 1):
        check_elements(v, where, error=GraphError)
        items = list(v)
        if all(is_integer(x) and 0 <= x < n
               for x in items) and len(set(items)) == len(items):
            return [int(x) for x in items]
    raise GraphError(f"{where} = {brief(v)}: expected a number of pinned agents in [0, {n}] or a list of "
                     f"distinct agents in 0..{n - 1}")


def _pinned_agents(pinned, n) -> np.ndarray:
    """The pinned agents, sorted: a count c means the evenly spread agents floor(t N / c), t = 0..c-1."""
    if isinstance(pinned, int):
        return (np.arange(pinned, dtype=np.int64) * n) // max(pinned, 1)
    return np.unique(np.asarray(pinned, dtype=np.int64))


_REQUIRED = object()
_COMMON = (("pinned", "pinned", [0]), ("weight", "weight", 1.0), ("gain", "gain", 1.0))

# name -> parameters (file key, Python name, default or _REQUIRED), in the order of the record
_PARAMS = {
    "ring_lattice": (("agents", "n_agents", _REQUIRED), ("k", "k", 1)) + _COMMON,
    "random_digraph": (("agents", "n_agents", _REQUIRED), ("mean_degree", "mean_degree", _REQUIRED),
                       ("seed", "seed", _REQUIRED)) + _COMMON,
    "grid": (("rows", "rows", _REQUIRED), ("cols", "cols", _REQUIRED), ("directed", "directed", False)) + _COMMON,
    "line": (("agents", "n_agents", _REQUIRED),) + _COMMON,
    "star": (("agents", "n_agents", _REQUIRED),) + _COMMON,
}


def _checked(name, values, where):
    """Check and normalise the parameters (file keys -> values) of generator ``name``;
    ``where(file_key)`` names a parameter in messages."""
    p = {}
    n = None
    for fkey, _, _ in _PARAMS[name]:
        v = values[fkey]
        w = where(fkey)
        if fkey in ("agents", "rows", "cols"):
            p[fkey] = _agents_param(v, w)
        elif fkey == "k":
            p[fkey] = check_number(v, w, 1, None if n == 1 else n - 1, integer=True, error=GraphError)
        elif fkey == "mean_degree":
            p[fkey] = check_number(v, w, 0.0, float(n - 1), error=GraphError)
        elif fkey == "seed":
            p[fkey] = check_number(v, w, 0, integer=True, error=GraphError)
        elif fkey == "directed":
            p[fkey] = check_bool(v, w, error=GraphError)
        elif fkey == "pinned":
            p[fkey] = _pinned_param(v, w, n)
        else:                                            # weight, gain
            p[fkey] = check_number(v, w, 0.0, lo_open=True, error=GraphError)
        if fkey == "agents":
            n = p[fkey]
        elif fkey == "cols":
            n = p["rows"] * p["cols"]
            if n > MAX_AGENTS:
                raise GraphError(f"{where('rows')} x {where('cols')} = {n} agents: more than the limit of "
                                 f"{MAX_AGENTS} (rmfac._checks.MAX_AGENTS)")
    return p


def _edge_estimate(name, p, n):
    """The number of edges generator ``name`` makes (an upper bound), before it makes them."""
    if name == "ring_lattice":
        return n * min(p["k"], max(n - 1, 0))
    if name == "random_digraph":
        return max(n, math.floor(p["mean_degree"] * n + 0.5))
    if name == "grid":
        return 2 * n
    return n


def _edges_ring_lattice(p, n):
    kk = min(p["k"], n - 1)
    i = np.tile(np.arange(n, dtype=np.int64), kk)
    d = np.repeat(np.arange(1, kk + 1, dtype=np.int64), n)
    return i, (i - d) % n


def _edges_line(p, n):
    i = np.arange(1, n, dtype=np.int64)
    return i, i - 1


def _edges_star(p, n):
    i = np.arange(1, n, dtype=np.int64)
    return i, np.zeros_like(i)


def _edges_grid(p, n):
    idx = np.arange(n, dtype=np.int64).reshape(p["rows"], p["cols"])
    rows = np.concatenate([idx[:, 1:].ravel(), idx[1:, :].ravel()])    # hears the left / upper neighbour
    cols = np.concatenate([idx[:, :-1].ravel(), idx[:-1, :].ravel()])
    if p["directed"]:
        return rows, cols
    return np.concatenate([rows, cols]), np.concatenate([cols, rows])


def _edges_random_digraph(p, n):
    rng = np.random.default_rng(p["seed"])
    roots = _pinned_agents(p["pinned"], n)
    if roots.size == 0:
        roots = np.array([0], dtype=np.int64)
    order = rng.permutation(np.setdiff1d(np.arange(n, dtype=np.int64), roots))
    t = np.arange(order.size)
    pool = np.concatenate([roots, order])
    parent = pool[rng.integers(0, roots.size + t)] if t.size else t     # a root or an earlier agent
    rows, cols = order, parent
    extra = max(0, math.floor(p["mean_degree"] * n + 0.5) - order.size)
    if extra:
        have = rows * n + cols
        if 2 * extra > n * (n - 1) - have.size:             # dense: choose among all free pairs
            allk = np.arange(n * n, dtype=np.int64)
            free = np.setdiff1d(allk[allk // n != allk % n], have)
            keys = rng.choice(free, extra, replace=False)
        else:                                               # sparse: draw pairs, keep new ones in draw order
            keys = have                                     # the tree's edges, then new ones in draw order
            while keys.size < have.size + extra:
                m = 2 * (have.size + extra - keys.size) + 16
                i = rng.integers(0, n, m)
                j = rng.integers(0, n - 1, m)
                j += j >= i                                 # uniform over j != i
                k = np.concatenate([keys, i * n + j])
                _, first = np.unique(k, return_index=True)
                keys = k[np.sort(first)]
            keys = keys[have.size:have.size + extra]
        rows = np.concatenate([rows, keys // n])
        cols = np.concatenate([cols, keys % n])
    return rows, cols


_BUILD = {"ring_lattice": _edges_ring_lattice, "random_digraph": _edges_random_digraph, "grid": _edges_grid,
          "line": _edges_line, "star": _edges_star}

#: The generator names accepted by ``[graph] generator = ...``.
GENERATORS = tuple(_BUILD)


def _generate(name, values, where, key):
    p = _checked(name, values, where)
    n = p["agents"] if "agents" in p else p["rows"] * p["cols"]
    try:
        check_graph(n, _edge_estimate(name, p, n), key)     # before any array is made
    except LimitError as e:
        raise GraphError(str(e)) from None
    rows, cols = _BUILD[name](p, n)
    a = sp.csr_array((np.full(rows.size, p["weight"]), (rows, cols)), shape=(n, n))
    g = np.zeros(n)
    g[_pinned_agents(p["pinned"], n)] = p["gain"]
    graph = Graph(a, g, key=key)
    graph._generator = {"generator": name, **p}
    return graph


def _python(name, **kw):
    py = {pk: fk for fk, pk, _ in _PARAMS[name]}
    return _generate(name, {py[k]: v for k, v in kw.items()}, lambda fk: f"{name}: {_pyname(name, fk)}", name)


def _pyname(name, fkey):
    return next(pk for fk, pk, _ in _PARAMS[name] if fk == fkey)


def ring_lattice(n_agents, k=1, *, pinned=(0,), weight=1.0, gain=1.0) -> Graph:
    """Directed ring lattice: agent i hears agents i-1, ..., i-k (mod N), each with ``weight``.

    N min(k, N-1) edges; strongly connected, so any pinning (and leaderless use) satisfies Assumption 1.

    Parameters
    ----------
    n_agents : int
        N >= 1 (file key ``agents``).
    k : int
        Neighbours heard by each agent, 1 <= k <= N - 1 (any k >= 1 when N = 1).
    pinned : int or sequence of int
        The agents pinned to the leader, or their number c (agents floor(t N / c), t = 0..c-1);
        ``[]`` or 0 for a leaderless graph. Default agent 0.
    weight : float
        a_ij > 0 of every edge.
    gain : float
        g_i > 0 of every pinned agent.

    Examples
    --------
    >>> ring_lattice(4, k=2, pinned=[]).adjacency
    array([[0., 0., 1., 1.],
           [1., 0., 0., 1.],
           [1., 1., 0., 0.],
           [0., 1., 1., 0.]])
    """
    return _python("ring_lattice", n_agents=n_agents, k=k, pinned=pinned, weight=weight, gain=gain)


def random_digraph(n_agents, mean_degree, seed, *, pinned=(0,), weight=1.0, gain=1.0) -> Graph:
    """A seeded random digraph that contains a directed spanning tree (forest) rooted at the pinned
    agents (at agent 0 when leaderless), so it always satisfies Assumption 1.

    Construction, O(E) expected: the R roots (the pinned agents, or agent 0) and the other agents in
    a random order; each of these hears one agent chosen uniformly among the roots and the agents
    before it (a random recursive forest, N - R edges). Then further edges j -> i (i != j, not yet
    present) are drawn uniformly until there are E = max(N - R, round(mean_degree N)) edges (half up),
    so ``mean_degree`` is the mean in-degree. Same seed (and numpy), same graph.

    Parameters
    ----------
    n_agents : int
        N >= 1 (file key ``agents``).
    mean_degree : float
        Mean number of agents each agent hears, in [0, N - 1].
    seed : int
        >= 0, for ``numpy.random.default_rng``.
    pinned, weight, gain
        As in :func:`ring_lattice`.

    Examples
    --------
    >>> g = random_digraph(1000, mean_degree=3, seed=1)
    >>> g.n_edges, g.unreachable()
    (3000, [])
    >>> g == random_digraph(1000, mean_degree=3, seed=1)
    True
    """
    return _python("random_digraph", n_agents=n_agents, mean_degree=mean_degree, seed=seed, pinned=pinned,
                   weight=weight, gain=gain)


def grid(rows, cols, *, directed=False, pinned=(0,), weight=1.0, gain=1.0) -> Graph:
    """A rows x cols grid; agent r cols + c sits at row r, column c.

    ``directed=False``: every agent hears its 2 to 4 grid neighbours (2 (rows (cols-1) + (rows-1) cols)
    edges; strongly connected). ``directed=True``: every agent hears only its left and upper
    neighbours (rows (cols-1) + (rows-1) cols edges), so information flows from the corner agent 0,
    which must then be pinned (or the graph leaderless).

    Parameters
    ----------
    rows, cols : int
        >= 1.
    directed : bool
    pinned, weight, gain
        As in :func:`ring_lattice`.

    Examples
    --------
    >>> g = grid(2, 3, directed=True)
    >>> g.n_edges, g.neighbors()[1][g.neighbors()[0][4]:g.neighbors()[0][5]].tolist()   # agent 4 hears 1 and 3
    (7, [1, 3])
    """
    return _python("grid", rows=rows, cols=cols, directed=directed, pinned=pinned, weight=weight, gain=gain)


def line(n_agents, *, pinned=(0,), weight=1.0, gain=1.0) -> Graph:
    """A directed path 0 -> 1 -> ... -> N-1 (agent i hears i-1); N - 1 edges.

    Examples
    --------
    >>> line(3).laplacian()
    array([[ 0.,  0.,  0.],
           [-1.,  1.,  0.],
           [ 0., -1.,  1.]])
    """
    return _python("line", n_agents=n_agents, pinned=pinned, weight=weight, gain=gain)


def star(n_agents, *, pinned=(0,), weight=1.0, gain=1.0) -> Graph:
    """A directed star: every agent i >= 1 hears agent 0; N - 1 edges.

    Examples
    --------
    >>> star(4).neighbors()[1].tolist()
    [0, 0, 0]
    """
    return _python("star", n_agents=n_agents, pinned=pinned, weight=weight, gain=gain)


def graph_from_dict(table: dict, key: str = "graph") -> Graph:
    """Build a :class:`Graph` from a ``[graph]`` table, in one of three forms:

    - ``adjacency`` (N x N numbers) and optional ``pinning`` (N numbers, default 0);
    - ``agents`` (int N), ``edges`` (list of ``[i, j]`` or ``[i, j, w]``: agent i hears agent j with
      weight w > 0, default 1; each pair once) and optional ``pinning``;
    - ``generator`` (one of :data:`GENERATORS`) and that generator's parameters under their file
      names (``agents`` for ``n_agents``; the others as in the Python functions):

      ================  =====================================================================
      ring_lattice      agents (int, required), k (int, 1)
      random_digraph    agents (int), mean_degree (float), seed (int), all required
      grid              rows, cols (int, required), directed (bool, false)
      line, star        agents (int, required)
      every generator   pinned (int count or list of agents, [0]), weight (float > 0, 1.0),
                        gain (float > 0, 1.0)
      ================  =====================================================================

    Unknown keys, missing keys and bad values raise :class:`GraphError` naming the key.

    Examples
    --------
    >>> g = graph_from_dict({"generator": "ring_lattice", "agents": 5, "k": 2, "pinned": 2})
    >>> g.n_edges, np.flatnonzero(g.pinning).tolist()
    (10, [0, 2])
    >>> graph_from_dict({"generator": "ring_lattice", "agents": 5, "K": 2})
    Traceback (most recent call last):
    ...
    rmfac.errors.GraphError: graph.K: unknown key in [graph] for generator 'ring_lattice' (expected one of \
['agents', 'gain', 'generator', 'k', 'pinned', 'weight'])
    """
    if not isinstance(table, dict):
        raise GraphError(f"{key}: expected a table, got {brief(table)}")
    forms = [f for f in ("adjacency", "edges", "generator") if f in table]
    if len(forms) > 1:
        raise GraphError(f"{key}: give one of {key}.adjacency, {key}.edges (with {key}.agents) or "
                         f"{key}.generator, got {' and '.join(forms)}")
    if not forms:
        if "agents" in table:
            raise GraphError(f"{key}.edges: required key is missing ({key}.agents goes with {key}.edges, "
                             f"or with {key}.generator)")
        raise GraphError(f"{key}.adjacency: required key is missing (or give {key}.edges with {key}.agents, "
                         f"or {key}.generator)")
    form = forms[0]
    if form == "generator":
        name = table["generator"]
        if not isinstance(name, str) or name not in _PARAMS:
            raise GraphError(f"{key}.generator = {brief(name)}: expected one of {list(GENERATORS)}")
        allowed = {"generator"} | {fk for fk, _, _ in _PARAMS[name]}
        what = f" for generator {name!r}"
    else:
        allowed = {"adjacency", "pinning"} if form == "adjacency" else {"agents", "edges", "pinning"}
        what = ""
    unknown = sorted(set(table) - allowed, key=str)
    if unknown:
        raise GraphError(f"{key}.{key_text(unknown[0])}: unknown key in [{key}]{what} (expected one of "
                         f"{sorted(allowed)})")
    if form == "adjacency":
        return Graph(table["adjacency"], table.get("pinning"), key=key)
    if form == "edges":
        if "agents" not in table:
            raise GraphError(f"{key}.agents: required key is missing (the number of agents, with {key}.edges)")
        return Graph.from_edges(table["agents"], table["edges"], table.get("pinning"), key=key)
    values = {}
    for fk, _, default in _PARAMS[name]:
        if fk in table:
            values[fk] = table[fk]
        elif default is _REQUIRED:
            need = [f for f, _, d in _PARAMS[name] if d is _REQUIRED]
            raise GraphError(f"{key}.{fk}: required key is missing (generator {name!r} needs {need})")
        else:
            values[fk] = default
    return _generate(name, values, lambda fk: f"{key}.{fk}", key)
