"""The batched engine: many variants of a scenario through the one kernel.

:func:`simulate_batch` runs B variants of a scenario (per-variant gains,
initial values, DoS schedules, FDI phases) in one go. Each block of variants is
a sequence of :func:`variant_step` calls (docs/algorithm.rst steps 1-10 for all
agents of the block's variants, built from the lane functions of :mod:`rmfac.kernel`)
followed by the plant update:

- the paper plant with the paper's FDI (or none) runs in one compiled loop, the
  variants in blocks (:func:`block_width`; the variant axis of every array last, so
  that each statement is a loop over the block's variants), the blocks split among
  threads; a single run or a small batch runs in blocks of one variant, compiled for
  that width;
- any other plant or FDI (user functions, python-control systems) runs a
  Python loop over time that calls the same compiled :func:`variant_step`.

In metrics-only mode nothing per step is kept: the metrics are accumulated as
the run goes (memory O(variants x agents)) and variants are processed in chunks.

Examples
--------
>>> import numpy as np, rmfac
>>> sc = rmfac.paper_scenario("leader-follower", steps=200)
>>> out = rmfac.simulate_batch(sc, overrides={"eta": [0.05, 0.1, 0.2]}, metrics_only=True)
>>> out.metrics["tail_max_xi"].shape
(3,)
>>> single = rmfac.simulate(sc.replace_controller(eta=0.2), engine="batch")
>>> bool(np.isclose(out.metrics["tail_max_xi"][2], single.metrics["tail_max_xi"], rtol=1e-12))
True
"""
from __future__ import annotations

import dataclasses
import math
import os
import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numba as nb
import numpy as np

from rmfac._checks import (
    brief,
    check_count,
    check_flag,
    check_interval,
    check_mean_length,
    check_positive,
    check_progress,
    check_tail,
    first_non_number,
    numbers,
    user_array,
)
from rmfac.defaults import DIVERGENCE_LIMIT, SETTLING_TOL, TAIL
from rmfac.errors import GainRangeWarning, ScenarioError
from rmfac.interrupt import check as check_interrupt
from rmfac.kernel import (
    EXTREMES,
    NORM_CODE,
    PNORM,
    SCHEME_CODE,
    WORK_ROWS,
    Ctl,
    Params,
    controller_lane,
    hold_lane,
    hot,
    lane,
    neighborhood_lane,
)
from rmfac.memory import CHUNK_AGENT_STEPS, check_batch, default_chunk_size
from rmfac.model import gains as gains_mod
from rmfac.model.attacks import FDI, DosSchedule, PaperFDI, random_dos
from rmfac.model.attacks.dos import random_intervals
from rmfac.model.attacks.files import make_fdi
from rmfac.model.attacks.program import fdi_block
from rmfac.model.plants import PaperPlant, paper_plant_lane
from rmfac.sim.result import (
    OBSERVER_ARRAYS,
    Result,
    mask_divergence,
)

GAIN_OVERRIDES = gains_mod.NAMES
ARRAY_OVERRIDES = ("l", "phi0", "u_init", "initial_output")
OTHER_OVERRIDES = ("dos", "fdi", "fdi_phase", "fdi_amplitude")
OVERRIDES = GAIN_OVERRIDES + ARRAY_OVERRIDES + OTHER_OVERRIDES

# metric accumulator slots (per variant)
(_XI_MAX, _XI_SUM, _XI_SQ, _CT_MAX, _CT_SUM, _CT_SQ, _TR_MAX, _TR_SUM, _TR_SQ, _COUNT, _LAST_BAD, _RESETS,
 _GAMMA_MAX, _SIGMA_MIN, _DU_MAX, _DIVERGED, NSLOTS) = range(17)

METRICS = ("tail_max_xi", "tail_mean_xi", "tail_rms_xi", "tail_max_chit", "tail_mean_chit", "tail_rms_chit",
           "tail_max_tracking", "tail_mean_tracking", "tail_rms_tracking", "settling_step", "diverged_at",
           "reset_count", "max_gamma_radius", "min_sigma_phi", "max_du")
# also in BatchResult.metrics: the bound terms of the paper's proof (resilient scheme)
BOUND_METRICS = ("psi1", "varpi", "bound_estimate")

# the blocks of variants of the compiled paper-plant loop (variant axis last; docs/performance.rst)
BLOCK = 128         # at most this many variants per block (block_width)
SMALL_BATCH = 8     # fewer variants run in blocks of one


# ============================================================================ compiled parts

class Opts(NamedTuple):
    """Run-wide settings of the compiled loops."""

    scheme: int
    hold: bool
    norm_kind: int
    output: bool       # the output estimator (docs/family.rst)
    leader: bool
    k0: int            # first tail step of the metrics
    tol: float         # settling threshold
    record: bool       # keep trajectories
    observers: bool    # record the observer arrays (resilient)
    c0: int            # first column of the Phi_{Ly+1} block (n Ly)


class Rec(NamedTuple):
    """Trajectory arrays (leading axis B; zero-size when not recording)."""

    y: np.ndarray
    u: np.ndarray
    xi: np.ndarray
    xi_measured: np.ndarray
    chi: np.ndarray
    phi_hat: np.ndarray
    reset: np.ndarray
    chi_hat: np.ndarray
    theta_hat: np.ndarray
    d_hat: np.ndarray
    delta_hat: np.ndarray
    chi_tilde: np.ndarray
    delta: np.ndarray


class World(NamedTuple):
    """What the variants of a chunk share: the leader's trajectory ``y0`` (T, n), the graph's
    neighbour lists ``indptr``, ``nbr``, ``w`` (:meth:`rmfac.Graph.neighbors`) and pinning ``g`` (N,), the
    disturbance ``d`` (T, N, n) and the DoS flags ``H`` (S, T, N, n) with each variant's
    schedule index ``hidx`` (B,).

    Parameters
    ----------
    y0 : ndarray, shape (T, n)
        The leader's output y0(k) (zeros for a leaderless network).
    indptr : ndarray, shape (N + 1,)
        Agent i's neighbours are ``nbr[indptr[i]:indptr[i + 1]]``.
    nbr : ndarray
        The neighbours of all agents, one after the other.
    w : ndarray
        The edge weights a_ij, in the order of ``nbr``.
    g : ndarray, shape (N,)
        The pinning gains (the leader's edges).
    d : ndarray, shape (T, N, n)
        The disturbance d_i(k).
    H : ndarray, shape (S, T, N, n), uint8
        The DoS flags of S distinct schedules (1: the channel is jammed).
    hidx : ndarray, shape (B,), int64
        The schedule (index into ``H``) of each variant.

    Examples
    --------
    >>> import numpy as np, rmfac
    >>> sc = rmfac.paper_scenario("leader-follower", steps=20)
    >>> T, N, n = sc.steps, sc.n_agents, sc.n
    >>> H = sc.dos_flags().astype(np.uint8)[None]        # one schedule (S = 1) ...
    >>> world = World(sc.reference(), *sc.graph.neighbors(), np.asarray(sc.graph.pinning, dtype=float),
    ...               sc.disturbance_array(), H, np.zeros(3, dtype=np.int64))   # ... for B = 3 variants
    >>> world.y0.shape == (T, n), world.d.shape == (T, N, n), world.H.shape == (1, T, N, n)
    (True, True, True)
    """

    y0: np.ndarray
    indptr: np.ndarray
    nbr: np.ndarray
    w: np.ndarray
    g: np.ndarray
    d: np.ndarray
    H: np.ndarray
    hidx: np.ndarray


class Attack(NamedTuple):
    """How the variants of a block vary the FDI program (:class:`rmfac.model.attacks.program.FdiProgram`, passed
    beside it), the variant axis last: the replay memory ``fmem`` (R, maxlen, N, n, W), the variants' own
    time-only signals ``sig`` (T, N, n, W; or zero-size), the amplitudes and phases (W,), and whether the
    phases override the program's. For a chunk every field has a leading block axis
    (:func:`block_attack` picks block j's)."""

    fmem: np.ndarray
    sig: np.ndarray
    amp: np.ndarray
    phase: np.ndarray
    use_phase: bool


