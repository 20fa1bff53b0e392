"""DoS models: the blocks that jam channels (agent, component) and their union, :class:`DosSchedule`.

A :class:`DosSchedule` is the union of blocks (a step is jammed if any block jams it);
:meth:`DosSchedule.flags` gives h_i(k) (1 received, 0 jammed). Blocks: :class:`DosBlock`
(``intervals``), :class:`PeriodicDos`, :class:`RandomDos` and :class:`MarkovDos`, each for some
``agents`` and ``components``; :func:`random_dos` draws a seeded schedule as intervals.
``rmfac.model.attacks.files.dos_from_toml`` reads ``[[attack.dos]]`` blocks.

Examples
--------
>>> from rmfac.model.attacks import DosBlock, DosSchedule
>>> sched = DosSchedule([DosBlock([[1, 3]], agents=[0], components=[1])])
>>> sched.flags(steps=4, n_agents=2, n=2)[:, 0, 1]
array([1., 0., 0., 1.])
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rmfac._checks import (
    brief,
    check_count,
    check_indices,
    check_mean_length,
    check_number,
    index_list,
    is_integer,
    plain_value,
)
from rmfac.errors import ScenarioError
from rmfac.kernel import jit

__all__ = ["DosBlock", "PeriodicDos", "RandomDos", "MarkovDos", "DosSchedule", "random_dos"]


def _run_sizes(steps, n_agents, n):
    """(steps, n_agents, n) of a run, each an integer >= 1."""
    size = "an integer >= 1"
    return check_count(steps, "steps", 1, what=size), check_count(n_agents, "n_agents", 1, what=size), \
        check_count(n, "n", 1, what=size)


class _Dos:
    """Shared methods of the DoS blocks (fields ``agents``, ``components``, ``key``)."""

    model = None
    params = ()
    required = ()

    def _check_common(self):
        if not isinstance(self.key, str):
            raise TypeError(f"dos: key must be a string, got {self.key!r}")
        self.agents = check_indices(self.agents, f"{self.key}.agents")
        self.components = check_indices(self.components, f"{self.key}.components")

    def _channels(self, n_agents, n, key=None):
        check_count(n_agents, "n_agents", 0)
        check_count(n, "n", 0)
        if key is not None and not isinstance(key, str):
            raise TypeError(f"key: got {brief(key)}, expected a string or None")
        key = key or self.key
        return (index_list(self.agents, n_agents, f"{key}.agents"),
                index_list(self.components, n, f"{key}.components"))

    def validate(self, n_agents, n, key=None):
        """Check the agent and component indices against the run's sizes.

        Parameters
        ----------
        n_agents : int
            N.
        n : int
            The number of components.
        key : str, optional
            The TOML key named by error messages (default the block's ``key``).

        Raises
        ------
        ScenarioError
            An index out of range.

        Examples
        --------
        >>> DosBlock([[0, 5]], agents=[0, 2]).validate(n_agents=3, n=2)
        >>> DosBlock([[0, 5]], agents=[0, 2]).validate(n_agents=2, n=2, key="attack.dos[1]")
        Traceback (most recent call last):
        ...
        rmfac.errors.ScenarioError: attack.dos[1].agents: indices [2] out of range (expected 0..1)
        """
        self._channels(n_agents, n, key)

    def _jammed_steps(self, steps):
        """(T,) bool: the jammed steps shared by the block's channels."""
        raise NotImplementedError

    def memory_bytes(self, steps, n_agents, n):
        """What the block allocates for a run, beyond the DoS flags every run has.

        The pair ``(tables, recording)`` of the FDI entries' ``memory_bytes``: the bytes of the
        per-step tables kept once per run and the steps recorded per variant. A ``markov`` block
        draws a (T, N, n) table of uniforms, ``(8 T N n, 0)``; the other blocks need nothing more,
        ``(0, 0)``. The memory guard asks the block rather than recognising its class.

        Parameters
        ----------
        steps : int
            T >= 1.
        n_agents : int
            N >= 1.
        n : int
            The number of components, >= 1.

        Returns
        -------
        tuple of int
            ``(tables, recording)``: bytes and steps.

        Examples
        --------
        >>> DosBlock([[0, 5]]).memory_bytes(1000, 3, 2), MarkovDos(0.1, 0.5).memory_bytes(1000, 3, 2)
        ((0, 0), (48000, 0))
        """
        _run_sizes(steps, n_agents, n)
        return 0, 0

    def jammed(self, steps, n_agents, n):
        """Where the block jams, for a whole run.

        Parameters
        ----------
        steps : int
            T.
        n_agents : int
            N.
        n : int
            The number of components.

        Returns
        -------
        ndarray of bool, shape (T, N, n)
            True where agent i does not receive component c at step k.

        Examples
        --------
        >>> m = PeriodicDos(period=3, on=1, agents=[1], components=[0]).jammed(4, n_agents=2, n=2)
        >>> m.shape, m[:, 1, 0].tolist(), bool(m[:, 0].any() or m[:, :, 1].any())
        ((4, 2, 2), [True, False, False, True], False)
        """
        ag, co = self._channels(n_agents, n)
        steps = check_count(steps, "steps", 0)
        m = np.zeros((steps, n_agents, n), dtype=bool)
        t = np.flatnonzero(self._jammed_steps(steps))
        if t.size and ag and co:
            m[np.ix_(t, ag, co)] = True
        return m

    def describe(self):
        """The block as a ``[[attack.dos]]`` table (``rmfac.model.attacks.files.dos_from_toml`` rebuilds it).

        Returns
        -------
        dict
            ``model`` (omitted by :class:`DosBlock`, the default model), the model's
            parameters, ``agents`` and ``components``.

        Examples
        --------
        >>> PeriodicDos(period=10, on=2).describe()
        {'model': 'periodic', 'period': 10, 'on': 2, 'offset': 0, 'agents': 'all', 'components': 'all'}
        >>> DosBlock([[1, 4]], agents=[0]).describe()
        {'intervals': [[1, 4]], 'agents': [0], 'components': 'all'}
        """
        d = {"model": self.model}
        d.update({p: plain_value(getattr(self, p)) for p in self.params})
        d.update(agents=self.agents, components=self.components)
        return d


@dataclass
class DosBlock(_Dos):
    """Jammed ``[start, stop)`` step intervals for some agents and components
    (the ``intervals`` model, the default of a ``[[attack.dos]]`` block).

    Parameters
    ----------
    intervals : list of [start, stop]
        Integer steps 0 <= start < stop; steps start <= k < stop are jammed
        (intervals past the horizon are cut).
    agents : "all" or list of int
        The jammed agents (default "all").
    components : "all" or list of int
        The jammed components of their received errors (default "all").
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.dos"``).

    Examples
    --------
    >>> DosBlock([[2, 4]]).jammed(5, 1, 1)[:, 0, 0]
    array([False, False,  True,  True, False])
    """

    intervals: list
    agents: object = "all"
    components: object = "all"
    key: str = field(default="attack.dos", kw_only=True, compare=False, repr=False)

    model = "intervals"
    params = ("intervals",)
    required = ("intervals",)

    def __post_init__(self):
        ok = isinstance(self.intervals, (list, tuple))
        ivs = []
        if ok:
            for iv in self.intervals:
                if (not isinstance(iv, (list, tuple)) or len(iv) != 2
                        or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in iv)):
                    ok = False
                    break
                ivs.append((int(iv[0]), int(iv[1])))
        if not ok:
            raise ScenarioError(f"{self.key}.intervals: expected a list of [start, stop) integer pairs, "
                                f"got {brief(self.intervals)}")
        bad = [list(iv) for iv in ivs if not 0 <= iv[0] < iv[1]]
        if bad:
            raise ScenarioError(f"{self.key}.intervals: {brief(bad)} are not valid [start, stop) intervals "
                                "(expected 0 <= start < stop)")
        self.intervals = [list(iv) for iv in ivs]
        self._check_common()

    def _jammed_steps(self, steps):
        t = np.zeros(steps, dtype=bool)
        for start, stop in self.intervals:
            t[start:min(stop, steps)] = True
        return t

    def describe(self):
        return {"intervals": [list(iv) for iv in self.intervals],
                "agents": self.agents, "components": self.components}


