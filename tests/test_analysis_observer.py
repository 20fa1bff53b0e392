"""Tests of rmfac.analysis.checks.observer: the observer group's error map (docs/algorithm.rst step 9, paper eq16)."""
import numpy as np
import pytest
from numpy.testing import assert_allclose
from rmfac.analysis.checks import observer as ob

from rmfac import kernel

INTERIM = [0.14, 0.97, 1.98, 0.53, 0.25, 1.90, 0.64, 0.80]


def random_gains(rng, k=None):
    return rng.uniform(0.05, 2.0, size=8 if k is None else (k, 8))


def match_multisets(a, b, atol):
    """Remove from b, for each element of a, its closest element; return what is left of b."""
    b = list(b)
    for x in a:
        j = int(np.argmin([abs(x - y) for y in b]))
        assert abs(x - b[j]) < atol, (x, b)
        b.pop(j)
    return np.array(b)


# ------------------------------------------------------------------ M from the equations

def observer_step(chi, chih, thh, dh, deh, du, phi_hat, theta_true, phi_true, l):
    """One step of eq5 (truth) and docs/algorithm.rst step 9 (observers), written out independently, scalar case."""
    l1, l2, l3, l4, l5, l6, l7, l8 = l
    chit = chi - chih
    p = phi_hat * du + thh
    return (chi + phi_true * du + theta_true,
            chih + p + l1 * deh + l2 * dh + l3 * chit,
            thh + l4 * dh + l5 * deh + l6 * chit,
            dh + l7 * p,
            deh + l8 * p)


def test_error_matrix_matches_the_observer_equations():
    # x+ = M x + b w, checked by finite differences of the raw recursion (Phi_hat = Phi, theta constant)
    rng = np.random.default_rng(1)
    for _ in range(5):
        l = random_gains(rng)
        phi, theta, chi, du = rng.normal(size=4)
        M, b = ob.error_matrix(l)

        def err_next(x, w, chi=chi, phi=phi, theta=theta, l=l):
            chit, tht, dh, deh = x
            du_ = (w - theta) / phi                    # w = Phi du + theta
            out = observer_step(chi, chi - chit, theta + tht, dh, deh, du_, phi, theta, phi, l)
            return np.array([out[0] - out[1], out[2] - theta, out[3], out[4]])

        x0, w0 = rng.normal(size=4), float(rng.normal())
        base = err_next(x0, w0)
        assert_allclose(base, M @ x0 + b * w0, atol=1e-12)
        J = np.column_stack([err_next(x0 + e, w0) - base for e in np.eye(4)])
        assert_allclose(J, M, atol=1e-12)
        assert_allclose(err_next(x0, w0 + 1.0) - base, b, atol=1e-12)


def test_error_matrix_by_hand():
    l = [0.1, 0.2, 1.5, 0.3, 0.4, 1.2, 0.5, 0.6]
    M, b = ob.error_matrix(l)
    assert_allclose(M, [[-0.5, -1, -0.2, -0.1], [1.2, 1, 0.3, 0.4], [0, 0.5, 1, 0], [0, 0.6, 0, 1]], atol=0)
    assert_allclose(b, [0, 0, 0.5, 0.6], atol=0)
    # the rows of M - I for d_hat and delta_hat are proportional (l7 : l8)
    D = M - np.eye(4)
    assert_allclose(0.6 * D[2] - 0.5 * D[3], 0, atol=1e-15)


