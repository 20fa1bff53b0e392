"""Checkpoint and resume of the attack search: every evaluated population saved as a chunk; a resumed
study replays the search, takes the saved populations instead of simulating them and ends with the
same files (the timings aside)."""
import importlib
import json
import os

import numpy as np
import pytest
from rmfac.analysis.attack.budget import AttackBudget, DosBudget
from rmfac.analysis.attack.search import worst_attack
from rmfac.analysis.attack.study import StudySettings, run_study
from test_sweep_resume import LF, kill_after_chunks

import rmfac
from rmfac.cli.commands import main
from rmfac.errors import CheckpointError

attack_module = importlib.import_module("rmfac.analysis.attack.evaluate")  # where populations are run
SAME = ("worst.toml", "history.csv", "robustness.csv", "attack_schedule.png", "convergence.png", "robustness.png")


class Stop(Exception):
    pass


def _budget():
    return AttackBudget(dos=(DosBudget(kappa=1, xi0=10, tau_d=100, t_a=10),), fdi_amplitude=0.1)


def _counting(monkeypatch):
    calls = []
    real = attack_module.evaluate_attacks

    def run(scenario, attacks, chunk_size=None, gains=None):
        calls.append(len(attacks))
        return real(scenario, attacks, chunk_size, gains)

    monkeypatch.setattr(attack_module, "evaluate_attacks", run)
    return calls


def _timeless(v):
    """A result.json without its timings (elapsed_s): they are the only thing a resume changes."""
    if isinstance(v, dict):
        return {k: _timeless(x) for k, x in v.items() if k != "elapsed_s"}
    if isinstance(v, list):
        return [_timeless(x) for x in v]
    return v


def test_interrupted_study_resumes_to_the_same_files(tmp_path, monkeypatch):
    sc = rmfac.paper_scenario("leader-follower", steps=120)
    kw = dict(settings=StudySettings(evaluations=64, seed=3, schemes=("resilient", "mfac"), robustness=[0.5, 1.0]))
    calls = _counting(monkeypatch)
    whole = run_study(sc, _budget(), **kw)
    n_whole = len(calls)
    cp = tmp_path / "study.checkpoint"

    def stop_half_way(done, total):
        if done >= total / 2:
            raise Stop

    with pytest.raises(Stop):
        run_study(sc, _budget(), checkpoint=cp, progress=stop_half_way, **kw)
    saved = len([f for f in os.listdir(cp) if f.startswith("chunk-")])
    assert saved >= 3
    calls.clear()
    again = run_study(sc, _budget(), checkpoint=cp, resume=True, **kw)
    assert len(calls) == n_whole - saved                 # every saved population taken, none simulated twice
    assert again.main.best_value == whole.main.best_value and again.main.toml == whole.main.toml
    a, b = tmp_path / "a", tmp_path / "b"
    whole.write(a)
    again.write(b)
    for name in SAME:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    ja, jb = (json.loads((d / "result.json").read_text()) for d in (a, b))
    assert _timeless(ja) == _timeless(jb)


def test_attack_checkpoints_are_refused_when_they_cannot_replay(tmp_path):
    sc = rmfac.paper_scenario("leader-follower", steps=60)
    cp = tmp_path / "c"
    kw = dict(evaluations=16, optimizer="random", population=8, compare=False)
    first = worst_attack(sc, _budget(), checkpoint=cp, **kw)
    with pytest.raises(CheckpointError, match="exists"):
        worst_attack(sc, _budget(), checkpoint=cp, **kw)
    with pytest.raises(CheckpointError, match=r"other settings \(seed: 0 there, 1 now\)"):
        worst_attack(sc, _budget(), checkpoint=cp, resume=True, seed=1, **kw)
    with pytest.raises(CheckpointError, match="budget"):
        worst_attack(sc, AttackBudget(fdi_amplitude=0.2), checkpoint=cp, resume=True, **kw)
    again = worst_attack(sc, _budget(), checkpoint=cp, resume=True, **kw)   # all populations saved
    assert again.best_value == first.best_value and again.toml == first.toml
    # a chunk whose input differs from what the search asks for (another code version): refused
    chunk = cp / "chunk-000000.npz"
    with np.load(chunk) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["__input_digest__"] = np.zeros(32, dtype=np.uint8)
    np.savez(chunk, **arrays)
    with pytest.raises(CheckpointError, match="chunk 0 was computed for other input"):
        worst_attack(sc, _budget(), checkpoint=cp, resume=True, **kw)
    with pytest.raises(ValueError, match=r"^time_limit: got 5.0, but a search stopped by the clock"):
        worst_attack(sc, _budget(), checkpoint=tmp_path / "t", time_limit=5, **kw)
    with pytest.raises(ValueError, match=r"^resume: True needs a checkpoint folder"):
        worst_attack(sc, _budget(), resume=True, **kw)
    assert not (tmp_path / "t").exists()


@pytest.mark.slow
def test_attack_killed_half_way_resumes_to_the_same_files(tmp_path, capsys):
    """SIGKILL half-way through ``rmfac attack``, then the same command with --resume (and another
    --workers): the same worst attack, history and figures."""
    args = ["attack", LF, "--steps", "300", "--evaluations", "400", "--schemes", "resilient", "--no-baseline"]
    ref = tmp_path / "ref"
    assert main(args + ["--out", str(ref)]) == 0
    out = tmp_path / "run"
    cp = tmp_path / "run.checkpoint"
    assert kill_after_chunks(args, out, cp, 6) >= 6
    assert not out.exists()
    capsys.readouterr()
    assert main(args + ["--out", str(out)]) == 2                 # a checkpoint exists: --resume or remove it
    err = capsys.readouterr().err
    assert "--resume" in err and len(err.strip().splitlines()) == 1
    assert main(args + ["--out", str(out), "--resume", "--workers", "2"]) == 0
    for name in ("worst.toml", "history.csv", "attack_schedule.png", "convergence.png"):
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name
    assert not cp.exists()
