"""The MFAC family (docs/family.rst): the output estimator and the PFDL/FFDL forms, through
the TOML path, the CLI, the python-control block and the kernel; and the Controller's validation.

Expected values come from the spec's published known-answer numbers or from hand arithmetic written
out in the comments, never from running rmfac."""
import os
import shutil
import subprocess
import sys

import control as ct
import numpy as np
import pytest

import rmfac
from rmfac import kernel
from rmfac.model import gains as gains_mod
from rmfac.model.scenario import Controller, scenario_from_dict
from rmfac.sim.blocks import resilient_controller

# docs/family.rst, "Known-answer test" (MATLAB Data-Driven Control Toolbox golden values), k = 0..9
GOLD_U = [0.5, 0.87292817679558, 1.05400977731697, 1.03593864372082, 0.862695901712187,
          0.609762132880106, 0.357507272090357, 0.167053542338504, 0.0716596584194105, 0.0759990677871532]
GOLD_PHI = [1, 0.9, 0.916641097615714, 0.957620693722847, 0.951694585500083, 0.896721814156902,
            0.842064737850488, 0.821011216980452, 0.8279540435755, 0.839678865105638]
TOL = 1e-12

KAT_TOML = """\
steps = 10

[graph]
adjacency = [[0.0]]
pinning = [1.0]

[leader]
model = "constant"
offset = [1.0]

[plant]
model = "linear"
A = [[0.8]]
B = [[0.5]]
C = [[1.0]]
x0 = [[0.0]]

[controller]
scheme = "mfac"
estimator = "output"
form = "cfdl"
eta = 1.0
rho = 1.0
lambda = 1.0
mu = 1.0
eps1 = 1e-5
eps2 = 1e-5
phi0 = [[1.0]]
"""


def _kat_file(tmp_path):
    p = tmp_path / "kat.toml"
    p.write_text(KAT_TOML)
    return p


def _gold_y():
    """y(k+1) = 0.8 y(k) + 0.5 u(k), y(0) = 0, driven by the golden u."""
    y = [0.0]
    for u in GOLD_U:
        y.append(0.8 * y[-1] + 0.5 * u)
    return np.array(y)


def _check_gold(res):
    assert res.diverged_at is None
    np.testing.assert_allclose(res.u[:, 0, 0], GOLD_U, rtol=0, atol=TOL)
    np.testing.assert_allclose(res.phi_hat[:, 0, 0, 0], GOLD_PHI, rtol=0, atol=TOL)
    assert res.u.shape == (10, 1, 1) and res.phi_hat.shape == (10, 1, 1, 1)
    assert res.reset[:, 0].tolist() == [True] + [False] * 9          # k = 0: |H(-1)| = |du(-1)| = 0 < eps2
    np.testing.assert_allclose(res.y[:, 0, 0], _gold_y(), rtol=0, atol=TOL)
    np.testing.assert_allclose(res.xi[:, 0, 0], 1.0 - _gold_y()[:10], rtol=0, atol=TOL)


# ----------------------------------------------------------------------------- 1. known answer

@pytest.mark.parametrize("engine", ["batch", "control"])
def test_known_answer_through_toml(tmp_path, engine):
    sc = rmfac.load_scenario(_kat_file(tmp_path))
    c = sc.controller
    assert (c.scheme, c.estimator, c.form, c.Ly, c.Lu) == ("mfac", "output", "cfdl", 0, 1)
    _check_gold(rmfac.simulate(sc, engine=engine))


def _rmfac_exe():
    exe = shutil.which("rmfac")
    if exe is None:
        exe = os.path.join(os.path.dirname(sys.executable), "rmfac")
    return exe


