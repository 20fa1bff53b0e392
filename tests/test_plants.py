"""Plants: LinearPlant and the catalogue (HouJinPlant) against hand-computed steps, their
python-control systems against update/output, validation, plant_from_toml and describe()."""
import math
import tomllib

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

import rmfac
from rmfac.errors import ScenarioError
from rmfac.model.plants import (
    CATALOGUE,
    FunctionPlant,
    HouJinPlant,
    LinearPlant,
    PaperPlant,
    SystemPlant,
    plant_from_toml,
)

TOL = {"rtol": 1e-13, "atol": 1e-13}


# ----------------------------------------------------------------------------- LinearPlant by hand

def test_linear_two_steps_by_hand():
    # A = [[0.5, 1], [0, 0.8]], B = [0, 2]^T, C = [1, 1], E = [1, 0]^T, x0 = (1, 2)
    p = LinearPlant([[0.5, 1.0], [0.0, 0.8]], [[0.0], [2.0]], [[1.0, 1.0]], x0=[[1.0, 2.0]], E=[[1.0], [0.0]])
    assert (p.n_agents, p.nx, p.n, p.m, p.takes_disturbance) == (1, 2, 1, 1, True)
    assert_allclose(p.initial_output(), [[3.0]], **TOL)             # y(0) = 1 + 2
    x = p.initial_state(np.array([[99.0]]))                            # y_init is ignored: x0
    assert_allclose(x, [[1.0, 2.0]], **TOL)
    assert_allclose(p.output(0, x), [[3.0]], **TOL)
    # u(0) = 3, d(0) = 0.5: x1 = 0.5*1 + 2 + 0.5 = 3, x2 = 0.8*2 + 2*3 = 7.6
    x = p.update(0, x, np.array([[3.0]]), np.array([[0.5]]))
    assert_allclose(x, [[3.0, 7.6]], **TOL)
    assert_allclose(p.output(1, x), [[10.6]], **TOL)
    # u(1) = -1, d(1) = 0: x1 = 1.5 + 7.6 = 9.1, x2 = 0.8*7.6 - 2 = 4.08
    x = p.update(1, x, np.array([[-1.0]]), np.array([[0.0]]))
    assert_allclose(x, [[9.1, 4.08]], **TOL)
    assert_allclose(p.output(2, x), [[13.18]], **TOL)


def test_linear_without_E_ignores_the_disturbance():
    p = LinearPlant([[0.5]], [[1.0]], [[2.0]], n_agents=2)
    assert not p.takes_disturbance
    assert_allclose(p.initial_state(None), np.zeros((2, 1)), **TOL)       # default x0 = 0
    x = p.update(0, np.array([[1.0], [2.0]]), np.array([[1.0], [0.0]]), np.array([[100.0], [100.0]]))
    assert_allclose(x, [[1.5], [1.0]], **TOL)                              # 0.5 x + u, d ignored
    assert_allclose(p.output(1, x), [[3.0], [2.0]], **TOL)
    sys = p.system(0, "a0")
    assert sys.input_labels == ["u[0]"] and sys.output_labels == ["y[0]"] and sys.state_labels == ["x[0]"]


def test_linear_mimo_by_hand():
    # nx = 2, m = 2, n = 2; A = diag(0.5, -1), B = [[1, 0], [1, 1]], C = [[1, 0], [1, -1]], E = I
    p = LinearPlant(np.diag([0.5, -1.0]), [[1, 0], [1, 1]], [[1, 0], [1, -1]], x0=[[2, 4]], E=np.eye(2))
    x = p.update(0, p.initial_state(None), np.array([[1.0, 2.0]]), np.array([[0.1, 0.2]]))
    # x1 = 1 + 1 + 0.1 = 2.1, x2 = -4 + 1 + 2 + 0.2 = -0.8
    assert_allclose(x, [[2.1, -0.8]], **TOL)
    assert_allclose(p.output(1, x), [[2.1, 2.9]], **TOL)