class Scratch(NamedTuple):
    """Work arrays of one step of a block of W variants (variant axis last); for a chunk every field has a
    leading block axis (:func:`block_scratch` picks block j's). ``y`` and ``ynext`` carry the outputs
    from one step (and one segment of steps) to the next."""

    xi: np.ndarray      # (N, n, W) true neighbourhood error
    xa: np.ndarray      # (N, n, W) measured
    chi: np.ndarray     # (N, n, W)
    used: np.ndarray    # (4, N, n, W) observer hats used at step k
    chit: np.ndarray    # (N, n, W)
    reset: np.ndarray   # (N, W) bool
    hv: np.ndarray      # (L, W) H(k-1)
    t: np.ndarray       # (N, WORK_ROWS, W) the controller's work rows (norms kept for the metrics)
    work: np.ndarray    # (n L,) the Jacobi method's scratch
    delta: np.ndarray   # (N, n, W) injected FDI
    yt: np.ndarray      # (N, n, W) attacked measurements
    ref: np.ndarray     # (n, W) the reference of the tracking error: y0(k), or the mean output (leaderless)
    y: np.ndarray       # (N, n, W) y(k)
    ynext: np.ndarray   # (N, n, W) y(k+1) (paper plant)
    h: np.ndarray       # (N, n, W) the DoS flags h(k) as numbers
    y0: np.ndarray      # (n, W) the leader's y0(k)
    pw: np.ndarray      # (3, W) the paper plant's powers
    tf: np.ndarray      # (3, W) the paper FDI's time factors
    tmp: np.ndarray     # (_TMP_ROWS, W) the metrics' work rows


# rows of Scratch.tmp
(_SX, _SC, _ST, _NX, _NC, _NT, _WORST, _DDA, _SP, _SV, _PG, _TT, _SD, _BAD, _TMP_ROWS) = range(15)


def new_scratch(nblk, N, n, L, W):
    """A :class:`Scratch` for ``nblk`` blocks of W variants (the compiled loops allocate nothing)."""
    e = lambda *shape: np.zeros((nblk,) + shape + (W,))  # noqa: E731
    return Scratch(e(N, n), e(N, n), e(N, n), e(4, N, n), e(N, n), np.zeros((nblk, N, W), dtype=np.bool_), e(L),
                   e(N, WORK_ROWS), np.zeros((nblk, n * L)), e(N, n), e(N, n), e(n), e(N, n), e(N, n), e(N, n), e(n),
                   e(3), e(3), e(_TMP_ROWS))


@lane
def block_scratch(s, j):
    """Block j's work arrays (views of the chunk's)."""
    return Scratch(s.xi[j], s.xa[j], s.chi[j], s.used[j], s.chit[j], s.reset[j], s.hv[j], s.t[j], s.work[j],
                   s.delta[j], s.yt[j], s.ref[j], s.y[j], s.ynext[j], s.h[j], s.y0[j], s.pw[j], s.tf[j], s.tmp[j])


@lane
def block_ctl(c, j):
    """Block j's controller states (views)."""
    return Ctl(c.u[j], c.du[j], c.du_past[j], c.dy[j], c.y_prev[j], c.phi[j], c.chi_prev[j], c.chih[j], c.thh[j],
               c.dh[j], c.deh[j])


@lane
def block_params(p, j):
    """Block j's gains (views)."""
    return Params(p.eta[j], p.rho[j], p.lam[j], p.mu[j], p.l[j], p.phi0[j], p.eps1[j], p.eps2[j], p.hold_decay[j],
                  p.du_limit[j])


@lane
def block_attack(a, j):
    """Block j's FDI variation (views)."""
    return Attack(a.fmem[j], a.sig[j], a.amp[j], a.phase[j], a.use_phase)


@hot
def variant_step(k, hidx, y, world, o, c, p, s, W):
    """docs/algorithm.rst steps 2-10 at step k for every agent of a block of W variants (variant axis last).

    ``y``: true outputs (N, n, W); ``s.yt``: the attacked ones; ``world``: the leader, graph and DoS
    flags (:class:`World`); the controller state ``c`` is updated in place. Written
    into the scratch ``s``: ``xi``, ``xa`` (true and measured neighborhood errors), ``chi``, ``used``
    (4, N, n, W: the observer hats used at step k), ``chit``, ``reset`` (N, W), the controller's work rows.

    Parameters
    ----------
    k : int
        The step.
    hidx : ndarray of int64, shape (W,)
        The DoS schedule (index into ``world.H``) of each variant of the block.
    y : ndarray, shape (N, n, W)
        The true outputs y(k).
    world : World
        The leader, graph, disturbance and DoS flags shared by the chunk.
    o : Opts
        The run-wide settings (scheme, hold, norm, estimator, leader).
    c : rmfac.kernel.Ctl
        The controller states of the block, shape (N, ..., W); updated in place.
    p : rmfac.kernel.Params
        The gains of the block, variant axis last.
    s : Scratch
        The block's work arrays (``block_scratch(scratch, j)``); ``s.yt`` (N, n, W) holds the attacked
        outputs on entry, the fields above are written.
    W : int
        The number of variants of the block: the constant 1 (a block of one variant, compiled for it),
        or the block's width read from its arrays.

    Examples
    --------
    :func:`rmfac.simulate_batch` runs every block of variants as a sequence of ``variant_step`` calls (the
    compiled loop for the paper plant, a Python loop over time for a user plant); a variant equals
    the same scenario run alone:

    >>> import numpy as np, rmfac
    >>> sc = rmfac.paper_scenario("leader-follower", steps=50)
    >>> out = simulate_batch(sc, overrides={"eta": [0.1, 0.2]}, metrics_only=True)
    >>> one = simulate_batch(sc.replace_controller(eta=0.2), metrics_only=True)
    >>> bool(out.metrics["tail_max_xi"][1] == one.metrics["tail_max_xi"][0])
    True
    """
    N, n = y.shape[0], y.shape[1]
    H = world.H
    for i in range(N):
        for q in range(n):
            for v in range(W):
                s.h[i, q, v] = H[hidx[v], k, i, q]
    for q in range(n):
        y0q = world.y0[k, q]
        for v in range(W):
            s.y0[q, v] = y0q
    neighborhood_lane(world.indptr, world.nbr, world.w, world.g, y, s.y0, o.leader, s.xi, W)
    neighborhood_lane(world.indptr, world.nbr, world.w, world.g, s.yt, s.y0, o.leader, s.xa, W)
    for i in range(N):
        hold_lane(c.chi_prev, i, s.xa, s.h, o.hold, p.hold_decay, s.chi, W)
        for q in range(n):
            for v in range(W):
                s.used[0, i, q, v] = c.chih[i, q, v]
                s.used[1, i, q, v] = c.thh[i, q, v]
                s.used[2, i, q, v] = c.dh[i, q, v]
                s.used[3, i, q, v] = c.deh[i, q, v]
        controller_lane(c, p, i, s.chi, s.yt, s.chit, s.reset, s.hv, s.t, s.work, o.norm_kind, o.scheme, o.output,
                        W)


@hot
def _put(dst, b0, nv, k, src, live):
    """dst[b0 + v, k] = src[..., v] for the live variants v < nv of (N, n, W) arrays (element by element)."""
    for v in range(nv):
        if live[v] < 0:
            for i in range(src.shape[0]):
                for q in range(src.shape[1]):
                    dst[b0 + v, k, i, q] = src[i, q, v]


@hot
def record_output(r, b0, nv, k, y, ab):
    """Store y(k) of the live variants b0 .. b0 + nv - 1 of a block (``ab``: the block's accumulators)."""
    _put(r.y, b0, nv, k, y, ab[_DIVERGED])


@hot
def record_step(r, b0, nv, k, c, s, observers, ab):
    """Store step k of the live variants b0 .. b0 + nv - 1 of a block (the one recording routine of every path)."""
    live = ab[_DIVERGED]
    m, n, L = c.u.shape[1], c.phi.shape[1], c.phi.shape[2]
    for v in range(nv):
        if live[v] < 0:
            b = b0 + v
            for i in range(c.u.shape[0]):
                for q in range(m):
                    r.u[b, k, i, q] = c.u[i, q, v]
                for q in range(n):
                    for col in range(L):
                        r.phi_hat[b, k, i, q, col] = c.phi[i, q, col, v]
                r.reset[b, k, i] = s.reset[i, v]
    _put(r.xi, b0, nv, k, s.xi, live)
    _put(r.xi_measured, b0, nv, k, s.xa, live)
    _put(r.chi, b0, nv, k, s.chi, live)
    _put(r.delta, b0, nv, k, s.delta, live)
    if observers:
        _put(r.chi_hat, b0, nv, k, s.used[0], live)
        _put(r.theta_hat, b0, nv, k, s.used[1], live)
        _put(r.d_hat, b0, nv, k, s.used[2], live)
        _put(r.delta_hat, b0, nv, k, s.used[3], live)
        _put(r.chi_tilde, b0, nv, k, s.chit, live)


