"""The batched engine: variants against single runs, chunking, metrics, divergence, Monte Carlo."""
import csv
import warnings

import numpy as np
import pytest
from helpers import assert_results_equal
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_engines import EXAMPLES, scenarios

import rmfac
from rmfac.cli.commands import main
from rmfac.kernel import SCHEMES
from rmfac.sim.batch import METRICS
from rmfac.sim.montecarlo import montecarlo

# random and deliberately bad gains (outside the theorem's intervals) are part of what the engines must agree
# on; the warning itself is tested in test_gains.py
pytestmark = [pytest.mark.filterwarnings(w) for w in (
    "ignore::rmfac.errors.GainRangeWarning",
)]


def _metric_equal(batch_value, single_value, rtol=1e-12):
    if single_value is None:
        assert np.isnan(batch_value)
    elif isinstance(single_value, float) and np.isnan(single_value):
        assert np.isnan(batch_value)
    else:
        np.testing.assert_allclose(batch_value, single_value, rtol=rtol, atol=1e-13)


@st.composite
def scenario_and_gains(draw):
    sc = draw(scenarios())
    B = draw(st.integers(1, 3))
    ov = {"eta": [draw(st.floats(0.01, 1.0)) for _ in range(B)],
          "l3": [draw(st.floats(0.0, 1.9)) for _ in range(B)],
          "mu": [draw(st.floats(0.1, 5.0)) for _ in range(B)]}
    if draw(st.booleans()):
        ov["u_init"] = [[[draw(st.floats(-1, 1)) for _ in range(sc.m)] for _ in range(sc.n_agents)]
                        for _ in range(B)]
    return sc, ov


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenario_and_gains())
def test_batch_of_variants_equals_single_control_runs(case):
    sc, ov = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        batch = rmfac.simulate_batch(sc, overrides=ov)
        for b in range(len(batch)):
            v = batch.variant(b)
            assert v.controller.eta == ov["eta"][b] and v.controller.mu == ov["mu"][b]
            assert v.controller.l[2] == ov["l3"][b]
            assert_results_equal(batch.result(b), rmfac.simulate(v, engine="control"))


@pytest.mark.parametrize("name", ["leaderless", "leader-follower"])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_metrics_only_equal_metrics_from_trajectories(name, scheme):
    sc = rmfac.paper_scenario(name, scheme=scheme, steps=400)
    ov = {"eta": [0.05, 0.1, 0.3], "rho": [0.1, 0.5, 1.0], "l": np.tile(rmfac.model.scenario.PAPER_L, (3, 1))}
    fast = rmfac.simulate_batch(sc, overrides=ov, metrics_only=True)
    full = rmfac.simulate_batch(sc, overrides=ov)
    for b in range(3):
        from_arrays = full.result(b).metric_values()          # NumPy, from the stored arrays
        for k in METRICS:
            _metric_equal(fast.metrics[k][b], from_arrays[k])
            _metric_equal(full.metrics[k][b], from_arrays[k])


def test_metrics_from_trajectories_user_plant_path():
    """The Python-loop path (user plant) accumulates the same metrics as NumPy computes afterwards."""
    plant = rmfac.FunctionPlant(lambda y, u: 0.5 * y + np.tanh(u), n=1, m=1, n_agents=2)
    sc = rmfac.Scenario(steps=120, graph=rmfac.Graph([[0, 0], [1, 0]], [1, 0]), plant=plant,
                        initial_output=[[0.0], [0.5]], leader=rmfac.Leader([0, 60], [[1.0], [0.5]]),
                        controller=rmfac.Controller(eta=0.5, l=[0.1] * 8, phi0=[[-1.0]]),
                        dos=[rmfac.DosBlock([[20, 40]], agents=[1])])
    full = rmfac.simulate_batch(sc, overrides={"eta": [0.2, 0.6]})
    fast = rmfac.simulate_batch(sc, overrides={"eta": [0.2, 0.6]}, metrics_only=True)
    for b in range(2):
        ref = full.result(b).metric_values()
        for k in METRICS:
            _metric_equal(fast.metrics[k][b], ref[k])


