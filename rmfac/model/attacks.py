"""Attack models: false data injection (FDI) on measurements and DoS schedules.

Signals (fixed convention): the attacked measurement of agent i is
``yt_i(k) = y_i(k) + delta_i(k)``, where delta is computed from the TRUE
outputs y; several FDI entries add up (delta = the sum of the entries'
deltas, each computed from the true y). Steps k = 0..T-1, agents
i = 0..N-1, components c = 0..n-1.

FDI models
----------
Every entry takes ``agents`` ("all" or a list of indices, default "all"),
``during`` (a list of ``[k0, k1]`` windows, steps k0 <= k < k1, default the
whole run) and ``gain`` (a multiplier of the entry's delta, default 1);
outside its agents and windows an entry contributes exactly 0.

=================  ============================================================
model              delta_c(k) of an attacked agent
=================  ============================================================
``none``           0 (:class:`FDI`)
``paper``          the paper's signal, n = 2 (:class:`PaperFDI`: ``period``, ``phase``)
``bias``           value_c (:class:`BiasFDI`)
``ramp``           slope_c (k - k0), k0 the start of the active window (:class:`RampFDI`)
``sine``           amplitude_c sin(2 pi k / period_c + phase_c) (:class:`SineFDI`)
``noise``          seeded uniform or gaussian draws (:class:`NoiseFDI`)
``scaling``        factor_c y_c, i.e. y -> (1 + factor) y (:class:`ScalingFDI`)
``replay``         recorded y_i(k0 + (k - w0) mod (k1 - k0)) - y_i(k) (:class:`ReplayFDI`)
``callable``       a Python function (:class:`FunctionFDI`; never from TOML)
=================  ============================================================

:class:`FDISum` adds entries up. The common interface of every FDI object:

- ``validate(steps, n_agents, n)``: :class:`~rmfac.errors.ScenarioError`
  naming the TOML key (the entry's ``key``, default ``"attack.fdi"``);
- the memory interface (per-agent state; only ``replay`` has one):
  ``memory_size(n)``, ``initial_memory(n)``, ``record(k, i, y_i, mem)`` and
  ``delta_agent(k, i, y_i, mem)``, both pure. An engine calls, for every step
  k = 0..T-1 in order, ``delta = delta_agent(k, i, y_i(k), mem)`` and then
  ``mem = record(k, i, y_i(k), mem)``;
- ``fdi(k, y)`` for y of shape (..., N, n) (memoryless models only; a model
  with memory raises TypeError and points to ``runner``);
- ``runner(steps, n_agents, n)``: a fresh stateful ``r(k, y) -> delta (N, n)``
  called once per step in order (:class:`FdiRunner`);
- ``describe()``: a TOML-shaped dict (a list of dicts for a sum) that
  ``rmfac.model.attacks.fdi_from_toml`` rebuilds into an equal FDI;
- ``compile(steps, n_agents, n)``: an :class:`FdiProgram` of plain arrays for
  the compiled function :func:`rmfac.model.attacks.fdi_program_delta` (None for callables).

DoS models
----------
A :class:`DosSchedule` is the union of blocks (a step is jammed if any block
jams it); :meth:`DosSchedule.flags` gives h_i(k) (1 received, 0 jammed).
Blocks: :class:`DosBlock` (``intervals``), :class:`PeriodicDos`,
:class:`RandomDos` and :class:`MarkovDos`, each for some ``agents`` and
``components``. ``rmfac.model.attacks.dos_from_toml`` reads ``[[attack.dos]]`` blocks.

Examples
--------
>>> import numpy as np
>>> from rmfac.model.attacks import BiasFDI, DosBlock, DosSchedule, PaperFDI
>>> sched = DosSchedule([DosBlock([[1, 3]], agents=[0], components=[1])])
>>> sched.flags(steps=4, n_agents=2, n=2)[:, 0, 1]
array([1., 0., 0., 1.])
>>> PaperFDI(period=1500)(0, np.zeros((3, 2))).shape
(3, 2)
>>> fdi = BiasFDI([0.5, -1.0], agents=[1], during=[[2, 4]])
>>> fdi(2, np.zeros((2, 2)))
array([[ 0. ,  0. ],
       [ 0.5, -1. ]])
>>> fdi(4, np.zeros((2, 2)))[1]
array([0., 0.])
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from rmfac.errors import ScenarioError
from rmfac.kernel import jit, lane

# ============================================================================ validation helpers


def _brief(value, limit=200):
    """repr(value) cut to ``limit`` characters."""
    r = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return r if len(r) <= limit else r[:limit - 20] + f" ... ({len(r)} characters)"


def _is_num(v):
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _is_int(v):
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _plain(v):
    """numpy scalars and arrays as Python numbers and lists; tuples as lists."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def _interval(lo, hi, lo_open, hi_open):
    return (("(" if lo_open or lo is None else "[") + ("-inf" if lo is None else f"{lo:g}") + ", "
            + ("inf" if hi is None else f"{hi:g}") + (")" if hi_open or hi is None else "]"))


def _in_range(x, lo, hi, lo_open, hi_open):
    return ((lo is None or (x > lo if lo_open else x >= lo)) and (hi is None or (x < hi if hi_open else x <= hi)))


def _number(value, key, lo=None, hi=None, lo_open=False, hi_open=False, integer=False, what=None):
    """``value`` as float (or int with ``integer``), or ScenarioError naming ``key``."""
    ok = _is_int(value) if integer else (_is_num(value) and math.isfinite(float(value)))
    if ok:
        x = int(value) if integer else float(value)
        ok = _in_range(x, lo, hi, lo_open, hi_open)
    if not ok:
        what = what or ("an integer" if integer else "a number")
        raise ScenarioError(f"{key} = {_brief(value)}: expected {what} in {_interval(lo, hi, lo_open, hi_open)}")
    return x


def _numbers(value, key, lo=None, lo_open=False):
    """One number or a non-empty list of numbers (one per component), kept as given (Python numbers)."""
    v = _plain(value)
    items = v if isinstance(v, list) else [v]
    if (isinstance(v, list) and not v) or not all(_is_num(x) for x in items):
        raise ScenarioError(f"{key}: expected one number or a list of numbers (one per component), "
                            f"got {_brief(value)}")
    if not all(math.isfinite(x) and _in_range(x, lo, None, lo_open, False) for x in items):
        what = "numbers" if isinstance(v, list) else "a number"
        raise ScenarioError(f"{key} = {_brief(v)}: expected {what} in {_interval(lo, None, lo_open, False)}")
    return v


def _vec(value, n, key):
    """A parameter of :func:`_numbers` as a float array (n,)."""
    if isinstance(value, list):
        if len(value) != n:
            what = "1 number" if n == 1 else f"{n} numbers"
            raise ScenarioError(f"{key}: expected one number or {what} (one per component), got {_brief(value)}")
        return np.array(value, dtype=float)
    return np.full(n, float(value))


def _check_indices(value, key):
    """"all" or a list of distinct integer indices (the range is checked by :func:`_index_list`)."""
    v = _plain(value)
    if isinstance(v, str) and v == "all":
        return "all"
    if not isinstance(v, list) or not all(_is_int(x) for x in v):
        raise ScenarioError(f"{key}: expected \"all\" or a list of integer indices, got {_brief(value)}")
    seen, dups = set(), set()
    for x in v:                               # O(len): a long list of agents is no quadratic check
        (dups if x in seen else seen).add(x)
    dups = sorted(dups)
    if dups:
        raise ScenarioError(f"{key}: indices {_brief(dups)} repeated (expected distinct indices)")
    return [int(x) for x in v]


def _index_list(value, size, key):
    value = _check_indices(value, key)
    if value == "all":
        return list(range(size))
    bad = [v for v in value if not 0 <= v < size]
    if bad:
        raise ScenarioError(f"{key}: indices {_brief(bad)} out of range (expected 0..{size - 1})")
    return list(value)


def _check_windows(value, key):
    """None or a list of disjoint ``[k0, k1]`` integer windows with 0 <= k0 < k1."""
    if value is None:
        return None
    v = _plain(value)
    ok = isinstance(v, list) and all(isinstance(w, list) and len(w) == 2 and all(_is_int(x) for x in w) for w in v)
    if not ok:
        raise ScenarioError(f"{key}: expected a list of [k0, k1] integer step windows (steps k0 <= k < k1, "
                            f"e.g. [[200, 600]]), got {_brief(value)}")
    ws = [[int(a), int(b)] for a, b in v]
    bad = [w for w in ws if not 0 <= w[0] < w[1]]
    if bad:
        verb = "is not a valid [k0, k1) window" if len(bad) == 1 else "are not valid [k0, k1) windows"
        raise ScenarioError(f"{key}: {_brief(bad)} {verb} (expected integers 0 <= k0 < k1)")
    s = sorted(ws)
    for a, b in zip(s, s[1:]):
        if b[0] < a[1]:
            raise ScenarioError(f"{key}: windows {a} and {b} overlap (expected disjoint [k0, k1) windows)")
    return ws


def _check_dims(steps, n_agents, n):
    for name, v in (("steps", steps), ("n_agents", n_agents), ("n", n)):
        if not _is_int(v) or v < 1:
            raise ValueError(f"{name}: expected an integer >= 1, got {v!r}")
    return int(steps), int(n_agents), int(n)


def user_array(value, shape, who):
    """``value``, what a user's callable (plant, FDI) returned, as a float array of ``shape``.

    An array with as many numbers in another layout is reshaped (as the engines always did);
    anything else raises an error naming ``who``, the expected and the got shape.

    >>> user_array([[1, 2]], (2,), "plant: f(y, u)")
    array([1., 2.])
    >>> user_array([1, 2, 3], (2,), "plant: f(y, u) of agent 0")
    Traceback (most recent call last):
    ...
    ValueError: plant: f(y, u) of agent 0: returned an array of shape (3,), expected shape (2,)
    """
    shape = tuple(int(s) for s in shape)
    try:
        a = None if value is None or isinstance(value, (str, bytes)) else np.asarray(value)
    except (TypeError, ValueError):
        a = None
    if a is None or a.dtype.kind not in "biuf":
        raise TypeError(f"{who}: returned {_brief(value)}, expected an array of numbers of shape {shape}")
    if a.shape != shape:
        if a.size != math.prod(shape):
            raise ValueError(f"{who}: returned an array of shape {a.shape}, expected shape {shape}")
        a = a.reshape(shape)
    return a.astype(float, copy=False)


