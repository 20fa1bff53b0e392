"""The population path of the attack search (decode_all, repair_all, population_tables and
rmfac.sim.prepared.PreparedScenario) against the per-variant path it replaced: each candidate decoded
alone (a reference decoder written here from the documented layout), repaired alone (a reference loop),
turned into the replayable models (DosSchedule of DosBlocks, FDISum of BiasFDI pieces) and run by
rmfac.simulate_batch with per-variant overrides, or by the control engine; and the seeded DoS flags of
Monte Carlo runs and sweeps against random_dos's schedules. Equal bit for bit."""
import contextlib
import pickle
import warnings

import numpy as np
import pytest
from helpers import RICH, system_plant_scenario
from rmfac.analysis.attack.baselines import constant_bias_baseline
from rmfac.analysis.attack.budget import BUDGET_SLACK, AttackBudget, DosBudget, repair_all, repair_dos_group
from rmfac.analysis.attack.evaluate import OBJECTIVES, evaluate_attacks
from rmfac.analysis.attack.space import Attack, AttackSpace, population_tables

import rmfac
from rmfac.model.attacks import BiasFDI, FDISum
from rmfac.sim.batch import METRICS
from rmfac.sim.prepared import PreparedScenario

BUDGETS = [
    RICH,
    AttackBudget(dos={"kappa": 0.99, "tau_d": 100, "xi0": 36, "t_a": 10}, fdi_amplitude=0.5),
    AttackBudget(dos={"xi0": 15, "max_intervals": 2}, fdi_amplitude=[0.0, 0.4]),
    AttackBudget(dos={"kappa": 0.5, "tau_d": 30, "xi0": 5, "t_a": 2}, fdi_rate=0.0, fdi_amplitude=1.0),
    AttackBudget(dos=DosBudget()),                                   # DoS only: no FDI coordinates
    AttackBudget(fdi_amplitude=0.2, fdi_agents=[2]),                 # FDI only
]
LAYOUTS = [{"breaks": "dos", "pieces": 3}, {"breaks": "free", "pieces": 2}, {"breaks": "equal", "pieces": 4},
           {"breaks": [40, 41, 100], "pieces": 1, "intervals": 2}]


@pytest.fixture(scope="module")
def sc():
    return rmfac.paper_scenario("leader-follower", steps=160)


# ----------------------------------------------------------------------------- the per-variant references

