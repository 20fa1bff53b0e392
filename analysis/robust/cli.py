"""``rmfac design``: gains that hold in the worst case, as a subcommand of the ``rmfac`` command line
(registered by :func:`rmfac.analysis.cli.register` through the entry point group ``rmfac.commands``).

    rmfac design FILE.toml --out DIR [the budget options of rmfac attack] [--gains NAME,...]
                 [--within accepted|theorem] [--objective NAME] [--evaluations E] [--inner-evaluations I]
                 [--verify-evaluations V] [--own-slack S] [--seed S] [--workers W | --scheduler ADDRESS]
                 [--resume] [--steps T]

The budget options are those of ``rmfac attack`` (default: the budget of the scenario's own attack with
tau_D = 100, T_a = 10). Every option is checked before any work; a bad one exits with status 2 and one
line ``rmfac: error: --OPTION VALUE: expected ...``, and nothing is written.
"""
from __future__ import annotations

import os
import time

from rmfac.analysis.errors import BadOption

__all__ = ["register", "design_command", "prepare", "DEFAULTS"]

#: the defaults of ``rmfac design`` (and of benchmarks/bench_design.py)
DEFAULTS = {"objective": "tail_max_xi", "within": "accepted", "evaluations": 80000, "inner_evaluations": 1000,
            "verify_evaluations": None, "restarts": 3, "refine": True, "select_evaluations": None, "own_slack": 0.1}


def register(sub):
    """Add the ``design`` subparser to ``sub``; returns {"design": handler}."""
    from rmfac.analysis.attack.cli import add_run_options, add_scenario_options

    a = sub.add_parser(
        "design", help="min-max design: gains that keep the worst attack of a budget small -> folder + report",
        description="Search gains (inside the registry's accepted or theorem intervals) that minimise the worst "
                    "value of a metric over the attacks of a budget: CMA-ES over the gains against an archive of "
                    "hard attacks that fresh attack searches on the best gains grow; then a fresh, independent "
                    "attack search on the chosen gains and on the file's own gains. Writes DIR/design.toml (the "
                    "scenario file with the chosen gains), DIR/worst.toml (the worst attack found on them, "
                    "replayable with rmfac simulate), DIR/result.json, DIR/index.html and DIR/report.md with "
                    "PNG figures. Every worst case is found by a search: a lower bound of the true one.")
    add_scenario_options(a)
    s = a.add_argument_group("design")
    s.add_argument("--gains", metavar="NAME,...",
                   help="gains to search (default: every gain of the file's scheme: eta, rho, lambda, mu, and "
                        "l1..l8 for resilient, with the remedies hold_decay and du_limit where they apply)")
    s.add_argument("--within", metavar="accepted|theorem", default=DEFAULTS["within"],
                   help="the gain intervals the search box lies in: the simulator's accepted ones (default) or the "
                        "paper theorem's")
    s.add_argument("--objective", metavar="NAME", default=DEFAULTS["objective"],
                   help="metric minimised in the worst case (default tail_max_xi)")
    s.add_argument("--evaluations", metavar="E", default=str(DEFAULTS["evaluations"]),
                   help=f"simulations of the design loops in all (default {DEFAULTS['evaluations']}, shared by the "
                        "--restarts loops: their attack searches and the gain candidates x archive attacks)")
    s.add_argument("--inner-evaluations", metavar="I", default=str(DEFAULTS["inner_evaluations"]),
                   help=f"candidate attacks per fresh attack search of the loop at first (default "
                        f"{DEFAULTS['inner_evaluations']}; twice, then four times as many once two searches in a "
                        "row no longer raise the worst case)")
    s.add_argument("--verify-evaluations", metavar="V",
                   help="candidate attacks of each verification search (default 20000, as many as a default "
                        "rmfac attack search)")
    s.add_argument("--restarts", metavar="R", default=str(DEFAULTS["restarts"]),
                   help=f"design loops one after the other, sharing the archive; each loop's best gains then get a "
                        f"selection search and the best over the whole archive is chosen (default "
                        f"{DEFAULTS['restarts']})")
    s.add_argument("--no-refine", dest="refine", action="store_false",
                   help="no refinement loop from the chosen gains after the selection (default: one, with a share "
                        "of --evaluations like each restart)")
    s.add_argument("--select-evaluations", metavar="N",
                   help="candidate attacks of each selection search (default: --verify-evaluations)")
    s.add_argument("--own-slack", metavar="S", default=str(DEFAULTS["own_slack"]),
                   help="the designed gains may be at most the share S worse than the file's gains under the file's "
                        "own attack (without attack when it has none): default 0.1 (10 %%); inf: no limit, the "
                        "worst case alone")
    s.add_argument("--seed", metavar="S", default="0", help="seed of the design (default 0; the verification "
                                                            "searches use S + 1000)")
    add_run_options(s, "design")
    return {"design": design_command}


