"""Worker processes that stop when the command stops, and the executor of a command's options.

:func:`open_executor` is the one place where ``rmfac sweep``, ``rmfac attack`` and ``rmfac design``
make their executor from ``--workers N`` (a process pool) or ``--scheduler ADDRESS`` (a
dask.distributed ``Client`` of the cluster at that address), checking the pair and the connection
before any work; :func:`run_checkpointed` is the one place where they run their checkpointed work on
it and write their output.
:func:`process_pool` is the ``--workers N`` pool: a
``concurrent.futures.ProcessPoolExecutor`` with the "spawn" start method (numba's OpenMP threads make
``fork`` unsafe) whose workers ignore SIGINT (a Ctrl-C in the terminal reaches the whole process
group; only the parent acts on it, so that a worker never reports it as one failed task and goes on)
and, on Linux, are killed by the kernel when the parent dies however it dies (SIGKILL included:
``prctl(PR_SET_PDEATHSIG)``). :func:`stop_pool` ends a pool at once: pending tasks cancelled,
running workers terminated, nothing waited for beyond that (for a dask ``Client``: its tasks
cancelled and the connection closed; the cluster's workers are not this command's to stop).

>>> with process_pool(1) as ex:
...     ex.submit(pow, 2, 10).result()
1024
"""
from __future__ import annotations

import signal
import sys

__all__ = ["open_executor", "run_checkpointed", "cluster_failure", "run_failure", "process_pool", "stop_pool",
           "CONNECT_TIMEOUT"]

_PR_SET_PDEATHSIG = 1

#: seconds to wait for a dask scheduler to answer (``--scheduler``)
CONNECT_TIMEOUT = 20.0


def _worker_init():
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):      # not Linux: the parent's stop_pool still ends the workers
        pass


def process_pool(workers):
    """A spawn-context process pool of ``workers`` processes whose workers leave with the parent.

    Parameters
    ----------
    workers : int
        Number of processes (>= 1).

    Returns
    -------
    concurrent.futures.ProcessPoolExecutor
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers: got {workers!r}, expected a whole number of processes >= 1")
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=_worker_init)


def open_executor(workers=0, scheduler=None, command="rmfac"):
    """The executor of a command's ``--workers N`` and ``--scheduler ADDRESS`` options, or why there is
    none: ``(None, None)`` for this process only (N = 0, no scheduler), ``(pool, None)`` for N > 0
    (:func:`process_pool`), ``(client, None)`` for a scheduler (a dask.distributed ``Client``
    connected within :data:`CONNECT_TIMEOUT` seconds; a line on stderr says how many workers it
    has), else ``(None, message)``: the one-line error (both options, dask not installed, no
    scheduler at the address). Nothing is started when there is an error.

    Parameters
    ----------
    workers : int
        ``--workers`` (>= 0).
    scheduler : str or None
        ``--scheduler``: the scheduler's address, ``tcp://HOST:PORT`` (or ``HOST:PORT``).
    command : str
        The command's name, at the start of the line on stderr.

    Returns
    -------
    (executor or None, str or None)

    Examples
    --------
    >>> open_executor(0)
    (None, None)
    >>> open_executor(2, "tcp://127.0.0.1:8786")[1]
    '--scheduler tcp://127.0.0.1:8786 and --workers 2: give one of the two (a dask cluster or processes here)'
    >>> open_executor(0, "tcp://")[1]
    "--scheduler tcp://: expected a dask scheduler's address, tcp://HOST:PORT"
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        return None, f"--workers {workers}: expected a number >= 0"
    if scheduler is None:
        return (process_pool(workers) if workers else None), None
    address = str(scheduler).strip()
    if workers:
        return None, (f"--scheduler {address} and --workers {workers}: give one of the two (a dask cluster or "
                      f"processes here)")
    host = address.split("://", 1)[-1]
    if not host or any(c.isspace() for c in address) or host.startswith(":"):
        return None, f"--scheduler {address}: expected a dask scheduler's address, tcp://HOST:PORT"
    try:
        import distributed
    except ImportError:
        return None, (f"--scheduler {address}: needs dask.distributed, which is not installed (pip install "
                      f"\"rmfac[distributed]\", or \"dask[distributed]\")")
    try:
        client = distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except Exception as e:         # OSError / TimeoutError (nobody there), ValueError (an unknown protocol)
        reason = " ".join(str(e).split()) or type(e).__name__
        if len(reason) > 140:
            reason = reason[:137] + "..."
        return None, (f"--scheduler {address}: no dask scheduler answered within {CONNECT_TIMEOUT:g} s ({reason}); "
                      f"start one with `dask scheduler` and give the address it prints")
    try:
        info = client.scheduler_info()
        n = len(info.get("workers", {}))
        threads = sum(w.get("nthreads", 0) for w in info.get("workers", {}).values())
    except Exception:  # pragma: no cover - the scheduler went away just now
        n = threads = 0
    print(f"{command}: on the dask cluster at {address}: {n} worker{'s' * (n != 1)}, {threads} "
          f"thread{'s' * (threads != 1)}" + ("" if n else " (the work waits for `dask worker ADDRESS`)"),
          file=sys.stderr, flush=True)
    return client, None


