"""rmfac.analysis.checks.dos: smallest kappa / Xi0 of the DoS assumptions (docs/algorithm.rst "DoS assumptions")."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from rmfac.analysis.checks.dos import dos_assumptions, onset_flags

import rmfac

TOL = {"rtol": 0, "atol": 1e-12}


def brute(h, tau_d, t_a):
    """O(T^2) double loop over all windows [k0, k), 0 <= k0 <= k <= T, straight from the definitions."""
    T = len(h)
    prev = np.concatenate([[1.0], h[:-1]])
    onset = ((h == 0) & (prev == 1)).astype(int)
    jam = (h == 0).astype(int)
    kappa = xi0 = 0.0
    for k0 in range(T + 1):  # all k >= k0 at once: n(k0, k) by direct counting from k0
        length = np.arange(T + 1 - k0)
        n = np.concatenate([[0], np.cumsum(onset[k0:])])
        x = np.concatenate([[0], np.cumsum(jam[k0:])])
        kappa = max(kappa, float(np.max(n - length / tau_d)))
        xi0 = max(xi0, float(np.max(x - length / t_a)))
    return kappa, xi0


def brute_largest(h, kappa, events):
    """Largest rate-inverse r with sum(events[k0:k]) <= kappa + (k - k0)/r for every window."""
    T = len(h)
    best = math.inf
    for k0 in range(T + 1):
        for k in range(k0 + 1, T + 1):
            n = events[k0:k].sum()
            if n > kappa:
                best = min(best, (k - k0) / (n - kappa))
    return best


def schedule(T, intervals):
    h = np.ones(T)
    for a, b in intervals:
        h[a:b] = 0
    return h


def test_no_dos_gives_zero():
    a = dos_assumptions(np.ones((50, 3, 2)), tau_d=10, t_a=5)
    assert a.kappa.shape == a.xi0.shape == (3, 2)
    assert_array_equal(a.kappa, 0.0)
    assert_array_equal(a.xi0, 0.0)
    assert_array_equal(a.onsets, 0)
    assert_array_equal(a.jammed, 0)
    assert_array_equal(a.jammed_fraction, 0.0)
    assert_array_equal(a.kappa_window, 0)
    assert a.steps == 50
    assert a.largest_tau_d(0.0).tolist() == [[math.inf] * 2] * 3


@pytest.mark.parametrize("start", [0, 7, 99])
def test_single_interval_by_hand(start):
    # one onset: the worst window is [onset, onset + 1): kappa = 1 - 1/tau_D;
    # L jammed steps: the worst window is the interval itself: Xi0 = L - L/T_a (T_a >= 1)
    L = 1 if start == 99 else 12
    h = schedule(100, [(start, start + L)])
    a = dos_assumptions(h, tau_d=40, t_a=4)
    assert_allclose(a.kappa, 1 - 1 / 40, **TOL)
    assert_allclose(a.xi0, L * (1 - 1 / 4), **TOL)
    assert a.onsets == 1 and a.jammed == L
    assert a.kappa_window.tolist() == [start, start + 1]
    assert a.xi0_window.tolist() == [start, start + L]
    assert_allclose(a.jammed_fraction, L / 100, **TOL)


def test_rates_at_most_one_need_no_constant():
    h = schedule(30, [(3, 20)])
    # T_a <= 1: at most one jammed step per step is allowed, never exceeded
    assert float(dos_assumptions(h, tau_d=1, t_a=1).xi0) == 0.0
    assert float(dos_assumptions(h, tau_d=0.5, t_a=0.25).kappa) == 0.0
    # infinite rates: kappa = all onsets, Xi0 = all jammed steps
    a = dos_assumptions(schedule(30, [(3, 5), (10, 12)]), tau_d=math.inf, t_a=math.inf)
    assert float(a.kappa) == 2.0 and float(a.xi0) == 4.0


def test_periodic_bursts_by_hand():
    # 5 bursts of L = 3 jammed steps every P = 10 steps, starting at 2 (onsets 2, 12, ..., 42), T = 60.
    P, L, q = 10, 3, 5
    h = schedule(60, [(2 + j * P, 2 + j * P + L) for j in range(q)])
    # windows [s_a, s_b + 1) with j = b - a: (j + 1) - (j P + 1)/tau
    # P < tau: take all: q - ((q - 1) P + 1)/tau
    assert_allclose(dos_assumptions(h, tau_d=20, t_a=1).kappa, q - ((q - 1) * P + 1) / 20, **TOL)   # 2.95
    # P > tau: one onset: 1 - 1/tau
    assert_allclose(dos_assumptions(h, tau_d=5, t_a=1).kappa, 1 - 1 / 5, **TOL)
    # windows [start_a, end_b): L (1 - 1/T_a) + j (L - P/T_a)
    # L/P > 1/T_a (T_a = 5): all bursts: 3 * 0.8 + 4 * (3 - 2) = 6.4
    assert_allclose(dos_assumptions(h, tau_d=5, t_a=5).xi0, L * (1 - 1 / 5) + (q - 1) * (L - P / 5), **TOL)
    # L/P < 1/T_a (T_a = 2): one burst: 1.5
    assert_allclose(dos_assumptions(h, tau_d=5, t_a=2).xi0, L * (1 - 1 / 2), **TOL)
    a = dos_assumptions(h, tau_d=20, t_a=5)
    assert a.onsets == q and a.jammed == q * L
    assert a.kappa_window.tolist() == [2, 43] and a.xi0_window.tolist() == [2, 45]


def test_paper_schedule_tau100_ta10():
    h = rmfac.paper_scenario("leader-follower").dos_flags()          # (1500, 6, 2), same for all channels
    a = dos_assumptions(h, tau_d=100, t_a=10)
    # onsets 150, 420, 640, 880, 1150, 1400 are >= 220 apart > tau_D: one onset is worst, 1 - 1/100
    assert_allclose(a.kappa, 0.99, **TOL)
    # jammed runs 40, 20, 60, 20, 70, 20: the worst window is [150, 1220): 210 jammed - 1070/10 = 103
    assert_allclose(a.xi0, 103.0, **TOL)
    assert (a.xi0_window == [150, 1220]).all()
    assert (a.onsets == 6).all() and (a.jammed == 230).all()
    assert_allclose(a.jammed_fraction, 230 / 1500, **TOL)
    k, x = brute(h[:, 0, 0], 100, 10)
    assert_allclose([k, x], [0.99, 103.0], **TOL)


@pytest.mark.parametrize("seed", range(8))
def test_against_brute_force_random(seed):
    rng = np.random.default_rng(seed)
    T = int(rng.integers(1, 70))
    h = (rng.random(T) > rng.uniform(0.1, 0.8)).astype(float)
    tau_d, t_a = float(rng.uniform(0.5, 30)), float(rng.uniform(0.5, 8))
    a = dos_assumptions(h, tau_d=tau_d, t_a=t_a)
    k, x = brute(h, tau_d, t_a)
    assert_allclose(float(a.kappa), k, **TOL)
    assert_allclose(float(a.xi0), x, **TOL)
    # the reported windows attain the constants
    ons = onset_flags(h)
    k0, k1 = a.kappa_window.tolist()
    if a.kappa > 0:
        assert_allclose(ons[k0:k1].sum() - (k1 - k0) / tau_d, float(a.kappa), **TOL)
    j0, j1 = a.xi0_window.tolist()
    if a.xi0 > 0:
        assert_allclose((h[j0:j1] == 0).sum() - (j1 - j0) / t_a, float(a.xi0), **TOL)
    # largest rates for a given constant, and that they are tight
    for c in (0.0, 0.5, 1.0, 2.3):
        r = float(a.largest_tau_d(c))
        assert_allclose(r, brute_largest(h, c, ons.astype(int)), rtol=1e-12)
        if math.isfinite(r):
            assert float(dos_assumptions(h, tau_d=r, t_a=1).kappa) <= c + 1e-9
            assert float(dos_assumptions(h, tau_d=r * 1.001, t_a=1).kappa) > c
        r = float(a.largest_t_a(c))
        assert_allclose(r, brute_largest(h, c, (h == 0).astype(int)), rtol=1e-12)
        if math.isfinite(r):
            assert float(dos_assumptions(h, tau_d=1, t_a=r).xi0) <= c + 1e-9
            assert float(dos_assumptions(h, tau_d=1, t_a=r * 1.001).xi0) > c


def test_shapes_channels_independent():
    h = np.ones((40, 2, 2))
    h[5:9, 1, 0] = 0
    h[0:3, 0, 1] = 0
    h[30:40, 0, 1] = 0
    a = dos_assumptions(h, tau_d=10, t_a=2)
    for i in range(2):
        for c in range(2):
            k, x = brute(h[:, i, c], 10, 2)
            assert_allclose([a.kappa[i, c], a.xi0[i, c]], [k, x], **TOL)
    b = dos_assumptions(h[:, 0, :], tau_d=10, t_a=2)          # (T, N)
    assert b.kappa.shape == (2,)
    assert_allclose(b.xi0, a.xi0[0], **TOL)
    c = dos_assumptions(h[:, 0, 1], tau_d=10, t_a=2)          # (T,)
    assert c.kappa.shape == ()
    assert_allclose(float(c.xi0), 10 - 10 / 2, **TOL)        # [30, 40): 10 - 5
    assert int(c.onsets) == 2


def test_accepts_a_result():
    res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=200), engine="batch")
    a = dos_assumptions(res, tau_d=100, t_a=10)
    # jammed [150, 190) within 200 steps: kappa 0.99, Xi0 = 40 * 0.9 = 36
    assert_allclose(a.kappa, 0.99, **TOL)
    assert_allclose(a.xi0, 36.0, **TOL)
    assert a.kappa.shape == (3, 2)


def test_divergence_mask_is_truncated_or_refused():
    h = schedule(20, [(2, 4)])[:, None]
    h[12:] = np.nan
    a = dos_assumptions(h, tau_d=10, t_a=2)
    assert a.steps == 12
    assert_allclose(a.xi0, [1.0], **TOL)
    with pytest.raises(ValueError, match="NaN flags from step 12"):
        dos_assumptions(h, tau_d=10, t_a=2, nan="raise")
    g = np.ones((10, 2))
    g[5, 0] = np.nan
    with pytest.raises(ValueError, match="not every flag is NaN at step 5"):
        dos_assumptions(g, tau_d=10, t_a=2)
    with pytest.raises(ValueError, match="every flag is NaN"):
        dos_assumptions(np.full(4, np.nan), tau_d=10, t_a=2)
    with pytest.raises(ValueError, match="nan: expected"):
        dos_assumptions(np.ones(4), tau_d=10, t_a=2, nan="drop")


@pytest.mark.parametrize("bad, exc, msg", [
    (0, ValueError, r"^tau_d: got 0, expected a number > 0 \(or inf\)$"),
    (-1.0, ValueError, "tau_d"),
    (float("nan"), ValueError, "tau_d"),
    (True, TypeError, "tau_d"),
    ("10", TypeError, "tau_d"),
])
def test_rate_validation(bad, exc, msg):
    with pytest.raises(exc, match=msg):
        dos_assumptions(np.ones(5), tau_d=bad, t_a=1)
    with pytest.raises(exc, match=msg.replace("tau_d", "t_a")):
        dos_assumptions(np.ones(5), tau_d=1, t_a=bad)


def test_flag_validation():
    with pytest.raises(ValueError, match=r"0 \(jammed\) or 1 \(received\); got 0.5 at index \[2, 1\]"):
        dos_assumptions(np.array([[1, 1], [1, 0], [1, 0.5]]), tau_d=10, t_a=2)
    with pytest.raises(ValueError, match="shape"):
        dos_assumptions(np.ones((3, 2, 2, 1)), tau_d=10, t_a=2)
    with pytest.raises(ValueError, match="shape"):
        dos_assumptions(np.ones(0), tau_d=10, t_a=2)
    with pytest.raises(TypeError, match="h: expected"):
        dos_assumptions(object(), tau_d=10, t_a=2)
    with pytest.raises(TypeError):
        dos_assumptions(np.ones(3), tau_d=10, t_a=2, window=3)
    a = dos_assumptions(np.ones(3), 10, 2)
    with pytest.raises(ValueError, match=r"^kappa: got -1, expected a number >= 0 \(or inf\)$"):
        a.largest_tau_d(-1)
    with pytest.raises(TypeError, match="xi0"):
        a.largest_t_a("1")


def test_bool_flags_and_summary():
    h = np.array([True, False, False, True, False])
    a = dos_assumptions(h, tau_d=2, t_a=2)
    k, x = brute(h.astype(float), 2, 2)
    assert_allclose([float(a.kappa), float(a.xi0)], [k, x], **TOL)
    s = a.summary()
    assert s["max_onsets"] == 2 and s["max_jammed"] == 3 and s["steps"] == 5
