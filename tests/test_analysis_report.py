"""Tests of analysis.report: sweep reports (HTML + Markdown + PNG figures)."""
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

import rmfac
from analysis.report import REQUIRED_COLUMNS, make_report, read_sweep, report_command
from analysis.report_figures import _grid2d
from analysis.sweep import GAMMA_CONTRACTS, OBSERVER_CONTRACTS, RUN_FINITE, SWEEP_PASS_NAME
from analysis.verdicts import CERTIFIED, CHECKS, NOT_CERTIFIED, REQUIRED, SWEEP_CHECKS, SWEEP_PASS
from rmfac.cli import main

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
    # the sweep checks under the names of analysis.verdicts; never "certified" for a grid point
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
    of analysis.verdicts; "certified" / "not certified" is said only of the best point, from its full certificate,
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
    assert {r[0] for r in conditions if r[1] == "yes"} == {CHECKS[k] for k in REQUIRED}
    assert {r[0] for r in conditions} <= set(CHECKS.values())
    assert (verdict == CERTIFIED) == all(r[2] == "holds" for r in conditions if r[1] == "yes")
    # "certified" nowhere else: not in the summary's counts, the tables' heads or the figures' captions
    rest = md.split("## Certificate of the best point")[0].replace(f"full certificate of the best point: {verdict}", "")
    assert "certified" not in rest.replace(f"a point is {CERTIFIED} only when", "")
