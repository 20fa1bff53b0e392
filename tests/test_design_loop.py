"""The min-max loop of the design (rmfac.analysis.robust.loop.minmax), on problems without the engine:
a saddle derived by hand, a scalar linear loop whose worst bounded bias and best gain have a closed
form, and scripted searches that check the archive, the batched evaluations and the stopping rule."""
import math

import numpy as np
import pytest
from rmfac.analysis.robust.loop import minmax

# ----------------------------------------------------------------------------- a saddle, by hand
#
# J(u, a) = (u1 - 0.3)^2 + 2 (u2 - 0.6)^2 + (u1 - 0.3)(a - 0.5) - (a - 0.5)^2, a in [0, 1].
# dJ/da = (u1 - 0.3) - 2 (a - 0.5) = 0  ->  a*(u) = 0.5 + (u1 - 0.3) / 2 (inside [0, 1] for u in [0, 1]^2),
# W(u) = J(u, a*(u)) = 1.25 (u1 - 0.3)^2 + 2 (u2 - 0.6)^2: the saddle point u = (0.3, 0.6), a = 0.5, W = 0.


def saddle_J(U, A):
    U = np.asarray(U, dtype=float)
    a = np.asarray(A, dtype=float)[None, :]
    d1, d2 = U[:, :1] - 0.3, U[:, 1:2] - 0.6
    return d1 ** 2 + 2 * d2 ** 2 + d1 * (a - 0.5) - (a - 0.5) ** 2


def saddle_W(u):
    return 1.25 * (u[0] - 0.3) ** 2 + 2 * (u[1] - 0.6) ** 2


def test_the_saddle_point_derived_by_hand():
    def search(u, archive, row, rnd, left):
        # a crude inner search: the best of a grid of 101 attacks (its cost counted)
        grid = np.linspace(0.0, 1.0, 101)
        v = saddle_J([u], grid)[0]
        return float(grid[np.argmax(v)]), float(v.max()), 101

    run = minmax(saddle_J, search, [0.9, 0.1], archive=[0.0], evaluations=6000, seed=3, patience=3)
    u = run.incumbent
    assert abs(u[0] - 0.3) < 0.03 and abs(u[1] - 0.6) < 0.03, u
    assert saddle_W(u) < 2e-3
    # the reported worst case is the worst over the archive: a lower bound of W, not above it
    assert run.worst <= saddle_W(u) + 1e-12
    assert run.worst == max(run.row)
    assert run.stopped == "stalled" and run.evaluations <= 6000


# ----------------------------------------------------------------------------- a scalar linear loop
#
# y(k+1) = A y(k) + u(k), u(k) = -g (y(k) + delta(k)), y(0) = 0, |delta(k)| <= D, n steps; J = |y(n)|.
# y(n) = -g sum_k (A - g)^(n-1-k) delta(k), so the worst bias is delta(k) = -D sign((A - g)^(n-1-k))
# (g > 0) and W(g) = D g sum_j |A - g|^j. For A > 1, on A - 1 < g < A + 1: W falls on g < A and rises
# on g > A, with W(A) = A D (deadbeat: y(k+1) = -A delta(k)). The best gain is g = A.

A_PLANT, D_BIAS, STEPS = 1.5, 0.2, 20
G_LO, G_HI = 0.6, 2.4          # the unit box maps linearly onto [G_LO, G_HI]


def gain(u):
    return G_LO + (G_HI - G_LO) * float(u[0])


def simulate_linear(g, delta):
    y = 0.0
    for d in delta:
        y = A_PLANT * y - g * (y + d)
    return abs(y)


def linear_evaluate(U, attacks):
    return np.array([[simulate_linear(gain(u), a) for a in attacks] for u in np.asarray(U)])


def linear_W(g):
    return D_BIAS * g * sum(abs(A_PLANT - g) ** j for j in range(STEPS))


def linear_search(u, archive, row, rnd, left):
    g = gain(u)
    delta = tuple(-D_BIAS * math.copysign(1.0, (A_PLANT - g) ** (STEPS - 1 - k)) for k in range(STEPS))
    return delta, simulate_linear(g, delta), 1


