"""``rmfac certify``: registered as a subcommand of the ``rmfac`` command line
through the entry point group ``rmfac.commands`` (rmfac never imports analysis)."""
from __future__ import annotations

import json
import os
import sys
import time


def register(sub):
    c = sub.add_parser("certify", help="simulate a scenario and certify its gains (contraction checks, SDP, DoS)",
                       description="Simulate a scenario, run the formal analysis (gamma_i(k) Gershgorin and "
                                   "spectral checks, PPJM contraction, observer error map and gain box SDP, "
                                   "eta-mu region, DoS assumptions, graph, bound estimate), print a per-agent "
                                   "table and write the certificate as JSON.")
    c.add_argument("file", metavar="FILE.toml", help="scenario file")
    c.add_argument("--out", metavar="CERT.json", help="certificate file to write (JSON)")
    c.add_argument("--margin", type=float, default=0.01, help="contraction margin c (default 0.01)")
    c.add_argument("--window", type=int, default=10, help="PPJM window W for persistent excitation (default 10)")
    c.add_argument("--tau-d", type=float, default=100.0, help="DoS frequency parameter tau_D in steps (default 100)")
    c.add_argument("--t-a", type=float, default=10.0, help="DoS duration parameter T_a in steps (default 10)")
    c.add_argument("--engine", choices=("batch", "control"), default="batch", help="simulation engine")
    return {"certify": _certify}


def _certify(args):
    from rmfac.cli import check_out_file, fail
    from rmfac.engines import simulate
    from rmfac.errors import ScenarioError
    from rmfac.montecarlo import write_atomic
    from rmfac.scenario import load_scenario

    from .certify import certify

    if args.out is not None:
        bad = check_out_file(args.out)
        if bad:
            return fail(bad)
    if not 0 <= args.margin < 1:
        return fail(f"--margin {args.margin}: expected a margin in [0, 1)")
    if args.window < 1:
        return fail(f"--window {args.window}: expected a positive window length")
    if not (args.tau_d > 0 and args.t_a > 0):
        return fail("--tau-d and --t-a: expected positive numbers of steps")
    try:
        sc = load_scenario(args.file)
    except ScenarioError as e:
        return fail(str(e))
    t = time.perf_counter()
    res = simulate(sc, engine=args.engine)
    cert = certify(res, margin=args.margin, window=args.window, tau_d=args.tau_d, t_a=args.t_a)
    print(cert.table())
    print(f"({time.perf_counter() - t:.1f} s)", file=sys.stderr)
    if args.out is not None:
        write_atomic(args.out, json.dumps(cert.to_json(), indent=2) + "\n")
        print(f"certificate written to {os.path.abspath(args.out)}")
    return 0
