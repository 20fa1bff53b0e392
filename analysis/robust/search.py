"""The min-max design of gains: :func:`rmfac.analysis.design` and its :class:`rmfac.analysis.DesignResult`.

:func:`rmfac.analysis.design` minimises over the gains of a :class:`~rmfac.analysis.GainBox` the worst value
of an objective over the attacks of an :class:`~rmfac.analysis.attack.budget.AttackBudget`, with the
loop of :func:`rmfac.analysis.minmax` on the batched engine:

- the archive starts with the null attack (the nominal run) and the scenario's own attack (counted in
  the worst case when it lies within the budget; a reference column otherwise);
- every population of gain candidates is evaluated against the whole archive in one
  :func:`rmfac.simulate_batch` call (candidates x attacks: gain overrides and each attack's DoS and
  FDI per variant, :func:`rmfac.analysis.attack.evaluate.evaluate_attacks`);
- each round's fresh attack search on the incumbent is the attack search's own loop
  (:func:`rmfac.analysis.attack.search.optimize`, CMA-ES over the budget's
  :class:`~rmfac.analysis.attack.space.AttackSpace`), started from the centre of the attack box in
  even rounds and from the archive attack hardest on the incumbent in odd ones, with
  ``inner_evaluations`` (twice and four times as many once the smaller searches stall);
- at the end, a fresh and independent :class:`~rmfac.analysis.attack.search.AttackSearch` (another
  seed, ``verify_evaluations``, by default 4 x ``inner_evaluations``) runs on the chosen gains, and the
  same search on the scenario's own gains (the baseline), so that the improvement is measured, not
  claimed: every number is a lower bound of the true worst case, found by a search.

Every evaluated population is a chunk of one :class:`rmfac.checkpoint.ChunkSequence` (``checkpoint``,
``resume``), so an interrupted design resumes where it stopped, with the result of an uninterrupted one.

Examples
--------
>>> import rmfac
>>> from rmfac.analysis.attack.budget import AttackBudget, DosBudget
>>> from rmfac.analysis.robust.search import design
>>> sc = rmfac.paper_scenario("leader-follower", steps=80)
>>> res = design(sc, AttackBudget(dos=DosBudget(kappa=1, xi0=10), fdi_amplitude=0.2), gains=["eta", "mu"],
...              evaluations=300, inner_evaluations=64, verify_evaluations=64)
>>> sorted(res.gains), res.scenario.controller.eta == res.gains["eta"]
(['eta', 'mu'], True)
>>> res.verification["evaluations"], res.baseline["verification"]["evaluations"]
(64, 64)
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from rmfac.analysis.attack.budget import AttackBudget
from rmfac.analysis.attack.evaluate import Evaluator, check_objective, chunk_sequence, evaluate_attacks
from rmfac.analysis.attack.search import SETTINGS, AttackResult, AttackSearch, IpopCMA, optimize
from rmfac.analysis.attack.study import Stages
from rmfac.analysis.robust.box import WITHIN, GainBox, scheme_gains
from rmfac.analysis.robust.loop import minmax, rank_key, worst_of
from rmfac.analysis.serialize import to_json

from rmfac._checks import check_count, check_flag, check_real
from rmfac.checkpoint import check_sendable
from rmfac.errors import GainRangeWarning
from rmfac.model import gains as gains_mod
from rmfac.model.scenario import Scenario

__all__ = ["design", "DesignResult", "ScenarioAttack", "current_gains", "default_gains"]

#: the settings of the attack searches that a design passes on (the parameterisation and CMA-ES's step)
SEARCH_SETTINGS = ("intervals", "pieces", "breaks", "lead", "sigma0", "cma_options")
#: the verification searches' seed is the design's seed plus this
VERIFY_SEED = 1000
#: the efforts of the design's fresh attack searches, in multiples of ``inner_evaluations``: when two in a
#: row no longer raise the worst case, the next level; the loop stops when the last level stalls
LEVELS = (1, 2, 4)
#: the default share by which the designed gains may be worse than the scenario's own under its own attack
OWN_SLACK = 0.1
#: the default number of design loops (each with a third of the evaluations, the archive shared)
RESTARTS = 3
#: the default effort of the verification searches and of the selection searches: that of a default
#: attack search (``rmfac attack``), so that the search a user runs next on the design starts from no
#: weaker a position than the design's own verification
VERIFY_EVALUATIONS = SETTINGS["evaluations"]
#: the refinement loop's CMA-ES step is the loops' ``sigma0`` divided by this
REFINE_STEP = 4


@dataclass(frozen=True)
class ScenarioAttack:
    """A scenario's own attack as an archive entry of the design: its DoS schedule as a per-variant
    override, its FDI kept as the scenario's (``eval_fdi()`` is None).

    Parameters
    ----------
    dos : DosSchedule
        The scenario's DoS schedule (``Scenario.dos``).
    fdi : FDI
        The scenario's FDI model (``Scenario.fdi``; read by the reports, not handed to the engine).

    Examples
    --------
    >>> import rmfac
    >>> a = ScenarioAttack.of(rmfac.paper_scenario("leader-follower", steps=50))
    >>> type(a.dos_schedule()).__name__, a.eval_fdi() is None, a.fdi.describe()["model"]
    ('DosSchedule', True, 'paper')
    """

    dos: object
    fdi: object

    @classmethod
    def of(cls, scenario):
        """The attack of a scenario.

        Parameters
        ----------
        scenario : rmfac.Scenario

        Returns
        -------
        ScenarioAttack

        Examples
        --------
        >>> import rmfac
        >>> sc = rmfac.paper_scenario("leaderless", steps=20)
        >>> ScenarioAttack.of(sc).dos is sc.dos
        True
        """
        return cls(scenario.dos, scenario.fdi)

    def dos_schedule(self):
        """The DoS schedule, as the engine's per-variant override takes it.

        Returns
        -------
        DosSchedule

        Examples
        --------
        >>> import rmfac
        >>> sc = rmfac.paper_scenario("leaderless", steps=20)
        >>> ScenarioAttack.of(sc).dos_schedule() is sc.dos
        True
        """
        return self.dos

    def eval_fdi(self):
        """None: the scenario's own FDI (which may read y, so it is not handed over as a per-variant
        override: :func:`~rmfac.analysis.attack.evaluate.evaluate_attacks` runs it in a call of its own).

        Examples
        --------
        >>> import rmfac
        >>> print(ScenarioAttack.of(rmfac.paper_scenario("leaderless", steps=20)).eval_fdi())
        None
        """
        return None

    def __repr__(self):
        return "ScenarioAttack(the scenario's own attack)"


def current_gains(scenario, names) -> dict:
    """The scenario's values of the gains ``names`` (registry names).

    Parameters
    ----------
    scenario : rmfac.Scenario
    names : sequence of str

    Returns
    -------
    dict
        name -> float (a vector ``eta`` of equal entries as one number).

    Raises
    ------
    ValueError
        ``eta`` with different entries per lag, or ``du_limit`` per input component (the design
        searches one common value).

    Examples
    --------
    >>> import rmfac
    >>> current_gains(rmfac.paper_scenario("leaderless", steps=10), ["eta", "lambda", "l3"])
    {'eta': 0.1, 'lambda': 1.0, 'l3': 1.9}
    """
    c = scenario.controller
    out = {}
    for name in names:
        if name in gains_mod.OBSERVER:
            l = gains_mod.PAPER_L if c.l is None else c.l  # noqa: E741
            out[name] = float(np.asarray(l, dtype=float)[gains_mod.OBSERVER.index(name)])
        else:
            v = np.asarray(c.eta_vector() if name == "eta" else getattr(c, gains_mod.GAINS[name].field),
                           dtype=float).ravel()
            if np.any(v != v[0]):
                per = "lag" if name == "eta" else "input component"
                raise ValueError(f"gains: the scenario's {name} has one value per {per} ({v.tolist()}); the design "
                                 f"searches one common {name}: leave {name} out of the gains, or give equal values")
            out[name] = float(v[0])
    return out


def default_gains(scheme, within="accepted") -> tuple:
    """The gains a design searches by default: :func:`rmfac.analysis.scheme_gains` without those
    that cannot be searched ``within`` (the remedies, whose theorem interval is one value).

    Parameters
    ----------
    scheme : str
        ``"resilient"``, ``"dos-compensation"`` or ``"mfac"``.
    within : {"accepted", "theorem"}
        The registry's interval of the box.

    Returns
    -------
    tuple of str
        Registry names, in the registry's order.

    Examples
    --------
    >>> default_gains("mfac")[:4], "hold_decay" in default_gains("resilient", within="theorem")
    (('eta', 'rho', 'lambda', 'mu'), False)
    """
    out = []
    for name in scheme_gains(scheme):
        try:
            GainBox([name], within)
        except ValueError:
            continue
        out.append(name)
    return tuple(out)


# ============================================================================ the result

@dataclass
class DesignResult:
    """The outcome of :func:`design` (which builds it; the parameters are its attributes).

    Parameters
    ----------
    gains : dict
        The chosen gains (registry name -> value).
    scenario : rmfac.Scenario
        The scenario with the chosen gains (its own attack kept): the designed scenario.
    worst : AttackResult
        The worst attack found on the chosen gains by the verification search (replayable:
        ``worst.scenario``, ``worst.toml``).
    design_value : float
        The chosen gains' worst value over the design's archive (found while designing).
    verification : dict
        ``best_value``, ``evaluations`` and ``seed`` of the fresh search on the chosen gains.
    baseline : dict
        The scenario's own gains: ``gains``, ``design_value`` (their worst value over the final archive),
        ``verification`` (as above, same seed), ``nominal``, ``own`` and ``result`` (its AttackResult).
    nominal, own : float
        The chosen gains' value without attack and under the scenario's own attack.
    tradeoff : list of dict
        Every gain candidate evaluated: ``gains``, ``worst`` (over the archive of its time), ``nominal``,
        ``own``, ``within`` (``own`` within the limit of ``own_slack``), ``restart`` (the design loop),
        ``round``, ``evaluations``.
    certificate : dict
        ``verdict`` of :func:`rmfac.analysis.certify` on the designed scenario (None for a scheme without
        observers, with ``note``) and ``outside_theorem`` (the gains outside the theorem's intervals, as
        ``name = value (theorem: interval)``).
    box : dict
        The search box (:meth:`GainBox.describe`) and ``within``.
    rounds, history : list
        The fresh searches of the design and the incumbent's worst case vs evaluations
        (:class:`rmfac.analysis.MinMaxRun`).
    budget : AttackBudget
    objective : str
    settings : dict
        The design's settings, evaluations spent, why it stopped, wall times.

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis.attack.budget import AttackBudget
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> r = design(sc, AttackBudget(fdi_amplitude=0.1), gains=["eta"], evaluations=40, inner_evaluations=8,
    ...            verify_evaluations=8)
    >>> type(r).__name__, list(r.gains), r.worst.scenario.controller.eta == r.gains["eta"]
    ('DesignResult', ['eta'], True)
    """

    gains: dict
    scenario: Scenario
    worst: AttackResult
    design_value: float
    verification: dict
    baseline: dict
    nominal: float
    own: float
    tradeoff: list
    certificate: dict
    box: dict
    rounds: list
    history: list
    budget: AttackBudget
    objective: str
    settings: dict = field(default_factory=dict)

    @property
    def worst_value(self) -> float:
        """The chosen gains' worst value found: the larger of the design's and the verification's.

        Examples
        --------
        >>> import rmfac
        >>> from rmfac.analysis.attack.budget import AttackBudget
        >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
        >>> r = design(sc, AttackBudget(fdi_amplitude=0.1), gains=["eta"], evaluations=40, inner_evaluations=8,
        ...            verify_evaluations=8)
        >>> r.worst_value == max(r.design_value, r.verification["best_value"])
        True
        """
        return max(self.design_value, self.verification["best_value"])

    def summary(self, inf_text=False) -> dict:
        """A JSON-able summary (the content of ``result.json`` without the trade-off points).

        Parameters
        ----------
        inf_text : bool
            Infinities as the strings "inf" / "-inf" (default None), as :func:`rmfac.analysis.serialize.to_json`.

        Returns
        -------
        dict
            Plain numbers, strings, lists and dicts (no trade-off points, no AttackResult).

        Examples
        --------
        >>> import rmfac
        >>> from rmfac.analysis.attack.budget import AttackBudget
        >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
        >>> r = design(sc, AttackBudget(fdi_amplitude=0.1), gains=["eta"], evaluations=60, inner_evaluations=16,
        ...            verify_evaluations=16)
        >>> s = r.summary()
        >>> sorted(s["verification"]), sorted(s["baseline"]["verification"])
        (['best_value', 'evaluations', 'seed'], ['best_value', 'evaluations', 'seed'])
        """
        base = {k: v for k, v in self.baseline.items() if k != "result"}
        return to_json({"objective": self.objective, "gains": self.gains, "design_value": self.design_value,
                        "worst_value": self.worst_value, "verification": self.verification, "nominal": self.nominal,
                        "own": self.own, "baseline": base, "certificate": self.certificate, "box": self.box,
                        "budget": self.budget.describe(), "rounds": self.rounds, "settings": self.settings},
                       inf_text=inf_text)


# ============================================================================ the rmfac side of the loop

class _FixedGains:
    """The evaluator of an attack search on one gain point (the design's evaluator, gains added)."""

    def __init__(self, evaluator, gains):
        self.evaluator, self.gains = evaluator, gains

    def submit(self, attacks):
        attacks = list(attacks)
        return self.evaluator.submit(attacks, {k: np.full(len(attacks), v) for k, v in self.gains.items()})

    def collect(self, handle):
        return self.evaluator.collect(handle)


def _quiet(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` without RuntimeWarnings, nor GainRangeWarnings: gains outside the theorem's
    intervals are what a design may choose, and its certificate names them."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", GainRangeWarning)
        return fn(*args, **kwargs)


def _certificate(sc, names, budget):
    """certify's verdict on the designed scenario and the gains outside the theorem's intervals."""
    vals = current_gains(sc, [n for n in dict.fromkeys(list(names) + list(scheme_gains(sc.controller.scheme)))])
    outside = [f"{n} = {v:g} (theorem: {gains_mod.interval_text(gains_mod.GAINS[n].theorem)})"
               for n, v in vals.items() if not gains_mod.inside(v, gains_mod.GAINS[n].theorem)]
    out = {"verdict": None, "outside_theorem": outside, "note": ""}
    if sc.controller.scheme != "resilient":
        out["note"] = f"not certified: certify needs the resilient scheme (the observers), not {sc.controller.scheme}"
        return out
    from rmfac.analysis.certificates import certify

    from rmfac.sim.engines import simulate

    g = budget.dos[0] if budget.dos else None
    tau_d = g.tau_d if g is not None and g.kappa is not None else 100.0
    t_a = g.t_a if g is not None and g.xi0 is not None else 10.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cert = certify(simulate(sc, engine="batch"), tau_d=tau_d, t_a=t_a)
    out["verdict"] = cert.verdict
    out["note"] = f"rmfac certify of design.toml (its own attack; tau_D = {tau_d:g}, T_a = {t_a:g})"
    return out


def efforts(evaluations, restarts=RESTARTS, refine=True, select_evaluations=None, verify_evaluations=None) -> dict:
    """The simulations a :func:`design` may spend, by part (the arguments as :func:`design` takes them,
    already checked).

    Parameters
    ----------
    evaluations : int
        The design loops' simulations in all.
    restarts : int
    refine : bool
    select_evaluations, verify_evaluations : int, optional
        None: the defaults of :func:`design`.

    Returns
    -------
    dict
        ``loops`` (design loops, the refinement included), ``select`` (attacks per selection search; 0
        for a single loop, which has none), ``verify`` (attacks per verification search) and ``total``
        (at most: the loops, one selection search per loop and the two verification searches).

    Examples
    --------
    >>> efforts(80000)
    {'loops': 4, 'select': 20000, 'verify': 20000, 'total': 200000}
    >>> efforts(300, restarts=1, refine=False, verify_evaluations=50)
    {'loops': 1, 'select': 0, 'verify': 50, 'total': 400}
    """
    verify = VERIFY_EVALUATIONS if verify_evaluations is None else verify_evaluations
    loops = restarts + (1 if refine else 0)
    select = 0 if loops == 1 else verify if select_evaluations is None else select_evaluations
    return {"loops": loops, "select": select, "verify": verify, "total": evaluations + loops * select + 2 * verify}


def design(scenario, budget, gains=None, objective="tail_max_xi", within="accepted", evaluations=80000,
           inner_evaluations=1000, verify_evaluations=None, seed=0, *, restarts=RESTARTS, refine=True,
           select_evaluations=None,
           own_slack=OWN_SLACK, generations=4,
           population=None, sigma0=0.2, patience=2, tol=0.01, search=None, executor=None, tasks=None,
           chunk_size=None, progress=None, checkpoint=None, resume=False) -> DesignResult:
    """Gains that keep ``objective`` small under every attack of ``budget``: a min-max search.

    Minimises over the gains g in the box the worst value W(g) = max over attacks a in the budget of
    J(g, a), J the objective of a run (a metric of :data:`rmfac.sim.batch.METRICS`, on the true
    signals; a diverged run counts +inf). W is estimated from below by attack searches (the method:
    :mod:`rmfac.analysis.robust.search` and :mod:`rmfac.analysis.robust.loop`), so the design ends with
    a fresh, independent attack search on the chosen gains and the same on the scenario's own gains.

    Parameters
    ----------
    scenario : rmfac.Scenario
        The starting point (its own gains are the baseline and the first incumbent; its own attack
        is the trade-off's reference).
    budget : AttackBudget
        What the attacker may do.
    gains : sequence of str, optional
        The gains searched (registry names; default :func:`default_gains` of the scenario's scheme:
        eta, rho, lambda, mu, l1..l8 for ``resilient``, and the remedies ``hold_decay`` and ``du_limit``
        when the registry has them). The others keep the scenario's values.
    objective : str
        Minimised in the worst case (default ``tail_max_xi``).
    within : {"accepted", "theorem"}
        The registry's interval the box lies in (:class:`~rmfac.analysis.GainBox`).
    evaluations : int
        Simulations the design loops may spend in all (attack searches and gain candidates x archive;
        default 80,000: three loops and the refinement, 20,000 each).
    inner_evaluations : int
        Candidate attacks per fresh search of the loop, at first: x2, then x4
        (:data:`~rmfac.analysis.robust.search.LEVELS`) when two searches in a row no longer raise the
        worst case.
    verify_evaluations : int, optional
        Candidate attacks of each verification search (default
        :data:`~rmfac.analysis.robust.search.VERIFY_EVALUATIONS`, 20,000: the effort of a default attack
        search, so that the design reports what such a search finds).
    seed : int
        Seeds CMA-ES on the gains (restart j: seed + j; the r-th attack search of the design, counted over
        the restarts: seed + 1 + r; the verification searches: seed + 1000).
    restarts : int >= 1
        Design loops, one after the other, each with ``evaluations / restarts`` simulations, its own seed
        and the archive the loops before it grew (the later ones begin with CMA-ES generations: the
        attacks found on the scenario's gains are in the archive). Each loop's incumbent then gets a
        selection search of ``select_evaluations`` attacks, whose attacks join the archive, and the
        design chooses the incumbent with the lowest worst case over the whole archive (within the limit
        of ``own_slack``). Default :data:`~rmfac.analysis.robust.search.RESTARTS` (3).
    refine : bool
        After the selection, one more loop (a share of ``evaluations`` like the others) from the chosen
        incumbent with the step ``sigma0`` / :data:`~rmfac.analysis.robust.search.REFINE_STEP`, on the
        whole archive; its incumbent gets a selection search too, and the choice is made again over all
        the loops' incumbents against the final archive (default True). With ``restarts`` = 1 and
        ``refine`` False: one loop, no selection search.
    select_evaluations : int, optional
        Candidate attacks of each selection search (default ``verify_evaluations``; only with
        ``restarts`` > 1).
    own_slack : float >= 0 or inf
        The price the design may pay in the scenario's own run: the chosen gains' value under the
        scenario's own attack (or without attack, when it has none) is at most (1 + ``own_slack``)
        times that of the scenario's own gains (default 0.1: 10 % worse; inf: no limit, the worst case
        alone). Gains over the limit rank after every gain within it (:func:`~rmfac.analysis.minmax`).
    generations, population, sigma0, patience, tol
        The loop (:func:`rmfac.analysis.minmax`): CMA-ES generations per round, candidates
        per generation, the initial step in the unit box, the stop rule.
    search : dict, optional
        Settings of the attack searches (``intervals``, ``pieces``, ``breaks``, ``lead``, ``sigma0``,
        ``cma_options`` of :class:`~rmfac.analysis.attack.search.AttackSearch`).
    executor, tasks, chunk_size
        As for :meth:`AttackSearch.run` (the result does not depend on them).
    progress : callable(done, total), optional
        Simulations done, of an upper bound (``evaluations`` + 2 x ``verify_evaluations`` + the
        replays); called with (total, total) at the end.
    checkpoint : str or path-like, optional
        A folder where every evaluated population is saved; it must not exist unless ``resume``.
    resume : bool
        Continue from ``checkpoint`` (made with the same arguments).

    Returns
    -------
    DesignResult

    Raises
    ------
    TypeError
        ``scenario`` or ``budget`` of the wrong type.
    ValueError
        An unknown gain or objective, a count out of range, a budget that allows no attack.

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis.attack.budget import AttackBudget
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> r = design(sc, AttackBudget(fdi_amplitude=0.1), gains=["eta", "rho"], evaluations=80, inner_evaluations=16,
    ...            verify_evaluations=16)
    >>> r.design_value <= r.baseline["design_value"], r.verification["seed"]
    (True, 1000)
    >>> design(sc, AttackBudget(fdi_amplitude=0.1), gains=["zeta"])
    Traceback (most recent call last):
    ...
    ValueError: gains: 'zeta' is not a gain the design can search (expected some of ['eta', 'rho', ...])
    """
    t0 = time.perf_counter()
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario: got {type(scenario).__name__}, expected an rmfac.Scenario")
    if not isinstance(budget, AttackBudget):
        raise TypeError(f"budget: got {type(budget).__name__}, expected an AttackBudget")
    objective = check_objective(objective)
    if within not in WITHIN:
        raise ValueError(f"within: got {within!r}, expected 'accepted' or 'theorem'")
    names = default_gains(scenario.controller.scheme, within) if gains is None else \
        ([gains] if isinstance(gains, str) else list(gains))
    box = GainBox(names, within)
    evaluations = check_count(evaluations, "evaluations", 1)
    inner = check_count(inner_evaluations, "inner_evaluations", 1)
    if verify_evaluations is not None:
        verify_evaluations = check_count(verify_evaluations, "verify_evaluations", 1)
    seed = check_count(seed, "seed", 0)
    restarts = check_count(restarts, "restarts", 1)
    refine = check_flag(refine, "refine")
    if restarts + refine > evaluations:
        raise ValueError(f"restarts: got {restarts}{' and a refinement' if refine else ''}, expected at most "
                         f"evaluations = {evaluations} loops (each loop needs simulations of its own)")
    if restarts + refine > 1 and select_evaluations is not None:
        select_evaluations = check_count(select_evaluations, "select_evaluations", 1)
    effort = efforts(evaluations, restarts, refine, select_evaluations, verify_evaluations)
    loops, select, verify, total = effort["loops"], effort["select"], effort["verify"], effort["total"]
    generations = check_count(generations, "generations", 1)
    population = None if population is None else check_count(population, "population", 2)
    sigma0 = check_real(sigma0, "sigma0", 0, lo_open=True)
    patience = check_count(patience, "patience", 1)
    tol = check_real(tol, "tol", 0)
    own_slack = check_real(own_slack, "own_slack", 0, inf=True)
    search = dict(search or {})
    for k in search:
        if k not in SEARCH_SETTINGS:
            raise ValueError(f"search: {k!r} is not a setting the design passes on (expected some of "
                             f"{list(SEARCH_SETTINGS)})")
    kw = {k: v for k, v in search.items()}
    attack_search = AttackSearch(budget, objective=objective, evaluations=verify, seed=seed + VERIFY_SEED,
                                 compare=False, tasks=tasks, chunk_size=chunk_size, **kw)
    space = attack_search.space(scenario)
    if space.dim == 0:
        raise ValueError("budget: allows no attack on the scenario (no jammed interval fits its DoS bounds and its "
                         "FDI bound is 0); expected a budget with some attack")
    base_gains = current_gains(scenario, box.names)
    check_sendable(executor, evaluate_attacks, (scenario, [], chunk_size))     # before anything is written
    chunks = chunk_sequence(checkpoint, resume, "design", lambda: {
        "scenario": scenario.to_dict(), "budget": to_json(budget.describe()), "objective": objective,
        "box": box.describe(), "within": within, "evaluations": evaluations, "inner_evaluations": inner,
        "verify_evaluations": verify, "seed": seed, "generations": generations, "population": population,
        "sigma0": sigma0, "patience": patience, "tol": tol, "own_slack": to_json(own_slack),
        "search": to_json(search), "restarts": restarts, "refine": refine, "select_evaluations": select}, total + 16)
    stages = Stages(progress, total)
    if progress is not None:
        progress(0, total)
    loop_sims = evaluations + loops * select
    ev = Evaluator(scenario, objective, executor, tasks, chunk_size, stages.stage(loop_sims), loop_sims, chunks)

    own_in = _quiet(budget.check_scenario, scenario)["ok"]
    archive, counted = [space.empty(), ScenarioAttack.of(scenario)], [True, bool(own_in)]

    # the first incumbent: the scenario's own gains on the box (du_limit = inf on its upper end), those exact
    # values wherever the loop hands back its point (the unit box's round trip may move a last bit)
    x0 = box.unit(base_gains)
    start = np.array([min(max(base_gains[n], box.bounds(n)[0]), box.bounds(n)[1]) for n in box.names])

    def gains_matrix(U):
        U = np.asarray(U, dtype=float).reshape(-1, box.dim)
        G = box.matrix(U)
        G[np.all(U == x0, axis=1)] = start
        return G

    def gains_of(u):
        return dict(zip(box.names, gains_matrix(u)[0].tolist()))

    def evaluate(U, attacks):
        G = gains_matrix(U)
        k, a = len(G), len(attacks)
        pairs = [att for _ in range(k) for att in attacks]
        g = {n: np.repeat(G[:, j], a) for j, n in enumerate(box.names)}
        _, s = ev(pairs, g)
        return s.reshape(k, a)

    sig = search.get("sigma0", SETTINGS["sigma0"])
    lam = max(32, 4 + int(3 * math.log(max(space.dim, 2))))

    searches = [0]      # attack searches so far (over the restarts): each gets a seed of its own

    def fresh(u, arch, row, rnd, size):
        x0 = space.center()
        if rnd % 2 == 1:          # odd rounds: from the archive attack hardest on the incumbent
            found = [(v, j) for j, (v, a) in enumerate(zip(row, arch)) if hasattr(a, "intervals")]
            if found:
                x0 = space.encode(arch[max(found)[1]])
        es = IpopCMA(x0, sig, lam, seed + 1 + searches[0], search.get("cma_options"))
        searches[0] += 1
        best = optimize(es, space, budget, _FixedGains(ev, gains_of(u)), size)
        return best.attack, best.value, best.history[-1][0]

    limit = None if math.isinf(own_slack) else (1, own_slack)
    runs, spent, rounds, history, candidates = [], 0, [], [], []

    def loop(j, start, step, lim):
        """Design loop j from the point ``start`` on the archive so far (its records in the design's)."""
        nonlocal archive, counted, spent
        share = evaluations // loops + (1 if j < evaluations % loops else 0)
        run = minmax(evaluate, fresh, start, archive, counted, evaluations=share, inner=inner, levels=LEVELS,
                     generations=generations, population=population, sigma0=step, seed=seed + j,
                     patience=patience, tol=tol, limit=lim, first_search=j == 0)
        archive, counted = run.archive, run.counted
        rounds.extend({**r, "evaluations": spent + r["evaluations"], "restart": j} for r in run.rounds)
        history.extend((spent + e, v) for e, v in run.history)
        candidates.extend({**c, "evaluations": spent + c["evaluations"], "restart": j} for c in run.candidates)
        spent += run.evaluations
        runs.append(run)

    def select_search(j):
        """The selection search on loop j's incumbent: its attack joins the archive."""
        nonlocal spent
        r = runs[j]
        attack, value, cost = fresh(r.incumbent, archive, r.row, 0, select)
        spent += int(cost)
        archive.append(attack)
        counted.append(True)
        picks.append({"restart": j, "seed": seed + j, "loop_worst": r.worst, "selection_value": float(value),
                      "refined": j == restarts})

    def rank():
        """Every loop's incumbent against the whole archive: the index of the lowest worst case within the
        limit, and the rows."""
        nonlocal spent
        F = evaluate(np.array([r.incumbent for r in runs]), archive)
        spent += F.size
        keys = [rank_key(f, counted, None if limit is None else 1, runs[0].bound) for f in F]
        return min(range(len(runs)), key=keys.__getitem__), F, keys

    picks = []
    for j in range(restarts):
        loop(j, x0, sigma0, limit)
    chosen_run = runs[0]
    if loops > 1:
        # the selection: a fresh search on each loop's incumbent (its attack joins the archive), then every
        # incumbent against the whole archive; the lowest worst case within the limit is chosen
        for j in range(restarts):
            select_search(j)
        if refine:
            # the refinement: one more loop from the chosen incumbent with a smaller step, its limit that of the
            # scenario's own gains, and its incumbent's selection search
            best, _, _ = rank()
            ref = None if limit is None else (1, own_slack, runs[0].candidates[0]["row"][1])
            loop(restarts, runs[best].incumbent, sigma0 / REFINE_STEP, ref)
            select_search(restarts)
        best, F, keys = rank()
        for j in range(len(F)):
            picks[j].update(worst=worst_of(F[j], counted), within=keys[j][0] == 0, chosen=j == best,
                            gains=gains_of(runs[j].incumbent))
        chosen_run = runs[best]
        chosen_run.row, chosen_run.worst = F[best], worst_of(F[best], counted)
        history.append((spent, chosen_run.worst))
    run = chosen_run
    chosen = gains_of(run.incumbent)
    designed = _quiet(scenario.with_gains, chosen)
    # the baseline (the scenario's own gains, as they are) over the final archive
    _, base_row = ev(archive, {n: np.full(len(archive), v) for n, v in base_gains.items()})
    base_design = worst_of(base_row, counted)
    t_loop = time.perf_counter() - t0
    # the verification: a fresh, independent search (another seed, more evaluations) on each
    ver = _quiet(attack_search.run, designed, executor, stages.stage(verify), chunks)
    base_ver = attack_search.run(scenario, executor, stages.stage(verify), chunks)
    stages.finish()
    tradeoff = [{"gains": gains_of(c["u"]), "worst": c["worst"], "nominal": c["row"][0], "own": c["row"][1],
                 "within": c["within"], "restart": c["restart"], "round": c["round"], "evaluations": c["evaluations"]}
                for c in candidates]
    cert = _certificate(designed, box.names, budget)
    from rmfac import __version__

    vrec = lambda r: {"best_value": r.best_value, "evaluations": r.settings["runs"][r.settings["optimizer"]][  # noqa: E731
        "evaluations"], "seed": r.settings["seed"]}
    settings = {"gains": list(box.names), "within": within, "evaluations": evaluations, "inner_evaluations": inner,
                "verify_evaluations": verify, "seed": seed, "generations": generations,
                "population": population or max(8, 4 + int(3 * math.log(max(box.dim, 2)))), "sigma0": sigma0,
                "patience": patience, "tol": tol, "own_slack": own_slack, "own_limit": run.bound,
                "search": to_json(search), "spent": spent, "restarts": restarts, "refine": refine,
                "select_evaluations": select,
                "selection": picks, "stopped": ", ".join(r.stopped for r in runs), "archive": len(archive),
                "own_attack_counted": bool(own_in),
                "attack_space": space.describe(), "elapsed_design_s": t_loop,
                "elapsed_s": time.perf_counter() - t0, "version": __version__,
                "executor": None if executor is None else type(executor).__name__}
    return DesignResult(
        gains=chosen, scenario=designed, worst=ver, design_value=run.worst, verification=vrec(ver),
        baseline={"gains": base_gains, "design_value": base_design, "verification": vrec(base_ver),
                  "nominal": float(base_row[0]), "own": float(base_row[1]), "result": base_ver},
        nominal=float(run.row[0]), own=float(run.row[1]), tradeoff=tradeoff, certificate=cert,
        box={"within": within, "gains": box.describe()}, rounds=rounds,
        history=[(int(e), float(v)) for e, v in history], budget=budget, objective=objective, settings=settings)
