"""Checkpoint and resume of sweeps: work saved as it completes, resumed to the identical file."""
import importlib
import os
import signal
import subprocess
import sys
import time

import pytest
from rmfac.analysis.sweeps import sweep

import rmfac
from rmfac.cli.commands import main
from rmfac.errors import CheckpointError

sweep_module = importlib.import_module("rmfac.analysis.sweeps")        # rmfac.analysis.sweep is the function
LF = os.path.join(os.path.dirname(__file__), "..", "examples", "scenarios", "leader_follower.toml")
GRID = {"eta": [0.05, 0.1, 0.15, 0.2, 0.25], "mu": [0.5, 1.0]}


def _counting(monkeypatch):
    calls = []
    real = sweep_module._run_points

    def run(*args):
        calls.append(len(args[1]["eta"]))
        return real(*args)

    monkeypatch.setattr(sweep_module, "_run_points", run)
    return calls


class Stop(Exception):
    pass


def test_interrupted_sweep_resumes_to_the_same_rows(tmp_path, monkeypatch):
    sc = rmfac.paper_scenario("leader-follower", steps=120)
    whole = sweep(sc, GRID, seeds=2).csv_text()
    cp = tmp_path / "sw.csv.checkpoint"

    def stop_after_two(done, total):
        if done >= 4:
            raise Stop

    with pytest.raises(Stop):
        sweep(sc, GRID, seeds=2, points_per_task=2, checkpoint=cp, progress=stop_after_two)
    saved = sorted(f for f in os.listdir(cp) if f.startswith("chunk-"))
    assert saved == ["chunk-000000.npz", "chunk-000001.npz"]
    calls = _counting(monkeypatch)
    seen = []
    again = sweep(sc, GRID, seeds=2, points_per_task=2, checkpoint=cp, resume=True,
                  progress=lambda d, t: seen.append(d))
    assert len(calls) == 3 and seen[0] == 4 and seen[-1] == 10           # 3 of 5 chunks computed
    assert again.csv_text() == whole


def test_a_checkpoint_is_refused_when_the_settings_differ_or_it_is_missing(tmp_path):
    sc = rmfac.paper_scenario("leader-follower", steps=60)
    cp = tmp_path / "c"
    sweep(sc, {"eta": [0.1, 0.2]}, checkpoint=cp, points_per_task=1)
    with pytest.raises(CheckpointError, match="exists"):
        sweep(sc, {"eta": [0.1, 0.2]}, checkpoint=cp, points_per_task=1)
    with pytest.raises(CheckpointError, match=r"other settings \(grid: .*0.1, 0.2.* there, .*0.1, 0.3.* now"):
        sweep(sc, {"eta": [0.1, 0.3]}, checkpoint=cp, points_per_task=1, resume=True)
    with pytest.raises(CheckpointError, match="margin"):
        sweep(sc, {"eta": [0.1, 0.2]}, checkpoint=cp, points_per_task=1, resume=True, margin=0.05)
    with pytest.raises(CheckpointError, match="nothing to resume"):
        sweep(sc, {"eta": [0.1, 0.2]}, checkpoint=tmp_path / "none", resume=True)
    with pytest.raises(ValueError, match="expected a file name ending in .csv"):
        sweep(sc, {"eta": [0.1]}).save(tmp_path / "x.json")


def _rmfac():
    import shutil
    exe = shutil.which("rmfac")
    return [exe] if exe else [sys.executable, "-m", "rmfac.cli.commands"]


def _chunks(cp):
    return len([f for f in os.listdir(cp) if f.startswith("chunk-")]) if os.path.isdir(cp) else 0


def kill_after_chunks(args, out, cp, count):
    """Run ``rmfac ARGS --out OUT`` in a process, SIGKILL it once ``count`` chunks are saved in the
    checkpoint ``cp``; returns the number of chunks saved (fails if the command ends first)."""
    proc = subprocess.Popen(_rmfac() + args + ["--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    end = time.monotonic() + 300
    while time.monotonic() < end and proc.poll() is None and _chunks(cp) < count:
        time.sleep(0.01)
    assert proc.poll() is None, f"{args[0]} ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    return _chunks(cp)


@pytest.mark.slow
def test_sweep_killed_half_way_resumes_to_the_identical_csv(tmp_path, monkeypatch, capsys):
    """SIGKILL at half-way, then the same command with --resume: the identical CSV, and no chunk that
    was saved is computed again."""
    args = ["sweep", LF, "--grid", "eta=0.02:0.3:40", "--steps", "1500", "--seeds", "20"]
    ref = tmp_path / "ref"
    ref.mkdir()
    assert main(args + ["--out", str(ref / "sw.csv")]) == 0
    run = tmp_path / "run"
    run.mkdir()
    out = run / "sw.csv"
    cp = run / "sw.csv.checkpoint"
    saved = kill_after_chunks(args, out, cp, 10)
    assert 10 <= saved < 20 and not out.exists()
    assert main(args + ["--out", str(out)]) == 2                 # a checkpoint exists: --resume or remove it
    assert "--resume" in capsys.readouterr().err
    calls = _counting(monkeypatch)
    assert main(args + ["--out", str(out), "--resume"]) == 0
    assert len(calls) == 20 - saved                              # only the chunks that were not saved
    assert out.read_bytes() == (ref / "sw.csv").read_bytes()
    assert not cp.exists()