def test_per_agent_matrices_match_shared_ones():
    A = np.array([[[0.9, 0.1], [0.0, 0.7]], [[0.2, -0.3], [0.4, 0.5]], [[1.0, 0.0], [0.5, 0.1]]])
    B = np.array([[0.0], [1.0]])
    C3 = np.array([[[1.0, 0.0]], [[0.5, 0.5]], [[0.0, 2.0]]])
    E = np.array([[1.0], [0.5]])
    x0 = np.array([[1.0, -1.0], [0.5, 2.0], [-0.3, 0.7]])
    p = LinearPlant(A, B, C3, x0=x0, E=E)
    assert p.n_agents == 3
    singles = [LinearPlant(A[i], B, C3[i], x0=x0[i:i + 1], E=E) for i in range(3)]
    rng = np.random.default_rng(1)
    x, xs = p.initial_state(None), [s.initial_state(None) for s in singles]
    for k in range(6):
        u, d = rng.normal(size=(3, 1)), rng.normal(size=(3, 1))
        y = p.output(k, x)
        for i, s in enumerate(singles):
            assert_allclose(y[i], s.output(k, xs[i])[0], **TOL)
            # the hand formula for agent i
            assert_allclose(p.update(k, x, u, d)[i], A[i] @ x[i] + B @ u[i] + E @ d[i], **TOL)
        x = p.update(k, x, u, d)
        xs = [s.update(k, xs[i], u[i:i + 1], d[i:i + 1]) for i, s in enumerate(singles)]
        for i in range(3):
            assert_allclose(x[i], xs[i][0], **TOL)


def test_update_accepts_a_list_of_agent_vectors():
    p = LinearPlant([[0.5]], [[1.0]], [[1.0]], x0=[[1.0], [2.0]], E=[[1.0]])
    x = p.update(0, [np.array([1.0]), np.array([2.0])], np.ones((2, 1)), np.zeros((2, 1)))
    assert_allclose(x, [[1.5], [2.0]], **TOL)


# ----------------------------------------------------------------------------- HouJinPlant by hand

def hou_jin_by_hand(k, x1, x2, u, d):
    """Hou and Jin's time-varying example, written out here with math (k = step of u(k))."""
    return (x2 + d,
            -(1.0 / 64.0) * (1.7 * math.sin((k + 1) * math.pi / 10) * x2 + (math.exp(-(k + 1)) + 3) * x2 ** 3)
            + u / 128.0)


def test_hou_jin_first_steps_by_hand():
    p = HouJinPlant(n_agents=2)
    assert (p.n, p.m, p.nx, p.n_agents, p.takes_disturbance) == (1, 1, 2, 2, True)
    assert p.initial_output() is None
    x = p.initial_state(np.array([[0.3], [-0.2]]))
    assert_allclose(x, [[0.3, 0.0], [-0.2, 0.0]], **TOL)       # x1(0) = y(0), x2(0) = 0
    us = [[64.0, -32.0], [10.0, 5.0], [-3.0, 7.0], [0.5, 0.0]]
    ds = [[0.1, 0.0], [0.0, -0.05], [0.02, 0.02], [0.0, 0.0]]
    hand = [(0.3, 0.0), (-0.2, 0.0)]
    for k in range(4):
        assert_allclose(p.output(k, x), [[hand[0][0]], [hand[1][0]]], **TOL)
        x = p.update(k, x, np.array([[us[k][0]], [us[k][1]]]), np.array([[ds[k][0]], [ds[k][1]]]))
        hand = [hou_jin_by_hand(k, *hand[i], us[k][i], ds[k][i]) for i in range(2)]
        assert_allclose(x, hand, **TOL)
    # step 0 in numbers: x1(1) = x2(0) + d = 0.1, x2(1) = u/128 = 0.5 (agent 0)


def test_hou_jin_time_index_in_numbers():
    p = HouJinPlant(x0=[[0.0, 1.0]])
    # k = 0 from x2 = 0: x2(1) = u(0)/128
    assert_allclose(p.update(0, [[5.0, 0.0]], [[64.0]], [[0.25]]), [[0.25, 0.5]], **TOL)
    # k = 4: sin(5 pi/10) = 1, so x2(5) = -(1.7 + exp(-5) + 3)/64 from x2 = 1, u = 0
    assert_allclose(p.update(4, [[0.0, 1.0]], [[0.0]], [[0.0]]), [[1.0, -(4.7 + math.exp(-5)) / 64]], **TOL)
    # k = 9: sin(pi) = 0, so x2(10) = -(exp(-10) + 3) 8/64 + 1/128 from x2 = 2, u = 1
    assert_allclose(p.update(9, [[0.0, 2.0]], [[1.0]], [[0.0]]),
                    [[2.0, -(math.exp(-10) + 3) * 8 / 64 + 1 / 128]], rtol=1e-12, atol=1e-15)
    # k = 1 from x2 = 1, u = 0: -(1.7 sin(0.2 pi) + exp(-2) + 3)/64 = -0.0646026...
    assert abs(p.update(1, [[0.0, 1.0]], [[0.0]], [[0.0]])[0, 1] + 0.0646026) < 1e-6


