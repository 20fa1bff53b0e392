"""Worker processes that stop when the command stops.

:func:`process_pool` is the ``--workers N`` pool of ``rmfac sweep`` and ``rmfac attack``: a
``concurrent.futures.ProcessPoolExecutor`` with the "spawn" start method (numba's OpenMP threads make
``fork`` unsafe) whose workers ignore SIGINT (a Ctrl-C in the terminal reaches the whole process
group; only the parent acts on it, so that a worker never reports it as one failed task and goes on)
and, on Linux, are killed by the kernel when the parent dies however it dies (SIGKILL included:
``prctl(PR_SET_PDEATHSIG)``). :func:`stop_pool` ends a pool at once: pending tasks cancelled,
running workers terminated, nothing waited for beyond that.

>>> with process_pool(1) as ex:
...     ex.submit(pow, 2, 10).result()
1024
"""
from __future__ import annotations

import signal

__all__ = ["process_pool", "stop_pool"]

_PR_SET_PDEATHSIG = 1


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


def stop_pool(executor, wait=True):
    """Shut ``executor`` down. With ``wait`` (the normal end) every submitted task has finished; without
    (an interruption or an error), pending tasks are cancelled and the worker processes terminated."""
    if executor is None:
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
