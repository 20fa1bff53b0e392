"""certify() and `rmfac certify`: conditions, verdict, JSON, a deliberately bad gain choice."""
import json
import re

import numpy as np
import pytest
from rmfac.analysis import certify
from rmfac.analysis.certificates import SCHEMA
from rmfac.analysis.checks.observer import reduced_spectral_radius
from rmfac.analysis.verdicts import CERTIFIED, CHECKS, NOT_CERTIFIED, REQUIRED, key_of

import rmfac
from rmfac.cli.commands import main

LF = "examples/scenarios/leader_follower.toml"


@pytest.fixture(scope="module")
def paper_cert():
    res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=400), engine="batch")
    return res, certify(res, margin=0.01)


def test_conditions_and_verdict(paper_cert):
    res, cert = paper_cert
    keys = {c["key"] for c in cert.conditions}
    assert set(REQUIRED) <= keys
    assert all(c["name"] == CHECKS[c["key"]] and c["required"] == (c["key"] in REQUIRED) for c in cert.conditions)
    per_agent = [c for c in cert.conditions if c["key"] == "gamma_contracts"]
    assert sorted(c["agent"] for c in per_agent) == list(range(6))
    # the margin reported is 1 - max s(gamma) of that agent, recomputed here from the arrays
    c = res.meta["scenario"]["controller"]
    phi = res.phi_hat[:, 2]
    nrm = np.linalg.norm(phi, ord=2, axis=(-2, -1))
    gam = np.eye(2) - c["eta"] * phi @ np.swapaxes(phi, -1, -2) / (c["mu"] + nrm ** 2)[:, None, None]
    s = np.abs(np.linalg.eigvals(gam)).max(axis=-1)
    row = next(x for x in per_agent if x["agent"] == 2)
    np.testing.assert_allclose(row["margin"], 1 - s.max(), rtol=1e-10)
    assert row["worst_step"] == int(np.argmax(s))
    # the verdict follows the required conditions
    failing = [x for x in cert.conditions if x["key"] in REQUIRED and not x["holds"]]
    assert (cert.verdict == "certified") == (not failing)
    assert len(cert.failing) == len(failing)
    # m = 2: the one-step PPJM factor is 1, so that condition fails (and says so in the notes)
    assert not cert.holds("ppjm_one_step")
    assert any("rank 1" in n for n in cert.notes)
    # the observer reduced map at the default gains contracts; the conserved mode is at rest
    assert cert.holds("observer_map_contracts")
    assert cert.holds("observer_mode_at_rest")


def test_json_is_plain_and_complete(paper_cert):
    _, cert = paper_cert
    d = json.loads(json.dumps(cert.to_json()))
    assert d["schema"] == SCHEMA and d["verdict"] == cert.verdict
    assert {"conditions", "figures", "notes", "settings", "scenario"} <= set(d)
    assert d["figures"]["gain_box"]["status"] in ("verified", "infeasible", "unverified")
    assert len(d["figures"]["observer"]["reduced"]) == 3


@pytest.mark.filterwarnings("ignore::rmfac.errors.GainRangeWarning")   # the bad gains are the point
def test_bad_gain_choice_is_not_certified_and_named():
    l = [0.14, 0.97, 0.2, 0.53, 0.25, 1.90, 0.64, 0.80]   # l3 = 0.2: the reduced observer map is unstable
    assert reduced_spectral_radius(l) > 1
    sc = rmfac.paper_scenario("leader-follower", steps=150, l=l)
    with pytest.warns(RuntimeWarning, match="diverged"):
        res = rmfac.simulate(sc, engine="batch")
    cert = certify(res, margin=0.01)
    assert cert.verdict == "not certified" and CHECKS["run_finite"] in cert.failing
    assert CHECKS["observer_map_contracts"] in cert.failing
    assert not cert.holds("observer_gain_box")


def test_small_eta_fails_the_gamma_margin():
    res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=150).replace_controller(eta=0.005),
                         engine="batch")
    cert = certify(res, margin=0.01)
    assert any(f.startswith(CHECKS["gamma_contracts"]) for f in cert.failing)
    # 1 - s(gamma) < eta: the margin reported is below the 0.01 asked for
    rows = [c for c in cert.conditions if c["key"] == "gamma_contracts"]
    assert all(c["margin"] < 0.01 for c in rows)