def test_known_answer_through_cli(tmp_path):
    """`rmfac simulate FILE --out X.npz` (the default engine, batch; one subprocess: a few seconds)."""
    f = _kat_file(tmp_path)
    out = tmp_path / "kat.npz"
    exe = _rmfac_exe()
    cmd = [exe] if os.path.exists(exe) else [sys.executable, "-m", "rmfac.cli.commands"]
    proc = subprocess.run(cmd + ["simulate", str(f), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    res = rmfac.Result.load(out)
    _check_gold(res)
    assert res.meta["engine"] == "batch"
    ctl = res.meta["scenario"]["controller"]
    assert ctl["estimator"] == "output" and ctl["form"] == "cfdl" and ctl["phi0"] == [[1.0]]


def test_known_answer_through_python_control_block():
    ctrl = resilient_controller(1, 1, rmfac.Controller(scheme="mfac", estimator="output", phi0=[[1.0]]),
                                params={"eta": 1, "rho": 1, "lambda": 1, "mu": 1}, name="ctrl")
    assert ctrl.input_labels == ["chi[0]", "y[0]"]
    plant = ct.ss([[0.8]], [[0.5]], [[1.0]], [[0.0]], dt=True, inputs=["u"], outputs=["y"], states=["x"],
                  name="plant")
    err = ct.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[1.0, -1.0]], dt=True,
                inputs=["r", "y"], outputs=["chi"], name="err")   # chi = r - y = 1 - y
    loop = ct.interconnect(
        [plant, err, ctrl],
        connections=[["plant.u", "ctrl.u[0]"], ["err.y", "plant.y"], ["ctrl.chi[0]", "err.chi"],
                     ["ctrl.y[0]", "plant.y"]],
        inplist=["err.r"], inputs=["r"],
        outlist=["plant.y", "ctrl.u[0]", "ctrl.phi[0]", "ctrl.reset"], outputs=["y", "u", "phi", "reset"],
        dt=True)
    T = 10
    x0 = np.concatenate([[0.0], np.asarray(ctrl.x0, dtype=float)])
    resp = ct.input_output_response(loop, np.arange(T), np.ones((1, T)), X0=x0)
    Y = np.asarray(resp.outputs)
    np.testing.assert_allclose(Y[1], GOLD_U, rtol=0, atol=TOL)
    np.testing.assert_allclose(Y[2], GOLD_PHI, rtol=0, atol=TOL)
    np.testing.assert_allclose(Y[0], _gold_y()[:T], rtol=0, atol=TOL)
    assert (Y[3] != 0).tolist() == [True] + [False] * 9


# ----------------------------------------------------------------------------- 2. PFDL / FFDL by hand

def _run_kernel(gains, chis, ys, u_init=0.0):
    state = kernel.initial_state(gains, u_init=np.array([u_init]))
    outs = []
    for chi, y in zip(chis, ys):
        state, out = kernel.controller_step(state, np.array([chi]), gains, scheme="mfac", y=np.array([y]))
        outs.append(out)
    return outs


