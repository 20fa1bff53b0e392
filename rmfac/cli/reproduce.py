"""``rmfac reproduce``: both paper scenarios, each under the three schemes,
clean and under FDI + DoS, with figures in the spirit of the paper's and a
``summary.md`` table of the metrics.

Everything is written to a temporary folder beside ``out`` first and moved
into place at the end, so a failed run leaves nothing half-written.
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np

from rmfac.defaults import SETTLING_TOL, TAIL
from rmfac.files import output_folder, write_folder
from rmfac.interrupt import check as check_interrupt
from rmfac.kernel import SCHEMES
from rmfac.model.scenario import PAPER_L, paper_scenario
from rmfac.plot.figures import (
    DECADES,
    dos_jammed,
    jammed_intervals,
    save_figures,
    scheme_figure,
    style_legend_text,
)
from rmfac.sim.engines import simulate

__all__ = ["findings", "kept_runs", "run_all", "rel_diff", "dos_text", "reproduce", "stderr_log", "compare_schemes"]

SCENARIOS = ("leaderless", "leader-follower")
ATTACKS = ("none", "fdi+dos")


COINCIDE = 0.03       # two schemes coincide when their tail figures differ by less than 3 %
CANCEL = 0.1          # the FDI effect cancels for an agent when it is < 10 % of the injected ||delta_i|| (tail means)
TAIL_FIGURES = ("tail_max_xi", "tail_rms_xi", "tail_max_tracking", "tail_rms_tracking")


FINDINGS = "## What the computed figures say"


def findings(summary):
    """The bullets of the section "What the computed figures say" of a summary.md text (what
    ``rmfac reproduce`` prints at its end).

    >>> findings("\\n".join(["# t", FINDINGS, "", "- a", "- b", "", "### next", "- c"]))
    ['- a', '- b']
    """
    out, inside = [], False
    for line in summary.splitlines():
        if line.startswith("#"):
            if inside:
                break
            inside = line == FINDINGS
        elif inside and line.startswith("- "):
            out.append(line)
    return out


def _fmt(v):
    if v is None:
        return "-"
    if isinstance(v, float):
        return "nan" if np.isnan(v) else f"{v:.4g}"
    return str(v)


def _pct(x):
    return "nan" if np.isnan(x) else f"{100 * x:.2g} %" if x < 0.1 else f"{100 * x:.0f} %"


def _agents(idx):
    idx = [int(i) + 1 for i in idx]
    return ("agent " if len(idx) == 1 else "agents ") + ", ".join(map(str, idx))


def _spans(intervals):
    """Half-open [a, b) intervals as inclusive step ranges: "150-189, 420-439"."""
    return ", ".join(f"{a}" if b == a + 1 else f"{a}-{b - 1}" for a, b in intervals)


def _range(values, fmt):
    """"lo to hi" (or the one value) of ``values``, each formatted with ``fmt``."""
    lo, hi = fmt(min(values)), fmt(max(values))
    return lo if lo == hi else f"{lo} to {hi}"


def _tail_start(T, tail):
    return min(T - 1, int(np.floor(T * (1 - tail))))


def kept_runs():
    """``(n_agents, leader, resilient)`` of every run of :func:`run_all` (the 12 cases, all kept for the
    figures): what :func:`rmfac.memory.check_reproduce` estimates.

    Returns
    -------
    list of tuple

    Examples
    --------
    >>> len(kept_runs()), kept_runs()[0]
    (12, (3, False, True))
    """
    sizes = {s: paper_scenario(s) for s in SCENARIOS}
    return [(sizes[s].n_agents, not sizes[s].leaderless, sch == "resilient")
            for s in SCENARIOS for sch in SCHEMES for _ in ATTACKS]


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
    runs = {sch: results[(name, sch, attacks)] for sch in SCHEMES}
    return scheme_figure(runs, f"{name}, attacks = {attacks}: the three schemes")


# ------------------------------------------------------------------ summary.md: what the runs say
def rel_diff(ma, mb):
    """The largest relative difference of the tail figures of two runs' metrics (NaN if one is NaN)."""
    d = [abs(ma[k] - mb[k]) / max(abs(ma[k]), abs(mb[k])) if max(abs(ma[k]), abs(mb[k])) > 0 else 0.0
         for k in TAIL_FIGURES]
    return float(np.max(d))


