"""The ``rmfac`` command line.

    rmfac simulate FILE.toml --out RESULT.npz [--steps T] [--engine batch|control]
    rmfac reproduce --out DIR [--steps T] [--engine batch|control]
    rmfac plot RESULT.npz --out DIR [--dpi D] [--title TEXT]
    rmfac montecarlo FILE.toml --seeds S --out MC.csv [--steps T] [--mean-on L] [--mean-off L] [--fdi-phase]
                     [--resume]

Bad input exits with status 2 and one line ``rmfac: error: ...`` naming the
file and key; no output file is created or left half-written. Ctrl-C ends any
command with the one line ``rmfac: interrupted`` and status 130, leaving no
partial output (every file is written to a temporary name and renamed into
place once complete, :mod:`rmfac.files`).

Building the parser imports nothing heavy (no numba, python-control, cvxpy,
scipy, matplotlib, nor the analysis modules): each subcommand's handler
imports what it needs, so ``rmfac --help`` and ``rmfac COMMAND --help`` are quick.
Every option's help ends with its default:

>>> p = _Parser(prog="demo")
>>> _ = p.add_argument("--count", type=int, default=3, help="a count")
>>> "a count (default: 3)" in p.format_help()
True
"""
from __future__ import annotations

import argparse
import os
import re
import sys
import time
import warnings

from rmfac.files import check_out_file, check_out_folder  # a light module (os, tempfile): the parser stays quick
from rmfac.interrupt import check as check_interrupt

__all__ = ["add_steps", "add_scheduler", "add_resume", "checkpoint_path", "progress_bar", "one_line_warnings",
           "keeping_checkpoint", "load", "fail", "status_after", "main"]


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's help ends with ``(default: ...)``, unless the help already says what the
    default is (it mentions "default") or the option is required; ``none`` for a default of None."""

    @staticmethod
    def _default_text(action):
        return " (default: none)" if action.default is None else " (default: %(default)s)"

    def _get_help_string(self, action):
        text = action.help or ""
        if (not action.option_strings or action.required or action.default is argparse.SUPPRESS
                or "%(default)" in text or re.search(r"\bdefault\b", text)):
            return text
        return text + self._default_text(action)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser with :class:`_HelpFormatter`; the subparsers (also the plugins') are of this class too."""

    def __init__(self, *args, formatter_class=_HelpFormatter, **kwargs):
        super().__init__(*args, formatter_class=formatter_class, **kwargs)


