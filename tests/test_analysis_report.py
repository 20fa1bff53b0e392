"""Tests of rmfac.analysis.report.sweep: sweep reports (HTML + Markdown + PNG figures)."""
import csv
import html
import json
import os
import re
import shutil
import subprocess
import types

import matplotlib.image as mpimg
import numpy as np
import pytest
from rmfac.analysis.report.sweep import REQUIRED_COLUMNS, make_report, read_sweep, report_command
from rmfac.analysis.report.sweep_figures import _grid2d
from rmfac.analysis.sweeps import GAMMA_CONTRACTS, OBSERVER_CONTRACTS, RUN_FINITE, SWEEP_PASS_NAME
from rmfac.analysis.verdicts import CERTIFIED, CHECKS, NOT_CERTIFIED, REQUIRED, SWEEP_CHECKS, SWEEP_PASS

import rmfac
from rmfac.cli.commands import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
LF = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples", "scenarios", "leader_follower.toml")
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None)


def _row(point, gains, rng, diverged=0.0, bound=None):
    """One synthetic sweep row: tail values depend smoothly on the gains."""
    s = sum(abs(v - 0.5) for v in gains.values())
    mean_xi = 0.05 + s + 0.01 * rng.random()
    checks = {RUN_FINITE: int(not diverged), OBSERVER_CONTRACTS: int(point % 3 != 1), GAMMA_CONTRACTS: int(s < 0.4)}
    row = {"point": point, **gains, "seeds": 0, SWEEP_PASS: min(checks.values()), **checks, "observer_radius": 0.45,
           "gamma_margin": 0.1 - s, "bound_estimate": 5 * mean_xi if bound is None else bound,
           "tail_max_xi": 2 * mean_xi, "tail_mean_xi": mean_xi, "tail_max_chit": 1.5 * mean_xi,
           "tail_mean_chit": 0.7 * mean_xi, "tail_rms_tracking": mean_xi, "settling_step": 40 + point,
           "diverged": diverged}
    if diverged:
        row.update(tail_max_xi=np.nan, tail_mean_xi=np.nan, tail_max_chit=np.nan, tail_mean_chit=np.nan,
                   tail_rms_tracking=np.nan, settling_step=np.nan, bound_estimate=np.inf)
        row.update({SWEEP_PASS: 0, GAMMA_CONTRACTS: 0})
    return row


def _cell(v):
    if isinstance(v, float) and np.isnan(v):
        return ""
    if isinstance(v, float) and np.isinf(v):
        return "inf"
    return v


def write_sweep(tmp_path, grid, name="SWEEP", json_too=True, diverged=(), steps=100):
    """A synthetic sweep CSV (+ JSON) over the product of ``grid``; ``diverged`` = point ids."""
    rng = np.random.default_rng(0)
    names = list(grid)
    mesh = np.meshgrid(*[grid[g] for g in names], indexing="ij")
    combos = np.stack([m.ravel() for m in mesh], axis=1)
    rows = [_row(i, dict(zip(names, map(float, c))), rng, diverged=1.0 if i in diverged else 0.0)
            for i, c in enumerate(combos)]
    csv_path = tmp_path / f"{name}.csv"
    header = ["point"] + names + list(REQUIRED_COLUMNS[1:])
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([_cell(r[h]) for h in header])
    if json_too:
        sc = rmfac.paper_scenario("leader-follower", steps=steps).to_dict()
        settings = {"scenario_file": None, "scenario": sc, "grid": {g: list(map(float, grid[g])) for g in names},
                    "seeds": 0, "margin": 0.01, "dos_mean_on": 20.0, "dos_mean_off": 200.0,
                    "version": rmfac.__version__, "elapsed_s": 1.5}
        jrows = [{k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in r.items()}
                 for r in rows]
        (tmp_path / f"{name}.json").write_text(json.dumps({"settings": settings, "rows": jrows}))
    return csv_path, rows


def _md_table(md, heading, head=False):
    """The body rows (and the head row, with ``head``) of the first Markdown table after the heading that starts
    with ``heading``."""
    part = md.split(f"## {heading}", 1)[1]
    lines = [ln for ln in part.split("\n## ")[0].splitlines() if ln.startswith("| ")]
    rows = [[c.strip().replace("\\|", "|") for c in ln.strip("|").split(" | ")] for ln in lines]
    return (rows[0], rows[1:]) if head else rows[1:]


