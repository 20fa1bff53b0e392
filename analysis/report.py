"""Bound-versus-gain reports from a sweep file (``rmfac report SWEEP.csv --out DIR``).

:func:`make_report` reads a sweep CSV (and the ``.json`` beside it, when there is one)
and writes ``DIR/index.html`` and ``DIR/report.md`` with the same content, with PNG
figures beside them: bound-versus-gain curves (1-D sweeps), heatmaps with the
certified region outlined (2-D sweeps), 1-D slices through the best point (more
gains), measured versus theoretical bound, the best grid points, every grid point,
the scenario and settings, and the certificate of the best point. The HTML is one
file with inline CSS, relative links to the figures and no network fetches, so the
folder opens offline and can be copied elsewhere.

The sweep CSV has a header row and one row per grid point: ``point``, one column per
swept gain (among eta, rho, lambda, mu, l1..l8), then the columns of
:data:`REQUIRED_COLUMNS` after ``point``. Empty cells are NaN; ``inf`` is allowed.

Examples
--------
>>> import csv, os, tempfile
>>> from analysis.report import REQUIRED_COLUMNS, make_report
>>> d = tempfile.mkdtemp()
>>> with open(os.path.join(d, "s.csv"), "w", newline="") as fh:
...     w = csv.writer(fh)
...     _ = w.writerow(["point", "eta"] + list(REQUIRED_COLUMNS[1:]))
...     for i, eta in enumerate([0.1, 0.2, 0.3]):
...         _ = w.writerow([i, eta, 0, 1, 1, 0.5, 1, 0.1, 2.0, 0.5 + i, 0.2 + i, 0.4, 0.1, 0.3, 50, 0.0])
>>> files = make_report(os.path.join(d, "s.csv"), os.path.join(d, "rep"), certify_best=False)
>>> sorted(os.path.basename(f) for f in files)[:3]
['bounds_eta.png', 'index.html', 'measured_vs_theory.png']
"""
from __future__ import annotations

import csv
import html
import json
import math
import os
import shutil

import numpy as np

from rmfac import gains as gains_registry
from rmfac.files import temp_folder

from .sweep import COLUMNS, GAINS

# the sweep file's contract is defined once, in analysis.sweep
GAIN_NAMES = GAINS
REQUIRED_COLUMNS = ("point",) + COLUMNS

_INT_COLUMNS = ("point", "seeds", "certified", "certified_observer", "certified_trajectory")

# the measured / theoretical series of the bound-versus-gain curves: column, label, style
_CURVES = (("tail_max_xi", "tail max ||xi||", dict(color="C0", ls="-", marker="o")),
           ("tail_mean_xi", "tail mean ||xi||", dict(color="C0", ls="--", marker=".")),
           ("tail_max_chit", "tail max ||chi-tilde||", dict(color="C1", ls="-", marker="s")),
           ("tail_mean_chit", "tail mean ||chi-tilde||", dict(color="C1", ls="--", marker=".")),
           ("bound_estimate", "bound estimate (theory)", dict(color="C3", ls="-", marker="^")))

N_BEST = 10


class Sweep:
    """A sweep file read by :func:`read_sweep`.

    Attributes
    ----------
    path : str
        The CSV file.
    gains : list of str
        The swept gains, in column order.
    columns : dict of str to ndarray
        Every column by name (floats; NaN for empty cells).
    settings : dict or None
        ``settings`` of the JSON file beside the CSV (None when missing or unreadable).
    settings_note : str
        Why the settings are unknown ("" when they are known).
    """

    def __init__(self, path, gains, columns, settings, settings_note):
        self.path = path
        self.gains = gains
        self.columns = columns
        self.settings = settings
        self.settings_note = settings_note

    @property
    def n_points(self):
        return len(self.columns["point"])

    def gain_values(self, name):
        """The sorted distinct values of one gain."""
        return np.unique(self.columns[name])

    @property
    def diverged(self):
        """Boolean mask: some seed diverged at the point."""
        d = self.columns["diverged"]
        return ~(d == 0)  # NaN counts as diverged

    def best(self, n=N_BEST):
        """Row indices of the ``n`` non-diverged points with the smallest finite tail_mean_xi."""
        v = self.columns["tail_mean_xi"]
        ok = np.flatnonzero(~self.diverged & np.isfinite(v))
        return ok[np.argsort(v[ok], kind="stable")][:n]