def _parser():
    p = _Parser(prog="rmfac", description=(
        "Attack-resilient model-free adaptive control (MFAC) for nonlinear multi-agent systems: "
        "simulate scenario files and reproduce the paper's figures."))
    from rmfac import __version__

    p.add_argument("--version", action="version", version=f"rmfac {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    s = sub.add_parser("simulate", help="run one scenario file and write the result (.npz)",
                       description="Run a scenario TOML file (the scenario-file reference: docs/scenario.rst in the "
                                   "repository) and write the result file with the arrays of docs/results.rst "
                                   "and a JSON meta entry.")
    s.add_argument("file", metavar="FILE.toml", help="scenario file")
    s.add_argument("--out", required=True, metavar="RESULT.npz", help="result file to write (.npz)")
    add_steps(s)
    s.add_argument("--engine", choices=("batch", "control"), default="batch",
                   help="batch: the compiled kernel loop (default); control: the python-control closed loop "
                        "(the same numbers to 1e-12, slower)")
    r = sub.add_parser("reproduce", help="both paper scenarios x three schemes, clean and attacked: figures + summary",
                       description="Run the paper's two scenarios under the three schemes, clean and under "
                                   "FDI + DoS; write PNG figures, summary.md and the result files to DIR.")
    r.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    r.add_argument("--steps", type=int, default=1500, metavar="T", help="steps per run (default 1500)")
    r.add_argument("--engine", choices=("batch", "control"), default="batch",
                   help="engine (default batch; control gives the same numbers, slower)")
    pl = sub.add_parser("plot", help="the figures of a result file (.npz) as PNG files",
                        description="Draw the figures of a result file written by `rmfac simulate` (or "
                                    "Result.save): outputs, neighbourhood errors, attack signals (DoS flags and the "
                                    "injected FDI) and, for the resilient scheme, the observer errors; DoS intervals "
                                    "are shaded, agents numbered 1..N. Writes DIR/{outputs,errors,attacks,"
                                    "estimation}.png.")
    pl.add_argument("file", metavar="RESULT.npz", help="result file (.npz) to draw")
    pl.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing; its parent must "
                                                                "exist)")
    pl.add_argument("--dpi", type=int, default=110, help="resolution of the PNG files, dots per inch")
    pl.add_argument("--title", default=None,
                    help="title of the figures (default: the scenario file's name and the scheme)")
    mc = sub.add_parser("montecarlo", help="S runs with random DoS schedules (seeded): distribution of the tail error",
                        description="Run a scenario S times with seeded random aperiodic DoS schedules (and "
                                    "optionally random phases of the paper's FDI) on the batched engine; write one "
                                    "CSV row of metrics per run and print the distribution of the tail error "
                                    "(the paper's mean notion E||xi||).")
    mc.add_argument("file", metavar="FILE.toml", help="scenario file")
    mc.add_argument("--seeds", type=int, required=True, metavar="S", help="number of runs (seeds seed0 .. seed0+S-1)")
    mc.add_argument("--out", required=True, metavar="MC.csv", help="CSV file to write (.csv)")
    add_steps(mc)
    mc.add_argument("--seed0", type=int, default=0, help="first seed (default 0)")
    mc.add_argument("--mean-on", type=float, default=20.0, help="mean jammed run length in steps (default 20)")
    mc.add_argument("--mean-off", type=float, default=150.0, help="mean received run length in steps (default 150)")
    mc.add_argument("--fdi-phase", action="store_true", help="also draw a random phase of the paper's FDI per run")
    add_resume(mc, "Monte Carlo", "MC.csv")
    for register in _plugins():
        HANDLERS.update(register(sub))
    return p


HANDLERS = {}


def add_steps(parser):
    """The ``--steps`` option of a command that reads a scenario file."""
    parser.add_argument("--steps", type=int, default=None, metavar="T",
                        help="run T steps instead of the file's `steps` (default: the file's)")


def add_scheduler(parser):
    """The ``--scheduler`` option of a command that takes ``--workers`` (the executor:
    :func:`rmfac.cli.workers.open_executor`)."""
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="run on the dask.distributed cluster whose scheduler is at ADDRESS (tcp://HOST:PORT, "
                             "as printed by `dask scheduler`; needs the 'distributed' extra) instead of --workers "
                             "processes (default: none)")


def add_resume(parser, what, out):
    """The ``--resume`` option of a command whose work is checkpointed beside its output ``out``."""
    parser.add_argument("--resume", action="store_true",
                        help=f"continue an interrupted {what} from {out}.checkpoint (the same command and files; "
                             f"default: start afresh, refused while a checkpoint exists)")


def checkpoint_path(out):
    """The checkpoint folder of the output ``out``: beside it, ``OUT.checkpoint``."""
    return os.path.abspath(out) + ".checkpoint"


