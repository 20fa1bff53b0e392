"""Worst-case attacks within a budget: search the DoS and FDI classes for the attack that hurts most.

An :class:`AttackBudget` bounds what the attacker may do:

- DoS, per channel group (:class:`DosBudget`: some agents and components sharing one schedule):
  frequency n(k0, k) <= kappa + (k - k0)/tau_D, duration Xi(k0, k) <= Xi0 + (k - k0)/T_a
  (the definitions of :mod:`rmfac.analysis.checks.dos`; either bound may be omitted) and at most
  ``max_intervals`` jammed intervals; channels outside every group are never jammed;
- FDI: |delta_c(k)| <= a_c (per component), optionally |delta_c(k) - delta_c(k-1)| <= r_c for
  k = 1..T-1, and only the agents ``fdi_agents``.

:func:`worst_attack` searches it: a candidate is a vector x in the unit box
(:class:`rmfac.analysis.attack.search.AttackSpace`:
K jammed intervals (start, length) per DoS group; piecewise-constant FDI values per piece,
attacked agent and component, with an FDI switch a few steps before every DoS onset plus free
switch times), decoded into an :class:`Attack`, put onto the budget by :func:`repair` and
evaluated a population at a time by :func:`evaluate_attacks` (one :func:`rmfac.simulate_batch`
call, metrics only, per-variant ``dos`` and ``fdi`` overrides). The optimiser is CMA-ES (the
``cma`` package; separable by default) or random search (the baseline). The objective is any
metric of :data:`rmfac.sim.batch.METRICS` (computed on the TRUE signals), maximised; a diverged run
counts as +inf. The result holds the worst attack as a replayable :class:`rmfac.Scenario` (FDI:
an FDISum of BiasFDI pieces, DoS: DosBlock intervals), its TOML text, the budget check
recomputed from the replayed arrays (:func:`rmfac.analysis.dos_assumptions`, max |delta|) and the
history of every optimiser.

Why a switch before an onset: a jump of the falsified measurement that is received one to a few
steps before the jamming starts keeps driving the control for the whole jammed interval (the
error grows about linearly through it); on the paper's leader-follower scenario that is worth
some 30x the worst constant bias, while the same jump at the onset itself (never received) or
50 steps before it does little.

Examples
--------
>>> import rmfac
>>> from rmfac.analysis.attack.search import AttackBudget, DosBudget, worst_attack
>>> sc = rmfac.paper_scenario("leader-follower", steps=100, attacks="none")
>>> budget = AttackBudget(dos=DosBudget(kappa=1, xi0=10), fdi_amplitude=0.2)
>>> res = worst_attack(sc, budget, evaluations=16, optimizer="random", compare=False)
>>> res.budget_check["ok"], res.best_value > res.comparisons["own_value"]
(True, True)
"""
from __future__ import annotations

import dataclasses
import math
import pickle
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from rmfac.analysis.checks.dos import dos_assumptions
from rmfac.analysis.serialize import to_json, to_toml

from rmfac.model.attacks import FDI, BiasFDI, DosBlock, DosSchedule, FDISum
from rmfac.model.scenario import Scenario
from rmfac.sim.batch import BOUND_METRICS, METRICS, simulate_batch

try:  # one time-only FDI entry holding a whole (T, N, n) table: compiles in one step (evaluation only)
    from rmfac.model.attacks import _TimeFDI
except ImportError:  # pragma: no cover - rmfac without the private base class: FDISum of BiasFDI pieces
    _TimeFDI = None

__all__ = ["AttackBudget", "DosBudget", "Attack", "AttackSpace", "AttackResult", "BaselineResult", "RobustnessCurve",
           "repair", "evaluate_attacks", "worst_attack", "compare_schemes", "robustness_curve",
           "constant_bias_baseline", "to_toml", "SCHEMES", "OBJECTIVES"]

#: the schemes :func:`rmfac.analysis.compare_schemes` and :func:`rmfac.analysis.robustness_curve` compare by default
SCHEMES = ("resilient", "dos-compensation", "mfac")
#: the metrics an attack search may maximise
OBJECTIVES = tuple(METRICS) + tuple(BOUND_METRICS)
#: absolute slack of every budget comparison (the constants are floats computed two ways)
TOL = 1e-9
_BIG = 1e12  # stands for +-inf in the values handed to CMA-ES


# ============================================================================ validation helpers

def _num(value, name, lo=0.0, lo_open=False, inf=False):
    """``value`` as a float >= lo (> lo with lo_open; inf allowed with ``inf``), or ValueError naming it."""
    what = f"a number {'>' if lo_open else '>='} {lo:g}" + (" (or inf)" if inf else "")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}: expected {what}, got {value!r}")
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not (inf and v > 0)) or (v <= lo if lo_open else v < lo):
        raise ValueError(f"{name}: expected {what}, got {value!r}")
    return v


def _indices(value, name):
    """"all" or a sorted tuple of distinct integers >= 0."""
    if isinstance(value, str):
        if value == "all":
            return "all"
        raise ValueError(f"{name}: expected \"all\" or a list of indices, got {value!r}")
    try:
        items = list(value)
    except TypeError:
        raise ValueError(f"{name}: expected \"all\" or a list of indices, got {value!r}") from None
    if not all(isinstance(i, (int, np.integer)) and not isinstance(i, (bool, np.bool_)) and i >= 0 for i in items):
        raise ValueError(f"{name}: expected \"all\" or a list of integer indices >= 0, got {value!r}")
    if len(set(int(i) for i in items)) != len(items):
        raise ValueError(f"{name}: expected distinct indices, got {value!r}")
    return tuple(sorted(int(i) for i in items))


def _resolve(idx, size, name):
    if idx == "all":
        return list(range(size))
    bad = [i for i in idx if i >= size]
    if bad:
        raise ValueError(f"{name}: indices {bad} out of range (expected 0..{size - 1})")
    return list(idx)


def _per_component(value, name, allow_none):
    """None, one number >= 0 or a tuple of numbers >= 0 (one per component)."""
    if value is None:
        if allow_none:
            return None
        raise ValueError(f"{name}: expected a number >= 0 or one per component, got None")
    if isinstance(value, (list, tuple, np.ndarray)):
        vals = tuple(_num(v, f"{name}[{j}]") for j, v in enumerate(np.asarray(value, dtype=object).ravel()))
        if not vals:
            raise ValueError(f"{name}: expected a number >= 0 or one per component, got {value!r}")
        return vals
    return _num(value, name)


