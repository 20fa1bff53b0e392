"""The one home of every value check of rmfac: what a number, an integer and a flag are, the size
bounds of a scenario, and the checks of scenario keys and API arguments (every one written once).

Sizes
    ``steps`` is an integer in [1, :data:`MAX_STEPS`]; a scenario file is at most
    :data:`MAX_FILE_BYTES` long and nested at most :data:`MAX_DEPTH` tables / arrays deep; one value
    (an adjacency, an edge list, leader samples, ...) holds at most :data:`MAX_ELEMENTS` entries; an
    integer fits the 64 bits TOML allows. A value beyond a bound is refused with
    :class:`~rmfac.errors.LimitError`.
Values
    :func:`is_number`, :func:`is_integer`, :func:`is_finite`, :func:`first_non_number` and
    :func:`numbers` decide what a number is for every parser (graph, signals, plants, controller,
    attacks); :func:`brief` shows at most ~200 characters of any value in a message.
Message forms (one per surface; each check written once)
    A scenario key (a file's key, or the same value given to a model class such as an attack model)
    is checked by :func:`check_number` / :func:`check_interval` / :func:`check_bool`
    (``key = value: expected ... in [lo, hi]``) and, for lists, by ``component_numbers``,
    ``check_indices`` and ``index_list`` (``key: expected ..., got value``); the exception is a
    :class:`~rmfac.errors.ScenarioError`, or the ``error`` class given (e.g.
    :class:`~rmfac.errors.GraphError`). A Python argument of a function or settings object is
    checked by :func:`check_real` (with its shorthands :func:`check_tail`, :func:`check_positive`,
    :func:`check_mean_length`), :func:`check_count`, :func:`check_flag` and :func:`check_progress`,
    and by the list checks with ``error=ValueError`` (:func:`refusal` picks the form):
    ``name: got value, expected ...``, a TypeError for a value of the wrong type and a ValueError
    for one out of range. Both forms use the same predicates (:func:`is_number`,
    :func:`in_interval`) and the same interval text (:func:`interval_text`, :func:`number_text`);
    the command line (``rmfac attack``) parses an option's text and runs the same checks, naming
    the option and the text as typed (``--tau-d 0: expected a number > 0 (or inf)``).

Examples
--------
>>> from rmfac import _checks
>>> _checks.check_steps(1500)
1500
>>> _checks.check_steps(9223372036854775807)
Traceback (most recent call last):
...
rmfac.errors.LimitError: steps = 9223372036854775807: more than the limit of 2147483647 steps \
(rmfac._checks.MAX_STEPS)
>>> _checks.brief(list(range(100_000)))[-32:]
' 49, 50, 51 ... (100000 entries)'
"""
from __future__ import annotations

import math
import numbers as _numbers_abc
import re
from typing import NamedTuple

import numpy as np

from rmfac.errors import LimitError, ScenarioError

__all__ = ["MAX_STEPS", "MAX_AGENTS", "MAX_DEPTH", "MAX_ELEMENTS", "MAX_FILE_BYTES", "SHOW",
           "brief", "counted", "key_text", "shape_text", "is_number", "is_integer", "is_finite", "is_bool",
           "has_bool_or_str",
           "first_non_number", "count_elements", "check_elements", "check_tree", "numbers", "check_param",
           "check_steps", "check_agents", "interval_text", "in_interval", "check_number", "check_interval",
           "check_bool",
           "check_tail", "check_positive", "check_mean_length", "check_count", "check_flag", "check_progress",
           "number_text", "check_real", "user_array", "check_matrix_norm", "check_float_array",
           "refusal"]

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
#: The fraction of the machine's memory a run may take (see :func:`rmfac.memory.memory_limit`).
#: Characters of a value shown in an error message (:func:`brief`).
SHOW = 200

_INT64 = 2 ** 63
_PLAIN = frozenset((int, float))                   # the types of numbers as files give them (bool is not int here)
_SCALAR = frozenset((int, float, str, bool))       # ... and the other scalars of a TOML array
_BIG_INT_BITS = 1024          # integers longer than this are shown by their number of digits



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


