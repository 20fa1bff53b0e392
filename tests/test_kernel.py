"""The step kernel against docs/algorithm.rst steps 4-10, by hand.

Every expected value below is derived from the formulas of
docs/algorithm.rst written out by hand (plain arithmetic, a few numpy
vector operations, and closed forms in comments). No expected value is
computed with a helper of ``rmfac.kernel``; the kernel is only driven through
``initial_state``, ``step``, ``dos_compensate`` and ``controller_step``.

Common numbers of the hand cases: eta = rho = 0.5, lambda = mu = 1,
l1..l8 = (0.1, 0.2, 0.5, 0.25, 0.3, 0.4, 0.5, 0.25), Phi0 = -I.
"""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rmfac import kernel

ETA, RHO, LAM, MU = 0.5, 0.5, 1.0, 1.0
L1, L2, L3, L4, L5, L6, L7, L8 = LS = (0.1, 0.2, 0.5, 0.25, 0.3, 0.4, 0.5, 0.25)
TOL = {"rtol": 1e-12, "atol": 1e-14}


def gains(n=1, m=1, l=LS, **kw):
    kw.setdefault("phi0", -np.eye(n, m))
    return kernel.Gains(eta=kw.pop("eta", ETA), rho=kw.pop("rho", RHO), lam=kw.pop("lam", LAM),
                        mu=kw.pop("mu", MU), l=np.array(l, dtype=float), **kw)


def state(u, du, phi, chi=None, chih=None, thh=None, dh=None, deh=None):
    """A hand-made controller state (u(k-1), du(k-1), Phi(k-1), chi(k-1), hats)."""
    phi = np.array(phi, dtype=float)
    n = phi.shape[-2]

    def vec(x):
        return np.zeros(n) if x is None else np.array(x, dtype=float)

    return kernel.State(u=np.array(u, dtype=float), du=np.array(du, dtype=float), phi=phi,
                        chi=vec(chi), chih=vec(chih), thh=vec(thh), dh=vec(dh), deh=vec(deh))


def norm2_by_hand(a):
    """||A||_2 of an n x m matrix with min(n, m) <= 2, from the eigenvalues of
    the 2 x 2 (or 1 x 1) Gram matrix: s^2 = (tr + sqrt(tr^2 - 4 det)) / 2."""
    a = np.asarray(a, dtype=float)
    if a.shape[0] > a.shape[1]:
        a = a.T
    if a.shape[0] == 1:
        return math.sqrt(sum(x * x for x in a[0]))
    g = a @ a.T
    tr, det = g[0, 0] + g[1, 1], g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]
    return math.sqrt((tr + math.sqrt(tr * tr - 4 * det)) / 2)


def ones(n):
    return np.ones(n)


# ----------------------------------------------------------------------------- n = m = 1, resilient

def test_resilient_scalar_first_two_steps():
    g = gains()
    s = kernel.initial_state(g, u_init=np.array([1.0]))
    # initial values: u(-1) = u_init, du(-1) = 0, Phi(-1) = Phi0, chi(-1) = 0, hats 0
    assert_allclose(s.u, [1.0], **TOL)
    assert_allclose(s.du, [0.0], **TOL)
    assert_allclose(s.phi, [[-1.0]], **TOL)
    for x in (s.chi, s.chih, s.thh, s.dh, s.deh):
        assert_allclose(x, [0.0], **TOL)

    # ---- step 0: xa = 2, received
    s1, out, chi = kernel.step(s, xa=np.array([2.0]), h=ones(1), gains=g, scheme="resilient")
    assert_allclose(chi, [2.0], **TOL)
    # v = du(-1) = 0 < eps2: reset, Phi(0) = Phi0 = -1
    assert bool(out.reset)
    assert_allclose(out.phi, [[-1.0]], **TOL)
    # chit = 2 - 0 = 2; bracket = 0 + l3*2 + 0 + 0 = 1; u = 1 - 0.5*(-1)*1/(1 + 1) = 1.25
    assert_allclose(out.chi_tilde, [2.0], **TOL)
    assert_allclose(out.u, [1.25], **TOL)
    # recorded observer values are those used at step 0 (all zero)
    for x in (out.chi_hat, out.theta_hat, out.d_hat, out.delta_hat):
        assert_allclose(x, [0.0], **TOL)
    # du = 0.25, p = -1*0.25 + 0 = -0.25
    # chih(1) = 0 + p + 0 + 0 + l3*2 = 0.75; thh(1) = l6*2 = 0.8
    # dh(1) = l7*p = -0.125; deh(1) = l8*p = -0.0625
    assert_allclose(s1.u, [1.25], **TOL)
    assert_allclose(s1.du, [0.25], **TOL)
    assert_allclose(s1.chi, [2.0], **TOL)
    assert_allclose(s1.chih, [0.75], **TOL)
    assert_allclose(s1.thh, [0.8], **TOL)
    assert_allclose(s1.dh, [-0.125], **TOL)
    assert_allclose(s1.deh, [-0.0625], **TOL)

    # ---- step 1: xa = 1.5, received
    s2, out, chi = kernel.step(s1, xa=np.array([1.5]), h=ones(1), gains=g, scheme="resilient")
    assert_allclose(chi, [1.5], **TOL)
    # dchi = -0.5, v = 0.25: Phi(1) = -1 + 0.5*(-0.5 + 0.25)*0.25/(1 + 1/16) = -1 - 1/34 = -35/34
    assert not bool(out.reset)
    assert_allclose(out.phi, [[-35 / 34]], **TOL)
    # chit = 1.5 - 0.75 = 0.75
    # bracket = 0.75 + 0.5*0.75 + l1*deh + l2*dh = 1.125 - 0.00625 - 0.025 = 1.09375 = 35/32
    # u(1) = 1.25 + 0.5*(35/34)*(35/32)/(1 + (35/34)^2) = 1.25 + 20825/76192
    assert_allclose(out.chi_tilde, [0.75], **TOL)
    assert_allclose(out.u, [1.25 + 20825 / 76192], **TOL)
    assert_allclose(out.chi_hat, [0.75], **TOL)
    assert_allclose(out.theta_hat, [0.8], **TOL)
    assert_allclose(out.d_hat, [-0.125], **TOL)
    assert_allclose(out.delta_hat, [-0.0625], **TOL)
    du = 20825 / 76192
    p = -35 / 34 * du + 0.8
    assert_allclose(s2.du, [du], **TOL)
    assert_allclose(s2.chih, [0.75 + p + L1 * -0.0625 + L2 * -0.125 + L3 * 0.75], **TOL)
    # thh(2) = 0.8 + l4*(-0.125) + l5*(-0.0625) + l6*0.75 = 0.8 - 0.03125 - 0.01875 + 0.3 = 1.05
    assert_allclose(s2.thh, [1.05], **TOL)
    assert_allclose(s2.dh, [-0.125 + L7 * p], **TOL)
    assert_allclose(s2.deh, [-0.0625 + L8 * p], **TOL)
    assert_allclose(s2.phi, [[-35 / 34]], **TOL)
    assert_allclose(s2.chi, [1.5], **TOL)


