"""Checkpoints of long runs (sweeps, Monte Carlo): work saved as it completes, resumable.

A checkpoint is a folder beside the output (``SWEEP.csv.checkpoint/``): a ``manifest.json`` with the
kind of run and its settings, and one ``chunk-NNNNNN.npz`` per completed chunk of work (grid points,
seed ranges), each written atomically, so that however the run ends (Ctrl-C, SIGTERM, SIGKILL, a
power cut) the folder holds only complete chunks. Resuming with the same settings loads them and
computes the rest; since every chunk's numbers do not depend on which other chunks run with it, the
final output equals that of an uninterrupted run. Settings that differ in anything are refused,
naming what differs.

>>> import os, tempfile, numpy as np
>>> path = os.path.join(tempfile.mkdtemp(), "out.csv.checkpoint")
>>> cp = Checkpoint(path, "demo", {"n": 3}, chunks=2)
>>> cp.save(1, {"x": np.arange(3.0)})
>>> again = Checkpoint(path, "demo", {"n": 3}, chunks=2, resume=True)
>>> sorted(again.done()), again.done()[1]["x"].tolist()
([1], [0.0, 1.0, 2.0])
>>> Checkpoint(path, "demo", {"n": 4}, chunks=2, resume=True)
Traceback (most recent call last):
...
rmfac.errors.CheckpointError: checkpoint ...: made with other settings (n: 3 there, 4 now); remove it ...
>>> again.remove(); os.path.exists(path)
False
"""
from __future__ import annotations

import io
import json
import os
import re
import shutil
import sys

from rmfac.errors import CheckpointError, UnpicklableError
from rmfac.files import write_atomic

__all__ = ["presence_error", "Checkpoint", "executor_workers", "as_completed", "unpicklable_part", "check_sendable",
           "run_chunks", "ChunkSequence"]

FORMAT = "rmfac.checkpoint/1"
_CHUNK = re.compile(r"chunk-(\d{6})\.npz$")


def _canonical(settings):
    return json.loads(json.dumps(settings, sort_keys=True, default=str))


def _short(v):
    text = json.dumps(v, sort_keys=True, default=str)
    return text if len(text) <= 60 else text[:57] + "..."


def presence_error(path, resume):
    """Why a run cannot start on the checkpoint folder ``path``: it exists without ``resume`` or is
    missing with it (the message), else None. Commands check it before anything else.

    Parameters
    ----------
    path : str
    resume : bool

    Returns
    -------
    str or None

    Examples
    --------
    >>> import tempfile
    >>> presence_error(tempfile.mkdtemp(), resume=True) is None
    True
    >>> presence_error("/nonexistent/c", resume=True)
    'checkpoint /nonexistent/c: does not exist; nothing to resume (run without --resume / resume=True)'
    """
    if os.path.lexists(path) and not resume:
        return (f"checkpoint {path}: exists (left by an interrupted run?): resume it (--resume, or resume=True) "
                f"or remove it")
    if resume and not os.path.lexists(path):
        return f"checkpoint {path}: does not exist; nothing to resume (run without --resume / resume=True)"
    return None