def test_the_scalar_linear_loop_finds_the_closed_form_gain():
    assert linear_W(A_PLANT) == pytest.approx(A_PLANT * D_BIAS, rel=1e-12)
    # the closed-form worst bias is worst: no random bounded bias does better (a check of the derivation)
    rng = np.random.default_rng(0)
    for g in (0.9, 1.5, 2.1):
        _, w, _ = linear_search([(g - G_LO) / (G_HI - G_LO)], [], [], 0, 1)
        assert w == pytest.approx(linear_W(g), rel=1e-9)
        assert all(simulate_linear(g, rng.uniform(-D_BIAS, D_BIAS, STEPS)) <= w + 1e-12 for _ in range(200))
    null = (0.0,) * STEPS
    run = minmax(linear_evaluate, linear_search, [0.95], archive=[null], evaluations=3000, seed=2, patience=3)
    g = gain(run.incumbent)
    assert abs(g - A_PLANT) < 0.02, g
    assert linear_W(g) <= 1.05 * A_PLANT * D_BIAS
    assert run.worst <= linear_W(g) + 1e-12
    # the first incumbent (g = 2.31) was far worse: the loop found the bias of every gain it tried
    assert run.history[1][1] == pytest.approx(linear_W(gain([0.95])), rel=1e-9)


# ----------------------------------------------------------------------------- the mechanics, scripted

class Scripted:
    """A problem J(u, a) = a (1 + u1): an attack is its strength; minimising drives u1 to 0. The search
    returns the strengths of ``script`` in turn (cost ``cost`` each) and records what it was given."""

    def __init__(self, script, cost=10):
        self.script, self.cost = list(script), cost
        self.calls, self.searches = [], []

    def evaluate(self, U, attacks):
        U = np.asarray(U, dtype=float)
        self.calls.append((U.shape, list(attacks)))
        return np.asarray(attacks, dtype=float)[None, :] * (1 + U[:, :1])

    def search(self, u, archive, row, rnd, left):
        self.searches.append({"u": np.array(u), "archive": list(archive), "row": np.array(row), "round": rnd,
                              "left": left})
        a = self.script[min(rnd, len(self.script) - 1)]
        return a, float(a * (1 + u[0])), self.cost


def test_every_candidate_against_the_whole_archive_in_one_call():
    p = Scripted([2.0, 3.0, 3.0, 3.0])
    run = minmax(p.evaluate, p.search, [0.5], archive=[0.0, 1.0], evaluations=400, population=6, generations=2,
                 patience=2, seed=0)
    assert p.calls[0][0] == (1, 1) and p.calls[0][1] == [0.0, 1.0]     # the first incumbent
    archives = []
    for s in p.searches:
        archives.append(list(s["archive"]))
    for shape, attacks in p.calls[1:]:
        assert shape == (6, 1)                                          # one population per call
        assert attacks in [run.archive[:k] for k in range(2, len(run.archive) + 1)]
    # the candidates' values are their worst over the archive of their time, and recorded
    for c in run.candidates:
        assert c["worst"] == max(c["row"]) and len(c["row"]) >= 2
    # the evaluations: candidates x attacks of every call plus the searches' cost
    spent = sum(shape[0] * len(att) for shape, att in p.calls) + p.cost * len(p.searches)
    assert run.evaluations == spent <= 400