def decode_reference(sp, x):
    """One point of the box decoded alone, by the layout of AttackSpace's docstring: per DoS group K
    starts floor(x T) and K lengths round(x L); the "dos" boundaries round(x lead) before each start, the
    free ones round(x T), clipped to [1, T - 1] and sorted (fixed boundaries as given); then the pieces'
    values (2 x - 1) a_c, a piece of zero length dropped."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    T, o = sp.steps, 0
    starts, ivs = [], []
    for K, L in zip(sp._K, sp._L):
        group = []
        for j in range(K):
            s = min(int(np.floor(x[o + j] * T)), T - 1)
            m = int(np.round(x[o + K + j] * L))
            starts.append(s)
            if m > 0:
                group.append((s, min(T, s + m)))
        ivs.append(tuple(group))
        o += 2 * K
    if sp.mode in ("dos", "free"):
        inner = []
        if sp.mode == "dos":
            inner += [s - int(np.round(x[o + j] * sp.lead)) for j, s in enumerate(starts)]
            o += len(starts)
        inner += [int(np.round(x[o + j] * T)) for j in range(sp._n_free)]
        o += sp._n_free
        b = [0] + sorted(min(max(t, 1), T - 1) for t in inner) + [T]
    else:
        b = list(sp._fixed)
    if sp.mode == "none":
        return Attack(T, sp.n_agents, sp.n, sp.groups, tuple(ivs))
    F = len(sp._fdi_idx)
    values, breaks = [], []
    for p in range(sp._P):
        if b[p + 1] > b[p]:
            row = np.zeros((sp.n_agents, sp.n))
            for j, (i, c) in enumerate(sp._fdi_idx):
                row[i, c] = (x[o + p * F + j] * 2.0 - 1.0) * sp._amp[j]
            values.append(row)
            breaks.append(b[p])
    return Attack(T, sp.n_agents, sp.n, sp.groups, tuple(ivs), tuple(breaks) + (T,), np.array(values))


def repair_reference(attack, budget):
    """One attack repaired alone: each group's intervals by repair_dos_group; the values zeroed outside
    the attacked agents, clipped to +-a and their jumps limited to r piece after piece."""
    res = budget.resolved(attack.n_agents, attack.n)
    ivs = tuple(repair_dos_group(iv, attack.steps, g) for iv, (_, _, g) in zip(attack.intervals, res["groups"]))
    v = np.array(attack.values, dtype=float)
    for i in range(v.shape[1]):
        if i not in list(res["agents"]):
            v[:, i] = 0.0
    n = v.shape[2]
    a = np.broadcast_to(res["amplitude"], (n,))
    r = None if res["rate"] is None else np.broadcast_to(res["rate"], (n,))
    for p in range(v.shape[0]):
        for i in range(v.shape[1]):
            for c in range(v.shape[2]):
                if abs(v[p, i, c]) > a[c] + BUDGET_SLACK:
                    v[p, i, c] = np.copysign(a[c], v[p, i, c])
                if r is not None and p > 0:
                    jump = v[p, i, c] - v[p - 1, i, c]
                    if abs(jump) > r[c] + BUDGET_SLACK:
                        v[p, i, c] = v[p - 1, i, c] + np.copysign(r[c], jump)
                if v[p, i, c] == 0:
                    v[p, i, c] = 0.0
    return Attack(attack.steps, attack.n_agents, attack.n, attack.groups, ivs, attack.breaks, v)


def per_variant_metrics(scenario, attacks, **kwargs):
    """The metrics of each attack through its replayable models, one variant each."""
    ov = {"dos": [a.dos_schedule() for a in attacks], "fdi": [a.fdi_model() for a in attacks]}
    with _quiet():
        return rmfac.simulate_batch(scenario, overrides=ov, metrics_only=True, **kwargs).metrics


@contextlib.contextmanager
def _quiet():
    """Diverging runs warn; not under test here."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def population(scenario, budget, count, seed, **layout):
    sp = AttackSpace(scenario, budget, **layout)
    X = np.random.default_rng(seed).random((count, sp.dim))
    X[::3] = np.round(X[::3] * 4) / 4           # points on the grid: ties, equal boundaries, zero lengths
    X[1::5] *= 1.3                              # outside the box: clipped
    return sp, X


def assert_metrics_equal(a, b):
    assert set(a) == set(b)
    for k in a:
        np.testing.assert_array_equal(np.asarray(a[k], dtype=float), np.asarray(b[k], dtype=float), err_msg=k)


# ----------------------------------------------------------------------------- decoding, repair, tables

@pytest.mark.parametrize("j", range(len(BUDGETS)))
@pytest.mark.parametrize("layout", LAYOUTS, ids=lambda d: str(d["breaks"]))
def test_population_path_equals_each_candidate_alone(sc, j, layout):
    budget = BUDGETS[j]
    sp, X = population(sc, budget, 30, seed=j, **layout)
    decoded = sp.decode_all(X)
    alone = [decode_reference(sp, x) for x in X]
    assert decoded == alone
    repaired = repair_all(decoded, budget)
    ref = [repair_reference(a, budget) for a in alone]
    assert repaired == ref
    # the same objects as the constructor makes (the checkpoint keys a population by their pickle)
    assert pickle.dumps(repaired, protocol=4) == pickle.dumps(ref, protocol=4)
    flags, table = population_tables(repaired)
    T, N, n = sp.steps, sp.n_agents, sp.n
    assert flags.dtype == np.uint8 and flags.shape == table.shape == (len(X), T, N, n)
    for b, a in enumerate(ref):
        assert np.array_equal(flags[b], a.dos_schedule().flags(T, N, n))
        assert np.array_equal(table[b], a.fdi_model().compile(T, N, n).add)


def test_population_tables_by_hand():
    g = (([0, 1], [1]), ([1], [0]))
    a = Attack(8, 2, 2, g, (((1, 3), (2, 5), (7, 12)), ((-2, 1),)), (0, 3, 8),
               [[[0.5, 0], [0, -0.25]], [[1, 0], [0, 0]]])
    b = Attack(8, 2, 2, g, ((), ((4, 4), (6, 7))))
    flags, table = population_tables([a, b])
    assert flags[0, :, 0, 1].tolist() == [1, 0, 0, 0, 0, 1, 1, 0]
    assert flags[0, :, 1, 1].tolist() == [1, 0, 0, 0, 0, 1, 1, 0]
    assert flags[0, :, 1, 0].tolist() == [0, 1, 1, 1, 1, 1, 1, 1]
    assert flags[0, :, 0, 0].tolist() == [1] * 8
    assert flags[1, :, 1, 0].tolist() == [1, 1, 1, 1, 1, 1, 0, 1]
    assert flags[1].sum() == 8 * 4 - 1
    assert table[0, :, 0, 0].tolist() == [0.5] * 3 + [1.0] * 5
    assert table[0, :, 1, 1].tolist() == [-0.25] * 3 + [0.0] * 5
    assert not table[1].any()


