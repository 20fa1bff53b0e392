"""Graph: Laplacian, Assumption 1 and validation (docs/algorithm.rst "Graph")."""
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rmfac import Graph, GraphError, ScenarioError

TOL = {"rtol": 0, "atol": 1e-15}


def test_laplacian_by_hand_weighted():
    # a_01 = 2 (agent 0 hears 1), a_10 = 0.5, a_12 = 1, a_21 = 3
    a = [[0, 2, 0], [0.5, 0, 1], [0, 3, 0]]
    g = Graph(a)
    # D = diag(2, 1.5, 3), L = D - A
    expected = np.array([[2.0, -2.0, 0.0], [-0.5, 1.5, -1.0], [0.0, -3.0, 3.0]])
    assert_allclose(g.laplacian(), expected, **TOL)
    assert_allclose(g.laplacian().sum(axis=1), 0.0, **TOL)
    assert g.n_agents == 3
    assert g.leaderless
    assert_allclose(g.pinning, [0.0, 0.0, 0.0], **TOL)
    assert_allclose(g.adjacency, np.array(a, dtype=float), **TOL)


def test_laplacian_directed_ring():
    # ring 1 -> 2 -> 3 -> 1 (0-based 0 -> 1 -> 2 -> 0): a_10 = a_21 = a_02 = 1
    g = Graph([[0, 0, 1], [1, 0, 0], [0, 1, 0]])
    assert_allclose(g.laplacian(), [[1, 0, -1], [-1, 1, 0], [0, -1, 1]], **TOL)
    assert g.unreachable() == []


def test_laplacian_ignores_pinning():
    g = Graph([[0, 1], [1, 0]], pinning=[2.0, 0.0])
    assert_allclose(g.laplacian(), [[1, -1], [-1, 1]], **TOL)
    assert not g.leaderless
    assert_allclose(g.pinning, [2.0, 0.0], **TOL)


# ----------------------------------------------------------------------------- Assumption 1

def test_leader_follower_chain_reachable():
    # leader -> 0 -> 1 -> 2 (a_10 = a_21 = 1)
    g = Graph([[0, 0, 0], [1, 0, 0], [0, 1, 0]], pinning=[1, 0, 0])
    assert g.unreachable() == []
    assert not g.leaderless


def test_leader_follower_unreachable_agents_named():
    # chain 0 -> 1 -> 2 but the leader pins only agent 2: agents 0 and 1 cannot hear it
    with pytest.raises(GraphError, match=r"agents \[0, 1\] are not reachable from the leader") as e:
        Graph([[0, 0, 0], [1, 0, 0], [0, 1, 0]], pinning=[0, 0, 1])
    assert "Assumption 1" in str(e.value)


def test_leader_follower_two_pinned_groups():
    # two rings {0,1} and {2,3}, each pinned once: fine
    a = np.zeros((4, 4))
    a[0, 1] = a[1, 0] = a[2, 3] = a[3, 2] = 1
    Graph(a, pinning=[1, 0, 0, 1])
    # unpin the second group: agents 2 and 3 are unreachable
    with pytest.raises(GraphError, match=r"agents \[2, 3\] are not reachable"):
        Graph(a, pinning=[1, 0, 0, 0])


def test_leader_follower_edge_direction_matters():
    # a_01 = 1: agent 0 hears agent 1 (edge 1 -> 0). Pinning agent 0 does not reach agent 1.
    with pytest.raises(GraphError, match=r"agents \[1\] are not reachable"):
        Graph([[0, 1], [0, 0]], pinning=[1, 0])
    # pinning agent 1 reaches agent 0 through 1 -> 0
    Graph([[0, 1], [0, 0]], pinning=[0, 1])


def test_leader_follower_paper_graph_is_valid():
    a = np.zeros((6, 6))
    for i, j in ((1, 0), (2, 1), (0, 2), (4, 3), (5, 4), (3, 5), (5, 2)):
        a[i, j] = 1
    assert Graph(a, pinning=[1, 0, 0, 1, 0, 0]).unreachable() == []
    # pinning only agent 0 still reaches everyone through 3 -> 6 (0-based 2 -> 5)
    assert Graph(a, pinning=[1, 0, 0, 0, 0, 0]).unreachable() == []
    # pinning only agent 3 does not reach agents 0..2
    with pytest.raises(GraphError, match=r"agents \[0, 1, 2\] are not reachable"):
        Graph(a, pinning=[0, 0, 0, 1, 0, 0])


def test_leaderless_spanning_tree_with_root_not_agent0():
    # 2 -> 0 and 2 -> 1: agent 2 is the root
    g = Graph([[0, 0, 1], [0, 0, 1], [0, 0, 0]])
    assert g.leaderless and g.unreachable() == []


def test_leaderless_no_spanning_tree_two_roots():
    # 0 -> 2 and 1 -> 2: no agent reaches both others. From root 0 (the first best), agent 1 is unreachable
    with pytest.raises(GraphError, match=r"no directed spanning tree") as e:
        Graph([[0, 0, 0], [0, 0, 0], [1, 1, 0]])
    assert re.search(r"agents \[1\] are not reachable", str(e.value))