def dos_text(res):
    """Which channels are jammed in which steps of the run, from ``res.dos``."""
    T, N, n = res.dos.shape
    per = {(i, c): tuple(jammed_intervals(res.dos[:, i, c] == 0)) for i in range(N) for c in range(n)}
    if not any(per.values()):
        return "no channel is jammed"
    groups = {}
    for ch, iv in per.items():
        groups.setdefault(iv, []).append(ch)
    if len(groups) == 1:
        return f"every agent and component jammed in steps {_spans(next(iter(groups)))}"
    parts = []
    for iv, chs in groups.items():
        if iv:
            comps = {}
            for i, c in chs:
                comps.setdefault(i, []).append(c + 1)
            who = ", ".join(f"agent {i + 1} component{'s' if len(cs) > 1 else ''} {', '.join(map(str, cs))}"
                            for i, cs in comps.items())
            parts.append(f"{who}: steps {_spans(iv)}")
    return "; ".join(parts) + ("; no other channel jammed" if () in groups else "")


def _why_observers(r, coincide, tail):
    """Why the resilient scheme does (not) differ from dos-compensation: the observer terms of its
    control law, and its FDI estimate against the FDI's effect."""
    c = r.meta["scenario"]["controller"]
    if "chi_tilde" not in r.arrays or c.get("estimator", "neighborhood") != "neighborhood":
        return "the observers' terms are not computed for this estimator"
    k0 = _tail_start(r.steps, tail)
    N = r.xi.shape[1]
    l1, l2, l3 = (np.broadcast_to(np.asarray(c["l"], dtype=float), (N, 8))[:, j, None] for j in range(3))
    corr = (l3 - 1) * r.chi_tilde + l1 * r.delta_hat + l2 * r.d_hat
    share = np.nanmean(np.linalg.norm(corr[k0:], axis=-1)) / np.nanmean(np.linalg.norm(r.chi[k0:], axis=-1))
    text = ("the observer terms change the bracket of the control law (eq12) from chi_i to chi_i + (l3 - 1) "
            f"chi-tilde_i + l1 delta-hat_i + l2 d-hat_i, by {_pct(share)} of ||chi_i|| (tail means)")
    if coincide:
        text += ", so the resilient law is, in effect, the DoS-compensation law"
    if np.any(r.delta != 0):
        deh = np.nanmean(np.linalg.norm(r.delta_hat[k0:], axis=-1))
        fe = np.nanmean(np.linalg.norm((r.xi_measured - r.xi)[k0:], axis=-1))
        rel = f"{fe / deh:.3g} times smaller than" if deh < fe else f"{deh / fe:.3g} times the size of"
        text += (f"; under this FDI the observers' FDI estimate is {rel} the FDI effect on the measured error "
                 f"(tail means ||delta-hat_i|| = {_fmt(deh)}, ||xi_a,i - xi_i|| = {_fmt(fe)})")
    return text


