"""Tests of rmfac.analysis.checks.gamma: gamma matrices, Gershgorin/spectral checks, Lemma 3 norms, common norms."""
import numpy as np
import pytest
from numpy.testing import assert_allclose
from rmfac.analysis.checks.gamma import common_norm, gamma_checks, gamma_matrices, induced_norm

import rmfac


def _as_run(phi):
    """(K, n, m) -> (K, 1, n, m)"""
    return np.asarray(phi, dtype=float)[:, None]


# ------------------------------------------------------------------ gamma_matrices
def test_gamma_matrices_closed_form_and_norms():
    phi = np.diag([3.0, 4.0])                       # ||.||_2^2 = 16, ||.||_F^2 = 25
    g2 = gamma_matrices(phi, eta=0.5, mu=4.0)
    gf = gamma_matrices(phi, eta=0.5, mu=4.0, matrix_norm="fro")
    assert_allclose(g2, np.diag([1 - 0.5 * 9 / 20, 1 - 0.5 * 16 / 20]), rtol=0, atol=1e-15)
    assert_allclose(gf, np.diag([1 - 0.5 * 9 / 29, 1 - 0.5 * 16 / 29]), rtol=0, atol=1e-15)
    # leading axes and broadcast gains
    stack = np.stack([phi, 2 * phi])
    g = gamma_matrices(stack, eta=np.array([0.5, 0.25]), mu=4.0)
    assert g.shape == (2, 2, 2)
    assert_allclose(g[1], np.diag([1 - 0.25 * 36 / 68, 1 - 0.25 * 64 / 68]), rtol=0, atol=1e-15)


def test_gamma_matrices_nan_rows_and_errors():
    phi = np.array([[[1.0]], [[np.nan]]])
    g = gamma_matrices(phi, 0.5, 1.0)
    assert_allclose(g[0, 0, 0], 0.75, atol=1e-15)
    assert np.isnan(g[1]).all()
    with pytest.raises(ValueError, match="matrix_norm"):
        gamma_matrices(phi, 0.5, 1.0, matrix_norm="inf")
    with pytest.raises(ValueError, match="mu"):
        gamma_matrices(np.zeros((1, 1)), 0.5, -1.0)
    with pytest.raises(TypeError, match="eta"):
        gamma_matrices(phi, "a lot", 1.0)


# ------------------------------------------------------------------ Gershgorin / spectral
def test_gershgorin_on_diagonal_equals_eigenvalues():
    phis = np.array([np.diag([1.0, 2.0]), np.diag([0.5, 3.0]), np.diag([2.0, 2.0])])
    chk = gamma_checks(_as_run(phis), eta=0.8, mu=1.0)
    for k, p in enumerate(phis):
        d = np.diag(p) ** 2
        eig = 1 - 0.8 * d / (1.0 + d.max())
        assert_allclose(chk.centers[k, 0], eig, atol=1e-15)
        assert_allclose(chk.radii[k, 0], 0.0, atol=0)
        assert_allclose(chk.gershgorin_radius[k, 0], np.abs(eig).max(), atol=1e-15)
        assert_allclose(chk.spectral_radius[k, 0], np.abs(eig).max(), atol=1e-15)
    assert chk.fraction_gershgorin_holds == 1.0


def test_gershgorin_is_only_sufficient():
    # Phi = [[1, 2], [0, 1]]: M = Phi Phi^T = [[5, 2], [2, 1]], ||Phi||_2^2 = 3 + 2 sqrt 2; eta = 1, mu = 0
    s2 = 3 + 2 * np.sqrt(2)
    chk = gamma_checks(_as_run([[[1.0, 2.0], [0.0, 1.0]]]), eta=1.0, mu=0.0)
    assert_allclose(chk.centers[0, 0], [1 - 5 / s2, 1 - 1 / s2], atol=1e-14)
    assert_allclose(chk.radii[0, 0], [2 / s2, 2 / s2], atol=1e-14)
    assert_allclose(chk.gershgorin_radius[0, 0], 1 - 1 / s2 + 2 / s2, atol=1e-14)    # 1.17 > 1
    assert not chk.gershgorin_holds[0, 0]
    # eigenvalues of gamma: 1 - (3 +- 2 sqrt 2)/s2 -> 0 and 1 - (3 - 2 sqrt 2)^2
    assert_allclose(chk.spectral_radius[0, 0], 1 - (3 - 2 * np.sqrt(2)) ** 2, atol=1e-14)
    assert chk.fraction_spectral_holds == 1.0 and chk.fraction_gershgorin_holds == 0.0
    assert any("sufficient" in n for n in chk.notes)