@dataclass
class PeriodicDos(_Dos):
    """Periodic jamming: jammed for offset + j period <= k < offset + j period + on, j = 0, 1, ...

    Parameters
    ----------
    period : int
        >= 1, in steps.
    on : int
        The jammed steps of each period, 0 <= on <= period.
    offset : int
        >= 0, the first jammed step (default 0).
    agents : "all" or list of int, keyword-only
        The jammed agents (default "all").
    components : "all" or list of int, keyword-only
        The jammed components of their received errors (default "all").
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.dos"``).

    Examples
    --------
    >>> PeriodicDos(period=4, on=1, offset=2).jammed(10, 1, 1)[:, 0, 0].astype(int)
    array([0, 0, 1, 0, 0, 0, 1, 0, 0, 0])
    """

    period: int
    on: int
    offset: int = 0
    agents: object = field(default="all", kw_only=True)
    components: object = field(default="all", kw_only=True)
    key: str = field(default="attack.dos", kw_only=True, compare=False, repr=False)

    model = "periodic"
    params = ("period", "on", "offset")
    required = ("period", "on")

    def __post_init__(self):
        self.period = check_number(self.period, f"{self.key}.period", 1, integer=True)
        self.on = check_number(self.on, f"{self.key}.on", 0, self.period, integer=True)
        self.offset = check_number(self.offset, f"{self.key}.offset", 0, integer=True)
        self._check_common()

    def _jammed_steps(self, steps):
        k = np.arange(steps)
        return (k >= self.offset) & ((k - self.offset) % self.period < self.on)


