"""The ``rmfac`` console script.

Ctrl-C (or SIGTERM) during the first tenth of a second, while :mod:`rmfac.cli.commands` and its imports load,
would end in a ``KeyboardInterrupt`` traceback: :func:`run` first installs a handler that prints the
one line ``rmfac: interrupted`` and exits at once with 128 + the signal number (nothing has been
written yet), then hands over to :func:`rmfac.cli.commands.main`, which installs the handler of the commands
(:func:`rmfac.interrupt.install`).
"""
import os
import signal

__all__ = ["run"]


def _stop_now(signum, frame):
    os.write(2, b"rmfac: interrupted\n")
    os._exit(128 + signum)


def run(argv=None):
    """Run the ``rmfac`` command with ``argv`` (default: ``sys.argv[1:]``); returns its exit status."""
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _stop_now)
    from rmfac.cli.commands import main

    return main(argv)