def counted(n, noun, plural=None) -> str:
    """``n`` and the noun, singular for one: ``1 run``, ``2 runs`` (for the messages and summaries).

    Parameters
    ----------
    n : int
    noun : str
    plural : str, optional
        The plural when it is not ``noun + "s"``.

    Returns
    -------
    str

    Examples
    --------
    >>> counted(1, "run"), counted(3, "run"), counted(2, "matrix", "matrices")
    ('1 run', '3 runs', '2 matrices')
    """
    return f"{n} {noun if n == 1 else (plural or noun + 's')}"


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


def is_integer(v) -> bool:
    """Whether ``v`` is an integer: ``int`` or a numpy integer scalar, and not a boolean.

    Parameters
    ----------
    v : object

    Returns
    -------
    bool

    Examples
    --------
    >>> [is_integer(v) for v in (1, np.int8(2), 1.0, True, "1")]
    [True, True, False, False, False]
    """
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def is_finite(v) -> bool:
    """Whether ``v`` is a real number (:func:`is_number`) that is finite as a float; an integer beyond
    the float range is not (no OverflowError escapes).

    Parameters
    ----------
    v : object

    Returns
    -------
    bool

    Examples
    --------
    >>> is_finite(1.5), is_finite(float("inf")), is_finite(10 ** 400), is_finite("1")
    (True, False, False, False)
    """
    try:
        return is_number(v) and math.isfinite(v)
    except OverflowError:
        return False


def is_bool(v) -> bool:
    """Whether ``v`` is a boolean (``True``/``False`` or a numpy boolean), never 0 / 1.

    Parameters
    ----------
    v : object

    Returns
    -------
    bool

    Examples
    --------
    >>> is_bool(True), is_bool(np.bool_(False)), is_bool(1)
    (True, True, False)
    """
    return isinstance(v, (bool, np.bool_))


def has_bool_or_str(v) -> bool:
    """Whether ``v`` is, or a nested list / tuple holds, a boolean, a string or bytes (or is a
    non-numeric array): a value that ``np.asarray(v, dtype=float)`` would wrongly accept.

    Parameters
    ----------
    v : object

    Returns
    -------
    bool

    Examples
    --------
    >>> has_bool_or_str([[1, 2], [3, True]]), has_bool_or_str([1.0, 2]), has_bool_or_str(np.zeros(2))
    (True, False, False)
    """
    if isinstance(v, (bool, np.bool_, str, bytes)):
        return True
    if isinstance(v, np.ndarray):
        return v.dtype.kind not in "iuf"
    if isinstance(v, (list, tuple)):
        return any(has_bool_or_str(x) for x in v)
    return False


def shape_text(shape) -> str:
    """A shape as messages show it: ``(2, 3)``, ``(4,)``; None in it (any size) is shown as ``N``.

    Parameters
    ----------
    shape : tuple

    Returns
    -------
    str

    Examples
    --------
    >>> shape_text((2, 3)), shape_text((4,)), shape_text((None, 2))
    ('(2, 3)', '(4,)', '(N, 2)')
    """
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + (",)" if len(shape) == 1 else ")")


def first_non_number(value, count=False):
    """The first entry (row-major) of a number or nested list / tuple / array that is not a real
    number (:func:`is_number`), as ``(index, entry)``; None when every entry is one.

    A numeric ndarray is accepted without a look at its entries. A non-empty list nested in a list
    is walked, so a ragged value is not an error here (``np.array`` says so later).

    Parameters
    ----------
    value : object
    count : bool
        Also count the entries that are not numbers (the whole value is then walked).

    Returns
    -------
    tuple or None
        ``(index, entry)`` with ``index`` a list of positions (``[]`` for ``value`` itself);
        ``(index, entry, count)`` with ``count=True``.

    Examples
    --------
    >>> first_non_number([[0, 1], [1, "1"]])
    ([1, 1], '1')
    >>> first_non_number([[1.0, 2], [3, 4]]) is None, first_non_number(True)
    (True, ([], True))
    >>> first_non_number([[0, True], [False, 0]], count=True)
    ([0, 1], True, 2)
    """
    first, n_bad = None, 0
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
            if not count:
                return idx, v
            if first is None:
                first = (idx, v)
            n_bad += 1
    return None if first is None else (*first, n_bad)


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


