"""The attack search: an object with settings that runs an optimiser over the unit box of an
:class:`~rmfac.analysis.attack.space.AttackSpace` through one ask/tell loop.

:class:`AttackSearch` holds the settings of a search (checked once, when it is made) and
:meth:`AttackSearch.run` searches a scenario: a candidate is a vector x in the unit box, decoded
into an ``Attack`` (:mod:`rmfac.analysis.attack.space`), put onto the budget by
:func:`~rmfac.analysis.attack.budget.repair` and evaluated a population at a time by
:func:`~rmfac.analysis.attack.evaluate.evaluate_attacks` (the population decoded, repaired and
turned into DoS flags and FDI tables in arrays, then one batched run, metrics only, of the scenario
prepared once per search: :class:`rmfac.sim.prepared.PreparedScenario`). The optimisers have the ask/tell shape of
pycma's ``cma.interfaces.OOOptimizer`` (``ask() -> candidates``, ``tell(candidates, values)``,
``stop()``, ``result``): :class:`IpopCMA` (pycma's ``cma.CMAEvolutionStrategy``, separable by
default, with IPOP restarts) and :class:`RandomSearch` (the baseline); :func:`optimize` is the one
loop that asks, repairs and evaluates a population in one batched call, tells, records the history,
checkpoints and checks the deadline. The objective is any metric of
:data:`rmfac.sim.batch.METRICS` (computed on the TRUE signals), maximised; a diverged run counts as
+inf. The result holds the worst attack as a replayable :class:`rmfac.Scenario` (FDI: an FDISum of
BiasFDI pieces, DoS: DosBlock intervals), its TOML text, the budget check recomputed from the
replayed arrays (:func:`rmfac.analysis.dos_assumptions`, max |delta|) and the history of every
optimiser. :func:`worst_attack` is the one-call form.

Why a switch before an onset: a jump of the falsified measurement that is received one to a few
steps before the jamming starts keeps driving the control for the whole jammed interval (the
error grows about linearly through it); on the paper's leader-follower scenario that is worth
some 30x the worst constant bias, while the same jump at the onset itself (never received) or
50 steps before it does little.

Examples
--------
>>> import rmfac
>>> from rmfac.analysis.attack.budget import AttackBudget, DosBudget
>>> from rmfac.analysis.attack.search import AttackSearch
>>> sc = rmfac.paper_scenario("leader-follower", steps=100, attacks="none")
>>> budget = AttackBudget(dos=DosBudget(kappa=1, xi0=10), fdi_amplitude=0.2)
>>> res = AttackSearch(budget, evaluations=16, optimizer="random", compare=False).run(sc)
>>> res.budget_check["ok"], res.best_value > res.comparisons["own_value"]
(True, True)
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from rmfac.analysis.attack.budget import AttackBudget, repair_all
from rmfac.analysis.attack.evaluate import Evaluator, check_objective, chunk_sequence, evaluate_attacks, scores
from rmfac.analysis.attack.space import Attack, AttackSpace, check_layout
from rmfac.analysis.serialize import to_json, to_toml

from rmfac._checks import check_count, check_real
from rmfac.checkpoint import check_sendable
from rmfac.model.scenario import Scenario
from rmfac.sim.batch import simulate_batch

__all__ = ["AttackSearch", "AttackResult", "worst_attack"]

#: the optimisers of a search: name -> the name in the text of a report
OPTIMIZERS = {"cmaes": "CMA-ES", "random": "random search"}
_BIG = 1e12  # stands for +-inf in the values handed to CMA-ES


# ============================================================================ the optimisers (ask / tell)

class RandomSearch:
    """Uniform random search in the unit box, in the ask/tell shape of ``cma.interfaces.OOOptimizer``.

    Its asks do not depend on what it is told (:attr:`ask_ahead`): :func:`optimize` evaluates one
    population while the next is in flight on an executor.

    Parameters
    ----------
    dim : int
        The dimension d of the box [0, 1]^d.
    popsize : int
        Points per :meth:`ask` (default 256).
    seed : int
        Seeds the points (the generator of ``SeedSequence([seed, 2])``).
    maxfevals : int, optional
        Ask this many points in all (the last population is cut to it); then :meth:`stop`.

    Examples
    --------
    >>> rs = RandomSearch(3, popsize=4, seed=1, maxfevals=6)
    >>> X = rs.ask(); rs.tell(X, [float(x.sum()) for x in X])
    >>> len(X), len(rs.ask()), rs.stop()
    (4, 2, {'maxfevals': 6})
    >>> rs.result[1] == min(float(x.sum()) for x in X)
    True
    """

    #: the next ask does not wait for the last tell
    ask_ahead = True

    def __init__(self, dim, popsize=256, seed=0, maxfevals=None):
        self.dim, self.popsize, self.maxfevals = int(dim), int(popsize), maxfevals
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
        self.asked = self.countiter = 0
        self._best = (None, math.inf)

    def ask(self):
        """The next population: uniform points of the box.

        Returns
        -------
        list of ndarray (dim,)
            ``popsize`` points (fewer for the last population under ``maxfevals``).

        Examples
        --------
        >>> [x.shape for x in RandomSearch(2, popsize=3).ask()]
        [(2,), (2,), (2,)]
        """
        size = self.popsize if self.maxfevals is None else min(self.popsize, self.maxfevals - self.asked)
        self.asked += size
        return list(self.rng.random((size, self.dim)))

    def tell(self, solutions, function_values):
        """Record the values (minimised) of the points of one :meth:`ask`.

        Parameters
        ----------
        solutions : list of ndarray
            The points asked.
        function_values : list of float
            Their values (smaller is better, as in pycma).

        Examples
        --------
        >>> rs = RandomSearch(1, popsize=2)
        >>> X = rs.ask(); rs.tell(X, [2.0, 1.0])
        >>> rs.result[1], rs.countiter
        (1.0, 1)
        """
        self.countiter += 1
        if len(function_values):
            j = int(np.argmin(function_values))
            if function_values[j] < self._best[1]:
                self._best = (np.array(solutions[j]), float(function_values[j]))

    def stop(self) -> dict:
        """The termination conditions met (empty while points remain to be asked).

        Returns
        -------
        dict
            ``{"maxfevals": n}`` once ``maxfevals`` points were asked, else ``{}``.

        Examples
        --------
        >>> rs = RandomSearch(1, popsize=2, maxfevals=2)
        >>> rs.stop(), len(rs.ask()), rs.stop()
        ({}, 2, {'maxfevals': 2})
        """
        return {"maxfevals": self.maxfevals} if self.maxfevals is not None and self.asked >= self.maxfevals else {}

    @property
    def result(self):
        """(best point, its value, points asked), as pycma's ``result`` begins.

        Examples
        --------
        >>> rs = RandomSearch(2, popsize=3)
        >>> rs.result
        (None, inf, 0)
        """
        return self._best + (self.asked,)


class IpopCMA:
    """CMA-ES (pycma's ``cma.CMAEvolutionStrategy``) in the box [0, 1]^d with IPOP restarts: when a
    run stops, the next starts from a uniform point with twice the population (at most
    ``max_popsize``). The ask/tell shape of ``cma.interfaces.OOOptimizer``.

    Parameters
    ----------
    x0 : array_like (d,)
        The mean of the first run (a dummy coordinate 0.5 is added for d = 1: CMA-ES needs two).
    sigma0 : float
        Initial step size in the unit box.
    popsize : int
        The population of the first run.
    seed : int
        Seeds every draw (``randn`` and the restart points, one generator of ``SeedSequence([seed, 1])``).
    options : dict, optional
        Options for ``cma.CMAEvolutionStrategy`` (``randn`` and ``seed`` are set from ``seed``); the
        defaults are separable (``CMA_diagonal``), ``tolfun`` 1e-6 and ``tolx`` 1e-5.
    max_popsize : int
        The largest population of a restart (default 4096).

    Examples
    --------
    >>> es = IpopCMA([0.5, 0.5], 0.3, popsize=6, seed=0)
    >>> X = es.ask(); es.tell(X, [float(((x - 0.2) ** 2).sum()) for x in X])
    >>> len(X), es.restarts, es.stop()
    (6, 0, {})
    """

    #: the next ask waits for the last tell
    ask_ahead = False

    def __init__(self, x0, sigma0, popsize, seed=0, options=None, max_popsize=4096):
        x0 = np.asarray(x0, dtype=float)
        self.dim = x0.shape[0]
        self._dd = max(self.dim, 2)  # CMA-ES needs two coordinates: a dummy one for d = 1
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
        self.sigma0, self.popsize, self.options, self.max_popsize = sigma0, popsize, options, max_popsize
        self.restarts = 0
        self._best = (None, math.inf)
        self.es = self._start(np.concatenate([x0, np.full(self._dd - self.dim, 0.5)]))

    def _start(self, mean):
        import cma

        rng = self.rng
        opts = {"bounds": [0.0, 1.0], "popsize": self.popsize, "verbose": -9, "verb_log": 0, "verb_disp": 0,
                "randn": lambda *shape: rng.standard_normal(shape), "seed": np.nan, "CMA_diagonal": True,
                "tolfun": 1e-6, "tolx": 1e-5}
        opts.update({k: v for k, v in (self.options or {}).items() if k not in ("randn", "seed")})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return cma.CMAEvolutionStrategy(mean, self.sigma0, opts)

    def ask(self):
        """The next population (a stopped run is restarted first, IPOP).

        Returns
        -------
        list of ndarray (max(d, 2),)
            The candidates of the current run.

        Examples
        --------
        >>> len(IpopCMA([0.5], 0.3, popsize=4).ask()[0])      # the dummy coordinate of d = 1
        2
        """
        while self.es.stop():
            self.restarts += 1
            self.popsize = min(2 * self.popsize, self.max_popsize)  # IPOP: a larger population after each restart
            self.es = self._start(self.rng.random(self._dd))
        return self.es.ask()

    def tell(self, solutions, function_values):
        """Pass the values (minimised) of the last :meth:`ask` to the current run.

        Parameters
        ----------
        solutions : list of ndarray
            The candidates of the last ask, all of them.
        function_values : list of float
            Their values (smaller is better).

        Examples
        --------
        >>> es = IpopCMA([0.5, 0.5], 0.3, popsize=4)
        >>> X = es.ask(); es.tell(X, [1.0, 2.0, 3.0, 0.5])
        >>> es.result[1]
        0.5
        """
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.es.tell(solutions, function_values)
        j = int(np.argmin(function_values))
        if function_values[j] < self._best[1]:
            self._best = (np.array(solutions[j]), float(function_values[j]))

    def stop(self) -> dict:
        """Never stops by itself (a stopped run is restarted): the caller's evaluations and clock end it.

        Returns
        -------
        dict
            ``{}``.

        Examples
        --------
        >>> IpopCMA([0.5, 0.5], 0.3, popsize=4).stop()
        {}
        """
        return {}

    @property
    def result(self):
        """(best candidate told, its value, restarts).

        Examples
        --------
        >>> IpopCMA([0.5, 0.5], 0.3, popsize=4).result
        (None, inf, 0)
        """
        return self._best + (self.restarts,)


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


def optimize(optimizer, space, budget, evaluator, evaluations, deadline=None):
    """The one ask/tell loop of every search: ask a population, repair and evaluate it in one batched
    call, tell the values, record the best so far, until ``evaluations`` candidates or the deadline.

    An optimiser with ``ask_ahead`` (random search) has its next population in flight on the
    executor while the last one is collected; the others are told before they are asked again. A
    population cut by ``evaluations`` is evaluated but not told. Every population is a chunk of the
    evaluator's checkpoint (saved once evaluated, handed back on a resume). The first population is
    always evaluated; the deadline is checked before every later ask.

    Parameters
    ----------
    optimizer : RandomSearch, IpopCMA or alike
        ``ask() -> list of points of the box``, ``tell(points, values)`` (values minimised:
        minus the scores, clipped to +-1e12), ``stop() -> dict``; ``ask_ahead`` (default False).
    space : rmfac.analysis.attack.space.AttackSpace
        Decodes the points (their first ``space.dim`` coordinates).
    budget : rmfac.analysis.attack.budget.AttackBudget
        Every candidate is repaired onto it.
    evaluator : rmfac.analysis.attack.evaluate.Evaluator
        Runs the populations (``submit``, ``collect``).
    evaluations : int
        Candidates in all.
    deadline : float, optional
        A ``time.perf_counter()`` time after which no population is asked.

    Returns
    -------
    object
        The best so far: ``value``, ``attack``, ``metrics`` of its run and ``history`` (a list of
        (evaluations, best so far), one per population).

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis.attack.budget import AttackBudget
    >>> from rmfac.analysis.attack.evaluate import Evaluator
    >>> from rmfac.analysis.attack.space import AttackSpace
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> b = AttackBudget(fdi_amplitude=0.1)
    >>> sp = AttackSpace(sc, b, pieces=1)
    >>> ev = Evaluator(sc, "tail_max_xi", executor=None, tasks=None, chunk_size=None, progress=None, total=6)
    >>> best = optimize(RandomSearch(sp.dim, popsize=4, maxfevals=6), sp, b, ev, 6)
    >>> best.history[-1][0], best.value > 0
    (6, True)
    """
    best = _Best()
    d = space.dim
    ahead = getattr(optimizer, "ask_ahead", False)
    asked, pending = 0, []
    while True:
        new = False
        if ((ahead or not pending) and asked < evaluations and not optimizer.stop()
                and (asked == 0 or deadline is None or time.perf_counter() <= deadline)):
            X = optimizer.ask()
            take = min(len(X), evaluations - asked)
            atts = repair_all(space.decode_all(np.array([x[:d] for x in X[:take]]).reshape(take, d)), budget)
            pending.append((X, atts, evaluator.submit(atts)))
            asked += take
            new = True
        if not pending:
            break
        if ahead and new and len(pending) == 1:
            continue                     # the first population in flight: ask the next before collecting
        X, atts, handle = pending.pop(0)
        m, s = evaluator.collect(handle)
        best.update(s, atts, m, (best.history[-1][0] if best.history else 0) + len(atts))
        if len(atts) == len(X):
            optimizer.tell(X, list(-np.clip(s, -_BIG, _BIG)))
    return best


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




# ============================================================================ the search

#: the settings of an :class:`AttackSearch` and their defaults (besides the budget)
SETTINGS = {"objective": "tail_max_xi", "evaluations": 20000, "optimizer": "cmaes", "seed": 0, "intervals": None,
            "pieces": 4, "breaks": "dos", "lead": 20, "population": None, "sigma0": 0.3, "cma_options": None,
            "compare": True, "tasks": None, "chunk_size": None, "time_limit": None}


class AttackSearch:
    """The search of a budget for the attack that maximises ``objective``: its settings, checked once
    here, and ``run``, which searches a scenario.

    Parameters
    ----------
    budget : AttackBudget
        What the attacker may do.
    objective : str
        A metric of :data:`rmfac.sim.batch.METRICS` (or the bound terms), maximised; NaN from a
        diverged run counts +inf.
    evaluations : int
        Number of candidate attacks evaluated (per optimiser).
    optimizer : {"cmaes", "random"}
        CMA-ES (:class:`~rmfac.analysis.attack.search.IpopCMA`: the ``cma`` package, box [0, 1]^d, IPOP
        restarts; separable, i.e. a diagonal covariance, unless ``cma_options`` say otherwise: in the
        ~160 dimensions of the paper scenario the full covariance's eigendecompositions cost more than
        the simulations and found no worse attacks) or uniform random search
        (:class:`~rmfac.analysis.attack.search.RandomSearch`).
    seed : int
        Seeds everything (sampling, CMA-ES, restarts).
    intervals, pieces, breaks, lead
        The parameterisation (:class:`rmfac.analysis.attack.space.AttackSpace`).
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

    Raises
    ------
    TypeError
        ``budget`` of the wrong type.
    ValueError
        An unknown objective or optimiser, a count or a parameterisation setting out of range.

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis.attack.budget import AttackBudget, DosBudget
    >>> search = AttackSearch(AttackBudget(dos=DosBudget(kappa=1, xi0=5), fdi_amplitude=0.1), evaluations=8,
    ...                       optimizer="random", seed=1, compare=False)
    >>> res = search.run(rmfac.paper_scenario("leader-follower", steps=60, attacks="none"))
    >>> res.budget_check["ok"], res.best_value >= res.comparisons["clean_value"]
    (True, True)
    >>> res.settings["evaluations"], res.settings["optimizer"]
    (8, 'random')
    >>> AttackSearch(AttackBudget(), optimizer="de")
    Traceback (most recent call last):
    ...
    ValueError: optimizer: got 'de', expected 'cmaes' or 'random'
    """

    def __init__(self, budget, objective="tail_max_xi", evaluations=20000, optimizer="cmaes", seed=0, *,
                 intervals=None, pieces=4, breaks="dos", lead=20, population=None, sigma0=0.3, cma_options=None,
                 compare=True, tasks=None, chunk_size=None, time_limit=None):
        if not isinstance(budget, AttackBudget):
            raise TypeError(f"budget: got {type(budget).__name__}, expected an AttackBudget")
        self.budget = budget
        self.objective = check_objective(objective)
        self.evaluations = check_count(evaluations, "evaluations", 1)
        if optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer: got {optimizer!r}, expected {' or '.join(repr(k) for k in OPTIMIZERS)}")
        self.optimizer = optimizer
        self.seed = check_count(seed, "seed", 0)
        self.population = None if population is None else check_count(population, "population", 2)
        self.sigma0 = check_real(sigma0, "sigma0", 0, lo_open=True)
        self.time_limit = None if time_limit is None else check_real(time_limit, "time_limit", 0, lo_open=True)
        check_layout(intervals, pieces, breaks, lead)
        self.intervals, self.pieces, self.breaks, self.lead = intervals, pieces, breaks, lead
        self.cma_options, self.compare, self.tasks, self.chunk_size = cma_options, compare, tasks, chunk_size

    def __repr__(self):
        return f"AttackSearch({self.budget!r}, {', '.join(f'{k}={v!r}' for k, v in self.settings().items())})"

    def settings(self) -> dict:
        """The settings besides the budget, as keyword arguments of the constructor.

        Returns
        -------
        dict
            Every setting (the names of :data:`rmfac.analysis.attack.search.SETTINGS`), the checked values.

        Examples
        --------
        >>> s = AttackSearch(AttackBudget(fdi_amplitude=0.1), evaluations=10).settings()
        >>> s["evaluations"], s["optimizer"], len(s) == len(SETTINGS)
        (10, 'cmaes', True)
        """
        return {k: getattr(self, k) for k in SETTINGS}

    def replace(self, **changes) -> "AttackSearch":
        """A copy with some settings (or the budget) changed, checked again.

        Parameters
        ----------
        **changes
            New values of ``budget`` or of settings of the constructor.

        Returns
        -------
        AttackSearch

        Examples
        --------
        >>> a = AttackSearch(AttackBudget(fdi_amplitude=0.1), evaluations=10)
        >>> b = a.replace(compare=False, budget=AttackBudget(fdi_amplitude=0.2))
        >>> b.compare, b.evaluations, b.budget.fdi_amplitude, a.compare
        (False, 10, 0.2, True)
        """
        kw = {"budget": self.budget, **self.settings()}
        kw.update(changes)
        return AttackSearch(**kw)

    def space(self, scenario) -> AttackSpace:
        """The search space of ``scenario`` (:class:`~rmfac.analysis.attack.space.AttackSpace`).

        Parameters
        ----------
        scenario : rmfac.Scenario
            For the sizes (T, N, n).

        Returns
        -------
        AttackSpace

        Examples
        --------
        >>> import rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=100)
        >>> AttackSearch(AttackBudget(fdi_amplitude=0.5, fdi_agents=[0]), pieces=2, breaks="equal").space(sc).dim
        4
        """
        return AttackSpace(scenario, self.budget, intervals=self.intervals, pieces=self.pieces, breaks=self.breaks,
                           lead=self.lead)

    def run(self, scenario, executor=None, progress=None, checkpoint=None, resume=False) -> AttackResult:
        """Search ``scenario`` for the worst attack of the budget.

        Parameters
        ----------
        scenario : rmfac.Scenario
            Its own attack is replaced by the candidates (and evaluated once for comparison).
        executor : optional
            Anything with ``submit(fn, *args)`` returning a future (concurrent.futures executors, a
            dask ``Client``): each population is split into ``tasks`` parts evaluated there. The
            result does not depend on it.
        progress : callable(done, total), optional
            Called with the number of evaluations done (over every optimiser run).
        checkpoint : str or path-like, optional
            A folder (:class:`rmfac.checkpoint.Checkpoint`) where every evaluated population is saved;
            it must not exist unless ``resume`` (or the :class:`rmfac.checkpoint.ChunkSequence` of an
            enclosing study). Not with ``time_limit``.
        resume : bool
            Continue from ``checkpoint`` (made with the same settings): the search is replayed, the
            populations saved there are taken from it instead of being simulated, so the result is that
            of an uninterrupted search (the timings aside).

        Returns
        -------
        AttackResult
            The worst attack found, replayable, with its budget check and the comparisons.

        Raises
        ------
        TypeError
            ``scenario`` of the wrong type.
        ValueError
            ``time_limit`` with ``checkpoint``, or a parameterisation that does not fit the scenario.
        rmfac.errors.CheckpointError
            ``checkpoint`` exists without ``resume``, is missing with it, or was made with other
            settings.

        Examples
        --------
        >>> import rmfac
        >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
        >>> res = AttackSearch(AttackBudget(fdi_amplitude=0.1), evaluations=4, optimizer="random").run(sc)
        >>> sorted(res.history), res.settings["runs"]["random"]["evaluations"]
        (['random'], 4)
        """
        if not isinstance(scenario, Scenario):
            raise TypeError(f"scenario: got {type(scenario).__name__}, expected an rmfac.Scenario")
        budget, objective, evaluations, optimizer = self.budget, self.objective, self.evaluations, self.optimizer
        seed, population, sigma0, cma_options = self.seed, self.population, self.sigma0, self.cma_options
        compare, time_limit, chunk_size = self.compare, self.time_limit, self.chunk_size
        space = self.space(scenario)
        runs = [optimizer] + (["random"] if compare and optimizer == "cmaes" and space.dim else [])
        total = evaluations * len(runs) if space.dim else 1
        check_sendable(executor, evaluate_attacks, (scenario, [], chunk_size))     # before anything is written
        chunks = chunk_sequence(checkpoint, resume, "attack", lambda: {
            "scenario": scenario.to_dict(), "budget": to_json(budget.describe()), "objective": objective,
            "evaluations": evaluations, "optimizer": optimizer, "seed": seed, "population": population,
            "sigma0": sigma0, "cma_options": to_json(dict(cma_options or {})), "compare": bool(compare),
            "space": space.describe()}, total, time_limit)
        ev = Evaluator(scenario, objective, executor, self.tasks, chunk_size, progress, total, chunks)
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
                    es = IpopCMA(space.center(), sigma0, lam, seed, cma_options)
                    results[opt] = optimize(es, space, budget, ev, evaluations, deadline)
                    info[opt] = {"restarts": es.restarts, "population": lam}
                else:
                    lam = population if (population and optimizer == "random") else 256
                    rs = RandomSearch(space.dim, lam, seed, maxfevals=evaluations)
                    results[opt] = optimize(rs, space, budget, ev, evaluations, deadline)
                    info[opt] = {"populations": len(results[opt].history), "population": lam}
                elapsed[opt] = time.perf_counter() - t0
        best = results[optimizer]
        worst_sc = best.attack.to_scenario(scenario)
        # the comparisons: the scenario's own attack and no attack
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            own = simulate_batch(scenario, metrics_only=True).metrics
            clean = evaluate_attacks(scenario, [space.empty()], chunk_size)
        comparisons = {"own_value": float(scores(own, objective)[0]),
                       "clean_value": float(scores(clean, objective)[0])}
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
        check["replay_value"] = float(scores(rm, objective)[0])
        from rmfac import __version__

        settings = {"objective": objective, "evaluations": evaluations, "optimizer": optimizer, "seed": seed,
                    "sigma0": sigma0, "cma_options": to_json(dict(cma_options or {})), "budget": budget.describe(),
                    "space": space.describe(),
                    "runs": {k: {**info[k], "elapsed_s": elapsed[k], "evaluations": results[k].history[-1][0],
                                 "best_value": results[k].value} for k in results},
                    "executor": None if executor is None else type(executor).__name__, "time_limit": time_limit,
                    "elapsed_s": time.perf_counter() - t_all, "version": __version__}
        return AttackResult(best_value=best.value, scenario=worst_sc, toml=to_toml(worst_sc.to_dict()),
                            budget_check=check, history={k: r.history for k, r in results.items()},
                            settings=settings, attack=best.attack, metrics=best.metrics, comparisons=comparisons)


def worst_attack(scenario, budget, *, executor=None, progress=None, checkpoint=None, resume=False,
                 **settings) -> AttackResult:
    """Search ``budget`` for the worst attack on ``scenario``: ``AttackSearch(budget, **settings).run(...)``.

    Parameters
    ----------
    scenario : rmfac.Scenario
        Its own attack is replaced by the candidates (and evaluated once for comparison).
    budget : AttackBudget
        What the attacker may do.
    executor, progress, checkpoint, resume
        As for :meth:`AttackSearch.run`.
    **settings
        The settings of :class:`AttackSearch` (``objective``, ``evaluations``, ``optimizer``,
        ``seed``, ``population``, ``compare``, ...).

    Returns
    -------
    AttackResult
        The worst attack found, replayable, with its budget check and the comparisons.

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis.attack.budget import AttackBudget, DosBudget
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> res = worst_attack(sc, AttackBudget(dos=DosBudget(kappa=1, xi0=5), fdi_amplitude=0.1), evaluations=8,
    ...                    optimizer="random", seed=1, compare=False)
    >>> res.budget_check["ok"], res.best_value >= res.comparisons["clean_value"]
    (True, True)
    """
    return AttackSearch(budget, **settings).run(scenario, executor, progress, checkpoint, resume)


