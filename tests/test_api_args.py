"""Every argument of the public API checked before any work, the error naming the argument; user
callables of the wrong shape named; and a diverging run gives rmfac's one warning, nothing from NumPy."""
import math
import os
import warnings

import numpy as np
import pytest

import rmfac
from rmfac.cli.commands import main
from rmfac.model.attacks import (
    BiasFDI,
    DosBlock,
    DosSchedule,
    FDISum,
    FunctionFDI,
    MarkovDos,
    NoiseFDI,
    PaperFDI,
    PeriodicDos,
    RampFDI,
    RandomDos,
    ReplayFDI,
    ScalingFDI,
    SineFDI,
    random_dos,
)
from rmfac.sim.montecarlo import montecarlo

HERE = os.path.dirname(os.path.abspath(__file__))
LF = os.path.join(HERE, "..", "examples", "scenarios", "leader_follower.toml")
DIVERGING_L = [0.14, 0.97, 0.2, 0.53, 0.25, 1.90, 0.64, 0.80]
LONG = "x" * 5000


@pytest.fixture(scope="module")
def sc():
    return rmfac.paper_scenario("leader-follower", steps=30)


class Spy:
    """A user plant that counts its calls: "before any work" means it is never called."""

    def __init__(self):
        self.calls = 0

    def __call__(self, y, u):
        self.calls += 1
        return 0.5 * y + 0.1 * u


@pytest.fixture
def spied():
    spy = Spy()
    base = rmfac.paper_scenario("leaderless", steps=20, attacks="none")
    return base.replace(plant=rmfac.FunctionPlant(spy, n=2, m=2, n_agents=3)), spy


def _short(e):
    msg = str(e)
    assert "\n" not in msg and len(msg) <= 320, msg
    return msg


# ---------------------------------------------------------------------------------------------- simulate_batch

@pytest.mark.parametrize("kw, exc, msg", [
    ({"tol": "x"}, TypeError, r"^tol: got 'x', expected a positive number"),
    ({"tol": math.nan}, ValueError, r"^tol: got nan, expected a positive number"),
    ({"tol": -1}, ValueError, r"^tol: got -1, expected a positive number"),
    ({"tol": 0.0}, ValueError, r"^tol: got 0.0"),
    ({"tol": math.inf}, ValueError, r"^tol: got inf"),
    ({"tol": None}, TypeError, r"^tol: got None"),
    ({"tail": "x"}, TypeError, r"^tail: got 'x', expected a fraction in \(0, 1\]"),
    ({"tail": 0}, ValueError, r"^tail: got 0, expected a fraction"),
    ({"tail": 1.5}, ValueError, r"^tail: got 1.5"),
    ({"tail": True}, TypeError, r"^tail: got True"),
    ({"overrides": [1, 2]}, TypeError, r"^overrides: expected a dict"),
    ({"overrides": {"eta": []}}, ValueError, r"^overrides: got no variants"),
    ({"overrides": {"eta": [[0.1], 0.2]}}, ValueError, r"^overrides\['eta'\]"),
    ({"overrides": {"dos": 5}}, ValueError, r"^overrides\['dos'\]: expected a list"),
    ({"overrides": {"eta": "abc"}}, ValueError, r"^overrides\['eta'\]"),
    ({"overrides": {"eta": [True, 0.2]}}, ValueError, r"^overrides\['eta'\]: expected 2 numbers"),
    ({"overrides": {"l3": ["1.5", 1.2]}}, ValueError, r"^overrides\['l3'\]: expected 2 numbers"),
    ({"progress": 5}, TypeError, r"^progress: got 5, expected a callable progress\(done, total\) or None"),
    ({"seeds": "x"}, ValueError, r"^seeds: got 'x', expected a 1-D array of integers"),
    ({"seeds": [1.5]}, ValueError, r"^seeds: got \[1.5\]"),
    ({"seeds": [-1]}, ValueError, r"^seeds: got \[-1\], expected integers >= 0"),
    ({"seeds": []}, ValueError, r"^seeds: got \[\], expected at least one seed"),
    ({"seeds": 5}, ValueError, r"^seeds: got 5"),
    ({"seeds": [True]}, ValueError, r"^seeds: got \[True\]"),
    ({"chunk_size": 0}, ValueError, r"^chunk_size: got 0, expected a positive integer"),
    ({"chunk_size": True}, TypeError, r"^chunk_size: got True"),
    ({"chunk_size": 2.0}, TypeError, r"^chunk_size: got 2.0"),
    ({"metrics_only": "x"}, TypeError, r"^metrics_only: got 'x', expected True or False"),
    ({"metrics_only": 1}, TypeError, r"^metrics_only: got 1"),
    ({"dos_mean_on": "x"}, TypeError, r"^dos_mean_on: got 'x', expected a mean run length >= 1 step"),
    ({"dos_mean_on": 0.5, "seeds": [1]}, ValueError, r"^dos_mean_on: got 0.5"),
    ({"dos_mean_off": math.nan}, ValueError, r"^dos_mean_off: got nan"),
    ({"dos_mean_off": math.inf, "seeds": [1]}, ValueError, r"^dos_mean_off: got inf"),
])
def test_simulate_batch_checks_every_argument_first(spied, kw, exc, msg):
    scenario, spy = spied
    with pytest.raises(exc, match=msg) as info:
        rmfac.simulate_batch(scenario, **kw)
    _short(info.value)
    assert spy.calls == 0


