"""The value checks of the attack models (their parameters, indices, windows and sizes).

Each raises :class:`~rmfac.errors.ScenarioError` naming the TOML key (or ValueError / TypeError for
the sizes of a method call). Helpers of the modules of :mod:`rmfac.model.attacks`, none exported.
"""
import math

import numpy as np

from rmfac.errors import ScenarioError

__all__ = []


def brief(value, limit=200):
    """repr(value) cut to ``limit`` characters."""
    r = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return r if len(r) <= limit else r[:limit - 20] + f" ... ({len(r)} characters)"


def is_num(v):
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def is_int(v):
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def plain(v):
    """numpy scalars and arrays as Python numbers and lists; tuples as lists."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    return v


def interval(lo, hi, lo_open, hi_open):
    return (("(" if lo_open or lo is None else "[") + ("-inf" if lo is None else f"{lo:g}") + ", "
            + ("inf" if hi is None else f"{hi:g}") + (")" if hi_open or hi is None else "]"))


def in_range(x, lo, hi, lo_open, hi_open):
    return ((lo is None or (x > lo if lo_open else x >= lo)) and (hi is None or (x < hi if hi_open else x <= hi)))


def number(value, key, lo=None, hi=None, lo_open=False, hi_open=False, integer=False, what=None):
    """``value`` as float (or int with ``integer``), or ScenarioError naming ``key``."""
    ok = is_int(value) if integer else (is_num(value) and math.isfinite(float(value)))
    if ok:
        x = int(value) if integer else float(value)
        ok = in_range(x, lo, hi, lo_open, hi_open)
    if not ok:
        what = what or ("an integer" if integer else "a number")
        raise ScenarioError(f"{key} = {brief(value)}: expected {what} in {interval(lo, hi, lo_open, hi_open)}")
    return x


def numbers(value, key, lo=None, lo_open=False):
    """One number or a non-empty list of numbers (one per component), kept as given (Python numbers)."""
    v = plain(value)
    items = v if isinstance(v, list) else [v]
    if (isinstance(v, list) and not v) or not all(is_num(x) for x in items):
        raise ScenarioError(f"{key}: expected one number or a list of numbers (one per component), "
                            f"got {brief(value)}")
    if not all(math.isfinite(x) and in_range(x, lo, None, lo_open, False) for x in items):
        what = "numbers" if isinstance(v, list) else "a number"
        raise ScenarioError(f"{key} = {brief(v)}: expected {what} in {interval(lo, None, lo_open, False)}")
    return v


def vec(value, n, key):
    """A parameter of :func:`numbers` as a float array (n,)."""
    if isinstance(value, list):
        if len(value) != n:
            what = "1 number" if n == 1 else f"{n} numbers"
            raise ScenarioError(f"{key}: expected one number or {what} (one per component), got {brief(value)}")
        return np.array(value, dtype=float)
    return np.full(n, float(value))


def check_indices(value, key):
    """"all" or a list of distinct integer indices (the range is checked by :func:`index_list`)."""
    v = plain(value)
    if isinstance(v, str) and v == "all":
        return "all"
    if not isinstance(v, list) or not all(is_int(x) for x in v):
        raise ScenarioError(f"{key}: expected \"all\" or a list of integer indices, got {brief(value)}")
    seen, dups = set(), set()
    for x in v:                               # O(len): a long list of agents is no quadratic check
        (dups if x in seen else seen).add(x)
    dups = sorted(dups)
    if dups:
        raise ScenarioError(f"{key}: indices {brief(dups)} repeated (expected distinct indices)")
    return [int(x) for x in v]


def index_list(value, size, key):
    value = check_indices(value, key)
    if value == "all":
        return list(range(size))
    bad = [v for v in value if not 0 <= v < size]
    if bad:
        raise ScenarioError(f"{key}: indices {brief(bad)} out of range (expected 0..{size - 1})")
    return list(value)


def check_windows(value, key):
    """None or a list of disjoint ``[k0, k1]`` integer windows with 0 <= k0 < k1."""
    if value is None:
        return None
    v = plain(value)
    ok = isinstance(v, list) and all(isinstance(w, list) and len(w) == 2 and all(is_int(x) for x in w) for w in v)
    if not ok:
        raise ScenarioError(f"{key}: expected a list of [k0, k1] integer step windows (steps k0 <= k < k1, "
                            f"e.g. [[200, 600]]), got {brief(value)}")
    ws = [[int(a), int(b)] for a, b in v]
    bad = [w for w in ws if not 0 <= w[0] < w[1]]
    if bad:
        verb = "is not a valid [k0, k1) window" if len(bad) == 1 else "are not valid [k0, k1) windows"
        raise ScenarioError(f"{key}: {brief(bad)} {verb} (expected integers 0 <= k0 < k1)")
    s = sorted(ws)
    for a, b in zip(s, s[1:]):
        if b[0] < a[1]:
            raise ScenarioError(f"{key}: windows {a} and {b} overlap (expected disjoint [k0, k1) windows)")
    return ws


def check_dims(steps, n_agents, n):
    for name, v in (("steps", steps), ("n_agents", n_agents), ("n", n)):
        if not is_int(v) or v < 1:
            raise ValueError(f"{name}: expected an integer >= 1, got {v!r}")
    return int(steps), int(n_agents), int(n)


def check_size(value, name, lo=0):
    """A size argument (steps, n_agents, n) of the DoS methods: an integer >= lo."""
    if not is_int(value):
        raise TypeError(f"{name}: got {brief(value)}, expected an integer >= {lo}")
    if value < lo:
        raise ValueError(f"{name}: got {brief(value)}, expected an integer >= {lo}")
    return int(value)


def step_index(k):
    """A step index from an int or an integral float (python-control passes t)."""
    if is_int(k):
        return int(k)
    if is_num(k) and float(k).is_integer():
        return int(k)
    raise ValueError(f"fdi: expected an integer step k, got {k!r}")