def test_leaderless_disconnected():
    a = np.zeros((4, 4))
    a[0, 1] = a[1, 0] = a[2, 3] = a[3, 2] = 1
    with pytest.raises(GraphError, match=r"spanning tree.*agents \[2, 3\]"):
        Graph(a)


def test_leaderless_single_agent_and_empty_edges():
    assert Graph([[0]]).unreachable() == []
    with pytest.raises(GraphError, match="spanning tree"):
        Graph([[0, 0], [0, 0]])


def test_zero_weight_is_no_edge():
    with pytest.raises(GraphError, match=r"agents \[1\] are not reachable"):
        Graph([[0, 0], [0.0, 0]], pinning=[1, 0])


# ----------------------------------------------------------------------------- validation

def test_graph_error_is_scenario_and_value_error():
    assert issubclass(GraphError, ScenarioError)
    assert issubclass(GraphError, ValueError)


@pytest.mark.parametrize("adj", [
    [[0, 1, 0], [1, 0, 0]],
    [0, 1, 1],
    [],
    [[[0]]],
])
def test_non_square(adj):
    with pytest.raises(GraphError, match=r"graph\.adjacency: expected a non-empty square N x N matrix, got shape"):
        Graph(adj)


def test_ragged_or_not_numbers():
    with pytest.raises(GraphError, match=r"graph\.adjacency: expected a square matrix of numbers"):
        Graph([[0, 1], [1]])
    with pytest.raises(GraphError, match=r"graph\.adjacency: expected a square matrix of numbers"):
        Graph([["a", 1], [1, 0]])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_entries_named(bad):
    a = [[0, bad, 0], [1, 0, 0], [0, 1, 0]]
    with pytest.raises(GraphError, match=r"graph\.adjacency: non-finite entries at \[\[0, 1\]\]"):
        Graph(a)


def test_negative_weight_named():
    with pytest.raises(GraphError, match=r"graph\.adjacency: negative weights at \[\[1, 0\], \[2, 1\]\] "
                                         r"\(expected a_ij >= 0\)"):
        Graph([[0, 0, 1], [-1, 0, 0], [0, -0.5, 0]])


def test_self_loop_named():
    with pytest.raises(GraphError, match=r"graph\.adjacency: self-loops at agents \[1\] \(expected a_ii = 0\)"):
        Graph([[0, 0, 1], [1, 2, 0], [0, 1, 0]])


@pytest.mark.parametrize("pin", [[1, 0], [1, 0, 0, 0], [[1, 0, 0]], 1])
def test_pinning_wrong_shape(pin):
    with pytest.raises(GraphError, match=r"graph\.pinning: expected 3 numbers \(one per agent\), got shape"):
        Graph([[0, 0, 1], [1, 0, 0], [0, 1, 0]], pinning=pin)


def test_pinning_not_numbers():
    with pytest.raises(GraphError, match=r"graph\.pinning: expected 3 numbers"):
        Graph([[0, 0, 1], [1, 0, 0], [0, 1, 0]], pinning=["x", 0, 0])


def test_negative_pinning_named():
    with pytest.raises(GraphError, match=r"graph\.pinning: agents \[2\] have invalid gains \[-1\.0\] "
                                         r"\(expected finite g_i >= 0\)"):
        Graph([[0, 0, 1], [1, 0, 0], [0, 1, 0]], pinning=[1, 0, -1])


def test_nan_pinning_named():
    with pytest.raises(GraphError, match=r"graph\.pinning: agents \[0\] have invalid gains"):
        Graph([[0, 0, 1], [1, 0, 0], [0, 1, 0]], pinning=[np.nan, 0, 0])


def test_key_names_the_table_in_messages():
    with pytest.raises(GraphError, match=r"^net\.adjacency: self-loops"):
        Graph([[1]], key="net")
    with pytest.raises(GraphError, match=r"^net: agents \[1\] are not reachable"):
        Graph([[0, 0], [0, 0]], pinning=[1, 0], key="net")


def test_repr_round_trips():
    g = Graph([[0, 1], [1, 0]], pinning=[1, 0])
    assert repr(g) == "Graph(adjacency=[[0.0, 1.0], [1.0, 0.0]], pinning=[1.0, 0.0])"


# ============================================================================= sparse storage (issue 10)

import json  # noqa: E402
import tracemalloc  # noqa: E402

import scipy.sparse as sp  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from rmfac.model.graph import (  # noqa: E402
    DENSE_MAX_AGENTS,
    graph_from_dict,
    grid,
    line,
    random_digraph,
    reachable,
    ring_lattice,
    star,
)