def test_pfdl_siso_by_hand():
    """PFDL, Ly = 0, Lu = 2: H(k) = [du(k), du(k-1)], Phi = [Phi_1, Phi_2], P = Phi_1.
    rho = lambda = mu = 1, eta = (eta_1, eta_2) = (1, 0.5), Phi0 = [1, 0.5], u(-1) = 0.
    The measured sequence is chosen: y = 0, 0.4, 0.7 and chi = 1, 0.6, 0.3."""
    g = kernel.Gains(eta=np.array([1.0, 0.5]), rho=1.0, lam=1.0, mu=1.0, l=np.zeros(8),
                     phi0=np.array([[1.0, 0.5]]), estimator="output", Ly=0, Lu=2)
    o = _run_kernel(g, chis=[1.0, 0.6, 0.3], ys=[0.0, 0.4, 0.7])
    # k = 0: H(-1) = [0, 0] -> Phi unchanged by the estimator, reset (|H(-1)| = 0 < eps2) -> Phi = [1, 0.5]
    #   w = eta_1 xi - eta_2 Phi_2 du(-1) = 1 * 1 - 0.5 * 0.5 * 0 = 1; u(0) = 0 + 1 * 1 / (1 + 1) = 0.5
    assert bool(o[0].reset)
    np.testing.assert_allclose(o[0].phi, [[1.0, 0.5]], rtol=0, atol=TOL)
    np.testing.assert_allclose(o[0].u, [0.5], rtol=0, atol=TOL)
    # k = 1: H(0) = [du(0), du(-1)] = [0.5, 0]; |H|^2 = 0.25; s = dy(1) = 0.4 - 0 = 0.4
    #   Phi H = 1 * 0.5 + 0.5 * 0 = 0.5; residual = 0.4 - 0.5 = -0.1
    #   Phi_1 = 1 + (-0.1) * 0.5 / 1.25 = 0.96; Phi_2 = 0.5 + (-0.1) * 0 / 1.25 = 0.5; no reset
    #   w = 1 * 0.6 - 0.5 * 0.5 * du(0) = 0.6 - 0.125 = 0.475
    #   u(1) = 0.5 + 0.96 * 0.475 / (1 + 0.96^2) = 0.5 + 0.456 / 1.9216 = 0.5 + 285 / 1201
    assert not bool(o[1].reset)
    np.testing.assert_allclose(o[1].phi, [[0.96, 0.5]], rtol=0, atol=TOL)
    a = 285 / 1201                                            # du(1)
    np.testing.assert_allclose(o[1].u, [0.5 + a], rtol=0, atol=TOL)
    # k = 2: H(1) = [du(1), du(0)] = [a, 0.5]; s = dy(2) = 0.7 - 0.4 = 0.3
    #   residual = 0.3 - (0.96 a + 0.5 * 0.5); den = 1 + a^2 + 0.25
    #   Phi_1 = 0.96 + residual * a / den, Phi_2 = 0.5 + residual * 0.5 / den
    #   w = 1 * 0.3 - 0.5 * Phi_2 * du(1); u(2) = u(1) + Phi_1 w / (1 + Phi_1^2)
    den = 1.0 + a * a + 0.25
    res2 = 0.3 - (0.96 * a + 0.25)
    p1, p2 = 0.96 + res2 * a / den, 0.5 + res2 * 0.5 / den
    w = 0.3 - 0.5 * p2 * a
    assert not bool(o[2].reset)
    np.testing.assert_allclose(o[2].phi, [[p1, p2]], rtol=0, atol=TOL)
    np.testing.assert_allclose(o[2].u, [0.5 + a + p1 * w / (1 + p1 * p1)], rtol=0, atol=TOL)


