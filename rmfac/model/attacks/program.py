"""The compiled FDI: the paper's signal in numba and an FDI model as a program of plain arrays.

:meth:`rmfac.FDI.compile` turns an FDI model into an :class:`FdiProgram` (through
:class:`ProgramBuilder`); the batched engine applies it with :func:`fdi_block`, one step of
every agent of a block of variants (the variant axis last; :func:`fdi_program_delta` is the same for
one variant, with the replay memory of :func:`fdi_memory`). The paper's signal is written once, here
(:func:`paper_fdi_time`, :func:`paper_fdi_apply`, :func:`paper_fdi_lane`), and used by
:class:`rmfac.PaperFDI` too. :class:`FdiRunner` is the stateful Python counterpart for FDI models that
have no compiled form (callables).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rmfac._checks import step_index
from rmfac.kernel import hot, jit, lane

__all__ = []


# ============================================================================ the paper's signal (compiled)

@jit
def paper_fdi_time(k, period, phase):
    """The time factors of the paper's FDI at t = k + phase: cos(5 pi t/T), cos(4 pi t/T), sin(2 pi t/T)."""
    t = k + phase
    return np.cos(5 * np.pi * t / period), np.cos(4 * np.pi * t / period), np.sin(2 * np.pi * t / period)


@jit
def paper_fdi_apply(c5, c4, s2, y, out):
    """delta(k, y) of the paper for one agent (n = 2) from the time factors (compiled).

    delta_1 = 0.5 c5 sin(y1) + 0.5 c4 sin(y1) cos(y2),  delta_2 = 0.5 c5 cos(y1) + 0.5 s2 sin(y1) cos(y2).

    Parameters
    ----------
    c5, c4, s2 : float
        The time factors cos(5 pi t/T), cos(4 pi t/T), sin(2 pi t/T) (``paper_fdi_time``).
    y : ndarray, shape (2,)
        The agent's true output.
    out : ndarray, shape (2,)
        Receives delta (written in place; nothing is returned).

    Examples
    --------
    >>> out = np.empty(2)
    >>> paper_fdi_apply(1.0, 1.0, 0.0, np.array([0.0, 0.0]), out)
    >>> out.tolist()
    [0.0, 0.5]
    >>> paper_fdi_apply(1.0, 0.5, 1.0, np.array([np.pi / 2, 0.0]), out)
    >>> out.round(12).tolist()
    [0.75, 0.5]
    """
    s1 = np.sin(y[0])
    s1c2 = s1 * np.cos(y[1])
    out[0] = 0.5 * c5 * s1 + 0.5 * c4 * s1c2
    out[1] = 0.5 * c5 * np.cos(y[0]) + 0.5 * s2 * s1c2


@lane
def _paper_pair(c5, c4, s2, y0, y1):
    """The same arithmetic as :func:`paper_fdi_apply`, returned as a pair (no scratch array)."""
    s1 = np.sin(y0)
    s1c2 = s1 * np.cos(y1)
    return 0.5 * c5 * s1 + 0.5 * c4 * s1c2, 0.5 * c5 * np.cos(y0) + 0.5 * s2 * s1c2


@jit
def paper_fdi_lane(k, y, period, phase, out):
    """delta(k, y) of the paper for one agent (n = 2), at time k + phase (compiled)."""
    c5, c4, s2 = paper_fdi_time(k, period, phase)
    paper_fdi_apply(c5, c4, s2, y, out)


@jit
def paper_fdi_lanes(k, y, period, phase, out):
    """:func:`paper_fdi_lane` for every row of ``y`` (L, 2), into ``out`` (L, 2) (compiled)."""
    for i in range(y.shape[0]):
        paper_fdi_lane(k, y[i], period, phase, out[i])


# ============================================================================ the stateful runner