def _why_hold(dc, mf, mdc, mmf, coincide):
    """Why dos-compensation does (not) differ from mfac: the jammed steps and the errors during them."""
    jam = dos_jammed(dc)
    if not jam.any():
        return ("no channel is jammed in this run, and the two differ only in how a jammed component is read "
                "(`mfac`: as zero; `dos-compensation`: the last received value), so they compute the same")

    def during(r):
        return float(np.nanmean(np.linalg.norm(r.xi[jam], axis=-1).max(axis=-1)))

    text = (f"in the {int(jam.sum())} steps with a jammed channel `mfac` reads a jammed component as zero and "
            "`dos-compensation` holds the last received value; over these steps max_i ||xi_i|| averages "
            f"{_fmt(during(mf))} under `mfac` and {_fmt(during(dc))} under `dos-compensation`")
    s1, s2, first = mdc["settling_step"], mmf["settling_step"], int(np.flatnonzero(jam)[0])
    if coincide and s1 is not None and s2 is not None and max(s1, s2) <= first:
        text += (f"; every jammed step comes after both have settled (settling steps {s1} and {s2}; "
                 f"first jammed step {first})")
    return text


def _coincidence_lines(results, M, s, a, tail):
    lines = []
    for x, y in (("resilient", "dos-compensation"), ("dos-compensation", "mfac")):
        if (s, x, a) not in results or (s, y, a) not in results:
            continue
        d = rel_diff(M[(s, x, a)], M[(s, y, a)])
        same = d < COINCIDE
        verdict = ("coincide (identical tail figures)" if d == 0 else f"coincide (tail figures within {_pct(d)})"
                   if same else
                   f"differ (tail figures up to {_pct(d)} apart)")
        why = (_why_observers(results[(s, x, a)], same, tail) if x == "resilient" else
               _why_hold(results[(s, x, a)], results[(s, y, a)], M[(s, x, a)], M[(s, y, a)], same))
        lines.append(f"- {s}, attacks = {a}: `{x}` and `{y}` {verdict}: {why}.")
    return lines