def random_intervals(steps, mean_on, mean_off, seed):
    """The jammed intervals of :func:`random_dos` (its arguments checked by the caller): the
    geometric-run generator, received first; each ``[start, stop)`` within ``[0, steps)``.

    Examples
    --------
    >>> ivs = random_intervals(300, 5.0, 20.0, 1)
    >>> ivs == random_dos(300, mean_on=5, mean_off=20, seed=1).blocks[0].intervals
    True
    >>> all(0 < s < e <= 300 for s, e in ivs)
    True
    """
    rng = np.random.default_rng(seed)
    k, ivs = 0, []
    while True:
        k += int(rng.geometric(1.0 / mean_off))
        if k >= steps:
            break
        stop = min(k + int(rng.geometric(1.0 / mean_on)), steps)
        ivs.append([k, stop])
        k = stop
    return ivs


@dataclass
class RandomDos(_Dos):
    """Seeded aperiodic jamming: alternating received and jammed runs with
    geometric lengths of means ``mean_off`` and ``mean_on`` steps, starting
    received; one schedule shared by the selected agents and components
    (exactly the schedule of :func:`random_dos` with the same seed).

    Parameters
    ----------
    mean_on : float
        >= 1, the mean length of a jammed run (steps).
    mean_off : float
        >= 1, the mean length of a received run (steps).
    seed : int
        >= 0, for ``numpy.random.default_rng`` (default 0).
    agents : "all" or list of int, keyword-only
        The jammed agents (default "all").
    components : "all" or list of int, keyword-only
        The jammed components of their received errors (default "all").
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.dos"``).

    Examples
    --------
    >>> RandomDos(mean_on=5, mean_off=20, seed=1).intervals(100) == random_dos(100, 5, 20, seed=1).blocks[0].intervals
    True
    """

    mean_on: float
    mean_off: float
    seed: int = 0
    agents: object = field(default="all", kw_only=True)
    components: object = field(default="all", kw_only=True)
    key: str = field(default="attack.dos", kw_only=True, compare=False, repr=False)

    model = "random"
    params = ("mean_on", "mean_off", "seed")
    required = ("mean_on", "mean_off")

    def __post_init__(self):
        for p in ("mean_on", "mean_off"):
            setattr(self, p, check_number(getattr(self, p), f"{self.key}.{p}", 1, what="a mean run length (steps)"))
        self.seed = check_number(self.seed, f"{self.key}.seed", 0, integer=True)
        self._check_common()

    def intervals(self, steps):
        """The jammed ``[start, stop)`` intervals of a run of ``steps`` steps.

        Parameters
        ----------
        steps : int
            T (the last interval is cut at T).

        Returns
        -------
        list of [start, stop]
            Disjoint and increasing; the same for the same seed (a longer run
            starts with the same intervals).

        Examples
        --------
        >>> ivs = RandomDos(mean_on=5, mean_off=20, seed=1).intervals(300)
        >>> all(0 < a < b <= 300 for a, b in ivs), all(b1 < a2 for (_, b1), (a2, _) in zip(ivs, ivs[1:]))
        (True, True)
        """
        return random_intervals(steps, self.mean_on, self.mean_off, self.seed)

    def _jammed_steps(self, steps):
        return DosBlock(self.intervals(steps))._jammed_steps(steps) if steps else np.zeros(0, dtype=bool)


