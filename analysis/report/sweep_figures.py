"""The figures of the sweep report (matplotlib, PNG): bound-versus-gain curves, heatmaps, measured versus theory.

Each function draws one figure into a file and returns the :class:`matplotlib.figure.Figure` (and
what the caption needs). The points that pass the sweep checks (:data:`rmfac.analysis.verdicts.SWEEP_PASS`;
not "certified": see :mod:`rmfac.analysis.sweeps`) are marked in every figure under the name
:data:`rmfac.analysis.verdicts.SWEEP_PASS_NAME`.

Every figure is at least :data:`DISPLAY_WIDTH_PX` pixels wide, the width at which the page shows it
(``max-width`` of ``body`` in ``analysis/report/templates/page.css``), so it is never upscaled. Columns are
named as in the docs (:data:`COLUMN_NAMES`), never by their raw keys alone. A heatmap's colour bar is
linear unless its values span more than :data:`rmfac.plot.figures.DECADES` decades
(:func:`rmfac.plot.figures.choose_scale`); its axes are ticked at the grid values, at the cell centres.

>>> COLUMN_NAMES["tail_mean_xi"]
'tail mean ||xi_i||'
>>> _ticklabels([0.05, 0.05 + 0.25 / 3, 0.05 + 0.5 / 3, 0.3])
['0.05', '0.133', '0.217', '0.3']
"""
from __future__ import annotations

import numpy as np
from rmfac.analysis.sweeps import SWEEP_PASS, SWEEP_PASS_NAME

from rmfac.plot.figures import choose_scale, legend

# the figure functions (new_figure, curve_plot, heatmap, scatter_plot) are helpers of the two
# reports, not API
__all__ = ["COLUMN_NAMES", "DISPLAY_WIDTH_PX", "column_name", "curve_caption"]

#: the display names of the sweep CSV's value columns (docs/certificates.rst, "The sweep files": max and mean
#: over the tail and all agents, mean over seeds)
COLUMN_NAMES = {"tail_max_xi": "tail max ||xi_i||", "tail_mean_xi": "tail mean ||xi_i||",
                "tail_max_chit": "tail max ||chi-tilde_i||", "tail_mean_chit": "tail mean ||chi-tilde_i||",
                "bound_estimate": "bound estimate (theory)"}

# the measured / theoretical series of the bound-versus-gain curves: column, label, style
_CURVES = (("tail_max_xi", COLUMN_NAMES["tail_max_xi"], dict(color="C0", ls="-", marker="o")),
           ("tail_mean_xi", COLUMN_NAMES["tail_mean_xi"], dict(color="C0", ls="--", marker=".")),
           ("tail_max_chit", COLUMN_NAMES["tail_max_chit"], dict(color="C1", ls="-", marker="s")),
           ("tail_mean_chit", COLUMN_NAMES["tail_mean_chit"], dict(color="C1", ls="--", marker=".")),
           ("bound_estimate", COLUMN_NAMES["bound_estimate"], dict(color="C3", ls="-", marker="^")))

#: the legend of the region of grid points that pass the sweep checks
PASS_REGION = f"region: {SWEEP_PASS_NAME}"
#: the legend of the best point (the smallest tail mean ||xi_i|| among the non-diverged points)
BEST_POINT = f"best point (smallest {COLUMN_NAMES['tail_mean_xi']})"
#: the legend of the diverged cells of a heatmap
DIVERGED_CELLS = "diverged (hatched)"
#: the width in CSS pixels at which the page shows a figure (body max-width in analysis/report/templates/page.css)
DISPLAY_WIDTH_PX = 1100
_DPI = 160
#: at most this many labelled ticks on a grid axis (every grid value gets a minor tick)
_MAX_TICKS = 10


def new_figure(w=7.0, h=4.5):
    """A figure of w x h inches at 160 dpi: 1120 pixels wide for 7 inches, the width of the page's column."""
    from matplotlib.figure import Figure
    return Figure(figsize=(w, h), dpi=_DPI, layout="constrained")