def test_ffdl_siso_by_hand():
    """FFDL, Ly = 1, Lu = 1: H(k) = [dy(k), du(k)], Phi = [Phi_1 (on dy), Phi_2 (on du)], P = Phi_2.
    u(k) = u(k-1) + P [eta_2 xi(k) - eta_1 Phi_1 dy(k)] / (mu + P^2).
    rho = lambda = mu = 1, eta = (0.5, 1), Phi0 = [0.2, 1], u(-1) = 0; y = 0, 0.4, 0.7; chi = 1, 0.6, 0.3."""
    g = kernel.Gains(eta=np.array([0.5, 1.0]), rho=1.0, lam=1.0, mu=1.0, l=np.zeros(8),
                     phi0=np.array([[0.2, 1.0]]), estimator="output", Ly=1, Lu=1)
    o = _run_kernel(g, chis=[1.0, 0.6, 0.3], ys=[0.0, 0.4, 0.7])
    # k = 0: y(-1) = y(0) so dy(0) = 0; H(-1) = [dy(-1), du(-1)] = [0, 0] -> reset, Phi = [0.2, 1]
    #   w = 1 * 1 - 0.5 * 0.2 * dy(0) = 1; u(0) = 0 + 1 * 1 / 2 = 0.5
    assert bool(o[0].reset)
    np.testing.assert_allclose(o[0].phi, [[0.2, 1.0]], rtol=0, atol=TOL)
    np.testing.assert_allclose(o[0].u, [0.5], rtol=0, atol=TOL)
    # k = 1: H(0) = [dy(0), du(0)] = [0, 0.5]; s = dy(1) = 0.4; Phi H = 0.5; residual = -0.1; den = 1.25
    #   Phi_1 = 0.2 + 0 = 0.2; Phi_2 = 1 - 0.1 * 0.5 / 1.25 = 0.96; no reset
    #   w = 1 * 0.6 - 0.5 * 0.2 * dy(1) = 0.6 - 0.04 = 0.56
    #   u(1) = 0.5 + 0.96 * 0.56 / 1.9216 = 0.5 + 0.5376 / 1.9216 = 0.5 + 336 / 1201
    assert not bool(o[1].reset)
    np.testing.assert_allclose(o[1].phi, [[0.2, 0.96]], rtol=0, atol=TOL)
    b = 336 / 1201                                            # du(1)
    np.testing.assert_allclose(o[1].u, [0.5 + b], rtol=0, atol=TOL)
    # k = 2: H(1) = [dy(1), du(1)] = [0.4, b]; s = dy(2) = 0.3; Phi H = 0.2 * 0.4 + 0.96 b
    #   den = 1 + 0.16 + b^2; Phi_1 = 0.2 + r * 0.4 / den, Phi_2 = 0.96 + r * b / den (r = residual)
    #   w = 1 * 0.3 - 0.5 * Phi_1 * dy(2) = 0.3 - 0.15 Phi_1; u(2) = u(1) + Phi_2 w / (1 + Phi_2^2)
    den = 1.0 + 0.16 + b * b
    r2 = 0.3 - (0.08 + 0.96 * b)
    p1, p2 = 0.2 + r2 * 0.4 / den, 0.96 + r2 * b / den
    w = 0.3 - 0.5 * p1 * 0.3
    assert not bool(o[2].reset)
    np.testing.assert_allclose(o[2].phi, [[p1, p2]], rtol=0, atol=TOL)
    np.testing.assert_allclose(o[2].u, [0.5 + b + p2 * w / (1 + p2 * p2)], rtol=0, atol=TOL)