def check_elements(value, key, limit=MAX_ELEMENTS, error=LimitError) -> int:
    """Refuse a (nested) list with more than ``limit`` entries before anything is built from it.

    Parameters
    ----------
    value : object
        The value (numpy arrays, already in memory, are not refused).
    key : str
        Its name in messages (``graph.adjacency``).
    limit : int
        Default :data:`MAX_ELEMENTS`.
    error : type
        The exception raised (default :class:`~rmfac.errors.LimitError`; the graph parser gives
        :class:`~rmfac.errors.GraphError`).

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
    rmfac.errors.LimitError: graph.adjacency: 100000000 entries, more than the limit of 10000000 of one value \
(rmfac._checks.MAX_ELEMENTS): give the graph as graph.edges with graph.agents, or as a graph.generator
    """
    if isinstance(value, np.ndarray):
        return int(value.size)
    c = count_elements(value, limit)
    if c > limit:
        raise error(f"{key}: {c} entries, more than the limit of {limit} of one value "
                         f"(rmfac._checks.MAX_ELEMENTS){_hint(key)}")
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
    rmfac.errors.LimitError: controller.l: nested deeper than 4 levels
    >>> check_tree({"steps": 2 ** 64})
    Traceback (most recent call last):
    ...
    rmfac.errors.LimitError: steps = 18446744073709551616: an integer outside the 64-bit range \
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
    sh = None if shape is None else shape_text(shape)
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
    if not is_integer(steps) or steps < 1:
        raise ScenarioError(f"{key} = {brief(steps)}: expected an integer in [1, {MAX_STEPS}]")
    if steps > MAX_STEPS:
        raise LimitError(f"{key} = {brief(steps)}: more than the limit of {MAX_STEPS} steps (rmfac._checks.MAX_STEPS)")
    return int(steps)


def check_agents(n_agents, key="graph.agents", error=LimitError) -> int:
    """``n_agents`` as an int in [1, :data:`MAX_AGENTS`], or an error naming ``key``.

    Parameters
    ----------
    n_agents : object
        N.
    key : str
        Its name in messages.
    error : type
        The exception raised for more than :data:`MAX_AGENTS` (default
        :class:`~rmfac.errors.LimitError`; the graph parser gives :class:`~rmfac.errors.GraphError`).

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
    rmfac.errors.LimitError: graph.agents = 1099511627776: more than the limit of 2147483647 agents ...
    """
    if not is_integer(n_agents) or n_agents < 1:
        raise ScenarioError(f"{key} = {brief(n_agents)}: expected an integer in [1, {MAX_AGENTS}]")
    if n_agents > MAX_AGENTS:
        raise error(f"{key} = {brief(n_agents)}: more than the limit of {MAX_AGENTS} agents "
                         "(rmfac._checks.MAX_AGENTS)")
    return int(n_agents)



# ============================================================================ scenario keys

def _bound(x) -> str:
    return str(int(x)) if is_integer(x) else f"{x:g}"


def interval_text(lo=None, hi=None, lo_open=False, hi_open=False, inf=False) -> str:
    """An interval as messages show it: ``[0, 2)``; an unbounded end is ``-inf`` / ``inf`` (open, or
    ``inf]`` when ``inf`` itself is allowed).

    Parameters
    ----------
    lo, hi : float, optional
        The bounds (None: unbounded).
    lo_open, hi_open : bool
        Whether a bound is excluded.
    inf : bool
        Whether +inf is allowed (only without ``hi``).

    Returns
    -------
    str

    Examples
    --------
    >>> interval_text(0, 2, lo_open=True), interval_text(1), interval_text(0, lo_open=True, inf=True)
    ('(0, 2]', '[1, inf)', '(0, inf]')
    """
    return (("(" if lo_open or lo is None else "[") + ("-inf" if lo is None else _bound(lo)) + ", "
            + ("inf" if hi is None else _bound(hi)) + (("]" if inf else ")") if hi is None else
                                                        (")" if hi_open else "]")))


def in_interval(x, lo=None, hi=None, lo_open=False, hi_open=False) -> bool:
    """Whether the number ``x`` lies in the interval (None: an unbounded end).

    Parameters
    ----------
    x : float
    lo, hi : float, optional
    lo_open, hi_open : bool

    Returns
    -------
    bool

    Examples
    --------
    >>> in_interval(1.0, 0, 1, lo_open=True), in_interval(0.0, 0, 1, lo_open=True), in_interval(5, 1)
    (True, False, True)
    """
    return (lo is None or (x > lo if lo_open else x >= lo)) and (hi is None or (x < hi if hi_open else x <= hi))


