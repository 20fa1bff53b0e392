"""Memory guards: what a run allocates, estimated before anything is allocated, and refused when it
would not fit.

:func:`trajectory_bytes` and :func:`run_bytes` estimate what a run allocates (the trajectory arrays
of ``rmfac.sim.result.PER_STEP``, and what even a metrics-only run of :func:`rmfac.simulate_batch`
keeps per step: the disturbance, the DoS flags, the compiled FDI tables). The ``check_*`` functions
compare the estimate with :func:`memory_limit` (a fraction :data:`MEMORY_FRACTION` of the machine's
memory, or ``RMFAC_MEMORY_LIMIT``) and refuse with :class:`~rmfac.errors.LimitError`, a
:class:`~rmfac.errors.ScenarioError` whose one-line message gives the estimate and the way out.

Examples
--------
>>> from rmfac import memory
>>> memory.format_bytes(memory.trajectory_bytes(steps=10_000_000, n_agents=3))
'6.4 GiB'
"""
from __future__ import annotations

import os
import re
from typing import NamedTuple

import numpy as np

from rmfac._checks import brief, check_agents, check_steps, is_integer
from rmfac.errors import LimitError, ScenarioError

__all__ = ["MEMORY_FRACTION", "CHUNK_AGENT_STEPS", "AttackMemory", "attack_memory",
           "machine_memory", "memory_limit", "format_bytes",
           "trajectory_bytes", "world_bytes", "graph_bytes", "default_chunk_size", "run_bytes", "result_file_bytes",
           "check_memory", "check_graph", "check_scenario", "check_simulate", "check_batch", "check_montecarlo",
           "check_sweep", "check_reproduce"]

#: The fraction of the machine's memory a run may take (see :func:`memory_limit`).
MEMORY_FRACTION = 0.5

def machine_memory():
    """The machine's physical memory in bytes (``SC_PHYS_PAGES * SC_PAGE_SIZE``), or None when the
    system does not say.

    Returns
    -------
    int or None

    Examples
    --------
    >>> m = machine_memory()
    >>> m is None or m > 2 ** 20
    True
    """
    try:
        pages, size = os.sysconf("SC_PHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None
    return int(pages) * int(size) if pages > 0 and size > 0 else None


_UNITS = {"": 1, "k": 2 ** 10, "m": 2 ** 20, "g": 2 ** 30, "t": 2 ** 40}


def _parse_size(text):
    m = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([kmgt]?)(?:i?b)?\s*", text.lower())
    if not m:
        return None
    return int(float(m.group(1)) * _UNITS[m.group(2)])


def memory_limit():
    """How much memory a run may take: ``(bytes or None, how the limit was set)``.

    The environment variable ``RMFAC_MEMORY_LIMIT`` sets it (``8G``, ``500M``, ``2.5GiB``, bytes;
    ``none`` for no limit); otherwise it is :data:`MEMORY_FRACTION` of :func:`machine_memory`
    (None when that is unknown).

    Returns
    -------
    tuple
        ``(limit in bytes or None, text for messages)``.

    Raises
    ------
    ScenarioError
        ``RMFAC_MEMORY_LIMIT`` that is not a size.

    Examples
    --------
    >>> import os
    >>> os.environ["RMFAC_MEMORY_LIMIT"] = "2G"
    >>> try:
    ...     print(memory_limit())
    ... finally:
    ...     del os.environ["RMFAC_MEMORY_LIMIT"]
    (2147483648, 'limit RMFAC_MEMORY_LIMIT = 2.0 GiB')
    """
    env = os.environ.get("RMFAC_MEMORY_LIMIT")
    if env is not None and env.strip():
        if env.strip().lower() in ("none", "off", "unlimited"):
            return None, "no limit (RMFAC_MEMORY_LIMIT)"
        n = _parse_size(env)
        if n is None or n <= 0:
            raise ScenarioError(f"RMFAC_MEMORY_LIMIT = {brief(env)}: expected a size such as 8G, 500M or 2.5GiB "
                                "(or none)")
        return n, f"limit RMFAC_MEMORY_LIMIT = {format_bytes(n)}"
    total = machine_memory()
    if total is None:
        return None, "the machine's memory is unknown"
    return int(total * MEMORY_FRACTION), (f"this machine has {format_bytes(total)}; limit "
                                          f"{MEMORY_FRACTION * 100:.0f} %")


def format_bytes(n) -> str:
    """A size for messages: ``512 B``, ``3.4 MiB``, ``7.6 GiB``, ...

    Parameters
    ----------
    n : int or float
        Bytes.

    Returns
    -------
    str

    Examples
    --------
    >>> format_bytes(512), format_bytes(3.5 * 2 ** 20), format_bytes(8.2e9)
    ('512 B', '3.5 MiB', '7.6 GiB')
    """
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} B" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PiB"  # pragma: no cover


