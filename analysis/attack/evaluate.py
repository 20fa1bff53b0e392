"""Evaluating candidate attacks: a population in one batched call, in-process or on an executor,
with every evaluated population saved to a checkpoint.

:func:`evaluate_attacks` runs a scenario under each candidate in one batched call (metrics only;
from arrays through :class:`~rmfac.sim.prepared.PreparedScenario`, or per-variant ``dos`` and
``fdi`` overrides of :func:`rmfac.simulate_batch`), with per-variant gains if asked; :func:`scores`
turns the metrics into the objective maximised (:data:`OBJECTIVES`, a diverged run counting +inf); an
:class:`Evaluator` splits populations over an executor, reports progress and hands populations saved
in a :class:`rmfac.checkpoint.ChunkSequence` (:func:`chunk_sequence`) back when a search is resumed.

Examples
--------
>>> import rmfac
>>> from rmfac.analysis.attack.evaluate import OBJECTIVES
>>> "tail_max_xi" in OBJECTIVES
True
"""
from __future__ import annotations

import math
import pickle
import warnings

import numpy as np
from rmfac.analysis.attack.space import Attack, population_tables

from rmfac.checkpoint import check_sendable, executor_workers
from rmfac.errors import GainRangeWarning
from rmfac.sim.batch import BOUND_METRICS, METRICS, simulate_batch
from rmfac.sim.prepared import PreparedScenario

__all__ = []

#: the metrics an attack search may maximise
OBJECTIVES = tuple(METRICS) + tuple(BOUND_METRICS)