def test_kernel_observer_update_follows_the_error_map():
    # Drive rmfac's kernel in closed loop with a true plant chi(k+1) = chi(k) + Phi du(k) + theta.
    # rho = 0 and eps1 = eps2 = 0 freeze Phi_hat at Phi0 = the true Phi (no estimator update, no reset).
    rng = np.random.default_rng(7)
    n = 2
    l = np.array(INTERIM)
    phi = np.array([[-1.3, 0.2], [0.1, -0.7]])
    theta = np.array([0.05, -0.02])
    gains = kernel.Gains(eta=0.3, rho=0.0, lam=1.0, mu=1.0, l=l, phi0=phi, eps1=0.0, eps2=0.0)
    st = kernel.State(u=rng.normal(size=2), du=rng.normal(size=2), phi=phi.copy(), chi=rng.normal(size=2),
                      chih=rng.normal(size=2), thh=rng.normal(size=2), dh=rng.normal(size=2),
                      deh=rng.normal(size=2))
    emap = ob.observer_error_map(l, n=n)
    chi = rng.normal(size=2)
    conserved = []
    for _ in range(25):
        x = np.concatenate([chi - st.chih, st.thh - theta, st.dh, st.deh])
        nxt, out = kernel.controller_step(st, chi, gains, scheme="resilient")
        assert_allclose(out.phi, phi, atol=0)            # Phi_hat stayed frozen
        assert not bool(out.reset)
        assert_allclose(out.chi_tilde, x[:n], atol=1e-15)
        w = phi @ nxt.du + theta
        chi = chi + w
        x_next = np.concatenate([chi - nxt.chih, nxt.thh - theta, nxt.dh, nxt.deh])
        assert_allclose(x_next, emap.matrix @ x + emap.input @ w, rtol=1e-12, atol=1e-12)
        conserved.append(emap.conserved(x))
        st = nxt
    conserved = np.array(conserved)                      # (K, 1, n): l8 dh - l7 deh per component
    assert_allclose(conserved, np.broadcast_to(conserved[0], conserved.shape), atol=1e-12)


def test_kernel_conserves_the_combination_for_any_data():
    # l8 dh - l7 deh is conserved by the implemented observer even with Phi_hat estimated (rho > 0), resets
    # and arbitrary chi(k): from zero hats, delta_hat = (l8 / l7) d_hat at every step
    rng = np.random.default_rng(11)
    l = np.array(INTERIM)
    gains = kernel.Gains(eta=0.1, rho=0.1, lam=1.0, mu=1.0, l=l, phi0=-np.eye(2))
    st = kernel.initial_state(gains, u_init=np.zeros(2))
    for _ in range(40):
        st, out = kernel.controller_step(st, rng.normal(size=2) * 2, gains, scheme="resilient")
        assert_allclose(l[7] * st.dh - l[6] * st.deh, 0, atol=1e-12 * (1 + np.abs(st.dh).max()))
    assert np.abs(st.dh).max() > 1e-3


def test_steady_state_offset_for_constant_increment():
    # constant w: thetat -> -w and chit -> -b w / (a l6 - l3 b) (from zero initial errors, so the conserved value is 0)
    l = np.array(INTERIM)
    l1, l2, l3, l4, l5, l6, l7, l8 = l
    a, b = l1 * l8 + l2 * l7, l4 * l7 + l5 * l8
    m = ob.observer_error_map(l)
    w = 0.7
    x = m.simulate(np.zeros(4), np.full((300, 1), w))
    assert_allclose(x[-1, :2], [-b * w / (a * l6 - l3 * b), -w], rtol=1e-9)
    y = np.linalg.solve(np.eye(3) - m.reduced_component, m.reduced_input * w)
    assert_allclose(x[-1], [y[0], y[1], l7 * y[2], l8 * y[2]], rtol=1e-9)
    assert_allclose(np.linalg.det(np.eye(3) - m.reduced_component), a * l6 - l3 * b, atol=1e-14)


# ------------------------------------------------------------------ spectra by hand

