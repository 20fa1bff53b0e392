"""Gains given at simulation time (``input_output_response(..., params=...)``) go through the build-time
check of the gain registry: unknown names are a TypeError naming close matches, values outside the accepted
interval a ValueError, outside the theorem's interval one GainRangeWarning; once per distinct params dict."""
import warnings

import control as ct
import numpy as np
import pytest

import rmfac
from rmfac.errors import GainRangeWarning
from rmfac.sim import blocks
from rmfac.sim.blocks import agent_controller, resilient_controller
from rmfac.sim.network import input_signals

T = np.arange(6)


def _ctrl(**kw):
    return resilient_controller(1, 1, rmfac.Controller(scheme="mfac"), name="ctrl0", **kw)


def _run(sys, params, U=None):
    U = np.ones((sys.ninputs, len(T))) if U is None else U
    return ct.input_output_response(sys, T, U, X0=sys.x0, params=params)


def _build_error(params):
    with pytest.raises((TypeError, ValueError)) as info:
        _ctrl(params=params)
    return info


@pytest.mark.parametrize("params, error, text", [
    ({"eta": -1}, ValueError, "params.eta = -1: expected a finite number in (0, inf)"),
    ({"rho": 5}, ValueError, "params.rho = 5: expected a finite number in (0, 2]"),
    ({"etaa": 0.9}, TypeError, "params: got 'etaa' (did you mean 'eta'?), expected gain names from"),
    ({"lamda": 0.9}, TypeError, "(did you mean 'lambda'?)"),
    ({"Eta": 0.9}, TypeError, "(did you mean 'eta'?)"),
    ({"l3": "x"}, ValueError, "params.l"),
    ({"hold_decay": 1.5}, ValueError, "params.hold_decay = 1.5: expected a finite number in [0, 1]"),
    ({"du_limit": 0}, ValueError, "params.du_limit = 0: expected a number in (0, inf]"),
    ({"du_limit": [0.1, 0.2]}, ValueError, "params.du_limit: expected one number or m = 1 numbers"),
    ({"du_limt": 0.1}, TypeError, "(did you mean 'du_limit'?)"),
])
def test_simulation_time_params_refused_as_at_build_time(params, error, text):
    ctrl = _ctrl()
    with pytest.raises(error) as info:
        _run(ctrl, params)
    assert text in str(info.value)
    # the same message as when the block is built with these params
    build = _build_error(params)
    assert type(build.value) is type(info.value) and str(build.value) == str(info.value)


def test_outside_the_theorem_warns_once_per_run():
    ctrl = _ctrl()
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        _run(ctrl, {"rho": 1.5})
    msgs = [str(x.message) for x in w if issubclass(x.category, GainRangeWarning)]
    assert msgs == ["outside the interval the paper's theorem assumes (the run goes ahead; `rmfac certify` "
                    "judges it): params.rho = 1.5 (theorem: (0, 1])"]
    assert [x.filename for x in w] == [__file__]          # pointed at the caller of input_output_response


def test_closed_loop_warns_once_per_run_not_once_per_block():
    sc = rmfac.paper_scenario("leader-follower", steps=10)
    loop = rmfac.build_closed_loop(sc)
    t, U = input_signals(sc)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        ct.input_output_response(loop, t, U, X0=loop.x0, params={"rho": 1.25})
    assert [str(x.message).split(": ", 1)[1] for x in w] == ["params.rho = 1.25 (theorem: (0, 1])"]


def test_observer_gains_warn_only_where_observers_read_them():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _run(_ctrl(), {"l3": 0.5})                       # scheme mfac: l1..l8 unused
    res = resilient_controller(1, 1, rmfac.Controller(scheme="resilient"))
    with pytest.warns(GainRangeWarning, match=r"params.l3 = 0.5 \(theorem: \(1, 2\]\)"):
        _run(res, {"l3": 0.5})


def test_checked_values_run_as_if_built_with_them():
    a = _run(_ctrl(), {"eta": 0.3, "mu": 2.0}).outputs
    b = _run(_ctrl(params={"eta": 0.3, "mu": 2.0}), None).outputs
    np.testing.assert_array_equal(a, b)
    # u(0) = 0 - eta * phi0 * chi / (mu + phi0^2) with phi0 = -1, chi = 1: 0.3 / 3
    assert a[0, 0] == pytest.approx(0.1)


