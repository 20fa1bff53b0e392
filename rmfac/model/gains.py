"""The one gain registry: every controller gain with its names, default and intervals.

Every part of rmfac that names a gain reads :data:`GAINS`: the scenario
loader (TOML keys, defaults, validation), :class:`rmfac.Controller`, the
python-control blocks (``params``), the batched engine (``overrides``) and
the analysis package (sweeps, reports). Adding a gain is one row here.

Two intervals per gain:

- ``accepted``: what the simulator runs. It is wide on purpose: it admits the
  values practitioners use with the textbook MFAC laws (for example an
  estimator step ``rho`` up to 2, as in Hou and Jin's examples).
- ``theorem``: the interval the paper's convergence argument assumes. A value
  outside it still runs; the simulator warns once per validation, naming the
  interval, and :mod:`rmfac.analysis.certificates` is what judges the theorem's ranges.

An interval is a tuple ``(lo, hi, lo_open, hi_open)``. An infinite end is
unbounded and open, except that ``hi = inf`` with ``hi_open = False`` admits
inf itself (``(0, inf]``: the increment limit ``du_limit``, whose default inf
means "no limit"); ``lo == hi`` closed is the single value ``{lo}``.

The two remedies against DoS windup (docs/algorithm.rst, "Remedies"),
:data:`REMEDIES`, are gains like the others: ``hold_decay`` (step 4: a jammed
component keeps ``hold_decay`` times its last value; default 1, the paper's
hold) and ``du_limit`` (step 8: a limit on each component of the control
increment; a number or one per input component; default inf, no limit). The
theorem's interval of each is its default alone ({1} and {inf}): the paper's
proof covers neither remedy, so any other value is outside the theorem.

Names: the project follows the paper (``rho``, ``lambda`` = the estimator's
step and weight, ``eta``, ``mu`` = the control law's step and weight). Hou and
Jin's textbook and the MATLAB toolbox swap the letters:

=============  ===================  =======================
rmfac          meaning              Hou and Jin / toolbox
=============  ===================  =======================
``rho``        estimator step       eta
``lambda``     estimator weight     mu
``eta``        control-law step     rho (rho_1 .. rho_L)
``mu``         control-law weight   lambda
=============  ===================  =======================

Examples
--------
>>> from rmfac.model import gains
>>> gains.GAINS["lambda"].field, gains.GAINS["lambda"].default
('lam', 1.0)
>>> gains.GAINS["rho"].theorem, gains.GAINS["rho"].accepted
((0.0, 1.0, True, False), (0.0, 2.0, True, False))
>>> gains.defaults()["l3"]
1.9
>>> gains.interval_text(gains.GAINS["l3"].theorem)
'(1, 2]'
>>> [gains.interval_text(gains.GAINS["du_limit"].accepted), gains.interval_text(gains.GAINS["du_limit"].theorem)]
['(0, inf]', '{inf}']
"""
from __future__ import annotations

import math
import warnings
from typing import NamedTuple

from rmfac._checks import in_interval
from rmfac._checks import interval_text as _interval_text
from rmfac.errors import GainRangeWarning

INF = math.inf

#: l1..l8 chosen with the analysis tools (examples/choose_gains.py, docs: "Default observer gains")
PAPER_L = (0.53, 0.53, 1.90, 0.26, 0.07, 1.35, 0.50, 0.25)


class Gain(NamedTuple):
    """One row of the registry.

    Parameters
    ----------
    name : str
        The TOML key, python-control ``params`` name and override name (``"lambda"``).
    field : str
        The attribute of :class:`rmfac.Controller` (``"lam"``).
    default : float
        The default value.
    theorem : tuple
        The interval the paper's theorem assumes, ``(lo, hi, lo_open, hi_open)``;
        an infinite end is open (except an upper end inf with ``hi_open = False``: inf admitted).
    accepted : tuple
        The interval the simulator runs, in the same form.
    meaning : str
        A short description (with Hou and Jin's letter).

    Examples
    --------
    >>> g = GAINS["rho"]
    >>> g.field, g.default, interval_text(g.theorem), interval_text(g.accepted)
    ('rho', 0.1, '(0, 1]', '(0, 2]')
    """

    name: str        # TOML key, python-control params name, override name
    field: str       # attribute of rmfac.Controller
    default: float
    theorem: tuple
    accepted: tuple
    meaning: str