def prepare(args):
    """Check every option and load the scenario, before any work.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``rmfac design`` options.

    Returns
    -------
    dict
        ``out``, ``scenario``, ``budget``, ``budget_mode``, ``workers`` and ``kwargs`` (of
        :func:`rmfac.analysis.design`).

    Raises
    ------
    BadOption
        The one-line message naming the option, its value and what was expected.
    """
    from rmfac.analysis.attack.cli import (
        check_budget_options,
        integer_option,
        number_option,
        objective_option,
        out_folder,
    )
    from rmfac.analysis.robust.box import WITHIN, GainBox
    from rmfac.analysis.robust.search import current_gains, default_gains

    out = out_folder(args.out)
    objective_option(args.objective)
    if args.within not in WITHIN:
        raise BadOption(f"--within {args.within}: expected accepted or theorem")
    evaluations = integer_option("--evaluations", args.evaluations, 1)
    inner = integer_option("--inner-evaluations", args.inner_evaluations, 1)
    verify = None if args.verify_evaluations is None else \
        integer_option("--verify-evaluations", args.verify_evaluations, 1)
    restarts = integer_option("--restarts", args.restarts, 1)
    if restarts + args.refine > evaluations:
        raise BadOption(f"--restarts {args.restarts}: expected at most --evaluations ({evaluations}) design loops"
                        f"{' with the refinement' if args.refine else ''}: each needs simulations of its own")
    select = None if args.select_evaluations is None else \
        integer_option("--select-evaluations", args.select_evaluations, 1)
    own_slack = number_option("--own-slack", args.own_slack, 0, inf=True)
    seed = integer_option("--seed", args.seed, 0)
    workers = integer_option("--workers", args.workers, 0)
    names = None
    if args.gains is not None:
        names = [g.strip() for g in str(args.gains).split(",")]
        try:
            GainBox(names, args.within)
        except ValueError as e:
            raise BadOption(f"--gains {args.gains}: {str(e).removeprefix('gains: ')}") from None
    sc, budget, mode = check_budget_options(args, out)
    try:
        current_gains(sc, names or default_gains(sc.controller.scheme, args.within))
    except ValueError as e:
        raise BadOption(f"{args.file}: {e}") from None
    kw = dict(gains=names, objective=args.objective, within=args.within, evaluations=evaluations,
              inner_evaluations=inner, verify_evaluations=verify, seed=seed, restarts=restarts,
              refine=args.refine, select_evaluations=select, own_slack=own_slack)
    return dict(out=out, scenario=sc, budget=budget, budget_mode=mode, workers=workers, kwargs=kw)


def design_command(args):
    """``rmfac design``: 0 on success, 2 on a bad option (nothing written), 130 on Ctrl-C.

    Parameters
    ----------
    args : argparse.Namespace

    Returns
    -------
    int
    """
    import functools

    from rmfac.analysis.attack.cli import run_command, say
    from rmfac.analysis.report.attack import value_text
    from rmfac.analysis.report.design import answer, write_design
    from rmfac.analysis.robust.search import design, efforts

    from rmfac.cli.commands import fail

    try:
        p = prepare(args)
    except BadOption as e:
        return fail(str(e))
    sc, budget, kw = p["scenario"], p["budget"], p["kwargs"]
    effort = efforts(kw["evaluations"], kw["restarts"], kw["refine"], kw["select_evaluations"],
                     kw["verify_evaluations"])
    r, select, verify, total = effort["loops"], effort["select"], effort["verify"], effort["total"]
    what = f"{kw['restarts']} design loops" + (" and the refinement" if kw["refine"] else "")
    loops = f"{what}: {kw['evaluations']:,} in all, {r} selection searches of {select:,}" if r > 1 \
        else f"design loop {kw['evaluations']:,}"
    plan = [f"plan: at most {total:,} simulations ({loops}, two verification searches of {verify:,})"]

    def write(res):
        res.settings.update(scenario_file=os.path.abspath(args.file), scenario_name=os.path.basename(args.file),
                            budget_mode=p["budget_mode"], workers=p["workers"])
        return write_design(res, p["out"])

    t = time.perf_counter()
    status, res, files = run_command("design", args, p, plan, functools.partial(design, sc, budget, **kw), write,
                                     total=total, unit="simulation")
    if status:
        return status
    b = res.baseline
    before = max(b["design_value"], b["verification"]["best_value"])
    say(f"{args.file}: {sc.controller.scheme}, {sc.steps} steps, {res.objective}: worst case on the designed gains "
        f"{value_text(res.worst_value)} (design {value_text(res.design_value)}, verification "
        f"{value_text(res.verification['best_value'])}), on the file's gains {value_text(before)}; "
        f"own attack {value_text(res.own)} (file's gains {value_text(b['own'])}) in {time.perf_counter() - t:.1f} s "
        f"-> {args.out}")
    say(answer(res), "  ")
    say(f"{len(files)} files (report: {os.path.join(args.out, 'index.html')})", "  ")
    return 0
