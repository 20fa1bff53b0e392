"""Tests of ``rmfac attack`` (rmfac.analysis.attack.cli) and its folder (rmfac.analysis.report.attack)."""
import csv
import json
import math
import os
import re
import shutil
import subprocess

import matplotlib.image as mpimg
import numpy as np
import pytest
from rmfac.analysis.report import attack as attack_report

import rmfac
from rmfac.cli.commands import main

HERE = os.path.dirname(os.path.abspath(__file__))
LF = os.path.join(HERE, "..", "examples", "scenarios", "leader_follower.toml")
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
STEPS = 200  # the paper's first DoS interval [150, 190) is inside, so the budget has DoS and FDI
FIGURES = ["attack_schedule.png", "convergence.png", "trajectories_xi.png", "trajectories_y.png"]
FILES = ["history.csv", "index.html", "report.md", "result.json", "worst.toml"]


def _scenario_file(folder, steps=STEPS):
    p = folder / "sc.toml"
    p.write_text(open(LF).read().replace("steps = 1500", f"steps = {steps}"))
    return str(p)


def _check_png(path):
    data = open(path, "rb").read()
    assert data[:8] == PNG_MAGIC, path
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    rgb = img[..., :3].reshape(-1, 3)
    assert np.mean(np.any(rgb < 0.95, axis=1)) > 0.02, f"{path} looks blank"