def test_gamma_radius_by_hand():
    """n = m = 1: gamma = 1 - eta phi^2 / (mu + phi^2); Phi stays at Phi0 = -2 when every step resets."""
    plant = rmfac.FunctionPlant(lambda y, u: y, n=1, m=1, n_agents=1)   # u has no effect: du = 0 after k = 0
    sc = rmfac.Scenario(steps=10, graph=rmfac.Graph([[0]]), plant=plant, initial_output=[[1.0]],
                        controller=rmfac.Controller(scheme="mfac", eta=0.5, mu=2.0, phi0=[[-2.0]]))
    m = rmfac.simulate_batch(sc, metrics_only=True).metrics
    # leaderless single agent: xi = 0, u never moves, every step resets to Phi0 = -2
    np.testing.assert_allclose(m["max_gamma_radius"][0], 1 - 0.5 * 4 / (2 + 4), rtol=1e-15)
    np.testing.assert_allclose(m["min_sigma_phi"][0], 2.0, rtol=1e-15)
    assert m["reset_count"][0] == 10 and m["max_du"][0] == 0.0


@pytest.mark.parametrize("metrics_only", [True, False])
def test_chunked_equals_unchunked(metrics_only):
    sc = rmfac.paper_scenario("leader-follower", steps=300)
    ov = {"eta": np.linspace(0.05, 0.3, 7), "l6": np.linspace(1.0, 1.9, 7)}
    seeds = np.arange(7) + 11
    a = rmfac.simulate_batch(sc, overrides=ov, seeds=seeds, metrics_only=metrics_only)
    b = rmfac.simulate_batch(sc, overrides=ov, seeds=seeds, metrics_only=metrics_only, chunk_size=3)
    for k in METRICS:
        np.testing.assert_array_equal(a.metrics[k], b.metrics[k])
    if not metrics_only:
        for k in a.arrays:
            np.testing.assert_array_equal(a.arrays[k], b.arrays[k])


@pytest.mark.parametrize("threads", [1, 2, 3, 9])
def test_thread_blocks_equal_single_runs(monkeypatch, threads):
    """The variants run in one block per thread (NUMBA_NUM_THREADS, read at each run): any split, including
    more threads than variants and blocks of unequal sizes, gives each variant its single run bit for bit
    (a block that skipped or repeated a variant, or shared work arrays, would differ)."""
    import numba

    sc = rmfac.paper_scenario("leader-follower", attacks="fdi+dos", steps=150)
    ov = {"eta": np.linspace(0.05, 0.3, 7), "rho": np.linspace(0.05, 0.9, 7)}
    monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", threads)
    out = rmfac.simulate_batch(sc, overrides=ov, seeds=np.arange(7) + 3)
    monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", 1)
    for b in range(7):
        one = rmfac.simulate_batch(sc, overrides={k: v[b:b + 1] for k, v in ov.items()}, seeds=[b + 3])
        for k in out.arrays:
            np.testing.assert_array_equal(out.arrays[k][b] if k != "y0" else out.arrays[k],
                                          one.arrays[k][0] if k != "y0" else one.arrays[k], err_msg=f"{k}, b = {b}")
        for k in METRICS:
            np.testing.assert_array_equal(out.metrics[k][b], one.metrics[k][0])


def test_seeds_give_random_dos_per_variant():
    sc = rmfac.paper_scenario("leader-follower", steps=400)
    out = rmfac.simulate_batch(sc, seeds=[5, 6], dos_mean_on=10, dos_mean_off=50)
    for b, seed in enumerate([5, 6]):
        ref = rmfac.random_dos(400, 10, 50, seed=seed).flags(400, 6, 2)
        np.testing.assert_array_equal(out.result(b).dos, ref)
        assert_results_equal(out.result(b), rmfac.simulate(out.variant(b), engine="control"))
    assert not np.array_equal(out.arrays["dos"][0], out.arrays["dos"][1])