def test_output_estimator_sign_reset_on_the_du_block_only():
    """FFDL (Ly = Lu = 1): a sign change of Phi_1 (the dy block) is no reset, one of Phi_2 (the du block) is.
    Phi0 = [0.5, 1], eta = 1 (a number: eta_1 = eta_2 = 1), rho = lambda = mu = 1, u(-1) = 0."""
    g = kernel.Gains(eta=1.0, rho=1.0, lam=1.0, mu=1.0, l=np.zeros(8), phi0=np.array([[0.5, 1.0]]),
                     estimator="output", Ly=1, Lu=1)
    # k = 0: y = 0, chi = 1: reset (|H(-1)| = 0); w = 1 - 0.5 * dy(0) = 1; u(0) = 1 / 2 = 0.5
    # k = 1: y = 0.5, chi = 0.5: H(0) = [0, 0.5], s = 0.5 = Phi H -> Phi = [0.5, 1] unchanged, no reset
    #   w = 0.5 - 0.5 * dy(1) = 0.25; u(1) = 0.5 + 0.25 / 2 = 0.625, du(1) = 0.125
    # k = 2: y = -1.125, chi = 0: H(1) = [0.5, 0.125], |H|^2 = 0.265625, den = 81/64
    #   s = -1.625, Phi H = 0.375, residual = -2
    #   Phi_1 = 0.5 - 2 * 0.5 * 64/81 = -47/162 < 0 (opposite to Phi0's 0.5, but the dy block): no reset
    #   Phi_2 = 1 - 2 * 0.125 * 64/81 = 65/81
    #   w = 0 - Phi_1 dy(2) = -(-47/162)(-1.625); u(2) = 0.625 + Phi_2 w / (1 + Phi_2^2)
    #   (du(2) = 65/81 * (-0.4715...) / 1.644... = -0.2301... < 0)
    # k = 3: y = 20, chi = 0: H(2) = [-1.625, du(2)], den = 1 + 1.625^2 + du(2)^2 = 3.694...;
    #   s = 21.125, Phi H = 0.2868..., residual = 20.838...; Phi_2 = 0.8025 + 20.838 (-0.2301) / 3.694 < 0: reset
    o = _run_kernel(g, chis=[1.0, 0.5, 0.0, 0.0], ys=[0.0, 0.5, -1.125, 20.0])
    assert [bool(x.reset) for x in o] == [True, False, False, True]
    np.testing.assert_allclose([o[0].u[0], o[1].u[0]], [0.5, 0.625], rtol=0, atol=TOL)
    np.testing.assert_allclose(o[1].phi, [[0.5, 1.0]], rtol=0, atol=TOL)
    p1, p2 = -47 / 162, 65 / 81
    np.testing.assert_allclose(o[2].phi, [[p1, p2]], rtol=0, atol=TOL)
    du2 = p2 * (-p1 * -1.625) / (1 + p2 * p2)
    np.testing.assert_allclose(o[2].u, [0.625 + du2], rtol=0, atol=TOL)
    den = 1.0 + 1.625 ** 2 + du2 * du2
    resid = 21.125 - (p1 * -1.625 + p2 * du2)
    assert p2 + resid * du2 / den < 0                  # the du block flips sign ...
    np.testing.assert_allclose(o[3].phi, [[0.5, 1.0]], rtol=0, atol=TOL)   # ... so Phi = Phi0
    # the law then uses Phi0: w = 0 - 0.5 * dy(3) = -0.5 * 21.125; u(3) = u(2) + 1 * w / (1 + 1)
    np.testing.assert_allclose(o[3].u, [0.625 + du2 - 0.5 * 21.125 / 2], rtol=0, atol=TOL)


# ----------------------------------------------------------------------------- 3. Controller validation

def _validated(n=1, m=1, N=1, **kw):
    c = Controller(**kw)
    c.validate(N, n, m)
    return c


def test_lambda_keyword():
    c = _validated(**{"lambda": 2.0})
    assert c.lam == 2.0
    with pytest.raises(TypeError, match="lambda or lam"):
        Controller(lam=1.0, **{"lambda": 2.0})
    with pytest.raises(TypeError, match="'gamma'"):
        Controller(gamma=1.0)


@pytest.mark.parametrize("kw, words", [
    ({"scheme": "resilient", "estimator": "output"}, ["resilient", "output"]),
    ({"scheme": "resilient", "estimator": "output", "form": "pfdl", "Lu": 2}, ["resilient", "output", "pfdl"]),
    ({"scheme": "resilient", "form": "pfdl", "Lu": 2}, ["pfdl", "neighborhood"]),
    ({"scheme": "mfac", "estimator": "neighborhood", "form": "pfdl", "Lu": 2}, ["pfdl", "neighborhood"]),
    ({"scheme": "mfac", "estimator": "neighborhood", "form": "ffdl", "Ly": 1}, ["ffdl", "neighborhood"]),
    ({"scheme": "mfac", "estimator": "output", "form": "cfdl", "Lu": 2}, ["cfdl", "controller.Lu"]),
    ({"scheme": "mfac", "estimator": "output", "form": "cfdl", "Ly": 1}, ["cfdl", "controller.Ly"]),
    ({"scheme": "mfac", "estimator": "output", "form": "ffdl", "Ly": 0}, ["ffdl", "controller.Ly"]),
    ({"scheme": "mfac", "estimator": "output", "form": "pfdl", "Ly": 1}, ["pfdl", "controller.Ly"]),
])
def test_refused_combinations(kw, words):
    with pytest.raises(rmfac.ScenarioError) as e:
        _validated(**kw)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_eta_length_and_phi0_shape():
    with pytest.raises(rmfac.ScenarioError, match=r"controller\.eta.*3"):
        _validated(scheme="mfac", estimator="output", form="pfdl", Lu=3, eta=[0.5, 0.5])
    c = _validated(scheme="mfac", estimator="output", form="pfdl", Lu=3, eta=[0.5, 0.4, 0.3])
    np.testing.assert_array_equal(c.eta_vector(), [0.5, 0.4, 0.3])
    c = _validated(scheme="mfac", estimator="output", form="pfdl", Lu=3, eta=0.2)   # a number: every eta_j
    np.testing.assert_array_equal(c.eta_vector(), [0.2, 0.2, 0.2])
    with pytest.raises(rmfac.ScenarioError, match=r"controller\.eta\[1\]"):
        _validated(scheme="mfac", estimator="output", form="pfdl", Lu=3, eta=[0.5, 0.0, 0.3])
    # n = 2, m = 2, FFDL Ly = 1, Lu = 2: phi0 is 2 x (2 * 1 + 2 * 2) = 2 x 6
    with pytest.raises(rmfac.ScenarioError, match=r"controller\.phi0: expected shape \(2, 6\)"):
        _validated(n=2, m=2, scheme="mfac", estimator="output", form="ffdl", Ly=1, Lu=2, phi0=np.eye(2))
    with pytest.raises(rmfac.ScenarioError, match=r"controller\.phi0: expected shape \(2, 2\)"):
        _validated(n=2, m=2, phi0=np.ones((2, 3)))


