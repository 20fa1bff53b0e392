"""The folder of a min-max design (:func:`rmfac.analysis.design`): its files, figures and words.

:func:`write_design` writes the folder atomically (:func:`rmfac.files.write_folder`):

- ``design.toml``: the scenario file with the chosen gains (every table of the input, its own attack
  kept; ``rmfac simulate design.toml`` replays the "own attack" value of the designed gains);
- ``worst.toml``: the worst attack the verification search found on the chosen gains
  (``rmfac simulate worst.toml`` replays the verification's value);
- ``result.json``: :meth:`rmfac.analysis.DesignResult.summary`, with the answer in words and
  the files (``inf`` / ``-inf`` as the strings ``"inf"`` / ``"-inf"``);
- ``tradeoff.csv``: every gain candidate evaluated (its gains, worst value over the archive of its time,
  nominal value, value under the scenario's own attack);
- ``index.html`` and ``report.md`` with the PNG figures ``tradeoff.png``, ``convergence.png`` and
  ``trajectories_xi.png`` (the true ||xi_i(k)|| under the worst attack found, before and after).

Examples
--------
>>> import os, tempfile, rmfac
>>> from rmfac.analysis.attack.budget import AttackBudget
>>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
>>> res = rmfac.analysis.design(sc, AttackBudget(fdi_amplitude=0.1), gains=["eta"], evaluations=60,
...                             inner_evaluations=16, verify_evaluations=16)
>>> files = write_design(res, os.path.join(tempfile.mkdtemp(), "d"))
>>> sorted(os.path.basename(f) for f in files)[:4]
['convergence.png', 'design.toml', 'index.html', 'report.md']
"""
from __future__ import annotations

import json
import math
import os
import warnings

import numpy as np
from rmfac.analysis.report.attack import describe_budget, value_text
from rmfac.analysis.report.document import fmt, render_html, render_md
from rmfac.analysis.report.sweep_figures import new_figure
from rmfac.analysis.serialize import to_json, to_toml

from rmfac.files import write_folder
from rmfac.plot.figures import agent_color, legend, mark_time, set_scale

__all__ = ["write_design", "answer", "FILES"]

#: the files of a design folder (the figures come on top)
FILES = ("design.toml", "worst.toml", "result.json", "tradeoff.csv", "report.md", "index.html")
_LABELS = {"tail_max_xi": "tail max ||xi||", "tail_mean_xi": "tail mean ||xi||", "tail_rms_xi": "tail RMS ||xi||"}


def _label(objective):
    return _LABELS.get(objective, objective)


def _worst_before(res):
    b = res.baseline
    return max(b["design_value"], b["verification"]["best_value"])


def answer(res) -> str:
    """Plain words: how much do the designed gains lower the worst case, at what nominal price?

    Parameters
    ----------
    res : DesignResult

    Returns
    -------
    str
    """
    obj = _label(res.objective)
    after, before = res.worst_value, _worst_before(res)
    b = res.baseline
    if after < before:
        head = (f"The designed gains lower the worst {obj} found within the budget from {value_text(before)} (the "
                f"file's gains) to {value_text(after)}")
        r = before / after if after > 0 and math.isfinite(before) else None
        head += f" ({fmt(r)} times lower)." if r is not None else "."
    else:
        head = (f"The design found no gains with a lower worst {obj} than the file's ({value_text(before)}; designed "
                f"{value_text(after)}).")
    price = (f" Under the scenario's own attack: {value_text(res.own)} (file's gains {value_text(b['own'])}); "
             f"without attack: {value_text(res.nominal)} (file's gains {value_text(b['nominal'])}).")
    lim = res.settings.get("own_limit", math.inf)
    if math.isfinite(lim):
        price += (f" The design kept the value under the scenario's own attack at most {value_text(lim)} "
                  f"({fmt(100 * res.settings['own_slack'])} % above the file's gains).")
    caveat = (f" Both worst cases were found by searches (the design's own and a fresh, independent search of "
              f"{res.verification['evaluations']:,} attacks with seed {res.verification['seed']}): the true worst "
              f"case may be higher.")
    cert = res.certificate
    c = ""
    if cert.get("verdict") is not None:
        c = f" rmfac certify on design.toml: {cert['verdict']}"
        c += (f"; gains outside the theorem's intervals: {', '.join(cert['outside_theorem'])}."
              if cert["outside_theorem"] else "; every gain inside the theorem's intervals.")
    elif cert.get("outside_theorem"):
        c = f" Gains outside the theorem's intervals: {', '.join(cert['outside_theorem'])}."
    return head + price + caveat + c


# ============================================================================ figures

