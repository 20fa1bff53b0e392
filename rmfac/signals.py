"""Exogenous signals: the leader reference y0(k) and the disturbances d_i(k).

Examples
--------
>>> from rmfac.signals import Leader, PaperDisturbance
>>> Leader(starts=[0, 2], values=[[5, 2], [2, 4]]).trajectory(3)
array([[5., 2.],
       [5., 2.],
       [2., 4.]])
>>> PaperDisturbance(period=4).array(steps=2, n_agents=1, n=2)[:, 0].round(12)
array([[0.1, 0. ],
       [0. , 0.1]])
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ScenarioError


@dataclass
class Leader:
    """Piecewise-constant reference: y0(k) = values[j] for starts[j] <= k < starts[j+1]."""

    starts: list
    values: list

    def __post_init__(self):
        try:
            vals = np.array(self.values, dtype=float)
        except (TypeError, ValueError):
            raise ScenarioError(f"leader.values: expected a list of equal-length rows of numbers, "
                                f"got {self.values!r}") from None
        if vals.ndim != 2 or vals.shape[0] == 0 or vals.shape[1] == 0:
            raise ScenarioError(f"leader.values: expected a non-empty list of rows, got shape {vals.shape}")
        if not np.all(np.isfinite(vals)):
            raise ScenarioError("leader.values: expected finite numbers")
        st = self.starts
        if (not isinstance(st, (list, tuple)) or
                not all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) for s in st)):
            raise ScenarioError(f"leader.starts: expected a list of integer steps, got {st!r}")
        if len(st) != vals.shape[0]:
            raise ScenarioError(f"leader.starts: expected {vals.shape[0]} entries (one per row of "
                                f"leader.values), got {len(st)}")
        if st[0] != 0:
            raise ScenarioError(f"leader.starts: starts[0] must be 0, got {st[0]}")
        if any(b <= a for a, b in zip(st, st[1:])):
            raise ScenarioError(f"leader.starts: must increase strictly, got {list(st)}")
        self.starts = [int(s) for s in st]
        self.values = vals

    @property
    def n(self) -> int:
        return self.values.shape[1]

    def trajectory(self, steps: int) -> np.ndarray:
        """y0(k) for k = 0..steps-1, shape (steps, n)."""
        idx = np.searchsorted(np.asarray(self.starts), np.arange(steps), side="right") - 1
        return self.values[idx]

    def describe(self):
        return {"starts": list(self.starts), "values": self.values.tolist()}


class Disturbance:
    """Base class: no disturbance (d = 0)."""

    name = "none"

    def array(self, steps: int, n_agents: int, n: int) -> np.ndarray:
        """d_i(k) for k = 0..steps-1, shape (steps, N, n)."""
        return np.zeros((steps, n_agents, n))

    def describe(self):
        return {"model": self.name}


@dataclass
class PaperDisturbance(Disturbance):
    """d1 = 0.1 cos(2 pi k/T), d2 = 0.1 sin(2 pi k/T) on every agent (n = 2)."""

    period: float = 1500.0
    name = "paper"

    def array(self, steps, n_agents, n):
        if n != 2:
            raise ValueError(f"disturbance: the paper's model needs n = 2 outputs, got n = {n}")
        k = np.arange(steps)
        w = 2 * np.pi * k / self.period
        d = np.stack([0.1 * np.cos(w), 0.1 * np.sin(w)], axis=-1)
        return np.broadcast_to(d[:, None, :], (steps, n_agents, 2)).copy()

    def describe(self):
        return {"model": "paper", "period": self.period}


class FunctionDisturbance(Disturbance):
    """A user's disturbance ``d(k)`` returning shape (N, n), or (n,) for all agents."""

    name = "callable"

    def __init__(self, fn):
        if not callable(fn):
            raise TypeError(f"disturbance: expected a callable d(k), got {fn!r}")
        self.fn = fn

    def array(self, steps, n_agents, n):
        out = np.empty((steps, n_agents, n))
        for k in range(steps):
            out[k] = np.broadcast_to(np.asarray(self.fn(k), dtype=float), (n_agents, n))
        return out


def make_disturbance(spec) -> Disturbance:
    """A disturbance from None, "none", "paper", a :class:`Disturbance` or a callable."""
    if spec is None or spec == "none":
        return Disturbance()
    if spec == "paper":
        return PaperDisturbance()
    if isinstance(spec, Disturbance):
        return spec
    return FunctionDisturbance(spec)