def test_found_attacks_join_the_archive_only_when_they_beat_it():
    p = Scripted([2.0, 1.5, 5.0, 0.1, 0.1])
    run = minmax(p.evaluate, p.search, [0.0], archive=[0.0, 1.0], evaluations=10_000, population=4, generations=1,
                 patience=2, seed=0, sigma0=1e-6)
    added = [r["added"] for r in run.rounds]
    assert run.archive[:2] == [0.0, 1.0]
    # round 0: 2.0 beats 1.0 (joins); round 1: 1.5 does not beat 2.0; round 2: 5.0 joins; then 0.1 twice
    assert added == [True, False, True, False, False]
    assert run.archive == [0.0, 1.0, 2.0, 5.0]
    assert [r["raised"] for r in run.rounds] == [True, False, True, False, False]
    assert run.stopped == "stalled"                         # two fresh searches in a row raised nothing
    # the incumbent's row over the archive: the search's value on it for a found attack (not re-evaluated)
    assert len(run.row) == len(run.archive)
    assert run.worst == pytest.approx(5.0 * (1 + run.incumbent[0]))
    # every search ran on the incumbent of its time, with its row over the archive
    for s in p.searches:
        assert len(s["row"]) == len(s["archive"])


def test_reference_attacks_are_evaluated_but_not_counted():
    p = Scripted([0.5])
    run = minmax(p.evaluate, p.search, [0.2], archive=[0.0, 100.0], counted=[True, False], evaluations=200,
                 population=4, generations=1, patience=1, seed=0)
    assert run.counted[:2] == [True, False]
    assert run.row[1] == pytest.approx(100.0 * (1 + run.incumbent[0]))   # evaluated
    assert run.worst < 100.0                                               # not counted
    assert run.rounds[0]["added"] and run.counted[2]


def test_the_stopping_rule_and_the_evaluation_budget():
    # every fresh search raises the worst case by 50 %: never stalls, stops on the evaluations
    p = Scripted([1.5 ** k for k in range(1, 60)], cost=7)
    run = minmax(p.evaluate, p.search, [0.3], archive=[1.0], evaluations=300, population=5, generations=3,
                 patience=2, tol=0.01, seed=1)
    assert run.stopped == "evaluations" and run.evaluations <= 300
    assert all(r["raised"] for r in run.rounds)
    assert all(s["left"] == 300 - before for s, before in zip(p.searches, _spent_before_searches(run, p)))
    # a rise below tol does not count as raising: two of them in a row stop the loop
    q = Scripted([1.005, 1.009, 1.012, 2.0], cost=1)
    r2 = minmax(q.evaluate, q.search, [0.0], archive=[1.0], evaluations=10_000, population=4, generations=1,
                patience=2, tol=0.01, seed=0, sigma0=1e-6)
    assert [(r["added"], r["raised"]) for r in r2.rounds] == [(True, False), (True, False)]
    assert r2.stopped == "stalled" and len(r2.rounds) == 2 and r2.archive == [1.0, 1.005, 1.009]
    with pytest.raises(ValueError, match="archive: expected at least one initial attack"):
        minmax(q.evaluate, q.search, [0.0], archive=[], evaluations=10)


def _spent_before_searches(run, p):
    """The evaluations spent before each search: from the rounds' records (spent after it minus its cost)."""
    return [r["evaluations"] - p.cost for r in run.rounds]


# ----------------------------------------------------------------------------- the limit on the own column
#
# The saddle above with a reference column "own" (evaluated, not counted): own(u) = 1 + (0.9 - u1). From
# x0 = (0.9, 0.1), own(x0) = 1; with slack 0.3 a candidate is within the limit when own(u) <= 1.3, i.e.
# u1 >= 0.6. W rises as u1 leaves 0.3, so the constrained optimum is u = (0.6, 0.6), W = 1.25 * 0.3^2 = 0.1125.

def saddle_with_own(U, A):
    U = np.asarray(U, dtype=float)
    out = np.empty((len(U), len(A)))
    for j, a in enumerate(A):
        out[:, j] = 1 + (0.9 - U[:, 0]) if a == "own" else saddle_J(U, [a])[:, 0]
    return out


