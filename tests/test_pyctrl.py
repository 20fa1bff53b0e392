"""The python-control path: the default closed loop (two blocks per agent) against the batched engine and
against the same loop wired by hand from the fine-grained blocks; the blocks' cache; no private
python-control API in rmfac; the batched path without python-control."""
import copy
import os
import pathlib
import re
import subprocess
import sys

import control as ct
import numpy as np
import pytest
from helpers import assert_results_equal

import rmfac
from rmfac.kernel import SCHEMES
from rmfac.model.plants import names
from rmfac.model.scenario import scenario_from_dict
from rmfac.sim import blocks
from rmfac.sim.blocks import dos_observer, fdi_channel, neighborhood_block, resilient_controller
from rmfac.sim.network import OBSERVER_SIGNALS, input_signals

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _one_agent(c, i):
    """The scenario's controller settings for agent i alone (its row of u_init)."""
    ci = copy.deepcopy(c)
    ci.u_init = c.u_init[i:i + 1]
    return ci


def hand_wired_loop(sc):
    """The scenario's loop from the fine-grained public blocks, wired here with control.interconnect:
    plant -> fdi_channel -> neighborhood_block -> dos_observer -> resilient_controller (and a second
    neighborhood_block on the true outputs for xi). Outputs named as in build_closed_loop."""
    N, n, m = sc.n_agents, sc.n, sc.m
    c = sc.controller
    params = blocks.gain_params(c.gains())
    plants = [sc.plant.system(i, f"agent{i}") for i in range(N)]
    fdis = [fdi_channel(sc.fdi, n, name=f"fdi{i}", agent=i) for i in range(N)]
    doss = [dos_observer(n, hold=c.scheme != "mfac", name=f"dos{i}") for i in range(N)]
    ctrls = [resilient_controller(n, m, _one_agent(c, i), params=params, name=f"ctrl{i}", warn=False)
             for i in range(N)]
    nb_true = neighborhood_block(sc.graph, n, name="nbhd_true")
    nb = neighborhood_block(sc.graph, n, name="nbhd")
    conns = []
    for i in range(N):
        conns += [[f"agent{i}.u[{j}]", f"ctrl{i}.u[{j}]"] for j in range(m)]
        conns += [[f"fdi{i}.y[{q}]", f"agent{i}.y[{q}]"] for q in range(n)]
        conns += [[f"nbhd_true.y{i}[{q}]", f"agent{i}.y[{q}]"] for q in range(n)]
        conns += [[f"nbhd.y{i}[{q}]", f"fdi{i}.yt[{q}]"] for q in range(n)]
        conns += [[f"dos{i}.xa[{q}]", f"nbhd.xi{i}[{q}]"] for q in range(n)]
        conns += [[f"ctrl{i}.chi[{q}]", f"dos{i}.chi[{q}]"] for q in range(n)]
        if c.estimator == "output":
            conns += [[f"ctrl{i}.y[{q}]", f"fdi{i}.yt[{q}]"] for q in range(n)]
    inplist, inputs = [], []
    if not sc.leaderless:
        inplist += [[f"nbhd_true.yref[{q}]", f"nbhd.yref[{q}]"] for q in range(n)]
        inputs += names("yref", n)
    for i in range(N):
        for q in range(n):
            if plants[i].find_input(f"d[{q}]") is not None:
                inplist.append(f"agent{i}.d[{q}]")
                inputs.append(f"d{i}[{q}]")
    for i in range(N):
        inplist += [f"dos{i}.h[{q}]" for q in range(n)]
        inputs += names(f"h{i}", n)
    outlist, outputs = [], []
    for i in range(N):
        sigs = [("agent", "y", "y", n), ("ctrl", "u", "u", m), ("nbhd_true", f"xi{i}", "xi", n),
                ("nbhd", f"xi{i}", "xa", n), ("fdi", "delta", "delta", n), ("dos", "chi", "chi", n),
                ("ctrl", "phi", "phi", n * c.phi0.shape[1])]
        if c.scheme == "resilient":
            sigs += [("ctrl", nm, nm, n) for nm in OBSERVER_SIGNALS]
        for blk, sig, out, count in sigs:
            sysname = blk if blk.startswith("nbhd") else f"{blk}{i}"
            for q in range(count):
                outlist.append(f"{sysname}.{sig}[{q}]")
                outputs.append(f"{out}{i}[{q}]")
        outlist.append(f"ctrl{i}.reset")
        outputs.append(f"reset{i}")
    syslist = plants + fdis + [nb_true, nb] + doss + ctrls
    loop = ct.interconnect(syslist, connections=conns, inplist=inplist, outlist=outlist, inputs=inputs,
                           outputs=outputs, dt=True, params=params, check_unused=False)
    x0 = [np.asarray(v, dtype=float).reshape(-1) for v in sc.plant.initial_state(sc.initial_output)]
    x0 += [getattr(f, "x0", np.zeros(0)) for f in fdis]
    x0 += [np.zeros(n) for _ in range(N) if c.scheme != "mfac"]
    x0 += [ctl.x0 for ctl in ctrls]
    return loop, np.concatenate(x0)


