"""Every example runs (shortened); the hand-wired python-control example equals rmfac.simulate."""
import importlib.util
import os

import numpy as np
import pytest
from helpers import assert_results_equal

import rmfac

EX = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples")


def _load(name):
    spec = importlib.util.spec_from_file_location(name, os.path.join(EX, f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name", ["leaderless", "leader_follower"])
def test_paper_example_scripts(tmp_path, name):
    runs = _load(name).main(steps=60, out=str(tmp_path))
    assert sorted(runs) == ["dos-compensation", "mfac", "resilient"]
    assert all(r.steps == 60 and r.diverged_at is None for r in runs.values())
    pngs = sorted(os.listdir(tmp_path))
    assert "resilient_outputs.png" in pngs and "mfac_attacks.png" in pngs


@pytest.mark.parametrize("name,paper", [("leaderless", "leaderless"), ("leader_follower", "leader-follower")])
def test_example_files_are_the_paper_scenarios(name, paper):
    sc = rmfac.load_scenario(os.path.join(EX, "scenarios", f"{name}.toml"))
    assert sc.to_dict() == rmfac.paper_scenario(paper).to_dict()
    np.testing.assert_array_equal(sc.controller.l, [0.53, 0.53, 1.90, 0.26, 0.07, 1.35, 0.50, 0.25])


def _custom_as_scenario(mod, steps):
    """The custom example's loop described as an rmfac scenario with its python-control plants."""
    t, U = mod.inputs(steps)
    g = mod.GAINS
    plant = rmfac.SystemPlant([mod.user_agent(f"a{i}") for i in range(3)], n_agents=3)
    return rmfac.Scenario(
        steps=steps, graph=mod.GRAPH, plant=plant, initial_output=np.array(mod.Y_INIT)[:, None],
        controller=rmfac.Controller(eta=g["eta"], rho=g["rho"], lam=g["lambda"], mu=g["mu"],
                                    l=[g[f"l{j}"] for j in range(1, 9)], phi0=[[-1.0]]),
        leader=rmfac.Leader([0, steps // 2], [[1.0], [2.0]]),
        disturbance=lambda k: 0.02 * np.sin(0.05 * k),
        dos=[rmfac.DosBlock([[50, 80]], agents=[1])])


def test_choose_gains_example():
    l, radius, box, bounded = _load("choose_gains").main(starts=2, steps=200)
    assert radius < 1 and box.status == "verified" and box.verified and bounded
    assert all(0 < x <= 1 for x in l[[0, 1, 3, 4, 6, 7]]) and all(1 < x <= 1.9 for x in l[[2, 5]])


@pytest.mark.parametrize("engine", ["control", "batch"])
def test_custom_plant_example_equals_simulate(engine):
    mod = _load("custom_plant")
    steps = 300
    resp = mod.main(steps)
    res = rmfac.simulate(_custom_as_scenario(mod, steps), engine=engine)
    y = np.asarray(resp.outputs[:3]).T
    u = np.asarray(resp.outputs[3:6]).T
    np.testing.assert_allclose(res.y[:, :, 0], y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.u[:, :, 0], u[:steps], rtol=0, atol=1e-12)
    assert res.metrics["tail_max_tracking"] < 0.05


def test_system_plant_engines_agree():
    mod = _load("custom_plant")
    sc = _custom_as_scenario(mod, 80)
    assert_results_equal(rmfac.simulate(sc, engine="control"), rmfac.simulate(sc, engine="batch"))


def test_classic_mfac_example(tmp_path, capsys):
    runs = _load("classic_mfac").main(steps=120, out=str(tmp_path))
    assert sorted(runs) == ["cfdl", "ffdl", "pfdl"]
    for form, fr in runs.items():
        assert fr.result.diverged_at is None and fr.result.steps == 120, form
        assert np.isfinite(fr.rms_error) and fr.rms_error < 0.1, (form, fr.rms_error)
        assert np.isfinite(fr.rms_leader), form
        assert fr.result.meta["scenario"]["controller"]["form"] == form
    assert (tmp_path / "classic_mfac.png").stat().st_size > 0
    printed = capsys.readouterr().out
    assert all(form.upper() in printed for form in runs)


def test_classic_mfac_callable_leader_equals_array():
    mod = _load("classic_mfac")
    sc = mod.scenario("pfdl", steps=60)
    res = rmfac.simulate(sc, engine="batch")
    res_fn = rmfac.simulate(sc.replace(leader=lambda k: [mod.reference(k + 1)]), engine="batch")
    np.testing.assert_array_equal(res.y0[:, 0], mod.reference(np.arange(1, 61)))
    assert_results_equal(res, res_fn, rtol=0)


ZOO = os.path.join(EX, "scenarios", "attack_zoo.toml")


def test_attack_zoo_loads():
    sc = rmfac.load_scenario(ZOO)
    assert [e.name for e in sc.fdi.leaves()] == ["bias", "ramp", "sine", "noise", "scaling", "replay"]
    assert [b.model for b in sc.dos.blocks] == ["periodic", "markov", "intervals"]
    assert sc.n_agents == 6 and sc.steps == 1500 and sc.controller.scheme == "resilient"


def test_attack_zoo_engines_agree():
    sc = rmfac.load_scenario(ZOO).replace(steps=150)
    control, batch = rmfac.simulate(sc, engine="control"), rmfac.simulate(sc, engine="batch")
    assert control.diverged_at is None
    assert np.any(batch.delta != 0) and np.any(batch.dos == 0)
    assert_results_equal(control, batch, rtol=1e-9)


@pytest.mark.filterwarnings("ignore::rmfac.errors.GainRangeWarning")
def test_robust_design_example(tmp_path, capsys):
    res = _load("robust_design").main(steps=200, out=str(tmp_path / "d"), evaluations=150, inner=12, verify=48)
    assert res.scenario.steps == 200 and res.verification["evaluations"] == 48
    assert {"design.toml", "worst.toml", "tradeoff.png", "index.html"} <= set(os.listdir(tmp_path / "d"))
    out = capsys.readouterr().out
    assert "worst case (verification)" in out and f"{res.verification['best_value']:14.4g}" in out