class FdiRunner:
    """A stateful FDI for one run: ``r(k, y) -> delta (N, n)``, called once per
    step in order k = 0..T-1 with the true outputs y (N, n).

    Built on the memory interface (one memory per agent, :attr:`memory`).
    Make one with :meth:`rmfac.FDI.runner`.
    """

    def __init__(self, fdi, steps, n_agents, n):
        self.fdi, self.steps, self.n_agents, self.n = fdi, steps, n_agents, n
        self.k = 0
        self.memory = [np.asarray(fdi.initial_memory(n), dtype=float) for _ in range(n_agents)]

    def __call__(self, k, y):
        k = step_index(k)
        if k != self.k or k >= self.steps:
            raise ValueError(f"fdi runner: expected step {self.k} (call it once per step k = 0..{self.steps - 1} "
                             f"in order), got k = {k}")
        y = np.asarray(y, dtype=float)
        if y.shape != (self.n_agents, self.n):
            raise ValueError(f"fdi runner: expected y of shape {(self.n_agents, self.n)}, got {y.shape}")
        self.k += 1
        out = np.empty_like(y)
        for i in range(self.n_agents):
            out[i] = self.fdi.delta_agent(k, i, y[i], self.memory[i])
            self.memory[i] = self.fdi.record(k, i, y[i], self.memory[i])
        return out


# ============================================================================ the compiled program

class FdiProgram(NamedTuple):
    """An FDI compiled to plain arrays for :func:`fdi_block` (and :func:`fdi_program_delta`).

    Attributes
    ----------
    add : ndarray (T, N, n)
        The sum of the time-only terms (bias, ramp, sine, noise), masks and gains applied.
    scale : ndarray (T, N, n)
        The sum of the scaling factors (delta += scale y), masks and gains applied.
    paper_period, paper_phase : ndarray (P,)
        The ``paper`` entries.
    paper_mask : ndarray (P, T, N) float
        The gain of each paper entry where it is active, 0 elsewhere.
    rep_k0, rep_len : ndarray (R,) int64
        The ``replay`` entries: first recorded step and recording length.
    rep_src : ndarray (R, T) int64
        The replayed step k0 + (k - w0) mod len at step k, -1 when inactive.
    rep_agents : ndarray (R, N) bool
        The attacked (and recorded) agents of each replay entry.
    rep_gain : ndarray (R,)
        The gain of each replay entry.

    The replay memory of one variant is an array (R, max(rep_len), N, n)
    (``rmfac.model.attacks.program.fdi_memory``).

    Parameters
    ----------
    add, scale, paper_period, paper_phase, paper_mask, rep_k0, rep_len, rep_src, rep_agents, rep_gain
        The fields above, in this order (T steps, N agents, n output components, P paper and R
        replay entries). Programs are made by :meth:`rmfac.FDI.compile`, not by hand.

    Examples
    --------
    >>> from rmfac.model.attacks import BiasFDI, PaperFDI
    >>> prog = BiasFDI([0.5, -1.0], agents=[1]).compile(steps=5, n_agents=2, n=2)
    >>> prog.add.shape, prog.add[0].tolist()
    ((5, 2, 2), [[0.0, 0.0], [0.5, -1.0]])
    >>> prog.paper_mask.shape, prog.rep_src.shape       # no paper entry (P = 0), no replay (R = 0)
    ((0, 5, 2), (0, 5))
    >>> PaperFDI().compile(5, 2, 2).paper_mask.shape    # P = 1, active (gain 1) at every step
    (1, 5, 2)
    """

    add: np.ndarray
    scale: np.ndarray
    paper_period: np.ndarray
    paper_phase: np.ndarray
    paper_mask: np.ndarray
    rep_k0: np.ndarray
    rep_len: np.ndarray
    rep_src: np.ndarray
    rep_agents: np.ndarray
    rep_gain: np.ndarray