def tradeoff_figure(res):
    """tradeoff.png: per evaluated candidate, its worst value over the archive (x) against its value under
    the scenario's own attack (y), coloured by its nominal value; the file's and the designed gains with
    their worst values found (design and verification)."""
    fig = new_figure(9.0, 5.0)
    a = fig.add_subplot()
    pts = [p for p in res.tradeoff if math.isfinite(p["worst"]) and math.isfinite(p["own"])]
    x = np.array([p["worst"] for p in pts])
    y = np.array([p["own"] for p in pts])
    c = np.array([p["nominal"] for p in pts])
    if len(pts):
        sc = a.scatter(x, y, c=np.log10(np.maximum(c, 1e-12)), s=9, cmap="viridis", alpha=0.7, lw=0,
                       label="gain candidates (worst over the archive of their time)")
        cb = fig.colorbar(sc, ax=a, pad=0.01)
        cb.set_label("log10 nominal value (no attack)", fontsize=8)
    b = res.baseline
    a.plot([_worst_before(res)], [b["own"]], "s", ms=10, mfc="none", mec="tab:red", mew=2,
           label=f"file's gains: worst {value_text(_worst_before(res))}, own {value_text(b['own'])}")
    a.plot([res.worst_value], [res.own], "*", ms=15, color="tab:orange", mec="k",
           label=f"designed gains: worst {value_text(res.worst_value)}, own {value_text(res.own)}")
    xs = np.concatenate([x, [_worst_before(res), res.worst_value]])
    xs = xs[np.isfinite(xs) & (xs > 0)]
    if xs.size and xs.max() / xs.min() > 30:
        a.set_xscale("log")
    lim = res.settings.get("own_limit", math.inf)
    if math.isfinite(lim):
        a.axhline(lim, color="tab:red", ls=":", lw=1.2,
                  label=f"limit under the own attack ({value_text(lim)}): candidates above rank last")
    set_scale(a, y, [b["own"], res.own] + ([lim] if math.isfinite(lim) else []))
    a.set_xlabel(f"worst {_label(res.objective)} found")
    a.set_ylabel(f"{_label(res.objective)}\nunder the scenario's own attack")
    a.set_title("trade-off: the worst case against the scenario's own attack (lower left is better)", fontsize=9)
    a.grid(alpha=0.3)
    legend(a)
    return fig


def convergence_figure(res):
    """convergence.png: the incumbent's worst value over the archive vs simulations, and the value of every
    fresh attack search on the incumbent."""
    fig = new_figure(9.0, 4.4)
    a = fig.add_subplot()
    e = np.array([h[0] for h in res.history], float)
    v = np.array([h[1] for h in res.history], float)
    v[~np.isfinite(v)] = np.nan
    a.plot(e, v, drawstyle="steps-post", color="tab:blue", lw=1.5, label="incumbent: worst over the archive")
    re = [r["evaluations"] for r in res.rounds]
    rv = [r["fresh_value"] if math.isfinite(r["fresh_value"]) else np.nan for r in res.rounds]
    a.plot(re, rv, "o", color="tab:red", ms=5, mfc="none", label="fresh attack search on the incumbent")
    starts = sorted({p["restart"]: p["evaluations"] for p in reversed(res.tradeoff)}.items())[1:]
    for j, (_, e0) in enumerate(starts):
        a.axvline(e0, color="0.6", lw=0.8, ls=":", label="the next design loop begins" if j == 0 else None)
    ver = res.verification["best_value"]
    if math.isfinite(ver):
        a.axhline(ver, color="tab:orange", ls="--", lw=1.2, label=f"verification search ({value_text(ver)})")
    set_scale(a, v, rv, [ver] if math.isfinite(ver) else [])
    a.set_xlabel("simulations (design loops and selection searches)")
    a.set_ylabel(f"worst {_label(res.objective)}")
    a.set_title("design convergence", fontsize=9)
    a.grid(alpha=0.3)
    legend(a)
    return fig


