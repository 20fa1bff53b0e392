"""The folder of a worst-case attack study (:mod:`rmfac.analysis.attack.study`): its files, figures and
words.

:class:`StudyFiles` gives an :class:`~rmfac.analysis.attack.study.AttackStudy` its files;
:meth:`StudyFiles.write` writes the folder atomically (everything into a temporary folder beside it,
then moved into place):

- ``worst.toml``: the worst attack as a scenario file (``rmfac simulate worst.toml --out R.npz``);
- ``history.csv``: ``optimizer,evaluations,best_so_far`` of the main search;
- ``result.json``: the best value, the budget, its check, the comparisons and the settings
  (``inf`` / ``-inf`` are written as the strings ``"inf"`` / ``"-inf"``, NaN as null);
- ``index.html`` and ``report.md`` (offline, the conventions of :mod:`rmfac.analysis.report.sweep`) with the
  PNG figures beside them: ``attack_schedule.png``, ``trajectories_xi.png``, ``trajectories_y.png``,
  ``convergence.png`` and, with a robustness curve, ``robustness.png`` (+ ``robustness.csv``).

The budget in words (:func:`describe_budget`) and the answer of a study (:func:`answer`) are here too.

Examples
--------
>>> import os, tempfile, rmfac
>>> from rmfac.analysis.attack.budget import AttackBudget
>>> from rmfac.analysis.attack.study import StudySettings, run_study
>>> sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
>>> st = run_study(sc, AttackBudget(fdi_amplitude=0.2, fdi_agents=[0]),
...                StudySettings(evaluations=8, optimizer="random", schemes=("resilient", "mfac")))
>>> files = st.write(os.path.join(tempfile.mkdtemp(), "att"))
>>> sorted(os.path.basename(f) for f in files)[:4]
['attack_schedule.png', 'convergence.png', 'history.csv', 'index.html']
"""
from __future__ import annotations

import json
import math
import os

import numpy as np
from rmfac.analysis.attack.budget import AttackBudget
from rmfac.analysis.attack.search import OPTIMIZERS
from rmfac.analysis.report.document import fmt, render_html, render_md
from rmfac.analysis.report.sweep_figures import new_figure
from rmfac.analysis.serialize import to_json

from rmfac.files import write_folder
from rmfac.plot.figures import DOS_COLOR, SCHEME_STYLE, agent_color, legend, mark_time, set_scale

__all__ = ["StudyFiles", "describe_budget", "answer", "random_beat_main", "value_text", "VARY"]

#: how a robustness curve's sizes change the budget (:func:`rmfac.analysis.attack.baselines.robustness_curve`)
VARY = {"fdi_scale": "FDI bound scale (x the budget's a)", "fdi_amplitude": "FDI bound a (every component)",
        "dos_scale": "DoS scale (x the budget's kappa and Xi0)"}
#: the files of a study folder (the figures come on top)
FILES = ("worst.toml", "history.csv", "result.json", "report.md", "index.html")
_OPTIONAL = ("robustness.png", "robustness.csv")
#: worst values within this relative difference count as about equal in :func:`answer`
SAME = 0.01
_LABELS = {"tail_max_xi": "tail max ||xi||", "tail_mean_xi": "tail mean ||xi||", "tail_rms_xi": "tail RMS ||xi||",
           "tail_max_tracking": "tail max tracking error", "tail_mean_tracking": "tail mean tracking error",
           "tail_rms_tracking": "tail RMS tracking error"}


def _label(objective):
    return _LABELS.get(objective, objective)


# ============================================================================ budget in words

def _ranges(indices, shift=0):
    """Sorted indices (+ ``shift``) as runs: [0, 1, 2, 4] -> "0-2, 4"."""
    from rmfac.analysis.certificates import index_runs

    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in index_runs(int(i) + shift for i in indices))


def _indices_text(v, what="agents", bare=False):
    """0-based indices (of the scenario file) for the text: numbered from 1, the file's indices beside.

    >>> _indices_text([0, 1, 2, 3, 4, 5]), _indices_text([2], "components"), _indices_text("all")
    ('agents 1-6 (file indices 0-5)', 'component 3 (file index 2)', 'all agents')
    >>> _indices_text([0, 3], bare=True), _indices_text([], bare=True)
    ('1, 4 (file indices 0, 3)', 'none')
    """
    if isinstance(v, str) and v == "all":
        return f"all {what}"
    v = list(v)
    if not v:
        return "none" if bare else f"no {what}"
    head = "" if bare else f"{what if len(v) > 1 else what.removesuffix('s')} "
    return f"{head}{_ranges(v, 1)} (file {'index' if len(v) == 1 else 'indices'} {_ranges(v)})"