def _html_last_table_first_cells(page):
    table = page.rsplit("<table>", 1)[1]
    return re.findall(r"<tr><td>([^<]*)</td>", table)


def _check_png(path):
    data = open(path, "rb").read()
    assert data[:8] == PNG_MAGIC, path
    assert len(data) > 5000, path
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    rgb = img[..., :3].reshape(-1, 3)
    assert np.mean(np.any(rgb < 0.95, axis=1)) > 0.02, f"{path} looks blank"


def _check_common(out, files, rows):
    assert os.path.isfile(out / "index.html") and os.path.isfile(out / "report.md")
    assert set(files) == {str(out / f) for f in os.listdir(out)}
    pngs = [f for f in files if f.endswith(".png")]
    assert any(f.endswith("measured_vs_theory.png") for f in pngs)
    for f in pngs:
        _check_png(f)
    md = (out / "report.md").read_text()
    page = (out / "index.html").read_text()
    # every grid point in both
    all_rows = _md_table(md, "All grid points")
    assert [int(r[0]) for r in all_rows] == [r["point"] for r in rows]
    assert [int(x) for x in _html_last_table_first_cells(page)] == [r["point"] for r in rows]
    # the best-points table: the 10 non-diverged points with the smallest tail mean xi
    ok = [r for r in rows if r["diverged"] == 0]
    expect = [r["point"] for r in sorted(ok, key=lambda r: r["tail_mean_xi"])][:10]
    head, best = _md_table(md, "Best grid points", head=True)
    assert [int(r[1]) for r in best] == expect
    gains = [h for h in rows[0] if h not in REQUIRED_COLUMNS]
    assert head[:2 + len(gains)] == ["rank", "point"] + gains and len(head) == 2 + len(gains) + 13
    assert all(len(b) == len(head) for b in best)
    # the sweep checks under the names of rmfac.analysis.verdicts; never "certified" for a grid point
    by_id = {r["point"]: r for r in rows}
    for key, name in [(SWEEP_PASS, SWEEP_PASS_NAME)] + [(k, CHECKS[k]) for k in SWEEP_CHECKS]:
        j = head.index(name)
        assert [b[j] for b in best] == ["yes" if by_id[p][key] else "no" for p in expect], name
    all_head, _ = _md_table(md, "All grid points", head=True)
    assert all_head == head[1:] and not [h for h in head if "certif" in h]
    assert f"points that pass the sweep checks: {sum(r[SWEEP_PASS] for r in rows)} of {len(rows)}" in md
    assert "certified points" not in md and "certified region" not in md
    # offline: no network references; every image is a relative link to a file beside the page
    assert not re.search(r"https?://", page)
    assert not re.search(r"https?://", md)
    srcs = re.findall(r'<img src="([^"]+)"', page)
    assert srcs and all("/" not in s and os.path.isfile(out / s) for s in srcs)
    assert set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)) == set(srcs)
    return md, page


