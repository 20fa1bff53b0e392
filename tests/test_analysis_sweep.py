"""Sweeps: equal to single runs, executors equal sequential, bad grids, the CLI."""
import json
import multiprocessing
import os
import re
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from rmfac.analysis.checks.observer import reduced_spectral_radius
from rmfac.analysis.sweeps import (
    COLUMNS,
    GAMMA_CONTRACTS,
    OBSERVER_CONTRACTS,
    RUN_FINITE,
    SWEEP_PASS_NAME,
    parse_grid,
    sweep,
    validate_grid,
)
from rmfac.analysis.verdicts import CHECKS, SWEEP_CHECKS, SWEEP_PASS

import rmfac
from rmfac.cli.commands import main

LF = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples", "scenarios", "leader_follower.toml")


@pytest.fixture(scope="module")
def scenario():
    return rmfac.paper_scenario("leader-follower", steps=200)


def test_points_equal_single_runs(scenario):
    sw = sweep(scenario, {"eta": [0.05, 0.2], "l3": [1.5, 1.9]}, margin=0.02)
    assert [(r["eta"], r["l3"]) for r in sw.rows] == [(0.05, 1.5), (0.05, 1.9), (0.2, 1.5), (0.2, 1.9)]
    for r in sw.rows:
        l = list(scenario.controller.l)  # noqa: E741
        l[2] = r["l3"]
        res = rmfac.simulate(scenario.replace_controller(eta=r["eta"], l=l), engine="control")
        m = res.metrics
        np.testing.assert_allclose(r["tail_mean_xi"], m["tail_mean_xi"], rtol=1e-10)
        np.testing.assert_allclose(r["tail_max_chit"], m["tail_max_chit"], rtol=1e-10)
        np.testing.assert_allclose(r["gamma_margin"], 1 - m["max_gamma_radius"], rtol=1e-10)
        np.testing.assert_allclose(r["observer_radius"], reduced_spectral_radius(l), rtol=1e-12)
        assert r[RUN_FINITE] == (m["diverged_at"] is None) == (r["diverged"] == 0)
        assert r[GAMMA_CONTRACTS] == (m["max_gamma_radius"] <= 0.98)
        assert r[OBSERVER_CONTRACTS] == (r["observer_radius"] <= 0.98)
        assert r[SWEEP_PASS] == (r[RUN_FINITE] and r[GAMMA_CONTRACTS] and r[OBSERVER_CONTRACTS])


def test_seeds_average(scenario):
    sw = sweep(scenario, {"eta": [0.1]}, seeds=3)
    runs = rmfac.simulate_batch(scenario, overrides={"eta": [0.1] * 3}, seeds=[0, 1, 2], metrics_only=True)
    np.testing.assert_allclose(sw.rows[0]["tail_mean_xi"], runs.metrics["tail_mean_xi"].mean(), rtol=1e-12)
    np.testing.assert_allclose(sw.rows[0]["bound_estimate"], runs.metrics["bound_estimate"].max(), rtol=1e-12)
    assert sw.settings["runs"] == 3


def test_process_pool_equals_sequential(scenario):
    grid = {"eta": [0.05, 0.1, 0.2], "mu": [0.5, 2.0]}
    a = sweep(scenario, grid, seeds=2)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        b = sweep(scenario, grid, seeds=2, executor=ex, points_per_task=2)
    assert a.csv_text() == b.csv_text() and b.settings["tasks"] == 3


