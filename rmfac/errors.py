"""Exception types of rmfac (thin subclasses of ValueError)."""


class ScenarioError(ValueError):
    """An invalid scenario: the message names the file (if any), the key and
    what was expected."""


class GraphError(ScenarioError):
    """A graph that breaks docs/algorithm.rst's rules (shape, weights, Assumption 1)."""
