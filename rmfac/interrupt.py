"""Stopping a command on Ctrl-C (SIGINT) or SIGTERM: one line, exit status 128 + signal, no partial output.

:func:`install` (called by the ``rmfac`` command, never on import) makes both signals raise
:class:`Interrupted`, a :class:`KeyboardInterrupt`. Some code swallows an exception raised inside it
(for example a C callback during numba's compilation prints "Exception ignored" and goes on), so the
handler also records the signal: :func:`check`, called by progress callbacks and by
:func:`rmfac.files.write_atomic` before a file is put in place, raises again while one is pending.

>>> check()          # nothing pending: returns None
>>> Interrupted(15).status
143
"""
from __future__ import annotations

import signal

__all__ = ["Interrupted", "install", "check"]

_pending = None          # the number of the signal received, once one has been


class Interrupted(KeyboardInterrupt):
    """Raised on SIGINT or SIGTERM once :func:`install` has run; ``status`` is the exit status a
    shell reports for that signal (130 for SIGINT, 143 for SIGTERM)."""

    def __init__(self, signum=signal.SIGINT):
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def status(self):
        return 128 + self.signum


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
