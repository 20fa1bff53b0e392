"""The figures of the sweep report (matplotlib, PNG): bound-versus-gain curves, heatmaps, measured versus theory.

Each function draws one figure into a file. The points that pass the sweep checks
(:data:`analysis.verdicts.SWEEP_PASS`; not "certified": see :mod:`analysis.sweep`) are marked in
every figure under the name :data:`analysis.verdicts.SWEEP_PASS_NAME`.
"""
from __future__ import annotations

import numpy as np

from rmfac.plotting import legend

from .sweep import SWEEP_PASS, SWEEP_PASS_NAME

# the measured / theoretical series of the bound-versus-gain curves: column, label, style
_CURVES = (("tail_max_xi", "tail max ||xi||", dict(color="C0", ls="-", marker="o")),
           ("tail_mean_xi", "tail mean ||xi||", dict(color="C0", ls="--", marker=".")),
           ("tail_max_chit", "tail max ||chi-tilde||", dict(color="C1", ls="-", marker="s")),
           ("tail_mean_chit", "tail mean ||chi-tilde||", dict(color="C1", ls="--", marker=".")),
           ("bound_estimate", "bound estimate (theory)", dict(color="C3", ls="-", marker="^")))

#: the legend of the region of grid points that pass the sweep checks
PASS_REGION = f"region: {SWEEP_PASS_NAME}"


def _figure(w=7.0, h=4.5):
    """A figure of w x h inches at 160 dpi: 1120 pixels wide for 7 inches, the width of the page's column."""
    from matplotlib.figure import Figure
    return Figure(figsize=(w, h), dpi=160, layout="constrained")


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


def _edges(values):
    """Cell edges around sorted centre values (midpoints; half a step beyond the ends)."""
    v = np.asarray(values, float)
    if v.size == 1:
        h = 0.5 * abs(v[0]) if v[0] != 0 else 0.5
        return np.array([v[0] - h, v[0] + h])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def _curve_plot(path, x, cols, passes, diverged, gain, title):
    """Bound-versus-gain curves over one gain (x sorted); ``passes``: the points that pass the sweep checks."""
    fig = _figure()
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
            any_line = True
    ax.set_yscale("log" if any_line else "linear")
    if passes.any():
        yc = _positive(cols["tail_max_xi"])
        ax.plot(x[passes], yc[passes], ls="none", marker="o", mfc="none", mec="tab:green", ms=9,
                mew=1.5, label=f"point: {SWEEP_PASS_NAME}")
    inf_b = np.isinf(cols["bound_estimate"])
    if inf_b.any():
        ax.plot(x[inf_b], np.ones(inf_b.sum()), ls="none", marker="^", color="C3", ms=8,
                transform=ax.get_xaxis_transform(), clip_on=False, label="bound estimate = inf")
    if diverged.any():
        ax.plot(x[diverged], np.full(diverged.sum(), 0.02), ls="none", marker="x", color="k", ms=8, mew=2,
                transform=ax.get_xaxis_transform(), label="diverged")
    ax.set_xlabel(gain)
    ax.set_ylabel("bound")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    legend(ax)                              # beside the axes, never over the curves
    fig.savefig(path)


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


def _heatmap(path, sweep, gx, gy, name):
    """Heatmap of one column over two gains; the region passing the sweep checks outlined, diverged cells hatched.

    Returns the number of cells drawn with a grid point (finite or not)."""
    import matplotlib
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    xs, ys, z = _grid2d(sweep, gx, gy, name)
    _, _, has = _grid2d(sweep, gx, gy, "point")
    _, _, passes = _grid2d(sweep, gx, gy, SWEEP_PASS)
    _, _, div = _grid2d(sweep, gx, gy, "diverged")
    xe, ye = _edges(xs), _edges(ys)
    fig = _figure(7.0, 5.5)
    ax = fig.add_subplot()
    zp = np.ma.masked_invalid(_positive(z))
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="#d0d0d0")
    norm = None
    if zp.count():
        lo, hi = float(zp.min()), float(zp.max())
        norm = LogNorm(vmin=lo, vmax=hi if hi > lo else lo * 10)
    mesh = ax.pcolormesh(xe, ye, zp, cmap=cmap, norm=norm, shading="flat")
    if zp.count():
        fig.colorbar(mesh, ax=ax, label=f"{name} (log)")
    segs = _outline_segments(passes == 1, xe, ye)
    if segs:
        ax.add_collection(LineCollection(segs, colors="red", linewidths=2.0, label=PASS_REGION))
    dcells = [Rectangle((xe[j], ye[i]), xe[j + 1] - xe[j], ye[i + 1] - ye[i])
              for i, j in zip(*np.nonzero(~(div == 0) & np.isfinite(has)))]
    if dcells:
        ax.add_collection(PatchCollection(dcells, facecolor="none", edgecolor="white", hatch="xx", linewidth=0))
        ax.plot([], [], ls="none", marker="s", mfc="none", mec="k", label="diverged (hatched)")
    b = sweep.best(1)
    if b.size:
        ax.plot(sweep.columns[gx][b], sweep.columns[gy][b], marker="*", color="orange", mec="k", ms=14, ls="none",
                label="best point")
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_xlabel(gx)
    ax.set_ylabel(gy)
    ax.set_title(f"{name} over ({gx}, {gy}): {xs.size} x {ys.size} cells", fontsize=10)
    if segs or dcells or b.size:
        ax.plot([], [], color="red", lw=2, label=PASS_REGION if segs else None)
        handles, labels = ax.get_legend_handles_labels()
        keep = {lab: h for h, lab in zip(handles, labels) if lab and not lab.startswith("_")}
        ax.legend(keep.values(), keep.keys(), fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13),
                  ncol=min(len(keep), 4), frameon=False)     # below the axes: the colour bar is beside them
    fig.savefig(path)
    return int(np.isfinite(has).sum()), z.shape


def _scatter(path, sweep):
    """Measured tail max ||xi|| against the theoretical bound estimate, with y = x."""
    c = sweep.columns
    x, y = _positive(c["bound_estimate"]), _positive(c["tail_max_xi"])
    ok = np.isfinite(x) & np.isfinite(y)
    passes = sweep.passes
    div = sweep.diverged
    fig = _figure(6.0, 5.0)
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
    ax.set_xlabel("bound estimate (theory)")
    ax.set_ylabel("measured tail max ||xi||")
    ax.set_title(f"measured vs theoretical: {int(ok.sum())} of {sweep.n_points} points", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    fig.savefig(path)
    return int(ok.sum())