def _check_size(value, name, lo=0):
    """A size argument (steps, n_agents, n) of the DoS methods: an integer >= lo."""
    if not _is_int(value):
        raise TypeError(f"{name}: got {_brief(value)}, expected an integer >= {lo}")
    if value < lo:
        raise ValueError(f"{name}: got {_brief(value)}, expected an integer >= {lo}")
    return int(value)


def _step(k):
    """A step index from an int or an integral float (python-control passes t)."""
    if _is_int(k):
        return int(k)
    if _is_num(k) and float(k).is_integer():
        return int(k)
    raise ValueError(f"fdi: expected an integer step k, got {k!r}")


# ============================================================================ the paper's signal (compiled)

@jit
def paper_fdi_time(k, period, phase):
    """The time factors of the paper's FDI at t = k + phase: cos(5 pi t/T), cos(4 pi t/T), sin(2 pi t/T)."""
    t = k + phase
    return np.cos(5 * np.pi * t / period), np.cos(4 * np.pi * t / period), np.sin(2 * np.pi * t / period)


@jit
def paper_fdi_apply(c5, c4, s2, y, out):
    """delta(k, y) of the paper for one agent (n = 2) from the time factors (compiled).

    delta_1 = 0.5 c5 sin(y1) + 0.5 c4 sin(y1) cos(y2),  delta_2 = 0.5 c5 cos(y1) + 0.5 s2 sin(y1) cos(y2).

    Parameters
    ----------
    c5, c4, s2 : float
        The time factors cos(5 pi t/T), cos(4 pi t/T), sin(2 pi t/T) (``paper_fdi_time``).
    y : ndarray, shape (2,)
        The agent's true output.
    out : ndarray, shape (2,)
        Receives delta (written in place; nothing is returned).

    Examples
    --------
    >>> out = np.empty(2)
    >>> paper_fdi_apply(1.0, 1.0, 0.0, np.array([0.0, 0.0]), out)
    >>> out.tolist()
    [0.0, 0.5]
    >>> paper_fdi_apply(1.0, 0.5, 1.0, np.array([np.pi / 2, 0.0]), out)
    >>> out.round(12).tolist()
    [0.75, 0.5]
    """
    s1 = np.sin(y[0])
    s1c2 = s1 * np.cos(y[1])
    out[0] = 0.5 * c5 * s1 + 0.5 * c4 * s1c2
    out[1] = 0.5 * c5 * np.cos(y[0]) + 0.5 * s2 * s1c2


@lane
def _paper_pair(c5, c4, s2, y0, y1):
    """The same arithmetic as :func:`paper_fdi_apply`, returned as a pair (no scratch array)."""
    s1 = np.sin(y0)
    s1c2 = s1 * np.cos(y1)
    return 0.5 * c5 * s1 + 0.5 * c4 * s1c2, 0.5 * c5 * np.cos(y0) + 0.5 * s2 * s1c2


@jit
def paper_fdi_lane(k, y, period, phase, out):
    """delta(k, y) of the paper for one agent (n = 2), at time k + phase (compiled)."""
    c5, c4, s2 = paper_fdi_time(k, period, phase)
    paper_fdi_apply(c5, c4, s2, y, out)


@jit
def _paper_fdi_lanes(k, y, period, phase, out):
    for i in range(y.shape[0]):
        paper_fdi_lane(k, y[i], period, phase, out[i])


# ============================================================================ FDI: the base class

_BUILTIN_FDI = set()


def _builtin(cls):
    _BUILTIN_FDI.add(cls)
    return cls


def _is_legacy(fdi):
    """A user subclass of :class:`FDI` written against the old API (it overrides ``__call__(k, y)``)."""
    owner = next(c for c in type(fdi).__mro__ if "__call__" in c.__dict__)
    return owner not in _BUILTIN_FDI


def _memory_error(fdi):
    return TypeError(f"{fdi.key}: the {fdi.name!r} FDI model has memory (the recorded outputs), so fdi(k, y) "
                     "cannot compute it; use r = fdi.runner(steps, n_agents, n) and call r(k, y) once per step "
                     "in order (or the memory interface initial_memory / delta_agent / record)")


