"""The search box of the min-max design (rmfac.analysis.robust.box): a finite interval for every gain of
the registry, inside its accepted interval (or its theorem's), log scale where it spans decades."""
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rmfac.analysis.robust.box import OPEN_END, SEARCH_RANGES, GainBox, scheme_gains
from rmfac.analysis.robust.search import current_gains, default_gains

import rmfac
from rmfac.model import gains as gains_mod
from rmfac.model.scenario import Controller


def test_every_gain_of_the_registry_has_a_finite_search_interval_inside_its_accepted_one():
    assert set(SEARCH_RANGES) == set(gains_mod.NAMES)
    for name in gains_mod.NAMES:
        box = GainBox([name])
        lo, hi = box.bounds(name)
        assert math.isfinite(lo) and math.isfinite(hi) and lo < hi, name
        acc = gains_mod.GAINS[name].accepted
        assert gains_mod.inside(lo, acc) and gains_mod.inside(hi, acc), (name, lo, hi)
        # the whole interval: points of the unit box land inside the accepted interval
        for v in box.matrix(np.linspace(0, 1, 11)[:, None])[:, 0]:
            assert gains_mod.inside(float(v), acc), (name, v)


def test_log_scale_where_the_interval_spans_decades():
    for name, (lo, hi, scale) in SEARCH_RANGES.items():
        if scale == "log":
            assert lo > 0 and hi / lo >= 100, name
        else:
            assert hi - lo <= 2, name
    box = GainBox(["eta", "du_limit", "l1", "hold_decay"])
    assert box.scales == ("log", "log", "linear", "linear")
    mid = box.values([0.5, 0.5, 0.5, 0.5])
    # the middle of a log interval is the geometric mean of its ends, of a linear one the arithmetic mean
    assert mid["eta"] == pytest.approx(math.sqrt(1e-3 * 1.0), rel=1e-12)          # 10^-1.5
    assert mid["du_limit"] == pytest.approx(math.sqrt(1e-3 * 1e2), rel=1e-12)     # 10^-0.5
    assert mid["l1"] == pytest.approx(1.0, rel=1e-12) and mid["hold_decay"] == pytest.approx(0.5, rel=1e-12)
    q = box.values([0.25, 0.0, 1.0, 0.0])
    assert q["eta"] == pytest.approx(10 ** -2.25, rel=1e-12)
    assert (q["du_limit"], q["l1"], q["hold_decay"]) == (1e-3, 2.0, 0.0)     # the ends exactly


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0, 1), min_size=4, max_size=4))
def test_unit_and_values_are_inverse(u):
    box = GainBox(["eta", "mu", "l3", "hold_decay"])
    back = box.unit(box.values(u))
    np.testing.assert_allclose(back, u, atol=1e-12)


def test_within_theorem_narrows_the_box_inside_the_theorem_intervals():
    for name in gains_mod.NAMES:
        th = gains_mod.GAINS[name].theorem
        if th[0] == th[1]:                          # a single value: the remedies, which the proof does not cover
            with pytest.raises(ValueError, match=rf"gains: '{name}' cannot be searched within the theorem interval"):
                GainBox([name], within="theorem")
            continue
        lo, hi = GainBox([name], within="theorem").bounds(name)
        alo, ahi = GainBox([name]).bounds(name)
        assert gains_mod.inside(lo, th) and gains_mod.inside(hi, th), (name, lo, hi)
        assert alo <= lo < hi <= ahi, name
    # l3: theorem (1, 2], search range [0, 2]: the open end 1 moves inward by OPEN_END of the width
    assert GainBox(["l3"], within="theorem").bounds("l3") == (1.0 + OPEN_END * 1.0, 2.0)
    assert GainBox(["l3"]).bounds("l3") == (0.0, 2.0)
    # rho: theorem (0, 1], accepted (0, 2]; the search range's lower end 0.001 lies inside both
    assert GainBox(["rho"], within="theorem").bounds("rho") == (1e-3, 1.0)
    assert GainBox(["rho"]).bounds("rho") == (1e-3, 2.0)


def test_bad_boxes_are_refused_clearly():
    with pytest.raises(ValueError, match=r"^within: got 'inside', expected 'accepted' or 'theorem'$"):
        GainBox(["eta"], within="inside")
    with pytest.raises(ValueError, match=r"^gains: got an empty list"):
        GainBox([])
    with pytest.raises(ValueError, match=r"^gains: 'eta' is listed twice$"):
        GainBox(["eta", "rho", "eta"])
    with pytest.raises(ValueError, match=r"^gains: 'gamma' is not a gain the design can search"):
        GainBox(["gamma"])
    with pytest.raises(ValueError, match=r"expected points of 2 coordinates, got shape \(1, 3\)"):
        GainBox(["eta", "rho"]).matrix([[0.1, 0.2, 0.3]])


def test_the_default_gains_of_each_scheme():
    core = ("eta", "rho", "lambda", "mu")
    assert scheme_gains("resilient") == core + gains_mod.OBSERVER + ("hold_decay", "du_limit")
    assert scheme_gains("dos-compensation") == core + ("hold_decay", "du_limit")
    assert scheme_gains("mfac") == core + ("du_limit",)                 # mfac has no DoS hold
    assert default_gains("resilient") == scheme_gains("resilient")
    assert default_gains("resilient", within="theorem") == core + gains_mod.OBSERVER   # the remedies: {1}, {inf}
    with pytest.raises(ValueError, match=r"^scheme: got 'pid'"):
        scheme_gains("pid")


def test_current_gains_read_the_scenario():
    sc = rmfac.paper_scenario("leader-follower", steps=10)
    g = current_gains(sc, default_gains("resilient"))
    assert g["eta"] == 0.1 and g["lambda"] == 1.0 and g["l3"] == 1.9 and g["l8"] == 0.25
    assert g["hold_decay"] == 1.0 and g["du_limit"] == math.inf
    # the unit point of the scenario's gains: du_limit = inf is clipped onto the box's upper end
    box = GainBox(list(g))
    assert box.values(box.unit(g))["du_limit"] == SEARCH_RANGES["du_limit"][1]
    # one common value per gain: a vector eta (one per lag) or du_limit (one per input) of equal entries is one
    for c, name in ((Controller(scheme="mfac", estimator="output", form="pfdl", Lu=2, eta=[0.1, 0.2]), "eta"),
                    (Controller(du_limit=[0.5, 1.0]), "du_limit")):
        with pytest.raises(ValueError, match=rf"^gains: the scenario's {name} has one value per .*one common {name}"):
            current_gains(SimpleNamespace(controller=c), [name])
    assert current_gains(SimpleNamespace(controller=Controller(du_limit=[0.5, 0.5])), ["du_limit"]) == {"du_limit": 0.5}