# ----------------------------------------------------------------------------- the engine

def _runaway():
    # phi0 = I and a large step: some attacks drive the loop away (at different steps), others do not
    return rmfac.paper_scenario("leader-follower", scheme="mfac", steps=160).replace_controller(
        phi0=np.eye(2), eps2=0.0, eta=0.2)


@pytest.mark.parametrize("make", [lambda: rmfac.paper_scenario("leader-follower", steps=160), _runaway],
                         ids=["resilient", "runaway"])
def test_prepared_metrics_equal_simulate_batch_per_variant(make):
    sc = make()
    budget = AttackBudget(dos={"kappa": 1.5, "tau_d": 60, "xi0": 30, "t_a": 4}, fdi_amplitude=[3.0, 0.6],
                          fdi_rate=3.0)
    sp, X = population(sc, budget, 23, seed=7, pieces=3)
    atts = repair_all(sp.decode_all(X), budget)
    ref = per_variant_metrics(sc, atts)
    assert set(OBJECTIVES) <= set(ref) and set(METRICS) <= set(ref)
    if sc.controller.scheme == "mfac":      # variants that diverge inside a chunk, beside others that do not
        dead = ~np.isnan(ref["diverged_at"])
        assert 3 <= dead.sum() <= 20 and len(set(ref["diverged_at"][dead].tolist())) > 2
    for chunk in (None, 1, 5, 23):
        assert_metrics_equal(evaluate_attacks(sc, atts, chunk_size=chunk), ref)
    prep = PreparedScenario(sc, chunk_size=4)
    flags, table = population_tables(atts)
    assert_metrics_equal(prep.metrics(flags, table), ref)
    assert_metrics_equal(prep.metrics(flags, table), ref)         # prepared once, run again: the same
    # a part of the population on its own gives its own rows
    part = prep.metrics(flags[5:8], table[5:8])
    assert_metrics_equal(part, {k: v[5:8] for k, v in ref.items()})


@pytest.mark.parametrize("scheme", ["resilient", "dos-compensation", "mfac"])
def test_prepared_metrics_equal_the_control_engine(scheme):
    sc = rmfac.paper_scenario("leaderless", scheme=scheme, steps=90)
    budget = AttackBudget(dos={"kappa": 1, "xi0": 12}, fdi_amplitude=0.4)
    sp, X = population(sc, budget, 3, seed=2, pieces=2)
    atts = repair_all(sp.decode_all(X), budget)
    fast = evaluate_attacks(sc, atts)
    for b, a in enumerate(atts):
        with _quiet():
            slow = rmfac.simulate(a.to_scenario(sc), engine="control").metrics
        # the metrics both engines compute the same way (the control engine's sums run in another order)
        for k in ("tail_max_xi", "tail_max_tracking", "settling_step", "reset_count", "max_du"):
            got, want = fast[k][b], np.nan if slow[k] is None else slow[k]
            assert got == want or (np.isnan(got) and np.isnan(want)), (k, got, want)


def test_prepared_metrics_user_plant_and_scenario_defaults():
    sc = system_plant_scenario(steps=30)           # a Python plant: the loop over time in Python
    budget = AttackBudget(dos={"xi0": 6}, fdi_amplitude=0.3)
    sp, X = population(sc, budget, 4, seed=3, pieces=2)
    atts = repair_all(sp.decode_all(X), budget)
    assert_metrics_equal(evaluate_attacks(sc, atts, chunk_size=3), per_variant_metrics(sc, atts))
    # without arrays: the scenario's own DoS and FDI, as simulate_batch without overrides
    prep = PreparedScenario(sc)
    with _quiet():
        own = rmfac.simulate_batch(sc, overrides={"rho": [sc.controller.rho] * 2}, metrics_only=True).metrics
    assert_metrics_equal(prep.metrics(), {k: v[:1] for k, v in own.items()})


