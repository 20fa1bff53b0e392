"""rmfac.analysis.checks.graph: Assumption 1 and the spectrum of L + G from raw arrays."""
import numpy as np
import pytest
from numpy.testing import assert_allclose
from rmfac.analysis.checks.graph import graph_checks

import rmfac

TOL = {"rtol": 0, "atol": 1e-12}


def test_directed_ring_leaderless():
    # 0 -> 1 -> 2 -> 0: L = I - P (P the cyclic shift), eigenvalues 1 - e^{2 pi i k/3} = 0, 3/2 -+ i sqrt(3)/2
    chk = graph_checks([[0, 0, 1], [1, 0, 0], [0, 1, 0]])
    assert chk.holds and chk.spectral_holds and chk.leaderless
    assert chk.unreachable == [] and chk.roots == [0, 1, 2]
    assert chk.zero_multiplicity == 1
    assert_allclose(chk.eigenvalues, [0, 1.5 - 1j * np.sqrt(3) / 2, 1.5 + 1j * np.sqrt(3) / 2], **TOL)
    assert chk.min_real == 0.0
    assert "holds" in chk.message and "roots: agents [0, 1, 2]" in chk.message


def test_two_agent_chain_eigenvalues_by_hand():
    # leader -> 0 (g_0 = 3) -> 1 (a_10 = 2): L + G = [[3, 0], [-2, 2]], eigenvalues 2 and 3
    chk = graph_checks([[0, 0], [2, 0]], pinning=[3, 0])
    assert chk.holds and chk.spectral_holds and not chk.leaderless
    assert_allclose(chk.laplacian, [[0, 0], [-2, 2]], **TOL)
    assert_allclose(chk.eigenvalues, [2.0, 3.0], **TOL)
    assert chk.min_real == 2.0 and chk.zero_multiplicity == 0
    assert chk.roots == [0]


def test_chain_pinned_at_head():
    # leader -> 0 -> 1 -> 2 -> 3: L + G lower bidiagonal with unit diagonal: eigenvalue 1 (x4)
    a = np.diag(np.ones(3), -1)
    chk = graph_checks(a, pinning=[1, 0, 0, 0])
    assert chk.holds and chk.unreachable == []
    assert_allclose(chk.eigenvalues.real, [1, 1, 1, 1], atol=1e-6)   # defective eigenvalue: rounding ~ eps^(1/4)
    # the same chain pinned at the tail: only agent 3 hears the leader, 0..2 are cut off
    chk = graph_checks(a, pinning=[0, 0, 0, 1])
    assert not chk.holds and chk.unreachable == [0, 1, 2]
    assert not chk.spectral_holds and chk.zero_multiplicity == 1 and chk.min_real == 0.0


def test_leaderless_chain_is_a_spanning_tree():
    chk = graph_checks(np.diag(np.ones(2), -1))        # 0 -> 1 -> 2, root 0 only
    assert chk.holds and chk.roots == [0] and chk.zero_multiplicity == 1
    assert_allclose(np.sort(chk.eigenvalues.real), [0, 1, 1], **TOL)


def test_disconnected_names_the_agents():
    # leader -> 0 -> 1, and a separate pair 2 <-> 3
    a = np.zeros((4, 4))
    a[1, 0] = 1
    a[2, 3] = a[3, 2] = 1
    chk = graph_checks(a, pinning=[1, 0, 0, 0])
    assert not chk.holds and chk.unreachable == [2, 3]
    assert "agents [2, 3] (0-based) are not reachable from the leader" in chk.message
    # L + G = blocks [[1, 0], [-1, 1]] and [[1, -1], [-1, 1]]: eigenvalues 0, 1, 1, 2
    assert_allclose(chk.eigenvalues.real, [0, 1, 1, 2], atol=1e-7)
    assert chk.zero_multiplicity == 1 and not chk.spectral_holds
    # leaderless without a spanning tree: 0 -> 1, 2 alone; best root 0 misses agent 2; 0 has multiplicity 2
    chk = graph_checks([[0, 0, 0], [1, 0, 0], [0, 0, 0]])
    assert not chk.holds and chk.unreachable == [2] and chk.roots == []
    assert chk.zero_multiplicity == 2 and not chk.spectral_holds
    assert "no directed spanning tree" in chk.message and "[2]" in chk.message


def test_paper_graphs_and_objects():
    sc = rmfac.paper_scenario("leader-follower", steps=10)
    chk = graph_checks(sc)
    assert chk.holds and chk.spectral_holds and chk.min_real > 0
    raw = graph_checks(sc.graph.adjacency, sc.graph.pinning)
    assert_allclose(raw.eigenvalues, chk.eigenvalues, **TOL)
    assert_allclose(graph_checks(sc.graph).eigenvalues, chk.eigenvalues, **TOL)
    # eigenvalues are those of numpy on L + G
    m = sc.graph.laplacian() + np.diag(sc.graph.pinning)
    assert_allclose(np.sort_complex(chk.eigenvalues), np.sort_complex(np.linalg.eigvals(m)), atol=1e-12)
    ll = graph_checks(rmfac.paper_scenario("leaderless", steps=10))
    assert ll.holds and ll.leaderless and ll.zero_multiplicity == 1
    with pytest.raises(TypeError, match="pinning"):
        graph_checks(sc.graph, pinning=[1, 0, 0, 1, 0, 0])
    assert graph_checks(sc).summary()["holds"] is True