@pytest.fixture(scope="module")
def report_2d(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rep2d")
    csv_path, rows = write_sweep(tmp, {"eta": [0.1, 0.3, 0.5, 0.7], "l3": [1.5, 1.9, 1.95]}, diverged=(0, 5))
    out = tmp / "report"
    files = make_report(csv_path, out)
    return tmp, out, files, rows


def test_1d_report(tmp_path):
    csv_path, rows = write_sweep(tmp_path, {"eta": [0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9]}, diverged=(6,))
    out = tmp_path / "rep"
    files = make_report(csv_path, out)
    assert sorted(os.path.basename(f) for f in files) == ["bounds_eta.png", "index.html", "measured_vs_theory.png",
                                                          "report.md"]
    md, page = _check_common(out, files, rows)
    assert "## Bound versus eta" in md
    # certificate of the best point (eta = 0.5), computed from the settings' scenario dict
    assert "scenario rebuilt from the scenario embedded in the sweep's JSON" in md
    verdict = re.search(r"Verdict: (.*?)\.", md).group(1)
    assert verdict in (CERTIFIED, NOT_CERTIFIED)
    assert f"- full certificate of the best point: {verdict}\n" in md
    assert CHECKS["gamma_contracts"] in md and CHECKS["observer_map_contracts"] in page
    assert "Best point 4 (eta = 0.5)" in md
    # eta = 0.5 is inside the grid: no warning
    assert "Warning" not in md and 'class="warning"' not in page
    assert "[controller]" in md and "seeds: 0" in md


def test_2d_report(report_2d):
    tmp, out, files, rows = report_2d
    names = sorted(os.path.basename(f) for f in files)
    assert names == ["heatmap_tail_max_xi.png", "heatmap_tail_mean_xi.png", "index.html", "measured_vs_theory.png",
                     "report.md", "slice_eta.png", "slice_l3.png"]
    md, page = _check_common(out, files, rows)
    # one heatmap cell per grid point
    sweep = read_sweep(tmp / "SWEEP.csv")
    xs, ys, z = _grid2d(sweep, "eta", "l3", "tail_mean_xi")
    assert z.shape == (3, 4) and z.size == len(rows)
    caps = re.findall(r"<figcaption>([^<]*)</figcaption>", page)
    assert sum("heatmap cells: 4 x 3 = 12 (12 with a grid point)" in c for c in caps) == 2
    # the best point's l3 is applied to the certified scenario
    best = min((r for r in rows if not r["diverged"]), key=lambda r: r["tail_mean_xi"])
    assert f"Best point {best['point']} (eta = {best['eta']:g}, l3 = {best['l3']:g})" in md
    assert "Verdict:" in page
    # the best point (eta = 0.5, l3 = 1.5) lies on the edge of the l3 grid, inside the eta grid
    warn = "the best point lies on the edge of the grid in l3 (= min 1.5): the optimum may lie outside; extend the grid"
    assert f"> **Warning:** {warn}" in md and f'<p class="warning"><strong>Warning:</strong> {warn}</p>' in page
    assert md.count("Warning") == 1


def test_2d_incomplete_grid_and_three_gains(tmp_path):
    # three gains, no JSON: slices through the best point, settings unknown, no certificate
    csv_path, rows = write_sweep(tmp_path, {"eta": [0.1, 0.5], "mu": [0.5, 1.0, 2.0], "l1": [0.4, 0.6]},
                                 json_too=False)
    out = tmp_path / "rep3"
    files = make_report(csv_path, out)
    assert sorted(os.path.basename(f) for f in files if f.endswith(".png")) == [
        "measured_vs_theory.png", "slice_eta.png", "slice_l1.png", "slice_mu.png"]
    md, _ = _check_common(out, files, rows)
    assert "Settings: unknown (SWEEP.json not found beside the CSV)" in md
    # on the edge of the mu grid (3 values); eta and l1 have 2 values: no warning for them
    assert re.findall(r"edge of the grid in (\w+) \(= (min|max) ([\d.]+)\)", md) == [("mu", "min", "0.5")]
    assert "Not computed: the scenario is unknown" in md


def test_rewrite_into_existing_folder_keeps_other_files(tmp_path):
    csv_path, _ = write_sweep(tmp_path, {"mu": [0.5, 1.0, 2.0]}, json_too=False)
    out = tmp_path / "rep"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    files = make_report(csv_path, out, certify_best=False)
    assert (out / "notes.txt").read_text() == "mine"
    assert all(os.path.isfile(f) for f in files)
    assert sorted(os.listdir(tmp_path)) == ["SWEEP.csv", "rep"]  # no temporary folder left


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian package 'chromium')")
def test_html_renders_in_headless_chromium(report_2d, tmp_path):
    _, out, _, _ = report_2d
    shot = tmp_path / "shot.png"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}", "--window-size=1200,2000",
           f"file://{out / 'index.html'}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert shot.exists(), f"no screenshot; chromium exit {proc.returncode}: {proc.stderr[-2000:]}"
    img = mpimg.imread(shot)
    assert img.shape[:2] == (2000, 1200)
    rgb = np.round(img[..., :3] * 255).astype(np.uint8).reshape(-1, 3)
    non_white = np.mean(np.any(rgb < 245, axis=1))
    assert non_white > 0.05, f"screenshot nearly blank ({non_white:.3%} non-white)"
    assert len(np.unique(rgb, axis=0)) > 50  # text, tables and the heatmap images, not a flat page


# run at the end of the page once it has loaded (figures included): the viewport's width, the page's width and
# every element whose right edge is beyond the viewport, written into the DOM for --dump-dom
_LAYOUT_SCRIPT = """<script>
window.addEventListener("load", function () {
  var w = window.innerWidth, wide = [];
  document.querySelectorAll("body *").forEach(function (e) {
    var r = e.getBoundingClientRect();
    if (r.right > w) wide.push(e.tagName.toLowerCase() + (e.className ? "." + e.className : "") + " right "
                                + Math.round(r.right));
  });
  var out = document.createElement("pre");
  out.id = "layout-check";
  out.textContent = JSON.stringify({innerWidth: w, scrollWidth: document.documentElement.scrollWidth, wide: wide});
  document.body.appendChild(out);
});
</script>"""


