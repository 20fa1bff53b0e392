"""rmfac._checks and rmfac.memory: sizes bounded before allocation, memory estimates, the one check of numbers."""
from __future__ import annotations

import math
import os
import tracemalloc
import warnings

import numpy as np
import pytest

import rmfac
from rmfac import _checks
from rmfac import memory as guards
from rmfac.cli.reproduce import kept_runs
from rmfac.errors import GraphError, LimitError, ScenarioError


@pytest.fixture
def memory(monkeypatch):
    """Set RMFAC_MEMORY_LIMIT for one test."""
    def set_(value):
        monkeypatch.setenv("RMFAC_MEMORY_LIMIT", value)
    return set_


# ----------------------------------------------------------------------------- brief

@pytest.mark.parametrize("value, size", [
    ("x" * 200_000, "(200000 characters)"), (list(range(200_000)), "(200000 entries)"),
    ({str(i): i for i in range(10_000)}, "(10000 keys)"), (np.zeros((1000, 1000)), "(an array of shape (1000, 1000))"),
    ([[0] * 10_000] * 10_000, "(10000 entries)"), (("a\nb" * 1000,), "(1 entries)"),
])
def test_brief_is_short_one_line_and_cheap(value, size):
    text = _checks.brief(value)
    assert len(text) <= _checks.SHOW + 45 and "\n" not in text and text.endswith(size), text


def test_brief_of_deep_and_huge_values():
    deep = [1]
    for _ in range(100_000):
        deep = [deep]
    assert _checks.brief(deep).startswith("[[[[") and len(_checks.brief(deep)) < 260
    assert _checks.brief(10 ** 5000) == "<an integer of ~5001 digits>"
    assert _checks.brief(-(10 ** 5000)) == "<-an integer of ~5001 digits>"
    assert _checks.brief([np.float64(1.5), np.int64(2), np.bool_(True)]) == "[1.5, 2, True]"
    assert _checks.brief({"a": [1, 2], 3: "b"}) == "{'a': [1, 2], 3: 'b'}"
    assert _checks.brief((1,)) == "(1)"          # tuples shown by their entries


def test_key_text():
    assert _checks.key_text("attack.fdi[0]") == "attack.fdi[0]"
    assert _checks.key_text("a\nb") == "'a\\nb'"
    assert len(_checks.key_text("k" * 10_000)) < 120


# ----------------------------------------------------------------------------- numbers

@pytest.mark.parametrize("value, found", [
    (1, None), (np.float32(2), None), ([[1, 2.5], [np.int8(3), 4]], None), (np.zeros(3), None),
    ("1", ([], "1")), (True, ([], True)), ([1, None], ([1], None)), ([[1], [2, "x"]], ([1, 1], "x")),
    ([1, [2, [3, 1j]]], ([1, 1, 1], 1j)), (np.array([True]), ([0], True)), (np.array(["a"]), ([0], "a")),
    ([{"a": 1}], ([0], {"a": 1})),
])
def test_first_non_number(value, found):
    got = _checks.first_non_number(value)
    if found is None:
        assert got is None
    else:
        assert got[0] == found[0] and (got[1] == found[1] or got[1] is found[1])


def test_numbers_the_one_check():
    assert _checks.numbers([1, 2], "k", shape=(2,)).dtype == np.float64
    for value, pattern in (([True, 1], r"^k: expected numbers, got True \(bool\) at \[0\]$"),
                           ([1, "2"], r"^k: expected numbers, got '2' \(str\) at \[1\]$"),
                           ([[1], [1, 2]], r"^k: expected a rectangular array"),
                           ([1, math.nan], r"^k: expected finite numbers, got nan at \[1\]$"),
                           ([1, 10 ** 400], r"^k: expected finite numbers, got an integer too large"),
                           ([1, 2, 3], r"^k: expected shape \(2,\), got \(3,\)$")):
        with pytest.raises(ScenarioError, match=pattern):
            _checks.numbers(value, "k", shape=(2,) if len(value) == 3 else None)
    assert _checks.numbers([math.inf], "k", finite=False)[0] == math.inf


def test_elements_counted_before_arrays_are_built():
    big = [[0.0] * 10_000] * 10_000                      # 10^8 entries, 10^4 references: cheap to make
    tracemalloc.start()
    with pytest.raises(GraphError, match=r"^graph\.adjacency: 100000000 entries"):
        rmfac.Graph(big)
    with pytest.raises(LimitError, match=r"^plant\.A: 100000000 entries"):
        rmfac.LinearPlant(big, [[1.0]], [[1.0]], n_agents=1)
    with pytest.raises(ScenarioError, match=r"^controller\.phi0: 100000000 entries"):
        rmfac.paper_scenario("leaderless", steps=5).replace_controller(phi0=big)
    with pytest.raises(ScenarioError, match=r"^leader: 100000000 entries"):
        rmfac.model.signals.SampledLeader(big)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 64 * 2 ** 20                                # nothing of 10^8 entries (800 MB) was built
    assert _checks.count_elements([[1, 2], [3]]) == 3        # ragged: counted entry by entry