def _report_figure(h):
    """A figure of the sweep report: at least DISPLAY_WIDTH_PX pixels wide (7 inches at 160 dpi), ``h`` inches high."""
    return new_figure(max(7.0, DISPLAY_WIDTH_PX / _DPI), h)


def _save(fig, path):
    if path is not None:
        fig.savefig(path, dpi=fig.dpi)
    return fig


def column_name(key):
    """The display name of a sweep column (the key itself when it has none)."""
    return COLUMN_NAMES.get(key, key)


def _ticklabels(values, tol=0.01):
    """Compact labels of grid values: the fewest significant digits (2 to 6) that keep them apart and within
    ``tol`` times the smallest step of their true values."""
    v = np.asarray(values, float)
    step = np.min(np.diff(np.unique(v))) if np.unique(v).size > 1 else (abs(v[0]) or 1.0)
    for p in range(2, 7):
        labels = [f"{x:.{p}g}" for x in v]
        if len(set(labels)) == len(set(v.tolist())) and all(abs(float(s) - x) <= tol * step
                                                            for s, x in zip(labels, v)):
            return labels
    return [f"{x:.6g}" for x in v]


def _grid_ticks(axis, values):
    """Ticks of ``axis`` at the grid values, labelled compactly; beyond _MAX_TICKS values every k-th one is
    labelled (to 5 % of its step) and every value gets a minor tick."""
    v = np.asarray(values, float)
    step = int(np.ceil(v.size / _MAX_TICKS))
    axis.set_ticks(v[::step], _ticklabels(v[::step], 0.01 if step == 1 else 0.05))
    axis.set_ticks(v if step > 1 else [], minor=True)


def _positive(v):
    v = np.asarray(v, float).copy()
    v[~(np.isfinite(v) & (v > 0))] = np.nan
    return v


def _runs(mask):
    """(start, stop) index pairs of the True runs of a boolean sequence."""
    out, start = [], None
    for i, m in enumerate(list(mask) + [False]):
        if m and start is None:
            start = i
        elif not m and start is not None:
            out.append((start, i))
            start = None
    return out


def _isolated(finite):
    """Boolean mask: finite points whose neighbours are both missing (a line through them draws nothing)."""
    f = np.asarray(finite, bool)
    left = np.concatenate([[False], f[:-1]])
    right = np.concatenate([f[1:], [False]])
    return f & ~left & ~right


