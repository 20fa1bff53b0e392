"""Tests of rmfac.analysis.checks.regions: exact eta-mu / rho-lambda regions, infeasibility reasons, numpy verify."""
import numpy as np
import pytest
from numpy.testing import assert_allclose
from rmfac.analysis.checks.gamma import gamma_checks
from rmfac.analysis.checks.ppjm import increments
from rmfac.analysis.checks.regions import eta_mu_region, largest_margin, rho_lambda_region

import rmfac


def _s_1x1(phi, eta, mu):
    return np.abs(1 - eta * phi ** 2 / (mu + phi ** 2))


# ------------------------------------------------------------------ eta-mu, closed form
@pytest.mark.parametrize("method", ["spectral", "gershgorin"])
def test_1x1_halfplanes_and_contains(method):
    phi, c = 2.0, 0.5
    reg = eta_mu_region(np.array([[[phi]]]), margin=c, eta_bounds=(0, 10), mu_bounds=(1e-6, 10), method=method)
    # eta phi^2 >= c (mu + phi^2)  and  eta phi^2 <= (2 - c)(mu + phi^2), then the box
    assert_allclose(reg.A, [[-4, 0.5], [4, -1.5], [-1, 0], [1, 0], [0, -1], [0, 1]], atol=0)
    assert_allclose(reg.b, [-2, 6, 0, 10, -1e-6, 10], atol=0)
    assert reg.status == "solved" and reg.reason == ""
    # both sides of both halfplanes, against the hand formula s = |1 - 4 eta/(mu + 4)|
    pts = np.array([[1.0, 2.0], [0.5, 2.0], [5.0, 1.0], [4.0, 8.0], [0.75, 2.0 + 1e-3]])
    hand = _s_1x1(phi, pts[:, 0], pts[:, 1]) <= 1 - c
    assert hand.tolist() == [True, False, False, True, False]
    assert reg.contains(pts).tolist() == hand.tolist()
    rng = np.random.default_rng(0)
    rnd = np.column_stack([rng.uniform(0, 10, 300), rng.uniform(1e-6, 10, 300)])
    assert np.array_equal(reg.contains(rnd, tol=0), _s_1x1(phi, rnd[:, 0], rnd[:, 1]) <= 1 - c)


def test_chebyshev_center_and_vertices():
    reg = eta_mu_region(np.array([[[1.0]]]), margin=0.0, eta_bounds=(0, 1), mu_bounds=(1, 3))
    assert_allclose(reg.chebyshev_center, [0.5, 2.0], atol=1e-6)     # c = 0: the whole box
    assert_allclose(reg.chebyshev_radius, 0.5, atol=1e-6)
    assert_allclose(sorted(map(tuple, reg.vertices)), [(0, 1), (0, 3), (1, 1), (1, 3)], atol=1e-12)
    reg = eta_mu_region(np.array([[[1.0]]]), margin=0.3, eta_bounds=(0, 1), mu_bounds=(1, 3))
    assert reg.contains(reg.chebyshev_center)
    # lower line eta = 0.3 (mu + 1): vertices (0.6, 1), (1, 1), (1, 7/3)
    assert_allclose(sorted(map(tuple, reg.vertices)), [(0.6, 1), (1, 1), (1, 7 / 3)], atol=1e-12)


def test_gershgorin_equals_spectral_on_diagonal_and_is_smaller_otherwise():
    diag = np.array([np.diag([1.0, 2.0]), np.diag([1.5, 0.8])])
    rs = eta_mu_region(diag, 0.1, method="spectral", mu_bounds=(1e-3, 10))
    rg = eta_mu_region(diag, 0.1, method="gershgorin", mu_bounds=(1e-3, 10))
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(0, 1, 500), rng.uniform(1e-3, 10, 500)])
    assert np.array_equal(rs.contains(pts), rg.contains(pts))
    full = np.array([[[1.0, 0.6], [0.2, 1.0]]])
    rs = eta_mu_region(full, 0.1, method="spectral", mu_bounds=(1e-3, 10))
    rg = eta_mu_region(full, 0.1, method="gershgorin", mu_bounds=(1e-3, 10))
    ins, ing = rs.contains(pts), rg.contains(pts)
    assert np.all(ins[ing]) and ins.sum() > ing.sum()


def test_bad_gain_box_is_infeasible_with_reason():
    # Phi = -I: s(gamma) = 1 - eta/(mu + 1); margin 0.1 needs eta >= 0.1 (mu + 1) > 0.1 > eta_max = 0.01
    reg = eta_mu_region(-np.eye(2)[None], margin=0.1, eta_bounds=(0, 0.01), mu_bounds=(1e-6, 1e3))
    assert reg.status == "infeasible"
    assert "eta >= c (mu + ||.||^2)/sigma_min^2 >= 0.1" in reg.reason
    assert "largest eta = 0.01" in reg.reason
    assert reg.contains([0.005, 1.0]) is False
    assert reg.vertices.shape == (0, 2) and reg.chebyshev_center is None
    v = reg.verify()
    assert v["ok"] and v["kind"] == "farkas" and v["worst"] < 0