def test_block_triangular_spectrum_l7_l8_zero():
    # l7 = l8 = 0: M = [[A, B], [0, I]], A = [[1-l3, -1], [l6, 1]]:
    # z^2 - (2 - l3) z + (1 - l3 + l6) = 0 and z = 1 twice
    l3, l6 = 1.5, 1.25
    m = ob.observer_error_map([0.3, 0.4, l3, 0.5, 0.6, l6, 0.0, 0.0])
    tr, det = 2 - l3, 1 - l3 + l6
    disc = np.sqrt(complex(tr * tr - 4 * det))
    expected = [(tr + disc) / 2, (tr - disc) / 2, 1, 1]
    left = match_multisets(expected, m.eigenvalues, atol=1e-12)
    assert left.size == 0
    # both d_hat and delta_hat are conserved separately (geometric multiplicity 2)
    conserved = [mo for mo in m.invariant_modes if mo.conserved]
    assert len(conserved) == 2 and all(mo.geometric_multiplicity == 2 for mo in conserved)
    span = np.array([mo.left for mo in conserved])
    assert_allclose(np.abs(span[:, :2]), 0, atol=1e-12)
    assert np.linalg.matrix_rank(span[:, 2:]) == 2
    # the reduced map keeps one of the two unit eigenvalues: spec(M) = spec(R) + {1}
    assert_allclose(match_multisets(m.reduced_eigenvalues, m.eigenvalues, 1e-9), [1.0], atol=1e-9)


def test_nilpotent_block_deadbeat():
    # l3 = 2, l6 = 1, l7 = l8 = 0: A = [[-1, -1], [1, 1]] is nilpotent, so spec(M) = {0, 0, 1, 1}
    m = ob.observer_error_map([0.3, 0.4, 2.0, 0.5, 0.6, 1.0, 0.0, 0.0])
    ev = np.sort_complex(m.eigenvalues)
    assert_allclose(np.abs(ev[:2]), 0, atol=1e-7)        # a double eigenvalue 0: accurate to sqrt(eps)
    assert_allclose(ev[2:], [1, 1], atol=1e-12)
    A = m.component[:2, :2]
    assert_allclose(A @ A, 0, atol=0)


def test_reduced_char_poly_by_hand():
    # det(zI - R) = s^3 + l3 s^2 + (l6 - b) s + (a l6 - l3 b), s = z - 1,
    # a = l1 l8 + l2 l7, b = l4 l7 + l5 l8
    rng = np.random.default_rng(3)
    for _ in range(5):
        l = random_gains(rng)
        l1, l2, l3, l4, l5, l6, l7, l8 = l
        a, b = l1 * l8 + l2 * l7, l4 * l7 + l5 * l8
        s_poly = np.array([1, l3, l6 - b, a * l6 - l3 * b])
        z_poly = np.polyval(np.poly1d(s_poly), np.poly1d([1, -1])).coeffs     # substitute s = z - 1
        assert_allclose(np.poly(ob.reduced_map(l)), z_poly, atol=1e-12)
        assert_allclose(np.trace(ob.reduced_map(l)), 3 - l3, atol=1e-15)


# ------------------------------------------------------------------ the invariant mode

@pytest.mark.parametrize("seed", [0, 1, 2])
def test_conserved_combination_under_random_input(seed):
    rng = np.random.default_rng(seed)
    l = random_gains(rng)
    m = ob.observer_error_map(l)
    assert_allclose(m.spectral_radius, max(1.0, m.reduced_spectral_radius), rtol=1e-7)
    mode = m.invariant_modes[0]
    assert mode.conserved and mode.persistent
    assert mode.eigenvalue == 1.0
    assert mode.depends_on == ("l7", "l8")
    assert mode.input_coupling < 1e-12
    v = np.array([0, 0, l[7], -l[6]]) / np.hypot(l[6], l[7])
    assert_allclose(np.abs(mode.left @ v), 1.0, atol=1e-12)          # +-(0, 0, l8, -l7), normalized
    assert_allclose(mode.left @ m.component, mode.left, atol=1e-12)
    assert_allclose(m.component @ mode.right, mode.right, atol=1e-12)
    # simulate with a random input: l8 dh - l7 deh never moves, while the state does
    x = m.simulate(rng.normal(size=4), rng.normal(size=(60, 1)) * 3)
    q = l[7] * x[:, 2] - l[6] * x[:, 3]
    assert_allclose(q, q[0], atol=1e-10 * max(1.0, np.abs(x).max()))
    assert np.ptp(x[:, 2]) > 1e-3


