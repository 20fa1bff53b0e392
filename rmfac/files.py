"""Writing output files: atomically, with the permissions of a normally created file.

A single output file (result, CSV, JSON, TOML) goes through :func:`write_atomic`: a temporary file
in the target's folder, renamed into place once complete, so a failure or Ctrl-C leaves the
previous file (or nothing) behind, never half a file. A folder of files (reproduce, reports) is
written into a :func:`temp_folder` beside its target and moved into place at the end. Temporary
files and folders are created private (``tempfile``); the finished ones get the mode a plain
``open()`` or ``mkdir`` would give (0644 and 0755 under the usual umask 022), so that a result or a
report folder can be read by whoever could read a file the user wrote by hand.

>>> import os, tempfile
>>> p = os.path.join(tempfile.mkdtemp(), "a.txt")
>>> write_atomic(p, "hello\\n")
>>> open(p).read()
'hello\\n'
>>> oct(os.stat(p).st_mode & 0o777) == oct(0o666 & ~current_umask())
True
"""
from __future__ import annotations

import os
import tempfile

from .interrupt import check as _check_interrupt


def current_umask() -> int:
    """The process's umask (read without changing it for longer than the call)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def publish(path, folder=False):
    """Give ``path`` the mode a new file (0666) or folder (0777) gets under the umask."""
    os.chmod(path, (0o777 if folder else 0o666) & ~current_umask())


def write_atomic(path, data):
    """Write ``data`` (str, bytes, or a function that writes to a binary file object) to ``path``
    atomically: nothing is left behind on failure, and an existing ``path`` is replaced only once the
    new content is complete."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".rmfac-", suffix=os.path.splitext(path)[1], dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            if callable(data):
                data(fh)
            else:
                fh.write(data.encode("utf-8") if isinstance(data, str) else data)
        publish(tmp)
        _check_interrupt()            # never put a file in place after Ctrl-C / SIGTERM
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def temp_folder(parent, prefix):
    """A temporary folder in ``parent`` (to be renamed into place) with a new folder's mode."""
    tmp = tempfile.mkdtemp(prefix=prefix, dir=parent)
    publish(tmp, folder=True)
    return tmp


def check_out_file(out_arg, extensions=None, option="--out"):
    """None if ``out_arg`` can be written as a file with one of ``extensions`` (e.g. (".npz",)), else the
    one-line error message."""
    out = os.path.abspath(out_arg)
    if extensions and os.path.splitext(out_arg)[1].lower() not in extensions:
        want = " or ".join(extensions)
        return f"{option} {out_arg}: expected a file name ending in {want}"
    if os.path.isdir(out):
        return f"{option} {out_arg}: is a folder, expected a file name"
    if not os.path.isdir(os.path.dirname(out)):
        return f"{option} {out_arg}: folder {os.path.dirname(out)} does not exist"
    return None