@hot
def diverged(y, bad, W):
    """``bad[v]`` = 1 where y (N, n, W) of variant v has a non-finite entry or one with
    |y| > :data:`rmfac.defaults.DIVERGENCE_LIMIT`, else 0 (W variants)."""
    for v in range(W):
        bad[v] = 0.0
    for i in range(y.shape[0]):
        for c in range(y.shape[1]):
            for v in range(W):
                bad[v] = bad[v] if abs(y[i, c, v]) <= DIVERGENCE_LIMIT else 1.0


@lane
def _fold(x, vmax, vsum, vsq, W):
    """The tail sup, sum and sum of squares of the values x (W,) (one agent)."""
    for v in range(W):
        vmax[v] = max(vmax[v], x[v])
        vsum[v] += x[v]
        vsq[v] += x[v] * x[v]


@hot
def accumulate(k, y, world, o, c, p, s, ac, ag, W):
    """Fold step k of a block of variants into its metric accumulators ``ac`` (slots, W) and, per agent,
    ``ag`` (N, 3 + 2n, W): the sups psi1 = ||chit(k) - (1 - l3) chit(k-1)|| (eq16-eq17),
    varpi = ||chih(k) - gamma(k-1) chih(k-1)|| (eq18), eps2 = max s(gamma(k)), then chit(k)
    and gamma(k) chih(k) for the next step. gamma is taken from the Phi_{Ly+1} block and
    the step eta_{Ly+1}; its singular values and norm are those the controller computed for the
    same Phi(k) (``s.t``, bit for bit what computing them again gives)."""
    N, n = y.shape[0], y.shape[1]
    m = c.u.shape[1]
    Ly = c.dy.shape[1]
    eta, mu, l3 = p.eta[Ly], p.mu, p.l[2]
    xi, chit, chih, phi, ref, tm = s.xi, s.chit, s.used[0], c.phi, s.ref, s.tmp
    tail = k >= o.k0
    if o.leader:
        for q in range(n):
            y0q = world.y0[k, q]
            for v in range(W):
                ref[q, v] = y0q
    else:  # leaderless: the disagreement from the mean output
        for q in range(n):
            for v in range(W):
                ref[q, v] = 0.0
            for j in range(N):
                for v in range(W):
                    ref[q, v] += y[j, q, v]
            for v in range(W):
                ref[q, v] = ref[q, v] / N
    sx, sc, st, nx, nc, nt, worst = tm[_SX], tm[_SC], tm[_ST], tm[_NX], tm[_NC], tm[_NT], tm[_WORST]
    dd, sp, sv, pg, tt, sd = tm[_DDA], tm[_SP], tm[_SV], tm[_PG], tm[_TT], tm[_SD]
    for v in range(W):
        worst[v] = 0.0
    for i in range(N):
        for v in range(W):
            sx[v] = 0.0
            sc[v] = 0.0
            st[v] = 0.0
        for q in range(n):
            for v in range(W):
                sx[v] += xi[i, q, v] * xi[i, q, v]
                sc[v] += chit[i, q, v] * chit[i, q, v]
                e = y[i, q, v] - ref[q, v]
                st[v] += e * e
        for v in range(W):
            nx[v] = math.sqrt(sx[v])
            nc[v] = math.sqrt(sc[v])
            nt[v] = math.sqrt(st[v])
            worst[v] = max(worst[v], nt[v])
        if tail:
            _fold(nx, ac[_XI_MAX], ac[_XI_SUM], ac[_XI_SQ], W)
            _fold(nc, ac[_CT_MAX], ac[_CT_SUM], ac[_CT_SQ], W)
            _fold(nt, ac[_TR_MAX], ac[_TR_SUM], ac[_TR_SQ], W)
        cnt, resets = ac[_COUNT], ac[_RESETS]
        for v in range(W):
            cnt[v] = cnt[v] + 1.0 if tail else cnt[v]
            resets[v] = resets[v] + 1.0 if s.reset[i, v] else resets[v]
        smax, smin, pn = s.t[i, EXTREMES], s.t[i, EXTREMES + 1], s.t[i, PNORM]
        small = n <= m
        gmax, smn, ag2 = ac[_GAMMA_MAX], ac[_SIGMA_MIN], ag[i, 2]
        for v in range(W):
            slow = smin[v] if small else 0.0
            dd[v] = mu[v] + pn[v] * pn[v]
            g = max(abs(1.0 - eta[v] * smax[v] * smax[v] / dd[v]), abs(1.0 - eta[v] * slow * slow / dd[v]))
            gmax[v] = max(gmax[v], g)
            smn[v] = min(smn[v], smin[v])
            ag2[v] = max(ag2[v], g)
        if k > 0:
            for v in range(W):
                sp[v] = 0.0
                sv[v] = 0.0
            for q in range(n):
                for v in range(W):
                    e1 = chit[i, q, v] - (1.0 - l3[v]) * ag[i, 3 + q, v]
                    e2 = chih[i, q, v] - ag[i, 3 + n + q, v]
                    sp[v] += e1 * e1
                    sv[v] += e2 * e2
            ag0, ag1 = ag[i, 0], ag[i, 1]
            for v in range(W):
                ag0[v] = max(ag0[v], math.sqrt(sp[v]))
                ag1[v] = max(ag1[v], math.sqrt(sv[v]))
        for q in range(n):
            for v in range(W):
                ag[i, 3 + q, v] = chit[i, q, v]
                pg[v] = 0.0
            for j in range(m):
                for v in range(W):
                    tt[v] = 0.0
                for r in range(n):
                    for v in range(W):
                        tt[v] += phi[i, r, o.c0 + j, v] * chih[i, r, v]
                for v in range(W):
                    pg[v] += phi[i, q, o.c0 + j, v] * tt[v]
            for v in range(W):
                ag[i, 3 + n + q, v] = chih[i, q, v] - eta[v] * pg[v] / dd[v]
        for v in range(W):
            sd[v] = 0.0
        for j in range(m):
            for v in range(W):
                sd[v] += c.du[i, j, v] * c.du[i, j, v]
        dmax = ac[_DU_MAX]
        for v in range(W):
            dmax[v] = max(dmax[v], math.sqrt(sd[v]))
    last = ac[_LAST_BAD]
    for v in range(W):
        last[v] = last[v] if worst[v] <= o.tol else k


def new_accumulators(nblk, W, B, N, n):
    """The metric accumulators of ``nblk`` blocks of W variants ((nblk, slots, W) and, per agent,
    (nblk, N, 3 + 2n, W)), at their initial values; the lanes past the B variants are marked stopped."""
    acc = np.zeros((nblk, NSLOTS, W))
    acc[:, [_XI_MAX, _CT_MAX, _TR_MAX, _GAMMA_MAX, _DU_MAX]] = -np.inf
    acc[:, _LAST_BAD] = -1.0
    acc[:, _SIGMA_MIN] = np.inf
    acc[:, _DIVERGED] = -1.0
    acc[:, _DIVERGED].reshape(-1)[B:] = 0.0          # padding: never run as a variant
    return acc, np.zeros((nblk, N, 3 + 2 * n, W))


@hot
def _freeze(ab, gb, v, acc, agent):
    """Copy lane v of a block's accumulators (``ab`` (slots, W), ``gb`` (N, 3 + 2n, W)) to its variant's
    rows ``acc`` (slots,) and ``agent`` (N, 3 + 2n)."""
    for j in range(ab.shape[0]):
        acc[j] = ab[j, v]
    for i in range(gb.shape[0]):
        for j in range(gb.shape[1]):
            agent[i, j] = gb[i, j, v]


