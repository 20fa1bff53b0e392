"""Figures of a result (matplotlib, Agg-safe: :class:`matplotlib.figure.Figure`, nothing is shown).

Every figure follows the same conventions:

- agents are numbered 1..N and output components 1..n, as in the paper;
- every time plot shades the steps at which the DoS is active (:func:`mark_time`), and its
  legend says what the band is; where only some channels are jammed, the shade grows darker with
  the share of channels jammed (:func:`jammed_share`);
- every curve is labelled, and the legend sits to the right of the axes (:func:`legend`);
- norms and errors get a log axis when they span more than ``DECADES`` decades
  (:func:`choose_scale`), a linear one otherwise;
- where schemes are compared, each has its own colour and line style (:data:`SCHEME_STYLE`).

>>> jammed_intervals([0, 1, 1, 0, 0, 1])
[(1, 3), (5, 6)]
>>> choose_scale([1.0, 2.0, 3.0]), choose_scale([0.1, 5.0]), choose_scale([1e-6, 1.0])
('linear', 'log', 'log')
"""
from __future__ import annotations

import io
import os

import numpy as np

from rmfac.defaults import SETTLING_TOL

__all__ = ["jammed_intervals", "dos_jammed", "jammed_share", "dos_band_label", "mark_time", "legend", "choose_scale",
           "set_scale", "set_symlog", "agent_color", "style_legend_text", "missing_parts", "result_figures",
           "scheme_figure", "figure_png", "save_figures"]

DECADES = 1.5            # log axis when max/min of the positive values exceeds 10**DECADES (~32)
MAX_DECADES = 12         # a log axis shows at most this many decades below the largest value
DOS_COLOR = "tab:red"
# One style per scheme: the wide solid line is drawn first, the dashed and dotted ones on top of
# it, so that curves which coincide stay visible (the wide line shows at the edges of the others).
SCHEME_STYLE = {
    "resilient": dict(color="tab:blue", ls="-", lw=2.8, zorder=2.1,
                      label="resilient (observers + DoS compensation)"),
    "dos-compensation": dict(color="tab:orange", ls="--", lw=1.6, zorder=2.2,
                             label="dos-compensation (DoS hold only)"),
    "mfac": dict(color="tab:green", ls=":", lw=1.8, zorder=2.3, label="mfac (conventional MFAC)"),
}
LINE_STYLE_NAMES = {"-": "solid", "--": "dashed", ":": "dotted", "-.": "dash-dotted"}
REQUIRED_ARRAYS = ("y", "u", "xi", "xi_measured", "delta", "dos")


