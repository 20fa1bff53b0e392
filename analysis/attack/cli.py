"""``rmfac attack``: the worst-case attack within a budget, as a subcommand of the ``rmfac`` command line
(registered by :func:`rmfac.analysis.cli.register` through the entry point group ``rmfac.commands``).

    rmfac attack FILE.toml --out DIR [--tau-d X --t-a Y --kappa K --xi0 Z | --budget-of-scenario]
                 [--fdi-bound A] [--fdi-rate R] [--max-intervals M] [--objective NAME] [--evaluations E]
                 [--optimizer cmaes|random] [--seed S] [--schemes all|resilient,mfac,...]
                 [--robustness 0:1:5] [--robustness-vary fdi_scale|dos_scale|fdi_amplitude]
                 [--no-baseline] [--workers W | --scheduler ADDRESS] [--resume]

The budget is either the scenario's own attack (``--budget-of-scenario``, also the default when no
budget option is given: kappa and Xi0 the smallest constants of its DoS for ``--tau-d`` / ``--t-a``,
default 100 / 10, a the largest |delta_c(k)| of its FDI; ``--fdi-bound``, ``--fdi-rate`` and
``--max-intervals`` then override parts of it) or explicit: ``--kappa`` (with ``--tau-d``, default
inf) and / or ``--xi0`` (with ``--t-a``, default inf) bound the DoS of every channel,
``--max-intervals`` the number of jammed intervals, ``--fdi-bound`` and ``--fdi-rate`` the FDI of
every agent. Every option is checked before any work; a bad one exits with status 2 and one line
``rmfac: error: --OPTION VALUE: expected ...``, and nothing is written.
"""
from __future__ import annotations

import math
import os
import sys
import time
import warnings

from rmfac.analysis.errors import BadOption

from rmfac._checks import check_count, check_real, component_numbers, number_text

__all__ = ["register", "attack_command", "prepare", "parse_sizes", "DEFAULT_EVALUATIONS", "add_budget_options",
           "add_scenario_options", "add_run_options", "budget_of_options", "integer_option", "number_option",
           "objective_option", "out_folder", "check_budget_options", "run_command", "say"]

DEFAULT_EVALUATIONS = 5000


def register(sub):
    """Add the ``attack`` subparser to ``sub``; returns {"attack": handler}."""
    a = sub.add_parser(
        "attack", help="worst-case DoS + FDI attack within a budget (CMA-ES / random search) -> folder + report",
        description="Search the attacks allowed by a budget (DoS frequency and duration bounds, FDI amplitude "
                    "and rate bounds) for the one that maximises a metric of a scenario (batched engine), "
                    "compare it with the scenario's own attack, random search, a constant-bias baseline and "
                    "the other schemes, and write DIR/worst.toml (replayable with rmfac simulate), "
                    "DIR/history.csv, DIR/result.json, DIR/index.html and DIR/report.md with PNG figures.")
    add_scenario_options(a)
    s = a.add_argument_group("search")
    s.add_argument("--objective", metavar="NAME", default="tail_max_xi",
                   help="metric to maximise (default tail_max_xi; any of rmfac.sim.batch.METRICS or psi1, varpi, "
                        "bound_estimate)")
    s.add_argument("--evaluations", metavar="E", default=str(DEFAULT_EVALUATIONS),
                   help=f"candidate attacks per search (default {DEFAULT_EVALUATIONS}): each scheme's search, the "
                        "random search beside CMA-ES and each robustness point is one search; the plan and its total "
                        "are printed before the work starts")
    s.add_argument("--optimizer", metavar="cmaes|random", default="cmaes",
                   help="CMA-ES (default; random search with the same evaluations runs beside it) or random search")
    s.add_argument("--seed", metavar="S", default="0", help="seed of every search (default 0)")
    s.add_argument("--schemes", metavar="all|NAME,...", default="all",
                   help="schemes searched with the same budget (default all: resilient, dos-compensation, mfac; "
                        "the scenario's own scheme is always searched)")
    s.add_argument("--robustness", metavar="START:STOP:COUNT|v1,v2,...",
                   help="budget sizes of a robustness curve (worst value vs budget size, per scheme), e.g. 0:1:5")
    s.add_argument("--robustness-vary", metavar="HOW", default="fdi_scale",
                   help="how a size changes the budget: fdi_scale (a x size, default), dos_scale (kappa and Xi0 x "
                        "size) or fdi_amplitude (a = size)")
    s.add_argument("--no-baseline", action="store_true",
                   help="skip the constant-bias baseline (every sign pattern at full amplitude, computed when there "
                        "are at most 4096 patterns)")
    add_run_options(s, "attack study")
    return {"attack": attack_command}