def _parse(text, path, line, col):
    t = text.strip()
    if t == "" or t.lower() in ("nan", "none", "null"):
        return math.nan
    try:
        return float(t)
    except ValueError:
        raise ValueError(f"{path}: line {line}, column {col!r}: {text!r} is not a number") from None


def read_sweep(sweep_csv):
    """Read a sweep CSV and the settings of the JSON file beside it.

    Parameters
    ----------
    sweep_csv : str or path-like
        ``SWEEP.csv``; ``SWEEP.json`` beside it is optional.

    Returns
    -------
    Sweep

    Raises
    ------
    ValueError
        Naming the file: missing file, not a sweep CSV, missing columns, bad values.

    Examples
    --------
    >>> import os, tempfile
    >>> from analysis.report import REQUIRED_COLUMNS, read_sweep
    >>> p = os.path.join(tempfile.mkdtemp(), "s.csv")
    >>> with open(p, "w") as fh:
    ...     _ = fh.write(",".join(["point", "mu"] + list(REQUIRED_COLUMNS[1:])) + "\\n")
    ...     _ = fh.write("0,1.0,0,1,1,0.5,1,0.1,inf,0.3,0.2,0.4,0.1,0.3,,0\\n")
    >>> s = read_sweep(p)
    >>> s.gains, float(s.columns["bound_estimate"][0]), s.settings is None
    (['mu'], inf, True)
    """
    path = os.fspath(sweep_csv)
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file")
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (UnicodeDecodeError, csv.Error) as e:
        raise ValueError(f"{path}: not a sweep CSV ({e})") from None
    if not rows or not rows[0]:
        raise ValueError(f"{path}: not a sweep CSV (empty file; expected a header row starting with 'point')")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise ValueError(f"{path}: not a sweep CSV: missing column(s) {', '.join(missing)}")
    gains = [h for h in header if h in GAIN_NAMES]
    if not gains:
        raise ValueError(f"{path}: not a sweep CSV: missing gain column(s) (expected one or more of "
                         f"{', '.join(GAIN_NAMES)})")
    if len(set(header)) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise ValueError(f"{path}: duplicate column(s) {', '.join(dup)}")
    body = [r for r in rows[1:] if any(c.strip() for c in r)]
    if not body:
        raise ValueError(f"{path}: no grid points (only a header row)")
    wanted = [c for c in header if c in REQUIRED_COLUMNS or c in gains]
    idx = {c: header.index(c) for c in wanted}
    columns = {c: np.empty(len(body)) for c in wanted}
    for k, r in enumerate(body):
        if len(r) != len(header):
            raise ValueError(f"{path}: line {k + 2}: {len(r)} fields, expected {len(header)}")
        for c in wanted:
            columns[c][k] = _parse(r[idx[c]], path, k + 2, c)
    for c in _INT_COLUMNS + tuple(gains):
        bad = np.flatnonzero(~np.isfinite(columns[c]))
        if bad.size:
            raise ValueError(f"{path}: line {bad[0] + 2}, column {c!r}: expected a number, got an empty cell or inf")
    settings, note = _read_settings(os.path.splitext(path)[0] + ".json")
    return Sweep(path, gains, columns, settings, note)


def _read_settings(json_path):
    if not os.path.isfile(json_path):
        return None, f"{os.path.basename(json_path)} not found beside the CSV"
    try:
        with open(json_path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError) as e:
        return None, f"{os.path.basename(json_path)} could not be read ({e})"
    s = data.get("settings") if isinstance(data, dict) else None
    if not isinstance(s, dict):
        return None, f"{os.path.basename(json_path)} has no 'settings' object"
    return s, ""


# ---------------------------------------------------------------------------------------------------------------
# figures