def test_n_greater_than_m_spectral_infeasible():
    phi = np.array([[[1.0], [0.5], [0.0]]])           # 3 x 1
    reg = eta_mu_region(phi, margin=0.05)
    assert reg.status == "infeasible" and "eigenvalue 1" in reg.reason and "n = 3 > m = 1" in reg.reason
    assert eta_mu_region(phi, margin=0.0).status == "solved"


def test_verify_passes_and_detects_tampering():
    rng = np.random.default_rng(2)
    phis = -np.eye(2) + 0.2 * rng.normal(size=(20, 2, 2))
    for method in ("spectral", "gershgorin"):
        reg = eta_mu_region(phis, margin=0.05, mu_bounds=(1e-3, 100), method=method)
        assert reg.status == "solved"
        v = reg.verify(n_random=50)
        assert v["ok"] and v["points"] >= 53 and v["worst"] <= 1e-9
        bad = eta_mu_region(phis, margin=0.05, mu_bounds=(1e-3, 100), method=method)
        bad.b[:-4] += 0.3                             # widen every gain halfplane (not the box)
        vb = bad.verify(n_random=50)
        assert not vb["ok"] and vb["violations"] > 0 and vb["worst"] > 1e-3


def test_largest_margin_closed_form():
    reg = largest_margin(np.array([[[1.0]]]), eta_bounds=(0, 0.5), mu_bounds=(1, 10), tol=1e-7)
    assert_allclose(reg.margin, 0.25, atol=1e-6)      # eta_max phi^2/(mu_min + phi^2)
    assert reg.verification["ok"]
    # diag(1, 2): c <= eta sigma_min^2/(mu + sigma_max^2) = 1/(1 + 4)
    reg = largest_margin(np.diag([1.0, 2.0])[None], mu_bounds=(1, 10), tol=1e-7)
    assert_allclose(reg.margin, 0.2, atol=1e-6)
    assert reg.verification["ok"]


def test_argument_errors():
    phi = np.ones((1, 1, 1))
    with pytest.raises(ValueError, match="margin"):
        eta_mu_region(phi, margin=1.2)
    with pytest.raises(ValueError, match="mu_bounds"):
        eta_mu_region(phi, mu_bounds=(0.0, 1.0))
    with pytest.raises(ValueError, match="eta_bounds"):
        eta_mu_region(phi, eta_bounds=(1.0, 0.5))
    with pytest.raises(ValueError, match="method"):
        eta_mu_region(phi, method="lyapunov")
    with pytest.raises(TypeError):
        eta_mu_region(phi, margins=0.1)
    with pytest.raises(ValueError, match="window"):
        rho_lambda_region(np.ones((3, 1)), window=0)


# ------------------------------------------------------------------ rho-lambda
def test_rho_lambda_m1_exact_lp():
    v = np.array([[1.0], [2.0]])
    reg = rho_lambda_region(v, margin=0.2, lambda_bounds=(0.1, 10))
    assert_allclose(reg.A[:4], [[-1, 0.2], [1, -1.8], [-4, 0.2], [4, -1.8]], atol=0)
    assert_allclose(reg.b[:4], [-0.2, 1.8, -0.8, 7.2], atol=0)
    # the binding increment is |v| = 1: rho >= 0.2 (lambda + 1)
    pts = np.array([[0.5, 1.0], [0.5, 1.6], [0.3, 0.4], [0.3, 0.6]])
    hand = [max(abs(1 - r * q / (la + q)) for q in (1.0, 4.0)) <= 0.8 for r, la in pts]
    assert hand == [True, False, True, False]
    assert reg.contains(pts).tolist() == hand
    assert reg.verify()["ok"]
    bad = rho_lambda_region(v, margin=0.2, lambda_bounds=(0.1, 10), rho_bounds=(0, 0.01))
    assert bad.status == "infeasible" and "largest rho = 0.01" in bad.reason
    assert bad.verify()["ok"]


def test_rho_lambda_m2_one_step_is_infeasible():
    reg = rho_lambda_region(np.array([[1.0, 0.0], [0.0, 1.0]]), margin=0.01)
    assert reg.status == "infeasible" and "exactly 1" in reg.reason
    assert reg.verify()["ok"]
    assert rho_lambda_region(np.array([[1.0, 0.0]]), margin=0.0).status == "solved"


def test_rho_lambda_window_sampled_orthogonal():
    du = np.array([[1.0, 0.0], [0.0, 1.0]] * 3)
    reg = rho_lambda_region(du, margin=0.3, window=2, lambda_bounds=(1e-3, 10), grid=(21, 21))
    # every window is {e1, e2}: factor = 1 - rho/(lambda + 1) <= 0.7  <=>  rho >= 0.3 (lambda + 1)
    assert reg.status == "sampled" and "grid" in reg.reason
    assert reg.contains([0.95, 0.1]) and not reg.contains([0.2, 0.1]) and not reg.contains([0.5, 5.0])
    ins = reg.contains(reg.vertices.reshape(-1, 2))
    assert ins.all()
    r, la = reg.vertices.reshape(-1, 2).T
    assert np.all(1 - r / (la + 1) <= 0.7 + 1e-12)
    assert reg.contains(reg.chebyshev_center)
    assert reg.verify(n_random=50)["ok"]
    reg.cells = np.vstack([reg.cells, [0.0, 0.05, 1e-3, 2e-3]])    # tamper: a cell where rho ~ 0
    assert not reg.verify(n_random=10)["ok"]