def add_scenario_options(parser):
    """Add the arguments that ``rmfac attack`` and ``rmfac design`` begin with to ``parser``: the scenario
    file, ``--out DIR``, ``--steps`` and the budget options (:func:`add_budget_options`)."""
    from rmfac.cli.commands import add_steps

    parser.add_argument("file", metavar="FILE.toml", help="scenario file")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (created; files in it replaced)")
    add_steps(parser)
    add_budget_options(parser)


def add_run_options(group, what):
    """Add the options of ``rmfac attack`` and ``rmfac design`` that say where the work runs to ``group``:
    ``--workers``, ``--scheduler`` and ``--resume`` (of the ``what`` in DIR.checkpoint)."""
    from rmfac.cli.commands import add_resume, add_scheduler

    group.add_argument("--workers", metavar="W", default="0", help="processes (default 0: this process only)")
    add_scheduler(group)
    add_resume(group, what, "DIR")


def add_budget_options(parser):
    """Add the budget options of ``rmfac attack`` (also those of ``rmfac design``) to ``parser``."""
    b = parser.add_argument_group("budget")
    b.add_argument("--budget-of-scenario", action="store_true",
                   help="the budget of the scenario's own attack (the default without --kappa, --xi0, --fdi-bound, "
                        "--fdi-rate, --max-intervals)")
    b.add_argument("--tau-d", metavar="X", help="DoS frequency parameter tau_D in steps (> 0 or inf): onsets "
                                                "n(k0, k) <= kappa + (k - k0)/tau_D (default 100 with "
                                                "--budget-of-scenario, inf with --kappa)")
    b.add_argument("--t-a", metavar="Y", help="DoS duration parameter T_a in steps (> 0 or inf): jammed steps "
                                              "Xi(k0, k) <= Xi0 + (k - k0)/T_a (default 10 with "
                                              "--budget-of-scenario, inf with --xi0)")
    b.add_argument("--kappa", metavar="K", help="DoS frequency constant kappa >= 0 (explicit budget)")
    b.add_argument("--xi0", metavar="Z", help="DoS duration constant Xi0 >= 0 in steps (explicit budget)")
    b.add_argument("--max-intervals", metavar="M", help="at most M jammed intervals per channel (integer >= 0)")
    b.add_argument("--fdi-bound", metavar="A", help="FDI amplitude bound |delta_c(k)| <= a_c: one number >= 0 or "
                                                    "one per component, comma-separated (default 0: no FDI, "
                                                    "unless --budget-of-scenario)")
    b.add_argument("--fdi-rate", metavar="R", help="FDI rate bound |delta_c(k) - delta_c(k-1)| <= r_c (one number "
                                                   "or one per component; default none)")


# ============================================================================ parsing

def _parsed(text, kind=float):
    """``text`` as a number of ``kind``, or the text itself (which the checks of rmfac._checks refuse)."""
    try:
        return kind(str(text).strip())
    except ValueError:
        return text


def _number(opt, text, lo=0.0, lo_open=False, inf=False):
    try:
        return check_real(_parsed(text), opt, lo, lo_open=lo_open, inf=inf)
    except (TypeError, ValueError):
        raise BadOption(f"{opt} {text}: expected {number_text(lo, None, lo_open, inf=inf)}") from None