@_builtin
@dataclass
class FDI:
    """The base class of FDI models, and the ``none`` model itself (delta = 0).

    Subclasses implement ``_delta(k, i, y)`` (memoryless models, y of shape
    (..., n), without masks or gain) or the memory methods. A user subclass
    that only overrides ``__call__(k, y)`` (the old API) keeps working
    through ``__call__``, ``for_agent`` and ``runner`` (it cannot be compiled).

    Parameters
    ----------
    agents : "all" or list of int, keyword-only
        The attacked agents (default "all").
    during : list of [k0, k1], keyword-only
        Disjoint windows of steps k0 <= k < k1 when the entry is active
        (default None: the whole run).
    gain : float, keyword-only
        Multiplies the entry's delta (default 1).
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.fdi"``; the
        parser gives ``"attack.fdi[j]"`` to the entries of a list).

    Examples
    --------
    >>> import numpy as np
    >>> FDI()(0, np.ones((2, 2)))
    array([[0., 0.],
           [0., 0.]])
    >>> FDI().describe()
    {'model': 'none'}
    """

    agents: object = field(default="all", kw_only=True)
    during: object = field(default=None, kw_only=True)
    gain: float = field(default=1.0, kw_only=True)
    key: str = field(default="attack.fdi", kw_only=True, compare=False, repr=False)

    name = "none"
    _params = ()            # the model's own TOML keys
    _required = ()          # ... of which these are required
    _vector_params = ()     # ... and these take one number or n numbers
    _dims = None            # (steps, n_agents, n) of the last validate()

    def __post_init__(self):
        if not isinstance(self.key, str):
            raise TypeError(f"fdi: key must be a string, got {self.key!r}")
        self.agents = _check_indices(self.agents, f"{self.key}.agents")
        self.during = _check_windows(self.during, f"{self.key}.during")
        self.gain = _number(self.gain, f"{self.key}.gain")

    # ------------------------------------------------------------------ selection

    def _windows(self):
        """The active windows as (start, stop) pairs, stop None = the end of the run."""
        if self.during is None:
            return [(0, None)]
        return [(a, b) for a, b in self.during]

    def _window(self, k):
        """The start of the active window containing step k, or None."""
        for a, b in self._windows():
            if a <= k and (b is None or k < b):
                return a
        return None

    def _agent_on(self, i):
        return self.agents == "all" or i in self.agents

    def active(self, k, i):
        """Whether the entry attacks agent ``i`` at step ``k``.

        Parameters
        ----------
        k : int
            The step (an integral float is accepted, as python-control passes t).
        i : int
            The agent.

        Returns
        -------
        bool
            ``i`` is among ``agents`` and k lies in a ``during`` window.

        Examples
        --------
        >>> f = BiasFDI(1.0, agents=[1], during=[[2, 4]])
        >>> f.active(2, 1), f.active(4, 1), f.active(2, 0)
        (True, False, False)
        """
        return self._agent_on(i) and self._window(_step(k)) is not None

    def _window_starts(self, steps):
        """(T,) int: the start of the active window containing each step, -1 outside."""
        s = np.full(steps, -1, dtype=np.int64)
        for a, b in self._windows():
            s[a:steps if b is None else min(b, steps)] = a
        return s

    def _agent_mask(self, n_agents):
        ag = np.zeros(n_agents, dtype=bool)
        ag[_index_list(self.agents, n_agents, f"{self.key}.agents")] = True
        return ag

    def mask(self, steps, n_agents):
        """Where the entry is active, for a whole run.

        Parameters
        ----------
        steps : int
            T.
        n_agents : int
            N.

        Returns
        -------
        ndarray of bool, shape (T, N)
            ``mask[k, i]`` = :meth:`active` (k, i).

        Examples
        --------
        >>> BiasFDI(1.0, agents=[0], during=[[1, 3]]).mask(4, 2).astype(int)
        array([[0, 0],
               [1, 0],
               [1, 0],
               [0, 0]])
        """
        steps, n_agents = _check_size(steps, "steps"), _check_size(n_agents, "n_agents")
        return (self._window_starts(steps) >= 0)[:, None] & self._agent_mask(n_agents)[None, :]

    # ------------------------------------------------------------------ the model core

    def _delta(self, k, i, y):
        """delta of agent ``i`` at step ``k`` without masks or gain, y of shape (..., n)."""
        if _is_legacy(self):
            got = self(k, y[..., None, :])
            return user_array(got, y.shape[:-1] + (1, y.shape[-1]),
                              f"{self.key}: {type(self).__name__}(k, y) for agent {i} at step k = {k}")[..., 0, :]
        return np.zeros_like(y)

    def _delta_mem(self, k, i, y, mem):
        return np.asarray(self._delta(k, i, y), dtype=float)

    # ------------------------------------------------------------------ validation

    def validate(self, steps, n_agents, n):
        """Check the entry against the run's sizes.

        Also records the sizes (the ``noise`` model needs the number of agents
        for :meth:`delta_agent`).

        Parameters
        ----------
        steps : int
            T >= 1.
        n_agents : int
            N >= 1.
        n : int
            The number of output components, >= 1.

        Raises
        ------
        ScenarioError
            An agent index out of range, a parameter with the wrong number of
            components, ... (naming the entry's key).

        Examples
        --------
        >>> BiasFDI([1.0, 2.0]).validate(steps=10, n_agents=2, n=2)
        >>> BiasFDI([1.0, 2.0], agents=[3]).validate(steps=10, n_agents=2, n=2)
        Traceback (most recent call last):
        ...
        rmfac.errors.ScenarioError: attack.fdi.agents: indices [3] out of range (expected 0..1)
        """
        steps, n_agents, n = _check_dims(steps, n_agents, n)
        _index_list(self.agents, n_agents, f"{self.key}.agents")
        for p in self._vector_params:
            if getattr(self, p) is not None:
                _vec(getattr(self, p), n, f"{self.key}.{p}")
        self._validate_model(steps, n_agents, n)
        self._dims = (steps, n_agents, n)

    def _validate_model(self, steps, n_agents, n):
        pass

    # ------------------------------------------------------------------ the memory interface

    def memory_size(self, n):
        """Size of the per-agent memory (0 for memoryless models).

        Parameters
        ----------
        n : int
            The number of output components.

        Returns
        -------
        int

        Examples
        --------
        >>> BiasFDI(1.0).memory_size(2), ReplayFDI(record=[0, 3]).memory_size(2)   # 3 steps of 2 numbers
        (0, 6)
        """
        return 0

    @property
    def has_memory(self):
        """Whether the model keeps a per-agent memory (then ``fdi(k, y)`` refuses; use ``runner()``).

        Examples
        --------
        >>> BiasFDI(1.0).has_memory, ReplayFDI(record=[0, 3]).has_memory
        (False, True)
        """
        return self.memory_size(1) > 0

    def initial_memory(self, n):
        """The per-agent memory before step 0.

        Parameters
        ----------
        n : int
            The number of output components.

        Returns
        -------
        ndarray, shape (memory_size(n),)
            Zeros (for every built-in model).

        Examples
        --------
        >>> ReplayFDI(record=[0, 2]).initial_memory(1), BiasFDI(1.0).initial_memory(3).shape
        (array([0., 0.]), (0,))
        """
        return np.zeros(self.memory_size(n))

    def record(self, k, i, y, mem):
        """The memory after step ``k`` of agent ``i`` (pure: ``mem`` is not modified).

        Parameters
        ----------
        k : int
            The step.
        i : int
            The agent.
        y : array_like, shape (n,)
            Agent i's true output y_i(k).
        mem : array_like, shape (memory_size(n),)
            The agent's memory before step k.

        Returns
        -------
        ndarray, shape (memory_size(n),)
            A new array (a copy of ``mem`` for memoryless models).

        Examples
        --------
        >>> f = ReplayFDI(record=[0, 2])
        >>> mem = f.record(0, 0, [3.0], f.initial_memory(1))
        >>> f.record(1, 0, [4.0], mem), f.record(2, 0, [5.0], mem)     # k = 2 is not recorded
        (array([3., 4.]), array([3., 0.]))
        """
        return np.array(mem, dtype=float)

    def delta_agent(self, k, i, y, mem):
        """delta_i(k) of one agent (pure).

        Parameters
        ----------
        k : int
            The step.
        i : int
            The agent.
        y : array_like, shape (n,)
            Agent i's true output y_i(k).
        mem : array_like, shape (memory_size(n),)
            The agent's memory before step k (``initial_memory`` at k = 0).

        Returns
        -------
        ndarray, shape (n,)
            The injected signal, masks and gain applied (zeros where inactive).

        Examples
        --------
        >>> import numpy as np
        >>> BiasFDI([0.5, 1.0], gain=2.0).delta_agent(0, 0, np.zeros(2), np.zeros(0))
        array([1., 2.])
        >>> f = ReplayFDI(record=[0, 1])                 # replays y(0) = 3 from k = 1
        >>> f.delta_agent(1, 0, [10.0], [3.0])
        array([-7.])
        """
        y = np.asarray(y, dtype=float)
        k = _step(k)
        if not self.active(k, i):
            return np.zeros_like(y)
        return self.gain * self._delta_mem(k, i, y, np.asarray(mem, dtype=float))

    # ------------------------------------------------------------------ all agents at once

    def __call__(self, k, y):
        """delta(k, y) for y of shape (..., N, n) (memoryless models)."""
        y = np.asarray(y, dtype=float)
        out = np.zeros_like(y)
        if type(self) is FDI:
            return out
        if self.has_memory:
            raise _memory_error(self)
        if y.ndim < 2:
            raise ValueError(f"{self.key}: expected y of shape (..., N, n), got shape {y.shape}")
        for i in range(y.shape[-2]):
            if self.active(k, i):
                out[..., i, :] = self.gain * np.asarray(self._delta(_step(k), i, y[..., i, :]), dtype=float)
        return out

    def for_agent(self, i):
        """delta_i(k, y_i) for agent ``i`` alone (memoryless models).

        Parameters
        ----------
        i : int
            The agent.

        Returns
        -------
        callable
            ``f(k, y_i) -> delta_i (n,)`` for y_i of shape (n,).

        Raises
        ------
        TypeError
            The model has memory (use ``runner()``).

        Examples
        --------
        >>> import numpy as np
        >>> f = BiasFDI(0.5, agents=[1]).for_agent(1)
        >>> f(0, np.zeros(2)), BiasFDI(0.5, agents=[1]).for_agent(0)(0, np.zeros(2))
        (array([0.5, 0.5]), array([0., 0.]))
        """
        if self.has_memory:
            raise _memory_error(self)
        if _is_legacy(self):
            return lambda k, yi: self(k, np.asarray(yi, dtype=float)[None, :])[0]
        empty = np.zeros(0)
        return lambda k, yi: self.delta_agent(k, i, yi, empty)

    def runner(self, steps, n_agents, n):
        """A fresh stateful runner of the FDI for one run (validates the sizes first).

        Parameters
        ----------
        steps : int
            T.
        n_agents : int
            N.
        n : int
            The number of output components.

        Returns
        -------
        FdiRunner
            ``r(k, y) -> delta (N, n)``, to be called once per step k = 0..T-1 in order
            with the true outputs y (N, n).

        Examples
        --------
        >>> import numpy as np
        >>> r = ReplayFDI(record=[0, 1]).runner(steps=3, n_agents=1, n=1)
        >>> [float(r(k, np.array([[k + 1.0]]))[0, 0]) for k in range(3)]    # replays y(0) = 1
        [0.0, -1.0, -2.0]
        """
        self.validate(steps, n_agents, n)
        return FdiRunner(self, steps, n_agents, n)

    # ------------------------------------------------------------------ composition and variants

    def leaves(self):
        """The entries of the FDI (itself for one model).

        Returns
        -------
        list of FDI
            The models that add up (nested sums flattened).

        Examples
        --------
        >>> [f.name for f in FDISum([BiasFDI(1.0), FDISum([RampFDI(0.1)])]).leaves()]
        ['bias', 'ramp']
        >>> BiasFDI(1.0).leaves()
        [BiasFDI(agents='all', during=None, gain=1.0, value=1.0)]
        """
        return [self]

    def with_paper_phase(self, phase):
        """A copy with the phase of every ``paper`` entry replaced (self when there is none).

        Parameters
        ----------
        phase : float
            The new phase, in steps (k is replaced by k + phase in the paper's signal).

        Returns
        -------
        FDI

        Examples
        --------
        >>> PaperFDI(period=200).with_paper_phase(7).phase
        7.0
        >>> f = BiasFDI(1.0)
        >>> f.with_paper_phase(7) is f
        True
        """
        return self

    def scaled(self, factor):
        """The FDI with delta multiplied by ``factor`` (every entry's ``gain`` times ``factor``).

        Parameters
        ----------
        factor : float
            The multiplier; 1 returns the FDI itself.

        Returns
        -------
        FDI
            A new model (of the same type).

        Raises
        ------
        TypeError
            An FDI that cannot be rebuilt (a user subclass of the old API).

        Examples
        --------
        >>> BiasFDI(1.0, gain=2.0).scaled(0.5).gain
        1.0
        >>> [e.gain for e in FDISum([BiasFDI(1.0), RampFDI(0.1, gain=3.0)]).scaled(2).entries]
        [2.0, 6.0]
        """
        factor = _number(factor, "fdi: factor")
        if factor == 1.0 or type(self) is FDI:
            return self
        if _is_legacy(self) or not dataclasses.is_dataclass(self):
            raise TypeError(f"{self.key}: cannot scale an FDI of type {type(self).__name__}")
        return self._replace(gain=self.gain * factor)

    def _replace(self, **changes):
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ describe / compile

    def _describe_params(self):
        return {p: _plain(getattr(self, p)) for p in self._params if getattr(self, p) is not None}

    def describe(self):
        """The entry as a TOML-shaped dict (``rmfac.model.attacks.fdi_from_toml`` rebuilds it).

        Returns
        -------
        dict or list of dict
            ``{"model": name, parameter: value, ...}`` with ``agents``, ``during`` and
            ``gain`` only when not the defaults; a sum gives the list of its entries'
            dicts; a callable ``{"model": "callable"}`` (which has no TOML form).

        Examples
        --------
        >>> BiasFDI([1.0, 2.0], agents=[0], gain=0.5).describe()
        {'model': 'bias', 'value': [1.0, 2.0], 'agents': [0], 'gain': 0.5}
        >>> fdi_from_toml(RampFDI(0.1, during=[[5, 9]]).describe()) == RampFDI(0.1, during=[[5, 9]])
        True
        """
        d = {"model": self.name}
        d.update(self._describe_params())
        if self.agents != "all":
            d["agents"] = list(self.agents)
        if self.during is not None:
            d["during"] = [list(w) for w in self.during]
        if self.gain != 1.0:
            d["gain"] = self.gain
        return d

    def compile(self, steps, n_agents, n):
        """The FDI compiled to plain arrays for :func:`rmfac.model.attacks.fdi_program_delta` (validates the sizes
        first).

        Parameters
        ----------
        steps : int
            T.
        n_agents : int
            N.
        n : int
            The number of output components.

        Returns
        -------
        FdiProgram or None
            None for models that cannot be compiled (callables, old-API subclasses).

        Examples
        --------
        >>> prog = FDISum([BiasFDI(0.5), ScalingFDI(2.0, agents=[1])]).compile(steps=3, n_agents=2, n=1)
        >>> prog.add[:, :, 0].tolist(), prog.scale[0, :, 0].tolist()
        ([[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]], [0.0, 2.0])
        >>> print(FunctionFDI(lambda k, y: y).compile(3, 2, 1))
        None
        """
        self.validate(steps, n_agents, n)
        b = _ProgramBuilder(steps, n_agents, n)
        if not self._compile(b):
            return None
        return b.program()

    def _compile(self, b):
        return not _is_legacy(self) and self._compile_into(b)

    def _compile_into(self, b):
        return type(self) is FDI


NoFDI = FDI


# ============================================================================ FDI models