def test_hou_jin_with_x0():
    p = HouJinPlant(x0=[[0.4, 1.0], [-1.0, 0.5]])
    assert p.n_agents == 2
    assert_allclose(p.initial_output(), [[0.4], [-1.0]], **TOL)
    assert_allclose(p.initial_state(np.full((2, 1), 7.0)), [[0.4, 1.0], [-1.0, 0.5]], **TOL)   # y_init ignored


def test_catalogue():
    assert CATALOGUE["hou-jin-tv"] is HouJinPlant


# ----------------------------------------------------------------------------- python-control systems

def _loop(plant, y_init, U, D):
    x = plant.initial_state(y_init)
    ys, xs = [], []
    for k in range(U.shape[0]):
        ys.append(plant.output(k, x))
        xs.append(np.asarray(x, dtype=float))
        x = plant.update(k, x, U[k], D[k])
    ys.append(plant.output(U.shape[0], x))
    xs.append(np.asarray(x, dtype=float))
    return np.array(ys), np.array(xs)        # (T+1, N, n), (T+1, N, nx)


def _linear_plants():
    rng = np.random.default_rng(7)
    A3 = 0.4 * rng.normal(size=(3, 3, 3))
    yield LinearPlant(A3, [[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]], rng.normal(size=(2, 3)), x0=rng.normal(size=(3, 3)),
                      E=rng.normal(size=(3, 3, 2)))
    yield LinearPlant([[0.9, 0.2], [-0.1, 0.8]], [[0.0], [1.0]], [[1.0, 0.0]], x0=[[1.0, 0.0], [0.0, 1.0]])


@pytest.mark.parametrize("plant", list(_linear_plants()) + [HouJinPlant(n_agents=3), HouJinPlant(x0=[[0.2, 0.4]])],
                         ids=["linear-per-agent", "linear-no-E", "hou-jin", "hou-jin-x0"])
def test_system_matches_update_and_output(plant):
    rng = np.random.default_rng(3)
    N, n, m, T = plant.n_agents, plant.n, plant.m, 15
    y_init = rng.normal(size=(N, n))
    U, D = rng.normal(size=(T, N, m)), 0.1 * rng.normal(size=(T, N, n))
    Y, X = _loop(plant, y_init, U, D)
    x0 = plant.initial_state(y_init)
    for i in range(N):
        sys = plant.system(i, f"agent{i}")
        assert sys.isdtime(strict=True)
        assert sys.output_labels == [f"y[{q}]" for q in range(n)]
        assert sys.state_labels == [f"x[{j}]" for j in range(sys.nstates)]
        expected_inputs = [f"u[{j}]" for j in range(m)] + ([f"d[{q}]" for q in range(n)]
                                                           if plant.takes_disturbance else [])
        assert sys.input_labels == expected_inputs
        cols = [U[:, i, :]] + ([D[:, i, :]] if plant.takes_disturbance else [])
        inp = np.concatenate(cols, axis=1).T
        inp = np.concatenate([inp, inp[:, -1:]], axis=1)        # the value at k = T is not used
        resp = ct.input_output_response(sys, np.arange(T + 1), inp, X0=np.asarray(x0[i], dtype=float),
                                        squeeze=False)
        assert_allclose(resp.outputs.T, Y[:, i, :], rtol=1e-12, atol=1e-12)
        assert_allclose(resp.states.T, X[:, i, :], rtol=1e-12, atol=1e-12)


def test_engines_agree_on_linear_and_hou_jin_plants():
    graph = rmfac.Graph([[0, 1], [1, 0]])
    ctrl = dict(scheme="resilient", eta=0.1, rho=0.1, lam=1.0, mu=1.0, phi0=[[1.0]],
    l=list(rmfac.model.scenario.PAPER_L))

    def dist(k):
        return np.full(1, 0.01 * math.sin(0.3 * k))

    lin = LinearPlant([[0.5, 0.2], [0.0, 0.6]], [[0.0], [1.0]], [[1.0, 1.0]], x0=[[1.0, 0.0], [-1.0, 0.5]],
                      E=[[1.0], [0.0]])
    hj = HouJinPlant(n_agents=2)
    for plant, y_init in ((lin, lin.initial_output()), (hj, [[0.5], [-0.5]])):
        sc = rmfac.Scenario(steps=30, graph=graph, plant=plant, initial_output=y_init,
                            controller=rmfac.Controller(**ctrl), disturbance=dist)
        a, b = rmfac.simulate(sc, engine="control"), rmfac.simulate(sc, engine="batch")
        assert np.all(np.isfinite(a.y))
        assert_allclose(a.y, b.y, rtol=1e-11, atol=1e-11)
        assert_allclose(a.u, b.u, rtol=1e-11, atol=1e-11)
        assert_allclose(a.y[0], np.asarray(y_init, dtype=float), **TOL)


