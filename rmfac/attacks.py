"""Attack models: false data injection on measurements and DoS schedules.

FDI models map (k, y) to delta(k, y) with the shape of y; every model works
on ``y`` of shape ``(..., N, n)`` (all agents) through ``__call__`` and on a
single agent through :meth:`FDI.for_agent`.

A DoS schedule is a union of blocks, each a list of ``[start, stop)`` jammed
step intervals for some agents and components; :meth:`DosSchedule.flags`
turns it into the arrays h_i(k) (1 received, 0 jammed).

Examples
--------
>>> import numpy as np
>>> from rmfac.attacks import DosBlock, DosSchedule, PaperFDI
>>> sched = DosSchedule([DosBlock([[1, 3]], agents=[0], components=[1])])
>>> sched.flags(steps=4, n_agents=2, n=2)[:, 0, 1]
array([1., 0., 0., 1.])
>>> PaperFDI(period=1500)(0, np.zeros((3, 2))).shape
(3, 2)
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import ScenarioError
from .kernel import jit


class FDI:
    """Base class: no attack (delta = 0)."""

    name = "none"

    def __call__(self, k, y):
        return np.zeros_like(np.asarray(y, dtype=float))

    def for_agent(self, i):
        """delta_i(k, y_i) for agent ``i`` alone (y_i of shape (n,))."""
        return lambda k, yi: self(k, np.asarray(yi, dtype=float)[None, :])[0]

    def describe(self):
        return {"model": self.name}


NoFDI = FDI


@jit
def paper_fdi_time(k, period, phase):
    """The time factors of the paper's FDI at t = k + phase: cos(5 pi t/T), cos(4 pi t/T), sin(2 pi t/T)."""
    t = k + phase
    return np.cos(5 * np.pi * t / period), np.cos(4 * np.pi * t / period), np.sin(2 * np.pi * t / period)


@jit
def paper_fdi_apply(c5, c4, s2, y, out):
    """delta(k, y) of the paper for one agent (n = 2) from the time factors (compiled)."""
    s1 = np.sin(y[0])
    s1c2 = s1 * np.cos(y[1])
    out[0] = 0.5 * c5 * s1 + 0.5 * c4 * s1c2
    out[1] = 0.5 * c5 * np.cos(y[0]) + 0.5 * s2 * s1c2


@jit
def paper_fdi_lane(k, y, period, phase, out):
    """delta(k, y) of the paper for one agent (n = 2), at time k + phase (compiled)."""
    c5, c4, s2 = paper_fdi_time(k, period, phase)
    paper_fdi_apply(c5, c4, s2, y, out)


@jit
def _paper_fdi_lanes(k, y, period, phase, out):
    for i in range(y.shape[0]):
        paper_fdi_lane(k, y[i], period, phase, out[i])


@dataclass
class PaperFDI(FDI):
    """The paper's FDI signal (ALGORITHM.md), for n = 2, on every agent's own y.

    delta_1 = 0.5 cos(5 pi k/T) sin(y1) + 0.5 cos(4 pi k/T) sin(y1) cos(y2),
    delta_2 = 0.5 cos(5 pi k/T) cos(y1) + 0.5 sin(2 pi k/T) sin(y1) cos(y2),

    with k replaced by k + ``phase`` (default 0; Monte Carlo runs draw random phases).
    """

    period: float = 1500.0
    phase: float = 0.0
    name = "paper"

    def __call__(self, k, y):
        y = np.asarray(y, dtype=np.float64)
        if y.shape[-1] != 2:
            raise ValueError(f"fdi: the paper's model needs n = 2 outputs, got n = {y.shape[-1]}")
        lanes = np.array(y, dtype=np.float64, order="C").reshape(-1, 2)
        out = np.empty_like(lanes)
        _paper_fdi_lanes(float(k), lanes, float(self.period), float(self.phase), out)
        return out.reshape(y.shape)

    def describe(self):
        d = {"model": "paper", "period": self.period}
        if self.phase:
            d["phase"] = self.phase
        return d


