"""FDI models: false data injection on the measurements.

Signals (fixed convention): the attacked measurement of agent i is
``yt_i(k) = y_i(k) + delta_i(k)``, where delta is computed from the TRUE
outputs y; several FDI entries add up (delta = the sum of the entries'
deltas, each computed from the true y). Steps k = 0..T-1, agents
i = 0..N-1, components c = 0..n-1.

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

:class:`FDISum` adds entries up; :class:`TimeTableFDI` is the base of the models whose delta
depends on (k, i) only. The common interface of every FDI object:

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
  called once per step in order (:class:`~rmfac.model.attacks.program.FdiRunner`);
- ``describe()``: a TOML-shaped dict (a list of dicts for a sum) that
  ``rmfac.model.attacks.files.fdi_from_toml`` rebuilds into an equal FDI;
- ``compile(steps, n_agents, n)``: an :class:`~rmfac.model.attacks.program.FdiProgram` of plain arrays for
  the compiled function :func:`rmfac.model.attacks.program.fdi_program_delta` (None for callables);
- ``memory_bytes(steps, n_agents, n)``: ``(tables, recording)``, what the entry allocates for a run
  (bytes of per-step tables, steps recorded per variant; for the memory guard).

Examples
--------
>>> import numpy as np
>>> from rmfac.model.attacks import BiasFDI, PaperFDI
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
from dataclasses import dataclass, field

import numpy as np

from rmfac._checks import (
    brief,
    check_count,
    check_dims,
    check_indices,
    check_number,
    check_windows,
    component_numbers,
    component_vector,
    index_list,
    is_integer,
    plain_value,
    step_index,
    user_array,
)
from rmfac.errors import ScenarioError
from rmfac.model.attacks.program import FdiRunner, ProgramBuilder, paper_fdi_lanes

__all__ = ["FDI", "PaperFDI", "TimeTableFDI", "BiasFDI", "RampFDI", "SineFDI", "NoiseFDI", "ScalingFDI",
           "ReplayFDI", "FunctionFDI", "FDISum"]

# ============================================================================ FDI: the base class


def _memory_error(fdi):
    return TypeError(f"{fdi.key}: the {fdi.name!r} FDI model has memory (the recorded outputs), so fdi(k, y) "
                     "cannot compute it; use r = fdi.runner(steps, n_agents, n) and call r(k, y) once per step "
                     "in order (or the memory interface initial_memory / delta_agent / record)")


@dataclass
class FDI:
    """The base class of FDI models, and the ``none`` model itself (delta = 0).

    Subclasses implement ``_delta(k, i, y)`` (memoryless models, y of shape
    (..., n), without masks or gain) or the memory methods, and
    ``_compile_into(b)`` when they have a compiled form (else :meth:`compile`
    gives None and the engines call :meth:`delta_agent`).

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
    params = ()            # the model's own TOML keys
    required = ()          # ... of which these are required
    _vector_params = ()     # ... and these take one number or n numbers
    _dims = None            # (steps, n_agents, n) of the last validate()

    def __post_init__(self):
        if not isinstance(self.key, str):
            raise TypeError(f"fdi: key must be a string, got {self.key!r}")
        self.agents = check_indices(self.agents, f"{self.key}.agents")
        self.during = check_windows(self.during, f"{self.key}.during")
        self.gain = check_number(self.gain, f"{self.key}.gain", what="a number")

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
        return self._agent_on(i) and self._window(step_index(k)) is not None

    def _window_starts(self, steps):
        """(T,) int: the start of the active window containing each step, -1 outside."""
        s = np.full(steps, -1, dtype=np.int64)
        for a, b in self._windows():
            s[a:steps if b is None else min(b, steps)] = a
        return s

    def _agent_mask(self, n_agents):
        ag = np.zeros(n_agents, dtype=bool)
        ag[index_list(self.agents, n_agents, f"{self.key}.agents")] = True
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
        steps, n_agents = check_count(steps, "steps", 0), check_count(n_agents, "n_agents", 0)
        return (self._window_starts(steps) >= 0)[:, None] & self._agent_mask(n_agents)[None, :]

    # ------------------------------------------------------------------ the model core

    def _delta(self, k, i, y):
        """delta of agent ``i`` at step ``k`` without masks or gain, y of shape (..., n)."""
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
        steps, n_agents, n = check_dims(steps, n_agents, n)
        index_list(self.agents, n_agents, f"{self.key}.agents")
        for p in self._vector_params:
            if getattr(self, p) is not None:
                component_vector(getattr(self, p), n, f"{self.key}.{p}")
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

    def memory_bytes(self, steps, n_agents, n):
        """What the entry allocates for a run of the batched engine, beyond the arrays every run has.

        Every compiled program holds the ``add`` and ``scale`` tables (T, N, n) whatever its
        entries; an entry that needs more says so here, so that the memory guard asks the object
        rather than recognising its class. The answer is a pair ``(tables, recording)``: the bytes of
        the per-step tables the entry's compiled form keeps once per run, and the steps of output it
        records per variant. A ``paper`` entry answers ``(8 T N, 0)`` (its (T, N) mask), a ``noise``
        entry ``(8 T N n, 0)`` (its draw), a ``replay`` entry ``(8 T, length)`` (its (T,) table of
        replayed steps and its recording), a sum the totals of its entries, every other model
        ``(0, 0)``.

        Parameters
        ----------
        steps : int
            T >= 1.
        n_agents : int
            N >= 1.
        n : int
            The number of output components, >= 1.

        Returns
        -------
        tuple of int
            ``(tables, recording)``: bytes (8 a number) and steps.

        Examples
        --------
        >>> BiasFDI(1.0).memory_bytes(1000, 3, 2), PaperFDI().memory_bytes(1000, 3, 2)   # 8 T N
        ((0, 0), (24000, 0))
        >>> ReplayFDI(record=[0, 10]).memory_bytes(1000, 3, 2)     # 8 T, 10 recorded steps
        (8000, 10)
        """
        check_dims(steps, n_agents, n)
        return 0, 0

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
        k = step_index(k)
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
                out[..., i, :] = self.gain * np.asarray(self._delta(step_index(k), i, y[..., i, :]), dtype=float)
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
            An FDI that cannot be rebuilt (a user subclass that is not a dataclass).

        Examples
        --------
        >>> BiasFDI(1.0, gain=2.0).scaled(0.5).gain
        1.0
        >>> [e.gain for e in FDISum([BiasFDI(1.0), RampFDI(0.1, gain=3.0)]).scaled(2).entries]
        [2.0, 6.0]
        """
        factor = check_number(factor, "fdi: factor", what="a number")
        if factor == 1.0 or type(self) is FDI:
            return self
        if not dataclasses.is_dataclass(self):
            raise TypeError(f"{self.key}: cannot scale an FDI of type {type(self).__name__}")
        return self._replace(gain=self.gain * factor)

    def _replace(self, **changes):
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ describe / compile

    def _describe_params(self):
        return {p: plain_value(getattr(self, p)) for p in self.params if getattr(self, p) is not None}

    def describe(self):
        """The entry as a TOML-shaped dict (``rmfac.model.attacks.files.fdi_from_toml`` rebuilds it).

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
        >>> from rmfac.model.attacks.files import fdi_from_toml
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
        """The FDI compiled to plain arrays for :func:`rmfac.model.attacks.program.fdi_program_delta`
        (validates the sizes first).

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
            None for models that cannot be compiled (callables, subclasses without ``_compile_into``).

        Examples
        --------
        >>> prog = FDISum([BiasFDI(0.5), ScalingFDI(2.0, agents=[1])]).compile(steps=3, n_agents=2, n=1)
        >>> prog.add[:, :, 0].tolist(), prog.scale[0, :, 0].tolist()
        ([[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]], [0.0, 2.0])
        >>> print(FunctionFDI(lambda k, y: y).compile(3, 2, 1))
        None
        """
        self.validate(steps, n_agents, n)
        b = ProgramBuilder(steps, n_agents, n)
        if not self._compile_into(b):
            return None
        return b.program()

    def _compile_into(self, b):
        """Add the entry's terms to the :class:`~rmfac.model.attacks.program.ProgramBuilder` ``b``; False
        when the entry has no compiled form."""
        return type(self) is FDI


