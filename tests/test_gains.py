"""The gain registry (rmfac.model.gains): rows, intervals, the theorem warning and its use by the loader,
the batched engine's overrides, the python-control blocks and the analysis package."""
import importlib
import math
import warnings

import numpy as np
import pytest

import rmfac
from rmfac.model import gains as G
from rmfac.model.scenario import Controller, scenario_from_dict
from rmfac.sim import blocks

INF = math.inf


def _dict(steps=8, **controller):
    """One agent, a stable linear plant, pinned to a constant leader."""
    return {"steps": steps, "graph": {"adjacency": [[0.0]], "pinning": [1.0]},
            "leader": {"model": "constant", "offset": [1.0]},
            "plant": {"model": "linear", "A": [[0.8]], "B": [[0.5]], "C": [[1.0]], "x0": [[0.0]]},
            "controller": {"scheme": "mfac", **controller}}


def _range_warnings(record):
    return [w for w in record if issubclass(w.category, G.GainRangeWarning)]


# ----------------------------------------------------------------------------- the rows

def test_every_row_is_complete():
    assert G.NAMES == ("eta", "rho", "lambda", "mu", "eps1", "eps2", "l1", "l2", "l3", "l4", "l5", "l6", "l7", "l8",
                       "hold_decay", "du_limit")
    for key, g in G.GAINS.items():
        assert g.name == key
        assert isinstance(g.field, str) and g.field
        assert isinstance(g.default, float)
        for iv in (g.theorem, g.accepted):
            lo, hi, lo_open, hi_open = iv
            assert isinstance(lo_open, bool) and isinstance(hi_open, bool)
            assert lo < hi or (lo == hi and not lo_open and not hi_open)    # or a single value {lo}
            assert lo != -INF or lo_open                                    # an infinite lower end is open
            # an infinite upper end is open, except where inf itself is a value (du_limit: no limit)
            assert hi != INF or hi_open or key == "du_limit"
        assert isinstance(g.meaning, str) and g.meaning
    assert G.GAINS["lambda"].field == "lam" and G.BY_FIELD["lam"] == "lambda"
    assert all(G.GAINS[n].field == n for n in G.NAMES if n != "lambda")
    assert set(G.SCALAR) | set(G.OBSERVER) | set(G.REMEDIES) == set(G.NAMES)
    assert not set(G.SCALAR) & set(G.REMEDIES)


def test_defaults_lie_inside_both_intervals():
    for g in G.GAINS.values():
        assert G.inside(g.default, g.theorem), g.name
        assert G.inside(g.default, g.accepted), g.name
    # docs/algorithm.rst's values and the observer gains PAPER_L
    assert G.defaults() == {"eta": 0.1, "rho": 0.1, "lambda": 1.0, "mu": 1.0, "eps1": 1e-5, "eps2": 1e-5,
                            "l1": 0.53, "l2": 0.53, "l3": 1.9, "l4": 0.26, "l5": 0.07, "l6": 1.35, "l7": 0.5,
                            "l8": 0.25, "hold_decay": 1.0, "du_limit": INF}


def test_theorem_interval_inside_accepted_one():
    """Every value the theorem admits also runs."""
    for g in G.GAINS.values():
        tlo, thi, tlo_open, thi_open = g.theorem
        alo, ahi, alo_open, ahi_open = g.accepted
        assert alo < tlo or (alo == tlo and (tlo_open or not alo_open)), g.name
        assert thi < ahi or (thi == ahi and (thi_open or not ahi_open)), g.name


