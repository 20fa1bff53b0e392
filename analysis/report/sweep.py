"""Bound-versus-gain reports from a sweep file (``rmfac report SWEEP.csv --out DIR``).

:func:`make_report` reads a sweep CSV (and the ``.json`` beside it, when there is one;
:mod:`rmfac.analysis.report.sweep_data`) and writes ``DIR/index.html`` and ``DIR/report.md`` with the same
content (:mod:`rmfac.analysis.report.document`, jinja2 templates), with PNG figures beside them
(:mod:`rmfac.analysis.report.sweep_figures`): bound-versus-gain curves (1-D sweeps), heatmaps with the region
passing the sweep checks outlined (2-D sweeps), 1-D slices through the best point (more gains),
measured versus theoretical bound, the best grid points, the full certificate of the best point,
the scenario and settings, and every grid point. A best point on the edge of the grid is flagged
with a warning. The HTML is one file with inline CSS, relative links to the figures and no network
fetches, so the folder opens offline and can be copied elsewhere.

A sweep checks three of the conditions of the proof at every point (:mod:`rmfac.analysis.sweeps`); the
report calls such a point one that *passes the sweep checks*. "Certified" is said only of the best
point, and only when its full certificate (:func:`rmfac.analysis.certify`) says so.

Examples
--------
>>> import csv, os, tempfile
>>> from rmfac.analysis.report.sweep import REQUIRED_COLUMNS, make_report
>>> d = tempfile.mkdtemp()
>>> with open(os.path.join(d, "s.csv"), "w", newline="") as fh:
...     w = csv.writer(fh)
...     _ = w.writerow(["point", "eta"] + list(REQUIRED_COLUMNS[1:]))
...     for i, eta in enumerate([0.1, 0.2, 0.3]):
...         _ = w.writerow([i, eta, 0, 1, 1, 1, 0.5, 1, 0.1, 2.0, 0.5 + i, 0.2 + i, 0.4, 0.1, 0.3, 50, 0.0])
>>> files = make_report(os.path.join(d, "s.csv"), os.path.join(d, "rep"), certify_best=False)
>>> sorted(os.path.basename(f) for f in files)[:3]
['bounds_eta.png', 'index.html', 'measured_vs_theory.png']
"""
from __future__ import annotations

import json
import os

import numpy as np
from rmfac.analysis.report.document import fmt, render_html, render_md, yes

# re-exported, not used here: REQUIRED_COLUMNS and read_sweep (the sweep file's contract)
from rmfac.analysis.report.sweep_data import N_BEST, REQUIRED_COLUMNS, read_sweep  # noqa: F401
from rmfac.analysis.report.sweep_figures import column_name, curve_caption, curve_plot, heatmap, scatter_plot
from rmfac.analysis.serialize import to_toml
from rmfac.analysis.sweeps import (
    GAMMA_CONTRACTS,
    OBSERVER_CONTRACTS,
    RUN_FINITE,
    SWEEP_CHECKS_TEXT,
    SWEEP_PASS,
    SWEEP_PASS_NAME,
)
from rmfac.analysis.verdicts import CERTIFIED, CHECKS

from rmfac.files import write_folder

__all__ = ["make_report"]


def _best_scenario(sweep, row):
    """The scenario of the sweep with the gains of one row applied, and a note on where it came from."""
    from rmfac.errors import ScenarioError
    from rmfac.model.scenario import scenario_from_dict

    # only the scenario embedded in the sweep's JSON: no path recorded there is ever opened
    s = sweep.settings or {}
    if not isinstance(s.get("scenario"), dict):
        return None, "the sweep's JSON holds no scenario: the best point cannot be re-run"
    try:
        sc = scenario_from_dict(s["scenario"], source=sweep.path)
    except (ScenarioError, ValueError, TypeError) as e:
        return None, f"the scenario in the sweep's JSON does not load ({str(e)[:200]})"
    note = "scenario rebuilt from the scenario embedded in the sweep's JSON"
    return sc.with_gains({g: float(sweep.columns[g][row]) for g in sweep.gains}), note