def closure(a):
    """Independent reference: R[j, i] = agent i is reachable from agent j (j = i included), by
    Warshall's algorithm on the dense edge matrix (edge j -> i iff a_ij > 0)."""
    a = np.asarray(a, dtype=float)
    r = (a > 0).T | np.eye(a.shape[0], dtype=bool)
    for k in range(a.shape[0]):
        r = r | (r[:, [k]] & r[[k], :])
    return r


def reference_unreachable(a, g):
    """Assumption 1 by its definition (the old all-roots search), on the closure."""
    r = closure(a)
    g = np.asarray(g, dtype=float)
    if np.any(g > 0):
        return np.flatnonzero(~r[g > 0].any(axis=0)).tolist()
    counts = r.sum(axis=1)
    best = int(np.argmax(counts))            # the first agent reaching most agents
    return [] if counts[best] == len(counts) else np.flatnonzero(~r[best]).tolist()


def unchecked(a, g):
    """A Graph without the constructor's checks (to call .unreachable() on a bad graph)."""
    gr = object.__new__(Graph)
    gr.adjacency, gr.pinning, gr.key = a, np.asarray(g, float), "graph"
    return gr


def verdict(build):
    try:
        return build(), None
    except GraphError as e:
        return None, str(e)


@st.composite
def weighted(draw, max_n=8):
    n = draw(st.integers(1, max_n))
    vals = st.sampled_from([0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 2.25])
    a = np.array(draw(st.lists(vals, min_size=n * n, max_size=n * n))).reshape(n, n)
    np.fill_diagonal(a, 0.0)
    g = np.array(draw(st.lists(st.sampled_from([0.0, 0.0, 0.0, 1.0, 3.0]), min_size=n, max_size=n)))
    return a, g


SPARSE_FORMS = [sp.csr_array, sp.csc_array, sp.coo_array, sp.csr_matrix, sp.coo_matrix, sp.lil_array,
                sp.dok_array]


@settings(max_examples=200, deadline=None)
@given(ag=weighted(), form=st.sampled_from(SPARSE_FORMS))
def test_dense_and_sparse_inputs_give_equal_graphs(ag, form):
    a, g = ag
    dense, err_dense = verdict(lambda: Graph(a, g))
    sparse, err_sparse = verdict(lambda: Graph(form(a), g))
    assert err_dense == err_sparse
    expected_bad = reference_unreachable(a, g)
    assert (err_dense is None) == (expected_bad == [])
    assert unchecked(a, g).unreachable() == unchecked(form(a), g).unreachable() == expected_bad
    if err_dense is not None:
        assert str(expected_bad[:20])[1:-1] in err_dense
        return
    assert dense == sparse
    assert_allclose(sparse.adjacency, a, rtol=0, atol=0)
    assert_allclose(sparse.laplacian(), np.diag(a.sum(axis=1)) - a, rtol=0, atol=0)
    assert_allclose(sparse.laplacian(sparse=True).toarray(), dense.laplacian(), rtol=0, atol=1e-15)
    for x, y in zip(dense.neighbors(), sparse.neighbors()):
        assert x.dtype == y.dtype and np.array_equal(x, y)
    indptr, indices, weights = sparse.neighbors()
    rebuilt = np.zeros_like(a)
    for i in range(len(a)):
        rebuilt[i, indices[indptr[i]:indptr[i + 1]]] = weights[indptr[i]:indptr[i + 1]]
    assert np.array_equal(rebuilt, a)
    assert sparse.n_edges == np.count_nonzero(a)


@settings(max_examples=100, deadline=None)
@given(ag=weighted(max_n=10), y=st.lists(st.floats(-1e3, 1e3), min_size=10, max_size=10))
def test_neighbor_sums_equal_dense_sums_exactly(ag, y):
    a, _ = ag
    y = np.array(y[:len(a)])
    gr = unchecked(sp.csr_array(a), np.zeros(len(a)))
    indptr, indices, weights = gr.neighbors()
    for i in range(len(a)):
        dense_sum = 0.0
        for j in range(len(a)):                  # every j, zeros included, ascending
            dense_sum += a[i, j] * y[j]
        nb_sum = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            nb_sum += weights[p] * y[indices[p]]
        assert nb_sum == dense_sum


def test_neighbors_by_hand():
    # agent 0 hears 2 (w 2); agent 1 hears 0 (1) and 2 (0.5); agent 2 hears 1 (3); agent 3 only the leader
    # given as COO with an explicit zero (a_30 = 0), a duplicate (a_12 = 0.25 + 0.25) and entries out of order
    a = sp.coo_array(([0.25, 3.0, 0.0, 2.0, 1.0, 0.25], ([1, 2, 3, 0, 1, 1], [2, 1, 0, 2, 0, 2])), shape=(4, 4))
    g = Graph(a, pinning=[0, 0, 1, 1])
    indptr, indices, weights = g.neighbors()
    assert indptr.dtype == np.int64 and indices.dtype == np.int64 and weights.dtype == np.float64
    assert indptr.tolist() == [0, 1, 3, 4, 4]
    assert indices.tolist() == [2, 0, 2, 1]
    assert weights.tolist() == [2.0, 1.0, 0.5, 3.0]
    assert g.neighbors() is g.neighbors()          # cached
    assert not indices.flags.writeable
    assert g.n_edges == 4