@pytest.mark.parametrize("name, which, text", [
    ("rho", "theorem", "(0, 1]"), ("rho", "accepted", "(0, 2]"),
    ("eta", "theorem", "(0, 1]"), ("eta", "accepted", "(0, inf)"),
    ("lambda", "theorem", "(0, inf)"), ("mu", "accepted", "(0, inf)"),
    ("eps1", "theorem", "[0, inf)"), ("eps2", "accepted", "[0, inf)"),
    ("l3", "theorem", "(1, 2]"), ("l6", "theorem", "(1, 2]"), ("l1", "theorem", "(0, 1]"),
    ("l8", "accepted", "(-inf, inf)"),
    ("hold_decay", "theorem", "{1}"), ("hold_decay", "accepted", "[0, 1]"),
    ("du_limit", "theorem", "{inf}"), ("du_limit", "accepted", "(0, inf]"),
])
def test_interval_text(name, which, text):
    assert G.interval_text(getattr(G.GAINS[name], which)) == text


def test_interval_text_closed_ends():
    assert G.interval_text((0.0, 1.0, False, False)) == "[0, 1]"
    assert G.interval_text((-1.5, 0.25, False, True)) == "[-1.5, 0.25)"
    assert G.interval_text((-INF, 3.0, False, False)) == "(-inf, 3]"     # an infinite end is shown open


def test_inside_at_the_boundaries():
    rho_t, rho_a = G.GAINS["rho"].theorem, G.GAINS["rho"].accepted
    assert not G.inside(0.0, rho_t) and G.inside(1e-300, rho_t) and G.inside(1.0, rho_t)
    assert not G.inside(1.0 + 1e-12, rho_t)
    assert G.inside(2.0, rho_a) and not G.inside(2.0 + 1e-12, rho_a) and not G.inside(0.0, rho_a)
    eps = G.GAINS["eps1"].accepted
    assert G.inside(0.0, eps) and not G.inside(-1e-300, eps) and G.inside(1e300, eps) and not G.inside(INF, eps)
    l3 = G.GAINS["l3"].theorem
    assert not G.inside(1.0, l3) and G.inside(2.0, l3) and not G.inside(2.01, l3)
    assert G.inside(-1e9, G.GAINS["l3"].accepted)
    assert not G.inside(math.nan, (-INF, INF, True, True))


def test_table_markdown_has_one_row_per_gain():
    rows = G.table_markdown().splitlines()
    assert len(rows) == 2 + len(G.GAINS)
    assert "| `rho` | `rho` | 0.1 | (0, 1] | (0, 2] |" in rows[3]
    assert rows[4].startswith("| `lambda` | `lam` | 1 |")


# ----------------------------------------------------------------------------- the theorem warning

def _count_range_warnings(fn):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        out = fn()
    return out, _range_warnings(rec)


def test_outside_theorem_inside_accepted_warns_once_and_runs():
    sc, got = _count_range_warnings(lambda: scenario_from_dict(_dict(rho=1.5)))
    assert len(got) == 1
    msg = str(got[0].message)
    assert "rho" in msg and "(0, 1]" in msg and "1.5" in msg
    assert "controller.rho" in msg
    assert sc.controller.rho == 1.5
    res, got = _count_range_warnings(lambda: rmfac.simulate(sc, engine="batch"))   # no second warning
    assert got == []
    assert res.diverged_at is None and np.all(np.isfinite(res.u))


def test_control_engine_does_not_warn_again():
    sc, got = _count_range_warnings(lambda: scenario_from_dict(_dict(rho=1.5)))
    assert len(got) == 1
    res, got = _count_range_warnings(lambda: rmfac.simulate(sc, engine="control"))
    assert res.diverged_at is None
    assert [str(w.message) for w in got] == []


def test_one_warning_for_several_gains():
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        scenario_from_dict(_dict(rho=1.5, eta=1.2))
    got = _range_warnings(rec)
    assert len(got) == 1
    msg = str(got[0].message)
    assert "controller.rho = 1.5" in msg and "controller.eta = 1.2" in msg and "(0, 1]" in msg


def test_pytest_warns_names_rho():
    with pytest.warns(G.GainRangeWarning, match=r"rho.*\(0, 1\]"):
        Controller(scheme="mfac", rho=1.5).validate(1, 1, 1)


def test_inside_theorem_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error", G.GainRangeWarning)
        scenario_from_dict(_dict(rho=1.0, eta=1.0, eps2=0.0))
        scenario_from_dict({k: v for k, v in _dict().items() if k != "controller"})   # resilient, PAPER_L


