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

from rmfac.errors import CheckpointError
from rmfac.files import write_atomic

__all__ = ["presence_error", "Checkpoint", "as_completed", "run_chunks", "ChunkSequence"]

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


def as_completed(futures):
    """The futures in the order they complete (concurrent.futures ones), else in the order given (any
    object with ``result()``, e.g. a dask future).

    Parameters
    ----------
    futures : list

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

    if all(isinstance(f, Future) for f in futures):
        return completed(futures)
    return futures


def run_chunks(sizes, task, checkpoint=None, progress=None, executor=None, lengths=None):
    """Every chunk of a run: loaded from ``checkpoint`` where saved there, else computed (on ``executor``
    when given) and saved as it completes.

    Parameters
    ----------
    sizes : list of int
        The work of each chunk, in the units of ``progress`` (grid points, runs).
    task : callable(j) -> (fn, args)
        Chunk ``j`` is ``fn(*args)``, a dict of arrays (module-level ``fn`` for a process pool).
    checkpoint : Checkpoint, optional
        Where completed chunks are saved (and found again when resuming).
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

    Examples
    --------
    >>> import numpy as np
    >>> parts = run_chunks([2, 1], lambda j: (dict, ({"x": np.arange(2 - j)},)))
    >>> [p["x"].tolist() for p in parts]
    [[0, 1], [0]]
    """
    lengths = list(sizes) if lengths is None else list(lengths)
    out = [None] * len(sizes)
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
    else:
        futures = {executor.submit(fn, *args): j for j, (fn, args) in ((j, task(j)) for j in todo)}
        for f in as_completed(list(futures)):
            finish(futures[f], f.result())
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
