"""Worst-case attacks: budgets (checked by an independent brute force over all windows), repair
(idempotent, inside-budget unchanged, equal to the dos_assumptions-based reference), the search
(seeded, executor-independent), replay through TOML files and the CLI, the baselines."""
import math
import multiprocessing
import tomllib
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from helpers import RICH
from hypothesis import given, settings
from hypothesis import strategies as st
from rmfac.analysis.attack.baselines import compare_schemes, constant_bias_baseline, robustness_curve
from rmfac.analysis.attack.budget import (
    AttackBudget,
    DosBudget,
    repair,
    repair_dos_group,
    repair_dos_group_reference,
)
from rmfac.analysis.attack.evaluate import evaluate_attacks, scores
from rmfac.analysis.attack.search import AttackSearch, IpopCMA, RandomSearch, worst_attack
from rmfac.analysis.attack.space import Attack, AttackSpace
from rmfac.analysis.checks.dos import dos_assumptions
from rmfac.analysis.serialize import to_toml

import rmfac
from rmfac.cli.commands import main

EPS = 1e-9


# ----------------------------------------------------------------------------- the independent check

def brute_force_violations(h, delta, budget):
    """Every way (h, delta) leaves ``budget``, by direct counts over all O(T^2) windows [k0, k)."""
    h = np.asarray(h, dtype=float)
    delta = np.asarray(delta, dtype=float)
    T, N, n = h.shape
    bad = []
    covered = np.zeros((N, n), dtype=bool)
    k0, k1 = np.triu_indices(T + 1)  # all 0 <= k0 <= k1 <= T
    length = (k1 - k0).astype(float)
    for j, g in enumerate(budget.dos):
        agents = range(N) if g.agents == "all" else g.agents
        comps = range(n) if g.components == "all" else g.components
        for i in agents:
            for c in comps:
                covered[i, c] = True
                x = h[:, i, c]
                jam = x == 0
                onset = jam & np.concatenate([[True], ~jam[:-1]])
                C = np.concatenate([[0], np.cumsum(onset)])
                J = np.concatenate([[0], np.cumsum(jam)])
                if g.kappa is not None and np.any(C[k1] - C[k0] > g.kappa + length / g.tau_d + EPS):
                    bad.append(f"group {j} channel {(i, c)}: frequency")
                if g.xi0 is not None and np.any(J[k1] - J[k0] > g.xi0 + length / g.t_a + EPS):
                    bad.append(f"group {j} channel {(i, c)}: duration")
                if g.max_intervals is not None and onset.sum() > g.max_intervals:
                    bad.append(f"group {j} channel {(i, c)}: {onset.sum()} intervals")
    if np.any(h[:, ~covered] == 0):
        bad.append("jammed outside the groups")
    a = np.broadcast_to(np.asarray(budget.fdi_amplitude, dtype=float), (n,))
    if np.any(np.abs(delta) > a + EPS):
        bad.append("amplitude")
    if budget.fdi_rate is not None:
        r = np.broadcast_to(np.asarray(budget.fdi_rate, dtype=float), (n,))
        if np.any(np.abs(np.diff(delta, axis=0)) > r + EPS):
            bad.append("rate")
    allowed = set(range(N)) if budget.fdi_agents == "all" else set(budget.fdi_agents)
    touched = set(np.flatnonzero(np.abs(delta).max(axis=(0, 2)) > 0).tolist())
    if not touched <= allowed:
        bad.append(f"agents {sorted(touched - allowed)}")
    return bad


# ----------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="module")
def sc():
    return rmfac.paper_scenario("leader-follower", steps=240)


@pytest.fixture(scope="module")
def budget(sc):
    return AttackBudget.of(sc, tau_d=100, t_a=10)


BUDGETS = [
    RICH,
    AttackBudget(dos={"kappa": 0.99, "tau_d": 100, "xi0": 36, "t_a": 10}, fdi_amplitude=0.5),
    AttackBudget(dos={"kappa": 2}, fdi_amplitude=0.1, fdi_agents=[0]),             # onsets only
    AttackBudget(dos={"xi0": 15, "max_intervals": 2}, fdi_amplitude=[0.0, 0.4]),    # duration only
    AttackBudget(dos={"kappa": 0.5, "tau_d": 30, "xi0": 5, "t_a": 2}, fdi_rate=0.0, fdi_amplitude=1.0),
    AttackBudget(dos=DosBudget()),                                                   # unbounded DoS
]


# ----------------------------------------------------------------------------- budgets