def _row(name, field, default, theorem, accepted, meaning):
    return name, Gain(name, field, float(default), theorem, accepted, meaning)


_OPEN_POS = (0.0, INF, True, True)
_NONNEG = (0.0, INF, False, True)
_ANY = (-INF, INF, True, True)
_L_THEOREM = {1: (0.0, 1.0, True, False), 2: (0.0, 1.0, True, False), 3: (1.0, 2.0, True, False),
              4: (0.0, 1.0, True, False), 5: (0.0, 1.0, True, False), 6: (1.0, 2.0, True, False),
              7: (0.0, 1.0, True, False), 8: (0.0, 1.0, True, False)}

#: the registry: TOML name -> :class:`Gain` (field, default, the theorem's and the accepted interval)
GAINS = dict([
    _row("eta", "eta", 0.1, (0.0, 1.0, True, False), _OPEN_POS, "control-law step (Hou: rho)"),
    _row("rho", "rho", 0.1, (0.0, 1.0, True, False), (0.0, 2.0, True, False), "estimator step (Hou: eta)"),
    _row("lambda", "lam", 1.0, _OPEN_POS, _OPEN_POS, "estimator weight (Hou: mu)"),
    _row("mu", "mu", 1.0, _OPEN_POS, _OPEN_POS, "control-law weight (Hou: lambda)"),
    _row("eps1", "eps1", 1e-5, _NONNEG, _NONNEG, "reset threshold on ||Phi(k)||"),
    _row("eps2", "eps2", 1e-5, _NONNEG, _NONNEG, "reset threshold on |du(k-1)| (|H(k-1)|)"),
    *(_row(f"l{j}", f"l{j}", PAPER_L[j - 1], _L_THEOREM[j], _ANY, f"observer gain l{j} (eq6-eq9)")
      for j in range(1, 9)),
    _row("hold_decay", "hold_decay", 1.0, (1.0, 1.0, False, False), (0.0, 1.0, False, False),
         "DoS hold decay (step 4): a jammed component keeps hold_decay x its last value; 1: the paper's hold"),
    _row("du_limit", "du_limit", INF, (INF, INF, False, False), (0.0, INF, True, False),
         "limit on each component of the control increment (step 8); inf: no limit"),
])

#: the scalar gains that are fields of rmfac.Controller (l1..l8 live in its vector ``l``)
SCALAR = ("eta", "rho", "lambda", "mu", "eps1", "eps2")
#: the observer gains l1..l8 (the entries of the list ``l``)
OBSERVER = tuple(f"l{j}" for j in range(1, 9))
#: the two remedies against DoS windup, fields of rmfac.Controller: ``hold_decay`` (a number) and
#: ``du_limit`` (a number or one per input component); their defaults are the paper's scheme
REMEDIES = ("hold_decay", "du_limit")
#: every registry name, in the registry's order
NAMES = tuple(GAINS)
#: Controller attribute -> registry name (``lam`` -> ``lambda``)
BY_FIELD = {g.field: g.name for g in GAINS.values()}


def defaults() -> dict:
    """The default value of every gain.

    Returns
    -------
    dict
        Registry name -> default (float), in the order of :data:`NAMES`.

    Examples
    --------
    >>> d = defaults()
    >>> d["eta"], d["lambda"], d["l1"], len(d) == len(NAMES)
    (0.1, 1.0, 0.53, True)
    """
    return {g.name: g.default for g in GAINS.values()}


