"""The plain MFAC-family reference (tests/reference_family.py) against the known answer and hand
computations of docs/family.rst, and rmfac against the reference."""
import dataclasses
import math
import warnings

import numpy as np
import pytest
from helpers import random_graph
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference_family import run_family

try:            # the reference tests run even while rmfac does not import; the engine tests then skip
    import rmfac
except ImportError as exc:  # pragma: no cover
    rmfac, RMFAC_ERROR = None, f"rmfac does not import: {exc}"
else:
    RMFAC_ERROR = None

# docs/family.rst, "Known-answer test" (MATLAB Data-Driven Control Toolbox golden values)
KA_U = [0.5, 0.87292817679558, 1.05400977731697, 1.03593864372082, 0.862695901712187,
        0.609762132880106, 0.357507272090357, 0.167053542338504, 0.0716596584194105, 0.0759990677871532]
KA_PHI = [1, 0.9, 0.916641097615714, 0.957620693722847, 0.951694585500083, 0.896721814156902,
          0.842064737850488, 0.821011216980452, 0.8279540435755, 0.839678865105638]


def _siso(steps, *, form, Ly, Lu, eta, phi0, rho=1.0, lam=1.0, mu=1.0, y_init=0.0, u_init=0.0, r=1.0,
          estimator="output", scheme="mfac", eps1=1e-5, eps2=1e-5, plant=lambda y, u: 0.8 * y + 0.5 * u):
    """One agent pinned (g = 1) to a constant leader r, no neighbours, no attacks."""
    return run_family(steps=steps, adjacency=[[0.0]], pinning=[1.0], y0=np.full((steps, 1), r),
                      plant_step=lambda k, i, y, u: plant(y, u), y_init=[[y_init]],
                      dos_flags=np.ones((steps, 1, 1)), scheme=scheme, estimator=estimator, form=form, Ly=Ly,
                      Lu=Lu, eta=eta, rho=rho, lam=lam, mu=mu, phi0=phi0, eps1=eps1, eps2=eps2,
                      u_init=[[u_init]])


# ----------------------------------------------------------------------------- the reference itself