def test_checks_exclude_nan_and_summaries():
    phi = np.full((4, 2, 1, 1), -1.0)
    phi[1, 1] = 2.0                                  # gamma = 1 - 4/5 = 0.2 (eta = 1, mu = 1)
    phi[3] = np.nan                                  # diverged
    chk = gamma_checks(phi, eta=1.0, mu=1.0)
    assert chk.valid.sum() == 6 and not chk.valid[3].any()
    assert np.isnan(chk.spectral_radius[3]).all() and not chk.gershgorin_holds[3].any()
    assert chk.worst_step in {(0, 0), (0, 1), (1, 0), (2, 0), (2, 1)}
    assert_allclose(chk.worst_spectral_radius, 0.5, atol=1e-15)
    assert_allclose(chk.worst_margin, 0.5, atol=1e-15)
    assert chk.summary()["steps"] == 6
    with pytest.raises(TypeError, match="eta, mu"):
        gamma_checks(phi)
    with pytest.raises(ValueError, match="source"):
        gamma_checks(np.zeros((3, 2, 2)), eta=1.0, mu=1.0)


def test_n_greater_than_m_gives_eigenvalue_one():
    chk = gamma_checks(np.ones((2, 1, 3, 1)), eta=1.0, mu=1.0)
    assert_allclose(chk.spectral_radius, 1.0, atol=1e-14)
    assert chk.fraction_spectral_holds == 0.0
    assert any("n = 3 > m = 1" in n for n in chk.notes)


# ------------------------------------------------------------------ Lemma 3
@pytest.mark.parametrize("kappa", [0.1, 1e-3])
def test_induced_norm_non_normal(kappa):
    A = np.array([[0.5, 10.0], [0.0, 0.5]])
    assert np.linalg.norm(A, 2) > 10                # the 2-norm is useless here
    nv = induced_norm(A, kappa)
    assert nv.ok and nv.spectral_radius == pytest.approx(0.5, abs=1e-15)
    assert nv.value <= 0.5 + kappa
    assert_allclose(nv.norm(A), nv.value, rtol=1e-12)
    # it is an induced norm: |A x|_v <= ||A||_v |x|_v for random x
    rng = np.random.default_rng(1)
    for x in rng.normal(size=(20, 2)):
        assert nv.vector_norm(A @ x) <= nv.value * nv.vector_norm(x) * (1 + 1e-12)
    # and its price: ||A^k||_2 <= cond(S) (s + kappa)^k
    k = 40
    assert np.linalg.norm(np.linalg.matrix_power(A, k), 2) <= nv.condition * (0.5 + kappa) ** k * (1 + 1e-9)


def test_induced_norm_complex_eigenvalues_and_errors():
    A = np.array([[0.3, -4.0], [0.1, 0.3]])          # eigenvalues 0.3 +- 0.2 sqrt(10) i, |z| = 0.7; non-normal
    eig = np.linalg.eigvals(A)
    assert np.iscomplex(eig).all()
    assert_allclose(np.abs(eig), 0.7, rtol=1e-14)
    nv = induced_norm(A, 0.01)
    assert nv.ok and nv.value <= 0.7 + 0.01
    assert np.iscomplexobj(nv.S)                     # the real Schur form has a 2x2 block: complex S
    with pytest.raises(ValueError, match="kappa"):
        induced_norm(A, 0.0)
    with pytest.raises(ValueError, match="A"):
        induced_norm(np.ones((2, 3)), 0.1)


# ------------------------------------------------------------------ common norm
def _numpy_check(P, gams, eps2, tol=1e-9):
    P = 0.5 * (P + P.T)
    assert np.linalg.eigvalsh(P).min() > 0
    for g in gams:
        lmi = eps2 ** 2 * P - g.T @ P @ g
        assert np.linalg.eigvalsh(0.5 * (lmi + lmi.T)).min() >= -tol * np.linalg.eigvalsh(P).max()