@jit
def _markov_chain(U, p_jam, p_recover, jammed):
    T, A, C = U.shape
    for a in range(A):
        for c in range(C):
            j = False
            for k in range(T):
                if k > 0:
                    if j:
                        j = not (U[k, a, c] < p_recover)
                    else:
                        j = U[k, a, c] < p_jam
                jammed[k, a, c] = j


@dataclass
class MarkovDos(_Dos):
    """Seeded Gilbert-Elliott jamming, one two-state chain per channel (agent, component).

    Definition: ``rng = numpy.random.default_rng(seed)``;
    ``U = rng.random((T, len(agents), len(components)))`` drawn once; every
    channel is received at k = 0; for k >= 1, a channel received at k-1 is
    jammed at k iff U[k] < ``p_jam``, and a channel jammed at k-1 is received
    at k iff U[k] < ``p_recover`` (U[k] of that channel; U[0] is unused).

    Parameters
    ----------
    p_jam : float
        In [0, 1]: the probability that a received channel is jammed at the next step.
    p_recover : float
        In [0, 1]: the probability that a jammed channel is received at the next step.
    seed : int
        >= 0, for ``numpy.random.default_rng`` (default 0).
    agents : "all" or list of int, keyword-only
        The jammed agents (default "all").
    components : "all" or list of int, keyword-only
        The jammed components of their received errors (default "all").
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.dos"``).

    Examples
    --------
    >>> MarkovDos(p_jam=1.0, p_recover=1.0).jammed(5, 1, 1)[:, 0, 0].astype(int)   # alternates
    array([0, 1, 0, 1, 0])
    """

    p_jam: float
    p_recover: float
    seed: int = 0
    agents: object = field(default="all", kw_only=True)
    components: object = field(default="all", kw_only=True)
    key: str = field(default="attack.dos", kw_only=True, compare=False, repr=False)

    model = "markov"
    params = ("p_jam", "p_recover", "seed")
    required = ("p_jam", "p_recover")

    def __post_init__(self):
        self.p_jam = check_number(self.p_jam, f"{self.key}.p_jam", 0, 1, what="a number")
        self.p_recover = check_number(self.p_recover, f"{self.key}.p_recover", 0, 1, what="a number")
        self.seed = check_number(self.seed, f"{self.key}.seed", 0, integer=True)
        self._check_common()

    def jammed(self, steps, n_agents, n):
        ag, co = self._channels(n_agents, n)
        steps = check_count(steps, "steps", 0)
        U = np.random.default_rng(self.seed).random((steps, len(ag), len(co)))
        jam = np.zeros(U.shape, dtype=np.bool_)
        _markov_chain(U, self.p_jam, self.p_recover, jam)
        m = np.zeros((steps, n_agents, n), dtype=bool)
        if steps and ag and co:
            m[np.ix_(np.arange(steps), ag, co)] = jam
        return m

    def memory_bytes(self, steps, n_agents, n):
        steps, n_agents, n = _run_sizes(steps, n_agents, n)
        return 8 * steps * n_agents * n, 0   # the (T, N, n) uniforms, as the engine's estimate counts them


#: the DoS block models by their TOML ``model`` name
DOS_MODELS = {"intervals": DosBlock, "periodic": PeriodicDos, "random": RandomDos, "markov": MarkovDos}


