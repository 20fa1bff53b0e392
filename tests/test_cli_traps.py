"""The command line without traps: the fast engine by default, --steps, wrong --out extensions refused,
files and folders with a normal file's mode, Ctrl-C as one line and status 130, certify --strict."""
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest

import rmfac
from rmfac.cli.commands import main
from rmfac.files import current_umask, write_atomic

HERE = os.path.dirname(os.path.abspath(__file__))
LF = os.path.join(HERE, "..", "examples", "scenarios", "leader_follower.toml")


def _rmfac():
    exe = shutil.which("rmfac")
    return [exe] if exe else [sys.executable, "-c", "import sys, rmfac.cli.console; sys.exit(rmfac.cli.console.run())"]


def test_simulate_defaults_to_the_batched_engine(tmp_path, capsys):
    sc = rmfac.paper_scenario("leader-follower", steps=30)
    assert rmfac.simulate(sc).meta["engine"] == "batch"
    out = tmp_path / "r.npz"
    assert main(["simulate", LF, "--steps", "30", "--out", str(out)]) == 0
    res = rmfac.Result.load(out)
    assert res.meta["engine"] == "batch"
    text = capsys.readouterr().out
    assert "engine batch" in text and "None" not in text and max(len(ln) for ln in text.splitlines()[1:]) <= 100
    # 30 steps: the leader-follower agents have not settled (checked on the arrays) -> said in words
    err = res.tracking_error().max(axis=1)
    assert err[-1] > 0.2 and "settling step = - (never stays <= 0.2 to the end), diverged at = -" in text


@pytest.mark.parametrize("steps", [1, 25])
def test_steps_replaces_the_files_steps(tmp_path, steps):
    out = tmp_path / "r.npz"
    assert main(["simulate", LF, "--steps", str(steps), "--out", str(out)]) == 0
    res = rmfac.Result.load(out)
    assert res.arrays["y"].shape[0] == steps + 1 and res.arrays["u"].shape[0] == steps
    assert res.meta["scenario"]["steps"] == steps
    csv = tmp_path / "mc.csv"
    assert main(["montecarlo", LF, "--steps", str(steps), "--seeds", "3", "--out", str(csv)]) == 0
    assert len(csv.read_text().splitlines()) == 4


@pytest.mark.parametrize("argv", [["simulate", LF, "--steps", "0"],
                                  ["montecarlo", LF, "--seeds", "2", "--steps", "-3"]])
def test_bad_steps_is_one_line(tmp_path, capsys, argv):
    ext = ".npz" if argv[0] == "simulate" else ".csv"
    out = tmp_path / f"x{ext}"
    assert main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--steps" in err[0] and "positive" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("argv,name", [
    (["simulate", LF], "four.csv"), (["simulate", LF], "result"), (["montecarlo", LF, "--seeds", "2"], "mc.npz"),
    (["certify", LF], "cert.txt"), (["sweep", LF, "--grid", "eta=0.1,0.2"], "sweep.json"),
])
def test_a_wrong_out_extension_is_refused(tmp_path, capsys, argv, name):
    out = tmp_path / name
    assert main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rmfac: error: --out") and "ending in" in err[0], err
    assert os.listdir(tmp_path) == []


def test_files_and_folders_get_a_new_files_mode(tmp_path):
    """Written files 0666 & ~umask, report folders 0777 & ~umask (0644 / 0755 under umask 022), not the
    0600 / 0700 of the temporary names they are written under."""
    from rmfac.files import write_folder

    old = os.umask(0o022)
    try:
        p = tmp_path / "a.txt"
        write_atomic(p, "x")
        assert os.stat(p).st_mode & 0o777 == 0o644
        assert main(["simulate", LF, "--steps", "5", "--out", str(tmp_path / "r.npz")]) == 0
        assert os.stat(tmp_path / "r.npz").st_mode & 0o777 == 0o644

        def fill(folder):
            (open(os.path.join(folder, "page.md"), "w")).close()
            return ["page.md"]

        write_folder(tmp_path / "rep", fill)
        assert os.stat(tmp_path / "rep").st_mode & 0o777 == 0o755
        os.umask(0o077)
        write_atomic(tmp_path / "b.txt", b"y")
        assert os.stat(tmp_path / "b.txt").st_mode & 0o777 == 0o600 == 0o666 & ~current_umask()
    finally:
        os.umask(old)
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.txt", "r.npz", "rep"]      # no temporary left