# ----------------------------------------------------------------------------- other plants' new API

def test_takes_disturbance_and_initial_output_of_existing_plants():
    pp = PaperPlant(PaperPlant.default_weights(2))
    fp = FunctionPlant(lambda y, u: y + u, n=1, m=1, n_agents=2)
    assert pp.takes_disturbance and fp.takes_disturbance
    assert pp.initial_output() is None and fp.initial_output() is None

    def agent(with_d):
        inputs = ["u[0]", "d[0]"] if with_d else ["u[0]"]
        return ct.nlsys(lambda t, x, u, p: np.array([0.5 * x[0] + u[0], x[0]]), lambda t, x, u, p: 2.0 * x[:1],
                        inputs=inputs, outputs=["y[0]"], states=2, dt=True)

    assert SystemPlant(agent(True), n_agents=2, x0=[[1, 0], [0, 0]]).takes_disturbance
    assert not SystemPlant(agent(False), n_agents=2, x0=[[1, 0], [0, 0]]).takes_disturbance
    assert not SystemPlant([agent(True), agent(False)], n_agents=2, x0=[[1, 0], [0, 0]]).takes_disturbance
    sp = SystemPlant(agent(True), n_agents=2, x0=[[1.5, 3.0], [-1.0, 0.0]])
    assert_allclose(sp.initial_output(), [[3.0], [-2.0]], **TOL)        # y = 2 x[0] at x0
    assert SystemPlant(agent(True), n_agents=2).initial_output() is None
    with pytest.raises(ScenarioError, match=r"plant\.x0\[1\]: expected 2 entries"):
        SystemPlant(agent(True), n_agents=2, x0=[[1, 0], [0]])
    with pytest.raises(ScenarioError, match=r"plant\.x0: expected one initial state per agent"):
        SystemPlant(agent(True), n_agents=2, x0=[[1, 0]])


# ----------------------------------------------------------------------------- validation

I2 = [[1.0, 0.0], [0.0, 1.0]]
B2 = [[0.0], [1.0]]
C2 = [[1.0, 0.0]]


@pytest.mark.parametrize("kwargs, fragments", [
    (dict(A=[[1, 2, 3], [4, 5, 6]]), ("plant.A", "(nx, nx)", "got (2, 3)")),
    (dict(A=[1.0, 2.0]), ("plant.A", "got (2,)")),
    (dict(A=[[1, 0], [0, True]]), ("plant.A", "got True (bool) at [1, 1]")),
    (dict(A=[[1, 0], [0, "1"]]), ("plant.A", "expected numbers", "'1'")),
    (dict(A=[[1, 0], [0, float("nan")]]), ("plant.A", "finite")),
    (dict(A=[[1, 0], [0]]), ("plant.A", "rectangular")),
    (dict(B=[[0.0], [1.0], [2.0]]), ("plant.B", "(2, m)", "got (3, 1)")),
    (dict(B=[[0, 1], [1, float("inf")]]), ("plant.B", "finite")),
    (dict(C=[[1.0, 0.0, 0.0]]), ("plant.C", "(n, 2)", "got (1, 3)")),
    (dict(C="x"), ("plant.C", "expected numbers")),
    (dict(E=[[1.0, 0.0], [0.0, 1.0]]), ("plant.E", "(2, 1)", "got (2, 2)")),
    (dict(E=[[True], [False]]), ("plant.E", "got True (bool) at [0, 0]")),
    (dict(x0=[[1.0, 2.0, 3.0]]), ("plant.x0", "(N, 2)", "got (1, 3)")),
    (dict(x0=[1.0, 2.0]), ("plant.x0", "got (2,)")),
    (dict(x0=[[1.0, 2.0]], n_agents=2), ("plant.x0", "1 agents", "n_agents gives 2")),
    (dict(A=np.zeros((3, 2, 2)), x0=np.zeros((2, 2))), ("plant.x0", "2 agents", "plant.A gives 3")),
    (dict(A=np.zeros((3, 2, 2)), B=np.zeros((2, 2, 1))), ("plant.B", "2 agents", "plant.A gives 3")),
    (dict(n_agents=0, x0=None), ("plant.n_agents = 0", "expected an integer in [1, ")),
    (dict(n_agents=True, x0=None), ("plant.n_agents = True", "expected an integer in [1, ")),
    (dict(x0=None), ("plant", "n_agents")),
])
def test_linear_validation(kwargs, fragments):
    args = dict(A=I2, B=B2, C=C2, x0=[[0.0, 0.0]], E=None)
    args.update(kwargs)
    with pytest.raises(ScenarioError) as e:
        LinearPlant(**args)
    for f in fragments:
        assert f in str(e.value), (f, str(e.value))