def describe_budget(budget: AttackBudget) -> list:
    """The budget in words, one string per part.

    Parameters
    ----------
    budget : AttackBudget

    Returns
    -------
    list of str

    Examples
    --------
    >>> from rmfac.analysis.attack.budget import AttackBudget
    >>> describe_budget(AttackBudget(dos={"kappa": 1, "tau_d": 100, "xi0": 20, "t_a": 10}, fdi_amplitude=0.5))
    ['DoS on all agents, all components: onsets n(k0, k) <= 1 + (k - k0)/100, jammed steps Xi(k0, k) <= 20 + \
(k - k0)/10', 'FDI on all agents: |delta_c(k)| <= a = 0.5; no rate bound']

    Agents and components are numbered from 1 in the text; the 0-based indices of the scenario file
    (and of :class:`~rmfac.analysis.attack.budget.AttackBudget`) follow in parentheses:

    >>> describe_budget(AttackBudget(fdi_amplitude=0.5, fdi_agents=[0, 1, 2, 4]))
    ['DoS: none (no channel may be jammed)', 'FDI on agents 1-3, 5 (file indices 0-2, 4): |delta_c(k)| <= a = 0.5; \
no rate bound']
    """
    out = []
    idx = _indices_text
    for g in budget.dos:
        parts = []
        if g.kappa is not None:
            parts.append(f"onsets n(k0, k) <= {fmt(g.kappa)}"
                         + ("" if math.isinf(g.tau_d) else f" + (k - k0)/{fmt(g.tau_d)}"))
        if g.xi0 is not None:
            parts.append(f"jammed steps Xi(k0, k) <= {fmt(g.xi0)}"
                         + ("" if math.isinf(g.t_a) else f" + (k - k0)/{fmt(g.t_a)}"))
        if g.max_intervals is not None:
            parts.append(f"at most {g.max_intervals} jammed intervals")
        out.append(f"DoS on {idx(g.agents, 'agents')}, {idx(g.components, 'components')}: "
                   + (", ".join(parts) if parts else "no bound (any jamming)"))
    if not budget.dos:
        out.append("DoS: none (no channel may be jammed)")
    amp = budget.fdi_amplitude
    vec = lambda v: "[" + ", ".join(fmt(x) for x in v) + "]" if isinstance(v, tuple) else fmt(v)  # noqa: E731
    if (max(amp) if isinstance(amp, tuple) else amp) > 0:
        rate = "no rate bound" if budget.fdi_rate is None else \
            f"|delta_c(k) - delta_c(k-1)| <= r = {vec(budget.fdi_rate)}"
        out.append(f"FDI on {idx(budget.fdi_agents, 'agents')}: |delta_c(k)| <= a = {vec(amp)}; {rate}")
    else:
        out.append("FDI: none (a = 0)")
    return out


def _check_words(check, budget, n_agents, n):
    """The budget check of a run in words."""
    res = budget.resolved(n_agents, n)
    out = []
    for j, (g, (_, _, b)) in enumerate(zip(check.get("groups", []), res["groups"])):
        parts = [f"kappa used {fmt(g['kappa'])}" + ("" if b.kappa is None else f" (bound {fmt(b.kappa)})"),
                 f"Xi0 used {fmt(g['xi0'])}" + ("" if b.xi0 is None else f" (bound {fmt(b.xi0)})"),
                 f"{g['intervals']} intervals" + ("" if b.max_intervals is None else f" (at most {b.max_intervals})")]
        out.append(f"DoS group {j + 1}: " + ", ".join(parts) + ("" if g["ok"] else " - OUTSIDE the budget"))
    if check.get("jammed_outside"):
        out.append(f"jammed steps on channels outside every DoS group: {check['jammed_outside']}")
    amp = ", ".join(fmt(x) for x in check.get("max_abs_delta", []))
    bound = ", ".join(fmt(x) for x in res["amplitude"])
    line = f"FDI: max |delta_c| = [{amp}] (bound [{bound}])"
    if res["rate"] is not None:
        line += (f", max |delta_c(k) - delta_c(k-1)| = [{', '.join(fmt(x) for x in check['max_rate'])}] "
                 f"(bound [{', '.join(fmt(x) for x in res['rate'])}])")
    line += f", agents touched: {_indices_text(check.get('agents_touched', []), 'agents', bare=True)}"
    out.append(line)
    out.append(f"within the budget (recomputed from the replayed arrays): {'yes' if check.get('ok') else 'NO'}")
    return out


# ============================================================================ the files of a study