# ------------------------------------------------------------------ the pieces every figure uses
def jammed_intervals(jammed):
    """Half-open step intervals [start, end) where the 1-D mask ``jammed`` is true."""
    j = np.asarray(jammed, dtype=bool).astype(np.int8)
    edges = np.diff(np.concatenate([[0], j, [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def dos_jammed(res, agent=None):
    """(T,) bool: at step k some channel (of ``agent``, or of any agent) is jammed.

    ``res.dos`` holds the flags h_i(k) (1 = received, 0 = jammed; NaN after a divergence,
    which counts as not jammed)."""
    return jammed_share(res, agent) > 0


def jammed_share(res, agent=None):
    """(T,) float: the share of the channels (of ``agent``, or of every agent) jammed at step k."""
    flags = res.dos if agent is None else res.dos[:, agent]
    return (flags == 0).reshape(len(flags), -1).mean(axis=1)


def _every_channel(share):
    return bool((share[share > 0] == 1).all())


def dos_band_label(res, agent=None):
    """The legend text of the DoS band: whether the jammed steps jam every channel or only some
    (then the shade says how many)."""
    of = "" if agent is None else f" of agent {agent + 1}"
    if _every_channel(jammed_share(res, agent)):
        return f"DoS active (every channel{of} jammed)"
    return f"DoS active (some channel{of} jammed;\ndarker: a larger share jammed)"


def mark_time(ax, res, agent=None):
    """Shade the DoS intervals (light band, labelled once) and mark a divergence on a time plot;
    ``agent``: only that agent's channels (index from 0), else any agent's. Where only some
    channels are jammed, each run of steps with the same share s of jammed channels is shaded
    with an opacity growing with s."""
    label = dos_band_label(res, agent)
    share = jammed_share(res, agent)
    if _every_channel(share):
        runs = [(a, b, 0.13) for a, b in jammed_intervals(dos_jammed(res, agent))]
    else:
        edges = np.flatnonzero(np.diff(share)) + 1
        starts = np.concatenate([[0], edges]).tolist()
        ends = np.concatenate([edges, [len(share)]]).tolist()
        runs = [(a, b, 0.04 + 0.22 * float(share[a])) for a, b in zip(starts, ends) if share[a] > 0]
    for j, (a, b, alpha) in enumerate(sorted(runs, key=lambda r: -r[2])):
        ax.axvspan(a, b, color=DOS_COLOR, alpha=alpha, lw=0, zorder=0, label=label if j == 0 else "_nolegend_")
    if res.diverged_at is not None:
        ax.axvline(res.diverged_at, color="k", ls="-.", lw=1, label=f"diverged at k = {res.diverged_at}")


def legend(ax, handles=None):
    """The legend of ``ax`` (one entry per labelled artist, or ``handles``) to the right of the axes."""
    if handles is None:
        handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                  fontsize=8, ncol=1 if len(handles) <= 12 else 2, frameon=False)


def _positive(values):
    v = np.concatenate([np.ravel(np.asarray(x, dtype=float)) for x in values]) if values else np.zeros(0)
    return v[np.isfinite(v) & (v > 0)]


def choose_scale(*values, decades=DECADES):
    """"log" if the positive finite values span more than ``decades`` decades (default
    ``DECADES``), else "linear"."""
    v = _positive(values)
    return "log" if v.size and v.max() > v.min() * 10.0 ** decades else "linear"


def set_scale(ax, *values, scale=None):
    """Give ``ax`` the y scale :func:`choose_scale` picks for the non-negative ``values`` plotted
    there (or ``scale``: "log" / "linear"); a log axis gets decade ticks (10^k labels) and at most
    ``MAX_DECADES`` decades, and says so in a corner when smaller values are cut off."""
    from matplotlib.ticker import LogFormatterSciNotation, LogLocator, NullFormatter

    if (scale or choose_scale(*values)) == "linear":
        return
    v = _positive(values)
    if not v.size:
        return
    floor = v.max() * 10.0 ** -MAX_DECADES
    ax.set_yscale("log", nonpositive="mask")
    ax.set_ylim(max(v.min(), floor) / 2, v.max() * 2)
    ax.yaxis.set_major_locator(LogLocator(base=10, numticks=7))
    ax.yaxis.set_major_formatter(LogFormatterSciNotation(base=10))
    ax.yaxis.set_minor_locator(LogLocator(base=10, subs=np.arange(2, 10), numticks=12))
    ax.yaxis.set_minor_formatter(NullFormatter())
    if v.min() < floor / 2:
        ax.text(0.005, 0.015, f"values below {floor / 2:.0e} not drawn (min {v.min():.1e})", transform=ax.transAxes,
                fontsize=7, color="0.3", ha="left", va="bottom", zorder=5,
                bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1))


def set_symlog(ax, values):
    """A symmetric-log y axis for signals (T, N) whose per-agent amplitudes max_k |v_i(k)| span
    more than ``DECADES`` decades (one agent's large signal would flatten the others on a linear
    axis): linear within the smallest nonzero amplitude, logarithmic beyond. Returns whether it did."""
    v = np.asarray(values, dtype=float)
    amp = np.where(np.isfinite(v), np.abs(v), 0.0).max(axis=0) if v.size else np.zeros(0)
    if choose_scale(amp) == "linear":
        return False
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    lt = float(_positive([amp]).min())
    ax.set_yscale("symlog", linthresh=lt, linscale=0.6)
    lo, hi = np.nanmin(np.where(np.isfinite(v), v, np.nan)), np.nanmax(np.where(np.isfinite(v), v, np.nan))
    decades = 10.0 ** np.arange(np.ceil(np.log10(lt)), np.ceil(np.log10(amp.max())) + 1)
    ticks = [0.0] + [d for d in decades if d <= 2 * hi] + [-d for d in decades if -d >= 2 * lo]
    ax.yaxis.set_major_locator(FixedLocator(sorted(ticks)))
    ax.yaxis.set_minor_locator(NullLocator())

    def label(x, _pos):
        if x == 0:
            return "0"
        return f"${'-' if x < 0 else ''}10^{{{int(round(np.log10(abs(x))))}}}$"

    ax.yaxis.set_major_formatter(FuncFormatter(label))
    return True


#: the agents' colours up to 9 agents: tab10 without its red, which is the DoS colour
AGENT_COLORS = ("C0", "C1", "C2", "C4", "C5", "C6", "C7", "C8", "C9")


def agent_color(i, N):
    """The colour of agent i (index from 0) among N: tab10 without red (the DoS colour) up to 9
    agents, viridis beyond."""
    if N <= len(AGENT_COLORS):
        return AGENT_COLORS[i]
    from matplotlib import colormaps

    return colormaps["viridis"](i / (N - 1))


def style_legend_text():
    """How the schemes are drawn, in words (for summary.md)."""
    return "; ".join(f"`{s}` {LINE_STYLE_NAMES[st['ls']]} {st['color'].removeprefix('tab:')}"
                     for s, st in SCHEME_STYLE.items())


def _figure(rows, height=2.2):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.5, 0.8 + height * rows), layout="constrained")
    return fig, fig.subplots(rows, 1, squeeze=False, sharex=True)[:, 0]