# ----------------------------------------------------------------------------- n = m = 1, baselines

@pytest.mark.parametrize("scheme", ["mfac", "dos-compensation"])
def test_baseline_scalar_first_two_steps_received(scheme):
    g = gains()
    s = kernel.initial_state(g, u_init=np.array([1.0]))
    s1, out, chi = kernel.step(s, np.array([2.0]), ones(1), g, scheme)
    # reset at k = 0, Phi(0) = -1; u(0) = 1 - 0.5*(-1)*2/(1 + 1) = 1.5
    assert bool(out.reset)
    assert_allclose(out.phi, [[-1.0]], **TOL)
    assert_allclose(out.u, [1.5], **TOL)
    # no observers: the recorded hats and chi-tilde are zero and stay zero
    for x in (out.chi_hat, out.chi_tilde, out.theta_hat, out.d_hat, out.delta_hat,
              s1.chih, s1.thh, s1.dh, s1.deh):
        assert_allclose(x, [0.0], **TOL)
    s2, out, chi = kernel.step(s1, np.array([1.5]), ones(1), g, scheme)
    # dchi = -0.5, v = 0.5: dchi - Phi v = 0, Phi(1) = -1 (no reset)
    # u(1) = 1.5 - 0.5*(-1)*1.5/2 = 1.875
    assert_allclose(chi, [1.5], **TOL)
    assert not bool(out.reset)
    assert_allclose(out.phi, [[-1.0]], **TOL)
    assert_allclose(out.u, [1.875], **TOL)
    assert_allclose(s2.du, [0.375], **TOL)


def test_baselines_scalar_step1_jammed_differ():
    g = gains()
    res = {}
    for scheme in ("mfac", "dos-compensation"):
        s = kernel.initial_state(g, u_init=np.array([1.0]))
        s, _, _ = kernel.step(s, np.array([2.0]), ones(1), g, scheme)
        res[scheme] = kernel.step(s, np.array([1.5]), np.zeros(1), g, scheme)
    # mfac: chi(1) = 0, dchi = -2, v = 0.5: Phi(1) = -1 + 0.5*(-2 + 0.5)*0.5/1.25 = -1.3
    #       u(1) = 1.5 - 0.5*(-1.3)*0/(1 + 1.69) = 1.5
    _, out, chi = res["mfac"]
    assert_allclose(chi, [0.0], **TOL)
    assert_allclose(out.phi, [[-1.3]], **TOL)
    assert_allclose(out.u, [1.5], **TOL)
    # dos-compensation: chi(1) = chi(0) = 2 (hold), dchi = 0:
    #       Phi(1) = -1 + 0.5*(0 + 0.5)*0.5/1.25 = -0.9, u(1) = 1.5 + 0.5*0.9*2/1.81 = 1.5 + 0.9/1.81
    _, out, chi = res["dos-compensation"]
    assert_allclose(chi, [2.0], **TOL)
    assert_allclose(out.phi, [[-0.9]], **TOL)
    assert_allclose(out.u, [1.5 + 0.9 / 1.81], **TOL)


def test_resilient_scalar_step1_jammed_holds_chi():
    g = gains()
    s = kernel.initial_state(g, u_init=np.array([1.0]))
    s, _, _ = kernel.step(s, np.array([2.0]), ones(1), g, "resilient")
    s2, out, chi = kernel.step(s, np.array([1.5]), np.zeros(1), g, "resilient")
    # chi(1) = chi(0) = 2; dchi = 0, v = 0.25: Phi(1) = -1 + 0.5*0.25*0.25/(17/16) = -1 + 1/34 = -33/34
    assert_allclose(chi, [2.0], **TOL)
    assert_allclose(out.phi, [[-33 / 34]], **TOL)
    # chit = 2 - 0.75 = 1.25; bracket = 0.75 + 0.625 - 0.00625 - 0.025 = 1.34375 = 43/32
    assert_allclose(out.chi_tilde, [1.25], **TOL)
    phi = -33 / 34
    assert_allclose(out.u, [1.25 - ETA * phi * (43 / 32) / (MU + phi * phi)], **TOL)


# ----------------------------------------------------------------------------- n = m = 2