def _start(args, cwd, marker="simulate"):
    """The command as a child process; returns (process, stderr lines list, event set once the
    progress bar (``marker``) has appeared)."""
    proc = subprocess.Popen(_rmfac() + args, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    lines, seen = [], threading.Event()

    def read():
        buf = ""
        while True:
            ch = proc.stderr.read(1)
            if not ch:
                break
            buf += ch
            if marker in buf:
                seen.set()
            if ch in "\n\r":
                lines.append(buf)
                buf = ""
        if buf:
            lines.append(buf)

    threading.Thread(target=read, daemon=True).start()
    return proc, lines, seen


@pytest.mark.parametrize("delay", [0.03, 0.06, 0.09, 0.12, 0.2])
def test_ctrl_c_while_the_command_starts_is_one_line_too(tmp_path, delay):
    """SIGINT while python and rmfac are still importing (the audit saw a traceback up to ~0.12 s):
    no traceback from rmfac's code (Python's own start-up, before any rmfac module runs, can still be
    interrupted so), status 130, nothing written."""
    out = tmp_path / "r.npz"
    proc = subprocess.Popen(_rmfac() + ["simulate", LF, "--steps", "50", "--out", str(out)], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    if proc.returncode == 0:             # a fast machine finished first: nothing to judge
        return
    assert not out.exists()
    if "Traceback" in err:
        # only python's own start-up (site) and the ~10 ms before rmfac.cli.console.run installs its
        # handler may still be interrupted so: the packages' __init__ files (rmfac, rmfac.model, ... each
        # building its lazy API with rmfac/_api.py) and console's own import; never anything that runs
        import re

        frames = set(re.findall(r'File "' + re.escape(os.path.dirname(rmfac.__file__)) + r'/([\w/]+\.py)"', err))
        assert all(f.endswith("__init__.py") or f in ("_api.py", "cli/console.py") for f in frames), err
        assert "in run" not in err, err
        return
    assert proc.returncode in (130, -signal.SIGINT), (proc.returncode, err)
    if proc.returncode == 130:
        assert err.strip().splitlines()[-1] == "rmfac: interrupted", err
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_is_one_line_status_130_and_no_output(tmp_path, sig, status):
    """SIGINT (SIGTERM) to a running ``rmfac simulate`` (the slow engine, so that it is mid-run): status
    130 (143), the last line ``rmfac: interrupted``, no traceback, no result file and no temporary file."""
    out = tmp_path / "r.npz"
    proc, lines, seen = _start(["simulate", LF, "--engine", "control", "--steps", "20000", "--out", str(out)],
                               tmp_path)
    assert seen.wait(240), "the run did not start"
    time.sleep(1.0)
    proc.send_signal(sig)
    rc = proc.wait(60)
    time.sleep(0.2)
    text = "".join(lines)
    assert rc == status, text
    assert "Traceback" not in text
    assert text.strip().splitlines()[-1].strip().endswith("rmfac: interrupted")
    assert os.listdir(tmp_path) == []


@pytest.mark.slow
def test_certify_strict_exits_1_unless_certified(tmp_path):
    """A margin of 0.9 fails the contraction conditions: status 0 without --strict, 1 with it."""
    out = tmp_path / "cert.json"
    base = _rmfac() + ["certify", LF, "--steps", "200", "--margin", "0.9", "--out", str(out)]
    plain = subprocess.run(base, capture_output=True, text=True)
    assert plain.returncode == 0, plain.stderr
    assert json.loads(out.read_text())["verdict"] == "not certified"
    strict = subprocess.run(base + ["--strict"], capture_output=True, text=True)
    assert strict.returncode == 1, strict.stderr


@pytest.mark.parametrize("cmd", [["attack", LF], ["design", LF], ["certify", LF],
                                 ["sweep", LF, "--grid", "eta=0.1,0.2"]])
def test_steps_is_offered_wherever_a_scenario_is_read(tmp_path, capsys, cmd):
    out = tmp_path / ("att" if cmd[0] in ("attack", "design") else "x.json" if cmd[0] == "certify" else "x.csv")
    assert main(cmd + ["--steps", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--steps 0" in err[0], err
    assert os.listdir(tmp_path) == []


SWALLOWED = """
import os, signal, sys
from rmfac import interrupt
from rmfac.files import write_atomic
interrupt.install()
try:
    os.kill(os.getpid(), signal.SIGINT)      # as if raised inside a C callback that swallows it
    signal.pthread_kill(signal.pthread_self(), 0)
except KeyboardInterrupt:
    pass
path = sys.argv[1]
try:
    write_atomic(path, "x")
except interrupt.Interrupted as e:
    print("refused", e.status)
try:
    interrupt.check()
except interrupt.Interrupted as e:
    print("check", e.status)
print(sorted(os.listdir(os.path.dirname(path))))
"""


def test_a_swallowed_interrupt_still_stops_the_next_progress_call_and_any_write(tmp_path):
    """Code that swallows the first KeyboardInterrupt (numba's compiler callbacks print "Exception
    ignored" and go on) must not let the run finish and write its output: the signal stays pending."""
    run = subprocess.run([sys.executable, "-c", SWALLOWED, str(tmp_path / "r.txt")], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split("\n")[:3] == ["refused 130", "check 130", "[]"]


def test_a_cold_engine_is_announced(tmp_path, capsys, monkeypatch):
    """The first run after installation compiles for minutes: the command says so on stderr first."""
    from rmfac import jitcache

    out = tmp_path / "r.npz"
    monkeypatch.setattr(jitcache, "cold", lambda: True)
    assert main(["simulate", LF, "--steps", "5", "--out", str(out)]) == 0
    assert capsys.readouterr().err.startswith("rmfac: first use of these sources: compiling the engine")
    monkeypatch.setattr(jitcache, "cold", lambda: False)
    assert main(["simulate", LF, "--steps", "5", "--out", str(out)]) == 0
    assert "compiling" not in capsys.readouterr().err


def test_cold_follows_the_source_stamp(monkeypatch):
    from rmfac import jitcache

    rmfac.simulate(rmfac.paper_scenario("leaderless", steps=3))          # compiled and cached now
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert jitcache.cold() is False
    monkeypatch.setattr(jitcache, "_recorded", lambda: "another stamp")  # sources changed since the cache
    assert jitcache.cold() is True


def test_cold_with_a_cache_elsewhere(monkeypatch, tmp_path):
    from rmfac import jitcache

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert jitcache.cold() is True                                       # an empty cache: compiled afresh
    (tmp_path / "x" / "rmfac").mkdir(parents=True)
    (tmp_path / "x" / "rmfac" / "batch._run-12.py311.nbi").write_bytes(b"")
    assert jitcache.cold() is False                                      # entries there: cannot be known


def test_a_long_run_gets_a_status_line_and_a_short_one_none(capsys):
    from rmfac.cli.commands import status_after

    with status_after(0.2, "still busy"):
        time.sleep(0.6)
    with status_after(5.0, "never"):
        time.sleep(0.01)
    time.sleep(0.3)
    assert capsys.readouterr().err == "still busy\n"


@pytest.mark.parametrize("name", ["figs.png", "out.json", "r.CSV"])
def test_a_file_name_for_an_output_folder_is_refused(tmp_path, capsys, name):
    out = tmp_path / name
    assert main(["reproduce", "--steps", "20", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"rmfac: error: --out {out}: expected a folder (the files are written into it), got a file name "
                   f"ending in {os.path.splitext(name)[1]}")
    assert os.listdir(tmp_path) == []


def test_warnings_are_one_line_each(tmp_path, capsys):
    """A gain outside the theorem's range (GainRangeWarning, while the file loads) and a diverging run
    (RuntimeWarning): ``rmfac: warning: ...`` lines, no source path, no second line."""
    f = tmp_path / "lf.toml"
    f.write_text(open(LF).read().replace("eta = 0.1", "eta = 1.9"))
    main(["simulate", str(f), "--steps", "300", "--out", str(tmp_path / "r.npz")])
    err = capsys.readouterr().err.strip().splitlines()
    assert err and all(line.startswith("rmfac: warning: ") for line in err), err
    assert any("eta" in line for line in err) and not any(".py:" in line for line in err)


def test_certify_refuses_a_baseline_scheme_before_simulating(tmp_path, capsys, monkeypatch):
    import rmfac.sim.engines

    f = tmp_path / "mf.toml"
    f.write_text(open(LF).read().replace('scheme = "resilient"', 'scheme = "mfac"'))
    assert 'scheme = "mfac"' in f.read_text()
    monkeypatch.setattr(rmfac.sim.engines, "simulate", lambda *a, **k: pytest.fail("simulated"))
    assert main(["certify", str(f), "--steps", "20"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"rmfac: error: {f}: controller.scheme = 'mfac': certify checks the proof of the resilient "
                   "scheme (its observers); the baselines have none to check")