def test_constant_bias_baseline_equals_its_bias_models():
    sc = rmfac.paper_scenario("leader-follower", steps=80)
    budget = AttackBudget(fdi_amplitude=[0.3, 0.1], fdi_agents=[0, 5])
    base = constant_bias_baseline(sc, budget)
    models = [FDISum([BiasFDI(list(p[i] * [0.3, 0.1]), agents=[i]) for i in (0, 5)]) for p in base.patterns]
    with _quiet():
        ref = rmfac.simulate_batch(sc, overrides={"fdi": models}, metrics_only=True).metrics["tail_max_xi"]
    np.testing.assert_array_equal(base.values, ref)


def test_prepared_scenario_refuses_bad_arrays(sc):
    prep = PreparedScenario(sc)
    T, N, n = prep.shape
    ok = np.ones((2, T, N, n), dtype=np.uint8)
    with pytest.raises(ValueError, match=r"^dos_flags: got an array of shape \(2, 160, 6\), expected shape "
                                         r"\(B, 160, 6, 2\)"):
        prep.metrics(np.ones((2, T, N)))
    with pytest.raises(ValueError, match=r"^fdi_table: got an array of shape \(3, 160, 6, 2\), expected shape "
                                         r"\(2, 160, 6, 2\)"):
        prep.metrics(ok, np.zeros((3, T, N, n)))
    with pytest.raises(ValueError, match=r"^fdi_table: got an array of shape \(0, 160, 6, 2\)"):
        prep.metrics(fdi_table=np.zeros((0, T, N, n)))
    with pytest.raises(ValueError, match=r"^dos_flags: got .*, expected flags 0 \(jammed\) and 1 \(received\)$"):
        prep.metrics(ok * 2)
    with pytest.raises(ValueError, match=r"^dos_flags: got .*, expected flags 0 \(jammed\) and 1 \(received\)$"):
        prep.metrics(np.full((1, T, N, n), 0.5))
    bad = np.zeros((1, T, N, n))
    bad[0, 3, 1, 0] = np.nan
    with pytest.raises(ValueError, match=r"^fdi_table: got .* with non-finite entries, expected finite numbers$"):
        prep.metrics(fdi_table=bad)
    with pytest.raises(TypeError, match=r"^scenario: expected an rmfac.Scenario, got dict$"):
        PreparedScenario({})
    with pytest.raises(ValueError, match="chunk_size"):
        PreparedScenario(sc, chunk_size=0)


# ----------------------------------------------------------------------------- gains per variant (the design)

def _gain_draws(sc, B, seed):
    """Per-variant gains of the registry around the scenario's, the remedies on for some variants
    (hold_decay < 1, a finite du_limit) and off (1, inf) for others."""
    rng = np.random.default_rng(seed)
    c = sc.controller
    g = {"eta": c.eta * rng.uniform(0.3, 3.0, B), "rho": c.rho * rng.uniform(0.5, 1.5, B),
         "lambda": c.lam * rng.uniform(0.2, 4.0, B), "l3": rng.uniform(1.0, 2.0, B),
         "hold_decay": np.where(rng.random(B) < 0.7, rng.uniform(0.0, 1.0, B), 1.0),
         "du_limit": np.where(rng.random(B) < 0.7, rng.uniform(0.005, 0.2, B), np.inf)}
    g["hold_decay"][0], g["du_limit"][1] = 0.0, np.inf
    return g