@pytest.mark.parametrize("scheme", ["mfac", "dos-compensation"])
def test_reference_known_answer(scheme):
    r = _siso(10, form="cfdl", Ly=0, Lu=1, eta=[1.0], phi0=[[1.0]], scheme=scheme)
    assert r["diverged_at"] is None
    np.testing.assert_allclose(r["u"][:, 0, 0], KA_U, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["phi_hat"][:, 0, 0, 0], KA_PHI, rtol=0, atol=1e-12)
    assert r["reset"][:, 0].tolist() == [True] + [False] * 9     # k = 0: |H(-1)| = 0
    y = [0.0]
    for u in KA_U:
        y.append(0.8 * y[-1] + 0.5 * u)
    np.testing.assert_allclose(r["y"][:, 0, 0], y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["xi"][:, 0, 0], 1 - np.array(y[:10]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["chi"], r["xi"], rtol=0, atol=0)


def test_reference_pfdl_by_hand():
    """PFDL, Lu = 2, SISO, plant y+ = 0.8 y + 0.5 u, y(0) = 0, r = 1, u(-1) = 0.1,
    rho = 0.5, lambda = mu = 1, eta = (0.6, 0.4), Phi0 = [1, 0.2]."""
    r = _siso(3, form="pfdl", Ly=0, Lu=2, eta=[0.6, 0.4], phi0=[[1.0, 0.2]], rho=0.5, u_init=0.1)
    # k = 0: xi = 1 - 0 = 1; H(-1) = [du(-1), du(-2)] = [0, 0] -> reset, Phi = [1, 0.2], P = 1
    #   u(0) = 0.1 + 1 * (0.6 * 1 - 0.4 * 0.2 * du(-1)=0) / (1 + 1) = 0.1 + 0.3 = 0.4, du(0) = 0.3
    u0 = 0.4
    y1 = 0.8 * 0.0 + 0.5 * u0                                          # 0.2
    # k = 1: xi = 1 - 0.2 = 0.8; dy(1) = 0.2; H(0) = [du(0), du(-1)] = [0.3, 0], |H|^2 = 0.09
    #   Phi H = 1 * 0.3 + 0.2 * 0 = 0.3; Phi(1) = [1, 0.2] + 0.5 (0.2 - 0.3) [0.3, 0] / 1.09
    p1 = (1 + 0.5 * (0.2 - 0.3) * 0.3 / 1.09, 0.2)
    #   u(1) = 0.4 + p1[0] (0.6 * 0.8 - 0.4 * p1[1] * du(0)) / (1 + p1[0]^2)
    u1 = 0.4 + p1[0] * (0.6 * 0.8 - 0.4 * 0.2 * 0.3) / (1 + p1[0] ** 2)
    y2 = 0.8 * y1 + 0.5 * u1
    # k = 2: xi = 1 - y2; dy(2) = y2 - y1; H(1) = [du(1), du(0)] = [u1 - 0.4, 0.3]
    h = (u1 - 0.4, 0.3)
    e = (y2 - y1) - (p1[0] * h[0] + p1[1] * h[1])
    den = 1 + h[0] ** 2 + h[1] ** 2
    p2 = (p1[0] + 0.5 * e * h[0] / den, p1[1] + 0.5 * e * h[1] / den)
    u2 = u1 + p2[0] * (0.6 * (1 - y2) - 0.4 * p2[1] * (u1 - 0.4)) / (1 + p2[0] ** 2)
    np.testing.assert_allclose(r["u"][:, 0, 0], [u0, u1, u2], rtol=0, atol=1e-14)
    np.testing.assert_allclose(r["phi_hat"][:, 0, 0], [[1.0, 0.2], p1, p2], rtol=0, atol=1e-14)
    np.testing.assert_allclose(r["y"][:, 0, 0], [0.0, y1, y2, 0.8 * y2 + 0.5 * u2], rtol=0, atol=1e-14)
    assert r["reset"][:, 0].tolist() == [True, False, False]


def test_reference_ffdl_by_hand():
    """FFDL, Ly = Lu = 1, SISO, plant y+ = 0.8 y + 0.5 u, y(0) = 0.5, r = 1, u(-1) = 0.1,
    rho = 0.5, lambda = mu = 1, eta = (0.3, 0.7), Phi0 = [0.1, 1] (Phi_1 on dy, Phi_2 on du)."""
    r = _siso(3, form="ffdl", Ly=1, Lu=1, eta=[0.3, 0.7], phi0=[[0.1, 1.0]], rho=0.5, y_init=0.5, u_init=0.1)
    # k = 0: xi = 0.5; dy(0) = 0; H(-1) = [dy(-1), du(-1)] = [0, 0] -> reset, Phi = [0.1, 1], P = Phi_2 = 1
    #   u(0) = 0.1 + 1 * (0.7 * 0.5 - 0.3 * 0.1 * dy(0)=0) / (1 + 1) = 0.1 + 0.175 = 0.275
    u0 = 0.275
    y1 = 0.8 * 0.5 + 0.5 * u0                                          # 0.5375
    # k = 1: xi = 0.4625; dy(1) = 0.0375; H(0) = [dy(0), du(0)] = [0, 0.175]
    #   Phi H = 0.175; Phi(1) = [0.1, 1] + 0.5 (0.0375 - 0.175) [0, 0.175] / (1 + 0.030625)
    p1 = (0.1, 1 + 0.5 * (0.0375 - 0.175) * 0.175 / 1.030625)
    #   u(1) = 0.275 + p1[1] (0.7 * 0.4625 - 0.3 * 0.1 * 0.0375) / (1 + p1[1]^2)
    u1 = 0.275 + p1[1] * (0.7 * 0.4625 - 0.3 * 0.1 * 0.0375) / (1 + p1[1] ** 2)
    y2 = 0.8 * y1 + 0.5 * u1
    # k = 2: xi = 1 - y2; dy(2) = y2 - y1; H(1) = [dy(1), du(1)] = [0.0375, u1 - 0.275]
    h = (0.0375, u1 - 0.275)
    e = (y2 - y1) - (p1[0] * h[0] + p1[1] * h[1])
    den = 1 + h[0] ** 2 + h[1] ** 2
    p2 = (p1[0] + 0.5 * e * h[0] / den, p1[1] + 0.5 * e * h[1] / den)
    u2 = u1 + p2[1] * (0.7 * (1 - y2) - 0.3 * p2[0] * (y2 - y1)) / (1 + p2[1] ** 2)
    np.testing.assert_allclose(r["y"][:3, 0, 0], [0.5, y1, y2], rtol=0, atol=1e-14)
    np.testing.assert_allclose(r["u"][:, 0, 0], [u0, u1, u2], rtol=0, atol=1e-14)
    np.testing.assert_allclose(r["phi_hat"][:, 0, 0], [[0.1, 1.0], p1, p2], rtol=0, atol=1e-14)


def test_reference_constant_reference_cfdl_schemes_agree():
    """docs/family.rst: with a constant reference the two CFDL estimators give the same numbers
    (phi0 sign flipped)."""
    plant = lambda y, u: 0.6 * y + 0.3 * np.tanh(y) + 0.7 * u  # noqa: E731
    a = _siso(60, form="cfdl", Ly=0, Lu=1, eta=[0.5], phi0=[[0.8]], rho=0.3, plant=plant, y_init=0.3, r=2.0)
    b = _siso(60, form="cfdl", Ly=0, Lu=1, eta=[0.5], phi0=[[-0.8]], rho=0.3, plant=plant, y_init=0.3, r=2.0,
              estimator="neighborhood")
    np.testing.assert_allclose(a["u"], b["u"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["y"], b["y"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["phi_hat"], -b["phi_hat"], rtol=0, atol=1e-12)
    assert abs(a["y"][-1, 0, 0] - 2.0) < 1e-3


def test_reference_pfdl_lu1_is_cfdl():
    kw = dict(eta=[0.4], phi0=[[0.9]], rho=0.6, y_init=-0.2, u_init=0.3, r=0.7)
    a, b = _siso(30, form="cfdl", Ly=0, Lu=1, **kw), _siso(30, form="pfdl", Ly=0, Lu=1, **kw)
    for key in ("y", "u", "phi_hat", "reset"):
        np.testing.assert_array_equal(a[key], b[key])


def test_reference_resets_fire():
    """eps2 = 1e-2: once the loop settles, |H(k-1)| < eps2 resets Phi to Phi0; a plant whose gain has
    the opposite sign of Phi0 (eps1 = eps2 = 0) resets through the sign test alone."""
    r = _siso(60, form="pfdl", Ly=0, Lu=2, eta=[0.5, 0.2], phi0=[[1.0, 0.3]], rho=0.5, eps2=1e-2)
    k = np.flatnonzero(r["reset"][:, 0])
    assert k[0] == 0 and len(k) > 3
    for kk in k:
        np.testing.assert_array_equal(r["phi_hat"][kk, 0], [[1.0, 0.3]])
        # the reset tested H(k-1) = [du(k-1), du(k-2)]
        du = np.diff(np.concatenate([[0.0, 0.0], r["u"][:, 0, 0]]))
        assert np.hypot(du[kk], du[kk - 1] if kk else 0.0) < 1e-2
    # k = 0: no reset (eps2 = 0), Phi = 1, u(0) = 5 / 2 = 2.5, y(1) = -1.5;
    # k = 1: Phi = 1 + (-1.5 - 2.5) 2.5 / (1 + 6.25) = -0.379... < 0 -> reset to 1
    s = _siso(6, form="cfdl", Ly=0, Lu=1, eta=[1.0], phi0=[[1.0]], eps1=0.0, eps2=0.0, r=5.0,
              plant=lambda y, u: 0.5 * y - 0.6 * u)
    assert s["reset"][:, 0].tolist() == [False] + [True] * 5
    np.testing.assert_array_equal(s["phi_hat"][:, 0, 0, 0], 1.0)


def test_reference_rejects_bad_orders():
    for form, Ly, Lu, est in (("cfdl", 0, 2, "output"), ("pfdl", 1, 1, "output"), ("ffdl", 0, 2, "output"),
                              ("pfdl", 0, 2, "neighborhood")):
        with pytest.raises(ValueError):
            _siso(2, form=form, Ly=Ly, Lu=Lu, eta=[1.0] * (Ly + Lu), phi0=[[1.0] * (Ly + Lu)], estimator=est)


# ----------------------------------------------------------------------------- random cases

@st.composite
def family_cases(draw, estimators=("output", "output", "neighborhood")):
    """A random valid scenario as a plain dict (turned into run_family arguments and an rmfac.Scenario)."""
    N = draw(st.integers(1, 3))
    if N == 1:
        A, g = np.zeros((1, 1)), np.ones(1)
    else:
        A, g = random_graph(draw, N)
    n, m = draw(st.integers(1, 2)), draw(st.integers(1, 2))
    estimator = draw(st.sampled_from(estimators))
    form = "cfdl" if estimator == "neighborhood" else draw(st.sampled_from(["cfdl", "pfdl", "ffdl"]))
    Ly, Lu = {"cfdl": (0, 1), "pfdl": (0, draw(st.integers(1, 3))),
              "ffdl": (draw(st.integers(1, 2)), draw(st.integers(1, 2)))}[form]
    steps = draw(st.integers(40, 80))
    # entries >= 0, diagonally dominant: Phi0's sign assumption holds and the loop stays well conditioned
    B = np.array([[draw(st.floats(0.5, 1.0)) if p == q else draw(st.floats(0.0, 0.2)) for q in range(m)]
                  for p in range(n)])
    y0 = None
    if np.any(g > 0):
        amp, w, off = draw(st.floats(0.2, 1.5)), draw(st.floats(0.02, 0.3)), draw(st.floats(-1, 1))
        y0 = np.array([[off + amp * math.sin(w * k + q) for q in range(n)] for k in range(steps)])
    dos = []
    for _ in range(draw(st.integers(0, 2))):
        s = draw(st.integers(0, steps - 1))
        dos.append(([s, s + draw(st.integers(1, 12))], draw(st.sampled_from(["all", [0]])),
                    draw(st.sampled_from(["all", [n - 1]]))))
    sign = 1.0 if estimator == "output" else -1.0
    width = n * Ly + m * Lu
    if draw(st.booleans()):
        phi0, phi0_given = np.zeros((n, width)), None              # the default Phi0 of docs/family.rst
        phi0[:, n * Ly:n * Ly + m] = sign * np.eye(n, m)
    else:
        phi0 = np.zeros((n, width))
        phi0[:, n * Ly:n * Ly + m] = sign * draw(st.floats(0.5, 1.5)) * np.eye(n, m)
        for j in range(Ly):
            phi0[:, j * n:(j + 1) * n] = draw(st.sampled_from([0.0, 0.1, -0.1])) * np.eye(n)
        phi0_given = phi0
    # gains in a well-damped range: the comparison is to 1e-9, and an erratic loop amplifies rounding
    eta = [draw(st.floats(0.05, 0.8))] * (Ly + Lu)
    scalar_eta = draw(st.booleans())
    if not scalar_eta:
        eta = [draw(st.floats(0.05, 0.8)) for _ in range(Ly + Lu)]
    return dict(
        N=N, A=A, g=g, n=n, m=m, estimator=estimator, form=form, Ly=Ly, Lu=Lu, steps=steps, B=B, y0=y0, dos=dos,
        scheme=draw(st.sampled_from(["mfac", "dos-compensation"])), fdi=draw(st.booleans()),
        y_init=np.array([[draw(st.floats(-1.5, 1.5)) for _ in range(n)] for _ in range(N)]),
        u_init=np.array([[draw(st.floats(-0.5, 0.5)) for _ in range(m)] for _ in range(N)]),
        eta=eta, eta_arg=eta[0] if scalar_eta else eta, phi0=phi0, phi0_arg=phi0_given,
        rho=draw(st.floats(0.05, 1.0)), lam=draw(st.floats(0.2, 3.0)), mu=draw(st.floats(0.5, 3.0)),
        eps1=draw(st.sampled_from([0.0, 1e-5])), eps2=draw(st.sampled_from([0.0, 1e-5, 1e-2])),
        matrix_norm=draw(st.sampled_from(["2", "fro"])))


def _plant(B):
    return lambda y, u: 0.5 * y + 0.3 * np.tanh(y) + B @ u


def _fdi(k, y):
    return 0.05 * np.sin(y + 0.1 * k)


def _flags(c):
    """h_i(k) from the case's DoS blocks, by plain loops."""
    h = np.ones((c["steps"], c["N"], c["n"]))
    for (a, b), agents, comps in c["dos"]:
        for k in range(a, min(b, c["steps"])):
            for i in range(c["N"]) if agents == "all" else agents:
                for q in range(c["n"]) if comps == "all" else comps:
                    h[k, i, q] = 0.0
    return h


def _reference(c):
    f = _plant(c["B"])
    return run_family(steps=c["steps"], adjacency=c["A"], pinning=c["g"], y0=c["y0"],
                      plant_step=lambda k, i, y, u: f(y, u), y_init=c["y_init"], dos_flags=_flags(c),
                      fdi=(lambda k, i, y: _fdi(k, y)) if c["fdi"] else None, scheme=c["scheme"],
                      estimator=c["estimator"], form=c["form"], Ly=c["Ly"], Lu=c["Lu"], eta=c["eta"], rho=c["rho"],
                      lam=c["lam"], mu=c["mu"], phi0=c["phi0"], eps1=c["eps1"], eps2=c["eps2"],
                      matrix_norm=c["matrix_norm"], u_init=c["u_init"], hold_decay=c.get("hold_decay", 1.0),
                      du_limit=c.get("du_limit", math.inf))


def _scenario(c, legacy=False):
    """The case as an rmfac.Scenario. ``legacy``: today's API (the paper's CFDL neighbourhood estimator,
    leader as a piecewise-constant rmfac.Leader with one piece per step)."""
    kw = dict(scheme=c["scheme"], rho=c["rho"], lam=c["lam"], mu=c["mu"], phi0=c["phi0_arg"], eps1=c["eps1"],
              eps2=c["eps2"], matrix_norm=c["matrix_norm"], u_init=c["u_init"])
    kw.update({k: c[k] for k in ("hold_decay", "du_limit") if k in c})      # the remedies (tests/test_remedies.py)
    if legacy:
        assert c["estimator"] == "neighborhood"
        kw["eta"] = c["eta"][0]
        if HAS_FAMILY:
            kw.update(estimator="neighborhood", form="cfdl")
        leader = None if c["y0"] is None else rmfac.Leader(list(range(c["steps"])), c["y0"].tolist())
    else:
        kw.update(estimator=c["estimator"], form=c["form"], Ly=c["Ly"], Lu=c["Lu"], eta=c["eta_arg"])
        leader = c["y0"]
    dos = [rmfac.DosBlock([iv], agents=agents, components=comps) for iv, agents, comps in c["dos"]]
    return rmfac.Scenario(steps=c["steps"], graph=rmfac.Graph(c["A"], c["g"]),
                          plant=rmfac.FunctionPlant(_plant(c["B"]), n=c["n"], m=c["m"], n_agents=c["N"]),
                          initial_output=c["y_init"], controller=rmfac.Controller(**kw), leader=leader,
                          dos=dos, fdi=_fdi if c["fdi"] else None)


def _compare(ref, res, rtol=1e-9):
    """Every array both have, to rtol relative to the array's scale, over the steps before any divergence."""
    assert res.diverged_at == ref["diverged_at"]
    missing = {"y", "u", "chi", "phi_hat", "reset", "xi", "xi_measured"} - set(res.arrays)
    assert not missing, f"rmfac's result lacks {sorted(missing)}"
    for key, v in ref.items():
        if key == "diverged_at" or key not in res.arrays:
            continue
        got = np.asarray(res.arrays[key])
        assert got.shape[1:] == v.shape[1:], key
        got, v = got[:len(v)].astype(float), v.astype(float)
        if v.size == 0:
            continue
        scale = max(1.0, float(np.max(np.abs(v))))
        np.testing.assert_allclose(got, v, rtol=0, atol=rtol * scale, err_msg=key)


def _simulate(sc, engine):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)           # a diverging case is compared up to the step
        return rmfac.simulate(sc, engine=engine)


HAS_FAMILY = rmfac is not None and "estimator" in {f.name for f in dataclasses.fields(rmfac.Controller)}
needs_rmfac = pytest.mark.skipif(rmfac is None, reason=str(RMFAC_ERROR))
needs_family = pytest.mark.skipif(not HAS_FAMILY, reason=RMFAC_ERROR or "rmfac.Controller has no 'estimator' "
                                  "field yet (the MFAC family of docs/family.rst is not implemented)")
ENGINES = ("control", "batch")
HYP = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
# the python-control engine costs ~0.7 s a case (80 steps, 3 agents): fewer cases keep it at a few seconds
HYP_CONTROL = settings(HYP, max_examples=8)


@HYP
@given(family_cases())
def test_reference_random_cases_run(c):
    """The reference alone on the random cases: shapes, Phi0 after every reset, and the recorded
    estimate keeping the sign of Phi0's nonzero Ly+1 block entries."""
    r = _reference(c)
    T, N, n, m = c["steps"], c["N"], c["n"], c["m"]
    k = T if r["diverged_at"] is None else r["diverged_at"]
    assert r["u"].shape == (k, N, m) and r["phi_hat"].shape == (k, N, n, n * c["Ly"] + m * c["Lu"])
    assert r["y"].shape == ((T + 1) if r["diverged_at"] is None else k, N, n)
    for kk, i in np.argwhere(r["reset"]):
        np.testing.assert_array_equal(r["phi_hat"][kk, i], c["phi0"])
    P = r["phi_hat"][..., n * c["Ly"]:n * c["Ly"] + m]
    nz = np.asarray(c["phi0"])[:, n * c["Ly"]:n * c["Ly"] + m] != 0
    assert np.all(np.sign(P[..., nz]) == np.sign(np.asarray(c["phi0"])[:, n * c["Ly"]:n * c["Ly"] + m][nz]))


@needs_rmfac
@HYP
@given(family_cases(estimators=("neighborhood",)))
def test_neighborhood_cfdl_matches_todays_rmfac_batch(c):
    """The paper's scheme (CFDL, neighbourhood estimator) is the special case that does not change:
    the reference against rmfac's existing mfac / dos-compensation schemes (runs with today's API)."""
    _compare(_reference(c), _simulate(_scenario(c, legacy=True), "batch"))


@needs_rmfac
@HYP_CONTROL
@given(family_cases(estimators=("neighborhood",)))
def test_neighborhood_cfdl_matches_todays_rmfac_control(c):
    _compare(_reference(c), _simulate(_scenario(c, legacy=True), "control"))


# ----------------------------------------------------------------------------- rmfac's MFAC family

def _known_answer_scenario():
    return rmfac.Scenario(
        steps=10, graph=rmfac.Graph([[0.0]], [1.0]),
        plant=rmfac.FunctionPlant(lambda y, u: 0.8 * y + 0.5 * u, n=1, m=1, n_agents=1),
        initial_output=[[0.0]], leader=np.ones((10, 1)),
        controller=rmfac.Controller(scheme="mfac", estimator="output", form="cfdl", Ly=0, Lu=1, eta=1.0, rho=1.0,
                                    lam=1.0, mu=1.0, phi0=[[1.0]], eps1=1e-5, eps2=1e-5, u_init=[[0.0]]))


@needs_family
@pytest.mark.parametrize("engine", ENGINES)
def test_rmfac_known_answer(engine):
    res = _simulate(_known_answer_scenario(), engine)
    np.testing.assert_allclose(res.u[:, 0, 0], KA_U, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.phi_hat[:, 0, 0, 0], KA_PHI, rtol=0, atol=1e-12)
    _compare(_siso(10, form="cfdl", Ly=0, Lu=1, eta=[1.0], phi0=[[1.0]]), res, rtol=1e-12)


@needs_family
@HYP
@given(family_cases())
def test_rmfac_family_matches_reference_batch(c):
    _compare(_reference(c), _simulate(_scenario(c), "batch"))


@needs_family
@HYP_CONTROL
@given(family_cases())
def test_rmfac_family_matches_reference_control(c):
    _compare(_reference(c), _simulate(_scenario(c), "control"))


def _fixed_case(**changes):
    """Two agents in a chain from the leader, n = m = 2, moving reference, DoS and FDI, eps2 = 1e-2."""
    steps = 80
    c = dict(N=2, A=np.array([[0.0, 0.0], [1.0, 0.0]]), g=np.array([1.0, 0.0]), n=2, m=2, estimator="output",
             form="pfdl", Ly=0, Lu=2, steps=steps, B=np.array([[0.8, 0.2], [0.3, 0.6]]),
             y0=np.array([[1.0 + 0.5 * math.sin(0.05 * k), -0.5 + 0.3 * math.cos(0.05 * k)] for k in range(steps)]),
             dos=[([20, 30], "all", "all"), ([50, 55], [1], [1])], scheme="dos-compensation", fdi=True,
             y_init=np.array([[0.5, -0.2], [0.0, 0.3]]), u_init=np.zeros((2, 2)), eta=[0.5, 0.3], eta_arg=[0.5, 0.3],
             rho=0.5, lam=1.0, mu=1.0, eps1=1e-5, eps2=1e-2, matrix_norm="2")
    c.update(changes)
    width = c["n"] * c["Ly"] + c["m"] * c["Lu"]
    phi0 = np.zeros((c["n"], width))
    phi0[:, c["n"] * c["Ly"]:c["n"] * c["Ly"] + c["m"]] = np.eye(c["n"], c["m"])
    c.setdefault("phi0", phi0)
    c.setdefault("phi0_arg", c["phi0"])
    return c


FIXED = {
    "pfdl-mimo-eps2": _fixed_case(),
    "ffdl-mimo-fro": _fixed_case(form="ffdl", Ly=2, Lu=1, eta=[0.2, 0.1, 0.6], eta_arg=[0.2, 0.1, 0.6],
                                 matrix_norm="fro", scheme="mfac"),
    # B with a negative entry where Phi0 is +1: the sign test resets (eps1 = eps2 = 0)
    "cfdl-sign-flip": _fixed_case(form="cfdl", Ly=0, Lu=1, eta=[0.5], eta_arg=[0.5], rho=1.0, eps1=0.0,
                                  eps2=0.0, B=np.array([[0.8, 0.0], [0.0, -0.6]])),
    "cfdl-neighborhood": _fixed_case(estimator="neighborhood", form="cfdl", Ly=0, Lu=1, eta=[0.4], eta_arg=0.4,
                                     phi0=-np.eye(2), phi0_arg=None),
}


@pytest.mark.parametrize("name", sorted(FIXED))
def test_fixed_cases_reset_fire(name):
    r = _reference(FIXED[name])
    assert r["diverged_at"] is None
    assert r["reset"][1:].any(), "the reset path after k = 0 must be exercised"


@needs_family
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("name", sorted(FIXED))
def test_rmfac_fixed_cases(name, engine):
    c = FIXED[name]
    ref = _reference(c)
    res = _simulate(_scenario(c), engine)
    assert np.asarray(res.reset)[1:].any()
    _compare(ref, res)


@needs_rmfac
@pytest.mark.parametrize("engine", ENGINES)
def test_fixed_neighborhood_case_matches_todays_rmfac(engine):
    c = FIXED["cfdl-neighborhood"]
    res = _simulate(_scenario(c, legacy=True), engine)
    assert np.asarray(res.reset)[1:].any()
    _compare(_reference(c), res)