def test_initial_output_and_phase_overrides_equal_single_runs():
    sc = rmfac.paper_scenario("leader-follower", steps=150)
    y0 = np.stack([sc.initial_output, sc.initial_output + 0.3])
    out = rmfac.simulate_batch(sc, overrides={"initial_output": y0, "fdi_phase": [0.0, 400.0]})
    for b in range(2):
        assert_results_equal(out.result(b), rmfac.simulate(out.variant(b), engine="control"))
    assert out.variant(1).fdi.phase == 400.0


def _runaway_scenario():
    # phi0 = +1 for a plant with a positive gain: the loop runs away unless eta is tiny
    plant = rmfac.FunctionPlant(lambda y, u: 0.8 * y + 2.0 * u, n=1, m=1, n_agents=2)
    return rmfac.Scenario(steps=300, graph=rmfac.Graph([[0, 1], [1, 0]]), plant=plant,
                          initial_output=[[1.0], [-1.0]],
                          controller=rmfac.Controller(scheme="mfac", eta=1.0, mu=0.1, phi0=[[1.0]], eps2=0.0))


def _paper_runaway():
    return rmfac.paper_scenario("leader-follower", scheme="mfac", steps=300).replace_controller(
        phi0=np.eye(2), eps2=0.0)


@pytest.mark.parametrize("make", [_runaway_scenario, _paper_runaway], ids=["user-plant", "paper-plant"])
def test_diverging_variant_stops_alone(make):
    sc = make()
    eta = [1e-3, 1.0, 2e-3]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        out = rmfac.simulate_batch(sc, overrides={"eta": eta})
        singles = [rmfac.simulate(sc.replace_controller(eta=e), engine="control") for e in eta]
    assert np.isnan(out.metrics["diverged_at"][[0, 2]]).all()
    k = out.metrics["diverged_at"][1]
    assert not np.isnan(k) and k == singles[1].diverged_at
    assert np.isnan(out.metrics["tail_max_xi"][1]) and not np.isnan(out.metrics["tail_max_xi"][[0, 2]]).any()
    for b in range(3):
        assert_results_equal(out.result(b), singles[b])


@pytest.mark.parametrize("bad,msg", [
    ({"gamma": [1.0]}, "unknown parameter 'gamma'"),
    ({"rho": [0.1, 2.5]}, r"overrides\['rho'\]\[1\] = 2.5: expected a finite number in \(0, 2\]"),
    ({"eta": [0.1, 0.2], "rho": [0.1]}, "same number of variants"),
    ({"eta": 0.1}, "one value per variant"),
    ({"u_init": np.zeros((2, 6, 3))}, r"overrides\['u_init'\]: expected shape \(2, 6, 2\)"),
    ({"lambda": [0.0]}, r"overrides\['lambda'\]\[0\] = 0.0"),
])
def test_bad_overrides(bad, msg):
    with pytest.raises(ValueError, match=msg):
        rmfac.simulate_batch(rmfac.paper_scenario("leader-follower", steps=10), overrides=bad)


def test_bad_batch_arguments():
    sc = rmfac.paper_scenario("leader-follower", steps=10)
    with pytest.raises(ValueError, match="seeds and overrides"):
        rmfac.simulate_batch(sc, seeds=[1], overrides={"dos": [rmfac.DosSchedule()]})
    with pytest.raises(ValueError, match="chunk_size"):
        rmfac.simulate_batch(sc, chunk_size=0)
    with pytest.raises(ValueError, match="metrics_only=True"):
        rmfac.simulate_batch(sc, metrics_only=True).result(0)
    with pytest.raises(ValueError, match="fdi_phase"):
        rmfac.simulate_batch(rmfac.paper_scenario("leaderless", steps=10, attacks="dos"),
                             overrides={"fdi_phase": [1.0]})