@hot
def _run_paper(jlo, jhi, T, k_lo, k_hi, o, B, w, world, prog, att, c, p, acc_b, agent_b, acc, agent, r, scratch, W=1):
    """Steps k_lo..k_hi - 1 (and, when k_hi = T, the last output y(T)) of the blocks jlo..jhi - 1 of
    variants of a paper-plant scenario (plant weights ``w``) with a compiled FDI program. Every state
    lives in the arrays passed (the outputs in ``scratch.y``), so the run can be split into segments
    of steps (between which Python can act on Ctrl-C) and the blocks among threads
    (:func:`_paper_segments`; the function releases the GIL). Not numba's parallel loop: compiling
    one took as long as compiling everything it runs, on every first run.

    The W variants of a block run side by side; a variant that stops (diverges) has its
    accumulators copied to its rows of ``acc`` and ``agent`` at once (its lane of the block goes on
    being computed, unused); the others are copied there after the last step. ``W``, the block width,
    left out is the constant 1: the blocks of one variant (a single run, a small batch) have their
    own compiled code, in which the loops over the variants are gone; given, it is read at run time
    (one compiled code for every wider block)."""
    N, n = c.chi_prev.shape[1], c.chi_prev.shape[2]
    for j in range(jlo, jhi):
        b0 = j * W
        nv = min(W, B - b0)
        ab, gb = acc_b[j], agent_b[j]
        live = False
        for v in range(nv):
            if ab[_DIVERGED, v] < 0:
                live = True
        if not live:                          # stopped in an earlier segment
            continue
        s, cj, pj, aj = block_scratch(scratch, j), block_ctl(c, j), block_params(p, j), block_attack(att, j)
        hidx = world.hidx[j]
        y, ynext, bad = s.y, s.ynext, s.tmp[_BAD]
        for k in range(k_lo, k_hi + 1 if k_hi >= T else k_hi):
            if o.record:
                record_output(r, b0, nv, k, y, ab)
            diverged(y, bad, W)
            live = False
            for v in range(nv):
                if ab[_DIVERGED, v] < 0:
                    if bad[v] != 0.0:
                        ab[_DIVERGED, v] = k
                        _freeze(ab, gb, v, acc[b0 + v], agent[b0 + v])
                    else:
                        live = True
            if not live:
                break
            if k == T:
                for v in range(nv):
                    if ab[_DIVERGED, v] < 0:
                        _freeze(ab, gb, v, acc[b0 + v], agent[b0 + v])
                break
            variant_fdi(prog, aj, k, y, s.delta, s.tf, W)
            for i in range(N):
                for q in range(n):
                    for v in range(W):
                        s.yt[i, q, v] = y[i, q, v] + s.delta[i, q, v]
            variant_step(k, hidx, y, world, o, cj, pj, s, W)
            accumulate(k, y, world, o, cj, pj, s, ab, gb, W)
            if o.record:
                record_step(r, b0, nv, k, cj, s, o.observers, ab)
            dk = world.d[k]
            for i in range(N):
                paper_plant_lane(y, cj.u, i, w, dk, ynext, s.pw, W)
            for i in range(N):
                for q in range(n):
                    for v in range(W):
                        y[i, q, v] = ynext[i, q, v]


def _paper_segments(T, seg, W, args):
    """Run :func:`_run_paper` over all steps, in segments of ``seg`` steps (Ctrl-C is acted on between
    them), the blocks of variants split into one contiguous range per thread (``NUMBA_NUM_THREADS``, the
    CPUs, as numba's parallel loops did; each variant is computed alone, so the split changes no result)."""
    nblk = args[-1].y.shape[0]
    threads = max(1, min(nblk, nb.config.NUMBA_NUM_THREADS))
    bounds = [nblk * j // threads for j in range(threads + 1)]
    pool = _pool(threads) if threads > 1 else None
    for k_lo in range(0, T, seg):
        part = (T, k_lo, min(T, k_lo + seg)) + args + (() if W == 1 else (W,))
        if pool is None:
            _run_paper(0, nblk, *part)
        else:
            futures = [pool.submit(_run_paper, bounds[j], bounds[j + 1], *part) for j in range(1, threads)]
            _run_paper(bounds[0], bounds[1], *part)        # the first range on the calling thread
            for f in futures:
                f.result()
        check_interrupt()


_POOLS = {}


def _pool(threads):
    """The worker threads of :func:`_paper_segments`: ``threads - 1`` of them (the calling thread runs the
    first block), made once per process, calling thread and thread count and reused by every later call
    (starting threads costs milliseconds, as much as the run of a small population). A forked child, and
    each thread of a thread executor, makes its own."""
    key = (os.getpid(), threading.get_ident(), threads)
    if key not in _POOLS:
        _POOLS[key] = ThreadPoolExecutor(threads - 1, thread_name_prefix="rmfac-batch")
    return _POOLS[key]


@hot
def _step_variants(k, y, world, o, c, p, acc_b, agent_b, r, scratch):
    """Step k of every live variant (the Python-loop path for user plants and FDI: blocks of one variant,
    ``scratch.yt``/``scratch.delta`` filled by the caller, ``y`` (B, N, n, 1))."""
    for b in range(y.shape[0]):
        ab = acc_b[b]
        if ab[_DIVERGED, 0] < 0:
            s, cb, pb = block_scratch(scratch, b), block_ctl(c, b), block_params(p, b)
            variant_step(k, world.hidx[b], y[b], world, o, cb, pb, s, 1)
            accumulate(k, y[b], world, o, cb, pb, s, ab, agent_b[b], 1)
            if o.record:
                record_step(r, b, 1, k, cb, s, o.observers, ab)


# ============================================================================ results

class BatchResult:
    """The outcome of :func:`simulate_batch` (which builds it).

    Parameters
    ----------
    scenario : Scenario
        The base scenario.
    metrics : dict of ndarray (B,)
        The metrics of every variant.
    arrays : dict of ndarray or None
        The trajectories (leading axis B), or None in metrics-only mode.
    overrides : dict
        The validated overrides.
    seeds : ndarray of int, or None
        The random-DoS seeds of the variants.
    settings : dict
        ``dos_mean_on``, ``dos_mean_off``, ``tail`` and ``tol`` of the run.

    Attributes
    ----------
    metrics : dict of ndarray (B,)
        See :data:`rmfac.sim.batch.METRICS`; NaN where undefined (settling never reached, a
        diverged variant's tail figures, ``diverged_at`` of a bounded run,
        the chi-tilde figures of the baselines).
    arrays : dict of ndarray or None
        Per-variant arrays of docs/results.rst with a leading axis B (None in
        metrics-only mode).
    overrides : dict
        What was varied (after validation), including the DoS ``seeds``.

    Examples
    --------
    >>> import rmfac
    >>> out = rmfac.simulate_batch(rmfac.paper_scenario("leaderless", steps=30), overrides={"eta": [0.1, 0.2]},
    ...                            metrics_only=True)
    >>> out, sorted(out.settings)
    (<rmfac.BatchResult B=2 trajectories=False>, ['dos_mean_off', 'dos_mean_on', 'tail', 'tol'])
    """

    def __init__(self, scenario, metrics, arrays, overrides, seeds, settings):
        self.scenario = scenario
        self.metrics = metrics
        self.arrays = arrays
        self.overrides = overrides
        self.seeds = seeds
        self.settings = settings

    def __len__(self):
        return len(self.metrics["diverged_at"])

    def __repr__(self):
        return f"<rmfac.BatchResult B={len(self)} trajectories={self.arrays is not None}>"

    def variant(self, b):
        """The scenario of variant ``b`` (the base scenario with its overrides; :func:`simulate_batch`
        already warned about gains outside the theorem's intervals, so rebuilding it does not again).

        Parameters
        ----------
        b : int
            The variant, 0..B-1.

        Returns
        -------
        Scenario
            A new, validated scenario; simulated alone it gives the variant's run.

        Raises
        ------
        TypeError, ValueError
            ``b`` is not a variant index (negative ones count from the end).

        Examples
        --------
        >>> import rmfac
        >>> sc = rmfac.paper_scenario("leaderless", steps=30)
        >>> out = rmfac.simulate_batch(sc, overrides={"eta": [0.1, 0.2], "l3": [1.9, 1.5]}, metrics_only=True)
        >>> v = out.variant(1)
        >>> v.controller.eta, float(v.controller.l[2]), v.steps
        (0.2, 1.5, 30)
        """
        b = self._index(b)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GainRangeWarning)
            return variant_scenario(self.scenario, self.overrides, self.seeds, b, self.settings)

    def _index(self, b):
        B = len(self)
        if not isinstance(b, (int, np.integer)) or isinstance(b, (bool, np.bool_)):

            raise TypeError(f"b: got {brief(b)}, expected a variant index 0..{B - 1}")
        if not -B <= b < B:
            raise ValueError(f"b: got {b}, expected a variant index 0..{B - 1}")
        return int(b) % B

    def result(self, b) -> Result:
        """Variant ``b`` as a :class:`~rmfac.sim.result.Result` (needs trajectories).

        Parameters
        ----------
        b : int
            The variant, 0..B-1.

        Returns
        -------
        Result
            Copies of the variant's arrays, with the meta of :meth:`variant`'s scenario.

        Raises
        ------
        ValueError
            The batch was run with ``metrics_only=True``, or ``b`` is out of range.
        TypeError
            ``b`` is not an integer.

        Examples
        --------
        >>> import numpy as np, rmfac
        >>> sc = rmfac.paper_scenario("leaderless", steps=30)
        >>> out = rmfac.simulate_batch(sc, overrides={"eta": [0.1, 0.2]})
        >>> res = out.result(1)
        >>> res.y.shape, bool(np.array_equal(res.y, rmfac.simulate(sc.replace_controller(eta=0.2)).y))
        ((31, 3, 2), True)
        """
        from rmfac import __version__

        b = self._index(b)
        if self.arrays is None:
            raise ValueError("result: this batch was run with metrics_only=True; no trajectories were kept")
        arrays = {k: v[b].copy() for k, v in self.arrays.items() if k != "y0"}
        if "y0" in self.arrays:
            arrays["y0"] = self.arrays["y0"].copy()
        div = self.metrics["diverged_at"][b]
        if "y0" in arrays and not np.isnan(div):
            arrays["y0"][int(div):] = np.nan
        sc = self.variant(b)
        meta = {"scenario": sc.to_dict(), "source": sc.source, "version": __version__, "engine": "batch",
                "diverged_at": None if np.isnan(div) else int(div)}
        return Result(arrays, meta)


