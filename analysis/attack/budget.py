"""The attack budget: what an attacker may do, the check of a run against it, and the repair of a
candidate attack onto it.

An :class:`AttackBudget` bounds what the attacker may do:

- DoS, per channel group (:class:`DosBudget`: some agents and components sharing one schedule):
  frequency n(k0, k) <= kappa + (k - k0)/tau_D, duration Xi(k0, k) <= Xi0 + (k - k0)/T_a
  (the definitions of :mod:`rmfac.analysis.checks.dos`; either bound may be omitted) and at most
  ``max_intervals`` jammed intervals; channels outside every group are never jammed;
- FDI: |delta_c(k)| <= a_c (per component), optionally |delta_c(k) - delta_c(k-1)| <= r_c for
  k = 1..T-1, and only the agents ``fdi_agents``.

:meth:`AttackBudget.check` recomputes the constants of a run's arrays; :func:`repair` puts a
candidate ``rmfac.analysis.attack.space.Attack`` onto the budget (the window checks of the
greedy DoS repair are here too). Every comparison allows :data:`BUDGET_SLACK`.

Examples
--------
>>> from rmfac.analysis.attack.budget import AttackBudget
>>> AttackBudget(dos={"kappa": 1, "xi0": 10}, fdi_amplitude=0.2).describe()["fdi_amplitude"]
0.2
"""
from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from rmfac.analysis.checks.dos import dos_assumptions

from rmfac._checks import (
    check_count,
    check_indices,
    check_real,
    component_numbers,
    component_vector,
    index_list,
    refusal,
)
from rmfac.model.scenario import Scenario

if TYPE_CHECKING:  # the candidate attack repair() takes (space.py imports this module)
    from rmfac.analysis.attack.space import Attack

__all__ = ["AttackBudget", "DosBudget", "repair"]

#: absolute slack of every budget comparison (the constants are floats computed two ways); not the
#: settling threshold of the engine
BUDGET_SLACK = 1e-9

# ============================================================================ value checks
# (the checks of rmfac._checks, with the Python-argument message form)

def _rate(value, name):
    """A rate of a DoS bound: a number > 0 or inf."""
    return check_real(value, name, 0, lo_open=True, inf=True)


def _per_component(value, name, allow_none):
    """None (with ``allow_none``), one number >= 0 or a tuple of numbers >= 0 (one per component)."""
    if value is None and allow_none:
        return None
    v = component_numbers(value, name, 0, error=ValueError)
    return tuple(v) if isinstance(v, list) else float(v)


def _indices(value, name):
    """"all" or a sorted tuple of distinct integers >= 0 (the range is checked by ``resolved``)."""
    v = check_indices(list(value) if isinstance(value, (tuple, range)) else value, name, error=ValueError)
    if v != "all" and any(i < 0 for i in v):
        raise refusal(ValueError, name, value, "\"all\" or a list of integer indices >= 0")
    return v if v == "all" else tuple(sorted(v))


# ============================================================================ the budget