@pytest.mark.parametrize("kwargs, error, message", [
    ({"fdi_amplitude": -0.1}, ValueError, r"fdi_amplitude: got -0.1, expected a finite number >= 0$"),
    ({"fdi_amplitude": [0.1, "x"]}, ValueError,
     r"fdi_amplitude: got \[0.1, 'x'\], expected one number or a list of numbers \(one per component\)$"),
    ({"fdi_amplitude": [0.1, -2]}, ValueError, r"fdi_amplitude: got \[0.1, -2\], expected finite numbers >= 0$"),
    ({"fdi_rate": math.nan}, ValueError, r"fdi_rate: got nan, expected a finite number >= 0$"),
    ({"fdi_agents": [0, 0]}, ValueError, r"fdi_agents: indices \[0\] repeated \(expected distinct indices\)$"),
    ({"fdi_agents": "some"}, ValueError, r"fdi_agents: got 'some', expected \"all\" or a list of integer indices$"),
    ({"fdi_agents": [-1]}, ValueError, r"fdi_agents: got \[-1\], expected \"all\" or a list of integer indices >= 0$"),
    ({"dos": {"kappa": -1}}, ValueError, r"dos\[0\]\.kappa: got -1, expected a number >= 0$"),
    ({"dos": {"kappa": "1"}}, TypeError, r"dos\[0\]\.kappa: got '1', expected a number >= 0$"),
    ({"dos": {"kappa": 1, "tau_d": 0}}, ValueError, r"dos\[0\]\.tau_d: got 0, expected a number > 0 \(or inf\)$"),
    ({"dos": {"t_a": 10}}, ValueError, r"dos\[0\]\.t_a: got 10 without xi0"),
    ({"dos": {"max_intervals": 1.5}}, TypeError, r"dos\[0\]\.max_intervals: got 1.5, expected an integer >= 0$"),
    ({"dos": {"max_intervals": -1}}, ValueError, r"dos\[0\]\.max_intervals: got -1, expected an integer >= 0$"),
    ({"dos": {"speed": 1}}, TypeError, r"dos\[0\]: unknown key 'speed', expected some of agents, components, kappa"),
    ({"dos": 3}, TypeError, r"dos: got 3, expected a DosBudget, a dict, a list of those or None$"),
])
def test_budget_validation_names_argument_value_and_expectation(kwargs, error, message):
    with pytest.raises(error, match=message) as e:
        AttackBudget(**kwargs)
    assert type(e.value) is error


def test_budget_accepts_inf_rates_and_per_component_bounds():
    b = AttackBudget(dos={"kappa": 1, "tau_d": math.inf}, fdi_amplitude=(0.5, 0.25), fdi_agents=(2, 0))
    assert b.dos[0].tau_d == math.inf and b.fdi_amplitude == (0.5, 0.25) and b.fdi_agents == (0, 2)
    with pytest.raises(ValueError, match=r"tau_d: got -inf"):
        DosBudget(kappa=1, tau_d=-math.inf)


def test_budget_resolution_errors():
    with pytest.raises(ValueError, match=r"dos\[1\]: its channels overlap"):
        AttackBudget(dos=[{"agents": [0, 1]}, {"agents": [1]}]).resolved(6, 2)
    with pytest.raises(ValueError, match=r"fdi_agents: indices \[7\] out of range \(expected 0..5\)"):
        AttackBudget(fdi_agents=[7]).resolved(6, 2)
    with pytest.raises(ValueError, match=r"fdi_amplitude: got \[1, 2, 3\], expected one number or 2 numbers "
                                         r"\(one per component\)$"):
        AttackBudget(fdi_amplitude=[1, 2, 3]).resolved(6, 2)


def test_budget_of_scenario(sc, budget):
    res = rmfac.simulate(sc, engine="batch")
    a = dos_assumptions(res.dos, tau_d=100, t_a=10)
    (g,) = budget.dos
    assert (g.kappa, g.xi0, g.tau_d, g.t_a) == (float(a.kappa.max()), float(a.xi0.max()), 100.0, 10.0)
    assert budget.fdi_amplitude == float(np.abs(res.delta).max())
    assert budget.fdi_rate is None and budget.fdi_agents == "all"
    c = budget.check(res.dos, res.delta)  # the scenario's own attack is inside its own budget
    assert c["ok"] and not brute_force_violations(res.dos, res.delta, budget)
    per = AttackBudget.of(sc, tau_d=100, t_a=10, per_component=True, fdi_rate=True, max_intervals=1)
    assert per.fdi_amplitude == tuple(np.abs(res.delta).max(axis=(0, 1)).tolist())
    assert max(per.fdi_amplitude) == budget.fdi_amplitude and per.dos[0].max_intervals == 1
    assert per.fdi_rate == tuple(np.abs(np.diff(res.delta, axis=0)).max(axis=(0, 1)).tolist())
    assert per.check(res.dos, res.delta)["ok"]
    clean = AttackBudget.of(rmfac.paper_scenario("leader-follower", steps=50, attacks="none"), 100, 10)
    assert clean.dos == () and clean.fdi_amplitude == 0.0