# ============================================================================ preparing variants

def _check_dos(values, B):
    if len(values) != B or not all(isinstance(v, DosSchedule) for v in values):
        raise ValueError(f"overrides['dos']: expected a list of {B} DosSchedule objects")
    return list(values)


def _check_fdi(values, B, scenario):
    """A list of B FDI models (anything :func:`rmfac.model.attacks.files.make_fdi` takes), validated for the
    scenario."""
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__") or len(values) != B:
        raise ValueError(f"overrides['fdi']: expected a list of {B} FDI models (one per variant)")
    out = []
    for j, v in enumerate(values):
        try:
            f = make_fdi(v)
            f.validate(scenario.steps, scenario.n_agents, scenario.n)
        except (ScenarioError, TypeError, ValueError) as e:
            raise ValueError(f"overrides['fdi'][{j}]: {e}") from None
        out.append(f)
    return out


def _time_only(prog):
    """Whether a compiled FDI program is a pure function of time (its whole signal is ``prog.add``)."""
    return (prog is not None and not np.any(prog.scale) and prog.paper_period.shape[0] == 0
            and prog.rep_k0.shape[0] == 0)


def _batch_size(overrides, seeds):

    sizes = {}
    for k, v in overrides.items():
        try:
            sizes[k] = None if isinstance(v, (str, bytes, dict)) else len(v)
        except TypeError:                       # no len(): a number, a 0-d array, an iterator, ...
            sizes[k] = None
        if sizes[k] is None:
            raise ValueError(f"overrides[{k!r}]: expected a list or array with one value per variant, got {brief(v)}")
    if seeds is not None:
        sizes["seeds"] = len(seeds)
    if not sizes:
        return 1
    vals = set(sizes.values())
    if len(vals) != 1:
        raise ValueError(f"overrides: every override (and seeds) needs the same number of variants, got "
                         f"{brief(sizes)}")
    B = vals.pop()
    if B == 0:
        raise ValueError(f"overrides: got no variants ({', '.join(sizes)} empty), expected at least one value "
                         "per override")
    return B


def validate_overrides(scenario, overrides, seeds):
    """Check names, lengths, shapes and ranges of ``overrides`` before any work.

    Returns ``(overrides as arrays, seeds as int array or None, B)``.
    """

    if overrides is not None and not isinstance(overrides, dict):
        raise TypeError(f"overrides: expected a dict of parameter name -> values, got {brief(overrides)}")
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(OVERRIDES), key=str)
    if unknown:
        raise ValueError(f"overrides: unknown parameter {unknown[0]!r} (expected one of {list(OVERRIDES)})")
    if seeds is not None:
        raw = seeds
        try:
            seeds = None if isinstance(raw, (str, bytes)) else np.asarray(raw)
        except (TypeError, ValueError):
            seeds = None
        if seeds is not None and seeds.ndim == 1 and seeds.size == 0:
            raise ValueError(f"seeds: got {brief(raw)}, expected at least one seed")
        if seeds is None or seeds.ndim != 1 or not np.issubdtype(seeds.dtype, np.integer):
            raise ValueError(f"seeds: got {brief(raw)}, expected a 1-D array of integers (one DoS seed per variant)")
        if np.any(seeds < 0):
            raise ValueError(f"seeds: got {brief(raw)}, expected integers >= 0 (seeds of numpy.random.default_rng)")
        if "dos" in overrides:
            raise ValueError("seeds and overrides['dos'] both set DoS schedules; give one of them")
    for k, v in list(overrides.items()):
        if k in ("dos", "fdi"):
            continue
        try:
            nd = np.ndim(v)
        except (TypeError, ValueError):
            raise ValueError(f"overrides[{k!r}]: expected an array of numbers with one value per variant, "
                             f"got {brief(v)}") from None
        if nd == 0:
            raise ValueError(f"overrides[{k!r}]: expected an array with one value per variant, got {brief(v)}")
    B = _batch_size(overrides, seeds)
    c = scenario.controller
    N, n, m = scenario.n_agents, scenario.n, scenario.m
    L = n * c.Ly + m * c.Lu
    out = {}
    for k, v in overrides.items():
        if k == "dos":
            out[k] = _check_dos(v, B)
            continue
        if k == "fdi":
            out[k] = _check_fdi(v, B, scenario)
            continue
        if k == "eta" and c.n_eta > 1 and np.ndim(v) == 2:
            shape = (c.n_eta,)
        elif k == "du_limit" and np.ndim(v) == 2:      # one limit per input component
            shape = (m,)
        elif k in GAIN_OVERRIDES or k in ("fdi_phase", "fdi_amplitude"):
            iv = gains_mod.GAINS[k].accepted if k in gains_mod.GAINS else (-math.inf, math.inf, True, True)
            if k == "fdi_amplitude":
                iv = (0.0, math.inf, False, True)
            arr = np.asarray(v, dtype=float) if _all_numbers(v) else None
            if arr is None or arr.ndim != 1:
                raise ValueError(f"overrides[{k!r}]: expected {B} numbers, got {brief(v)}")
            for j, x in enumerate(arr):
                try:
                    check_interval(float(x), f"overrides[{k!r}][{j}]", iv)
                except ScenarioError as e:
                    raise ValueError(str(e)) from None
            out[k] = arr
            continue
        else:
            shape = {"l": (8,), "phi0": (n, L), "u_init": (N, m), "initial_output": (N, n)}[k]
        try:
            out[k] = numbers(v, f"overrides[{k!r}]", (B,) + shape, finite=k != "du_limit")
        except ScenarioError as e:
            raise ValueError(str(e)) from None
        if k in ("eta", "du_limit"):
            for x in out[k].ravel():
                check_interval(float(x), f"overrides[{k!r}]", gains_mod.GAINS[k].accepted)
    fdis = out.get("fdi", [scenario.fdi])
    if "fdi_phase" in out and not any(isinstance(e, PaperFDI) for f in fdis for e in f.leaves()):
        raise ValueError("overrides['fdi_phase']: the scenario has no paper FDI entry whose phase could vary")
    if ("fdi_phase" in out or "fdi_amplitude" in out) and any(f.compile(scenario.steps, N, n) is None for f in fdis):
        raise ValueError("overrides['fdi_phase'] / ['fdi_amplitude']: need an FDI model of the library "
                         "(a Python callable cannot be varied per variant)")
    if "initial_output" in out and scenario.plant.initial_output() is not None:
        raise ValueError("overrides['initial_output']: this plant's own initial state fixes y(0)")
    theorem = {k: v for k, v in out.items() if k in gains_mod.GAINS}
    if c.scheme == "resilient" and "l" in out:
        theorem.update({f"l{j + 1}": out["l"][:, j] for j in range(8)})
    elif c.scheme != "resilient":
        theorem = {k: v for k, v in theorem.items() if k not in gains_mod.OBSERVER}
    if c.scheme == "mfac":                      # no hold to decay
        theorem.pop("hold_decay", None)
    gains_mod.warn_outside_theorem(theorem, "overrides", stacklevel=4)
    return out, seeds, B


def _all_numbers(v):
    """Every entry a real number (booleans and strings are not, even where numpy would convert them)."""
    try:
        arr = np.asarray(v)
    except Exception:
        return False
    return arr.dtype.kind in "fiu" and first_non_number(v) is None


def variant_scenario(scenario, overrides, seeds, b, settings):
    """The scenario of variant ``b``."""
    gains = {k: overrides[k][b] for k in (*gains_mod.SCALAR, "l", *gains_mod.OBSERVER, *gains_mod.REMEDIES)
             if k in overrides}
    scenario = scenario.with_gains(gains)
    ctrl = {k: overrides[k][b] for k in ("phi0", "u_init") if k in overrides}
    changes = {}
    if ctrl:
        changes["controller"] = dataclasses.replace(scenario.controller, **ctrl)
    if "initial_output" in overrides:
        changes["initial_output"] = overrides["initial_output"][b]
    if "dos" in overrides:
        changes["dos"] = overrides["dos"][b]
    if seeds is not None:
        changes["dos"] = random_dos(scenario.steps, settings["dos_mean_on"], settings["dos_mean_off"],
                                    seed=int(seeds[b]))
    fdi = overrides["fdi"][b] if "fdi" in overrides else scenario.fdi
    if "fdi_phase" in overrides:
        fdi = fdi.with_paper_phase(float(overrides["fdi_phase"][b]))
    if "fdi_amplitude" in overrides:
        fdi = fdi.scaled(float(overrides["fdi_amplitude"][b]))
    if fdi is not scenario.fdi:
        changes["fdi"] = fdi
    return scenario.replace(**changes) if changes else scenario


