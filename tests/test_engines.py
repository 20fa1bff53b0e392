"""The python-control closed loop against the direct loop over the kernel,
behaviour of the paper scenarios, divergence handling."""
import os
import warnings

import control as ct
import numpy as np
import pytest
from helpers import assert_results_equal, random_graph
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rmfac
from rmfac.kernel import SCHEMES

# random and deliberately bad gains (outside the theorem's intervals) are part of what the engines must agree
# on; the warning itself is tested in test_gains.py
pytestmark = [pytest.mark.filterwarnings(w) for w in (
    "ignore::rmfac.errors.GainRangeWarning",
)]

PAPER = ("leaderless", "leader-follower")


@pytest.mark.parametrize("name", PAPER)
@pytest.mark.parametrize("scheme", SCHEMES)
def test_control_equals_batch_short(name, scheme):
    sc = rmfac.paper_scenario(name, scheme=scheme, steps=200)
    assert_results_equal(rmfac.simulate(sc, engine="control"), rmfac.simulate(sc, engine="batch"))


@pytest.mark.slow
@pytest.mark.parametrize("name", PAPER)
@pytest.mark.parametrize("scheme", SCHEMES)
def test_control_equals_batch_full_paper(name, scheme):
    sc = rmfac.paper_scenario(name, scheme=scheme)
    assert_results_equal(rmfac.simulate(sc, engine="control"), rmfac.simulate(sc, engine="batch"))


# ----------------------------------------------------------------------------- random scenarios