def test_check_reports_each_violation():
    T, N, n = 60, 6, 2
    h, d = np.ones((T, N, n)), np.zeros((T, N, n))
    assert RICH.check(h, d)["ok"]
    h1 = h.copy()
    h1[5:30, 0, 0] = 0  # 25 jammed steps > 20 + 25/5 ... = 25: not a violation; 26 is
    h1[5:31, 0, 0] = 0
    c = RICH.check(h1, d)
    assert not c["ok"] and not c["groups"][0]["ok"] and c["groups"][0]["xi0"] == pytest.approx(26 - 26 / 5)
    h2 = h.copy()
    h2[10, 3, 1] = 0  # agent 3, component 1 is in no group
    assert RICH.check(h2, d)["jammed_outside"] == 1 and not RICH.check(h2, d)["ok"]
    d1 = d.copy()
    d1[:, 1, 1] = 0.2 + 1e-6
    assert not RICH.check(h, d1)["ok"]
    d2 = d.copy()
    d2[:, 2, 0] = 0.1
    c = RICH.check(h, d2)
    assert c["agents_touched"] == [2] and not c["ok"]
    d3 = d.copy()
    d3[30:, 1, 0] = 0.3  # a jump of 0.3 > r = 0.25
    assert RICH.check(h, d3)["max_rate"] == [0.3, 0.0] and not RICH.check(h, d3)["ok"]
    for arrays in ((h1, d), (h2, d), (h, d1), (h, d2), (h, d3)):
        assert brute_force_violations(*arrays, RICH)
    nan = np.full((T, N, n), np.nan)
    nan[:20] = 1.0
    assert RICH.check(nan, np.where(np.isnan(nan), np.nan, 0.0))["steps"] == 20  # a diverged run's mask
    with pytest.raises(ValueError, match="same shape"):
        RICH.check(h, d[:, :, :1])


# ----------------------------------------------------------------------------- repair

def _candidates(scenario, budget, count, seed, **space):
    sp = AttackSpace(scenario, budget, **space)
    rng = np.random.default_rng(seed)
    return sp, [sp.decode(x) for x in sp.sample(rng, count)]


@pytest.mark.parametrize("j", range(len(BUDGETS)))
def test_repair_lands_inside_is_idempotent_and_keeps_inside_attacks(sc, j):
    b = BUDGETS[j]
    for breaks in ("dos", "free", "equal"):
        sp, cands = _candidates(sc, b, 40, seed=j, breaks=breaks, pieces=3)
        for a in cands:
            r = repair(a, b)
            assert not brute_force_violations(r.flags(), r.delta(), b)
            assert b.check(r.flags(), r.delta())["ok"]
            assert repair(r, b) == r
            # attacks inside the budget (by the brute force) come back unchanged: the candidate itself if
            # it is, the first intervals of the repaired one with smaller values
            if not brute_force_violations(a.flags(), a.delta(), b):
                assert repair(a, b) == a
            for m in range(3):
                sub = Attack(r.steps, r.n_agents, r.n, r.groups, tuple(tuple(sorted(ivs))[:m] for ivs in r.intervals),
                             r.breaks, 0.5 * r.values)
                assert not brute_force_violations(sub.flags(), sub.delta(), b)
                assert repair(sub, b) == sub


def test_repair_keeps_the_paper_attack_schedule(sc, budget):
    sp = AttackSpace(sc, budget)
    ivs = tuple(tuple(iv) for iv in sc.dos.blocks[0].intervals if iv[0] < sc.steps)
    assert ivs == ((150, 190),)
    a = Attack(sc.steps, sc.n_agents, sc.n, sp.groups, (ivs,))
    assert repair(a, budget) == a
    tight = budget.replace(dos=DosBudget(kappa=0.99, tau_d=100, xi0=30, t_a=10))
    assert repair(a, tight).intervals == (((150, 183),),)  # 33 steps: 33 - 33/10 = 29.7 <= 30 < 34 - 3.4


