"""Tests of ``rmfac design`` (rmfac.analysis.robust.cli) and its folder (rmfac.analysis.report.design): the
files, design.toml read back by the scenario loader with the chosen gains, worst.toml replayed on both
engines, the report's numbers, --resume after an interruption, bad arguments refused before any work."""
import importlib
import json
import os
import re
import tomllib

import pytest
from rmfac.analysis.report import design as design_report
from rmfac.analysis.robust.search import current_gains, default_gains
from test_analysis_attack_cli import _check_png, _num
from test_sweep_resume import kill_after_chunks

import rmfac
from rmfac.cli.commands import main

HERE = os.path.dirname(os.path.abspath(__file__))
LF = os.path.join(HERE, "..", "examples", "scenarios", "leader_follower.toml")
STEPS = 200  # the paper's first DoS interval [150, 190) is inside, so the budget has DoS and FDI
FIGURES = ["convergence.png", "tradeoff.png", "trajectories_xi.png"]
FILES = sorted(list(design_report.FILES) + FIGURES)
GAINS = "eta,mu,hold_decay,du_limit"
ARGS = ["--gains", GAINS, "--evaluations", "300", "--inner-evaluations", "24", "--verify-evaluations", "96",
        "--restarts", "2", "--no-refine", "--select-evaluations", "40", "--seed", "1"]
CONTROLLER_KEYS = ["scheme", "eta", "rho", "lambda", "mu", "l", "phi0", "eps1", "eps2", "matrix_norm", "u_init",
                   "hold_decay", "du_limit"]
evaluate_module = importlib.import_module("rmfac.analysis.attack.evaluate")
pytestmark = pytest.mark.filterwarnings("ignore::rmfac.errors.GainRangeWarning")


def _scenario_file(folder, steps=STEPS):
    p = folder / "sc.toml"
    p.write_text(open(LF).read().replace("steps = 1500", f"steps = {steps}"))
    return str(p)


def _timeless(v):
    """A result.json without its timings: the only thing a resume changes."""
    if isinstance(v, dict):
        return {k: _timeless(x) for k, x in v.items() if not k.startswith("elapsed")}
    if isinstance(v, list):
        return [_timeless(x) for x in v]
    return v


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One ``rmfac design`` run: the budget of the scenario's own attack, four gains, a small budget."""
    tmp = tmp_path_factory.mktemp("design")
    f = _scenario_file(tmp)
    out = tmp / "des"
    assert main(["design", f, "--out", str(out)] + ARGS) == 0
    return tmp, f, out, json.loads((out / "result.json").read_text())


def test_writes_every_file(run):
    tmp, _, out, data = run
    assert sorted(os.listdir(out)) == FILES
    assert sorted(os.listdir(tmp)) == ["des", "sc.toml"]          # no temporary folder, no checkpoint left
    assert data["files"] == FILES
    for f in FIGURES:
        _check_png(out / f)
    assert list(data["gains"]) == GAINS.split(",")
    for who in (data, data["baseline"]):
        v = who["verification"]
        assert sorted(v) == ["best_value", "evaluations", "seed"]
        assert v["evaluations"] == 96 and v["seed"] == 1001
    assert data["settings"]["evaluations"] == 300 and data["settings"]["inner_evaluations"] == 24
    # the loops' 300, two selection searches of 40 and both incumbents against the final archive
    s = data["settings"]
    assert s["restarts"] == 2 and s["spent"] <= 300 + 2 * 40 + 2 * s["archive"]
    assert [p["chosen"] for p in s["selection"]].count(True) == 1
    assert data["budget"]["dos"][0]["tau_d"] == 100.0 and data["budget"]["dos"][0]["t_a"] == 10.0
    assert data["worst_budget_check"]["ok"] is True
    assert data["worst_value"] == max(_num(data["design_value"]), _num(data["verification"]["best_value"]))
    # tradeoff.csv: a header of the gains and the values, one row per candidate, the first the file's gains
    rows = [line.split(",") for line in (out / "tradeoff.csv").read_text().splitlines()]
    assert rows[0] == (["restart", "round", "evaluations"] + GAINS.split(",")
                       + ["worst", "nominal", "own", "within_limit"])
    assert len(rows) > 10 and float(rows[1][3]) == 0.1 and float(rows[1][6]) == 100.0
    assert {r[0] for r in rows[1:]} == {"0", "1"}                # two design loops (--restarts 2)