def test_resilient_2x2_first_two_steps():
    g = gains(2, 2)
    s = kernel.initial_state(g, u_init=np.array([1.0, 2.0]))
    assert_allclose(s.phi, -np.eye(2), **TOL)

    # ---- step 0: xa = (2, -1)
    s1, out, chi = kernel.step(s, np.array([2.0, -1.0]), ones(2), g, "resilient")
    assert bool(out.reset)
    assert_allclose(out.phi, -np.eye(2), **TOL)
    # chit = (2, -1), bracket = l3*chit = (1, -0.5), ||-I||_2 = 1
    # u(0) = (1, 2) - 0.5*(-I)(1, -0.5)/2 = (1.25, 1.875)
    assert_allclose(out.chi_tilde, [2.0, -1.0], **TOL)
    assert_allclose(out.u, [1.25, 1.875], **TOL)
    # du = (0.25, -0.125), p = -du = (-0.25, 0.125)
    assert_allclose(s1.du, [0.25, -0.125], **TOL)
    assert_allclose(s1.chih, [0.75, -0.375], **TOL)       # p + l3*chit
    assert_allclose(s1.thh, [0.8, -0.4], **TOL)           # l6*chit
    assert_allclose(s1.dh, [-0.125, 0.0625], **TOL)       # l7*p
    assert_allclose(s1.deh, [-0.0625, 0.03125], **TOL)    # l8*p

    # ---- step 1: xa = (1.5, -0.5)
    s2, out, chi = kernel.step(s1, np.array([1.5, -0.5]), ones(2), g, "resilient")
    # dchi = (-0.5, 0.5), v = (0.25, -0.125), |v|^2 = 5/64, dchi - Phi v = (-0.25, 0.375)
    # Phi(1) = -I + 0.5 (-0.25, 0.375)(0.25, -0.125)^T / (69/64)
    #        = [[-71/69, 1/69], [3/69, -70.5/69]]
    # The off-diagonal entries left 0 for positive values: Phi0 is 0 there, no sign to keep.
    phi1 = np.array([[-71 / 69, 1 / 69], [3 / 69, -70.5 / 69]])
    assert not bool(out.reset)
    assert_allclose(out.phi, phi1, **TOL)
    chih, thh, dh, deh = (np.array(x) for x in ([0.75, -0.375], [0.8, -0.4], [-0.125, 0.0625],
                                                  [-0.0625, 0.03125]))
    chit = np.array([1.5, -0.5]) - chih                      # (0.75, -0.125)
    assert_allclose(out.chi_tilde, [0.75, -0.125], **TOL)
    bracket = chih + L3 * chit + L1 * deh + L2 * dh          # (1.09375, -0.421875)
    assert_allclose(bracket, [1.09375, -0.421875], **TOL)
    nrm = norm2_by_hand(phi1)
    u1 = np.array([1.25, 1.875]) - ETA * (phi1.T @ bracket) / (MU + nrm ** 2)
    assert_allclose(out.u, u1, **TOL)
    assert_allclose(out.chi_hat, chih, **TOL)
    assert_allclose(out.theta_hat, thh, **TOL)
    assert_allclose(out.d_hat, dh, **TOL)
    assert_allclose(out.delta_hat, deh, **TOL)
    du = u1 - np.array([1.25, 1.875])
    p = phi1 @ du + thh
    assert_allclose(s2.du, du, **TOL)
    assert_allclose(s2.chih, chih + p + L1 * deh + L2 * dh + L3 * chit, **TOL)
    assert_allclose(s2.thh, thh + L4 * dh + L5 * deh + L6 * chit, **TOL)
    assert_allclose(s2.dh, dh + L7 * p, **TOL)
    assert_allclose(s2.deh, deh + L8 * p, **TOL)


@pytest.mark.parametrize("scheme, chi1, phi1", [
    # mfac: chi(1) = H xa = (1.5, 0); dchi = (-0.5, 1); dchi - Phi v = (0, 0.75)
    #   Phi(1) = -I + 0.5 (0, 0.75)(0.5, -0.25)^T / (21/16) = [[-1, 0], [1/7, -15/14]]
    ("mfac", [1.5, 0.0], [[-1.0, 0.0], [1 / 7, -15 / 14]]),
    # dos-compensation: chi(1) = (1.5, chi_2(0)) = (1.5, -1); dchi = (-0.5, 0); dchi - Phi v = (0, -0.25)
    #   Phi(1) = -I + 0.5 (0, -0.25)(0.5, -0.25)^T / (21/16) = [[-1, 0], [-1/21, -41/42]]
    ("dos-compensation", [1.5, -1.0], [[-1.0, 0.0], [-1 / 21, -41 / 42]]),
])
def test_baseline_2x2_first_two_steps_partial_dos(scheme, chi1, phi1):
    g = gains(2, 2)
    s = kernel.initial_state(g, u_init=np.array([1.0, 2.0]))
    s1, out, chi = kernel.step(s, np.array([2.0, -1.0]), ones(2), g, scheme)
    # u(0) = (1, 2) - 0.5*(-I)(2, -1)/2 = (1.5, 1.75)
    assert bool(out.reset)
    assert_allclose(out.u, [1.5, 1.75], **TOL)
    assert_allclose(s1.du, [0.5, -0.25], **TOL)
    # step 1: component 2 jammed
    s2, out, chi = kernel.step(s1, np.array([1.5, -0.5]), np.array([1.0, 0.0]), g, scheme)
    phi1 = np.array(phi1)
    assert_allclose(chi, chi1, **TOL)
    assert not bool(out.reset)
    assert_allclose(out.phi, phi1, **TOL)
    u1 = np.array([1.5, 1.75]) - ETA * (phi1.T @ np.array(chi1)) / (MU + norm2_by_hand(phi1) ** 2)
    assert_allclose(out.u, u1, **TOL)
    assert_allclose(s2.chi, chi1, **TOL)


