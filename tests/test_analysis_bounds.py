"""rmfac.analysis.checks.bounds: the ultimate-bound estimate of the paper's final set (eq16-eq22)."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from rmfac.analysis.checks.bounds import bound_estimate, gamma_matrices

import rmfac

TOL = {"rtol": 0, "atol": 1e-12}


def hand_result(l3=1.5, matrix_norm="2", diverged_at=None):
    """Two agents, n = m = 2, T = 3 steps, arrays chosen so that every figure is computable by hand.

    agent 0: Phi = diag(-1, -2) (2-norm 2), chit = (1,0), (0.5,0), (0.2,0); chih = 0, (0.2,0), (0.3,0.1)
    agent 1: Phi = [[1, 0], [0, 0]] (rank 1: gamma has eigenvalue 1), chit = chih = 0
    """
    T, N, n = 3, 2, 2
    chit = np.zeros((T, N, n))
    chit[:, 0, 0] = [1.0, 0.5, 0.2]
    chih = np.zeros((T, N, n))
    chih[1, 0] = [0.2, 0.0]
    chih[2, 0] = [0.3, 0.1]
    phi = np.zeros((T, N, n, n))
    phi[:, 0] = np.diag([-1.0, -2.0])
    phi[:, 1] = [[1.0, 0.0], [0.0, 0.0]]
    xi = np.zeros((T, N, n))
    xi[:, 0, 1] = [3.0, 2.0, 1.0]
    arrays = {"chi": chih + chit, "chi_hat": chih, "chi_tilde": chit, "phi_hat": phi, "xi": xi}
    ctrl = {"scheme": "resilient", "eta": 0.1, "mu": 1.0, "l": [0.1, 0.2, l3, 0.5, 0.5, 1.5, 0.5, 0.5],
            "matrix_norm": matrix_norm, "u_init": np.zeros((N, n)).tolist()}
    meta = {"scenario": {"controller": ctrl}, "engine": "hand", "diverged_at": diverged_at}
    return rmfac.Result(arrays, meta)


def test_gamma_by_hand():
    # Phi = diag(1, 2): 2-norm^2 = 4 -> gamma = I - 0.1 diag(1, 4)/5; Frobenius^2 = 5 -> I - 0.1 diag(1, 4)/6
    assert_allclose(gamma_matrices(np.diag([1.0, 2.0]), 0.1, 1.0), np.diag([0.98, 0.92]), **TOL)
    assert_allclose(gamma_matrices(np.diag([1.0, 2.0]), 0.1, 1.0, "fro"), np.diag([1 - 0.1 / 6, 1 - 0.4 / 6]), **TOL)
    # n > m: Phi Phi^T (2x2) has rank 1, so gamma has eigenvalue 1
    g = gamma_matrices([[1.0], [1.0]], 0.1, 1.0)
    assert_allclose(np.sort(np.linalg.eigvalsh(g)), [1 - 0.1 * 2 / 3, 1.0], **TOL)
    with pytest.raises(ValueError, match="matrix_norm"):
        gamma_matrices(np.eye(2), 0.1, 1.0, "1")


def test_hand_result_full_window():
    est = bound_estimate(hand_result(), tail=0.5)
    f = est.full
    assert est.steps == 3 and est.tail_start == 1 and f.window == (0, 2)
    assert f.contraction == 0.5                                   # |1 - 1.5|
    # forcing of eq16: chit(1) - (1 - l3) chit(0) = 0.5 + 0.5 = 1; chit(2) + 0.5 chit(1) = 0.45
    assert_allclose(f.psi1, [1.0, 0.0], **TOL)
    assert f.psi1_at[0] == 0
    # omega: chih(1) - gamma chih(0) = (0.2, 0); chih(2) - gamma chih(1) = (0.3 - 0.98 * 0.2, 0.1)
    assert_allclose(f.varpi, [0.2, 0.0], **TOL)
    assert_allclose(est.tail_window.varpi, [np.hypot(0.3 - 0.196, 0.1), 0.0], **TOL)
    assert_allclose(est.tail_window.psi1, [0.45, 0.0], **TOL)
    # gamma_0 = diag(0.98, 0.92); gamma_1 = diag(1 - 0.1/2, 1): eps2 = 0.98 and 1
    assert_allclose(f.eps2, [0.98, 1.0], **TOL)
    assert_allclose(f.gamma_norm, f.eps2, **TOL)
    # Upsilon_0 = 1/(1 - 0.5) + 0.2/(1 - 0.98) = 2 + 10
    assert_allclose(f.upsilon_tilde, [2.0, 0.0], **TOL)
    assert_allclose(f.upsilon_hat[0], 10.0, rtol=1e-12)
    assert f.upsilon_hat[1] == math.inf and f.upsilon[1] == math.inf
    assert_allclose(f.upsilon[0], 12.0, rtol=1e-12)
    assert f.overall == math.inf
    assert any("agent 1: eps2" in r for r in f.reasons)
    # tail (k >= 1) sups: chi(1) = (0.7, 0), chi(2) = (0.5, 0.1)
    assert_allclose(est.tail_sup_chi, [0.7, 0.0], **TOL)
    assert_allclose(est.tail_sup_chi_hat, [np.hypot(0.3, 0.1), 0.0], **TOL)
    assert_allclose(est.tail_sup_chi_tilde, [0.5, 0.0], **TOL)
    assert_allclose(est.tail_sup_xi, [2.0, 0.0], **TOL)
    assert est.within.tolist() == [True, True] and est.within_xi.tolist() == [True, True]
    # no observer side arrays: the closed-form residuals are not computed
    assert math.isnan(est.eq16_residual) and math.isnan(est.eq18_residual)
    s = est.summary()
    assert s["upsilon"] == math.inf and s["psi1"] == 1.0 and s["within"] is True


def test_hand_result_frobenius_and_tail_window():
    est = bound_estimate(hand_result(matrix_norm="fro"), tail=0.5)
    # Frobenius^2 = 5: gamma_0 = diag(1 - 1/60, 1 - 4/60), eps2 = 59/60, Upsilon_hat = 0.2 * 60
    assert_allclose(est.full.eps2[0], 59 / 60, **TOL)
    assert_allclose(est.full.upsilon_hat[0], 12.0, rtol=1e-12)
    # tail window k in [1, 2): psi1 = 0.45, Upsilon_tilde = 0.9
    assert est.tail_window.window == (1, 2)
    assert_allclose(est.tail_window.upsilon_tilde[0], 0.9, rtol=1e-12)
    assert any("Frobenius" in n for n in est.notes)


def test_no_contraction_gives_inf_with_reason():
    est = bound_estimate(hand_result(l3=2.0), tail=0.5)
    assert est.full.contraction == 1.0
    assert (est.full.upsilon_tilde == math.inf).all()
    assert any("|1 - l3| = 1 >= 1" in r for r in est.full.reasons)
    assert not np.isfinite(est.recursion_bound).any()
    # l3 = 0.5 (below 1): no sign issue, factor 0.5
    est = bound_estimate(hand_result(l3=0.5), tail=0.5)
    assert est.full.contraction == 0.5
    # forcing: chit(1) - 0.5 chit(0) = 0, chit(2) - 0.5 chit(1) = -0.05
    assert_allclose(est.full.psi1[0], 0.05, atol=1e-12)


def test_refuses_baselines_and_bad_input():
    res = rmfac.simulate(rmfac.paper_scenario("leaderless", scheme="mfac", steps=20), engine="batch")
    with pytest.raises(ValueError, match="resilient scheme"):
        bound_estimate(res)
    with pytest.raises(ValueError, match="diverged at step 2"):
        bound_estimate(hand_result(diverged_at=2))
    with pytest.raises(ValueError, match="tail"):
        bound_estimate(hand_result(), tail=1.0)
    with pytest.raises(ValueError, match="tail"):
        bound_estimate(hand_result(), tail=0)
    with pytest.raises(TypeError, match="rmfac.Result"):
        bound_estimate({"chi": 1})
    r = hand_result()
    short = rmfac.Result({k: v[:2] for k, v in r.arrays.items()}, r.meta)
    with pytest.raises(ValueError, match="at least 3 steps"):
        bound_estimate(short)
    with pytest.raises(TypeError):
        bound_estimate(r, tail=0.5, window=3)


@pytest.fixture(scope="module")
def short_run():
    return rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=300), engine="batch")


def test_real_run_forcing_matches_closed_forms(short_run):
    est = bound_estimate(short_run)
    # the recursions are exact consequences of docs/algorithm.rst steps 7-9 (eq16, and eq18 with theta-hat)
    assert est.eq16_residual < 1e-10
    assert est.eq18_residual < 1e-10
    assert est.radius_norm_gap < 1e-12                      # gamma symmetric: ||gamma||_2 = s(gamma)
    assert est.sup_theta_hat > 0.1                          # the term the paper's omega leaves out is not small


def test_real_run_oracle_loop(short_run):
    """psi1, varpi, eps2 recomputed with plain loops, one agent and step at a time."""
    r = short_run
    c = r.meta["scenario"]["controller"]
    l3 = c["l"][2]
    T, N, n = r.chi.shape
    est = bound_estimate(r)
    for i in range(N):
        psi = max(np.linalg.norm(r.chi_tilde[k + 1, i] - (1 - l3) * r.chi_tilde[k, i]) for k in range(T - 1))
        var, eps = 0.0, 0.0
        for k in range(T - 1):
            P = r.phi_hat[k, i]
            G = np.eye(n) - c["eta"] * P @ P.T / (c["mu"] + np.linalg.norm(P, 2) ** 2)
            var = max(var, np.linalg.norm(r.chi_hat[k + 1, i] - G @ r.chi_hat[k, i]))
            eps = max(eps, max(abs(np.linalg.eigvals(G))))
        assert_allclose([est.full.psi1[i], est.full.varpi[i], est.full.eps2[i]], [psi, var, eps], rtol=1e-12)
    assert_allclose(np.max(est.tail_sup_chi_tilde), r.metric_values()["tail_max_chit"], rtol=1e-12)
    assert np.max(est.full.eps2) <= r.metrics["max_gamma_radius"] + 1e-15


def test_real_run_estimate_covers_tail(short_run):
    est = bound_estimate(short_run)
    f = est.full
    # with the default gains both factors are < 1, so the full-run estimate must hold
    assert f.contraction < 1 and (f.eps2 < 1).all() and not f.reasons
    assert np.isfinite(f.upsilon).all()
    assert est.within.all()
    # what the recursions guarantee over the tail (transient included) always covers it
    assert (est.tail_sup_chi <= est.recursion_bound * (1 + 1e-12)).all()
    # eps2 > 1 - eta whatever Phi is (eigenvalues of gamma lie in (1 - eta, 1])
    assert (f.eps2 > 1 - 0.1).all()
    # tail-window sups are no larger than full-run sups
    assert (est.tail_window.psi1 <= f.psi1).all() and (est.tail_window.upsilon <= f.upsilon).all()
    l3 = short_run.meta["scenario"]["controller"]["l"][2]
    assert any(f"|1 - l3| = {abs(1 - l3):.4g}" in n for n in est.notes)
    assert any("problem statement asks" in n for n in est.notes)


@pytest.mark.slow
def test_paper_leader_follower_run():
    """The paper's leader-follower run (1500 steps): the estimate holds, and is very conservative."""
    res = rmfac.simulate(rmfac.paper_scenario("leader-follower"), engine="batch")
    est = bound_estimate(res)
    s = est.summary()
    assert s["within"] and s["within_tail"] and s["within_xi"]
    # conservative by orders of magnitude (the factor 1/(1 - 0.98) = 50 alone)
    assert s["upsilon"] > 100 * s["tail_sup_chi"]
    # the largest forcing of eq16 comes with the leader switch at k = 500 for the pinned agents 0 and 3
    assert {int(est.full.psi1_at[0]), int(est.full.psi1_at[3])} <= {499, 500, 501}
    assert est.eq16_residual < 1e-10 and est.eq18_residual < 1e-10