class ProgramBuilder:
    """Collects the terms of an FDI model for :meth:`rmfac.FDI.compile` (T steps, N agents, n components);
    :meth:`program` returns the :class:`FdiProgram`."""

    def __init__(self, steps, n_agents, n):
        self.T, self.N, self.n = steps, n_agents, n
        self.add = np.zeros((steps, n_agents, n))
        self.scale = np.zeros((steps, n_agents, n))
        self.papers, self.replays = [], []

    def add_term(self, term, mask):
        self.add = self.add + np.where(mask[:, :, None], term, 0.0)

    def scale_term(self, term, mask):
        self.scale = self.scale + np.where(mask[:, :, None], term, 0.0)

    def paper(self, period, phase, weight):
        self.papers.append((float(period), float(phase), np.asarray(weight, dtype=float)))

    def replay(self, k0, length, src, agents, gain):
        self.replays.append((int(k0), int(length), np.asarray(src, dtype=np.int64), np.asarray(agents, dtype=bool),
                             float(gain)))

    def program(self):
        T, N = self.T, self.N
        P, R = self.papers, self.replays
        c = np.ascontiguousarray
        return FdiProgram(
            add=c(self.add), scale=c(self.scale),
            paper_period=np.array([p[0] for p in P], dtype=float),
            paper_phase=np.array([p[1] for p in P], dtype=float),
            paper_mask=c(np.stack([p[2] for p in P])) if P else np.zeros((0, T, N)),
            rep_k0=np.array([r[0] for r in R], dtype=np.int64),
            rep_len=np.array([r[1] for r in R], dtype=np.int64),
            rep_src=c(np.stack([r[2] for r in R])) if R else np.zeros((0, T), dtype=np.int64),
            rep_agents=c(np.stack([r[3] for r in R])) if R else np.zeros((0, N), dtype=bool),
            rep_gain=np.array([r[4] for r in R], dtype=float))


def fdi_memory(prog, variants=None, n_agents=None, n=None):
    """The replay memory of a program, zeros (R, maxlen, N, n), or (B, R, maxlen, N, n) for B ``variants``.

    ``n_agents`` and ``n``, when given, are checked against the program.

    >>> from rmfac.model.attacks import ReplayFDI
    >>> prog = ReplayFDI(record=[0, 3]).compile(10, 2, 1)
    >>> fdi_memory(prog, 4).shape
    (4, 1, 3, 2, 1)
    """
    _, N, nn = prog.add.shape
    if (n_agents is not None and n_agents != N) or (n is not None and n != nn):
        raise ValueError(f"fdi_memory: the program is for N = {N}, n = {nn}, got n_agents = {n_agents}, n = {n}")
    R = prog.rep_k0.shape[0]
    maxlen = int(prog.rep_len.max()) if R else 0
    shape = (R, maxlen, N, nn)
    return np.zeros(shape if variants is None else (int(variants),) + shape)


fdi_program_memory = fdi_memory


@jit
def fdi_program_delta(prog, k, y, mem, phase_override, use_phase_override, out):
    """delta (N, n) of every agent at step ``k`` for a compiled :class:`FdiProgram` (numba).

    Parameters
    ----------
    prog : FdiProgram
    k : int
        The step, called for k = 0..T-1 in order (the replay memory is updated).
    y : ndarray (N, n)
        The true outputs.
    mem : ndarray (R, maxlen, N, n)
        This variant's replay memory (``rmfac.model.attacks.program.fdi_memory``), updated in place.
    phase_override : float
        With ``use_phase_override``, the phase of every paper entry.
    use_phase_override : bool
    out : ndarray (N, n)
        Receives delta (must not alias ``y``).

    Notes
    -----
    A block of one variant of :func:`fdi_block`. delta starts at 0.0 and only active terms are added, so a program of a
    single paper entry on every agent gives exactly :func:`paper_fdi_apply`.

    Examples
    --------
    The paper's FDI on N = 3 agents (n = 2) at step 4 equals the one-agent lane:

    >>> from rmfac.model.attacks import PaperFDI
    >>> prog = PaperFDI().compile(10, 3, 2)
    >>> mem = fdi_memory(prog)                  # no replay entry: shape (0, 0, 3, 2)
    >>> y, out = np.ones((3, 2)), np.empty((3, 2))
    >>> fdi_program_delta(prog, 4, y, mem, 0.0, False, out)
    >>> out.round(6).tolist()
    [[0.647563, 0.273723], [0.647563, 0.273723], [0.647563, 0.273723]]
    >>> ref = np.empty(2)
    >>> paper_fdi_lane(4, y[0], PaperFDI().period, PaperFDI().phase, ref)
    >>> bool(np.array_equal(out[0], ref))
    True
    """
    N, n = y.shape
    R, ml = mem.shape[0], mem.shape[1]
    phase = np.full(1, phase_override)
    tf = np.empty((3, 1))
    fdi_block(prog, k, y.reshape((N, n, 1)), mem.reshape((R, ml, N, n, 1)), phase, use_phase_override,
              out.reshape((N, n, 1)), tf, 1)


