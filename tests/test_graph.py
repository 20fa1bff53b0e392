"""Graph: Laplacian, Assumption 1 and validation (ALGORITHM.md "Graph")."""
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