@pytest.mark.parametrize("kwargs, fragments", [
    (dict(x0=[[1.0, 2.0, 3.0]]), ("plant.x0", "(N, 2)", "got (1, 3)")),
    (dict(x0=[[1.0, "a"]]), ("plant.x0", "expected numbers")),
    (dict(x0=[[1.0, 2.0]], n_agents=3), ("plant.x0", "n_agents gives 3")),
    (dict(), ("plant", "n_agents")),
])
def test_hou_jin_validation(kwargs, fragments):
    with pytest.raises(ScenarioError) as e:
        HouJinPlant(**kwargs)
    for f in fragments:
        assert f in str(e.value), (f, str(e.value))


# ----------------------------------------------------------------------------- plant_from_toml

def _toml(text):
    return tomllib.loads(text)["plant"]


def test_from_toml_linear_file_text():
    p, y0 = plant_from_toml(_toml('[plant]\nmodel = "linear"\nA = [[0.5, 1], [0, 0.8]]\nB = [[0], [2]]\n'
                                  'C = [[1, 1]]\nE = [[1], [0]]\nx0 = [[1, 2], [0, 1]]\n'), 2)
    assert y0 is None and isinstance(p, LinearPlant) and p.takes_disturbance
    assert_allclose(p.initial_output(), [[3.0], [1.0]], **TOL)
    assert_allclose(p.update(0, p.initial_state(None), np.array([[3.0], [0.0]]), np.array([[0.5], [0.0]])),
                    [[3.0, 7.6], [1.0, 0.8]], **TOL)


def test_from_toml_paper_defaults_and_initial_output():
    p, y0 = plant_from_toml({"initial_output": [[1, 0.5], [3, 2], [2, 4]]}, 3)
    assert isinstance(p, PaperPlant)
    assert_allclose(p.weights[1], [2, 1.1, 2, 2, 1.05], **TOL)
    assert_allclose(y0, [[1, 0.5], [3, 2], [2, 4]], **TOL) and y0.dtype == float


@pytest.mark.parametrize("plant", [
    LinearPlant([[0.5, 1.0], [0.0, 0.8]], [[0.0], [2.0]], [[1.0, 1.0]], x0=[[1.0, 2.0], [3.0, 4.0]], E=[[1.0], [0.0]]),
    LinearPlant(np.arange(8.0).reshape(2, 2, 2) / 10, [[0.0], [1.0]], np.ones((2, 1, 2)), x0=[[1.0, 2.0], [0, 1]]),
    LinearPlant([[0.5]], [[1.0]], [[1.0]], n_agents=2),
    HouJinPlant(x0=[[0.1, 0.2], [0.3, 0.4]]),
], ids=["linear-E", "linear-per-agent", "linear-default-x0", "hou-jin-x0"])
def test_round_trip_with_own_initial_state(plant):
    d = plant.describe()
    q, y0 = plant_from_toml(d, plant.n_agents)
    assert y0 is None and type(q) is type(plant)
    assert q.describe() == d
    assert_allclose(q.initial_output(), plant.initial_output(), **TOL)


@pytest.mark.parametrize("plant, y_init", [
    (HouJinPlant(n_agents=2), [[0.1], [0.2]]),
    (PaperPlant([[2, 1, 2, 2, 1], [3, 1, 2, 2.5, 1]]), [[1.0, 0.5], [0.5, 1.0]]),
])
def test_round_trip_with_initial_output(plant, y_init):
    q, y0 = plant_from_toml(dict(plant.describe(), initial_output=y_init), plant.n_agents)
    assert type(q) is type(plant) and q.describe() == plant.describe()
    assert_allclose(y0, y_init, **TOL)
    assert q.initial_output() is None