def test_dask_local_cluster_equals_sequential(scenario):
    distributed = pytest.importorskip("distributed")
    grid = {"eta": [0.05, 0.1, 0.2]}
    a = sweep(scenario, grid, seeds=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        b = sweep(scenario, grid, seeds=2, executor=client, points_per_task=1)
    assert a.csv_text() == b.csv_text() and b.settings["tasks"] == 3


@pytest.mark.parametrize("spec,msg", [
    ("gamma=0:1:3", "unknown gain 'gamma'"),
    ("eta=0.1:0.3:0", "COUNT = 0, expected at least 1"),
    ("rho=0.5,2.5", r"--grid rho: value = 2.5: expected a finite number in \(0, 2\]"),
    ("mu=-1,1", r"--grid mu: value = -1.0"),
    ("eta", "expected NAME=START:STOP:COUNT"),
    ("eta=a:b:c", "with numbers"),
])
def test_bad_grids(spec, msg):
    with pytest.raises(ValueError, match=msg):
        validate_grid(dict([parse_grid(spec)]))


def test_parse_grid_by_hand():
    assert parse_grid("l3=1:2:5") == ("l3", [1.0, 1.25, 1.5, 1.75, 2.0])
    assert parse_grid("eta=0.2:0.2:1") == ("eta", [0.2])


def test_cli_grid_is_numpy_linspace_and_the_cli_sweep_equals_the_api_sweep(tmp_path, capsys):
    """START:STOP:COUNT is np.linspace to the last bit (no rounding: 1.2179487179487178, not 1.217948717949), the
    CSV cells read back to the same floats, and the command line's CSV equals the API's cell by cell."""
    for spec, (a, b, n) in {"l3=1.2:1.9:40": (1.2, 1.9, 40), "eta=0.0949:0.31:7": (0.0949, 0.31, 7)}.items():
        name, values = parse_grid(spec)
        assert np.array_equal(np.array(values), np.linspace(a, b, n)), spec
    f = tmp_path / "lf.toml"
    f.write_text(open(LF).read().replace("steps = 1500", "steps = 120"))
    out = tmp_path / "cli.csv"
    assert main(["sweep", str(f), "--grid", "eta=0.0949:0.31:3", "--grid", "l3=1.2:1.9:4", "--out", str(out)]) == 0
    capsys.readouterr()
    api = sweep(rmfac.load_scenario(str(f)), {"eta": np.linspace(0.0949, 0.31, 3), "l3": np.linspace(1.2, 1.9, 4)})
    cli_rows = [line.split(",") for line in out.read_text().splitlines()]
    api_rows = [line.split(",") for line in api.csv_text().splitlines()]
    assert cli_rows == api_rows and len(cli_rows) == 13
    col = cli_rows[0].index("l3")
    assert [float(r[col]) for r in cli_rows[1:5:3]] == [1.2, np.linspace(1.2, 1.9, 4)[3]]   # float(repr(x)) == x
    assert {float(r[col]) for r in cli_rows[1:]} == set(np.linspace(1.2, 1.9, 4).tolist())


def test_cli_sweep_writes_csv_and_json(tmp_path, capsys):
    f = tmp_path / "lf.toml"
    f.write_text(open(LF).read().replace("steps = 1500", "steps = 150"))
    out = tmp_path / "sw.csv"
    assert main(["sweep", str(f), "--grid", "eta=0.05:0.2:3", "--grid", "l3=1.5,1.9", "--seeds", "2",
                 "--out", str(out)]) == 0
    lines = out.read_text().strip().splitlines()
    assert lines[0].split(",") == ["point", "eta", "l3"] + list(COLUMNS) and len(lines) == 7
    d = json.loads((tmp_path / "sw.json").read_text())
    assert d["settings"]["grid"] == {"eta": [0.05, 0.125, 0.2], "l3": [1.5, 1.9]} and len(d["rows"]) == 6
    cap = capsys.readouterr()
    assert all(len(line) <= 100 for line in cap.out.splitlines()[1:]), cap.out     # line 1 holds the paths
    text = cap.out.replace("\n  ", " ")                                           # wrapped lines joined
    assert re.search(r"^points passing the sweep checks \(" + re.escape(", ".join(CHECKS[k] for k in SWEEP_CHECKS))
                     + r"\): \d of 6; certified means every condition of the proof holds: run `rmfac certify`",
                     text, re.M), cap.out
    assert f"{SWEEP_PASS_NAME}: " in text and "certified points" not in text and "sweep" in cap.err
    # bad grids: clear errors before any work, nothing written
    bad = tmp_path / "bad.csv"
    assert main(["sweep", str(f), "--grid", "zeta=0:1:2", "--out", str(bad)]) == 2
    assert main(["sweep", str(f), "--grid", "eta=0.1:0.2:0", "--out", str(bad)]) == 2
    assert main(["sweep", str(f), "--grid", "eta=0", "--out", str(bad)]) == 2
    assert "unknown gain" in capsys.readouterr().err
    assert not bad.exists() and not (tmp_path / "bad.json").exists()


def test_csv_columns_are_the_vocabulary_of_verdicts(scenario, tmp_path):
    """The sweep's bool columns are the keys of rmfac.analysis.verdicts: SWEEP_PASS and every one of SWEEP_CHECKS, each
    a condition of the proof (REQUIRED); no column is called "certified" (only a certificate certifies)."""
    from rmfac.analysis.verdicts import REQUIRED

    sw = sweep(scenario, {"eta": [0.05, 0.2]})
    csv_path, _ = sw.save(tmp_path / "s.csv")
    header = open(csv_path).readline().strip().split(",")
    assert {SWEEP_PASS, *SWEEP_CHECKS} <= set(header) and set(SWEEP_CHECKS) <= set(REQUIRED)
    assert not [h for h in header if "certified" in h]
    for r in sw.rows:
        assert all(isinstance(r[k], bool) for k in (SWEEP_PASS, *SWEEP_CHECKS))
        assert r[SWEEP_PASS] == all(r[k] for k in SWEEP_CHECKS)


@pytest.mark.parametrize("scheme, form, applies", [
    ("dos-compensation", "cfdl", {RUN_FINITE, GAMMA_CONTRACTS}),
    ("mfac", "pfdl", {RUN_FINITE}),
])
def test_each_scheme_is_judged_by_the_checks_that_apply_to_it(tmp_path, capsys, scheme, form, applies):
    """No observer check without observers, no eq21 contraction for PFDL/FFDL: such cells are empty, the pass column
    is the conjunction of the checks that apply (recomputed here from the columns), and the CLI and report say
    'does not apply'."""
    text = open(LF).read().replace("steps = 1500", "steps = 120")
    extra = f'scheme = "{scheme}"\n' + ('form = "pfdl"\nestimator = "output"\nLu = 2\n' if form == "pfdl" else "")
    text = text.replace('scheme = "resilient"\n', extra, 1)
    if form == "pfdl":
        text = text.replace("phi0 = [[-1, 0], [0, -1]]\n", "", 1)       # the output estimator's default Phi0
    f = tmp_path / "s.toml"
    f.write_text(text)
    sc = rmfac.load_scenario(str(f))
    assert (sc.controller.scheme, sc.controller.form) == (scheme, form)
    sw = sweep(sc, {"eta": [0.05, 0.2, 0.6]})
    for r in sw.rows:
        for k in (RUN_FINITE, OBSERVER_CONTRACTS, GAMMA_CONTRACTS):
            assert (r[k] is None) == (k not in applies), (k, r[k])
        assert r[SWEEP_PASS] == all(r[k] for k in applies)
        assert np.isnan(r["observer_radius"])
    assert sw.settings["checks"][OBSERVER_CONTRACTS].startswith("does not apply: the ")
    out = tmp_path / "sw.csv"
    assert main(["sweep", str(f), "--grid", "eta=0.05,0.2,0.6", "--out", str(out)]) == 0
    err = capsys.readouterr().out
    assert f"{CHECKS[OBSERVER_CONTRACTS]}: does not apply (the {scheme} scheme has no observers)" in err
    assert (f"{CHECKS[GAMMA_CONTRACTS]}: does not apply" in err) == (form == "pfdl")
    lines = out.read_text().splitlines()
    col = lines[0].split(",").index(OBSERVER_CONTRACTS)
    assert all(line.split(",")[col] == "" for line in lines[1:])
    from rmfac.analysis.report.sweep_data import read_sweep

    back = read_sweep(str(out))
    assert np.isnan(back.columns[OBSERVER_CONTRACTS]).all()
    assert np.array_equal(back.columns[SWEEP_PASS], [float(r[SWEEP_PASS]) for r in sw.rows])
    from rmfac.analysis.report.sweep import make_report

    files = make_report(str(out), str(tmp_path / "rep"), certify_best=True)
    md = open([f for f in files if f.endswith("report.md")][0]).read().replace("\n", " ")
    assert f"{CHECKS[OBSERVER_CONTRACTS]}: does not apply to this sweep (the {scheme} scheme has no observers)" in md
    assert f"this sweep's scheme is {scheme}" in md           # no certificate is attempted for it
