"""The rmfac command line: simulate, reproduce, errors."""
import argparse
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import rmfac
from rmfac.cli.commands import main

HERE = os.path.dirname(os.path.abspath(__file__))
EXAMPLES = os.path.join(HERE, "..", "examples", "scenarios")
LF = os.path.join(EXAMPLES, "leader_follower.toml")

SCENARIO_ARRAYS = {  # docs/results.rst, with T, N, n, m symbolic
    "y": ("T+1", "N", "n"), "u": ("T", "N", "m"), "y0": ("T", "n"), "xi": ("T", "N", "n"),
    "xi_measured": ("T", "N", "n"), "delta": ("T", "N", "n"), "dos": ("T", "N", "n"), "chi": ("T", "N", "n"),
    "phi_hat": ("T", "N", "n", "m"), "reset": ("T", "N"), "chi_hat": ("T", "N", "n"),
    "chi_tilde": ("T", "N", "n"), "theta_hat": ("T", "N", "n"), "d_hat": ("T", "N", "n"),
    "delta_hat": ("T", "N", "n"),
}


def _short(tmp_path, src=LF, steps=40, **controller):
    text = open(src).read().replace("steps = 1500", f"steps = {steps}")
    for k, v in controller.items():
        lines = [ln if not ln.startswith(f"{k} =") else f"{k} = {v}" for ln in text.splitlines()]
        text = "\n".join(lines)
    p = tmp_path / "sc.toml"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("scheme", ["resilient", "mfac", "dos-compensation"])
@pytest.mark.parametrize("engine", ["control", "batch"])
def test_simulate_writes_exactly_the_scenario_arrays(tmp_path, scheme, engine, capsys):
    f = _short(tmp_path, scheme=f'"{scheme}"')
    out = tmp_path / "r.npz"
    assert main(["simulate", f, "--out", str(out), "--engine", engine]) == 0
    z = np.load(out)
    T, N, n, m = 40, 6, 2, 2
    dims = {"T": T, "T+1": T + 1, "N": N, "n": n, "m": m}
    expected = {k: v for k, v in SCENARIO_ARRAYS.items()
                if scheme == "resilient" or k not in ("chi_hat", "chi_tilde", "theta_hat", "d_hat", "delta_hat")}
    assert set(z.files) == set(expected) | {"meta"}
    for k, shape in expected.items():
        assert z[k].shape == tuple(dims[s] for s in shape), k
        assert z[k].dtype == (np.bool_ if k == "reset" else np.float64), k
    meta = json.loads(str(z["meta"]))
    assert meta["engine"] == engine and meta["diverged_at"] is None
    assert meta["version"] == rmfac.__version__
    sc = meta["scenario"]
    assert sc["controller"]["scheme"] == scheme and sc["controller"]["eps1"] == 1e-5
    assert sc["controller"]["phi0"] == [[-1.0, 0.0], [0.0, -1.0]] and sc["steps"] == 40
    # the file's arrays are the run's arrays
    res = rmfac.simulate(rmfac.load_scenario(f), engine=engine)
    for k in expected:
        np.testing.assert_array_equal(z[k], res.arrays[k])
    assert "tail max" in capsys.readouterr().out


def test_leaderless_result_has_no_y0(tmp_path):
    f = _short(tmp_path, os.path.join(EXAMPLES, "leaderless.toml"))
    out = tmp_path / "r.npz"
    assert main(["simulate", f, "--out", str(out), "--engine", "batch"]) == 0
    assert "y0" not in np.load(out).files


BAD = [
    ("missing file", None, "no such file"),
    ("invalid toml", "steps = = 3\n", "invalid TOML"),
    ("unknown key", "EXTRA", r"controller\.gamma: unknown key in \[controller\]"),
    ("out of range", ("rho = 0.1", "rho = 2.5"), r"controller.rho = 2.5: expected a finite number in \(0, 2\]"),
    ("no spanning tree", ("pinning = [1, 0, 0, 1, 0, 0]", "pinning = [0, 0, 0, 1, 0, 0]"),
     r"agents \[0, 1, 2\] are not reachable from the leader"),
    ("leader in leaderless", "LEADERLESS+LEADER", "leader: a leader block is refused in a leaderless scenario"),
]