def test_rho_lambda_parallel_window_does_not_span():
    du = np.array([[1.0, 2.0], [2.0, 4.0], [0.5, 1.0]])
    reg = rho_lambda_region(du, margin=1e-3, window=2)
    assert reg.status == "infeasible" and "does not span" in reg.reason
    assert reg.verify()["ok"]


# ------------------------------------------------------------------ real run
@pytest.fixture(scope="module")
def run():
    return rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=200), engine="batch")


def test_paper_leader_follower_run(run):
    phi = run.arrays["phi_hat"]
    chk = gamma_checks(run)
    c_paper = chk.worst_margin                       # the margin the paper gains (0.1, 1) have on this run
    assert 0 < c_paper < 0.1
    inside = eta_mu_region(phi, margin=0.9 * c_paper)
    outside = eta_mu_region(phi, margin=1.1 * c_paper)
    assert inside.contains([0.1, 1.0]) and not outside.contains([0.1, 1.0])
    assert inside.verify(n_random=30)["ok"]
    best = largest_margin(phi, tol=1e-3)
    assert best.margin > c_paper and best.verification["ok"]
    g = largest_margin(phi, tol=1e-3, method="gershgorin")
    assert g.margin <= best.margin + 1e-3
    # eta too small for the margin the paper gains achieve
    bad = eta_mu_region(phi, margin=c_paper, eta_bounds=(0, 0.05))
    assert bad.status == "infeasible" and "eta" in bad.reason
    # PPJM: the one-step region is empty (m = 2)
    r1 = rho_lambda_region(increments(run), margin=1e-3)
    assert r1.status == "infeasible" and "exactly 1" in r1.reason


def test_rho_lambda_nearly_parallel_window_is_empty_on_the_grid():
    du = np.array([[1.0, 0.0], [1.0, 1e-4], [1.0, 0.0]])
    reg = rho_lambda_region(du, margin=0.01, window=2, grid=(11, 11))
    assert reg.status == "none sampled" and "sampled" in reg.reason
    v = reg.verify()
    assert v["ok"] and v["kind"] == "grid" and v["grid_agrees"]


def test_one_solver_failure_class_for_the_whole_analysis_package():
    """gainbox, regions and common_norm raise the same rmfac.analysis.errors.SolverFailure (one except clause)."""
    import cvxpy as cp
    from rmfac.analysis import errors
    from rmfac.analysis.checks import arrays, gainbox, gamma, regions

    assert gainbox.SolverFailure is regions.SolverFailure is errors.SolverFailure
    assert issubclass(errors.SolverFailure, RuntimeError)
    # every solve goes through one function, which turns cvxpy's failure into that class
    assert gainbox.solve_clarabel is gamma.solve_clarabel is regions.solve_clarabel is arrays.solve_clarabel
    x = cp.Variable()
    prob = cp.Problem(cp.Minimize(x), [x >= 1])

    def broken(*args, **kwargs):
        raise cp.SolverError("no luck")

    prob.solve = broken
    with pytest.raises(errors.SolverFailure, match="^the LP: Clarabel failed: no luck$"):
        arrays.solve_clarabel(prob, "the LP")


def test_status_names_come_from_one_set():
    """Every status a region or gain box reports is one of rmfac.analysis.verdicts.STATUSES."""
    from rmfac.analysis.checks.gainbox import observer_gain_box
    from rmfac.analysis.verdicts import STATUSES

    du = np.array([[1.0, 0.0], [1.0, 1e-4], [1.0, 0.0]])
    seen = [rho_lambda_region(du, margin=0.01, window=2, grid=(11, 11)).status,          # no cell passes
            rho_lambda_region(np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]), margin=0.01, window=2).status,
            rho_lambda_region(np.array([[1.0, 0.0]]), margin=0.1).status,              # m = 2, one step: 1
            eta_mu_region(np.array([[[1.0, 0.0], [0.0, 1.0]]]), margin=0.1).status,
            observer_gain_box([0.53, 0.53, 1.9, 0.26, 0.07, 1.35, 0.5, 0.25], margin=0.05, max_halfwidth=0.01,
                              tol=0.01, samples=10).status,
            observer_gain_box([1, 1, 1, 1, 1, 1, 1, 1], margin=0.05, domain=None).status]   # l3 = 1: radius 1
    assert set(seen) <= set(STATUSES)
    assert seen == ["none sampled", "sampled", "infeasible", "solved", "verified", "infeasible"]
