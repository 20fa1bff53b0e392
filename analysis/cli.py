"""``rmfac certify``, ``sweep``, ``report``, ``attack`` and ``design``: registered as subcommands of the ``rmfac``
command line through the entry point group ``rmfac.commands`` (rmfac never imports analysis)."""
from __future__ import annotations

import json
import os
import sys
import time

from rmfac.interrupt import check as check_interrupt

__all__ = ["register"]



def register(sub):
    from rmfac.cli.commands import add_resume, add_scheduler, add_steps

    c = sub.add_parser("certify", help="simulate a scenario and certify its gains (contraction checks, SDP, DoS)",
                       description="Simulate a scenario, run the formal analysis (gamma_i(k) Gershgorin and "
                                   "spectral checks, PPJM contraction, observer error map and gain box SDP, "
                                   "eta-mu region, DoS assumptions, graph, bound estimate), print a per-agent "
                                   "table and write the certificate as JSON.")
    c.add_argument("file", metavar="FILE.toml", help="scenario file")
    c.add_argument("--out", metavar="CERT.json", help="certificate file to write (JSON; default: none, the table only)")
    c.add_argument("--margin", type=float, default=0.01, help="contraction margin c (default 0.01)")
    c.add_argument("--window", type=int, default=10, help="PPJM window W for persistent excitation (default 10)")
    c.add_argument("--tau-d", type=float, default=100.0, help="DoS frequency parameter tau_D in steps (default 100)")
    c.add_argument("--t-a", type=float, default=10.0, help="DoS duration parameter T_a in steps (default 10)")
    c.add_argument("--engine", choices=("batch", "control"), default="batch", help="simulation engine")
    add_steps(c)
    c.add_argument("--strict", action="store_true",
                   help="exit with status 1 unless the verdict is \"certified\" (default: status 0 either way)")
    w = sub.add_parser("sweep", help="bound-versus-gain sweep over a grid of gains (batched engine) -> CSV + JSON",
                       description="Run a scenario over a grid of gains (1-D, 2-D or more; the Cartesian product) "
                                   "on the batched engine, optionally averaged over S random DoS seeds; write one CSV "
                                   "row per grid point (gains, the sweep checks and their margins, theoretical bound "
                                   "estimate, measured ultimate bound, tracking error, settling step, diverged) and a "
                                   "JSON file with the same data and the settings. A point that passes the sweep "
                                   "checks is not certified: run `rmfac certify` on it for the full certificate.")
    w.add_argument("file", metavar="FILE.toml", help="scenario file")
    w.add_argument("--grid", action="append", required=True, metavar="NAME=START:STOP:COUNT|NAME=v1,v2,...",
                   help="a gain to sweep (eta, rho, lambda, mu, l1..l8); repeat for a 2-D grid")
    w.add_argument("--seeds", type=int, default=0, help="random DoS seeds per point (default 0: the file's DoS)")
    w.add_argument("--margin", type=float, default=0.01, help="contraction margin c of the sweep checks")
    w.add_argument("--mean-on", type=float, default=20.0, help="mean jammed run length of the random DoS")
    w.add_argument("--mean-off", type=float, default=150.0, help="mean received run length of the random DoS")
    w.add_argument("--workers", type=int, default=0, help="processes (default 0: this process only)")
    add_scheduler(w)
    w.add_argument("--out", required=True, metavar="SWEEP.csv", help="CSV file to write (.csv; SWEEP.json beside it)")
    add_resume(w, "sweep", "SWEEP.csv")
    add_steps(w)
    r = sub.add_parser("report", help="HTML + Markdown report of a sweep (figures, best points, certificate)",
                       description="Make DIR/index.html (offline, PNG figures beside it) and DIR/report.md from a "
                                   "sweep CSV (and the JSON beside it).")
    r.add_argument("file", metavar="SWEEP.csv", help="sweep file written by rmfac sweep")
    r.add_argument("--out", required=True, metavar="DIR", help="output folder")
    from rmfac.analysis.attack.cli import register as register_attack
    from rmfac.analysis.robust.cli import register as register_design

    return {"certify": _certify, "sweep": _sweep, "report": _report, **register_attack(sub), **register_design(sub)}