def _c(x):
    """A fresh, writable, C-contiguous float64 copy."""
    return np.array(x, dtype=np.float64, order="C")


def per_variant(scenario, overrides, B):
    """Per-variant gains (:class:`Params`), u_init (B, N, m) and y(0) (B, N, n)."""
    c = scenario.controller
    N, n, m = scenario.n_agents, scenario.n, scenario.m

    def scalar(name):
        return _c(overrides[name] if name in overrides else np.full(B, float(getattr(c, gains_mod.GAINS[name].field))))

    eta = overrides.get("eta", np.broadcast_to(c.eta_vector(), (B, c.n_eta)))
    eta = _c(np.broadcast_to(np.asarray(eta, dtype=float).reshape(B, -1), (B, c.n_eta)))
    l = np.array(np.broadcast_to(np.zeros(8) if c.l is None else c.l, (B, 8)))  # noqa: E741
    if "l" in overrides:
        l = overrides["l"].copy()  # noqa: E741
    for j in range(1, 9):
        if f"l{j}" in overrides:
            l[:, j - 1] = overrides[f"l{j}"]
    phi0 = _c(np.broadcast_to(overrides.get("phi0", c.phi0), (B,) + c.phi0.shape))
    dul = np.asarray(overrides.get("du_limit", c.du_limit), dtype=float)
    dul = _c(np.broadcast_to(dul.reshape(B, -1) if "du_limit" in overrides else dul, (B, m)))
    p = Params(eta=eta, rho=scalar("rho"), lam=scalar("lambda"), mu=scalar("mu"), l=_c(l), phi0=phi0,
               eps1=scalar("eps1"), eps2=scalar("eps2"), hold_decay=scalar("hold_decay"), du_limit=dul)
    u_init = np.array(np.broadcast_to(overrides.get("u_init", c.u_init), (B, N, m)), dtype=float)
    y_init = np.array(np.broadcast_to(overrides.get("initial_output", scenario.initial_output), (B, N, n)),
                      dtype=float)
    return p, u_init, y_init


def _dos_flags(setup, overrides, seeds, lo, hi, settings):
    """(H (S, T, N, n) uint8, hidx (B,)) for variants lo..hi-1 of ``setup``'s scenario (a :class:`Setup`)."""
    T, N, n = setup.T, setup.N, setup.n
    if seeds is None and "dos" not in overrides:
        return setup.dos(), np.zeros(hi - lo, dtype=np.int64)
    if seeds is None:
        H = np.empty((hi - lo, T, N, n), dtype=np.uint8)
        for j, b in enumerate(range(lo, hi)):
            overrides["dos"][b].validate(N, n)
            H[j] = overrides["dos"][b].flags(T, N, n)
        return H, np.arange(hi - lo, dtype=np.int64)
    # one schedule per distinct seed (sweeps repeat the same seeds at every grid point): the intervals of
    # random_dos(T, mean_on, mean_off, seed), which jams every agent and component, written into the flags
    uniq, hidx = np.unique(np.asarray(seeds[lo:hi]), return_inverse=True)
    H = np.ones((len(uniq), T, N, n), dtype=np.uint8)
    for j, seed in enumerate(uniq):
        for start, stop in random_intervals(T, settings["dos_mean_on"], settings["dos_mean_off"], int(seed)):
            H[j, start:stop] = 0
    return H, hidx.astype(np.int64).reshape(-1)


def _finish_metrics(acc, resilient):
    cnt = acc[:, _COUNT]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = lambda s: acc[:, s] / cnt  # noqa: E731
        rms = lambda s: np.sqrt(acc[:, s] / cnt)  # noqa: E731
        T_last = acc[:, _LAST_BAD]
        div = acc[:, _DIVERGED]
        dead = div >= 0
        m = {
            "tail_max_xi": acc[:, _XI_MAX].copy(), "tail_mean_xi": mean(_XI_SUM), "tail_rms_xi": rms(_XI_SQ),
            "tail_max_chit": acc[:, _CT_MAX].copy(), "tail_mean_chit": mean(_CT_SUM), "tail_rms_chit": rms(_CT_SQ),
            "tail_max_tracking": acc[:, _TR_MAX].copy(), "tail_mean_tracking": mean(_TR_SUM),
            "tail_rms_tracking": rms(_TR_SQ),
        }
    for k in m:
        m[k][dead] = np.nan
        if "chit" in k and not resilient:
            m[k][:] = np.nan
    return m, T_last, div, dead


def bound_metrics(agent, l3, resilient, diverged_at):
    """psi1, varpi (max over agents) and the ultimate-bound estimate of the paper's proof,
    Upsilon = max_i [psi1_i / (1 - |1 - l3|) + varpi_i / (1 - eps2_i)] (inf when a factor is >= 1)."""
    psi1, varpi, eps2 = agent[:, :, 0], agent[:, :, 1], agent[:, :, 2]
    a = np.abs(1.0 - l3)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        ups = np.where(a < 1, psi1 / (1 - a), np.inf) + np.where(eps2 < 1, varpi / (1 - eps2), np.inf)
    out = {"psi1": psi1.max(axis=1), "varpi": varpi.max(axis=1), "bound_estimate": ups.max(axis=1)}
    bad = ~np.isnan(diverged_at) | (not resilient)
    for v in out.values():
        v[bad] = np.nan
    return out


def metrics_from_acc(acc, steps, resilient):
    m, last_bad, div, dead = _finish_metrics(acc, resilient)
    settle = np.where(last_bad < 0, 0.0, last_bad + 1.0)
    settle[(last_bad + 1 >= steps) | dead] = np.nan
    m["settling_step"] = settle
    m["diverged_at"] = np.where(dead, div, np.nan)
    m["reset_count"] = acc[:, _RESETS].copy()
    for key, slot in (("max_gamma_radius", _GAMMA_MAX), ("min_sigma_phi", _SIGMA_MIN), ("max_du", _DU_MAX)):
        v = acc[:, slot].copy()
        v[~np.isfinite(v)] = np.nan
        m[key] = v
    return {k: m[k] for k in METRICS}


# ============================================================================ the driver