def check_objective(objective):
    """``objective`` if it is one of :data:`OBJECTIVES`, or ValueError."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective: got {objective!r}, expected one of {list(OBJECTIVES)}")
    return objective


def evaluate_attacks(scenario, attacks, chunk_size=None, gains=None, prepared=None):
    """Metrics of ``scenario`` under each attack, with per-variant gains with ``gains``, metrics only
    (module-level, so executors can pickle it).

    ``Attack`` candidates (``AttackSpace.decode``, and others with ``delta()``) are run
    from arrays: the population's DoS flags and FDI tables built at once
    (:func:`~rmfac.analysis.attack.space.population_tables`) and run in one batched call of the
    scenario prepared once (:class:`~rmfac.sim.prepared.PreparedScenario`). The other candidates
    run through :func:`rmfac.simulate_batch` with per-variant ``dos`` and ``fdi`` overrides; those
    whose ``eval_fdi()`` is None (the scenario's own FDI, which may read y:
    :class:`rmfac.analysis.ScenarioAttack`) in a call of their own, since an FDI that reads y among
    per-variant FDI would put the whole call on the Python loop. Every metric equals, bit for bit,
    that of :func:`rmfac.simulate_batch` with the attack's ``dos_schedule()`` and ``eval_fdi()`` and
    the gains as overrides.

    Parameters
    ----------
    scenario : rmfac.Scenario
        The scenario attacked.
    attacks : sequence of Attack
        The candidates (``AttackSpace.decode``, repaired onto the budget), or objects with
        ``dos_schedule()`` and ``delta()`` (T, N, n) or ``eval_fdi()``; an ``eval_fdi()`` of None
        keeps the scenario's own FDI (:class:`rmfac.analysis.ScenarioAttack`).
    chunk_size : int, optional
        Variants per compiled chunk (:func:`rmfac.simulate_batch`).
    gains : dict, optional
        Registry name -> one value per attack (gain overrides of :func:`rmfac.simulate_batch`; the
        min-max design evaluates gain candidates x attacks in one call).
    prepared : rmfac.sim.prepared.PreparedScenario, optional
        ``scenario`` prepared once for many calls (made here when needed and not given).

    Returns
    -------
    dict of ndarray (len(attacks),)
        Every metric of :data:`rmfac.sim.batch.METRICS` and the bound terms.

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis.attack.budget import AttackBudget
    >>> from rmfac.analysis.attack.space import AttackSpace
    >>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    >>> sp = AttackSpace(sc, AttackBudget(fdi_amplitude=0.3), pieces=1)
    >>> m = evaluate_attacks(sc, [sp.empty(), sp.decode([1.0] * sp.dim)])
    >>> bool(m["tail_max_xi"][1] > m["tail_max_xi"][0])
    True
    >>> g = evaluate_attacks(sc, [sp.empty()] * 2, gains={"eta": [0.1, 0.05]})["tail_max_xi"]
    >>> bool(g[0] == m["tail_max_xi"][0]), bool(g[1] != g[0])
    (True, True)
    """
    attacks = list(attacks)
    if not attacks:
        return {k: np.zeros(0) for k in OBJECTIVES}
    gains = {name: np.asarray(v, dtype=float) for name, v in (gains or {}).items()}
    # three kinds of candidate: from arrays (the prepared scenario), with a per-variant FDI model, and
    # with the scenario's own FDI (a call of its own: one that reads y would put the others on the Python loop)
    kind = np.array([0 if isinstance(a, Attack) or hasattr(a, "delta") else 2 if a.eval_fdi() is None else 1
                     for a in attacks])
    out = {}
    for k in range(3):
        part = np.flatnonzero(kind == k)
        if not len(part):
            continue
        sub = [attacks[j] for j in part]
        g = {name: v[part] for name, v in gains.items()}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            if gains:    # candidates outside the theorem's intervals are the point of a design (it reports them)
                warnings.simplefilter("ignore", GainRangeWarning)
            if k == 0:
                if prepared is None:
                    prepared = PreparedScenario(scenario, chunk_size=chunk_size)
                flags, table = attack_tables(sub, prepared.shape)
                m = prepared.metrics(flags, table, g or None)
            else:
                ov = {"dos": [a.dos_schedule() for a in sub], **g}
                if k == 1:
                    ov["fdi"] = [a.eval_fdi() for a in sub]
                m = simulate_batch(scenario, overrides=ov, metrics_only=True, chunk_size=chunk_size).metrics
        for name, v in m.items():
            out.setdefault(name, np.empty(len(attacks)))[part] = np.asarray(v, dtype=float)
    return out


def attack_tables(attacks, shape):
    """(DoS flags uint8, FDI table), each (B, T, N, n), of a population: :func:`population_tables`
    for :class:`~rmfac.analysis.attack.space.Attack` candidates; for other candidates (the
    constant-bias baseline's) the flags of their ``dos_schedule()`` (once per distinct schedule)
    and their ``delta()``.

    Examples
    --------
    >>> import numpy as np
    >>> from rmfac.analysis.attack.space import Attack
    >>> a = Attack(4, 1, 1, groups=(([0], [0]),), intervals=(((1, 2),),), values=[[[0.25]]])
    >>> flags, table = attack_tables([a], (4, 1, 1))
    >>> flags.ravel().tolist(), table.ravel().tolist()
    ([1, 0, 1, 1], [0.25, 0.25, 0.25, 0.25])
    """
    if all(isinstance(a, Attack) for a in attacks):
        return population_tables(attacks)
    T, N, n = shape
    flags = np.empty((len(attacks), T, N, n), dtype=np.uint8)
    table = np.empty((len(attacks), T, N, n))
    seen = {}
    for b, a in enumerate(attacks):
        sched = a.dos_schedule()
        if id(sched) not in seen:
            seen[id(sched)] = (sched, sched.flags(T, N, n))    # the schedule kept: its id stays its own
        flags[b] = seen[id(sched)][1]
        table[b] = a.delta()
    return flags, table


def scores(metrics, objective):
    """The objective to maximise: NaN counts +inf for a diverged run (and an unsettled one for
    ``settling_step``), -inf otherwise (a copy of ``metrics[objective]``, as floats)."""
    v = np.array(metrics[objective], dtype=float)
    nan = np.isnan(v)
    worst = ~np.isnan(metrics["diverged_at"]) | (objective == "settling_step")
    v[nan & worst] = math.inf
    v[nan & ~worst] = -math.inf
    return v


class Evaluator:
    """Runs populations in-process or on an executor, counts evaluations and reports progress; with
    ``chunks`` (a :class:`rmfac.checkpoint.ChunkSequence`) every population is a chunk, saved once
    evaluated and handed back from the checkpoint when a resumed search asks for it again. ``gains``
    (registry name -> value) applies gains to every variant, as overrides; :meth:`submit` takes
    per-variant gains too (the min-max design's candidates x attacks)."""

    def __init__(self, scenario, objective, executor, tasks, chunk_size, progress, total, chunks=None, gains=None):
        self.scenario, self.objective, self.executor = scenario, objective, executor
        self.gains = dict(gains or {})
        self.tasks = tasks if tasks is not None else (1 if executor is None else 2 * executor_workers(executor))
        self.chunk_size, self.progress, self.total = chunk_size, progress, total
        self.chunks = chunks
        self.done = 0
        self._checked = False
        self._prepared = None     # the scenario prepared once, for the populations evaluated here

    def _evaluate(self, attacks, gains):
        if self._prepared is None:
            self._prepared = PreparedScenario(self.scenario, chunk_size=self.chunk_size)
        return evaluate_attacks(self.scenario, attacks, self.chunk_size, gains or None, self._prepared)

    def submit(self, attacks, gains=None):
        """Start a population (``gains``: registry name -> one value per attack, on top of the
        evaluator's own); returns a handle for :meth:`collect`."""
        attacks = list(attacks)
        g = {k: np.full(len(attacks), float(v)) for k, v in self.gains.items()}
        g.update({k: np.asarray(v, dtype=float) for k, v in (gains or {}).items()})
        j = data = None
        if self.chunks is not None:
            # what the population's numbers depend on (the attacks alone when no gain varies)
            data = pickle.dumps((attacks, sorted((k, v.tolist()) for k, v in g.items())) if g else attacks, protocol=4)
            j, saved = self.chunks.take(data, len(attacks))
            if saved is not None:
                return ("saved", saved, j, data)
        if self.executor is None or len(attacks) <= 1:
            return ("now", (attacks, g), j, data)
        parts = np.array_split(np.arange(len(attacks)), min(self.tasks, len(attacks)))
        if not self._checked:            # once: work that cannot be sent is refused before any is
            check_sendable(self.executor, evaluate_attacks, (self.scenario, attacks[:1], self.chunk_size))
            self._checked = True
        futs = [self.executor.submit(evaluate_attacks, self.scenario, [attacks[j] for j in p], self.chunk_size,
                                     {k: v[p] for k, v in g.items()} or None)
                for p in parts if len(p)]
        return ("futures", futs, j, data)

    def collect(self, handle):
        kind, obj, j, data = handle
        if kind == "saved":
            m = obj
        elif kind == "now":
            m = self._evaluate(*obj)
        else:
            parts = [f.result() for f in obj]
            m = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        if kind != "saved" and self.chunks is not None:
            self.chunks.save(j, data, m)
        n = len(m[self.objective])
        self.done += n
        if self.progress is not None:
            self.progress(self.done, self.total)
        return m, scores(m, self.objective)

    def __call__(self, attacks, gains=None):
        return self.collect(self.submit(attacks, gains))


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
