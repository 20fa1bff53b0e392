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

from rmfac.interrupt import check as _check_interrupt

__all__ = ["current_umask", "publish", "write_atomic", "temp_folder", "check_folder", "check_out_file",
           "check_out_folder", "output_folder", "write_folder"]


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


#: a new output folder with one of these endings is a file name given by mistake
FILE_EXTENSIONS = (".npz", ".npy", ".csv", ".json", ".toml", ".png", ".pdf", ".svg", ".html", ".md", ".txt")


def check_out_folder(out_arg, option="--out", size=None):
    """None if ``out_arg`` can be written as an output folder (a report, ``reproduce``), else the
    one-line error message. Checked before any work: an existing ``out_arg`` must be a writable
    folder; a new one needs its parent folder to exist and be writable; with ``size`` (bytes, an
    estimate) there must be that much free space.

    Parameters
    ----------
    out_arg : str or path-like
        The folder as the user gave it (named in the message).
    option : str
        The option named in the message.
    size : int, optional
        The estimated size of what is written.

    Returns
    -------
    str or None

    Examples
    --------
    >>> import os, tempfile
    >>> d = tempfile.mkdtemp()
    >>> check_out_folder(os.path.join(d, "new")) is None
    True
    >>> check_out_folder("/no/such/parent/rep")
    '--out /no/such/parent/rep: folder /no/such/parent does not exist'
    >>> check_out_folder(os.path.join(d, "figs.png"))[-30:]
    'got a file name ending in .png'
    """
    text = os.fspath(out_arg)
    out = os.path.abspath(text)
    if os.path.exists(out):
        if not os.path.isdir(out):
            return f"{option} {text}: exists and is not a folder"
        return check_folder(out, option, text, size)
    ext = os.path.splitext(out)[1]
    if ext.lower() in FILE_EXTENSIONS:
        return f"{option} {text}: expected a folder (the files are written into it), got a file name ending in {ext}"
    return check_folder(os.path.dirname(out), option, text, size)


def output_folder(out_dir, name="out_dir"):
    """The absolute path of an output folder that can be written: it is a folder or does not exist,
    and its parent folder exists (raised otherwise, naming ``name``).

    Parameters
    ----------
    out_dir : str or path-like
    name : str
        The argument named by the messages.

    Returns
    -------
    str

    Raises
    ------
    NotADirectoryError
        ``out_dir`` exists and is not a folder.
    FileNotFoundError
        Its parent folder does not exist.

    Examples
    --------
    >>> output_folder("/no/such/parent/rep")
    Traceback (most recent call last):
    ...
    FileNotFoundError: out_dir: the parent folder /no/such/parent does not exist
    """
    out = os.path.abspath(os.fspath(out_dir))
    if os.path.exists(out) and not os.path.isdir(out):
        raise NotADirectoryError(f"{name}: {out} exists and is not a folder")
    parent = os.path.dirname(out)
    if not os.path.isdir(parent):
        raise FileNotFoundError(f"{name}: the parent folder {parent} does not exist")
    return out


def write_folder(out_dir, fill, stale=()):
    """Write a folder of files atomically.

    ``fill(tmp)`` writes the files into a temporary folder beside ``out_dir`` and returns their
    names relative to it (subfolders allowed; pages last). The folder is then renamed into place,
    or, when ``out_dir`` exists, the files are moved in one by one with ``os.replace`` in that order
    (other files are left alone, except the names in ``stale`` that this run did not write, which
    are removed). Nothing is left behind on failure or Ctrl-C.

    Parameters
    ----------
    out_dir : str or path-like
    fill : callable(tmp) -> list of str
    stale : sequence of str
        Names of optional files of an earlier run to remove when not written again.

    Returns
    -------
    list of str
        The absolute paths written.

    Raises
    ------
    NotADirectoryError
        ``out_dir`` exists and is not a folder.
    FileNotFoundError
        The parent folder of ``out_dir`` does not exist.

    Examples
    --------
    >>> import os, tempfile
    >>> def fill(tmp):
    ...     os.mkdir(os.path.join(tmp, "sub"))
    ...     for name in ("sub/a.txt", "index.txt"):
    ...         open(os.path.join(tmp, name), "w").close()
    ...     return ["sub/a.txt", "index.txt"]
    >>> out = os.path.join(tempfile.mkdtemp(), "rep")
    >>> [os.path.relpath(p, out) for p in write_folder(out, fill)]
    ['sub/a.txt', 'index.txt']
    """
    out = output_folder(out_dir)
    parent = os.path.dirname(out)
    tmp = temp_folder(parent, f".{os.path.basename(out)}.tmp-")   # renamed into place: a new folder's mode
    try:
        names = fill(tmp)
        _check_interrupt()
        if not os.path.exists(out):
            os.rename(tmp, out)
        else:
            for nm in names:  # the pages last, so they never link to a missing figure
                dest = os.path.join(out, nm)
                if not os.path.isdir(os.path.dirname(dest)):
                    os.makedirs(os.path.dirname(dest))
                    publish(os.path.dirname(dest), folder=True)
                os.replace(os.path.join(tmp, nm), dest)
            for nm in stale:
                if nm not in names and os.path.isfile(os.path.join(out, nm)):
                    os.unlink(os.path.join(out, nm))
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [os.path.join(out, nm) for nm in names]