def test_montecarlo_reproducible_and_seeded():
    sc = rmfac.paper_scenario("leader-follower", steps=300)
    a = montecarlo(sc, runs=6, seed=4, fdi_phase=True)
    b = montecarlo(sc, runs=6, seed=4, fdi_phase=True)
    c = montecarlo(sc, runs=6, seed=5, fdi_phase=True)
    assert a.csv_text() == b.csv_text()
    assert a.csv_text() != c.csv_text()
    assert a.summary["runs"] == 6
    x = np.array([r["tail_mean_xi"] for r in a.rows], dtype=float)
    np.testing.assert_allclose(a.summary["E_tail_mean_xi"], x.mean(), rtol=1e-12)
    np.testing.assert_allclose(a.summary["p50"], np.median(x), rtol=1e-12)


def test_montecarlo_cli(tmp_path, capsys):
    f = tmp_path / "lf.toml"
    f.write_text(open("examples/scenarios/leader_follower.toml").read().replace("steps = 1500", "steps = 200"))
    out = tmp_path / "mc.csv"
    assert main(["montecarlo", str(f), "--seeds", "5", "--out", str(out), "--fdi-phase"]) == 0
    rows = list(csv.DictReader(open(out)))
    assert len(rows) == 5 and [r["seed"] for r in rows] == ["0", "1", "2", "3", "4"]
    assert set(METRICS) <= set(rows[0])
    cap = capsys.readouterr()
    assert "E||xi||" in cap.out and "percentiles" in cap.out
    assert "montecarlo" in cap.err and "5/5" in cap.err          # the progress bar
    # same seeds, same file
    out2 = tmp_path / "mc2.csv"
    assert main(["montecarlo", str(f), "--seeds", "5", "--out", str(out2), "--fdi-phase"]) == 0
    assert out.read_text() == out2.read_text()
    # bad input: no file written
    bad = tmp_path / "none.csv"
    assert main(["montecarlo", str(f), "--seeds", "0", "--out", str(bad)]) == 2
    assert main(["montecarlo", str(f), "--seeds", "3", "--mean-on", "0.5", "--out", str(bad)]) == 2
    assert main(["montecarlo", str(tmp_path / "missing.toml"), "--seeds", "3", "--out", str(bad)]) == 2
    assert not bad.exists()


@pytest.mark.parametrize("name", ["leaderless", "leader-follower"])
def test_bound_metrics_equal_analysis_bound_estimate(name):
    """The online psi1 / varpi / Upsilon of the batch engine against rmfac.analysis.checks.bounds on the stored
    arrays."""
    from rmfac.analysis.checks.bounds import bound_estimate

    sc = rmfac.paper_scenario(name, steps=300)
    ov = {"eta": [0.1, 0.25], "l3": [1.9, 1.5]}
    full = rmfac.simulate_batch(sc, overrides=ov)
    fast = rmfac.simulate_batch(sc, overrides=ov, metrics_only=True)
    for b in range(2):
        be = bound_estimate(full.result(b)).full
        for key, ref in (("psi1", be.psi1.max()), ("varpi", be.varpi.max()), ("bound_estimate", be.upsilon.max())):
            np.testing.assert_allclose(fast.metrics[key][b], ref, rtol=1e-10)
            np.testing.assert_allclose(full.metrics[key][b], ref, rtol=1e-10)
    base = rmfac.simulate_batch(sc.replace_controller(scheme="mfac"), metrics_only=True)
    assert np.isnan(base.metrics["bound_estimate"]).all()


