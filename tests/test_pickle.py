"""Everything rmfac builds for python-control pickles: blocks, plant blocks, closed loops and scenarios with
SystemPlant (python-control's own lambdas rebuilt), and simulates to identical arrays after the round trip,
also in a spawn-context process pool; a user function that pickle cannot send is a clear error at pickle time."""
import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor

import control as ct
import numpy as np
import pytest
from helpers import system_plant_scenario

import rmfac
from rmfac.model.attacks import BiasFDI, ReplayFDI
from rmfac.model.plants import FunctionPlant, HouJinPlant, LinearPlant, SystemPlant, paper_agent
from rmfac.sim.blocks import (
    agent_controller,
    attacked_agent,
    dos_observer,
    fdi_channel,
    neighborhood_block,
    resilient_controller,
)
from rmfac.sim.network import input_signals


def _respond(sys, T=8, seed=0):
    """Outputs (and states) of ``sys`` driven by a fixed random input from its x0 (or zeros)."""
    U = np.random.default_rng(seed).uniform(-1, 1, (sys.ninputs, T))
    x0 = getattr(sys, "x0", np.zeros(sys.nstates))
    r = ct.input_output_response(sys, np.arange(T), U, X0=x0, return_x=True)
    return np.asarray(r.outputs), np.asarray(r.states if sys.nstates else [])


def _round_trip(sys):
    copy = pickle.loads(pickle.dumps(sys))
    a, b = _respond(sys), _respond(copy)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert copy.input_labels == sys.input_labels and copy.output_labels == sys.output_labels
    return copy


def _lag():
    return ct.ss([[0.5, 0.1], [0.0, 0.6]], [[1.0], [0.3]], [[1.0, 0.0]], [[0.0]], dt=True, inputs=["u[0]"],
                 outputs=["y[0]"], name="lag")


def _square(y, u):
    return 0.5 * y + 0.1 * y ** 2 + u


BLOCKS = {
    "resilient": lambda: resilient_controller(2, 2, rmfac.Controller(), name="c"),
    "mfac-output-pfdl": lambda: resilient_controller(
        1, 1, rmfac.Controller(scheme="mfac", estimator="output", form="pfdl", Lu=2), params={"eta": [0.3, 0.1]}),
    "agent-controller": lambda: agent_controller(rmfac.Graph([[0, 0], [1, 0]], [1, 0]), 1, 1, 1,
                                                 rmfac.Controller(scheme="dos-compensation")),
    "dos-hold": lambda: dos_observer(2),
    "dos-no-hold": lambda: dos_observer(2, hold=False),
    "fdi-static": lambda: fdi_channel(BiasFDI(value=[0.5]), 1),
    "fdi-replay": lambda: fdi_channel(ReplayFDI(record=[1, 3], during=[[4, 7]]), 1),
    "neighborhood": lambda: neighborhood_block(rmfac.Graph([[0, 0], [1, 0]], [1, 0]), 1),
    "attacked-paper": lambda: attacked_agent(paper_agent([2, 1, 2, 2, 1]), BiasFDI(value=[0.5, 0.0]), 2,
                                             x0=[1.0, 0.5], guard=True),
    "attacked-ss-replay": lambda: attacked_agent(_lag(), ReplayFDI(record=[1, 3], during=[[4, 7]]), 1,
                                                 x0=[1.0, 0.0]),
    "paper-agent": lambda: paper_agent([2, 1, 2, 2, 1]),
    "linear-plant": lambda: LinearPlant([[0.5]], [[1.0]], [[1.0]], E=[[1.0]], n_agents=2).system(1, "a1"),
    "hou-jin": lambda: HouJinPlant(n_agents=1).system(0, "a0"),
    "function-plant": lambda: FunctionPlant(_square, 1, 1, 2).system(0, "a0"),
    "system-plant": lambda: SystemPlant(_lag(), 2, x0=[[1.0, 0.0], [0.0, 1.0]]).system(1, "a1"),
}


@pytest.mark.parametrize("make", BLOCKS.values(), ids=BLOCKS.keys())
def test_block_round_trip(make):
    _round_trip(make())


def test_round_trip_keeps_the_shared_step_and_the_params_check():
    ctrl = pickle.loads(pickle.dumps(resilient_controller(1, 1, rmfac.Controller(scheme="mfac"))))
    assert ctrl.updfcn.step is ctrl.outfcn.step
    with pytest.raises(TypeError, match="did you mean 'eta'"):
        ct.input_output_response(ctrl, np.arange(3), np.ones((1, 3)), X0=ctrl.x0, params={"etaa": 0.2})