@dataclass
class DosSchedule:
    """A union of DoS blocks (an empty schedule jams nothing).

    Parameters
    ----------
    blocks : list of DosBlock, PeriodicDos, RandomDos or MarkovDos
        Default empty; a step is jammed if any block jams it.

    Raises
    ------
    TypeError
        An entry that is not a DoS block.

    Examples
    --------
    >>> s = DosSchedule([DosBlock([[0, 2]]), PeriodicDos(period=3, on=1)])
    >>> s.flags(6, 1, 1)[:, 0, 0]
    array([0., 0., 1., 0., 1., 1.])
    """

    blocks: list = field(default_factory=list)

    def __post_init__(self):
        kinds = ", ".join(c.__name__ for c in DOS_MODELS.values())
        if isinstance(self.blocks, (str, bytes, dict, _Dos)) or not hasattr(self.blocks, "__iter__"):
            one = isinstance(self.blocks, _Dos)
            hint = f" (a list: DosSchedule([{type(self.blocks).__name__}(...)]))" if one else ""
            raise TypeError(f"DosSchedule: expected DoS blocks ({kinds}) as a list, got blocks = "
                            f"{brief(self.blocks)}{hint}")
        self.blocks = list(self.blocks)
        bad = [j for j, b in enumerate(self.blocks) if not isinstance(b, _Dos)]
        if bad:
            raise TypeError(f"DosSchedule: expected DoS blocks ({kinds}), got blocks[{bad[0]}] = "
                            f"{brief(self.blocks[bad[0]])}")

    def validate(self, n_agents: int, n: int, key: str | None = None) -> None:
        """Check every block's indices against the run's sizes.

        Parameters
        ----------
        n_agents : int
            N.
        n : int
            The number of components.
        key : str, optional
            The key named by error messages (default each block's own).

        Raises
        ------
        ScenarioError
            An index out of range, naming the block.

        Examples
        --------
        >>> DosSchedule([DosBlock([[0, 2]], components=[1])]).validate(n_agents=1, n=1)
        Traceback (most recent call last):
        ...
        rmfac.errors.ScenarioError: attack.dos.components: indices [1] out of range (expected 0..0)
        """
        check_count(n_agents, "n_agents", 0)
        check_count(n, "n", 0)
        if key is not None and not isinstance(key, str):
            raise TypeError(f"key: got {brief(key)}, expected a string or None")
        for b in self.blocks:
            b.validate(n_agents, n, key)

    def jammed(self, steps: int, n_agents: int, n: int) -> np.ndarray:
        """Where any block jams, for a whole run.

        Parameters
        ----------
        steps : int
            T.
        n_agents : int
            N.
        n : int
            The number of components.

        Returns
        -------
        ndarray of bool, shape (steps, N, n)

        Examples
        --------
        >>> s = DosSchedule([DosBlock([[0, 1]], agents=[0]), DosBlock([[2, 3]], agents=[1])])
        >>> s.jammed(3, 2, 1)[:, :, 0].tolist()
        [[True, False], [False, False], [False, True]]
        >>> bool(DosSchedule().jammed(3, 2, 1).any())
        False
        """
        steps, n_agents = check_count(steps, "steps", 0), check_count(n_agents, "n_agents", 0)
        n = check_count(n, "n", 0)
        m = np.zeros((steps, n_agents, n), dtype=bool)
        for b in self.blocks:
            m |= b.jammed(steps, n_agents, n)
        return m

    def flags(self, steps: int, n_agents: int, n: int) -> np.ndarray:
        """The DoS flags h_i(k) of the paper.

        Parameters
        ----------
        steps : int
            T.
        n_agents : int
            N.
        n : int
            The number of components.

        Returns
        -------
        ndarray of float, shape (steps, N, n)
            1.0 (received) and 0.0 (jammed): 1 - :meth:`jammed`.

        Examples
        --------
        >>> DosSchedule([DosBlock([[1, 3]])]).flags(4, 1, 1)[:, 0, 0]
        array([1., 0., 0., 1.])
        """
        return np.where(self.jammed(steps, n_agents, n), 0.0, 1.0)

    def union(self, other: "DosSchedule") -> "DosSchedule":
        """The schedule that jams where either schedule does.

        Parameters
        ----------
        other : DosSchedule

        Returns
        -------
        DosSchedule
            A new schedule with the blocks of both (``self``'s first).

        Examples
        --------
        >>> a, b = DosSchedule([DosBlock([[0, 1]])]), DosSchedule([DosBlock([[2, 3]])])
        >>> u = a.union(b)
        >>> len(u.blocks), u.flags(4, 1, 1)[:, 0, 0].tolist()
        (2, [0.0, 1.0, 0.0, 1.0])
        """
        if not isinstance(other, DosSchedule):
            raise TypeError(f"other: got {brief(other)}, expected a DosSchedule")
        return DosSchedule(list(self.blocks) + list(other.blocks))

    def memory_bytes(self, steps: int, n_agents: int, n: int) -> tuple:
        """What the schedule's blocks allocate for a run: the sums of their ``memory_bytes`` pairs.

        Parameters
        ----------
        steps : int
            T >= 1.
        n_agents : int
            N >= 1.
        n : int
            The number of components, >= 1.

        Returns
        -------
        tuple of int
            ``(tables, recording)``: bytes ((0, 0) without a ``markov`` block) and steps.

        Examples
        --------
        >>> DosSchedule([DosBlock([[0, 5]]), MarkovDos(0.1, 0.5)]).memory_bytes(1000, 3, 2)
        (48000, 0)
        """
        _run_sizes(steps, n_agents, n)
        got = [b.memory_bytes(steps, n_agents, n) for b in self.blocks]
        return sum(t for t, _ in got), sum(r for _, r in got)

    def describe(self):
        """The schedule as ``[[attack.dos]]`` tables (``rmfac.model.attacks.files.dos_from_toml`` rebuilds it).

        Returns
        -------
        list of dict
            One table per block (:meth:`DosBlock.describe`); empty for no DoS.

        Examples
        --------
        >>> DosSchedule([DosBlock([[5, 9]])]).describe()
        [{'intervals': [[5, 9]], 'agents': 'all', 'components': 'all'}]
        >>> from rmfac.model.attacks.files import dos_from_toml
        >>> dos_from_toml(DosSchedule([MarkovDos(0.1, 0.5)]).describe()) == DosSchedule([MarkovDos(0.1, 0.5)])
        True
        """
        return [b.describe() for b in self.blocks]