class StudyFiles:
    """The files of a study folder, from the attributes of an
    :class:`~rmfac.analysis.attack.study.AttackStudy` (which inherits these methods)."""

    # ------------------------------------------------------------------ numbers
    def ratios(self) -> dict:
        """The worst value found over the scenario's own attack, random search, the constant-bias
        baseline and the clean run (None where undefined)."""
        c, b = self.main.comparisons, self.main.best_value
        return {"best_over_own": _ratio(b, c.get("own_value")), "best_over_clean": _ratio(b, c.get("clean_value")),
                "best_over_random": _ratio(b, c.get("random_value")),
                "best_over_constant_bias": _ratio(b, None if self.baseline is None else self.baseline.best_value)}

    def to_json(self) -> dict:
        """The content of ``result.json`` (JSON-able; infinities as the strings "inf" / "-inf")."""
        c = dict(self.main.comparisons)
        per = {}
        for s, r in self.schemes.items():
            per[s] = {"best_value": r.best_value, "own_value": r.comparisons.get("own_value"),
                      "clean_value": r.comparisons.get("clean_value"),
                      "replay_value": r.budget_check.get("replay_value"),
                      "within_budget": r.budget_check.get("ok"), "evaluations": r.settings.get("evaluations")}
        c["per_scheme"] = per
        if self.baseline is not None:
            c["constant_bias"] = {"best_value": self.baseline.best_value, "signs": self.baseline.signs.tolist(),
                                  "patterns": int(self.baseline.patterns.shape[0]), "dos": self.baseline_note,
                                  "within_budget": None if self.baseline_check is None else
                                  self.baseline_check.get("ok"), "elapsed_s": self.baseline.elapsed_s}
        else:
            c["constant_bias"] = None
            c["constant_bias_note"] = self.baseline_note
        rob = None
        if self.robustness is not None:
            rob = {"vary": self.robustness.vary, "sizes": list(self.robustness.sizes),
                   "values": {k: list(v) for k, v in self.robustness.values.items()}}
        return to_json({"scenario_file": self.settings.get("scenario_file"), "scheme": self.scheme,
                        "steps": self.scenario.steps, "objective": self.objective, "best_value": self.main.best_value,
                        "replay_value": self.main.budget_check.get("replay_value"),
                        "diverged": self.main.metrics.get("diverged_at") is not None
                        and not _isnan(self.main.metrics.get("diverged_at")),
                        "budget": self.budget.describe(), "budget_mode": self.settings.get("budget_mode"),
                        "budget_check": self.main.budget_check, "comparisons": c, "ratios": self.ratios(),
                        "answer": answer(self), "robustness": rob,
                        "settings": {**self.main.settings, "study": self.settings}}, inf_text=True)

    def history_csv(self) -> str:
        """``optimizer,evaluations,best_so_far`` rows of the main search."""
        lines = ["optimizer,evaluations,best_so_far"]
        for opt, hist in self.main.history.items():
            lines += [f"{opt},{int(e)},{_csv_float(v)}" for e, v in hist]
        return "\n".join(lines) + "\n"

    # ------------------------------------------------------------------ files
    def write(self, out_dir) -> list:
        """Write the study folder atomically; returns the files written (absolute paths).

        Everything is written into a temporary folder beside ``out_dir`` and moved into place at the
        end (renamed when ``out_dir`` does not exist; otherwise file by file with ``os.replace``, the
        pages last, leaving other files alone), so a failure or Ctrl-C leaves nothing half-written.

        Parameters
        ----------
        out_dir : str or path-like

        Returns
        -------
        list of str
        """
        # a robustness figure of an earlier run (_OPTIONAL) would not match this one: removed if not rewritten
        return write_folder(out_dir, self._write_into, stale=_OPTIONAL)

    def _write_into(self, folder):
        def put(name, text):
            with open(os.path.join(folder, name), "w", encoding="utf-8") as fh:
                fh.write(text)

        put("worst.toml", self.main.toml)
        put("history.csv", self.history_csv())
        figs = []
        blocks = _blocks(self, folder, figs)
        if self.robustness is not None:
            put("robustness.csv", self.robustness.csv_text())
        data = self.to_json()
        data["files"] = sorted(FILES + tuple(figs) + (("robustness.csv",) if self.robustness is not None else ()))
        put("result.json", json.dumps(data, indent=2, allow_nan=False) + "\n")
        title = f"rmfac worst-case attack report: {self.settings.get('scenario_name') or self.scheme}"
        put("report.md", render_md(title, blocks))
        put("index.html", render_html(title, blocks))
        extra = ["robustness.csv"] if self.robustness is not None else []
        return ["worst.toml", "history.csv", "result.json"] + extra + figs + ["report.md", "index.html"]


# ============================================================================ the answer in words

def _ratio(a, b):
    if a is None or b is None:
        return None
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b) or b == 0 or (math.isinf(a) and math.isinf(b)):
        return None
    return a / b


def _isnan(v):
    return isinstance(v, float) and math.isnan(v)