def test_the_limit_keeps_the_own_column_within_its_slack():
    def search(u, archive, row, rnd, left):
        grid = np.linspace(0.0, 1.0, 101)
        v = saddle_J([u], grid)[0]
        return float(grid[np.argmax(v)]), float(v.max()), 101

    run = minmax(saddle_with_own, search, [0.9, 0.1], archive=[0.0, "own"], counted=[True, False], evaluations=8000,
                 seed=3, patience=3, limit=(1, 0.3))
    assert run.bound == pytest.approx(1.3, rel=1e-12)
    u = run.incumbent
    assert 1 + (0.9 - u[0]) <= 1.3 + 1e-12                       # within the limit
    assert abs(u[0] - 0.6) < 0.02 and abs(u[1] - 0.6) < 0.03, u
    assert saddle_W(u) == pytest.approx(0.1125, abs=0.01)
    # candidates outside the limit were evaluated (the search explored them) and marked
    assert any(not c["within"] for c in run.candidates) and run.candidates[0]["within"]
    for c in run.candidates:
        assert c["within"] == (c["row"][1] <= 1.3)
    # without the limit the same problem goes to the saddle (0.3, 0.6)
    free = minmax(saddle_with_own, search, [0.9, 0.1], archive=[0.0, "own"], counted=[True, False],
                  evaluations=8000, seed=3, patience=3)
    assert abs(free.incumbent[0] - 0.3) < 0.03 and free.bound == math.inf
    with pytest.raises(ValueError, match=r"^limit: column 5 is not an initial archive attack"):
        minmax(saddle_with_own, search, [0.9, 0.1], archive=[0.0, "own"], evaluations=10, limit=(5, 0.1))


def test_the_searches_get_more_effort_before_the_loop_stops():
    # an attack's strength is what its search could spend: 10 evaluations find 1.0, 20 find 2.0, 40 find 4.0
    sizes = []

    def search(u, archive, row, rnd, size):
        sizes.append(size)
        return size / 10, size / 10 * (1 + u[0]), size

    p = Scripted([0.0])
    run = minmax(p.evaluate, search, [0.0], archive=[1.0], evaluations=10_000, inner=10, levels=(1, 2, 4),
                 population=4, generations=1, patience=1, seed=0, sigma0=1e-6)
    # level 1 stalls at once (1.0 does not beat 1.0); level 2 raises once then stalls; level 4 the same, then stop
    assert sizes == [10, 20, 20, 40, 40] and [r["size"] for r in run.rounds] == sizes
    assert [r["added"] for r in run.rounds] == [False, True, False, True, False]
    assert run.archive == [1.0, 2.0, 4.0] and run.stopped == "stalled"
    # a search is cut to what remains of the evaluations: 1 (the first incumbent) + 10 + 4 (a generation) spent,
    # so the level-4 search gets 10, not 40
    sizes.clear()
    run = minmax(p.evaluate, search, [0.0], archive=[1.0], evaluations=25, inner=10, levels=(1, 4), patience=1,
                 population=4, generations=1, seed=0, sigma0=1e-6)
    assert sizes == [10, 10] and run.evaluations == 25
    with pytest.raises(ValueError, match=r"^levels: got \[0\], expected at least one effort >= 1"):
        minmax(p.evaluate, search, [0.0], archive=[1.0], evaluations=25, levels=(0,))


def test_a_loop_without_the_first_search_begins_with_generations():
    # a restart of the design: the archive already holds what a search on x0 would find
    p = Scripted([3.0])
    run = minmax(p.evaluate, p.search, [0.5], archive=[0.0, 2.0], evaluations=200, population=4, generations=3,
                 patience=1, seed=0, first_search=False)
    # before the first search: the first incumbent and three generations of four, each against the archive of 2
    assert [shape for shape, _ in p.calls[:4]] == [(1, 1), (4, 1), (4, 1), (4, 1)]
    assert p.searches and p.searches[0]["round"] == 1
    assert run.rounds[0]["round"] == 1 and run.rounds[0]["evaluations"] == 1 * 2 + 3 * 4 * 2 + p.cost
    # with the first search (the default), the search comes before any generation
    q = Scripted([3.0])
    minmax(q.evaluate, q.search, [0.5], archive=[0.0, 2.0], evaluations=200, population=4, generations=3,
           patience=1, seed=0)
    assert len(q.calls) >= 1 and q.searches[0]["round"] == 0 and len(q.calls[0][0]) == 2 and q.calls[1][1][-1] == 3.0
