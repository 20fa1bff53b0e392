"""Stopping a command on Ctrl-C (SIGINT) or SIGTERM: one line, exit status 128 + signal, no partial output.

:func:`install` (called by the ``rmfac`` command, never on import) makes both signals raise
:class:`rmfac.errors.Interrupted`, a :class:`KeyboardInterrupt`. Some code swallows an exception raised inside it
(for example a C callback during numba's compilation prints "Exception ignored" and goes on), so the
handler also records the signal: :func:`check`, called by progress callbacks and by
:func:`rmfac.files.write_atomic` before a file is put in place, raises again while one is pending.

>>> check()          # nothing pending: returns None
>>> Interrupted(15).status
143
"""
from __future__ import annotations

import signal

from rmfac.errors import Interrupted

__all__ = ["install", "check"]

_pending = None          # the number of the signal received, once one has been




def _handler(signum, frame):
    global _pending
    _pending = signum
    raise Interrupted(signum)


def install():
    """Route SIGINT and SIGTERM to :class:`Interrupted` (call from the main thread)."""
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _handler)


def check():
    """Raise :class:`Interrupted` if a signal has arrived (even one whose first exception was swallowed)."""
    if _pending is not None:
        raise Interrupted(_pending)