def _certificate_blocks(sweep, row, progress):
    """The certificate of grid point ``row`` (one run), and its verdict (None when not computed)."""
    from rmfac.analysis.certificates import certify

    import rmfac

    sc, note = _best_scenario(sweep, row)
    if sc is None:
        return [("p", f"Certificate not computed: {note}.")], None
    margin = (sweep.settings or {}).get("margin", 0.01)
    try:
        margin = float(margin)
    except (TypeError, ValueError):
        margin = 0.01
    progress(f"simulating the best point ({sc.steps} steps)")
    res = rmfac.simulate(sc, engine="batch")
    progress("certifying the best point (gamma, PPJM, eta-mu region, observer gain box SDP, DoS)")
    cert = certify(res, margin=margin)
    gains = ", ".join(f"{g} = {fmt(sweep.columns[g][row])}" for g in sweep.gains)
    from rmfac.cli.reproduce import dos_text

    resets = int(np.asarray(res.reset, dtype=bool).sum())
    T, N = res.reset.shape
    blocks = [("p", f"Best point {fmt(sweep.columns['point'][row])} ({gains}), {note}; one run of "
                    f"{sc.steps} steps with the scenario's own DoS on the batched engine, checked with "
                    f"margin {margin:g}."),
              ("p", f"DoS in this run: {dos_text(res)}. PPJM resets (eq11: Phi_i set back to Phi0 when "
                    f"||Phi_i|| < eps1, |du_i(k-1)| < eps2 or a sign changes): {resets} in {T * N} agent-steps "
                    f"({resets / max(T * N, 1):.1%}), {int(np.asarray(res.reset, dtype=bool)[0].sum())} of them at "
                    "k = 0 (du_i(-1) = 0 by construction); a share near 100 % means the estimate sits at Phi0 "
                    "rather than tracking the plant."),
              ("p", f"Verdict: {cert.verdict}. The conditions, as `rmfac certify` prints them (a per-agent "
                    "check's holds column counts the agents it holds for):")]
    blocks.append(("table", list(cert.COLUMNS), [list(r) for r in cert.rows()]))
    blocks.append(("pre", cert.after_table()))
    return blocks, cert.verdict


# ---------------------------------------------------------------------------------------------------------------

def _point_row(sweep, i):
    c = sweep.columns
    return ([fmt(c["point"][i])] + [fmt(c[g][i]) for g in sweep.gains]
            + [fmt(c["tail_mean_xi"][i]), fmt(c["tail_max_xi"][i]), fmt(c["tail_mean_chit"][i]),
               fmt(c["tail_max_chit"][i]), fmt(c["bound_estimate"][i]), yes(c[SWEEP_PASS][i]),
               yes(c[RUN_FINITE][i]), yes(c[OBSERVER_CONTRACTS][i]), yes(c[GAMMA_CONTRACTS][i]),
               fmt(c["gamma_margin"][i]), fmt(c["tail_rms_tracking"][i]), fmt(c["settling_step"][i]),
               fmt(c["diverged"][i])])


def _point_head(sweep):
    return (["point"] + list(sweep.gains)
            + ["tail mean ||xi||", "tail max ||xi||", "tail mean ||chit||", "tail max ||chit||", "bound estimate",
               SWEEP_PASS_NAME, CHECKS[RUN_FINITE], CHECKS[OBSERVER_CONTRACTS], CHECKS[GAMMA_CONTRACTS],
               "gamma margin", "RMS tracking", "settling step", "diverged"])


def _columns_text(sweep, rows):
    """Plain words for the columns of the best-points table whose values need them (settling, diverged)."""
    from rmfac.defaults import SETTLING_TOL

    tol = SETTLING_TOL
    settle = np.asarray(sweep.columns["settling_step"], dtype=float)[rows]
    scenario = sweep.settings.get("scenario") if isinstance(sweep.settings, dict) else None
    steps = scenario.get("steps") if isinstance(scenario, dict) else None
    run = f" (the {steps}-step run)" if isinstance(steps, int) else ""
    missing = int(np.sum(~np.isfinite(settle)))
    text = (f"settling step: the first step after which the largest tracking error over the agents stays <= {tol} "
            f"to the end of the run{run}, mean over the seeds; '-' means some seed's run never settles")
    if missing == len(rows):
        text += (f" (so at every point listed the tracking error is still above {tol} somewhere in the last steps: "
                 "the run ends before the agents settle, or they never do under this attack).")
    elif missing:
        text += f" ({missing} of the {len(rows)} points listed)."
    else:
        text += " (every point listed settles)."
    return (text + " diverged: the fraction of the point's runs (seeds) that diverged. The certificate below "
            "lists the DoS intervals and the PPJM resets of the best point's run.")