def test_default_params_and_unchanged_gains_pass_without_a_warning():
    ctrl = resilient_controller(1, 1, rmfac.Controller(scheme="mfac", rho=1.5), warn=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _run(ctrl, None)
        _run(ctrl, dict(ctrl.params))        # the built-in rho = 1.5 was the builder's choice (warn=False)


def test_in_place_change_is_checked():
    ctrl = _ctrl()
    p = {"eta": 0.2}
    _run(ctrl, p)
    p["eta"] = -2.0
    with pytest.raises(ValueError, match="params.eta = -2"):
        _run(ctrl, p)


def test_once_per_distinct_params_dict(monkeypatch):
    calls = []
    real = blocks.apply_params

    def counting(*args, **kw):
        calls.append(args[1])
        return real(*args, **kw)

    monkeypatch.setattr(blocks, "apply_params", counting)
    sc = rmfac.paper_scenario("leader-follower", steps=40)
    loop = rmfac.build_closed_loop(sc)
    t, U = input_signals(sc)
    calls.clear()                                        # the build-time checks
    ct.input_output_response(loop, t, U, X0=loop.x0)
    assert calls == []                                   # the block's own gains: nothing to check
    ct.input_output_response(loop, t, U, X0=loop.x0, params={"eta": 0.2})
    assert calls == [{"eta": 0.2}] * sc.n_agents         # once per controller block, not per step
    ct.input_output_response(loop, t, U, X0=loop.x0, params={"eta": 0.2})
    assert len(calls) == sc.n_agents                     # the same content again: remembered
    ct.input_output_response(loop, t, U, X0=loop.x0, params={"eta": 0.25})
    assert len(calls) == 2 * sc.n_agents


def test_closed_loop_and_agent_controller_are_checked():
    sc = rmfac.paper_scenario("leader-follower", steps=10)
    loop = rmfac.build_closed_loop(sc)
    t, U = input_signals(sc)
    with pytest.raises(TypeError, match=r"'etaa' \(did you mean 'eta'\?\)"):
        ct.input_output_response(loop, t, U, X0=loop.x0, params={"etaa": 0.3})
    with pytest.raises(ValueError, match=r"params.rho = 5"):
        ct.input_output_response(loop, t, U, X0=loop.x0, params={"rho": 5})
    g = rmfac.Graph([[0, 0], [1, 0]], [1, 0])
    ctrl = agent_controller(g, 1, 1, 1, rmfac.Controller(scheme="mfac"))
    with pytest.raises(ValueError, match=r"params.mu = 0"):
        _run(ctrl, {"mu": 0})


def _scaled_plant(t, x, u, params):
    return params.get("a", 0.5) * x + u[:1]


def _output(t, x, u, params):
    return x


def test_parameters_of_other_systems_in_an_interconnection_pass():
    """python-control gives every parameter to every subsystem: a plant's declared parameter is no typo."""
    plant = ct.nlsys(_scaled_plant, _output, inputs=["u[0]"], outputs=["y[0]"], states=["y[0]"], dt=True,
                     name="plant", params={"a": 0.5})
    c = rmfac.Controller(scheme="mfac", estimator="output", eta=0.5, rho=0.5)
    ctrl = resilient_controller(1, 1, c, name="ctrl")
    loop = ct.interconnect([plant, ctrl], connections=[["plant.u[0]", "ctrl.u[0]"], ["ctrl.y[0]", "plant.y[0]"]],
                           inplist=["ctrl.chi[0]"], inputs=["r"], outlist=["plant.y[0]"], outputs=["y"],
                           check_unused=False)
    x0 = np.concatenate([[1.0], ctrl.x0])
    U = np.ones((1, 20))
    a = ct.input_output_response(loop, np.arange(20), U, X0=x0, params={"a": 0.9, "eta": 0.2}).outputs
    b = ct.input_output_response(loop, np.arange(20), U, X0=x0, params={"eta": 0.2}).outputs
    assert np.max(np.abs(a - b)) > 1e-3                  # the plant read a = 0.9
    with pytest.raises(TypeError, match=r"got 'b', expected gain names from .* or parameters that another system"):
        ct.input_output_response(loop, np.arange(20), U, X0=x0, params={"b": 0.9})


def test_block_alone_refuses_names_of_no_gain():
    with pytest.raises(TypeError, match=r"params: got 'a', expected gain names from \['eta'"):
        _run(_ctrl(), {"a": 0.9})


def test_remedies_at_simulation_time_warn_outside_the_theorem():
    """hold_decay and du_limit given at simulation time: the theorem's intervals are {1} and {inf}."""
    ctrl = resilient_controller(1, 1, rmfac.Controller(scheme="dos-compensation"), name="ctrl0")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        _run(ctrl, {"hold_decay": 0.5, "du_limit": 0.25})
    msgs = " ".join(str(x.message) for x in w if issubclass(x.category, GainRangeWarning))
    assert "params.hold_decay = 0.5 (theorem: {1})" in msgs and "params.du_limit = 0.25 (theorem: {inf})" in msgs
    with warnings.catch_warnings():
        warnings.simplefilter("error", GainRangeWarning)
        _run(ctrl, {"hold_decay": 1.0, "du_limit": float("inf")})