@dataclass(frozen=True)
class DosBudget:
    """The DoS budget of one channel group (the agents x components that share one schedule).

    Parameters
    ----------
    agents, components : "all" or list of int
        The channels of the group (default every agent and component).
    kappa : float >= 0, optional
        Frequency bound n(k0, k) <= kappa + (k - k0)/tau_d (omitted: no frequency bound).
    tau_d : float > 0 or inf
        Needs ``kappa`` (default inf: kappa bounds the number of onsets).
    xi0 : float >= 0, optional
        Duration bound Xi(k0, k) <= xi0 + (k - k0)/t_a (omitted: no duration bound).
    t_a : float > 0 or inf
        Needs ``xi0`` (default inf: xi0 bounds the number of jammed steps).
    max_intervals : int >= 0, optional
        At most this many jammed intervals (onsets) per channel.

    Examples
    --------
    >>> DosBudget(kappa=0.99, tau_d=100, xi0=103, t_a=10).describe()["tau_d"]
    100.0
    >>> DosBudget(tau_d=100)
    Traceback (most recent call last):
    ...
    ValueError: tau_d: got 100 without kappa; give kappa (the frequency bound is kappa + (k - k0)/tau_d)
    """

    agents: object = "all"
    components: object = "all"
    kappa: float | None = None
    tau_d: float | None = None
    xi0: float | None = None
    t_a: float | None = None
    max_intervals: int | None = None

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        s("agents", _indices(self.agents, "agents"))
        s("components", _indices(self.components, "components"))
        for const, rate, rname in (("kappa", "tau_d", "tau_d"), ("xi0", "t_a", "t_a")):
            c, r = getattr(self, const), getattr(self, rate)
            if c is None and r is not None:
                what = "kappa + (k - k0)/tau_d" if const == "kappa" else "xi0 + (k - k0)/t_a"
                kind = "frequency" if const == "kappa" else "duration"
                raise ValueError(f"{rname}: got {r!r} without {const}; give {const} (the {kind} bound is {what})")
            if c is not None:
                s(const, check_real(c, const, 0))
                s(rate, math.inf if r is None else _rate(r, rate))
        if self.max_intervals is not None:
            s("max_intervals", check_count(self.max_intervals, "max_intervals", 0))

    def describe(self) -> dict:
        """A JSON-able dict of the fields (None where omitted).

        Returns
        -------
        dict
            ``agents``, ``components`` ("all" or lists), ``kappa``, ``tau_d``, ``xi0``,
            ``t_a``, ``max_intervals``.

        Examples
        --------
        >>> DosBudget(agents=[1, 0], xi0=10, t_a=10).describe()
        {'agents': [0, 1], 'components': 'all', 'kappa': None, 'tau_d': None, 'xi0': 10.0, 't_a': 10.0, \
'max_intervals': None}
        """
        d = dataclasses.asdict(self)
        for k in ("agents", "components"):
            d[k] = d[k] if d[k] == "all" else list(d[k])
        return d

    def single_interval_length(self, steps):
        """The longest single jammed interval inside the duration bound (``steps`` without one).

        Parameters
        ----------
        steps : int
            The horizon T (the result is at most T).

        Returns
        -------
        int
            floor(Xi0 / (1 - 1/T_a)) (up to :data:`rmfac.analysis.attack.budget.BUDGET_SLACK`), at most
            ``steps``; ``steps`` without a duration bound or with T_a <= 1.

        Examples
        --------
        >>> DosBudget(xi0=10).single_interval_length(100), DosBudget(xi0=10, t_a=10).single_interval_length(100)
        (10, 11)
        >>> DosBudget(kappa=1).single_interval_length(100)
        100
        """
        if self.xi0 is None or self.t_a <= 1:
            return int(steps)
        return int(min(steps, math.floor((self.xi0 + BUDGET_SLACK) / (1.0 - 1.0 / self.t_a))))