class Checkpoint:
    """The checkpoint folder of one run.

    Parameters
    ----------
    path : str or path-like
        The folder (created when starting, read when resuming).
    kind : str
        What the run is (``"sweep"``, ``"montecarlo"``); a checkpoint of another kind is refused.
    settings : dict
        Everything the numbers depend on (JSON-able); must be equal to resume.
    chunks : int
        The number of chunks of the run.
    resume : bool
        False: the folder must not exist (a run is starting); True: it must, with equal settings.

    Examples
    --------
    >>> import os, tempfile
    >>> cp = Checkpoint(os.path.join(tempfile.mkdtemp(), "c"), "sweep", {"grid": [1, 2]}, chunks=4)
    >>> cp.chunks, cp.done()
    (4, {})
    """

    def __init__(self, path, kind, settings, chunks, resume=False):
        try:
            self.path = os.fspath(path)
        except TypeError:
            from rmfac._checks import brief

            raise TypeError(f"checkpoint: got {brief(path)}, expected a folder path (str or path-like)") from None
        self.kind = kind
        self.chunks = int(chunks)
        self.settings = _canonical(settings)
        manifest = os.path.join(self.path, "manifest.json")
        bad = presence_error(self.path, resume)
        if bad:
            raise CheckpointError(bad)
        if os.path.lexists(self.path):
            try:
                with open(manifest) as fh:
                    head = json.load(fh)
            except (OSError, ValueError) as e:
                raise CheckpointError(f"checkpoint {self.path}: no readable manifest.json ({e}); remove it to "
                                      f"start afresh") from None
            if not isinstance(head, dict) or head.get("format") != FORMAT:
                raise CheckpointError(f"checkpoint {self.path}: not an rmfac checkpoint ({FORMAT})")
            if head.get("kind") != kind:
                raise CheckpointError(f"checkpoint {self.path}: of a {head.get('kind')!r} run, not {kind!r}")
            theirs = head.get("settings")
            if theirs != self.settings or head.get("chunks") != self.chunks:
                diff = [f"{k}: {_short(theirs.get(k))} there, {_short(self.settings.get(k))} now"
                        for k in sorted(set(theirs or {}) | set(self.settings))
                        if not isinstance(theirs, dict) or theirs.get(k) != self.settings.get(k)]
                if head.get("chunks") != self.chunks:
                    diff.append(f"chunks: {head.get('chunks')} there, {self.chunks} now")
                raise CheckpointError(f"checkpoint {self.path}: made with other settings ({'; '.join(diff[:4])}"
                                      f"{'; ...' if len(diff) > 4 else ''}); remove it to start afresh")
        else:
            os.mkdir(self.path)
            write_atomic(manifest, json.dumps({"format": FORMAT, "kind": kind, "chunks": self.chunks,
                                               "settings": self.settings}, indent=1, sort_keys=True) + "\n")

    def _file(self, j):
        return os.path.join(self.path, f"chunk-{j:06d}.npz")

    def done(self):
        """The completed chunks.

        Returns
        -------
        dict
            chunk index -> {name: ndarray}; a chunk file that cannot be read is left out (and
            computed again).

        Examples
        --------
        >>> import os, tempfile, numpy as np
        >>> cp = Checkpoint(os.path.join(tempfile.mkdtemp(), "c"), "demo", {}, chunks=3)
        >>> cp.save(2, {"a": np.ones(2)}); list(cp.done())
        [2]
        """
        import numpy as np

        out = {}
        for name in sorted(os.listdir(self.path)):
            m = _CHUNK.match(name)
            if not m or int(m.group(1)) >= self.chunks:
                continue
            try:
                with np.load(os.path.join(self.path, name), allow_pickle=False) as z:
                    out[int(m.group(1))] = {k: z[k] for k in z.files}
            except (OSError, ValueError, EOFError):
                continue
        return out

    def save(self, j, arrays):
        """Save chunk ``j`` (a dict of arrays) atomically.

        Parameters
        ----------
        j : int
            The chunk index, 0 <= j < chunks.
        arrays : dict
            name -> array.

        Examples
        --------
        >>> import os, tempfile, numpy as np
        >>> cp = Checkpoint(os.path.join(tempfile.mkdtemp(), "c"), "demo", {}, chunks=1)
        >>> cp.save(0, {"a": np.zeros(1)}); sorted(os.listdir(cp.path))
        ['chunk-000000.npz', 'manifest.json']
        """
        import numpy as np

        if not 0 <= j < self.chunks:
            raise ValueError(f"j: got {j!r}, expected a chunk index in 0..{self.chunks - 1}")
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        write_atomic(self._file(j), buf.getvalue())

    def remove(self):
        """Delete the checkpoint folder (once the final output is written).

        Examples
        --------
        >>> import os, tempfile
        >>> cp = Checkpoint(os.path.join(tempfile.mkdtemp(), "c"), "demo", {}, chunks=1)
        >>> cp.remove(); os.path.exists(cp.path)
        False
        """
        shutil.rmtree(self.path, ignore_errors=True)


def executor_workers(executor, default=2) -> int:
    """How many workers an executor has (to size its chunks): a process or thread pool's
    ``_max_workers``, a dask ``Client``'s connected workers, else ``default``.

    Parameters
    ----------
    executor : object or None
    default : int
        The answer when the executor does not say (or is None).

    Returns
    -------
    int

    Examples
    --------
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> with ThreadPoolExecutor(3) as ex:
    ...     executor_workers(ex), executor_workers(None)
    (3, 2)
    """
    n = getattr(executor, "_max_workers", None)
    if n:
        return int(n)
    info = getattr(executor, "scheduler_info", None)
    if callable(info):
        try:
            return max(1, len(info().get("workers", {})))
        except Exception:  # a client that is not connected
            return default
    return default