class progress_bar:
    """The progress bar of a command (tqdm on stderr), drawn from the first call ``bar(done, total)``,
    so that an error found before the work starts is the only line printed. Every call first raises
    a pending interruption (:func:`rmfac.interrupt.check`).

    Parameters
    ----------
    total : int
        The amount of work.
    unit, desc : str
        tqdm's unit and label.
    enabled : bool
        Draw the bar (default True); without, calls only check for an interruption.

    Examples
    --------
    >>> with progress_bar(3, "run", "demo", enabled=False) as bar:
    ...     bar(1, 3)
    """

    def __init__(self, total, unit, desc, enabled=True):
        self.total, self.unit, self.desc, self.enabled = total, unit, desc, enabled
        self._bar = None

    def __call__(self, done, total=None):
        check_interrupt()
        if not self.enabled:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, unit=self.unit, file=sys.stderr, desc=self.desc, mininterval=0.5)
        self._bar.update(max(0, done - self._bar.n))

    def close(self):
        if self._bar is not None:
            self._bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class one_line_warnings:
    """Print the warnings of a block as one line each, ``rmfac: warning: ...`` on stderr (each
    distinct one once), instead of Python's two lines with a source path: the RuntimeWarning of a
    diverging run, a scenario's GainRangeWarning.

    Examples
    --------
    >>> import contextlib, io, warnings
    >>> err = io.StringIO()
    >>> with contextlib.redirect_stderr(err), one_line_warnings():
    ...     warnings.warn("the run diverged at step k = 3", RuntimeWarning)
    >>> err.getvalue()
    'rmfac: warning: the run diverged at step k = 3\\n'
    """

    def __enter__(self):
        self._cm = warnings.catch_warnings(record=True)
        self._caught = self._cm.__enter__()
        warnings.simplefilter("always", RuntimeWarning)
        return self

    def __exit__(self, *exc):
        self._cm.__exit__(*exc)
        for message in dict.fromkeys(str(w.message) for w in self._caught):
            print(f"rmfac: warning: {message}", file=sys.stderr)
        return False