@_builtin
@dataclass
class PaperFDI(FDI):
    """The paper's FDI signal (docs/algorithm.rst), for n = 2, on every agent's own y.

    delta_1 = 0.5 cos(5 pi k/T) sin(y1) + 0.5 cos(4 pi k/T) sin(y1) cos(y2),
    delta_2 = 0.5 cos(5 pi k/T) cos(y1) + 0.5 sin(2 pi k/T) sin(y1) cos(y2),

    with k replaced by k + ``phase`` (default 0; Monte Carlo runs draw random phases).

    Parameters
    ----------
    period : float
        T > 0 of the formulas, in steps (default 1500, the paper's horizon).
    phase : float
        The time shift, in steps (default 0).
    agents : "all" or list of int, keyword-only
        The attacked agents (default "all").
    during : list of [k0, k1], keyword-only
        Disjoint windows of steps k0 <= k < k1 when the entry is active
        (default None: the whole run).
    gain : float, keyword-only
        Multiplies the entry's delta (default 1).
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.fdi"``).

    Examples
    --------
    >>> import numpy as np
    >>> PaperFDI()(0, np.array([[np.pi / 2, 0.0]]))      # 0.5 + 0.5, 0.5 cos(pi/2)
    array([[1.000000e+00, 3.061617e-17]])
    >>> PaperFDI(period=200, phase=3).describe()
    {'model': 'paper', 'period': 200.0, 'phase': 3.0}
    """

    period: float = 1500.0
    phase: float = 0.0
    name = "paper"
    _params = ("period", "phase")

    def __post_init__(self):
        super().__post_init__()
        self.period = _number(self.period, f"{self.key}.period", 0, lo_open=True)
        self.phase = _number(self.phase, f"{self.key}.phase")

    def _validate_model(self, steps, n_agents, n):
        if n != 2:
            raise ScenarioError(f"{self.key}.model = 'paper': the paper's model needs n = 2 outputs, got n = {n}")

    def _lanes(self, k, y):
        if y.shape[-1] != 2:
            raise ValueError(f"fdi: the paper's model needs n = 2 outputs, got n = {y.shape[-1]}")
        lanes = np.array(y, dtype=np.float64, order="C").reshape(-1, 2)
        out = np.empty_like(lanes)
        _paper_fdi_lanes(float(k), lanes, float(self.period), float(self.phase), out)
        return out.reshape(y.shape)

    def __call__(self, k, y):
        y = np.asarray(y, dtype=np.float64)
        out = self._lanes(k, y)
        if self.agents != "all" or self.during is not None:
            on = np.array([self.active(k, i) for i in range(y.shape[-2])])
            out = np.where(on[:, None], out, 0.0)
        return out if self.gain == 1.0 else self.gain * out

    def _delta(self, k, i, y):
        return self._lanes(k, y)

    def _describe_params(self):
        d = {"period": self.period}
        if self.phase:
            d["phase"] = self.phase
        return d

    def with_paper_phase(self, phase):
        return self._replace(phase=_number(phase, f"{self.key}.phase"))

    def _compile_into(self, b):
        b.paper(self.period, self.phase, self.gain * self.mask(b.T, b.N))
        return True


class _TimeFDI(FDI):
    """A model whose delta depends on (k, i) only: compiled into the ``add`` table."""

    def _table(self, steps, n_agents, n):
        """(T, N, n) unmasked delta (without the gain)."""
        raise NotImplementedError

    def _compile_into(self, b):
        b.add_term(self.gain * self._table(b.T, b.N, b.n), self.mask(b.T, b.N))
        return True


@_builtin
@dataclass
class BiasFDI(_TimeFDI):
    """A constant bias: delta_c = value_c (one number or n numbers).

    Parameters
    ----------
    value : float or list of float
        value_c: one number for every component, or n numbers.
    agents : "all" or list of int, keyword-only
        The attacked agents (default "all").
    during : list of [k0, k1], keyword-only
        Disjoint windows of steps k0 <= k < k1 when the entry is active
        (default None: the whole run).
    gain : float, keyword-only
        Multiplies the entry's delta (default 1).
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.fdi"``).

    Examples
    --------
    >>> import numpy as np
    >>> BiasFDI(0.3)(5, np.zeros((1, 2)))
    array([[0.3, 0.3]])
    """

    value: object
    name = "bias"
    _params = ("value",)
    _required = ("value",)
    _vector_params = ("value",)

    def __post_init__(self):
        super().__post_init__()
        self.value = _numbers(self.value, f"{self.key}.value")

    def _delta(self, k, i, y):
        return np.broadcast_to(_vec(self.value, y.shape[-1], f"{self.key}.value"), y.shape).copy()

    def _table(self, steps, n_agents, n):
        return np.broadcast_to(_vec(self.value, n, f"{self.key}.value"), (steps, n_agents, n))


@_builtin
@dataclass
class RampFDI(_TimeFDI):
    """A ramp: delta_c(k) = slope_c (k - k0), k0 the start of the active ``during``
    window containing k (0 when ``during`` is omitted).

    Parameters
    ----------
    slope : float or list of float
        slope_c per step: one number for every component, or n numbers.
    agents : "all" or list of int, keyword-only
        The attacked agents (default "all").
    during : list of [k0, k1], keyword-only
        Disjoint windows of steps k0 <= k < k1 when the entry is active
        (default None: the whole run).
    gain : float, keyword-only
        Multiplies the entry's delta (default 1).
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.fdi"``).

    Examples
    --------
    >>> import numpy as np
    >>> f = RampFDI([1.0, -0.5], during=[[10, 20]])
    >>> f(13, np.zeros((1, 2)))
    array([[ 3. , -1.5]])
    """

    slope: object
    name = "ramp"
    _params = ("slope",)
    _required = ("slope",)
    _vector_params = ("slope",)

    def __post_init__(self):
        super().__post_init__()
        self.slope = _numbers(self.slope, f"{self.key}.slope")

    def _delta(self, k, i, y):
        s = _vec(self.slope, y.shape[-1], f"{self.key}.slope")
        return np.broadcast_to(s * float(k - self._window(k)), y.shape).copy()

    def _table(self, steps, n_agents, n):
        s = _vec(self.slope, n, f"{self.key}.slope")
        dk = (np.arange(steps) - self._window_starts(steps)).astype(float)
        return np.broadcast_to(s[None, None, :] * dk[:, None, None], (steps, n_agents, n))


@_builtin
@dataclass
class SineFDI(_TimeFDI):
    """A sinusoid: delta_c(k) = amplitude_c sin(2 pi k / period_c + phase_c).

    ``amplitude`` and ``period`` (> 0) are required, ``phase`` (radians)
    defaults to 0; each is one number or n numbers.

    Parameters
    ----------
    amplitude : float or list of float
        amplitude_c.
    period : float or list of float
        period_c > 0, in steps.
    phase : float or list of float
        phase_c in radians (default 0).
    agents : "all" or list of int, keyword-only
        The attacked agents (default "all").
    during : list of [k0, k1], keyword-only
        Disjoint windows of steps k0 <= k < k1 when the entry is active
        (default None: the whole run).
    gain : float, keyword-only
        Multiplies the entry's delta (default 1).
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.fdi"``).

    Examples
    --------
    >>> import numpy as np
    >>> SineFDI(amplitude=2.0, period=8)(2, np.zeros((1, 1)))     # 2 sin(pi/2)
    array([[2.]])
    """

    amplitude: object
    period: object
    phase: object = 0.0
    name = "sine"
    _params = ("amplitude", "period", "phase")
    _required = ("amplitude", "period")
    _vector_params = ("amplitude", "period", "phase")

    def __post_init__(self):
        super().__post_init__()
        self.amplitude = _numbers(self.amplitude, f"{self.key}.amplitude")
        self.period = _numbers(self.period, f"{self.key}.period", 0, lo_open=True)
        self.phase = _numbers(self.phase, f"{self.key}.phase")

    def _vecs(self, n):
        return (_vec(self.amplitude, n, f"{self.key}.amplitude"), _vec(self.period, n, f"{self.key}.period"),
                _vec(self.phase, n, f"{self.key}.phase"))

    def _delta(self, k, i, y):
        a, T, ph = self._vecs(y.shape[-1])
        return np.broadcast_to(a * np.sin(2 * np.pi * k / T + ph), y.shape).copy()

    def _table(self, steps, n_agents, n):
        a, T, ph = self._vecs(n)
        ks = np.arange(steps, dtype=float)[:, None]
        return np.broadcast_to((a * np.sin(2 * np.pi * ks / T + ph))[:, None, :], (steps, n_agents, n))