def as_completed(futures, poll=0.05):
    """The futures in the order they complete.

    - ``concurrent.futures`` futures: ``concurrent.futures.as_completed``;
    - dask.distributed futures: ``distributed.as_completed`` (dask is not imported for this: a dask
      future exists only once ``distributed`` is), so a task lost with a worker and recomputed holds
      back only itself;
    - other objects with ``done()`` and ``result()``: polled every ``poll`` seconds, each handed back
      once ``done()`` is true;
    - objects with ``result()`` only: in the order given (each ``result()`` then waits for its own).

    Parameters
    ----------
    futures : list
    poll : float
        Seconds between two looks at futures of other kinds (default 0.05).

    Returns
    -------
    iterable

    Examples
    --------
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> with ThreadPoolExecutor(1) as ex:
    ...     sorted(f.result() for f in as_completed([ex.submit(abs, -2), ex.submit(abs, -1)]))
    [1, 2]
    """
    from concurrent.futures import Future
    from concurrent.futures import as_completed as completed

    futures = list(futures)
    if all(isinstance(f, Future) for f in futures):
        return completed(futures)
    dd = sys.modules.get("distributed")
    if dd is not None and all(isinstance(f, dd.Future) for f in futures):
        return dd.as_completed(futures, loop=futures[0].client.loop) if futures else iter(())
    if all(callable(getattr(f, "done", None)) for f in futures):
        return _polled(futures, poll)
    return futures


def _polled(futures, poll):
    import time

    pending = list(futures)
    while pending:
        ready = [f for f in pending if f.done()]
        if not ready:
            time.sleep(poll)
            continue
        for f in ready:
            pending.remove(f)
            yield f


# ------------------------------------------------------------------ pre-flight: can the work be sent?

_MAX_DEPTH = 40


def _dumps(executor):
    """The pickler that ``executor`` sends work with, or None when it runs in this process (threads)."""
    import pickle
    from concurrent.futures import ThreadPoolExecutor

    if executor is None or isinstance(executor, ThreadPoolExecutor):
        return None
    dd = sys.modules.get("distributed")
    if dd is not None and isinstance(executor, dd.Client):
        from distributed.protocol.pickle import dumps  # pickle, then cloudpickle (as dask sends tasks)

        return dumps
    return lambda obj: pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)


def _fails(dumps, obj):
    try:
        dumps(obj)
    except RecursionError:
        return RecursionError("nested too deeply to pickle")
    except Exception as e:      # pickle raises PicklingError, TypeError, AttributeError, ...
        return e
    return None


def _parts(obj):
    """(path suffix, part) of what pickling ``obj`` pickles, as far as it can be told."""
    import functools
    import types

    import numpy as np

    if isinstance(obj, dict):
        return [(f"[{k!r}]", v) for k, v in obj.items()] + [(f" (key {k!r})", k) for k in obj]
    if isinstance(obj, (list, tuple)):
        return [(f"[{i}]", v) for i, v in enumerate(obj)]
    if isinstance(obj, (set, frozenset)):
        return [(" (an element)", v) for v in obj]
    if isinstance(obj, types.MethodType):
        return [(".__self__", obj.__self__), (".__func__", obj.__func__)]
    if isinstance(obj, functools.partial):
        return [(".func", obj.func)] + [(f".args[{i}]", a) for i, a in enumerate(obj.args)] + \
            [(f".keywords[{k!r}]", v) for k, v in obj.keywords.items()]
    if isinstance(obj, np.ndarray):
        return [(f"[{i}]", v) for i, v in enumerate(obj.flat)] if obj.dtype == object else []
    if isinstance(obj, (type, types.FunctionType, types.BuiltinFunctionType, types.ModuleType)):
        return []                                         # pickled by reference: the part itself
    try:
        red = obj.__reduce_ex__(4)
    except Exception:
        return []
    if not isinstance(red, tuple):
        return []
    red = tuple(red) + (None,) * (5 - len(red))
    _, args, state = red[:3]
    out = [(f" (argument {i} of its reconstruction)", a) for i, a in enumerate(args or ())
           if not isinstance(a, type)]
    if isinstance(state, tuple) and len(state) == 2 and (state[0] is None or isinstance(state[0], dict)) \
            and isinstance(state[1], dict):
        state = {**(state[0] or {}), **state[1]}          # (__dict__, __slots__ values)
    if isinstance(state, dict):
        out += [(f".{k}", v) for k, v in state.items()]
    elif state is not None:
        out.append((" (its __getstate__())", state))
    return out