class keeping_checkpoint:
    """A context manager around a checkpointed run and the writing of its output: an interruption
    says where the work is kept and how to continue (then goes on as an interruption); :meth:`done`,
    once the output is written, removes the checkpoint.

    Examples
    --------
    >>> import os, tempfile
    >>> path = tempfile.mkdtemp()
    >>> with keeping_checkpoint("demo", path) as keep:
    ...     keep.done()
    >>> os.path.exists(path)
    False
    """

    def __init__(self, what, path):
        self.what, self.path = what, path

    def done(self):
        """The output is written: the checkpoint is no longer needed."""
        import shutil

        shutil.rmtree(self.path, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is not None and issubclass(kind, KeyboardInterrupt) and os.path.isdir(self.path) and exc is not None:
            # said on the one line of the interruption (main)
            exc.rmfac_note = (f"{self.what}: the completed chunks are saved in {self.path}; the same command "
                              "with --resume continues")
        return False


def load(args):
    """(scenario, None) from ``args.file`` (with ``args.steps``), or (None, the error message)."""
    from rmfac.errors import ScenarioError
    from rmfac.model.scenario import load_scenario

    steps = getattr(args, "steps", None)
    if steps is not None and steps < 1:
        return None, f"--steps {steps}: expected a positive number of steps"
    try:
        # --steps applies before the sizes are checked: a file too long to run can be run shorter
        sc = load_scenario(args.file, steps=steps)
    except ScenarioError as e:
        return None, (f"--steps {steps}: " if steps is not None and "steps" in str(e) else "") + str(e)
    return sc, None


def _plugins():
    """Subcommands contributed by other packages (entry point group ``rmfac.commands``;
    the ``analysis`` package adds ``certify``): each entry point is a function that
    adds its subparsers and returns {command: handler}. rmfac itself never imports them."""
    from importlib.metadata import entry_points

    return [ep.load() for ep in entry_points(group="rmfac.commands")]


def fail(msg):
    """Print one error line and return the exit status for bad input (2)."""
    print(f"rmfac: error: {msg}", file=sys.stderr)
    return 2


def option_error(option, value, lo=None, hi=None, lo_open=False, hi_open=False, what=None, finite=True):
    """The one line refusing a parsed option value outside its bounds (None when it lies inside): the
    predicates and interval text of :mod:`rmfac._checks`, in the command line's form.

    Parameters
    ----------
    option : str
        The option as typed (``--steps``).
    value : int or float
        Its value as argparse parsed it.
    lo, hi : float, optional
        The bounds (None: unbounded).
    lo_open, hi_open : bool
        Whether a bound is excluded.
    what : str, optional
        What the message says was expected (default the bounds in words).
    finite : bool
        Refuse inf and nan (default).

    Returns
    -------
    str or None

    Examples
    --------
    >>> option_error("--margin", 1.0, 0, 1, hi_open=True)
    '--margin 1.0: expected a number in [0, 1)'
    >>> option_error("--steps", 10, 1) is None
    True
    """
    from rmfac._checks import in_interval, is_finite, number_text

    if (finite and not is_finite(value)) or value != value or not in_interval(value, lo, hi, lo_open, hi_open):
        return f"{option} {value}: expected {what or number_text(lo, hi, lo_open, hi_open)}"
    return None




class status_after:
    """A context manager that prints ``message`` on stderr if its block is still running after
    ``seconds`` (so that nothing runs silently for long), and nothing otherwise.

    Examples
    --------
    >>> import time
    >>> with status_after(10.0, "never printed"):
    ...     time.sleep(0.01)
    """

    def __init__(self, seconds, message, enabled=True):
        import threading

        self._timer = threading.Timer(seconds, lambda: print(message, file=sys.stderr, flush=True))
        self._timer.daemon = True
        self.enabled = enabled

    def __enter__(self):
        if self.enabled:
            self._timer.start()
        return self

    def __exit__(self, *exc):
        self._timer.cancel()
        return False


def _simulate(args):
    from rmfac.sim.engines import simulate

    out = os.path.abspath(args.out)
    bad = check_out_file(args.out, (".npz",))
    if bad:
        return fail(bad)
    with one_line_warnings():
        sc, bad = load(args)
    if bad:
        return fail(bad)
    from rmfac.errors import ScenarioError
    from rmfac.memory import check_simulate, result_file_bytes

    try:
        check_simulate(sc, args.engine)            # the trajectories must fit in memory
    except ScenarioError as e:
        return fail(f"{args.file}: {e}")
    bad = check_out_file(args.out, (".npz",), size=result_file_bytes(sc))   # and the file on the disk
    if bad:
        return fail(bad)
    t = time.perf_counter()
    with one_line_warnings(), \
            progress_bar(sc.steps, "step", "simulate", enabled=args.engine == "control") as progress, \
            status_after(2.0, f"simulate: running {sc.steps} steps x {sc.graph.n_agents} agents (batch engine)",
                         enabled=args.engine != "control"):
        res = simulate(sc, engine=args.engine, progress=progress)
    res.save(out)
    m = res.metrics
    print(f"{args.file}: {sc.controller.scheme}, {sc.steps} steps, engine {args.engine}, "
          f"{time.perf_counter() - t:.2f} s -> {args.out}")
    from rmfac.defaults import SETTLING_TOL

    settle = m["settling_step"]
    if settle is None:
        settle = f"- (never stays <= {SETTLING_TOL} to the end)"
    print(f"  tail max ||xi|| = {m['tail_max_xi']:.4g}, tail RMS tracking = {m['tail_rms_tracking']:.4g}")
    print(f"  settling step = {settle}, diverged at = {'-' if m['diverged_at'] is None else m['diverged_at']}")
    return 0


def _reproduce(args):
    from rmfac.cli.reproduce import reproduce, stderr_log

    bad = option_error("--steps", args.steps, 1, what="a positive number of steps")
    if bad:
        return fail(bad)
    from rmfac.cli.reproduce import kept_runs
    from rmfac.errors import LimitError
    from rmfac.memory import check_reproduce

    try:
        need = check_reproduce(args.steps, kept_runs())
    except LimitError as e:
        return fail(str(e))
    bad = check_out_folder(args.out, size=need)        # the 12 result files are about the runs' size
    if bad:
        return fail(bad)
    written = reproduce(args.out, steps=args.steps, engine=args.engine, log=stderr_log)
    summary = os.path.join(args.out, "summary.md")
    print(f"wrote {len(written)} files to {args.out} (summary: {summary})")
    import textwrap

    from rmfac.cli.reproduce import findings

    with open(summary, encoding="utf-8") as fh:
        for line in findings(fh.read()):
            print(textwrap.fill(line, width=100, subsequent_indent="  ", break_on_hyphens=False))
    return 0


def _plot(args):
    import zipfile

    if not os.path.isfile(args.file):
        return fail(f"{args.file}: no such file" if not os.path.exists(args.file) else f"{args.file}: not a file")
    out = os.path.abspath(args.out)
    bad = check_out_folder(args.out)
    if bad:
        return fail(bad)
    bad = option_error("--dpi", args.dpi, 10, 1200, what="a resolution between 10 and 1200 dots per inch")
    if bad:
        return fail(bad)
    from rmfac.plot.figures import missing_parts, save_figures
    from rmfac.sim.result import Result

    bad = f"{args.file}: not a result file written by rmfac simulate"
    if not zipfile.is_zipfile(args.file):
        return fail(f"{bad} (not an .npz archive)")
    try:
        res = Result.load(args.file)
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
        why = (str(e).strip().splitlines() or [type(e).__name__])[0]
        return fail(f"{bad} ({why})")
    missing = missing_parts(res)
    if missing:
        return fail(f"{bad} (no {', '.join(missing)})")
    with status_after(2.0, "plot: drawing the figures"):
        paths = save_figures(res.plot(title=args.title), out, dpi=args.dpi)
    for path in paths:
        print(path)
    return 0


def _montecarlo(args):
    from rmfac._checks import counted
    from rmfac.checkpoint import presence_error
    from rmfac.sim.montecarlo import montecarlo

    bad = option_error("--seeds", args.seeds, 1, what="a positive number of runs")
    if bad:
        return fail(bad)
    bad = (check_out_file(args.out, (".csv",), size=args.seeds * 800)     # the CSV and the checkpoint
           or presence_error(checkpoint_path(args.out), args.resume))
    if bad:
        return fail(bad)
    for name, v in (("--mean-on", args.mean_on), ("--mean-off", args.mean_off)):
        bad = option_error(name, v, 1, what="a mean run length >= 1 step")
        if bad:
            return fail(bad)
    sc, bad = load(args)
    if bad:
        return fail(bad)
    from rmfac.errors import CheckpointError

    checkpoint = checkpoint_path(args.out)          # work saved as it completes, beside the output
    t = time.perf_counter()
    with keeping_checkpoint("montecarlo", checkpoint) as keep:
        with progress_bar(args.seeds, "run", "montecarlo") as progress:
            try:
                mc = montecarlo(sc, args.seeds, seed=args.seed0, mean_on=args.mean_on, mean_off=args.mean_off,
                                fdi_phase=args.fdi_phase, progress=progress, checkpoint=checkpoint,
                                resume=args.resume)
            except CheckpointError as e:
                return fail(str(e))
            except ValueError as e:
                return fail(f"{args.file}: {e}")
        mc.save_csv(args.out)
        keep.done()
    print(f"{args.file}: {sc.controller.scheme}, {sc.steps} steps, {counted(args.seeds, 'run')} in "
          f"{time.perf_counter() - t:.2f} s -> {args.out}")
    print(mc.report())
    return 0


def main(argv=None):
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    handlers = {"simulate": _simulate, "reproduce": _reproduce, "plot": _plot, "montecarlo": _montecarlo, **HANDLERS}
    from rmfac import jitcache
    from rmfac.interrupt import install

    install()
    try:      # from here on, an interrupt is the one line below (also during the cache check)
        if args.command != "plot" and jitcache.cold():
            print("rmfac: first use of these sources: compiling the engine (under a minute, once; cached afterwards)",
                  file=sys.stderr, flush=True)
        status = handlers[args.command](args)
        check_interrupt()
        return status
    except KeyboardInterrupt as e:
        # the writers leave no partial output (rmfac.files); 128 + signal number, as a shell reports it
        note = getattr(e, "rmfac_note", None)
        print("rmfac: interrupted" + (f" ({note})" if note else ""), file=sys.stderr)
        return getattr(e, "status", 130)
    except OSError as e:
        # a failure of the system after the work (disk full, a folder removed meanwhile): one line, status 1;
        # the writers left no partial file
        where = f"{e.filename}: " if e.filename else ""
        print(f"rmfac: error: {where}{e.strerror or e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