@_builtin
@dataclass
class NoiseFDI(_TimeFDI):
    """Seeded random injection.

    ``distribution = "uniform"`` with ``bound`` a_c: U(-a_c, a_c); or
    ``distribution = "gaussian"`` with ``std`` s_c and an optional ``bound``
    (values clipped to [-bound, bound]). The draws are fixed by ``seed``:
    ``rng = numpy.random.default_rng(seed)`` then one call
    ``rng.uniform(-a, a, size=(T, N, n))`` (or ``rng.normal(0.0, s, size=(T, N, n))``)
    with a, s of shape (n,); the value of (k, i, c) is element [k, i, c]
    whatever agents and windows are selected (the mask is applied after
    drawing) and whatever T is (numpy fills the array in order, so a longer
    draw starts with the same values).

    Parameters
    ----------
    distribution : {"uniform", "gaussian"}
        The law of the draws (default "uniform").
    bound : float or list of float, optional
        a_c >= 0: required for "uniform" (U(-a_c, a_c)); for "gaussian" the
        clipping bound (default None: no clipping).
    std : float or list of float, optional
        s_c >= 0, the standard deviation: required for "gaussian", refused for "uniform".
    seed : int
        >= 0, for ``numpy.random.default_rng`` (default 0).
    agents : "all" or list of int, keyword-only
        The attacked agents (default "all").
    during : list of [k0, k1], keyword-only
        Disjoint windows of steps k0 <= k < k1 when the entry is active
        (default None: the whole run).
    gain : float, keyword-only
        Multiplies the entry's delta (default 1).
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.fdi"``).

    Examples
    --------
    >>> import numpy as np
    >>> f = NoiseFDI("uniform", bound=0.1, seed=3)
    >>> ref = np.random.default_rng(3).uniform(-0.1, 0.1, size=(10, 2, 1))
    >>> bool(np.array_equal(f(4, np.zeros((2, 1))), ref[4]))
    True
    """

    distribution: str = "uniform"
    bound: object = None
    std: object = None
    seed: int = 0
    name = "noise"
    _params = ("distribution", "bound", "std", "seed")
    _vector_params = ("bound", "std")

    def __post_init__(self):
        super().__post_init__()
        k = self.key
        if self.distribution not in ("uniform", "gaussian"):
            raise ScenarioError(f"{k}.distribution = {_brief(self.distribution)}: expected one of "
                                "['uniform', 'gaussian']")
        if self.distribution == "uniform":
            if self.bound is None:
                raise ScenarioError(f"{k}.bound: required for distribution = 'uniform' (U(-bound, bound))")
            if self.std is not None:
                raise ScenarioError(f"{k}.std = {_brief(self.std)}: only for distribution = 'gaussian' "
                                    "(a uniform noise takes bound)")
        elif self.std is None:
            raise ScenarioError(f"{k}.std: required for distribution = 'gaussian'")
        if self.bound is not None:
            self.bound = _numbers(self.bound, f"{k}.bound", 0)
        if self.std is not None:
            self.std = _numbers(self.std, f"{k}.std", 0)
        self.seed = _number(self.seed, f"{k}.seed", 0, integer=True)
        self._cache = {}

    def _draws(self, n_agents, n, rows):
        """The draw array (>= rows, N, n) (cached; a longer draw extends a shorter one)."""
        got = self._cache.get((n_agents, n))
        if got is None or got.shape[0] < rows:
            T = self._dims[0] if self._dims is not None and self._dims[1:] == (n_agents, n) else 0
            size = max(rows, T, 2 * (0 if got is None else got.shape[0]))
            rng = np.random.default_rng(self.seed)
            if self.distribution == "uniform":
                a = _vec(self.bound, n, f"{self.key}.bound")
                x = rng.uniform(-a, a, size=(size, n_agents, n))
            else:
                x = rng.normal(0.0, _vec(self.std, n, f"{self.key}.std"), size=(size, n_agents, n))
                if self.bound is not None:
                    b = _vec(self.bound, n, f"{self.key}.bound")
                    x = np.clip(x, -b, b)
            self._cache[(n_agents, n)] = got = x
        return got

    def _delta(self, k, i, y):
        if self._dims is None:
            raise RuntimeError(f"{self.key}: the noise model needs the number of agents: call "
                               "validate(steps, n_agents, n) (or runner() / compile()) first")
        return np.broadcast_to(self._draws(self._dims[1], y.shape[-1], k + 1)[k, i], y.shape).copy()

    def __call__(self, k, y):
        y = np.asarray(y, dtype=float)
        if y.ndim < 2:
            raise ValueError(f"{self.key}: expected y of shape (..., N, n), got shape {y.shape}")
        k = _step(k)
        N, n = y.shape[-2:]
        on = np.array([self.active(k, i) for i in range(N)])
        row = np.where(on[:, None], self.gain * self._draws(N, n, k + 1)[k], 0.0)
        return np.broadcast_to(row, y.shape).copy()

    def _table(self, steps, n_agents, n):
        return self._draws(n_agents, n, steps)[:steps]


@_builtin
@dataclass
class ScalingFDI(FDI):
    """Scaling: y -> (1 + factor) y, i.e. delta_c = factor_c y_c.

    Parameters
    ----------
    factor : float or list of float
        factor_c: one number for every component, or n numbers.
    agents : "all" or list of int, keyword-only
        The attacked agents (default "all").
    during : list of [k0, k1], keyword-only
        Disjoint windows of steps k0 <= k < k1 when the entry is active
        (default None: the whole run).
    gain : float, keyword-only
        Multiplies the entry's delta (default 1).
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.fdi"``).

    Examples
    --------
    >>> import numpy as np
    >>> ScalingFDI([0.5, -1.0])(0, np.array([[2.0, 3.0]]))
    array([[ 1., -3.]])
    """

    factor: object
    name = "scaling"
    _params = ("factor",)
    _required = ("factor",)
    _vector_params = ("factor",)

    def __post_init__(self):
        super().__post_init__()
        self.factor = _numbers(self.factor, f"{self.key}.factor")

    def _delta(self, k, i, y):
        return _vec(self.factor, y.shape[-1], f"{self.key}.factor") * y

    def _compile_into(self, b):
        a = self.gain * _vec(self.factor, b.n, f"{self.key}.factor")
        b.scale_term(np.broadcast_to(a, (b.T, b.N, b.n)), self.mask(b.T, b.N))
        return True


@_builtin
@dataclass
class ReplayFDI(FDI):
    """Replay: a recording of the true outputs replaces the measurement.

    ``record = [k0, k1]``: y_i(k) for k0 <= k < k1 is recorded for every
    attacked agent. During each ``during`` window (default ``[[k1, T]]``;
    every window must start at k >= k1) the measurement is the recording,
    looped from the window's start w0:
    yt_i(k) = y_i(k0 + (k - w0) mod (k1 - k0)), i.e.
    delta_i(k) = y_i(k0 + (k - w0) mod (k1 - k0)) - y_i(k).

    The model has memory (the recording, (k1 - k0) n numbers per agent):
    use ``runner()`` or the memory interface, not ``fdi(k, y)``. The
    window is the constructor's ``record`` and the attribute
    ``recording`` (``record`` is the memory interface's method).

    Parameters
    ----------
    record : [k0, k1]
        The recorded steps k0 <= k < k1 (integers 0 <= k0 < k1); required.
    agents : "all" or list of int, keyword-only
        The attacked agents (default "all").
    during : list of [k0, k1], keyword-only
        Disjoint windows of steps k0 <= k < k1 when the entry is active
        (default None: ``[[k1, T]]``); each must start at k >= k1.
    gain : float, keyword-only
        Multiplies the entry's delta (default 1).
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.fdi"``).

    Examples
    --------
    >>> import numpy as np
    >>> f = ReplayFDI(record=[0, 2])                  # replays y(0), y(1), y(0), ... from k = 2
    >>> r = f.runner(steps=5, n_agents=1, n=1)
    >>> [float(r(k, np.array([[10.0 * k]]))[0, 0]) for k in range(5)]
    [0.0, 0.0, -20.0, -20.0, -40.0]
    """

    recording: object = None
    name = "replay"
    _params = ("record",)
    _required = ("record",)

    def __init__(self, record=None, *, agents="all", during=None, gain=1.0, key="attack.fdi"):
        self.recording, self.agents, self.during, self.gain, self.key = record, agents, during, gain, key
        self.__post_init__()

    def __post_init__(self):
        super().__post_init__()
        r = _plain(self.recording)
        if not (isinstance(r, list) and len(r) == 2 and all(_is_int(x) for x in r) and 0 <= r[0] < r[1]):
            raise ScenarioError(f"{self.key}.record: expected [k0, k1] with integers 0 <= k0 < k1 (the recorded "
                                f"steps k0 <= k < k1), got {_brief(self.recording)}")
        self.recording = [int(r[0]), int(r[1])]
        for w in self.during or []:
            if w[0] < self.recording[1]:
                raise ScenarioError(f"{self.key}.during: window {w} starts before the recording ends (record = "
                                    f"{self.recording}; expected windows starting at k >= {self.recording[1]})")

    @property
    def length(self):
        """k1 - k0, the number of recorded steps.

        Examples
        --------
        >>> ReplayFDI(record=[10, 25]).length
        15
        """
        return self.recording[1] - self.recording[0]

    def _replace(self, **changes):
        kw = {"record": self.recording, "agents": self.agents, "during": self.during, "gain": self.gain,
              "key": self.key}
        kw.update(changes)
        return ReplayFDI(**kw)

    def _describe_params(self):
        return {"record": list(self.recording)}

    def _windows(self):
        if self.during is None:
            return [(self.recording[1], None)]
        return super()._windows()

    def memory_size(self, n):
        return self.length * n

    def record(self, k, i, y, mem):
        mem = np.array(mem, dtype=float)
        y = np.asarray(y, dtype=float)
        j = _step(k) - self.recording[0]
        if 0 <= j < self.length and self._agent_on(i):
            n = y.shape[-1]
            mem[j * n:(j + 1) * n] = y
        return mem

    def _delta_mem(self, k, i, y, mem):
        n = y.shape[-1]
        j = (k - self._window(k)) % self.length
        return mem[j * n:(j + 1) * n] - y

    def _delta(self, k, i, y):
        raise _memory_error(self)

    def __call__(self, k, y):
        raise _memory_error(self)

    def _compile_into(self, b):
        k0 = self.recording[0]
        starts = self._window_starts(b.T)
        ks = np.arange(b.T)
        src = np.where(starts >= 0, k0 + (ks - starts) % self.length, -1)
        b.replay(k0, self.length, src, self._agent_mask(b.N), self.gain)
        return True