def test_simulate_batch_scenario_and_long_values(sc):
    with pytest.raises(TypeError, match=r"^scenario: expected an rmfac.Scenario, got str"):
        rmfac.simulate_batch("leader-follower")
    for kw in ({"tol": LONG}, {"progress": LONG}, {"seeds": [LONG]}, {"overrides": {"eta": [LONG]}},
               {"metrics_only": list(range(10 ** 4))}, {"dos_mean_on": LONG}):
        with pytest.raises((TypeError, ValueError)) as info:
            rmfac.simulate_batch(sc, **kw)
        assert "characters" in _short(info.value) or "entries" in str(info.value)


def test_simulate_batch_good_arguments_still_work(sc):
    seen = []
    out = rmfac.simulate_batch(sc, overrides={"eta": np.array([0.1, 0.2])}, seeds=np.array([3, 4], dtype=np.uint32),
                               metrics_only=np.bool_(True), chunk_size=np.int64(1), tail=np.float64(0.5), tol=1,
                               dos_mean_on=np.int32(10), dos_mean_off=100, progress=lambda d, t: seen.append((d, t)))
    assert len(out) == 2 and seen == [(1, 2), (2, 2)]


@pytest.mark.parametrize("b, exc", [("x", TypeError), (2, ValueError), (True, TypeError), (-3, ValueError)])
def test_batch_result_variant_index(sc, b, exc):
    out = rmfac.simulate_batch(sc, overrides={"eta": [0.1, 0.2]})
    for method in (out.result, out.variant):
        with pytest.raises(exc, match=r"^b: got .*, expected a variant index 0..1"):
            method(b)
    np.testing.assert_array_equal(out.result(-1).y, out.result(1).y)


# ---------------------------------------------------------------------------------------------- simulate

@pytest.mark.parametrize("engine", ["batch", "control"])
def test_simulate_checks_progress_before_any_work(spied, engine):
    scenario, spy = spied
    with pytest.raises(TypeError, match=r"^progress: got 5, expected a callable"):
        rmfac.simulate(scenario, engine=engine, progress=5)
    assert spy.calls == 0


@pytest.mark.parametrize("engine, exc, msg", [
    ("fast", ValueError, r"^engine: got 'fast', expected one of"),
    (5, ValueError, r"^engine: got 5"),
    (["batch"], ValueError, r"^engine: got \['batch'\]"),
    (LONG, ValueError, r"^engine: got 'xxx.*characters"),
])
def test_simulate_engine(sc, engine, exc, msg):
    with pytest.raises(exc, match=msg) as info:
        rmfac.simulate(sc, engine=engine)
    _short(info.value)


def test_simulate_scenario():
    with pytest.raises(TypeError, match=r"^scenario: expected an rmfac.Scenario, got dict"):
        rmfac.simulate({"steps": 10})