@dataclass(frozen=True)
class AttackBudget:
    """What an attacker may do: DoS per channel group and an FDI amplitude (and rate) bound.

    Parameters
    ----------
    dos : DosBudget, dict, list of those, or None
        The DoS channel groups (disjoint); None or [] (default): no DoS at all. A dict is
        passed to :class:`DosBudget`.
    fdi_amplitude : float >= 0 or list of n floats
        a: |delta_c(k)| <= a_c (default 0: no FDI).
    fdi_rate : float >= 0 or list of n floats, optional
        r: |delta_c(k) - delta_c(k-1)| <= r_c for k = 1..T-1.
    fdi_agents : "all" or list of int
        The agents whose measurements may be falsified.

    Examples
    --------
    >>> b = AttackBudget(dos={"kappa": 1.0, "xi0": 20.0}, fdi_amplitude=[0.5, 0.2])
    >>> b.dos[0].kappa, b.fdi_amplitude
    (1.0, (0.5, 0.2))
    >>> AttackBudget(fdi_amplitude=-1)
    Traceback (most recent call last):
    ...
    ValueError: fdi_amplitude: got -1, expected a finite number >= 0
    """

    dos: tuple = ()
    fdi_amplitude: object = 0.0
    fdi_rate: object = None
    fdi_agents: object = "all"

    def __post_init__(self):
        groups = self.dos
        if groups is None:
            groups = ()
        elif isinstance(groups, (DosBudget, dict)):
            groups = (groups,)
        if not isinstance(groups, (list, tuple)):
            raise TypeError(f"dos: got {groups!r}, expected a DosBudget, a dict, a list of those or None")
        out = []
        for j, g in enumerate(groups):
            if isinstance(g, dict):
                names = [f.name for f in dataclasses.fields(DosBudget)]
                unknown = [k for k in g if k not in names]
                if unknown:
                    raise TypeError(f"dos[{j}]: unknown key {unknown[0]!r}, expected some of {', '.join(names)}")
                try:
                    g = DosBudget(**g)
                except (TypeError, ValueError) as e:
                    raise type(e)(f"dos[{j}].{e}") from None
            if not isinstance(g, DosBudget):
                raise TypeError(f"dos[{j}]: got {g!r}, expected a DosBudget or a dict")
            out.append(g)
        object.__setattr__(self, "dos", tuple(out))
        object.__setattr__(self, "fdi_amplitude", _per_component(self.fdi_amplitude, "fdi_amplitude", False))
        object.__setattr__(self, "fdi_rate", _per_component(self.fdi_rate, "fdi_rate", True))
        object.__setattr__(self, "fdi_agents", _indices(self.fdi_agents, "fdi_agents"))

    # ------------------------------------------------------------------ construction

    @classmethod
    def of(cls, scenario, tau_d, t_a, max_intervals=None, fdi_rate=False, per_component=False):
        """The budget of a scenario's own attack (one run on the batched engine).

        kappa and Xi0 are the smallest constants of its DoS schedule for ``tau_d`` and ``t_a``
        (:func:`rmfac.analysis.dos_assumptions`, the largest over channels; one group of every agent and
        component); a is the largest |delta_c(k)| of the run over steps, agents and components (one
        number for every component; with ``per_component=True`` one a_c per component); the attacked
        agents are those with delta != 0.

        Parameters
        ----------
        scenario : rmfac.Scenario
            The scenario whose attack is measured.
        tau_d, t_a : float > 0 or inf
            The rates of the frequency and duration bounds.
        max_intervals : int, optional
            Also bound the number of intervals (default: no bound).
        fdi_rate : bool
            Also bound the rate by the run's largest |delta(k) - delta(k-1)| (as a).
        per_component : bool
            One bound per component (default False: the largest over components for all).

        Returns
        -------
        AttackBudget
            One DoS group of every channel (none without jamming), the measured FDI bounds.

        Examples
        --------
        >>> import rmfac
        >>> b = AttackBudget.of(rmfac.paper_scenario("leader-follower", steps=300), tau_d=100, t_a=10)
        >>> b.dos[0].kappa, b.dos[0].xi0, b.fdi_agents, round(b.fdi_amplitude, 3)
        (0.99, 36.0, 'all', 0.945)
        """
        if not isinstance(scenario, Scenario):
            raise TypeError(f"scenario: got {type(scenario).__name__}, expected an rmfac.Scenario")
        tau_d = _rate(tau_d, "tau_d")
        t_a = _rate(t_a, "t_a")
        h, delta = _run_arrays(scenario)
        a = dos_assumptions(h, tau_d, t_a)
        dos = ()
        if np.any(h == 0):
            dos = (DosBudget(kappa=float(np.max(a.kappa)), tau_d=tau_d, xi0=float(np.max(a.xi0)), t_a=t_a,
                             max_intervals=max_intervals),)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            amp = np.nanmax(np.abs(delta), axis=(0, 1))
            rate = np.nanmax(np.abs(np.diff(delta, axis=0)), axis=(0, 1)) if delta.shape[0] > 1 else np.zeros_like(amp)
        amp, rate = np.nan_to_num(amp), np.nan_to_num(rate)
        if not per_component:
            amp, rate = np.full_like(amp, amp.max()), np.full_like(rate, rate.max())
        touched = np.flatnonzero(np.nan_to_num(np.abs(delta)).max(axis=(0, 2)) > 0)
        agents = "all" if len(touched) == scenario.n_agents else [int(i) for i in touched]
        vec = lambda v: float(v[0]) if np.all(v == v[0]) else tuple(float(x) for x in v)  # noqa: E731
        return cls(dos=dos, fdi_amplitude=vec(amp), fdi_rate=vec(rate) if fdi_rate else None, fdi_agents=agents)

    def replace(self, **changes) -> "AttackBudget":
        """A copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            New values of ``dos``, ``fdi_amplitude``, ``fdi_rate`` or ``fdi_agents``.

        Returns
        -------
        AttackBudget

        Examples
        --------
        >>> b = AttackBudget(fdi_amplitude=0.1, fdi_agents=[0])
        >>> c = b.replace(fdi_amplitude=[0.3, 0.2])
        >>> c.fdi_amplitude, c.fdi_agents, b.fdi_amplitude
        ((0.3, 0.2), (0,), 0.1)
        """
        return dataclasses.replace(self, **changes)

    def describe(self) -> dict:
        """A JSON-able dict of the budget.

        Returns
        -------
        dict
            ``dos`` (a list of :meth:`DosBudget.describe`), ``fdi_amplitude``, ``fdi_rate``
            and ``fdi_agents`` (tuples as lists).

        Examples
        --------
        >>> AttackBudget(dos={"kappa": 1}, fdi_amplitude=[0.5, 0.2], fdi_agents=[2]).describe()["fdi_agents"]
        [2]
        >>> AttackBudget().describe()
        {'dos': [], 'fdi_amplitude': 0.0, 'fdi_rate': None, 'fdi_agents': 'all'}
        """
        plain = lambda v: list(v) if isinstance(v, tuple) else v  # noqa: E731
        return {"dos": [g.describe() for g in self.dos], "fdi_amplitude": plain(self.fdi_amplitude),
                "fdi_rate": plain(self.fdi_rate), "fdi_agents": plain(self.fdi_agents)}

    # ------------------------------------------------------------------ resolved for a run's sizes

    def resolved(self, n_agents, n):
        """The budget for a run's sizes, with every "all" and per-component bound resolved.

        Parameters
        ----------
        n_agents : int
            N.
        n : int
            The number of components.

        Returns
        -------
        dict
            ``groups`` (list of (agents, components, DosBudget), empty groups left out),
            ``amplitude`` (ndarray (n,)), ``rate`` (ndarray (n,) or None) and ``agents`` (list).

        Raises
        ------
        ValueError
            Indices out of range or overlapping groups.

        Examples
        --------
        >>> r = AttackBudget(dos=[{"agents": [0], "kappa": 1}], fdi_amplitude=0.5, fdi_agents=[1]).resolved(3, 2)
        >>> [(g[0], g[1]) for g in r["groups"]], r["amplitude"].tolist(), r["rate"], r["agents"]
        ([([0], [0, 1])], [0.5, 0.5], None, [1])
        """
        groups, seen = [], np.zeros((n_agents, n), dtype=bool)
        for j, g in enumerate(self.dos):
            ag = index_list(g.agents, n_agents, f"dos[{j}].agents", ValueError)
            co = index_list(g.components, n, f"dos[{j}].components", ValueError)
            if seen[np.ix_(ag, co)].any():
                raise ValueError(f"dos[{j}]: its channels overlap an earlier group's (expected disjoint groups)")
            seen[np.ix_(ag, co)] = True
            if ag and co:
                groups.append((ag, co, g))
        return {"groups": groups, "amplitude": component_vector(self.fdi_amplitude, n, "fdi_amplitude", ValueError),
                "rate": None if self.fdi_rate is None else component_vector(self.fdi_rate, n, "fdi_rate", ValueError),
                "agents": index_list(self.fdi_agents, n_agents, "fdi_agents", ValueError)}

    # ------------------------------------------------------------------ checking

    def check(self, h, delta) -> dict:
        """Check DoS flags and FDI signals against the budget, recomputed from the arrays.

        Parameters
        ----------
        h : array_like (T, N, n)
            DoS flags, 1 received, 0 jammed (a result's ``dos``).
        delta : array_like (T, N, n)
            The injected FDI (a result's ``delta``; NaN rows of a diverged run are ignored).

        Returns
        -------
        dict
            ``groups``: per DoS group ``kappa``, ``xi0`` (the smallest constants of
            :func:`rmfac.analysis.dos_assumptions`, the largest over the group's channels), ``intervals``
            (the most onsets of a channel) and ``ok``; ``jammed_outside`` (jammed steps on channels
            of no group); ``max_abs_delta`` and ``max_rate`` (per component); ``agents_touched``;
            ``ok`` (everything within the budget, up to :data:`rmfac.analysis.attack.budget.BUDGET_SLACK`).

        Examples
        --------
        >>> import numpy as np
        >>> h = np.ones((50, 1, 1)); h[5:15] = 0
        >>> b = AttackBudget(dos={"kappa": 1, "xi0": 10}, fdi_amplitude=0.5)
        >>> c = b.check(h, np.full((50, 1, 1), 0.5))
        >>> c["ok"], c["groups"][0]["xi0"], c["max_abs_delta"]
        (True, 10.0, [0.5])
        """
        h = np.asarray(h, dtype=float)
        delta = np.asarray(delta, dtype=float)
        if h.ndim != 3 or delta.shape != h.shape:
            raise ValueError(f"h, delta: expected two arrays of the same shape (T, N, n), got {h.shape} and "
                             f"{delta.shape}")
        T, N, n = h.shape
        r = self.resolved(N, n)
        alive = ~np.isnan(h).reshape(T, -1).any(axis=1) & ~np.isnan(delta).reshape(T, -1).any(axis=1)
        keep = int(np.argmin(alive)) if not alive.all() else T
        h, delta = h[:keep], delta[:keep]
        out = {"steps": keep, "groups": []}
        ok = True
        covered = np.zeros((N, n), dtype=bool)
        for ag, co, g in r["groups"]:
            covered[np.ix_(ag, co)] = True
            hg = h[:, ag][:, :, co].reshape(keep, -1)
            if keep:
                a = dos_assumptions(hg, g.tau_d if g.kappa is not None else math.inf,
                                    g.t_a if g.xi0 is not None else math.inf)
                kap, xi, ons = float(np.max(a.kappa)), float(np.max(a.xi0)), int(np.max(a.onsets))
            else:
                kap = xi = 0.0
                ons = 0
            gok = ((g.kappa is None or kap <= g.kappa + BUDGET_SLACK) and (g.xi0 is None or xi <= g.xi0 + BUDGET_SLACK)
                   and (g.max_intervals is None or ons <= g.max_intervals))
            out["groups"].append({"agents": ag, "components": co, "kappa": kap, "xi0": xi, "intervals": ons,
                                  "ok": bool(gok)})
            ok &= gok
        outside = int(np.sum(h[:, ~covered] == 0))
        out["jammed_outside"] = outside
        ok &= outside == 0
        amp = np.abs(delta).max(axis=(0, 1)) if keep else np.zeros(n)
        rate = np.abs(np.diff(delta, axis=0)).max(axis=(0, 1)) if keep > 1 else np.zeros(n)
        out["max_abs_delta"] = amp.tolist()
        out["max_rate"] = rate.tolist()
        touched = [int(i) for i in np.flatnonzero(np.abs(delta).max(axis=(0, 2)) > 0)] if keep else []
        out["agents_touched"] = touched
        ok &= bool(np.all(amp <= r["amplitude"] + BUDGET_SLACK))
        if r["rate"] is not None:
            ok &= bool(np.all(rate <= r["rate"] + BUDGET_SLACK))
        ok &= set(touched) <= set(r["agents"])
        out["ok"] = bool(ok)
        return out

    def check_scenario(self, scenario) -> dict:
        """:meth:`check` of a scenario's attack (its DoS flags and the delta of one run).

        Parameters
        ----------
        scenario : rmfac.Scenario
            Run once on the batched engine.

        Returns
        -------
        dict
            As :meth:`check`.

        Examples
        --------
        >>> import rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=100, attacks="fdi")
        >>> c = AttackBudget(fdi_amplitude=0.2).check_scenario(sc)      # the paper's FDI reaches 0.945
        >>> c["ok"], round(c["max_abs_delta"][0], 3), c["jammed_outside"]
        (False, 0.945, 0)
        """
        return self.check(*_run_arrays(scenario))