@st.composite
def scenarios(draw):
    N = draw(st.integers(1, 4))
    A, g = random_graph(draw, N)
    leader = bool(np.any(g > 0))
    steps = draw(st.integers(5, 40))
    plant_kind = draw(st.sampled_from(["paper", "function"]))
    if plant_kind == "paper":
        n = m = 2
        w = np.array([[draw(st.floats(0.5, 3.0)) for _ in range(5)] for _ in range(N)])
        plant = rmfac.PaperPlant(w)
    else:
        n, m = draw(st.integers(1, 3)), draw(st.integers(1, 3))
        a = draw(st.floats(0.1, 0.9))
        B = np.eye(n, m) + 0.1

        def f(y, u, a=a, B=B):
            return a * y + 0.2 * np.tanh(y) + B @ u

        plant = rmfac.FunctionPlant(f, n=n, m=m, n_agents=N)
    y_init = np.array([[draw(st.floats(-2, 2)) for _ in range(n)] for _ in range(N)])
    scheme = draw(st.sampled_from(SCHEMES))
    ctrl = rmfac.Controller(
        scheme=scheme, eta=draw(st.floats(0.01, 1.0)), rho=draw(st.floats(0.01, 1.0)),
        lam=draw(st.floats(0.1, 5.0)), mu=draw(st.floats(0.1, 5.0)),
        l=[draw(st.floats(0.0, 1.0)) for _ in range(8)],
        u_init=[[draw(st.floats(-1, 1)) for _ in range(m)] for _ in range(N)],
        eps2=draw(st.sampled_from([0.0, 1e-5, 1e-3])),
        matrix_norm=draw(st.sampled_from(["2", "fro"])),
        # the remedies (docs/algorithm.rst, "Remedies"): off (the paper), or hold_decay and du_limit drawn
        **(draw(st.fixed_dictionaries({
            "hold_decay": st.one_of(st.just(0.0), st.floats(0.0, 1.0)),
            "du_limit": st.one_of(st.floats(0.005, 1.0),
                                  st.lists(st.one_of(st.floats(0.005, 1.0), st.just(float("inf"))),
                                           min_size=m, max_size=m))}))
           if draw(st.booleans()) else {}))
    blocks = []
    for _ in range(draw(st.integers(0, 2))):
        s = draw(st.integers(0, steps))
        blocks.append(rmfac.DosBlock([[s, s + draw(st.integers(1, 10))]],
                                     agents=draw(st.sampled_from(["all", [0]])),
                                     components=draw(st.sampled_from(["all", [n - 1]]))))
    fdi = draw(st.sampled_from([None, lambda k, y: 0.1 * np.sin(y + k)]))
    if plant_kind == "paper" and draw(st.booleans()):
        fdi = rmfac.PaperFDI(period=draw(st.floats(50, 1500)))
    leader_sig = rmfac.Leader([0, steps // 2 + 1], [[1.0] * n, [-0.5] * n]) if leader else None
    return rmfac.Scenario(steps=steps, graph=rmfac.Graph(A, g), plant=plant, initial_output=y_init,
                          controller=ctrl, leader=leader_sig, fdi=fdi, dos=blocks,
                          disturbance=lambda k: 0.01 * np.cos(0.3 * k))


EXAMPLES = int(os.environ.get("RMFAC_HYPOTHESIS_EXAMPLES", 25))


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_control_equals_batch_random(sc):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        assert_results_equal(rmfac.simulate(sc, engine="control"), rmfac.simulate(sc, engine="batch"))


# ----------------------------------------------------------------------------- behaviour

def test_leaderless_clean_reaches_consensus():
    res = rmfac.simulate(rmfac.paper_scenario("leaderless", attacks="none"), engine="batch")
    assert res.metrics["tail_max_tracking"] < 0.01       # disagreement ||y_i - mean y||
    assert res.metrics["tail_max_xi"] < 0.01


def test_leader_follower_clean_tracks_leader():
    res = rmfac.simulate(rmfac.paper_scenario("leader-follower", attacks="none"), engine="batch")
    assert res.metrics["tail_max_tracking"] < 0.2
    y_end = res.y[-1]
    np.testing.assert_allclose(y_end, np.broadcast_to([4.0, 3.0], y_end.shape), atol=0.2)


@pytest.mark.parametrize("name", PAPER)
def test_dos_compensation_beats_mfac_under_dos(name):
    def tail(scheme):
        res = rmfac.simulate(rmfac.paper_scenario(name, scheme=scheme, attacks="dos"), engine="batch")
        return res.metrics["tail_rms_xi"]

    assert tail("dos-compensation") < tail("mfac")


def test_no_attack_resilient_with_zero_gains_vs_dos_compensation():
    """With l = 0 and no DoS, the resilient control law reduces to u += eta Phi^T chih ...: not equal
    to the baseline in general; but the dos-compensation and mfac baselines must coincide without DoS."""
    a = rmfac.simulate(rmfac.paper_scenario("leader-follower", scheme="mfac", attacks="fdi", steps=300),
                       engine="batch")
    b = rmfac.simulate(rmfac.paper_scenario("leader-follower", scheme="dos-compensation", attacks="fdi",
                                            steps=300), engine="batch")
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.chi, b.chi)


# ----------------------------------------------------------------------------- divergence

def _diverging(scheme="mfac"):
    # PPJM sign wrong on purpose (phi0 = +1 for a plant with positive gain): the loop runs away
    plant = rmfac.FunctionPlant(lambda y, u: 1.5 * y + 2.0 * u, n=1, m=1, n_agents=2)
    return rmfac.Scenario(steps=200, graph=rmfac.Graph([[0, 1], [1, 0]]), plant=plant,
                          initial_output=[[1.0], [-1.0]],
                          controller=rmfac.Controller(scheme=scheme, eta=1.0, mu=0.1, phi0=[[1.0]],
                                                      l=[0.1] * 8, eps2=0.0))


@pytest.mark.parametrize("engine", ["control", "batch"])
def test_divergence_stops_cleanly(engine):
    with pytest.warns(RuntimeWarning, match="diverged at step"):
        res = rmfac.simulate(_diverging(), engine=engine)
    k = res.diverged_at
    assert k is not None and 0 < k < 200
    assert np.all(np.isnan(res.y[k:])) and np.all(np.isnan(res.u[k:])) and np.all(np.isnan(res.xi[k:]))
    assert np.all(np.isfinite(res.y[:k]))
    assert np.max(np.abs(res.y[k - 1])) <= 1e6
    assert not res.reset[k:].any()


@pytest.mark.parametrize("scheme", SCHEMES)
def test_divergence_same_in_both_engines(scheme):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        assert_results_equal(rmfac.simulate(_diverging(scheme), engine="control"),
                             rmfac.simulate(_diverging(scheme), engine="batch"))


# ----------------------------------------------------------------------------- python-control params

def test_params_override_in_input_output_response():
    sc = rmfac.paper_scenario("leader-follower", steps=60)
    sys = rmfac.build_closed_loop(sc)
    t, U = rmfac.sim.network.input_signals(sc)
    resp = ct.input_output_response(sys, t, U, X0=sys.x0, params={"eta": 0.2, "l3": 1.9})
    l = list(rmfac.model.scenario.PAPER_L)
    l[2] = 1.9
    ref = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=60, l=l).replace_controller(eta=0.2),
                         engine="batch")
    y = np.asarray(resp.outputs[[sys.output_index[f"y{i}[{c}]"] for i in range(6) for c in range(2)]])
    np.testing.assert_allclose(y.T.reshape(61, 6, 2), ref.y, rtol=0, atol=1e-12 * np.abs(ref.y).max())
    # and the override really changed something
    base = rmfac.simulate(sc, engine="batch")
    assert np.max(np.abs(base.y - ref.y)) > 1e-3


def test_closed_loop_is_interconnected_system_with_named_inputs():
    sys = rmfac.build_closed_loop(rmfac.paper_scenario("leader-follower", steps=10))
    assert isinstance(sys, ct.InterconnectedSystem) and sys.isdtime(strict=True)
    assert sys.input_labels[:2] == ["yref[0]", "yref[1]"]
    assert "d5[1]" in sys.input_labels and "h0[0]" in sys.input_labels
    assert {"agent0", "ctrl5"} <= {s.name for s in sys.syslist}


def test_unknown_engine_and_bad_scenario_type():
    with pytest.raises(ValueError, match="engine: got 'fast'"):
        rmfac.simulate(rmfac.paper_scenario("leaderless", steps=5), engine="fast")
    with pytest.raises(TypeError, match="scenario: expected an rmfac.Scenario"):
        rmfac.simulate({"steps": 5})