def _vector(value, n, name):
    if value is None:
        return None
    if isinstance(value, tuple):
        if len(value) != n:
            raise ValueError(f"{name}: expected one number or {n} (one per component), got {len(value)}")
        return np.array(value, dtype=float)
    return np.full(n, float(value))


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
                s(const, _num(c, const))
                s(rate, math.inf if r is None else _num(r, rate, lo_open=True, inf=True))
        if self.max_intervals is not None:
            m = self.max_intervals
            if isinstance(m, (bool, np.bool_)) or not isinstance(m, (int, np.integer)) or m < 0:
                raise ValueError(f"max_intervals: expected an integer >= 0, got {m!r}")
            s("max_intervals", int(m))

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
            floor(Xi0 / (1 - 1/T_a)) (up to :data:`rmfac.analysis.attack.search.TOL`), at most ``steps``; ``steps``
            without a duration bound or with T_a <= 1.

        Examples
        --------
        >>> DosBudget(xi0=10).single_interval_length(100), DosBudget(xi0=10, t_a=10).single_interval_length(100)
        (10, 11)
        >>> DosBudget(kappa=1).single_interval_length(100)
        100
        """
        if self.xi0 is None or self.t_a <= 1:
            return int(steps)
        return int(min(steps, math.floor((self.xi0 + TOL) / (1.0 - 1.0 / self.t_a))))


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
    ValueError: fdi_amplitude: expected a number >= 0, got -1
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
            raise ValueError(f"dos: expected a DosBudget, a dict, a list of those or None, got {groups!r}")
        out = []
        for j, g in enumerate(groups):
            if isinstance(g, dict):
                try:
                    g = DosBudget(**g)
                except TypeError as e:
                    raise ValueError(f"dos[{j}]: {e}") from None
                except ValueError as e:
                    raise ValueError(f"dos[{j}].{e}") from None
            if not isinstance(g, DosBudget):
                raise ValueError(f"dos[{j}]: expected a DosBudget or a dict, got {g!r}")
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
            raise TypeError(f"scenario: expected an rmfac.Scenario, got {type(scenario).__name__}")
        tau_d = _num(tau_d, "tau_d", lo_open=True, inf=True)
        t_a = _num(t_a, "t_a", lo_open=True, inf=True)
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
            ag = _resolve(g.agents, n_agents, f"dos[{j}].agents")
            co = _resolve(g.components, n, f"dos[{j}].components")
            if seen[np.ix_(ag, co)].any():
                raise ValueError(f"dos[{j}]: its channels overlap an earlier group's (expected disjoint groups)")
            seen[np.ix_(ag, co)] = True
            if ag and co:
                groups.append((ag, co, g))
        return {"groups": groups, "amplitude": _vector(self.fdi_amplitude, n, "fdi_amplitude"),
                "rate": _vector(self.fdi_rate, n, "fdi_rate"),
                "agents": _resolve(self.fdi_agents, n_agents, "fdi_agents")}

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
            ``ok`` (everything within the budget, up to :data:`rmfac.analysis.attack.search.TOL`).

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
            gok = ((g.kappa is None or kap <= g.kappa + TOL) and (g.xi0 is None or xi <= g.xi0 + TOL)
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
        ok &= bool(np.all(amp <= r["amplitude"] + TOL))
        if r["rate"] is not None:
            ok &= bool(np.all(rate <= r["rate"] + TOL))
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


# ============================================================================ candidate attacks

if _TimeFDI is not None:
    @dataclass(eq=False)
    class _TableFDI(_TimeFDI):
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
            raise ValueError(f"intervals: expected one list per DoS group ({len(self.groups)}), "
                             f"got {len(self.intervals)}")
        self.breaks = (0, T) if self.breaks is None else tuple(int(b) for b in self.breaks)
        b = np.asarray(self.breaks)
        if b[0] != 0 or b[-1] != T or np.any(np.diff(b) <= 0):
            raise ValueError(f"breaks: expected increasing integers from 0 to {T}, got {list(self.breaks)}")
        P = len(b) - 1
        self.values = np.zeros((P, N, n)) if self.values is None else np.array(self.values, dtype=float)
        if self.values.shape != (P, N, n):
            raise ValueError(f"values: expected shape {(P, N, n)}, got {self.values.shape}")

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
        if _TimeFDI is None:  # pragma: no cover
            return self.fdi_model()
        return _TableFDI(table=np.ascontiguousarray(self.delta()))

    def to_scenario(self, base: Scenario) -> Scenario:
        """``base`` with this attack (FDI and DoS replaced)."""
        return base.replace(fdi=self.fdi_model(), dos=self.dos_schedule())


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


def _repair_dos_group(ivs, steps, g):
    """Greedy repair of one group's intervals (sorted by start; each kept, shortened or dropped so that
    the exact kappa / Xi0 of the schedule so far stay within the budget)."""
    kmax = None if g.kappa is None else g.kappa + TOL
    xmax = None if g.xi0 is None else g.xi0 + TOL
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


def _repair_dos_group_reference(ivs, steps, g):
    """The same greedy with every test by :func:`rmfac.analysis.dos_assumptions` on the whole schedule
    (slow; the definition the fast one is tested against)."""
    out = []

    def fits(cand):
        h = np.ones(steps)
        for s, e in cand:
            h[s:e] = 0
        a = dos_assumptions(h, g.tau_d if g.kappa is not None else math.inf, g.t_a if g.xi0 is not None else math.inf)
        return ((g.kappa is None or float(a.kappa) <= g.kappa + TOL) and (g.xi0 is None or float(a.xi0) <= g.xi0 + TOL)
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


def _repair_fdi(values, r):
    """Zero the agents outside the budget, clip |v| to a, then limit the jumps between pieces to r
    (forward pass); values already within the bounds (up to :data:`rmfac.analysis.attack.search.TOL`, as
    :meth:`AttackBudget.check`
    counts them) are left exactly as they are."""
    v = np.array(values, dtype=float)
    mask = np.zeros(v.shape[1], dtype=bool)
    mask[r["agents"]] = True
    v[:, ~mask] = 0.0
    a = np.broadcast_to(r["amplitude"], v.shape)
    over = np.abs(v) > a + TOL
    v[over] = np.copysign(a[over], v[over])
    rate = r["rate"]
    if rate is not None:
        for p in range(1, v.shape[0]):
            jump = v[p] - v[p - 1]
            bad = np.abs(jump) > rate + TOL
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
    :data:`rmfac.analysis.attack.search.TOL`, as
    :meth:`AttackBudget.check` does. Intervals are taken inside [0, T).

    Parameters
    ----------
    attack : Attack
    budget : AttackBudget
        Its DoS groups must be the attack's (as built by :class:`rmfac.analysis.attack.search.AttackSpace`).

    Returns
    -------
    Attack

    Examples
    --------
    >>> a = Attack(100, 1, 1, groups=(([0], [0]),), intervals=(((10, 50), (20, 30), (60, 61)),),
    ...            values=[[[0.7]]])
    >>> b = AttackBudget(dos={"kappa": 1.0, "xi0": 25.0}, fdi_amplitude=0.5)
    >>> r = repair(a, b)
    >>> r.intervals, r.values.ravel().tolist()
    ((((10, 35), (20, 30)),), [0.5])
    >>> repair(r, b) == r
    True
    """
    res = budget.resolved(attack.n_agents, attack.n)
    groups = [(ag, co) for ag, co, _ in res["groups"]]
    if groups != list(attack.groups):
        raise ValueError(f"attack: its DoS groups {list(attack.groups)} are not the budget's {groups}")
    ivs = tuple(_repair_dos_group(iv, attack.steps, g) for iv, (_, _, g) in zip(attack.intervals, res["groups"]))
    return Attack(attack.steps, attack.n_agents, attack.n, attack.groups, ivs, attack.breaks,
                  _repair_fdi(attack.values, res))