def _run_arrays(scenario):
    """(h, delta), each (T, N, n), of one run of ``scenario`` on the batched engine."""
    from rmfac.sim.engines import simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = simulate(scenario, engine="batch")
    return np.asarray(res.arrays["dos"], dtype=float), np.asarray(res.arrays["delta"], dtype=float)


# ============================================================================ repair

def _dur_windows_ok(starts, ends, xmax, rho):
    """Duration windows ending at the last run: W(a..q) - (e_q - s_a) rho <= xmax for every a."""
    w = 0
    eq = ends[-1]
    for a in range(len(starts) - 1, -1, -1):
        w += ends[a] - starts[a]
        if w - (eq - starts[a]) * rho > xmax:
            return False
    return True


def _freq_windows_ok(starts, kmax, rho):
    """Frequency windows ending just after the last onset: (q - a + 1) - (s_q + 1 - s_a) rho <= kmax."""
    sq = starts[-1]
    q = len(starts)
    for a in range(q):
        if (q - a) - (sq + 1 - starts[a]) * rho > kmax:
            return False
    return True


def _largest_end(starts, ends, e_lo, e_hi, xmax, rho):
    """The largest end e in [e_lo, e_hi] of the last run with the duration windows within xmax (None if
    even e_lo fails). ``ends[-1]`` is overwritten."""
    if xmax is None or rho >= 1:
        ends[-1] = e_hi
        return e_hi
    # closed form: C_a + e - (e - s_a) rho <= xmax, C_a = (lengths of runs a..q-1) - s_last
    sl = starts[-1]
    c = -sl
    bound = math.inf
    for a in range(len(starts) - 1, -1, -1):
        if a < len(starts) - 1:
            c += ends[a] - starts[a]
        bound = min(bound, (xmax - c - starts[a] * rho) / (1.0 - rho))
    e = int(min(e_hi, max(e_lo, math.floor(bound)))) if math.isfinite(bound) else e_hi
    ends[-1] = e
    while e < e_hi:  # rounding of the closed form: settle on the exact test
        ends[-1] = e + 1
        if not _dur_windows_ok(starts, ends, xmax, rho):
            break
        e += 1
    ends[-1] = e
    while not _dur_windows_ok(starts, ends, xmax, rho):
        e -= 1
        if e < e_lo:
            return None
        ends[-1] = e
    return e