def value_text(v):
    """A value for the text ("-" for None; see :func:`_inf_note` for inf).

    Parameters
    ----------
    v : float or None
        The value.

    Returns
    -------
    str

    Examples
    --------
    >>> value_text(None), value_text(float("inf")), value_text(0.5)
    ('-', 'inf', '0.5')
    """
    return "-" if v is None else fmt(float(v))


def _inf_note(objective):
    """What an infinite value means for ``objective``."""
    if objective == "settling_step":
        return "inf: the run never settled (or diverged)"
    return "inf: the run diverged"


def random_beat_main(study):
    """The sentence saying that random search (same evaluations, beside CMA-ES) found a worse attack
    on the scenario's scheme than the main search, or None when it did not.

    Parameters
    ----------
    study : AttackStudy

    Returns
    -------
    str or None
    """
    c, opt = study.main.comparisons, study.settings.get("optimizer")
    rv, mv = c.get("random_value"), study.main.best_value
    if opt == "random" or rv is None or not rv > mv:
        return None
    return (f"random search found a worse attack ({value_text(rv)}) than {OPTIMIZERS.get(opt, opt)} "
            f"({value_text(mv)}) "
            f"on the {study.scheme} scheme with the same evaluations: the worst case is at least {value_text(rv)}, and "
            f"worst.toml holds the {OPTIMIZERS.get(opt, opt)} attack")


def answer(study) -> str:
    """Plain words: does the resilient scheme help in the worst case (with the numbers)?

    Parameters
    ----------
    study : AttackStudy

    Returns
    -------
    str
    """
    vals = {s: r.best_value for s, r in study.schemes.items()}
    obj = _label(study.objective)
    if "resilient" not in vals or len(vals) < 2:
        missing = "the resilient scheme was not searched" if "resilient" not in vals else \
            "no other scheme was searched"
        return f"Not answered: {missing} (choose the schemes with --schemes)."
    vr = vals["resilient"]
    others = {s: v for s, v in vals.items() if s != "resilient"}
    lower, same, higher = [], [], []  # the other schemes whose worst value is above / about / below resilient's
    for s, v in others.items():
        if vr == v or (math.isfinite(vr) and math.isfinite(v) and abs(vr - v) <= SAME * max(abs(vr), abs(v))):
            same.append(s)
        elif vr < v:
            lower.append(s)
        else:
            higher.append(s)
    listing = ", ".join(f"{s} {value_text(v)}" for s, v in others.items())
    head = f"the worst attack found drives the resilient scheme's {obj} to {value_text(vr)}, against {listing}"
    if len(lower) == len(others):
        best_other = min(others, key=others.get)
        r = _ratio(others[best_other], vr)
        times = "" if r is None or math.isinf(r) else \
            f" (the best of the other schemes, {best_other}, is {fmt(r)} times higher)"
        text = f"Yes, within this budget: {head}{times}."
    elif len(higher) == len(others):
        text = f"No, not within this budget: {head}; the resilient scheme does worse in the worst case found."
    elif len(same) == len(others):
        within = f" (within {SAME:.0%})" if all(math.isfinite(v) for v in vals.values()) else ""
        text = f"No clear difference within this budget: {head}{within}."
    else:
        parts = [f"{w} {', '.join(g)}" for w, g in (("lower than", lower), (f"about equal (within {SAME:.0%}) to",
                                                                             same), ("higher than", higher)) if g]
        text = f"Partly: {head}; the resilient scheme's worst case is " + ", ".join(parts) + "."
    own = {s: r.comparisons.get("own_value") for s, r in study.schemes.items()}
    text += (" Under the scenario's own attack the values are "
             + ", ".join(f"{s} {value_text(v)}" for s, v in own.items()) + ".")
    if any(v is not None and math.isinf(v) for v in list(vals.values()) + list(own.values())):
        text += f" ({_inf_note(study.objective)}.)"
    beat = random_beat_main(study)
    if beat:
        text += f" Note: {beat}."
    ev, opt = study.settings.get("evaluations"), study.settings.get("optimizer")
    text += (f" Each scheme was searched with {ev} evaluations of {opt} (seed {study.settings.get('seed')}) within "
             "the same budget; the values are the worst attacks the search found, so the true worst case of any "
             "scheme may be worse.")
    return text


# ============================================================================ figures
#
# The figures follow the conventions of rmfac.plot.figures: agents 1..N and components 1..n, the DoS
# intervals shaded on every time plot (mark_time), the legend to the right of the axes (legend), a log
# axis where the values span decades (set_scale), one colour and line style per scheme (SCHEME_STYLE).
# Each ``*_figure(study)`` returns the matplotlib Figure; :func:`_save` writes it.