@pytest.mark.parametrize("mixed", [False, True])
def test_per_variant_fdi_override_equals_single_runs(mixed):
    """overrides['fdi'] replaces the scenario's FDI per variant: time-only models are stacked into the
    compiled loop, a state-dependent one (scaling) sends the chunk through the Python loop; each variant
    equals its own single run (the independent path: one scenario per attack)."""
    from rmfac.model.attacks import BiasFDI, DosBlock, DosSchedule, FDISum, ScalingFDI, SineFDI

    sc = rmfac.paper_scenario("leader-follower", steps=200)
    fdis = [FDISum([BiasFDI([0.3, -0.2], agents=[1], during=[[50, 120]]), SineFDI([0.1, 0.0], period=[30, 40])]),
            BiasFDI([0.5, 0.5])]
    if mixed:
        fdis.append(ScalingFDI([0.1, 0.2], agents=[2]))
    dos = [DosSchedule([DosBlock([[10, 40]])]) for _ in fdis]
    out = rmfac.simulate_batch(sc, overrides={"fdi": fdis, "dos": dos})
    for b, f in enumerate(fdis):
        single = rmfac.simulate(sc.replace(fdi=f, dos=dos[b]), engine="batch")
        assert_results_equal(out.result(b), single, rtol=1e-13)
        assert np.abs(out.result(b).delta).max() > 0.05
    with pytest.raises(ValueError, match=r"overrides\['fdi'\]\[1\]: .*expected"):
        rmfac.simulate_batch(sc, overrides={"fdi": [fdis[0], 3.0]})


@pytest.mark.parametrize("make", [lambda: rmfac.paper_scenario("leader-follower", steps=200), _paper_runaway],
                         ids=["paper", "paper-runaway"])
def test_a_run_split_into_segments_of_steps_is_the_same_run(make, monkeypatch):
    """The compiled paper-plant path runs in segments of about CHUNK_AGENT_STEPS agent-steps (so that
    Ctrl-C is acted on between them): segments of 1, 7 and 61 steps give bit for bit the one-segment
    run, trajectories and metrics, also for a variant that diverges inside a segment."""
    import rmfac.sim.batch as batch

    sc = make()
    eta = [1e-3, 1.0, 2e-3]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        whole = rmfac.simulate_batch(sc, overrides={"eta": eta})
        for steps_per_segment in (1, 7, 61):
            monkeypatch.setattr(batch, "CHUNK_AGENT_STEPS", steps_per_segment * len(eta) * sc.n_agents)
            split = rmfac.simulate_batch(sc, overrides={"eta": eta})
            for k in whole.metrics:
                np.testing.assert_array_equal(split.metrics[k], whole.metrics[k], err_msg=f"{k}, {steps_per_segment}")
            for k in whole.arrays:
                np.testing.assert_array_equal(split.arrays[k], whole.arrays[k], err_msg=f"{k}, {steps_per_segment}")


# ----------------------------------------------------------------------------- the variant-innermost layout