def test_observer_gains_outside_theorem_warn_only_for_resilient():
    l = list(G.PAPER_L)
    l[2] = 2.5                                            # l3 outside (1, 2], inside (-inf, inf)
    with pytest.warns(G.GainRangeWarning, match=r"l3.*\(1, 2\]"):
        scenario_from_dict(_dict(scheme="resilient", l=l))
    with warnings.catch_warnings():
        warnings.simplefilter("error", G.GainRangeWarning)
        scenario_from_dict(_dict(scheme="mfac", l=l))   # the baselines do not use l


@pytest.mark.parametrize("key, value, interval", [
    ("rho", 2.5, r"\(0, 2\]"), ("rho", 0.0, r"\(0, 2\]"), ("eta", 0.0, r"\(0, inf\)"),
    ("mu", -1.0, r"\(0, inf\)"), ("lambda", 0.0, r"\(0, inf\)"), ("eps1", -1e-9, r"\[0, inf\)"),
])
def test_outside_accepted_is_an_error(key, value, interval):
    with pytest.raises(rmfac.ScenarioError, match=rf"controller\.{key} = {value!r}: expected .*{interval}"):
        scenario_from_dict(_dict(**{key: value}))


def test_outside_accepted_from_a_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('steps = 4\n[graph]\nadjacency = [[0.0]]\npinning = [1.0]\n[leader]\nmodel = "constant"\n'
                 'offset = [1.0]\n[plant]\nmodel = "linear"\nA = [[0.8]]\nB = [[0.5]]\nC = [[1.0]]\nx0 = [[0.0]]\n'
                 '[controller]\nscheme = "mfac"\nrho = 2.5\n')
    with pytest.raises(rmfac.ScenarioError, match=r"bad\.toml: controller\.rho = 2\.5"):
        rmfac.load_scenario(p)


def test_eta_vector_checked_per_entry():
    with pytest.raises(rmfac.ScenarioError, match=r"controller\.eta\[1\]"):
        scenario_from_dict(_dict(estimator="output", form="pfdl", Lu=2, eta=[0.5, -0.1]))
    with pytest.warns(G.GainRangeWarning, match=r"controller\.eta = 1\.5"):
        scenario_from_dict(_dict(estimator="output", form="pfdl", Lu=2, eta=[0.5, 1.5]))


# ----------------------------------------------------------------------------- batch overrides

def test_overrides_warn_once_and_run():
    sc = scenario_from_dict(_dict())
    out, got = _count_range_warnings(lambda: rmfac.simulate_batch(sc, overrides={"rho": [0.5, 1.5]}))
    assert len(got) == 1
    msg = str(got[0].message)
    assert "rho" in msg and "1.5" in msg and "(0, 1]" in msg
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", G.GainRangeWarning)   # see test_batch_results_do_not_warn_again
        r0, r1 = out.result(0), out.result(1)
    assert r0.diverged_at is None and r1.diverged_at is None
    # k = 0 is the same for both (reset to Phi0 = -I, u(0) = 0.1 * 1 * 1 / 2); k = 1 differs with rho
    np.testing.assert_allclose([r0.u[0, 0, 0], r1.u[0, 0, 0]], [0.05, 0.05], rtol=0, atol=1e-15)
    assert r0.phi_hat[1, 0, 0, 0] != r1.phi_hat[1, 0, 0, 0]


def test_batch_results_do_not_warn_again():
    sc = scenario_from_dict(_dict())
    out, got = _count_range_warnings(lambda: rmfac.simulate_batch(sc, overrides={"rho": [0.5, 1.5]}))
    assert len(got) == 1
    res, got = _count_range_warnings(lambda: out.result(1))
    assert res.meta["scenario"]["controller"]["rho"] == 1.5
    assert [str(w.message) for w in got] == []