#: attack_schedule.png labels every channel "i,c" up to this many channels, else every agent (at most 16)
MAX_CHANNEL_TICKS = 24
#: the marker of each optimiser in convergence.png (the scheme is the colour and line style)
OPTIMIZER_MARKER = {"cmaes": dict(marker="o", mfc=None), "random": dict(marker="s", mfc="white")}
#: random search is drawn thinner, on top of CMA-ES, so that coinciding curves of one scheme stay visible
OPTIMIZER_WIDTH = {"cmaes": 1.0, "random": 0.45}
#: the marker of each scheme in robustness.png (besides its colour and line style; largest drawn first)
SCHEME_MARKER = {"resilient": dict(marker="o", ms=9), "dos-compensation": dict(marker="s", ms=6.5),
                 "mfac": dict(marker="D", ms=4.5)}


def _tail_start(T):
    return min(T - 1, int(np.floor(T * 0.8)))


def _scheme_order(names):
    order = list(SCHEME_STYLE)
    return sorted(names, key=lambda s: order.index(s) if s in order else len(order))


def _style(scheme, j=0):
    """The line style of ``scheme`` (SCHEME_STYLE; an unknown scheme gets a colour of its own)."""
    st = dict(SCHEME_STYLE.get(scheme, dict(color=f"C{3 + j}", ls="-.", lw=1.4, zorder=2.4)))
    st.pop("label", None)
    return st


def _time_axes_finish(ax, run, T):
    """DoS bands (and a divergence) of ``run``, grid and the legend outside, on a time plot."""
    mark_time(ax, run)
    ax.grid(alpha=0.3)
    ax.set_axisbelow(True)
    ax.set_xlim(0, T)
    legend(ax)