def check_number(value, key, lo=None, hi=None, lo_open=False, hi_open=False, integer=False, error=ScenarioError,
                 what=None, inf=False):
    """``value`` as a float (or an int with ``integer=True``) in the interval, or an error naming ``key``.

    Strings and booleans are never numbers (:func:`is_number`); an integer beyond the float range is
    not finite (no OverflowError escapes); the message shows at most ~200 characters of the value.

    Parameters
    ----------
    value : object
        The value of the key.
    key : str
        Its name in messages (``controller.rho``, ``ring_lattice: k``).
    lo, hi : float, optional
        The bounds (None: unbounded).
    lo_open, hi_open : bool
        Whether a bound is excluded.
    integer : bool
        Require an integer (:func:`is_integer`) and return an int.
    error : type
        The exception raised (default :class:`~rmfac.errors.ScenarioError`; the graph parser gives
        :class:`~rmfac.errors.GraphError`).
    what : str, optional
        What the message says was expected before the interval (default "a finite number", or "an
        integer" with ``integer=True``; the attack models say "a number" or "a mean run length").
    inf : bool
        Allow +inf (only without ``hi``; the interval reads ``inf]``), e.g. a rate bound.

    Returns
    -------
    float or int

    Raises
    ------
    ScenarioError
        ``KEY = VALUE: expected a finite number in [lo, hi]`` (or ``an integer in ...``); an
        unbounded end is an open ``(-inf`` / ``inf)``.

    Examples
    --------
    >>> check_number(0.5, "controller.rho", 0, 2, lo_open=True)
    0.5
    >>> check_number("1", "controller.rho", 0, 2, lo_open=True)
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: controller.rho = '1': expected a finite number in (0, 2]
    >>> check_number(3, "graph.k", 1, 2, integer=True)
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: graph.k = 3: expected an integer in [1, 2]
    """
    inf = inf and hi is None and not integer
    ok = is_integer(value) if integer else (is_finite(value) or (inf and is_number(value) and value == math.inf))
    what = what or ("an integer" if integer else "a number" if inf else "a finite number")
    if ok:
        x = int(value) if integer else float(value)
        ok = in_interval(x, lo, hi, lo_open, hi_open)
    if not ok:
        raise error(f"{key} = {brief(value)}: expected {what} in {interval_text(lo, hi, lo_open, hi_open, inf)}")
    return x


def check_interval(value, key, iv, integer=False, error=ScenarioError):
    """:func:`check_number` with an interval tuple ``(lo, hi, lo_open, hi_open)`` of
    :mod:`rmfac.model.gains` (infinite bounds are unbounded; an upper bound inf with
    ``hi_open = False`` admits inf itself).

    Parameters
    ----------
    value : object
    key : str
    iv : tuple
        ``(lo, hi, lo_open, hi_open)``.
    integer : bool
    error : type
        As for :func:`check_number`.

    Returns
    -------
    float or int

    Raises
    ------
    ScenarioError

    Examples
    --------
    >>> import math
    >>> check_interval(0.2, "controller.eta", (0.0, math.inf, True, True))
    0.2
    >>> check_interval(math.inf, "controller.du_limit", (0.0, math.inf, True, False))
    inf
    >>> check_interval(0, "controller.du_limit", (0.0, math.inf, True, False))
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: controller.du_limit = 0: expected a number in (0, inf]
    """
    lo, hi, lo_open, hi_open = iv
    return check_number(value, key, None if lo == -math.inf else lo, None if hi == math.inf else hi,
                        lo_open=lo_open, hi_open=hi_open, integer=integer, error=error,
                        inf=hi == math.inf and not hi_open)