def repair_dos_group(ivs, steps, g):
    """Greedy repair of one group's intervals (sorted by start; each kept, shortened or dropped so that
    the exact kappa / Xi0 of the schedule so far stay within the budget)."""
    kmax = None if g.kappa is None else g.kappa + BUDGET_SLACK
    xmax = None if g.xi0 is None else g.xi0 + BUDGET_SLACK
    rf = 1.0 / g.tau_d if g.kappa is not None else 0.0
    rd = 1.0 / g.t_a if g.xi0 is not None else 0.0
    out, starts, ends = [], [], []
    for s, e in sorted((max(0, int(s)), min(int(e), steps)) for s, e in ivs):
        if e <= s:
            continue
        if starts and s <= ends[-1]:  # merges with the last run: no new onset
            eq = ends[-1]
            if e <= eq:
                out.append((s, e))
                continue
            e2 = _largest_end(starts, ends, eq, e, xmax, rd)
            ends[-1] = e2
            e2 = min(e, e2)
            if e2 > s:
                out.append((s, e2))
            continue
        if g.max_intervals is not None and len(starts) >= g.max_intervals:
            continue
        starts.append(s)
        ends.append(e)
        if kmax is not None and rf < 1 and not _freq_windows_ok(starts, kmax, rf):
            starts.pop()
            ends.pop()
            continue
        e2 = _largest_end(starts, ends, s + 1, e, xmax, rd)
        if e2 is None:
            starts.pop()
            ends.pop()
            continue
        out.append((s, e2))
    return tuple(out)


