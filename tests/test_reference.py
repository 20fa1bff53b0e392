"""rmfac against an independent plain implementation of docs/algorithm.rst (tests/reference.py)."""
import numpy as np
import pytest
from helpers import random_graph
from reference import run

import rmfac
from rmfac.kernel import SCHEMES


def _compare(sc, engine, rtol=1e-9):
    ref = run(sc.to_dict())
    res = rmfac.simulate(sc, engine=engine)
    assert res.diverged_at is None and ref.pop("diverged_at") is None
    for k, v in ref.items():
        if k in ("chi_hat", "chi_tilde") and sc.controller.scheme != "resilient":
            continue
        got = res.arrays[k].astype(float)
        scale = max(1.0, float(np.max(np.abs(v))))
        np.testing.assert_allclose(got, v.astype(float), rtol=0, atol=rtol * scale, err_msg=k)


@pytest.mark.parametrize("name", ["leaderless", "leader-follower"])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_batch_engine_matches_reference(name, scheme):
    _compare(rmfac.paper_scenario(name, scheme=scheme, steps=400), "batch")


@pytest.mark.parametrize("scheme", SCHEMES)
def test_control_engine_matches_reference(scheme):
    _compare(rmfac.paper_scenario("leader-follower", scheme=scheme, steps=120), "control")


def test_reference_options():
    """Frobenius norm, eps2 = 0, a non-identity phi0 and component-wise DoS on some agents."""
    sc = rmfac.paper_scenario("leader-follower", steps=300).replace_controller(
        matrix_norm="fro", eps2=0.0, phi0=[[-0.8, 0.1], [0.0, -1.2]], eta=0.3, mu=0.5)
    sc = sc.replace(dos=[rmfac.DosBlock([[20, 60], [100, 130]], agents=[1, 4], components=[0]),
                         rmfac.DosBlock([[50, 80]], agents="all", components=[1])])
    _compare(sc, "batch")


from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from test_engines import EXAMPLES  # noqa: E402

# random gains (hypothesis) fall outside the theorem's intervals and some random scenarios diverge: both are
# part of what must match the reference; the warnings themselves are tested in test_gains.py and test_engines.py
pytestmark = [pytest.mark.filterwarnings(w) for w in (
    "ignore::rmfac.errors.GainRangeWarning",
    "ignore:the run diverged:RuntimeWarning",
)]


@st.composite
def paper_plant_scenarios(draw):
    N = draw(st.integers(1, 4))
    A, g = random_graph(draw, N)
    leader = bool(np.any(g > 0))
    steps = draw(st.integers(5, 60))
    d = {
        "steps": steps,
        "graph": {"adjacency": A.tolist(), "pinning": g.tolist()},
        "plant": {"model": "paper", "weights": [[draw(st.floats(0.5, 3.0)) for _ in range(5)] for _ in range(N)],
                  "initial_output": [[draw(st.floats(-2, 2)) for _ in range(2)] for _ in range(N)]},
        "disturbance": {"model": draw(st.sampled_from(["paper", "none"]))},
        "attack": {"fdi": {"model": draw(st.sampled_from(["paper", "none"])),
                           "period": draw(st.sampled_from([100.0, 1500.0]))},
                   "dos": [{"intervals": [[s, s + draw(st.integers(1, 15))]],
                            "agents": draw(st.sampled_from(["all", [0]])),
                            "components": draw(st.sampled_from(["all", [1]]))}
                           for s in draw(st.lists(st.integers(0, steps), max_size=2))]},
        "controller": {"scheme": draw(st.sampled_from(list(SCHEMES))), "eta": draw(st.floats(0.01, 1.0)),
                       "rho": draw(st.floats(0.01, 1.0)), "lambda": draw(st.floats(0.1, 5.0)),
                       "mu": draw(st.floats(0.1, 5.0)), "l": [draw(st.floats(0.0, 1.9)) for _ in range(8)],
                       "eps2": draw(st.sampled_from([0.0, 1e-5, 1e-3])),
                       "matrix_norm": draw(st.sampled_from(["2", "fro"])),
                       "u_init": [[draw(st.floats(-1, 1)) for _ in range(2)] for _ in range(N)]},
    }
    if d["disturbance"]["model"] == "none":
        del d["disturbance"]
    if leader:
        d["leader"] = {"starts": [0, steps // 2 + 1], "values": [[1.0, 2.0], [-0.5, 0.5]]}
    return rmfac.scenario_from_dict(d)


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(paper_plant_scenarios())
def test_random_scenarios_match_reference(sc):
    ref = run(sc.to_dict())
    res = rmfac.simulate(sc, engine="batch")
    assert res.diverged_at == ref.pop("diverged_at")
    # compare the steps both have: all of them, or those before the divergence step
    k = res.steps + 1 if res.diverged_at is None else res.diverged_at
    got = {key: res.arrays[key][:k] for key in ref if key in res.arrays}
    ref = {key: v[:k] for key, v in ref.items() if key in got}
    for key, v in ref.items():
        if key in ("chi_hat", "chi_tilde") and sc.controller.scheme != "resilient":
            continue
        v = v.astype(float)
        if v.size == 0:
            continue
        scale = max(1.0, float(np.max(np.abs(v))))
        # rtol: the two implementations round differently, and in a run whose signals grow by orders of
        # magnitude within a few steps the difference grows with them (seen: u = 339.3255257 against
        # 339.3255241 at step 22 of a run reaching 1,400, a relative 4.6e-9)
        np.testing.assert_allclose(got[key].astype(float), v, rtol=1e-8, atol=1e-9 * scale, err_msg=key)


@pytest.mark.parametrize("leaderless", [False, True])
def test_batch_engine_on_a_generated_sparse_graph_matches_reference(leaderless):
    """40 agents on a seeded random digraph (neighbour lists in the engine, the dense double sum in
    the reference), the paper's six agents' weights repeated."""
    import dataclasses

    from rmfac.model.graph import random_digraph

    base = rmfac.paper_scenario("leaderless" if leaderless else "leader-follower", steps=150)
    N = 40
    g = random_digraph(N, mean_degree=2.5, seed=7, pinned=[] if leaderless else [0, 13])
    sc = base.replace(graph=g, plant=rmfac.PaperPlant(np.resize(rmfac.PaperPlant.default_weights(6), (N, 5))),
                      initial_output=np.resize(np.asarray(base.initial_output), (N, 2)),
                      controller=dataclasses.replace(base.controller, u_init=None))
    d = sc.to_dict()
    assert "generator" in d["graph"]
    d["graph"] = {"adjacency": g.adjacency.tolist(), "pinning": g.pinning.tolist()}
    ref = run(d)
    res = rmfac.simulate(sc, engine="batch")
    assert res.diverged_at is None and ref.pop("diverged_at") is None
    for k in ("y", "u", "xi", "phi_hat"):
        scale = max(1.0, float(np.max(np.abs(ref[k]))))
        np.testing.assert_allclose(res.arrays[k], ref[k], rtol=0, atol=1e-9 * scale, err_msg=k)