def _layout(report_dir, tmp_path, width, extra=""):
    """Open a copy of the report's page (with ``extra`` HTML at the end of the body) in headless Chromium at
    ``width`` pixels and return what the layout script measured."""
    page = (report_dir / "index.html").read_text()
    assert page.count("</body>") == 1
    probe = report_dir / f"_layout_{width}.html"    # beside the figures, which it links to
    probe.write_text(page.replace("</body>", extra + _LAYOUT_SCRIPT + "</body>"))
    try:
        cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               f"--user-data-dir={tmp_path / 'profile'}", f"--window-size={width},1000", "--virtual-time-budget=10000",
               "--dump-dom", f"file://{probe}"]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    finally:
        probe.unlink()
    m = re.search(r'<pre id="layout-check">(.*?)</pre>', proc.stdout, re.S)
    assert m, f"no layout result; chromium exit {proc.returncode}: {proc.stderr[-2000:]}"
    return json.loads(html.unescape(m.group(1)))


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian package 'chromium'; .ci/run has it)")
def test_html_fits_a_1400_pixel_window_in_headless_chromium(report_2d, tmp_path):
    """At 1400 pixels nothing is wider than the window: the page does not scroll sideways and no element (the
    tables, the figures at full width, the wrapped certificate text) ends beyond the window's right edge."""
    _, out, _, _ = report_2d
    got = _layout(out, tmp_path, 1400)
    assert got["innerWidth"] == 1400
    assert got["scrollWidth"] <= got["innerWidth"] and got["wide"] == [], got
    # the check can fail: an element wider than the window is reported
    wide = _layout(out, tmp_path, 1400, extra='<div class="too-wide" style="width: 1700px">wide</div>')
    assert wide["scrollWidth"] > 1400 and [w.split(" right")[0] for w in wide["wide"]] == ["div.too-wide"], wide
    # and so can a long unbreakable line in a preformatted block, unless it wraps
    long_pre = _layout(out, tmp_path, 1400, extra=f'<pre style="white-space: pre">{"x" * 400}</pre>')
    assert long_pre["scrollWidth"] > 1400, long_pre


def test_missing_file(tmp_path):
    out = tmp_path / "rep"
    with pytest.raises(ValueError, match=r"nope\.csv: no such file"):
        make_report(tmp_path / "nope.csv", out)
    assert os.listdir(tmp_path) == []


def test_missing_column_is_a_clear_error_and_writes_nothing(tmp_path):
    csv_path, _ = write_sweep(tmp_path, {"eta": [0.1, 0.2]}, json_too=False)
    text = csv_path.read_text().replace("tail_mean_xi", "tail_mean_x")
    csv_path.write_text(text)
    out = tmp_path / "rep"
    with pytest.raises(ValueError, match=r"SWEEP\.csv: not a sweep CSV: missing column\(s\) tail_mean_xi"):
        make_report(csv_path, out)
    assert sorted(os.listdir(tmp_path)) == ["SWEEP.csv"]


def test_not_a_sweep_csv(tmp_path):
    p = tmp_path / "other.csv"
    p.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match=r"other\.csv: not a sweep CSV: missing column\(s\) point, seeds"):
        read_sweep(p)
    p.write_text("")
    with pytest.raises(ValueError, match=r"other\.csv: not a sweep CSV \(empty file"):
        read_sweep(p)
    p.write_text(",".join(["point"] + list(REQUIRED_COLUMNS[1:])) + "\n")
    with pytest.raises(ValueError, match=r"missing gain column"):
        read_sweep(p)
    p.write_text(",".join(["point", "eta"] + list(REQUIRED_COLUMNS[1:])) + "\n0,abc"
                 + ",0" * (len(REQUIRED_COLUMNS) - 1) + "\n")
    with pytest.raises(ValueError, match=r"other\.csv: line 2, column 'eta': 'abc' is not a number"):
        read_sweep(p)
    npz = tmp_path / "r.npz"
    npz.write_bytes(b"PK\x03\x04\x14\x00\x00\x00\x08\x00\xc1\xa9\xff")
    with pytest.raises(ValueError) as e:
        read_sweep(npz)
    assert str(e.value) == (f"{npz}: not a sweep CSV: not UTF-8 text (a result file: draw it with `rmfac plot`); "
                            "expected the CSV written by rmfac sweep")