def _settings_blocks(sweep):
    s = sweep.settings
    if s is None:
        return [("p", f"Settings: unknown ({sweep.settings_note})."),
                ("p", "Grid (from the CSV): " + "; ".join(
                    f"{g}: {sweep.gain_values(g).size} values in [{fmt(sweep.gain_values(g)[0])}, "
                    f"{fmt(sweep.gain_values(g)[-1])}]" for g in sweep.gains))]
    items = []
    for k in ("scenario_file", "seeds", "margin", "dos_mean_on", "dos_mean_off", "version", "elapsed_s"):
        v = s.get(k, "unknown")
        items.append(f"{k}: {v if isinstance(v, str) else ('-' if v is None else fmt(v))}")
    grid = s.get("grid")
    if isinstance(grid, dict):
        for g, vals in grid.items():
            try:
                a = np.asarray(vals, float)
                items.append(f"grid {g}: {a.size} values in [{fmt(a.min())}, {fmt(a.max())}]")
            except (TypeError, ValueError):
                items.append(f"grid {g}: {vals}")
    for k, v in s.items():
        if k not in ("scenario_file", "seeds", "margin", "dos_mean_on", "dos_mean_off", "version", "elapsed_s",
                     "grid", "scenario"):
            items.append(f"{k}: {json.dumps(v) if not isinstance(v, str) else v}")
    blocks = [("list", items)]
    if isinstance(s.get("scenario"), dict):
        blocks += [("p", "Scenario (TOML):"), ("pre", to_toml(s["scenario"], skip_none=True).strip())]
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


def _n_figures(gains):
    """The number of figures of a report over ``gains``: the curves (1 gain) or 2 heatmaps and the slices
    (2 gains) or the slices (more), and the measured-versus-theory scatter."""
    return {1: 1, 2: 4}.get(len(gains), len(gains)) + 1


def _scheme(sweep):
    """The scheme of the sweep's scenario (the paper's, resilient, when the settings do not say)."""
    ctrl = ((sweep.settings or {}).get("scenario") or {}).get("controller") or {}
    return ctrl.get("scheme", "resilient") if isinstance(ctrl, dict) else "resilient"


def _not_applying(sweep):
    """(check key, why) for the sweep checks that do not apply to the sweep's scheme (from its settings)."""
    checks = (sweep.settings or {}).get("checks") or {}
    return [(k, v[len("does not apply: "):]) for k, v in checks.items()
            if isinstance(v, str) and v.startswith("does not apply: ") and k in CHECKS]


def _edge_warnings(sweep, row):
    """One warning per swept gain (with more than 2 values) where the best point lies on the edge of the grid."""
    return [("warn", f"the best point lies on the edge of the grid in {g} (= {side} {fmt(v)}): the optimum may lie "
                     f"outside; extend the grid") for g, side, v in sweep.edges_of(row)]