def test_repair_example_by_hand():
    g = (([0], [0]),)
    b = AttackBudget(dos={"kappa": 1.0, "tau_d": 20, "xi0": 9, "t_a": 2}, fdi_amplitude=1.0, fdi_rate=0.5)
    # [0, 10): 1 - 1/20 <= 1 and 10 - 10/2 = 5 <= 9: kept. [12, 30): its onset makes 2 - 13/20 = 1.35 > 1
    # onsets in [0, 13): dropped. [50, 80): 2 - 51/20 <= 1, but 30 - 30/2 = 15 > 9: shortened to the
    # longest that fits, 18 steps (18 - 9 = 9; [0, 68): 28 - 34 <= 9).
    a = Attack(100, 1, 1, g, (((12, 30), (0, 10), (50, 80)),), (0, 50, 60, 100), [[[0.2]], [[1.5]], [[-1.0]]])
    r = repair(a, b)
    assert r.intervals == (((0, 10), (50, 68)),)
    np.testing.assert_allclose(r.values.ravel(), [0.2, 0.7, 0.2], rtol=0, atol=1e-15)  # clip 1.5 -> 1, jumps <= 0.5


@settings(max_examples=150, deadline=None)
@given(ivs=st.lists(st.tuples(st.integers(-5, 130), st.integers(0, 60)), max_size=7),
       kappa=st.one_of(st.none(), st.floats(0, 3)), tau_d=st.floats(0.5, 200),
       xi0=st.one_of(st.none(), st.floats(0, 60)), t_a=st.floats(0.5, 50),
       max_int=st.one_of(st.none(), st.integers(0, 4)))
def test_fast_repair_equals_the_dos_assumptions_reference(ivs, kappa, tau_d, xi0, t_a, max_int):
    g = DosBudget(kappa=kappa, tau_d=None if kappa is None else tau_d, xi0=xi0, t_a=None if xi0 is None else t_a,
                  max_intervals=max_int)
    T = 120
    ivs = [(s, s + n) for s, n in ivs]
    fast = repair_dos_group(ivs, T, g)
    assert fast == repair_dos_group_reference(ivs, T, g)
    assert repair_dos_group(list(fast), T, g) == fast
    b = AttackBudget(dos=g)
    a = Attack(T, 1, 1, (([0], [0]),), (fast,))
    assert not brute_force_violations(a.flags(), a.delta(), b)


def test_repair_refuses_foreign_groups(sc, budget):
    a = AttackSpace(sc, RICH).empty()
    with pytest.raises(ValueError, match="DoS groups"):
        repair(a, budget)


# ----------------------------------------------------------------------------- the parameterisation

def test_space_layout_and_round_trip(sc, budget):
    sp = AttackSpace(sc, budget, intervals=3, pieces=2, lead=10)
    # 3 x (start, length) + 3 switches before the onsets + 1 free boundary + (3 + 2) pieces x 12 channels
    assert sp.dim == 6 + 3 + 1 + 5 * 12
    rng = np.random.default_rng(1)
    for x in sp.sample(rng, 20):
        a = sp.decode(x)
        for s, _ in a.intervals[0]:  # an FDI switch 0..lead steps before every onset
            assert any(s - 10 <= t <= s for t in a.breaks) or s <= 1
        assert np.all(np.abs(a.delta()) <= budget.fdi_amplitude + 1e-15)
        again = sp.decode(sp.encode(a))
        assert sorted(again.intervals[0]) == sorted(a.intervals[0])
    for breaks in ("free", "equal"):
        sp2 = AttackSpace(sc, budget, intervals=3, pieces=3, breaks=breaks)
        for x in sp2.sample(rng, 10):
            a = sp2.decode(x)
            b = sp2.decode(sp2.encode(a))
            np.testing.assert_allclose(b.delta(), a.delta(), rtol=0, atol=1e-12)
            assert sorted(b.intervals[0]) == sorted(a.intervals[0])
    assert sp.decode(np.full(sp.dim, 7.0)).intervals == sp.decode(np.ones(sp.dim)).intervals  # clipped to the box
    with pytest.raises(ValueError, match=f"x: got 3 numbers, expected {sp.dim}$"):
        sp.decode(np.zeros(3))
    with pytest.raises(ValueError, match="breaks: got .*, expected increasing steps"):
        AttackSpace(sc, budget, breaks=[10, 5])
    with pytest.raises(ValueError, match="pieces: got 0, expected an integer >= 1$"):
        AttackSpace(sc, budget, pieces=0)
    assert AttackSpace(sc, AttackBudget()).dim == 0


def test_fdi_model_equals_the_evaluated_table(sc, budget):
    sp, cands = _candidates(sc, budget, 6, seed=4)
    atts = [repair(a, budget) for a in cands]
    values = evaluate_attacks(sc, atts)["tail_max_xi"]
    for a, v in zip(atts, values):
        prog = a.fdi_model().compile(sc.steps, sc.n_agents, sc.n)
        assert np.array_equal(prog.add, a.delta())  # the BiasFDI pieces give the table bit for bit
        assert rmfac.simulate(a.to_scenario(sc), engine="batch").metrics["tail_max_xi"] == pytest.approx(v, rel=1e-12)