# ---------------------------------------------------------------------------------------------- montecarlo

@pytest.mark.parametrize("kw, exc, msg", [
    ({"runs": 0}, ValueError, r"^runs: got 0, expected a positive integer"),
    ({"runs": True}, TypeError, r"^runs: got True"),
    ({"runs": 2.0}, TypeError, r"^runs: got 2.0"),
    ({"runs": "3"}, TypeError, r"^runs: got '3'"),
    ({"seed": "x"}, TypeError, r"^seed: got 'x', expected an integer >= 0"),
    ({"seed": -1}, ValueError, r"^seed: got -1"),
    ({"seed": 1.5}, TypeError, r"^seed: got 1.5"),
    ({"seed": 2 ** 63 - 1}, ValueError, r"^seed: got 9223372036854775807, expected seed \+ runs - 1 < 2\*\*63"),
    ({"mean_on": 0}, ValueError, r"^mean_on: got 0, expected a mean run length >= 1 step"),
    ({"mean_on": "x"}, TypeError, r"^mean_on: got 'x'"),
    ({"mean_off": math.nan}, ValueError, r"^mean_off: got nan"),
    ({"mean_off": None}, TypeError, r"^mean_off: got None"),
    ({"fdi_phase": "x"}, TypeError, r"^fdi_phase: got 'x', expected True or False"),
    ({"fdi_phase": 1}, TypeError, r"^fdi_phase: got 1"),
    ({"progress": 5}, TypeError, r"^progress: got 5, expected a callable"),
])
def test_montecarlo_checks_every_argument_first(spied, kw, exc, msg):
    scenario, spy = spied
    args = {"runs": 2}
    args.update(kw)
    with pytest.raises(exc, match=msg) as info:
        montecarlo(scenario, **args)
    _short(info.value)
    assert spy.calls == 0


def test_montecarlo_scenario_and_fdi_phase(sc):
    with pytest.raises(TypeError, match=r"^scenario: expected an rmfac.Scenario, got int"):
        montecarlo(5, 2, fdi_phase=True)
    with pytest.raises(ValueError, match=r"^fdi_phase: the scenario has no paper FDI"):
        montecarlo(sc.replace(fdi=BiasFDI(0.1)), 2, fdi_phase=True)
    # a paper entry inside a sum of FDI entries (formerly an AttributeError on the sum's period)
    summed = sc.replace(fdi=FDISum([BiasFDI(0.1), PaperFDI(period=300)]))
    mc = montecarlo(summed, 3, seed=4, fdi_phase=True)
    assert all(0 <= r["fdi_phase"] < 300 for r in mc.rows)


# ---------------------------------------------------------------------------------------------- attacks