NoFDI = FDI


# ============================================================================ FDI models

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
    params = ("period", "phase")

    def __post_init__(self):
        super().__post_init__()
        self.period = check_number(self.period, f"{self.key}.period", 0, lo_open=True, what="a number")
        self.phase = check_number(self.phase, f"{self.key}.phase", what="a number")

    def _validate_model(self, steps, n_agents, n):
        if n != 2:
            raise ScenarioError(f"{self.key}.model = 'paper': the paper's model needs n = 2 outputs, got n = {n}")

    def _lanes(self, k, y):
        if y.shape[-1] != 2:
            raise ValueError(f"fdi: the paper's model needs n = 2 outputs, got n = {y.shape[-1]}")
        lanes = np.array(y, dtype=np.float64, order="C").reshape(-1, 2)
        out = np.empty_like(lanes)
        paper_fdi_lanes(float(k), lanes, float(self.period), float(self.phase), out)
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
        return self._replace(phase=check_number(phase, f"{self.key}.phase", what="a number"))

    def memory_bytes(self, steps, n_agents, n):
        steps, n_agents, n = check_dims(steps, n_agents, n)
        return 8 * steps * n_agents, 0       # the program's (T, N) mask of the entry

    def _compile_into(self, b):
        b.paper(self.period, self.phase, self.gain * self.mask(b.T, b.N))
        return True