@hot
def fdi_block(prog, k, y, mem, phase, use_phase, out, tf, W):
    """delta (N, n, W) of every agent and every variant v of a block at step ``k`` for a compiled
    :class:`FdiProgram` (numba; the variant axis last).

    Parameters
    ----------
    prog : FdiProgram
    k : int
        The step, called for k = 0..T-1 in order (the replay memory is updated).
    y : ndarray (N, n, W)
        The true outputs.
    mem : ndarray (R, maxlen, N, n, W)
        The replay memory of the block's variants, updated in place.
    phase : ndarray (W,)
        With ``use_phase``, the phase of every paper entry, per variant.
    use_phase : bool
    out : ndarray (N, n, W)
        Receives delta (must not alias ``y``).
    tf : ndarray (3, W)
        Scratch: the time factors of the paper's signal.
    W : int
        The number of variants of the block.

    Examples
    --------
    Two variants (W = 2) of the paper's FDI on one agent, the second with a phase of 100 steps,
    equal the one-agent lane:

    >>> from rmfac.model.attacks import PaperFDI
    >>> prog = PaperFDI().compile(10, 1, 2)
    >>> y, out = np.ones((1, 2, 2)), np.empty((1, 2, 2))
    >>> mem = np.zeros((0, 0, 1, 2, 2))
    >>> fdi_block(prog, 4, y, mem, np.array([0.0, 100.0]), True, out, np.empty((3, 2)), 2)
    >>> ref = np.empty(2)
    >>> paper_fdi_lane(4, y[0, :, 1], PaperFDI().period, 100.0, ref)
    >>> bool(np.array_equal(out[0, :, 1], ref))
    True
    """
    N, n = y.shape[0], y.shape[1]
    for i in range(N):
        for c in range(n):
            a = 0.0 + prog.add[k, i, c]
            s = prog.scale[k, i, c]
            if s != 0.0:
                for v in range(W):
                    out[i, c, v] = a + s * y[i, c, v]
            else:
                for v in range(W):
                    out[i, c, v] = a
    for p in range(prog.paper_period.shape[0]):
        on = False
        for i in range(N):
            if prog.paper_mask[p, k, i] != 0.0:
                on = True
        if on:
            if use_phase:
                for v in range(W):
                    tf[0, v], tf[1, v], tf[2, v] = paper_fdi_time(k, prog.paper_period[p], phase[v])
            else:
                c5, c4, s2 = paper_fdi_time(k, prog.paper_period[p], prog.paper_phase[p])
                for v in range(W):
                    tf[0, v], tf[1, v], tf[2, v] = c5, c4, s2
            for i in range(N):
                w = prog.paper_mask[p, k, i]
                if w == 1.0:
                    for v in range(W):
                        d0, d1 = _paper_pair(tf[0, v], tf[1, v], tf[2, v], y[i, 0, v], y[i, 1, v])
                        out[i, 0, v] += d0
                        out[i, 1, v] += d1
                elif w != 0.0:
                    for v in range(W):
                        d0, d1 = _paper_pair(tf[0, v], tf[1, v], tf[2, v], y[i, 0, v], y[i, 1, v])
                        out[i, 0, v] += w * d0
                        out[i, 1, v] += w * d1
    for r in range(prog.rep_k0.shape[0]):
        src = prog.rep_src[r, k]
        g = prog.rep_gain[r]
        k0 = prog.rep_k0[r]
        if src >= 0:
            j = src - k0
            for i in range(N):
                if prog.rep_agents[r, i]:
                    for c in range(n):
                        for v in range(W):
                            out[i, c, v] += g * (mem[r, j, i, c, v] - y[i, c, v])
        j = k - k0
        if 0 <= j < prog.rep_len[r]:
            for i in range(N):
                if prog.rep_agents[r, i]:
                    for c in range(n):
                        for v in range(W):
                            mem[r, j, i, c, v] = y[i, c, v]