LOOPS = {
    "paper-resilient-replay": lambda: rmfac.paper_scenario("leader-follower", steps=40).replace(
        fdi=ReplayFDI(record=[5, 15], during=[[20, 40]])),
    "paper-leaderless-mfac": lambda: rmfac.paper_scenario("leaderless", scheme="mfac", steps=40),
    "system-plant": system_plant_scenario,
    "linear-plant": lambda: _linear_scenario(),
}


def _linear_scenario():
    sc = rmfac.paper_scenario("leaderless", steps=30)
    return sc.replace(plant=LinearPlant([[0.5, 0.1], [0.0, 0.6]], [[0.5, 0.0], [0.1, 0.4]], np.eye(2),
                                        x0=sc.initial_output, E=np.eye(2)))


def _loop_outputs(loop, sc):
    t, U = input_signals(sc)
    return np.asarray(ct.input_output_response(loop, t, U, X0=loop.x0).outputs)


@pytest.mark.parametrize("make", LOOPS.values(), ids=LOOPS.keys())
def test_closed_loop_and_scenario_round_trip(make):
    sc = make()
    loop = rmfac.build_closed_loop(sc, outputs="all")
    copy = pickle.loads(pickle.dumps(loop))
    a, b = _loop_outputs(loop, sc), _loop_outputs(copy, sc)
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a)) > 0
    sc2 = pickle.loads(pickle.dumps(sc))
    for engine in ("batch", "control"):
        np.testing.assert_array_equal(rmfac.simulate(sc, engine=engine).y, rmfac.simulate(sc2, engine=engine).y)


def _local_plant():
    def step(t, x, u, params):
        return 0.5 * x + u[:2] + u[2:]

    return ct.nlsys(step, None, inputs=["u[0]", "u[1]", "d[0]", "d[1]"], outputs=["y[0]", "y[1]"],
                    states=["y[0]", "y[1]"], dt=True, name="mine")


def test_user_system_that_cannot_be_pickled_is_named_at_pickle_time():
    lam = ct.nlsys(lambda t, x, u, p: 0.5 * x + u, None, inputs=["u[0]"], outputs=["y[0]"], states=["y[0]"],
                   dt=True, name="mine")
    with pytest.raises(pickle.PicklingError, match=r"^SystemPlant: the updfcn \S*<lambda> of its python-control system "
                                                   r"'mine' is a lambda; define it at module level to send this "
                                                   r"scenario to other processes$"):
        pickle.dumps(SystemPlant(lam, 2))
    with pytest.raises(pickle.PicklingError, match=r"updfcn _local_plant.<locals>.step of its python-control "
                                                   r"system 'mine' is a local function"):
        pickle.dumps(rmfac.paper_scenario("leaderless", steps=5).replace(plant=SystemPlant(_local_plant(), 3)))
    with pytest.raises(pickle.PicklingError, match=r"^FunctionPlant: its f \S*<lambda> is a lambda; define it"):
        pickle.dumps(FunctionPlant(lambda y, u: y + u, 1, 1, 2))
    with pytest.raises(pickle.PicklingError, match=r"^the plant block agent0: the updfcn \S*<lambda> of its "
                                                   r"python-control system 'mine'"):
        pickle.dumps(attacked_agent(lam, None, 1, name="agent0"))


def test_pickling_leaves_the_users_system_alone():
    lag = _lag()
    fn = lag.updfcn
    pickle.dumps(SystemPlant(lag, 2))
    assert lag.updfcn is fn


def _simulate_in_child(blob):
    loop, sc = pickle.loads(blob)
    return _loop_outputs(loop, sc), rmfac.simulate(sc, engine="batch").y


def test_spawn_process_pool_round_trip():
    sc = system_plant_scenario(steps=30)
    loop = rmfac.build_closed_loop(sc)
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as ex:
        out, y = ex.submit(_simulate_in_child, pickle.dumps((loop, sc))).result(timeout=600)
        from rmfac.analysis.sweeps import sweep

        grid = {"eta": [0.1, 0.2], "rho": [0.1, 0.3]}
        remote = sweep(sc, grid, executor=ex, points_per_task=2)
    np.testing.assert_array_equal(out, _loop_outputs(loop, sc))
    np.testing.assert_array_equal(y, rmfac.simulate(sc, engine="batch").y)
    local = sweep(sc, grid)
    assert [r["point"] for r in remote.rows] == [0, 1, 2, 3]
    for a, b in zip(remote.rows, local.rows):
        assert a.keys() == b.keys()
        for k in a:
            assert a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]), k       # NaN == NaN here
