"""Every exception and warning class of rmfac (thin subclasses of ValueError, TypeError,
FileNotFoundError, UserWarning and KeyboardInterrupt), in one place.
"""

import errno

__all__ = ["ScenarioError", "GraphError", "LimitError", "GainRangeWarning", "ResultFileError",
           "ResultFileNotFoundError", "CheckpointError", "UnpicklableError", "Interrupted"]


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


class GainRangeWarning(UserWarning):
    """A gain lies outside the interval the paper's theorem assumes (it still runs).

    Parameters
    ----------
    *args
        As for UserWarning: the message.

    Examples
    --------
    >>> import warnings
    >>> from rmfac.model.gains import warn_outside_theorem
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = warn_outside_theorem({"rho": 1.5})
    >>> caught[0].category is GainRangeWarning, issubclass(GainRangeWarning, UserWarning)
    (True, True)
    """


class ResultFileError(ValueError):
    """A file that :meth:`rmfac.Result.load` cannot read as an rmfac result file (docs/results.rst).

    The message names the file and what is wrong; ``path`` is the file.

    Parameters
    ----------
    message : str
        The message (``"PATH: what is wrong"``).
    path : str, optional
        The file.

    Examples
    --------
    >>> import os, tempfile
    >>> from rmfac.sim.result import Result
    >>> f = os.path.join(tempfile.mkdtemp(), "notes.npz")
    >>> with open(f, "w") as fh:
    ...     _ = fh.write("not a result")
    >>> try:
    ...     Result.load(f)
    ... except ResultFileError as e:
    ...     print(isinstance(e, ValueError), e.path == f, str(e).startswith(f))
    True True True
    """

    def __init__(self, message, path=None):
        super().__init__(message)
        self.path = path


class ResultFileNotFoundError(FileNotFoundError, ResultFileError):
    """:meth:`rmfac.Result.load` of a path that does not exist: a :class:`ResultFileError` that is
    also a ``FileNotFoundError`` (``errno`` ENOENT), so either ``except`` catches it.

    Parameters
    ----------
    message : str
        The message (``"PATH: no such file"``).
    path : str, optional
        The file.

    Examples
    --------
    >>> import errno, os, tempfile
    >>> from rmfac.sim.result import Result
    >>> try:
    ...     Result.load(os.path.join(tempfile.mkdtemp(), "missing.npz"))
    ... except FileNotFoundError as e:
    ...     print(isinstance(e, ResultFileError), e.errno == errno.ENOENT, str(e).endswith("no such file"))
    True True True
    """

    def __init__(self, message, path=None):
        OSError.__init__(self, message)
        self.path = path
        self.errno = errno.ENOENT


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: absent when resuming, present when not, unreadable, or made
    with other settings. The message names the folder and what to do.

    A ``ValueError``, so code that catches bad arguments catches it too.

    Parameters
    ----------
    *args
        The message (as for any exception).

    Examples
    --------
    >>> import os, tempfile
    >>> from rmfac.checkpoint import Checkpoint
    >>> path = os.path.join(tempfile.mkdtemp(), "missing")
    >>> try:
    ...     Checkpoint(path, "demo", {}, chunks=1, resume=True)
    ... except CheckpointError as e:
    ...     print(type(e).__name__, isinstance(e, ValueError))
    CheckpointError True
    """


class UnpicklableError(TypeError):
    """Work for other processes (a process pool, a dask cluster) that cannot be sent there: part of it
    cannot be pickled. Raised before anything is submitted; the message names the part (its path from
    the task's arguments, e.g. ``scenario.disturbance.fn``), why it cannot be pickled and the way out.

    A ``TypeError`` (an argument of the wrong kind for the executor it is given with).

    Parameters
    ----------
    *args
        The message (as for any exception).

    Examples
    --------
    >>> from concurrent.futures import ProcessPoolExecutor
    >>> from rmfac.checkpoint import check_sendable
    >>> try:
    ...     check_sendable(ProcessPoolExecutor(1), print, (lambda k: k,), names=["fn"])
    ... except UnpicklableError as e:
    ...     print(type(e).__name__, isinstance(e, TypeError), str(e)[:25])
    UnpicklableError True fn: the function <lambda>
    """


class Interrupted(KeyboardInterrupt):
    """Raised on SIGINT or SIGTERM once ``rmfac.interrupt.install`` has run; ``status`` is the exit
    status a shell reports for that signal (130 for SIGINT, 143 for SIGTERM).

    Parameters
    ----------
    signum : int
        The signal received (default SIGINT, 2).

    Examples
    --------
    >>> Interrupted(15).status, isinstance(Interrupted(), KeyboardInterrupt)
    (143, True)
    """

    def __init__(self, signum=2):
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def status(self):
        """The exit status a shell reports for the signal: 128 + its number.

        Examples
        --------
        >>> Interrupted(2).status
        130
        """
        return 128 + self.signum