def number_option(opt, text, lo=0.0, inf=False):
    """The number of option ``opt`` (at least ``lo``; inf admitted with ``inf``), or BadOption naming it."""
    return _number(opt, text, lo, inf=inf)


def integer_option(opt, text, lo):
    try:
        return check_count(_parsed(text, int), opt, lo)
    except (TypeError, ValueError):
        raise BadOption(f"{opt} {text}: expected an integer >= {lo}") from None


def objective_option(text):
    """The ``--objective`` of ``rmfac attack`` and ``rmfac design`` (a name of
    :data:`rmfac.analysis.attack.evaluate.OBJECTIVES`), or BadOption naming it."""
    from rmfac.analysis.attack.evaluate import OBJECTIVES

    if text not in OBJECTIVES:
        raise BadOption(f"--objective {text}: expected one of {', '.join(OBJECTIVES)}")
    return text


def _per_component(opt, text, n, file):
    vals = [_parsed(p) for p in str(text).split(",")]
    try:
        component_numbers(vals, opt, 0, error=ValueError)
    except (TypeError, ValueError):
        raise BadOption(f"{opt} {text}: expected finite numbers >= 0: one, or one per component, "
                        "comma-separated") from None
    if len(vals) == 1:
        return vals[0]
    if len(vals) != n:
        raise BadOption(f"{opt} {text}: expected one number" + (f" ({file} has one component)" if n == 1 else
                        f" or {n} numbers (one per component of {file})") + f", got {len(vals)}")
    return tuple(vals)


def parse_sizes(text):
    """``START:STOP:COUNT`` (COUNT values, ends included) or ``v1,v2,...`` -> list of floats >= 0.

    Examples
    --------
    >>> parse_sizes("0:1:5")
    [0.0, 0.25, 0.5, 0.75, 1.0]
    >>> parse_sizes("0.5,2")
    [0.5, 2.0]
    """
    import numpy as np

    bad = BadOption(f"--robustness {text}: expected START:STOP:COUNT or v1,v2,... (budget sizes >= 0)")
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3 or not parts[2].strip().isdigit():
                raise bad
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
            if count < 1:
                raise BadOption(f"--robustness {text}: COUNT = {count}, expected at least 1")
            sizes = np.linspace(start, stop, count).tolist() if count > 1 else [start]
        else:
            sizes = [float(v) for v in text.split(",")]
    except ValueError as e:
        if isinstance(e, BadOption):
            raise
        raise bad from None
    if not sizes or not all(math.isfinite(v) and v >= 0 for v in sizes):
        raise bad
    return [float(v) for v in sizes]


def out_folder(out_arg):
    from rmfac.files import check_out_folder

    bad = check_out_folder(out_arg)
    if bad:
        raise BadOption(bad)
    return os.path.abspath(out_arg)