def repair_dos_group_reference(ivs, steps, g):
    """The same greedy with every test by :func:`rmfac.analysis.dos_assumptions` on the whole schedule
    (slow; the definition the fast one is tested against)."""
    out = []

    def fits(cand):
        h = np.ones(steps)
        for s, e in cand:
            h[s:e] = 0
        a = dos_assumptions(h, g.tau_d if g.kappa is not None else math.inf, g.t_a if g.xi0 is not None else math.inf)
        return ((g.kappa is None or float(a.kappa) <= g.kappa + BUDGET_SLACK)
                and (g.xi0 is None or float(a.xi0) <= g.xi0 + BUDGET_SLACK)
                and (g.max_intervals is None or int(a.onsets) <= g.max_intervals))

    for s, e in sorted((max(0, int(s)), min(int(e), steps)) for s, e in ivs):
        if e <= s or not fits(out + [(s, s + 1)]):
            continue
        lo, hi = s + 1, e  # largest end that fits (monotone in the end)
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if fits(out + [(s, mid)]):
                lo = mid
            else:
                hi = mid - 1
        out.append((s, lo))
    return tuple(out)


def repair_fdi(values, r):
    """Zero the agents outside the budget, clip |v| to a, then limit the jumps between pieces to r
    (forward pass); values already within the bounds (up to :data:`rmfac.analysis.attack.budget.BUDGET_SLACK`, as
    :meth:`AttackBudget.check`
    counts them) are left exactly as they are."""
    return _repair_fdi_pieces(np.array(values, dtype=float), [0, len(values)], r)