# ----------------------------------------------------------------------------- reset rule (step 6)

def test_reset_norm_below_eps1():
    # Phi(k-1) = -0.5, v = 1, dchi = Phi v = -0.5: the update is zero, Phi(k) = -0.5, ||Phi|| = 0.5
    st = state(u=[0.0], du=[1.0], phi=[[-0.5]], chi=[0.5])
    chi = np.array([0.0])
    _, out = kernel.controller_step(st, chi, gains(eps1=0.6), "mfac")
    assert bool(out.reset)
    assert_allclose(out.phi, [[-1.0]], **TOL)
    _, out = kernel.controller_step(st, chi, gains(eps1=0.4), "mfac")
    assert not bool(out.reset)
    assert_allclose(out.phi, [[-0.5]], **TOL)
    # the test is strict: ||Phi|| = eps1 does not reset
    _, out = kernel.controller_step(st, chi, gains(eps1=0.5), "mfac")
    assert not bool(out.reset)


def test_reset_small_increment_below_eps2():
    # v = du(k-1) = 1e-3; dchi = Phi v so that Phi(k) = Phi(k-1) = -0.7 apart from the reset
    st = state(u=[0.0], du=[1e-3], phi=[[-0.7]], chi=[0.0])
    chi = np.array([-0.7e-3])
    _, out = kernel.controller_step(st, chi, gains(eps2=1e-2), "mfac")
    assert bool(out.reset)
    assert_allclose(out.phi, [[-1.0]], **TOL)
    _, out = kernel.controller_step(st, chi, gains(eps2=1e-4), "mfac")
    assert not bool(out.reset)
    assert_allclose(out.phi, [[-0.7]], **TOL)
    # |v| = eps2 exactly: strict test, no reset
    st = state(u=[0.0], du=[0.5], phi=[[-0.7]], chi=[0.0])
    _, out = kernel.controller_step(st, np.array([-0.35]), gains(eps2=0.5), "mfac")
    assert not bool(out.reset)
    assert_allclose(out.phi, [[-0.7]], **TOL)


@pytest.mark.parametrize("scheme", kernel.SCHEMES)
def test_reset_at_k0_default_eps2_and_not_with_eps2_zero(scheme):
    # Default eps2 = 1e-5: at k = 0, v = du(-1) = 0 < eps2, the reset fires.
    # eps2 = 0: |v| = 0 < 0 is false, so nothing fires; but with v = 0 the update term
    # rho (dchi - Phi v) v^T / (lambda + 0) is exactly 0, so Phi(0) = Phi(-1) = Phi0
    # anyway and u(0) is the same. Only the recorded flag differs.
    xa = np.array([2.0, -1.0])
    phi0 = np.array([[-1.0, 0.0], [0.5, -2.0]])
    outs = {}
    for eps2 in (1e-5, 0.0):
        g = gains(2, 2, phi0=phi0, eps2=eps2)
        s = kernel.initial_state(g, u_init=np.zeros(2))
        _, outs[eps2], _ = kernel.step(s, xa, ones(2), g, scheme)
    assert bool(outs[1e-5].reset)
    assert not bool(outs[0.0].reset)
    assert_allclose(outs[1e-5].phi, phi0, **TOL)
    assert_allclose(outs[0.0].phi, phi0, **TOL)
    assert_allclose(outs[1e-5].u, outs[0.0].u, **TOL)


def test_eps2_zero_and_zero_increment_keeps_previous_phi():
    # Later in a run (Phi(k-1) != Phi0), v = 0 with eps2 = 0 keeps Phi(k-1), not Phi0.
    st = state(u=[0.3], du=[0.0], phi=[[-0.7]], chi=[1.0])
    _, out = kernel.controller_step(st, np.array([5.0]), gains(eps2=0.0), "mfac")
    assert not bool(out.reset)
    assert_allclose(out.phi, [[-0.7]], **TOL)
    # u = 0.3 - 0.5*(-0.7)*5/(1 + 0.49) = 0.3 + 1.75/1.49
    assert_allclose(out.u, [0.3 + 1.75 / 1.49], **TOL)
    _, out = kernel.controller_step(st, np.array([5.0]), gains(), "mfac")
    assert bool(out.reset)
    assert_allclose(out.phi, [[-1.0]], **TOL)


def test_reset_sign_flip_resets_whole_matrix_to_phi0():
    phi0 = np.array([[-1.0, 0.5], [0.0, -2.0]])
    # Phi(k-1) = [[-0.01, 0.3], [0, -1.5]], v = (1, 0), dchi = (1, 0):
    # dchi - Phi v = (1.01, 0); Phi(k) = Phi(k-1) + 0.5 (1.01, 0)(1, 0)^T / 2
    #   = [[0.2425, 0.3], [0, -1.5]]: entry (0,0) flipped to + while Phi0_00 = -1
    st = state(u=[0.0, 0.0], du=[1.0, 0.0], phi=[[-0.01, 0.3], [0.0, -1.5]], chi=[0.0, 0.0])
    _, out = kernel.controller_step(st, np.array([1.0, 0.0]), gains(2, 2, phi0=phi0), "mfac")
    assert bool(out.reset)
    # the whole matrix is Phi0 (entries (0,1) and (1,1) too, not only the flipped one)
    assert_allclose(out.phi, phi0, **TOL)
    # control law uses the reset Phi: ||Phi0||_2, u = -0.5 Phi0^T (1, 0)/(1 + ||Phi0||^2)
    u = -ETA * (phi0.T @ np.array([1.0, 0.0])) / (MU + norm2_by_hand(phi0) ** 2)
    assert_allclose(out.u, u, **TOL)
    # smaller step: dchi = (0, 0) gives dchi - Phi v = (0.01, 0), entry (0,0) = -0.01 + 0.0025 < 0
    _, out = kernel.controller_step(st, np.array([0.0, 0.0]), gains(2, 2, phi0=phi0), "mfac")
    assert not bool(out.reset)
    assert_allclose(out.phi, [[-0.0075, 0.3], [0.0, -1.5]], **TOL)


