"""Tests of rmfac.analysis.checks.ppjm: eq13-eq14 one-step and windowed contraction factors."""
import numpy as np
import pytest
from numpy.testing import assert_allclose
from rmfac.analysis.checks.ppjm import increments, ppjm_contraction, ppjm_matrices, regressors, window_factor

import rmfac


def test_one_step_factor_is_one_for_m_ge_2():
    rng = np.random.default_rng(0)
    for m in (2, 3):
        du = rng.normal(size=(30, 2, m))
        pc = ppjm_contraction(du, window=1, rho=0.7, lam=0.3)
        f = pc.one_step[1:]
        assert_allclose(f, 1.0, rtol=0, atol=1e-12)
        assert_allclose(pc.factor, pc.one_step, atol=0)
        assert pc.fraction_contracting == 0.0
        assert any("rank 1" in n for n in pc.notes)
        # ... while the eigenvalue along v is 1 - rho |v|^2/(lambda + |v|^2) < 1
        v = du[0, 0]
        w = np.linalg.eigvalsh(ppjm_matrices(v, 0.7, 0.3))
        assert_allclose(w.min(), 1 - 0.7 * (v @ v) / (0.3 + v @ v), atol=1e-14)


def test_window_of_two_orthogonal_increments():
    a, b, rho, lam = 0.5, 2.0, 0.8, 1.0
    du = np.array([[[a, 0.0]], [[0.0, b]], [[1.0, 1.0]]])         # T=3, N=1, m=2
    pc = ppjm_contraction(du, window=2, rho=rho, lam=lam)
    # factor(k=2) = ||A(du(1)) A(du(0))|| = max(1 - rho a^2/(lam + a^2), 1 - rho b^2/(lam + b^2))
    hand = max(1 - rho * a * a / (lam + a * a), 1 - rho * b * b / (lam + b * b))
    assert_allclose(pc.factor[2, 0], hand, rtol=1e-14)
    assert np.isnan(pc.factor[0, 0])                   # window does not fit
    assert_allclose(pc.factor[1, 0], 1.0, atol=1e-14)  # contains A(0) = I (du(-1) = 0) and one rank-1 step
    assert_allclose(window_factor(du[:2, 0], rho, lam), hand, rtol=1e-14)


def test_window_of_two_projections_gives_cosine():
    # rho = 1, lambda -> 0: A(v) -> projector onto v-perp; two at 45 degrees: ||P2 P1|| = cos 45
    f = window_factor(np.array([[1.0, 0.0], [1.0, 1.0]]), rho=1.0, lam=1e-14)
    assert_allclose(f, np.sqrt(0.5), rtol=1e-10)


def test_m1_factor_and_paper_scalar():
    du = np.array([0.5, 1.0, 2.0, 1e-3])[:, None, None]
    pc = ppjm_contraction(du, rho=0.5, lam=1.0, eps2=1e-3)
    v = np.array([0.0, 0.5, 1.0, 2.0])
    assert_allclose(pc.one_step[:, 0], 1 - 0.5 * v ** 2 / (1 + v ** 2), rtol=1e-14)
    assert_allclose(pc.paper_scalar, 1 - 0.5e-6 / (1 + 1e-6), rtol=1e-15)
    # for m = 1 and |v| >= eps2 the paper's scalar bounds the factor
    assert np.all(pc.one_step[1:, 0] <= pc.paper_scalar)
    assert pc.worst_factor == 1.0 and pc.worst_step == (0, 0)
    assert_allclose(pc.fraction_contracting, 0.75)


def test_validation():
    with pytest.raises(ValueError, match="window"):
        ppjm_contraction(np.zeros((3, 1, 2)), window=0, rho=1.0, lam=1.0)
    with pytest.raises(TypeError, match="rho, lam"):
        ppjm_contraction(np.zeros((3, 1, 2)))
    with pytest.raises(ValueError, match="lam"):
        ppjm_contraction(np.zeros((3, 1, 2)), rho=1.0, lam=0.0)
    with pytest.raises(ValueError, match="source"):
        ppjm_contraction(np.zeros((3, 2)), rho=1.0, lam=1.0)


@pytest.fixture(scope="module")
def run():
    return rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=200), engine="batch")


def test_paper_leader_follower_run(run):
    u = run.arrays["u"]
    du = increments(run)
    assert_allclose(du[0], u[0] - np.asarray(run.meta["scenario"]["controller"]["u_init"]), atol=0)
    assert_allclose(du[1:], np.diff(u, axis=0), atol=0)
    assert_allclose(regressors(run)[0], 0.0, atol=0)
    pc1 = ppjm_contraction(run)
    c = run.meta["scenario"]["controller"]
    assert_allclose(pc1.paper_scalar, 1 - c["rho"] * c["eps2"] ** 2 / (c["lambda"] + c["eps2"] ** 2), rtol=1e-15)
    assert pc1.paper_scalar < 1
    # the matrix figure: exactly 1 at every step (m = 2), not the paper's scalar
    assert_allclose(pc1.factor, 1.0, rtol=0, atol=1e-12)
    assert pc1.fraction_contracting == 0.0
    # windows do contract somewhere, but never below the one-step scalar along v
    pc5 = ppjm_contraction(run, window=5)
    f = pc5.factor[np.isfinite(pc5.factor)]
    assert f.size == (200 - 4) * 6
    assert np.all(f <= 1 + 1e-12)
    assert 0 < pc5.fraction_contracting < 1
    assert pc5.reset_in_window[4].all()                 # every agent resets at k = 0