class FunctionFDI(FDI):
    """A user's FDI: one callable ``delta(k, y_i)`` used for every agent, or a
    list with one callable per agent (None for an agent that is not attacked).

    >>> import numpy as np
    >>> fdi = FunctionFDI(lambda k, y: 0.1 * y)
    >>> fdi(3, np.ones((2, 2)))
    array([[0.1, 0.1],
           [0.1, 0.1]])
    """

    name = "callable"

    def __init__(self, delta):
        if not callable(delta) and not (isinstance(delta, (list, tuple)) and
                                        all(d is None or callable(d) for d in delta)):
            raise TypeError(f"fdi: expected a callable delta(k, y) or a list of them, got {delta!r}")
        self.delta = delta

    def _fn(self, i):
        if not isinstance(self.delta, (list, tuple)):
            return self.delta
        if not 0 <= i < len(self.delta):
            raise ValueError(f"fdi: no callable for agent {i} (the list has {len(self.delta)} entries, "
                             "expected one per agent)")
        return self.delta[i]

    def __call__(self, k, y):
        y = np.asarray(y, dtype=float)
        if isinstance(self.delta, (list, tuple)) and len(self.delta) != y.shape[-2]:
            raise ValueError(f"fdi: got {len(self.delta)} callables for {y.shape[-2]} agents "
                             "(expected one per agent, None for an agent that is not attacked)")
        out = np.zeros_like(y)
        for i in range(y.shape[-2]):
            fn = self._fn(i)
            if fn is None:
                continue
            for idx in np.ndindex(y.shape[:-2]):
                out[idx + (i,)] = np.asarray(fn(k, y[idx + (i,)].copy()), dtype=float).reshape(y.shape[-1])
        return out

    def for_agent(self, i):
        fn = self._fn(i)
        if fn is None:
            return lambda k, yi: np.zeros_like(np.asarray(yi, dtype=float))
        return lambda k, yi: np.asarray(fn(k, np.asarray(yi, dtype=float).copy()), dtype=float).reshape(-1)

    def describe(self):
        return {"model": "callable"}


def make_fdi(spec) -> FDI:
    """An FDI model from None, a name ("none", "paper"), an :class:`FDI`, or callable(s)."""
    if spec is None or spec == "none":
        return FDI()
    if spec == "paper":
        return PaperFDI()
    if isinstance(spec, FDI):
        return spec
    return FunctionFDI(spec)


def _index_list(value, size, key):
    if value == "all":
        return list(range(size))
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        raise ScenarioError(f"{key}: expected \"all\" or a list of integer indices, got {value!r}")
    bad = [v for v in value if not 0 <= v < size]
    if bad:
        raise ScenarioError(f"{key}: indices {bad} out of range (expected 0..{size - 1})")
    return list(value)


@dataclass
class DosBlock:
    """Jammed ``[start, stop)`` step intervals for some agents and components."""

    intervals: list
    agents: object = "all"
    components: object = "all"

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
            raise ScenarioError(f"attack.dos.intervals: expected a list of [start, stop) integer pairs, "
                                f"got {self.intervals!r}")
        bad = [list(iv) for iv in ivs if not 0 <= iv[0] < iv[1]]
        if bad:
            raise ScenarioError(f"attack.dos.intervals: {bad} are not valid [start, stop) intervals "
                                "(expected 0 <= start < stop)")
        self.intervals = [list(iv) for iv in ivs]

    def describe(self):
        return {"intervals": [list(iv) for iv in self.intervals],
                "agents": self.agents, "components": self.components}


@dataclass
class DosSchedule:
    """A union of :class:`DosBlock` s (an empty schedule jams nothing)."""

    blocks: list = field(default_factory=list)

    def validate(self, n_agents: int, n: int, key: str = "attack.dos") -> None:
        for b in self.blocks:
            _index_list(b.agents, n_agents, f"{key}.agents")
            _index_list(b.components, n, f"{key}.components")

    def flags(self, steps: int, n_agents: int, n: int) -> np.ndarray:
        """h_i(k) as an array (steps, N, n) of 1.0 (received) and 0.0 (jammed)."""
        h = np.ones((steps, n_agents, n))
        for b in self.blocks:
            ag = _index_list(b.agents, n_agents, "attack.dos.agents")
            co = _index_list(b.components, n, "attack.dos.components")
            for start, stop in b.intervals:
                h[np.ix_(range(start, min(stop, steps)), ag, co)] = 0.0
        return h

    def union(self, other: "DosSchedule") -> "DosSchedule":
        return DosSchedule(list(self.blocks) + list(other.blocks))

    def describe(self):
        return [b.describe() for b in self.blocks]


def random_dos(steps: int, mean_on: float, mean_off: float, seed=None,
               agents="all", components="all") -> DosSchedule:
    """A seeded random aperiodic DoS schedule: alternating received and jammed
    runs with geometric lengths of means ``mean_off`` and ``mean_on`` steps,
    starting received; one schedule shared by the given agents and components.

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
    rng = np.random.default_rng(seed)
    k, ivs = 0, []
    while True:
        k += int(rng.geometric(1.0 / mean_off))
        if k >= steps:
            break
        stop = min(k + int(rng.geometric(1.0 / mean_on)), steps)
        ivs.append([k, stop])
        k = stop
    if not ivs:
        return DosSchedule([])
    return DosSchedule([DosBlock(ivs, agents=agents, components=components)])