def _num(v):
    return math.inf if v == "inf" else (-math.inf if v == "-inf" else v)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One ``rmfac attack`` run: budget of the scenario, CMA-ES + random search, two schemes, a robustness curve."""
    tmp = tmp_path_factory.mktemp("attack")
    f = _scenario_file(tmp)
    out = tmp / "att"
    rc = main(["attack", f, "--out", str(out), "--evaluations", "48", "--schemes", "resilient,mfac",
               "--robustness", "0:1:2", "--seed", "3"])
    assert rc == 0
    return tmp, f, out, json.loads((out / "result.json").read_text())


def test_writes_every_file(run):
    tmp, _, out, data = run
    assert sorted(os.listdir(out)) == sorted(FILES + FIGURES + ["robustness.csv", "robustness.png"])
    assert sorted(os.listdir(tmp)) == ["att", "sc.toml"]  # no temporary folder left
    assert data["files"] == sorted(os.listdir(out))
    for f in FIGURES + ["robustness.png"]:
        _check_png(out / f)
    # history.csv: optimizer, evaluations, best so far (non-decreasing), the last equal to the best values
    with open(out / "history.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["optimizer", "evaluations", "best_so_far"]
    by = {}
    for opt, e, v in rows[1:]:
        by.setdefault(opt, []).append((int(e), float(v)))
    assert set(by) == {"cmaes", "random"}
    for h in by.values():
        assert [e for e, _ in h] == sorted(e for e, _ in h) and h[-1][0] == 48
        assert all(b >= a for (_, a), (_, b) in zip(h, h[1:]))
    assert by["cmaes"][-1][1] == data["best_value"]
    assert by["random"][-1][1] == data["comparisons"]["random_value"]
    # result.json: the budget, its check and the comparisons
    assert data["objective"] == "tail_max_xi" and data["scheme"] == "resilient" and data["steps"] == STEPS
    assert data["budget"]["dos"][0]["kappa"] == 0.99 and data["budget"]["dos"][0]["tau_d"] == 100.0
    assert data["budget_check"]["ok"] is True
    c = data["comparisons"]
    assert set(c["per_scheme"]) == {"resilient", "mfac"}
    assert c["per_scheme"]["resilient"]["best_value"] == data["best_value"]
    assert c["constant_bias"]["patterns"] == 4096 and c["constant_bias"]["within_budget"] is True
    assert _num(data["best_value"]) > c["own_value"] > c["clean_value"]
    assert data["ratios"]["best_over_own"] == pytest.approx(data["best_value"] / c["own_value"])
    assert data["robustness"]["sizes"] == [0.0, 1.0] and set(data["robustness"]["values"]) == {"resilient", "mfac"}
    assert data["settings"]["evaluations"] == 48 and data["settings"]["seed"] == 3


def test_replay_gives_the_reported_value(run, tmp_path):
    _, _, out, data = run
    r = tmp_path / "R.npz"
    assert main(["simulate", str(out / "worst.toml"), "--out", str(r), "--engine", "batch"]) == 0
    m = rmfac.Result.load(r).metric_values()
    assert abs(m["tail_max_xi"] - data["best_value"]) <= 1e-12
    assert data["replay_value"] == data["best_value"]
    # the replayed attack is inside the budget
    res = rmfac.Result.load(r)
    from rmfac.analysis.attack.budget import AttackBudget

    b = AttackBudget.of(rmfac.load_scenario(run[1]), tau_d=100, t_a=10)
    assert b.check(res.arrays["dos"], res.arrays["delta"])["ok"]


def test_replay_on_the_python_control_engine(run, tmp_path):
    _, _, out, data = run
    r = tmp_path / "R.npz"
    assert main(["simulate", str(out / "worst.toml"), "--out", str(r)]) == 0   # engine control (the default)
    assert abs(rmfac.Result.load(r).metric_values()["tail_max_xi"] - data["best_value"]) <= 1e-12


def test_report_answers_the_question_with_the_numbers(run):
    _, _, out, data = run
    md = (out / "report.md").read_text()
    page = (out / "index.html").read_text()
    assert md.split("\n## ")[1].startswith("Does the resilient scheme help in the worst case?")
    ans = data["answer"]
    assert ans.split(":")[0] in ("Yes, within this budget", "No, not within this budget", "Partly",
                                 "No clear difference within this budget")
    fmt = attack_report.value_text
    for s, v in data["comparisons"]["per_scheme"].items():
        assert f"{s} {fmt(_num(v['best_value']))}" in ans or f"to {fmt(_num(v['best_value']))}" in ans
    assert ans in md
    assert fmt(data["comparisons"]["own_value"]) in md and fmt(data["comparisons"]["random_value"]) in md
    assert fmt(data["comparisons"]["constant_bias"]["best_value"]) in md
    # offline: no network references; every image is a relative link to a file beside the page
    assert not re.search(r"https?://", page) and not re.search(r"https?://", md)
    srcs = re.findall(r'<img src="([^"]+)"', page)
    assert sorted(srcs) == sorted(FIGURES + ["robustness.png"])
    assert set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)) == set(srcs)


def test_progress_bar_and_summary(tmp_path, capsys):
    f = _scenario_file(tmp_path, steps=120)
    out = tmp_path / "a"
    assert main(["attack", f, "--out", str(out), "--fdi-bound", "0.3", "--evaluations", "20", "--optimizer",
                 "random", "--schemes", "resilient", "--no-baseline"]) == 0
    cap = capsys.readouterr()
    assert "attack:" in cap.err and "100%" in cap.err
    assert "budget explicit (--fdi-bound)" in cap.err
    # the plan is printed before the work starts: one random search of 20, nothing else
    assert "plan: 20 candidate attacks (--evaluations 20 per search)\n  resilient: random search: 20\n" in cap.err
    assert cap.err.index("plan:") < cap.err.index("100%")
    assert "worst attack found by random search" in cap.out and "Not answered" in cap.out
    assert max(len(line) for line in cap.out.splitlines()) <= 100 or any(
        " " not in line.strip() for line in cap.out.splitlines() if len(line) > 100)      # only a long path
    data = json.loads((out / "result.json").read_text())
    assert data["budget"] == {"dos": [], "fdi_amplitude": 0.3, "fdi_rate": None, "fdi_agents": "all"}
    assert data["comparisons"]["constant_bias"] is None
    assert data["comparisons"].get("random_value", data["best_value"]) == data["best_value"]  # the search itself
    assert data["budget_check"]["ok"] and data["budget_check"]["jammed_outside"] == 0
    assert sorted(os.listdir(out)) == sorted(FILES + FIGURES)


def test_explicit_dos_budget(tmp_path, capsys):
    f = _scenario_file(tmp_path)
    out = tmp_path / "a"
    assert main(["attack", f, "--out", str(out), "--kappa", "1", "--tau-d", "100", "--xi0", "20", "--t-a", "10",
                 "--max-intervals", "2", "--fdi-bound", "0.2,0.1", "--fdi-rate", "0.05", "--evaluations", "24",
                 "--schemes", "resilient"]) == 0
    err = capsys.readouterr().err
    plan = re.search(r"plan: ([\d,]+) candidate attacks \(--evaluations 24 per search\)\n((?:  .*\n)+)", err)
    parts = dict(line.strip().rsplit(": ", 1) for line in plan.group(2).splitlines())
    assert parts["resilient: CMA-ES search"] == parts["resilient: random search beside it"] == "24"
    assert int(plan.group(1).replace(",", "")) == sum(int(v.replace(",", "")) for v in parts.values())
    data = json.loads((out / "result.json").read_text())
    g = data["budget"]["dos"][0]
    assert (g["kappa"], g["tau_d"], g["xi0"], g["t_a"], g["max_intervals"]) == (1.0, 100.0, 20.0, 10.0, 2)
    assert data["budget"]["fdi_amplitude"] == [0.2, 0.1] and data["budget"]["fdi_rate"] == 0.05
    chk = data["budget_check"]
    assert chk["ok"] and chk["groups"][0]["xi0"] <= 20 + 1e-9 and chk["groups"][0]["intervals"] <= 2
    assert max(chk["max_rate"]) <= 0.05 + 1e-9
    # the scenario's own DoS ([150, 190): 40 steps) is outside Xi0 = 20: the baseline takes the worst attack's DoS
    assert "outside the budget" in data["comparisons"]["constant_bias"]["dos"]
    assert data["comparisons"]["constant_bias"]["within_budget"] is True


BAD = [
    (["--kappa", "-1"], "--kappa -1: expected a number >= 0"),
    (["--kappa", "1", "--tau-d", "0"], "--tau-d 0: expected a number > 0 (or inf)"),
    (["--xi0", "x"], "--xi0 x: expected a number >= 0"),
    (["--fdi-bound", "0.2", "--tau-d", "100"], "--tau-d 100: given without --kappa"),
    (["--xi0", "5", "--kappa", "1", "--t-a", "-3"], "--t-a -3: expected a number > 0 (or inf)"),
    (["--fdi-bound", "0.1,0.2,0.3"], "--fdi-bound 0.1,0.2,0.3: expected one number or 2 numbers (one per component"),
    (["--fdi-bound", "-0.5"], "--fdi-bound -0.5: expected finite numbers >= 0: one, or one per component"),
    (["--fdi-bound", "0.1,,0.2"], "--fdi-bound 0.1,,0.2: expected finite numbers >= 0: one, or one per component"),
    (["--fdi-rate", "0.1"], "--fdi-rate 0.1: given without --fdi-bound"),
    (["--budget-of-scenario", "--kappa", "1"], "--kappa 1: cannot be combined with --budget-of-scenario"),
    (["--max-intervals", "1.5"], "--max-intervals 1.5: expected an integer >= 0"),
    (["--kappa", "0"], "allows no attack"),
    (["--evaluations", "0"], "--evaluations 0: expected an integer >= 1"),
    (["--evaluations", "ten"], "--evaluations ten: expected an integer >= 1"),
    (["--optimizer", "sgd"], "--optimizer sgd: expected cmaes or random"),
    (["--objective", "nope"], "--objective nope: expected one of tail_max_xi"),
    (["--seed", "-1"], "--seed -1: expected an integer >= 0"),
    (["--schemes", "resilient,pid"], "--schemes resilient,pid: expected all or a comma-separated list"),
    (["--robustness", "0:1"], "--robustness 0:1: expected START:STOP:COUNT or v1,v2,..."),
    (["--robustness=-1,2"], "--robustness -1,2: expected START:STOP:COUNT"),
    (["--robustness-vary", "gain"], "--robustness-vary gain: expected one of fdi_scale"),
    (["--workers", "-2"], "--workers -2: expected an integer >= 0"),
]


@pytest.mark.parametrize("extra,message", BAD, ids=[" ".join(b[0]) for b in BAD])
def test_bad_arguments_are_refused_before_any_work(tmp_path, capsys, extra, message):
    f = _scenario_file(tmp_path)
    out = tmp_path / "att"
    assert main(["attack", f, "--out", str(out)] + extra) == 2
    err = capsys.readouterr().err
    assert err.startswith("rmfac: error: ") and err.count("\n") == 1, err
    assert message in err
    assert "attack:" not in err  # no progress bar: no search started
    assert not out.exists()
    assert sorted(os.listdir(tmp_path)) == ["sc.toml"]


def test_bad_files_are_refused(tmp_path, capsys):
    f = _scenario_file(tmp_path)
    assert main(["attack", str(tmp_path / "none.toml"), "--out", str(tmp_path / "a")]) == 2
    assert "none.toml: no such file" in capsys.readouterr().err
    assert main(["attack", f, "--out", f]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    assert main(["attack", f, "--out", str(tmp_path / "no" / "a")]) == 2
    assert "does not exist" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(open(f).read().replace("eta = 0.1", "eta = -0.1"))
    assert main(["attack", str(bad), "--out", str(tmp_path / "a")]) == 2
    assert capsys.readouterr().err.startswith("rmfac: error: ")
    assert sorted(os.listdir(tmp_path)) == ["bad.toml", "sc.toml"]
    # a scenario without any attack has an empty budget of its own
    clean = tmp_path / "clean.toml"
    text = open(f).read()
    clean.write_text(text[:text.index("[attack.fdi]")] + text[text.index("[controller]"):])
    assert main(["attack", str(clean), "--out", str(tmp_path / "a")]) == 2
    assert "allows no attack" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()


def test_interrupt_leaves_nothing(tmp_path, capsys, monkeypatch):
    f = _scenario_file(tmp_path, steps=100)

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(attack_report, "_y_figure", boom)  # half-way through writing the folder
    out = tmp_path / "a"
    assert main(["attack", f, "--out", str(out), "--fdi-bound", "0.2", "--evaluations", "8", "--optimizer", "random",
                 "--schemes", "resilient", "--no-baseline"]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    # one line; the searched populations are kept for --resume (and said so on it), nothing else is left
    assert err[-1] == (f"rmfac: interrupted (attack: the completed chunks are saved in {out}.checkpoint; the same "
                       "command with --resume continues)")
    assert not any("completed chunks" in line for line in err[:-1])
    assert sorted(os.listdir(tmp_path)) == ["a.checkpoint", "sc.toml"]
    monkeypatch.undo()
    assert main(["attack", f, "--out", str(out), "--fdi-bound", "0.2", "--evaluations", "8", "--optimizer", "random",
                 "--schemes", "resilient", "--no-baseline", "--resume"]) == 0
    assert sorted(os.listdir(tmp_path)) == ["a", "sc.toml"]


def test_rewrite_into_existing_folder(tmp_path):
    f = _scenario_file(tmp_path, steps=100)
    out = tmp_path / "a"
    args = ["attack", f, "--out", str(out), "--fdi-bound", "0.2", "--evaluations", "8", "--optimizer", "random",
            "--schemes", "resilient", "--no-baseline"]
    assert main(args + ["--robustness", "0,1"]) == 0
    assert (out / "robustness.png").exists()
    (out / "notes.txt").write_text("mine")
    assert main(args) == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert not (out / "robustness.png").exists() and not (out / "robustness.csv").exists()
    assert sorted(os.listdir(tmp_path)) == ["a", "sc.toml"]


def test_workers_give_the_same_result(run, tmp_path):
    _, f, _, _ = run
    outs = []
    for w in ("0", "2"):
        out = tmp_path / f"w{w}"
        assert main(["attack", f, "--out", str(out), "--evaluations", "40", "--schemes", "resilient", "--no-baseline",
                     "--workers", w]) == 0
        outs.append(json.loads((out / "result.json").read_text()))
    assert outs[0]["best_value"] == outs[1]["best_value"]
    assert (tmp_path / "w0" / "worst.toml").read_text() == (tmp_path / "w2" / "worst.toml").read_text()


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian package 'chromium')")
def test_html_renders_in_headless_chromium(run, tmp_path):
    _, _, out, _ = run
    shot = tmp_path / "shot.png"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}", "--window-size=1200,3000",
           f"file://{out / 'index.html'}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert shot.exists(), f"no screenshot; chromium exit {proc.returncode}: {proc.stderr[-2000:]}"
    img = mpimg.imread(shot)
    assert img.shape[:2] == (3000, 1200)
    rgb = np.round(img[..., :3] * 255).astype(np.uint8).reshape(-1, 3)
    assert np.mean(np.any(rgb < 245, axis=1)) > 0.05, "screenshot nearly blank"
    assert len(np.unique(rgb, axis=0)) > 50  # text, tables and the figures, not a flat page
    # the first figure (the attack schedule) is drawn: its red DoS band and coloured FDI lines are on the page
    # (the jammed cells are drawn in rmfac.plot.figures.DOS_COLOR, tab:red = (214, 39, 40); agent 4's thin curves
    # have that colour too, so only pixels inside a solid red block (3 x 3 neighbourhood) count)
    m = np.all(np.abs(rgb.astype(int) - [214, 39, 40]) < 25, axis=1).reshape(img.shape[:2])
    red = m[1:-1, 1:-1] & m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]
    assert red.sum() > 500, "no jammed (red) cells of the attack schedule on the page"


def test_random_search_beating_the_main_search_is_said():
    from types import SimpleNamespace

    from rmfac.analysis.report.attack import random_beat_main

    def study(random_value, best, optimizer="cmaes"):
        main = SimpleNamespace(comparisons={"random_value": random_value}, best_value=best)
        return SimpleNamespace(main=main, settings={"optimizer": optimizer}, scheme="resilient")

    assert random_beat_main(study(49.76, 27.55)) == (
        "random search found a worse attack (49.76) than CMA-ES (27.55) on the resilient scheme with the same "
        "evaluations: the worst case is at least 49.76, and worst.toml holds the CMA-ES attack")
    assert random_beat_main(study(20.0, 27.55)) is None
    assert random_beat_main(study(27.55, 27.55)) is None
    assert random_beat_main(study(49.76, 27.55, optimizer="random")) is None