def test_common_norm_symmetric_gammas_is_identity():
    g = gamma_matrices(np.array([[[1.0, 0.2], [0.0, 1.0]], [[-1.0, 0.0], [0.3, -0.8]]]), 0.5, 1.0)
    cn = common_norm(g)
    smax = np.abs(np.linalg.eigvals(g)).max()
    assert cn.verified
    assert_allclose(cn.eps2, smax, rtol=1e-8)
    assert_allclose(cn.eps2_identity, smax, rtol=1e-12)
    assert any("symmetric" in n for n in cn.notes)
    _numpy_check(cn.P, g, cn.eps2)


def test_common_norm_non_normal_beats_identity():
    g = np.array([[[0.5, 1.0], [0.0, 0.5]]])         # s = 0.5, ||g||_2 = 1.207
    cn = common_norm(g, tol=1e-5)
    assert cn.verified and cn.contraction
    assert cn.eps2_identity > 1.2
    assert 0.5 - 1e-9 <= cn.eps2 < 0.51
    _numpy_check(cn.P, g, cn.eps2)


def test_common_norm_cannot_beat_product_spectral_radius():
    # g1, g2 nilpotent (s = 0) but s(g1 g2) = 4: any common norm has eps2^2 >= 4
    g = np.array([[[0.0, 2.0], [0.0, 0.0]], [[0.0, 0.0], [2.0, 0.0]]])
    cn = common_norm(g, tol=1e-4)
    assert cn.verified and not cn.contraction
    assert cn.lower == 0.0 and cn.upper == pytest.approx(2.0)
    assert cn.eps2 >= 2.0 - 1e-9
    _numpy_check(cn.P, g, cn.eps2)


# ------------------------------------------------------------------ real run
@pytest.fixture(scope="module")
def run():
    return rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=200), engine="batch")


def test_paper_leader_follower_run(run):
    chk = gamma_checks(run)
    T, N = run.arrays["u"].shape[:2]
    assert chk.spectral_radius.shape == (T, N) and chk.radii.shape == (T, N, 2)
    assert chk.steps == T * N
    assert chk.fraction_spectral_holds == 1.0
    assert chk.fraction_gershgorin_holds == 1.0
    # agrees with rmfac's own metric (an independent computation)
    assert_allclose(chk.worst_spectral_radius, run.metrics["max_gamma_radius"], rtol=1e-12)
    assert_allclose(chk.norm2[chk.valid], chk.spectral_radius[chk.valid], atol=1e-12)
    assert 0.9 < chk.worst_spectral_radius < 1.0
    assert chk.worst_gershgorin_radius >= chk.worst_spectral_radius - 1e-15
    cn = common_norm(chk)
    assert cn.verified and cn.contraction
    assert_allclose(cn.eps2, chk.worst_spectral_radius, rtol=1e-8)
    _numpy_check(cn.P, chk.gammas[chk.valid], cn.eps2)
    # Lemma 3 at the worst step: s + kappa
    k, i = chk.worst_step
    nv = induced_norm(chk.gammas[k, i], 1e-3)
    assert nv.value <= chk.worst_spectral_radius + 1e-3


def test_sign_test_of_eq11_does_not_prevent_singular_phi():
    # Phi0 = -I has zero off-diagonals (no sign to keep): [[-1, 1], [1, -1]] passes the reset's sign test
    # but is singular, so gamma has the eigenvalue 1 whatever eta and mu (s(gamma) < 1 needs sigma_min > 0)
    phi = np.array([[[-1.0, 1.0], [1.0, -1.0]]])
    phi0 = -np.eye(2)
    keep = phi0 != 0
    assert np.all(np.sign(phi[0][keep]) == np.sign(phi0[keep]))
    for eta, mu in [(0.1, 1.0), (1.0, 1e-6)]:
        assert_allclose(gamma_checks(_as_run(phi), eta=eta, mu=mu).spectral_radius, 1.0, atol=1e-14)
