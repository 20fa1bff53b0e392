"""Bounds on what a scenario may ask for, checked before anything is allocated, and the one check
of scenario values (a number is a real number: never a string, a boolean or None).

Sizes
    ``steps`` is an integer in [1, :data:`MAX_STEPS`]; a scenario file is at most
    :data:`MAX_FILE_BYTES` long and nested at most :data:`MAX_DEPTH` tables / arrays deep; one value
    (an adjacency, an edge list, leader samples, ...) holds at most :data:`MAX_ELEMENTS` entries; an
    integer fits the 64 bits TOML allows.
Memory
    :func:`trajectory_bytes` and :func:`run_bytes` estimate what a run allocates (the trajectory
    arrays of ``rmfac.sim.result.PER_STEP``, and what even a metrics-only run of
    :func:`rmfac.simulate_batch` keeps per step: the disturbance, the DoS flags, the compiled FDI
    tables). The ``check_*`` functions compare the estimate with :func:`memory_limit` (a fraction
    :data:`MEMORY_FRACTION` of the machine's memory, or ``RMFAC_MEMORY_LIMIT``) and refuse with
    :class:`LimitError`, a :class:`~rmfac.errors.ScenarioError` whose one-line message gives the
    estimate and the way out.
Values
    :func:`is_number`, :func:`first_non_number` and :func:`numbers` decide what a number is for every
    parser (graph, signals, plants, controller, attacks); :func:`brief` shows at most ~200
    characters of any value in a message.

Examples
--------
>>> from rmfac import limits
>>> limits.check_steps(1500)
1500
>>> limits.check_steps(9223372036854775807)
Traceback (most recent call last):
...
rmfac.limits.LimitError: steps = 9223372036854775807: more than the limit of 2147483647 steps \
(rmfac.limits.MAX_STEPS)
>>> limits.format_bytes(limits.trajectory_bytes(steps=10_000_000, n_agents=3))
'6.4 GiB'
>>> limits.brief(list(range(100_000)))[-32:]
' 49, 50, 51 ... (100000 entries)'
"""
from __future__ import annotations

import math
import numbers as _numbers_abc
import os
import re
from typing import NamedTuple

import numpy as np

from rmfac.errors import ScenarioError

__all__ = ["MAX_STEPS", "MAX_AGENTS", "MAX_DEPTH", "MAX_ELEMENTS", "MAX_FILE_BYTES", "MEMORY_FRACTION", "SHOW",
           "LimitError", "brief", "key_text", "is_number", "first_non_number", "count_elements", "check_elements",
           "check_tree", "numbers", "check_steps", "check_agents", "machine_memory", "memory_limit",
           "format_bytes", "trajectory_bytes", "world_bytes", "graph_bytes", "run_bytes", "result_file_bytes",
           "check_memory", "check_graph", "check_scenario", "check_simulate", "check_batch", "check_montecarlo",
           "check_sweep", "check_reproduce"]

#: The largest number of steps of a run (also the largest leader ``starts`` entry).
MAX_STEPS = 2 ** 31 - 1
#: The largest number of agents of a graph (CSR indices stay 32-bit).
MAX_AGENTS = 2 ** 31 - 1
#: How deep a scenario may nest tables and arrays (a dense adjacency is 3 levels below the file).
MAX_DEPTH = 32
#: The most entries of one value given as a (nested) list: an adjacency, an edge list, samples ...
MAX_ELEMENTS = 10_000_000
#: The largest scenario file read (a 10,000-agent edge list is ~1 MB; generators are a few lines).
MAX_FILE_BYTES = 128 * 2 ** 20
#: The fraction of the machine's memory a run may take (see :func:`memory_limit`).
MEMORY_FRACTION = 0.5
#: Characters of a value shown in an error message (:func:`brief`).
SHOW = 200

_INT64 = 2 ** 63
_PLAIN = frozenset((int, float))                   # the types of numbers as files give them (bool is not int here)
_SCALAR = frozenset((int, float, str, bool))       # ... and the other scalars of a TOML array
_BIG_INT_BITS = 1024          # integers longer than this are shown by their number of digits


class LimitError(ScenarioError):
    """A scenario, value or run beyond the limits of this module: the message names the key (or the
    run), the estimate and the way out. A :class:`~rmfac.errors.ScenarioError` (so a ValueError).

    Parameters
    ----------
    *args
        As for ValueError: the one message.

    Examples
    --------
    >>> try:
    ...     check_steps(2 ** 40)
    ... except ScenarioError as e:
    ...     print(type(e).__name__, str(e)[:32])
    LimitError steps = 1099511627776: more than
    """