class TimeTableFDI(FDI):
    """The base class of the FDI models whose delta depends on the step and the agent only (not on
    the outputs): ``bias``, ``ramp``, ``sine``, ``noise``, and the tables of the attack search.

    A subclass implements ``_table(steps, n_agents, n)``, the (T, N, n) delta of every step and
    agent without masks or gain, and ``_delta(k, i, y)``, the same values at one step (y of shape
    (..., n)). ``compile()`` adds the whole table, masked by ``agents`` and ``during`` and times
    ``gain``, to the program's ``add`` table in one step.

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
        The TOML key named by error messages (default ``"attack.fdi"``).

    Examples
    --------
    >>> import numpy as np
    >>> class StepFDI(TimeTableFDI):          # delta = k on every component
    ...     name = "step"
    ...     def _table(self, steps, n_agents, n):
    ...         return np.broadcast_to(np.arange(steps, dtype=float)[:, None, None], (steps, n_agents, n))
    ...     def _delta(self, k, i, y):
    ...         return np.full(y.shape, float(k))
    >>> f = StepFDI(agents=[1], gain=2.0)
    >>> f.compile(steps=3, n_agents=2, n=1).add[:, :, 0].tolist()
    [[0.0, 0.0], [0.0, 2.0], [0.0, 4.0]]
    >>> f(2, np.zeros((2, 1)))[:, 0].tolist()
    [0.0, 4.0]
    """

    def _table(self, steps, n_agents, n):
        """(T, N, n) unmasked delta (without the gain)."""
        raise NotImplementedError

    def _compile_into(self, b):
        b.add_term(self.gain * self._table(b.T, b.N, b.n), self.mask(b.T, b.N))
        return True


@dataclass
class BiasFDI(TimeTableFDI):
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
    params = ("value",)
    required = ("value",)
    _vector_params = ("value",)

    def __post_init__(self):
        super().__post_init__()
        self.value = component_numbers(self.value, f"{self.key}.value")

    def _delta(self, k, i, y):
        return np.broadcast_to(component_vector(self.value, y.shape[-1], f"{self.key}.value"), y.shape).copy()

    def _table(self, steps, n_agents, n):
        return np.broadcast_to(component_vector(self.value, n, f"{self.key}.value"), (steps, n_agents, n))