def run_checkpointed(command, out, work, write, *, workers, scheduler, resume, total, unit, bad_input=None):
    """Run a command's checkpointed work on the executor of its options, then write its output.

    The executor is that of ``--workers`` / ``--scheduler`` (:func:`open_executor`); the work draws a
    progress bar of ``total`` ``unit`` labelled ``command`` on stderr and saves its chunks in the
    checkpoint beside ``out`` (:func:`rmfac.cli.commands.checkpoint_path`). On Ctrl-C, SIGTERM or an
    error the workers are stopped at once, not waited for, and the checkpoint is kept (an interruption
    says where); once ``write`` has written the output, the checkpoint is removed.

    Parameters
    ----------
    command : str
        The command's name: the progress bar's label and the start of the executor's line on stderr.
    out : str
        The command's output (a file or a folder); the checkpoint is ``OUT.checkpoint``.
    work : callable
        ``work(executor=..., progress=..., checkpoint=..., resume=...)``: the command's work, its result.
    write : callable
        ``write(result)``: writes the output; what it returns is returned.
    workers : int
        ``--workers``.
    scheduler : str or None
        ``--scheduler``.
    resume : bool
        ``--resume``: passed to ``work``.
    total : int
        The amount of work, in ``unit`` (the progress bar's total).
    unit : str
        The progress bar's unit.
    bad_input : str, optional
        A file name: a ``ValueError`` of the work is then bad input, one line naming the file (status 2),
        instead of being raised.

    Returns
    -------
    (int, object, object)
        0, the result of ``work`` and what ``write`` returned; else the exit status (2: bad options, a
        refused checkpoint or ``bad_input``; 1: the dask cluster failed), its one line printed, and
        None, None. Any other error of the work is raised.

    Examples
    --------
    >>> import os, tempfile
    >>> out = os.path.join(tempfile.mkdtemp(), "demo.txt")
    >>> def write(result):
    ...     with open(out, "w") as f:
    ...         f.write(str(result))
    ...     return [out]
    >>> status, result, files = run_checkpointed("demo", out, lambda **kw: 6 * 7, write, workers=0,
    ...                                          scheduler=None, resume=False, total=1, unit="step")
    >>> status, result, open(out).read(), os.path.exists(out + ".checkpoint")
    (0, 42, '42', False)
    """
    from rmfac.cli.commands import checkpoint_path, fail, keeping_checkpoint, progress_bar

    checkpoint = checkpoint_path(out)          # work saved as it completes, beside the output
    ex, bad = open_executor(workers, scheduler, command)
    if bad:
        return fail(bad), None, None
    finished = False          # on Ctrl-C, SIGTERM or an error the workers are stopped at once, not waited for
    with keeping_checkpoint(command, checkpoint) as keep:
        try:
            with progress_bar(total, unit, command) as progress:
                try:
                    result = work(executor=ex, progress=progress, checkpoint=checkpoint, resume=resume)
                except Exception as e:        # bad input or the dask cluster lost: one line
                    status = run_failure(ex, e, checkpoint, progress)
                    if status is None and bad_input is not None and isinstance(e, ValueError):
                        progress.close()
                        status = fail(f"{bad_input}: {e}")
                    if status is None:        # an error of the work is raised
                        raise
                    return status, None, None
            finished = True
        finally:
            stop_pool(ex, wait=finished)
        written = write(result)
        keep.done()
    return 0, result, written