@pytest.mark.parametrize("make, exc, words", [
    (lambda: DosSchedule(["x"]), TypeError, ("DosSchedule", "blocks[0] = 'x'")),
    (lambda: DosSchedule([DosBlock([[0, 2]]), 5]), TypeError, ("blocks[1] = 5",)),
    (lambda: DosSchedule(5), TypeError, ("blocks = 5",)),
    (lambda: DosSchedule(None), TypeError, ("blocks = None",)),
    (lambda: DosSchedule("abc"), TypeError, ("blocks = 'abc'",)),
    (lambda: DosSchedule({"intervals": [[0, 1]]}), TypeError, ("blocks = {",)),
    (lambda: DosSchedule(DosBlock([[0, 2]])), TypeError, ("as a list", "DosSchedule([DosBlock(...)])")),
    (lambda: DosSchedule().union(5), TypeError, ("other: got 5, expected a DosSchedule",)),
    (lambda: DosSchedule().flags("x", 1, 1), TypeError, ("steps: got 'x'",)),
    (lambda: DosSchedule().jammed(10, -1, 1), ValueError, ("n_agents: got -1",)),
    (lambda: DosSchedule([DosBlock([[0, 2]])]).validate("x", 1), TypeError, ("n_agents: got 'x'",)),
    (lambda: DosSchedule([DosBlock([[0, 2]])]).validate(2, 2, key=5), TypeError, ("key: got 5",)),
    (lambda: PeriodicDos(4, 1).jammed(2.5, 1, 1), TypeError, ("steps: got 2.5",)),
    (lambda: MarkovDos(0.1, 0.5).jammed(None, 1, 1), TypeError, ("steps: got None",)),
    (lambda: DosBlock("x"), ValueError, ("attack.dos.intervals",)),
    (lambda: DosBlock([[0, 2]], agents=5), ValueError, ("attack.dos.agents",)),
    (lambda: DosBlock([[0, 2]], key=5), TypeError, ("key",)),
    (lambda: PeriodicDos("x", 1), ValueError, ("attack.dos.period = 'x'",)),
    (lambda: RandomDos("a", "b"), ValueError, ("attack.dos.mean_on = 'a'",)),
    (lambda: RandomDos(5, 5, seed="x"), ValueError, ("attack.dos.seed = 'x'",)),
    (lambda: MarkovDos([1], 0.5), ValueError, ("attack.dos.p_jam = [1]",)),
    (lambda: random_dos(10, 5, 5, seed="x"), TypeError, ("seed: got 'x', expected an integer >= 0 or None",)),
    (lambda: random_dos(10, 5, 5, seed=-1), ValueError, ("seed: got -1",)),
    (lambda: random_dos(10, 5, 5, seed=1.5), TypeError, ("seed: got 1.5",)),
    (lambda: random_dos(10, 5, 5, agents="x"), ValueError, ("agents",)),
    (lambda: random_dos(10, 5, 5, components=[0.5]), ValueError, ("components",)),
    (lambda: PaperFDI("x"), ValueError, ("attack.fdi.period = 'x'",)),
    (lambda: PaperFDI().with_paper_phase("x"), ValueError, ("attack.fdi.phase = 'x'",)),
    (lambda: PaperFDI(gain=None), ValueError, ("attack.fdi.gain = None",)),
    (lambda: BiasFDI(None), ValueError, ("attack.fdi.value",)),
    (lambda: RampFDI({}), ValueError, ("attack.fdi.slope",)),
    (lambda: SineFDI(1, 0), ValueError, ("attack.fdi.period = 0",)),
    (lambda: NoiseFDI(bound=1, seed="x"), ValueError, ("attack.fdi.seed = 'x'",)),
    (lambda: ScalingFDI("x"), ValueError, ("attack.fdi.factor",)),
    (lambda: ReplayFDI("x"), ValueError, ("attack.fdi.record",)),
    (lambda: FunctionFDI(5), TypeError, ("fdi: expected a callable",)),
    (lambda: FunctionFDI(lambda k, y: y, signature=5), ValueError, ("signature = 5",)),
    (lambda: FDISum(5), TypeError, ("FDISum",)),
    (lambda: BiasFDI(1.0).mask("x", 2), TypeError, ("steps: got 'x'",)),
    (lambda: BiasFDI(1.0).scaled("x"), ValueError, ("factor",)),
    (lambda: DosSchedule([LONG]), TypeError, ("characters",)),
    (lambda: BiasFDI(LONG), ValueError, ("characters",)),
])
def test_attack_arguments_are_named_never_attribute_errors(make, exc, words):
    with pytest.raises(exc) as info:
        make()
    assert not isinstance(info.value, AttributeError)
    msg = _short(info.value)
    for w in words:
        assert w in msg, msg


def test_dos_schedule_still_takes_lists_tuples_and_iterables():
    a = DosSchedule([DosBlock([[0, 2]])])
    assert DosSchedule((DosBlock([[0, 2]]),)) == a == DosSchedule(b for b in [DosBlock([[0, 2]])])
    assert DosSchedule().blocks == [] and a.union(DosSchedule()).blocks == a.blocks


# ---------------------------------------------------------------------------------------------- user callables

def _agents(plant=None, fdi=None):
    base = rmfac.paper_scenario("leaderless", steps=10, attacks="none")
    plant = plant or rmfac.FunctionPlant(lambda y, u: 0.5 * y + 0.1 * u, n=2, m=2, n_agents=3)
    return base.replace(plant=plant, fdi=fdi) if fdi is not None else base.replace(plant=plant)