# ============================================================================ showing values

class _KV(NamedTuple):
    key: object
    value: object


def _scalar_text(v, budget):
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > _BIG_INT_BITS:
        digits = int(v.bit_length() * math.log10(2)) + 1
        return f"<{'-' if v < 0 else ''}an integer of ~{digits} digits>", True
    if isinstance(v, (str, bytes)):
        if len(v) > budget:
            return repr(v[:budget]), False
        return repr(v), True
    try:
        r = repr(v)
    except Exception:  # a user's object whose repr fails: its type is enough
        r = f"<{type(v).__name__}>"
    return (r, True) if len(r) <= budget else (r[:budget], False)


def _repr_upto(value, budget):
    """``(text, complete)``: repr(value) (arrays as lists, numpy scalars as Python numbers), or its
    first ``budget`` or so characters; iterative, so nesting depth does not matter."""
    parts, size = [], 0
    frames = [[iter((value,)), "", True]]
    while frames:
        if size > budget:
            return "".join(parts), False
        frame = frames[-1]
        try:
            v = next(frame[0])
        except StopIteration:
            frames.pop()
            parts.append(frame[1])
            size += len(frame[1])
            continue
        if not frame[2]:
            parts.append(", ")
            size += 2
        frame[2] = False
        if isinstance(v, _KV):
            t, _ = _scalar_text(v.key, budget)
            parts.append(t + ": ")
            size += len(t) + 2
            frames.append([iter((v.value,)), "", True])
            continue
        if isinstance(v, np.ndarray) and v.ndim == 0:
            v = v.item()
        if isinstance(v, (list, tuple, np.ndarray)):
            o, c = ("(", ")") if isinstance(v, tuple) else ("[", "]")
            parts.append(o)
            size += 1
            frames.append([iter(v), c, True])
        elif isinstance(v, dict):
            parts.append("{")
            size += 1
            frames.append([(_KV(k, x) for k, x in v.items()), "}", True])
        else:
            t, ok = _scalar_text(v, budget - size + 1)
            parts.append(t)
            size += len(t)
            if not ok:
                return "".join(parts), False
    return "".join(parts), True


def _size_note(v):
    if isinstance(v, (str, bytes)):
        return f" ({len(v)} characters)"
    if isinstance(v, np.ndarray):
        return f" (an array of shape {v.shape})"
    if isinstance(v, (list, tuple)):
        return f" ({len(v)} entries)"
    if isinstance(v, dict):
        return f" ({len(v)} keys)"
    return ""


def brief(value, limit=SHOW) -> str:
    """``repr(value)`` for a message, cut to about ``limit`` characters.

    Arrays are shown as lists and numpy scalars as Python numbers; a longer value is cut and ends
    with its size (``... (200000 entries)``); an integer of more than 300 digits is shown by its
    number of digits. The work is bounded by ``limit``, not by the size of the value, and the
    result is one line.

    Parameters
    ----------
    value : object
        Anything.
    limit : int
        The most characters shown of the value (default :data:`SHOW`, 200).

    Returns
    -------
    str
        At most ``limit`` + ~40 characters.

    Examples
    --------
    >>> brief([1, 2.5, "a"])
    "[1, 2.5, 'a']"
    >>> brief("x" * 100_000, limit=20)
    "'xxxxxxxxxxxxxxxx ... (100000 characters)"
    >>> brief(10 ** 5000)
    '<an integer of ~5001 digits>'
    """
    text, complete = _repr_upto(value, limit)
    if complete and len(text) <= limit:
        return text
    return text[:max(limit - 3, 8)] + " ..." + _size_note(value)


_PLAIN_KEY = re.compile(r"^[A-Za-z0-9_.\-\[\]]{1,64}$")


def key_text(key) -> str:
    """A key (a TOML table key) as shown in a message: itself when it is a plain name, else
    :func:`brief` of it (quoted, one line, at most ~64 characters).

    Parameters
    ----------
    key : object
        The key (a string from a file; anything from Python).

    Returns
    -------
    str

    Examples
    --------
    >>> key_text("eta"), key_text("two words"), key_text("x" * 500)[:12]
    ('eta', "'two words'", "'xxxxxxxxxxx")
    """
    if isinstance(key, str) and _PLAIN_KEY.match(key):
        return key
    return brief(key, 64)