def budget_of_options(args, sc):
    """The AttackBudget of the options (BadOption naming the option) and a description of its origin."""
    import dataclasses

    from rmfac.analysis.attack.budget import AttackBudget, DosBudget

    n, file = sc.n, args.file
    explicit_opts = [o for o, v in (("--kappa", args.kappa), ("--xi0", args.xi0)) if v is not None]
    modifiers = [o for o, v in (("--fdi-bound", args.fdi_bound), ("--fdi-rate", args.fdi_rate),
                                ("--max-intervals", args.max_intervals)) if v is not None]
    amp = None if args.fdi_bound is None else _per_component("--fdi-bound", args.fdi_bound, n, file)
    rate = None if args.fdi_rate is None else _per_component("--fdi-rate", args.fdi_rate, n, file)
    m = None if args.max_intervals is None else integer_option("--max-intervals", args.max_intervals, 0)
    if args.budget_of_scenario or not (explicit_opts or modifiers):
        if explicit_opts:
            opt = explicit_opts[0]
            raise BadOption(f"{opt} {getattr(args, opt[2:].replace('-', '_'))}: cannot be combined with "
                            f"--budget-of-scenario (which takes kappa and Xi0 from the scenario's own DoS)")
        tau_d = 100.0 if args.tau_d is None else _number("--tau-d", args.tau_d, lo_open=True, inf=True)
        t_a = 10.0 if args.t_a is None else _number("--t-a", args.t_a, lo_open=True, inf=True)
        b = AttackBudget.of(sc, tau_d=tau_d, t_a=t_a)
        if amp is not None:
            b = b.replace(fdi_amplitude=amp)
        if rate is not None:
            b = b.replace(fdi_rate=rate)
        if m is not None:
            if not b.dos:
                raise BadOption(f"--max-intervals {args.max_intervals}: the budget has no DoS (the scenario's own "
                                f"attack jams no channel)")
            b = b.replace(dos=tuple(dataclasses.replace(g, max_intervals=m) for g in b.dos))
        mode = (f"of the scenario's own attack (tau_D = {tau_d:g}, T_a = {t_a:g})"
                + (f", with {', '.join(modifiers)} given" if modifiers else ""))
        return b, mode
    kappa = None if args.kappa is None else _number("--kappa", args.kappa)
    xi0 = None if args.xi0 is None else _number("--xi0", args.xi0)
    tau_d = None if args.tau_d is None else _number("--tau-d", args.tau_d, lo_open=True, inf=True)
    t_a = None if args.t_a is None else _number("--t-a", args.t_a, lo_open=True, inf=True)
    if tau_d is not None and kappa is None:
        raise BadOption(f"--tau-d {args.tau_d}: given without --kappa (the DoS frequency bound is kappa + "
                        f"(k - k0)/tau_D); give --kappa, or --budget-of-scenario")
    if t_a is not None and xi0 is None:
        raise BadOption(f"--t-a {args.t_a}: given without --xi0 (the DoS duration bound is Xi0 + (k - k0)/T_a); "
                        f"give --xi0, or --budget-of-scenario")
    if rate is not None and amp is None:
        raise BadOption(f"--fdi-rate {args.fdi_rate}: given without --fdi-bound (the FDI amplitude bound; "
                        f"without it the budget allows no FDI)")
    dos = ()
    if kappa is not None or xi0 is not None or m is not None:
        dos = (DosBudget(kappa=kappa, tau_d=tau_d, xi0=xi0, t_a=t_a, max_intervals=m),)
    b = AttackBudget(dos=dos, fdi_amplitude=0.0 if amp is None else amp, fdi_rate=rate)
    return b, "explicit (" + ", ".join(explicit_opts + modifiers) + ")"


def _schemes(text):
    from rmfac.analysis.attack.baselines import SCHEMES

    if text.strip() == "all":
        return tuple(SCHEMES)
    names = [s.strip() for s in text.split(",")]
    if not names or any(s not in SCHEMES for s in names):
        raise BadOption(f"--schemes {text}: expected all or a comma-separated list of {', '.join(SCHEMES)}")
    return tuple(dict.fromkeys(names))


def check_budget_options(args, out):
    """The checks of ``rmfac attack`` and ``rmfac design`` after their own options: the checkpoint beside
    ``out`` (present only with ``--resume``), the scenario file and the budget options.

    Returns
    -------
    (Scenario, AttackBudget, str)
        The scenario (with ``--steps``), the budget and the words of its origin.

    Raises
    ------
    BadOption
        The one-line message naming the option, its value and what was expected.
    """
    from rmfac.analysis.attack.study import search_dimension

    from rmfac.checkpoint import presence_error
    from rmfac.cli.commands import checkpoint_path

    bad = presence_error(checkpoint_path(out), args.resume)
    if bad:
        raise BadOption(bad)
    if not os.path.isfile(args.file):
        raise BadOption(f"{args.file}: no such file")
    from rmfac.cli.commands import load

    sc, bad = load(args)
    if bad:
        raise BadOption(bad)
    for opt in ("--kappa", "--xi0", "--tau-d", "--t-a"):  # check the numbers even where the mode refuses them
        v = getattr(args, opt[2:].replace("-", "_"))
        if v is not None:
            _number(opt, v, lo_open=opt in ("--tau-d", "--t-a"), inf=opt in ("--tau-d", "--t-a"))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            budget, mode = budget_of_options(args, sc)
    except BadOption:
        raise
    except ValueError as e:
        raise BadOption(f"budget: {e}") from None
    try:
        budget.resolved(sc.n_agents, sc.n)
        dim = search_dimension(sc, budget)
    except ValueError as e:
        raise BadOption(f"budget: {e}") from None
    if dim == 0:
        raise BadOption(f"budget ({mode}): allows no attack on {args.file} (no jammed interval fits its DoS bounds "
                        f"and its FDI bound is 0); expected DoS bounds that allow a jammed interval or --fdi-bound > 0")
    return sc, budget, mode