class LegacyFDI(rmfac.FDI):
    """An old-style FDI (only __call__) returning the wrong shape."""

    def __call__(self, k, y):
        return np.zeros(7)


@pytest.mark.parametrize("engine", ["batch", "control"])
@pytest.mark.parametrize("make, exc, words", [
    (lambda: _agents(rmfac.FunctionPlant(lambda y, u: np.zeros(3), n=2, m=2, n_agents=3)), ValueError,
     ("plant: f(y, u) of agent 0", "shape (3,)", "expected shape (2,)")),
    (lambda: _agents(rmfac.FunctionPlant(lambda y, u: None, n=2, m=2, n_agents=3)), TypeError,
     ("plant: f(y, u) of agent 0", "returned None", "(2,)")),
    (lambda: _agents(rmfac.FunctionPlant(lambda y, u: "ab", n=2, m=2, n_agents=3)), TypeError,
     ("plant", "returned 'ab'", "(2,)")),
    (lambda: _agents(fdi=FunctionFDI(lambda k, y: np.zeros(3))), ValueError,
     ("attack.fdi: the FDI callable delta(k, y_i) for agent 0", "shape (3,)", "expected shape (2,)")),
    (lambda: _agents(fdi=FunctionFDI(lambda k, i, y: [1.0], signature="kiy")), ValueError,
     ("delta(k, i, y_i)", "shape (1,)", "expected shape (2,)")),
    (lambda: _agents(fdi=lambda k, y: np.zeros(4)), ValueError, ("attack.fdi", "shape (4,)", "(2,)")),
    (lambda: _agents(fdi=FunctionFDI(lambda k, y: {"a": 1})), TypeError, ("attack.fdi", "{'a': 1}")),
    (lambda: _agents(fdi=LegacyFDI()), ValueError, ("attack.fdi: LegacyFDI(k, y)", "shape (7,)")),
])
def test_user_callable_of_the_wrong_shape_is_named(engine, make, exc, words):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with pytest.raises(exc) as info:
            rmfac.simulate(make(), engine=engine)
    msg = _short(info.value)
    assert "cannot reshape" not in msg
    for w in words:
        assert w in msg, msg


def test_vectorized_plant_of_the_wrong_shape():
    plant = rmfac.FunctionPlant(lambda y, u: np.zeros((3, 3)), n=2, m=2, n_agents=3, vectorized=True)
    with pytest.raises(ValueError, match=r"^plant: f\(y, u\) \(vectorized, all agents\) at step k = 0: returned an "
                                         r"array of shape \(3, 3\), expected shape \(3, 2\)"):
        rmfac.simulate(_agents(plant))


def test_same_size_other_layout_is_still_accepted():
    """A callable returning (1, n) for (n,) was reshaped before and still is."""
    plant = rmfac.FunctionPlant(lambda y, u: (0.5 * y + 0.1 * u)[None, :], n=2, m=2, n_agents=3)
    fdi = FunctionFDI(lambda k, y: [[0.01, 0.0]])
    for engine in ("batch", "control"):
        assert rmfac.simulate(_agents(plant, fdi), engine=engine).diverged_at is None


# ---------------------------------------------------------------------------------------------- warnings

def _record(fn):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn()
    return out, [(w.category, str(w.message), w.filename) for w in caught]


def _diverging():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rmfac.errors.GainRangeWarning)
        return {"l": rmfac.paper_scenario("leader-follower", steps=150, l=DIVERGING_L),
                "eta": rmfac.paper_scenario("leader-follower", steps=60).replace_controller(eta=1e5),
                "phi0": rmfac.paper_scenario("leader-follower", steps=60).replace_controller(
                    phi0=[[1e160, 0], [0, -1]])}