def test_sign_change_where_phi0_is_zero_does_not_reset():
    # Phi0 = -I; Phi(k-1)_01 = 0.01 > 0, v = (0, 1), dchi = (-1, -1):
    # dchi - Phi v = (-1.01, 0); Phi(k)_01 = 0.01 + 0.5*(-1.01)/2 = -0.2425 (sign change)
    st = state(u=[0.0, 0.0], du=[0.0, 1.0], phi=[[-1.0, 0.01], [0.0, -1.0]], chi=[0.0, 0.0])
    _, out = kernel.controller_step(st, np.array([-1.0, -1.0]), gains(2, 2), "mfac")
    assert not bool(out.reset)
    assert_allclose(out.phi, [[-1.0, -0.2425], [0.0, -1.0]], **TOL)


def test_entry_becoming_exactly_zero_counts_as_sign_change():
    # Phi0 = -I; Phi(k-1) = diag(-0.5, -1), v = (1, 0), dchi = (1.5, 0):
    # dchi - Phi v = (2, 0); Phi(k)_00 = -0.5 + 0.5*2*1/(1 + 1) = 0 exactly; ||Phi(k)|| = 1 > eps1
    st = state(u=[0.0, 0.0], du=[1.0, 0.0], phi=[[-0.5, 0.0], [0.0, -1.0]], chi=[0.0, 0.0])
    g = gains(2, 2, eps1=0.0)
    _, out = kernel.controller_step(st, np.array([1.5, 0.0]), g, "mfac")
    assert bool(out.reset)
    assert_allclose(out.phi, -np.eye(2), **TOL)
    # with Phi0_00 = 0 the same zero entry has no sign to keep: no reset
    phi0 = np.array([[0.0, 0.0], [0.0, -1.0]])
    _, out = kernel.controller_step(st, np.array([1.5, 0.0]), gains(2, 2, eps1=0.0, phi0=phi0), "mfac")
    assert not bool(out.reset)
    assert_allclose(out.phi, [[0.0, 0.0], [0.0, -1.0]], **TOL)


def test_matrix_norm_fro_vs_2_in_reset_test():
    # Phi(k) = diag(-0.5, -0.5): ||.||_2 = 0.5, ||.||_F = sqrt(0.5) = 0.7071...
    # v = (1, 0), dchi = Phi v = (-0.5, 0): the update is zero.
    st = state(u=[0.0, 0.0], du=[1.0, 0.0], phi=-0.5 * np.eye(2), chi=[0.5, 0.0])
    chi = np.array([0.0, 0.0])
    _, out = kernel.controller_step(st, chi, gains(2, 2, eps1=0.6, matrix_norm="2"), "mfac")
    assert bool(out.reset)
    assert_allclose(out.phi, -np.eye(2), **TOL)
    _, out = kernel.controller_step(st, chi, gains(2, 2, eps1=0.6, matrix_norm="fro"), "mfac")
    assert not bool(out.reset)
    assert_allclose(out.phi, -0.5 * np.eye(2), **TOL)


@pytest.mark.parametrize("scheme", kernel.SCHEMES)
def test_matrix_norm_fro_vs_2_in_control_law(scheme):
    # k = 0: Phi(0) = -I, ||-I||_2^2 = 1, ||-I||_F^2 = 2.
    # baselines: u(0) = eta chi/(mu + ||Phi||^2); resilient: eta l3 chi/(mu + ||Phi||^2)
    xa = np.array([2.0, -1.0])
    c = 1.0 if scheme != "resilient" else L3
    for kind, denom in (("2", 2.0), ("fro", 3.0)):
        g = gains(2, 2, matrix_norm=kind)
        s = kernel.initial_state(g, u_init=np.zeros(2))
        _, out, _ = kernel.step(s, xa, ones(2), g, scheme)
        assert_allclose(out.u, ETA * c * xa / denom, **TOL)


@pytest.mark.parametrize("kind", kernel.MATRIX_NORMS)
def test_matrix_norm_fro_vs_2_in_control_law_non_diagonal(kind):
    # Phi(k-1) = [[-1, 1], [0, -1]], v = (1, 0), chi(k-1) = (1, 0), chi(k) = (0, 1):
    # dchi - Phi v = (-1, 1) - (-1, 0) = (0, 1); Phi(k) = Phi(k-1) + 0.5 (0, 1)(1, 0)^T / 2
    #   = [[-1, 1], [0.25, -1]]: ||.||_F^2 = 3.0625, ||.||_2^2 from the Gram matrix
    st = state(u=[0.0, 0.0], du=[1.0, 0.0], phi=[[-1.0, 1.0], [0.0, -1.0]], chi=[1.0, 0.0])
    chi = np.array([0.0, 1.0])
    _, out = kernel.controller_step(st, chi, gains(2, 2, matrix_norm=kind), "mfac")
    phik = np.array([[-1.0, 1.0], [0.25, -1.0]])
    assert not bool(out.reset)
    assert_allclose(out.phi, phik, **TOL)
    nsq = 3.0625 if kind == "fro" else norm2_by_hand(phik) ** 2
    assert_allclose(out.u, -ETA * (phik.T @ chi) / (MU + nsq), **TOL)
    # Phi^T chi = (0.25, -1): u = -0.5 (0.25, -1)/(1 + nsq)
    assert_allclose(out.u, [-0.125 / (1 + nsq), 0.5 / (1 + nsq)], **TOL)


