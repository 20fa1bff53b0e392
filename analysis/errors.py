"""The analysis package's one error type for solver trouble.

:class:`SolverFailure` is raised when a conic or linear program (cvxpy with Clarabel) crashes or
ends with a status that is neither a solution nor a proof of infeasibility. Bad arguments raise
``ValueError`` / ``TypeError`` naming the argument, as everywhere in rmfac; an empty region or an
infeasible gain box is not an error but a result (status ``"infeasible"``, see
:data:`rmfac.analysis.verdicts.STATUSES`).

>>> issubclass(SolverFailure, AnalysisError) and issubclass(SolverFailure, RuntimeError)
True
"""

__all__ = ["AnalysisError", "SolverFailure"]


class AnalysisError(RuntimeError):
    """Base class of the analysis package's own errors."""


class SolverFailure(AnalysisError):
    """A solver (Clarabel through cvxpy) failed, or returned a status that is neither a solution nor
    infeasibility. The message names the problem and the solver's status or error.

    Parameters
    ----------
    *args
        The message (as for any exception).

    Examples
    --------
    >>> try:
    ...     raise SolverFailure("gain box: Clarabel returned status 'numerical_error'")
    ... except AnalysisError as e:
    ...     print(type(e).__name__, "-", e)
    SolverFailure - gain box: Clarabel returned status 'numerical_error'
    """


class BadOption(ValueError):
    """A refused option of ``rmfac attack`` (:mod:`rmfac.analysis.attack.cli`): the message is the one
    line printed, naming the option, its value and what was expected.

    Parameters
    ----------
    *args
        The message (as for any exception).

    Examples
    --------
    >>> str(BadOption("--seed -1: expected an integer >= 0"))
    '--seed -1: expected an integer >= 0'
    """