@pytest.mark.parametrize("engine", ["batch", "control"])
@pytest.mark.parametrize("case", ["l", "eta", "phi0"])
def test_a_diverging_run_gives_one_warning_and_nothing_from_numpy(tmp_path, engine, case):
    sc = _diverging()[case]

    def run():
        res = rmfac.simulate(sc, engine=engine)
        m = res.metrics
        res.metric_values(tail=0.5, tol=0.1)
        res.tracking_error()
        repr(res)
        back = rmfac.Result.load(res.save(tmp_path / "r.npz"))
        assert back.metrics["diverged_at"] == m["diverged_at"]
        return res, m

    (res, m), caught = _record(run)
    assert len(caught) == 1, caught
    category, message, filename = caught[0]
    assert category is RuntimeWarning and message.startswith("the run diverged at step k = ")
    assert filename == __file__                       # attributed to the caller, not to numpy
    assert res.diverged_at is not None and math.isnan(m["tail_max_xi"])
    if case == "phi0":                                # formerly a LinAlgError from eigvals on inf / NaN
        assert res.diverged_at == 1
        assert all(math.isnan(m[k]) for k in ("max_gamma_radius", "min_sigma_phi", "max_du"))


@pytest.mark.parametrize("metrics_only", [False, True])
def test_simulate_batch_with_diverging_variants_gives_no_numpy_warnings(metrics_only):
    """simulate_batch reports divergence in metrics["diverged_at"] (no warning of its own) and
    lets no NumPy warning out: here the gains are inside the theorem's intervals, so no warning at all."""
    sc = _diverging()["l"]

    def run():
        out = rmfac.simulate_batch(sc, overrides={"eta": [0.05, 0.1, 0.2, 0.5]}, seeds=[1, 2, 3, 4],
                                   metrics_only=metrics_only, chunk_size=3)
        if not metrics_only:
            for b in range(len(out)):
                assert len(out.result(b).metrics) == 15
        return out

    out, caught = _record(run)
    assert caught == []
    assert np.isfinite(out.metrics["diverged_at"]).sum() >= 2


def test_simulate_batch_phi0_overflow_agrees_with_result_metrics():
    sc = rmfac.paper_scenario("leader-follower", steps=40)
    phi0 = np.array([[[-1.0, 0], [0, -1]], [[1e160, 0], [0, -1]]])

    def run():
        out = rmfac.simulate_batch(sc, overrides={"phi0": phi0})
        return out, [out.result(b).metrics for b in range(2)]

    (out, ms), caught = _record(run)
    assert caught == []
    for k in ("max_gamma_radius", "min_sigma_phi", "max_du"):
        assert math.isnan(out.metrics[k][1]) and math.isnan(ms[1][k]) and math.isfinite(ms[0][k])


def test_montecarlo_of_a_diverging_scenario_gives_no_warnings():
    mc, caught = _record(lambda: montecarlo(_diverging()["l"], 6, seed=2))
    assert caught == [] and mc.summary["diverged"] >= 1
    mc.report()


def test_cli_simulate_with_a_huge_phi0_writes_a_result_not_a_traceback(tmp_path, capsys):
    with open(LF) as fh:
        text = fh.read()
    assert "phi0 = [[-1, 0], [0, -1]]" in text
    f = tmp_path / "phi0.toml"
    f.write_text(text.replace("phi0 = [[-1, 0], [0, -1]]", "phi0 = [[1e160, 0], [0, -1]]"))
    out = tmp_path / "r.npz"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rmfac.errors.GainRangeWarning)
        assert main(["simulate", str(f), "--steps", "40", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err and "LinAlgError" not in cap.err
    assert [line for line in cap.err.splitlines() if line.startswith("rmfac: warning:")] == [
        "rmfac: warning: the run diverged at step k = 1 (non-finite y or |y| > 1e6); arrays hold NaN from there on"]
    assert "diverged at = 1" in cap.out
    res = rmfac.Result.load(out)
    assert res.diverged_at == 1 and math.isnan(res.metrics["max_gamma_radius"])


def test_metric_values_arguments():
    res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=20))
    with pytest.raises(TypeError, match=r"^tail: got 'x', expected a fraction"):
        res.metric_values(tail="x")
    with pytest.raises(ValueError, match=r"^tol: got -1, expected a positive number"):
        res.metric_values(tol=-1)