def _nested(depth):
    v = [1]
    for _ in range(depth):
        v = [v]
    return v


def test_check_tree():
    _checks.check_tree({"a": [[1, 2]], "b": {"c": 2 ** 63 - 1, "d": -(2 ** 63)}})
    with pytest.raises(LimitError, match=r"^graph\.x: nested deeper than 32 levels$"):
        _checks.check_tree({"graph": {"x": _nested(31)}})
    with pytest.raises(LimitError, match=r"^attack\.dos\[1\]\.seed = 9223372036854775808: an integer outside"):
        _checks.check_tree({"attack": {"dos": [{}, {"seed": 2 ** 63}]}})
    deep = {}
    cur = deep
    for _ in range(10_000):                              # deeper than Python's recursion limit: iterative
        cur["t"] = {}
        cur = cur["t"]
    with pytest.raises(LimitError, match="nested deeper than 32 levels"):
        _checks.check_tree(deep)


# ----------------------------------------------------------------------------- steps, agents

@pytest.mark.parametrize("value, pattern", [
    (0, r"^steps = 0: expected an integer in \[1, 2147483647\]$"),
    (True, r"^steps = True: expected an integer"), ("5", r"^steps = '5': expected an integer"),
    (5.0, r"^steps = 5\.0: expected an integer"),
    (2 ** 31, r"^steps = 2147483648: more than the limit of 2147483647 steps \(rmfac\._checks\.MAX_STEPS\)$"),
    (9223372036854775807, r"^steps = 9223372036854775807: more than the limit"),
])
def test_check_steps(value, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        _checks.check_steps(value)
    with pytest.raises(ScenarioError, match=pattern.replace("^steps", "^steps")):
        rmfac.paper_scenario("leaderless", steps=value)


def test_graph_generators_refused_before_allocation(memory):
    memory("256M")
    with pytest.raises(GraphError, match=r"^ring_lattice: 100000000 agents and ~200000000 edges needs ~"):
        rmfac.model.graph.ring_lattice(10 ** 8, k=2)
    with pytest.raises(GraphError, match=r"^graph\.agents = 10000000000: more than the limit of 2147483647 agents"):
        rmfac.model.graph.graph_from_dict({"generator": "line", "agents": 10 ** 10})
    with pytest.raises(GraphError, match=r"^graph\.rows x graph\.cols = 10000000000 agents: more than the limit"):
        rmfac.model.graph.graph_from_dict({"generator": "grid", "rows": 10 ** 5, "cols": 10 ** 5})
    with pytest.raises(GraphError, match=r"^graph: 1000000000 agents and ~0 edges needs ~"):
        rmfac.Graph.from_edges(10 ** 9, [])


# ----------------------------------------------------------------------------- memory

def test_memory_limit_from_the_environment(memory):
    memory("1.5GiB")
    assert guards.memory_limit() == (int(1.5 * 2 ** 30), "limit RMFAC_MEMORY_LIMIT = 1.5 GiB")
    memory("none")
    assert guards.memory_limit()[0] is None
    memory("lots")
    with pytest.raises(ScenarioError, match=r"^RMFAC_MEMORY_LIMIT = 'lots': expected a size"):
        guards.memory_limit()


def test_memory_limit_of_the_machine(monkeypatch):
    monkeypatch.delenv("RMFAC_MEMORY_LIMIT", raising=False)
    monkeypatch.setattr(guards, "machine_memory", lambda: 24 * 2 ** 30)
    assert guards.memory_limit() == (12 * 2 ** 30, "this machine has 24.0 GiB; limit 50 %")
    monkeypatch.setattr(guards, "machine_memory", lambda: None)
    assert guards.memory_limit()[0] is None


def _peak(fn):
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        fn()
        return tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("name, scheme", [("leaderless", "resilient"), ("leader-follower", "mfac"),
                                          ("attack_zoo", "resilient")])
def test_estimates_match_what_runs_allocate(name, scheme):
    """The estimates are within a factor [0.8, 1.6] of the peak memory numpy reports (tracemalloc)."""
    T = 20_000
    if name == "attack_zoo":
        sc = rmfac.load_scenario("examples/scenarios/attack_zoo.toml").replace(steps=T)
    else:
        sc = rmfac.paper_scenario(name, scheme=scheme, steps=T)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rmfac.simulate(sc.replace(steps=10))                 # compiled before measuring
        for label, run, estimate in (
                ("simulate", lambda: rmfac.simulate(sc), guards.run_bytes(sc, result_copy=True)),
                ("metrics only", lambda: rmfac.simulate_batch(sc, metrics_only=True),
                 guards.run_bytes(sc, metrics_only=True)),
                ("4 variants", lambda: rmfac.simulate_batch(sc, overrides={"eta": [0.1] * 4}), guards.run_bytes(sc, 4)),
                ("64 seeds", lambda: rmfac.simulate_batch(sc, seeds=np.arange(64), metrics_only=True),
                 guards.run_bytes(sc, 64, metrics_only=True, dos_schedules=64))):
            peak = _peak(run)
            assert 0.8 < estimate / peak < 1.6, (label, estimate, peak)


def test_check_simulate_message(memory):
    sc = rmfac.paper_scenario("leaderless", steps=10_000_000 // 100)
    memory("10M")
    with pytest.raises(LimitError) as e:
        guards.check_simulate(sc)
    assert str(e.value) == ("steps = 100000 with 3 agents needs ~151.1 MiB with trajectories (limit RMFAC_MEMORY_LIMIT "
                            "= 10.0 MiB): use metrics only (rmfac.simulate_batch(scenario, metrics_only=True)) or "
                            "fewer steps")
    memory("100M")
    guards.check_batch(sc, 1, metrics_only=True)
    memory("100G")
    assert guards.check_simulate(sc) == guards.run_bytes(sc, result_copy=True)
    assert guards.check_simulate(sc, engine="control") > guards.check_simulate(sc)


def test_check_runs_of_many_variants(memory):
    sc = rmfac.paper_scenario("leader-follower", steps=1500)
    memory("64M")
    with pytest.raises(LimitError, match=r"^1000 variants of steps = 1500 with 6 agents need ~1\.9 GiB with "
                                         r"trajectories \(limit RMFAC_MEMORY_LIMIT = 64\.0 MiB\): use metrics_only"):
        guards.check_batch(sc, 1000)
    guards.check_batch(sc, 1000, metrics_only=True)
    with pytest.raises(LimitError, match=r"^10000000 variants of .* \(metrics only\) need ~.*: use fewer variants"):
        guards.check_batch(sc, 10_000_000, metrics_only=True)
    with pytest.raises(LimitError, match=r"^10000000 Monte Carlo runs of steps = 1500 with 6 agents needs ~"):
        guards.check_montecarlo(sc, 10_000_000)
    with pytest.raises(LimitError, match=r"^a sweep of 1000000 grid points x 10 runs"):
        guards.check_sweep(sc, 10 ** 6, seeds=10, columns=40)
    guards.check_sweep(sc, 100, seeds=10, columns=40)
    with pytest.raises(LimitError, match=r"^reproduce with steps = 1000000 needs ~"):
        guards.check_reproduce(10 ** 6, kept_runs())
    assert guards.check_reproduce(100, kept_runs()) > 0


def test_scenarios_no_run_could_hold_are_refused_when_built(memory):
    memory("256M")
    with pytest.raises(LimitError, match=r"^steps = 100000000 with 6 agents needs ~.*: use fewer steps"):
        rmfac.paper_scenario("leader-follower", steps=10 ** 8)
    sc = rmfac.paper_scenario("leader-follower", steps=20)
    with pytest.raises(LimitError, match=r"^steps = 20 with 6 agents and a replay FDI recording 1000000000 steps needs "
                                         r"~.*: use a shorter recording"):
        sc.replace(fdi=rmfac.ReplayFDI(record=[0, 10 ** 9]))              # 10^9 recorded steps per agent


def test_run_bytes_grows_with_everything():
    sc = rmfac.paper_scenario("leader-follower", steps=1000)
    base = guards.run_bytes(sc)
    assert guards.run_bytes(sc.replace(steps=2000)) > 1.9 * base
    assert guards.run_bytes(sc, 10) > 6 * base
    assert guards.run_bytes(sc, 10, metrics_only=True) < base
    assert guards.run_bytes(sc.replace_controller(scheme="mfac")) < base
    assert guards.result_file_bytes(sc) < base


def test_commands_refuse_runs_beyond_memory_with_one_line(tmp_path, capsys):
    """The CLI refuses oversized runs before any work: one line with the estimate or the bound, status 2."""
    from rmfac.cli.commands import main

    lf = "examples/scenarios/leader_follower.toml"
    cases = [(["simulate", lf, "--steps", "10000000", "--out", str(tmp_path / "x.npz")], "needs ~"),
             (["sweep", lf, "--grid", "eta=0.01:1:100000000", "--out", str(tmp_path / "x.csv")],
              "more than 1000000 values"),
             (["sweep", lf, "--grid", "eta=0.01:1:100000", "--grid", "mu=1:2:1000", "--out", str(tmp_path / "x.csv")],
              "100000000 points"),
             (["reproduce", "--steps", "100000000", "--out", str(tmp_path / "rep")], "needs ~")]
    for argv, fragment in cases:
        assert main(argv) == 2, argv
        err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("rmfac: error:")]
        assert len(err) == 1 and fragment in err[0], (argv, err)
    assert os.listdir(tmp_path) == []