@st.composite
def block_cases(draw):
    """A paper-plant batch run in blocks of variants (the variant axis innermost): random schemes,
    attacks, gains and remedies per variant, some variants that run away (phi0 = +I, large eta: they diverge at
    different steps, inside a block and inside a segment of steps), random DoS per variant, per-variant
    FDI phases and amplitudes or per-variant time-only FDI models; and how the run is cut: chunk
    sizes (1 and odd sizes), block widths (odd, larger than the chunk), threads, segments of steps."""
    from rmfac.model.attacks import BiasFDI, SineFDI

    name = draw(st.sampled_from(["leader-follower", "leaderless"]))
    scheme = draw(st.sampled_from(SCHEMES))
    attacks = draw(st.sampled_from(["none", "fdi", "dos", "fdi+dos"]))
    sc = rmfac.paper_scenario(name, scheme=scheme, attacks=attacks, steps=draw(st.integers(5, 60)))
    B = draw(st.integers(1, 45))
    run = [draw(st.booleans()) and draw(st.booleans()) for _ in range(B)]
    ov = {"eta": [draw(st.floats(0.8, 2.0)) if r else draw(st.floats(0.01, 0.5)) for r in run],
          "rho": [draw(st.floats(0.05, 1.5)) for _ in range(B)],
          "mu": [draw(st.floats(0.2, 3.0)) for _ in range(B)],
          "l3": [draw(st.floats(0.0, 1.9)) for _ in range(B)],
          "eps2": [0.0 if r else draw(st.sampled_from([1e-5, 1e-3, 0.05])) for r in run],
          "phi0": [np.eye(2) * draw(st.floats(0.5, 2.0)) if r else -np.eye(2) for r in run]}
    if draw(st.booleans()):     # the remedies, on for some variants of a block and off (1, inf) for others
        ov["hold_decay"] = [draw(st.sampled_from([1.0, 0.0, 0.5, draw(st.floats(0.0, 1.0))])) for _ in range(B)]
        ov["du_limit"] = [[draw(st.sampled_from([np.inf, 0.01, 0.2, draw(st.floats(1e-3, 1.0))])) for _ in range(2)]
                          for _ in range(B)]
    fdi = draw(st.sampled_from(["scenario", "phase", "own"]))
    if fdi == "phase" and "fdi" in attacks:
        ov["fdi_phase"] = [draw(st.floats(0.0, 500.0)) for _ in range(B)]
        ov["fdi_amplitude"] = [draw(st.floats(0.0, 2.0)) for _ in range(B)]
    elif fdi == "own":
        ov["fdi"] = [draw(st.sampled_from([BiasFDI([draw(st.floats(-0.5, 0.5)), 0.2], agents=[1]),
                                           SineFDI([0.2, 0.1], period=[draw(st.integers(5, 40)), 30])]))
                     for _ in range(B)]
    seeds = [draw(st.integers(0, 50)) for _ in range(B)] if draw(st.booleans()) else None
    cut = {"chunk_size": draw(st.sampled_from([None, 1, 3, 7, 13])),
           "block": draw(st.sampled_from([2, 3, 5, 128])), "small": draw(st.sampled_from([1, 8])),
           "threads": draw(st.integers(1, 3)), "segment": draw(st.sampled_from([None, 1, 7])),
           "metrics_only": draw(st.booleans())}
    return sc, ov, seeds, cut


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(block_cases())
def test_blocks_of_variants_equal_single_runs(case):
    """Every variant of a batch run in blocks (variant axis innermost, any block width, chunk size,
    thread split and segment length) equals bit for bit its run alone, which runs in a block of one
    variant (the path a single run takes), trajectories and metrics, also for variants that diverge
    inside a block while the others go on; the last variant also equals the python-control engine."""
    from unittest import mock

    import numba

    import rmfac.sim.batch as batch

    sc, ov, seeds, cut = case
    B = len(ov["eta"])
    seg = {} if cut["segment"] is None else {"CHUNK_AGENT_STEPS": cut["segment"] * sc.n_agents * max(B, 1)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with mock.patch.multiple(batch, BLOCK=cut["block"], SMALL_BATCH=cut["small"], **seg), \
                mock.patch.object(numba.config, "NUMBA_NUM_THREADS", cut["threads"]):
            out = rmfac.simulate_batch(sc, overrides=ov, seeds=seeds, metrics_only=cut["metrics_only"],
                                       chunk_size=cut["chunk_size"])
        for b in range(B):
            one = rmfac.simulate_batch(sc, overrides={k: v[b:b + 1] for k, v in ov.items()},
                                       seeds=None if seeds is None else seeds[b:b + 1],
                                       metrics_only=cut["metrics_only"])
            for k in out.metrics:
                np.testing.assert_array_equal(out.metrics[k][b], one.metrics[k][0], err_msg=f"{k}, b = {b}")
            if not cut["metrics_only"]:
                for k in out.arrays:
                    np.testing.assert_array_equal(out.arrays[k][b] if k != "y0" else out.arrays[k],
                                                  one.arrays[k][0] if k != "y0" else one.arrays[k],
                                                  err_msg=f"{k}, b = {b}")
        if not cut["metrics_only"]:
            # bit for bit but for the true xi, which the python-control loop forms in its output map (another
            # order of the same sums)
            ref, got = rmfac.simulate(out.variant(B - 1), engine="control"), out.result(B - 1)
            assert sorted(ref.arrays) == sorted(got.arrays) and ref.diverged_at == got.diverged_at
            for k in ref.arrays:
                if k != "xi":
                    np.testing.assert_array_equal(got.arrays[k], ref.arrays[k], err_msg=k)
            np.testing.assert_allclose(got.arrays["xi"], ref.arrays["xi"], rtol=1e-12, atol=1e-12)