def _figure(w=7.0, h=4.5):
    from matplotlib.figure import Figure
    return Figure(figsize=(w, h), dpi=100, layout="constrained")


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


def _curve_plot(path, x, cols, certified, diverged, gain, title):
    """Bound-versus-gain curves over one gain (x sorted)."""
    fig = _figure()
    ax = fig.add_subplot()
    edges = _edges(x)
    for a, b in _runs(certified):
        ax.axvspan(edges[a], edges[b], color="tab:green", alpha=0.15, lw=0,
                   label="certified" if a == _runs(certified)[0][0] else None)
    any_line = False
    for name, label, style in _CURVES:
        y = _positive(cols[name])
        if np.isfinite(y).any():
            ax.plot(x, y, label=label, ms=4, **style)
            any_line = True
    ax.set_yscale("log" if any_line else "linear")
    if certified.any():
        yc = _positive(cols["tail_max_xi"])
        ax.plot(x[certified], yc[certified], ls="none", marker="o", mfc="none", mec="tab:green", ms=9,
                mew=1.5, label="certified point")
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
    ax.legend(fontsize=7, loc="best")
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
    """Heatmap of one column over two gains; certified region outlined, diverged cells hatched.

    Returns the number of cells drawn with a grid point (finite or not)."""
    import matplotlib
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    xs, ys, z = _grid2d(sweep, gx, gy, name)
    _, _, has = _grid2d(sweep, gx, gy, "point")
    _, _, cert = _grid2d(sweep, gx, gy, "certified")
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
    segs = _outline_segments(cert == 1, xe, ye)
    if segs:
        ax.add_collection(LineCollection(segs, colors="red", linewidths=2.0, label="certified region"))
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
        ax.plot([], [], color="red", lw=2, label="certified region" if segs else None)
        handles, labels = ax.get_legend_handles_labels()
        keep = {lab: h for h, lab in zip(handles, labels) if lab and not lab.startswith("_")}
        ax.legend(keep.values(), keep.keys(), fontsize=7, loc="upper right", framealpha=0.8)
    fig.savefig(path)
    return int(np.isfinite(has).sum()), z.shape


def _scatter(path, sweep):
    """Measured tail max ||xi|| against the theoretical bound estimate, with y = x."""
    c = sweep.columns
    x, y = _positive(c["bound_estimate"]), _positive(c["tail_max_xi"])
    ok = np.isfinite(x) & np.isfinite(y)
    cert = c["certified"] == 1
    div = sweep.diverged
    fig = _figure(6.0, 5.0)
    ax = fig.add_subplot()
    for m, lab, st in ((ok & ~cert & ~div, "not certified", dict(marker="o", color="C0", alpha=0.6)),
                       (ok & cert & ~div, "certified", dict(marker="o", color="tab:green")),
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
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no point with a finite bound estimate and tail max", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_xlabel("bound estimate (theory)")
    ax.set_ylabel("measured tail max ||xi||")
    ax.set_title(f"measured vs theoretical: {int(ok.sum())} of {sweep.n_points} points", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    fig.savefig(path)
    return int(ok.sum())


# ---------------------------------------------------------------------------------------------------------------
# the document: a list of blocks rendered to Markdown and to HTML

def _fmt(v):
    if isinstance(v, str):
        return v
    if v is None:
        return "-"
    v = float(v)
    if math.isnan(v):
        return "-"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if v == int(v) and abs(v) < 1e9:
        return str(int(v))
    return f"{v:.4g}"


def _yes(v):
    return "yes" if v == 1 else ("no" if v == 0 else "-")


def _toml(d, prefix=""):
    """A TOML rendering of a TOML-shaped dict (for display)."""
    lines, tables = [], []
    for k, v in d.items():
        if v is None:
            continue
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(e, dict) for e in v):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {json.dumps(v)}")
    for k, v in tables:
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            sub = _toml(v, name + ".")
            lines += ["", f"[{name}]"] + sub
        else:
            for e in v:
                lines += ["", f"[[{name}]]"] + _toml(e, name + ".")
    return lines


def _md_cell(s):
    return str(s).replace("|", "\\|").replace("\n", " ")


def _render_md(title, blocks):
    out = [f"# {title}", ""]
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out += [f"## {b[1]}", ""]
        elif kind == "p":
            out += [b[1], ""]
        elif kind == "list":
            out += [f"- {x}" for x in b[1]] + [""]
        elif kind == "pre":
            out += ["```", b[1], "```", ""]
        elif kind == "img":
            out += [f"![{b[2]}]({b[1]})", "", f"*{b[2]}*", ""]
        elif kind == "table":
            head, rows = b[1], b[2]
            out.append("| " + " | ".join(_md_cell(h) for h in head) + " |")
            out.append("|" + "|".join("---" for _ in head) + "|")
            out += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in rows]
            out.append("")
    return "\n".join(out)