@_builtin
class FunctionFDI(FDI):
    """A user's FDI given as Python code (never from TOML).

    Parameters
    ----------
    delta : callable or list of callables
        With ``signature="ky"`` (default, the original form): one callable
        ``delta(k, y_i)`` used for every agent, or a list with one callable
        per agent (None for an agent that is not attacked). With
        ``signature="kiy"``: one callable ``delta(k, i, y_i)`` that also
        receives the agent index. y_i is a copy of agent i's true output
        (n,); the callable returns (n,).
    signature : {"ky", "kiy"}
        Which call form ``delta`` has (explicit: no signature sniffing).
    agents, during, gain, key : see :class:`FDI`

    Examples
    --------
    >>> import numpy as np
    >>> fdi = FunctionFDI(lambda k, y: 0.1 * y)
    >>> fdi(3, np.ones((2, 2)))
    array([[0.1, 0.1],
           [0.1, 0.1]])
    >>> FunctionFDI(lambda k, i, y: np.full(2, 10.0 * i + k), signature="kiy")(1, np.zeros((2, 2)))
    array([[ 1.,  1.],
           [11., 11.]])
    """

    name = "callable"

    def __init__(self, delta, signature="ky", *, agents="all", during=None, gain=1.0, key="attack.fdi"):
        if signature not in ("ky", "kiy"):
            raise ValueError(f"fdi: signature = {signature!r}: expected 'ky' (delta(k, y_i)) or 'kiy' "
                             "(delta(k, i, y_i))")
        if signature == "ky":
            if not callable(delta) and not (isinstance(delta, (list, tuple)) and
                                            all(d is None or callable(d) for d in delta)):
                raise TypeError(f"fdi: expected a callable delta(k, y) or a list of them, got {delta!r}")
        elif not callable(delta):
            raise TypeError(f"fdi: expected a callable delta(k, i, y) with signature='kiy', got {delta!r}")
        self.delta = delta
        self.signature = signature
        self.agents, self.during, self.gain, self.key = agents, during, gain, key
        FDI.__post_init__(self)

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return (self.delta == other.delta and self.signature == other.signature and self.agents == other.agents
                and self.during == other.during and self.gain == other.gain)

    __hash__ = None

    def __repr__(self):
        return (f"FunctionFDI({self.delta!r}, signature={self.signature!r}, agents={self.agents!r}, "
                f"during={self.during!r}, gain={self.gain!r})")

    def _fn(self, i):
        if not isinstance(self.delta, (list, tuple)):
            return self.delta
        if not 0 <= i < len(self.delta):
            raise ValueError(f"fdi: no callable for agent {i} (the list has {len(self.delta)} entries, "
                             "expected one per agent)")
        return self.delta[i]

    def _delta(self, k, i, y):
        fn = self._fn(i)
        if fn is None:
            return np.zeros_like(y)
        n = y.shape[-1]
        out = np.empty_like(y)
        for idx in np.ndindex(y.shape[:-1]):
            yi = y[idx].copy()
            r = fn(k, i, yi) if self.signature == "kiy" else fn(k, yi)
            call = "delta(k, i, y_i)" if self.signature == "kiy" else "delta(k, y_i)"
            out[idx] = user_array(r, (n,), f"{self.key}: the FDI callable {call} for agent {i} at step k = {k}")
        return out

    def _validate_model(self, steps, n_agents, n):
        if isinstance(self.delta, (list, tuple)) and len(self.delta) != n_agents:
            raise ScenarioError(f"{self.key}: got {len(self.delta)} callables for {n_agents} agents (expected one "
                                "per agent, None for an agent that is not attacked)")

    def __call__(self, k, y):
        y = np.asarray(y, dtype=float)
        if isinstance(self.delta, (list, tuple)) and len(self.delta) != y.shape[-2]:
            raise ValueError(f"fdi: got {len(self.delta)} callables for {y.shape[-2]} agents "
                             "(expected one per agent, None for an agent that is not attacked)")
        return super().__call__(k, y)

    def for_agent(self, i):
        self._fn(i)
        return super().for_agent(i)

    def scaled(self, factor):
        factor = _number(factor, "fdi: factor")
        if factor == 1.0:
            return self
        return FunctionFDI(self.delta, self.signature, agents=self.agents, during=self.during,
                           gain=self.gain * factor, key=self.key)

    def describe(self):
        return {"model": "callable"}

    def _compile_into(self, b):
        return False


@_builtin
@dataclass
class FDISum(FDI):
    """The sum of FDI entries: delta = sum of the entries' deltas (each from the true y).

    The memory of an agent is the concatenation of the entries' memories.

    Parameters
    ----------
    entries : list
        The entries: anything ``rmfac.model.attacks.make_fdi`` accepts (FDI models, "paper", callables, ...).
    agents, during, gain
        Not taken by a sum (they must keep their defaults "all", None and 1): give them to its entries.
    key : str, keyword-only
        The TOML key named by error messages (default ``"attack.fdi"``).

    Examples
    --------
    >>> import numpy as np
    >>> s = FDISum([BiasFDI(1.0), ScalingFDI(0.5, agents=[1])])
    >>> s(0, np.array([[2.0], [2.0]]))
    array([[1.],
           [2.]])
    >>> s.describe()
    [{'model': 'bias', 'value': 1.0}, {'model': 'scaling', 'factor': 0.5, 'agents': [1]}]
    """

    entries: list = field(default_factory=list)
    name = "sum"

    def __post_init__(self):
        super().__post_init__()
        if self.agents != "all" or self.during is not None or self.gain != 1.0:
            raise ScenarioError(f"{self.key}: a sum of FDI entries takes no agents, during or gain "
                                "(give them to its entries)")
        if not isinstance(self.entries, (list, tuple)):
            raise TypeError(f"FDISum: expected a list of FDI entries, got {_brief(self.entries)}")
        self.entries = [make_fdi(e) for e in self.entries]

    def leaves(self):
        return [leaf for e in self.entries for leaf in e.leaves()]

    def validate(self, steps, n_agents, n):
        steps, n_agents, n = _check_dims(steps, n_agents, n)
        for e in self.entries:
            e.validate(steps, n_agents, n)
        self._dims = (steps, n_agents, n)

    def _sizes(self, n):
        return [e.memory_size(n) for e in self.entries]

    def memory_size(self, n):
        return sum(self._sizes(n))

    def initial_memory(self, n):
        return np.concatenate([np.zeros(0)] + [np.asarray(e.initial_memory(n), dtype=float) for e in self.entries])

    def _split(self, mem, n):
        offs = np.cumsum([0] + self._sizes(n))
        return [mem[a:b] for a, b in zip(offs[:-1], offs[1:])]

    def record(self, k, i, y, mem):
        y = np.asarray(y, dtype=float)
        parts = self._split(np.asarray(mem, dtype=float), y.shape[-1])
        new = [np.asarray(e.record(k, i, y, m), dtype=float) for e, m in zip(self.entries, parts)]
        return np.concatenate([np.zeros(0)] + new)

    def delta_agent(self, k, i, y, mem):
        y = np.asarray(y, dtype=float)
        out = np.zeros_like(y)
        for e, m in zip(self.entries, self._split(np.asarray(mem, dtype=float), y.shape[-1])):
            out = out + e.delta_agent(k, i, y, m)
        return out

    def __call__(self, k, y):
        y = np.asarray(y, dtype=float)
        for e in self.entries:
            if e.has_memory:
                raise _memory_error(e)
        out = np.zeros_like(y)
        for e in self.entries:
            out = out + e(k, y)
        return out

    def for_agent(self, i):
        for e in self.entries:
            if e.has_memory:
                raise _memory_error(e)
        empty = np.zeros(0)
        return lambda k, yi: self.delta_agent(k, i, yi, empty)

    def with_paper_phase(self, phase):
        new = [e.with_paper_phase(phase) for e in self.entries]
        if all(a is b for a, b in zip(new, self.entries)):
            return self
        return FDISum(new, key=self.key)

    def scaled(self, factor):
        factor = _number(factor, "fdi: factor")
        if factor == 1.0:
            return self
        return FDISum([e.scaled(factor) for e in self.entries], key=self.key)

    def describe(self):
        out = []
        for e in self.entries:
            d = e.describe()
            out.extend(d if isinstance(d, list) else [d])
        return out

    def _compile_into(self, b):
        return all(e._compile(b) for e in self.entries)


# ============================================================================ the stateful runner

class FdiRunner:
    """A stateful FDI for one run: ``r(k, y) -> delta (N, n)``, called once per
    step in order k = 0..T-1 with the true outputs y (N, n).

    Built on the memory interface (one memory per agent, :attr:`memory`); an
    old-style subclass of :class:`FDI` (overriding only ``__call__``) is
    called as ``fdi(k, y)``. Make one with :meth:`FDI.runner`.
    """

    def __init__(self, fdi, steps, n_agents, n):
        self.fdi, self.steps, self.n_agents, self.n = fdi, steps, n_agents, n
        self.k = 0
        self.legacy = _is_legacy(fdi)
        self.memory = [np.asarray(fdi.initial_memory(n), dtype=float) for _ in range(n_agents)]

    def __call__(self, k, y):
        k = _step(k)
        if k != self.k or k >= self.steps:
            raise ValueError(f"fdi runner: expected step {self.k} (call it once per step k = 0..{self.steps - 1} "
                             f"in order), got k = {k}")
        y = np.asarray(y, dtype=float)
        if y.shape != (self.n_agents, self.n):
            raise ValueError(f"fdi runner: expected y of shape {(self.n_agents, self.n)}, got {y.shape}")
        self.k += 1
        if self.legacy:
            return user_array(self.fdi(k, y), y.shape,
                              f"{self.fdi.key}: {type(self.fdi).__name__}(k, y) at step k = {k}")
        out = np.empty_like(y)
        for i in range(self.n_agents):
            out[i] = self.fdi.delta_agent(k, i, y[i], self.memory[i])
            self.memory[i] = self.fdi.record(k, i, y[i], self.memory[i])
        return out


# ============================================================================ the compiled program

class FdiProgram(NamedTuple):
    """An FDI compiled to plain arrays for :func:`fdi_program_delta`.

    Attributes
    ----------
    add : ndarray (T, N, n)
        The sum of the time-only terms (bias, ramp, sine, noise), masks and gains applied.
    scale : ndarray (T, N, n)
        The sum of the scaling factors (delta += scale y), masks and gains applied.
    paper_period, paper_phase : ndarray (P,)
        The ``paper`` entries.
    paper_mask : ndarray (P, T, N) float
        The gain of each paper entry where it is active, 0 elsewhere.
    rep_k0, rep_len : ndarray (R,) int64
        The ``replay`` entries: first recorded step and recording length.
    rep_src : ndarray (R, T) int64
        The replayed step k0 + (k - w0) mod len at step k, -1 when inactive.
    rep_agents : ndarray (R, N) bool
        The attacked (and recorded) agents of each replay entry.
    rep_gain : ndarray (R,)
        The gain of each replay entry.

    The replay memory of one variant is an array (R, max(rep_len), N, n)
    (``rmfac.model.attacks.fdi_memory``).

    Parameters
    ----------
    add, scale, paper_period, paper_phase, paper_mask, rep_k0, rep_len, rep_src, rep_agents, rep_gain
        The fields above, in this order (T steps, N agents, n output components, P paper and R
        replay entries). Programs are made by :meth:`rmfac.FDI.compile`, not by hand.

    Examples
    --------
    >>> prog = BiasFDI([0.5, -1.0], agents=[1]).compile(steps=5, n_agents=2, n=2)
    >>> prog.add.shape, prog.add[0].tolist()
    ((5, 2, 2), [[0.0, 0.0], [0.5, -1.0]])
    >>> prog.paper_mask.shape, prog.rep_src.shape       # no paper entry (P = 0), no replay (R = 0)
    ((0, 5, 2), (0, 5))
    >>> PaperFDI().compile(5, 2, 2).paper_mask.shape    # P = 1, active (gain 1) at every step
    (1, 5, 2)
    """

    add: np.ndarray
    scale: np.ndarray
    paper_period: np.ndarray
    paper_phase: np.ndarray
    paper_mask: np.ndarray
    rep_k0: np.ndarray
    rep_len: np.ndarray
    rep_src: np.ndarray
    rep_agents: np.ndarray
    rep_gain: np.ndarray


