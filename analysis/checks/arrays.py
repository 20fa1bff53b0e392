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


def solve_clarabel(problem, what):
    """Solve a cvxpy problem with Clarabel and return its status.

    cvxpy's "Solution may be inaccurate" warning is not shown: the status says it (``optimal_inaccurate``,
    ``infeasible_inaccurate``), and every caller either re-verifies the solution with numpy or reports the
    status in its result (:data:`rmfac.analysis.verdicts.STATUSES`), so the warning would only repeat it.

    Parameters
    ----------
    problem : cvxpy.Problem
    what : str
        The problem named by the error.

    Returns
    -------
    str
        ``problem.status``.

    Raises
    ------
    SolverFailure
        Clarabel failed (``cvxpy.SolverError``).

    Examples
    --------
    >>> import cvxpy as cp
    >>> x = cp.Variable()
    >>> solve_clarabel(cp.Problem(cp.Minimize(x), [x >= 1]), "a one-variable LP")
    'optimal'
    """
    import warnings

    import cvxpy as cp
    from rmfac.analysis.errors import SolverFailure

    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
            problem.solve(solver=cp.CLARABEL)
    except cp.SolverError as exc:
        raise SolverFailure(f"{what}: Clarabel failed: {exc}") from exc
    return problem.status