def test_unsorted_csr_input_is_sorted():
    # a CSR whose row 0 lists column 2 before column 1
    a = sp.csr_array((np.array([5.0, 7.0]), np.array([2, 1]), np.array([0, 2, 2, 2])), shape=(3, 3))
    g = unchecked(a, [1, 0, 0])
    assert g.neighbors()[1].tolist() == [1, 2] and g.neighbors()[2].tolist() == [7.0, 5.0]
    assert Graph([[0, 0, 0], [1, 0, 0], [0, 1, 0]]).neighbors()[0].tolist() == [0, 0, 1, 2]
    # a non-canonical CSR: row 1 lists column 0 twice (summed, as scipy means it), row 2 lists 1 then 0
    a = sp.csr_array((np.array([1.0, 2.0, 4.0, 3.0]), np.array([0, 0, 1, 0]), np.array([0, 0, 2, 4])), shape=(3, 3))
    g = Graph(a, pinning=[1, 0, 0])
    assert g.neighbors()[0].tolist() == [0, 0, 1, 3] and g.neighbors()[1].tolist() == [0, 0, 1]
    assert g.neighbors()[2].tolist() == [3.0, 3.0, 4.0] and g.n_edges == 3


def test_sparse_graph_is_never_dense():
    # 10,000 agents: a dense adjacency would take 800 MB; everything below stays O(N + E)
    tracemalloc.start()
    try:
        gr = Graph(sp.csr_array(ring_lattice(10_000, k=2, pinned=[]).sparse_adjacency()))
        gr.neighbors()
        gr.unreachable()
        gr.laplacian(sparse=True)
        d = gr.describe()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50 * 2 ** 20, peak
    assert gr._dense is None
    assert len(d["edges"]) == 20_000 and d["agents"] == 10_000
    assert gr.adjacency.shape == (10_000, 10_000)   # built on demand
    assert gr.adjacency is gr.adjacency             # and cached


# ----------------------------------------------------------------------------- Assumption 1, hand-made

def test_leaderless_two_source_components_fails():
    # source components {0, 1} (a ring) and {2, 3} (a ring); agent 4 hears 0 and 2.
    # Each source reaches 3 agents; the best root is agent 0, from which 2 and 3 are unreachable.
    a = np.zeros((5, 5))
    a[0, 1] = a[1, 0] = a[2, 3] = a[3, 2] = a[4, 0] = a[4, 2] = 1
    for adj in (a, sp.csr_array(a)):
        with pytest.raises(GraphError, match=r"no directed spanning tree.*agents \[2, 3\] are not reachable"):
            Graph(adj)
    # one more edge 0 -> 2 (a_20 = 1) makes {0, 1} the only source: a spanning tree rooted at 0 or 1
    a[2, 0] = 1
    assert Graph(sp.csr_array(a)).unreachable() == []


def test_leaderless_best_root_reaches_most_not_lowest_index():
    # source {0} reaches {0, 5}; source {1} reaches {1, 2, 3, 4}: the best root is 1
    a = np.zeros((6, 6))
    a[5, 0] = a[2, 1] = a[3, 2] = a[4, 2] = 1
    assert unchecked(sp.coo_array(a), np.zeros(6)).unreachable() == [0, 5] == reference_unreachable(a, np.zeros(6))