def test_invariant_subspace_and_reduction():
    rng = np.random.default_rng(5)
    for _ in range(5):
        l = random_gains(rng)
        m = ob.observer_error_map(l)
        T = np.array([[1, 0, 0], [0, 1, 0], [0, 0, l[6]], [0, 0, l[7]]])
        assert_allclose(m.component @ T, T @ m.reduced_component, atol=1e-14)
        assert_allclose(m.component_input, T @ m.reduced_input, atol=0)
        # the reduced eigenvalues are M's eigenvalues minus the unit one
        left = match_multisets(m.reduced_eigenvalues, m.eigenvalues, atol=1e-7)
        assert_allclose(left, [1.0], atol=1e-7)
        assert_allclose(m.reduced_spectral_radius, np.max(np.abs(np.linalg.eigvals(m.reduced_component))))


def test_defective_unit_eigenvalue():
    # a l6 = l3 b puts a second eigenvalue 1 into R (a Jordan block of M): still one left eigenvector
    l = np.array([0.2, 0.6, 1.5, 0.3, 0.7, 0.0, 0.5, 0.4])   # a = 0.38, b = 0.43
    l[5] = l[2] * 0.43 / 0.38
    m = ob.observer_error_map(l)
    assert_allclose(m.reduced_spectral_radius, 1.0, atol=1e-6)
    units = [mo for mo in m.invariant_modes if abs(mo.eigenvalue - 1) < 1e-9]
    assert len(units) == 1 and units[0].algebraic_multiplicity == 2 and units[0].geometric_multiplicity == 1
    assert units[0].conserved
    assert not m.is_contraction


def test_symmetric_gains_two_unit_left_eigenvectors():
    # l1 = l2, l4 = l5, l7 = l8 and a l6 = l3 b: rank(M - I) = 2; the conserved combination comes first
    m = ob.observer_error_map([0.5, 0.5, 1.5, 0.5, 0.5, 1.5, 0.5, 0.5])
    units = [mo for mo in m.invariant_modes if mo.eigenvalue == 1.0]
    assert len(units) == 2 and all(mo.geometric_multiplicity == 2 for mo in units)
    assert units[0].conserved and not units[1].conserved
    assert_allclose(np.abs(units[0].left), [0, 0, 2 ** -0.5, 2 ** -0.5], atol=1e-12)


def test_n_components_kron():
    l = INTERIM
    m1, m3 = ob.observer_error_map(l), ob.observer_error_map(l, n=3)
    assert m3.matrix.shape == (12, 12) and m3.input.shape == (12, 3) and m3.reduced.shape == (9, 9)
    assert_allclose(m3.matrix, np.kron(m1.component, np.eye(3)), atol=0)
    assert_allclose(m3.matrix[0:12:3, 0:12:3], m1.component, atol=0)      # component 0 of each block
    assert_allclose(np.sort_complex(m3.eigenvalues), np.sort_complex(np.repeat(m1.eigenvalues, 3)), atol=1e-12)
    assert_allclose(m3.spectral_radius, m1.spectral_radius)
    rng = np.random.default_rng(0)
    x = m3.simulate(rng.normal(size=12), rng.normal(size=(10, 3)))
    q = m3.conserved(x)
    assert q.shape == (11, 1, 3)
    assert_allclose(q, np.broadcast_to(q[0], q.shape), atol=1e-12)


def test_interim_gains():
    m = ob.observer_error_map(INTERIM)
    assert_allclose(m.reduced_spectral_radius, 0.4244330, atol=1e-6)
    assert_allclose(ob.reduced_spectral_radius(INTERIM), m.reduced_spectral_radius, atol=0)
    assert_allclose(m.spectral_radius, 1.0, atol=1e-12)
    assert m.is_contraction
    assert [mo.conserved for mo in m.invariant_modes] == [True]


def test_reduced_map_entries():
    l1, l2, l3, l4, l5, l6, l7, l8 = INTERIM
    assert_allclose(ob.reduced_map(INTERIM),
                    [[1 - l3, -1, -(l1 * l8 + l2 * l7)], [l6, 1, l4 * l7 + l5 * l8], [0, 1, 1]], atol=1e-15)