@dataclass
class RampFDI(TimeTableFDI):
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
    params = ("slope",)
    required = ("slope",)
    _vector_params = ("slope",)

    def __post_init__(self):
        super().__post_init__()
        self.slope = component_numbers(self.slope, f"{self.key}.slope")

    def _delta(self, k, i, y):
        s = component_vector(self.slope, y.shape[-1], f"{self.key}.slope")
        return np.broadcast_to(s * float(k - self._window(k)), y.shape).copy()

    def _table(self, steps, n_agents, n):
        s = component_vector(self.slope, n, f"{self.key}.slope")
        dk = (np.arange(steps) - self._window_starts(steps)).astype(float)
        return np.broadcast_to(s[None, None, :] * dk[:, None, None], (steps, n_agents, n))


@dataclass
class SineFDI(TimeTableFDI):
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
    params = ("amplitude", "period", "phase")
    required = ("amplitude", "period")
    _vector_params = ("amplitude", "period", "phase")

    def __post_init__(self):
        super().__post_init__()
        self.amplitude = component_numbers(self.amplitude, f"{self.key}.amplitude")
        self.period = component_numbers(self.period, f"{self.key}.period", 0, lo_open=True)
        self.phase = component_numbers(self.phase, f"{self.key}.phase")

    def _vecs(self, n):
        return (component_vector(self.amplitude, n, f"{self.key}.amplitude"),
                component_vector(self.period, n, f"{self.key}.period"),
                component_vector(self.phase, n, f"{self.key}.phase"))

    def _delta(self, k, i, y):
        a, T, ph = self._vecs(y.shape[-1])
        return np.broadcast_to(a * np.sin(2 * np.pi * k / T + ph), y.shape).copy()

    def _table(self, steps, n_agents, n):
        a, T, ph = self._vecs(n)
        ks = np.arange(steps, dtype=float)[:, None]
        return np.broadcast_to((a * np.sin(2 * np.pi * ks / T + ph))[:, None, :], (steps, n_agents, n))