def simulate_batch(scenario, overrides=None, seeds=None, metrics_only=False, chunk_size=None, tail=TAIL,
                   tol=SETTLING_TOL, dos_mean_on=20.0, dos_mean_off=150.0, progress=None):
    """Run many variants of a scenario.

    Parameters
    ----------
    scenario : Scenario
        The base scenario.
    overrides : dict, optional
        Parameter name -> B values: ``eta``, ``rho``, ``lambda``, ``mu``,
        ``eps1``, ``eps2``, ``l1`` .. ``l8``, ``hold_decay`` (B,), ``du_limit`` (B,)
        or (B, m) (one limit per input component), ``l`` (B, 8), ``phi0``
        (B, n, n Ly + m Lu), ``u_init`` (B, N, m), ``initial_output`` (B, N, n),
        ``dos`` (a list of B :class:`~rmfac.DosSchedule`), ``fdi`` (a list
        of B FDI models, each replacing the scenario's for its variant; fastest when
        they are functions of time alone: bias, ramp, sine, noise), ``fdi_phase``
        (B,) (phase of every paper FDI entry, in steps), ``fdi_amplitude`` (B,)
        (a factor >= 0 on the whole injected FDI signal). For PFDL/FFDL ``eta``
        may also be (B, Ly + Lu).
    seeds : array of B ints, optional
        One seeded random aperiodic DoS schedule per variant
        (:func:`~rmfac.random_dos` with ``dos_mean_on`` /
        ``dos_mean_off``, on every agent and component), replacing the
        scenario's DoS.
    metrics_only : bool
        Keep no trajectories, only :data:`rmfac.sim.batch.METRICS` (memory O(B x N)).
    chunk_size : int, optional
        Variants per compiled call (default: about ``rmfac.memory.CHUNK_AGENT_STEPS`` agent-steps, a
        fraction of a second, so that Ctrl-C and progress are never held up for long; at most 2048,
        256 with per-variant FDI). Results do not depend on it.
    tail, tol : float
        Tail fraction and settling threshold of the metrics (as in
        :meth:`rmfac.Result.metric_values`).
    dos_mean_on, dos_mean_off : float
        Mean lengths (steps) of the jammed and the free intervals of the
        ``seeds`` schedules (defaults 20 and 150; unused without ``seeds``).
    progress : callable(done, total), optional
        Called after each chunk with the number of variants done.

    Returns
    -------
    BatchResult
        B variants, in the order of the overrides (or seeds).

    Raises
    ------
    TypeError
        ``scenario`` is not an :class:`rmfac.Scenario`, ``overrides`` is not a dict, or an
        argument of the wrong kind (``tail``, ``tol``, ``dos_mean_on``, ``dos_mean_off``
        not numbers, ``chunk_size`` not an integer, ``metrics_only`` not True/False,
        ``progress`` not callable); the message names the argument.
    ValueError
        An unknown override, values of the wrong length or shape, no variants, ``seeds``
        that are not integers >= 0, ``tail`` outside (0, 1], ``tol`` not a finite positive
        number, a ``chunk_size`` < 1 or a DoS mean < 1. Everything is checked before any work.

    Examples
    --------
    >>> import rmfac
    >>> sc = rmfac.paper_scenario("leaderless", steps=40)
    >>> out = simulate_batch(sc, overrides={"rho": [0.05, 0.1]}, seeds=[1, 2])
    >>> len(out), out.arrays["y"].shape, out.metrics["reset_count"].shape
    (2, (2, 41, 3, 2), (2,))
    >>> out.variant(1).controller.rho
    0.1
    """
    from rmfac.model.scenario import Scenario

    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario: expected an rmfac.Scenario, got {type(scenario).__name__}")
    # every argument is checked before any work
    tail = check_tail(tail)
    tol = check_positive(tol, "tol", "a positive number (the settling threshold)")
    metrics_only = check_flag(metrics_only, "metrics_only")
    if chunk_size is not None:
        chunk_size = check_count(chunk_size, "chunk_size")
    dos_mean_on = check_mean_length(dos_mean_on, "dos_mean_on")
    dos_mean_off = check_mean_length(dos_mean_off, "dos_mean_off")
    check_progress(progress)
    overrides, seeds, B = validate_overrides(scenario, overrides, seeds)

    if chunk_size is None:
        chunk_size = default_chunk_size(scenario, "fdi" in overrides)

    schedules = len(np.unique(seeds)) if seeds is not None else B if "dos" in overrides else 1
    check_batch(scenario, B, metrics_only=metrics_only, chunk_size=chunk_size,      # before any allocation
                dos_schedules=schedules, fdi_variants="fdi" in overrides)
    settings = {"dos_mean_on": dos_mean_on, "dos_mean_off": dos_mean_off, "tail": tail, "tol": tol}
    T = scenario.steps
    gains, u_init, y_init = per_variant(scenario, overrides, B)
    resilient = scenario.controller.scheme == "resilient"
    acc = np.empty((B, NSLOTS))
    agent = np.empty((B, scenario.n_agents, 3 + 2 * scenario.n))
    phases = _c(overrides.get("fdi_phase", np.zeros(B)))
    fdi_vary = {"phase": "fdi_phase" in overrides, "amplitude": _c(overrides.get("fdi_amplitude", np.ones(B)))}
    arrays = None if metrics_only else allocate(scenario, B)
    setup = Setup(scenario, tail, tol)
    for lo in range(0, B, chunk_size):
        hi = min(B, lo + chunk_size)
        H, hidx = _dos_flags(setup, overrides, seeds, lo, hi, settings)
        part = slice(lo, hi)
        rec = None if arrays is None else {k: v[part] for k, v in arrays.items() if k != "y0"}
        phase = phases[part]
        with np.errstate(all="ignore"):
            run_chunk(setup, Params(*(v[part] for v in gains)), u_init[part], y_init[part], H, hidx,
                       phase, fdi_vary["phase"], fdi_vary["amplitude"][part], acc[part], agent[part], rec,
                       fdis=overrides["fdi"][lo:hi] if "fdi" in overrides else None)
        if rec is not None:
            rec["dos"][:] = H[hidx]
        if progress is not None:
            progress(hi, B)
    metrics = metrics_from_acc(acc, T, resilient)
    metrics.update(bound_metrics(agent, gains.l[:, 2], resilient, metrics["diverged_at"]))
    if arrays is not None:
        for b in range(B):
            div = metrics["diverged_at"][b]
            if not np.isnan(div):
                mask_divergence({k: v[b] for k, v in arrays.items() if k != "y0"}, int(div))
    return BatchResult(scenario, metrics, arrays, overrides, seeds, settings)


def allocate(sc, B):
    """The trajectory arrays of B variants of scenario ``sc``, NaN-filled (used by rmfac.sim.engines too).

    Parameters
    ----------
    sc : Scenario
    B : int
        Variants.

    Returns
    -------
    dict of str to ndarray
        ``y`` (B, T+1, N, n), ``u`` (B, T, N, m) and the other arrays of a result (``y0`` once, with a leader).
    """
    T, N, n, m = sc.steps, sc.n_agents, sc.n, sc.m
    L = sc.controller.phi0.shape[1]
    a = {"y": np.full((B, T + 1, N, n), np.nan), "u": np.full((B, T, N, m), np.nan)}
    if not sc.leaderless:
        a["y0"] = sc.reference().astype(float)
    for k in ("xi", "xi_measured", "chi", "delta"):
        a[k] = np.full((B, T, N, n), np.nan)
    a["dos"] = np.empty((B, T, N, n))
    a["phi_hat"] = np.full((B, T, N, n, L), np.nan)
    a["reset"] = np.zeros((B, T, N), dtype=bool)
    if sc.controller.scheme == "resilient":
        for k in OBSERVER_ARRAYS:
            a[k] = np.full((B, T, N, n), np.nan)
    return a


def _recorder(rec, N, n, m, L):
    """The :class:`Rec` of the recording arrays (zero-size ones where nothing is kept)."""
    e = np.empty((0, 0, N, n))
    shapes = {"u": (0, 0, N, m), "phi_hat": (0, 0, N, n, L), "reset": (0, 0, N), "y": (0, 0, N, n)}
    fields = {}
    for name in Rec._fields:
        if rec is not None and name in rec:
            fields[name] = rec[name]
        elif name == "reset":
            fields[name] = np.empty(shapes[name], dtype=bool)
        else:
            fields[name] = np.empty(shapes.get(name, e.shape))
    return Rec(**fields)


class Setup:
    """What every chunk of a run of scenario ``sc`` shares, computed once (not per chunk or per
    call): the sizes, the run-wide settings :class:`Opts` (without recording), the leader's
    trajectory, the graph's neighbour lists and pinning, the disturbance, the plant weights of a
    paper plant, the scenario's DoS flags and its compiled FDI (these two when first asked for).

    Parameters
    ----------
    sc : Scenario
    tail, tol : float
        The metrics' tail fraction and settling threshold (checked by the caller).

    Examples
    --------
    >>> import rmfac
    >>> s = Setup(rmfac.paper_scenario("leader-follower", steps=50), 0.2, 0.05)
    >>> s.T, s.N, s.n, s.opts.k0, s.paper, s.dos().shape
    (50, 6, 2, 40, True, (1, 50, 6, 2))
    """

    def __init__(self, sc, tail, tol):
        T, N, n, m = sc.steps, sc.n_agents, sc.n, sc.m
        c = sc.controller
        self.scenario = sc
        self.T, self.N, self.n, self.m, self.L = T, N, n, m, c.phi0.shape[1]
        leader = not sc.leaderless
        k0 = min(T - 1, int(np.floor(T * (1 - tail))))
        self.opts = Opts(scheme=SCHEME_CODE[c.scheme], hold=c.scheme != "mfac", norm_kind=NORM_CODE[c.matrix_norm],
                         output=c.estimator == "output", leader=leader, k0=k0, tol=float(tol), record=False,
                         observers=False, c0=n * c.Ly)
        self.y0 = _c(sc.reference() if leader else np.zeros((T, n)))
        self.d = _c(sc.disturbance_array())
        self.nbrs, self.g = sc.graph.neighbors(), _c(sc.graph.pinning)
        self.paper = isinstance(sc.plant, PaperPlant)
        self.w = _c(sc.plant.weights) if self.paper else None
        self._cache = {}

    def dos(self):
        """The scenario's own DoS flags, H (1, T, N, n) uint8 for :class:`World` (one schedule)."""
        if "dos" not in self._cache:
            self._cache["dos"] = self.scenario.dos_flags().astype(np.uint8)[None]
        return self._cache["dos"]

    def program(self, own=True):
        """The compiled FDI program: the scenario's (``own``; None for an FDI without a compiled form)
        or the empty one (variants with their own time-only signals)."""
        key = "own" if own else "none"
        if key not in self._cache:
            f = self.scenario.fdi if own else FDI()
            self._cache[key] = f.compile(self.T, self.N, self.n)
        return self._cache[key]