# ============================================================================ what a number is

def is_number(v) -> bool:
    """Whether ``v`` is a real number: ``int``, ``float`` or a numpy integer / floating scalar, and not a
    boolean. Strings (``"1"``), booleans, None, complex numbers and containers are not.

    Parameters
    ----------
    v : object

    Returns
    -------
    bool

    Examples
    --------
    >>> [is_number(v) for v in (1, 2.5, np.float32(1), "1", True, np.bool_(False), None, 1j, [1])]
    [True, True, True, False, False, False, False, False, False]
    """
    return isinstance(v, _numbers_abc.Real) and not isinstance(v, (bool, np.bool_))


def first_non_number(value):
    """The first entry (row-major) of a number or nested list / tuple / array that is not a real
    number (:func:`is_number`), as ``(index, entry)``; None when every entry is one.

    A numeric ndarray is accepted without a look at its entries. A non-empty list nested in a list
    is walked, so a ragged value is not an error here (``np.array`` says so later).

    Parameters
    ----------
    value : object

    Returns
    -------
    tuple or None
        ``(index, entry)`` with ``index`` a list of positions (``[]`` for ``value`` itself).

    Examples
    --------
    >>> first_non_number([[0, 1], [1, "1"]])
    ([1, 1], '1')
    >>> first_non_number([[1.0, 2], [3, 4]]) is None, first_non_number(True)
    (True, ([], True))
    """
    stack = [([], value)]
    while stack:
        idx, v = stack.pop()
        if isinstance(v, np.ndarray):
            if v.dtype.kind in "iuf":
                continue
            if v.ndim == 0:
                v = v.item()
            else:
                v = list(v)
        if isinstance(v, (list, tuple)):
            if set(map(type, v)) <= _PLAIN:          # a row of Python numbers: nothing to look at (fast)
                continue
            stack.extend((idx + [j], x) for j, x in reversed(list(enumerate(v))) if type(x) not in _PLAIN)
        elif not is_number(v):
            return idx, v
    return None


def count_elements(value, limit=MAX_ELEMENTS) -> int:
    """The number of entries of a nested list / tuple / array, counted until it passes ``limit``.

    A rectangular list is counted from the lengths along its first entries (so
    ``[[0] * 10_000] * 10_000`` costs nothing to count); a ragged one entry by entry.

    Parameters
    ----------
    value : object
        A number counts 1; a list its leaves (an empty list 0).
    limit : int
        Counting stops once the count passes it (the result is then > ``limit``).

    Returns
    -------
    int

    Examples
    --------
    >>> count_elements([[1, 2, 3], [4, 5, 6]]), count_elements(7), count_elements([[0] * 10_000] * 10_000)
    (6, 1, 100000000)
    """
    if isinstance(value, np.ndarray):
        return int(value.size)
    # along the first entries: exact for a rectangular value
    probe, v = 1, value
    while isinstance(v, (list, tuple, np.ndarray)):
        if isinstance(v, np.ndarray):
            probe *= int(v.size)
            break
        probe *= len(v)
        if not v:
            break
        v = v[0]
    if probe > limit:
        return probe
    total, stack = 0, [value]
    while stack:
        v = stack.pop()
        if isinstance(v, np.ndarray):
            total += int(v.size)
        elif isinstance(v, (list, tuple)):
            if any(issubclass(t, (list, tuple, np.ndarray)) for t in set(map(type, v))):
                stack.extend(v)
            else:
                total += len(v)                     # a row of scalars
        else:
            total += 1
        if total > limit:
            break
    return total


def _hint(key):
    last = str(key).rsplit(".", 1)[-1]
    if last == "adjacency":
        k = str(key).rsplit(".", 1)[0]
        return f": give the graph as {k}.edges with {k}.agents, or as a {k}.generator"
    if last == "samples":
        return ": give the reference as a model (sine, ramp, steps, ...)"
    return ""