def check_bool(value, key, error=ScenarioError) -> bool:
    """``value`` as a bool (``true`` / ``false`` only, never 0 / 1), or an error naming ``key``.

    Parameters
    ----------
    value : object
    key : str
    error : type
        As for :func:`check_number`.

    Returns
    -------
    bool

    Raises
    ------
    ScenarioError
        ``KEY = VALUE: expected true or false``.

    Examples
    --------
    >>> check_bool(True, "graph.directed")
    True
    >>> check_bool(1, "graph.directed")
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: graph.directed = 1: expected true or false
    """
    if not is_bool(value):
        raise error(f"{key} = {brief(value)}: expected true or false")
    return bool(value)


def check_param(value, key, positive=False, show=160):
    """A signal-model parameter: one finite number (-> float) or a non-empty list of them (-> list of
    floats, one per output component).

    Parameters
    ----------
    value : object
    key : str
    positive : bool
        Require every number > 0.
    show : int
        Characters of the value shown in messages (:func:`brief`).

    Returns
    -------
    float or list of float

    Raises
    ------
    ScenarioError
        Naming the key.

    Examples
    --------
    >>> check_param(2, "leader.offset"), check_param([1, -1], "leader.slope")
    (2.0, [1.0, -1.0])
    >>> check_param([1, "x"], "leader.slope")
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: leader.slope: expected numbers, got [1, 'x']
    """
    if isinstance(value, np.ndarray) and value.ndim <= 1 and value.dtype.kind in "iuf":
        value = value.tolist()
    check_elements(value, key)
    try:
        if is_number(value):
            vals, out = [float(value)], float(value)
        elif isinstance(value, (list, tuple)) and value and all(is_number(x) for x in value):
            vals = [float(x) for x in value]
            out = vals
        else:
            vals = None
    except OverflowError:                    # an integer beyond the float range
        raise ScenarioError(f"{key}: expected finite numbers, got {brief(value, show)}") from None
    if vals is None and (isinstance(value, (bool, np.bool_, str, bytes)) or (
            isinstance(value, (list, tuple)) and any(isinstance(x, (bool, np.bool_, str, bytes)) for x in value))):
        raise ScenarioError(f"{key}: expected numbers, got {brief(value, show)}")
    if vals is None:
        raise ScenarioError(f"{key}: expected one number or a non-empty list of numbers (one per output "
                            f"component), got {brief(value, show)}")
    if not all(math.isfinite(x) for x in vals):
        raise ScenarioError(f"{key}: expected finite numbers, got {brief(out, show)}")
    if positive and not all(x > 0 for x in vals):
        raise ScenarioError(f"{key}: expected numbers > 0, got {brief(out, show)}")
    return out


# ============================================================================ API arguments
# (shared by Result.metric_values, rmfac.simulate, simulate_batch and montecarlo: every API
# argument is checked before any work, and the message names it)

def number_text(lo=None, hi=None, lo_open=False, hi_open=False, inf=False) -> str:
    """What a Python-argument message says was expected of a number with these bounds.

    Parameters
    ----------
    lo, hi : float, optional
        The bounds (None: unbounded).
    lo_open, hi_open : bool
        Whether a bound is excluded.
    inf : bool
        Whether +inf is allowed (only without ``hi``).

    Returns
    -------
    str

    Examples
    --------
    >>> number_text(0, lo_open=True), number_text(0, 1, hi_open=True), number_text(1, inf=True)
    ('a number > 0', 'a number in [0, 1)', 'a number >= 1 (or inf)')
    """
    if lo is not None and hi is not None:
        text = f"a number in {interval_text(lo, hi, lo_open, hi_open)}"
    elif lo is not None:
        text = f"a number {'>' if lo_open else '>='} {_bound(lo)}"
    elif hi is not None:
        text = f"a number {'<' if hi_open else '<='} {_bound(hi)}"
    else:
        text = "a finite number"
    return text + (" (or inf)" if inf and hi is None else "")