@pytest.mark.parametrize("scheme", ["resilient", "dos-compensation", "mfac"])
def test_prepared_gains_per_variant_equal_simulate_batch_overrides(scheme):
    sc = rmfac.paper_scenario("leader-follower", scheme=scheme, steps=160)
    budget = AttackBudget(dos={"kappa": 1.5, "tau_d": 60, "xi0": 40, "t_a": 4}, fdi_amplitude=[0.6, 0.3])
    sp, X = population(sc, budget, 13, seed=11, pieces=2)
    atts = repair_all(sp.decode_all(X), budget)
    g = _gain_draws(sc, len(atts), seed=3)
    ov = {"dos": [a.dos_schedule() for a in atts], "fdi": [a.fdi_model() for a in atts], **g}
    with _quiet(), warnings.catch_warnings():
        warnings.simplefilter("ignore", rmfac.errors.GainRangeWarning)
        ref = rmfac.simulate_batch(sc, overrides=ov, metrics_only=True).metrics
        plain = per_variant_metrics(sc, atts)
        flags, table = population_tables(atts)
        for chunk in (None, 1, 4, 13):
            assert_metrics_equal(PreparedScenario(sc, chunk_size=chunk).metrics(flags, table, g), ref)
            assert_metrics_equal(evaluate_attacks(sc, atts, chunk_size=chunk, gains=g), ref)
        # each variant alone: the scenario with its gains applied (Controller fields, not overrides)
        for b in (0, 1, 6, 12):
            alone = rmfac.simulate_batch(atts[b].to_scenario(sc.with_gains({k: v[b] for k, v in g.items()})),
                                         metrics_only=True).metrics
            assert_metrics_equal({k: v[b:b + 1] for k, v in ref.items()}, alone)
    # the gains do change the runs (so the comparisons above could fail)
    assert np.sum(ref["tail_max_xi"] != plain["tail_max_xi"]) >= len(atts) - 1
    limited = np.isfinite(g["du_limit"]) & np.isnan(ref["diverged_at"])
    # max_du is the norm of the increment: each of the m components clipped to du_limit
    assert limited.any() and np.all(ref["max_du"][limited] <= np.sqrt(sc.m) * g["du_limit"][limited] * (1 + 1e-12))
    assert np.all(ref["max_du"][~np.isfinite(g["du_limit"])] > 0.05)
    if scheme != "mfac":                     # the hold decays: hold_decay = 0 alone changes the run
        one = {**{k: v[:1] for k, v in g.items()}, "hold_decay": [1.0]}
        with _quiet(), warnings.catch_warnings():
            warnings.simplefilter("ignore", rmfac.errors.GainRangeWarning)
            held = PreparedScenario(sc).metrics(flags[:1], table[:1], one)
        assert held["tail_max_xi"][0] != ref["tail_max_xi"][0]


def test_prepared_gains_per_component_and_vector_eta():
    # du_limit (B, m) one limit per input component; eta (B, Ly + Lu) of a PFDL controller
    sc = rmfac.paper_scenario("leader-follower", scheme="mfac", steps=120)
    sc = sc.replace_controller(estimator="output", form="pfdl", Lu=2,
                               phi0=np.hstack([sc.controller.phi0, np.zeros((2, 2))]))
    assert sc.controller.n_eta == 2 and sc.m == 2
    budget = AttackBudget(dos={"xi0": 30}, fdi_amplitude=0.4)
    sp, X = population(sc, budget, 5, seed=4, pieces=2)
    atts = repair_all(sp.decode_all(X), budget)
    g = {"du_limit": [[0.05, np.inf], [np.inf, 0.02], [0.1, 0.1], [np.inf, np.inf], [0.01, 0.3]],
         "eta": [[0.1, 0.05], [0.2, 0.1], [0.1, 0.1], [0.05, 0.3], [0.1, 0.02]]}
    ov = {"dos": [a.dos_schedule() for a in atts], "fdi": [a.fdi_model() for a in atts], **g}
    with _quiet(), warnings.catch_warnings():
        warnings.simplefilter("ignore", rmfac.errors.GainRangeWarning)
        ref = rmfac.simulate_batch(sc, overrides=ov, metrics_only=True).metrics
        assert_metrics_equal(evaluate_attacks(sc, atts, gains=g), ref)
        alone = rmfac.simulate_batch(atts[1].to_scenario(sc.with_gains({k: v[1] for k, v in g.items()})),
                                     metrics_only=True).metrics
    assert_metrics_equal({k: v[1:2] for k, v in ref.items()}, alone)
    assert len(set(ref["tail_max_xi"].tolist())) == 5