class _ProgramBuilder:
    def __init__(self, steps, n_agents, n):
        self.T, self.N, self.n = steps, n_agents, n
        self.add = np.zeros((steps, n_agents, n))
        self.scale = np.zeros((steps, n_agents, n))
        self.papers, self.replays = [], []

    def add_term(self, term, mask):
        self.add = self.add + np.where(mask[:, :, None], term, 0.0)

    def scale_term(self, term, mask):
        self.scale = self.scale + np.where(mask[:, :, None], term, 0.0)

    def paper(self, period, phase, weight):
        self.papers.append((float(period), float(phase), np.asarray(weight, dtype=float)))

    def replay(self, k0, length, src, agents, gain):
        self.replays.append((int(k0), int(length), np.asarray(src, dtype=np.int64), np.asarray(agents, dtype=bool),
                             float(gain)))

    def program(self):
        T, N = self.T, self.N
        P, R = self.papers, self.replays
        c = np.ascontiguousarray
        return FdiProgram(
            add=c(self.add), scale=c(self.scale),
            paper_period=np.array([p[0] for p in P], dtype=float),
            paper_phase=np.array([p[1] for p in P], dtype=float),
            paper_mask=c(np.stack([p[2] for p in P])) if P else np.zeros((0, T, N)),
            rep_k0=np.array([r[0] for r in R], dtype=np.int64),
            rep_len=np.array([r[1] for r in R], dtype=np.int64),
            rep_src=c(np.stack([r[2] for r in R])) if R else np.zeros((0, T), dtype=np.int64),
            rep_agents=c(np.stack([r[3] for r in R])) if R else np.zeros((0, N), dtype=bool),
            rep_gain=np.array([r[4] for r in R], dtype=float))


def fdi_memory(prog, variants=None, n_agents=None, n=None):
    """The replay memory of a program, zeros (R, maxlen, N, n), or (B, R, maxlen, N, n) for B ``variants``.

    ``n_agents`` and ``n``, when given, are checked against the program.

    >>> prog = ReplayFDI(record=[0, 3]).compile(10, 2, 1)
    >>> fdi_memory(prog, 4).shape
    (4, 1, 3, 2, 1)
    """
    _, N, nn = prog.add.shape
    if (n_agents is not None and n_agents != N) or (n is not None and n != nn):
        raise ValueError(f"fdi_memory: the program is for N = {N}, n = {nn}, got n_agents = {n_agents}, n = {n}")
    R = prog.rep_k0.shape[0]
    maxlen = int(prog.rep_len.max()) if R else 0
    shape = (R, maxlen, N, nn)
    return np.zeros(shape if variants is None else (int(variants),) + shape)


fdi_program_memory = fdi_memory


@jit
def fdi_program_delta(prog, k, y, mem, phase_override, use_phase_override, out):
    """delta (N, n) of every agent at step ``k`` for a compiled :class:`FdiProgram` (numba).

    Parameters
    ----------
    prog : FdiProgram
    k : int
        The step, called for k = 0..T-1 in order (the replay memory is updated).
    y : ndarray (N, n)
        The true outputs.
    mem : ndarray (R, maxlen, N, n)
        This variant's replay memory (``rmfac.model.attacks.fdi_memory``), updated in place.
    phase_override : float
        With ``use_phase_override``, the phase of every paper entry.
    use_phase_override : bool
    out : ndarray (N, n)
        Receives delta (must not alias ``y``).

    Notes
    -----
    delta starts at 0.0 and only active terms are added, so a program of a
    single paper entry on every agent gives exactly :func:`paper_fdi_apply`.

    Examples
    --------
    The paper's FDI on N = 3 agents (n = 2) at step 4 equals the one-agent lane:

    >>> prog = PaperFDI().compile(10, 3, 2)
    >>> mem = fdi_memory(prog)                  # no replay entry: shape (0, 0, 3, 2)
    >>> y, out = np.ones((3, 2)), np.empty((3, 2))
    >>> fdi_program_delta(prog, 4, y, mem, 0.0, False, out)
    >>> out.round(6).tolist()
    [[0.647563, 0.273723], [0.647563, 0.273723], [0.647563, 0.273723]]
    >>> ref = np.empty(2)
    >>> paper_fdi_lane(4, y[0], PaperFDI().period, PaperFDI().phase, ref)
    >>> bool(np.array_equal(out[0], ref))
    True
    """
    N, n = y.shape
    for i in range(N):
        for c in range(n):
            d = 0.0 + prog.add[k, i, c]
            s = prog.scale[k, i, c]
            if s != 0.0:
                d += s * y[i, c]
            out[i, c] = d
    for p in range(prog.paper_period.shape[0]):
        on = False
        for i in range(N):
            if prog.paper_mask[p, k, i] != 0.0:
                on = True
        if on:
            ph = phase_override if use_phase_override else prog.paper_phase[p]
            c5, c4, s2 = paper_fdi_time(k, prog.paper_period[p], ph)
            for i in range(N):
                w = prog.paper_mask[p, k, i]
                if w != 0.0:
                    d0, d1 = _paper_pair(c5, c4, s2, y[i, 0], y[i, 1])
                    if w == 1.0:
                        out[i, 0] += d0
                        out[i, 1] += d1
                    else:
                        out[i, 0] += w * d0
                        out[i, 1] += w * d1
    for r in range(prog.rep_k0.shape[0]):
        src = prog.rep_src[r, k]
        g = prog.rep_gain[r]
        k0 = prog.rep_k0[r]
        if src >= 0:
            j = src - k0
            for i in range(N):
                if prog.rep_agents[r, i]:
                    for c in range(n):
                        out[i, c] += g * (mem[r, j, i, c] - y[i, c])
        j = k - k0
        if 0 <= j < prog.rep_len[r]:
            for i in range(N):
                if prog.rep_agents[r, i]:
                    for c in range(n):
                        mem[r, j, i, c] = y[i, c]


# ============================================================================ building FDI objects

FDI_MODELS = {"none": FDI, "paper": PaperFDI, "bias": BiasFDI, "ramp": RampFDI, "sine": SineFDI,
              "noise": NoiseFDI, "scaling": ScalingFDI, "replay": ReplayFDI}
_FDI_COMMON = ("model", "agents", "during", "gain")


def make_fdi(spec) -> FDI:
    """An FDI from None, "none", "paper", an :class:`FDI`, a callable, a TOML-shaped dict or a list.

    A list of callables and None only is today's per-agent
    :class:`FunctionFDI` (one callable per agent); any other list is an
    :class:`FDISum` of its items (each through ``rmfac.model.attacks.make_fdi``).

    >>> make_fdi([BiasFDI(1.0), "paper"]).describe()
    [{'model': 'bias', 'value': 1.0}, {'model': 'paper', 'period': 1500.0}]
    """
    if spec is None or (isinstance(spec, str) and spec == "none"):
        return FDI()
    if isinstance(spec, str):
        if spec == "paper":
            return PaperFDI()
        raise ValueError(f"fdi: unknown model name {spec!r} (a name may be 'none' or 'paper'; other models take "
                         "parameters: use their classes or a TOML-shaped dict)")
    if isinstance(spec, FDI):
        return spec
    if isinstance(spec, dict):
        return fdi_from_toml(spec)
    if isinstance(spec, (list, tuple)):
        if spec and all((d is None or callable(d)) and not isinstance(d, FDI) for d in spec):
            return FunctionFDI(list(spec))
        return FDISum([make_fdi(e) for e in spec])
    if callable(spec):
        return FunctionFDI(spec)
    raise TypeError(f"fdi: expected a callable delta(k, y), None, 'none', 'paper', an FDI, a dict or a list of "
                    f"those, got {_brief(spec)}")


def _fdi_entry(table, key):
    from rmfac._checks import check_tree, key_text

    if not isinstance(table, dict):
        raise ScenarioError(f"{key}: expected a table, got {_brief(table)}")
    check_tree(table, key, max_depth=8)     # nesting, sizes and 64-bit integers before any parameter is read
    model = table.get("model", "none")
    if model == "callable":
        raise ScenarioError(f"{key}.model = 'callable': a callable FDI comes only through the Python API "
                            "(rmfac.model.attacks.FunctionFDI); input files never carry code")
    if not isinstance(model, str) or model not in FDI_MODELS:
        raise ScenarioError(f"{key}.model = {_brief(model)}: expected one of {list(FDI_MODELS)}")
    cls = FDI_MODELS[model]
    allowed = set(_FDI_COMMON) | set(cls._params) | ({"period"} if model == "none" else set())
    unknown = sorted(set(table) - allowed, key=str)
    if unknown:
        raise ScenarioError(f"{key}.{key_text(unknown[0])}: unknown key for model {model!r} (expected one of "
                            f"{sorted(allowed)})")
    for p in cls._required:
        if p not in table:
            raise ScenarioError(f"{key}.{p}: required key is missing (model {model!r})")
    if model == "none" and "period" in table:     # today's files: [attack.fdi] model = "none", period = ...
        _number(table["period"], f"{key}.period", 0, lo_open=True)
    kw = {p: table[p] for p in cls._params if p in table}
    common = {p: table[p] for p in ("agents", "during", "gain") if p in table}
    return cls(**kw, **common, key=key)


