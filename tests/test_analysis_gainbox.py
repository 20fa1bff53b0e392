"""Tests of rmfac.analysis.checks.gainbox: common quadratic Lyapunov certificates for boxes of observer gains."""
import copy

import cvxpy as cp
import numpy as np
import pytest
from numpy.testing import assert_allclose
from rmfac.analysis.checks import gainbox as gb
from rmfac.analysis.checks import observer as ob

INTERIM = [0.14, 0.97, 1.98, 0.53, 0.25, 1.90, 0.64, 0.80]


def numpy_check(box):
    """An independent re-check of a certificate (plain numpy, written out here)."""
    P = box.P
    c = box.margin
    assert_allclose(P, P.T, atol=0)
    assert np.linalg.eigvalsh(P).min() >= 1 - 1e-9 * np.linalg.norm(P, 2)
    worst = np.inf
    for v in range(256):
        g = np.where([(v >> j) & 1 for j in range(8)], box.upper, box.lower)
        R = ob.reduced_map(g)
        S = (1 - c) ** 2 * P - R.T @ P @ R
        worst = min(worst, np.linalg.eigvalsh(0.5 * (S + S.T)).min())
        assert np.abs(np.linalg.eigvals(R)).max() <= 1 - c
    assert worst >= -1e-9 * np.linalg.norm(P, 2)
    return worst


@pytest.fixture(scope="module")
def box():
    return gb.observer_gain_box(INTERIM, margin=0.05, tol=2e-3, samples=100)


def test_certified_box_interim(box):
    assert box.status == "verified" and box.verified and box.reason is None
    numpy_check(box)
    h = box.halfwidth
    assert 0.02 < h < 0.05
    nom = np.array(INTERIM)
    assert_allclose(box.lower, np.maximum(nom - h, ob.PAPER_RANGES[:, 0]), atol=0)
    assert_allclose(box.upper, np.minimum(nom + h, ob.PAPER_RANGES[:, 1]), atol=0)
    assert box.upper[2] == 2.0                                 # l3 clipped to its range (1, 2]
    assert box.contains(INTERIM) and box.contains(box.lower) and box.contains(box.upper)
    assert not box.contains(nom + 2 * h)
    assert box.details["vertex_max_radius"] <= 0.95 and box.details["samples"] == 100
    # the bisection stopped within tol of a failing half-width
    failing = [hh for hh, ok, _ in box.history if not ok]
    assert min(f for f in failing if f > h) - h <= 2e-3 + 1e-15
    assert all(ok for hh, ok, _ in box.history if hh <= h)


def test_certificate_means_contraction_for_time_varying_gains(box):
    # ||x||_P shrinks by at least 1 - c per step even when the gains jump around inside the box
    rng = np.random.default_rng(0)
    P, c = box.P, box.margin
    x = rng.normal(size=3)
    for _ in range(200):
        g = rng.uniform(box.lower, box.upper)
        xn = ob.reduced_map(g) @ x
        assert xn @ P @ xn <= (1 - c) ** 2 * (x @ P @ x) * (1 + 1e-9)
        x = xn


def test_vertices_rectangle(box):
    r = box.vertices("l1", 2)
    assert r.shape == (5, 2)
    assert_allclose(r[0], r[4], atol=0)
    assert_allclose(r.min(axis=0), [box.lower[0], box.lower[2]], atol=0)
    assert_allclose(r.max(axis=0), [box.upper[0], box.upper[2]], atol=0)
    assert_allclose(box.vertices(0, "l3"), r, atol=0)
    with pytest.raises(ValueError, match="gain index"):
        box.vertices(8, 0)
    with pytest.raises(ValueError, match="gain name"):
        box.vertices("l9", 0)
    V = box.vertex_gains()
    assert V.shape == (256, 8) and len({tuple(v) for v in V}) == 256


def test_verify_detects_tampered_P(box):
    t = copy.deepcopy(box)
    t.P = np.eye(3)
    assert not t.verify(samples=10)
    assert t.status == "unverified" and not t.verified and "not PSD at vertex" in t.reason
    t.P = box.P.copy()
    t.P[0, 1] += 1e-3
    assert not t.verify(samples=10)
    assert "not symmetric" in t.reason
    t.P = 0.5 * box.P
    assert not t.verify(samples=10)
    assert "P >= I fails" in t.reason
    t.P = np.full((3, 3), np.nan)
    assert not t.verify(samples=10) and "finite" in t.reason
    t.P = box.P.copy()
    assert t.verify(samples=10) and t.status == "verified" and t.reason is None
    # a box enlarged after the fact is caught too
    t.lower, t.upper = box.lower - 0.2, box.upper + 0.2
    assert not t.verify(samples=10)
    assert box.verified                                   # the original is untouched


def test_bad_nominal_reduced_radius():
    bad = [0.14, 0.97, 0.0, 0.53, 0.25, 0.0, 0.64, 0.80]     # l3 = l6 = 0
    assert ob.reduced_spectral_radius(bad) >= 1
    res = gb.observer_gain_box(bad, margin=0.05, domain=None)
    assert res.status == "infeasible" and not res.verified
    assert "reduced spectral radius" in res.reason and ">= 1 - margin = 0.95" in res.reason
    assert res.P is None and res.lower is None and res.halfwidth is None
    assert not res.contains(bad)
    assert not res.verify() and res.status == "infeasible"
    with pytest.raises(ValueError, match="no vertices"):
        res.vertices(0, 1)
    # with the paper's domain the nominal is rejected first, naming the gains
    res = gb.observer_gain_box(bad, margin=0.05)
    assert res.status == "infeasible"
    assert "outside the allowed domain" in res.reason and "l3 = 0" in res.reason and "l6 = 0" in res.reason