@pytest.mark.parametrize("seed", range(25))
def test_agrees_with_rmfac_graph_and_spectrum(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 7))
    a = (rng.random((n, n)) < rng.uniform(0.1, 0.5)) * rng.uniform(0.5, 2, (n, n))
    np.fill_diagonal(a, 0)
    g = (rng.random(n) < 0.3) * 1.0 if seed % 2 else np.zeros(n)
    chk = graph_checks(a, g)
    assert chk.spectral_holds == chk.holds
    try:
        gr = rmfac.Graph(a, g)
    except rmfac.GraphError:
        assert not chk.holds
        assert chk.unreachable == rmfac.Graph.unreachable(_unchecked(a, g))
    else:
        assert chk.holds and gr.unreachable() == []


def _unchecked(a, g):
    """A Graph object without its constructor's Assumption 1 check (to call .unreachable())."""
    gr = object.__new__(rmfac.Graph)
    gr.adjacency, gr.pinning, gr.key = np.asarray(a, float), np.asarray(g, float), "graph"
    return gr


@pytest.mark.parametrize("adj, pin, msg", [
    ([[0, -1], [1, 0]], None, r"negative weights at \[\[0, 1\]\]"),
    ([[1, 0], [1, 0]], None, r"self-loops at agents \[0\]"),
    ([[0, np.nan], [1, 0]], None, "non-finite entries"),
    ([[0, 1, 0], [1, 0, 0]], None, "square"),
    ([[0, 1], [1, 0]], [1, 0, 0], "pinning: expected 2 numbers"),
    ([[0, 1], [1, 0]], [1, -2], r"pinning: agents \[1\] have invalid gains"),
])
def test_validation(adj, pin, msg):
    with pytest.raises(ValueError, match=msg):
        graph_checks(adj, pin)


def test_type_errors():
    # non-numbers are rejected as rmfac.Graph rejects them (GraphError, a ValueError), naming the key
    with pytest.raises(ValueError, match="adjacency: expected a square matrix of numbers"):
        graph_checks([["a", 0], [0, 0]])
    with pytest.raises(ValueError, match="pinning: expected 2 numbers"):
        graph_checks([[0, 1], [1, 0]], pinning=["x", 0])


def _random_sparse(n, mean_degree, seed):
    import scipy.sparse as sp

    rng = np.random.default_rng(seed)
    e = n * mean_degree
    rows, cols = rng.integers(0, n, e), rng.integers(0, n, e)
    keep = rows != cols
    a = sp.csr_array((np.ones(keep.sum()), (rows[keep], cols[keep])), shape=(n, n))
    a.sum_duplicates()
    return a


@pytest.mark.parametrize("seed", [0, 1])
def test_large_graph_is_decided_by_reachability_without_the_dense_spectrum(seed):
    """N = 5000 > EIG_LIMIT: no O(N^3) eigenvalues, no N x N array; holds and unreachable agree with an
    independent breadth-first search (scipy.sparse.csgraph on the transposed edges)."""
    from rmfac.analysis.checks.graph import EIG_LIMIT
    from scipy.sparse import csgraph

    from rmfac.model.graph import Graph

    n = 5000
    assert n > EIG_LIMIT
    a = _random_sparse(n, 1 if seed else 3, seed)         # mean in-degree 1: some agents cut off
    g = np.zeros(n)
    g[[0, 7]] = 1.0
    chk = graph_checks(a, g)
    order = csgraph.breadth_first_order(a.T.tocsr(), 0, directed=True, return_predecessors=False)
    order7 = csgraph.breadth_first_order(a.T.tocsr(), 7, directed=True, return_predecessors=False)
    seen = np.zeros(n, dtype=bool)
    seen[order] = seen[order7] = True
    assert chk.unreachable == np.flatnonzero(~seen).tolist()
    assert chk.holds == bool(seen.all())
    assert chk.eigenvalues.shape == (0,) and np.isnan(chk.min_real)
    assert chk.zero_multiplicity is None and chk.spectral_holds is None
    assert "eigenvalues not computed for N > 1000; the reachability test decides" in chk.message
    assert "Warning" not in chk.message
    s = chk.summary()
    assert s["eigenvalues"] == [] and s["eigenvalues_computed"] is False
    # a Graph built sparse stays sparse (its adjacency property would make the N x N array)
    if chk.holds:
        graph = Graph(a, g)
        assert graph_checks(graph).holds and graph._dense is None


def test_large_leaderless_graph_roots_match_a_search_from_every_agent():
    from scipy.sparse import csgraph

    n = 1200                                   # > EIG_LIMIT, small enough for N searches
    for seed, deg in ((2, 3), (3, 1)):
        a = _random_sparse(n, deg, seed)
        out = a.T.tocsr()
        reach_all = [r for r in range(n)
                     if csgraph.breadth_first_order(out, r, directed=True, return_predecessors=False).size == n]
        chk = graph_checks(a)
        assert chk.roots == reach_all and chk.holds == bool(reach_all)
        if not chk.holds:        # the best root candidate: most agents reached, lowest index among ties
            counts = [csgraph.breadth_first_order(out, r, directed=True, return_predecessors=False).size
                      for r in range(n)]
            best = int(np.argmax(counts))
            seen = np.zeros(n, dtype=bool)
            seen[csgraph.breadth_first_order(out, best, directed=True, return_predecessors=False)] = True
            assert chk.unreachable == np.flatnonzero(~seen).tolist()