def check_elements(value, key, limit=MAX_ELEMENTS) -> int:
    """Refuse a (nested) list with more than ``limit`` entries before anything is built from it.

    Parameters
    ----------
    value : object
        The value (numpy arrays, already in memory, are not refused).
    key : str
        Its name in messages (``graph.adjacency``).
    limit : int
        Default :data:`MAX_ELEMENTS`.

    Returns
    -------
    int
        The count (:func:`count_elements`).

    Raises
    ------
    LimitError
        Naming the key, the count and the way out.

    Examples
    --------
    >>> check_elements([[0, 1], [1, 0]], "graph.adjacency")
    4
    >>> check_elements([[0] * 10_000] * 10_000, "graph.adjacency")
    Traceback (most recent call last):
    ...
    rmfac.limits.LimitError: graph.adjacency: 100000000 entries, more than the limit of 10000000 of one value \
(rmfac.limits.MAX_ELEMENTS): give the graph as graph.edges with graph.agents, or as a graph.generator
    """
    if isinstance(value, np.ndarray):
        return int(value.size)
    c = count_elements(value, limit)
    if c > limit:
        raise LimitError(f"{key}: {c} entries, more than the limit of {limit} of one value "
                         f"(rmfac.limits.MAX_ELEMENTS){_hint(key)}")
    return c


def check_tree(data, key="", max_depth=MAX_DEPTH, max_elements=MAX_ELEMENTS) -> None:
    """Check a TOML-shaped value as a whole before any parser looks at it: nested at most ``max_depth``
    tables / arrays deep, at most ``max_elements`` entries in one array value, and every integer
    within the 64 bits TOML allows (so no later ``float()`` overflows). Iterative: any depth is safe.

    Parameters
    ----------
    data : dict or list
        As ``tomllib.load`` gives it (or a dict built in Python).
    key : str
        The key of ``data`` itself ("" for a whole file).
    max_depth, max_elements : int
        Defaults :data:`MAX_DEPTH` and :data:`MAX_ELEMENTS`.

    Raises
    ------
    LimitError
        Naming the key.

    Examples
    --------
    >>> check_tree({"steps": 10, "graph": {"adjacency": [[0, 1], [1, 0]]}})
    >>> check_tree({"controller": {"l": [[[[[1]]]]]}}, max_depth=4)
    Traceback (most recent call last):
    ...
    rmfac.limits.LimitError: controller.l: nested deeper than 4 levels
    >>> check_tree({"steps": 2 ** 64})
    Traceback (most recent call last):
    ...
    rmfac.limits.LimitError: steps = 18446744073709551616: an integer outside the 64-bit range \
[-2**63, 2**63 - 1] of TOML
    """
    stack = [(key, data, 0, False)]
    while stack:
        k, v, depth, in_array = stack.pop()
        if isinstance(v, (dict, list, tuple)):
            if depth >= max_depth:
                raise LimitError(f"{k or 'file'}: nested deeper than {max_depth} levels")
            if isinstance(v, dict):
                for name, x in v.items():
                    stack.append((f"{k}.{key_text(name)}" if k else key_text(name), x, depth + 1, False))
            else:
                if not in_array:
                    check_elements(v, k, max_elements)
                if _bad_int(v, k, depth, stack):          # a row of scalars (fast): only the integers' range
                    continue
                inline = depth + 2 < max_depth
                for j, x in enumerate(v):
                    if inline and type(x) is list and _bad_int(x, k, depth + 1, stack):
                        continue                           # rows of scalars, checked without a stack entry each
                    sub = f"{k}[{j}]" if isinstance(x, dict) else k
                    stack.append((sub, x, depth + 1, not isinstance(x, dict)))
        elif isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)):
            if not -_INT64 <= v < _INT64:
                raise LimitError(f"{k} = {brief(v)}: an integer outside the 64-bit range [-2**63, 2**63 - 1] "
                                 "of TOML")


def _bad_int(row, k, depth, stack):
    """Whether ``row`` (a list) holds scalars only; an integer beyond 64 bits in it is pushed on ``stack``
    (to be reported there)."""
    types = set(map(type, row))
    if not types <= _SCALAR:
        return False
    if int in types:
        ints = [x for x in row if type(x) is int]
        if max(ints) >= _INT64 or min(ints) < -_INT64:
            stack.append((k, next(x for x in ints if not -_INT64 <= x < _INT64), depth + 1, True))
    return True