def fdi_from_toml(value, key="attack.fdi") -> FDI:
    """The FDI of an ``[attack.fdi]`` table or of ``[[attack.fdi]]`` entries (which add up).

    Keys of an entry: ``model`` (default "none"; one of :data:`FDI_MODELS`),
    ``agents``, ``during``, ``gain`` and the model's parameters (``paper``:
    ``period`` (default 1500), ``phase`` (default 0); ``bias``: ``value``;
    ``ramp``: ``slope``; ``sine``: ``amplitude``, ``period``, ``phase``;
    ``noise``: ``distribution``, ``bound``, ``std``, ``seed``; ``scaling``:
    ``factor``; ``replay``: ``record``). A list gives an :class:`FDISum`
    whose entries' keys are ``attack.fdi[j]``.

    >>> f = fdi_from_toml([{"model": "bias", "value": [0.3, -0.2], "agents": [1, 2], "during": [[200, 600]]}])
    >>> f.entries
    [BiasFDI(agents=[1, 2], during=[[200, 600]], gain=1.0, value=[0.3, -0.2])]
    >>> fdi_from_toml(f.describe()) == f
    True
    """
    if isinstance(value, dict):
        return _fdi_entry(value, key)
    if isinstance(value, list):
        return FDISum([_fdi_entry(t, f"{key}[{j}]") for j, t in enumerate(value)], key=key)
    raise ScenarioError(f"{key}: expected a table ([{key}]) or an array of tables ([[{key}]]), got {_brief(value)}")


# ============================================================================ DoS models


class _Dos:
    """Shared methods of the DoS blocks (fields ``agents``, ``components``, ``key``)."""

    model = None
    _params = ()
    _required = ()

    def _check_common(self):
        if not isinstance(self.key, str):
            raise TypeError(f"dos: key must be a string, got {self.key!r}")
        self.agents = _check_indices(self.agents, f"{self.key}.agents")
        self.components = _check_indices(self.components, f"{self.key}.components")

    def _channels(self, n_agents, n, key=None):
        _check_size(n_agents, "n_agents")
        _check_size(n, "n")
        if key is not None and not isinstance(key, str):
            raise TypeError(f"key: got {_brief(key)}, expected a string or None")
        key = key or self.key
        return (_index_list(self.agents, n_agents, f"{key}.agents"),
                _index_list(self.components, n, f"{key}.components"))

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
        steps = _check_size(steps, "steps")
        m = np.zeros((steps, n_agents, n), dtype=bool)
        t = np.flatnonzero(self._jammed_steps(steps))
        if t.size and ag and co:
            m[np.ix_(t, ag, co)] = True
        return m

    def describe(self):
        """The block as a ``[[attack.dos]]`` table (``rmfac.model.attacks.dos_from_toml`` rebuilds it).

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
        d.update({p: _plain(getattr(self, p)) for p in self._params})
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
    _params = ("intervals",)
    _required = ("intervals",)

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
                                f"got {_brief(self.intervals)}")
        bad = [list(iv) for iv in ivs if not 0 <= iv[0] < iv[1]]
        if bad:
            raise ScenarioError(f"{self.key}.intervals: {_brief(bad)} are not valid [start, stop) intervals "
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
    _params = ("period", "on", "offset")
    _required = ("period", "on")

    def __post_init__(self):
        self.period = _number(self.period, f"{self.key}.period", 1, integer=True)
        self.on = _number(self.on, f"{self.key}.on", 0, self.period, integer=True)
        self.offset = _number(self.offset, f"{self.key}.offset", 0, integer=True)
        self._check_common()

    def _jammed_steps(self, steps):
        k = np.arange(steps)
        return (k >= self.offset) & ((k - self.offset) % self.period < self.on)


def _random_intervals(steps, mean_on, mean_off, seed):
    """The geometric-run generator of :func:`random_dos` (received first)."""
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
    _params = ("mean_on", "mean_off", "seed")
    _required = ("mean_on", "mean_off")

    def __post_init__(self):
        for p in ("mean_on", "mean_off"):
            setattr(self, p, _number(getattr(self, p), f"{self.key}.{p}", 1, what="a mean run length (steps)"))
        self.seed = _number(self.seed, f"{self.key}.seed", 0, integer=True)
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
        return _random_intervals(steps, self.mean_on, self.mean_off, self.seed)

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
    _params = ("p_jam", "p_recover", "seed")
    _required = ("p_jam", "p_recover")

    def __post_init__(self):
        self.p_jam = _number(self.p_jam, f"{self.key}.p_jam", 0, 1)
        self.p_recover = _number(self.p_recover, f"{self.key}.p_recover", 0, 1)
        self.seed = _number(self.seed, f"{self.key}.seed", 0, integer=True)
        self._check_common()

    def jammed(self, steps, n_agents, n):
        ag, co = self._channels(n_agents, n)
        steps = _check_size(steps, "steps")
        U = np.random.default_rng(self.seed).random((steps, len(ag), len(co)))
        jam = np.zeros(U.shape, dtype=np.bool_)
        _markov_chain(U, self.p_jam, self.p_recover, jam)
        m = np.zeros((steps, n_agents, n), dtype=bool)
        if steps and ag and co:
            m[np.ix_(np.arange(steps), ag, co)] = jam
        return m


DOS_MODELS = {"intervals": DosBlock, "periodic": PeriodicDos, "random": RandomDos, "markov": MarkovDos}
_DOS_COMMON = ("model", "agents", "components")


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
                            f"{_brief(self.blocks)}{hint}")
        self.blocks = list(self.blocks)
        bad = [j for j, b in enumerate(self.blocks) if not isinstance(b, _Dos)]
        if bad:
            raise TypeError(f"DosSchedule: expected DoS blocks ({kinds}), got blocks[{bad[0]}] = "
                            f"{_brief(self.blocks[bad[0]])}")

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
        _check_size(n_agents, "n_agents")
        _check_size(n, "n")
        if key is not None and not isinstance(key, str):
            raise TypeError(f"key: got {_brief(key)}, expected a string or None")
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
        steps, n_agents, n = _check_size(steps, "steps"), _check_size(n_agents, "n_agents"), _check_size(n, "n")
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
            raise TypeError(f"other: got {_brief(other)}, expected a DosSchedule")
        return DosSchedule(list(self.blocks) + list(other.blocks))

    def describe(self):
        """The schedule as ``[[attack.dos]]`` tables (``rmfac.model.attacks.dos_from_toml`` rebuilds it).

        Returns
        -------
        list of dict
            One table per block (:meth:`DosBlock.describe`); empty for no DoS.

        Examples
        --------
        >>> DosSchedule([DosBlock([[5, 9]])]).describe()
        [{'intervals': [[5, 9]], 'agents': 'all', 'components': 'all'}]
        >>> dos_from_toml(DosSchedule([MarkovDos(0.1, 0.5)]).describe()) == DosSchedule([MarkovDos(0.1, 0.5)])
        True
        """
        return [b.describe() for b in self.blocks]


def dos_from_toml(value, key="attack.dos") -> DosSchedule:
    """The :class:`DosSchedule` of ``[[attack.dos]]`` blocks (a list of tables).

    ``model`` is optional (default "intervals"; one of :data:`DOS_MODELS`);
    every block takes ``agents`` and ``components`` ("all" or index lists);
    the blocks' keys are ``attack.dos[j]``.

    >>> s = dos_from_toml([{"model": "periodic", "period": 100, "on": 20, "offset": 10},
    ...                    {"intervals": [[0, 5]], "agents": [0]}])
    >>> s.describe()[0]
    {'model': 'periodic', 'period': 100, 'on': 20, 'offset': 10, 'agents': 'all', 'components': 'all'}
    """
    from rmfac._checks import check_tree, key_text

    if not isinstance(value, list):
        raise ScenarioError(f"{key}: expected an array of tables ([[{key}]] blocks), got {_brief(value)}")
    blocks = []
    for j, t in enumerate(value):
        bk = f"{key}[{j}]"
        if not isinstance(t, dict):
            raise ScenarioError(f"{bk}: expected a table, got {_brief(t)}")
        check_tree(t, bk, max_depth=8)      # nesting, sizes and 64-bit integers before any parameter is read
        model = t.get("model", "intervals")
        if not isinstance(model, str) or model not in DOS_MODELS:
            raise ScenarioError(f"{bk}.model = {_brief(model)}: expected one of {list(DOS_MODELS)}")
        cls = DOS_MODELS[model]
        allowed = set(_DOS_COMMON) | set(cls._params)
        unknown = sorted(set(t) - allowed, key=str)
        if unknown:
            raise ScenarioError(f"{bk}.{key_text(unknown[0])}: unknown key in [{key}] for model {model!r} "
                                f"(expected one of {sorted(allowed)})")
        for p in cls._required:
            if p not in t:
                raise ScenarioError(f"{bk}.{p}: required key is missing (model {model!r})")
        kw = {p: t[p] for p in cls._params if p in t}
        kw.update({p: t[p] for p in ("agents", "components") if p in t})
        blocks.append(cls(**kw, key=bk))
    return DosSchedule(blocks)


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
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"steps: expected an integer >= 1, got {steps!r}")
    for name, val in (("mean_on", mean_on), ("mean_off", mean_off)):
        if (isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating))
                or not np.isfinite(val) or val < 1):
            raise ValueError(f"{name}: expected a mean run length >= 1 step, got {val!r}")
    if seed is not None and not _is_int(seed):
        raise TypeError(f"seed: got {_brief(seed)}, expected an integer >= 0 or None")
    if seed is not None and seed < 0:
        raise ValueError(f"seed: got {_brief(seed)}, expected an integer >= 0 or None")
    _check_indices(agents, "agents")
    _check_indices(components, "components")
    ivs = _random_intervals(steps, mean_on, mean_off, seed)
    if not ivs:
        return DosSchedule([])
    return DosSchedule([DosBlock(ivs, agents=agents, components=components)])


__all__ = ["FDI", "NoFDI", "PaperFDI", "BiasFDI", "RampFDI", "SineFDI", "NoiseFDI", "ScalingFDI", "ReplayFDI",
           "FunctionFDI", "FDISum", "FdiRunner", "FdiProgram", "fdi_program_delta", "fdi_memory",
           "fdi_program_memory", "make_fdi", "fdi_from_toml", "FDI_MODELS", "DosBlock", "PeriodicDos", "RandomDos",
           "MarkovDos", "DosSchedule", "dos_from_toml", "random_dos", "DOS_MODELS", "paper_fdi_time",
           "paper_fdi_apply", "paper_fdi_lane"]