def random_dos(steps: int, mean_on: float, mean_off: float, seed=None,
               agents="all", components="all") -> DosSchedule:
    """A seeded random aperiodic DoS schedule: alternating received and jammed
    runs with geometric lengths of means ``mean_off`` and ``mean_on`` steps,
    starting received; one schedule shared by the given agents and components
    (as intervals; :class:`RandomDos` is the same generator as a block model).

    Parameters
    ----------
    steps : int
        T >= 1.
    mean_on : float
        >= 1, the mean length of a jammed run (steps).
    mean_off : float
        >= 1, the mean length of a received run (steps).
    seed : int or None
        For ``numpy.random.default_rng`` (None: fresh entropy, not reproducible).
    agents : "all" or list of int
        The jammed agents (default "all").
    components : "all" or list of int
        The jammed components (default "all").

    Returns
    -------
    DosSchedule
        One :class:`DosBlock` with the drawn intervals (no block when none is drawn).

    Raises
    ------
    ValueError
        ``steps`` < 1 or a mean < 1.

    Examples
    --------
    >>> random_dos(300, mean_on=5, mean_off=20, seed=1).blocks[0].intervals == RandomDos(5, 20, seed=1).intervals(300)
    True
    >>> s = random_dos(1000, mean_on=10, mean_off=90, seed=1)
    >>> h = s.flags(1000, 1, 1)[:, 0, 0]
    >>> bool(0.02 < 1 - h.mean() < 0.25)
    True
    """
    check_count(steps, "steps", 1, "an integer >= 1")
    for name, val in (("mean_on", mean_on), ("mean_off", mean_off)):
        check_mean_length(val, name)
    if seed is not None and not is_integer(seed):
        raise TypeError(f"seed: got {brief(seed)}, expected an integer >= 0 or None")
    if seed is not None and seed < 0:
        raise ValueError(f"seed: got {brief(seed)}, expected an integer >= 0 or None")
    check_indices(agents, "agents")
    check_indices(components, "components")
    ivs = random_intervals(steps, mean_on, mean_off, seed)
    if not ivs:
        return DosSchedule([])
    return DosSchedule([DosBlock(ivs, agents=agents, components=components)])
