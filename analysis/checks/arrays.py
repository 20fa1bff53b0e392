"""The run arrays as the checks read them: shared by :mod:`rmfac.analysis.checks.gamma`,
:mod:`rmfac.analysis.checks.ppjm` and :mod:`rmfac.analysis.checks.regions`.

A check takes a run (any object with ``arrays`` and ``meta``, such as :class:`rmfac.Result`) or
the arrays themselves; these helpers recognise a run (:func:`is_result`), read its controller
record (:func:`controller_record`) and the steps before it diverged (:func:`live_steps`), and
reduce stacks of matrices (:func:`finite_rows`, :func:`phi_norm`). They are helpers of the sibling
modules, not part of the package's API.

Examples
--------
>>> import numpy as np
>>> from rmfac.analysis.checks.arrays import finite_rows, phi_norm
>>> phi = np.array([[[3.0, 4.0]], [[np.nan, 0.0]]])     # two 1x2 stacks, the second not finite
>>> finite_rows(phi, 2).tolist(), phi_norm(phi[:1], "2").tolist()
([True, False], [5.0])
"""
from __future__ import annotations

import numbers

import numpy as np

__all__ = []     # helpers of the sibling checks (public names, no API of their own)


def is_result(obj):
    """Whether ``obj`` is a run: it has ``arrays`` and ``meta`` (an :class:`rmfac.Result` or a look-alike).

    Parameters
    ----------
    obj : object

    Returns
    -------
    bool

    Examples
    --------
    >>> is_result([1.0, 2.0])
    False
    """
    return hasattr(obj, "arrays") and hasattr(obj, "meta")


def controller_record(result):
    """The controller record of a run: ``result.meta["scenario"]["controller"]``.

    Parameters
    ----------
    result : rmfac.Result

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        The run's meta has no such record.

    Examples
    --------
    >>> import types
    >>> controller_record(types.SimpleNamespace(meta={"scenario": {"controller": {"eta": 0.5}}}))
    {'eta': 0.5}
    """
    try:
        return result.meta["scenario"]["controller"]
    except (KeyError, TypeError):
        raise ValueError("result: its meta has no ['scenario']['controller'] record; pass the gains explicitly") \
            from None


def live_steps(result, T):
    """Number of leading steps of a run before its divergence step (``T`` when it did not diverge).

    Parameters
    ----------
    result : rmfac.Result
    T : int
        The run's number of steps.

    Returns
    -------
    int

    Examples
    --------
    >>> import types
    >>> live_steps(types.SimpleNamespace(meta={"diverged_at": 7}), 10), live_steps(types.SimpleNamespace(meta={}), 10)
    (7, 10)
    """
    d = result.meta.get("diverged_at") if isinstance(result.meta, dict) else None
    return T if d is None else max(0, min(T, int(d)))


def finite_rows(a, core_ndim):
    """Boolean mask over the leading axes: every entry of the trailing ``core_ndim`` axes finite.

    Parameters
    ----------
    a : ndarray
    core_ndim : int
        The number of trailing axes that make one entry (2 for a stack of matrices).

    Returns
    -------
    ndarray of bool, shape ``a.shape[:-core_ndim]``

    Examples
    --------
    >>> import numpy as np
    >>> finite_rows(np.array([[1.0, np.inf], [0.0, 2.0]]), 1).tolist()
    [False, True]
    """
    axes = tuple(range(a.ndim - core_ndim, a.ndim))
    return np.all(np.isfinite(a), axis=axes) if axes else np.isfinite(a)


def phi_norm(phi, matrix_norm):
    """||Phi|| over the two trailing axes (finite stacks only).

    Parameters
    ----------
    phi : ndarray, shape (..., n, m)
    matrix_norm : {"2", "fro"}
        The largest singular value or the Frobenius norm.

    Returns
    -------
    ndarray, shape ``phi.shape[:-2]``

    Examples
    --------
    >>> import numpy as np
    >>> phi_norm(np.eye(2)[None], "fro").round(4).tolist()
    [1.4142]
    """
    if phi.shape[-1] == 0 or phi.shape[-2] == 0:
        return np.zeros(phi.shape[:-2])
    if matrix_norm == "fro":
        return np.sqrt(np.sum(phi ** 2, axis=(-2, -1)))
    return np.linalg.svd(phi, compute_uv=False)[..., 0]


# ---------------------------------------------------------------------------------------------- value checks
# (provisional home: they move to rmfac/_checks.py when h1-checks' value-check module is merged)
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
    if isinstance(matrix_norm, numbers.Integral) and not isinstance(matrix_norm, bool) and matrix_norm == 2:
        return "2"
    raise ValueError(f"matrix_norm: got {matrix_norm!r}, expected '2' (largest singular value) or 'fro'")


def check_real(name, value, *, positive=False, nonnegative=False, upper=None, upper_open=False):
    """A finite real number (not a bool), optionally > 0, >= 0 and below ``upper``, as a float.

    Parameters
    ----------
    name : str
        The argument's name, for the messages.
    value : object
    positive, nonnegative : bool
        Require ``value > 0`` / ``value >= 0``.
    upper : float, optional
        Require ``value <= upper`` (``value < upper`` with ``upper_open``).
    upper_open : bool

    Returns
    -------
    float

    Raises
    ------
    TypeError
        Not a real number.
    ValueError
        Not finite, or outside the bounds.

    Examples
    --------
    >>> check_real("margin", 0.5, nonnegative=True, upper=1.0, upper_open=True)
    0.5
    >>> check_real("margin", 1.0, upper=1.0, upper_open=True)
    Traceback (most recent call last):
    ...
    ValueError: margin: got 1.0, expected a number < 1.0
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name}: got {value!r} of type {type(value).__name__}, expected a real number")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name}: got {value!r}, expected a finite number")
    if positive and not v > 0:
        raise ValueError(f"{name}: got {value!r}, expected a number > 0")
    if nonnegative and not v >= 0:
        raise ValueError(f"{name}: got {value!r}, expected a number >= 0")
    if upper is not None and (v >= upper if upper_open else v > upper):
        raise ValueError(f"{name}: got {value!r}, expected a number {'<' if upper_open else '<='} {upper}")
    return v


def check_gain(name, value, registry_name=None):
    """A gain checked against the interval the simulator accepts for it (:mod:`rmfac.model.gains`), so the
    analysis takes exactly the gains a scenario may hold.

    Parameters
    ----------
    name : str
        The argument's name, for the messages.
    value : object
    registry_name : str, optional
        The gain's name in the registry (default: ``name``).

    Returns
    -------
    float

    Examples
    --------
    >>> check_gain("eta", 0.5)
    0.5
    """
    from rmfac.model import gains

    iv = gains.GAINS[registry_name or name].accepted
    v = check_real(name, value)
    if not gains.inside(v, iv):
        raise ValueError(f"{name}: got {value!r}, expected a number in {gains.interval_text(iv)} (the interval the "
                         f"simulator accepts)")
    return v


def check_float_array(name, value, *, min_ndim=0):
    """``value`` as a float array with at least ``min_ndim`` dimensions.

    Parameters
    ----------
    name : str
        The argument's name, for the messages.
    value : array_like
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
    >>> check_float_array("phi", [[1, 2]], min_ndim=2).dtype.name
    'float64'
    """
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: got {type(value).__name__}, expected an array of real numbers ({exc})") from None
    if a.ndim < min_ndim:
        raise ValueError(f"{name}: got an array of shape {a.shape}, expected at least {min_ndim} dimensions")
    return a
