"""The search space of the attack search: candidate attacks and the unit box that encodes them.

An ``Attack`` is a candidate: jammed intervals per DoS channel group and a piecewise-constant
FDI; it turns into the rmfac models of a replayable scenario (:meth:`Attack.to_scenario`) and into
the time table the batched engine compiles in one step (:meth:`Attack.eval_fdi`, a
``TableFDI``). An :class:`AttackSpace` maps the unit box [0, 1]^d of the optimisers onto the
candidates of a budget (:meth:`AttackSpace.decode`, :meth:`AttackSpace.encode`).

Examples
--------
>>> import numpy as np, rmfac
>>> from rmfac.analysis.attack.budget import AttackBudget
>>> from rmfac.analysis.attack.space import AttackSpace
>>> sp = AttackSpace(rmfac.paper_scenario("leader-follower", steps=100), AttackBudget(fdi_amplitude=0.5))
>>> sp.decode(sp.center()).intervals
()
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from rmfac.analysis.attack.budget import BUDGET_SLACK, AttackBudget

from rmfac._checks import check_count
from rmfac.model.attacks import FDI, BiasFDI, DosBlock, DosSchedule, FDISum, TimeTableFDI
from rmfac.model.scenario import Scenario

__all__ = []

# ============================================================================ candidate attacks

@dataclass(eq=False)
class TableFDI(TimeTableFDI):
    """A time-only FDI given as a whole (T, N, n) table (evaluation only: it has no TOML form;
    its compiled signal equals the FDISum of BiasFDI pieces of :meth:`Attack.fdi_model` bit for bit)."""

    table: np.ndarray = None
    name = "table"

    def _validate_model(self, steps, n_agents, n):
        if self.table.shape != (steps, n_agents, n):
            raise ValueError(f"table FDI: expected a table of shape {(steps, n_agents, n)}, got {self.table.shape}")

    def _delta(self, k, i, y):
        return np.broadcast_to(self.table[k, i], y.shape).copy()

    def _table(self, steps, n_agents, n):
        return self.table

    def describe(self):
        raise TypeError("table FDI: evaluation only; use Attack.fdi_model() for a replayable FDI")


@dataclass(eq=False)
class Attack:
    """A candidate attack: jammed intervals per DoS channel group and a piecewise-constant FDI.

    Attributes
    ----------
    steps, n_agents, n : int
    groups : tuple of (agents, components)
        The DoS channel groups (lists of indices).
    intervals : tuple of tuple of (start, stop)
        Per group, the jammed ``[start, stop)`` intervals (any order, may overlap).
    breaks : tuple of int
        P + 1 piece boundaries 0 = b_0 < ... < b_P = T.
    values : ndarray (P, N, n)
        delta_i,c(k) = values[p, i, c] for b_p <= k < b_{p+1}.

    Examples
    --------
    >>> import numpy as np
    >>> a = Attack(10, 1, 1, groups=(([0], [0]),), intervals=(((2, 4),),), breaks=(0, 5, 10),
    ...            values=np.array([[[0.5]], [[-0.5]]]))
    >>> a.flags()[:, 0, 0].tolist()
    [1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    >>> a.fdi_model().describe()
    [{'model': 'bias', 'value': [0.5], 'agents': [0], 'during': [[0, 5]]}, \
{'model': 'bias', 'value': [-0.5], 'agents': [0], 'during': [[5, 10]]}]
    """

    steps: int
    n_agents: int
    n: int
    groups: tuple = ()
    intervals: tuple = ()
    breaks: tuple = None
    values: np.ndarray = None

    def __post_init__(self):
        T, N, n = self.steps, self.n_agents, self.n
        self.groups = tuple((list(a), list(c)) for a, c in self.groups)
        self.intervals = tuple(tuple((int(s), int(e)) for s, e in g) for g in self.intervals)
        if len(self.intervals) != len(self.groups):
            raise ValueError(f"intervals: got {len(self.intervals)} lists, expected one per DoS group "
                             f"({len(self.groups)})")
        self.breaks = (0, T) if self.breaks is None else tuple(int(b) for b in self.breaks)
        b = np.asarray(self.breaks)
        if b[0] != 0 or b[-1] != T or np.any(np.diff(b) <= 0):
            raise ValueError(f"breaks: got {list(self.breaks)}, expected increasing integers from 0 to {T}")
        P = len(b) - 1
        self.values = np.zeros((P, N, n)) if self.values is None else np.array(self.values, dtype=float)
        if self.values.shape != (P, N, n):
            raise ValueError(f"values: got shape {self.values.shape}, expected shape {(P, N, n)}")

    def __eq__(self, other):
        if not isinstance(other, Attack):
            return NotImplemented
        return ((self.steps, self.n_agents, self.n, self.groups, self.breaks)
                == (other.steps, other.n_agents, other.n, other.groups, other.breaks)
                and [sorted(g) for g in self.intervals] == [sorted(g) for g in other.intervals]
                and np.array_equal(self.values, other.values))

    def __repr__(self):
        return (f"Attack(steps={self.steps}, intervals={[sorted(g) for g in self.intervals]}, "
                f"max|delta|={np.abs(self.values).max(axis=(0, 1)).tolist() if self.values.size else []})")

    # ------------------------------------------------------------------ arrays

    def flags(self):
        """h (T, N, n): 1 received, 0 jammed."""
        h = np.ones((self.steps, self.n_agents, self.n))
        for (ag, co), ivs in zip(self.groups, self.intervals):
            for s, e in ivs:
                h[np.ix_(range(max(0, s), min(e, self.steps)), ag, co)] = 0.0
        return h

    def delta(self):
        """delta (T, N, n)."""
        return np.repeat(self.values, np.diff(self.breaks), axis=0)

    # ------------------------------------------------------------------ rmfac models

    def dos_schedule(self) -> DosSchedule:
        """A :class:`~rmfac.DosSchedule` of one :class:`~rmfac.DosBlock` per group with intervals."""
        blocks = []
        for (ag, co), ivs in zip(self.groups, self.intervals):
            ivs = sorted((max(0, s), min(e, self.steps)) for s, e in ivs)
            ivs = [[s, e] for s, e in ivs if e > s]
            if ivs:
                blocks.append(DosBlock(ivs, agents=list(ag), components=list(co)))
        return DosSchedule(blocks)

    def fdi_model(self):
        """An :class:`~rmfac.FDISum` of :class:`~rmfac.BiasFDI` pieces (one per agent and run of equal
        pieces; zero pieces left out), or the ``none`` model."""
        entries = []
        b = self.breaks
        for i in range(self.n_agents):
            p = 0
            P = len(b) - 1
            while p < P:
                q = p + 1
                while q < P and np.array_equal(self.values[q, i], self.values[p, i]):
                    q += 1
                v = self.values[p, i]
                if np.any(v != 0):
                    entries.append(BiasFDI([float(x) for x in v], agents=[i], during=[[b[p], b[q]]]))
                p = q
        return FDISum(entries) if entries else FDI()

    def eval_fdi(self):
        """The FDI handed to the engine: one table entry (fast to compile), equal to :meth:`fdi_model`."""
        if not np.any(self.values):
            return FDI()
        return TableFDI(table=np.ascontiguousarray(self.delta()))

    def to_scenario(self, base: Scenario) -> Scenario:
        """``base`` with this attack (FDI and DoS replaced)."""
        return base.replace(fdi=self.fdi_model(), dos=self.dos_schedule())


def population_tables(attacks):
    """The DoS flags and FDI tables of a population of attacks, built once in arrays for the engine
    (:meth:`rmfac.sim.prepared.PreparedScenario.metrics`).

    Row b equals ``attacks[b].flags()`` and ``attacks[b].delta()``, i.e. what the attack's
    ``dos_schedule()`` and ``eval_fdi()`` give the engine: the jammed intervals of
    every group, clipped to [0, T), go into one difference array per group (+1 at each start, -1 at
    each end; jammed where the running sum is positive), and the pieces of every attack into one
    ``numpy.repeat``.

    Parameters
    ----------
    attacks : sequence of Attack
        At least one, all of the same sizes (T, N, n) and DoS groups.

    Returns
    -------
    flags : ndarray of uint8, shape (B, T, N, n)
        1 received, 0 jammed.
    table : ndarray, shape (B, T, N, n)
        delta.

    Examples
    --------
    >>> import numpy as np
    >>> a = Attack(6, 1, 1, groups=(([0], [0]),), intervals=(((1, 3), (2, 4)),), breaks=(0, 2, 6),
    ...            values=np.array([[[0.5]], [[-0.5]]]))
    >>> b = Attack(6, 1, 1, groups=(([0], [0]),), intervals=(((5, 9),),))
    >>> flags, table = population_tables([a, b])
    >>> flags[:, :, 0, 0].tolist(), table[0, :, 0, 0].tolist()
    ([[1, 0, 0, 0, 1, 1], [1, 1, 1, 1, 1, 0]], [0.5, 0.5, -0.5, -0.5, -0.5, -0.5])
    >>> bool(np.array_equal(flags[0], a.flags()) and np.array_equal(table[1], b.delta()))
    True
    """
    attacks = list(attacks)
    B = len(attacks)
    T, N, n = attacks[0].steps, attacks[0].n_agents, attacks[0].n
    flags = np.ones((B, T, N, n), dtype=np.uint8)
    for j, (ag, co) in enumerate(attacks[0].groups):
        rows, starts, ends = [], [], []
        for b, a in enumerate(attacks):
            for s, e in a.intervals[j]:
                rows.append(b)
                starts.append(s)
                ends.append(e)
        if not rows:
            continue
        rows = np.array(rows)
        starts, ends = np.clip(starts, 0, T), np.clip(ends, 0, T)
        keep = ends > starts
        row0 = rows[keep] * (T + 1)
        count = (np.bincount(row0 + starts[keep], minlength=B * (T + 1))
                 - np.bincount(row0 + ends[keep], minlength=B * (T + 1)))
        free = (np.cumsum(count.reshape(B, T + 1)[:, :T], axis=1) <= 0).view(np.uint8)    # (B, T): 1 received
        if set(ag) == set(range(N)) and set(co) == set(range(n)):         # every channel
            flags &= free[:, :, None, None]
        else:
            for i in ag:
                for c in co:
                    flags[:, :, i, c] &= free
    values = np.concatenate([a.values for a in attacks])
    lengths = [hi - lo for a in attacks for lo, hi in zip(a.breaks[:-1], a.breaks[1:])]
    table = np.repeat(values, lengths, axis=0).reshape(B, T, N, n)
    return flags, table


def normal_attack(steps, n_agents, n, groups, intervals, breaks, values):
    """An :class:`Attack` of values already in its normal form (what ``__post_init__`` makes of its
    arguments: lists of groups, tuples of int intervals and breaks, a fresh float array (P, N, n)),
    without checking them again: the decoding and the repair of a population make them so."""
    a = object.__new__(Attack)
    a.steps, a.n_agents, a.n = steps, n_agents, n
    a.groups = tuple((list(ag), list(co)) for ag, co in groups)
    a.intervals, a.breaks, a.values = intervals, breaks, values
    return a


# ============================================================================ the parameterisation

def check_layout(intervals=None, pieces=4, breaks="dos", lead=20, steps=None):
    """The parameterisation settings of :class:`AttackSpace`, checked (ValueError naming the setting).

    Parameters
    ----------
    intervals, pieces, breaks, lead
        As for :class:`AttackSpace`.
    steps : int, optional
        The horizon T: fixed ``breaks`` must lie strictly between 0 and T (not checked without it).

    Returns
    -------
    dict
        ``mode`` ("dos", "free", "equal" or "fixed"), ``breaks`` (the fixed inner boundaries, a
        list of int, or None), ``lead`` (int) and ``intervals`` (int or None).

    Examples
    --------
    >>> check_layout(breaks=[10, 20], steps=100)["mode"]
    'fixed'
    >>> check_layout(lead=-1)
    Traceback (most recent call last):
    ...
    ValueError: lead: got -1, expected an integer >= 0 (steps)
    """
    inner = None
    if isinstance(breaks, str):
        if breaks not in ("dos", "free", "equal"):
            raise ValueError(f"breaks: got {breaks!r}, expected 'dos', 'free', 'equal' or a list of steps")
        check_count(pieces, "pieces", 1, "an integer >= 1")
        mode = breaks
    else:
        try:
            inner = [int(x) for x in breaks]
        except (TypeError, ValueError):
            raise ValueError(f"breaks: got {breaks!r}, expected 'dos', 'free', 'equal' or a list of steps") from None
        if steps is not None and (any(not 0 < x < steps for x in inner)
                                  or any(y <= x for x, y in zip(inner, inner[1:]))):
            raise ValueError(f"breaks: got {breaks!r}, expected increasing steps strictly between 0 and {steps}")
        mode = "fixed"
    check_count(lead, "lead", 0, "an integer >= 0 (steps)")
    if intervals is not None:
        check_count(intervals, "intervals", 0)
    return {"mode": mode, "breaks": inner, "lead": int(lead),
            "intervals": None if intervals is None else int(intervals)}


class AttackSpace:
    """Vectors x in the unit box [0, 1]^d <-> candidate attacks.

    Layout of x:

    1. per DoS group, K interval starts (start = floor(x T)) then K lengths (round(x L), L the
       longest single interval of the duration bound; 0: no interval);
    2. the FDI piece boundaries: with ``breaks="dos"`` one boundary ``round(x lead)`` steps
       before each of the K intervals' starts, then P - 1 free boundaries (round(x T)); with
       "free" the P - 1 free boundaries alone (sorted; equal boundaries merge pieces); none with
       "equal" or a list;
    3. the FDI values, delta = a_c (2 x - 1), for every piece (in time order), attacked agent and
       component with a_c > 0.

    Parameters
    ----------
    scenario : rmfac.Scenario
        For the sizes (T, N, n).
    budget : AttackBudget
    intervals : int, optional
        K per group (default min(8, max_intervals, the onsets the frequency bound allows)).
    pieces : int
        P (default 4): free pieces ("dos": K + P pieces in all).
    breaks : "dos", "free", "equal" or list of int
        "dos" (default): an FDI switch a few steps before every DoS onset (a jump the controller
        then holds through the jamming hurts most) plus free boundaries; "free": free
        boundaries only; "equal": P pieces of equal length; a list: fixed inner boundaries
        0 < b_1 < ... < T (``pieces`` is then ignored).
    lead : int
        The largest distance (steps) of a "dos" boundary before its interval's start (default 20).

    Examples
    --------
    >>> import numpy as np, rmfac
    >>> sc = rmfac.paper_scenario("leader-follower", steps=100)
    >>> b = AttackBudget(dos={"kappa": 1, "xi0": 9}, fdi_amplitude=0.5, fdi_agents=[0])
    >>> sp = AttackSpace(sc, b, pieces=2, breaks="equal")
    >>> sp.dim, sp.intervals          # 1 interval (start, length) + 2 pieces x 1 agent x 2 components
    (6, 1)
    >>> a = sp.decode(np.array([0.5, 1.0, 1.0, 0.5, 0.0, 0.5]))
    >>> a.intervals, a.breaks, a.values[:, 0].tolist()
    ((((50, 59),),), (0, 50, 100), [[0.5, 0.0], [-0.5, 0.0]])
    >>> sp = AttackSpace(sc, b, pieces=1, lead=10)   # one switch 0..10 steps before the onset
    >>> sp.decode(np.array([0.5, 1.0, 0.3, 1.0, 0.5, 0.0, 0.5])).breaks
    (0, 47, 100)
    >>> bool(np.allclose(sp.decode(sp.encode(a)).delta(), a.delta()))
    True
    """

    def __init__(self, scenario, budget, intervals=None, pieces=4, breaks="dos", lead=20):
        if not isinstance(budget, AttackBudget):
            raise TypeError(f"budget: got {type(budget).__name__}, expected an AttackBudget")
        T, N, n = scenario.steps, scenario.n_agents, scenario.n
        self.steps, self.n_agents, self.n = T, N, n
        self.budget = budget
        self.res = budget.resolved(N, n)
        layout = check_layout(intervals, pieces, breaks, lead, steps=T)
        self.mode, self.lead = layout["mode"], layout["lead"]
        if self.mode == "fixed":
            fixed = np.array([0] + layout["breaks"] + [T])
            P = len(fixed) - 1
        else:
            P = int(min(pieces, T))
            fixed = np.round(np.linspace(0, T, P + 1)).astype(int)
        self.groups = tuple((ag, co) for ag, co, _ in self.res["groups"])
        self._K, self._L = [], []
        for _, _, g in self.res["groups"]:
            k = 8 if intervals is None else int(intervals)
            if g.max_intervals is not None:
                k = min(k, g.max_intervals)
            if intervals is None and g.kappa is not None:
                k = min(k, int(math.floor(g.kappa + BUDGET_SLACK + T / g.tau_d)))
            self._K.append(max(k, 0))
            self._L.append(max(1, g.single_interval_length(T)))
        amp = self.res["amplitude"]
        self._fdi_idx = [(i, c) for i in self.res["agents"] for c in range(n) if amp[c] > 0]
        self._amp = np.array([amp[c] for _, c in self._fdi_idx])
        if not self._fdi_idx:
            self.mode = "none"
        self._fixed = tuple(int(t) for t in fixed)
        self._n_anchor = sum(self._K) if self.mode == "dos" else 0
        self._n_free = P - 1 if self.mode in ("dos", "free") else 0
        self._P = (self._n_anchor + P) if self.mode != "none" else 0
        self.dim = 2 * sum(self._K) + self._n_anchor + self._n_free + self._P * len(self._fdi_idx)

    @property
    def intervals(self):
        """K of the first group (0 without DoS).

        Examples
        --------
        >>> import rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=100)
        >>> AttackSpace(sc, AttackBudget(dos={"kappa": 1, "xi0": 9}, fdi_amplitude=0.5)).intervals
        1
        >>> AttackSpace(sc, AttackBudget(fdi_amplitude=0.5)).intervals      # no DoS in the budget
        0
        """
        return self._K[0] if self._K else 0

    def describe(self) -> dict:
        """The layout of the space as plain values (JSON-ready).

        Returns
        -------
        dict
            ``dim``; per DoS group ``intervals`` (K) and ``interval_length`` (L); ``breaks`` (the
            mode, or the fixed boundaries); ``pieces`` (the number of FDI pieces); ``lead``;
            ``fdi_channels`` (the attacked [agent, component] pairs).

        Examples
        --------
        >>> import numpy as np, rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=100)
        >>> b = AttackBudget(dos={"kappa": 1, "xi0": 9}, fdi_amplitude=0.5, fdi_agents=[0])
        >>> sp = AttackSpace(sc, b, pieces=2, breaks="equal")
        >>> d = sp.describe()
        >>> d["dim"], d["intervals"], d["interval_length"], d["breaks"], d["pieces"]
        (6, [1], [9], 'equal', 2)
        >>> d["lead"], d["fdi_channels"]
        (20, [[0, 0], [0, 1]])
        """
        return {"dim": self.dim, "intervals": list(self._K), "interval_length": list(self._L),
                "breaks": self.mode if self.mode != "fixed" else list(self._fixed), "pieces": self._P,
                "lead": self.lead, "fdi_channels": [list(x) for x in self._fdi_idx]}

    def empty(self) -> Attack:
        """The null attack (no DoS, delta = 0).

        Returns
        -------
        Attack

        Examples
        --------
        >>> import numpy as np, rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=100)
        >>> b = AttackBudget(dos={"kappa": 1, "xi0": 9}, fdi_amplitude=0.5, fdi_agents=[0])
        >>> sp = AttackSpace(sc, b, pieces=2, breaks="equal")
        >>> a = sp.empty()
        >>> a.intervals, float(np.abs(a.delta()).max())
        (((),), 0.0)
        """
        return Attack(self.steps, self.n_agents, self.n, self.groups, tuple(() for _ in self.groups))

    def _split(self, x):
        """The decoded numbers of the rows of x (B, d): per group the starts and lengths (B, K), the
        piece boundaries (B, P + 1; sorted, 0 first and T last) and the FDI coordinates (B, rest)."""
        x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise ValueError(f"x: got {x.shape[-1] if x.ndim else 1} numbers, expected {self.dim}")
        B = x.shape[0]
        T, o = self.steps, 0
        starts, lengths = [], []
        for K, L in zip(self._K, self._L):
            starts.append(np.minimum(np.floor(x[:, o:o + K] * T), T - 1).astype(int))
            lengths.append(np.round(x[:, o + K:o + 2 * K] * L).astype(int))
            o += 2 * K
        inner = []
        if self._n_anchor:
            off = np.round(x[:, o:o + self._n_anchor] * self.lead).astype(int)
            inner.append(np.concatenate(starts, axis=1) - off)
            o += self._n_anchor
        if self._n_free:
            inner.append(np.round(x[:, o:o + self._n_free] * T).astype(int))
            o += self._n_free
        if self.mode in ("dos", "free"):
            inner = (np.sort(np.clip(np.concatenate(inner, axis=1), 1, T - 1), axis=1) if inner
                     else np.zeros((B, 0), dtype=int))
            b = np.concatenate([np.zeros((B, 1), dtype=int), inner, np.full((B, 1), T)], axis=1)
        else:
            b = np.broadcast_to(np.array(self._fixed), (B, len(self._fixed)))
        return starts, lengths, b, x[:, o:]

    def decode(self, x) -> Attack:
        """The candidate attack of x (clipped to the box; not yet repaired).

        Parameters
        ----------
        x : array_like, shape (dim,)
            A point of the box [0, 1]^dim (the layout of the class docstring).

        Returns
        -------
        Attack
            Not yet within the budget: see :func:`rmfac.analysis.attack.budget.repair`.

        Examples
        --------
        >>> import numpy as np, rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=100)
        >>> b = AttackBudget(dos={"kappa": 1, "xi0": 9}, fdi_amplitude=0.5, fdi_agents=[0])
        >>> sp = AttackSpace(sc, b, pieces=2, breaks="equal")
        >>> a = sp.decode(np.array([0.5, 1.0, 1.0, 0.5, 0.0, 0.5]))
        >>> a.intervals, a.breaks, a.values[:, 0].tolist()
        ((((50, 59),),), (0, 50, 100), [[0.5, 0.0], [-0.5, 0.0]])
        """
        return self.decode_all(np.asarray(x, dtype=float).reshape(1, -1))[0]

    def decode_all(self, X) -> list:
        """The candidate attacks of the rows of X, decoded together (the arithmetic of a population in
        arrays; row b gives what :meth:`decode` gives for ``X[b]``).

        Parameters
        ----------
        X : array_like, shape (B, dim)
            Points of the box.

        Returns
        -------
        list of Attack
            Not yet within the budget: see :func:`rmfac.analysis.attack.budget.repair_all`.

        Examples
        --------
        >>> import numpy as np, rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=100)
        >>> sp = AttackSpace(sc, AttackBudget(dos={"kappa": 1, "xi0": 9}, fdi_amplitude=0.5, fdi_agents=[0]))
        >>> X = np.random.default_rng(0).random((5, sp.dim))
        >>> sp.decode_all(X) == [sp.decode(x) for x in X]
        True
        """
        starts, lengths, b, xv = self._split(X)
        T, N, n = self.steps, self.n_agents, self.n
        B = b.shape[0]
        ivs = [[] for _ in range(B)]
        for st, ln in zip(starts, lengths):
            ends = np.minimum(T, st + ln).tolist()
            on = (ln > 0).tolist()
            for r, (s_r, e_r, on_r) in enumerate(zip(st.tolist(), ends, on)):
                ivs[r].append(tuple((s, e) for s, e, k in zip(s_r, e_r, on_r) if k))
        if self.mode == "none":
            return [normal_attack(T, N, n, self.groups, tuple(iv), (0, T), np.zeros((1, N, n))) for iv in ivs]
        F = len(self._fdi_idx)
        v = (xv.reshape(B, self._P, F) * 2.0 - 1.0) * self._amp
        full = np.zeros((B, self._P, N, n))
        rows, cols = [i for i, _ in self._fdi_idx], [c for _, c in self._fdi_idx]
        full[:, :, rows, cols] = v
        keep = np.diff(b, axis=1) > 0  # pieces of zero length (equal boundaries) vanish
        bl = b.tolist()
        out = []
        for r in range(B):
            k = keep[r]
            breaks = tuple(t for t, kk in zip(bl[r][:-1], k.tolist()) if kk) + (T,)
            out.append(normal_attack(T, N, n, self.groups, tuple(ivs[r]), breaks, full[r][k]))
        return out

    def encode(self, attack: Attack):
        """A vector x whose decoding is close to ``attack``: intervals to the grid (the first K of
        each group by start), "dos" boundaries at the starts, free boundaries at the attack's first
        other boundaries, and the values of delta at the start of every decoded piece (exact when
        the attack's boundaries are among the decoded ones).

        Parameters
        ----------
        attack : Attack
            An attack of the space's sizes (T, N, n) and DoS groups.

        Returns
        -------
        ndarray, shape (dim,)
            A point of the box [0, 1]^dim.

        Examples
        --------
        >>> import numpy as np, rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=100)
        >>> b = AttackBudget(dos={"kappa": 1, "xi0": 9}, fdi_amplitude=0.5, fdi_agents=[0])
        >>> sp = AttackSpace(sc, b, pieces=2, breaks="equal")
        >>> a = sp.decode(np.array([0.5, 1.0, 1.0, 0.5, 0.0, 0.5]))
        >>> sp.encode(a).round(3).tolist()
        [0.505, 1.0, 1.0, 0.5, 0.0, 0.5]
        >>> sp.decode(sp.encode(a)) == a
        True
        """
        x = np.zeros(self.dim)
        o = 0
        anchors = []
        for K, L, ivs in zip(self._K, self._L, attack.intervals):
            ivs = sorted(ivs)[:K]
            for j, (s, e) in enumerate(ivs):
                x[o + j] = (s + 0.5) / self.steps
                x[o + K + j] = min(1.0, (e - s) / L)
            anchors += [s for s, _ in ivs] + [0] * (K - len(ivs))
            o += 2 * K
        if self.mode == "none":
            return np.clip(x, 0.0, 1.0)
        o += self._n_anchor  # offsets 0: boundaries at the starts
        if self._n_free:
            others = [t for t in attack.breaks[1:-1] if t not in anchors][:self._n_free]
            others += [others[-1] if others else self.steps - 1] * (self._n_free - len(others))
            x[o:o + self._n_free] = np.array(others) / self.steps
            o += self._n_free
        b = self._split(x[None])[2][0]
        d = attack.delta()
        for p in range(self._P):
            row = d[min(b[p], self.steps - 1)]
            for j, (i, c) in enumerate(self._fdi_idx):
                x[o + p * len(self._fdi_idx) + j] = (row[i, c] / self._amp[j] + 1.0) / 2.0
        return np.clip(x, 0.0, 1.0)

    def center(self):
        """The starting point of CMA-ES: no FDI, the K intervals of each group spread over the run
        at half the longest length, boundaries half-way.

        Returns
        -------
        ndarray, shape (dim,)

        Examples
        --------
        >>> import numpy as np, rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=100)
        >>> b = AttackBudget(dos={"kappa": 1, "xi0": 9}, fdi_amplitude=0.5, fdi_agents=[0])
        >>> sp = AttackSpace(sc, b, pieces=2, breaks="equal")
        >>> sp.center().tolist()                # FDI values 0.5: delta = 0
        [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
        >>> float(np.abs(sp.decode(sp.center()).delta()).max())
        0.0
        """
        x = np.full(self.dim, 0.5)
        o = 0
        for K in self._K:
            x[o:o + K] = (np.arange(K) + 0.5) / max(K, 1)
            o += 2 * K
        o += self._n_anchor
        if self._n_free:
            x[o:o + self._n_free] = np.arange(1, self._n_free + 1) / (self._n_free + 1)
        return x

    def sample(self, rng, size):
        """``size`` uniform points of the box, (size, d).

        Parameters
        ----------
        rng : numpy.random.Generator
            The source of the numbers.
        size : int
            The number of points.

        Returns
        -------
        ndarray, shape (size, dim)

        Examples
        --------
        >>> import numpy as np, rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=100)
        >>> b = AttackBudget(dos={"kappa": 1, "xi0": 9}, fdi_amplitude=0.5, fdi_agents=[0])
        >>> sp = AttackSpace(sc, b, pieces=2, breaks="equal")
        >>> x = sp.sample(np.random.default_rng(0), 3)
        >>> x.shape, bool(((0 <= x) & (x < 1)).all())
        ((3, 6), True)
        """
        return rng.random((size, self.dim))