def test_evaluate_attacks_mixed_kinds_with_gains():
    """Attack candidates (arrays), a constant bias with delta() (arrays), an FDI model without delta()
    (simulate_batch) and the scenario's own attack (a call of its own), in one population with gains:
    each row that of the scenario with its gains and attack run alone."""
    from rmfac.analysis.attack.baselines import _ConstantAttack
    from rmfac.analysis.robust.search import ScenarioAttack

    sc = rmfac.paper_scenario("leader-follower", steps=120)
    budget = AttackBudget(dos={"xi0": 25}, fdi_amplitude=0.5)
    sp, X = population(sc, budget, 3, seed=5, pieces=2)
    atts = repair_all(sp.decode_all(X), budget)

    class ModelOnly:                    # dos_schedule() and eval_fdi(), no delta()
        def __init__(self, a):
            self.a = a

        def dos_schedule(self):
            return self.a.dos_schedule()

        def eval_fdi(self):
            return self.a.fdi_model()

    const = _ConstantAttack(np.full((sc.n_agents, sc.n), 0.1), sc.steps, atts[0].dos_schedule())
    own = ScenarioAttack.of(sc)
    pop = [atts[0], own, ModelOnly(atts[1]), const, atts[2], own, ModelOnly(atts[2])]
    g = {"rho": np.linspace(0.05, 0.2, len(pop)), "hold_decay": [1.0, 0.5, 0.9, 0.0, 1.0, 1.0, 0.3],
         "du_limit": [np.inf, 0.1, 0.05, np.inf, 0.02, np.inf, np.inf]}
    with _quiet(), warnings.catch_warnings():
        warnings.simplefilter("ignore", rmfac.errors.GainRangeWarning)
        got = evaluate_attacks(sc, pop, gains=g)
        prep = PreparedScenario(sc, chunk_size=2)
        assert_metrics_equal(evaluate_attacks(sc, pop, gains=g, prepared=prep), got)
        scenarios = [atts[0].to_scenario(sc), sc, atts[1].to_scenario(sc),
                     sc.replace(fdi=BiasFDI([0.1, 0.1]), dos=atts[0].dos_schedule()), atts[2].to_scenario(sc), sc,
                     atts[2].to_scenario(sc)]
        for b, s in enumerate(scenarios):
            alone = rmfac.simulate_batch(s.with_gains({k: np.asarray(v)[b] for k, v in g.items()}),
                                         metrics_only=True).metrics
            assert_metrics_equal({k: v[b:b + 1] for k, v in got.items()}, alone)
    assert got["tail_max_xi"][1] != got["tail_max_xi"][5]        # the own attack with two sets of gains


def test_prepared_scenario_refuses_bad_gains(sc):
    prep = PreparedScenario(sc)
    T, N, n = prep.shape
    ok = np.ones((2, T, N, n), dtype=np.uint8)
    with pytest.raises(TypeError, match=r"^gains: expected a dict of gain name -> one value per variant, got "):
        prep.metrics(ok, gains=[0.1, 0.2])
    with pytest.raises(ValueError, match=r"^gains: unknown gain 'phi0' \(expected one of \['eta', "):
        prep.metrics(ok, gains={"phi0": np.zeros((2, 2, 2))})
    with pytest.raises(ValueError, match=r"^gains: got 3 values per gain, expected 2 \(one per variant of the "
                                         r"arrays\)$"):
        prep.metrics(ok, gains={"rho": [0.1, 0.1, 0.1]})
    with pytest.raises(ValueError, match=r"^gains\['hold_decay'\]\[1\] = 1.5: expected a finite number in \[0, 1\]$"):
        prep.metrics(ok, gains={"hold_decay": [1.0, 1.5]})
    with pytest.raises(ValueError, match=r"^gains\['du_limit'\]"):
        prep.metrics(ok, gains={"du_limit": [0.1, -1.0]})
    with pytest.warns(rmfac.errors.GainRangeWarning, match="hold_decay"):
        m = prep.metrics(ok, gains={"hold_decay": [1.0, 0.5]})
    assert m["tail_max_xi"].shape == (2,)


# ----------------------------------------------------------------------------- seeded DoS (Monte Carlo, sweeps)

def test_seeded_dos_flags_equal_random_dos_schedules():
    from rmfac.model.attacks import random_dos
    from rmfac.sim.batch import Setup, _dos_flags

    sc = rmfac.paper_scenario("leader-follower", steps=400)
    T, N, n = sc.steps, sc.n_agents, sc.n
    setup = Setup(sc, 0.2, 0.05)
    seeds = np.array([5, 3, 5, 0, 17, 3, 2 ** 40])
    for on, off in ((20.0, 150.0), (1.0, 1.0), (7.5, 30.0)):
        H, hidx = _dos_flags(setup, {}, seeds, 1, 7, {"dos_mean_on": on, "dos_mean_off": off})
        assert H.dtype == np.uint8 and H.shape == (5, T, N, n)          # seeds 3, 5, 0, 17, 2**40
        for j, seed in enumerate(seeds[1:7]):
            assert np.array_equal(H[hidx[j]], random_dos(T, on, off, seed=int(seed)).flags(T, N, n)), (on, off, seed)