def test_design_toml_is_the_scenario_file_with_the_chosen_gains(run, tmp_path):
    _, f, out, data = run
    table = tomllib.loads((out / "design.toml").read_text())
    assert list(table["controller"]) == CONTROLLER_KEYS           # the documented [controller], every gain
    assert len(table["controller"]["l"]) == 8
    sc = rmfac.load_scenario(out / "design.toml")
    assert current_gains(sc, list(data["gains"])) == data["gains"]
    original = rmfac.load_scenario(f)
    assert sc.to_dict(all_gains=True) == original.with_gains(data["gains"]).to_dict(all_gains=True)
    # the scenario's own attack kept: rmfac simulate design.toml gives the designed gains' "own" value
    for engine in ("batch", "control"):
        r = tmp_path / f"{engine}.npz"
        assert main(["simulate", str(out / "design.toml"), "--out", str(r), "--engine", engine]) == 0
        assert abs(rmfac.Result.load(r).metric_values()["tail_max_xi"] - data["own"]) <= 1e-12


def test_worst_toml_replays_to_the_verification_value_on_both_engines(run, tmp_path):
    _, _, out, data = run
    for engine in ("batch", "control"):
        r = tmp_path / f"{engine}.npz"
        assert main(["simulate", str(out / "worst.toml"), "--out", str(r), "--engine", engine]) == 0
        res = rmfac.Result.load(r)
        assert abs(res.metric_values()["tail_max_xi"] - _num(data["verification"]["best_value"])) <= 1e-12
        assert current_gains(rmfac.load_scenario(out / "worst.toml"), list(data["gains"])) == data["gains"]


def test_report_answers_the_question_with_the_numbers(run):
    _, _, out, data = run
    md = (out / "report.md").read_text()
    page = (out / "index.html").read_text()
    assert md.split("\n## ")[1].startswith("Which gains hold in the worst case?")
    ans = data["answer"]
    assert ans in md
    fmt = design_report.value_text
    b = data["baseline"]
    for v in (data["worst_value"], max(_num(b["design_value"]), _num(b["verification"]["best_value"])),
              data["own"], b["own"], data["nominal"], b["nominal"]):
        assert fmt(_num(v)) in ans
    for v in (data["design_value"], data["verification"]["best_value"], b["design_value"],
              b["verification"]["best_value"]):
        assert fmt(_num(v)) in md
    for e in data["certificate"]["outside_theorem"]:
        assert e in ans
    assert not re.search(r"https?://", page) and not re.search(r"https?://", md)
    assert sorted(re.findall(r'<img src="([^"]+)"', page)) == FIGURES


def test_the_default_gains_are_every_gain_of_the_scheme_with_the_remedies(tmp_path, capsys):
    f = _scenario_file(tmp_path, steps=60)
    out = tmp_path / "d"
    assert main(["design", f, "--out", str(out), "--fdi-bound", "0.1", "--evaluations", "40",
                 "--inner-evaluations", "4", "--verify-evaluations", "4"]) == 0
    data = json.loads((out / "result.json").read_text())
    assert list(data["gains"]) == list(default_gains("resilient"))
    assert {"hold_decay", "du_limit", "l1", "l8", "eta"} <= set(data["gains"])
    assert data["verification"]["evaluations"] == 4
    err = capsys.readouterr().err
    assert ("plan: at most 64 simulations (3 design loops and the refinement: 40 in all, 4 selection searches of 4, "
            "two verification searches of 4)") in err
    # within the theorem's intervals: the remedies (a single value there) are not searched
    assert main(["design", f, "--out", str(out), "--fdi-bound", "0.1", "--evaluations", "40",
                 "--inner-evaluations", "4", "--verify-evaluations", "4", "--within", "theorem"]) == 0
    data = json.loads((out / "result.json").read_text())
    assert list(data["gains"]) == list(default_gains("resilient", "theorem"))
    assert "hold_decay" not in data["gains"] and data["certificate"]["outside_theorem"] == []


def test_interrupted_then_resumed_gives_the_same_files(run, tmp_path, capsys, monkeypatch):
    _, _, ref, _ = run
    f = _scenario_file(tmp_path)
    out = tmp_path / "d"

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(design_report, "xi_figure", boom)   # after the design, half-way through the folder
    assert main(["design", f, "--out", str(out)] + ARGS) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == (f"rmfac: interrupted (design: the completed chunks are saved in {out}.checkpoint; the same "
                       "command with --resume continues)")
    assert sorted(os.listdir(tmp_path)) == ["d.checkpoint", "sc.toml"]
    monkeypatch.undo()
    assert main(["design", f, "--out", str(out)] + ARGS) == 2        # a checkpoint exists: --resume or remove it
    err = capsys.readouterr().err
    assert "--resume" in err and len(err.strip().splitlines()) == 1
    calls = []
    real = evaluate_module.evaluate_attacks
    monkeypatch.setattr(evaluate_module, "evaluate_attacks", lambda *a, **k: calls.append(1) or real(*a, **k))
    assert main(["design", f, "--out", str(out), "--resume"] + ARGS) == 0
    assert calls == []                                  # every population from the checkpoint
    assert sorted(os.listdir(tmp_path)) == ["d", "sc.toml"]
    for name in ("design.toml", "worst.toml", "tradeoff.csv", "tradeoff.png", "convergence.png", "trajectories_xi.png"):
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name
    a, b = (_timeless(json.loads((d / "result.json").read_text())) for d in (ref, out))
    for d in (a, b):
        d["settings"].pop("scenario_file")
    assert a == b