def _edges(values):
    """Cell edges around sorted centre values (midpoints; half a step beyond the ends)."""
    v = np.asarray(values, float)
    if v.size == 1:
        h = 0.5 * abs(v[0]) if v[0] != 0 else 0.5
        return np.array([v[0] - h, v[0] + h])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def curve_plot(path, x, cols, passes, diverged, gain, title, best=None):
    """Bound-versus-gain curves over one gain (x sorted); ``passes``: the points that pass the sweep checks;
    ``best``: the index (into x) of the best point, marked with a star, or None.

    Writes ``path`` (unless None); returns the Figure and {"bound_inf": n, "bound_unknown": n, "bound_isolated": n}
    (points where the bound estimate is infinite / unknown, finite points of it without a finite neighbour)."""
    from matplotlib.lines import Line2D

    x = np.asarray(x, float)
    fig = _report_figure(4.5)
    ax = fig.add_subplot()
    edges = _edges(x)
    for a, b in _runs(passes):
        ax.axvspan(edges[a], edges[b], color="tab:green", alpha=0.15, lw=0,
                   label=PASS_REGION if a == _runs(passes)[0][0] else None)
    any_line = False
    for name, label, style in _CURVES:
        y = _positive(cols[name])
        if np.isfinite(y).any():
            ax.plot(x, y, label=label, ms=4, **style)
            iso = _isolated(np.isfinite(y))
            if iso.any():       # a line draws nothing through a point without neighbours: a large marker instead
                ax.plot(x[iso], y[iso], ls="none", marker=style["marker"], color=style["color"], ms=9, mec="k",
                        mew=0.8, zorder=3)
            any_line = True
    ax.set_yscale("log" if any_line else "linear")
    if passes.any():
        yc = _positive(cols["tail_max_xi"])
        ax.plot(x[passes], yc[passes], ls="none", marker="o", mfc="none", mec="tab:green", ms=13,
                mew=1.8, zorder=3.5, label=f"point: {SWEEP_PASS_NAME}")
    bound = np.asarray(cols["bound_estimate"], float)
    inf_b, nan_b = np.isinf(bound), np.isnan(bound)
    iso_b = _isolated(np.isfinite(_positive(bound)))
    if inf_b.any():
        ax.plot(x[inf_b], np.ones(inf_b.sum()), ls="none", marker="^", color="C3", ms=8,
                transform=ax.get_xaxis_transform(), clip_on=False, label="bound estimate = inf")
    if inf_b.any() or nan_b.any():
        why = ", ".join(s for s in (f"inf at {int(inf_b.sum())}" if inf_b.any() else "",
                                    f"unknown at {int(nan_b.sum())}" if nan_b.any() else "") if s)
        extra = "\n(isolated finite values: large ^)" if iso_b.any() else ""
        ax.add_line(Line2D([], [], ls="none",           # a note in the legend, no symbol
                           label=f"bound curve broken: not finite\n({why} of {x.size} points){extra}"))
    if diverged.any():
        ax.plot(x[diverged], np.full(diverged.sum(), 0.02), ls="none", marker="x", color="k", ms=8, mew=2,
                transform=ax.get_xaxis_transform(), label="diverged")
    if best is not None:
        yb = _positive(cols["tail_mean_xi"])[best]
        if np.isfinite(yb):
            ax.plot([x[best]], [yb], ls="none", marker="*", color="orange", mec="k", ms=16, zorder=4,
                    label=BEST_POINT)
        ax.axvline(x[best], color="orange", ls="-", lw=1, alpha=0.8, zorder=1)
    if x.size <= 3 * _MAX_TICKS:
        _grid_ticks(ax.xaxis, x)
        ax.set_xlim(edges[0], edges[-1])
    ax.set_xlabel(gain)
    ax.set_ylabel("bound")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    legend(ax)                              # beside the axes, never over the curves
    return _save(fig, path), {"bound_inf": int(inf_b.sum()), "bound_unknown": int(nan_b.sum()),
                              "bound_isolated": int(iso_b.sum())}


def curve_caption(info):
    """The sentence of a curve's caption about the bound estimate's gaps ("" when it is finite everywhere)."""
    if not (info["bound_inf"] or info["bound_unknown"]):
        return ""
    iso = (f"; {info['bound_isolated']} finite value(s) without a finite neighbour drawn as large ^ markers"
           if info["bound_isolated"] else "")
    return (f" The bound estimate curve is broken where the estimate is not finite (infinite at {info['bound_inf']} "
            f"point(s), where a factor of the proof's bound, |1 - l3| or eps2, is >= 1; unknown at "
            f"{info['bound_unknown']}, where a run diverged){iso}.")


def _grid2d(sweep, gx, gy, name, rows=None):
    """The values of column ``name`` on the (gy, gx) grid (NaN where no grid point)."""
    rows = np.arange(sweep.n_points) if rows is None else rows
    xs, ys = np.unique(sweep.columns[gx][rows]), np.unique(sweep.columns[gy][rows])
    z = np.full((ys.size, xs.size), np.nan)
    ix = np.searchsorted(xs, sweep.columns[gx][rows])
    iy = np.searchsorted(ys, sweep.columns[gy][rows])
    z[iy, ix] = sweep.columns[name][rows]
    return xs, ys, z