class AttackMemory(NamedTuple):
    """What an attack object says it allocates for a run (the protocol of :func:`attack_memory`).

    Parameters
    ----------
    tables : int
        Bytes of the per-step tables its compiled form keeps once per run, whatever the variants.
    recording : int
        Steps of output it records per variant (a replay attack), 0 if none.

    Examples
    --------
    >>> AttackMemory(8 * 1500 * 6, 0).tables
    72000
    """
    tables: int
    recording: int


# the answer of an attack object without ``memory_bytes``: no per-step tables, no recording
NO_MEMORY = AttackMemory(0, 0)


def attack_memory(obj, steps, n_agents, n) -> AttackMemory:
    """Ask an FDI entry or a DoS block what it allocates for a run.

    The protocol: an attack object may define ``memory_bytes(steps, n_agents, n)`` returning a pair
    ``(tables, recording)`` (see :class:`AttackMemory`): the bytes of the per-step tables its compiled
    form keeps for a run of ``steps`` steps of ``n_agents`` agents with ``n`` outputs each, and the
    steps of output it records per variant. An object without the method allocates nothing per step
    (``AttackMemory(0, 0)``). The per-variant recordings are padded to the longest one, so a run keeps
    ``count x longest x N x n`` floats of them per variant. The built-in attacks answer: the paper
    FDI ``(8 T N, 0)`` (a (T, N) mask), a replay FDI ``(8 T, length)`` (a (T,) source table and its
    recording), a noise FDI and a Markov DoS block ``(8 T N n, 0)`` (a (T, N, n) draw), every other
    model ``(0, 0)``.

    Parameters
    ----------
    obj : object
        An FDI leaf (``fdi.leaves()``) or a DoS block.
    steps, n_agents, n : int
        T, N and n of the run.

    Returns
    -------
    AttackMemory

    Examples
    --------
    >>> attack_memory(object(), 1500, 6, 2)
    AttackMemory(tables=0, recording=0)
    """
    ask = getattr(obj, "memory_bytes", None)
    if ask is None:
        return NO_MEMORY
    tables, recording = ask(steps, n_agents, n)
    return AttackMemory(int(tables), int(recording))


class _Sizes(NamedTuple):
    T: int
    N: int
    n: int
    m: int
    L: int
    Ly: int
    Lu: int
    resilient: bool
    leader: bool
    attack_tables: int  # bytes of the attacks' per-step tables (AttackMemory.tables, summed)
    replay: int         # attacks that record per variant
    replay_len: int     # the longest recording (per-variant memory)


def _order(v, lo, default):
    """A pseudo-order of a controller that may not be validated yet (else ``default``)."""
    ok = is_integer(v) and lo <= v <= 64
    return int(v) if ok else default


def _sizes(sc):
    T, N, n, m = sc.steps, sc.n_agents, sc.n, sc.m
    c = sc.controller
    Ly, Lu = _order(getattr(c, "Ly", 0), 0, 0), _order(getattr(c, "Lu", 1), 1, 1)
    phi0 = getattr(c, "phi0", None)
    L = phi0.shape[1] if isinstance(phi0, np.ndarray) and phi0.ndim == 2 else n * Ly + m * Lu
    leaves = sc.fdi.leaves() if hasattr(sc.fdi, "leaves") else []
    uses = [attack_memory(e, T, N, n) for e in (*leaves, *getattr(sc.dos, "blocks", []))]
    recordings = [u.recording for u in uses if u.recording > 0]
    return _Sizes(T, N, n, m, L, Ly, Lu, getattr(c, "scheme", "") == "resilient", not sc.leaderless,
                  sum(u.tables for u in uses), len(recordings), max(recordings, default=0))


