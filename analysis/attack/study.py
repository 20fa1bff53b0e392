"""Worst-case attack studies: the searches of :mod:`rmfac.analysis.attack.search` for one scenario and
budget, run by :func:`run_study` with the settings of a :class:`StudySettings`.

:func:`run_study` runs, for one scenario and one :class:`~rmfac.analysis.attack.budget.AttackBudget`:
the worst-attack search of the scenario's own scheme (CMA-ES or random search, with random search at
the same number of evaluations beside CMA-ES), the same search for every other scheme asked for, the
constant-bias baseline (every sign pattern at full amplitude, when there are few enough patterns),
optionally a robustness curve (the worst value versus the size of the budget, per scheme), and one
replay of the scenario's own attack and of the worst attack on the batched engine. The
:class:`AttackStudy` it returns writes the folder of ``rmfac attack`` (:meth:`AttackStudy.write`, the
files and pages of :mod:`rmfac.analysis.report.attack`).

Examples
--------
>>> import os, tempfile, rmfac
>>> from rmfac.analysis.attack.budget import AttackBudget
>>> from rmfac.analysis.attack.study import StudySettings, run_study
>>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
>>> st = run_study(sc, AttackBudget(fdi_amplitude=0.2, fdi_agents=[0]),
...                StudySettings(evaluations=8, optimizer="random", schemes=("resilient", "mfac")))
>>> sorted(st.schemes), st.baseline.patterns.shape[0]
(['mfac', 'resilient'], 4)
>>> files = st.write(os.path.join(tempfile.mkdtemp(), "att"))
>>> sorted(os.path.basename(f) for f in files)[:4]
['attack_schedule.png', 'convergence.png', 'history.csv', 'index.html']
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from rmfac.analysis.attack.baselines import SCHEMES, compare_schemes, constant_bias_baseline, robustness_curve
from rmfac.analysis.attack.budget import AttackBudget
from rmfac.analysis.attack.evaluate import chunk_sequence, evaluate_attacks
from rmfac.analysis.attack.search import SETTINGS, AttackResult, AttackSearch
from rmfac.analysis.report.attack import StudyFiles
from rmfac.analysis.serialize import to_json

from rmfac._checks import check_real
from rmfac.checkpoint import check_sendable

__all__ = []

#: the constant-bias baseline is computed when there are at most this many sign patterns (2^12)
MAX_BASELINE_PATTERNS = 4096


def _quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return fn(*args, **kwargs)


# ============================================================================ the settings

@dataclass(frozen=True)
class StudySettings:
    """The settings of a worst-case attack study (:func:`run_study`; ``rmfac attack`` builds them
    from its options).

    Parameters
    ----------
    objective : str
        A name of :data:`rmfac.analysis.attack.evaluate.OBJECTIVES` (maximised).
    evaluations : int
        Candidate attacks per search.
    optimizer : {"cmaes", "random"}
        With CMA-ES, random search with the same evaluations runs beside it (main search only).
    seed : int
        The seed of every search.
    schemes : sequence of str
        The schemes searched with the same budget (the scenario's own is always searched).
    robustness : sequence of float, optional
        Budget sizes of a robustness curve (for the scenario's scheme and ``schemes``).
    robustness_vary : str
        How a size changes the budget (:data:`rmfac.analysis.report.attack.VARY`).
    baseline : bool
        Compute the constant-bias baseline when there are at most :data:`MAX_BASELINE_PATTERNS`
        sign patterns.
    search : dict, optional
        More settings of every :class:`~rmfac.analysis.attack.search.AttackSearch` (``intervals``,
        ``pieces``, ``population``, ...).
    notes : dict, optional
        Stored with the study's settings, first (scenario file, budget mode, ...).

    Raises
    ------
    ValueError
        An unknown scheme, a budget size < 0, or a search setting that the study sets itself.

    Examples
    --------
    >>> s = StudySettings(evaluations=8, schemes=("mfac",), robustness=[0, 1])
    >>> s.robustness, s.schemes
    ((0, 1), ('mfac',))
    >>> StudySettings(schemes=("pid",))
    Traceback (most recent call last):
    ...
    ValueError: schemes: got 'pid', expected names among ['resilient', 'dos-compensation', 'mfac']
    """

    objective: str = "tail_max_xi"
    evaluations: int = 5000
    optimizer: str = "cmaes"
    seed: int = 0
    schemes: tuple = SCHEMES
    robustness: tuple = None
    robustness_vary: str = "fdi_scale"
    baseline: bool = True
    search: dict = field(default_factory=dict)
    notes: dict = field(default_factory=dict)

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        for name in self.schemes:
            if name not in SCHEMES:
                raise ValueError(f"schemes: got {name!r}, expected names among {list(SCHEMES)}")
        s("schemes", tuple(self.schemes))
        if self.robustness is not None:
            for j, v in enumerate(self.robustness):
                check_real(v, f"sizes[{j}]", 0)
            s("robustness", tuple(self.robustness))
        search = dict(self.search or {})
        allowed = [k for k in SETTINGS if k not in ("objective", "evaluations", "optimizer", "seed", "compare")]
        for k in search:
            if k not in allowed:
                raise ValueError(f"search: {k!r} is not a setting the study passes on (expected some of {allowed})")
        s("search", search)
        s("notes", dict(self.notes or {}))

    def attack_search(self, budget) -> AttackSearch:
        """The search of ``budget`` with these settings (random search beside CMA-ES).

        Parameters
        ----------
        budget : AttackBudget
            The budget searched.

        Returns
        -------
        AttackSearch

        Examples
        --------
        >>> StudySettings(evaluations=8, search={"pieces": 2}).attack_search(AttackBudget()).pieces
        2
        """
        return AttackSearch(budget, objective=self.objective, evaluations=self.evaluations, optimizer=self.optimizer,
                            seed=self.seed, compare=True, **self.search)


# ============================================================================ running a study

def baseline_patterns(scenario, budget) -> int:
    """The number of sign patterns of the constant-bias baseline (0 without FDI).

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis.attack.budget import AttackBudget
    >>> baseline_patterns(rmfac.paper_scenario("leader-follower", steps=10), AttackBudget(fdi_amplitude=[0.5, 0]))
    64
    """
    r = budget.resolved(scenario.n_agents, scenario.n)
    chans = sum(1 for _ in r["agents"] for c in range(scenario.n) if r["amplitude"][c] > 0)
    return 0 if chans == 0 else 1 << chans


def _searches(optimizer, compare=True):
    return 2 if optimizer == "cmaes" and compare else 1


def evaluation_plan(scenario, budget, settings) -> list:
    """The parts of a study and the candidate attacks each evaluates, in the order :func:`run_study` runs them.

    Parameters
    ----------
    scenario, budget, settings
        As for :func:`run_study`.

    Returns
    -------
    list of (str, int)
        (what, evaluations): the scenario's scheme's search, the random search beside CMA-ES, each other
        scheme's search, the constant-bias baseline's sign patterns, each robustness point.

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis.attack.budget import AttackBudget
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> b = AttackBudget(fdi_amplitude=0.2, fdi_agents=[0])
    >>> for part in evaluation_plan(sc, b, StudySettings(evaluations=8, schemes=("mfac",))):
    ...     print(part)
    ('resilient: CMA-ES search', 8)
    ('resilient: random search beside it', 8)
    ('mfac: CMA-ES search', 8)
    ('constant-bias baseline: every sign pattern', 4)
    """
    own = scenario.controller.scheme
    others = [s for s in settings.schemes if s != own]
    ev, name = settings.evaluations, "CMA-ES" if settings.optimizer == "cmaes" else "random"
    plan = [(f"{own}: {name} search", ev)]
    if _searches(settings.optimizer) == 2:
        plan.append((f"{own}: random search beside it", ev))
    plan += [(f"{o}: {name} search", ev) for o in others]
    n_pat = baseline_patterns(scenario, budget)
    if settings.baseline and 0 < n_pat <= MAX_BASELINE_PATTERNS:
        plan.append(("constant-bias baseline: every sign pattern", n_pat))
    if settings.robustness:
        k = len(settings.robustness)
        plan += [(f"{sch}: robustness curve, {k} budget sizes x {ev}", ev * k) for sch in [own] + others]
    return plan


def planned_evaluations(scenario, budget, settings) -> int:
    """The number of candidate attacks :func:`run_study` evaluates (the total of its progress): the sum of
    :func:`evaluation_plan`.

    Parameters
    ----------
    scenario, budget, settings
        As for :func:`run_study`.

    Returns
    -------
    int

    Examples
    --------
    Random search alone, CMA-ES with random search beside it, then one more scheme (the baseline
    adds its 4 sign patterns each time):

    >>> import rmfac
    >>> from rmfac.analysis.attack.budget import AttackBudget
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> b = AttackBudget(fdi_amplitude=0.2, fdi_agents=[0])
    >>> plan = lambda **kw: planned_evaluations(sc, b, StudySettings(evaluations=8, **kw))
    >>> plan(optimizer="random", schemes=()), plan(schemes=())
    (12, 20)
    >>> plan(schemes=("mfac",)), plan(schemes=(), baseline=False)
    (28, 16)
    """
    return sum(n for _, n in evaluation_plan(scenario, budget, settings))


class Stages:
    """One progress callback over the stages of a study."""

    def __init__(self, progress, total):
        self.progress, self.total, self.base = progress, total, 0

    def stage(self, size, scale=1):
        base = self.base
        self.base += size

        def report(done, _total=None):
            if self.progress is not None:
                self.progress(min(base + done * scale, base + size), self.total)
        return report

    def finish(self):
        if self.progress is not None:
            self.progress(self.total, self.total)


@dataclass
class AttackStudy(StudyFiles):
    """The outcome of :func:`run_study`; its files (``to_json``, ``history_csv``, ``write``) are those of
    :class:`rmfac.analysis.report.attack.StudyFiles`.

    Attributes
    ----------
    scenario : rmfac.Scenario
        The scenario searched (its own attack is the comparison).
    budget : AttackBudget
    objective : str
    main : AttackResult
        The search for the scenario's own scheme (with random search beside CMA-ES).
    schemes : dict
        scheme -> :class:`~rmfac.analysis.attack.search.AttackResult` (the scenario's own scheme is ``main``).
    baseline : BaselineResult or None
        The constant-bias baseline (None: not computed, see ``baseline_note``).
    baseline_note : str
        Which DoS the baseline used, or why it was not computed.
    baseline_check : dict or None
        The budget check of the baseline's worst pattern.
    robustness : RobustnessCurve or None
    own_run, worst_run : rmfac.Result
        The scenario's own attack and the worst attack, replayed on the batched engine.
    settings : dict
        The study's settings (scenario file, budget mode, evaluations, optimiser, seed, elapsed time).
    """

    scenario: object
    budget: AttackBudget
    objective: str
    main: AttackResult
    schemes: dict
    baseline: object
    baseline_note: str
    baseline_check: object
    robustness: object
    own_run: object
    worst_run: object
    settings: dict = field(default_factory=dict)

    @property
    def scheme(self):
        """The scenario's own scheme."""
        return self.scenario.controller.scheme


def run_study(scenario, budget, settings=None, executor=None, progress=None, checkpoint=None,
              resume=False) -> AttackStudy:
    """Run a worst-case attack study (the searches behind ``rmfac attack``).

    Parameters
    ----------
    scenario : rmfac.Scenario
        Its own attack is the comparison; its own scheme is searched first.
    budget : AttackBudget
        The budget of every search.
    settings : StudySettings, optional
        The searches, schemes, robustness curve and baseline (default ``StudySettings()``).
    executor : optional
        Passed to the searches (``submit(fn, *args)`` -> future).
    progress : callable(done, total), optional
        Candidate attacks evaluated so far, over every search (:func:`planned_evaluations`).
    checkpoint : str or path-like, optional
        A folder where every evaluated population of every search is saved (one
        :class:`rmfac.checkpoint.ChunkSequence` over the whole study); it must not exist unless
        ``resume``.
    resume : bool
        Continue from ``checkpoint`` (made with the same arguments): the study is replayed, the
        populations saved there are not simulated again; the result equals that of an
        uninterrupted study, the timings aside.

    Returns
    -------
    AttackStudy

    Examples
    --------
    A tiny study (60 steps, 8 random candidates, the scenario's scheme only):

    >>> import rmfac
    >>> from rmfac.analysis.attack.budget import AttackBudget
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> b = AttackBudget(fdi_amplitude=0.2, fdi_agents=[0])
    >>> calls = []
    >>> settings = StudySettings(evaluations=8, optimizer="random", schemes=())
    >>> st = run_study(sc, b, settings, progress=lambda done, total: calls.append((done, total)))
    >>> type(st).__name__, sorted(st.schemes), st.objective
    ('AttackStudy', ['resilient'], 'tail_max_xi')
    >>> calls[-1] == (planned_evaluations(sc, b, settings),) * 2
    True
    """
    from rmfac.sim.engines import simulate

    settings = StudySettings() if settings is None else settings
    if not isinstance(settings, StudySettings):
        raise TypeError(f"settings: got {type(settings).__name__}, expected a StudySettings")
    search = settings.attack_search(budget)
    objective, evaluations, optimizer = settings.objective, settings.evaluations, settings.optimizer
    seed = settings.seed
    robustness, robustness_vary, baseline = settings.robustness, settings.robustness_vary, settings.baseline
    t0 = time.perf_counter()
    own = scenario.controller.scheme
    order = [own] + [s for s in dict.fromkeys(settings.schemes) if s != own]
    planned = planned_evaluations(scenario, budget, settings)
    check_sendable(executor, evaluate_attacks, (scenario, [], search.chunk_size))     # before anything is written
    chunks = chunk_sequence(checkpoint, resume, "attack study", lambda: {
        "scenario": scenario.to_dict(), "budget": to_json(budget.describe()), "objective": objective,
        "evaluations": evaluations, "optimizer": optimizer, "seed": seed, "schemes": order,
        "robustness": None if robustness is None else [float(v) for v in robustness],
        "robustness_vary": robustness_vary, "baseline": bool(baseline), "search": to_json(settings.search)},
        planned, search.time_limit)
    stages = Stages(progress, planned)
    if progress is not None:
        progress(0, planned)            # the study is set up: the bar can be drawn
    main = search.run(scenario, executor, stages.stage(evaluations * _searches(optimizer)), chunks)
    kw = dict(search.settings(), compare=False, executor=executor, checkpoint=chunks)
    results = {own: main}
    for s in order[1:]:
        results[s] = compare_schemes(scenario, budget, schemes=(s,), progress=stages.stage(evaluations), **kw)[s]
    own_run = _quiet(simulate, scenario, engine="batch")
    worst_run = _quiet(simulate, main.scenario, engine="batch")
    base, note, bcheck = None, "", None
    n_pat = baseline_patterns(scenario, budget)
    if not baseline:
        note = "not computed (switched off)"
    elif n_pat == 0:
        note = "not computed: the budget allows no FDI"
    elif n_pat > MAX_BASELINE_PATTERNS:
        note = f"not computed: {n_pat} sign patterns, more than {MAX_BASELINE_PATTERNS}"
    else:
        h = np.asarray(own_run.arrays["dos"], dtype=float)
        if budget.check(h, np.zeros_like(h))["ok"]:
            sc_b, note = scenario, "with the scenario's own DoS"
        else:
            sc_b = scenario.replace(dos=main.scenario.dos)
            note = ("with the worst attack's DoS" if main.scenario.dos.blocks else "without DoS") + \
                " (the scenario's own DoS is outside the budget)"
        base = constant_bias_baseline(sc_b, budget, objective=objective, executor=executor,
                                      progress=stages.stage(n_pat), checkpoint=chunks)
        bcheck = _quiet(budget.check_scenario, base.scenario)
    curve = None
    if robustness:
        curve = robustness_curve(scenario, budget, list(robustness), schemes=order, vary=robustness_vary,
                                 progress=stages.stage(evaluations * len(robustness) * len(order), scale=evaluations),
                                 **kw)
    stages.finish()
    st = dict(settings.notes)
    st.update(objective=objective, evaluations=evaluations, optimizer=optimizer, seed=seed, schemes=order,
              robustness=None if robustness is None else list(robustness), robustness_vary=robustness_vary,
              elapsed_s=time.perf_counter() - t0)
    return AttackStudy(scenario=scenario, budget=budget, objective=objective, main=main, schemes=results,
                       baseline=base, baseline_note=note, baseline_check=bcheck, robustness=curve, own_run=own_run,
                       worst_run=worst_run, settings=st)


def search_dimension(scenario, budget, **search) -> int:
    """The dimension of the search space (0: the budget allows no attack).

    Parameters
    ----------
    scenario : rmfac.Scenario
        For the sizes (T, N, n).
    budget : AttackBudget
        The budget searched.
    **search
        Settings of :class:`~rmfac.analysis.attack.search.AttackSearch`; the parameterisation ones
        (``intervals``, ``pieces``, ``breaks``, ``lead``) count.

    Returns
    -------
    int

    Examples
    --------
    >>> import rmfac
    >>> search_dimension(rmfac.paper_scenario("leader-follower", steps=60), AttackBudget())
    0
    """
    return AttackSearch(budget, **{k: v for k, v in search.items()
                                   if k in ("intervals", "pieces", "breaks", "lead")}).space(scenario).dim