def _to_blocks(x, W):
    """Per-variant values (B, ...) as blocks of W variants (nblk, ..., W), the variant axis last and
    contiguous; the last block is padded with copies of the last variant."""
    x = np.asarray(x)
    B = x.shape[0]
    nblk = -(-B // W)
    idx = np.minimum(np.arange(nblk * W), B - 1)
    return np.ascontiguousarray(np.moveaxis(x[idx].reshape((nblk, W) + x.shape[1:]), 1, -1))


def _from_blocks(xb, B):
    """The inverse of :func:`_to_blocks`: (nblk, ..., W) back to (B, ...)."""
    nblk, W = xb.shape[0], xb.shape[-1]
    return np.moveaxis(xb, -1, 1).reshape((nblk * W,) + xb.shape[1:-1])[:B]


def block_width(B, paper=True, threads=1):
    """Variants per block for a chunk of B variants.

    1 for fewer than ``SMALL_BATCH`` (8) variants and for the Python loop of a user plant or FDI (a
    single run, a small batch: a block of one variant is compiled for that width and costs what the
    variant alone does). Otherwise the fewest blocks of at most ``BLOCK`` (128) variants, at least one
    per thread while each gets ``SMALL_BATCH`` variants, of equal widths (the last block is
    padded to the width with copies of the last variant, computed and not used).

    Parameters
    ----------
    B : int
        The variants of the chunk.
    paper : bool, default True
        Whether the chunk runs in the compiled paper-plant loop.
    threads : int, default 1
        The threads the blocks are split among.

    Returns
    -------
    int
        The block width W.

    Examples
    --------
    >>> block_width(1), block_width(7), block_width(32), block_width(32, threads=2), block_width(10_000)
    (1, 1, 32, 16, 127)
    """
    if not paper or B < SMALL_BATCH:
        return 1
    nblk = max(-(-B // BLOCK), min(threads, B // SMALL_BATCH))
    return -(-B // nblk)


def run_chunk(setup, p, u_init, y_init, H, hidx, phase, use_phase, amp, acc, agent, rec, fdis=None, sig=None):
    """Run variants of one chunk of ``setup``'s scenario (a :class:`Setup`), writing metric accumulators
    (and trajectories). ``fdis``: one FDI per variant (replacing the scenario's); when all are functions
    of time alone their signals are stacked (``sig``, (B, T, N, n)) and the compiled paths add them, else
    the Python loop runs one runner per variant. ``sig`` given instead: the variants' own time-only
    signals, already stacked (B, T, N, n), replacing the scenario's FDI. The variants run in blocks of
    :func:`block_width` (variant axis last)."""
    sc = setup.scenario
    T, N, n, m, L = setup.T, setup.N, setup.n, setup.m, setup.L
    Bc = y_init.shape[0]
    c = sc.controller
    o = setup.opts._replace(record=rec is not None, observers=rec is not None and "chi_hat" in rec)
    y0 = setup.y0
    d = setup.d if setup.paper else setup.d.copy()   # a user plant is handed rows of it
    if sig is not None:
        prog = setup.program(own=False)
    elif fdis is None:
        sig = np.zeros((0, T, N, n))
        prog = setup.program()
    else:
        sig = np.zeros((0, T, N, n))
        progs = [f.compile(T, N, n) for f in fdis]
        prog = setup.program(own=False) if all(_time_only(q) for q in progs) else None
        if prog is not None:
            sig = np.stack([q.add for q in progs])
    paper = setup.paper and prog is not None
    W = block_width(Bc, paper, nb.config.NUMBA_NUM_THREADS)
    nblk = -(-Bc // W)

    def blk(x):
        return _to_blocks(x, W)

    z = np.zeros((nblk, N, n, W))
    ctl = Ctl(u=blk(_c(u_init)), du=np.zeros((nblk, N, m, W)), du_past=np.zeros((nblk, N, c.Lu - 1, m, W)),
              dy=np.zeros((nblk, N, c.Ly, n, W)), y_prev=np.full((nblk, N, n, W), np.nan),
              phi=blk(np.broadcast_to(p.phi0[:, None], (Bc, N, n, L))), chi_prev=z.copy(), chih=z.copy(),
              thh=z.copy(), dh=z.copy(), deh=z.copy())
    pb = Params(*(blk(x) for x in p))
    r = _recorder(rec, N, n, m, L)
    scratch = new_scratch(nblk, N, n, L, W)
    acc_b, agent_b = new_accumulators(nblk, W, Bc, N, n)
    world = World(y0, *setup.nbrs, setup.g, d, H, blk(hidx.astype(np.int64)))
    att = None
    if prog is not None:
        R = prog.rep_k0.shape[0]
        fmem = np.zeros((nblk, R, int(prog.rep_len.max()) if R else 0, N, n, W))
        sigb = blk(sig) if sig.shape[0] else np.zeros((nblk, 0, N, n, W))
        att = Attack(fmem, sigb, blk(_c(amp)), blk(_c(phase)), bool(use_phase))
    if paper:
        # segments of about CHUNK_AGENT_STEPS agent-steps: a long run or a large network never holds up
        # an interruption (the signal is acted on between segments)
        seg = max(1, CHUNK_AGENT_STEPS // max(1, Bc * N))
        scratch.y[:] = blk(_c(y_init))
        _paper_segments(T, seg, W, (o, Bc, setup.w, world, prog, att, ctl, pb, acc_b, agent_b, acc, agent, r, scratch))
        return
    # Python loop over time for user plants / FDI, calling the same compiled variant_step (blocks of one variant)
    x = [sc.plant.initial_state(y_init[b]) for b in range(Bc)]
    stopped = acc_b[:, _DIVERGED, 0]                 # a view: < 0 while the variant runs
    if att is not None:
        runners = None
    elif fdis is None:
        runners = [sc.fdi.runner(T, N, n) for _ in range(Bc)]
    else:
        runners = [(f.with_paper_phase(float(phase[b])) if use_phase else f).runner(T, N, n)
                   for b, f in enumerate(fdis)]
    y = scratch.y
    bad = np.zeros(1)
    for k in range(T + 1):
        for b in range(Bc):
            if stopped[b] < 0:
                y[b, :, :, 0] = user_array(sc.plant.output(k, x[b]), (N, n),
                                           f"plant: {type(sc.plant).__name__}.output(k, x) at step k = {k}")
                if rec is not None:
                    rec["y"][b, k] = y[b, :, :, 0]
                diverged(y[b], bad, 1)
                if bad[0]:
                    stopped[b] = k
        if k == T or not (stopped < 0).any():
            break
        if att is not None:
            _fdi_variants(prog, att, k, y, acc_b, scratch)
        else:
            for b in range(Bc):
                if stopped[b] < 0:
                    scratch.delta[b, :, :, 0] = amp[b] * np.asarray(runners[b](k, y[b, :, :, 0]), dtype=float)
        np.add(y, scratch.delta, out=scratch.yt)
        _step_variants(k, y, world, o, ctl, pb, acc_b, agent_b, r, scratch)
        for b in range(Bc):
            if stopped[b] < 0:
                x[b] = sc.plant.update(k, x[b], ctl.u[b, :, :, 0], d[k])
    acc[:] = _from_blocks(acc_b, Bc)
    agent[:] = _from_blocks(agent_b, Bc)


@hot
def _fdi_variants(prog, att, k, y, acc_b, scratch):
    """The compiled FDI of every live variant (blocks of one variant)."""
    for b in range(y.shape[0]):
        if acc_b[b, _DIVERGED, 0] < 0:
            variant_fdi(prog, block_attack(att, b), k, y[b], scratch.delta[b], scratch.tf[b], 1)


@hot
def variant_fdi(prog, att, k, y, out, tf, W):
    """delta (N, n, W) of a block of variants at step k: the program, plus the variants' own signals
    ``att.sig`` when the variants carry their own time-only FDI, times each variant's amplitude."""
    fdi_block(prog, k, y, att.fmem, att.phase, att.use_phase, out, tf, W)
    own = att.sig.shape[0] > 0
    amp = att.amp
    N, n = y.shape[0], y.shape[1]
    for i in range(N):
        for q in range(n):
            if own:
                for v in range(W):
                    out[i, q, v] = amp[v] * (out[i, q, v] + att.sig[k, i, q, v])
            else:
                for v in range(W):
                    out[i, q, v] = amp[v] * out[i, q, v]


__all__ = ["BatchResult", "simulate_batch"]
