"""``rmfac reproduce``: both paper scenarios, each under the three schemes,
clean and under FDI + DoS, with figures in the spirit of the paper's and a
``summary.md`` table of the metrics.

Everything is written to a temporary folder beside ``out`` first and moved
into place at the end, so a failed run leaves nothing half-written.
"""
from __future__ import annotations

import os
import shutil
import sys
import time

import numpy as np

from .engines import simulate
from .files import temp_folder
from .interrupt import check as check_interrupt
from .kernel import SCHEMES
from .scenario import PAPER_L, paper_scenario

SCENARIOS = ("leaderless", "leader-follower")
ATTACKS = ("none", "fdi+dos")


def _fmt(v):
    if v is None:
        return "-"
    if isinstance(v, float):
        return "nan" if np.isnan(v) else f"{v:.4g}"
    return str(v)


def run_all(steps=1500, engine="batch", log=None):
    """Run the 12 cases; returns {(scenario, scheme, attacks): Result}."""
    log = log or (lambda msg: None)
    results = {}
    cases = [(s, sch, a) for s in SCENARIOS for sch in SCHEMES for a in ATTACKS]
    for j, (s, sch, a) in enumerate(cases, 1):
        t = time.perf_counter()
        results[(s, sch, a)] = simulate(paper_scenario(s, scheme=sch, attacks=a, steps=steps), engine=engine)
        log(f"[{j}/{len(cases)}] {s:15s} {sch:16s} attacks={a:7s} {time.perf_counter() - t:6.2f} s")
    return results


def _comparison_figure(results, name, attacks):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 4.5), layout="constrained")
    ax = fig.subplots(2, 1, sharex=True)
    for sch in SCHEMES:
        r = results[(name, sch, attacks)]
        k = np.arange(r.steps)
        ax[0].semilogy(k, np.maximum(np.linalg.norm(r.xi, axis=-1).max(axis=1), 1e-12), lw=1, label=sch)
        ax[1].plot(k, r.tracking_error().max(axis=1), lw=1, label=sch)
    ax[0].set_ylabel("max_i ||xi_i|| (true)")
    ax[1].set_ylabel("max_i tracking error" if name == "leader-follower" else "max_i disagreement")
    ax[1].set_xlabel("step k")
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].legend()
    fig.suptitle(f"{name}, attacks = {attacks}: the three schemes")
    return fig