def numbers(value, key, shape=None, expected=None, finite=True, limit=MAX_ELEMENTS) -> np.ndarray:
    """The one check of a numeric value: a float array of real numbers (never strings, booleans or
    None), of ``shape`` when given, finite unless ``finite=False``, with at most ``limit`` entries
    (counted before the array is built). Every message names ``key`` and shows at most ~200
    characters of the value.

    Parameters
    ----------
    value : object
        A number, a (nested) list / tuple or an array.
    key : str
        The key named by messages.
    shape : tuple, optional
        The expected shape; None in it means any size (``(None, 2)``).
    expected : str, optional
        What the messages say was expected (default "numbers" or "an array of shape ...").
    finite : bool
        Refuse NaN and infinities (default True).
    limit : int
        The most entries (default :data:`MAX_ELEMENTS`).

    Returns
    -------
    ndarray of float64

    Raises
    ------
    ScenarioError
        Naming the key, and the offending entry with its position and type.

    Examples
    --------
    >>> numbers([[1, 2], [3, 4.5]], "plant.A", shape=(2, 2)).tolist()
    [[1.0, 2.0], [3.0, 4.5]]
    >>> numbers(["1", 0, 0], "graph.pinning")
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: graph.pinning: expected numbers, got '1' (str) at [0]
    >>> numbers([[1, 2], [3]], "plant.A")
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: plant.A: expected a rectangular array of numbers (rows of equal length), \
got [[1, 2], [3]]
    """
    sh = None if shape is None else "(" + ", ".join("N" if s is None else str(s) for s in shape) + \
        (",)" if len(shape) == 1 else ")")
    expected = expected or ("numbers" if shape is None else f"an array of numbers of shape {sh}")
    check_elements(value, key, limit)
    bad = first_non_number(value)
    if bad is not None:
        idx, v = bad
        at = f" at {idx}" if idx else ""
        raise ScenarioError(f"{key}: expected {expected}, got {brief(v)} ({type(v).__name__}){at}")
    try:
        with np.errstate(over="ignore"):
            a = np.array(value, dtype=float)
    except OverflowError:
        raise ScenarioError(f"{key}: expected finite numbers, got an integer too large for a float in "
                            f"{brief(value)}") from None
    except (TypeError, ValueError):
        raise ScenarioError(f"{key}: expected a rectangular array of numbers (rows of equal length), "
                            f"got {brief(value)}") from None
    if shape is not None and (a.ndim != len(shape) or any(s is not None and s != t for s, t in zip(shape, a.shape))):
        raise ScenarioError(f"{key}: expected shape {sh}, got {a.shape}")
    if finite and not np.all(np.isfinite(a)):
        where = np.argwhere(~np.isfinite(a))[0].tolist() if a.ndim else []
        at = f" at {where}" if where else ""
        raise ScenarioError(f"{key}: expected finite numbers, got {brief(a[tuple(where)])}{at}")
    return a


def check_steps(steps, key="steps") -> int:
    """``steps`` as an int in [1, :data:`MAX_STEPS`], or an error naming ``key``.

    Parameters
    ----------
    steps : object
        The number of steps T.
    key : str
        Its name in messages (``steps``, ``--steps``).

    Returns
    -------
    int

    Raises
    ------
    ScenarioError
        Not an integer (booleans and strings are not), or < 1.
    LimitError
        More than :data:`MAX_STEPS`.

    Examples
    --------
    >>> check_steps(20)
    20
    >>> check_steps("20")
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: steps = '20': expected an integer in [1, 2147483647]
    """
    if not (isinstance(steps, (int, np.integer)) and not isinstance(steps, (bool, np.bool_))) or steps < 1:
        raise ScenarioError(f"{key} = {brief(steps)}: expected an integer in [1, {MAX_STEPS}]")
    if steps > MAX_STEPS:
        raise LimitError(f"{key} = {brief(steps)}: more than the limit of {MAX_STEPS} steps (rmfac.limits.MAX_STEPS)")
    return int(steps)


def check_agents(n_agents, key="graph.agents") -> int:
    """``n_agents`` as an int in [1, :data:`MAX_AGENTS`], or an error naming ``key``.

    Parameters
    ----------
    n_agents : object
        N.
    key : str
        Its name in messages.

    Returns
    -------
    int

    Raises
    ------
    ScenarioError
        Not an integer, or < 1.
    LimitError
        More than :data:`MAX_AGENTS`.

    Examples
    --------
    >>> check_agents(10_000)
    10000
    >>> check_agents(2 ** 40)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rmfac.limits.LimitError: graph.agents = 1099511627776: more than the limit of 2147483647 agents ...
    """
    if not (isinstance(n_agents, (int, np.integer)) and not isinstance(n_agents, (bool, np.bool_))) or n_agents < 1:
        raise ScenarioError(f"{key} = {brief(n_agents)}: expected an integer in [1, {MAX_AGENTS}]")
    if n_agents > MAX_AGENTS:
        raise LimitError(f"{key} = {brief(n_agents)}: more than the limit of {MAX_AGENTS} agents "
                         "(rmfac.limits.MAX_AGENTS)")
    return int(n_agents)