def prepare(args):
    """Check every option and load the scenario, before any search.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``rmfac attack`` options.

    Returns
    -------
    dict
        ``out``, ``scenario``, ``budget``, ``budget_mode``, ``workers`` and ``settings`` (the
        :class:`~rmfac.analysis.attack.study.StudySettings` of the study).

    Raises
    ------
    BadOption
        The one-line message naming the option, its value and what was expected.
    """
    from rmfac.analysis.attack.search import OPTIMIZERS
    from rmfac.analysis.attack.study import StudySettings
    from rmfac.analysis.report.attack import VARY

    out = out_folder(args.out)
    objective_option(args.objective)
    evaluations = integer_option("--evaluations", args.evaluations, 1)
    if args.optimizer not in OPTIMIZERS:
        raise BadOption(f"--optimizer {args.optimizer}: expected {' or '.join(OPTIMIZERS)}")
    seed = integer_option("--seed", args.seed, 0)
    schemes = _schemes(args.schemes)
    sizes = None if args.robustness is None else parse_sizes(args.robustness)
    if args.robustness_vary not in VARY:
        raise BadOption(f"--robustness-vary {args.robustness_vary}: expected one of {', '.join(VARY)}")
    workers = integer_option("--workers", args.workers, 0)
    sc, budget, mode = check_budget_options(args, out)
    settings = StudySettings(objective=args.objective, evaluations=evaluations, optimizer=args.optimizer, seed=seed,
                             schemes=schemes, robustness=sizes, robustness_vary=args.robustness_vary,
                             baseline=not args.no_baseline,
                             notes={"scenario_file": os.path.abspath(args.file),
                                    "scenario_name": os.path.basename(args.file), "budget_mode": mode,
                                    "workers": workers})
    return dict(out=out, scenario=sc, budget=budget, budget_mode=mode, workers=workers, settings=settings)


# ============================================================================ the command

def say(text, first=""):
    """Print ``text`` on stdout in lines of at most 100 characters, the first starting with ``first``,
    the others with two spaces (the closing lines of ``rmfac attack`` and ``rmfac design``).

    Parameters
    ----------
    text : str
    first : str
        The start of the first line (default none).

    Examples
    --------
    >>> say("worst attack found: 1.5 " + 20 * "word ", "  ")
      worst attack found: 1.5 word word word word word word word word word word word word word word word
      word word word word word
    """
    import textwrap

    print(textwrap.fill(text, width=100, initial_indent=first, subsequent_indent="  ",
                        break_on_hyphens=False, break_long_words=False))