def check_real(value, name, lo=None, hi=None, lo_open=False, hi_open=False, *, inf=False, what=None):
    """``value`` as a float in the bounds (the one check of a real-valued Python argument).

    Parameters
    ----------
    value : object
    name : str
        The argument named by messages.
    lo, hi : float, optional
        The bounds (None: unbounded).
    lo_open, hi_open : bool
        Whether a bound is excluded.
    inf : bool
        Allow +inf (only without ``hi``).
    what : str, optional
        What the message says was expected (default :func:`number_text` of the bounds).

    Returns
    -------
    float

    Raises
    ------
    TypeError
        ``NAME: got VALUE, expected WHAT``: not a real number (strings, booleans, None are not).
    ValueError
        The same message: not finite (an integer beyond the float range is not), or outside the bounds.

    Examples
    --------
    >>> check_real(0.5, "margin", 0, 1, hi_open=True)
    0.5
    >>> check_real(1.0, "margin", 0, 1, hi_open=True)
    Traceback (most recent call last):
    ...
    ValueError: margin: got 1.0, expected a number in [0, 1)
    >>> check_real("1", "tol", 0, lo_open=True)
    Traceback (most recent call last):
    ...
    TypeError: tol: got '1', expected a number > 0
    """
    inf = inf and hi is None
    what = what or number_text(lo, hi, lo_open, hi_open, inf)
    if not is_number(value):
        raise TypeError(f"{name}: got {brief(value)}, expected {what}")
    if not ((is_finite(value) or (inf and value == math.inf)) and in_interval(float(value), lo, hi, lo_open, hi_open)):
        raise ValueError(f"{name}: got {brief(value)}, expected {what}")
    return float(value)


def check_tail(value, name="tail"):
    """``value`` as a float in (0, 1] (the tail fraction of the metrics).

    Parameters
    ----------
    value : object
    name : str
        The argument named by messages.

    Returns
    -------
    float

    Raises
    ------
    TypeError
        Not a real number.
    ValueError
        Outside (0, 1].

    Examples
    --------
    >>> check_tail(0.2)
    0.2
    >>> check_tail(0)
    Traceback (most recent call last):
    ...
    ValueError: tail: got 0, expected a fraction in (0, 1]
    """
    return check_real(value, name, 0, 1, lo_open=True, what="a fraction in (0, 1]")


def check_positive(value, name, what="a positive number"):
    """``value`` as a finite float > 0.

    Parameters
    ----------
    value : object
    name : str
        The argument named by messages.
    what : str
        What the message says was expected.

    Returns
    -------
    float

    Raises
    ------
    TypeError
        Not a real number.
    ValueError
        Not finite (an integer beyond the float range is not) or not > 0.

    Examples
    --------
    >>> check_positive(0.2, "tol")
    0.2
    >>> check_positive(10 ** 400, "tol")
    Traceback (most recent call last):
    ...
    ValueError: tol: got <an integer of ~401 digits>, expected a positive number
    """
    return check_real(value, name, 0, lo_open=True, what=what)


def check_mean_length(value, name):
    """A mean run length of a random DoS schedule: a finite number >= 1 (steps).

    Parameters
    ----------
    value : object
    name : str
        The argument named by messages.

    Returns
    -------
    float

    Raises
    ------
    TypeError
        Not a real number (strings, booleans and None are not).
    ValueError
        Not finite or < 1.

    Examples
    --------
    >>> check_mean_length(5, "mean_on")
    5.0
    >>> check_mean_length("5", "mean_on")
    Traceback (most recent call last):
    ...
    TypeError: mean_on: got '5', expected a mean run length >= 1 step (a finite number)
    """
    return check_real(value, name, 1, what="a mean run length >= 1 step (a finite number)")


def check_count(value, name, lo=1, what=None):
    """``value`` as an int >= ``lo`` (booleans refused).

    Parameters
    ----------
    value : object
    name : str
        The argument named by messages.
    lo : int
        The least value (default 1).
    what : str, optional
        What the message says was expected (default "a positive integer" or "an integer >= lo").

    Returns
    -------
    int

    Raises
    ------
    TypeError
        Not an integer (:func:`is_integer`).
    ValueError
        Less than ``lo``.

    Examples
    --------
    >>> check_count(3, "runs")
    3
    >>> check_count(0, "runs")
    Traceback (most recent call last):
    ...
    ValueError: runs: got 0, expected a positive integer
    """
    what = what or ("a positive integer" if lo == 1 else f"an integer >= {lo}")
    if not is_integer(value):
        raise TypeError(f"{name}: got {brief(value)}, expected {what}")
    if int(value) < lo:
        raise ValueError(f"{name}: got {brief(value)}, expected {what}")
    return int(value)