def trajectory_bytes(steps, n_agents, n=2, m=2, L=None, resilient=True, leader=True, variants=1) -> int:
    """The bytes of the trajectory arrays of a run (``rmfac.sim.result.PER_STEP`` and ``y``).

    Per variant: ``y`` (T+1, N, n), ``u`` (T, N, m), ``xi``, ``xi_measured``, ``chi``, ``delta``,
    ``dos`` (T, N, n), ``phi_hat`` (T, N, n, L), ``reset`` (T, N) (one byte) and, for the
    ``resilient`` scheme, the five observer arrays (T, N, n), all float64; plus ``y0`` (T, n) once.

    Parameters
    ----------
    steps : int
        T.
    n_agents : int
        N.
    n, m : int
        Outputs and inputs of an agent (default 2, the paper's).
    L : int, optional
        Columns of Phi, n Ly + m Lu (default m: CFDL).
    resilient : bool
        Whether the observer arrays are kept (the ``resilient`` scheme; default True).
    leader : bool
        Whether there is a ``y0`` array (default True).
    variants : int
        B, the variants of a batch (default 1).

    Returns
    -------
    int

    Examples
    --------
    >>> trajectory_bytes(1500, 6)          # the paper's leader-follower run: ~2.0 MiB
    2049096
    """
    T, N = int(steps), int(n_agents)
    L = m if L is None else int(L)
    tn = T * N
    per = 8 * ((T + 1) * N * n + tn * m + 5 * tn * n + tn * n * L + (5 * tn * n if resilient else 0)) + tn
    return int(variants) * per + (8 * T * n if leader else 0)


def world_bytes(steps, n_agents, n=2, attack_tables=None, leader=True) -> int:
    """The bytes a run keeps per step whether or not it records trajectories (a metrics-only run's
    O(T N n) part): the disturbance d (T, N, n) and its copy, the DoS flags (float, bool and uint8),
    the compiled FDI program (``add``, ``scale`` and their temporaries), the attacks' own per-step
    tables (:func:`attack_memory`) and the leader's y0 (T, n) (three copies).

    Parameters
    ----------
    steps : int
        T.
    n_agents : int
        N.
    n : int
        Outputs of an agent.
    attack_tables : int, optional
        Bytes of the attacks' per-step tables (default: those of the paper's FDI, a (T, N) mask).
    leader : bool
        Whether there is a leader.

    Returns
    -------
    int

    Examples
    --------
    >>> format_bytes(world_bytes(10_000_000, 3))
    '2.6 GiB'
    """
    T, N = int(steps), int(n_agents)
    tnn = T * N * n
    if attack_tables is None:
        attack_tables = 8 * T * N
    return 34 * tnn + int(attack_tables) + (24 * T * n if leader else 0)


def graph_bytes(n_agents, n_edges) -> int:
    """The bytes of building and keeping a graph of N agents and E edges (generation arrays, the
    CSR adjacency, its transpose, the neighbour lists).

    Parameters
    ----------
    n_agents : int
        N.
    n_edges : int
        E.

    Returns
    -------
    int

    Examples
    --------
    >>> format_bytes(graph_bytes(10_000, 30_000))
    '4.4 MiB'
    """
    return 128 * int(n_edges) + 80 * int(n_agents)


#: agent-steps of one compiled call of the batched engine by default (about 0.2-0.4 s of CPU here, so
#: that an interruption or a progress report never waits longer than that)
CHUNK_AGENT_STEPS = 2_000_000


