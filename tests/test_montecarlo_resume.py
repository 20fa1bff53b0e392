"""Checkpoint and resume of Monte Carlo runs: seed chunks saved as they complete, resumed to the
identical file; the rows equal a direct batched run of the same seeds."""
import importlib
import os

import numpy as np
import pytest
from test_sweep_resume import LF, kill_after_chunks

import rmfac
from rmfac.cli.commands import main
from rmfac.errors import CheckpointError
from rmfac.sim.batch import METRICS

mc_module = importlib.import_module("rmfac.sim.montecarlo")
montecarlo = mc_module.montecarlo


class Stop(Exception):
    pass


def _counting(monkeypatch):
    calls = []
    real = mc_module._run_seeds

    def run(*args):
        calls.append(len(args[2]))
        return real(*args)

    monkeypatch.setattr(mc_module, "_run_seeds", run)
    return calls


def test_interrupted_montecarlo_resumes_to_the_same_rows(tmp_path, monkeypatch):
    sc = rmfac.paper_scenario("leader-follower", steps=60)
    whole = montecarlo(sc, 200, seed=7, fdi_phase=True)           # 4 chunks: 64, 64, 64, 8 runs
    # an independent path: the same seeds and phases in one batched run
    direct = rmfac.simulate_batch(sc, overrides={"fdi_phase": whole.phases}, seeds=np.arange(7, 207),
                                  metrics_only=True).metrics
    for k in METRICS:
        np.testing.assert_array_equal(whole.batch.metrics[k], direct[k], err_msg=k)
    cp = tmp_path / "mc.csv.checkpoint"

    def stop_after_two(done, total):
        if done >= 128:
            raise Stop

    with pytest.raises(Stop):
        montecarlo(sc, 200, seed=7, fdi_phase=True, checkpoint=cp, progress=stop_after_two)
    assert sorted(f for f in os.listdir(cp) if f.startswith("chunk-")) == ["chunk-000000.npz", "chunk-000001.npz"]
    calls = _counting(monkeypatch)
    seen = []
    again = montecarlo(sc, 200, seed=7, fdi_phase=True, checkpoint=cp, resume=True,
                       progress=lambda d, t: seen.append(d))
    assert calls == [64, 8] and seen == [128, 192, 200]           # only the two chunks not saved
    assert again.csv_text() == whole.csv_text()
    assert again.summary == whole.summary
    assert again.batch.variant(150).dos == whole.batch.variant(150).dos


def test_a_montecarlo_checkpoint_is_refused_when_the_settings_differ_or_it_is_missing(tmp_path):
    sc = rmfac.paper_scenario("leader-follower", steps=40)
    cp = tmp_path / "c"
    montecarlo(sc, 70, checkpoint=cp)
    with pytest.raises(CheckpointError, match="exists"):
        montecarlo(sc, 70, checkpoint=cp)
    with pytest.raises(CheckpointError, match=r"other settings \(seed: 0 there, 1 now\)"):
        montecarlo(sc, 70, seed=1, checkpoint=cp, resume=True)
    with pytest.raises(CheckpointError, match=r"mean_on: 20.0 there, 30.0 now"):
        montecarlo(sc, 70, mean_on=30, checkpoint=cp, resume=True)
    with pytest.raises(CheckpointError, match="scenario"):
        montecarlo(rmfac.paper_scenario("leader-follower", steps=41), 70, checkpoint=cp, resume=True)
    with pytest.raises(CheckpointError, match="of a 'montecarlo' run, not 'sweep'"):
        from rmfac.analysis.sweeps import sweep
        sweep(sc, {"eta": [0.1]}, checkpoint=cp, resume=True)
    with pytest.raises(CheckpointError, match="nothing to resume"):
        montecarlo(sc, 70, checkpoint=tmp_path / "none", resume=True)
    with pytest.raises(ValueError, match=r"^resume: True needs a checkpoint folder"):
        montecarlo(sc, 70, resume=True)
    with pytest.raises(TypeError, match=r"^resume: got 'yes', expected True or False"):
        montecarlo(sc, 70, checkpoint=tmp_path / "x", resume="yes")
    with pytest.raises(TypeError, match=r"^checkpoint: got 5, expected a folder path"):
        montecarlo(sc, 70, checkpoint=5)
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_montecarlo_killed_half_way_resumes_to_the_identical_csv(tmp_path, monkeypatch, capsys):
    """SIGKILL at half-way, then the same command with --resume: the identical CSV, and no chunk that was
    saved is computed again."""
    args = ["montecarlo", LF, "--seeds", "4000", "--steps", "1500", "--fdi-phase"]   # 20 chunks of 200 runs
    ref = tmp_path / "ref"
    ref.mkdir()
    assert main(args + ["--out", str(ref / "mc.csv")]) == 0
    run = tmp_path / "run"
    run.mkdir()
    out, cp = run / "mc.csv", run / "mc.csv.checkpoint"
    saved = kill_after_chunks(args, out, cp, 8)
    assert 8 <= saved < 20 and not out.exists()
    capsys.readouterr()
    assert main(args + ["--out", str(out)]) == 2                 # a checkpoint exists: --resume or remove it
    err = capsys.readouterr().err
    assert "--resume" in err and len(err.strip().splitlines()) == 1
    calls = _counting(monkeypatch)
    assert main(args + ["--out", str(out), "--resume"]) == 0
    assert len(calls) == 20 - saved                              # only the chunks that were not saved
    assert out.read_bytes() == (ref / "mc.csv").read_bytes()
    assert not cp.exists()