def test_baseline_scheme_is_refused():
    res = rmfac.simulate(rmfac.paper_scenario("leaderless", scheme="mfac", steps=20), engine="batch")
    with pytest.raises(ValueError, match="needs the resilient scheme"):
        certify(res)
    with pytest.raises(ValueError, match="margin"):
        certify(rmfac.simulate(rmfac.paper_scenario("leaderless", steps=20), engine="batch"), margin=1.5)


def test_cli_certify(tmp_path, capsys):
    f = tmp_path / "lf.toml"
    f.write_text(open(LF).read().replace("steps = 1500", "steps = 200"))
    out = tmp_path / "cert.json"
    assert main(["certify", str(f), "--out", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["schema"] == SCHEMA and d["settings"]["margin"] == 0.01
    text = capsys.readouterr().out
    assert CHECKS["gamma_contracts"] in text and "verdict:" in text and "agent 6" in text
    assert max(len(line) for line in text.splitlines()) <= 100
    bad = tmp_path / "none.json"
    assert main(["certify", str(tmp_path / "missing.toml"), "--out", str(bad)]) == 2
    assert main(["certify", str(f), "--margin", "2", "--out", str(bad)]) == 2
    assert not bad.exists()


def test_generated_graph_is_checked_like_its_matrix():
    """A result whose scenario records its graph as a generator table (or an edge list) gets the same
    graph condition as the same graph given as a matrix."""
    from rmfac.model.graph import Graph, ring_lattice

    ring = ring_lattice(6, k=1, pinned=[0])
    base = rmfac.paper_scenario("leader-follower", steps=60)
    by_generator = rmfac.simulate(base.replace(graph=ring), engine="batch")
    by_matrix = rmfac.simulate(base.replace(graph=Graph(ring.adjacency, ring.pinning)), engine="batch")
    assert "generator" in by_generator.meta["scenario"]["graph"]
    assert "adjacency" in by_matrix.meta["scenario"]["graph"]
    a, b = certify(by_generator), certify(by_matrix)
    rows = [[c for c in cert.conditions if c["key"] == "graph_spanning_tree"] for cert in (a, b)]
    assert rows[0] == rows[1] and rows[0][0]["holds"]
    np.testing.assert_array_equal(by_generator.y, by_matrix.y)


@pytest.mark.parametrize("name", ["leader-follower", "leaderless"])
def test_table_fits_100_columns_and_names_failing_agents_from_1(name):
    res = rmfac.simulate(rmfac.paper_scenario(name, steps=200), engine="batch")
    cert = certify(res, margin=0.01)
    text = cert.table()
    assert max(len(line) for line in text.splitlines()) <= 100
    N = res.y.shape[1]
    for c in cert.conditions:
        if c["required"] and not c["holds"] and c["agent"] is not None:
            assert f"{c['name']} (agent {c['agent'] + 1})" in cert.failing
            assert 1 <= c["agent"] + 1 <= N
    # one row per check, with its role: required conditions are the vocabulary's, in its order
    rows = [line for line in text.splitlines() if line.split("  ")[0].strip() in CHECKS.values()]
    order = dict.fromkeys(c["key"] for c in cert.conditions)
    assert [r.split("  ")[0].strip() for r in rows] == [CHECKS[k] for k in order]
    assert all(("required" in r) == (key_of(r.split("  ")[0].strip()) in REQUIRED) for r in rows)


def test_dos_duration_is_required_and_follows_the_jammed_fraction():
    """Assumption 7 is a condition of the proof: a jammed fraction above 1/T_a fails it and the verdict;
    T_a = 1 allows any fraction (<= 1), T_a = 1e6 none at all (the paper's run is jammed at times)."""
    res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=300), engine="batch")
    jammed = (res.dos == 0).any(axis=(0, 2))                    # (N,): agent i had a jammed channel
    assert jammed.any()
    loose, tight = certify(res, t_a=1.0), certify(res, t_a=1e6)
    assert all(c["holds"] for c in loose.conditions if c["key"] == "dos_duration")
    rows = [c for c in tight.conditions if c["key"] == "dos_duration"]
    assert [c["holds"] for c in rows] == [not j for j in jammed]
    assert tight.verdict == NOT_CERTIFIED and "dos_duration" in REQUIRED