def test_margin_too_large_for_nominal():
    rho = ob.reduced_spectral_radius(INTERIM)                 # 0.424
    res = gb.observer_gain_box(INTERIM, margin=1 - rho + 0.01)
    assert res.status == "infeasible" and "reduced spectral radius 0.42" in res.reason


def test_relative_box_and_no_domain():
    res = gb.observer_gain_box(INTERIM, margin=0.3, rel=True, max_halfwidth=0.02, tol=5e-3, domain=None,
                               samples=20)
    assert res.status == "verified"
    numpy_check(res)
    h = res.halfwidth
    nom = np.array(INTERIM)
    assert_allclose(res.lower, nom * (1 - h), atol=1e-15)
    assert_allclose(res.upper, nom * (1 + h), atol=1e-15)      # no clipping: l3 may exceed 2


def test_whole_range_when_max_halfwidth_is_feasible():
    res = gb.observer_gain_box(INTERIM, margin=0.3, max_halfwidth=0.001, samples=10)
    assert res.status == "verified" and res.halfwidth == 0.001
    assert len(res.history) == 2                              # h = 0 and h = max, no bisection
    numpy_check(res)


def test_solver_failure_is_an_exception(monkeypatch):
    def boom(self, *a, **k):
        raise cp.error.SolverError("simulated crash")
    monkeypatch.setattr(cp.Problem, "solve", boom)
    with pytest.raises(gb.SolverFailure, match="simulated crash"):
        gb.observer_gain_box(INTERIM, margin=0.05, max_halfwidth=0.01)


def test_validation():
    with pytest.raises(ValueError, match="margin"):
        gb.observer_gain_box(INTERIM, margin=1.0)
    with pytest.raises(ValueError, match="margin"):
        gb.observer_gain_box(INTERIM, margin=-0.1)
    with pytest.raises(ValueError, match="tol"):
        gb.observer_gain_box(INTERIM, tol=0)
    with pytest.raises(ValueError, match="nominal"):
        gb.observer_gain_box(INTERIM[:7])
    with pytest.raises(ValueError, match="domain"):
        gb.observer_gain_box(INTERIM, domain="theorem")
    with pytest.raises(ValueError, match="domain"):
        gb.observer_gain_box(INTERIM, domain=np.zeros((8, 3)))
    with pytest.raises(ValueError, match="max_halfwidth"):
        gb.observer_gain_box(INTERIM, max_halfwidth=-1)
    with pytest.raises(TypeError):
        gb.observer_gain_box(INTERIM, margins=0.1)


def test_box_vertices_order():
    V = gb.box_vertices(np.zeros(8), np.arange(1.0, 9.0))
    assert_allclose(V[0], 0, atol=0)
    assert_allclose(V[1], [1, 0, 0, 0, 0, 0, 0, 0], atol=0)
    assert_allclose(V[255], np.arange(1.0, 9.0), atol=0)
    # multi-affinity: R at an interior point is the multilinear interpolation of the vertex matrices
    rng = np.random.default_rng(1)
    lo, hi = rng.uniform(0, 1, 8), rng.uniform(1, 2, 8)
    t = rng.uniform(size=8)
    weights = np.prod(np.where(gb._MASKS, t, 1 - t), axis=1)
    assert_allclose(weights.sum(), 1.0)
    Rv = np.array([ob.reduced_map(v) for v in gb.box_vertices(lo, hi)])
    assert_allclose(np.tensordot(weights, Rv, axes=1), ob.reduced_map(lo + t * (hi - lo)), atol=1e-13)


def test_chebyshev_center_is_inside_the_certified_box():
    from rmfac.analysis import observer_gain_box

    from rmfac.model.scenario import PAPER_L

    box = observer_gain_box(PAPER_L, margin=0.05)
    c = box.chebyshev_center
    np.testing.assert_allclose(c, (np.asarray(box.lower) + np.asarray(box.upper)) / 2, rtol=0, atol=0)
    assert box.contains(c)
    bad = observer_gain_box([0.14, 0.97, 0.0, 0.53, 0.25, 0.0, 0.64, 0.80], domain=None)
    assert bad.status == "infeasible" and bad.chebyshev_center is None


@pytest.mark.parametrize("solver_status, want", [(cp.INFEASIBLE_INACCURATE, "inaccurate"),
                                                 (cp.INFEASIBLE, "infeasible")])
def test_an_inaccurate_infeasibility_is_not_called_proved(monkeypatch, solver_status, want):
    """A solver that finds the LMI at h = 0 infeasible only to low accuracy: status "inaccurate", not
    "infeasible" (which the vocabulary reserves for proved emptiness)."""
    from rmfac.analysis.verdicts import STATUSES

    sdp = gb._sdp()
    monkeypatch.setattr(sdp, "solve", lambda Rv, c: (solver_status, None))
    res = gb.observer_gain_box(INTERIM, margin=0.05)
    assert res.status == want and want in STATUSES
    assert f"LMI infeasible (solver status {solver_status})" in res.reason