def test_ring_passes_both_ways():
    for n in (2, 3, 50):
        a = sp.coo_array((np.ones(n), (np.arange(n), (np.arange(n) - 1) % n)), shape=(n, n))
        assert Graph(a).unreachable() == []
        assert Graph(a, pinning=np.eye(n)[n // 2]).unreachable() == []


def test_leader_follower_unreachable_named_sparse():
    # chain 0 -> 1 -> 2 -> 3, agent 2 pinned: 0 and 1 cannot hear the leader
    a = sp.csr_array(([1.0, 1.0, 1.0], ([1, 2, 3], [0, 1, 2])), shape=(4, 4))
    with pytest.raises(GraphError, match=r"^graph: agents \[0, 1\] are not reachable from the leader"):
        Graph(a, pinning=[0, 0, 1, 0])


def test_large_failure_message_is_cut():
    # 10,000 agents, two chains 0 -> ... -> 4999 and 5000 -> ... -> 9999, leaderless: 5000 unreachable
    n = 10_000
    i = np.r_[np.arange(1, 5000), np.arange(5001, n)]
    a = sp.csr_array((np.ones(i.size), (i, i - 1)), shape=(n, n))
    with pytest.raises(GraphError) as e:
        Graph(a)
    assert "agents [5000, 5001, 5002" in str(e.value) and "(5000 in all)" in str(e.value)
    assert len(str(e.value)) < 400
    assert unchecked(a, np.zeros(n)).unreachable() == list(range(5000, n))


def test_reachable_dense_and_sparse():
    a = [[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 0]]
    for adj in (a, sp.csr_array(np.array(a, float))):
        assert reachable(adj, [0]).tolist() == [True, True, True, False]
        assert reachable(adj, [1, 3]).tolist() == [False, True, True, True]
        assert reachable(adj, []).tolist() == [False] * 4


# ----------------------------------------------------------------------------- validation of new inputs

def test_strings_and_booleans_refused_naming_the_entry():
    with pytest.raises(GraphError, match=r"graph\.adjacency: expected a square matrix of numbers, got '1' \(str\) "
                                         r"at \[0, 1\]"):
        Graph([[0, "1"], [True, 0]])
    with pytest.raises(GraphError, match=r"got True \(bool\) at \[1, 0\]"):
        Graph([[0, 1], [True, 0]])
    with pytest.raises(GraphError, match=r"graph\.adjacency: .* got False \(bool\) at \[0, 0\]"):
        Graph(np.array([[False, True], [True, False]]))
    with pytest.raises(GraphError, match=r"graph\.adjacency: .* got None"):
        Graph([[0, None], [1, 0]])
    with pytest.raises(GraphError, match=r"graph\.pinning: expected 2 numbers, got True \(bool\) at \[0\]"):
        Graph([[0, 1], [1, 0]], pinning=[True, 0])


def test_sparse_validation_names_entries():
    def coo(data, r, c, n=3):
        return sp.coo_array((np.array(data, dtype=float), (r, c)), shape=(n, n))
    with pytest.raises(GraphError, match=r"graph\.adjacency: negative weights at \[\[1, 0\], \[2, 1\]\]"):
        Graph(coo([1, -1, -0.5], [0, 1, 2], [2, 0, 1]))
    with pytest.raises(GraphError, match=r"graph\.adjacency: non-finite entries at \[\[2, 1\]\]"):
        Graph(coo([1, 1, np.inf], [0, 1, 2], [2, 0, 1]))
    with pytest.raises(GraphError, match=r"graph\.adjacency: self-loops at agents \[1\]"):
        Graph(coo([1, 1, 2], [0, 1, 1], [2, 0, 1]))
    # an explicit zero on the diagonal is no self-loop
    assert Graph(coo([1, 1, 1, 0], [0, 1, 2, 1], [2, 0, 1, 1])).n_edges == 3
    with pytest.raises(GraphError, match=r"non-empty square N x N matrix, got shape \(2, 3\)"):
        Graph(sp.csr_array((2, 3)))
    with pytest.raises(GraphError, match=r"got a sparse matrix of booleans"):
        Graph(sp.csr_array(np.array([[False, True], [True, False]])))
    with pytest.raises(GraphError, match=r"got a sparse matrix of dtype complex128"):
        Graph(sp.csr_array(np.array([[0, 1j], [1, 0]])))
    with pytest.raises(GraphError, match=r"graph\.pinning: expected 3 numbers \(one per agent\)"):
        Graph(coo([1, 1, 1], [0, 1, 2], [2, 0, 1]), pinning=[1, 0])


# ----------------------------------------------------------------------------- generators

def test_ring_lattice_definition():
    g = ring_lattice(7, k=3, pinned=[2], weight=0.5, gain=2.0)
    assert g.n_agents == 7 and g.n_edges == 21
    indptr, indices, weights = g.neighbors()
    for i in range(7):
        assert indices[indptr[i]:indptr[i + 1]].tolist() == sorted({(i - 1) % 7, (i - 2) % 7, (i - 3) % 7})
    assert set(weights.tolist()) == {0.5}
    assert g.pinning.tolist() == [0, 0, 2.0, 0, 0, 0, 0]
    assert ring_lattice(5, k=4, pinned=[]).n_edges == 20          # complete digraph
    assert ring_lattice(1, pinned=[]).n_edges == 0
    assert ring_lattice(3).adjacency.tolist() == [[0, 0, 1], [1, 0, 0], [0, 1, 0]]   # the paper's leaderless ring


def test_pinned_count_spreads_agents():
    assert np.flatnonzero(ring_lattice(10, pinned=3).pinning).tolist() == [0, 3, 6]   # floor(t 10 / 3)
    assert np.flatnonzero(ring_lattice(10, pinned=10).pinning).tolist() == list(range(10))
    assert ring_lattice(10, pinned=0).leaderless and ring_lattice(10, pinned=[]).leaderless


def test_grid_definition():
    g = grid(3, 4)                                   # bidirectional
    assert g.n_agents == 12 and g.n_edges == 2 * (3 * 3 + 2 * 4)
    indptr, indices, _ = g.neighbors()
    assert indices[indptr[5]:indptr[6]].tolist() == [1, 4, 6, 9]   # agent 5 = (1, 1)
    d = grid(3, 4, directed=True)
    assert d.n_edges == 3 * 3 + 2 * 4
    indptr, indices, _ = d.neighbors()
    assert indices[indptr[5]:indptr[6]].tolist() == [1, 4] and indptr[1] == 0   # agent 0 hears nobody
    assert Graph(d.adjacency).unreachable() == []                  # leaderless: rooted at agent 0
    with pytest.raises(GraphError, match=r"^grid: agents \[0, 1, 2, 3, 4, 8\] are not reachable from the leader"):
        grid(3, 4, directed=True, pinned=[5])
    assert grid(1, 1, pinned=[]).n_edges == 0


def test_line_and_star():
    assert line(4).adjacency.tolist() == [[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]
    assert star(4, pinned=[]).adjacency.tolist() == [[0, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]]
    with pytest.raises(GraphError, match=r"^star: agents \[0, 2, 3\] are not reachable"):
        star(4, pinned=[1])


@settings(max_examples=150, deadline=None)
@given(n=st.integers(1, 40), frac=st.floats(0, 1), seed=st.integers(0, 2 ** 32), data=st.data())
def test_random_digraph_properties(n, frac, seed, data):
    md = frac * (n - 1)
    pinned = data.draw(st.one_of(st.integers(0, n), st.lists(st.integers(0, n - 1), unique=True, max_size=n)))
    g = random_digraph(n, md, seed, pinned=pinned)
    roots = (pinned if isinstance(pinned, int) else len(pinned)) or 1
    assert g.n_agents == n
    assert g.n_edges == max(n - roots, int(np.floor(md * n + 0.5)))
    a = g.adjacency
    assert np.all(np.diag(a) == 0) and set(np.unique(a).tolist()) <= {0.0, 1.0}
    assert reference_unreachable(a, g.pinning) == []                # Assumption 1, independently
    if not isinstance(pinned, int) and pinned:
        # the spanning forest is rooted at the pinned agents: every agent reachable from them
        assert closure(a)[pinned].any(axis=0).all()
    assert g == random_digraph(n, md, seed, pinned=pinned)          # determinism by seed
    assert g.generator == {"generator": "random_digraph", "agents": n, "mean_degree": float(md), "seed": seed,
                           "pinned": pinned, "weight": 1.0, "gain": 1.0}


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 30), k=st.integers(1, 29), seed=st.integers(0, 1000), pinned=st.integers(0, 3))
def test_generators_pass_assumption_1(n, k, seed, pinned):
    k = min(k, max(1, n - 1))
    pinned = min(pinned, n)
    for g in (ring_lattice(n, k, pinned=pinned), random_digraph(n, min(2.0, n - 1), seed, pinned=pinned),
              line(n, pinned=min(pinned, 1)), star(n, pinned=min(pinned, 1))):
        assert reference_unreachable(g.adjacency, g.pinning) == []
    rows = max(1, n // 5)
    assert reference_unreachable(grid(rows, 5, directed=True, pinned=min(pinned, 1)).adjacency,
                                 grid(rows, 5, directed=True, pinned=min(pinned, 1)).pinning) == []


def test_random_digraph_seeds_differ_and_dense_case():
    assert random_digraph(50, 3, 1) != random_digraph(50, 3, 2)
    full = random_digraph(6, 5, 0, pinned=[])
    assert full.n_edges == 30 and np.count_nonzero(full.adjacency) == 30    # complete: the dense branch
    g = random_digraph(10_000, 3.0, 7)
    assert g.n_edges == 30_000 and g.unreachable() == []


def test_generated_graph_equals_its_adjacency():
    g = ring_lattice(5, k=2, pinned=[1])
    h = Graph(g.adjacency, g.pinning)
    assert g == h and h.generator is None and g.generator["generator"] == "ring_lattice"
    assert repr(g) == "ring_lattice(n_agents=5, k=2, pinned=[1], weight=1.0, gain=1.0)"


@pytest.mark.parametrize("call, msg", [
    (lambda: ring_lattice(0), r"^ring_lattice: n_agents = 0: expected an integer in \[1, inf\)"),
    (lambda: ring_lattice(5, k=5), r"^ring_lattice: k = 5: expected an integer in \[1, 4\]"),
    (lambda: ring_lattice(5, pinned=[5]), r"^ring_lattice: pinned = \[5\]: expected a number of pinned agents"),
    (lambda: random_digraph(5, 5, 0), r"^random_digraph: mean_degree = 5: expected a finite number in \[0, 4\]"),
    (lambda: random_digraph(5, 2, -1), r"^random_digraph: seed = -1"),
    (lambda: grid(2, 2, directed=1), r"^grid: directed = 1: expected true or false"),
    (lambda: star(3, weight=0), r"^star: weight = 0: expected a finite number in \(0, inf\)"),
])
def test_generator_argument_errors(call, msg):
    with pytest.raises(GraphError, match=msg):
        call()


# ----------------------------------------------------------------------------- [graph] tables and round trips

def toml_scenario(graph_lines, n, leader=True):
    y = ", ".join(["[1, 0.5]"] * n)
    text = f"steps = 20\n\n[graph]\n{graph_lines}\n\n"
    if leader:
        text += "[leader]\nstarts = [0]\nvalues = [[1, 2]]\n\n"
    return text + f"[plant]\nmodel = \"paper\"\ninitial_output = [{y}]\n"


def test_generator_table_in_a_file_round_trips(tmp_path):
    import rmfac
    p = tmp_path / "s.toml"
    p.write_text(toml_scenario('generator = "random_digraph"\nagents = 300\nmean_degree = 2.5\nseed = 4\n'
                               'pinned = [0, 7]', 300))
    sc = rmfac.load_scenario(p)
    assert sc.graph == random_digraph(300, 2.5, 4, pinned=[0, 7])
    d = sc.to_dict()
    assert d["graph"] == {"generator": "random_digraph", "agents": 300, "mean_degree": 2.5, "seed": 4,
                          "pinned": [0, 7], "weight": 1.0, "gain": 1.0}
    back = rmfac.scenario_from_dict(json.loads(json.dumps(d)))     # as a result's meta stores it
    assert back.graph == sc.graph and back.graph.generator == sc.graph.generator


@pytest.mark.parametrize("lines, expected", [
    ('generator = "ring_lattice"\nagents = 12\nk = 2\npinned = 2\ngain = 0.5', lambda: ring_lattice(12, 2, pinned=2,
                                                                                                    gain=0.5)),
    ('generator = "grid"\nrows = 3\ncols = 4\ndirected = true', lambda: grid(3, 4, directed=True)),
    ('generator = "line"\nagents = 12\nweight = 2.0', lambda: line(12, weight=2.0)),
    ('generator = "star"\nagents = 12', lambda: star(12)),
])
def test_generator_tables(tmp_path, lines, expected):
    import rmfac
    p = tmp_path / "s.toml"
    p.write_text(toml_scenario(lines, 12))
    sc = rmfac.load_scenario(p)
    assert sc.graph == expected()
    assert rmfac.scenario_from_dict(sc.to_dict()).graph == sc.graph


def test_large_user_graph_is_written_as_an_edge_list():
    import rmfac
    n = DENSE_MAX_AGENTS + 50
    rng = np.random.default_rng(0)
    a = sp.random_array((n, n), density=0.02, random_state=rng, format="lil")
    a.setdiag(0)
    for i in range(1, n):
        a[i, i - 1] = 0.75                          # a chain from agent 0
    gr = Graph(a.tocsr(), pinning=np.eye(n)[0] * 2)
    sc = rmfac.Scenario(steps=5, graph=gr, plant=rmfac.PaperPlant(rmfac.PaperPlant.default_weights(n)),
                        initial_output=np.ones((n, 2)), leader=rmfac.Leader([0], [[1, 1]]))
    d = sc.to_dict()["graph"]
    assert set(d) == {"agents", "edges", "pinning"} and d["agents"] == n and len(d["edges"]) == gr.n_edges
    indptr, indices, weights = gr.neighbors()
    assert d["edges"][0] == [0, int(indices[0]), float(weights[0])]
    back = rmfac.scenario_from_dict(json.loads(json.dumps(sc.to_dict()))).graph
    assert back == gr
    assert_allclose(back.adjacency, a.toarray(), rtol=0, atol=0)


def test_small_graph_keeps_the_dense_form():
    import rmfac
    sc = rmfac.paper_scenario("leader-follower")
    assert set(sc.to_dict()["graph"]) == {"adjacency", "pinning"}
    assert rmfac.scenario_from_dict(sc.to_dict()).graph == sc.graph


def test_edges_table_in_a_file(tmp_path):
    import rmfac
    p = tmp_path / "s.toml"
    p.write_text(toml_scenario("agents = 3\nedges = [[1, 0], [2, 1, 0.5], [0, 2, 2]]\npinning = [1, 0, 0]", 3))
    g = rmfac.load_scenario(p).graph
    assert g.adjacency.tolist() == [[0, 0, 2], [1, 0, 0], [0, 0.5, 0]]
    assert g.pinning.tolist() == [1, 0, 0]


@pytest.mark.parametrize("table, msg", [
    ({"generator": "ring"}, r"^graph\.generator = 'ring': expected one of \['ring_lattice', 'random_digraph', "
                            r"'grid', 'line', 'star'\]"),
    ({"generator": 3}, r"^graph\.generator = 3: expected one of"),
    ({"generator": "ring_lattice", "agents": 4, "K": 2},
     r"^graph\.K: unknown key in \[graph\] for generator 'ring_lattice' \(expected one of \['agents', 'gain', "
     r"'generator', 'k', 'pinned', 'weight'\]\)"),
    ({"generator": "ring_lattice", "agents": 4, "seed": 2}, r"^graph\.seed: unknown key in \[graph\]"),
    ({"generator": "ring_lattice", "k": 2}, r"^graph\.agents: required key is missing \(generator 'ring_lattice' "
                                            r"needs \['agents'\]\)"),
    ({"generator": "random_digraph", "agents": 4, "mean_degree": 2},
     r"^graph\.seed: required key is missing \(generator 'random_digraph' needs \['agents', 'mean_degree', 'seed'\]"),
    ({"generator": "ring_lattice", "agents": "10"}, r"^graph\.agents = '10': expected an integer in \[1, inf\)"),
    ({"generator": "ring_lattice", "agents": 10.0}, r"^graph\.agents = 10\.0: expected an integer"),
    ({"generator": "ring_lattice", "agents": True}, r"^graph\.agents = True: expected an integer"),
    ({"generator": "ring_lattice", "agents": 10, "k": 10}, r"^graph\.k = 10: expected an integer in \[1, 9\]"),
    ({"generator": "ring_lattice", "agents": 10, "pinned": [0, 0]}, r"^graph\.pinned = \[0, 0\]: expected a number "
                                                                    r"of pinned agents in \[0, 10\] or a list of "
                                                                    r"distinct agents in 0\.\.9"),
    ({"generator": "ring_lattice", "agents": 10, "pinned": 11}, r"^graph\.pinned = 11: expected"),
    ({"generator": "ring_lattice", "agents": 10, "pinned": "all"}, r"^graph\.pinned = 'all': expected"),
    ({"generator": "ring_lattice", "agents": 10, "weight": -1}, r"^graph\.weight = -1: expected a finite number "
                                                                r"in \(0, inf\)"),
    ({"generator": "ring_lattice", "agents": 10, "gain": "1"}, r"^graph\.gain = '1': expected a finite number"),
    ({"generator": "random_digraph", "agents": 10, "mean_degree": 9.5, "seed": 0},
     r"^graph\.mean_degree = 9\.5: expected a finite number in \[0, 9\]"),
    ({"generator": "random_digraph", "agents": 10, "mean_degree": 2, "seed": 1.5}, r"^graph\.seed = 1\.5"),
    ({"generator": "grid", "rows": 2, "cols": 2, "directed": "yes"}, r"^graph\.directed = 'yes': expected true or "
                                                                     r"false"),
    ({"generator": "grid", "rows": 3, "cols": 2, "directed": True, "pinned": [1]},
     r"^graph: agents \[0, 2, 4\] are not reachable from the leader"),
    ({"generator": "line", "agents": 3, "adjacency": [[0]]}, r"^graph: give one of graph\.adjacency, graph\.edges "
                                                             r"\(with graph\.agents\) or graph\.generator, got "
                                                             r"adjacency and generator"),
    ({"pinning": [0]}, r"^graph\.adjacency: required key is missing"),
    ({"agents": 3}, r"^graph\.edges: required key is missing"),
    ({"edges": [[1, 0]]}, r"^graph\.agents: required key is missing"),
    ({"adjacency": [[0]], "k": 1}, r"^graph\.k: unknown key in \[graph\] \(expected one of \['adjacency', "
                                   r"'pinning'\]\)"),
    ({"agents": 3, "edges": [[1, 0]], "k": 1}, r"^graph\.k: unknown key in \[graph\]"),
    ({"agents": 3, "edges": [[1, 0], [3, 1]]}, r"^graph\.edges\[1\] = \[3, 1\]: expected \[i, j\] or \[i, j, w\] "
                                               r"with agents i, j in 0\.\.2"),
    ({"agents": 3, "edges": [[1, 0, 0]]}, r"^graph\.edges\[0\] = \[1, 0, 0\]: expected"),
    ({"agents": 3, "edges": [[1, 0, True]]}, r"^graph\.edges\[0\] = \[1, 0, True\]: expected"),
    ({"agents": 3, "edges": [[1, 1]]}, r"^graph\.edges\[0\] = \[1, 1\]: a self-loop"),
    ({"agents": 3, "edges": [[1, 0], [2, 1], [1, 0, 2]]}, r"^graph\.edges: edge \[1, 0\] is given twice "
                                                          r"\(entries 0 and 2\)"),
    ({"agents": 3, "edges": "[[1, 0]]"}, r"^graph\.edges = '\[\[1, 0\]\]': expected a list"),
    ({"agents": 3, "edges": [[1, 0], [2, 1]], "pinning": [0, 0, 1]},
     r"^graph: agents \[0, 1\] are not reachable from the leader"),
    ("adjacency", r"^graph: expected a table"),
])
def test_bad_graph_tables(table, msg):
    with pytest.raises(GraphError, match=msg):
        graph_from_dict(table)


def test_bad_generator_table_in_a_file_names_file_and_key(tmp_path):
    import rmfac
    p = tmp_path / "s.toml"
    p.write_text(toml_scenario('generator = "ring_lattice"\nagents = 4\nk = 0', 4))
    with pytest.raises(ScenarioError) as e:
        rmfac.load_scenario(p)
    assert str(e.value) == f"{p}: graph.k = 0: expected an integer in [1, 3]"