@pytest.mark.parametrize("steps", [1, 2])
def test_a_one_or_two_step_run_is_certified_or_not_without_error(steps, tmp_path):
    """Too short for the bound estimate: certify says so in a note and still gives a verdict; the CLI too."""
    res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=steps), engine="batch")
    cert = certify(res)
    assert cert.verdict in (CERTIFIED, NOT_CERTIFIED)
    assert any("needs at least 3 steps" in n for n in cert.notes)
    assert not any(c["key"] == "bound_covers_tail" for c in cert.conditions)
    out = tmp_path / "c.json"
    assert main(["certify", LF, "--steps", str(steps), "--out", str(out)]) == 0 and out.exists()


def test_bad_arguments_are_named():
    res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=20), engine="batch")
    with pytest.raises(TypeError, match=r"result: got str, expected an rmfac.Result"):
        certify("x")
    with pytest.raises(TypeError, match="margin: got 'a', expected a number"):
        certify(res, margin="a")
    with pytest.raises(ValueError, match="window: got 0"):
        certify(res, window=0)
    with pytest.raises(ValueError, match="t_a: got -1"):
        certify(res, t_a=-1)
    from rmfac.analysis import gamma_checks
    with pytest.raises(ValueError, match=r"eta: got -1, expected a number in \(0, inf\)"):
        gamma_checks(res, eta=-1)
    with pytest.raises(ValueError, match="mu: got -2"):
        gamma_checks(res, mu=-2)


def _synthetic(n, fail=(), positive_fail=False, settings=None):
    """A certificate with every kind of row for n agents: per-agent rows fail for the agents in ``fail``."""
    from rmfac.analysis.certificates import Certificate

    conds = []
    for key in CHECKS:
        per_agent = key not in ("run_finite", "graph_spanning_tree", "observer_map_contracts",
                                "observer_mode_at_rest", "observer_gain_box")
        for a in (range(n) if per_agent else [None]):
            bad = a in fail
            m = None if key in ("eta_mu_in_region", "dos_frequency", "run_finite", "observer_mode_at_rest") else (
                (2.89e-15 if positive_fail else -4.44e-16) if bad else 0.5)
            conds.append({"key": key, "name": CHECKS[key], "required": key in REQUIRED, "agent": a,
                          "holds": not bad, "margin": m, "worst_step": None if a is None else 1499,
                          "detail": ""})
    return Certificate(conds, {}, ["a note"], {"margin": 0.01} if settings is None else settings, {})


@pytest.mark.parametrize("n", [6, 1000, 10000])
def test_table_columns_stay_apart_and_fit_100_columns_for_any_n(n):
    cert = _synthetic(n, fail=set(range(n)))
    text = cert.table()
    lines = text.splitlines()
    assert max(len(line) for line in lines) <= 100
    row = next(line for line in lines if line.startswith(CHECKS["gamma_contracts"]))
    # "NO 0/1000", then at least two spaces, then the margin (never "NO 0/1000-4.44e-16")
    assert re.search(rf"NO 0/{n}  +-4\.44e-16", row), row
    assert re.search(rf"(agent {n}|agent 1), k = 1499", text)
    # the failing agents in one compressed line per check, not one number per agent
    fails = [line for line in lines if line.startswith("fails:")]
    assert f"fails: {CHECKS['gamma_contracts']}: all {n} agents" in fails
    assert len(lines) < 60


def test_failing_agents_are_listed_as_ranges():
    cert = _synthetic(1000, fail=set(range(250)) | {299} | set(range(401, 1000)))
    assert f"fails: {CHECKS['gamma_contracts']}: agents 1-250, 300, 402-1000" in cert.table()
    cert = _synthetic(1000, fail=set(range(0, 1000, 2)))
    flat = " ".join(cert.table().split())                  # the fails line is wrapped at 100 columns
    assert (f"fails: {CHECKS['gamma_contracts']}: agents 1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23 ... and 488 "
            "more fails:") in flat


