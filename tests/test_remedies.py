"""The two remedies against DoS windup (docs/algorithm.rst, "Remedies"): ``hold_decay`` (step 4: a
jammed component keeps hold_decay times its last value) and ``du_limit`` (step 8: each component of
the control increment clipped). Checked against hand derivations, against the independent plain
references (tests/reference.py, tests/reference_family.py) on random scenarios with both engines, and
for the defaults (1 and inf) bit for bit against the paper's scheme."""
import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference import run
from rmfac.analysis.serialize import to_toml
from test_engines import EXAMPLES
from test_reference import paper_plant_scenarios
from test_reference_family import _compare as _compare_family
from test_reference_family import _reference as _reference_family
from test_reference_family import _scenario as _scenario_family
from test_reference_family import family_cases

import rmfac
from rmfac import kernel
from rmfac.errors import GainRangeWarning
from rmfac.kernel import SCHEMES
from rmfac.model.scenario import scenario_from_dict

INF = math.inf

# the remedies lie outside the theorem's intervals ({1}, {inf}) and random scenarios may diverge: both are
# part of what must match; the warnings themselves are tested below and in test_gains.py
pytestmark = [pytest.mark.filterwarnings(w) for w in (
    "ignore::rmfac.errors.GainRangeWarning",
    "ignore:the run diverged:RuntimeWarning",
)]