def _describe(obj):
    import types

    if isinstance(obj, (types.FunctionType, types.BuiltinFunctionType, types.MethodType)):
        name = getattr(obj, "__qualname__", getattr(obj, "__name__", "?"))
        short = getattr(obj, "__name__", name)
        where = f" ({name})" if name != short else ""
        return f"the function {short}{where}", "define it at module level in an importable module"
    return f"a {type(obj).__module__}.{type(obj).__qualname__} object", "make it picklable"


def unpicklable_part(obj, name, dumps=None):
    """Where ``obj`` cannot be pickled: None if it can, else (path, part, error), the innermost part
    (from ``name``, e.g. ``scenario.disturbance.fn``) whose pickling fails although all of its own
    parts pickle.

    Parameters
    ----------
    obj : object
    name : str
        The name of ``obj`` (the start of the path).
    dumps : callable, optional
        The pickler (default ``pickle.dumps``).

    Returns
    -------
    None or (str, object, Exception)

    Examples
    --------
    >>> def local():
    ...     return lambda k: k
    >>> path, part, error = unpicklable_part({"ok": 1, "f": [1, local()]}, "payload")
    >>> path, part.__name__
    ("payload['f'][1]", '<lambda>')
    >>> unpicklable_part([1, 2.0], "x") is None
    True
    """
    import pickle

    chain = _chain(obj, name, dumps or (lambda o: pickle.dumps(o, protocol=pickle.HIGHEST_PROTOCOL)))
    return None if chain is None else chain[-1]


def _chain(obj, name, dumps):
    """[(path, part, error)] from ``obj`` down to its innermost unpicklable part (None if it pickles)."""
    error = _fails(dumps, obj)
    if error is None:
        return None
    chain, seen = [(name, obj, error)], {id(obj)}
    for _ in range(_MAX_DEPTH):
        path, obj, _ = chain[-1]
        for suffix, part in _parts(obj):
            if id(part) in seen:
                continue
            e = _fails(dumps, part)
            if e is not None:
                seen.add(id(part))
                chain.append((path + suffix, part, e))
                break
        else:
            break
    return chain


def check_sendable(executor, fn, args, names=None):
    """Raise :class:`~rmfac.errors.UnpicklableError` if the task ``fn(*args)`` cannot be sent to the
    workers of ``executor``: pickled once, before anything is submitted. Nothing is checked for an
    executor in this process (None, a ``ThreadPoolExecutor``); a dask ``Client`` is checked with its
    pickler (pickle, then cloudpickle, which sends lambdas and local functions by value); every other
    executor with the standard ``pickle`` (as a ``ProcessPoolExecutor`` sends work).

    Parameters
    ----------
    executor : object or None
    fn : callable
    args : tuple
        The task's arguments.
    names : list of str, optional
        Their names in the message (default: ``fn``'s parameter names).

    Raises
    ------
    UnpicklableError
        Naming the innermost part that cannot be pickled, by its path from the argument.

    Examples
    --------
    >>> from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
    >>> check_sendable(ThreadPoolExecutor(1), map, (lambda k: k, [1]))     # threads: nothing to send
    >>> try:
    ...     check_sendable(ProcessPoolExecutor(1), dict, ({"disturbance": lambda k: 0.0},), names=["scenario"])
    ... except UnpicklableError as e:
    ...     print(str(e)[:76])
    scenario['disturbance']: the function <lambda> cannot be sent to another pro
    """
    dumps = _dumps(executor)
    if dumps is None or _fails(dumps, (fn, tuple(args))) is None:
        return
    if names is None:
        import inspect

        try:
            names = list(inspect.signature(fn).parameters)
        except (TypeError, ValueError):
            names = []
    names = list(names) + [f"argument {i}" for i in range(len(names), len(args))]
    chain = _chain(fn, "the task function", dumps)
    for a, n in zip(args, names):
        if chain is not None:
            break
        chain = _chain(a, n, dumps)
    if chain is None:                     # only the whole fails (e.g. shared references): name the task
        chain = [("the task", (fn, args), _fails(dumps, (fn, tuple(args))))]
    path, part, error = chain[-1]
    what, way = _describe(part)
    owner = [(p, type(o).__name__) for p, o, _ in chain[1:-1] if type(o).__module__.startswith("rmfac.")]
    if owner:                             # the rmfac object that holds it (the user knows that one)
        path += f" (in the {owner[-1][1]} at {owner[-1][0]})"
    reason = f"{type(error).__name__}: {error}"
    if len(reason) > 160:
        reason = reason[:157] + "..."
    raise UnpicklableError(f"{path}: {what} cannot be sent to another process ({reason}): {way}, or run "
                           f"without workers")