def test_unknown_scheme_and_matrix_norm_are_errors():
    g = gains()
    s = kernel.initial_state(g, u_init=np.zeros(1))
    with pytest.raises(ValueError, match="scheme"):
        kernel.controller_step(s, np.ones(1), g, "pid")
    with pytest.raises(ValueError, match="matrix_norm"):
        kernel.controller_step(s, np.ones(1), gains(matrix_norm="inf"), "mfac")


# ----------------------------------------------------------------------------- DoS hold (step 4)

def test_dos_compensate_per_component():
    prev = np.array([1.0, 2.0, 3.0])
    xa = np.array([10.0, 20.0, 30.0])
    h = np.array([1.0, 0.0, 1.0])
    assert_allclose(kernel.dos_compensate(prev, xa, h, hold=True), [10.0, 2.0, 30.0], **TOL)
    assert_allclose(kernel.dos_compensate(prev, xa, h, hold=False), [10.0, 0.0, 30.0], **TOL)
    assert_allclose(kernel.dos_compensate(prev, xa, np.zeros(3), hold=True), prev, **TOL)
    assert_allclose(kernel.dos_compensate(prev, xa, np.ones(3), hold=True), xa, **TOL)


@pytest.mark.parametrize("scheme", kernel.SCHEMES)
def test_chi_minus_one_is_zero(scheme):
    # jammed at k = 0: the hold returns chi(-1) = 0; mfac reads 0 too
    g = gains(2, 2)
    s = kernel.initial_state(g, u_init=np.array([0.8, 0.4]))
    _, out, chi = kernel.step(s, np.array([3.0, -4.0]), np.zeros(2), g, scheme)
    assert_allclose(chi, [0.0, 0.0], **TOL)
    # chi = 0 and all hats 0: bracket = 0, u(0) = u(-1)
    assert_allclose(out.u, [0.8, 0.4], **TOL)


@pytest.mark.parametrize("scheme, expected", [
    # xa(k) = (k+1, -(k+1)); component 0 jammed at k = 1, 2; component 1 jammed at k = 2, 3
    ("dos-compensation", [[1, -1], [1, -2], [1, -2], [4, -2], [5, -5]]),
    ("resilient", [[1, -1], [1, -2], [1, -2], [4, -2], [5, -5]]),
    ("mfac", [[1, -1], [0, -2], [0, 0], [4, 0], [5, -5]]),
])
def test_chi_hold_over_consecutive_jammed_steps(scheme, expected):
    h = np.array([[1, 1], [0, 1], [0, 0], [1, 0], [1, 1]], dtype=float)
    g = gains(2, 2)
    s = kernel.initial_state(g, u_init=np.zeros(2))
    chis = []
    for k in range(5):
        s, _, chi = kernel.step(s, np.array([k + 1.0, -(k + 1.0)]), h[k], g, scheme)
        chis.append(chi)
        assert_allclose(s.chi, chi, **TOL)
    assert_allclose(np.array(chis), np.array(expected, dtype=float), **TOL)


# ----------------------------------------------------------------------------- l1/l2 pairing

def test_l1_pairs_with_delta_hat_and_l2_with_d_hat():
    # chi = chih (chit = 0), thh = 0, dh = 1, deh = 3, v = 0 (reset, Phi = -1)
    # l1 = 0.1, l2 = 0.5, l4 = 0.3, l5 = 0.7, others 0
    l = (0.1, 0.5, 0.0, 0.3, 0.7, 0.0, 0.0, 0.0)
    st = state(u=[0.0], du=[0.0], phi=[[-1.0]], chi=[0.0], chih=[0.0], thh=[0.0], dh=[1.0], deh=[3.0])
    nxt, out = kernel.controller_step(st, np.array([0.0]), gains(l=l), "resilient")
    # bracket = chih + l3 chit + l1 deh + l2 dh = 0.1*3 + 0.5*1 = 0.8 (swapped would be 1.6)
    # u = 0 - 0.5*(-1)*0.8/(1 + 1) = 0.2
    assert_allclose(out.u, [0.2], **TOL)
    # p = -1*0.2 + 0 = -0.2; chih+ = 0 + p + l1 deh + l2 dh = -0.2 + 0.8 = 0.6
    assert_allclose(nxt.chih, [0.6], **TOL)
    # thh+ = l4 dh + l5 deh = 0.3 + 2.1 = 2.4 (swapped would be 0.9 + 0.7 = 1.6)
    assert_allclose(nxt.thh, [2.4], **TOL)
    assert_allclose(out.d_hat, [1.0], **TOL)
    assert_allclose(out.delta_hat, [3.0], **TOL)


@pytest.mark.parametrize("dh, deh, u, chih", [
    # only d-hat nonzero, l1 = 1, l2 = 0: d-hat must not enter (u = 0, chih+ = 0)
    (1.0, 0.0, 0.0, 0.0),
    # only delta-hat nonzero: bracket = l1*2 = 2, u = 0.5*2/2 = 0.5, p = -0.5, chih+ = -0.5 + 2 = 1.5
    (0.0, 2.0, 0.5, 1.5),
])
def test_l1_isolated(dh, deh, u, chih):
    l = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    st = state(u=[0.0], du=[0.0], phi=[[-1.0]], dh=[dh], deh=[deh])
    nxt, out = kernel.controller_step(st, np.array([0.0]), gains(l=l), "resilient")
    assert_allclose(out.u, [u], **TOL)
    assert_allclose(nxt.chih, [chih], **TOL)