_CSS = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1100px; color: #222; background: #fff; }
h1 { border-bottom: 2px solid #336; padding-bottom: .2em; }
h2 { color: #336; margin-top: 1.6em; }
table { border-collapse: collapse; margin: .5em 0; font-size: 90%; }
th, td { border: 1px solid #bbb; padding: 2px 8px; text-align: right; }
th { background: #e8eaf2; }
tr:nth-child(even) td { background: #f6f6f9; }
pre { background: #f4f4f4; border: 1px solid #ddd; padding: .6em; overflow-x: auto; font-size: 80%; }
figure { margin: 1em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-style: italic; font-size: 90%; }
.scroll { max-height: 30em; overflow-y: auto; display: inline-block; }
"""


def _render_html(title, blocks):
    e = html.escape
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">', f"<title>{e(title)}</title>",
           f"<style>{_CSS}</style>", "</head>", "<body>", f"<h1>{e(title)}</h1>"]
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append(f"<h2>{e(b[1])}</h2>")
        elif kind == "p":
            out.append(f"<p>{e(b[1])}</p>")
        elif kind == "list":
            out.append("<ul>" + "".join(f"<li>{e(str(x))}</li>" for x in b[1]) + "</ul>")
        elif kind == "pre":
            out.append(f"<pre>{e(b[1])}</pre>")
        elif kind == "img":
            out.append(f'<figure><img src="{e(b[1])}" alt="{e(b[2])}"><figcaption>{e(b[2])}</figcaption></figure>')
        elif kind == "table":
            head, rows = b[1], b[2]
            cls = ' class="scroll"' if len(rows) > 30 else ""
            out.append(f"<div{cls}><table><thead><tr>" + "".join(f"<th>{e(str(h))}</th>" for h in head)
                       + "</tr></thead><tbody>")
            out += ["<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>" for r in rows]
            out.append("</tbody></table></div>")
    out += ["</body>", "</html>", ""]
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------------------------
# the certificate of the best point

def _best_scenario(sweep, row):
    """The scenario of the sweep with the gains of one row applied, and a note on where it came from."""
    import rmfac
    from rmfac.scenario import scenario_from_dict

    s = sweep.settings or {}
    sc, note = None, ""
    if isinstance(s.get("scenario"), dict):
        try:
            sc = scenario_from_dict(s["scenario"], source=sweep.path)
            note = "scenario rebuilt from the settings' scenario dict"
        except Exception as e:  # noqa: BLE001 - fall back to the file
            note = f"the settings' scenario dict did not build ({e})"
    if sc is None and s.get("scenario_file"):
        sc = rmfac.load_scenario(s["scenario_file"])
        note = (note + "; " if note else "") + f"scenario loaded from {s['scenario_file']}"
    if sc is None:
        return None, note or "scenario unknown"
    c = sweep.columns
    changes = {}
    l = None if sc.controller.l is None else np.array(sc.controller.l, float)  # noqa: E741
    for g in sweep.gains:
        v = float(c[g][row])
        if g in gains_registry.OBSERVER:
            if l is None:
                l = np.array(gains_registry.PAPER_L)  # noqa: E741
            l[gains_registry.OBSERVER.index(g)] = v
        else:
            changes[gains_registry.GAINS[g].field] = v
    if l is not None and any(g in gains_registry.OBSERVER for g in sweep.gains):
        changes["l"] = l
    return sc.replace_controller(**changes), note


def _certificate_blocks(sweep, row):
    import rmfac

    from .certify import REQUIRED, certify

    sc, note = _best_scenario(sweep, row)
    if sc is None:
        return [("p", f"Certificate not computed: {note}.")]
    margin = (sweep.settings or {}).get("margin", 0.01)
    try:
        margin = float(margin)
    except (TypeError, ValueError):
        margin = 0.01
    res = rmfac.simulate(sc, engine="batch")
    cert = certify(res, margin=margin)
    gains = ", ".join(f"{g} = {_fmt(sweep.columns[g][row])}" for g in sweep.gains)
    blocks = [("p", f"Best point {_fmt(sweep.columns['point'][row])} ({gains}), {note}; one run of "
                    f"{sc.steps} steps with the scenario's own DoS on the batched engine, certified with "
                    f"margin {margin:g}."),
              ("p", f"Verdict: {cert.verdict}."
                    + ("" if not cert.failing else " Failing: " + "; ".join(cert.failing) + "."))]
    rows = []
    for name in dict.fromkeys(c["name"] for c in cert.conditions):
        cs = [c for c in cert.conditions if c["name"] == name]
        held = sum(c["holds"] for c in cs)
        where = "global" if all(c["agent"] is None for c in cs) else f"{held}/{len(cs)} agents"
        ms = [c["margin"] for c in cs if c["margin"] is not None]
        worst = [c["worst_step"] for c in cs if c["worst_step"] is not None]
        rows.append([name, "yes" if name in REQUIRED else "no", "holds" if held == len(cs) else "FAILS",
                     where if where == "global" else f"holds for {where}", _fmt(min(ms)) if ms else "-",
                     _fmt(worst[int(np.argmin(ms))]) if ms and len(worst) == len(ms) else "-"])
    blocks.append(("table", ["condition", "required", "status", "where", "smallest margin", "at step"], rows))
    blocks.append(("p", "Full per-agent table and notes:"))
    blocks.append(("pre", cert.table()))
    return blocks


# ---------------------------------------------------------------------------------------------------------------

def _point_row(sweep, i):
    c = sweep.columns
    return ([_fmt(c["point"][i])] + [_fmt(c[g][i]) for g in sweep.gains]
            + [_fmt(c["tail_mean_xi"][i]), _fmt(c["tail_max_xi"][i]), _fmt(c["tail_mean_chit"][i]),
               _fmt(c["tail_max_chit"][i]), _fmt(c["bound_estimate"][i]), _yes(c["certified"][i]),
               _yes(c["certified_observer"][i]), _yes(c["certified_trajectory"][i]), _fmt(c["gamma_margin"][i]),
               _fmt(c["tail_rms_tracking"][i]), _fmt(c["settling_step"][i]), _fmt(c["diverged"][i])])


def _point_head(sweep):
    return (["point"] + list(sweep.gains)
            + ["tail mean ||xi||", "tail max ||xi||", "tail mean ||chit||", "tail max ||chit||", "bound estimate",
               "certified", "cert. observer", "cert. trajectory", "gamma margin", "RMS tracking", "settling step",
               "diverged"])


def _settings_blocks(sweep):
    s = sweep.settings
    if s is None:
        return [("p", f"Settings: unknown ({sweep.settings_note})."),
                ("p", "Grid (from the CSV): " + "; ".join(
                    f"{g}: {sweep.gain_values(g).size} values in [{_fmt(sweep.gain_values(g)[0])}, "
                    f"{_fmt(sweep.gain_values(g)[-1])}]" for g in sweep.gains))]
    items = []
    for k in ("scenario_file", "seeds", "margin", "dos_mean_on", "dos_mean_off", "version", "elapsed_s"):
        v = s.get(k, "unknown")
        items.append(f"{k}: {v if isinstance(v, str) else ('-' if v is None else _fmt(v))}")
    grid = s.get("grid")
    if isinstance(grid, dict):
        for g, vals in grid.items():
            try:
                a = np.asarray(vals, float)
                items.append(f"grid {g}: {a.size} values in [{_fmt(a.min())}, {_fmt(a.max())}]")
            except (TypeError, ValueError):
                items.append(f"grid {g}: {vals}")
    for k, v in s.items():
        if k not in ("scenario_file", "seeds", "margin", "dos_mean_on", "dos_mean_off", "version", "elapsed_s",
                     "grid", "scenario"):
            items.append(f"{k}: {json.dumps(v) if not isinstance(v, str) else v}")
    blocks = [("list", items)]
    if isinstance(s.get("scenario"), dict):
        blocks += [("p", "Scenario (TOML):"), ("pre", "\n".join(_toml(s["scenario"])).strip())]
    else:
        blocks.append(("p", "Scenario: unknown (no scenario dict in the settings)."))
    return blocks


def _slice_rows(sweep, gain, best_row):
    """Rows where every other gain equals the best point's, sorted by ``gain``."""
    c = sweep.columns
    m = np.ones(sweep.n_points, bool)
    for g in sweep.gains:
        if g != gain:
            m &= c[g] == c[g][best_row]
    rows = np.flatnonzero(m)
    return rows[np.argsort(c[gain][rows], kind="stable")]


def _build(sweep, tmp, certify_best):
    """Write the figures into ``tmp``; return the document blocks and the figure files."""
    c = sweep.columns
    figs, blocks = [], []
    n, gains = sweep.n_points, sweep.gains
    best = sweep.best(N_BEST)
    anchor = int(best[0]) if best.size else int(np.nanargmin(np.where(np.isfinite(c["tail_mean_xi"]),
                                                                      c["tail_mean_xi"], np.inf)))
    n_cert, n_div = int((c["certified"] == 1).sum()), int(sweep.diverged.sum())
    shape = " x ".join(str(sweep.gain_values(g).size) for g in gains)
    blocks += [("h", "Summary"),
               ("list", [f"sweep file: {os.path.basename(sweep.path)}",
                         f"gains swept: {', '.join(gains)} ({shape} values)",
                         f"grid points: {n}", f"certified points: {n_cert}",
                         f"points where some seed diverged: {n_div}",
                         "best point (smallest tail mean ||xi|| among non-diverged): "
                         + (f"point {_fmt(c['point'][best[0]])}, " + ", ".join(
                             f"{g} = {_fmt(c[g][best[0]])}" for g in gains) if best.size else "none")])]

    def add_fig(name, caption):
        figs.append(os.path.join(tmp, name))
        blocks.append(("img", name, caption))

    if len(gains) == 1:
        g = gains[0]
        order = np.argsort(c[g], kind="stable")
        blocks.append(("h", f"Bound versus {g}"))
        name = f"bounds_{g}.png"
        _curve_plot(os.path.join(tmp, name), c[g][order], {k: v[order] for k, v in c.items()},
                    c["certified"][order] == 1, sweep.diverged[order], g,
                    f"bounds versus {g} ({n} points; log scale)")
        add_fig(name, f"Measured tail max / mean of ||xi|| and ||chi-tilde|| and the theoretical bound estimate "
                      f"versus {g} (log scale); certified points shaded green and circled; diverged points "
                      f"marked x at the bottom; an infinite bound estimate marked ^ at the top.")
    elif len(gains) == 2:
        gx, gy = gains
        blocks.append(("h", f"Heatmaps over ({gx}, {gy})"))
        for col in ("tail_mean_xi", "tail_max_xi"):
            name = f"heatmap_{col}.png"
            cells, zshape = _heatmap(os.path.join(tmp, name), sweep, gx, gy, col)
            add_fig(name, f"{col} over {gx} (x) and {gy} (y), log colour scale: heatmap cells: {zshape[1]} x "
                          f"{zshape[0]} = {zshape[0] * zshape[1]} ({cells} with a grid point); certified region "
                          f"outlined in red; diverged cells hatched; grey = no finite value; star = best point.")
    if len(gains) >= 2:
        blocks.append(("h", "1-D slices through the best point"))
        blocks.append(("p", "Each slice varies one gain with the others held at the best point's values ("
                            + ", ".join(f"{g} = {_fmt(c[g][anchor])}" for g in gains) + ")."))
        for g in gains:
            rows = _slice_rows(sweep, g, anchor)
            name = f"slice_{g}.png"
            _curve_plot(os.path.join(tmp, name), c[g][rows], {k: v[rows] for k, v in c.items()},
                        c["certified"][rows] == 1, sweep.diverged[rows], g,
                        f"slice over {g} through point {_fmt(c['point'][anchor])} ({rows.size} points)")
            add_fig(name, f"Slice over {g} ({rows.size} points): bounds as in the 1-D curves (log scale).")

    blocks.append(("h", "Measured versus theoretical bound"))
    n_sc = _scatter(os.path.join(tmp, "measured_vs_theory.png"), sweep)
    add_fig("measured_vs_theory.png", f"Measured tail max ||xi|| against the bound estimate, log-log, with y = x: "
                                      f"{n_sc} of {n} points have both finite and positive (points below the line "
                                      f"are covered by the estimate).")
    n_inf = int(np.isinf(c["bound_estimate"]).sum())
    n_nan = int(np.isnan(c["bound_estimate"]).sum())
    covered = np.isfinite(c["bound_estimate"]) & (c["tail_max_xi"] <= c["bound_estimate"])
    blocks.append(("p", f"The bound estimate covers the measured tail max ||xi|| at {int(covered.sum())} of {n} "
                        f"points; it is infinite at {n_inf} and unknown at {n_nan}."))

    blocks.append(("h", f"Best grid points (top {N_BEST} by tail mean ||xi||, non-diverged)"))
    if best.size:
        blocks.append(("table", ["rank"] + _point_head(sweep),
                       [[str(r + 1)] + _point_row(sweep, i) for r, i in enumerate(best)]))
    else:
        blocks.append(("p", "No non-diverged grid point with a finite tail mean ||xi||."))

    blocks.append(("h", "Certificate of the best point"))
    if not certify_best:
        blocks.append(("p", "Not computed (certify_best=False)."))
    elif not best.size:
        blocks.append(("p", "Not computed: no best point."))
    elif sweep.settings is None:
        blocks.append(("p", f"Not computed: the scenario is unknown ({sweep.settings_note})."))
    else:
        blocks += _certificate_blocks(sweep, int(best[0]))

    blocks.append(("h", "Scenario and settings"))
    blocks += _settings_blocks(sweep)

    blocks.append(("h", f"All grid points ({n})"))
    blocks.append(("table", _point_head(sweep), [_point_row(sweep, i) for i in range(n)]))
    return blocks, figs


def make_report(sweep_csv, out_dir, certify_best=True):
    """Write the report of a sweep: ``out_dir/index.html``, ``out_dir/report.md`` and PNG figures.

    Everything is written into a temporary folder beside ``out_dir`` and moved into place at the
    end, so a failure leaves nothing half-written. An existing ``out_dir`` is kept; the report's
    files in it are replaced and other files are left alone.

    Parameters
    ----------
    sweep_csv : str or path-like
        The sweep CSV (``SWEEP.json`` beside it, with the settings, is optional).
    out_dir : str or path-like
        The report folder (created if missing).
    certify_best : bool
        Run the best point once (the scenario's own DoS) and include its certificate; needs the
        scenario in the settings. Takes one simulation plus :func:`analysis.certify`.

    Returns
    -------
    list of str
        The files written (absolute paths): the figures, then ``report.md`` and ``index.html``.

    Raises
    ------
    ValueError
        A bad sweep file (naming the file and, for missing columns, the column) or an ``out_dir``
        that is not a folder; raised before anything is written.

    Examples
    --------
    >>> import csv, os, tempfile
    >>> from analysis.report import REQUIRED_COLUMNS, make_report
    >>> d = tempfile.mkdtemp()
    >>> with open(os.path.join(d, "s.csv"), "w", newline="") as fh:
    ...     w = csv.writer(fh)
    ...     _ = w.writerow(["point", "eta", "mu"] + list(REQUIRED_COLUMNS[1:]))
    ...     for i in range(4):
    ...         _ = w.writerow([i, 0.1 * (1 + i % 2), 1.0 + i // 2, 0, i % 2, 1, 0.5, 1, 0.1, 2.0, 1.0 + i,
    ...                         0.5 + i, 0.4, 0.1, 0.3, 50, 0.0])
    >>> files = make_report(os.path.join(d, "s.csv"), os.path.join(d, "rep"), certify_best=False)
    >>> [os.path.basename(f) for f in files if f.endswith(".png")][:2]
    ['heatmap_tail_mean_xi.png', 'heatmap_tail_max_xi.png']
    >>> "settings: unknown" in open(os.path.join(d, "rep", "report.md")).read().lower()
    True
    """
    sweep = read_sweep(sweep_csv)

    def fill(tmp):
        blocks, figs = _build(sweep, tmp, certify_best)
        title = f"rmfac sweep report: {os.path.basename(sweep.path)}"
        with open(os.path.join(tmp, "report.md"), "w", encoding="utf-8") as fh:
            fh.write(_render_md(title, blocks))
        with open(os.path.join(tmp, "index.html"), "w", encoding="utf-8") as fh:
            fh.write(_render_html(title, blocks))
        return [os.path.basename(f) for f in figs] + ["report.md", "index.html"]

    return write_folder(out_dir, fill)


def write_folder(out_dir, fill, stale=()):
    """Write a folder of files atomically: ``fill(tmp)`` writes them into a temporary folder beside
    ``out_dir`` and returns their names (pages last); the folder is then renamed into place, or, when
    ``out_dir`` exists, the files are moved in one by one with ``os.replace`` in that order (other files
    are left alone, except the names in ``stale`` that this run did not write, which are removed).
    Nothing is left behind on failure or Ctrl-C. Returns the absolute paths written."""
    out = os.path.abspath(os.fspath(out_dir))
    if os.path.exists(out) and not os.path.isdir(out):
        raise ValueError(f"out_dir: {out} exists and is not a folder")
    parent = os.path.dirname(out)
    if not os.path.isdir(parent):
        raise ValueError(f"out_dir: the parent folder {parent} does not exist")
    tmp = temp_folder(parent, f".{os.path.basename(out)}.tmp-")   # renamed into place: a new folder's mode
    try:
        names = fill(tmp)
        if not os.path.exists(out):
            os.rename(tmp, out)
        else:
            for nm in names:  # the pages last, so they never link to a missing figure
                os.replace(os.path.join(tmp, nm), os.path.join(out, nm))
            for nm in stale:
                if nm not in names and os.path.isfile(os.path.join(out, nm)):
                    os.unlink(os.path.join(out, nm))
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [os.path.join(out, nm) for nm in names]


def report_command(args):
    """``rmfac report SWEEP.csv --out DIR``: write the report; 0 on success, 2 on bad input.

    Parameters
    ----------
    args : argparse.Namespace
        ``file`` (the sweep CSV), ``out`` (the report folder) and optionally ``no_certify``.

    Returns
    -------
    int
        The exit status.

    Examples
    --------
    >>> import argparse
    >>> from analysis.report import report_command
    >>> report_command(argparse.Namespace(file="no-such-sweep.csv", out="rep"))
    2
    """
    from rmfac.cli import fail

    path = os.fspath(args.file)
    if not os.path.isfile(path):
        return fail(f"{path}: no such file")
    try:
        files = make_report(path, args.out, certify_best=not getattr(args, "no_certify", False))
    except ValueError as e:
        return fail(str(e))
    except OSError as e:
        return fail(f"{args.out}: {e.strerror or e}")
    out = os.path.dirname(files[-1])
    n_fig = sum(f.endswith(".png") for f in files)
    print(f"report written to {os.path.join(out, 'index.html')} (and report.md, {n_fig} figures)")
    return 0