def run_chunks(sizes, task, checkpoint=None, progress=None, executor=None, lengths=None):
    """Every chunk of a run: loaded from ``checkpoint`` where saved there, else computed (on ``executor``
    when given) and saved as it completes.

    With an ``executor``, the first chunk's task is pickled once before anything else
    (:func:`check_sendable`): work that cannot be sent is refused before any worker starts and,
    with ``checkpoint`` given as a function, before the checkpoint is made. Chunks are then
    collected in the order they complete (:func:`as_completed`), so that progress and the
    checkpoint advance while a slow or lost chunk is (re)computed; if one fails or the run is
    interrupted, the chunks still pending are cancelled.

    Parameters
    ----------
    sizes : list of int
        The work of each chunk, in the units of ``progress`` (grid points, runs).
    task : callable(j) -> (fn, args)
        Chunk ``j`` is ``fn(*args)``, a dict of arrays (module-level ``fn`` for a process pool).
    checkpoint : Checkpoint or callable() -> Checkpoint, optional
        Where completed chunks are saved (and found again when resuming); a function is called
        once the work is known to be sendable.
    progress : callable(done, total), optional
        Called with the work done so far: first once the chunks to compute are known (0, or the part
        found in the checkpoint), then after each chunk.
    executor : optional
        Anything with ``submit(fn, *args)`` returning a future.
    lengths : list of int, optional
        The length of every array of each chunk (default ``sizes``): a saved chunk of other lengths
        is computed again.

    Returns
    -------
    list of dict
        The arrays of every chunk, in chunk order.

    Raises
    ------
    UnpicklableError
        The work cannot be sent to ``executor``'s workers (nothing submitted, nothing written).

    Examples
    --------
    >>> import numpy as np
    >>> parts = run_chunks([2, 1], lambda j: (dict, ({"x": np.arange(2 - j)},)))
    >>> [p["x"].tolist() for p in parts]
    [[0, 1], [0]]
    """
    lengths = list(sizes) if lengths is None else list(lengths)
    out = [None] * len(sizes)
    if executor is not None and len(sizes):
        check_sendable(executor, *task(0))       # the chunks differ in their numbers only
    if callable(checkpoint) and not isinstance(checkpoint, Checkpoint):
        checkpoint = checkpoint()
    if checkpoint is not None:
        for j, arrays in checkpoint.done().items():
            if arrays and all(len(a) == lengths[j] for a in arrays.values()):
                out[j] = arrays
    todo = [j for j in range(len(sizes)) if out[j] is None]
    total = int(sum(sizes))
    done = total - int(sum(sizes[j] for j in todo))
    if progress is not None:            # the work to do is known: the bar can be drawn
        progress(done, total)

    def finish(j, arrays):
        nonlocal done
        out[j] = arrays
        if checkpoint is not None:
            checkpoint.save(j, arrays)
        done += sizes[j]
        if progress is not None:
            progress(done, total)

    if executor is None:
        for j in todo:
            fn, args = task(j)
            finish(j, fn(*args))
        return out
    futures = {}
    try:
        for j in todo:
            fn, args = task(j)
            futures[executor.submit(fn, *args)] = j
        for f in as_completed(list(futures)):
            finish(futures[f], f.result())
    except BaseException:
        for f in futures:                # an error or an interruption: stop what has not run yet
            try:
                f.cancel()
            except Exception:  # pragma: no cover - a future of a closed client
                pass
        raise
    return out