def test_agent_list_by_hand():
    from rmfac.analysis.certificates import agent_list

    assert agent_list([0], 1) == "agent 1"
    assert agent_list([4], 6) == "agent 5"
    assert agent_list([0, 1], 2) == "all 2 agents"
    assert agent_list([0, 1], 6) == "agents 1, 2"
    assert agent_list([5, 0, 1, 2, 2], 10) == "agents 1-3, 6"
    assert agent_list(range(10, 20), 1000) == "agents 11-20"
    assert agent_list([0, 2, 3, 9, 10, 11, 12], 20, limit=2) == "agents 1, 3 ... and 5 more"
    assert agent_list([0, 1, 2, 5, 6, 7], 20, limit=1) == "agents 1-3 ... and 3 more"
    assert agent_list([], 3) == "no agent"


def test_the_table_says_what_a_margin_must_exceed():
    """A failing row may show a positive margin (below c): the table says the margin must reach c."""
    cert = _synthetic(6, fail={2}, positive_fail=True)
    text = cert.table()
    row = next(line for line in text.splitlines() if line.startswith(CHECKS["ppjm_window_contracts"]))
    assert "NO 5/6" in row and "+2.89e-15" in row
    flat = " ".join(text.split())
    assert ">= c = 0.01 (--margin) for" in flat and "PPJM window" in flat.split(">= c = 0.01")[1].split(";")[0]
    assert ">= 0 for DoS duration (1/T_a - jammed fraction)" in flat
    assert "c (--margin)" in " ".join(_synthetic(6, settings={}).table().split())


def test_dos_duration_rows_have_a_margin_and_a_place():
    res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=300), engine="batch")
    cert = certify(res, t_a=1e6)
    rows = [c for c in cert.conditions if c["key"] == "dos_duration"]
    assert all(c["margin"] is not None and (c["margin"] >= 0) == c["holds"] for c in rows)
    worst = min(rows, key=lambda c: c["margin"])
    row = next(line for line in cert.table().splitlines() if line.startswith(CHECKS["dos_duration"]))
    assert f"agent {worst['agent'] + 1}" in row


def _certified(monkeypatch, verdict_holds):
    """Make the certify function the CLI calls return a certificate built from a real one, with every
    condition holding (or not)."""
    import importlib

    from rmfac.analysis.certificates import Certificate

    mod = importlib.import_module("rmfac.analysis.certificates")
    real = mod.certify

    def fake(result, **kw):
        c = real(result, **kw)
        conds = [dict(x, holds=verdict_holds or x["key"] != "dos_duration") for x in c.conditions]
        return Certificate(conds, c.figures, c.notes, c.settings, c.meta)

    monkeypatch.setattr(mod, "certify", fake)


@pytest.mark.parametrize("holds", [True, False])
def test_strict_exits_0_when_certified_and_1_otherwise(holds, tmp_path, capsys, monkeypatch):
    _certified(monkeypatch, holds)
    out = tmp_path / "c.json"
    assert main(["certify", LF, "--steps", "60", "--strict", "--out", str(out)]) == (0 if holds else 1)
    d = json.loads(out.read_text())
    assert d["verdict"] == (CERTIFIED if holds else NOT_CERTIFIED)
    assert f"verdict: {CERTIFIED if holds else NOT_CERTIFIED}" in capsys.readouterr().out
    assert main(["certify", LF, "--steps", "60"]) == 0         # without --strict: 0 either way


def test_a_diverging_run_warns_in_one_line(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    text = open(LF).read()
    assert "l = [0.53, 0.53, 1.90, 0.26, 0.07, 1.35, 0.50, 0.25]" in text
    # l3 = 0.2: the reduced observer map is unstable and the run diverges (test_bad_gain_choice_...)
    f.write_text(text.replace("l = [0.53, 0.53, 1.90, 0.26, 0.07, 1.35, 0.50, 0.25]",
                              "l = [0.14, 0.97, 0.2, 0.53, 0.25, 1.90, 0.64, 0.80]"))
    assert main(["certify", str(f), "--steps", "150"]) == 0
    err = capsys.readouterr().err.splitlines()
    warn = [ln for ln in err if "warning" in ln.lower() or "diverged" in ln]
    assert [ln.split(":")[:2] for ln in warn] == [["rmfac", " warning"]] * 2, err
    assert "controller.l3 = 0.2" in warn[0] and "the run diverged at step" in warn[1]
    assert not any("Warning:" in ln or ".py:" in ln for ln in err)