def _build(sweep, tmp, certify_best, progress):
    """Write the figures into ``tmp``; return the document blocks and the figure files."""
    c = sweep.columns
    figs, blocks = [], []
    n, gains = sweep.n_points, sweep.gains
    best = sweep.best(N_BEST)
    anchor = int(best[0]) if best.size else int(np.nanargmin(np.where(np.isfinite(c["tail_mean_xi"]),
                                                                      c["tail_mean_xi"], np.inf)))
    verdict = None
    if not certify_best:
        cert_blocks = [("p", "Not computed (certify_best=False).")]
    elif not best.size:
        cert_blocks = [("p", "Not computed: no best point.")]
    elif sweep.settings is None:
        cert_blocks = [("p", f"Not computed: the scenario is unknown ({sweep.settings_note}).")]
    elif _scheme(sweep) != "resilient":
        cert_blocks = [("p", f"Not computed: the certificate checks the conditions of the paper's proof, which is "
                             f"about the resilient scheme (its observers); this sweep's scheme is {_scheme(sweep)}.")]
    else:
        cert_blocks, verdict = _certificate_blocks(sweep, int(best[0]), progress)
    n_pass, n_div = int(sweep.passes.sum()), int(sweep.diverged.sum())
    shape = " x ".join(str(sweep.gain_values(g).size) for g in gains)
    blocks += [("h", "Summary"),
               ("list", [f"sweep file: {os.path.basename(sweep.path)}",
                         f"gains swept: {', '.join(gains)} ({shape} values)",
                         f"grid points: {n}", f"points that pass the sweep checks: {n_pass} of {n}",
                         f"points where some seed diverged: {n_div}",
                         "best point (smallest tail mean ||xi|| among non-diverged): "
                         + (f"point {fmt(c['point'][best[0]])}, " + ", ".join(
                             f"{g} = {fmt(c[g][best[0]])}" for g in gains) if best.size else "none"),
                         "full certificate of the best point: " + (verdict or "not computed")])]
    if best.size:
        blocks += _edge_warnings(sweep, int(best[0]))
    blocks.append(("p", f"A sweep checks three of the conditions of the proof at every grid point "
                        f"({SWEEP_CHECKS_TEXT}); a point where those that apply to its scheme hold "
                        f"{SWEEP_PASS_NAME}. That is not a certificate: a point is {CERTIFIED} only when every "
                        f"condition of the proof holds, which the full certificate (rmfac certify) decides; the "
                        f"best point's is below."))
    for key, why in _not_applying(sweep):
        blocks.append(("p", f"{CHECKS[key]}: does not apply to this sweep ({why}); its column is empty ('-')."))
    total = _n_figures(gains)

    def add_fig(name, caption):
        figs.append(os.path.join(tmp, name))
        blocks.append(("img", name, caption))

    def start_fig(name):
        progress(f"figure {len(figs) + 1}/{total}: {name}")
        return os.path.join(tmp, name)

    if len(gains) == 1:
        g = gains[0]
        order = np.argsort(c[g], kind="stable")
        blocks.append(("h", f"Bound versus {g}"))
        name = f"bounds_{g}.png"
        pos = np.flatnonzero(order == best[0]) if best.size else []
        _, info = curve_plot(start_fig(name), c[g][order], {k: v[order] for k, v in c.items()},
                              sweep.passes[order], sweep.diverged[order], g,
                              f"bounds versus {g} ({n} points; log scale)", best=int(pos[0]) if len(pos) else None)
        add_fig(name, f"Measured tail max / mean of ||xi_i|| and ||chi-tilde_i|| and the theoretical bound estimate "
                      f"versus {g} (log scale); points that pass the sweep checks shaded green and circled; diverged "
                      f"points marked x at the bottom; an infinite bound estimate marked ^ at the top; star = best "
                      f"point (smallest tail mean ||xi_i||).{curve_caption(info)}")
    elif len(gains) == 2:
        gx, gy = gains
        blocks.append(("h", f"Heatmaps over ({gx}, {gy})"))
        for col in ("tail_mean_xi", "tail_max_xi"):
            name = f"heatmap_{col}.png"
            _, info = heatmap(start_fig(name), sweep, gx, gy, col)
            cells, zshape = info["cells"], info["shape"]
            scale = {"log": "log colour scale", "linear": "linear colour scale"}.get(info["scale"], "no finite value")
            add_fig(name, f"{column_name(col)} ({col}) over {gx} (x) and {gy} (y), {scale}: heatmap cells: "
                          f"{zshape[1]} x {zshape[0]} = {zshape[0] * zshape[1]} ({cells} with a grid point); the "
                          f"region of the points that pass the sweep checks outlined in red ({info['passing']} of "
                          f"{cells}; drawn just inside the frame where it follows the grid's border); diverged cells "
                          f"hatched; grey = no finite value; star = best point.")
    if len(gains) >= 2:
        blocks.append(("h", "1-D slices through the best point"))
        blocks.append(("p", "Each slice varies one gain with the others held at the best point's values ("
                            + ", ".join(f"{g} = {fmt(c[g][anchor])}" for g in gains) + ")."))
        for g in gains:
            rows = _slice_rows(sweep, g, anchor)
            name = f"slice_{g}.png"
            fixed = ", ".join(f"{h} = {fmt(c[h][anchor])}" for h in gains if h != g)
            through = "best point" if best.size else f"no best point: point {fmt(c['point'][anchor])}"
            pos = np.flatnonzero(rows == anchor) if best.size else []
            _, info = curve_plot(start_fig(name), c[g][rows], {k: v[rows] for k, v in c.items()},
                                  sweep.passes[rows], sweep.diverged[rows], g,
                                  f"slice over {g} through {fixed} ({through}; {rows.size} points)",
                                  best=int(pos[0]) if len(pos) else None)
            add_fig(name, f"Slice over {g} at {fixed} ({rows.size} points): bounds as in the 1-D curves (log scale); "
                          f"{'star = best point.' if best.size else 'no best point.'}{curve_caption(info)}")

    blocks.append(("h", "Measured versus theoretical bound"))
    _, n_sc = scatter_plot(start_fig("measured_vs_theory.png"), sweep)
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
        blocks.append(("p", _columns_text(sweep, best)))
    else:
        blocks.append(("p", "No non-diverged grid point with a finite tail mean ||xi||."))

    blocks.append(("h", "Certificate of the best point"))
    blocks += cert_blocks

    blocks.append(("h", "Scenario and settings"))
    blocks += _settings_blocks(sweep)

    blocks.append(("h", f"All grid points ({n})"))
    blocks.append(("table", _point_head(sweep), [_point_row(sweep, i) for i in range(n)]))
    return blocks, figs


