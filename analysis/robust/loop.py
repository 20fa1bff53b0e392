"""The min-max loop of the design: CMA-ES over the gains against a growing archive of hard attacks.

The problem is ``minimise over u in [0, 1]^d: W(u) = max over attacks a of J(u, a)``. W can only be
estimated from below, by searching attacks; the loop of :func:`minmax` keeps that estimate honest
for the point it would choose:

1. the **archive** holds attacks; a gain candidate's value is its worst value over the archive, every
   candidate of a CMA-ES population evaluated against the whole archive in one call of ``evaluate``
   (candidates x attacks). Some archive columns are references (the scenario's own attack when it is
   outside the budget): evaluated, not counted in the worst case;
2. the **incumbent** is the candidate with the lowest worst case over the archive at the time it was
   evaluated against all of it; when the archive grows, the incumbent's value on the new attack is
   known (the search that found it ran on the incumbent), so its worst case is always over the
   whole archive;
3. each **round** begins with a fresh attack search on the incumbent (``search``). An attack that beats
   the archive on the incumbent joins it; then ``generations`` CMA-ES generations run on the gains.
   When ``patience`` fresh searches in a row have not raised the incumbent's worst case by more
   than the share ``tol``, the searches get more effort (the next of ``levels`` times ``inner``
   evaluations); at the last level the loop stops. It also stops when the next step would pass
   ``evaluations``;
4. with a **limit** ``(column, slack)``, a candidate is *within the limit* when its value against the
   archive attack ``column`` is at most (1 + slack) times the first incumbent's: the design keeps the
   behaviour under the scenario's own attack (or without attack) close to that of the scenario's own
   gains. Candidates within the limit rank first, by their worst case; the others after them, by how
   far they exceed the limit (a constrained CMA-ES by ranking; the first incumbent is within it).

This is the shape of the worst-case ranking approximation of Miyagi, Fukuchi, Sakuma and Akimoto
(CMA-ES with a set of worst-case scenarios kept from one generation to the next, GECCO 2022) and of
Akimoto's adversarial CMA-ES, simplified for an expensive inner problem: the inner maximisation is a
full attack search run once per round on the incumbent only, and the attacks it finds are kept for
every later candidate. CMA-ES is :class:`rmfac.analysis.attack.search.IpopCMA` (the attack search's
optimiser; the same ask/tell interface).

Examples
--------
A saddle: J(x, y) = (x - 0.3)^2 - (y - 0.7)^2 on [0, 1]^2; the inner search returns the exact maximiser
y = 0.7 (one evaluation), so the design converges to x = 0.3, W = 0:

>>> import numpy as np
>>> J = lambda X, Y: (np.asarray(X)[:, :1] - 0.3) ** 2 - (np.asarray(Y)[None, :] - 0.7) ** 2
>>> res = minmax(lambda U, A: J(U, A), lambda u, arch, row, r, size: (0.7, float(J([u], [0.7])[0, 0]), 1),
...              [0.9], archive=[0.0], evaluations=2000, seed=1)
>>> bool(abs(res.incumbent[0] - 0.3) < 0.02), bool(res.worst < 1e-3), res.stopped
(True, True, 'stalled')
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["minmax", "MinMaxRun"]

_BIG = 1e12  # stands for +inf in the values handed to CMA-ES


@dataclass
class MinMaxRun:
    """The outcome of :func:`minmax` (which builds it; the parameters are its attributes).

    Parameters
    ----------
    incumbent : ndarray (d,)
        The chosen point of the unit box (within the limit, when there is one).
    row : ndarray
        Its values against every archive attack (the archive's order).
    worst : float
        Its worst value over the counted attacks.
    archive : list
        The attacks (the initial ones first).
    counted : list of bool
        Per archive attack, whether it counts in the worst case.
    candidates : list of dict
        Every gain candidate evaluated: ``u`` (list), ``row`` (values against the archive of its time),
        ``worst``, ``within`` (the limit holds; True without a limit), ``evaluations`` (spent when it
        was evaluated) and ``round``.
    rounds : list of dict
        Per fresh attack search: ``round``, ``evaluations`` (spent after it), ``fresh_value`` (the value
        it found on the incumbent), ``before`` (the incumbent's worst case over the archive before it),
        ``size`` (the evaluations it was given), ``added`` (the attack joined the archive) and
        ``raised`` (by more than ``tol``).
    history : list of (int, float)
        (evaluations spent, the incumbent's worst case over the archive), after every step.
    evaluations : int
        Evaluations spent (the searches' and the candidates').
    stopped : str
        ``"stalled"`` (fresh searches no longer raise the worst case) or ``"evaluations"``.
    bound : float
        The limit's bound on the value against its column (inf without a limit).

    Examples
    --------
    >>> import numpy as np
    >>> run = minmax(lambda U, A: np.asarray(A, float)[None, :] * (1 + np.asarray(U)[:, :1]),
    ...              lambda u, arch, row, r, size: (2.0, 2.0 * (1 + u[0]), 1), [0.5], archive=[1.0],
    ...              evaluations=100, population=4, generations=1)
    >>> run.archive, run.stopped, len(run.rounds)
    ([1.0, 2.0], 'stalled', 3)
    """

    incumbent: np.ndarray
    row: np.ndarray
    worst: float
    archive: list
    counted: list
    candidates: list = field(default_factory=list)
    rounds: list = field(default_factory=list)
    history: list = field(default_factory=list)
    evaluations: int = 0
    stopped: str = "evaluations"
    bound: float = math.inf


def worst_of(row, counted) -> float:
    """The worst value of a row of values against the archive, over the attacks that count.

    Parameters
    ----------
    row : array_like
        Values against the archive's attacks.
    counted : sequence of bool
        Per attack, whether it counts in the worst case.

    Returns
    -------
    float
        The largest counted value (-inf when none counts).

    Examples
    --------
    >>> worst_of([1.0, 9.0, 3.0], [True, False, True]), worst_of([2.0], [False])
    (3.0, -inf)
    """
    v = np.asarray(row, dtype=float)[np.asarray(counted, dtype=bool)]
    return float(np.max(v)) if v.size else -math.inf


def rank_key(row, counted, column, bound) -> tuple:
    """The rank of a candidate, smaller first: (0, worst) within the limit, (1, excess over the bound)
    outside it.

    Parameters
    ----------
    row : array_like
        Its values against the archive's attacks.
    counted : sequence of bool
        Per attack, whether it counts in the worst case.
    column : int or None
        The archive attack of the limit (None: no limit).
    bound : float
        The limit on the value against ``column``.

    Returns
    -------
    tuple

    Examples
    --------
    >>> rank_key([1.0, 2.0], [True, False], 1, 2.5), rank_key([1.0, 3.0], [True, False], 1, 2.5)
    ((0, 1.0), (1, 0.5))
    """
    if column is None or row[column] <= bound:
        return (0, worst_of(row, counted))
    excess = row[column] - bound
    return (1, excess if excess == excess else math.inf)     # NaN (a run that diverged): as far as can be


def _value(key):
    """The number handed to CMA-ES (minimised; rank-based, so only the order matters): the keys' order."""
    return float(np.clip(key[1], -_BIG, _BIG)) if key[0] == 0 else 2 * _BIG + float(np.clip(key[1], 0, _BIG))


def minmax(evaluate, search, x0, archive, counted=None, *, evaluations, inner=None, levels=(1,), generations=4,
           population=None, sigma0=0.2, seed=0, patience=2, tol=0.01, limit=None, cma_options=None,
           first_search=True) -> MinMaxRun:
    """Minimise over the unit box the worst value over an archive of attacks that fresh searches grow.

    Parameters
    ----------
    evaluate : callable(U, attacks) -> ndarray (len(U), len(attacks))
        The values J (larger is worse) of each point of the unit box against each attack, in one call;
        it costs len(U) x len(attacks) evaluations.
    search : callable(u, archive, row, round, size) -> (attack, value, cost)
        A fresh attack search on the point ``u`` (``row``: its values against the archive; ``size``:
        the evaluations it may spend): the attack found, its value on ``u`` and the evaluations spent.
    x0 : array_like (d,)
        The first incumbent (the scenario's own gains) and the mean of CMA-ES.
    archive : list
        The initial attacks (at least one: the null attack).
    counted : list of bool, optional
        Which initial attacks count in the worst case (default all); found attacks always count.
    evaluations : int
        The evaluations the loop may spend (no step starts that would pass it).
    inner : int, optional
        The evaluations of a fresh search at level 1 (default: whatever remains of ``evaluations``).
    levels : sequence of int
        The efforts of the fresh searches, in multiples of ``inner``, tried in turn (default (1,)).
    generations : int
        CMA-ES generations per round.
    population : int, optional
        Candidates per generation (default max(8, 4 + 3 ln d), the CMA-ES default with a floor).
    sigma0 : float
        The initial CMA-ES step in the unit box.
    seed : int
        The seed of CMA-ES (the searches get theirs from ``round``).
    patience : int
        Stop after this many fresh searches in a row that do not raise the worst case by more than ``tol``.
    tol : float
        The relative rise that counts as raising the worst case.
    limit : (int, float) or (int, float, float), optional
        ``(column, slack)``: a candidate is within the limit when its value against the initial archive
        attack ``column`` is at most (1 + slack) |v0|, v0 the first incumbent's value (step 4 above);
        ``(column, slack, v0)`` gives v0 (a loop that starts from another point than the reference).
    cma_options : dict, optional
        Options for ``cma.CMAEvolutionStrategy`` (default: a full covariance).
    first_search : bool
        Begin with a fresh search on ``x0`` (default); False: with CMA-ES generations, when the archive
        already holds the attacks found on ``x0`` (a restart of the design with the archive of the last).

    Returns
    -------
    MinMaxRun

    Examples
    --------
    The example of the module: J(x, y) = (x - 0.3)^2 - (y - 0.7)^2.

    >>> import numpy as np
    >>> J = lambda X, Y: (np.asarray(X)[:, :1] - 0.3) ** 2 - (np.asarray(Y)[None, :] - 0.7) ** 2
    >>> best_y = lambda u, arch, row, r, size: (0.7, float(J([u], [0.7])[0, 0]), 1)
    >>> res = minmax(J, best_y, [0.9], archive=[0.0], evaluations=2000, seed=1)
    >>> res.archive[:2], res.rounds[0]["added"], [r["raised"] for r in res.rounds]
    ([0.0, 0.7], True, [True, False, False])
    """
    from rmfac.analysis.attack.search import IpopCMA

    x0 = np.clip(np.asarray(x0, dtype=float).reshape(-1), 0.0, 1.0)
    d = x0.shape[0]
    archive = list(archive)
    counted = [True] * len(archive) if counted is None else [bool(c) for c in counted]
    if not archive or len(counted) != len(archive):
        raise ValueError("archive: expected at least one initial attack (and one counted flag per attack)")
    lam = population or max(8, 4 + int(3 * math.log(max(d, 2))))
    column = None if limit is None else int(limit[0])
    if column is not None and not 0 <= column < len(archive):
        raise ValueError(f"limit: column {column} is not an initial archive attack (0 .. {len(archive) - 1})")
    bound = math.inf
    spent = 0

    def run_points(U, rnd):
        nonlocal spent
        F = np.asarray(evaluate(np.asarray(U), archive), dtype=float).reshape(len(U), len(archive))
        spent += len(U) * len(archive)
        out = []
        for u, f in zip(U, F):
            k = rank_key(f, counted, column, bound)
            out.append(k)
            run.candidates.append({"u": np.asarray(u).tolist(), "row": f.tolist(), "worst": worst_of(f, counted),
                                   "within": k[0] == 0, "evaluations": spent, "round": rnd})
        return F, out

    run = MinMaxRun(incumbent=x0, row=np.zeros(0), worst=math.inf, archive=archive, counted=counted)
    F, _ = run_points([x0], 0)
    inc, row = x0, F[0]
    if column is not None:
        bound = (1.0 + float(limit[1])) * abs(float(row[column] if len(limit) < 3 else limit[2]))
        run.candidates[0]["within"] = True
    run.history.append((spent, worst_of(row, counted)))
    opts = {"CMA_diagonal": False, **(cma_options or {})}
    es = IpopCMA(x0, sigma0, lam, seed, opts)
    levels = [int(v) for v in levels]
    if not levels or min(levels) < 1:
        raise ValueError(f"levels: got {levels}, expected at least one effort >= 1")
    stalls, rnd, level = 0, 0, 0
    while spent < evaluations:
        if rnd > 0 or first_search:
            before = worst_of(row, counted)
            left = evaluations - spent
            size = left if inner is None else min(int(inner) * levels[level], left)
            attack, value, cost = search(inc, archive, row, rnd, size)
            spent += int(cost)
            value = float(value)
            added = value > before
            raised = value > before + tol * abs(before)
            if added:
                archive.append(attack)
                counted.append(True)
                row = np.append(row, value)
            run.rounds.append({"round": rnd, "evaluations": spent, "fresh_value": value, "before": before,
                               "size": int(size), "added": bool(added), "raised": bool(raised)})
            run.history.append((spent, worst_of(row, counted)))
            stalls = 0 if raised else stalls + 1
            if stalls >= patience:
                if level == len(levels) - 1:
                    run.stopped = "stalled"
                    break
                level, stalls = level + 1, 0
        for _ in range(generations):
            if spent + lam * len(archive) > evaluations:
                break
            X = es.ask()
            if spent + len(X) * len(archive) > evaluations:     # a restart doubled the population
                break
            F, K = run_points([x[:d] for x in X], rnd)
            es.tell(X, [_value(k) for k in K])
            j = min(range(len(K)), key=K.__getitem__)
            if K[j] < rank_key(row, counted, column, bound):
                inc, row = np.asarray(X[j][:d], dtype=float), F[j]
            run.history.append((spent, worst_of(row, counted)))
        else:
            rnd += 1
            continue
        break
    run.incumbent, run.row, run.worst, run.evaluations = inc, np.asarray(row), worst_of(row, counted), spent
    run.bound = bound
    return run