@pytest.mark.parametrize("table, fragments", [
    ({"model": "lti"}, ("plant.model = 'lti'", "expected one of", "'paper'", "'linear'", "'hou-jin-tv'")),
    ({"model": 3}, ("plant.model = 3", "expected one of")),
    ({"model": "callable"}, ("plant.model = 'callable'",)),
    ({"model": "linear", "A": I2, "B": B2, "C": C2, "initial_output": [[0.0], [0.0]]},
     ('plant.initial_output: not allowed for model "linear": y(0) = C x0 (give plant.x0)',)),
    ({"model": "linear", "A": I2, "B": B2, "C": C2, "weights": 1}, ("plant.weights", "unknown key in [plant]",
                                                                     "'A'", "'x0'")),
    ({"model": "linear", "B": B2, "C": C2}, ("plant.A", "required key is missing")),
    ({"model": "linear", "A": I2, "B": B2}, ("plant.C", "required key is missing")),
    ({"model": "linear", "A": I2, "B": B2, "C": C2, "x0": [[0, 0]]}, ("plant.x0", "1 agents", "gives 2")),
    ({"model": "paper", "x0": [[0, 0]], "initial_output": [[0, 0], [0, 0]]}, ("plant.x0", "unknown key in [plant]",
                                                                              "'weights'")),
    ({"model": "paper"}, ("plant.initial_output", "required key is missing")),
    ({"model": "paper", "initial_output": [[0, 0]]}, ("plant.initial_output", "expected shape (2, 2), got (1, 2)")),
    ({"model": "paper", "weights": [[2, 1, 2, 2], [2, 1, 2, 2]], "initial_output": [[0, 0], [0, 0]]},
     ("plant.weights", "expected shape (2, 5), got (2, 4)")),
    ({"model": "paper", "weights": [[2, 1, 2, 2, 0], [2, 1, 2, 2, 1]], "initial_output": [[0, 0], [0, 0]]},
     ("plant.weights", "positive")),
    ({"model": "paper", "initial_output": [[0, True], [0, 0]]}, ("plant.initial_output", "got True (bool) at [0, 1]")),
    ({"model": "hou-jin-tv"}, ("plant.initial_output", "required key is missing")),
    ({"model": "hou-jin-tv", "A": I2, "initial_output": [[0], [0]]}, ("plant.A", "unknown key in [plant]",
                                                                      "'x0'", "'initial_output'")),
    ({"model": "hou-jin-tv", "x0": [[0, 1], [1, 0]], "initial_output": [[0], [1]]},
     ("plant.initial_output", "not allowed", "plant.x0")),
    ({"model": "hou-jin-tv", "initial_output": [[0, 1], [1, 0]]},
     ("plant.initial_output", "expected shape (2, 1), got (2, 2)")),
    ({"model": "hou-jin-tv", "x0": [[0, 1]]}, ("plant.x0", "1 agents")),
    ([1, 2], ("plant", "expected a table")),
])
def test_from_toml_errors(table, fragments):
    with pytest.raises(ScenarioError) as e:
        plant_from_toml(table, 2)
    for f in fragments:
        assert f in str(e.value), (f, str(e.value))


def test_from_toml_key_prefix():
    with pytest.raises(ScenarioError, match=r"^agents\.plant\.B: "):
        plant_from_toml({"model": "linear", "A": I2, "B": [[1.0]], "C": C2}, 2, key="agents.plant")


def test_one_row_of_weights_and_initial_output_for_every_agent(tmp_path):
    """A large generated graph needs no N-row tables: one row of weights and one y(0) apply to every agent."""
    import rmfac

    text = """steps = 20
[graph]
generator = "ring_lattice"
agents = 50
k = 2
[leader]
starts = [0]
values = [[1.0, 0.5]]
[plant]
model = "paper"
weights = [2, 1.1, 2, 2, 1.05]
initial_output = [0.3, -0.2]
"""
    f = tmp_path / "ring.toml"
    f.write_text(text)
    sc = rmfac.load_scenario(f)
    np.testing.assert_array_equal(sc.plant.weights, np.tile([2, 1.1, 2, 2, 1.05], (50, 1)))
    np.testing.assert_array_equal(sc.initial_output, np.tile([0.3, -0.2], (50, 1)))
    f.write_text(text.replace("initial_output = [0.3, -0.2]", "initial_output = [0.3, -0.2, 1.0]"))
    msg = r"plant.initial_output: expected shape \(50, 2\), got \(3,\) \(or one row of 2"
    with pytest.raises(rmfac.ScenarioError, match=msg):
        rmfac.load_scenario(f)