def make_report(sweep_csv, out_dir, certify_best=True, progress=None):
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
        scenario in the settings. Takes one simulation plus :func:`rmfac.analysis.certify`.
    progress : callable(str), optional
        Called with a short description at the start of each phase (each figure, the simulation
        and the certificate of the best point, writing the pages).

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
    >>> from rmfac.analysis.report.sweep import REQUIRED_COLUMNS, make_report
    >>> d = tempfile.mkdtemp()
    >>> with open(os.path.join(d, "s.csv"), "w", newline="") as fh:
    ...     w = csv.writer(fh)
    ...     _ = w.writerow(["point", "eta", "mu"] + list(REQUIRED_COLUMNS[1:]))
    ...     for i in range(4):
    ...         _ = w.writerow([i, 0.1 * (1 + i % 2), 1.0 + i // 2, 0, i % 2, 1, 1, 0.5, i % 2, 0.1, 2.0, 1.0 + i,
    ...                         0.5 + i, 0.4, 0.1, 0.3, 50, 0.0])
    >>> files = make_report(os.path.join(d, "s.csv"), os.path.join(d, "rep"), certify_best=False)
    >>> [os.path.basename(f) for f in files if f.endswith(".png")][:2]
    ['heatmap_tail_mean_xi.png', 'heatmap_tail_max_xi.png']
    >>> "settings: unknown" in open(os.path.join(d, "rep", "report.md")).read().lower()
    True
    """
    sweep = read_sweep(sweep_csv)
    progress = progress or (lambda message: None)

    def fill(tmp):
        blocks, figs = _build(sweep, tmp, certify_best, progress)
        progress("writing the pages")
        title = f"rmfac sweep report: {os.path.basename(sweep.path)}"
        with open(os.path.join(tmp, "report.md"), "w", encoding="utf-8") as fh:
            fh.write(render_md(title, blocks))
        with open(os.path.join(tmp, "index.html"), "w", encoding="utf-8") as fh:
            fh.write(render_html(title, blocks))
        return [os.path.basename(f) for f in figs] + ["report.md", "index.html"]

    return write_folder(out_dir, fill)


def report_command(args, progress=None):
    """``rmfac report SWEEP.csv --out DIR``: write the report; 0 on success, 2 on bad input.

    Parameters
    ----------
    args : argparse.Namespace
        ``file`` (the sweep CSV), ``out`` (the report folder) and optionally ``no_certify``.
    progress : callable(str), optional
        The status callback of :func:`make_report` (``rmfac report`` prints each phase to stderr).

    Returns
    -------
    int
        The exit status.

    Examples
    --------
    >>> import argparse
    >>> from rmfac.analysis.report.sweep import report_command
    >>> report_command(argparse.Namespace(file="no-such-sweep.csv", out="rep"))
    2
    """
    from rmfac.cli.commands import fail
    from rmfac.files import check_out_folder

    path = os.fspath(args.file)
    if not os.path.isfile(path):
        return fail(f"{path}: no such file")
    bad = check_out_folder(args.out)             # before the work (the best point's certificate)
    if bad:
        return fail(bad)
    try:
        files = make_report(path, args.out, certify_best=not getattr(args, "no_certify", False), progress=progress)
    except ValueError as e:
        return fail(str(e))
    except OSError as e:
        return fail(f"{args.out}: {e.strerror or e}")
    out = os.path.dirname(files[-1])
    n_fig = sum(f.endswith(".png") for f in files)
    print(f"report written to {os.path.join(out, 'index.html')} (and report.md, {n_fig} figures)")
    return 0
