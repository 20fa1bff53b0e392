"""The analysis package's one conversion to JSON-able values and its one TOML writer.

- :func:`to_json`: any value the analysis produces (dicts, lists, tuples, numpy arrays and scalars,
  dataclasses, complex numbers) as plain JSON-able Python values; NaN and infinities become ``None``
  (``null``), or with ``inf_text=True`` the infinities become the strings ``"inf"`` / ``"-inf"``.
  Used by the certificate (``Certificate.to_json``), the sweep's
  ``SWEEP.json``, the attack search's summaries and an attack study's ``result.json``.
- :func:`to_toml`: a TOML-shaped dict (e.g. :meth:`rmfac.Scenario.to_dict`) as TOML text, with
  floats written by ``repr`` so that ``tomllib`` reads them back exactly. It writes an attack
  study's ``worst.toml`` and the scenario shown in a sweep report.

Examples
--------
>>> import numpy as np
>>> to_json({"a": np.float64(1.5), "b": (np.int64(2), np.bool_(True)), "c": float("inf")})
{'a': 1.5, 'b': [2, True], 'c': None}
>>> print(to_toml({"steps": 3, "controller": {"eta": 0.25}}), end="")
steps = 3
<BLANKLINE>
[controller]
eta = 0.25
"""
from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np

__all__ = ["to_json", "to_toml"]


def to_json(value, *, inf_text=False):
    """``value`` as JSON-able Python values (``json.dumps`` accepts the result with ``allow_nan=False``).

    Parameters
    ----------
    value : object
        Dicts (keys become ``str``), lists and tuples (become lists), numpy arrays (as their
        ``tolist()``), numpy or Python booleans, integers and floats, dataclass instances (as
        ``dataclasses.asdict``), complex numbers (as their ``str``); anything else (strings, ``None``)
        is returned as it is.
    inf_text : bool
        Write an infinity as the string ``"inf"`` or ``"-inf"`` (the attack study's ``result.json``)
        instead of ``None``; NaN is ``None`` either way.

    Returns
    -------
    object
        The converted value.

    Examples
    --------
    >>> import numpy as np
    >>> to_json([np.nan, -np.inf, 2.0])
    [None, None, 2.0]
    >>> to_json([np.nan, -np.inf, 2.0], inf_text=True)
    [None, '-inf', 2.0]
    >>> to_json({1: np.arange(2), "z": 1 + 2j})
    {'1': [0, 1], 'z': '(1+2j)'}
    """
    if isinstance(value, dict):
        return {str(k): to_json(v, inf_text=inf_text) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json(v, inf_text=inf_text) for v in value]
    if isinstance(value, np.ndarray):
        return to_json(value.tolist(), inf_text=inf_text)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        if math.isfinite(f):
            return f
        if inf_text and math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return None
    if isinstance(value, (complex, np.complexfloating)):
        return str(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_json(dataclasses.asdict(value), inf_text=inf_text)
    return value


# ---------------------------------------------------------------------------------------------- TOML
BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def toml_key(k):
    """A TOML key: bare when it may be, else a quoted string."""
    return k if BARE_KEY.match(k) else json.dumps(k)


def toml_value(v):
    """One TOML value written inline (``nan``, ``inf``, ``repr`` of floats, inline tables)."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)  # shortest repr: parses back to the same float
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, np.ndarray):
        return toml_value(v.tolist())
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(str(k))} = {toml_value(x)}" for k, x in v.items()) + "}"
    if v is None:
        raise TypeError("to_toml: TOML has no null value")
    raise TypeError(f"to_toml: cannot write a {type(v).__name__}")


def _is_table_list(v):
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def _emit(d, path, lines, skip_none):
    for k, v in d.items():
        if v is None and skip_none:
            continue
        if not isinstance(v, dict) and not _is_table_list(v):
            lines.append(f"{toml_key(str(k))} = {toml_value(v)}")
    for k, v in d.items():
        p = path + [toml_key(str(k))]
        if isinstance(v, dict):
            lines.append("")
            lines.append(f"[{'.'.join(p)}]")
            _emit(v, p, lines, skip_none)
        elif _is_table_list(v):
            for item in v:
                lines.append("")
                lines.append(f"[[{'.'.join(p)}]]")
                _emit(item, p, lines, skip_none)


def to_toml(d: dict, *, skip_none=False) -> str:
    """A dict (e.g. :meth:`rmfac.Scenario.to_dict`) as TOML text; floats are written with ``repr``,
    so ``tomllib.loads`` gives them back exactly. Tables and arrays of tables for nested dicts and
    lists of dicts, inline values otherwise.

    Parameters
    ----------
    d : dict
        Keys are strings; values are numbers, strings, booleans, lists, dicts or lists of dicts.
    skip_none : bool
        Leave out the keys of tables whose value is ``None`` (TOML has no null) instead of raising
        ``TypeError``: for showing a dict read back from JSON.

    Returns
    -------
    str
        The TOML text (ends with a newline).

    Raises
    ------
    TypeError
        ``d`` is not a dict, or holds a value TOML cannot write (``None`` without ``skip_none``).

    Examples
    --------
    >>> import tomllib
    >>> d = {"steps": 3, "x": 0.1 + 0.2, "attack": {"dos": [{"intervals": [[0, 2]]}], "fdi": {"model": "none"}}}
    >>> print(to_toml(d))
    steps = 3
    x = 0.30000000000000004
    <BLANKLINE>
    [attack]
    <BLANKLINE>
    [[attack.dos]]
    intervals = [[0, 2]]
    <BLANKLINE>
    [attack.fdi]
    model = "none"
    <BLANKLINE>
    >>> tomllib.loads(to_toml(d)) == d
    True
    >>> print(to_toml({"a": None, "b": 1}, skip_none=True), end="")
    b = 1
    """
    if not isinstance(d, dict):
        raise TypeError(f"to_toml: expected a dict, got {type(d).__name__}")
    lines = []
    _emit(d, [], lines, skip_none)
    return "\n".join(lines).lstrip("\n") + "\n"