# ============================================================================ the parameterisation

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
            raise TypeError(f"budget: expected an AttackBudget, got {type(budget).__name__}")
        T, N, n = scenario.steps, scenario.n_agents, scenario.n
        self.steps, self.n_agents, self.n = T, N, n
        self.budget = budget
        self.res = budget.resolved(N, n)
        if isinstance(breaks, str):
            if breaks not in ("dos", "free", "equal"):
                raise ValueError(f"breaks: expected 'dos', 'free', 'equal' or a list of steps, got {breaks!r}")
            if isinstance(pieces, bool) or not isinstance(pieces, (int, np.integer)) or pieces < 1:
                raise ValueError(f"pieces: expected an integer >= 1, got {pieces!r}")
            self.mode = breaks
            P = int(min(pieces, T))
            fixed = np.round(np.linspace(0, T, P + 1)).astype(int)
        else:
            try:
                inner = [int(x) for x in breaks]
            except (TypeError, ValueError):
                raise ValueError(f"breaks: expected 'dos', 'free', 'equal' or a list of steps, "
                                 f"got {breaks!r}") from None
            if any(not 0 < x < T for x in inner) or any(y <= x for x, y in zip(inner, inner[1:])):
                raise ValueError(f"breaks: expected increasing steps strictly between 0 and {T}, got {breaks!r}")
            self.mode = "fixed"
            fixed = np.array([0] + inner + [T])
            P = len(fixed) - 1
        if isinstance(lead, bool) or not isinstance(lead, (int, np.integer)) or lead < 0:
            raise ValueError(f"lead: expected an integer >= 0 (steps), got {lead!r}")
        self.lead = int(lead)
        if intervals is not None and (isinstance(intervals, bool) or not isinstance(intervals, (int, np.integer))
                                      or intervals < 0):
            raise ValueError(f"intervals: expected an integer >= 0, got {intervals!r}")
        self.groups = tuple((ag, co) for ag, co, _ in self.res["groups"])
        self._K, self._L = [], []
        for _, _, g in self.res["groups"]:
            k = 8 if intervals is None else int(intervals)
            if g.max_intervals is not None:
                k = min(k, g.max_intervals)
            if intervals is None and g.kappa is not None:
                k = min(k, int(math.floor(g.kappa + TOL + T / g.tau_d)))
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
        x = np.clip(np.asarray(x, dtype=float).reshape(-1), 0.0, 1.0)
        if x.shape[0] != self.dim:
            raise ValueError(f"x: expected {self.dim} numbers, got {x.shape[0]}")
        T, o = self.steps, 0
        starts, lengths = [], []
        for K, L in zip(self._K, self._L):
            starts.append(np.minimum(np.floor(x[o:o + K] * T), T - 1).astype(int))
            lengths.append(np.round(x[o + K:o + 2 * K] * L).astype(int))
            o += 2 * K
        inner = []
        if self._n_anchor:
            off = np.round(x[o:o + self._n_anchor] * self.lead).astype(int)
            inner.append(np.concatenate(starts) - off)
            o += self._n_anchor
        if self._n_free:
            inner.append(np.round(x[o:o + self._n_free] * T).astype(int))
            o += self._n_free
        if self.mode in ("dos", "free"):
            inner = np.sort(np.clip(np.concatenate(inner), 1, T - 1)) if inner else np.zeros(0, dtype=int)
            b = np.concatenate([[0], inner, [T]])
        else:
            b = np.array(self._fixed)
        return starts, lengths, b, x[o:]

    def decode(self, x) -> Attack:
        """The candidate attack of x (clipped to the box; not yet repaired).

        Parameters
        ----------
        x : array_like, shape (dim,)
            A point of the box [0, 1]^dim (the layout of the class docstring).

        Returns
        -------
        Attack
            Not yet within the budget: see :func:`repair`.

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
        starts, lengths, b, xv = self._split(x)
        T = self.steps
        ivs = tuple(tuple((int(s), int(min(T, s + m))) for s, m in zip(st, ln) if m > 0)
                    for st, ln in zip(starts, lengths))
        if self.mode == "none":
            return Attack(T, self.n_agents, self.n, self.groups, ivs)
        v = (xv.reshape(self._P, len(self._fdi_idx)) * 2.0 - 1.0) * self._amp
        keep = np.diff(b) > 0  # pieces of zero length (equal boundaries) vanish
        values = np.zeros((int(keep.sum()), self.n_agents, self.n))
        for j, (i, c) in enumerate(self._fdi_idx):
            values[:, i, c] = v[keep, j]
        breaks = tuple(int(t) for t in np.concatenate([b[:-1][keep], [T]]))
        return Attack(T, self.n_agents, self.n, self.groups, ivs, breaks, values)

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
        _, _, b, _ = self._split(x)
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


# ============================================================================ evaluation

def evaluate_attacks(scenario, attacks, chunk_size=None):
    """Metrics of ``scenario`` under each attack: one :func:`rmfac.simulate_batch` call (metrics only)
    with per-variant ``dos`` and ``fdi`` overrides (module-level, so executors can pickle it).

    Returns
    -------
    dict of ndarray (len(attacks),)
        Every metric of :data:`rmfac.sim.batch.METRICS` and the bound terms.

    Examples
    --------
    >>> import rmfac
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> sp = AttackSpace(sc, AttackBudget(fdi_amplitude=0.3), pieces=1)
    >>> m = evaluate_attacks(sc, [sp.empty(), sp.decode([1.0] * sp.dim)])
    >>> bool(m["tail_max_xi"][1] > m["tail_max_xi"][0])
    True
    """
    attacks = list(attacks)
    if not attacks:
        return {k: np.zeros(0) for k in OBJECTIVES}
    ov = {"dos": [a.dos_schedule() for a in attacks], "fdi": [a.eval_fdi() for a in attacks]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        out = simulate_batch(scenario, overrides=ov, metrics_only=True, chunk_size=chunk_size)
    return {k: np.asarray(v, dtype=float) for k, v in out.metrics.items()}


def _scores(metrics, objective):
    """The objective to maximise: NaN counts +inf for a diverged run (and an unsettled one for
    ``settling_step``), -inf otherwise."""
    v = np.array(metrics[objective], dtype=float)
    nan = np.isnan(v)
    worst = ~np.isnan(metrics["diverged_at"]) | (objective == "settling_step")
    v[nan & worst] = math.inf
    v[nan & ~worst] = -math.inf
    return v


def _workers(executor):
    n = getattr(executor, "_max_workers", None)
    if n:
        return int(n)
    info = getattr(executor, "scheduler_info", None)
    if callable(info):
        try:
            return max(1, len(info().get("workers", {})))
        except Exception:  # pragma: no cover - a client that is not connected
            return 2
    return 2


class _Evaluator:
    """Runs populations in-process or on an executor, counts evaluations and reports progress; with
    ``chunks`` (a :class:`rmfac.checkpoint.ChunkSequence`) every population is a chunk, saved once
    evaluated and handed back from the checkpoint when a resumed search asks for it again."""

    def __init__(self, scenario, objective, executor, tasks, chunk_size, progress, total, chunks=None):
        self.scenario, self.objective, self.executor = scenario, objective, executor
        self.tasks = tasks if tasks is not None else (1 if executor is None else 2 * _workers(executor))
        self.chunk_size, self.progress, self.total = chunk_size, progress, total
        self.chunks = chunks
        self.done = 0

    def submit(self, attacks):
        """Start a population; returns a handle for :meth:`collect`."""
        attacks = list(attacks)
        j = data = None
        if self.chunks is not None:
            data = pickle.dumps(attacks, protocol=4)             # what the population's numbers depend on
            j, saved = self.chunks.take(data, len(attacks))
            if saved is not None:
                return ("saved", saved, j, data)
        if self.executor is None or len(attacks) <= 1:
            return ("now", attacks, j, data)
        parts = np.array_split(np.arange(len(attacks)), min(self.tasks, len(attacks)))
        futs = [self.executor.submit(evaluate_attacks, self.scenario, [attacks[j] for j in p], self.chunk_size)
                for p in parts if len(p)]
        return ("futures", futs, j, data)

    def collect(self, handle):
        kind, obj, j, data = handle
        if kind == "saved":
            m = obj
        elif kind == "now":
            m = evaluate_attacks(self.scenario, obj, self.chunk_size)
        else:
            parts = [f.result() for f in obj]
            m = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        if kind != "saved" and self.chunks is not None:
            self.chunks.save(j, data, m)
        n = len(m[self.objective])
        self.done += n
        if self.progress is not None:
            self.progress(self.done, self.total)
        return m, _scores(m, self.objective)

    def __call__(self, attacks):
        return self.collect(self.submit(attacks))


class _Best:
    def __init__(self):
        self.value, self.attack, self.metrics, self.history = -math.inf, None, None, []

    def update(self, scores, attacks, metrics, evals):
        if len(scores):
            j = int(np.argmax(scores))
            if scores[j] > self.value or self.attack is None:
                self.value, self.attack = float(scores[j]), attacks[j]
                self.metrics = {k: float(v[j]) for k, v in metrics.items()}
        self.history.append((int(evals), float(self.value)))


def _random_search(space, budget, ev, evaluations, rng, population, deadline):
    """Uniform points of the box, repaired; on an executor the next population is in flight while
    the last one is collected."""
    best = _Best()
    done = 0
    pending = None
    while True:
        nxt = None
        if done < evaluations and (deadline is None or time.perf_counter() <= deadline):
            size = min(population, evaluations - done)
            atts = [repair(space.decode(x), budget) for x in space.sample(rng, size)]
            nxt = (atts, ev.submit(atts))
            done += size
        if pending is not None:
            atts, h = pending
            m, s = ev.collect(h)
            best.update(s, atts, m, (best.history[-1][0] if best.history else 0) + len(atts))
        if nxt is None:
            break
        pending = nxt
    return best, {"populations": len(best.history)}


def _cmaes(space, budget, ev, evaluations, seed, population, sigma0, deadline, options=None):
    import cma

    best = _Best()
    d = space.dim
    dd = max(d, 2)  # CMA-ES needs two coordinates: a dummy one for d = 1
    rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    done, restarts, lam = 0, 0, population
    x0 = space.center() if d else np.zeros(0)
    while done < evaluations:
        mean = np.concatenate([x0, np.full(dd - d, 0.5)]) if restarts == 0 else rng.random(dd)
        opts = {"bounds": [0.0, 1.0], "popsize": lam, "verbose": -9, "verb_log": 0, "verb_disp": 0,
                "randn": lambda *shape: rng.standard_normal(shape), "seed": np.nan, "CMA_diagonal": True,
                "tolfun": 1e-6, "tolx": 1e-5}
        opts.update({k: v for k, v in (options or {}).items() if k not in ("randn", "seed")})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            es = cma.CMAEvolutionStrategy(mean, sigma0, opts)
        while done < evaluations and not es.stop():
            X = es.ask()
            take = min(len(X), evaluations - done)
            atts = [repair(space.decode(x[:d]), budget) for x in X[:take]]
            m, s = ev(atts)
            done += take
            best.update(s, atts, m, done)
            if take < len(X):
                break
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                es.tell(X, list(-np.clip(s, -_BIG, _BIG)))
            if deadline is not None and time.perf_counter() > deadline:
                break
        if done >= evaluations or (deadline is not None and time.perf_counter() > deadline):
            break
        restarts += 1
        lam = min(2 * lam, 4096)  # IPOP: a larger population after each restart
    return best, {"restarts": restarts}


# ============================================================================ the search

@dataclass
class AttackResult:
    """The outcome of :func:`worst_attack` (which builds it; the parameters are its attributes).

    Parameters
    ----------
    best_value : float
        The worst objective value found (+inf: the run diverged).
    scenario : rmfac.Scenario
        The worst attack, replayable: FDI an FDISum of BiasFDI pieces, DoS DosBlock intervals.
    toml : str
        The scenario as TOML text (:func:`rmfac.analysis.serialize.to_toml`; :meth:`save` writes it).
    budget_check : dict
        :meth:`AttackBudget.check` of the replayed run's ``dos`` and ``delta`` arrays, with
        ``replay_value`` (the objective of that run).
    history : dict
        Per optimiser ("cmaes", "random"), a list of (evaluations, best so far).
    settings : dict
        The search settings, the budget, the parameterisation, evaluations, wall times.
    attack : Attack
        The worst attack as a candidate.
    metrics : dict
        Every metric of the worst attack's run.
    comparisons : dict
        ``own_value`` (the scenario's own attack), ``clean_value`` (no attack) and, with
        ``compare``, ``random_value`` (random search at the same number of evaluations).

    Examples
    --------
    >>> import rmfac
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> res = worst_attack(sc, AttackBudget(fdi_amplitude=0.1), evaluations=4, optimizer="random", compare=False)
    >>> res.budget_check["ok"], res.scenario.steps, res.toml.splitlines()[0], sorted(res.history)
    (True, 60, 'steps = 60', ['random'])
    """

    best_value: float
    scenario: Scenario
    toml: str
    budget_check: dict
    history: dict
    settings: dict
    attack: Attack
    metrics: dict
    comparisons: dict = field(default_factory=dict)

    def save(self, path):
        """Write the worst scenario's TOML file atomically.

        Parameters
        ----------
        path : str or os.PathLike
            The ``.toml`` file to write.

        Returns
        -------
        str or os.PathLike
            ``path``.

        Examples
        --------
        >>> import os, tempfile, rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
        >>> res = worst_attack(sc, AttackBudget(fdi_amplitude=0.1), evaluations=4, optimizer="random", compare=False)
        >>> path = res.save(os.path.join(tempfile.mkdtemp(), "worst.toml"))
        >>> rmfac.load_scenario(path).to_dict() == res.scenario.to_dict()
        True
        """
        from rmfac.files import write_atomic

        write_atomic(path, self.toml)
        return path

    def summary(self) -> dict:
        """A JSON-able summary (values, comparisons, budget check, settings; no history).

        Returns
        -------
        dict
            ``best_value``, ``comparisons``, ``budget_check`` and ``settings``, with
            non-finite numbers as None and numpy values as Python ones.

        Examples
        --------
        >>> import json, rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
        >>> res = worst_attack(sc, AttackBudget(fdi_amplitude=0.1), evaluations=4, optimizer="random", compare=False)
        >>> s = res.summary()
        >>> sorted(s), s["best_value"] == res.best_value, json.loads(json.dumps(s)) == s
        (['best_value', 'budget_check', 'comparisons', 'settings'], True, True)
        """
        return to_json({"best_value": self.best_value, "comparisons": self.comparisons,
                          "budget_check": self.budget_check, "settings": self.settings})


def _check_objective(objective):
    if objective not in OBJECTIVES:
        raise ValueError(f"objective: expected one of {list(OBJECTIVES)}, got {objective!r}")


def chunk_sequence(checkpoint, resume, kind, settings, chunks, time_limit=None):
    """The :class:`rmfac.checkpoint.ChunkSequence` of a search's ``checkpoint`` argument (None without).

    Parameters
    ----------
    checkpoint : str, path-like, ChunkSequence or None
        A folder, or the sequence of an enclosing study (used as it is).
    resume : bool
        Continue from the folder (made with the same ``settings``).
    kind : str
        The kind of run recorded in the folder.
    settings : callable() -> dict
        What the numbers depend on (called only for a folder).
    chunks : int
        An upper bound of the number of populations.
    time_limit : float or None
        A search stopped by the clock does not replay, so it cannot be checkpointed.

    Returns
    -------
    ChunkSequence or None

    Examples
    --------
    >>> import os, tempfile
    >>> chunk_sequence(None, False, "attack", dict, 10) is None
    True
    >>> seq = chunk_sequence(os.path.join(tempfile.mkdtemp(), "c"), False, "attack", dict, 10)
    >>> chunk_sequence(seq, False, "attack", dict, 10) is seq, seq.checkpoint.chunks
    (True, 10)
    """
    from rmfac._checks import check_flag
    from rmfac.checkpoint import Checkpoint, ChunkSequence

    resume = check_flag(resume, "resume")
    if checkpoint is None:
        if resume:
            raise ValueError("resume: True needs a checkpoint folder (checkpoint=PATH)")
        return None
    if time_limit is not None:
        raise ValueError(f"time_limit: got {time_limit}, but a search stopped by the clock cannot be replayed from a "
                         f"checkpoint; give time_limit or checkpoint, not both")
    if isinstance(checkpoint, ChunkSequence):
        return checkpoint
    from rmfac import __version__

    return ChunkSequence(Checkpoint(checkpoint, kind, {**settings(), "version": __version__}, chunks=chunks,
                                    resume=resume))


def _check_count(value, name, lo):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < lo:
        raise ValueError(f"{name}: expected an integer >= {lo}, got {value!r}")
    return int(value)


def worst_attack(scenario, budget, objective="tail_max_xi", evaluations=20000, optimizer="cmaes", seed=0,
                 executor=None, *, intervals=None, pieces=4, breaks="dos", lead=20, population=None, sigma0=0.3,
                 cma_options=None, compare=True, tasks=None, chunk_size=None, time_limit=None,
                 progress=None, checkpoint=None, resume=False) -> AttackResult:
    """Search the budget for the attack that maximises ``objective``.

    Parameters
    ----------
    scenario : rmfac.Scenario
        Its own attack is replaced by the candidates (and evaluated once for comparison).
    budget : AttackBudget
    objective : str
        A metric of :data:`rmfac.sim.batch.METRICS` (or the bound terms), maximised; NaN from a
        diverged run counts +inf.
    evaluations : int
        Number of candidate attacks evaluated (per optimiser).
    optimizer : {"cmaes", "random"}
        CMA-ES (the ``cma`` package, box [0, 1]^d, IPOP restarts; separable, i.e. a diagonal
        covariance, unless ``cma_options`` say otherwise: in the ~160 dimensions of the paper
        scenario the full covariance's eigendecompositions cost more than the simulations and
        found no worse attacks) or uniform random search.
    seed : int
        Seeds everything (sampling, CMA-ES, restarts).
    executor : optional
        Anything with ``submit(fn, *args)`` returning a future (concurrent.futures executors, a
        dask ``Client``): each population is split into ``tasks`` parts evaluated there. The
        result does not depend on it.
    intervals, pieces, breaks, lead
        The parameterisation (:class:`rmfac.analysis.attack.search.AttackSpace`).
    population : int, optional
        Candidates per generation (CMA-ES; default max(32, the cma default)) or per batch (random
        search; default 256).
    sigma0 : float
        Initial CMA-ES step size in the unit box.
    cma_options : dict, optional
        Options for ``cma.CMAEvolutionStrategy`` (e.g. ``{"CMA_diagonal": False}``); ``randn``
        and ``seed`` are set from ``seed``.
    compare : bool
        With CMA-ES, also run random search with the same number of evaluations.
    tasks : int, optional
        Parts per population on an executor (default 2 per worker).
    chunk_size : int, optional
        Passed to :func:`rmfac.simulate_batch`.
    time_limit : float, optional
        Stop each optimiser after this many seconds (the result then depends on the machine).
    progress : callable(done, total), optional
        Called with the number of evaluations done (over every optimiser run).
    checkpoint : str or path-like, optional
        A folder (:class:`rmfac.checkpoint.Checkpoint`) where every evaluated population is saved;
        it must not exist unless ``resume`` (or the :class:`rmfac.checkpoint.ChunkSequence` of an
        enclosing study). Not with ``time_limit``.
    resume : bool
        Continue from ``checkpoint`` (made with the same arguments): the search is replayed, the
        populations saved there are taken from it instead of being simulated, so the result is that
        of an uninterrupted search (the timings aside).

    Returns
    -------
    AttackResult
        The worst attack found, replayable, with its budget check and the comparisons.

    Raises
    ------
    TypeError
        ``scenario`` or ``budget`` of the wrong type.
    ValueError
        An unknown objective or optimiser, a count out of range, or ``time_limit`` with ``checkpoint``.
    rmfac.errors.CheckpointError
        ``checkpoint`` exists without ``resume``, is missing with it, or was made with other
        arguments.

    Examples
    --------
    >>> import rmfac
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> res = worst_attack(sc, AttackBudget(dos=DosBudget(kappa=1, xi0=5), fdi_amplitude=0.1), evaluations=8,
    ...                    optimizer="random", seed=1, compare=False)
    >>> res.budget_check["ok"], res.best_value >= res.comparisons["clean_value"]
    (True, True)
    >>> res.settings["evaluations"], res.settings["optimizer"]
    (8, 'random')
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario: expected an rmfac.Scenario, got {type(scenario).__name__}")
    if not isinstance(budget, AttackBudget):
        raise TypeError(f"budget: expected an AttackBudget, got {type(budget).__name__}")
    _check_objective(objective)
    evaluations = _check_count(evaluations, "evaluations", 1)
    if optimizer not in ("cmaes", "random"):
        raise ValueError(f"optimizer: expected 'cmaes' or 'random', got {optimizer!r}")
    seed = _check_count(seed, "seed", 0)
    if population is not None:
        population = _check_count(population, "population", 2)
    sigma0 = _num(sigma0, "sigma0", lo_open=True)
    if time_limit is not None:
        time_limit = _num(time_limit, "time_limit", lo_open=True)
    space = AttackSpace(scenario, budget, intervals=intervals, pieces=pieces, breaks=breaks, lead=lead)
    runs = [optimizer] + (["random"] if compare and optimizer == "cmaes" and space.dim else [])
    total = evaluations * len(runs) if space.dim else 1
    chunks = chunk_sequence(checkpoint, resume, "attack", lambda: {
        "scenario": scenario.to_dict(), "budget": to_json(budget.describe()), "objective": objective,
        "evaluations": evaluations, "optimizer": optimizer, "seed": seed, "population": population, "sigma0": sigma0,
        "cma_options": to_json(dict(cma_options or {})), "compare": bool(compare), "space": space.describe()},
        total, time_limit)
    ev = _Evaluator(scenario, objective, executor, tasks, chunk_size, progress, total, chunks)
    t_all = time.perf_counter()
    results, info, elapsed = {}, {}, {}
    if space.dim == 0:  # nothing to search: the null attack
        atts = [space.empty()]
        m, s = ev(atts)
        b = _Best()
        b.update(s, atts, m, 1)
        results[optimizer], info[optimizer], elapsed[optimizer] = b, {}, time.perf_counter() - t_all
    else:
        for opt in runs:
            t0 = time.perf_counter()
            deadline = None if time_limit is None else t0 + time_limit
            if opt == "cmaes":
                lam = population or max(32, 4 + int(3 * math.log(max(space.dim, 2))))  # cma's default: 4 + 3 ln d
                results[opt], info[opt] = _cmaes(space, budget, ev, evaluations, seed, lam, sigma0, deadline,
                                                 cma_options)
                info[opt]["population"] = lam
            else:
                rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
                lam = population if (population and optimizer == "random") else 256
                results[opt], info[opt] = _random_search(space, budget, ev, evaluations, rng, lam, deadline)
                info[opt]["population"] = lam
            elapsed[opt] = time.perf_counter() - t0
    best = results[optimizer]
    worst_sc = best.attack.to_scenario(scenario)
    # the comparisons: the scenario's own attack and no attack
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        own = simulate_batch(scenario, metrics_only=True).metrics
        clean = evaluate_attacks(scenario, [space.empty()], chunk_size)
    comparisons = {"own_value": float(_scores(own, objective)[0]), "clean_value": float(_scores(clean, objective)[0])}
    if "random" in results:
        comparisons["random_value"] = results["random"].value
    # the replay: budget check from the replayed arrays, and its value
    from rmfac.sim.engines import simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        rep = simulate(worst_sc, engine="batch")
    check = budget.check(rep.arrays["dos"], rep.arrays["delta"])
    rm = {k: np.array([np.nan if v is None else v], dtype=float) for k, v in rep.metrics.items()}
    if objective not in rm:  # the bound terms are batch metrics only
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            rm.update(simulate_batch(worst_sc, metrics_only=True).metrics)
    check["replay_value"] = float(_scores(rm, objective)[0])
    from rmfac import __version__

    settings = {"objective": objective, "evaluations": evaluations, "optimizer": optimizer, "seed": seed,
                "sigma0": sigma0, "cma_options": to_json(dict(cma_options or {})), "budget": budget.describe(),
                "space": space.describe(),
                "runs": {k: {**info[k], "elapsed_s": elapsed[k], "evaluations": results[k].history[-1][0],
                             "best_value": results[k].value} for k in results},
                "executor": None if executor is None else type(executor).__name__, "time_limit": time_limit,
                "elapsed_s": time.perf_counter() - t_all, "version": __version__}
    return AttackResult(best_value=best.value, scenario=worst_sc, toml=to_toml(worst_sc.to_dict()),
                        budget_check=check, history={k: r.history for k, r in results.items()}, settings=settings,
                        attack=best.attack, metrics=best.metrics, comparisons=comparisons)


# ============================================================================ baselines and comparisons

@dataclass
class BaselineResult:
    """The outcome of :func:`constant_bias_baseline`.

    Attributes
    ----------
    best_value : float
    signs : ndarray (N, n)
        The worst sign pattern (+1, -1; 0 for channels the budget leaves alone).
    scenario : rmfac.Scenario
        The scenario with that constant bias (and its own DoS).
    values : ndarray (patterns,)
        The objective of every pattern, in the order of :attr:`patterns`.
    patterns : ndarray (patterns, N, n)
    elapsed_s : float
    """

    best_value: float
    signs: np.ndarray
    scenario: Scenario
    values: np.ndarray
    patterns: np.ndarray
    elapsed_s: float


def constant_bias_baseline(scenario, budget, objective="tail_max_xi", executor=None, tasks=None, chunk_size=None,
                           max_patterns=1 << 16, progress=None, checkpoint=None, resume=False) -> BaselineResult:
    """Every sign pattern of a constant bias +-a_c per attacked agent and component, at full
    amplitude for the whole run, each with the scenario's own DoS; batch-evaluated.

    Parameters
    ----------
    scenario : rmfac.Scenario
        Its FDI is replaced by each pattern (its DoS is kept).
    budget : AttackBudget
        The amplitudes a_c and attacked agents (its DoS groups are not used).
    objective : str
        The metric maximised, as for :func:`worst_attack`.
    executor : optional
        As for :func:`worst_attack`.
    tasks : int, optional
        Parts per batch on an executor.
    chunk_size : int, optional
        Passed to :func:`rmfac.simulate_batch`.
    max_patterns : int
        Refuse budgets with more than this many sign patterns (default 65536, i.e. 16 channels).
    progress : callable(done, total), optional
        Called with the number of patterns evaluated.
    checkpoint, resume
        As for :func:`worst_attack` (one chunk per batch of patterns).

    Returns
    -------
    BaselineResult
        The worst pattern, its scenario and the value of every pattern.

    Raises
    ------
    ValueError
        An unknown objective, or more than ``max_patterns`` patterns.

    Examples
    --------
    >>> import rmfac
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> b = constant_bias_baseline(sc, AttackBudget(fdi_amplitude=0.2, fdi_agents=[0, 1]))
    >>> len(b.values), b.signs[:2].tolist() in ([[1, 1], [1, 1]], [[-1, -1], [-1, -1]]) or b.signs.shape
    (16, (6, 2))
    """
    _check_objective(objective)
    T, N, n = scenario.steps, scenario.n_agents, scenario.n
    res = budget.resolved(N, n)
    chans = [(i, c) for i in res["agents"] for c in range(n) if res["amplitude"][c] > 0]
    count = 1 << len(chans)
    if count > max_patterns:
        raise ValueError(f"budget: {len(chans)} attacked channels give {count} sign patterns, more than "
                         f"max_patterns = {max_patterns}")
    bits = (np.arange(count)[:, None] >> np.arange(len(chans))[None, :]) & 1
    patterns = np.zeros((count, N, n))
    for j, (i, c) in enumerate(chans):
        patterns[:, i, c] = 1.0 - 2.0 * bits[:, j]  # pattern 0: every sign +
    amp = res["amplitude"]
    t0 = time.perf_counter()
    parts = np.array_split(np.arange(count), max(1, math.ceil(count / 512)))
    chunks = chunk_sequence(checkpoint, resume, "attack baseline", lambda: {
        "scenario": scenario.to_dict(), "budget": to_json(budget.describe()), "objective": objective}, len(parts))
    ev = _Evaluator(scenario, objective, executor, tasks, chunk_size, progress, count, chunks)
    dos = scenario.dos
    handles = []
    for p in parts:
        sig = [_ConstantAttack(patterns[j] * amp, T, dos) for j in p]
        handles.append(ev.submit(sig))
    values = np.concatenate([ev.collect(h)[1] for h in handles])
    j = int(np.argmax(values))
    worst = scenario.replace(fdi=_bias_model(patterns[j] * amp))
    return BaselineResult(best_value=float(values[j]), signs=patterns[j].astype(int), scenario=worst, values=values,
                          patterns=patterns, elapsed_s=time.perf_counter() - t0)


def _bias_model(values):
    entries = [BiasFDI([float(x) for x in values[i]], agents=[i]) for i in range(values.shape[0])
               if np.any(values[i] != 0)]
    return FDISum(entries) if entries else FDI()


@dataclass(eq=False)
class _ConstantAttack:
    """A constant bias with a fixed DoS schedule, in the interface :func:`evaluate_attacks` uses."""

    values: np.ndarray
    steps: int
    dos: DosSchedule

    def dos_schedule(self):
        return self.dos

    def eval_fdi(self):
        if _TimeFDI is None:  # pragma: no cover
            return _bias_model(self.values)
        return _TableFDI(table=np.ascontiguousarray(np.broadcast_to(self.values, (self.steps,) + self.values.shape)))


def compare_schemes(scenario, budget, schemes=SCHEMES, **kwargs) -> dict:
    """:func:`worst_attack` of the same budget for each scheme (the scenario with its controller's
    ``scheme`` replaced).

    Parameters
    ----------
    scenario : rmfac.Scenario
        The base scenario (its own scheme is run as it is).
    budget : AttackBudget
        The budget searched for every scheme.
    schemes : sequence of str
        Names among :data:`rmfac.analysis.attack.search.SCHEMES` (default all three).
    **kwargs
        Passed to :func:`worst_attack`.

    Returns
    -------
    dict
        scheme -> :class:`AttackResult`.

    Examples
    --------
    >>> import rmfac
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> out = compare_schemes(sc, AttackBudget(fdi_amplitude=0.1), schemes=("resilient", "mfac"),
    ...                       evaluations=4, optimizer="random", compare=False)
    >>> sorted(out)
    ['mfac', 'resilient']
    """
    out = {}
    for s in schemes:
        if s not in SCHEMES:
            raise ValueError(f"schemes: expected names among {list(SCHEMES)}, got {s!r}")
        sc = scenario if scenario.controller.scheme == s else scenario.replace_controller(scheme=s)
        out[s] = worst_attack(sc, budget, **kwargs)
    return out


@dataclass
class RobustnessCurve:
    """The worst value found versus the size of the budget, one line per scheme.

    Attributes
    ----------
    sizes : list of float
    values : dict
        scheme -> list of the worst value at each size.
    results : dict
        scheme -> list of :class:`AttackResult`.
    vary : str
    """

    sizes: list
    values: dict
    results: dict
    vary: str

    def csv_text(self) -> str:
        """``size,<scheme>,...`` rows."""
        names = list(self.values)
        lines = [",".join(["size"] + names)]
        for j, s in enumerate(self.sizes):
            lines.append(",".join([repr(float(s))] + [repr(float(self.values[k][j])) for k in names]))
        return "\n".join(lines) + "\n"


def robustness_curve(scenario, budget, sizes, schemes=SCHEMES, vary="fdi_amplitude", progress=None,
                     **kwargs) -> RobustnessCurve:
    """The worst attack of each scheme at each budget size.

    Parameters
    ----------
    scenario : rmfac.Scenario
    budget : AttackBudget
        The budget at size 1 (``vary`` replaces one part of it).
    sizes : list of float
    schemes : list of str
    vary : str or callable
        ``"fdi_amplitude"``: a = size (every component); ``"fdi_scale"``: a = size x the budget's a;
        ``"dos_scale"``: kappa and Xi0 of every group times size; a callable(budget, size) ->
        AttackBudget.
    progress : callable(done, total), optional
        Called after each (scheme, size) with the number of searches done.
    **kwargs
        Passed to :func:`worst_attack` (default ``compare=False`` here).

    Returns
    -------
    RobustnessCurve
        ``values[scheme][j]``: the worst value found at ``sizes[j]``.

    Examples
    --------
    >>> import rmfac
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> rc = robustness_curve(sc, AttackBudget(), [0.0, 0.2], schemes=("resilient",), evaluations=4,
    ...                       optimizer="random")
    >>> rc.values["resilient"][0] <= rc.values["resilient"][1]
    True
    """
    sizes = [float(_num(s, f"sizes[{j}]")) for j, s in enumerate(sizes)]
    if callable(vary):
        make = vary
        name = getattr(vary, "__name__", "callable")
    elif vary == "fdi_amplitude":
        make, name = (lambda b, s: b.replace(fdi_amplitude=s)), vary
    elif vary == "fdi_scale":
        def make(b, s):
            a = b.fdi_amplitude
            return b.replace(fdi_amplitude=tuple(s * x for x in a) if isinstance(a, tuple) else s * a)
        name = vary
    elif vary == "dos_scale":
        def make(b, s):
            return b.replace(dos=tuple(dataclasses.replace(
                g, kappa=None if g.kappa is None else s * g.kappa, xi0=None if g.xi0 is None else s * g.xi0)
                for g in b.dos))
        name = vary
    else:
        raise ValueError(f"vary: expected 'fdi_amplitude', 'fdi_scale', 'dos_scale' or a callable, got {vary!r}")
    kwargs.setdefault("compare", False)
    values, results = {}, {}
    done, total = 0, len(schemes) * len(sizes)
    for s in schemes:
        values[s], results[s] = [], []
        for size in sizes:
            r = compare_schemes(scenario, make(budget, size), schemes=(s,), **kwargs)[s]
            values[s].append(r.best_value)
            results[s].append(r)
            done += 1
            if progress is not None:
                progress(done, total)
    return RobustnessCurve(sizes=sizes, values=values, results=results, vary=name)