def _sweep(args):
    import functools

    from rmfac.analysis.sweeps import (
        CHECKS,
        SWEEP_PASS,
        SWEEP_PASS_NAME,
        applicable_checks,
        parse_grid,
        sweep,
        validate_grid,
    )

    from rmfac._checks import counted
    from rmfac.checkpoint import presence_error
    from rmfac.cli.commands import checkpoint_path, fail, load, option_error
    from rmfac.cli.workers import run_checkpointed
    from rmfac.files import check_out_file

    try:
        grid = {}
        for spec in args.grid:
            name, values = parse_grid(spec)
            if name in grid:
                return fail(f"--grid {name}: given twice")
            grid[name] = values
        grid = validate_grid(grid)
    except ValueError as e:
        return fail(str(e))
    bad = (option_error("--seeds", args.seeds, 0) or option_error("--margin", args.margin, 0, 1, hi_open=True,
                                                                  what="a margin in [0, 1)")
           or option_error("--workers", args.workers, 0))
    if bad:
        return fail(bad)
    P = 1
    for v in grid.values():
        P *= len(v)
    from rmfac.analysis.sweeps import MAX_GRID_POINTS

    if P > MAX_GRID_POINTS:
        return fail(f"--grid: {P} points ({' x '.join(str(len(v)) for v in grid.values())}), more than "
                    f"{MAX_GRID_POINTS}: sweep fewer values (or split the grid over several sweeps)")
    # room for the CSV and the JSON beside it (about 400 and 600 bytes a point) and the checkpoint
    bad = check_out_file(args.out, (".csv",), size=P * 1500) or presence_error(checkpoint_path(args.out), args.resume)
    if bad:
        return fail(bad)
    sc, bad = load(args)
    if bad:
        return fail(bad)

    # chunks independent of --workers, so that a sweep can be resumed with another count
    work = functools.partial(sweep, sc, grid, seeds=args.seeds, margin=args.margin, dos_mean_on=args.mean_on,
                             dos_mean_off=args.mean_off, scenario_file=os.path.abspath(args.file),
                             points_per_task=max(1, -(-P // 20)))
    t = time.perf_counter()
    status, sw, paths = run_checkpointed("sweep", args.out, work, lambda sw: sw.save(args.out), workers=args.workers,
                                         scheduler=args.scheduler, resume=args.resume, total=P, unit="point",
                                         bad_input=args.file)      # a value the sweep refused: one line
    if status:
        return status
    csv_path, json_path = paths
    best = sw.best()
    print(f"{args.file}: {counted(P, 'grid point')} x {counted(max(args.seeds, 1), 'run')} in "
          f"{time.perf_counter() - t:.1f} s -> "
          f"{csv_path} (+ {os.path.basename(json_path)})")
    import textwrap

    applies = applicable_checks(sc.controller)
    names = ", ".join(CHECKS[k] for k, why in applies.items() if why is None)
    print(textwrap.fill(f"points passing the sweep checks ({names}): "
                        f"{sum(r[SWEEP_PASS] for r in sw.rows)} of {P}; certified means every condition of the "
                        f"proof holds: run `rmfac certify` on a point", width=100, subsequent_indent="  "))
    for k, why in applies.items():
        if why is not None:
            print(textwrap.fill(f"{CHECKS[k]}: does not apply ({why})", width=100, subsequent_indent="  "))
    if best is not None:
        gains = ", ".join(f"{n} = {best[n]:.4g}" for n in grid)
        print(textwrap.fill(f"best point (smallest tail mean ||xi||): {gains}: tail mean ||xi|| = "
                            f"{best['tail_mean_xi']:.4g}, {SWEEP_PASS_NAME}: {'yes' if best[SWEEP_PASS] else 'no'}",
                            width=100, subsequent_indent="  "))
    return 0


def _status(command):
    """The status callback of a command's phases: stop on a pending Ctrl-C, then print ``command: message``
    on stderr (one line per phase that may take seconds)."""
    def status(message):
        check_interrupt()
        print(f"{command}: {message}", file=sys.stderr, flush=True)

    return status


#: the per-agent phases of certify draw progress bars above this many agents (below, they take seconds)
PHASE_BARS_AGENTS = 50


class _phase_bars:
    """The ``progress(phase, done, total)`` callback of :func:`rmfac.analysis.certify`: stop on a pending
    Ctrl-C / SIGTERM at every call (between agents), and, when enabled, one progress bar per phase
    (``certify: gamma``, ...) on stderr."""

    def __init__(self, command, enabled=True):
        self.command, self.enabled = command, enabled
        self._phase, self._bar = None, None
        self._status = _status(command)

    def __call__(self, phase, done, total):
        check_interrupt()
        if not self.enabled:
            return
        if total is None:                 # a phase in one piece: a status line
            self.close()
            self._phase = phase
            self._status(phase)
            return
        if phase != self._phase:
            self.close()
            from rmfac.cli.commands import progress_bar

            self._phase, self._bar = phase, progress_bar(total, "agent", f"{self.command}: {phase}")
        self._bar(done, total)

    def close(self):
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _report(args):
    from rmfac.analysis.report.sweep import report_command

    return report_command(args, progress=_status("report"))


def _certify(args):
    from rmfac.analysis.certificates import certify
    from rmfac.analysis.verdicts import CERTIFIED

    from rmfac.cli.commands import fail, load, one_line_warnings, option_error, progress_bar
    from rmfac.files import check_out_file, write_atomic
    from rmfac.sim.engines import simulate

    if args.out is not None:
        bad = check_out_file(args.out, (".json",))
        if bad:
            return fail(bad)
    bad = (option_error("--margin", args.margin, 0, 1, hi_open=True, what="a margin in [0, 1)")
           or option_error("--window", args.window, 1, what="a positive window length")
           or option_error("--tau-d", args.tau_d, 0, lo_open=True, what="a positive number of steps", finite=False)
           or option_error("--t-a", args.t_a, 0, lo_open=True, what="a positive number of steps", finite=False))
    if bad:
        return fail(bad)
    with one_line_warnings():
        sc, bad = load(args)
    if bad:
        return fail(bad)
    if sc.controller.scheme != "resilient":
        return fail(f"{args.file}: controller.scheme = {sc.controller.scheme!r}: certify checks the proof of the "
                    "resilient scheme (its observers); the baselines have none to check")
    t = time.perf_counter()
    status = _status("certify")
    status(f"simulating {sc.steps} steps ({args.engine} engine)")
    with one_line_warnings(), \
            progress_bar(sc.steps, "step", "certify: simulate", enabled=args.engine == "control") as progress:
        res = simulate(sc, engine=args.engine, progress=progress)
    status("checking the conditions (gamma, PPJM, eta-mu region, observer map and gain box SDP, DoS, bound)")
    from rmfac.analysis.errors import AnalysisError

    try:
        with _phase_bars("certify", enabled=sc.graph.n_agents > PHASE_BARS_AGENTS) as phases:
            cert = certify(res, margin=args.margin, window=args.window, tau_d=args.tau_d, t_a=args.t_a,
                           progress=phases)
    except AnalysisError as e:               # a solver crash: one line, no traceback, no file
        print(f"rmfac: error: {args.file}: certify: {e}", file=sys.stderr)
        return 1
    check_interrupt()
    print(cert.table())
    print(f"({time.perf_counter() - t:.1f} s)", file=sys.stderr)
    if args.out is not None:
        status(f"writing {args.out}")
        write_atomic(args.out, json.dumps(cert.to_json(), indent=2) + "\n")
        print(f"certificate written to {os.path.abspath(args.out)}")
    return 1 if args.strict and cert.verdict != CERTIFIED else 0