def cluster_failure(executor, error, checkpoint=None):
    """The one-line message (without ``rmfac: error:``) of ``error`` if it is the failure of the dask
    cluster that ``executor`` is a client of (the scheduler or every worker gone, a task that took
    its workers down with it), else None: an error of the work itself is not the cluster's.

    Parameters
    ----------
    executor : object
        The command's executor (:func:`open_executor`).
    error : BaseException
        What the run raised.
    checkpoint : str, optional
        The run's checkpoint folder, named in the message (the completed chunks are there).

    Returns
    -------
    str or None

    Examples
    --------
    >>> cluster_failure(None, OSError("no route")) is None          # not on a cluster
    True
    """
    if not _is_client(executor):
        return None
    import asyncio
    import concurrent.futures

    if not (type(error).__module__.split(".")[0] == "distributed"
            or isinstance(error, (OSError, TimeoutError, ImportError, concurrent.futures.CancelledError,
                                  asyncio.CancelledError))):
        return None
    text = " ".join(str(error).split()) or type(error).__name__
    if len(text) > 160:
        text = text[:157] + "..."
    address = getattr(getattr(executor, "scheduler", None), "address", None) or "?"
    where = (f"; the completed chunks are saved in {checkpoint}; the same command with --resume continues (on "
             f"this cluster, another, or without one)") if checkpoint else ""
    if isinstance(error, ImportError):       # a worker without rmfac (or with another version)
        return (f"the workers of the dask cluster at {address} cannot run the tasks ({type(error).__name__}: "
                f"{text}): install the same rmfac and Python packages there{where}")
    return f"the dask cluster at {address} failed ({type(error).__name__}: {text}){where}"


def run_failure(executor, error, checkpoint=None, progress=None):
    """The exit status of a command whose run raised ``error``, with its one line printed; None when the
    error is one of the work itself (the caller re-raises it or words it).

    A refused checkpoint or a payload that cannot be sent to the workers is bad input (status 2); the
    failure of the dask cluster (:func:`cluster_failure`) ends the command with status 1, its checkpoint
    kept.

    Parameters
    ----------
    executor : object
        The command's executor (:func:`open_executor`).
    error : BaseException
        What the run raised.
    checkpoint : str, optional
        The run's checkpoint folder.
    progress : optional
        The command's progress bar, closed before the line is printed.

    Returns
    -------
    int or None

    Examples
    --------
    >>> from rmfac.errors import CheckpointError
    >>> run_failure(None, CheckpointError("sw.checkpoint: made by another sweep"))
    2
    >>> run_failure(None, OSError("disk")) is None
    True
    """
    from rmfac.errors import CheckpointError, UnpicklableError

    if isinstance(error, (CheckpointError, UnpicklableError)):
        message, status = str(error), 2
    else:
        message, status = cluster_failure(executor, error, checkpoint), 1
        if message is None:
            return None
    if progress is not None:
        progress.close()
    print(f"rmfac: error: {message}", file=sys.stderr)
    return status


def _is_client(executor):
    dd = sys.modules.get("distributed")
    return dd is not None and isinstance(executor, dd.Client)


def stop_pool(executor, wait=True):
    """Shut ``executor`` down. With ``wait`` (the normal end) every submitted task has finished; without
    (an interruption or an error), pending tasks are cancelled and the worker processes terminated.
    A dask ``Client`` is closed (its tasks, already cancelled by :func:`rmfac.checkpoint.run_chunks`
    on an error, are released); the cluster's workers go on serving others."""
    if executor is None:
        return
    if _is_client(executor):
        if not wait:                 # an error or an interruption: the client's reconnection tracebacks say no more
            import logging

            for name in ["distributed", *logging.root.manager.loggerDict]:
                if name.split(".")[0] == "distributed":
                    logging.getLogger(name).setLevel(logging.CRITICAL + 1)
        executor.close(timeout=CONNECT_TIMEOUT)
        return
    if wait:
        executor.shutdown(wait=True)
        return
    import multiprocessing

    executor.shutdown(wait=False, cancel_futures=True)
    for child in multiprocessing.active_children():    # this process's children: the pool's workers
        child.terminate()
    for child in multiprocessing.active_children():
        child.join(2)
        if child.is_alive():
            child.kill()