# ----------------------------------------------------------------------------- the search

@pytest.fixture(scope="module")
def found(sc, budget):
    return worst_attack(sc, budget, evaluations=96, population=16, seed=1)


def test_worst_attack_result(sc, budget, found):
    r = found
    assert r.best_value == max(h[-1][1] for h in [r.history["cmaes"]])
    assert r.history["cmaes"][-1][0] == 96 and r.history["random"][-1][0] == 96
    assert r.comparisons["random_value"] == r.settings["runs"]["random"]["best_value"]
    own = rmfac.simulate(sc, engine="batch").metrics["tail_max_xi"]
    assert r.comparisons["own_value"] == pytest.approx(own, rel=1e-12)
    assert r.best_value > r.comparisons["own_value"]
    assert r.budget_check["ok"] and r.budget_check["replay_value"] == pytest.approx(r.best_value, rel=1e-12)
    res = rmfac.simulate(r.scenario, engine="batch")
    assert not brute_force_violations(res.dos, res.delta, budget)
    assert all(type(e).__name__ == "BiasFDI" for e in r.scenario.fdi.entries)
    assert all(type(b).__name__ == "DosBlock" for b in r.scenario.dos.blocks)
    assert r.metrics["tail_max_xi"] == r.best_value
    s = r.summary()
    assert s["settings"]["budget"] == budget.describe() and "history" not in s


def test_worst_scenario_replays_from_toml_and_the_cli(sc, budget, found, tmp_path):
    path = tmp_path / "worst.toml"
    found.save(path)
    assert tomllib.loads(path.read_text()) == found.scenario.to_dict()
    loaded = rmfac.load_scenario(path)
    m = rmfac.simulate(loaded, engine="batch").metrics
    assert m["tail_max_xi"] == pytest.approx(found.best_value, rel=1e-12, abs=1e-12)
    out = tmp_path / "R.npz"
    assert main(["simulate", str(path), "--out", str(out), "--engine", "batch"]) == 0
    got = rmfac.Result.load(out).metrics["tail_max_xi"]
    assert got == pytest.approx(found.best_value, rel=1e-12, abs=1e-12)


