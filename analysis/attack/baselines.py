"""Baselines and comparisons of the attack search: every constant bias at full amplitude, the same
search for several schemes, and the worst value versus the size of the budget.

:func:`constant_bias_baseline` evaluates every sign pattern of a constant bias +-a_c (batched);
:func:`compare_schemes` runs :func:`~rmfac.analysis.attack.search.worst_attack` of one budget for
each scheme of :data:`SCHEMES`; :func:`robustness_curve` runs it for each budget size.

Examples
--------
>>> from rmfac.analysis.attack.baselines import SCHEMES
>>> SCHEMES
('resilient', 'dos-compensation', 'mfac')
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
from rmfac.analysis.attack.evaluate import Evaluator, check_objective, chunk_sequence
from rmfac.analysis.attack.search import worst_attack
from rmfac.analysis.attack.space import TableFDI
from rmfac.analysis.serialize import to_json

from rmfac._checks import check_real
from rmfac.model.attacks import FDI, BiasFDI, DosSchedule, FDISum
from rmfac.model.scenario import Scenario

__all__ = ["constant_bias_baseline", "compare_schemes", "robustness_curve"]

#: the schemes :func:`rmfac.analysis.compare_schemes` and :func:`rmfac.analysis.robustness_curve` compare by default
SCHEMES = ("resilient", "dos-compensation", "mfac")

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
        The metric maximised, as for :func:`~rmfac.analysis.attack.search.worst_attack`.
    executor : optional
        As for :func:`~rmfac.analysis.attack.search.worst_attack`.
    tasks : int, optional
        Parts per batch on an executor.
    chunk_size : int, optional
        Passed to :func:`rmfac.simulate_batch`.
    max_patterns : int
        Refuse budgets with more than this many sign patterns (default 65536, i.e. 16 channels).
    progress : callable(done, total), optional
        Called with the number of patterns evaluated.
    checkpoint, resume
        As for :func:`~rmfac.analysis.attack.search.worst_attack` (one chunk per batch of patterns).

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
    >>> from rmfac.analysis import AttackBudget
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> b = constant_bias_baseline(sc, AttackBudget(fdi_amplitude=0.2, fdi_agents=[0, 1]))
    >>> len(b.values), b.signs[:2].tolist() in ([[1, 1], [1, 1]], [[-1, -1], [-1, -1]]) or b.signs.shape
    (16, (6, 2))
    """
    check_objective(objective)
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
    ev = Evaluator(scenario, objective, executor, tasks, chunk_size, progress, count, chunks)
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
        return TableFDI(table=np.ascontiguousarray(self.delta()))

    def delta(self):
        return np.broadcast_to(self.values, (self.steps,) + self.values.shape)


def compare_schemes(scenario, budget, schemes=SCHEMES, **kwargs) -> dict:
    """:func:`~rmfac.analysis.attack.search.worst_attack` of the same budget for each scheme (the scenario
    with its controller's ``scheme`` replaced).

    Parameters
    ----------
    scenario : rmfac.Scenario
        The base scenario (its own scheme is run as it is).
    budget : AttackBudget
        The budget searched for every scheme.
    schemes : sequence of str
        Names among :data:`rmfac.analysis.attack.baselines.SCHEMES` (default all three).
    **kwargs
        Passed to :func:`~rmfac.analysis.attack.search.worst_attack`.

    Returns
    -------
    dict
        scheme -> :class:`AttackResult`.

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis import AttackBudget
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> out = compare_schemes(sc, AttackBudget(fdi_amplitude=0.1), schemes=("resilient", "mfac"),
    ...                       evaluations=4, optimizer="random", compare=False)
    >>> sorted(out)
    ['mfac', 'resilient']
    """
    out = {}
    for s in schemes:
        if s not in SCHEMES:
            raise ValueError(f"schemes: got {s!r}, expected names among {list(SCHEMES)}")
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
        Passed to :func:`~rmfac.analysis.attack.search.worst_attack` (default ``compare=False`` here).

    Returns
    -------
    RobustnessCurve
        ``values[scheme][j]``: the worst value found at ``sizes[j]``.

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis import AttackBudget
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> rc = robustness_curve(sc, AttackBudget(), [0.0, 0.2], schemes=("resilient",), evaluations=4,
    ...                       optimizer="random")
    >>> rc.values["resilient"][0] <= rc.values["resilient"][1]
    True
    """
    sizes = [float(check_real(s, f"sizes[{j}]", 0)) for j, s in enumerate(sizes)]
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
        raise ValueError(f"vary: got {vary!r}, expected 'fdi_amplitude', 'fdi_scale', 'dos_scale' or a callable")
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