def test_report_command(tmp_path, capsys):
    csv_path, _ = write_sweep(tmp_path, {"rho": [0.1, 0.2, 0.4]}, json_too=False)
    out = tmp_path / "rep"
    assert report_command(types.SimpleNamespace(file=str(csv_path), out=str(out))) == 0
    assert str(out / "index.html") in capsys.readouterr().out
    assert report_command(types.SimpleNamespace(file=str(tmp_path / "none.csv"), out=str(out))) == 2
    err = capsys.readouterr().err
    assert err.startswith("rmfac: error: ") and "none.csv: no such file" in err and err.count("\n") == 1
    bad = tmp_path / "bad.csv"
    bad.write_text("point,eta\n0,0.1\n")
    assert report_command(types.SimpleNamespace(file=str(bad), out=str(tmp_path / "rep2"))) == 2
    assert "bad.csv: not a sweep CSV: missing column(s) seeds" in capsys.readouterr().err
    assert not (tmp_path / "rep2").exists()


def test_cli_sweep_then_report_say_certified_only_of_a_certificate(tmp_path, capsys):
    """``rmfac sweep`` then ``rmfac report``: the CSV header and the report's columns are the keys and display names
    of rmfac.analysis.verdicts; "certified" / "not certified" is said only of the best point, from its full certificate,
    whose required conditions are those of verdicts.REQUIRED; ``rmfac report`` prints a status line per phase."""
    f = tmp_path / "lf.toml"
    f.write_text(open(LF).read().replace("steps = 1500", "steps = 200"))
    csv_path = tmp_path / "sw.csv"
    assert main(["sweep", str(f), "--grid", "eta=0.05:0.3:3", "--grid", "mu=0.5,2", "--out", str(csv_path)]) == 0
    header = csv_path.read_text().splitlines()[0].split(",")
    assert [h for h in header if h == SWEEP_PASS or h in CHECKS] == [SWEEP_PASS, *SWEEP_CHECKS]
    capsys.readouterr()
    out = tmp_path / "rep"
    assert main(["report", str(csv_path), "--out", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    figures = ["heatmap_tail_mean_xi.png", "heatmap_tail_max_xi.png", "slice_eta.png", "slice_mu.png",
               "measured_vs_theory.png"]
    assert [ln.split(" (")[0] for ln in err] == (
        ["report: simulating the best point", "report: certifying the best point"]
        + [f"report: figure {i + 1}/5: {name}" for i, name in enumerate(figures)] + ["report: writing the pages"])
    md, page = (out / "report.md").read_text(), (out / "index.html").read_text()
    head, _ = _md_table(md, "All grid points", head=True)
    assert [SWEEP_PASS_NAME] + [CHECKS[k] for k in SWEEP_CHECKS] == [h for h in head if h in (
        SWEEP_PASS_NAME, *CHECKS.values())]
    for name in [SWEEP_PASS_NAME] + [CHECKS[k] for k in SWEEP_CHECKS]:
        assert f"<th>{html.escape(name, quote=False)}</th>" in page
    verdict = re.search(r"^Verdict: (.*?)\.", md, re.M).group(1)
    assert verdict in (CERTIFIED, NOT_CERTIFIED) and f"- full certificate of the best point: {verdict}\n" in md
    conditions = _md_table(md, "Certificate of the best point")
    assert {r[0] for r in conditions if r[1] == "required"} == {CHECKS[k] for k in REQUIRED}
    assert {r[1] for r in conditions} == {"required", "diagnostic"}
    assert {r[0] for r in conditions} <= set(CHECKS.values())
    assert (verdict == CERTIFIED) == all(not r[2].startswith("NO") for r in conditions if r[1] == "required")
    # one vocabulary, shown once: the rows are certify's own rows, and the table is not repeated below
    cert_section = md.split("## Certificate of the best point")[1].split("\n## ")[0]
    assert cert_section.count("PPJM window contraction (eq14-eq15)") == 1 + cert_section.count("fails: PPJM window")
    assert "| check | role | holds | margin | worst at |" in cert_section
    # "certified" nowhere else: not in the summary's counts, the tables' heads or the figures' captions
    rest = md.split("## Certificate of the best point")[0].replace(f"full certificate of the best point: {verdict}", "")
    assert "certified" not in rest.replace(f"a point is {CERTIFIED} only when", "")
    # the columns and the best point's run explained: settling, DoS intervals, resets (counted here on a direct run)
    assert "settling step: the first step after which the largest tracking error" in md
    best = re.search(r"best point \(smallest .*?\): point \d+, eta = ([\d.]+), mu = ([\d.]+)", md)
    sc = rmfac.load_scenario(str(f)).replace_controller(eta=float(best.group(1)), mu=float(best.group(2)))
    res = rmfac.simulate(sc)
    jammed = [k for k in range(res.steps) if (res.dos[k] == 0).all()]
    resets = re.search(r"PPJM resets \(eq11.*?\): (\d+) in (\d+) agent-steps", md)
    assert (int(resets.group(1)), int(resets.group(2))) == (int(res.reset.sum()), res.reset.size)
    assert f"DoS in this run: every agent and component jammed in steps {jammed[0]}-" in md


# ------------------------------------------------------------------ the figures themselves (matplotlib Figure objects)
def _drawn(fig):
    fig.draw_without_rendering()           # tick labels and the legend's layout exist only once drawn
    return fig


def _heatmap_fig(tmp_path, grid, values=None, passes=None, name="tail_mean_xi"):
    from rmfac.analysis.report.sweep_figures import heatmap

    csv_path, rows = write_sweep(tmp_path, grid, json_too=False)
    sweep = read_sweep(csv_path)
    if values is not None:
        sweep.columns[name][:] = values
    if passes is not None:
        sweep.columns[SWEEP_PASS][:] = passes
    fig, info = heatmap(None, sweep, *grid, name)
    return _drawn(fig), info, sweep


def _colourbar(fig):
    mesh = next(c for c in fig.axes[0].collections if c.colorbar is not None)
    return mesh.colorbar


def _visible_cbar_labels(cbar):
    lo, hi = cbar.norm.vmin, cbar.norm.vmax
    return [t.get_text() for t, v in zip(cbar.ax.get_yticklabels(), cbar.ax.get_yticks()) if lo <= v <= hi
            and t.get_text()]


def test_heatmap_colour_bar_is_linear_unless_the_values_span_decades(tmp_path):
    from matplotlib.colors import LogNorm

    from rmfac.plot.figures import DECADES

    grid = {"eta": [0.05, 0.1, 0.2, 0.3], "l3": [1.2, 1.4, 1.6, 1.8]}
    # less than a decade (0.20 .. 0.36): a linear bar with plain decimals
    fig, info, _ = _heatmap_fig(tmp_path, grid, values=np.linspace(0.20, 0.36, 16))
    cbar = _colourbar(fig)
    assert info["scale"] == "linear" and not isinstance(cbar.norm, LogNorm)
    labels = _visible_cbar_labels(cbar)
    assert len(labels) >= 4 and all(re.fullmatch(r"0\.\d+", s) for s in labels), labels
    assert "(log" not in cbar.ax.get_ylabel()
    # just within DECADES decades: still linear; beyond: log, with at least three readable labels
    fig, info, _ = _heatmap_fig(tmp_path, grid, values=np.geomspace(1.0, 0.99 * 10.0 ** DECADES, 16))
    assert info["scale"] == "linear" and not isinstance(_colourbar(fig).norm, LogNorm)
    fig, info, _ = _heatmap_fig(tmp_path, grid, values=np.geomspace(2e-3, 3.0, 16))
    cbar = _colourbar(fig)
    assert info["scale"] == "log" and isinstance(cbar.norm, LogNorm) and "(log scale)" in cbar.ax.get_ylabel()
    assert len(_visible_cbar_labels(cbar)) >= 4, _visible_cbar_labels(cbar)


def test_heatmap_ticks_at_the_grid_values_and_limits_at_the_cell_edges(tmp_path):
    from rmfac.analysis.report.sweep_figures import _edges

    eta = [0.05, 0.05 + 0.25 / 3, 0.05 + 0.5 / 3, 0.3]
    l3 = [0.2, 0.75, 1.3, 1.85, 2.4]
    fig, _, _ = _heatmap_fig(tmp_path, {"eta": eta, "l3": l3})
    ax = fig.axes[0]
    np.testing.assert_allclose(ax.get_xticks(), eta)
    np.testing.assert_allclose(ax.get_yticks(), l3)
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0.05", "0.133", "0.217", "0.3"]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["0.2", "0.75", "1.3", "1.85", "2.4"]
    np.testing.assert_allclose(ax.get_xlim(), _edges(eta)[[0, -1]])
    np.testing.assert_allclose(ax.get_ylim(), _edges(l3)[[0, -1]])


def test_heatmap_names_are_readable_not_raw_keys(tmp_path):
    from rmfac.analysis.report.sweep_figures import COLUMN_NAMES

    for key in ("tail_mean_xi", "tail_max_xi"):
        fig, _, _ = _heatmap_fig(tmp_path, {"eta": [0.1, 0.2], "l3": [1.5, 1.6]}, name=key)
        title = fig.axes[0].get_title()
        assert title.startswith(COLUMN_NAMES[key]) and key not in title and "_xi" not in title, title
        assert _colourbar(fig).ax.get_ylabel().startswith(COLUMN_NAMES[key])


def test_heatmap_region_outline_visible_when_every_point_passes(tmp_path):
    from matplotlib.collections import LineCollection
    from rmfac.analysis.report.sweep_figures import PASS_REGION

    grid = {"eta": [0.1, 0.2, 0.3], "l3": [1.5, 1.6, 1.7]}
    for passes in (np.ones(9), np.array([1, 1, 0, 1, 1, 0, 0, 0, 0])):
        fig, info, _ = _heatmap_fig(tmp_path, grid, passes=passes)
        ax = fig.axes[0]
        (lines,) = [c for c in ax.collections if isinstance(c, LineCollection)]
        pts = np.concatenate(lines.get_segments())
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        # strictly inside the frame (not under it) and drawn above the spines
        assert (pts[:, 0] > x0).all() and (pts[:, 0] < x1).all() and (pts[:, 1] > y0).all() and (pts[:, 1] < y1).all()
        assert lines.get_zorder() > ax.spines["left"].get_zorder()
        texts = [t.get_text() for t in ax.get_legend().get_texts()]
        region = [t for t in texts if t.startswith(PASS_REGION)]
        assert len(region) == 1 and info["passing"] == int(passes.sum())
        assert ("all 9 points" in region[0]) == (passes.sum() == 9), region


def test_heatmap_diverged_legend_is_a_hatched_patch(tmp_path):
    from matplotlib.patches import Patch
    from rmfac.analysis.report.sweep_figures import BEST_POINT, DIVERGED_CELLS

    csv_path, _ = write_sweep(tmp_path, {"eta": [0.1, 0.3, 0.5], "l3": [1.5, 1.9]}, json_too=False, diverged=(0, 3))
    from rmfac.analysis.report.sweep_figures import heatmap

    fig = _drawn(heatmap(None, read_sweep(csv_path), "eta", "l3", "tail_mean_xi")[0])
    leg = fig.axes[0].get_legend()
    handles = dict(zip([t.get_text() for t in leg.get_texts()], leg.legend_handles))
    h = handles[DIVERGED_CELLS]
    assert isinstance(h, Patch) and h.get_hatch() and h.get_fill()
    assert BEST_POINT in handles


def _spy_report(monkeypatch, tmp_path, grid, **kw):
    """make_report with every drawing function of rmfac.analysis.report.sweep recorded: [(function name, figure,
    args)]."""
    import rmfac.analysis.report.sweep as report

    drawn = []
    for fn in ("curve_plot", "heatmap", "scatter_plot"):
        real = getattr(report, fn)

        def spy(*a, _real=real, _fn=fn, **k):
            out = _real(*a, **k)
            drawn.append((_fn, out[0], a, k))
            return out
        monkeypatch.setattr(report, fn, spy)
    csv_path, rows = write_sweep(tmp_path, grid, json_too=False, **kw)
    out = tmp_path / "rep"
    make_report(csv_path, out, certify_best=False)
    return drawn, rows, out


def _star(ax):
    return [ln for ln in ax.get_lines() if ln.get_marker() == "*"]


def test_slices_name_the_fixed_gains_and_mark_the_best_point(monkeypatch, tmp_path):
    drawn, rows, _ = _spy_report(monkeypatch, tmp_path, {"eta": [0.1, 0.3, 0.5, 0.7], "l3": [1.5, 1.9, 1.95]},
                                 diverged=(0, 5))
    best = min((r for r in rows if not r["diverged"]), key=lambda r: r["tail_mean_xi"])
    slices = {a[5]: (fig, a) for fn, fig, a, k in drawn if fn == "curve_plot"}
    assert sorted(slices) == ["eta", "l3"]
    for g, other in (("eta", "l3"), ("l3", "eta")):
        fig, a = slices[g]
        ax = fig.axes[0]
        title = ax.get_title()
        assert f"through {other} = {best[other]:g} (best point" in title and "point " not in title.split("(")[0], title
        (star,) = _star(ax)
        np.testing.assert_allclose(star.get_xdata(), [best[g]])
        np.testing.assert_allclose(star.get_ydata(), [best["tail_mean_xi"]])


def test_1d_bounds_mark_the_best_point(monkeypatch, tmp_path):
    from rmfac.analysis.report.sweep_figures import BEST_POINT

    drawn, rows, _ = _spy_report(monkeypatch, tmp_path, {"eta": [0.9, 0.05, 0.5, 0.2, 0.7]}, diverged=(0,))
    ((fig, a),) = [(f, a) for fn, f, a, k in drawn if fn == "curve_plot"]
    best = min((r for r in rows if not r["diverged"]), key=lambda r: r["tail_mean_xi"])
    (star,) = _star(fig.axes[0])
    assert star.get_label() == BEST_POINT
    np.testing.assert_allclose(star.get_xdata(), [best["eta"]])
    np.testing.assert_allclose(fig.axes[0].get_xticks(), sorted(r["eta"] for r in rows))


def test_broken_bound_curve_draws_isolated_points_and_says_why(tmp_path):
    from rmfac.analysis.report.sweep_figures import curve_caption, curve_plot

    x = np.array([0.2, 0.75, 1.3, 1.85, 2.4])
    cols = {k: np.array([np.nan, np.nan, np.nan, v, np.nan]) for k, v in
            (("tail_max_xi", 1.0), ("tail_mean_xi", 0.2), ("tail_max_chit", 0.3), ("tail_mean_chit", 0.01),
             ("bound_estimate", 800.0))}
    cols["bound_estimate"][4] = np.inf
    div = np.array([1, 1, 1, 0, 0], bool)
    fig, info = curve_plot(None, x, cols, ~div, div, "l3", "t", best=3)
    ax = _drawn(fig).axes[0]
    big = [ln for ln in ax.get_lines() if ln.get_marker() == "^" and ln.get_markersize() >= 8
           and np.isfinite(np.asarray(ln.get_ydata(), float)).all() and ln.get_transform() == ax.transData]
    assert any(np.allclose(ln.get_xdata(), [1.85]) and np.allclose(ln.get_ydata(), [800.0]) for ln in big)
    assert info == {"bound_inf": 1, "bound_unknown": 3, "bound_isolated": 1}
    texts = " ".join(t.get_text() for t in ax.get_legend().get_texts())
    assert "bound curve broken" in texts and "inf at 1, unknown at 3 of 5 points" in texts
    assert "not finite" in curve_caption(info) and curve_caption({**info, "bound_inf": 0, "bound_unknown": 0}) == ""
    # a finite bound everywhere: no note
    cols = {k: np.array([1.0, 2.0, 3.0]) for k in cols}
    fig, info = curve_plot(None, x[:3], cols, np.ones(3, bool), np.zeros(3, bool), "l3", "t")
    assert "bound curve broken" not in " ".join(t.get_text() for t in fig.axes[0].get_legend().get_texts())


def _css_content_width():
    css = open(os.path.join(os.path.dirname(__file__), "..", "analysis", "report", "templates", "page.css")).read()
    body = re.search(r"^body\s*\{([^}]*)\}", css, re.M).group(1)
    return int(re.search(r"max-width:\s*(\d+)px", body).group(1))


@pytest.mark.parametrize("grid", [{"eta": [0.1, 0.3, 0.5]}, {"eta": [0.1, 0.3], "l3": [1.5, 1.9]}])
def test_every_report_figure_is_at_least_as_wide_as_shown(monkeypatch, tmp_path, grid):
    from rmfac.analysis.report.sweep_figures import DISPLAY_WIDTH_PX

    width = _css_content_width()
    assert DISPLAY_WIDTH_PX >= width
    drawn, _, out = _spy_report(monkeypatch, tmp_path, grid)
    assert {fn for fn, *_ in drawn} >= {"curve_plot", "scatter_plot"}
    for fn, fig, *_ in drawn:
        assert fig.get_size_inches()[0] * fig.dpi >= width, fn
    pngs = [f for f in os.listdir(out) if f.endswith(".png")]
    assert len(pngs) == len(drawn)
    for f in pngs:
        assert mpimg.imread(out / f).shape[1] >= width, f