def schedule_figure(study):
    """attack_schedule.png: the DoS flags per channel (agent i, component c; 1-based) and the FDI
    signals delta_i,c(k) of the worst attack (replayed), DoS shaded on the FDI panels."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    run = study.worst_run
    h = np.asarray(run.arrays["dos"], float)
    d = np.asarray(run.arrays["delta"], float)
    T, N, n = h.shape
    amp = study.budget.resolved(N, n)["amplitude"]
    fig = new_figure(9.0, 0.9 + 2.3 * (1 + n))
    ax = fig.subplots(1 + n, 1, sharex=True, squeeze=False)[:, 0]
    jam = (h == 0).reshape(T, N * n).astype(float)
    ax[0].imshow(jam.T, aspect="auto", interpolation="nearest", cmap=ListedColormap(["white", DOS_COLOR]),
                 vmin=0, vmax=1, extent=(0, T, N * n, 0))
    if N * n <= MAX_CHANNEL_TICKS:          # one tick per channel "i,c"
        ax[0].set_yticks([i * n + c + 0.5 for i in range(N) for c in range(n)],
                         [f"{i + 1},{c + 1}" for i in range(N) for c in range(n)], fontsize=6)
        ax[0].set_ylabel("channel i,c\n(agent, component)")
    else:                                   # one tick per agent (at most 16), its n rows beside it
        step = max(1, int(np.ceil(N / 16)))
        ax[0].set_yticks([i * n + n / 2 for i in range(0, N, step)], [f"agent {i + 1}" for i in range(0, N, step)],
                         fontsize=6)
        rows = "one row per agent" if n == 1 else f"rows: components\n1..{n} of each agent"
        ax[0].set_ylabel(f"DoS flags\n({rows})")
    for i in range(1, N):
        ax[0].axhline(i * n, color="0.6", lw=0.5)
    n_jam = int(jam.sum())
    ax[0].set_title(f"DoS flags of the worst attack: {n_jam} jammed channel-steps", fontsize=9)
    legend(ax[0], [Patch(facecolor=DOS_COLOR, label="jammed (h = 0)"),
                   Patch(facecolor="white", edgecolor="0.6", label="received (h = 1)")])
    k = np.arange(T)
    for c in range(n):
        a = ax[1 + c]
        for i in range(N):
            a.plot(k, d[:, i, c], lw=1, drawstyle="steps-post", color=agent_color(i, N), label=f"agent {i + 1}")
        if amp[c] > 0:
            a.axhline(amp[c], color="k", ls=":", lw=1, label="bound +-a")
            a.axhline(-amp[c], color="k", ls=":", lw=1)
        a.set_ylabel(f"injected FDI\ndelta_i,{c + 1}(k)")
        _time_axes_finish(a, run, T)
    ax[1].set_title("FDI signals delta_i(k) of the worst attack (replayed)", fontsize=9)
    ax[-1].set_xlabel("step k")
    return fig


def _runs_of(study):
    return (("the scenario's own attack", study.own_run, study.main.comparisons.get("own_value")),
            ("the worst attack found", study.worst_run, study.main.best_value))


def xi_figure(study):
    """trajectories_xi.png: true ||xi_i(k)|| per agent under the scenario's own attack (top) and the
    worst attack found (bottom), on one y axis (log when the values span decades)."""
    runs = _runs_of(study)
    fig = new_figure(9.0, 6.4)
    ax = fig.subplots(2, 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    values = []
    for a, (name, run, value) in zip(ax, runs):
        xi = np.linalg.norm(np.asarray(run.arrays["xi"], float), axis=-1)
        T, N = xi.shape
        values.append(xi)
        if study.objective.startswith("tail_"):
            a.axvspan(_tail_start(T), T, color="0.5", alpha=0.12, lw=0, zorder=0, label="tail (objective window)")
        for i in range(N):
            a.plot(np.arange(T), xi[:, i], lw=1, color=agent_color(i, N), label=f"agent {i + 1}")
        a.set_title(f"{name}: {_label(study.objective)} = {value_text(value)}", fontsize=9)
        a.set_ylabel("||xi_i(k)|| (true)")
        _time_axes_finish(a, run, T)
    set_scale(ax[0], *values)
    ax[-1].set_xlabel("step k")
    fig.suptitle(f"{study.scheme}: true neighbourhood errors, own attack vs worst attack", fontsize=10)
    return fig


def y_figure(study):
    """trajectories_y.png: the outputs y_i,c(k) (and the leader) under the scenario's own attack (top
    rows) and the worst attack (bottom rows), each panel on its own y axis."""
    runs = (("the scenario's own attack", study.own_run), ("the worst attack found", study.worst_run))
    n = study.own_run.arrays["y"].shape[-1]
    fig = new_figure(9.0, 0.9 + 2.1 * 2 * n)
    ax = fig.subplots(2 * n, 1, sharex=True, squeeze=False)[:, 0]
    for j, (name, run) in enumerate(runs):
        y = np.asarray(run.arrays["y"], float)
        N = y.shape[1]
        for c in range(n):
            a = ax[j * n + c]
            for i in range(N):
                a.plot(np.arange(y.shape[0]), y[:, i, c], lw=1, color=agent_color(i, N), label=f"agent {i + 1}")
            if "y0" in run.arrays:
                y0 = np.asarray(run.arrays["y0"], float)
                a.plot(np.arange(y0.shape[0]), y0[:, c], "k--", lw=1.3, label=f"leader y0,{c + 1}")
            a.set_ylabel(f"output y_i,{c + 1}")
            if c == 0:
                a.set_title(f"outputs under {name}", fontsize=9)
            _time_axes_finish(a, run, run.steps)
    ax[-1].set_xlabel("step k")
    return fig


def _finite(v):
    v = np.asarray(v, dtype=float).copy()
    v[~np.isfinite(v)] = np.nan
    return v


def convergence_figure(study):
    """convergence.png: best value so far vs evaluations, one curve per (scheme, optimiser): the scheme
    by its colour and line style (SCHEME_STYLE), the optimiser by its marker (OPTIMIZER_MARKER)."""
    fig = new_figure(9.0, 4.8)
    a = fig.add_subplot()
    values = []
    for j, s in enumerate(_scheme_order(study.schemes)):
        for opt, hist in study.schemes[s].history.items():
            e = np.array([x for x, _ in hist], float)
            v = _finite([y for _, y in hist])
            values.append(v)
            mk = dict(OPTIMIZER_MARKER.get(opt, dict(marker="^", mfc=None)))
            if mk["mfc"] is None:
                mk.pop("mfc")
            st = _style(s, j)
            st["lw"] *= OPTIMIZER_WIDTH.get(opt, 0.7)
            st["zorder"] += 0.05 * (opt != "cmaes")
            a.plot(e, v, drawstyle="steps-post", ms=5, markevery=max(1, len(e) // 15), **mk, **st,
                   label=f"{s}{' (scenario)' if s == study.scheme else ''}, {OPTIMIZERS.get(opt, opt)}")
    own = study.main.comparisons.get("own_value")
    if own is not None and math.isfinite(own):
        a.axhline(own, color="0.3", ls=(0, (8, 3)), lw=1.3, zorder=1.5,
                  label=f"scenario's own attack ({study.scheme})")
        values.append([own])
    if study.baseline is not None and math.isfinite(study.baseline.best_value):
        a.axhline(study.baseline.best_value, color="tab:purple", ls="-.", lw=1.2, zorder=1.5,
                  label=f"constant-bias baseline ({study.scheme})")
        values.append([study.baseline.best_value])
    set_scale(a, *values)
    v = np.concatenate([np.ravel(np.asarray(x, float)) for x in values]) if values else np.zeros(0)
    v = v[np.isfinite(v)]
    if a.get_yscale() == "linear" and v.size:   # the horizontal lines inside the axes, not on its edge
        pad = 0.06 * (v.max() - v.min()) or 0.06 * abs(v.max()) or 1.0
        a.set_ylim(v.min() - pad, v.max() + pad)
    a.set_xlabel("evaluations")
    a.set_ylabel(f"best {_label(study.objective)}\nso far")
    a.set_title("search convergence (best so far vs evaluations): colour and line style = scheme, "
                "marker and width = optimiser", fontsize=9)
    a.grid(alpha=0.3)
    a.set_axisbelow(True)
    legend(a)
    return fig


def robustness_figure(study):
    """robustness.png: the worst value found vs the budget size, one curve per scheme (SCHEME_STYLE and
    SCHEME_MARKER); a log axis when the values span decades (rmfac.plot.figures.set_scale)."""
    rc = study.robustness
    fig = new_figure(9.0, 4.8)
    a = fig.add_subplot()
    x = np.asarray(rc.sizes, float)
    values = []
    for j, s in enumerate(_scheme_order(rc.values)):
        v = np.asarray(rc.values[s], float)
        values.append(v)
        mk = SCHEME_MARKER.get(s, dict(marker="v", ms=5))
        a.plot(x, _finite(v), mfc="none" if s != "resilient" else None, mew=1.4, **mk, **_style(s, j), label=s)
        inf = np.isinf(v)
        if inf.any():
            a.plot(x[inf], np.ones(inf.sum()), ls="none", marker="^", ms=9, color=_style(s, j)["color"],
                   clip_on=False, transform=a.get_xaxis_transform(), label=f"{s}: diverged")
    set_scale(a, *values)
    a.set_xlabel(VARY.get(rc.vary, rc.vary))
    a.set_ylabel(f"worst {_label(study.objective)}\nfound")
    a.set_title("robustness: worst value vs budget size", fontsize=10)
    a.grid(alpha=0.3)
    a.set_axisbelow(True)
    legend(a)
    return fig


def _save(draw):
    def write(path, study):
        draw(study).savefig(path)
    write.__doc__ = f"Write :func:`{draw.__name__}` of ``study`` to ``path``."
    return write


_schedule_figure = _save(schedule_figure)
_xi_figure = _save(xi_figure)
_y_figure = _save(y_figure)
_convergence_figure = _save(convergence_figure)
_robustness_figure = _save(robustness_figure)


# ============================================================================ the document

def _blocks(study, folder, figs):
    m, c = study.main, study.main.comparisons
    T, N, n = study.scenario.steps, study.scenario.n_agents, study.scenario.n
    obj = _label(study.objective)

    def fig(name, draw, caption):
        draw(os.path.join(folder, name), study)
        figs.append(name)
        blocks.append(("img", name, caption))

    blocks = [("h", "Does the resilient scheme help in the worst case?"), ("p", answer(study))]
    rows = []
    for s, r in study.schemes.items():
        rc = r.comparisons
        rows.append([s + (" (scenario)" if s == study.scheme else ""), value_text(rc.get("clean_value")),
                     value_text(rc.get("own_value")), value_text(r.best_value),
                     fmt(_ratio(r.best_value, rc.get("own_value"))),
                     "yes" if r.budget_check.get("ok") else "NO"])
    blocks.append(("table", ["scheme", "no attack", "scenario's own attack", "worst attack found",
                             "worst / own", "within budget"], rows))
    blocks.append(("p", f"Values: {obj} ({study.objective}, computed on the true signals; larger is worse; "
                        f"{_inf_note(study.objective)}); {T} steps."))

    blocks.append(("h", "The worst attack found"))
    ratios = study.ratios()
    items = [f"scheme: {study.scheme}; objective: {study.objective}",
             f"worst value found: {value_text(m.best_value)} (replayed from worst.toml on the batched engine: "
             f"{value_text(m.budget_check.get('replay_value'))})",
             f"the scenario's own attack: {value_text(c.get('own_value'))} "
             f"(worst / own = {fmt(ratios['best_over_own'])})",
             f"no attack: {value_text(c.get('clean_value'))}"]
    if "random_value" in c and study.settings.get("optimizer") != "random":
        items.append(f"random search at the same number of evaluations: {value_text(c['random_value'])} "
                     f"(worst / random = {fmt(ratios['best_over_random'])})")
        if random_beat_main(study):
            items.append(random_beat_main(study))
    if study.baseline is not None:
        items.append(f"constant-bias baseline ({study.baseline.patterns.shape[0]} sign patterns at full amplitude, "
                     f"{study.baseline_note}): {value_text(study.baseline.best_value)} (worst / constant bias = "
                     f"{fmt(ratios['best_over_constant_bias'])})")
    else:
        items.append(f"constant-bias baseline: {study.baseline_note}")
    blocks.append(("list", items))
    blocks.append(("p", "Budget check of the worst attack:"))
    blocks.append(("list", _check_words(m.budget_check, study.budget, N, n)))
    blocks.append(("p", "Replay: rmfac simulate worst.toml --out R.npz (the scenario file with the worst attack: "
                        "DoS as jammed intervals, FDI as piecewise-constant biases)."))
    fig("attack_schedule.png", _schedule_figure,
        "The worst attack: DoS flags per channel i,c (agent i = 1..N, component c = 1..n) over k (red = jammed) "
        "and the FDI signals delta_i,c(k) per component, from the replayed run (red band: DoS active); dotted: "
        "the FDI bound +-a.")

    blocks.append(("h", "Trajectories: the scenario's own attack against the worst attack"))
    fig("trajectories_xi.png", _xi_figure,
        "True ||xi_i(k)|| per agent (agents 1..N; log scale when the values span decades) under the scenario's "
        "own attack (top) and the worst attack found (bottom), on one y axis; red band: DoS active; grey: the "
        "tail window of the objective.")
    fig("trajectories_y.png", _y_figure,
        "Outputs y_i,c(k) per component c under the scenario's own attack (top rows) and the worst attack "
        "(bottom rows), each panel on its own y axis, with the leader (dashed) when there is one; red band: "
        "DoS active.")

    blocks.append(("h", "Search convergence"))
    fig("convergence.png", _convergence_figure,
        "Best value so far versus evaluations, one line per scheme and optimiser: the scheme by its colour and "
        "line style, the optimiser by its marker and width (filled circle: CMA-ES; open square and a thinner line "
        "on top: random search); grey long dashes: the scenario's own attack; purple dash-dot: the "
        "constant-bias baseline.")
    runs = []
    for s, r in study.schemes.items():
        for opt, info in r.settings.get("runs", {}).items():
            el = info.get("elapsed_s")
            ev = info.get("evaluations")
            rate = None if not el or not ev else ev / el
            runs.append([s, opt, fmt(ev), value_text(info.get("best_value")), fmt(el), fmt(rate),
                         fmt(info.get("restarts")) if "restarts" in info else "-", fmt(info.get("population"))])
    blocks.append(("table", ["scheme", "optimiser", "evaluations", "best value", "seconds", "evaluations / s",
                             "restarts", "population"], runs))

    if study.robustness is not None:
        rc = study.robustness
        blocks.append(("h", "Robustness curve"))
        fig("robustness.png", _robustness_figure,
            f"The worst value found versus the budget size ({VARY.get(rc.vary, rc.vary)}), one line per scheme "
            f"(its colour, line style and marker); ^ at the top: the run diverged.")
        names = list(rc.values)
        blocks.append(("table", ["size"] + names,
                       [[fmt(sz)] + [value_text(rc.values[s][j]) for s in names] for j, sz in enumerate(rc.sizes)]))
        lows = []
        for j, sz in enumerate(rc.sizes):
            v = {s: rc.values[s][j] for s in names}
            lo = min(v.values())
            lows.append(f"{fmt(sz)}: {', '.join(s for s in names if v[s] == lo)}")
        blocks.append(("p", "Lowest worst value at each size: " + "; ".join(lows) + "."))

    blocks.append(("h", "Budget"))
    blocks.append(("list", describe_budget(study.budget) + [f"budget: {study.settings.get('budget_mode', '-')}"]))
    blocks.append(("p", "n(k0, k) counts the jamming onsets in [k0, k) and Xi(k0, k) the jammed steps (per channel, "
                        "the definitions of rmfac.analysis.dos_assumptions); every candidate attack is repaired onto "
                        "the "
                        "budget before it is evaluated, and the worst one is checked again from its replayed arrays."))

    blocks.append(("h", "Settings"))
    s = study.settings
    space = m.settings.get("space", {})
    items = [f"scenario file: {s.get('scenario_file') or '-'}", f"steps: {T}, agents: {N}, components: {n}",
             f"objective: {study.objective}", f"evaluations per search: {s.get('evaluations')}",
             f"optimiser: {s.get('optimizer')}", f"seed: {s.get('seed')}",
             f"schemes: {', '.join(s.get('schemes', []))}",
             f"search space: dimension {space.get('dim')}, DoS intervals per group {space.get('intervals')}, "
             f"FDI pieces {space.get('pieces')} (breaks {space.get('breaks')})",
             f"workers: {s.get('workers', 0)}", f"elapsed: {fmt(s.get('elapsed_s'))} s",
             f"rmfac version: {m.settings.get('version', '-')}"]
    if s.get("robustness") is not None:
        items.append(f"robustness sizes: {', '.join(fmt(x) for x in s['robustness'])} ({s.get('robustness_vary')})")
    blocks.append(("list", items))
    return blocks


# ============================================================================ CSV

def _csv_float(v):
    f = float(v)
    if math.isinf(f):
        return "inf" if f > 0 else "-inf"
    return "" if math.isnan(f) else repr(f)