@dataclass
class NoiseFDI(TimeTableFDI):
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
    params = ("distribution", "bound", "std", "seed")
    _vector_params = ("bound", "std")

    def __post_init__(self):
        super().__post_init__()
        k = self.key
        if self.distribution not in ("uniform", "gaussian"):
            raise ScenarioError(f"{k}.distribution = {brief(self.distribution)}: expected one of "
                                "['uniform', 'gaussian']")
        if self.distribution == "uniform":
            if self.bound is None:
                raise ScenarioError(f"{k}.bound: required for distribution = 'uniform' (U(-bound, bound))")
            if self.std is not None:
                raise ScenarioError(f"{k}.std = {brief(self.std)}: only for distribution = 'gaussian' "
                                    "(a uniform noise takes bound)")
        elif self.std is None:
            raise ScenarioError(f"{k}.std: required for distribution = 'gaussian'")
        if self.bound is not None:
            self.bound = component_numbers(self.bound, f"{k}.bound", 0)
        if self.std is not None:
            self.std = component_numbers(self.std, f"{k}.std", 0)
        self.seed = check_number(self.seed, f"{k}.seed", 0, integer=True)
        self._cache = {}

    def _draws(self, n_agents, n, rows):
        """The draw array (>= rows, N, n) (cached; a longer draw extends a shorter one)."""
        got = self._cache.get((n_agents, n))
        if got is None or got.shape[0] < rows:
            T = self._dims[0] if self._dims is not None and self._dims[1:] == (n_agents, n) else 0
            size = max(rows, T, 2 * (0 if got is None else got.shape[0]))
            rng = np.random.default_rng(self.seed)
            if self.distribution == "uniform":
                a = component_vector(self.bound, n, f"{self.key}.bound")
                x = rng.uniform(-a, a, size=(size, n_agents, n))
            else:
                x = rng.normal(0.0, component_vector(self.std, n, f"{self.key}.std"), size=(size, n_agents, n))
                if self.bound is not None:
                    b = component_vector(self.bound, n, f"{self.key}.bound")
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
        k = step_index(k)
        N, n = y.shape[-2:]
        on = np.array([self.active(k, i) for i in range(N)])
        row = np.where(on[:, None], self.gain * self._draws(N, n, k + 1)[k], 0.0)
        return np.broadcast_to(row, y.shape).copy()

    def _table(self, steps, n_agents, n):
        return self._draws(n_agents, n, steps)[:steps]

    def memory_bytes(self, steps, n_agents, n):
        steps, n_agents, n = check_dims(steps, n_agents, n)
        return 8 * steps * n_agents * n, 0   # the (T, N, n) draw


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
    params = ("factor",)
    required = ("factor",)
    _vector_params = ("factor",)

    def __post_init__(self):
        super().__post_init__()
        self.factor = component_numbers(self.factor, f"{self.key}.factor")

    def _delta(self, k, i, y):
        return component_vector(self.factor, y.shape[-1], f"{self.key}.factor") * y

    def _compile_into(self, b):
        a = self.gain * component_vector(self.factor, b.n, f"{self.key}.factor")
        b.scale_term(np.broadcast_to(a, (b.T, b.N, b.n)), self.mask(b.T, b.N))
        return True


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
    params = ("record",)
    required = ("record",)

    def __init__(self, record=None, *, agents="all", during=None, gain=1.0, key="attack.fdi"):
        self.recording, self.agents, self.during, self.gain, self.key = record, agents, during, gain, key
        self.__post_init__()

    def __post_init__(self):
        super().__post_init__()
        r = plain_value(self.recording)
        if not (isinstance(r, list) and len(r) == 2 and all(is_integer(x) for x in r) and 0 <= r[0] < r[1]):
            raise ScenarioError(f"{self.key}.record: expected [k0, k1] with integers 0 <= k0 < k1 (the recorded "
                                f"steps k0 <= k < k1), got {brief(self.recording)}")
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

    def memory_bytes(self, steps, n_agents, n):
        steps, n_agents, n = check_dims(steps, n_agents, n)
        return 8 * steps, self.length        # the (T,) replayed steps; the recorded steps per variant

    def record(self, k, i, y, mem):
        mem = np.array(mem, dtype=float)
        y = np.asarray(y, dtype=float)
        j = step_index(k) - self.recording[0]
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
        factor = check_number(factor, "fdi: factor", what="a number")
        if factor == 1.0:
            return self
        return FunctionFDI(self.delta, self.signature, agents=self.agents, during=self.during,
                           gain=self.gain * factor, key=self.key)

    def describe(self):
        return {"model": "callable"}

    def _compile_into(self, b):
        return False


@dataclass
class FDISum(FDI):
    """The sum of FDI entries: delta = sum of the entries' deltas (each from the true y).

    The memory of an agent is the concatenation of the entries' memories.

    Parameters
    ----------
    entries : list
        The entries: anything ``rmfac.model.attacks.files.make_fdi`` accepts (FDI models, "paper", callables, ...).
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
            raise TypeError(f"FDISum: expected a list of FDI entries, got {brief(self.entries)}")
        from rmfac.model.attacks.files import make_fdi  # files.py builds on this module

        self.entries = [make_fdi(e) for e in self.entries]

    def leaves(self):
        return [leaf for e in self.entries for leaf in e.leaves()]

    def validate(self, steps, n_agents, n):
        steps, n_agents, n = check_dims(steps, n_agents, n)
        for e in self.entries:
            e.validate(steps, n_agents, n)
        self._dims = (steps, n_agents, n)

    def _sizes(self, n):
        return [e.memory_size(n) for e in self.entries]

    def memory_size(self, n):
        return sum(self._sizes(n))

    def memory_bytes(self, steps, n_agents, n):
        check_dims(steps, n_agents, n)
        got = [e.memory_bytes(steps, n_agents, n) for e in self.entries]
        return sum(t for t, _ in got), sum(r for _, r in got)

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
        factor = check_number(factor, "fdi: factor", what="a number")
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
        return all(e._compile_into(b) for e in self.entries)


#: the FDI models by their TOML ``model`` name
FDI_MODELS = {"none": FDI, "paper": PaperFDI, "bias": BiasFDI, "ramp": RampFDI, "sine": SineFDI,
              "noise": NoiseFDI, "scaling": ScalingFDI, "replay": ReplayFDI}