def check_flag(value, name):
    """``value`` as a bool (True/False only).

    Parameters
    ----------
    value : object
    name : str
        The argument named by messages.

    Returns
    -------
    bool

    Raises
    ------
    TypeError
        Not a boolean (:func:`is_bool`).

    Examples
    --------
    >>> check_flag(False, "resume")
    False
    >>> check_flag(1, "resume")
    Traceback (most recent call last):
    ...
    TypeError: resume: got 1, expected True or False
    """
    if not is_bool(value):
        raise TypeError(f"{name}: got {brief(value)}, expected True or False")
    return bool(value)


def check_progress(value, name="progress"):
    """None or a callable ``progress(done, total)``.

    Parameters
    ----------
    value : object
    name : str
        The argument named by messages.

    Returns
    -------
    callable or None
        ``value``.

    Raises
    ------
    TypeError
        Neither None nor callable.

    Examples
    --------
    >>> check_progress(None) is None
    True
    >>> check_progress(3)
    Traceback (most recent call last):
    ...
    TypeError: progress: got 3, expected a callable progress(done, total) or None
    """
    if value is not None and not callable(value):
        raise TypeError(f"{name}: got {brief(value)}, expected a callable progress(done, total) or None")
    return value


# ---- checks first written for the attack models

def plain_value(v):
    """numpy scalars and arrays as Python numbers and lists; tuples as lists."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [plain_value(x) for x in v]
    return v


def refusal(error, key, value, what):
    """The exception for a refused collection value, in the message form of its surface: a scenario key
    (``error`` a :class:`~rmfac.errors.ScenarioError`) reads ``KEY: expected WHAT, got VALUE``, a Python
    argument (``error`` TypeError / ValueError) ``NAME: got VALUE, expected WHAT``.

    Parameters
    ----------
    error : type
        The exception class.
    key : str
        The key or argument named.
    value : object
        The refused value (shown by :func:`brief`).
    what : str
        What was expected.

    Returns
    -------
    Exception

    Examples
    --------
    >>> str(refusal(ScenarioError, "fdi.agents", "x", "a list")), str(refusal(ValueError, "agents", "x", "a list"))
    ("fdi.agents: expected a list, got 'x'", "agents: got 'x', expected a list")
    """
    if issubclass(error, ScenarioError):
        return error(f"{key}: expected {what}, got {brief(value)}")
    return error(f"{key}: got {brief(value)}, expected {what}")


def component_numbers(value, key, lo=None, lo_open=False, error=ScenarioError):
    """One number or a non-empty list of numbers (one per component), kept as given (Python numbers;
    a tuple or array becomes a list); ``error`` as for :func:`check_number` (the message form follows
    it, :func:`refusal`)."""
    v = plain_value(value)
    items = v if isinstance(v, list) else [v]
    if (isinstance(v, list) and not v) or not all(is_number(x) for x in items):
        raise refusal(error, key, value, "one number or a list of numbers (one per component)")
    bad = [x for x in items if not (math.isfinite(x) and in_interval(x, lo, None, lo_open, False))]
    if bad:
        if issubclass(error, ScenarioError):
            what = "numbers" if isinstance(v, list) else "a number"
            raise error(f"{key} = {brief(v)}: expected {what} in {interval_text(lo, None, lo_open)}")
        bound = "finite" if lo is None else f"{'>' if lo_open else '>='} {_bound(lo)}"
        raise refusal(error, key, v, f"finite numbers {bound}" if isinstance(v, list) and lo is not None else
                      f"{bound} numbers" if isinstance(v, list) else
                      f"a finite number {bound}" if lo is not None else "a finite number")
    return v


def component_vector(value, n, key, error=ScenarioError):
    """A parameter of ``component_numbers`` as a float array (n,)."""
    if isinstance(value, (list, tuple)):
        if len(value) != n:
            raise refusal(error, key, list(value), "one number (one component)" if n == 1 else
                          f"one number or {n} numbers (one per component)")
        return np.array(value, dtype=float)
    return np.full(n, float(value))


def check_indices(value, key, error=ScenarioError):
    """"all" or a list of distinct integer indices (the range is checked by ``index_list``)."""
    v = plain_value(value)
    if isinstance(v, str) and v == "all":
        return "all"
    if not isinstance(v, list) or not all(is_integer(x) for x in v):
        raise refusal(error, key, value, "\"all\" or a list of integer indices")
    seen, dups = set(), set()
    for x in v:                               # O(len): a long list of agents is no quadratic check
        (dups if x in seen else seen).add(x)
    dups = sorted(dups)
    if dups:
        raise error(f"{key}: indices {brief(dups)} repeated (expected distinct indices)")
    return [int(x) for x in v]


def index_list(value, size, key, error=ScenarioError):
    """``check_indices``, then every index in 0..size-1; "all" is every index."""
    value = check_indices(value, key, error)
    if value == "all":
        return list(range(size))
    bad = [v for v in value if not 0 <= v < size]
    if bad:
        raise error(f"{key}: indices {brief(bad)} out of range (expected 0..{size - 1})")
    return list(value)


def check_windows(value, key):
    """None or a list of disjoint ``[k0, k1]`` integer windows with 0 <= k0 < k1."""
    if value is None:
        return None
    v = plain_value(value)
    ok = isinstance(v, list) and all(isinstance(w, list) and len(w) == 2 and all(is_integer(x) for x in w) for w in v)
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
    """The sizes of a compiled FDI: each an integer >= 1 (:func:`check_count`)."""
    return tuple(check_count(v, name, 1, "an integer >= 1") for name, v in (("steps", steps), ("n_agents", n_agents),
                                                                             ("n", n)))


def step_index(k):
    """A step index from an int or an integral float (python-control passes t)."""
    if is_integer(k):
        return int(k)
    if is_number(k) and float(k).is_integer():
        return int(k)
    raise ValueError(f"fdi: expected an integer step k, got {k!r}")



def user_array(value, shape, who):
    """``value``, what a user's callable (plant, FDI) returned, as a float array of ``shape``.

    An array with as many numbers in another layout is reshaped (as the engines always did);
    anything else raises an error naming ``who``, the expected and the got shape.

    Parameters
    ----------
    value : object
        What the callable returned.
    shape : tuple of int
        The expected shape.
    who : str
        The callable, as messages name it.

    Returns
    -------
    ndarray of float
        ``value`` with ``shape``.

    Raises
    ------
    TypeError
        Not an array of numbers.
    ValueError
        Another number of entries.

    Examples
    --------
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
        raise TypeError(f"{who}: returned {brief(value)}, expected an array of numbers of shape {shape}")
    if a.shape != shape:
        if a.size != math.prod(shape):
            raise ValueError(f"{who}: returned an array of shape {a.shape}, expected shape {shape}")
        a = a.reshape(shape)
    return a.astype(float, copy=False)