def _responses(sc):
    """Outputs by name of the default loop and of the hand-wired one."""
    t, U = input_signals(sc)
    default = rmfac.build_closed_loop(sc, outputs="all")
    hand, x0 = hand_wired_loop(sc)
    assert default.input_labels == hand.input_labels
    a = np.asarray(ct.input_output_response(default, t, U, X0=default.x0).outputs)
    b = np.asarray(ct.input_output_response(hand, t, U, X0=x0).outputs)
    return {k: a[default.output_index[k]] for k in default.output_labels}, \
        {k: b[hand.output_index[k]] for k in hand.output_labels}


def _mimo(controller, steps=60):
    """Two agents, n = m = 2, linear plants (control.ss blocks), a constant leader, DoS and a bias FDI."""
    sc = scenario_from_dict({
        "steps": steps, "graph": {"adjacency": [[0.0, 0.0], [1.0, 0.0]], "pinning": [1.0, 0.0]},
        "leader": {"model": "constant", "offset": [1.0, -0.5]},
        "plant": {"model": "linear", "A": [[0.5, 0.1], [0.0, 0.6]], "B": [[0.5, 0.0], [0.1, 0.4]],
                  "C": [[1.0, 0.0], [0.0, 1.0]], "x0": [[0.0, 0.0], [0.2, 0.1]]},
        "controller": controller})
    return sc.replace(dos=[rmfac.DosBlock([[10, 20], [35, 40]], agents=[1], components=[0])],
                      fdi=rmfac.BiasFDI(value=[0.05, -0.02], during=[[5, 30]]))


def _paper(name, scheme):
    return rmfac.paper_scenario(name, scheme=scheme, steps=200)      # the first DoS interval is [150, 190)


FAMILY = {
    "output-cfdl": {"scheme": "mfac", "estimator": "output", "form": "cfdl", "eta": 0.2, "rho": 0.5},
    "output-pfdl": {"scheme": "mfac", "estimator": "output", "form": "pfdl", "Ly": 0, "Lu": 3, "eta": [0.3, 0.2, 0.1],
                    "rho": 0.5},
    "output-ffdl": {"scheme": "dos-compensation", "estimator": "output", "form": "ffdl", "Ly": 2, "Lu": 1,
                    "eta": 0.2, "rho": 0.5},
    "output-ffdl-lu2": {"scheme": "mfac", "estimator": "output", "form": "ffdl", "Ly": 1, "Lu": 2, "eta": 0.2,
                        "rho": 0.5, "matrix_norm": "fro"},
    "neighborhood-resilient": {"scheme": "resilient", "eta": 0.2},
}

CASES = [pytest.param(lambda name=name, scheme=scheme: _paper(name, scheme), id=f"{name}-{scheme}")
         for name in ("leaderless", "leader-follower") for scheme in SCHEMES]
CASES += [pytest.param(lambda ctl=ctl: _mimo(ctl), id=key) for key, ctl in FAMILY.items()]
CASES += [pytest.param(lambda: _paper("leader-follower", "resilient").replace(
    fdi=rmfac.ReplayFDI(record=[20, 60], during=[[100, 200]])), id="replay-fdi")]


@pytest.mark.parametrize("make", CASES)
def test_default_loop_equals_batch_engine(make):
    sc = make()
    assert_results_equal(rmfac.simulate(sc, engine="control"), rmfac.simulate(sc, engine="batch"))


@pytest.mark.parametrize("make", CASES)
def test_default_loop_equals_hand_wired_fine_grained_loop(make):
    sc = make()
    a, b = _responses(sc)
    assert sorted(a) == sorted(b)
    for k in a:
        scale = max(1.0, float(np.max(np.abs(b[k]))))
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-12 * scale, err_msg=k)
    assert np.max(np.abs(a["u0[0]"])) > 0        # something happened