def _fdi_line(s, r, tail):
    """Where the FDI's effect on the measured neighbourhood error cancels, and why (None without FDI)."""
    d = np.linalg.norm(r.delta, axis=-1)
    if not np.any(d > 0):
        return None
    T = r.steps
    k0 = _tail_start(T, tail)
    f = np.linalg.norm(r.xi_measured - r.xi, axis=-1)
    early, tf, td = np.nanmean(f[:max(1, T // 5)]), np.nanmean(f[k0:], axis=0), np.nanmean(d[k0:], axis=0)
    cancel = tf < CANCEL * td
    g = np.asarray(r.meta["scenario"]["graph"]["pinning"], dtype=float)
    paper = r.meta["scenario"]["attack"]["fdi"].get("model") == "paper"
    dl = r.delta[k0:]
    spread = np.nanmean(np.linalg.norm(dl[:, :, None] - dl[:, None, :], axis=-1).max(axis=(1, 2)))
    why = ((" The paper's FDI depends only on the agent's own output y_i (and k), so once" if paper else
            " Once") + " the outputs agree every agent gets the same offset (tail mean of max_ij "
           f"||delta_i - delta_j||: {_fmt(float(spread))}), and the offsets cancel in "
           "xi_a,i - xi_i = sum_j a_ij (delta_j - delta_i) - g_i delta_i")
    head = (f"- {s} (resilient, FDI + DoS): the injected FDI stays large (tail mean ||delta_i|| "
            f"{_fmt(float(np.mean(td)))}), while its effect on the measured neighbourhood error ||xi_a,i - xi_i|| "
            f"is {_fmt(float(early))} on average over the first 20 % of the steps and {_fmt(float(np.mean(tf)))} "
            "in the tail.")
    if cancel.all():
        return head + " The FDI effect cancels for every agent." + why + (" (g_i = 0 here)." if not g.any() else ".")
    text = head
    if cancel.any():
        text += (f" It cancels for {_agents(np.flatnonzero(cancel))} (tail mean {_fmt(float(tf[cancel].mean()))})."
                 + why + " for them.")
    pinned = np.flatnonzero(~cancel & (g > 0))
    other = np.flatnonzero(~cancel & (g == 0))
    if pinned.size:
        text += (f" It does not cancel for the pinned {_agents(pinned)} (g_i > 0; tail mean "
                 f"{_fmt(float(tf[pinned].mean()))}): they compare their falsified output with the leader's y0, "
                 "which is never attacked, so -g_i delta_i stays in xi_a,i.")
    if other.size:
        text += (f" It does not cancel for {_agents(other)} (tail mean {_fmt(float(tf[other].mean()))}): their "
                 "outputs and offsets still differ from their neighbours'.")
    return text


def _reset_stats(r, tail):
    T, N = r.reset.shape
    c = r.meta["scenario"]["controller"]
    u = r.u
    u_init = np.broadcast_to(np.asarray(c["u_init"], dtype=float), u.shape[1:])
    du = np.diff(np.concatenate([u_init[None], u]), axis=0)                  # du(k) = u(k) - u(k-1)
    v = np.linalg.norm(np.concatenate([np.zeros_like(du[:1]), du[:-1]]), axis=-1)   # |du_i(k-1)|
    reset = r.reset.astype(bool)
    k0 = _tail_start(T, tail)
    n = int(reset.sum())
    jam = (r.dos == 0).any(axis=-1)                                             # (T, N): agent i jammed at k
    near = jam | np.concatenate([np.zeros_like(jam[:1]), jam[:-1]])            # ... at k or k - 1
    return dict(resets=n, in_dos=float((reset & near).sum() / max(n, 1)), agent_steps=T * N, share=n / (T * N),
                tail_share=float(reset[k0:].mean()),
                at_k0=int(reset[0].sum()), N=N, eps2=c["eps2"],
                du_small=float((reset & (v < np.asarray(c["eps2"], dtype=float))).sum() / max(n, 1)),
                tail_phi0=float(np.all(r.phi_hat[k0:] == np.asarray(c["phi0"], dtype=float), axis=(-2, -1)).mean()))


def _reset_lines(results, s, tail):
    runs = {(sch, a): _reset_stats(r, tail) for (s2, sch, a), r in results.items() if s2 == s}
    often = {key: st for key, st in runs.items() if st["tail_share"] > 0.5}
    start = {key: st for key, st in runs.items() if key not in often and st["resets"] == st["at_k0"]}
    rest = {key: st for key, st in runs.items() if key not in often and key not in start}

    def names(group):
        return "every run" if len(group) == len(runs) else ", ".join(f"`{sch}` ({a})" for sch, a in group)

    lines = []
    if often:
        st = list(often.values())
        du_small = min(x["du_small"] for x in st)
        which = "all" if du_small == 1 else f"at least {_pct(du_small)}"
        text = (f"- {s}: {_range([x['resets'] for x in st], str)} resets in {st[0]['agent_steps']} agent-steps "
                f"({_range([x['share'] for x in st], _pct)}) in {names(often)}, and "
                f"{_range([x['tail_share'] for x in st], _pct)} of the agent-steps of the tail; {which} of these "
                f"resets fall at steps where |du_i(k-1)| < eps2 = {st[0]['eps2']}, and in the tail Phi_i(k) equals "
                f"its reset value Phi0 at {_range([x['tail_phi0'] for x in st], _pct)} of the agent-steps")
        if min(x["tail_share"] for x in st) > 0.9:
            text += (": the estimator is reset almost every step, i.e. the PPJM estimate sits at its reset value "
                     "Phi0 rather than tracking the plant")
        if du_small > 0.9:
            text += ("; the inputs have stopped moving (the increments du_i(k-1) are below eps2), and the update "
                     "of eq10 has nothing to learn from them")
        lines.append(text + ".")
    if start:
        N = next(iter(start.values()))["N"]
        lines.append(f"- {s}: {names(start)}: only the {N} resets at k = 0 (one per agent: du_i(-1) = 0 < eps2 "
                     "by construction); the estimate is never reset later.")
    for (sch, a), st in rest.items():
        text = (f"- {s}, `{sch}` ({a}): {st['resets']} resets in {st['agent_steps']} agent-steps "
                f"({_pct(st['share'])}; {_pct(st['tail_share'])} of the tail), {st['at_k0']} of them at k = 0; "
                f"{_pct(st['du_small'])} of them with |du_i(k-1)| < eps2, {_pct(st['in_dos'])} in one of the agent's "
                "DoS intervals or the step after it")
        if sch == "mfac" and st["in_dos"] > 0.9:
            text += (": `mfac` reads a jammed error as zero, so its control law (eq12 with chi_i = 0) leaves the "
                     "input unchanged, du_i = 0, and the next step resets the estimate")
        lines.append(text + ".")
    return lines


def _settling_lines(results, M, tail, tol):
    lines = []
    for (s, sch, a), r in results.items():
        if M[(s, sch, a)]["settling_step"] is not None:
            continue
        if r.diverged_at is not None:
            lines.append(f"- {s}, `{sch}` ({a}): diverged at k = {r.diverged_at}, so no settling step.")
            continue
        worst = r.tracking_error().max(axis=1)
        k0 = _tail_start(r.steps, tail)
        what = "max_i ||y_i - y0||" if not r.leaderless else "max_i ||y_i - mean_j y_j||"
        lines.append(f"- {s}, `{sch}` ({a}): never settles within the tolerance {tol}: {what} is above {tol} at "
                     f"the last step (k = {r.steps - 1}: {_fmt(float(worst[-1]))}) and at "
                     f"{_pct(float(np.mean(worst[k0:] > tol)))} of the tail steps "
                     f"(tail max {_fmt(float(worst[k0:].max()))}).")
    return lines


def _summary(results, steps, engine):
    tail, tol = TAIL, SETTLING_TOL
    M = {key: r.metrics for key, r in results.items()}
    scenarios = [s for s in SCENARIOS if any(key[0] == s for key in results)]
    attacks = [a for a in ATTACKS if any(key[2] == a for key in results)]
    c = next(iter(results.values())).meta["scenario"]["controller"]
    lines = ["# rmfac reproduce: the paper's two scenarios", "",
             f"Steps: {steps}; engine: `{engine}`; gains eta = {c['eta']}, rho = {c['rho']}, lambda = {c['lambda']}, "
             f"mu = {c['mu']}, l1..l8 = {list(c['l'])}"
             + (" (chosen with the analysis tools: examples/choose_gains.py)" if list(c["l"]) == list(PAPER_L) else "")
             + "; disturbance on in every case. The tail is the last "
             f"{_pct(tail)} of the steps; the tracking error is ||y_i - y0|| (leader-follower) or "
             "||y_i - mean_j y_j|| (leaderless). Agents are numbered 1..N, as in the paper.", "",
             "## DoS intervals inside the run", "",
             "From the DoS flags of the attacked runs (steps k, both ends included):", ""]
    for s in scenarios:
        att = [r for (s2, _, a), r in results.items() if s2 == s and a != "none"]
        if att:
            lines.append(f"- {s}: {dos_text(att[0])}.")
    lines += ["", "## Metrics", "",
              "| scenario | scheme | attacks | tail max ‖xi‖ | tail RMS ‖xi‖ | tail max tracking | "
              "tail RMS tracking | settling step | resets | diverged at |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for (s, sch, a), m in M.items():
        lines.append(f"| {s} | {sch} | {a} | " + " | ".join(_fmt(m[k]) for k in (
            "tail_max_xi", "tail_rms_xi", "tail_max_tracking", "tail_rms_tracking", "settling_step",
            "reset_count", "diverged_at")) + " |")
    lines += ["", FINDINGS, ""]
    for s in scenarios:
        if (s, "resilient", "fdi+dos") not in M or (s, "mfac", "fdi+dos") not in M:
            continue
        res = M[(s, "resilient", "fdi+dos")]["tail_rms_tracking"]
        base = M[(s, "mfac", "fdi+dos")]["tail_rms_tracking"]
        clean = M[(s, "resilient", "none")]["tail_rms_tracking"] if (s, "resilient", "none") in M else float("nan")
        verdict = ("smaller than" if res < base else "not smaller than")
        lines.append(f"- {s}: under FDI + DoS the resilient scheme's tail RMS tracking error is {_fmt(res)}, "
                     f"{verdict} conventional MFAC's {_fmt(base)} (clean: {_fmt(clean)}). "
                     "The paper reports a clear improvement under attack; this is the figure computed "
                     "here with the documented readings and gains, not adjusted to match.")
    lines += ["", "### Where the schemes coincide", "",
              f"Two schemes coincide here when their four tail figures (max and RMS of ||xi_i|| and of the tracking "
              f"error) differ by less than {_pct(COINCIDE)}.", ""]
    for s in scenarios:
        for a in attacks:
            lines += _coincidence_lines(results, M, s, a, tail)
    res_runs = [r for (_, sch, _), r in results.items() if sch == "resilient" and "d_hat" in r.arrays]
    if res_runs:
        l7, l8 = (np.asarray(res_runs[0].meta["scenario"]["controller"]["l"], dtype=float)[..., j] for j in (6, 7))
        if all(np.allclose(l7 * r.delta_hat, l8 * r.d_hat, rtol=1e-9, atol=1e-12, equal_nan=True) for r in res_runs):
            lines.append("- In every resilient run delta-hat_i = (l8 / l7) d-hat_i at every step: eq8 and eq9 (as "
                         "printed) drive both by the same predicted increment p, so the observers cannot tell the "
                         "FDI from the disturbance.")
    lines += ["", "### Where the FDI effect cancels", ""]
    for s in scenarios:
        r = results.get((s, "resilient", "fdi+dos"))
        line = None if r is None else _fdi_line(s, r, tail)
        if line:
            lines.append(line)
    lines += ["", "### What the reset count means", "",
              "The PPJM estimate Phi_i(k) is reset to its initial value Phi0 (eq11; docs/algorithm.rst, step 6) when "
              "||Phi_i(k)|| < eps1, when |du_i(k-1)| < eps2, or when an entry with nonzero Phi0 changes sign. The "
              "`resets` column counts the resets over all agents and steps (N T agent-steps).", ""]
    for s in scenarios:
        lines += _reset_lines(results, s, tail)
    missing = _settling_lines(results, M, tail, tol)
    lines += ["", "### Settling", "",
              f"The settling step is the first k after which the largest tracking error over the agents stays "
              f"<= {tol} to the end of the run (`Result.metric_values`, tolerance `tol` = {tol}); "
              "'-' means there is no such step."
              + ("" if missing else " Every run settles."), ""]
    lines += missing
    lines += ["", "## Figures", "",
              "Light red bands: steps at which the DoS is active (some channel jammed; where only some channels "
              "are jammed, the band is darker the larger the share of jammed channels). "
              f"Schemes: {style_legend_text()}; "
              "the wide solid line is drawn first, so curves that coincide stay visible. Norms and errors get a log "
              f"axis when they span more than {DECADES} decades (the two panels of a scheme comparison share "
              "the kind of axis). The estimation figures draw the injected max_i ||delta_i(k)|| (black, dashed) "
              "beside the observers' FDI estimate ||delta-hat_i||, for scale (eq8-eq9 drive the estimate by the "
              "predicted increment p, not by delta_i itself). "
              "Agents are numbered 1..N.", ""]
    return lines


def reproduce(out, steps=1500, engine="batch", log=None, save_runs=True):
    """Run everything and write ``out/``: PNG figures, ``summary.md`` and
    (``save_runs``) the result files under ``out/runs/``. Returns the list of
    files written (relative to ``out``)."""
    import matplotlib

    matplotlib.use("Agg")
    out = output_folder(out, "out")          # before the runs
    results = run_all(steps, engine, log)

    def fill(tmp):
        written, figlines = [], []

        def savefig(fig, name, caption):
            fig.savefig(os.path.join(tmp, name), dpi=110)
            written.append(name)
            figlines.append(f"![{caption}]({name})")
            figlines.append("")

        for s in SCENARIOS:
            tag = s.replace("-", "_")
            att = results[(s, "resilient", "fdi+dos")].plot(title=f"{s}, resilient, FDI + DoS")
            savefig(att["attacks"], f"{tag}_attack_signals.png",
                    f"{s}: attack signals: DoS flags per channel and the injected FDI delta_i(k)")
            savefig(att["outputs"], f"{tag}_resilient_outputs.png", f"{s}: outputs, resilient scheme under FDI + DoS")
            savefig(att["errors"], f"{tag}_resilient_errors.png",
                    f"{s}: true neighbourhood errors and the FDI effect on the measured ones, resilient scheme "
                    "under FDI + DoS")
            savefig(att["estimation"], f"{tag}_estimation_errors.png",
                    f"{s}: observer estimation error chi-tilde and FDI estimate delta-hat, resilient scheme")
            mf = results[(s, "mfac", "fdi+dos")].plot(title=f"{s}, conventional MFAC, FDI + DoS")
            savefig(mf["outputs"], f"{tag}_mfac_outputs.png", f"{s}: outputs, conventional MFAC under FDI + DoS")
            cl = results[(s, "resilient", "none")].plot(title=f"{s}, resilient, no attack")
            savefig(cl["outputs"], f"{tag}_clean_outputs.png", f"{s}: outputs, resilient scheme without attacks")
            for a in ATTACKS:
                savefig(_comparison_figure(results, s, a), f"{tag}_schemes_{a.replace('+', '_')}.png",
                        f"{s}: the three schemes, attacks = {a}")
        if save_runs:
            os.makedirs(os.path.join(tmp, "runs"))
            for (s, sch, a), r in results.items():
                name = os.path.join("runs", f"{s}_{sch}_{a.replace('+', '_')}.npz")
                r.save(os.path.join(tmp, name))
                written.append(name)
        lines = _summary(results, steps, engine) + figlines
        with open(os.path.join(tmp, "summary.md"), "w") as fh:       # the page last: never a missing figure
            fh.write("\n".join(lines) + "\n")
        return written + ["summary.md"]

    return [os.path.relpath(p, out) for p in write_folder(out, fill)]


def stderr_log(msg):
    check_interrupt()
    print(msg, file=sys.stderr, flush=True)


def compare_schemes(scenario, out=None, title="", engine="batch", log=print):
    """Run a scenario under the three schemes; with ``out``, write each run's
    figures there as ``{scheme}_{figure}.png`` and the schemes side by side as
    ``schemes.png``. Returns {scheme: Result}.

    >>> from rmfac import paper_scenario
    >>> runs = compare_schemes(paper_scenario("leaderless", steps=40), log=None)
    >>> sorted(runs)
    ['dos-compensation', 'mfac', 'resilient']
    """
    runs = {}
    for scheme in SCHEMES:
        res = simulate(scenario.replace_controller(scheme=scheme), engine=engine)
        runs[scheme] = res
        if log is not None:
            m = res.metrics
            log(f"{scheme:16s} tail max ||xi|| = {m['tail_max_xi']:.3g}  "
                f"tail RMS tracking = {m['tail_rms_tracking']:.3g}  diverged at = {m['diverged_at']}")
    if out is not None:
        for scheme, res in runs.items():
            save_figures(res.plot(title=f"{title}, {scheme}" if title else scheme), out, dpi=100, prefix=f"{scheme}_")
        save_figures({"schemes": scheme_figure(runs, f"{title}: the three schemes" if title else "the three schemes")},
                     out, dpi=100)
    return runs
