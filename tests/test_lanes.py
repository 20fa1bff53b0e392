"""The lanes run a block of W variants in lockstep (the variant axis innermost): a variant's figures
must not depend on the block it runs in, nor on its neighbours in the block (bit for bit), and the
norms must be the singular values (against LAPACK)."""
import numba as nb
import numpy as np
import pytest

import rmfac
from rmfac import batch as bm
from rmfac import kernel as K


@nb.njit(cache=False)
def _steps(c, p, chi_seq, yk_seq, chit_out, reset_out, norm_kind, scheme, output):
    """T steps of every agent of one block; ``chi_seq``, ``yk_seq``, ``chit_out`` (T, N, n, W)."""
    N, n, L, W = c.phi.shape
    hv, t, work = np.zeros((L, W)), np.zeros((K.NT, W)), np.zeros(n * L)
    for k in range(chi_seq.shape[0]):
        for i in range(N):
            K.controller_lane(c, p, i, chi_seq[k], yk_seq[k], chit_out[k], hv, t, work, reset_out[k], norm_kind,
                              scheme, output)


def _block(x, lo, hi):
    """Variants lo..hi-1 of a (W, ...) array as a block (..., hi - lo), C-contiguous."""
    return np.ascontiguousarray(np.moveaxis(np.asarray(x)[lo:hi], 0, -1))


def _run(st, prm, chi_seq, yk_seq, lo, hi, norm_kind, scheme, output):
    c = K.Ctl(**{k: _block(v, lo, hi) for k, v in st.items()})
    p = K.Params(**{k: _block(v, lo, hi) for k, v in prm.items()})
    T, _, N, n = chi_seq.shape
    chit, reset = np.zeros((T, N, n, hi - lo)), np.zeros((T, N, hi - lo), dtype=np.bool_)
    mv = lambda x: np.ascontiguousarray(np.moveaxis(x[:, lo:hi], 1, -1))  # noqa: E731
    _steps(c, p, mv(chi_seq), mv(yk_seq), chit, reset, norm_kind, scheme, output)
    return c, chit, reset


CASES = [(s, out, Ly, Lu, n, m, nk) for s in (0, 1, 2) for out in (False, True) for (Ly, Lu) in ((0, 1), (1, 2), (2, 3))
         for (n, m) in ((1, 1), (2, 2), (2, 3), (3, 3)) for nk in (0, 1)]


@pytest.mark.parametrize("scheme,output,Ly,Lu,n,m,norm_kind", CASES)
def test_a_block_of_variants_equals_each_variant_alone(scheme, output, Ly, Lu, n, m, norm_kind):
    """Seven random variants (gains, states, resets firing in some lanes only, NaN y(k-1) in some)
    stepped 40 times as one block of W = 7 and as seven blocks of W = 1: equal to the bit."""
    rng = np.random.default_rng(abs(hash((scheme, output, Ly, Lu, n, m, norm_kind))) % 2**32)
    W, N, T = 7, 3, 40
    L = n * Ly + m * Lu
    phi0 = rng.normal(size=(W, n, L)) * (rng.random((W, n, L)) < 0.8)
    st = dict(u=rng.normal(size=(W, N, m)), du=rng.normal(size=(W, N, m)) * 0.1,
              du_past=rng.normal(size=(W, N, Lu - 1, m)) * 0.1, dy=rng.normal(size=(W, N, Ly, n)) * 0.1,
              y_prev=np.where(rng.random((W, N, n)) < 0.3, np.nan, rng.normal(size=(W, N, n))),
              phi=np.broadcast_to(phi0[:, None], (W, N, n, L)) + 0.05 * rng.normal(size=(W, N, n, L)),
              chi_prev=rng.normal(size=(W, N, n)), chih=rng.normal(size=(W, N, n)), thh=rng.normal(size=(W, N, n)),
              dh=rng.normal(size=(W, N, n)), deh=rng.normal(size=(W, N, n)))
    prm = dict(eta=rng.uniform(0.05, 0.5, (W, Ly + Lu)), rho=rng.uniform(0.05, 1.0, W), lam=rng.uniform(0.5, 2, W),
               mu=rng.uniform(0.5, 2, W), l=rng.uniform(0, 1.9, (W, 8)), phi0=phi0,
               eps1=rng.choice([1e-5, 0.5], W), eps2=rng.choice([1e-5, 0.05], W))
    chi_seq = rng.normal(size=(T, W, N, n))
    yk_seq = rng.normal(size=(T, W, N, n))
    cw, chit_w, reset_w = _run(st, prm, chi_seq, yk_seq, 0, W, norm_kind, scheme, output)
    assert reset_w.any() and not reset_w.all()          # lanes that reset next to lanes that do not
    for v in range(W):
        c1, chit1, reset1 = _run(st, prm, chi_seq, yk_seq, v, v + 1, norm_kind, scheme, output)
        for k in st:
            np.testing.assert_array_equal(getattr(cw, k)[..., v], getattr(c1, k)[..., 0], err_msg=f"{k}, lane {v}")
        np.testing.assert_array_equal(chit_w[..., v], chit1[..., 0])
        np.testing.assert_array_equal(reset_w[..., v], reset1[..., 0])