def test_default_loop_structure():
    sc = rmfac.paper_scenario("leader-follower", steps=10)
    loop = rmfac.build_closed_loop(sc)
    assert [s.name for s in loop.syslist] == [f"agent{i}" for i in range(6)] + [f"ctrl{i}" for i in range(6)]
    ag, c5 = loop.syslist[0], loop.syslist[11]
    assert ag.output_labels == ["y[0]", "y[1]", "yt[0]", "yt[1]", "delta[0]", "delta[1]"]
    # agent 5 (0-based) hears agents 2 and 4 in the paper's graph (edges 3 -> 6 and 5 -> 6)
    assert c5.input_labels == ["yt5[0]", "yt5[1]", "yt2[0]", "yt2[1]", "yt4[0]", "yt4[1]", "h[0]", "h[1]"]
    c0 = loop.syslist[6]
    assert c0.input_labels == ["yt0[0]", "yt0[1]", "yt2[0]", "yt2[1]", "yref[0]", "yref[1]", "h[0]", "h[1]"]
    assert c0.output_labels[-4:] == ["chi[0]", "chi[1]", "xa[0]", "xa[1]"]


def test_controller_step_runs_twice_per_step_at_most(monkeypatch):
    """python-control calls each output function three times per step in _out, three times again in _rhs and then
    the update function; the cache leaves two compiled steps per controller and step (the static solver's first
    pass, whose inputs are not settled yet, and the settled one)."""
    calls = []
    real = blocks._block_step

    def counting(*args):
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(blocks, "_block_step", counting)
    sc = rmfac.paper_scenario("leader-follower", steps=30)
    loop = rmfac.build_closed_loop(sc)
    t, U = input_signals(sc)
    ct.input_output_response(loop, t, U, X0=loop.x0)
    assert 0 < len(calls) <= 2 * (sc.steps + 1) * sc.n_agents


def test_cache_follows_params():
    """The cached step is keyed by (x, u) and the gains: other gains (a new dict, or the same dict changed in
    place) give other outputs."""
    ctrl = resilient_controller(1, 1, rmfac.Controller(scheme="mfac"), params={"eta": 0.1})
    x, u = ctrl.x0, np.array([1.0])
    p = dict(ctrl.params)
    u1 = ctrl.outfcn(0, x, u, p)[0]
    assert u1 == pytest.approx(0.05)            # 0 - 0.1 * (-1) * 1 / (1 + 1)
    p["eta"] = 0.4
    assert ctrl.outfcn(0, x, u, p)[0] == pytest.approx(0.2)
    assert ctrl.outfcn(0, x, u, {**p, "eta": 0.2})[0] == pytest.approx(0.1)
    assert ctrl.output(0, x, u, params={"mu": 3.0})[0] == pytest.approx(0.1 / 4)
    # returned arrays are the caller's: changing one does not change the next answer
    y = ctrl.outfcn(0, x, u, p)
    y[:] = 7.0
    assert ctrl.outfcn(0, x, u, p)[0] == pytest.approx(0.2)
    # PFDL (Lu = 2) with eta an array, changed in place: u(0) = 0 + P w / (mu + P^2), w = eta_1 chi - ... = eta_1
    pf = resilient_controller(1, 1, rmfac.Controller(scheme="mfac", estimator="output", form="pfdl", Lu=2),
                              params={"eta": [1.0, 0.5]})
    q = dict(pf.params, eta=np.array([1.0, 0.5]))
    xu, uu = pf.x0, np.array([1.0, 0.0])
    assert pf.outfcn(0, xu, uu, q)[0] == pytest.approx(0.5)
    q["eta"][0] = 2.0
    assert pf.outfcn(0, xu, uu, q)[0] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="shape"):
        pf.outfcn(0, xu[:-1], uu, q)


def test_guard_clips_only_non_finite():
    ctrl = resilient_controller(1, 1, rmfac.Controller(scheme="mfac"), guard=True)
    out = ctrl.output(0, ctrl.x0, [np.inf])
    assert np.all(np.isfinite(out)) and np.max(np.abs(out)) == 1e300
    np.testing.assert_array_equal(ctrl.output(0, ctrl.x0, [1.0]),
                                  resilient_controller(1, 1, rmfac.Controller("mfac")).output(0, ctrl.x0, [1.0]))


def test_no_private_python_control_api():
    pattern = re.compile(r"\._(out|rhs|update_params)\(")
    hits = [f"{p.name}:{i + 1}" for p in sorted((ROOT / "rmfac").glob("*.py"))
            for i, line in enumerate(p.read_text().splitlines()) if pattern.search(line)]
    assert hits == []


def test_batched_path_does_not_import_control():
    code = ("import sys\n"
            "import rmfac.sim.batch, rmfac.model.scenario, rmfac.sim.engines\n"
            "import rmfac\n"
            "res = rmfac.simulate(rmfac.paper_scenario('leader-follower', steps=5), engine='batch')\n"
            "rmfac.simulate_batch(rmfac.paper_scenario('leaderless', steps=5), overrides={'eta': [0.1, 0.2]})\n"
            "assert res.y.shape == (6, 6, 2)\n"
            "print('control' in sys.modules)\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "False"


# --------------------------------------------------------------------------- the benchmarks' yardsticks

def _bench(name):
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parent.parent / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"_bench_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_plain_python_control_loop_of_the_benchmark_equals_rmfac():
    """benchmarks/bench_pyctrl.py's plain loop (no rmfac code in its blocks) is an independent
    implementation: its y and u equal both of rmfac's engines."""
    bench = _bench("bench_pyctrl")
    sc = rmfac.paper_scenario("leader-follower", steps=120)
    y, u = bench.simulate_plain(sc)
    for engine in ("batch", "control"):
        res = rmfac.simulate(sc, engine=engine)
        np.testing.assert_allclose(y, res.y, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(res.y))))
        np.testing.assert_allclose(u, res.u, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(res.u))))
    assert bench.check(sc) is not None