@pytest.mark.parametrize("ov", [{"rho": [3.0]}, {"rho": [0.5, 0.0]}, {"eta": [0.0]}, {"mu": [-1.0]}])
def test_overrides_outside_accepted_are_value_errors(ov):
    sc = scenario_from_dict(_dict())
    name = next(iter(ov))
    with pytest.raises(ValueError, match=rf"overrides\['{name}'\]"):
        rmfac.simulate_batch(sc, overrides=ov)


def test_overrides_inside_theorem_do_not_warn():
    sc = scenario_from_dict(_dict())
    with warnings.catch_warnings():
        warnings.simplefilter("error", G.GainRangeWarning)
        rmfac.simulate_batch(sc, overrides={"rho": [0.5, 1.0], "eta": [0.1, 1.0]})


# ----------------------------------------------------------------------------- the other users

def test_block_defaults_are_the_registry():
    assert blocks.GAIN_DEFAULTS == G.defaults()
    ctrl = blocks.resilient_controller(1, 1, rmfac.Controller(scheme="mfac"))
    assert {k: ctrl.params[k] for k in G.NAMES} == G.defaults()


def test_block_params_checked_against_the_registry():
    with pytest.raises(ValueError, match=r"rho = 2\.5"):
        blocks.resilient_controller(1, 1, rmfac.Controller(scheme="mfac"), params={"rho": 2.5})
    with pytest.warns(G.GainRangeWarning, match=r"rho.*\(0, 1\]"):
        blocks.resilient_controller(1, 1, rmfac.Controller(scheme="mfac"), params={"rho": 1.5})
    with pytest.raises(TypeError, match="gamma"):
        blocks.resilient_controller(1, 1, rmfac.Controller(scheme="mfac"), params={"gamma": 1.0})


def test_sweep_gains_are_registry_names():
    # rmfac.analysis.sweep is also a function in analysis/__init__
    sweep = importlib.import_module("rmfac.analysis.sweeps")

    assert set(sweep.GAINS) <= set(G.NAMES)
    assert "eps1" not in sweep.GAINS and "rho" in sweep.GAINS and "l3" in sweep.GAINS


def test_controller_defaults_are_the_registry():
    c = Controller()
    for name in G.SCALAR + G.REMEDIES:
        assert getattr(c, G.GAINS[name].field) == G.GAINS[name].default, name


# ----------------------------------------------------------------------------- the remedies

def test_remedies_intervals_by_hand():
    """[0, 1] and (0, inf] accepted; the theorem admits the defaults alone."""
    hd, dl = G.GAINS["hold_decay"], G.GAINS["du_limit"]
    assert [G.inside(x, hd.accepted) for x in (0.0, 0.5, 1.0, -1e-12, 1.0 + 1e-12)] == [True] * 3 + [False] * 2
    assert [G.inside(x, hd.theorem) for x in (1.0, 1.0 - 1e-12, 0.0)] == [True, False, False]
    assert [G.inside(x, dl.accepted) for x in (1e-300, 5.0, INF, 0.0, -1.0)] == [True] * 3 + [False] * 2
    assert [G.inside(x, dl.theorem) for x in (INF, 1e300)] == [True, False]
    assert not G.inside(math.nan, dl.accepted) and not G.inside(math.nan, hd.accepted)


def test_remedies_outside_theorem_warn_in_the_registry_words():
    with pytest.warns(G.GainRangeWarning, match=r"controller\.hold_decay = 0\.5 \(theorem: \{1\}\)"):
        scenario_from_dict(_dict(scheme="dos-compensation", hold_decay=0.5))
    with pytest.warns(G.GainRangeWarning, match=r"controller\.du_limit = 0\.2 \(theorem: \{inf\}\)"):
        scenario_from_dict(_dict(du_limit=0.2))
    with warnings.catch_warnings():
        warnings.simplefilter("error", G.GainRangeWarning)
        scenario_from_dict(_dict(hold_decay=0.5))            # mfac has no hold: hold_decay is not read
        scenario_from_dict(_dict(scheme="resilient", hold_decay=1.0, du_limit=INF))