# ============================================================================ memory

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
    paper: int        # paper FDI entries (a (T, N) mask each)
    replay: int       # replay entries (a (T,) source table each)
    replay_len: int   # the longest recording (per-variant memory)
    tables: int       # noise FDI entries and markov DoS blocks (a (T, N, n) draw each)


def _order(v, lo, default):
    """A pseudo-order of a controller that may not be validated yet (else ``default``)."""
    ok = isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) and lo <= v <= 64
    return int(v) if ok else default


def _sizes(sc):
    T, N, n, m = sc.steps, sc.n_agents, sc.n, sc.m
    c = sc.controller
    Ly, Lu = _order(getattr(c, "Ly", 0), 0, 0), _order(getattr(c, "Lu", 1), 1, 1)
    phi0 = getattr(c, "phi0", None)
    L = phi0.shape[1] if isinstance(phi0, np.ndarray) and phi0.ndim == 2 else n * Ly + m * Lu
    leaves = sc.fdi.leaves() if hasattr(sc.fdi, "leaves") else []
    names = [getattr(e, "name", "") for e in leaves]
    replay = [e for e in leaves if getattr(e, "name", "") == "replay"]
    rlen = max((int(getattr(e, "length", 0)) for e in replay), default=0)
    markov = sum(type(b).__name__ == "MarkovDos" for b in getattr(sc.dos, "blocks", []))
    return _Sizes(T, N, n, m, L, Ly, Lu, getattr(c, "scheme", "") == "resilient", not sc.leaderless,
                  names.count("paper"), len(replay), rlen, names.count("noise") + markov)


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


def world_bytes(steps, n_agents, n=2, paper=1, replay=0, tables=0, leader=True) -> int:
    """The bytes a run keeps per step whether or not it records trajectories (a metrics-only run's
    O(T N n) part): the disturbance d (T, N, n) and its copy, the DoS flags (float, bool and uint8),
    the compiled FDI program (``add``, ``scale`` and their temporaries; a (T, N) mask per ``paper``
    entry, a (T,) table per ``replay`` entry, a (T, N, n) draw per noise entry or markov DoS block) and
    the leader's y0 (T, n) (three copies).

    Parameters
    ----------
    steps : int
        T.
    n_agents : int
        N.
    n : int
        Outputs of an agent.
    paper, replay, tables : int
        Numbers of paper FDI entries, replay entries, and noise entries + markov blocks.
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
    return 34 * tnn + 8 * T * N * paper + 8 * T * replay + 8 * tnn * tables + (24 * T * n if leader else 0)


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
    world = world_bytes(s.T, s.N, s.n, s.paper, s.replay, s.tables, s.leader)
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
        N (checked against :data:`MAX_AGENTS`).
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


def check_sweep(scenario, points, seeds=0, points_per_task=None) -> int:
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
    >>> check_sweep(rmfac.paper_scenario("leader-follower", steps=1500), 100, seeds=10) < 2 ** 30
    True
    """
    P, reps = int(points), max(1, int(seeds))
    ppt = P if points_per_task is None else max(1, min(P, int(points_per_task)))
    B = ppt * reps
    need = run_bytes(scenario, B, True, None, dos_schedules=max(1, min(int(seeds), B)))
    need += 8 * P * reps * 40
    return check_memory(need, f"a sweep of {P} grid points x {reps} runs of {_scenario_text(scenario)}",
                        "use fewer grid points or seeds, points_per_task, or fewer steps")


def check_reproduce(steps) -> int:
    """Refuse ``rmfac reproduce`` (12 runs of the paper's scenarios with trajectories, all kept for the
    figures) when it would not fit in memory.

    Parameters
    ----------
    steps : int
        Steps per run (checked by :func:`check_steps` first).

    Returns
    -------
    int
        The estimate (bytes).

    Raises
    ------
    ScenarioError, LimitError

    Examples
    --------
    >>> check_reproduce(1500) < 2 ** 30
    True
    """
    T = check_steps(steps, "--steps")
    need = 0
    for N, leader in ((3, False), (6, True)):
        for resilient in (True, False, False):
            need += 2 * trajectory_bytes(T, N, leader=leader, resilient=resilient)
    need += trajectory_bytes(T, 6) + world_bytes(T, 6)
    return check_memory(need, f"reproduce with steps = {T}", "use fewer steps (--steps)")
