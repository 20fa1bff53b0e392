"""Exception types of rmfac (thin subclasses of ValueError)."""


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