@pytest.mark.parametrize("case,edit,message", BAD, ids=[b[0] for b in BAD])
def test_bad_input_one_line_and_no_file(tmp_path, capsys, case, edit, message):
    out = tmp_path / "r.npz"
    if edit is None:
        f = str(tmp_path / "nope.toml")
    elif edit == "EXTRA":
        f = _short(tmp_path)
        open(f, "a").write("gamma = 3\n")
    elif edit == "LEADERLESS+LEADER":
        f = _short(tmp_path, os.path.join(EXAMPLES, "leaderless.toml"))
        open(f, "a").write("\n[leader]\nstarts = [0]\nvalues = [[1, 1]]\n")
    elif isinstance(edit, tuple):
        f = _short(tmp_path)
        text = open(f).read()
        assert edit[0] in text
        open(f, "w").write(text.replace(edit[0], edit[1]))
    else:
        f = str(tmp_path / "bad.toml")
        open(f, "w").write(edit)
    assert main(["simulate", f, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"rmfac: error: {f}")
    import re
    assert re.search(message, err), err
    assert not out.exists()
    assert os.listdir(tmp_path) == [os.path.basename(f)] if os.path.exists(f) else os.listdir(tmp_path) == []


def test_simulate_out_folder_missing(tmp_path, capsys):
    f = _short(tmp_path)
    assert main(["simulate", f, "--out", str(tmp_path / "no" / "r.npz")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_reproduce_short(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["reproduce", "--out", str(out), "--steps", "60"]) == 0
    files = set(os.listdir(out))
    assert "summary.md" in files and "runs" in files
    pngs = [f for f in files if f.endswith(".png")]
    assert len(pngs) == 16
    for p in pngs:
        assert open(out / p, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    assert len(os.listdir(out / "runs")) == 12
    summary = (out / "summary.md").read_text()
    for s in ("leaderless", "leader-follower"):
        for sch in ("resilient", "mfac", "dos-compensation"):
            for a in ("none", "fdi+dos"):
                assert f"| {s} | {sch} | {a} |" in summary
    for p in pngs:
        assert f"]({p})" in summary
    # progress went to stderr, one line per run; stdout ends with the computed figures, as in summary.md
    cap = capsys.readouterr()
    assert cap.err.count("[") >= 12
    section = summary.split("## What the computed figures say")[1].split("\n#")[0]
    bullets = [ln for ln in section.splitlines() if ln.startswith("- ")]
    assert len(bullets) == 2 and "tail RMS tracking error" in bullets[0]
    printed = " ".join(cap.out.split("summary.md)", 1)[1].split())
    assert printed == " ".join(" ".join(bullets).split())
    assert max(len(line) for line in cap.out.splitlines()[1:]) <= 100
    # nothing left behind beside the output folder
    assert os.listdir(tmp_path) == ["rep"]


def test_reproduce_bad_parent(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "a" / "b")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_console_script_help():
    exe = shutil.which("rmfac") or os.path.join(os.path.dirname(sys.executable), "rmfac")
    out = subprocess.run([exe, "--help"], capture_output=True, text=True, check=True).stdout
    assert "simulate" in out and "reproduce" in out
    out = subprocess.run([exe, "simulate", "--help"], capture_output=True, text=True, check=True).stdout
    assert "--engine" in out and "--out" in out


def test_simulate_control_shows_progress(tmp_path, capsys):
    f = _short(tmp_path, steps=30)
    assert main(["simulate", f, "--out", str(tmp_path / "r.npz"), "--engine", "control"]) == 0
    assert "30/30" in capsys.readouterr().err


def test_progress_callback_counts_every_step():
    seen = []
    rmfac.simulate(rmfac.paper_scenario("leaderless", steps=12), engine="control",
                   progress=lambda done, total: seen.append((done, total)))
    assert seen == [(k, 12) for k in range(1, 13)]


# ------------------------------------------------------------------ start-up: lazy imports, quick --help

HEAVY = ("numba", "control", "cvxpy", "scipy", "matplotlib")


def _fresh_python(code):
    """Run ``code`` in a new interpreter (nothing imported yet) and return what it printed as JSON."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return json.loads(out.splitlines()[-1])


def _commands():
    from rmfac.cli.commands import _parser

    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


def test_every_help_exits_0_and_imports_nothing_heavy():
    # the console script is rmfac.cli.commands:main (pyproject.toml [project.scripts])
    got = _fresh_python(f"""
import contextlib, io, json, sys
from rmfac.cli.commands import _parser, main
import argparse
sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
codes = {{}}
for argv in [["--help"]] + [[c, "--help"] for c in sub.choices]:
    with contextlib.redirect_stdout(io.StringIO()) as text:
        try:
            main(argv)
            codes[" ".join(argv)] = None
        except SystemExit as e:
            codes[" ".join(argv)] = e.code
    assert "usage: rmfac" in text.getvalue(), argv
print(json.dumps({{"codes": codes, "heavy": sorted(m for m in sys.modules if m.split(".")[0] in {HEAVY!r}),
                  "analysis": sorted(m for m in sys.modules if m.startswith("rmfac.analysis."))}}))
""")
    assert {"simulate", "reproduce", "montecarlo", "certify", "sweep", "report", "attack", "design"} <= {
        c.split()[0] for c in got["codes"] if c != "--help"}
    assert all(code == 0 for code in got["codes"].values()), got["codes"]
    assert got["heavy"] == []
    # the parsers only (and the packages' lazy __init__ files, the errors they name)
    assert set(got["analysis"]) <= {"rmfac.analysis.cli", "rmfac.analysis.attack.cli", "rmfac.analysis.robust.cli",
                                    "rmfac.analysis.errors", "rmfac.analysis.attack", "rmfac.analysis.checks",
                                    "rmfac.analysis.report", "rmfac.analysis.robust"}
    assert "rmfac.analysis.robust.cli" in got["analysis"]


@pytest.mark.parametrize("command", ["--help", "simulate", "reproduce", "montecarlo", "certify", "sweep", "report",
                                     "attack", "design"])
def test_console_script_help_exits_0(command):
    exe = shutil.which("rmfac") or os.path.join(os.path.dirname(sys.executable), "rmfac")
    argv = [exe, "--help"] if command == "--help" else [exe, command, "--help"]
    out = subprocess.run(argv, capture_output=True, text=True, check=True).stdout
    assert out.startswith("usage: rmfac")


def test_every_option_help_shows_its_default():
    for name, parser in _commands().items():
        formatter = parser._get_formatter()
        for action in parser._actions:
            if not action.option_strings or action.required or action.default is argparse.SUPPRESS:
                continue
            help_text = formatter._get_help_string(action)
            assert "default" in help_text, (name, action.option_strings)
            if "%(default)" in help_text:
                assert help_text.endswith(" (default: %(default)s)") or help_text.endswith(" (default: none)")
    assert "(default: none)" in _commands()["attack"].format_help()
    sw = " ".join(_commands()["sweep"].format_help().split())
    assert "contraction margin c of the sweep checks (default: 0.01)" in sw
    assert "(default: False)" in " ".join(_commands()["montecarlo"].format_help().split())


def test_import_rmfac_and_analysis_are_lazy():
    got = _fresh_python(f"""
import json, sys
import rmfac
after_rmfac = sorted(m for m in sys.modules if m.split(".")[0] in {HEAVY!r})
from rmfac import analysis
after_analysis = sorted(m for m in sys.modules if m.split(".")[0] in {HEAVY!r})
print(json.dumps([after_rmfac, after_analysis, rmfac.__version__]))
""")
    assert got == [[], [], rmfac.__version__]


def test_public_names_resolve_and_are_listed():
    from rmfac import analysis

    for package in (rmfac, analysis):
        listed = dir(package)
        for name in package.__all__:
            assert getattr(package, name) is not None, name
            assert name in listed, name
            scope = {}
            exec(f"from {package.__name__} import {name}", scope)
            assert scope[name] is getattr(package, name)
        with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
            package.no_such_name  # noqa: B018
    assert isinstance(rmfac.model.gains, type(rmfac)) and rmfac.model.gains.__name__ == "rmfac.model.gains"
    for sub in ("kernel", "model", "sim", "plot", "cli", "analysis"):
        assert getattr(rmfac, sub).__name__ == f"rmfac.{sub}"
        assert sub in dir(rmfac)
    for sub in ("sim.network", "sim.batch", "sim.engines", "model.scenario", "model.plants", "sim.blocks"):
        parent, leaf = sub.split(".")
        assert getattr(getattr(rmfac, parent), leaf).__name__ == f"rmfac.{sub}"
    assert rmfac.simulate is rmfac.sim.engines.simulate and rmfac.Scenario is rmfac.model.scenario.Scenario


def test_no_name_is_both_a_function_and_a_submodule():
    # rmfac.analysis.certify and rmfac.analysis.sweep are functions; their modules are named certificates and
    # sweeps, so importing the modules first (rmfac.analysis.report.sweep imports rmfac.analysis.sweeps) changes
    # nothing, and a package whose API map names one of its submodules is refused at import
    got = _fresh_python("""
import json
import rmfac.analysis.report.sweep, rmfac.analysis.certificates
from rmfac import analysis
from rmfac.analysis import sweep
print(json.dumps([callable(rmfac.analysis.certify), type(rmfac.analysis.certify).__name__, type(sweep).__name__,
                  type(rmfac.analysis.checks.observer).__name__, type(rmfac.analysis.certificates).__name__]))
""")
    assert got == [True, "function", "function", "module", "module"]
    import types

    from rmfac._api import lazy_api

    fake = types.ModuleType("rmfac_fake_pkg")
    fake.__path__ = [os.path.join(os.path.dirname(rmfac.__file__), "sim")]
    sys.modules["rmfac_fake_pkg"] = fake
    try:
        with pytest.raises(ValueError, match=r"\['batch'\] name both a submodule and an exported object"):
            lazy_api("rmfac_fake_pkg", {"engines": "batch"})
    finally:
        del sys.modules["rmfac_fake_pkg"]