def interval_text(iv) -> str:
    """``(0, 1]`` style text of an interval tuple.

    Parameters
    ----------
    iv : tuple
        ``(lo, hi, lo_open, hi_open)``; infinite ends are shown open, except ``hi = inf`` with
        ``hi_open = False`` (inf admitted: ``inf]``); a closed ``lo == hi`` is the single value ``{lo}``.

    Returns
    -------
    str

    Examples
    --------
    >>> interval_text((0.0, 1.0, True, False)), interval_text((0.0, INF, False, True))
    ('(0, 1]', '[0, inf)')
    >>> [interval_text(iv) for iv in ((0.0, INF, True, False), (1.0, 1.0, False, False), (INF, INF, False, False))]
    ['(0, inf]', '{1}', '{inf}']
    """
    lo, hi, lo_open, hi_open = iv
    if lo == hi and not lo_open and not hi_open:
        return f"{{{lo:g}}}"
    return _interval_text(None if lo == -INF else lo, None if hi == INF else hi, lo_open, hi_open,
                          inf=hi == INF and not hi_open)


def inside(value, iv) -> bool:
    """Whether ``value`` lies in the interval tuple ``iv``.

    Parameters
    ----------
    value : float
        The number to test.
    iv : tuple
        ``(lo, hi, lo_open, hi_open)``.

    Returns
    -------
    bool

    Examples
    --------
    >>> inside(1.0, (0.0, 1.0, True, False)), inside(0.0, (0.0, 1.0, True, False))
    (True, False)
    >>> inside(INF, (0.0, INF, True, False)), inside(INF, (0.0, INF, True, True)), inside(2.0, (INF, INF, False, False))
    (True, False, False)
    """
    return in_interval(value, *iv)


def warn_outside_theorem(values: dict, key: str = "controller", stacklevel: int = 3) -> list:
    """Warn once (one warning for all of them) about the gains of ``values`` that lie outside
    the theorem's interval.

    Parameters
    ----------
    values : dict
        Registry name -> value or array of values; unknown names and None values are skipped.
    key : str
        The TOML table that the message names (default ``controller``).
    stacklevel : int
        As for ``warnings.warn`` (default 3: the caller's caller).

    Returns
    -------
    list of str
        ``"key.name = value (theorem: interval)"`` for every gain outside (the first
        offending value of an array); empty when there is none (and no warning).

    Warns
    -----
    GainRangeWarning
        When the list is not empty.

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore", GainRangeWarning)
    ...     warn_outside_theorem({"rho": 1.5, "eta": 0.1, "l3": [1.5, 0.5]})
    ['controller.rho = 1.5 (theorem: (0, 1])', 'controller.l3 = 0.5 (theorem: (1, 2])']
    >>> warn_outside_theorem({"rho": 0.5})
    []
    """
    import numpy as np

    out = []
    for name, v in values.items():
        g = GAINS.get(name)
        if g is None or v is None:
            continue
        arr = np.asarray(v, dtype=float).ravel()        # any shape: per variant, per component
        bad = arr[~np.array([inside(float(x), g.theorem) for x in arr.ravel()], dtype=bool)] if arr.size else arr
        if bad.size:
            out.append(f"{key}.{name} = {float(bad.ravel()[0]):g} (theorem: {interval_text(g.theorem)})")
    if out:
        warnings.warn("outside the interval the paper's theorem assumes (the run goes ahead; "
                      "`rmfac certify` judges it): " + "; ".join(out), GainRangeWarning, stacklevel=stacklevel)
    return out


def table_markdown() -> str:
    """The registry as a Markdown table (for the docs).

    Returns
    -------
    str
        A header, a separator and one row per gain, in the order of :data:`NAMES`.

    Examples
    --------
    >>> lines = table_markdown().splitlines()
    >>> len(lines) == 2 + len(GAINS), lines[2]
    (True, '| `eta` | `eta` | 0.1 | (0, 1] | (0, inf) | control-law step (Hou: rho) |')
    """
    rows = ["| gain | Controller field | default | theorem's interval | accepted | meaning |",
            "|---|---|---|---|---|---|"]
    for g in GAINS.values():
        rows.append(f"| `{g.name}` | `{g.field}` | {g.default:g} | {interval_text(g.theorem)} | "
                    f"{interval_text(g.accepted)} | {g.meaning.replace('|', chr(92) + '|')} |")
    return "\n".join(rows)


__all__ = ["GAINS", "Gain", "PAPER_L", "SCALAR", "OBSERVER", "REMEDIES", "NAMES", "BY_FIELD", "defaults",
           "interval_text", "inside", "warn_outside_theorem", "table_markdown"]
