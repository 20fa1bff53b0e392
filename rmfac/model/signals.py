"""Exogenous signals: the leader reference y0(k) and the disturbances d_i(k).

The leader's reference is a :class:`Reference`: piecewise constant
(:class:`Leader`), sampled (:class:`SampledLeader`), a Python callable
(:class:`FunctionLeader`), a signal model (:class:`ConstantLeader`,
:class:`SineLeader`, :class:`RampLeader`) or a sum of models
(:class:`SumLeader`). :func:`make_leader` builds one from a Python value,
``rmfac.model.signals.leader_from_toml`` from a ``[leader]`` table.

Examples
--------
>>> from rmfac.model.signals import Leader, PaperDisturbance, leader_from_toml
>>> Leader(starts=[0, 2], values=[[5, 2], [2, 4]]).trajectory(3)
array([[5., 2.],
       [5., 2.],
       [2., 4.]])
>>> PaperDisturbance(period=4).array(steps=2, n_agents=1, n=2)[:, 0].round(12)
array([[0.1, 0. ],
       [0. , 0.1]])
>>> ref = leader_from_toml({"terms": [{"model": "ramp", "slope": [1, -1]},
...                                   {"model": "constant", "offset": 2}]})
>>> ref.trajectory(3, n=2)
array([[2., 2.],
       [3., 1.],
       [4., 0.]])
>>> leader_from_toml(ref.describe()) == ref
True
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rmfac._checks import (
    brief,
    check_elements,
    check_number,
    check_param,
    first_non_number,
    has_bool_or_str,
    is_finite,
    is_number,
    key_text,
)
from rmfac.errors import ScenarioError

__all__ = ["ConstantLeader", "FunctionLeader", "Leader", "PaperDisturbance", "RampLeader", "SampledLeader",
           "SineLeader", "SumLeader"]

_SHOW = 160      # characters of a value shown by this module's messages


# ----------------------------------------------------------------------------- references

class Reference:
    """Base class of the leader's reference y0(k), k = 0, 1, ...

    Subclasses implement :meth:`trajectory` and :meth:`describe` and, when
    their parameters fix the number of output components, ``n``.
    Two references are equal when they are of the same type and describe
    the same TOML table (``key``, used in messages, does not count).

    Attributes
    ----------
    key : str
        The TOML key path named in error messages, e.g. ``"leader"`` or
        ``"leader.terms[1]"``.
    """

    model = "reference"
    key = "leader"

    @property
    def n(self) -> int | None:
        """Number of output components fixed by the reference, or None when
        its parameters broadcast to any n.

        Examples
        --------
        >>> Leader([0], [[1.0, 2.0, 3.0]]).n, RampLeader(slope=[1, 2]).n, RampLeader(slope=1.0).n
        (3, 2, None)
        """
        return None

    def validate(self, steps: int, n: int | None = None) -> None:
        """Check that the reference yields y0(k) for k = 0..steps-1 with n components.

        Parameters
        ----------
        steps : int
            The horizon T >= 0.
        n : int, optional
            The number of output components; None: the reference's own ``n``.

        Raises
        ------
        ScenarioError
            Naming the TOML key, the value and what was expected.

        Examples
        --------
        >>> Leader([0, 5], [[1.0], [2.0]]).validate(steps=10, n=1)
        >>> Leader([0, 5], [[1.0], [2.0]]).validate(steps=10, n=2)
        Traceback (most recent call last):
        ...
        rmfac.errors.ScenarioError: leader.values: rows must have n = 2 entries, got 1
        """
        self._resolve(steps, n)

    def _resolve(self, steps, n):
        """``(steps, n)`` checked, with n taken from the reference when None."""
        steps = check_number(steps, "steps", 0, integer=True)
        n = None if n is None else check_number(n, f"{self.key}.n", 1, integer=True)
        own = self.n
        if n is None:
            n = own
        self._check(steps, n)
        return steps, n

    def _check(self, steps, n):
        """Subclass hook of :meth:`validate` (n may be None)."""

    def _need_n(self, n):
        if n is None:
            raise ScenarioError(f"{self.key}: the reference does not fix the number of output components; "
                                f"pass n to trajectory()")
        return n

    def trajectory(self, steps: int, n: int | None = None) -> np.ndarray:
        """The reference over a horizon.

        Parameters
        ----------
        steps : int
            The horizon T >= 0.
        n : int, optional
            The number of output components; may be None when the reference fixes it (``n``).

        Returns
        -------
        ndarray of float64, shape (steps, n)
            y0(k) for k = 0..steps-1 (a new array).

        Raises
        ------
        ScenarioError
            As ``validate()``.

        Examples
        --------
        >>> SineLeader(amplitude=1.0, period=4).trajectory(3, n=2).round(12).tolist()
        [[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]]
        >>> SampledLeader([[1.0], [2.0], [3.0]]).trajectory(2).tolist()
        [[1.0], [2.0]]
        """
        raise NotImplementedError

    def describe(self) -> dict:
        """The TOML ``[leader]`` table that ``rmfac.model.signals.leader_from_toml`` turns back into this reference.

        Returns
        -------
        dict
            Plain Python numbers and lists (``{"model": "callable"}`` for a
            :class:`FunctionLeader`, which has no TOML form).

        Examples
        --------
        >>> SineLeader(amplitude=2.0, period=100).describe()
        {'model': 'sine', 'offset': 0.0, 'amplitude': 2.0, 'period': 100.0, 'phase': 0.0}
        >>> SampledLeader([[1.0, 2.0]]).describe()
        {'samples': [[1.0, 2.0]]}
        >>> leader_from_toml(SumLeader([ConstantLeader(1.0)]).describe())
        SumLeader([ConstantLeader(offset=1.0)])
        """
        raise NotImplementedError

    def __eq__(self, other):
        if type(self) is not type(other):
            return NotImplemented
        return self.describe() == other.describe()

    __hash__ = None


@dataclass(eq=False)
class Leader(Reference):
    """Piecewise-constant reference: y0(k) = values[j] for starts[j] <= k < starts[j+1].

    The TOML form is ``starts = [...]`` and ``values = [[...], ...]``
    (optionally with ``model = "steps"``).

    Parameters
    ----------
    starts : list of int
        First step of each piece; starts[0] = 0, strictly increasing. Pieces
        starting at or after the horizon are never reached (allowed).
    values : array_like, shape (pieces, n)
        The value of each piece.
    key : str, optional
        TOML key path for messages (default ``"leader"``).

    Examples
    --------
    >>> ref = Leader([0, 2], [[1.0], [3.0]])
    >>> ref.n, ref.trajectory(4)[:, 0].tolist()
    (1, [1.0, 1.0, 3.0, 3.0])
    >>> ref.describe()
    {'starts': [0, 2], 'values': [[1.0], [3.0]]}
    """

    starts: list
    values: list
    key: str = field(default="leader", repr=False)

    model = "steps"

    def __post_init__(self):
        k = self.key
        check_elements(self.values, f"{k}.values")
        if has_bool_or_str(self.values):
            raise ScenarioError(f"{k}.values: expected numbers, got {brief(self.values, _SHOW)}")
        try:
            vals = np.array(self.values, dtype=float)
        except OverflowError:
            raise ScenarioError(f"{k}.values: expected finite numbers, got {brief(self.values, _SHOW)}") from None
        except (TypeError, ValueError):
            raise ScenarioError(f"{k}.values: expected a list of equal-length rows of numbers, "
                                f"got {brief(self.values, _SHOW)}") from None
        if vals.ndim != 2 or vals.shape[0] == 0 or vals.shape[1] == 0:
            raise ScenarioError(f"{k}.values: expected a non-empty list of rows, got shape {vals.shape}")
        if not np.all(np.isfinite(vals)):
            raise ScenarioError(f"{k}.values: expected finite numbers")
        st = self.starts
        check_elements(st, f"{k}.starts")
        if (not isinstance(st, (list, tuple)) or
                not all(isinstance(s, (int, np.integer)) and not isinstance(s, (bool, np.bool_)) and s < 2 ** 63
                        for s in st)):
            raise ScenarioError(f"{k}.starts: expected a list of integer steps, got {brief(st, _SHOW)}")
        if len(st) != vals.shape[0]:
            raise ScenarioError(f"{k}.starts: expected {vals.shape[0]} entries (one per row of "
                                f"{k}.values), got {len(st)}")
        if st[0] != 0:
            raise ScenarioError(f"{k}.starts: starts[0] must be 0, got {st[0]}")
        if any(b <= a for a, b in zip(st, st[1:])):
            raise ScenarioError(f"{k}.starts: must increase strictly, got {brief(list(st), _SHOW)}")
        self.starts = [int(s) for s in st]
        self.values = vals

    @property
    def n(self) -> int:
        return self.values.shape[1]

    def _check(self, steps, n):
        if n is not None and n != self.n:
            raise ScenarioError(f"{self.key}.values: rows must have n = {n} entries, got {self.n}")

    def trajectory(self, steps: int, n: int | None = None) -> np.ndarray:
        """The piecewise-constant reference over a horizon.

        Parameters
        ----------
        steps : int
            The horizon T >= 0 (pieces starting at or after it are not reached).
        n : int, optional
            The number of output components; None or the rows' length.

        Returns
        -------
        ndarray of float64, shape (steps, n)
            y0(k) = values[j] for starts[j] <= k < starts[j+1], k = 0..steps-1.

        Examples
        --------
        >>> Leader([0, 500, 1000], [[5, 2], [2, 4], [4, 3]]).trajectory(1200)[[0, 499, 500, 1100]].tolist()
        [[5.0, 2.0], [5.0, 2.0], [2.0, 4.0], [4.0, 3.0]]
        """
        steps, n = self._resolve(steps, n)
        idx = np.searchsorted(np.asarray(self.starts), np.arange(steps), side="right") - 1
        return self.values[idx]

    def describe(self):
        return {"starts": list(self.starts), "values": self.values.tolist()}


class SampledLeader(Reference):
    """A sampled reference: y0(k) = samples[k].

    Parameters
    ----------
    samples : array_like, shape (rows, n)
        One row per step; at least ``steps`` rows are needed, extra rows are
        ignored. TOML: ``samples = [[...], ...]``.
    key : str, optional
        The name used in messages (``"leader"`` from Python,
        ``"leader.samples"`` from TOML).

    Examples
    --------
    >>> ref = SampledLeader([[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]])
    >>> ref.n, ref.trajectory(2).tolist()
    (2, [[0.0, 1.0], [2.0, 3.0]])
    >>> ref.validate(steps=4, n=2)
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: leader: expected at least 4 rows (one per step k = 0..3), got 3
    """

    model = "samples"

    def __init__(self, samples, key: str = "leader"):
        self.key = key
        what = "a 2-D array of numbers of shape (rows, n), one row per step"
        check_elements(samples, key)
        if has_bool_or_str(samples):
            raise ScenarioError(f"{key}: expected numbers ({what}), got {brief(samples, _SHOW)}")
        try:
            a = np.array(samples, dtype=float)
        except OverflowError:
            raise ScenarioError(f"{key}: expected finite numbers, got {brief(samples, _SHOW)}") from None
        except (TypeError, ValueError):
            raise ScenarioError(f"{key}: expected {what}, got {brief(samples, _SHOW)}") from None
        if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] == 0:
            raise ScenarioError(f"{key}: expected {what}, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            bad = int(np.argwhere(~np.isfinite(a))[0, 0])
            raise ScenarioError(f"{key}: expected finite numbers, got {brief(a[bad].tolist(), _SHOW)} in row {bad}")
        self.samples = a

    @property
    def n(self) -> int:
        return self.samples.shape[1]

    def _check(self, steps, n):
        if n is not None and n != self.n:
            raise ScenarioError(f"{self.key}: rows must have n = {n} entries (one per output component), "
                                f"got {self.n}")
        if self.samples.shape[0] < steps:
            raise ScenarioError(f"{self.key}: expected at least {steps} rows (one per step k = 0..{steps - 1}), "
                                f"got {self.samples.shape[0]}")

    def trajectory(self, steps: int, n: int | None = None) -> np.ndarray:
        steps, n = self._resolve(steps, n)
        return self.samples[:steps].copy()

    def describe(self):
        return {"samples": self.samples.tolist()}

    def __repr__(self):
        return f"SampledLeader(<{self.samples.shape[0]} x {self.n} samples>)"


class FunctionLeader(Reference):
    """A user's reference ``fn(k)`` returning n numbers (shape (n,)).

    :meth:`validate` evaluates ``fn`` for k = 0..steps-1. There is no TOML
    form: :meth:`describe` returns ``{"model": "callable"}``, which
    ``rmfac.model.signals.leader_from_toml`` refuses.

    Parameters
    ----------
    fn : callable
        ``fn(k) -> array_like, shape (n,)`` for an integer step k; an error it
        raises is reported as a ScenarioError naming the step.
    key : str, optional
        TOML key path for messages (default ``"leader"``).

    Examples
    --------
    >>> ref = FunctionLeader(lambda k: [k, 2 * k])
    >>> ref.trajectory(3, n=2).tolist()
    [[0.0, 0.0], [1.0, 2.0], [2.0, 4.0]]
    >>> ref.validate(steps=3, n=3)
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: leader: the callable y0(k) returned shape (2,) at k = 0, expected (3,)
    """

    model = "callable"

    def __init__(self, fn, key: str = "leader"):
        if not callable(fn):
            raise ScenarioError(f"{key}: expected a callable y0(k), got {brief(fn, _SHOW)}")
        self.fn = fn
        self.key = key

    def _evaluate(self, steps, n):
        out = None
        for k in range(steps):
            try:
                r = self.fn(k)
            except Exception as e:  # any error of the user's function, reported with the step
                msg = " ".join(str(e).split())
                msg = msg if len(msg) <= _SHOW else msg[:_SHOW] + "..."
                raise ScenarioError(f"{self.key}: the callable y0(k) raised at k = {k}: "
                                    f"{type(e).__name__}: {msg}") from e
            a = np.asarray(r) if not has_bool_or_str(r) else None
            if a is None or a.dtype.kind not in "iuf":
                raise ScenarioError(f"{self.key}: the callable y0(k) returned {brief(r, _SHOW)} at k = {k}, "
                                    f"expected {'n' if n is None else n} numbers")
            if n is None:
                if a.ndim != 1 or a.shape[0] == 0:
                    raise ScenarioError(f"{self.key}: the callable y0(k) returned shape {a.shape} at k = {k}, "
                                        f"expected (n,)")
                n = a.shape[0]
            if a.shape != (n,):
                raise ScenarioError(f"{self.key}: the callable y0(k) returned shape {a.shape} at k = {k}, "
                                    f"expected ({n},)")
            a = a.astype(float)
            if not np.all(np.isfinite(a)):
                raise ScenarioError(f"{self.key}: the callable y0(k) returned non-finite values at k = {k}: "
                                    f"{brief(a.tolist(), _SHOW)}")
            if out is None:
                out = np.empty((steps, n))
            out[k] = a
        return np.empty((0, n or 0)) if out is None else out

    def validate(self, steps: int, n: int | None = None) -> None:
        steps, n = self._resolve(steps, n)
        self._evaluate(steps, n)

    def trajectory(self, steps: int, n: int | None = None) -> np.ndarray:
        steps, n = self._resolve(steps, n)
        return self._evaluate(steps, n)

    def describe(self):
        return {"model": "callable"}

    def __eq__(self, other):
        if type(self) is not type(other):
            return NotImplemented
        return self.fn is other.fn

    __hash__ = None

    def __repr__(self):
        return f"FunctionLeader({self.fn!r})"


class _ModelLeader(Reference):
    """A signal model with per-component parameters (one number or a list of n)."""

    #: (name, default or _REQUIRED, must be > 0)
    params: tuple = ()

    def _init(self, key, **values):
        self.key = key
        for name, _, positive in self.params:
            setattr(self, name, check_param(values[name], f"{key}.{name}", positive))

    @property
    def n(self) -> int | None:
        for name, _, _ in self.params:
            v = getattr(self, name)
            if isinstance(v, list):
                return len(v)
        return None

    def _check(self, steps, n):
        if n is None:
            return
        for name, _, _ in self.params:
            v = getattr(self, name)
            if isinstance(v, list) and len(v) != n:
                raise ScenarioError(f"{self.key}.{name}: expected {n} numbers (one per output component) or "
                                    f"one number, got {brief(v, _SHOW)}")

    def _columns(self, n):
        return {name: np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (n,))
                for name, _, _ in self.params}

    def trajectory(self, steps: int, n: int | None = None) -> np.ndarray:
        steps, n = self._resolve(steps, n)
        n = self._need_n(n)
        k = np.arange(steps, dtype=float)[:, None]
        return np.ascontiguousarray(np.broadcast_to(self._formula(k, **self._columns(n)), (steps, n)),
                                    dtype=np.float64).copy()

    def describe(self):
        d = {"model": self.model}
        for name, _, _ in self.params:
            v = getattr(self, name)
            d[name] = list(v) if isinstance(v, list) else v
        return d

    def __repr__(self):
        args = ", ".join(f"{name}={getattr(self, name)!r}" for name, _, _ in self.params)
        return f"{type(self).__name__}({args})"


_REQUIRED = object()


class ConstantLeader(_ModelLeader):
    """A constant reference: y0_c(k) = offset_c.

    TOML: ``model = "constant"``, ``offset`` (required; one number or one
    per output component).

    Parameters
    ----------
    offset : float or list of float
        One number (any n) or one per output component.
    key : str, optional
        TOML key path for messages (default ``"leader"``).

    Examples
    --------
    >>> ConstantLeader([1, 2]).trajectory(2).tolist()
    [[1.0, 2.0], [1.0, 2.0]]
    >>> ConstantLeader(0.5).n is None, ConstantLeader(0.5).trajectory(1, n=3).tolist()
    (True, [[0.5, 0.5, 0.5]])
    """

    model = "constant"
    params = (("offset", _REQUIRED, False),)

    def __init__(self, offset, key: str = "leader"):
        self._init(key, offset=offset)

    @staticmethod
    def _formula(k, offset):
        return offset + 0.0 * k


class SineLeader(_ModelLeader):
    """A sinusoid: y0_c(k) = offset_c + amplitude_c sin(2 pi k / period_c + phase_c).

    TOML: ``model = "sine"``, ``amplitude`` (required), ``period`` (required,
    in steps, > 0), ``offset`` (default 0), ``phase`` (radians, default 0);
    each one number or one per output component.

    Parameters
    ----------
    amplitude : float or list of float
        amplitude_c.
    period : float or list of float
        period_c > 0, in steps.
    offset : float or list of float
        offset_c (default 0).
    phase : float or list of float
        phase_c in radians (default 0).
    key : str, optional
        TOML key path for messages (default ``"leader"``).

    Examples
    --------
    >>> SineLeader(amplitude=2.0, period=4, offset=1.0).trajectory(4, n=1)[:, 0].round(12).tolist()
    [1.0, 3.0, 1.0, -1.0]
    """

    model = "sine"
    params = (("offset", 0.0, False), ("amplitude", _REQUIRED, False), ("period", _REQUIRED, True),
              ("phase", 0.0, False))

    def __init__(self, amplitude, period, offset=0.0, phase=0.0, key: str = "leader"):
        self._init(key, offset=offset, amplitude=amplitude, period=period, phase=phase)

    @staticmethod
    def _formula(k, offset, amplitude, period, phase):
        return offset + amplitude * np.sin(2 * np.pi * k / period + phase)


class RampLeader(_ModelLeader):
    """A ramp: y0_c(k) = offset_c + slope_c k.

    TOML: ``model = "ramp"``, ``slope`` (required), ``offset`` (default 0);
    each one number or one per output component.

    Parameters
    ----------
    slope : float or list of float
        slope_c, per step.
    offset : float or list of float
        offset_c = y0_c(0) (default 0).
    key : str, optional
        TOML key path for messages (default ``"leader"``).

    Examples
    --------
    >>> RampLeader(slope=[1, -0.5], offset=2).trajectory(3).tolist()
    [[2.0, 2.0], [3.0, 1.5], [4.0, 1.0]]
    """

    model = "ramp"
    params = (("offset", 0.0, False), ("slope", _REQUIRED, False))

    def __init__(self, slope, offset=0.0, key: str = "leader"):
        self._init(key, offset=offset, slope=slope)

    @staticmethod
    def _formula(k, offset, slope):
        return offset + slope * k


_TERM_TYPES = (Leader, ConstantLeader, SineLeader, RampLeader)


class SumLeader(Reference):
    """The sum of several terms, each a steps, constant, sine or ramp reference.

    TOML: ``terms = [{model = "sine", ...}, {model = "ramp", ...}, ...]``
    (no other key, no nested terms).

    Parameters
    ----------
    terms : list of Leader, ConstantLeader, SineLeader or RampLeader
        At least one term; y0(k) is their sum.
    key : str, optional
        TOML key path for messages (default ``"leader"``).

    Examples
    --------
    >>> ref = SumLeader([ConstantLeader(1.0), RampLeader(slope=[0, 2])])
    >>> ref.n, ref.trajectory(3).tolist()
    (2, [[1.0, 1.0], [1.0, 3.0], [1.0, 5.0]])
    """

    model = "terms"

    def __init__(self, terms, key: str = "leader"):
        self.key = key
        if not isinstance(terms, (list, tuple)) or not terms:
            raise ScenarioError(f"{key}.terms: expected a non-empty list of terms, got {brief(terms, _SHOW)}")
        for i, t in enumerate(terms):
            if not isinstance(t, _TERM_TYPES):
                raise ScenarioError(f"{key}.terms[{i}]: expected a constant, steps, sine or ramp reference "
                                    f"(no nested terms), got {type(t).__name__}")
        self.terms = list(terms)

    @property
    def n(self) -> int | None:
        for t in self.terms:
            if t.n is not None:
                return t.n
        return None

    def _check(self, steps, n):
        for t in self.terms:
            t.validate(steps, n)

    def trajectory(self, steps: int, n: int | None = None) -> np.ndarray:
        steps, n = self._resolve(steps, n)
        n = self._need_n(n)
        out = np.zeros((steps, n))
        for t in self.terms:
            out += t.trajectory(steps, n)
        return out

    def describe(self):
        return {"terms": [t.describe() for t in self.terms]}

    def __repr__(self):
        return f"SumLeader({self.terms!r})"


# ----------------------------------------------------------------------------- factories

def make_leader(spec, key: str = "leader") -> Reference | None:
    """A reference from a Python value.

    Parameters
    ----------
    spec : None, Reference, dict, callable or array_like
        None -> None; a :class:`Reference` -> itself; a dict -> the TOML
        table form (``rmfac.model.signals.leader_from_toml``); a callable ``k -> (n,)`` ->
        :class:`FunctionLeader`; a 2-D array of shape (rows, n) ->
        :class:`SampledLeader`.
    key : str, optional
        Name used in messages.

    Examples
    --------
    >>> make_leader([[1.0, 2.0]] * 3).trajectory(2).tolist()
    [[1.0, 2.0], [1.0, 2.0]]
    >>> make_leader(lambda k: [0.5 * k]).trajectory(3, n=1).ravel().tolist()
    [0.0, 0.5, 1.0]
    >>> make_leader([1.0, 2.0])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: leader: expected a 2-D array of numbers of shape (rows, n), ... got shape (2,)
    """
    if spec is None:
        return None
    if isinstance(spec, Reference):
        return spec
    if isinstance(spec, dict):
        return leader_from_toml(spec, key)
    if callable(spec):
        return FunctionLeader(spec, key)
    if isinstance(spec, (str, bytes, bool, np.bool_)) or is_number(spec):
        raise ScenarioError(f"{key}: expected a reference (e.g. rmfac.Leader), a 2-D array of shape (rows, n) "
                            f"or a callable y0(k), got {brief(spec, _SHOW)}")
    return SampledLeader(spec, key)


_MODELS = {
    "constant": ConstantLeader,
    "sine": SineLeader,
    "ramp": RampLeader,
}
_TOML_MODELS = ("constant", "ramp", "samples", "sine", "steps")


def _check_keys(table, key, allowed):
    unknown = sorted(set(table) - set(allowed), key=str)
    if unknown:
        raise ScenarioError(f"{key}.{key_text(unknown[0])}: unknown key in [{key}] (expected one of "
                            f"{sorted(allowed)})")


def _required(table, key, name, model):
    if name not in table:
        raise ScenarioError(f"{key}.{name}: required key is missing for model \"{model}\"")
    return table[name]


def _one_from_toml(table, key, in_terms):
    if not isinstance(table, dict):
        raise ScenarioError(f"{key}: expected a table, got {brief(table, _SHOW)}")
    if in_terms and "terms" in table:
        raise ScenarioError(f"{key}.terms: nested terms are refused (a term is one constant, steps, sine or "
                            f"ramp table)")
    choices = ("constant", "ramp", "sine", "steps") if in_terms else _TOML_MODELS
    if "model" in table:
        model = table["model"]
        if model == "callable":
            raise ScenarioError(f"{key}.model = \"callable\": a callable reference has no TOML form "
                                f"(pass the function in Python, e.g. Scenario(leader=fn))")
        if not isinstance(model, str) or model not in choices:
            raise ScenarioError(f"{key}.model = {brief(model, _SHOW)}: expected one of {list(choices)}")
    elif "samples" in table and not in_terms:
        model = "samples"
    elif "starts" in table or "values" in table:
        model = "steps"
    else:
        extra = "" if in_terms else ", samples = [[...], ...] or terms = [...]"
        raise ScenarioError(f"{key}: no model given: expected model = one of {list(choices)}, "
                            f"starts/values{extra}; got keys {brief(sorted(table, key=str), _SHOW)}")
    if model == "steps":
        _check_keys(table, key, ("model", "starts", "values"))
        return Leader(_required(table, key, "starts", model), _required(table, key, "values", model), key=key)
    if model == "samples":
        _check_keys(table, key, ("model", "samples"))
        return SampledLeader(_required(table, key, "samples", model), key=f"{key}.samples")
    cls = _MODELS[model]
    _check_keys(table, key, ("model",) + tuple(name for name, _, _ in cls.params))
    kw = {}
    for name, default, _ in cls.params:
        kw[name] = _required(table, key, name, model) if default is _REQUIRED else table.get(name, default)
    return cls(**kw, key=key)


def leader_from_toml(table: dict, key: str = "leader") -> Reference:
    """Parse a ``[leader]`` table into a :class:`Reference`.

    Accepted forms (each parameter is one number or a list of one per
    output component, booleans and strings refused):

    * ``starts``, ``values`` (optionally ``model = "steps"``): :class:`Leader`;
    * ``samples = [[...], ...]`` (optionally ``model = "samples"``): :class:`SampledLeader`;
    * ``model = "constant"``: ``offset``;
    * ``model = "sine"``: ``amplitude``, ``period`` (> 0), ``offset`` = 0, ``phase`` = 0;
    * ``model = "ramp"``: ``slope``, ``offset`` = 0;
    * ``terms = [{...}, ...]``: :class:`SumLeader` of constant/steps/sine/ramp tables.

    The lengths of list parameters are checked against n by
    :meth:`Reference.validate`.

    Raises
    ------
    ScenarioError
        Naming the key (``leader.terms[1].period``), the value and what was expected.

    Examples
    --------
    >>> ref = leader_from_toml({"model": "sine", "amplitude": [1, 2], "period": 8})
    >>> ref.describe()
    {'model': 'sine', 'offset': 0.0, 'amplitude': [1.0, 2.0], 'period': 8.0, 'phase': 0.0}
    >>> leader_from_toml({"model": "sine", "amplitud": 1, "period": 8})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: leader.amplitud: unknown key in [leader] (expected one of ['amplitude', ...])
    """
    if not isinstance(table, dict):
        raise ScenarioError(f"{key}: expected a table, got {brief(table, _SHOW)}")
    if "terms" not in table:
        return _one_from_toml(table, key, in_terms=False)
    if "model" in table:
        raise ScenarioError(f"{key}.model: a model and terms together are refused (give either one model or "
                            f"terms = [...])")
    _check_keys(table, key, ("terms",))
    terms = table["terms"]
    if not isinstance(terms, list) or not terms:
        raise ScenarioError(f"{key}.terms: expected a non-empty array of tables, got {brief(terms, _SHOW)}")
    return SumLeader([_one_from_toml(t, f"{key}.terms[{i}]", in_terms=True) for i, t in enumerate(terms)], key=key)


# ----------------------------------------------------------------------------- disturbances

class Disturbance:
    """Base class: no disturbance (d = 0)."""

    name = "none"

    def array(self, steps: int, n_agents: int, n: int) -> np.ndarray:
        """The disturbance over a horizon.

        Parameters
        ----------
        steps : int
            The horizon T.
        n_agents : int
            N, the number of agents.
        n : int
            The number of output components.

        Returns
        -------
        ndarray, shape (steps, N, n)
            d_i(k) for k = 0..steps-1 (zeros for the base class).

        Examples
        --------
        >>> Disturbance().array(2, n_agents=3, n=1).shape
        (2, 3, 1)
        >>> PaperDisturbance(period=8).array(3, n_agents=1, n=2)[2, 0].round(12).tolist()  # 0.1 (cos, sin)(pi/2)
        [0.0, 0.1]
        """
        return np.zeros((steps, n_agents, n))

    def describe(self):
        """The ``[disturbance]`` table of a scenario file.

        Returns
        -------
        dict
            ``{"model": "none"}``, or ``{"model": "paper", "period": T}``.

        Examples
        --------
        >>> Disturbance().describe(), PaperDisturbance(period=300).describe()
        ({'model': 'none'}, {'model': 'paper', 'period': 300})
        """
        return {"model": self.name}


@dataclass
class PaperDisturbance(Disturbance):
    """d1 = 0.1 cos(2 pi k/T), d2 = 0.1 sin(2 pi k/T) on every agent (n = 2).

    Parameters
    ----------
    period : float
        T in steps (default 1500, the paper's horizon).

    Examples
    --------
    >>> d = PaperDisturbance(period=4).array(steps=4, n_agents=2, n=2)
    >>> d.shape, d[:, 1].round(12).tolist()
    ((4, 2, 2), [[0.1, 0.0], [0.0, 0.1], [-0.1, 0.0], [-0.0, -0.1]])
    """

    period: float = 1500.0
    name = "paper"

    def __post_init__(self):
        p = self.period
        try:
            ok = is_finite(p) and p > 0
        except OverflowError:
            ok = False
        if not ok:
            raise ScenarioError(f"disturbance.period = {brief(p, _SHOW)}: expected a finite number in (0, inf)")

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
            raise TypeError(f"disturbance: expected a callable d(k), got {brief(fn, _SHOW)}")
        self.fn = fn

    def array(self, steps, n_agents, n):
        out = np.empty((steps, n_agents, n))
        for k in range(steps):
            r = self.fn(k)
            bad = first_non_number(r)
            try:
                if bad is not None:
                    raise ValueError
                out[k] = np.broadcast_to(np.asarray(r, dtype=float), (n_agents, n))
            except (TypeError, ValueError, OverflowError):
                raise ScenarioError(f"disturbance: the callable d(k) returned {brief(r, _SHOW)} at k = {k}, "
                                    f"expected numbers of shape ({n_agents}, {n}) or ({n},)") from None
        return out


def make_disturbance(spec) -> Disturbance:
    """A disturbance from None, "none", "paper", a :class:`Disturbance` or a callable."""
    if spec is None or (isinstance(spec, str) and spec == "none"):
        return Disturbance()
    if isinstance(spec, str) and spec == "paper":
        return PaperDisturbance()
    if isinstance(spec, str):
        raise ScenarioError(f"disturbance = {brief(spec, _SHOW)}: expected \"none\", \"paper\", "
                            "an rmfac.PaperDisturbance or a callable d(k)")
    if isinstance(spec, Disturbance):
        return spec
    return FunctionDisturbance(spec)