def test_scale_benchmark_scenario_runs_on_a_sparse_graph():
    bench = _bench("bench_scale")
    sc = bench.scenario(300, steps=30)
    assert sc.n_agents == 300 and sc.graph.n_edges == 900
    out = rmfac.simulate_batch(sc, metrics_only=True)
    assert np.isnan(out.metrics["diverged_at"][0]) and np.isfinite(out.metrics["tail_max_xi"][0])


# --------------------------------------------------------------------------- output sets and the u-only view

def test_default_outputs_are_y_u_xi_and_equal_the_full_sets():
    sc = rmfac.paper_scenario("leader-follower", steps=40)
    t, U = input_signals(sc)
    small, full = rmfac.build_closed_loop(sc), rmfac.build_closed_loop(sc, outputs="all")
    N, n, m = sc.n_agents, sc.n, sc.m
    assert small.output_labels == [s for i in range(N) for s in
                                   names(f"y{i}", n) + names(f"u{i}", m) + names(f"xi{i}", n)]
    assert full.noutputs == 27 * N
    a = np.asarray(ct.input_output_response(small, t, U, X0=small.x0).outputs)
    b = np.asarray(ct.input_output_response(full, t, U, X0=full.x0).outputs)
    np.testing.assert_array_equal(a, b[[full.output_index[k] for k in small.output_labels]])
    some = rmfac.build_closed_loop(sc, outputs=["chi", "reset"])
    assert some.output_labels[:3] == ["chi0[0]", "chi0[1]", "reset0"] and some.noutputs == 3 * N
    for bad in ("everything", ["y", "alive"], [], 3):
        with pytest.raises(ValueError, match=r"outputs: got .*, expected \"default\", \"all\" or a list of signals"):
            rmfac.build_closed_loop(sc, outputs=bad)
    assert "alive0" in rmfac.build_closed_loop(sc, guard=True, outputs="all").output_labels


def _lag_update(t, x, u, params):
    return 0.6 * x + 0.5 * u[:1]


def _lag_f(y, u):
    return 0.6 * y + 0.5 * u


def test_u_only_controller_with_feedback_is_the_single_agent_loop():
    """feedback(plant * ctrl, 1) with ctrl = resilient_controller(..., outputs="u"): chi = yref - y for one
    agent pinned with g = 1, so it equals the batched engine on that one-agent scenario."""
    c = rmfac.Controller(scheme="mfac", eta=0.5, rho=0.5)
    ctrl = resilient_controller(1, 1, c, outputs="u", name="ctrl")
    assert ctrl.input_labels == ["chi[0]"] and ctrl.output_labels == ["u[0]"]
    plant = ct.nlsys(_lag_update, None, inputs=["u[0]"], outputs=["y[0]"], states=["y[0]"], dt=True, name="plant")
    loop = ct.feedback(plant * ctrl, 1)
    T = 50
    resp = ct.input_output_response(loop, np.arange(T + 1), np.ones(T + 1), X0=np.concatenate([ctrl.x0, [0.2]]))
    sc = rmfac.Scenario(steps=T, graph=rmfac.Graph([[0.0]], [1.0]), plant=rmfac.FunctionPlant(_lag_f, 1, 1, 1),
                        initial_output=[[0.2]], leader=rmfac.ConstantLeader(offset=[1.0]), controller=c)
    ref = rmfac.simulate(sc, engine="batch").y[:, 0, 0]
    np.testing.assert_allclose(np.asarray(resp.outputs), ref, rtol=0, atol=1e-12)
    assert abs(ref[-1] - 1.0) < 0.05                     # it tracks
    with pytest.raises(ValueError, match='outputs: got \'y\', expected "all" or "u"'):
        resilient_controller(1, 1, c, outputs="y")


def test_python_control_example_runs():
    import importlib.util

    spec = importlib.util.spec_from_file_location("python_control_example", ROOT / "examples" / "python_control.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    import matplotlib.pyplot as plt

    out = mod.main(["--steps", "30"])
    plt.close("all")
    assert out["y"].shape == (36, 31) and abs(out["track"][-1] - 1.0) < 0.05