def test_default_phi0():
    c = _validated(n=2, m=2, scheme="mfac", estimator="output", form="ffdl", Ly=1, Lu=2)
    expect = np.zeros((2, 6))
    expect[:, 2:4] = np.eye(2)                     # the Ly+1 block: columns n Ly .. n Ly + m - 1 = 2..3
    np.testing.assert_array_equal(c.phi0, expect)
    c = _validated(n=2, m=2, scheme="mfac", estimator="output", form="pfdl", Lu=3)
    expect = np.zeros((2, 6))
    expect[:, 0:2] = np.eye(2)
    np.testing.assert_array_equal(c.phi0, expect)
    np.testing.assert_array_equal(_validated(n=2, m=2).phi0, -np.eye(2))
    np.testing.assert_array_equal(_validated(n=2, m=2, scheme="mfac", estimator="output").phi0, np.eye(2))


def _lin_dict(controller=None, steps=5):
    d = {"steps": steps, "graph": {"adjacency": [[0.0]], "pinning": [1.0]},
         "leader": {"model": "constant", "offset": [1.0]},
         "plant": {"model": "linear", "A": [[0.8]], "B": [[0.5]], "C": [[1.0]], "x0": [[0.0]]}}
    if controller is not None:
        d["controller"] = controller
    return d


def test_controller_table_with_only_scheme(tmp_path):
    p = tmp_path / "only_scheme.toml"
    p.write_text(KAT_TOML.split("[controller]")[0] + '[controller]\nscheme = "mfac"\n')
    sc = rmfac.load_scenario(p)
    c = sc.controller
    assert (c.scheme, c.estimator, c.form, c.Ly, c.Lu, c.matrix_norm) == ("mfac", "neighborhood", "cfdl", 0, 1, "2")
    for name in gains_mod.SCALAR:
        g = gains_mod.GAINS[name]
        assert getattr(c, g.field) == g.default, name
    assert (c.eta, c.rho, c.lam, c.mu, c.eps1, c.eps2) == (0.1, 0.1, 1.0, 1.0, 1e-5, 1e-5)
    np.testing.assert_array_equal(c.phi0, [[-1.0]])
    np.testing.assert_array_equal(c.u_init, [[0.0]])
    assert rmfac.simulate(sc, engine="batch").diverged_at is None