ENGINES = ("batch", "control")
HYP = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
HYP_CONTROL = settings(HYP, max_examples=max(4, EXAMPLES // 3))     # the python-control engine is slower


def _simulate(sc, engine):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return rmfac.simulate(sc, engine=engine)


# ----------------------------------------------------------------------------- hand-derived examples

def _one_agent(steps, scheme="dos-compensation", jammed=(), **controller):
    """One agent pinned (g = 1) to the constant leader 1, plant y(k+1) = 0.8 y(k) + 0.5 u(k), y(0) = 0,
    eta = rho = lambda = mu = 1, no FDI, no disturbance; DoS on the steps ``jammed`` (intervals)."""
    d = {"steps": steps, "graph": {"adjacency": [[0.0]], "pinning": [1.0]},
         "leader": {"model": "constant", "offset": [1.0]},
         "plant": {"model": "linear", "A": [[0.8]], "B": [[0.5]], "C": [[1.0]], "x0": [[0.0]]},
         "controller": {"scheme": scheme, "eta": 1.0, "rho": 1.0, "lambda": 1.0, "mu": 1.0, **controller}}
    if jammed:
        d["attack"] = {"dos": [{"intervals": [list(iv) for iv in jammed]}]}
    return scenario_from_dict(d)


@pytest.mark.parametrize("engine", ENGINES)
def test_hold_decay_by_hand(engine):
    """dos-compensation, jammed at k = 1, 2, hold_decay = 0.5. Worked out by hand:

    k = 0: xi = 1 - 0 = 1 = chi; du(-1) = 0 -> reset, Phi = -1; u(0) = 0 + 1 * 1 / (1 + 1) = 0.5;
           y(1) = 0.25.
    k = 1: jammed: chi = 0.5 * 1 = 0.5; dchi = -0.5, v = 0.5: Phi = -1 + (-0.5 + 0.5) * 0.5 / 1.25 = -1;
           u(1) = 0.5 + 0.5 / 2 = 0.75; y(2) = 0.2 + 0.375 = 0.575.
    k = 2: jammed: chi = 0.25; dchi = -0.25, v = 0.25: Phi = -1; u(2) = 0.75 + 0.25 / 2 = 0.875;
           y(3) = 0.46 + 0.4375 = 0.8975.
    k = 3: received: chi = 1 - 0.8975 = 0.1025; dchi = -0.1475, v = 0.125:
           Phi = -1 + (-0.1475 + 0.125) 0.125 / (1 + 0.125^2); u(3) = 0.875 - Phi 0.1025 / (1 + Phi^2).
    """
    res = _simulate(_one_agent(4, jammed=[(1, 3)], hold_decay=0.5), engine)
    p3 = -1 + (-0.1475 + 0.125) * 0.125 / (1 + 0.125 ** 2)
    np.testing.assert_allclose(res.chi[:, 0, 0], [1.0, 0.5, 0.25, 0.1025], rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.phi_hat[:, 0, 0, 0], [-1.0, -1.0, -1.0, p3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.u[:, 0, 0], [0.5, 0.75, 0.875, 0.875 - p3 * 0.1025 / (1 + p3 ** 2)],
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.y[:, 0, 0], [0.0, 0.25, 0.575, 0.8975, 0.8 * 0.8975 + 0.5 * res.u[3, 0, 0]],
                               rtol=0, atol=1e-15)
    assert res.reset[:, 0].tolist() == [True, False, False, False]


@pytest.mark.parametrize("engine", ENGINES)
def test_hold_decay_zero_stops_the_windup_by_hand(engine):
    """hold_decay = 0: a jammed component reads 0 (the observers, here the estimator, keep running).

    k = 0 as above: u(0) = 0.5. k = 1: chi = 0, dchi = -1, v = 0.5: Phi = -1 + (-1 + 0.5) 0.5 / 1.25 = -1.2;
    u(1) = 0.5 - (-1.2) * 0 / (1 + 1.44) = 0.5. k = 2: chi = 0, v = du(1) = 0 < eps2 -> reset, Phi = -1,
    u(2) = 0.5. The paper's hold (hold_decay = 1) keeps chi = 1 and u climbs while jammed."""
    res = _simulate(_one_agent(3, jammed=[(1, 3)], hold_decay=0.0), engine)
    np.testing.assert_allclose(res.chi[:, 0, 0], [1.0, 0.0, 0.0], rtol=0, atol=0)
    np.testing.assert_allclose(res.phi_hat[:, 0, 0, 0], [-1.0, -1.2, -1.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.u[:, 0, 0], [0.5, 0.5, 0.5], rtol=0, atol=0)
    assert res.reset[:, 0].tolist() == [True, False, True]
    paper = _simulate(_one_agent(3, jammed=[(1, 3)]), engine)
    np.testing.assert_allclose(paper.chi[:, 0, 0], [1.0, 1.0, 1.0], rtol=0, atol=0)
    assert paper.u[2, 0, 0] > paper.u[1, 0, 0] > paper.u[0, 0, 0] == 0.5             # the windup


@pytest.mark.parametrize("engine", ENGINES)
def test_du_limit_by_hand(engine):
    """mfac, no attack, du_limit = 0.25 (lambda = 1, so the estimator's denominator is 1 + 0.25^2 = 1.0625).

    k = 0: chi = 1, Phi = -1 (reset); u_law = 0.5, du = clip(0.5) = 0.25, u(0) = 0.25; y(1) = 0.125.
    k = 1: chi = 0.875, dchi = -0.125, v = 0.25: Phi1 = -1 + (-0.125 + 0.25) 0.25 / 1.0625;
           the law's increment -Phi1 0.875 / (1 + Phi1^2) ~ 0.44 is clipped: u(1) = 0.5; y(2) = 0.1 + 0.25 = 0.35.
    k = 2: chi = 0.65, dchi = -0.225, v = 0.25: Phi2 = Phi1 + (-0.225 - 0.25 Phi1) 0.25 / 1.0625;
           increment -Phi2 0.65 / (1 + Phi2^2) ~ 0.32, clipped: u(2) = 0.75; y(3) = 0.28 + 0.375 = 0.655.
    k = 3: chi = 0.345, dchi = -0.305: Phi3 = Phi2 + (-0.305 - 0.25 Phi2) 0.25 / 1.0625; the increment
           -Phi3 0.345 / (1 + Phi3^2) ~ 0.17 < 0.25 is not clipped: u(3) = 0.75 + that increment.
    """
    res = _simulate(_one_agent(4, scheme="mfac", du_limit=0.25), engine)
    p1 = -1 + (-0.125 + 0.25) * 0.25 / 1.0625
    p2 = p1 + (-0.225 - 0.25 * p1) * 0.25 / 1.0625
    p3 = p2 + (-0.305 - 0.25 * p2) * 0.25 / 1.0625
    inc3 = -p3 * 0.345 / (1 + p3 ** 2)
    assert -p1 * 0.875 / (1 + p1 ** 2) > 0.25 and -p2 * 0.65 / (1 + p2 ** 2) > 0.25 and 0 < inc3 < 0.25
    np.testing.assert_allclose(res.phi_hat[:, 0, 0, 0], [-1.0, p1, p2, p3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.u[:, 0, 0], [0.25, 0.5, 0.75, 0.75 + inc3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.y[:4, 0, 0], [0.0, 0.125, 0.35, 0.655], rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.chi[:, 0, 0], [1.0, 0.875, 0.65, 0.345], rtol=0, atol=1e-15)


@pytest.mark.parametrize("engine", ENGINES)
def test_du_limit_on_the_output_estimator_by_hand(engine):
    """The textbook CFDL law (docs/family.rst's known answer: u(0) = 0.5 unlimited) with du_limit = 0.3:
    u(0) = 0.3, y(1) = 0.15; k = 1: dy(1) = 0.15, H(0) = 0.3, Phi1 = 1 + (0.15 - 0.3) 0.3 / 1.09;
    the law's increment Phi1 (1 - 0.15) / (1 + Phi1^2) ~ 0.43 is clipped: u(1) = 0.6."""
    sc = rmfac.Scenario(steps=2, graph=rmfac.Graph([[0.0]], [1.0]),
                        plant=rmfac.FunctionPlant(lambda y, u: 0.8 * y + 0.5 * u, n=1, m=1, n_agents=1),
                        initial_output=[[0.0]], leader=np.ones((2, 1)),
                        controller=rmfac.Controller(scheme="mfac", estimator="output", eta=1.0, rho=1.0, lam=1.0,
                                                    mu=1.0, phi0=[[1.0]], du_limit=0.3))
    res = _simulate(sc, engine)
    p1 = 1 + (0.15 - 0.3) * 0.3 / 1.09
    assert p1 * 0.85 / (1 + p1 ** 2) > 0.3
    np.testing.assert_allclose(res.phi_hat[:, 0, 0, 0], [1.0, p1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.u[:, 0, 0], [0.3, 0.6], rtol=0, atol=1e-15)


def test_kernel_functions_by_hand():
    """The NumPy-level kernel: dos_compensate's decay per lane, step with gains.hold_decay, and
    controller_step's du_limit per component (only the component beyond its limit is clipped)."""
    prev, xa, h = np.array([[2.0, 4.0], [2.0, 4.0]]), np.array([10.0, 20.0]), np.array([0.0, 1.0])
    out = kernel.dos_compensate(prev, xa, h, hold=True, decay=np.array([0.5, 0.0]))
    np.testing.assert_array_equal(out, [[1.0, 20.0], [0.0, 20.0]])
    g = kernel.Gains(eta=1.0, rho=1.0, lam=1.0, mu=1.0, l=np.zeros(8), phi0=-np.eye(2), hold_decay=0.25,
                     du_limit=[0.1, INF])
    st0 = kernel.initial_state(g, u_init=np.zeros(2))._replace(chi=np.array([4.0, 8.0]))
    nxt, o, chi = kernel.step(st0, np.array([1.0, 1.0]), np.array([0.0, 0.0]), g, scheme="dos-compensation")
    np.testing.assert_array_equal(chi, [1.0, 2.0])                 # 0.25 * chi(k-1)
    # reset (du(-1) = 0): Phi = -I, ||Phi|| = 1; u_law = -(-I) chi / 2 = (0.5, 1.0): the first is clipped
    np.testing.assert_array_equal(o.u, [0.1, 1.0])
    np.testing.assert_array_equal(nxt.du, [0.1, 1.0])


# ----------------------------------------------------------------------------- the references, random scenarios

@st.composite
def remedies(draw):
    """hold_decay (0 often: the remedy's extreme) and du_limit as a number or one per component (some inf)."""
    hd = draw(st.one_of(st.just(0.0), st.floats(0.0, 1.0)))
    if draw(st.booleans()):
        dl = draw(st.floats(0.005, 1.0))
    else:
        dl = [draw(st.one_of(st.floats(0.005, 1.0), st.just(INF))), draw(st.floats(0.005, 1.0))]
        if draw(st.booleans()):
            dl.reverse()
    return hd, dl


def _check_against_reference(sc, engine):
    ref = run(sc.to_dict())          # the reference reads the remedies from the [controller] table
    res = _simulate(sc, engine)
    assert res.diverged_at == ref.pop("diverged_at")
    k = res.steps + 1 if res.diverged_at is None else res.diverged_at
    for key, v in ref.items():
        if key in ("chi_hat", "chi_tilde") and sc.controller.scheme != "resilient":
            continue
        v = v[:k].astype(float)
        if v.size == 0:
            continue
        scale = max(1.0, float(np.max(np.abs(v))))
        np.testing.assert_allclose(res.arrays[key][:k].astype(float), v, rtol=0, atol=1e-9 * scale, err_msg=key)
    return res


def _with(sc, hd, dl):
    return sc.replace_controller(hold_decay=hd, du_limit=dl)


@HYP
@given(paper_plant_scenarios(), remedies())
def test_random_scenarios_with_remedies_match_reference_batch(sc, rem):
    sc = _with(sc, *rem)
    d = sc.to_dict()["controller"]
    assert d["du_limit"] == (rem[1] if np.ndim(rem[1]) == 0 else list(rem[1]))
    res = _check_against_reference(sc, "batch")
    du = np.diff(np.concatenate([np.asarray(sc.controller.u_init)[None], res.u]), axis=0)
    lim = np.broadcast_to(np.asarray(rem[1], dtype=float), (2,))
    assert np.all(np.abs(du[np.isfinite(du)].reshape(-1, 2)) <= lim * (1 + 1e-12))


@HYP_CONTROL
@given(paper_plant_scenarios(), remedies())
def test_random_scenarios_with_remedies_match_reference_control(sc, rem):
    _check_against_reference(_with(sc, *rem), "control")


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("scheme", SCHEMES)
def test_paper_scenario_with_remedies_matches_reference(scheme, engine):
    """hold_decay = 0 and du_limit per component, on the paper's leader-follower attack (FDI + DoS)."""
    sc = rmfac.paper_scenario("leader-follower", scheme=scheme, steps=250 if engine == "batch" else 120)
    _check_against_reference(_with(sc, 0.0, [0.05, 0.02]), engine)
    _check_against_reference(_with(sc, 0.6, 0.03), engine)


@st.composite
def family_cases_with_remedies(draw):
    c = draw(family_cases())
    c["hold_decay"] = draw(st.one_of(st.just(0.0), st.floats(0.0, 1.0)))
    if draw(st.booleans()):
        c["du_limit"] = draw(st.floats(0.01, 0.5))
    else:
        c["du_limit"] = [draw(st.one_of(st.floats(0.01, 0.5), st.just(INF))) for _ in range(c["m"])]
        c["du_limit"][-1] = draw(st.floats(0.01, 0.5))           # at least one finite component
    return c


@HYP
@given(family_cases_with_remedies())
def test_family_with_remedies_matches_reference_batch(c):
    """Output estimator (CFDL, PFDL, FFDL) and the neighbourhood estimator, mfac / dos-compensation."""
    _compare_family(_reference_family(c), _simulate(_scenario_family(c), "batch"))


@HYP_CONTROL
@given(family_cases_with_remedies())
def test_family_with_remedies_matches_reference_control(c):
    _compare_family(_reference_family(c), _simulate(_scenario_family(c), "control"))


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("name", ["leaderless", "leader-follower"])
def test_engines_agree_bit_for_bit_with_remedies(name, scheme):
    """Both remedies on: every array the kernel computes is bit for bit the same in both engines. The
    true ``xi`` of the python-control engine is the interconnection's output map (a sum over the graph's
    terms formed by python-control, not the kernel), equal to the last bits, as without the remedies."""
    sc = _with(rmfac.paper_scenario(name, scheme=scheme, steps=150), 0.3, [0.05, INF])
    a, b = _simulate(sc, "control"), _simulate(sc, "batch")
    assert a.arrays.keys() == b.arrays.keys() and a.diverged_at == b.diverged_at
    assert np.any(np.isclose(np.abs(np.diff(b.u[:, :, 0], axis=0)), 0.05, rtol=1e-12, atol=0))   # it binds
    for k, v in b.arrays.items():
        if k == "xi":
            np.testing.assert_allclose(a.arrays[k], v, rtol=0, atol=4 * np.finfo(float).eps * max(1, np.max(abs(v))))
        else:
            np.testing.assert_array_equal(a.arrays[k], v, err_msg=k)


# ----------------------------------------------------------------------------- the defaults: the paper's scheme

@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("name", ["leaderless", "leader-follower"])
def test_defaults_given_explicitly_change_no_bit(name, scheme, engine):
    """hold_decay = 1 and du_limit = inf (a number or one per component) are the paper's scheme: every
    array bit for bit what the scenario without them gives, and the same scenario table."""
    sc = rmfac.paper_scenario(name, scheme=scheme, steps=300 if engine == "batch" else 100)
    base = _simulate(sc, engine)
    for hd, dl in ((1.0, INF), (1, [INF, INF])):
        other = _with(sc, hd, dl)
        assert other.to_dict() == sc.to_dict()
        res = _simulate(other, engine)
        assert res.arrays.keys() == base.arrays.keys()
        for k, v in base.arrays.items():
            np.testing.assert_array_equal(res.arrays[k], v, err_msg=k)


def test_default_overrides_change_no_bit():
    sc = rmfac.paper_scenario("leader-follower", steps=300)
    base = rmfac.simulate_batch(sc)
    out = rmfac.simulate_batch(sc, overrides={"hold_decay": [1.0, 1.0], "du_limit": [[INF, INF], [INF, INF]]})
    for b in range(2):
        got = out.result(b)
        for k, v in base.result(0).arrays.items():
            np.testing.assert_array_equal(got.arrays[k], v, err_msg=k)


def test_a_huge_limit_recomputes_u_and_stays_close():
    """A finite du_limit that never binds: u(k) = u(k-1) + du (recomputed) agrees with the paper's run to
    rounding."""
    sc = rmfac.paper_scenario("leader-follower", steps=300)
    a, b = _simulate(sc, "batch"), _simulate(_with(sc, 1.0, 1e300), "batch")
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- batch overrides, python-control params

def test_overrides_equal_single_runs():
    sc = rmfac.paper_scenario("leader-follower", steps=250)
    hd = [0.0, 0.5, 1.0]
    dl = [[0.1, 0.2], [INF, 0.05], [INF, INF]]
    out = rmfac.simulate_batch(sc, overrides={"hold_decay": hd, "du_limit": dl})
    scal = rmfac.simulate_batch(sc, overrides={"du_limit": [0.04, 0.3]})
    for b in range(3):
        one = _simulate(_with(sc, hd[b], dl[b]), "batch")
        got = out.result(b)
        for k, v in one.arrays.items():
            np.testing.assert_array_equal(got.arrays[k], v, err_msg=k)
        c = out.variant(b).controller
        assert c.hold_decay == hd[b] and np.array_equal(c.du_limit, dl[b])
    for b, lim in enumerate([0.04, 0.3]):
        np.testing.assert_array_equal(scal.arrays["u"][b], _simulate(_with(sc, 1.0, lim), "batch").u)


@pytest.mark.parametrize("scheme", ["resilient", "dos-compensation"])
def test_python_control_params_override_the_remedies(scheme):
    """The closed loop's ``params`` carry hold_decay and du_limit: passing them to
    ``input_output_response`` gives the batched engine's run with the same remedies."""
    import control as ct

    from rmfac.sim.network import input_signals

    sc = rmfac.paper_scenario("leader-follower", scheme=scheme, steps=200)
    sys = rmfac.build_closed_loop(sc, outputs=["u"])
    assert sys.params["hold_decay"] == 1.0 and sys.params["du_limit"] == INF
    t, U = input_signals(sc)
    resp = ct.input_output_response(sys, t, U, X0=sys.x0, params={"hold_decay": 0.0, "du_limit": [0.05, 0.02]})
    want = _simulate(_with(sc, 0.0, [0.05, 0.02]), "batch").u
    got = np.asarray(resp.outputs)[:, :sc.steps].T.reshape(sc.steps, sc.n_agents, sc.m)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.max(np.abs(np.diff(got, axis=0)[..., 1])) <= 0.02 * (1 + 1e-12)


def test_dos_observer_hold_decay():
    import control as ct

    obs = rmfac.dos_observer(2, name="dos0", hold_decay=0.5)
    U = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])   # xa[0], xa[1], h[0], h[1]
    out = np.asarray(ct.input_output_response(obs, np.arange(3), U).outputs)
    np.testing.assert_array_equal(out, [[1.0, 0.5, 0.25], [4.0, 5.0, 2.5]])
    out = np.asarray(ct.input_output_response(obs, np.arange(3), U, params={"hold_decay": 0.0}).outputs)
    np.testing.assert_array_equal(out, [[1.0, 0.0, 0.0], [4.0, 5.0, 0.0]])


# ----------------------------------------------------------------------------- bad values

@pytest.mark.parametrize("key, value, message", [
    ("hold_decay", 1.5, r"controller\.hold_decay = 1\.5: expected a finite number in \[0, 1\]"),
    ("hold_decay", -0.1, r"controller\.hold_decay = -0\.1: expected a finite number in \[0, 1\]"),
    ("hold_decay", "0.5", r"controller\.hold_decay = '0\.5': expected a finite number in \[0, 1\]"),
    ("hold_decay", True, r"controller\.hold_decay = True: expected"),
    ("hold_decay", math.nan, r"controller\.hold_decay = nan: expected"),
    ("du_limit", 0.0, r"controller\.du_limit = 0(\.0)?: expected a number in \(0, inf\]"),
    ("du_limit", -1.0, r"controller\.du_limit = -1(\.0)?: expected a number in \(0, inf\]"),
    ("du_limit", math.nan, r"controller\.du_limit = nan: expected a number in \(0, inf\]"),
    ("du_limit", "inf", r"controller\.du_limit = 'inf': expected a number"),
    ("du_limit", [0.1, 0.0], r"controller\.du_limit\[1\] = 0(\.0)?: expected a number in \(0, inf\]"),
    ("du_limit", [0.1], r"controller\.du_limit: expected one number or m = 2 numbers \(one per input "
                        r"component\), got 1"),
    ("du_limit", [0.1, 0.2, 0.3], r"controller\.du_limit: expected one number or m = 2 numbers"),
    ("du_limit", [0.1, "x"], r"controller\.du_limit"),
])
def test_bad_values_refused_by_the_scenario(key, value, message):
    with pytest.raises(rmfac.ScenarioError, match=message):
        rmfac.paper_scenario("leaderless", steps=5).replace_controller(**{key: value})


def test_bad_values_in_a_file_name_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    d = rmfac.paper_scenario("leaderless", steps=5).to_dict()
    d["controller"]["du_limit"] = -2.0
    p.write_text(to_toml(d))
    with pytest.raises(rmfac.ScenarioError, match=r"bad\.toml: controller\.du_limit = -2(\.0)?: expected"):
        rmfac.load_scenario(p)


@pytest.mark.parametrize("ov, message", [
    ({"hold_decay": [0.5, 1.2]}, r"overrides\['hold_decay'\]\[1\] = 1\.2: expected a finite number in \[0, 1\]"),
    ({"du_limit": [0.5, 0.0]}, r"overrides\['du_limit'\]\[1\] = 0(\.0)?: expected a number in \(0, inf\]"),
    ({"du_limit": [[0.5, -1.0]]}, r"overrides\['du_limit'\] = -1(\.0)?: expected a number in \(0, inf\]"),
    ({"du_limit": [[0.5, 0.1, 0.2]]}, r"overrides\['du_limit'\]"),
    ({"hold_decay": [[0.5, 0.5]]}, r"overrides\['hold_decay'\]: expected 1 numbers"),
])
def test_bad_overrides_refused(ov, message):
    sc = rmfac.paper_scenario("leaderless", steps=5)
    with pytest.raises(ValueError, match=message):
        rmfac.simulate_batch(sc, overrides=ov)


def test_bad_params_refused_by_the_blocks():
    from rmfac.sim import blocks

    c = rmfac.Controller(scheme="mfac")
    with pytest.raises(ValueError, match=r"params\.hold_decay = 2(\.0)?: expected a finite number in \[0, 1\]"):
        blocks.resilient_controller(1, 1, c, params={"hold_decay": 2.0})
    with pytest.raises(ValueError, match=r"params\.du_limit = 0(\.0)?: expected a number in \(0, inf\]"):
        blocks.resilient_controller(1, 1, c, params={"du_limit": 0.0})
    with pytest.raises(ValueError, match=r"params\.du_limit: expected one number or m = 1 numbers"):
        blocks.resilient_controller(1, 1, c, params={"du_limit": [0.1, 0.2]})
    with pytest.raises(ValueError, match=r"params\.hold_decay = -1(\.0)?: expected"):
        rmfac.dos_observer(1, hold_decay=-1.0)
    with pytest.warns(GainRangeWarning, match=r"params\.du_limit = 0\.5 \(theorem: \{inf\}\)"):
        blocks.resilient_controller(1, 1, c, params={"du_limit": 0.5})


# ----------------------------------------------------------------------------- the scenario file

@pytest.mark.parametrize("hd, dl", [(0.0, [0.3, INF]), (0.25, 0.1), (1.0, INF)])
def test_scenario_file_round_trip(tmp_path, hd, dl):
    sc = _with(rmfac.paper_scenario("leader-follower", steps=120), hd, dl)
    p = tmp_path / "remedy.toml"
    p.write_text(to_toml(sc.to_dict()))
    back = rmfac.load_scenario(p)
    assert back.controller.hold_decay == hd
    np.testing.assert_array_equal(back.controller.du_limit, dl)
    assert back.to_dict() == sc.to_dict()
    for k, v in _simulate(sc, "batch").arrays.items():
        np.testing.assert_array_equal(_simulate(back, "batch").arrays[k], v, err_msg=k)
    full = sc.to_dict(all_gains=True)["controller"]
    assert full["hold_decay"] == hd and full["du_limit"] == (dl if np.ndim(dl) == 0 else list(dl))
    assert rmfac.load_scenario(p).to_dict(all_gains=True) == sc.to_dict(all_gains=True)


def test_scenario_file_written_by_hand(tmp_path):
    p = tmp_path / "hand.toml"
    p.write_text('steps = 4\n[graph]\nadjacency = [[0.0]]\npinning = [1.0]\n[leader]\nmodel = "constant"\n'
                 'offset = [1.0]\n[plant]\nmodel = "linear"\nA = [[0.8]]\nB = [[0.5]]\nC = [[1.0]]\nx0 = [[0.0]]\n'
                 '[controller]\nscheme = "dos-compensation"\nhold_decay = 0\ndu_limit = inf\n')
    sc = rmfac.load_scenario(p)
    assert sc.controller.hold_decay == 0.0 and sc.controller.du_limit == INF
    assert sc.to_dict()["controller"]["hold_decay"] == 0.0 and "du_limit" not in sc.to_dict()["controller"]


# ----------------------------------------------------------------------------- certify

def test_certify_names_the_remedies():
    from rmfac.analysis import certify

    sc = rmfac.paper_scenario("leader-follower", steps=150)
    cert = certify(_simulate(sc, "batch"))
    assert cert.holds("theorem_controller")
    cert = certify(_simulate(_with(sc, 0.5, [0.2, INF]), "batch"))
    assert cert.verdict == "not certified" and not cert.holds("theorem_controller")
    row = next(c for c in cert.conditions if c["key"] == "theorem_controller")
    assert "hold_decay = 0.5 (theorem: {1})" in row["detail"]
    assert "du_limit = [0.2, inf] (theorem: {inf})" in row["detail"]
    assert "hold_decay = 1 and du_limit = inf (theorem)" in cert.failing
    assert any("does not apply" in n and "hold_decay = 0.5" in n for n in cert.notes)
    assert "does not apply" in cert.table()