def test_spectral_radius_over_vectorized():
    rng = np.random.default_rng(2)
    g = random_gains(rng, 20)
    r = ob.spectral_radius_over(g)
    assert r.shape == (20,)
    assert_allclose(r, [ob.reduced_spectral_radius(x) for x in g], atol=0)
    full = ob.spectral_radius_over(g, reduced=False)
    assert np.all(full >= 1 - 1e-9)
    assert_allclose(full, np.maximum(1.0, r), atol=1e-6)
    assert ob.spectral_radius_over(g.reshape(4, 5, 8)).shape == (4, 5)


# ------------------------------------------------------------------ gain search

def test_best_gains_paper_ranges():
    res = ob.best_gains(starts=2)
    assert res.contraction_possible
    assert_allclose(res.lower_bound, 1 / 3, atol=1e-6)                # trace R = 3 - l3 >= 1 on (1, 2]
    assert res.lower_bound - 1e-9 <= res.radius < res.lower_bound + 0.01
    assert_allclose(ob.reduced_spectral_radius(res.gains), res.radius, atol=0)
    assert np.all(res.gains >= res.bounds[:, 0]) and np.all(res.gains <= res.bounds[:, 1])
    assert np.all(res.gains > ob.PAPER_RANGES[:, 0]) and np.all(res.gains <= ob.PAPER_RANGES[:, 1])
    again = ob.best_gains(starts=1, restarts=1, polish=False)
    assert_allclose(again.gains, ob.best_gains(starts=1, restarts=1, polish=False).gains, atol=0)   # seeded


def test_best_gains_custom_ranges():
    # l3 pinned at 1.1: the trace floor is (3 - 1.1) / 3
    rng_ = ob.PAPER_RANGES.copy()
    rng_[2] = [1.1, 1.1]
    res = ob.best_gains(ranges=rng_, margin=0.0, starts=1, restarts=2, polish=False)
    assert_allclose(res.gains[2], 1.1)
    assert_allclose(res.lower_bound, 1.9 / 3)
    assert res.radius >= res.lower_bound - 1e-12


def test_best_gains_validation():
    with pytest.raises(ValueError, match="ranges"):
        ob.best_gains(ranges=np.zeros((7, 2)))
    with pytest.raises(ValueError, match="margin"):
        ob.best_gains(margin=0.6)
    with pytest.raises(ValueError, match="starts"):
        ob.best_gains(starts=0)
    with pytest.raises(TypeError):
        ob.best_gains(seeds=3)


# ------------------------------------------------------------------ validation

@pytest.mark.parametrize("bad, msg", [
    ([0.1] * 7, "expected 8 gains"),
    ([0.1] * 9, "expected 8 gains"),
    (np.ones((2, 4)), "flat sequence"),
    ([0.1] * 7 + [np.nan], "l8 are not finite"),
    (["a"] * 8, "sequence of 8 real numbers"),
    (None, "sequence of 8 real numbers"),
    (3.0, "sequence of 8 real numbers"),
])
def test_gain_validation(bad, msg):
    with pytest.raises(ValueError, match=msg):
        ob.observer_error_map(bad)
    with pytest.raises(ValueError, match=msg):
        ob.reduced_map(bad)


@pytest.mark.parametrize("n, error", [(0, ValueError), (-1, ValueError), (1.5, TypeError), ("2", TypeError),
                                      (True, TypeError)])
def test_n_validation(n, error):
    with pytest.raises(error, match=r"^n: got .*, expected a positive integer \(number of output components\)$"):
        ob.observer_error_map(INTERIM, n=n)


def test_grid_validation_and_simulate_shapes():
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 8\)"):
        ob.spectral_radius_over(np.zeros((3, 7)))
    m = ob.observer_error_map(INTERIM, n=2)
    with pytest.raises(ValueError, match="x0"):
        m.simulate(np.zeros(4), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="w"):
        m.simulate(np.zeros(8), np.zeros((3, 1)))