def _finish(fig, axes, res, title, time_axes=None):
    """DoS bands, grid, legend on every time plot; x label and limits; the title."""
    T = res.steps
    for ax in axes if time_axes is None else time_axes:
        mark_time(ax, res)
        ax.grid(alpha=0.3)
        ax.set_axisbelow(True)
        legend(ax)
    axes[-1].set_xlim(0, T)
    axes[-1].set_xlabel("step k")
    fig.suptitle(title)
    return fig


def _per_agent(ax, k, values):
    """One curve per agent of ``values`` (steps, N), labelled "agent i" (i = 1..N)."""
    N = values.shape[1]
    for i in range(N):
        ax.plot(k, values[:, i], color=agent_color(i, N), lw=1.1, label=f"agent {i + 1}")


# ------------------------------------------------------------------ the figures
def missing_parts(res):
    """What the figures need that ``res`` lacks: array names, and "meta" if its meta has no
    scenario.controller.scheme (empty if it can be plotted)."""
    missing = [a for a in REQUIRED_ARRAYS if a not in res.arrays]
    try:
        str(res.meta["scenario"]["controller"]["scheme"])
    except (KeyError, TypeError, IndexError):
        missing.append("meta")
    return missing


def _norm_panels(k, *panels):
    """A figure of one panel per (values (T, N), y label[, other values drawn there]): a curve per
    agent, log axis when they span decades."""
    fig, ax = _figure(len(panels))
    for a, (values, label, *other) in zip(ax, panels):
        _per_agent(a, k, values)
        a.set_ylabel(label)
        set_scale(a, values, *other)
    return fig, ax


def _default_title(res):
    """"<scenario file stem>, <scheme>" (the scheme alone when the run has no source file)."""
    scheme = res.meta["scenario"]["controller"]["scheme"]
    source = res.meta.get("source")
    if isinstance(source, str) and source:
        return f"{os.path.splitext(os.path.basename(source))[0]}, {scheme}"
    return scheme