def test_l7_l8_drive_d_hat_and_delta_hat_by_p():
    # thh = 1 and chi = 0 so that p = Phi du + thh; l7 = 0.5, l8 = 0.25, others 0
    l = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.25)
    st = state(u=[0.0], du=[0.0], phi=[[-1.0]], chi=[0.0], chih=[2.0], thh=[1.0])
    nxt, out = kernel.controller_step(st, np.array([0.0]), gains(l=l), "resilient")
    # bracket = chih = 2, u = 0.5*2/2 = 0.5, p = -0.5 + 1 = 0.5
    assert_allclose(out.u, [0.5], **TOL)
    assert_allclose(out.chi_tilde, [-2.0], **TOL)
    assert_allclose(nxt.chih, [2.5], **TOL)
    assert_allclose(nxt.dh, [0.25], **TOL)
    assert_allclose(nxt.deh, [0.125], **TOL)
    assert_allclose(nxt.thh, [1.0], **TOL)


# ----------------------------------------------------------------------------- n != m

def test_n2_m3_mfac_two_steps():
    g = gains(2, 3)
    s = kernel.initial_state(g, u_init=np.array([1.0, 2.0, 3.0]))
    assert s.u.shape == (3,) and s.du.shape == (3,) and s.phi.shape == (2, 3) and s.chi.shape == (2,)
    assert_allclose(s.phi, [[-1, 0, 0], [0, -1, 0]], **TOL)
    s1, out, chi = kernel.step(s, np.array([2.0, -1.0]), ones(2), g, "mfac")
    assert out.u.shape == (3,) and out.phi.shape == (2, 3) and chi.shape == (2,)
    # u(0) = (1, 2, 3) - 0.5 Phi0^T (2, -1)/2 = (1, 2, 3) + 0.25 (2, -1, 0) = (1.5, 1.75, 3)
    assert_allclose(out.u, [1.5, 1.75, 3.0], **TOL)
    s2, out, chi = kernel.step(s1, np.array([1.0, 1.0]), ones(2), g, "mfac")
    # dchi = (-1, 2), v = (0.5, -0.25, 0), |v|^2 = 5/16, dchi - Phi0 v = (-0.5, 1.75)
    # Phi(1) = Phi0 + 0.5 (-0.5, 1.75)(0.5, -0.25, 0)^T / (21/16) = [[-23/21, 1/21, 0], [1/3, -7/6, 0]]
    phi1 = np.array([[-23 / 21, 1 / 21, 0.0], [1 / 3, -7 / 6, 0.0]])
    assert not bool(out.reset)
    assert_allclose(out.phi, phi1, **TOL)
    u1 = np.array([1.5, 1.75, 3.0]) - ETA * (phi1.T @ np.array([1.0, 1.0])) / (MU + norm2_by_hand(phi1) ** 2)
    assert_allclose(out.u, u1, **TOL)
    assert_allclose(out.u[2], 3.0, **TOL)   # the third input has a zero column in Phi


def test_n2_m3_resilient_step0():
    g = gains(2, 3)
    s = kernel.initial_state(g, u_init=np.array([1.0, 2.0, 3.0]))
    s1, out, _ = kernel.step(s, np.array([2.0, -1.0]), ones(2), g, "resilient")
    # bracket = l3 chit = (1, -0.5); u(0) = (1, 2, 3) + 0.25 (1, -0.5, 0) = (1.25, 1.875, 3)
    assert_allclose(out.u, [1.25, 1.875, 3.0], **TOL)
    for x in (s1.chih, s1.thh, s1.dh, s1.deh, out.chi_tilde):
        assert x.shape == (2,)
    # p = Phi0 du = (-0.25, 0.125)
    assert_allclose(s1.chih, [0.75, -0.375], **TOL)
    assert_allclose(s1.thh, [0.8, -0.4], **TOL)
    assert_allclose(s1.dh, [-0.125, 0.0625], **TOL)
    assert_allclose(s1.deh, [-0.0625, 0.03125], **TOL)


def test_n3_m1_two_steps():
    g = gains(3, 1)
    s = kernel.initial_state(g, u_init=np.array([1.0]))
    assert_allclose(s.phi, [[-1.0], [0.0], [0.0]], **TOL)
    s1, out, chi = kernel.step(s, np.array([2.0, -1.0, 4.0]), ones(3), g, "mfac")
    assert out.u.shape == (1,) and out.phi.shape == (3, 1) and chi.shape == (3,)
    # u(0) = 1 - 0.5*(-2)/2 = 1.5
    assert_allclose(out.u, [1.5], **TOL)
    _, out, _ = kernel.step(s1, np.array([1.0, 0.0, 3.0]), ones(3), g, "mfac")
    # dchi = (-1, 1, -1), v = 0.5, dchi - Phi0 v = (-0.5, 1, -1)
    # Phi(1) = Phi0 + 0.5 * 0.5 (-0.5, 1, -1)/1.25 = (-1.1, 0.2, -0.2)^T; ||Phi||^2 = 1.29
    # u(1) = 1.5 - 0.5 * (-1.1*1 + 0 - 0.2*3)/(1 + 1.29) = 1.5 + 0.85/2.29
    assert not bool(out.reset)
    assert_allclose(out.phi, [[-1.1], [0.2], [-0.2]], **TOL)
    assert_allclose(out.u, [1.5 + 0.85 / 2.29], **TOL)