@pytest.mark.slow
def test_killed_half_way_resumes_to_the_same_files(tmp_path, capsys):
    """SIGKILL half-way through ``rmfac design``, then the same command with --resume (and another --workers):
    the same design.toml, worst.toml and trade-off."""
    f = _scenario_file(tmp_path)
    args = ["design", f] + ARGS
    ref = tmp_path / "ref"
    assert main(args + ["--out", str(ref)]) == 0
    out = tmp_path / "run"
    cp = tmp_path / "run.checkpoint"
    assert kill_after_chunks(args, out, cp, 8) >= 8
    assert not out.exists()
    assert main(args + ["--out", str(out), "--resume", "--workers", "2"]) == 0
    for name in ("design.toml", "worst.toml", "tradeoff.csv"):
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name
    assert not cp.exists()


BAD = [
    (["--gains", "eta,zeta"], "--gains eta,zeta: 'zeta' is not a gain the design can search"),
    (["--gains", "eta,eta"], "--gains eta,eta: 'eta' is listed twice"),
    (["--gains", "hold_decay", "--within", "theorem"], "--gains hold_decay: 'hold_decay' cannot be searched within"),
    (["--within", "inside"], "--within inside: expected accepted or theorem"),
    (["--objective", "nope"], "--objective nope: expected one of tail_max_xi"),
    (["--evaluations", "0"], "--evaluations 0: expected an integer >= 1"),
    (["--evaluations", "1e4"], "--evaluations 1e4: expected an integer >= 1"),
    (["--inner-evaluations", "-3"], "--inner-evaluations -3: expected an integer >= 1"),
    (["--verify-evaluations", "0"], "--verify-evaluations 0: expected an integer >= 1"),
    (["--restarts", "0"], "--restarts 0: expected an integer >= 1"),
    (["--evaluations", "3", "--restarts", "3"], "--restarts 3: expected at most --evaluations (3) design loops with "
                                                "the refinement"),
    (["--select-evaluations", "x"], "--select-evaluations x: expected an integer >= 1"),
    (["--seed", "-1"], "--seed -1: expected an integer >= 0"),
    (["--workers", "two"], "--workers two: expected an integer >= 0"),
    (["--kappa", "-1"], "--kappa -1: expected a number >= 0"),
    (["--fdi-bound", "0.1,0.2,0.3"], "--fdi-bound 0.1,0.2,0.3: expected one number or 2 numbers"),
    (["--kappa", "0"], "allows no attack"),
    (["--steps", "0"], "--steps"),
]


@pytest.mark.parametrize("extra,message", BAD, ids=[" ".join(b[0]) for b in BAD])
def test_bad_arguments_are_refused_before_any_work(tmp_path, capsys, monkeypatch, extra, message):
    f = _scenario_file(tmp_path)
    out = tmp_path / "des"
    calls = []
    monkeypatch.setattr(evaluate_module, "evaluate_attacks", lambda *a, **k: calls.append(1))
    assert main(["design", f, "--out", str(out)] + extra) == 2
    err = capsys.readouterr().err
    assert err.startswith("rmfac: error: ") and err.count("\n") == 1, err
    assert message in err
    assert calls == [] and "design:" not in err            # no simulation, no progress bar
    assert sorted(os.listdir(tmp_path)) == ["sc.toml"]      # nothing written


def test_bad_files_are_refused(tmp_path, capsys):
    f = _scenario_file(tmp_path)
    assert main(["design", str(tmp_path / "none.toml"), "--out", str(tmp_path / "a")]) == 2
    assert "none.toml: no such file" in capsys.readouterr().err
    assert main(["design", f, "--out", f]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    lagged = tmp_path / "lagged.toml"
    lagged.write_text(open(f).read().replace('scheme = "resilient"', 'scheme = "resilient"\ndu_limit = [0.5, 1.0]'))
    assert main(["design", str(lagged), "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "lagged.toml: gains: the scenario's du_limit has one value per input component" in err
    assert sorted(os.listdir(tmp_path)) == ["lagged.toml", "sc.toml"]