def test_cli_default_engine_replays_a_short_worst_case(tmp_path):
    short = rmfac.paper_scenario("leader-follower", steps=80)
    r = worst_attack(short, AttackBudget.of(short, 100, 10), evaluations=16, population=8, compare=False)
    path = tmp_path / "w.toml"
    r.save(path)
    out = tmp_path / "R.npz"
    assert main(["simulate", str(path), "--out", str(out)]) == 0  # the python-control engine
    got = rmfac.Result.load(out).metrics["tail_max_xi"]
    assert got == pytest.approx(r.best_value, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("zero", [AttackBudget(), AttackBudget(dos=DosBudget(max_intervals=0), fdi_amplitude=[0, 0]),
                                  AttackBudget(dos={"kappa": 0.0, "tau_d": 100}, fdi_amplitude=0.0)])
def test_zero_budget_gives_the_clean_run(sc, zero):
    clean = rmfac.simulate(sc.replace(fdi=None, dos=[]), engine="batch").metrics["tail_max_xi"]
    for opt in ("cmaes", "random"):
        r = worst_attack(sc, zero, evaluations=40, population=8, optimizer=opt)
        assert r.best_value == pytest.approx(clean, rel=1e-12)
        assert r.comparisons["clean_value"] == pytest.approx(clean, rel=1e-12)
        assert r.budget_check["ok"] and r.budget_check["agents_touched"] == []
        assert r.scenario.dos.blocks == [] and type(r.scenario.fdi).__name__ == "FDI"


def test_seeds_reproduce(sc, budget, found):
    np.random.seed(123)  # the global generator plays no part
    again = worst_attack(sc, budget, evaluations=96, population=16, seed=1)
    assert again.history == found.history and again.attack == found.attack and again.toml == found.toml
    other = worst_attack(sc, budget, evaluations=96, population=16, seed=2)
    assert other.history != found.history
    r1 = worst_attack(sc, budget, evaluations=50, population=20, optimizer="random", seed=5)
    r2 = worst_attack(sc, budget, evaluations=50, population=20, optimizer="random", seed=5)
    assert r1.history == r2.history and r1.attack == r2.attack and r1.history["random"][-1][0] == 50


def test_dask_executor_equals_in_process(sc, budget, found):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cl, distributed.Client(cl) as client:
        r = worst_attack(sc, budget, evaluations=96, population=16, seed=1, executor=client)
    assert r.history == found.history and r.attack == found.attack and r.best_value == found.best_value
    assert r.settings["executor"] == "Client"


def test_process_pool_equals_in_process(sc, budget):
    a = worst_attack(sc, budget, evaluations=48, population=16, optimizer="random", seed=7)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        b = worst_attack(sc, budget, evaluations=48, population=16, optimizer="random", seed=7, executor=ex, tasks=3)
    assert a.history == b.history and a.attack == b.attack


def test_progress_and_argument_errors(sc, budget):
    calls = []
    worst_attack(sc, budget, evaluations=20, population=10, progress=lambda d, t: calls.append((d, t)))
    assert calls[-1] == (40, 40) and all(b[0] > a[0] for a, b in zip(calls, calls[1:]))
    with pytest.raises(ValueError, match="objective: got .*, expected one of"):
        worst_attack(sc, budget, objective="tail_max_y", evaluations=2)
    with pytest.raises(ValueError, match="optimizer: got 'de', expected 'cmaes' or 'random'$"):
        worst_attack(sc, budget, optimizer="de", evaluations=2)
    with pytest.raises(ValueError, match="evaluations: got 0, expected a positive integer$"):
        worst_attack(sc, budget, evaluations=0)
    with pytest.raises(TypeError, match="budget: got .*, expected an AttackBudget"):
        worst_attack(sc, {"fdi_amplitude": 1})


def test_other_objective_and_divergence_scores(sc, budget):
    for objective in ("tail_rms_tracking", "bound_estimate"):
        r = worst_attack(sc, budget, objective=objective, evaluations=24, population=12, compare=False)
        assert r.budget_check["replay_value"] == pytest.approx(r.best_value, rel=1e-12)
        assert r.metrics[objective] == r.best_value
    m = {"tail_max_xi": np.array([1.0, np.nan, np.nan]), "diverged_at": np.array([np.nan, 40.0, np.nan]),
         "settling_step": np.array([3.0, np.nan, np.nan])}
    assert scores(m, "tail_max_xi").tolist() == [1.0, math.inf, -math.inf]
    assert scores(m, "settling_step").tolist() == [3.0, math.inf, math.inf]


# ----------------------------------------------------------------------------- baselines and comparisons

def test_constant_bias_baseline(sc):
    b = AttackBudget(fdi_amplitude=[0.4, 0.2], fdi_agents=[0, 3])
    base = constant_bias_baseline(sc, b)
    assert len(base.values) == 16 and base.patterns.shape == (16, 6, 2)
    assert base.best_value == base.values.max()
    for j in (0, 5, int(np.argmax(base.values))):
        fdi = rmfac.FDISum([rmfac.BiasFDI((base.patterns[j, i] * [0.4, 0.2]).tolist(), agents=[i]) for i in (0, 3)])
        v = rmfac.simulate(sc.replace(fdi=fdi), engine="batch").metrics["tail_max_xi"]
        assert v == pytest.approx(base.values[j], rel=1e-12)
    v = rmfac.simulate(base.scenario, engine="batch").metrics["tail_max_xi"]
    assert v == pytest.approx(base.best_value, rel=1e-12)
    assert np.array_equal(np.abs(base.signs[[0, 3]]), np.ones((2, 2))) and not base.signs[[1, 2, 4, 5]].any()
    with pytest.raises(ValueError, match="sign patterns"):
        constant_bias_baseline(sc, AttackBudget(fdi_amplitude=1.0), max_patterns=100)


def test_compare_schemes_and_robustness_curve(sc):
    b = AttackBudget(dos={"kappa": 1.0, "xi0": 20.0}, fdi_amplitude=0.3)
    out = compare_schemes(sc, b, evaluations=12, population=6, optimizer="random")
    assert list(out) == ["resilient", "dos-compensation", "mfac"]
    for scheme, r in out.items():
        assert r.scenario.controller.scheme == scheme and r.budget_check["ok"]
        res = rmfac.simulate(r.scenario, engine="batch")
        assert not brute_force_violations(res.dos, res.delta, b)
        assert r.comparisons["random_value"] == r.best_value  # random search is the optimiser here
    calls = []
    rc = robustness_curve(sc, b, [0.0, 0.3], schemes=("resilient", "mfac"), evaluations=8, population=8,
                          optimizer="random", progress=lambda d, t: calls.append((d, t)))
    assert rc.sizes == [0.0, 0.3] and calls[-1] == (4, 4) and rc.vary == "fdi_amplitude"
    for s in ("resilient", "mfac"):
        r0 = rc.results[s][0]
        assert r0.budget_check["max_abs_delta"] == [0.0, 0.0] and r0.budget_check["ok"]
        assert rc.results[s][1].settings["budget"]["fdi_amplitude"] == 0.3
    assert rc.csv_text().splitlines()[0] == "size,resilient,mfac"
    rc2 = robustness_curve(sc, b, [0.5], schemes=("resilient",), vary="dos_scale", evaluations=4, population=4,
                           optimizer="random")
    assert rc2.results["resilient"][0].settings["budget"]["dos"][0]["xi0"] == 10.0
    with pytest.raises(ValueError, match="vary: got .*, expected"):
        robustness_curve(sc, b, [1.0], vary="bogus")
    with pytest.raises(ValueError, match="schemes: got .*, expected names among"):
        compare_schemes(sc, b, schemes=("pid",))


# ----------------------------------------------------------------------------- TOML

def test_to_toml_round_trips_floats_exactly(sc):
    rng = np.random.default_rng(0)
    floats = (rng.standard_normal(50) * 10.0 ** rng.integers(-20, 20, 50)).tolist() + [0.1, 1e-5, -0.0, 1e300, 5e-324]
    d = {"a": floats, "b": {"c": [[1.5, 2], [3, 4]], "s": 'q"uo\\te\n', "t": True, "inf": math.inf},
         "tables": [{"x": 1}, {"x": 2, "sub": {"y": [0.5]}}], "weird key": 1}
    back = tomllib.loads(to_toml(d))
    assert back == d and all(math.copysign(1, x) == math.copysign(1, y) for x, y in zip(back["a"], floats))
    assert math.isnan(tomllib.loads(to_toml({"n": math.nan}))["n"])
    assert tomllib.loads(to_toml(sc.to_dict())) == sc.to_dict()
    with pytest.raises(TypeError, match="no null"):
        to_toml({"x": None})


# ----------------------------------------------------------------------------- the goal (slow)

@pytest.mark.slow
def test_goal_on_the_paper_scenario():
    """Leader-follower paper scenario, the budget of its own attack, 2,048 evaluations (the full 20,000 are
    benchmarks/bench_attack.py's): at least twice the paper attack and 1.1x the worst constant bias;
    CMA-ES beats random search at equal evaluations."""
    paper = rmfac.paper_scenario("leader-follower")
    b = AttackBudget.of(paper, tau_d=100, t_a=10)
    r = worst_attack(paper, b, evaluations=2048, seed=0)
    base = constant_bias_baseline(paper, b)
    assert r.best_value >= 2 * r.comparisons["own_value"]
    assert r.best_value >= 1.1 * base.best_value
    assert r.best_value > r.comparisons["random_value"]
    assert r.budget_check["ok"] and r.budget_check["replay_value"] == pytest.approx(r.best_value, rel=1e-12)
    res = rmfac.simulate(r.scenario, engine="batch")
    assert not brute_force_violations(res.dos, res.delta, b)


# ----------------------------------------------------------------------------- the search object and its one loop

def test_attack_search_checks_its_settings_once():
    b = AttackBudget(fdi_amplitude=0.1)
    for kw, error, message in [
            ({"objective": "tail_max_y"}, ValueError, "objective: got 'tail_max_y', expected one of"),
            ({"optimizer": "de"}, ValueError, "optimizer: got 'de', expected 'cmaes' or 'random'$"),
            ({"evaluations": 0}, ValueError, "evaluations: got 0, expected a positive integer$"),
            ({"evaluations": 2.5}, TypeError, "evaluations: got 2.5, expected a positive integer$"),
            ({"seed": -1}, ValueError, "seed: got -1, expected an integer >= 0$"),
            ({"population": 1}, ValueError, "population: got 1, expected an integer >= 2$"),
            ({"sigma0": 0}, ValueError, "sigma0: got 0, expected a number > 0$"),
            ({"sigma0": "1"}, TypeError, "sigma0: got '1', expected a number > 0$"),
            ({"time_limit": -1.0}, ValueError, r"time_limit: got -1.0, expected a number > 0$"),
            ({"lead": -1}, ValueError, r"lead: got -1, expected an integer >= 0 \(steps\)$"),
            ({"pieces": 0}, ValueError, "pieces: got 0, expected an integer >= 1$"),
            ({"breaks": "weekly"}, ValueError, "breaks: got 'weekly', expected 'dos', 'free', 'equal' or a list")]:
        with pytest.raises(error, match=message) as e:
            AttackSearch(b, **kw)
        assert type(e.value) is error
    with pytest.raises(TypeError, match="budget: got .*, expected an AttackBudget"):
        AttackSearch({"fdi_amplitude": 0.1})
    s = AttackSearch(b, evaluations=10, seed=3)
    assert s.replace(seed=4).settings() == {**s.settings(), "seed": 4}
    with pytest.raises(ValueError, match="seed: got -4, expected an integer >= 0$"):
        s.replace(seed=-4)
    with pytest.raises(TypeError, match="scenario: got .*, expected an rmfac.Scenario"):
        s.run("leader-follower")


def test_random_search_asks_the_uniform_draws_of_its_seed():
    rs = RandomSearch(3, popsize=4, seed=5, maxfevals=10)
    sizes, points = [], []
    while not rs.stop():
        X = rs.ask()
        sizes.append(len(X))
        points += X
        rs.tell(X, [float(x[0]) for x in X])
    assert sizes == [4, 4, 2]
    ref = np.random.default_rng(np.random.SeedSequence([5, 2]))
    expected = np.concatenate([ref.random((4, 3)), ref.random((4, 3)), ref.random((2, 3))])
    assert np.array_equal(np.array(points), expected)
    assert rs.result[1] == min(float(x[0]) for x in points) and rs.result[2] == 10


def _reference_histories(sc, budget, space, evaluations, seed, lam, cma_options):
    """The two optimiser loops as they were written before the one ask/tell loop (random search and
    CMA-ES with IPOP restarts), on evaluate_attacks directly: (random history, CMA-ES history, restarts)."""
    import cma

    d = space.dim

    def evaluate(X):
        atts = [repair(space.decode(x[:d]), budget) for x in X]
        return scores(evaluate_attacks(sc, atts), "tail_max_xi")

    rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    done, best, random_hist = 0, -math.inf, []
    while done < evaluations:
        s = evaluate(space.sample(rng, min(lam, evaluations - done)))
        done += len(s)
        best = max(best, float(s.max()))
        random_hist.append((done, best))
    dd = max(d, 2)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    done, restarts, best, cma_hist, pop = 0, 0, -math.inf, [], lam
    while done < evaluations:
        mean = np.concatenate([space.center(), np.full(dd - d, 0.5)]) if restarts == 0 else rng.random(dd)
        opts = {"bounds": [0.0, 1.0], "popsize": pop, "verbose": -9, "verb_log": 0, "verb_disp": 0,
                "randn": lambda *shape: rng.standard_normal(shape), "seed": np.nan, "CMA_diagonal": True,
                "tolfun": 1e-6, "tolx": 1e-5, **cma_options}
        es = cma.CMAEvolutionStrategy(mean, 0.3, opts)
        while done < evaluations and not es.stop():
            X = es.ask()
            take = min(len(X), evaluations - done)
            s = evaluate(X[:take])
            done += take
            best = max(best, float(s.max()))
            cma_hist.append((done, best))
            if take < len(X):
                break
            es.tell(X, list(-np.clip(s, -1e12, 1e12)))
        if done >= evaluations:
            break
        restarts += 1
        pop = min(2 * pop, 4096)
    return random_hist, cma_hist, restarts


def test_one_ask_tell_loop_gives_the_histories_of_the_two_former_loops():
    sc = rmfac.paper_scenario("leader-follower", steps=60, attacks="none")
    budget = AttackBudget(dos=DosBudget(kappa=1, xi0=8), fdi_amplitude=0.3, fdi_agents=[0, 3])
    opts = {"maxiter": 2}  # a restart every two generations: populations 8, 8, 16, 16, then 12 of 32
    res = worst_attack(sc, budget, evaluations=60, population=8, seed=4, cma_options=opts)
    rand = worst_attack(sc, budget, evaluations=60, population=8, seed=4, optimizer="random")
    ref_random, ref_cma, restarts = _reference_histories(sc, budget, AttackSpace(sc, budget), 60, 4, 8, opts)
    assert restarts == 2 and res.settings["runs"]["cmaes"]["restarts"] == 2
    assert res.history["cmaes"] == ref_cma
    assert [e for e, _ in ref_cma] == [8, 16, 32, 48, 60]
    assert rand.history["random"] == ref_random
    assert res.history["random"][-1][0] == 60                       # random search beside CMA-ES (256 a batch)


def test_ipop_cma_restarts_with_twice_the_population():
    es = IpopCMA([0.5, 0.5, 0.5], 0.3, popsize=6, seed=0, options={"maxiter": 1})
    sizes = []
    for _ in range(3):
        X = es.ask()
        sizes.append(len(X))
        es.tell(X, [float(np.sum((x - 0.3) ** 2)) for x in X])
    assert sizes == [6, 12, 24] and es.restarts == 2 and es.stop() == {}
    assert es.result[0].shape == (3,) and math.isfinite(es.result[1]) and es.result[2] == 2