def test_n3_m1_resilient_step0():
    g = gains(3, 1)
    s = kernel.initial_state(g, u_init=np.array([1.0]))
    s1, out, _ = kernel.step(s, np.array([2.0, -1.0, 4.0]), ones(3), g, "resilient")
    # bracket = 0.5 (2, -1, 4) = (1, -0.5, 2); Phi0^T bracket = -1; u(0) = 1 + 0.5/2 = 1.25
    assert_allclose(out.u, [1.25], **TOL)
    # p = Phi0 * 0.25 = (-0.25, 0, 0)
    assert_allclose(s1.chih, [0.75, -0.5, 2.0], **TOL)
    assert_allclose(s1.thh, [0.8, -0.4, 1.6], **TOL)
    assert_allclose(s1.dh, [-0.125, 0.0, 0.0], **TOL)
    assert_allclose(s1.deh, [-0.0625, 0.0, 0.0], **TOL)


# ----------------------------------------------------------------------------- batch axes

@pytest.mark.parametrize("matrix_norm", kernel.MATRIX_NORMS)
@pytest.mark.parametrize("scheme", kernel.SCHEMES)
def test_batch_equals_loop_over_single_agents(scheme, matrix_norm):
    B, N, n, m, T = 3, 2, 2, 3, 8
    rng = np.random.default_rng(7)
    eta = np.array([[0.1], [0.5], [1.0]])
    rho = np.array([[0.1], [0.3], [0.9]])
    mu = np.array([[1.0], [0.5], [2.0]])
    l = rng.uniform(0.0, 0.6, size=(B, 1, 8))
    phi0 = np.array([[-1.0, 0.2, 0.0], [0.0, -0.8, 0.1]])
    u_init = rng.normal(size=(B, N, m))
    xa = rng.normal(size=(T, B, N, n))
    h = (rng.uniform(size=(T, B, N, n)) > 0.3).astype(float)
    gb = kernel.Gains(eta=eta, rho=rho, lam=1.0, mu=mu, l=l, phi0=phi0, matrix_norm=matrix_norm)
    sb = kernel.initial_state(gb, u_init=u_init)
    assert sb.phi.shape == (B, N, n, m) and sb.chih.shape == (B, N, n)
    outs_b = []
    for k in range(T):
        sb, out, chi = kernel.step(sb, xa[k], h[k], gb, scheme)
        outs_b.append((out, chi))
    assert outs_b[0][0].u.shape == (B, N, m)
    assert outs_b[0][0].reset.shape == (B, N)
    n_reset = 0
    for b in range(B):
        g1 = kernel.Gains(eta=float(eta[b, 0]), rho=float(rho[b, 0]), lam=1.0, mu=float(mu[b, 0]),
                          l=l[b, 0], phi0=phi0, matrix_norm=matrix_norm)
        for i in range(N):
            s1 = kernel.initial_state(g1, u_init=u_init[b, i])
            for k in range(T):
                s1, out1, chi1 = kernel.step(s1, xa[k, b, i], h[k, b, i], g1, scheme)
                ob, chib = outs_b[k]
                assert_allclose(chib[b, i], chi1, **TOL)
                for name in kernel.StepOutput._fields:
                    if name == "reset":
                        assert bool(ob.reset[b, i]) == bool(out1.reset)
                    else:
                        assert_allclose(getattr(ob, name)[b, i], getattr(out1, name), err_msg=name, **TOL)
                n_reset += bool(out1.reset)
            for name in kernel.State._fields:
                assert_allclose(getattr(sb, name)[b, i], getattr(s1, name), err_msg=name, **TOL)
    # the runs do leave the k = 0 reset behind (so the comparison covers the update, not only Phi0)
    assert n_reset < B * N * T


# --------------------------------------------------------------------------- neighbour lists (sparse step 2)

def test_neighbor_lists_by_hand():
    a = np.array([[0.0, 2.0, 0.5], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    indptr, nbr, w = kernel.neighbor_lists(a)
    assert indptr.tolist() == [0, 2, 2, 3]
    assert nbr.tolist() == [1, 2, 0]
    assert w.tolist() == [2.0, 0.5, 1.0]


def _dense_xi(a, g, y, y0):
    """Step 2 as the dense double sum, in plain Python."""
    N, n = y.shape
    out = np.zeros((N, n))
    for i in range(N):
        for c in range(n):
            acc = 0.0
            for j in range(N):
                acc += a[i, j] * (y[j, c] - y[i, c])
            if y0 is not None:
                acc += g[i] * (y0[c] - y[i, c])
            out[i, c] = acc
    return out


def test_neighbour_list_step_equals_the_dense_sum():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=60, deadline=None)
    @given(N=st.integers(1, 12), n=st.integers(1, 3), density=st.floats(0.0, 1.0), seed=st.integers(0, 2**31),
           leader=st.booleans())
    def check(N, n, density, seed, leader):
        rng = np.random.default_rng(seed)
        a = np.where(rng.random((N, N)) < density, rng.uniform(0.1, 3.0, (N, N)), 0.0)
        np.fill_diagonal(a, 0.0)
        g = np.where(rng.random(N) < 0.5, rng.uniform(0.1, 2.0, N), 0.0)
        y = rng.normal(size=(N, n)) * 10.0 ** rng.integers(-3, 4)
        y0 = rng.normal(size=n) if leader else None
        got = kernel.neighborhood_error(a, g, y, y0)
        # summing over the non-zero weights in ascending j is the dense sum to the bit
        np.testing.assert_array_equal(got, _dense_xi(a, g, y, y0))

    check()