@nb.njit(cache=False)
def _extremes(phi, m):
    N, n, L, W = phi.shape
    t, work = np.zeros((K.NT, W)), np.zeros(n * L)
    smax, smin = np.zeros((N, W)), np.zeros((N, W))
    for i in range(N):
        K.singular_extremes(phi, i, 0, m, work, t, smax[i], smin[i], True)
    return smax, smin


@pytest.mark.parametrize("n,m", [(1, 1), (1, 3), (3, 1), (2, 2), (2, 4), (4, 2), (3, 3), (3, 5), (5, 4)])
def test_singular_extremes_of_a_block_against_lapack(n, m):
    """Largest and smallest singular values of 9 variants x 4 agents, one lane non-finite (NaN there
    only), one rank-deficient, one nearly equal pair of singular values."""
    rng = np.random.default_rng(n * 10 + m)
    N, W = 4, 9
    phi = rng.normal(size=(N, n, m, W)) * 10.0 ** rng.uniform(-3, 3, size=(N, 1, 1, W))
    phi[1, :, :, 2] = np.nan if n * m > 1 else np.inf
    phi[2, :, :, 3] = np.outer(rng.normal(size=n), rng.normal(size=m))          # rank 1
    phi[3, :, :, 4] = np.eye(n, m) * 2.0 + 1e-9 * rng.normal(size=(n, m))        # equal singular values
    smax, smin = _extremes(np.ascontiguousarray(phi), m)
    for i in range(N):
        for v in range(W):
            if i == 1 and v == 2:
                assert np.isnan(smax[i, v]) and np.isnan(smin[i, v])
                continue
            sv = np.linalg.svd(phi[i, :, :, v], compute_uv=False)
            scale = sv[0]
            assert abs(smax[i, v] - sv[0]) <= 1e-13 * scale
            assert abs(smin[i, v] - sv[-1]) <= 1e-12 * scale, (i, v, smin[i, v], sv)
    fro = np.zeros((N, W))
    kern = rmfac.kernel.matrix_norm(np.moveaxis(phi, -1, 1), "fro")
    for i in range(N):
        for v in range(W):
            fro[i, v] = np.sqrt(np.sum(phi[i, :, :, v] ** 2))
    np.testing.assert_allclose(kern, fro, rtol=1e-15)


def _variants():
    """Eleven variants of the paper scenario: gains (three of them diverge, at different steps),
    their own DoS seeds, FDI phases and amplitudes."""
    eta = np.array([0.05, 0.1, 3.0, 30.0, 0.2, 80.0, 0.15, 0.12, 0.07, 0.3, 0.09])
    B = len(eta)
    return {"eta": eta, "rho": np.linspace(0.2, 1.0, B), "fdi_phase": np.linspace(0, 40, B),
            "fdi_amplitude": np.linspace(0.0, 2.0, B)}, np.arange(B) + 3


@pytest.mark.parametrize("name", ["leader-follower", "leaderless"])
@pytest.mark.parametrize("width", [1, 3, 4, 32])
def test_engine_figures_do_not_depend_on_the_blocks(monkeypatch, name, width):
    """simulate_batch in blocks of 1, 3 (padded), 4 (padded) and 32 variants equals each variant run
    alone, trajectories and metrics, bit for bit, divergent variants included."""
    sc = rmfac.paper_scenario(name, steps=120)
    ov, seeds = _variants()
    monkeypatch.setattr(bm, "BLOCK_WIDTH", width)
    many = rmfac.simulate_batch(sc, overrides=ov, seeds=seeds)
    assert np.isfinite(many.metrics["diverged_at"]).sum() >= 2
    monkeypatch.setattr(bm, "BLOCK_WIDTH", 1)
    for b in range(len(seeds)):
        one = rmfac.simulate_batch(sc, overrides={k: v[b:b + 1] for k, v in ov.items()}, seeds=seeds[b:b + 1])
        for k, v in many.metrics.items():
            np.testing.assert_array_equal(v[b], one.metrics[k][0], err_msg=f"{k}, variant {b}")
        for k, v in many.arrays.items():
            np.testing.assert_array_equal(v if k == "y0" else v[b], one.arrays[k] if k == "y0" else one.arrays[k][0],
                                          err_msg=f"{k}, variant {b}")


def test_metrics_only_equal_trajectory_run_in_blocks(monkeypatch):
    """Metrics accumulated in blocks of 4 without trajectories equal those of the trajectory run."""
    sc = rmfac.paper_scenario("leader-follower", steps=150)
    ov, seeds = _variants()
    monkeypatch.setattr(bm, "BLOCK_WIDTH", 4)
    a = rmfac.simulate_batch(sc, overrides=ov, seeds=seeds, metrics_only=True)
    b = rmfac.simulate_batch(sc, overrides=ov, seeds=seeds, chunk_size=5)
    for k in a.metrics:
        np.testing.assert_array_equal(a.metrics[k], b.metrics[k], err_msg=k)


def test_block_width():
    threads = nb.get_num_threads()
    assert bm.block_width(1) == 1
    for B in (2, 7, 33, 64, 100, 1000, 2048):
        W = bm.block_width(B)
        nblk = -(-B // W)
        assert 1 <= W <= bm.BLOCK_WIDTH
        assert nblk * W - B < nblk                      # less than one padded variant per block
        assert nblk >= min(B, threads)