def result_figures(res, title=None):
    """The figures of one run: {"outputs", "errors", "attacks"[, "estimation"]} (see :meth:`Result.plot`)."""
    T, N, n = res.xi.shape
    k = np.arange(T)
    head = title or _default_title(res)
    figs = {}
    norm = np.linalg.norm

    fig, ax = _figure(n)
    for c in range(n):
        _per_agent(ax[c], np.arange(T + 1), res.y[:, :, c])
        if not res.leaderless:
            ax[c].plot(k, res.y0[:, c], "k--", lw=1.5, label=f"leader y0,{c + 1}")
        ax[c].set_ylabel(f"output y_i,{c + 1}")
    against = "" if res.leaderless else " against the leader y0"
    figs["outputs"] = _finish(fig, ax, res, f"{head}: outputs y_i{against}")

    fig, ax = _norm_panels(k, (norm(res.xi, axis=-1), "true neighbourhood\nerror ||xi_i||"),
                           (norm(res.xi_measured - res.xi, axis=-1),
                            "FDI effect on the\nmeasured error\n||xi_a,i - xi_i||"))
    figs["errors"] = _finish(fig, ax, res, f"{head}: neighbourhood errors (true, and the FDI's effect on the "
                                           "measured one)")

    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    fig, ax = _figure(1 + n)
    jam = (res.dos == 0).reshape(T, N * n).astype(float)
    ax[0].imshow(jam.T, aspect="auto", interpolation="nearest", cmap=ListedColormap(["white", DOS_COLOR]),
                 vmin=0, vmax=1, extent=(0, T, N * n, 0))
    if n > 1 and N * n <= 24:            # a tick per channel: "agent i, c"
        ax[0].set_yticks([i * n + c + 0.5 for i in range(N) for c in range(n)],
                         [f"agent {i + 1}, {c + 1}" if c == 0 else f"{c + 1}" for i in range(N) for c in range(n)],
                         fontsize=7)
        rows = f"agent i,\ncomponent 1..{n}"
    else:
        step = max(1, int(np.ceil(N / 16)))
        ax[0].set_yticks([i * n + n / 2 for i in range(0, N, step)],
                         [f"agent {i + 1}" for i in range(0, N, step)], fontsize=7)
        rows = "one row per agent" if n == 1 else f"rows: components\n1..{n} of each agent"
    for i in range(1, N):
        ax[0].axhline(i * n, color="0.6", lw=0.5)
    ax[0].set_ylabel(f"DoS flags\n({rows})")
    legend(ax[0], [Patch(facecolor=DOS_COLOR, label="jammed (h = 0)"),
                   Patch(facecolor="white", edgecolor="0.6", label="received (h = 1)")])
    for c in range(n):
        _per_agent(ax[1 + c], k, res.delta[:, :, c])
        symlog = set_symlog(ax[1 + c], res.delta[:, :, c])
        ax[1 + c].set_ylabel(f"injected FDI\ndelta_i,{c + 1}(k)" + ("\n(symlog axis)" if symlog else ""))
    figs["attacks"] = _finish(fig, ax, res, f"{head}: attack signals (DoS flags per channel, injected FDI on the "
                                            "measured outputs)", time_axes=ax[1:])

    if "chi_tilde" in res.arrays:
        injected = norm(res.delta, axis=-1).max(axis=1)
        fig, ax = _norm_panels(k, (norm(res.chi_tilde, axis=-1), "observer error\n||chi_i - chi-hat_i||"),
                               (norm(res.delta_hat, axis=-1), "observers' FDI\nestimate ||delta-hat_i||",
                                injected))
        if np.any(injected > 0):
            ax[1].plot(k, injected, color="k", ls="--", lw=1.2, label="injected FDI\nmax_i ||delta_i(k)||")
        figs["estimation"] = _finish(fig, ax, res, f"{head}: observer estimation error chi - chi-hat and FDI "
                                                   "estimate delta-hat")
    return figs


def scheme_figure(runs, title):
    """The schemes of ``runs`` ({scheme: Result} of one scenario) side by side, one style each:
    max_i ||xi_i|| (true) and the largest tracking error (leader-follower) or disagreement."""
    fig, ax = _figure(2, height=2.6)
    xi, te = [], []
    for sch, r in sorted(runs.items(), key=lambda kv: list(SCHEME_STYLE).index(kv[0])):
        k = np.arange(r.steps)
        xi.append(np.linalg.norm(r.xi, axis=-1).max(axis=1))
        te.append(r.tracking_error().max(axis=1))
        ax[0].plot(k, xi[-1], **SCHEME_STYLE[sch])
        ax[1].plot(k, te[-1], **SCHEME_STYLE[sch])
    first = next(iter(runs.values()))
    ax[0].set_ylabel("max_i ||xi_i||\n(true)")
    ax[1].set_ylabel("max_i ||y_i - y0||\n(tracking error)" if not first.leaderless
                     else "max_i ||y_i - mean_j y_j||\n(disagreement)")
    tol = SETTLING_TOL
    ax[1].axhline(tol, color="0.35", ls="-.", lw=1, zorder=1.5, label=f"settling tolerance {tol}")
    scale = choose_scale(*xi, *te)         # both panels the same kind of axis
    set_scale(ax[0], *xi, scale=scale)
    set_scale(ax[1], *te, [tol], scale=scale)
    return _finish(fig, ax, first, title)


# ------------------------------------------------------------------ files
def figure_png(fig, dpi=110):
    """The PNG bytes of ``fig``."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def save_figures(figs, out, dpi=110, prefix=""):
    """Write {name: Figure} as ``out/{prefix}{name}.png``: every figure is rendered first, then
    ``out`` is created (its parent must exist) and each file written atomically. Returns the paths."""
    from rmfac.files import write_atomic

    data = {f"{prefix}{name}.png": figure_png(fig, dpi) for name, fig in figs.items()}
    os.makedirs(out, exist_ok=True)
    paths = []
    for name, png in data.items():
        paths.append(os.path.join(out, name))
        write_atomic(paths[-1], png)
    return paths
