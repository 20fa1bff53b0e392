"""Every exception and warning class of rmfac (thin subclasses of ValueError, FileNotFoundError and
UserWarning), in one place.
"""

__all__ = ["ScenarioError", "GraphError", "LimitError"]


class ScenarioError(ValueError):
    """An invalid scenario: the message names the file (if any), the key and
    what was expected.

    Parameters
    ----------
    *args
        As for ValueError: usually the one message.

    Examples
    --------
    >>> import rmfac
    >>> try:
    ...     rmfac.paper_scenario("leader-follower", steps=0)
    ... except rmfac.ScenarioError as e:
    ...     print(type(e).__name__, isinstance(e, ValueError))
    ScenarioError True
    """


class GraphError(ScenarioError):
    """A graph that breaks docs/algorithm.rst's rules (shape, weights, Assumption 1).

    Parameters
    ----------
    *args
        As for ValueError: usually the one message.

    Examples
    --------
    >>> import rmfac
    >>> try:
    ...     rmfac.Graph([[0, 0], [0, 0]], pinning=[1, 0])   # agent 1 hears no one
    ... except rmfac.GraphError as e:
    ...     print(isinstance(e, rmfac.ScenarioError), "agents [1] are not reachable" in str(e))
    True True
    """


class LimitError(ScenarioError):
    """A scenario, value or run beyond rmfac's limits (the size bounds of :mod:`rmfac._checks`, the
    memory guards of :mod:`rmfac.memory`): the message names the key (or the run), the estimate and
    the way out. A :class:`ScenarioError` (so a ValueError).

    Parameters
    ----------
    *args
        As for ValueError: the one message.

    Examples
    --------
    >>> from rmfac._checks import check_steps
    >>> try:
    ...     check_steps(2 ** 40)
    ... except ScenarioError as e:
    ...     print(type(e).__name__, str(e)[:32])
    LimitError steps = 1099511627776: more than
    """