# ---- checks first written for the analysis (rmfac.analysis.checks: gamma, ppjm, regions)

def check_matrix_norm(matrix_norm):
    """The name of a matrix norm: ``"2"`` (the integer 2 too) or ``"fro"``.

    Parameters
    ----------
    matrix_norm : str or int

    Returns
    -------
    str

    Raises
    ------
    ValueError
        Another value.

    Examples
    --------
    >>> check_matrix_norm(2), check_matrix_norm("fro")
    ('2', 'fro')
    """
    if isinstance(matrix_norm, str) and matrix_norm in ("2", "fro"):
        return matrix_norm
    if isinstance(matrix_norm, _numbers_abc.Integral) and not isinstance(matrix_norm, bool) and matrix_norm == 2:
        return "2"
    raise ValueError(f"matrix_norm: got {matrix_norm!r}, expected '2' (largest singular value) or 'fro'")


def check_float_array(value, name, *, min_ndim=0):
    """``value`` as a float array with at least ``min_ndim`` dimensions.

    Parameters
    ----------
    value : array_like
    name : str
        The argument's name, for the messages.
    min_ndim : int

    Returns
    -------
    ndarray of float

    Raises
    ------
    TypeError
        Not convertible to an array of floats.
    ValueError
        Fewer than ``min_ndim`` dimensions.

    Examples
    --------
    >>> check_float_array([[1, 2]], "phi", min_ndim=2).dtype.name
    'float64'
    """
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: got {type(value).__name__}, expected an array of real numbers ({exc})") from None
    if a.ndim < min_ndim:
        raise ValueError(f"{name}: got an array of shape {a.shape}, expected at least {min_ndim} dimensions")
    return a