def xi_figure(res, runs):
    """trajectories_xi.png: true ||xi_i(k)|| per agent under the worst attack found on the file's gains
    (top) and on the designed gains (bottom), one y axis."""
    fig = new_figure(9.0, 6.4)
    ax = fig.subplots(2, 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    vals = []
    for a, (name, run, value) in zip(ax, runs):
        xi = np.linalg.norm(np.asarray(run.arrays["xi"], float), axis=-1)
        T, N = xi.shape
        vals.append(xi)
        for i in range(N):
            a.plot(np.arange(T), xi[:, i], lw=1, color=agent_color(i, N), label=f"agent {i + 1}")
        mark_time(a, run)
        a.set_title(f"{name}: {_label(res.objective)} = {value_text(value)}", fontsize=9)
        a.set_ylabel("||xi_i(k)|| (true)")
        legend(a)
    set_scale(ax[0], *vals)
    ax[-1].set_xlabel("step k")
    return fig


# ============================================================================ the folder

def _loop_name(j, res):
    """The name of design loop j in the report's tables: 1, 2, ... and "refinement"."""
    return "refinement" if res.settings.get("refine") and j == res.settings.get("restarts") else str(j + 1)


def _tradeoff_csv(res):
    names = list(res.gains)
    lines = [",".join(["restart", "round", "evaluations"] + names + ["worst", "nominal", "own", "within_limit"])]
    f = lambda v: ("inf" if v > 0 else "-inf") if math.isinf(v) else ("" if math.isnan(v) else repr(float(v)))  # noqa: E731
    for p in res.tradeoff:
        lines.append(",".join([str(p["restart"]), str(p["round"]), str(p["evaluations"])]
                              + [repr(float(p["gains"][n])) for n in names]
                              + [f(p["worst"]), f(p["nominal"]), f(p["own"]), str(bool(p["within"])).lower()]))
    return "\n".join(lines) + "\n"


def _blocks(res, folder, figs, runs):
    b = res.baseline
    obj = _label(res.objective)
    blocks = [("h", "Which gains hold in the worst case?"), ("p", answer(res))]

    def fig(name, draw, caption):
        draw().savefig(os.path.join(folder, name))
        figs.append(name)
        blocks.append(("img", name, caption))

    rows = [["worst case: design search", value_text(b["design_value"]), value_text(res.design_value)],
            [f"worst case: verification ({res.verification['evaluations']:,} attacks, seed "
             f"{res.verification['seed']})", value_text(b["verification"]["best_value"]),
             value_text(res.verification["best_value"])],
            ["the scenario's own attack", value_text(b["own"]), value_text(res.own)],
            ["no attack (nominal)", value_text(b["nominal"]), value_text(res.nominal)]]
    blocks.append(("table", [f"{obj}", "file's gains (before)", "designed gains (after)"], rows))
    blocks.append(("p", f"Values: {obj} ({res.objective}, on the true signals; larger is worse; inf: the run "
                        f"diverged). The design search's value is the worst over its archive of attacks; for the "
                        f"file's gains it is their value against the same final archive."))
    blocks.append(("h", "Gains before and after"))
    box = res.box["gains"]
    grows = [[n, fmt(b["gains"][n]), fmt(res.gains[n]), f"[{fmt(box[n]['lo'])}, {fmt(box[n]['hi'])}] {box[n]['scale']}"]
             for n in res.gains]
    blocks.append(("table", ["gain", "file (before)", "designed (after)", f"search box ({res.box['within']})"], grows))
    cert = res.certificate
    blocks.append(("p", f"Certificate: {cert.get('verdict') or '-'} ({cert.get('note', '')}). Gains outside the "
                        f"theorem's intervals: {', '.join(cert['outside_theorem']) or 'none'}."))
    fig("tradeoff.png", lambda: tradeoff_figure(res),
        "Every gain candidate the design evaluated: its worst value over the archive of attacks of its time (x; a "
        "lower bound, the archive grew later) against its value under the scenario's own attack (y), coloured by "
        "its nominal value (no attack). Red square: the file's gains; orange star: the designed gains (x: their "
        "worst value found by the design and the verification).")
    blocks.append(("h", "The worst attack, before and after"))
    fig("trajectories_xi.png", lambda: xi_figure(res, runs),
        "True ||xi_i(k)|| per agent under the worst attack the verification search found on the file's gains "
        "(top) and on the designed gains (bottom); red band: DoS active. worst.toml replays the bottom run.")
    blocks.append(("h", "Convergence"))
    fig("convergence.png", lambda: convergence_figure(res),
        "The incumbent's worst value over the archive versus the simulations of the design loop (it rises when a "
        "fresh search finds an attack that beats the archive, and falls when CMA-ES finds better gains); circles: "
        "the value of each fresh attack search on the incumbent; dotted: where the next design loop begins "
        "(from the file's gains, or the refinement); dashed: the verification search.")
    sel = res.settings.get("selection") or []
    if sel:
        blocks.append(("p", "The design ran its loops one after the other on one archive of attacks: "
                            f"{res.settings['restarts']} from the file's gains (each with its own seed)"
                            + (", then the refinement from the best of them with a smaller step" if
                               res.settings.get("refine") else "")
                            + ". Each loop's best gains got a selection search of "
                            f"{res.settings['select_evaluations']:,} attacks, whose attack joined the archive; the "
                            "design chose the gains with the lowest worst case over the final archive."))
        blocks.append(("table", ["loop", "start", "loop's worst (its archive)", "selection search",
                                 "worst over the final archive", "within the limit", "chosen"],
                       [[_loop_name(p["restart"], res), "the best loop's gains" if p["refined"] else "the file's gains",
                         value_text(p["loop_worst"]), value_text(p["selection_value"]), value_text(p["worst"]),
                         "yes" if p["within"] else "no", "yes" if p["chosen"] else ""] for p in sel]))
    rrows = [[_loop_name(r.get("restart", 0), res), r["round"] + 1, fmt(r["evaluations"]), value_text(r["before"]),
              value_text(r["fresh_value"]), "yes" if r["added"] else "no"] for r in res.rounds]
    blocks.append(("table", ["loop", "round", "simulations", "incumbent's worst (archive)", "fresh search",
                             "joined archive"], rrows))
    s = res.settings
    blocks.append(("h", "Budget and settings"))
    blocks.append(("list", describe_budget(res.budget) + [f"budget: {s.get('budget_mode', '-')}"]))
    blocks.append(("list", [f"scenario file: {s.get('scenario_file') or '-'}", f"steps: {res.scenario.steps}",
                            f"gains searched: {', '.join(s['gains'])} (within {s['within']})",
                            f"design loops: {s.get('restarts', 1)} from the file's gains"
                            f"{' and the refinement' if s.get('refine') else ''}, {s['spent']:,} simulations "
                            f"(loops {s['evaluations']:,}, selection searches "
                            f"{s.get('select_evaluations', 0):,} each), stopped: "
                            f"{s['stopped']}; archive of {s['archive']} attacks (the null attack and the scenario's "
                            f"own first; the own attack "
                            f"{'counts' if s['own_attack_counted'] else 'is outside the budget: reference only'})",
                            f"fresh searches: {s['inner_evaluations']:,} attacks each; verification: "
                            f"{s['verify_evaluations']:,} each, seed {res.verification['seed']}",
                            "limit under the scenario's own attack: " + (
                                f"{value_text(s['own_limit'])} ({fmt(100 * s['own_slack'])} % above the file's gains)"
                                if math.isfinite(s["own_limit"]) else "none (the worst case alone)"),
                            f"CMA-ES on the gains: population {s['population']}, {s['generations']} generations per "
                            f"round, sigma0 {fmt(s['sigma0'])}; seed {s['seed']}",
                            f"elapsed: {fmt(s['elapsed_s'])} s (design loop {fmt(s['elapsed_design_s'])} s); "
                            f"workers: {s.get('workers', 0)}; rmfac {s['version']}"]))
    blocks.append(("p", "What the numbers do not say: a worst case found by a search bounds the true worst case from "
                        "below; the verification search is independent of the design (another seed, more attacks), "
                        "so its value is the fairer one to quote, and the design's archive value on the file's gains "
                        "is measured against attacks found for other gains."))
    return blocks


def write_design(res, out_dir) -> list:
    """Write the folder of a design atomically; returns the files written (absolute paths).

    Parameters
    ----------
    res : DesignResult
    out_dir : str or path-like

    Returns
    -------
    list of str
    """
    from rmfac.sim.engines import simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        before = simulate(res.baseline["result"].scenario, engine="batch")
        after = simulate(res.worst.scenario, engine="batch")
    runs = (("the file's gains under their worst attack found", before, res.baseline["verification"]["best_value"]),
            ("the designed gains under their worst attack found", after, res.verification["best_value"]))

    def fill(folder):
        def put(name, text):
            with open(os.path.join(folder, name), "w", encoding="utf-8") as fh:
                fh.write(text)

        head = (f"# rmfac design: the scenario with the gains of a min-max design ({res.objective}, worst case found "
                f"{value_text(res.worst_value)}; the file's gains {value_text(_worst_before(res))})\n")
        put("design.toml", head + to_toml(res.scenario.to_dict(all_gains=True)))
        put("worst.toml", res.worst.toml)
        put("tradeoff.csv", _tradeoff_csv(res))
        figs = []
        blocks = _blocks(res, folder, figs, runs)
        data = res.summary(inf_text=True)
        data.update(to_json({"answer": answer(res), "worst_budget_check": res.worst.budget_check}, inf_text=True))
        data["files"] = sorted(FILES + tuple(figs))
        put("result.json", json.dumps(data, indent=2, allow_nan=False) + "\n")
        title = f"rmfac design report: {res.settings.get('scenario_name') or res.scenario.controller.scheme}"
        put("report.md", render_md(title, blocks))
        put("index.html", render_html(title, blocks))
        return ["design.toml", "worst.toml", "tradeoff.csv", "result.json"] + figs + ["report.md", "index.html"]

    return write_folder(out_dir, fill)