def _outline_segments(mask, xe, ye):
    """Line segments along the cell edges that separate True cells from the rest (or the grid's border)."""
    ny, nx = mask.shape
    pad = np.zeros((ny + 2, nx + 2), bool)
    pad[1:-1, 1:-1] = mask
    segs = []
    # vertical edges: between column j-1 and j (j = 0..nx)
    dv = pad[1:-1, 1:] != pad[1:-1, :-1]
    for i, j in zip(*np.nonzero(dv)):
        segs.append([(xe[j], ye[i]), (xe[j], ye[i + 1])])
    dh = pad[1:, 1:-1] != pad[:-1, 1:-1]
    for i, j in zip(*np.nonzero(dh)):
        segs.append([(xe[j], ye[i]), (xe[j + 1], ye[i])])
    return segs


def _inset(edges, frac=0.012):
    """The cell edges with the two outer ones moved inwards by ``frac`` of the span: an outline along the grid's
    border is then drawn inside the frame, not hidden under it."""
    e = np.array(edges, float)
    d = frac * (e[-1] - e[0])
    e[0] += d
    e[-1] -= d
    return e


def _colour_norm(values):
    """(norm, scale) of a heatmap's colour bar: :func:`rmfac.plot.figures.choose_scale` of the positive finite values
    ("log" only when they span more than DECADES decades), (None, None) when there is none."""
    from matplotlib.colors import LogNorm, Normalize

    v = np.asarray(values, float)
    v = v[np.isfinite(v) & (v > 0)]
    if not v.size:
        return None, None
    lo, hi = float(v.min()), float(v.max())
    scale = choose_scale(v)
    if scale == "log":
        return LogNorm(vmin=lo, vmax=hi), scale
    if hi == lo:
        pad = 0.05 * abs(lo) or 0.5
        lo, hi = lo - pad, hi + pad
    return Normalize(vmin=lo, vmax=hi), scale


def _colour_ticks(cbar, scale):
    """Readable colour-bar ticks: plain decimals on a linear bar; on a log bar 10^k, with 2 x and 5 x 10^k added
    when fewer than 4 decades are labelled."""
    from matplotlib.ticker import LogFormatterSciNotation, LogLocator, NullFormatter, ScalarFormatter

    if scale == "log":
        lo, hi = cbar.norm.vmin, cbar.norm.vmax
        decades = np.floor(np.log10(hi)) - np.ceil(np.log10(lo)) + 1
        subs = (1.0,) if decades >= 4 else (1.0, 2.0, 5.0)
        cbar.locator = LogLocator(base=10, subs=subs, numticks=12)
        cbar.formatter = LogFormatterSciNotation(base=10, labelOnlyBase=False, minor_thresholds=(np.inf, np.inf))
        cbar.minorformatter = NullFormatter()
    else:
        f = ScalarFormatter(useOffset=False)
        f.set_scientific(False)
        cbar.formatter = f
    cbar.update_ticks()