def _repair_fdi_pieces(v, bounds, r):
    """:func:`repair_fdi` of several attacks' values at once: ``v`` (sum of P, N, n) holds attack j's
    pieces in rows ``bounds[j]:bounds[j + 1]``; repaired in place (the agent mask and the clipping
    element by element over all rows, the forward rate pass within each attack) and returned."""
    mask = np.zeros(v.shape[1], dtype=bool)
    mask[r["agents"]] = True
    v[:, ~mask] = 0.0
    a = np.broadcast_to(r["amplitude"], v.shape)
    over = np.abs(v) > a + BUDGET_SLACK
    v[over] = np.copysign(a[over], v[over])
    rate = r["rate"]
    if rate is not None:
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            for p in range(lo + 1, hi):
                jump = v[p] - v[p - 1]
                bad = np.abs(jump) > rate + BUDGET_SLACK
                if bad.any():
                    v[p] = np.where(bad, v[p - 1] + np.copysign(rate, jump), v[p])
    v[v == 0] = 0.0  # no negative zeros
    return v


def repair(attack: Attack, budget: AttackBudget) -> Attack:
    """Put a candidate attack onto the budget (idempotent; an attack inside the budget is unchanged).

    DoS, per group: the intervals, sorted by start, are taken greedily; each is kept, shortened
    (the longest end that fits) or dropped, so that the exact smallest kappa and Xi0 of the
    schedule so far (the definitions of :func:`rmfac.analysis.dos_assumptions`, computed on the
    interval lists) stay within the budget and the number of intervals within ``max_intervals``.
    FDI: agents outside ``fdi_agents`` are zeroed, values clipped to [-a_c, a_c], then the jumps
    between consecutive pieces limited to r_c (forward pass). Every test allows
    :data:`rmfac.analysis.attack.budget.BUDGET_SLACK`, as
    :meth:`AttackBudget.check` does. Intervals are taken inside [0, T).

    Parameters
    ----------
    attack : Attack
    budget : AttackBudget
        Its DoS groups must be the attack's (as built by :class:`rmfac.analysis.attack.space.AttackSpace`).

    Returns
    -------
    Attack

    Examples
    --------
    >>> from rmfac.analysis.attack.space import Attack
    >>> a = Attack(100, 1, 1, groups=(([0], [0]),), intervals=(((10, 50), (20, 30), (60, 61)),),
    ...            values=[[[0.7]]])
    >>> b = AttackBudget(dos={"kappa": 1.0, "xi0": 25.0}, fdi_amplitude=0.5)
    >>> r = repair(a, b)
    >>> r.intervals, r.values.ravel().tolist()
    ((((10, 35), (20, 30)),), [0.5])
    >>> repair(r, b) == r
    True
    """
    return repair_all([attack], budget)[0]