def default_chunk_size(scenario, fdi_variants=False) -> int:
    """The variants per compiled call of :func:`rmfac.simulate_batch` by default: about
    :data:`CHUNK_AGENT_STEPS` agent-steps, at most 2048 (256 with per-variant FDI), at least 1.

    Parameters
    ----------
    scenario : Scenario
    fdi_variants : bool
        ``"fdi" in overrides``.

    Returns
    -------
    int

    Examples
    --------
    >>> import rmfac
    >>> default_chunk_size(rmfac.paper_scenario("leader-follower", steps=1500))     # 9,000 agent-steps each
    222
    """
    per_variant = max(1, scenario.steps * scenario.n_agents)
    return max(1, min(256 if fdi_variants else 2048, CHUNK_AGENT_STEPS // per_variant))


def run_bytes(scenario, variants=1, metrics_only=False, chunk_size=None, dos_schedules=1, fdi_variants=False,
              engine="batch", result_copy=False) -> int:
    """An estimate of the memory a run of ``scenario`` takes (bytes).

    The trajectories (:func:`trajectory_bytes`, times ``variants``, unless ``metrics_only``), the
    per-step world (:func:`world_bytes`), the DoS flags of a chunk (one byte per step, agent and
    component per schedule), and per variant the controller state and metric accumulators.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario.
    variants : int
        B (default 1).
    metrics_only : bool
        No trajectories (``simulate_batch(..., metrics_only=True)``).
    chunk_size : int, optional
        Variants per chunk (default as :func:`rmfac.simulate_batch`: ``default_chunk_size()``).
    dos_schedules : int
        Distinct DoS schedules in a chunk (the ``seeds``, or B with ``overrides["dos"]``; default 1).
    fdi_variants : bool
        Whether every variant has its own FDI (``overrides["fdi"]``).
    engine : {"batch", "control"}
        The control engine keeps python-control's response too (~5 times the trajectories).
    result_copy : bool
        Whether a :class:`~rmfac.sim.result.Result` copy of the trajectories is made
        (``rmfac.simulate`` does: twice the trajectories at the peak).

    Returns
    -------
    int

    Examples
    --------
    >>> import rmfac
    >>> sc = rmfac.paper_scenario("leader-follower", steps=1500)
    >>> run_bytes(sc, metrics_only=True) < run_bytes(sc) < run_bytes(sc, result_copy=True)
    True
    """
    s = _sizes(scenario)
    B = max(1, int(variants))
    if chunk_size is None:
        chunk_size = default_chunk_size(scenario, fdi_variants)
    C = max(1, min(B, int(chunk_size)))
    tnn = s.T * s.N * s.n
    world = world_bytes(s.T, s.N, s.n, s.attack_tables, s.leader)
    flags = tnn * max(1, min(int(dos_schedules), C)) + (10 * tnn if dos_schedules > 1 else 0)
    per_chunk_variant = (8 * s.N * (s.n * (24 + 2 * s.L) + s.m * (s.Lu + 2) + s.n * s.Ly)
                         + 8 * s.replay * s.replay_len * s.N * s.n + (24 * tnn if fdi_variants else 0))
    per_variant = 8 * (17 + s.N * (3 + 2 * s.n) + 32)
    traj = 0
    if not metrics_only:
        traj = trajectory_bytes(s.T, s.N, s.n, s.m, s.L, s.resilient, s.leader, B)
        traj *= 5 if engine == "control" else (2 if result_copy else 1)
    return int(world + flags + C * per_chunk_variant + B * per_variant + traj)


def result_file_bytes(scenario) -> int:
    """The size of the ``.npz`` result file of one run (uncompressed arrays), e.g. for
    ``rmfac.files.check_out_file`` ``size=``.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    int

    Examples
    --------
    >>> import rmfac
    >>> result_file_bytes(rmfac.paper_scenario("leaderless", steps=1500)) > 500_000
    True
    """
    s = _sizes(scenario)
    return trajectory_bytes(s.T, s.N, s.n, s.m, s.L, s.resilient, s.leader) + 64 * 1024


def check_memory(need, what, way_out="", verb="needs", of="") -> int:
    """Refuse when ``need`` bytes exceed :func:`memory_limit`.

    Parameters
    ----------
    need : int
        The estimate (bytes).
    what : str
        The start of the message: what needs it (``steps = 10000000 with 3 agents``).
    way_out : str
        The end of the message: what to do instead.
    verb : str
        "needs" (default) or "need".
    of : str
        Said after the size (" with trajectories").

    Returns
    -------
    int
        ``need``.

    Raises
    ------
    LimitError
        ``WHAT needs ~X (this machine has Y; limit 50 %): WAY_OUT``.

    Examples
    --------
    >>> import os
    >>> os.environ["RMFAC_MEMORY_LIMIT"] = "1G"
    >>> try:
    ...     check_memory(2 ** 31, "steps = 10000000 with 3 agents", "use fewer steps")
    ... except LimitError as e:
    ...     print(e)
    ... finally:
    ...     del os.environ["RMFAC_MEMORY_LIMIT"]
    steps = 10000000 with 3 agents needs ~2.0 GiB (limit RMFAC_MEMORY_LIMIT = 1.0 GiB): use fewer steps
    """
    limit, how = memory_limit()
    if limit is not None and need > limit:
        raise LimitError(f"{what} {verb} ~{format_bytes(need)}{of} ({how})" + (f": {way_out}" if way_out else ""))
    return int(need)


def check_graph(n_agents, n_edges, key="graph") -> int:
    """Refuse a graph whose construction would not fit in memory (before it is built).

    Parameters
    ----------
    n_agents : int
        N (checked against :data:`rmfac._checks.MAX_AGENTS`).
    n_edges : int
        E (an upper estimate for a generator).
    key : str
        The table named by messages.

    Returns
    -------
    int
        The estimate (:func:`graph_bytes`).

    Raises
    ------
    LimitError

    Examples
    --------
    >>> check_graph(10_000, 20_000) < 2 ** 30
    True
    """
    check_agents(n_agents, f"{key}.agents")
    return check_memory(graph_bytes(n_agents, n_edges), f"{key}: {n_agents} agents and ~{n_edges} edges",
                        "use fewer agents (or a sparser graph)")


def _scenario_text(sc):
    return f"steps = {sc.steps} with {sc.n_agents} agent{'s' if sc.n_agents != 1 else ''}"


def check_scenario(scenario) -> int:
    """Refuse a scenario that no run could hold in memory, not even a metrics-only one
    (:func:`world_bytes`). :class:`rmfac.Scenario` calls it when it is built (so when a file is
    loaded); a run with trajectories is checked when it starts (:func:`check_simulate`).

    Parameters
    ----------
    scenario : Scenario
        Its sizes and attacks (the controller may be unvalidated).

    Returns
    -------
    int
        The estimate (bytes).

    Raises
    ------
    LimitError

    Examples
    --------
    >>> import rmfac
    >>> check_scenario(rmfac.paper_scenario("leaderless", steps=1500)) < 2 ** 20
    True
    """
    need = run_bytes(scenario, metrics_only=True)
    s = _sizes(scenario)
    replay = 8 * s.replay * s.replay_len * s.N * s.n
    if replay > need / 2:
        return check_memory(need, f"{_scenario_text(scenario)} and a replay FDI recording {s.replay_len} steps",
                            "use a shorter recording (attack.fdi record = [k0, k1] within the run)")
    return check_memory(need, _scenario_text(scenario),
                        "use fewer steps (the per-step disturbance, DoS and FDI tables alone take this)")


def check_simulate(scenario, engine="batch") -> int:
    """Refuse a single run with trajectories (:func:`rmfac.simulate`, ``rmfac simulate``) that would not
    fit in memory; call it before the run.

    Parameters
    ----------
    scenario : Scenario
    engine : {"batch", "control"}

    Returns
    -------
    int
        The estimate (bytes).

    Raises
    ------
    LimitError
        E.g. ``steps = 10000000 with 3 agents needs ~15.4 GiB with trajectories (this machine has 23.5 GiB;
        limit 50 %): use metrics only (rmfac.simulate_batch(scenario, metrics_only=True)) or fewer steps``.

    Examples
    --------
    >>> import os, rmfac
    >>> sc = rmfac.paper_scenario("leaderless", steps=1_000_000)
    >>> os.environ["RMFAC_MEMORY_LIMIT"] = "1G"
    >>> try:
    ...     check_simulate(sc)
    ... except LimitError as e:
    ...     print(e)
    ... finally:
    ...     del os.environ["RMFAC_MEMORY_LIMIT"]
    steps = 1000000 with 3 agents needs ~1.5 GiB with trajectories (limit RMFAC_MEMORY_LIMIT = 1.0 GiB): use metrics \
only (rmfac.simulate_batch(scenario, metrics_only=True)) or fewer steps
    """
    need = run_bytes(scenario, engine=engine, result_copy=True)
    return check_memory(need, _scenario_text(scenario),
                        "use metrics only (rmfac.simulate_batch(scenario, metrics_only=True)) or fewer steps",
                        of=" with trajectories")


def check_batch(scenario, variants, metrics_only=False, chunk_size=None, dos_schedules=1, fdi_variants=False) -> int:
    """Refuse a :func:`rmfac.simulate_batch` run that would not fit in memory; call it once the
    number of variants B is known (after ``validate_overrides``), before anything is allocated.

    Parameters
    ----------
    scenario : Scenario
    variants : int
        B.
    metrics_only : bool
    chunk_size : int, optional
        As given to simulate_batch.
    dos_schedules : int
        Distinct DoS schedules: ``len(np.unique(seeds))`` with seeds, B with ``overrides["dos"]``, else 1.
    fdi_variants : bool
        ``"fdi" in overrides``.

    Returns
    -------
    int
        The estimate (bytes).

    Raises
    ------
    LimitError

    Examples
    --------
    >>> import os, rmfac
    >>> sc = rmfac.paper_scenario("leader-follower", steps=1500)
    >>> os.environ["RMFAC_MEMORY_LIMIT"] = "100M"
    >>> try:
    ...     print(check_batch(sc, 1000, metrics_only=True) < 100 * 2 ** 20)
    ...     check_batch(sc, 1000)
    ... except LimitError as e:
    ...     print(e)
    ... finally:
    ...     del os.environ["RMFAC_MEMORY_LIMIT"]
    True
    1000 variants of steps = 1500 with 6 agents need ~1.9 GiB with trajectories (limit RMFAC_MEMORY_LIMIT = 100.0 \
MiB): use metrics_only=True, fewer variants or fewer steps
    """
    B = int(variants)
    need = run_bytes(scenario, B, metrics_only, chunk_size, dos_schedules, fdi_variants)
    what = f"{B} variant{'s' if B != 1 else ''} of {_scenario_text(scenario)}"
    verb = "needs" if B == 1 else "need"
    if metrics_only:
        return check_memory(need, what + " (metrics only)", "use fewer variants, a smaller chunk_size or fewer steps",
                            verb=verb)
    return check_memory(need, what, "use metrics_only=True, fewer variants or fewer steps", verb=verb,
                        of=" with trajectories")


def check_montecarlo(scenario, runs) -> int:
    """Refuse a :func:`rmfac.sim.montecarlo.montecarlo` run (metrics only, seeded DoS per run, chunks as
    montecarlo makes them) that would not fit in memory.

    Parameters
    ----------
    scenario : Scenario
    runs : int
        S, the number of runs.

    Returns
    -------
    int
        The estimate (bytes).

    Raises
    ------
    LimitError

    Examples
    --------
    >>> import rmfac
    >>> check_montecarlo(rmfac.paper_scenario("leader-follower", steps=1500), 1000) < 2 ** 30
    True
    """
    runs = int(runs)
    chunk = min(runs, default_chunk_size(scenario))     # one compiled call: its own DoS schedules
    need = run_bytes(scenario, runs, True, chunk, dos_schedules=chunk)
    return check_memory(need, f"{runs} Monte Carlo runs of {_scenario_text(scenario)}",
                        "use fewer runs (--seeds) or fewer steps (--steps)")


def check_sweep(scenario, points, seeds=0, points_per_task=None, columns=0) -> int:
    """Refuse an ``rmfac.analysis.sweeps.sweep`` (metrics only; ``points_per_task`` grid points x max(1, seeds)
    variants per :func:`rmfac.simulate_batch` call) that would not fit in memory.

    Parameters
    ----------
    scenario : Scenario
    points : int
        P, the grid points.
    seeds : int
        S, seeded DoS schedules per point (0: the scenario's own).
    points_per_task : int, optional
        Grid points per task (default all at once).
    columns : int
        Numbers collected per run (the sweep's columns: the caller knows them; default 0).

    Returns
    -------
    int
        The estimate (bytes) of one task, plus the collected metrics.

    Raises
    ------
    LimitError

    Examples
    --------
    >>> import rmfac
    >>> check_sweep(rmfac.paper_scenario("leader-follower", steps=1500), 100, seeds=10, columns=40) < 2 ** 30
    True
    """
    P, reps = int(points), max(1, int(seeds))
    ppt = P if points_per_task is None else max(1, min(P, int(points_per_task)))
    B = ppt * reps
    need = run_bytes(scenario, B, True, None, dos_schedules=max(1, min(int(seeds), B)))
    need += 8 * P * reps * int(columns)
    return check_memory(need, f"a sweep of {P} grid points x {reps} runs of {_scenario_text(scenario)}",
                        "use fewer grid points or seeds, points_per_task, or fewer steps")


def check_reproduce(steps, runs) -> int:
    """Refuse ``rmfac reproduce`` (runs of the paper's scenarios with trajectories, all kept for the
    figures) when it would not fit in memory.

    Parameters
    ----------
    steps : int
        Steps per run (checked by :func:`~rmfac._checks.check_steps` first).
    runs : iterable of tuple
        ``(n_agents, leader, resilient)`` of every run kept (``rmfac.cli.reproduce.kept_runs()``), plus
        one run of the largest network in progress (its trajectories and per-step world).

    Returns
    -------
    int
        The estimate (bytes).

    Raises
    ------
    ScenarioError, LimitError

    Examples
    --------
    >>> check_reproduce(1500, [(3, False, True), (6, True, False)]) < 2 ** 30
    True
    """
    T = check_steps(steps, "--steps")
    need, largest = 0, 1
    for N, leader, resilient in runs:
        need += trajectory_bytes(T, N, leader=leader, resilient=resilient)
        largest = max(largest, N)
    need += trajectory_bytes(T, largest) + world_bytes(T, largest)
    return check_memory(need, f"reproduce with steps = {T}", "use fewer steps (--steps)")
