"""Writing output files: atomically, with the permissions of a normally created file, never replacing
what is not a regular file.

A single output file (result, CSV, JSON, TOML) goes through :func:`write_atomic`: a temporary file
in the target's folder, renamed into place once complete, so a failure or Ctrl-C leaves the
previous file (or nothing) behind, never half a file. A folder of files (reproduce, reports) is
written into a :func:`temp_folder` beside its target and moved into place at the end. Temporary
files and folders are created private (``tempfile``); the finished ones get the mode a plain
``open()`` or ``mkdir`` would give (0644 and 0755 under the usual umask 022), so that a result or a
report folder can be read by whoever could read a file the user wrote by hand.

A target that exists and is not a regular file is never swapped for a new file: a symbolic link is
followed (its target is written, the link stays), a character device or FIFO (``/dev/null``, a pipe)
is written through, anything else (a folder, a socket, a block device) is refused.
:func:`check_out_file` says all this before any work, together with a missing or read-only folder and
too little free space for an estimated size.

>>> import os, tempfile
>>> p = os.path.join(tempfile.mkdtemp(), "a.txt")
>>> write_atomic(p, "hello\\n")
>>> open(p).read()
'hello\\n'
>>> oct(os.stat(p).st_mode & 0o777) == oct(0o666 & ~current_umask())
True
>>> write_atomic(os.devnull, "gone")          # written through: /dev/null stays a device
>>> import stat; stat.S_ISCHR(os.stat(os.devnull).st_mode)
True
"""
from __future__ import annotations

import os
import shutil
import stat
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


def _kind(path):
    """"missing", "regular", "through" (a character device or FIFO: write into it) or "other"; ``path``
    has its symbolic links resolved already."""
    try:
        mode = os.stat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return "missing"
    if stat.S_ISREG(mode):
        return "regular"
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        return "through"
    return "other"


def _write(fh, data):
    if callable(data):
        data(fh)
    else:
        fh.write(data.encode("utf-8") if isinstance(data, str) else data)


def write_atomic(path, data):
    """Write ``data`` (str, bytes, or a function that writes to a binary file object) to ``path``
    atomically: nothing is left behind on failure, and an existing ``path`` is replaced only once the
    new content is complete. A symbolic link is followed (the file it points to is replaced, the link
    kept); a character device or FIFO is written through (not atomic: it holds no previous content);
    any other non-regular target raises ``IsADirectoryError`` / ``OSError`` naming it."""
    path = os.path.realpath(os.fspath(path))
    try:
        _write_atomic(path, data)
    except OSError as e:
        if e.filename is None and e.errno is not None:      # e.g. ENOSPC from write(): name the file
            raise OSError(e.errno, e.strerror, path) from e
        raise


def _write_atomic(path, data):
    kind = _kind(path)
    if kind == "through":
        _check_interrupt()
        with open(path, "wb") as fh:
            _write(fh, data)
        return
    if kind == "other":
        if os.path.isdir(path):
            raise IsADirectoryError(f"{path}: is a folder, expected a file")
        raise OSError(f"{path}: not a regular file, a character device or a FIFO; refusing to replace it")
    folder = os.path.dirname(path)
    fd, tmp = tempfile.mkstemp(prefix=".rmfac-", suffix=os.path.splitext(path)[1], dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            _write(fh, data)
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


def _size(n):
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024


def check_folder(folder, option="--out", label=None, size=None):
    """None if files can be created in ``folder`` (it exists, is a folder, is writable and, with
    ``size`` in bytes, has that much free space), else the one-line error message."""
    label = folder if label is None else label
    if not os.path.exists(folder):
        return f"{option} {label}: folder {folder} does not exist"
    if not os.path.isdir(folder):
        return f"{option} {label}: {folder} is not a folder"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"{option} {label}: folder {folder} is not writable"
    if size is not None:
        free = shutil.disk_usage(folder).free
        if free < size:
            return (f"{option} {label}: the output needs about {_size(size)} and {folder} has {_size(free)} free; "
                    f"free some space or choose another folder")
    return None


def check_out_file(out_arg, extensions=None, option="--out", size=None):
    """None if ``out_arg`` can be written as a file with one of ``extensions`` (e.g. (".npz",)) and,
    with ``size`` (bytes, an estimate), there is room for it; else the one-line error message.
    Checked before any work: the extension, what the name points to (a folder, socket or block device
    is refused; a symbolic link is judged by its target; a character device or FIFO is written
    through), the folder (exists, writable) and the free space."""
    if extensions and os.path.splitext(out_arg)[1].lower() not in extensions:
        want = " or ".join(extensions)
        return f"{option} {out_arg}: expected a file name ending in {want}"
    out = os.path.realpath(out_arg)
    kind = _kind(out)
    if kind == "other":
        if os.path.isdir(out):
            return f"{option} {out_arg}: is a folder, expected a file name"
        return f"{option} {out_arg}: is not a regular file, a character device or a FIFO"
    if kind == "through":
        return None if os.access(out, os.W_OK) else f"{option} {out_arg}: not writable"
    return check_folder(os.path.dirname(out), option, out_arg, size)