def test_no_controller_table_is_resilient_with_paper_l(tmp_path):
    p = tmp_path / "no_controller.toml"
    p.write_text(KAT_TOML.split("[controller]")[0])
    c = rmfac.load_scenario(p).controller
    assert c.scheme == "resilient" and (c.estimator, c.form) == ("neighborhood", "cfdl")
    np.testing.assert_array_equal(c.l, gains_mod.PAPER_L)
    assert gains_mod.PAPER_L == (0.53, 0.53, 1.90, 0.26, 0.07, 1.35, 0.50, 0.25)
    np.testing.assert_array_equal(c.phi0, [[-1.0]])


@pytest.mark.parametrize("key, value", [
    ("l", [0.5, 0.5, 1.9, 0.2, 0.1, 1.3, 0.5, True]),
    ("l", [0.5, 0.5, 1.9, 0.2, 0.1, 1.3, 0.5, "0.2"]),
    ("l", [0.5, 0.5, 1.9, 0.2, 0.1, 1.3, 0.5, "abc"]),
    ("phi0", [[True]]),
    ("phi0", [["-1"]]),
    ("phi0", [["minus one"]]),
    ("u_init", [[False]]),
    ("u_init", [["0"]]),
])
def test_non_numbers_refused(key, value):
    with pytest.raises(rmfac.ScenarioError, match=rf"controller\.{key}: expected (an array of )?numbers"):
        scenario_from_dict(_lin_dict({"scheme": "resilient", key: value}))


# ----------------------------------------------------------------------------- 5. PFDL / FFDL result shapes

def _mimo_dict(controller, steps=6):
    """Two agents, n = m = 2, a linear plant, the first pinned to a constant leader."""
    return {"steps": steps, "graph": {"adjacency": [[0.0, 0.0], [1.0, 0.0]], "pinning": [1.0, 0.0]},
            "leader": {"model": "constant", "offset": [1.0, -0.5]},
            "plant": {"model": "linear", "A": [[0.5, 0.1], [0.0, 0.6]], "B": [[0.5, 0.0], [0.1, 0.4]],
                      "C": [[1.0, 0.0], [0.0, 1.0]], "x0": [[0.0, 0.0], [0.2, 0.1]]},
            "controller": controller}


@pytest.mark.parametrize("form, Ly, Lu", [("pfdl", 0, 3), ("ffdl", 2, 1), ("ffdl", 1, 2), ("cfdl", 0, 1)])
def test_result_shapes(tmp_path, form, Ly, Lu):
    ctl = {"scheme": "mfac", "estimator": "output", "form": form, "Ly": Ly, "Lu": Lu, "eta": 0.2, "rho": 0.5}
    sc = scenario_from_dict(_mimo_dict(ctl))
    T, N, n, m = 6, 2, 2, 2
    L = n * Ly + m * Lu
    results = {}
    for engine in ("batch", "control"):
        res = rmfac.simulate(sc, engine=engine)
        assert res.diverged_at is None
        assert res.phi_hat.shape == (T, N, n, L), engine
        assert res.u.shape == (T, N, m) and res.y.shape == (T + 1, N, n)
        path = tmp_path / f"{engine}.npz"
        res.save(path)
        back = rmfac.Result.load(path)
        assert back.phi_hat.shape == (T, N, n, L)
        np.testing.assert_array_equal(back.phi_hat, res.phi_hat)
        results[engine] = res
        # step 0 resets every agent to Phi0 (|H(-1)| = 0): +I in the Ly+1 block, 0 elsewhere
        expect = np.zeros((n, L))
        expect[:, n * Ly:n * Ly + m] = np.eye(2)
        for i in range(N):
            np.testing.assert_array_equal(res.phi_hat[0, i], expect)
    np.testing.assert_allclose(results["batch"].phi_hat, results["control"].phi_hat, rtol=0, atol=1e-12)
    np.testing.assert_allclose(results["batch"].u, results["control"].u, rtol=0, atol=1e-12)


# 4. (scheme "resilient" CFDL neighbourhood against tests/reference.py for the paper's leader-follower
# scenario with the batch engine) is already tests/test_reference.py::test_batch_engine_matches_reference.