def run_command(command, args, p, plan, work, write, *, total, unit):
    """The run of ``rmfac attack`` and ``rmfac design`` once :func:`prepare` has checked the options: the
    budget and the plan on stderr, then the work on the executor of ``--workers`` / ``--scheduler``, its
    checkpoint kept until ``write`` has written the folder (:func:`rmfac.cli.workers.run_checkpointed`).

    Parameters
    ----------
    command : str
        ``"attack"`` or ``"design"``: the label of the progress bar and of the lines on stderr.
    args : argparse.Namespace
        The command's options (``--scheduler``, ``--resume``).
    p : dict
        What the command's ``prepare`` returned (``out``, ``budget``, ``budget_mode``, ``workers``).
    plan : list of str
        The lines of the plan, printed after the budget.
    work : callable
        ``work(executor=..., progress=..., checkpoint=..., resume=...)``: the search, its result.
    write : callable
        ``write(result)``: writes the folder, returns the files written.
    total : int
        The amount of work, in ``unit`` (the progress bar's total).
    unit : str
        The progress bar's unit.

    Returns
    -------
    (int, object, list)
        0, the result and the files written; else the exit status, its one line printed, and None, None.

    Examples
    --------
    >>> import argparse, contextlib, io, os, tempfile
    >>> from rmfac.analysis.attack import AttackBudget
    >>> p = dict(out=os.path.join(tempfile.mkdtemp(), "demo"), budget=AttackBudget(fdi_amplitude=0.1),
    ...          budget_mode="explicit (--fdi-bound)", workers=0)
    >>> args = argparse.Namespace(scheduler=None, resume=False)
    >>> err = io.StringIO()
    >>> with contextlib.redirect_stderr(err):
    ...     run_command("demo", args, p, ["plan: 1 step"], lambda **kw: 42, lambda r: [], total=1, unit="step")
    (0, 42, [])
    >>> print(err.getvalue().strip())
    budget explicit (--fdi-bound):
      DoS: none (no channel may be jammed)
      FDI on all agents: |delta_c(k)| <= a = 0.1; no rate bound
    plan: 1 step
    """
    from rmfac.analysis.report.attack import describe_budget

    from rmfac.cli.workers import run_checkpointed

    print(f"budget {p['budget_mode']}:", file=sys.stderr)
    for line in describe_budget(p["budget"]):
        print(f"  {line}", file=sys.stderr)
    for line in plan:
        print(line, file=sys.stderr)
    return run_checkpointed(command, p["out"], work, write, workers=p["workers"], scheduler=args.scheduler,
                            resume=args.resume, total=total, unit=unit)


def attack_command(args):
    """``rmfac attack``: 0 on success, 2 on a bad option (nothing written), 130 on Ctrl-C.

    Parameters
    ----------
    args : argparse.Namespace

    Returns
    -------
    int
    """
    import functools

    from rmfac.analysis.attack.search import OPTIMIZERS
    from rmfac.analysis.attack.study import evaluation_plan, run_study
    from rmfac.analysis.report.attack import answer, random_beat_main, value_text

    from rmfac.cli.commands import fail

    try:
        p = prepare(args)
    except BadOption as e:
        return fail(str(e))
    sc, budget, settings = p["scenario"], p["budget"], p["settings"]
    plan = evaluation_plan(sc, budget, settings)
    total = sum(n for _, n in plan)
    lines = [f"plan: {total:,} candidate attacks (--evaluations {settings.evaluations:,} per search)"]
    lines += [f"  {what}: {n:,}" for what, n in plan]
    t = time.perf_counter()
    status, study, files = run_command("attack", args, p, lines, functools.partial(run_study, sc, budget, settings),
                                       lambda study: study.write(p["out"]), total=total, unit="attack")
    if status:
        return status
    m, c = study.main, study.main.comparisons
    extra = []
    if "random_value" in c and settings.optimizer != "random":
        extra.append(f"random search {value_text(c['random_value'])}")
    if study.baseline is not None:
        extra.append(f"constant bias {value_text(study.baseline.best_value)}")
    by = OPTIMIZERS.get(settings.optimizer, settings.optimizer)
    say(f"{args.file}: {study.scheme}, {sc.steps} steps, {settings.objective}: worst attack found by {by} "
        f"{value_text(m.best_value)} (own attack {value_text(c.get('own_value'))}"
        + "".join(f", {x}" for x in extra) + f") in {time.perf_counter() - t:.1f} s -> {args.out}")
    if random_beat_main(study):
        say(f"note: {random_beat_main(study)}", "  ")
    say(f"within the budget: {'yes' if m.budget_check.get('ok') else 'NO'}; replayed value "
        f"{value_text(m.budget_check.get('replay_value'))}; {len(files)} files (report: "
        f"{os.path.join(args.out, 'index.html')})", "  ")
    say(answer(study), "  ")
    return 0