def _summary(results, steps, engine):
    lines = ["# rmfac reproduce: the paper's two scenarios", "",
             f"Steps: {steps}; engine: `{engine}`; gains eta = rho = 0.1, lambda = mu = 1, "
             f"l1..l8 = {list(PAPER_L)} (chosen with the analysis tools: examples/choose_gains.py); "
             "DoS on every agent and component in "
             "[150,190), [420,440), [640,700), [880,900), [1150,1220), [1400,1420); "
             "disturbance on in every case. The tail is the last 20 % of the steps; "
             "the tracking error is ||y_i - y0|| (leader-follower) or ||y_i - mean_j y_j|| (leaderless).", "",
             "| scenario | scheme | attacks | tail max ‖xi‖ | tail RMS ‖xi‖ | tail max tracking | "
             "tail RMS tracking | settling step | resets | diverged at |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for (s, sch, a), r in results.items():
        m = r.metrics
        lines.append(f"| {s} | {sch} | {a} | " + " | ".join(_fmt(m[k]) for k in (
            "tail_max_xi", "tail_rms_xi", "tail_max_tracking", "tail_rms_tracking", "settling_step",
            "reset_count", "diverged_at")) + " |")
    lines += ["", "## What the computed figures say", ""]
    for s in SCENARIOS:
        res = results[(s, "resilient", "fdi+dos")].metrics["tail_rms_tracking"]
        base = results[(s, "mfac", "fdi+dos")].metrics["tail_rms_tracking"]
        clean = results[(s, "resilient", "none")].metrics["tail_rms_tracking"]
        verdict = ("smaller than" if res < base else "not smaller than")
        lines.append(f"- {s}: under FDI + DoS the resilient scheme's tail RMS tracking error is {_fmt(res)}, "
                     f"{verdict} conventional MFAC's {_fmt(base)} (clean: {_fmt(clean)}). "
                     "The paper reports a clear improvement under attack; this is the figure computed "
                     "here with the documented readings and gains, not adjusted to match.")
    lines += ["", "## Figures", ""]
    return lines


def reproduce(out, steps=1500, engine="batch", log=None, save_runs=True):
    """Run everything and write ``out/``: PNG figures, ``summary.md`` and
    (``save_runs``) the result files under ``out/runs/``. Returns the list of
    files written (relative to ``out``)."""
    import matplotlib

    matplotlib.use("Agg")
    out = os.path.abspath(os.fspath(out))
    if os.path.exists(out) and not os.path.isdir(out):
        raise NotADirectoryError(f"--out {out}: exists and is not a folder")
    parent = os.path.dirname(out)
    if not os.path.isdir(parent):
        raise FileNotFoundError(f"--out {out}: parent folder {parent} does not exist")
    results = run_all(steps, engine, log)
    tmp = temp_folder(parent, ".rmfac-reproduce-")
    try:
        written, figlines = [], []

        def savefig(fig, name, caption):
            fig.savefig(os.path.join(tmp, name), dpi=110)
            written.append(name)
            figlines.append(f"![{caption}]({name})")
            figlines.append("")

        for s in SCENARIOS:
            tag = s.replace("-", "_")
            att = results[(s, "resilient", "fdi+dos")].plot(title=f"{s}, resilient, FDI + DoS")
            savefig(att["attacks"], f"{tag}_attack_signals.png", f"{s}: attack signals")
            savefig(att["outputs"], f"{tag}_resilient_outputs.png", f"{s}: resilient scheme under FDI + DoS")
            savefig(att["estimation"], f"{tag}_estimation_errors.png", f"{s}: estimation errors chi-tilde")
            mf = results[(s, "mfac", "fdi+dos")].plot(title=f"{s}, conventional MFAC, FDI + DoS")
            savefig(mf["outputs"], f"{tag}_mfac_outputs.png", f"{s}: conventional MFAC under FDI + DoS")
            cl = results[(s, "resilient", "none")].plot(title=f"{s}, resilient, no attack")
            savefig(cl["outputs"], f"{tag}_clean_outputs.png", f"{s}: resilient scheme without attacks")
            for a in ATTACKS:
                savefig(_comparison_figure(results, s, a), f"{tag}_schemes_{a.replace('+', '_')}.png",
                        f"{s}: the three schemes, attacks = {a}")
        lines = _summary(results, steps, engine) + figlines
        with open(os.path.join(tmp, "summary.md"), "w") as fh:
            fh.write("\n".join(lines) + "\n")
        written.append("summary.md")
        if save_runs:
            os.makedirs(os.path.join(tmp, "runs"))
            for (s, sch, a), r in results.items():
                name = os.path.join("runs", f"{s}_{sch}_{a.replace('+', '_')}.npz")
                r.save(os.path.join(tmp, name))
                written.append(name)
        os.makedirs(out, exist_ok=True)
        for name in written:
            dest = os.path.join(out, name)
            os.makedirs(os.path.dirname(dest), exist_ok=True)
            os.replace(os.path.join(tmp, name), dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return written


def stderr_log(msg):
    check_interrupt()
    print(msg, file=sys.stderr, flush=True)


def compare_schemes(scenario, out=None, title="", engine="batch", log=print):
    """Run a scenario under the three schemes; with ``out``, write each run's
    figures there as ``{scheme}_{figure}.png``. Returns {scheme: Result}.

    >>> from rmfac import paper_scenario
    >>> runs = compare_schemes(paper_scenario("leaderless", steps=40), log=None)
    >>> sorted(runs)
    ['dos-compensation', 'mfac', 'resilient']
    """
    runs = {}
    if out is not None:
        os.makedirs(out, exist_ok=True)
    for scheme in SCHEMES:
        res = simulate(scenario.replace_controller(scheme=scheme), engine=engine)
        runs[scheme] = res
        if out is not None:
            for name, fig in res.plot(title=f"{title}, {scheme}" if title else scheme).items():
                fig.savefig(os.path.join(out, f"{scheme}_{name}.png"), dpi=100)
        if log is not None:
            m = res.metrics
            log(f"{scheme:16s} tail max ||xi|| = {m['tail_max_xi']:.3g}  "
                f"tail RMS tracking = {m['tail_rms_tracking']:.3g}  diverged at = {m['diverged_at']}")
    return runs