class ChunkSequence:
    """The chunks of a deterministic run whose number of chunks is not known ahead (an attack search:
    one chunk per population), numbered in the order the run asks for them. Resuming replays the run:
    a chunk found in the checkpoint is handed back instead of being computed again, after a check that
    the run asks for the same work (a digest of the chunk's input saved beside its arrays).

    Parameters
    ----------
    checkpoint : Checkpoint
        Where the chunks are saved; its ``chunks`` is an upper bound of their number.

    Examples
    --------
    >>> import os, tempfile, numpy as np
    >>> path = os.path.join(tempfile.mkdtemp(), "c")
    >>> seq = ChunkSequence(Checkpoint(path, "demo", {}, chunks=10))
    >>> j, saved = seq.take(b"input 0", 2); j, saved
    (0, None)
    >>> seq.save(j, b"input 0", {"x": np.arange(2.0)})
    >>> again = ChunkSequence(Checkpoint(path, "demo", {}, chunks=10, resume=True))
    >>> again.take(b"input 0", 2)[1]["x"].tolist(), again.reused
    ([0.0, 1.0], 1)
    """

    _DIGEST = "__input_digest__"

    def __init__(self, checkpoint):
        self.checkpoint = checkpoint
        self._saved = checkpoint.done()
        self.next = 0
        self.reused = 0

    @staticmethod
    def _digest(data):
        import hashlib

        import numpy as np

        return np.frombuffer(hashlib.sha256(data).digest(), dtype=np.uint8)

    def take(self, data, length):
        """The index of the next chunk and its saved arrays (None: compute it).

        Parameters
        ----------
        data : bytes
            The chunk's input (what its numbers depend on).
        length : int
            The length of each of its arrays.

        Returns
        -------
        (int, dict or None)

        Raises
        ------
        CheckpointError
            The saved chunk was computed from another input: the run does not replay (other code or
            numbers); the checkpoint cannot be used.

        Examples
        --------
        >>> import os, tempfile, numpy as np
        >>> path = os.path.join(tempfile.mkdtemp(), "c")
        >>> seq = ChunkSequence(Checkpoint(path, "demo", {}, chunks=2))
        >>> seq.take(b"input 0", 3)                       # nothing saved: compute chunk 0
        (0, None)
        >>> seq.save(0, b"input 0", {"x": np.zeros(3)})
        >>> again = ChunkSequence(Checkpoint(path, "demo", {}, chunks=2, resume=True))
        >>> j, arrays = again.take(b"input 0", 3)         # saved: handed back
        >>> j, arrays["x"].tolist()
        (0, [0.0, 0.0, 0.0])
        >>> again = ChunkSequence(Checkpoint(path, "demo", {}, chunks=2, resume=True))
        >>> try:
        ...     again.take(b"other input", 3)
        ... except CheckpointError:
        ...     print("other input")
        other input
        """
        import numpy as np

        j = self.next
        if j >= self.checkpoint.chunks:
            raise CheckpointError(f"checkpoint {self.checkpoint.path}: more chunks than the {self.checkpoint.chunks} "
                                  f"planned")
        self.next += 1
        arrays = self._saved.pop(j, None)
        if arrays is None:
            return j, None
        digest = arrays.pop(self._DIGEST, None)
        if digest is None or not np.array_equal(digest, self._digest(data)):
            raise CheckpointError(f"checkpoint {self.checkpoint.path}: chunk {j} was computed for other input than "
                                  f"this run asks for (not the same code or numbers); remove it to start afresh")
        if not arrays or any(len(a) != length for a in arrays.values()):
            return j, None
        self.reused += 1
        return j, arrays

    def save(self, j, data, arrays):
        """Save chunk ``j`` (its arrays and the digest of its input ``data``).

        Parameters
        ----------
        j : int
            The chunk's index (from :meth:`take`).
        data : bytes
            The chunk's input, as given to :meth:`take`.
        arrays : dict of str to ndarray
            The chunk's results.

        Examples
        --------
        >>> import os, tempfile, numpy as np
        >>> path = os.path.join(tempfile.mkdtemp(), "c")
        >>> seq = ChunkSequence(Checkpoint(path, "demo", {}, chunks=2))
        >>> j, _ = seq.take(b"input 0", 2)
        >>> seq.save(j, b"input 0", {"x": np.arange(2.0)})
        >>> sorted(os.listdir(path))[:1]
        ['chunk-000000.npz']
        """
        self.checkpoint.save(j, {**arrays, self._DIGEST: self._digest(data)})