def repair_all(attacks, budget: AttackBudget) -> list:
    """:func:`repair` of every attack of a population (the budget resolved once, the FDI values
    repaired in one array): ``repair_all(attacks, budget)[b] == repair(attacks[b], budget)``.

    Parameters
    ----------
    attacks : sequence of Attack
        Of the same sizes (T, N, n), with the budget's DoS groups.
    budget : AttackBudget

    Returns
    -------
    list of Attack

    Examples
    --------
    >>> from rmfac.analysis.attack.space import Attack
    >>> b = AttackBudget(dos={"kappa": 1.0, "xi0": 25.0}, fdi_amplitude=0.5)
    >>> a = Attack(100, 1, 1, groups=(([0], [0]),), intervals=(((10, 50),),), values=[[[0.7]]])
    >>> c = Attack(100, 1, 1, groups=(([0], [0]),), intervals=(((60, 61),),), values=[[[-0.2]]])
    >>> [(r.intervals, r.values.ravel().tolist()) for r in repair_all([a, c], b)]
    [((((10, 35),),), [0.5]), ((((60, 61),),), [-0.2])]
    """
    from rmfac.analysis.attack.space import normal_attack

    attacks = list(attacks)
    if not attacks:
        return []
    N, n = attacks[0].n_agents, attacks[0].n
    res = budget.resolved(N, n)
    groups = [(ag, co) for ag, co, _ in res["groups"]]
    for attack in attacks:
        if (attack.n_agents, attack.n) != (N, n):
            raise ValueError(f"attacks: got sizes (N, n) = {(attack.n_agents, attack.n)} and {(N, n)}, expected "
                             "one size for all")
        if groups != list(attack.groups):
            raise ValueError(f"attack: its DoS groups {list(attack.groups)} are not the budget's {groups}")
    bounds = np.cumsum([0] + [len(a.values) for a in attacks]).tolist()
    values = _repair_fdi_pieces(np.concatenate([np.asarray(a.values, dtype=float) for a in attacks]), bounds, res)
    out = []
    for j, a in enumerate(attacks):
        ivs = tuple(repair_dos_group(iv, a.steps, g) for iv, (_, _, g) in zip(a.intervals, res["groups"]))
        out.append(normal_attack(a.steps, N, n, a.groups, ivs, a.breaks, values[bounds[j]:bounds[j + 1]].copy()))
    return out