def heatmap(path, sweep, gx, gy, name):
    """Heatmap of one column over two gains; the region passing the sweep checks outlined, diverged cells hatched,
    the best point starred.

    Writes ``path`` (unless None); returns the Figure and {"cells": cells with a grid point (finite value or not),
    "shape": (ny, nx), "scale": "linear" / "log" / None (no finite value), "passing": cells that pass the sweep
    checks}."""
    import matplotlib
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Patch, Rectangle

    xs, ys, z = _grid2d(sweep, gx, gy, name)
    _, _, has = _grid2d(sweep, gx, gy, "point")
    _, _, passes = _grid2d(sweep, gx, gy, SWEEP_PASS)
    _, _, div = _grid2d(sweep, gx, gy, "diverged")
    xe, ye = _edges(xs), _edges(ys)
    fig = _report_figure(5.5)
    ax = fig.add_subplot()
    zp = np.ma.masked_invalid(_positive(z))
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="#d0d0d0")
    norm, scale = _colour_norm(zp.compressed())
    mesh = ax.pcolormesh(xe, ye, zp, cmap=cmap, norm=norm, shading="flat")
    label = f"{column_name(name)}  [{name}]"
    if scale is not None:
        cbar = fig.colorbar(mesh, ax=ax, label=label + ("  (log scale)" if scale == "log" else ""))
        _colour_ticks(cbar, scale)
    on = passes == 1
    n_on, n_cells = int(on.sum()), int(np.isfinite(has).sum())
    segs = _outline_segments(on, _inset(xe), _inset(ye))
    region = PASS_REGION + (f"\n(all {n_on} points: outline just inside the frame)" if n_on == n_cells
                            else f" ({n_on} of {n_cells} points)")
    if segs:                                # above the mesh, the hatching and the frame
        ax.add_collection(LineCollection(segs, colors="red", linewidths=2.0, zorder=3))
    dmask = ~(div == 0) & np.isfinite(has)
    dcells = [Rectangle((xe[j], ye[i]), xe[j + 1] - xe[j], ye[i + 1] - ye[i]) for i, j in zip(*np.nonzero(dmask))]
    if dcells:
        ax.add_collection(PatchCollection(dcells, facecolor="none", edgecolor="white", hatch="xx", linewidth=0))
    b = sweep.best(1)
    if b.size:
        ax.plot(sweep.columns[gx][b], sweep.columns[gy][b], marker="*", color="orange", mec="k", ms=16, ls="none",
                zorder=4, label=BEST_POINT)
    _grid_ticks(ax.xaxis, xs)
    _grid_ticks(ax.yaxis, ys)
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_xlabel(gx)
    ax.set_ylabel(gy)
    ax.set_title(f"{column_name(name)} over ({gx}, {gy}): {xs.size} x {ys.size} cells", fontsize=10)
    handles = []
    if segs:
        handles.append(matplotlib.lines.Line2D([], [], color="red", lw=2, label=region))
    if dcells:
        handles.append(Patch(facecolor="#d0d0d0", edgecolor="white", hatch="xx", lw=0, label=DIVERGED_CELLS))
    if (~np.isfinite(zp.filled(np.nan)) & ~dmask & np.isfinite(has)).any():
        handles.append(Patch(facecolor="#d0d0d0", label="no finite value"))
    handles += [h for h in ax.get_legend_handles_labels()[0]]
    if handles:                             # below the axes: the colour bar is beside them
        ax.legend(handles=handles, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.11),
                  ncol=min(len(handles), 2), frameon=False)
    return _save(fig, path), {"cells": n_cells, "shape": z.shape, "scale": scale, "passing": n_on}


def scatter_plot(path, sweep):
    """Measured tail max ||xi_i|| against the theoretical bound estimate, with y = x.

    Writes ``path`` (unless None); returns the Figure and the number of points drawn."""
    c = sweep.columns
    x, y = _positive(c["bound_estimate"]), _positive(c["tail_max_xi"])
    ok = np.isfinite(x) & np.isfinite(y)
    passes = sweep.passes
    div = sweep.diverged
    fig = _report_figure(5.5)
    ax = fig.add_subplot()
    for m, lab, st in ((ok & ~passes & ~div, "fails a sweep check", dict(marker="o", color="C0", alpha=0.6)),
                       (ok & passes & ~div, SWEEP_PASS_NAME, dict(marker="o", color="tab:green")),
                       (ok & div, "diverged", dict(marker="x", color="k"))):
        if m.any():
            ax.plot(x[m], y[m], ls="none", ms=5, label=lab, **st)
    if ok.any():
        lo = min(x[ok].min(), y[ok].min()) / 2
        hi = max(x[ok].max(), y[ok].max()) * 2
        ax.plot([lo, hi], [lo, hi], color="gray", ls="--", label="y = x")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(lo, hi)
        ax.set_ylim(lo, hi)
        legend(ax)
    else:
        ax.text(0.5, 0.5, "no point with a finite bound estimate and tail max", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_xlabel(COLUMN_NAMES["bound_estimate"])
    ax.set_ylabel(f"measured {COLUMN_NAMES['tail_max_xi']}")
    ax.set_title(f"measured vs theoretical: {int(ok.sum())} of {sweep.n_points} points", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    return _save(fig, path), int(ok.sum())
