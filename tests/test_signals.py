"""Leader references (rmfac/model/signals.py): each model against hand-computed sequences,
TOML parsing, round trips and the error messages."""
import math
import tomllib

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rmfac.errors import ScenarioError
from rmfac.model.signals import (
    ConstantLeader,
    FunctionLeader,
    Leader,
    RampLeader,
    Reference,
    SampledLeader,
    SineLeader,
    SumLeader,
    leader_from_toml,
    make_leader,
)

TOL = dict(rtol=0, atol=1e-12)
S2 = math.sqrt(2.0)
S3 = math.sqrt(3.0)


# ----------------------------------------------------------------------------- each model, by hand

def test_steps_leader_back_compat():
    ref = Leader([0, 3], [[1, -1], [4, 2]])
    assert isinstance(ref, Reference)
    assert ref.n == 2
    assert ref.starts == [0, 3]
    y = ref.trajectory(5)  # n may be omitted
    assert y.dtype == np.float64 and y.shape == (5, 2)
    assert_allclose(y, [[1, -1], [1, -1], [1, -1], [4, 2], [4, 2]], **TOL)
    assert_allclose(ref.trajectory(5, 2), y, **TOL)
    assert ref.describe() == {"starts": [0, 3], "values": [[1.0, -1.0], [4.0, 2.0]]}


def test_paper_leader_switches():
    ref = Leader([0, 500, 1000], [[5, 2], [2, 4], [4, 3]])
    y = ref.trajectory(1500)
    assert_allclose(y[[0, 499, 500, 999, 1000, 1499]], [[5, 2], [5, 2], [2, 4], [2, 4], [4, 3], [4, 3]], **TOL)
    # a horizon shorter than the last start is fine (pieces never reached)
    assert_allclose(ref.trajectory(3), [[5, 2]] * 3, **TOL)
    ref.validate(50, 2)


def test_sine_scalar_parameters():
    ref = SineLeader(amplitude=2.0, period=8, offset=1.0)
    assert ref.n is None
    y = ref.trajectory(9, n=1)[:, 0]
    # k = 0, period/8, period/4, 3 period/8, period/2, ..., period
    expected = [1.0, 1 + S2, 3.0, 1 + S2, 1.0, 1 - S2, -1.0, 1 - S2, 1.0]
    assert_allclose(y, expected, **TOL)


def test_sine_per_component_parameters():
    ref = SineLeader(amplitude=[1, 3], period=[4, 12], offset=[0, -1], phase=[0, math.pi / 2])
    assert ref.n == 2
    y = ref.trajectory(7)
    # component 0: sin(pi k / 2); component 1: -1 + 3 cos(pi k / 6)
    expected = [[0, 2], [1, -1 + 1.5 * S3], [0, 0.5], [-1, -1], [0, -2.5], [1, -1 - 1.5 * S3], [0, -4]]
    assert_allclose(y, expected, **TOL)


def test_ramp():
    y = RampLeader(slope=[0.5, -2], offset=[1, 0]).trajectory(4)
    assert_allclose(y, [[1, 0], [1.5, -2], [2, -4], [2.5, -6]], **TOL)
    assert_allclose(RampLeader(slope=3).trajectory(3, n=1)[:, 0], [0, 3, 6], **TOL)


def test_constant():
    assert_allclose(ConstantLeader([2, -1]).trajectory(3), [[2, -1]] * 3, **TOL)


def test_sum_of_terms():
    ref = SumLeader([Leader([0, 2], [[1], [5]]), RampLeader(slope=1), SineLeader(amplitude=1, period=4)])
    assert ref.n == 1
    # steps + k + sin(pi k / 2)
    assert_allclose(ref.trajectory(5)[:, 0], [1, 3, 7, 7, 9], **TOL)


def test_sampled_leader_ignores_extra_rows():
    ref = SampledLeader([[1, 2], [3, 4], [5, 6], [7, 8]])
    assert ref.n == 2
    assert_allclose(ref.trajectory(3), [[1, 2], [3, 4], [5, 6]], **TOL)
    ref.validate(4, 2)


def test_function_leader():
    ref = FunctionLeader(lambda k: [k * k, 1.0])
    assert ref.n is None
    assert_allclose(ref.trajectory(4, n=2), [[0, 1], [1, 1], [4, 1], [9, 1]], **TOL)
    assert ref.trajectory(4).shape == (4, 2)  # n from the first value
    assert ref.describe() == {"model": "callable"}


# ----------------------------------------------------------------------------- broadcasting

def test_scalar_parameters_broadcast_to_any_n():
    for n in (1, 2, 5):
        y = ConstantLeader(1.5).trajectory(2, n=n)
        assert y.shape == (2, n)
        assert_allclose(y, np.full((2, n), 1.5), **TOL)


def test_scalar_mixed_with_list():
    # amplitude scalar, period per component: [2 sin(pi k / 2), 2 sin(pi k)]
    ref = SineLeader(amplitude=2, period=[4, 2])
    assert ref.n == 2
    assert_allclose(ref.trajectory(3), [[0, 0], [2, 0], [0, 0]], **TOL)


def test_sum_broadcasts_scalar_terms():
    ref = SumLeader([ConstantLeader(1.0), RampLeader(slope=[0, 2, -1])])
    assert ref.n == 3
    assert_allclose(ref.trajectory(2), [[1, 1, 1], [1, 3, 0]], **TOL)


def test_trajectory_needs_n_when_not_fixed():
    with pytest.raises(ScenarioError, match=r"^leader: .*pass n"):
        SineLeader(amplitude=1, period=4).trajectory(3)


# ----------------------------------------------------------------------------- TOML

TOML_TEXT = """
[leader]
terms = [
    {model = "steps", starts = [0, 2], values = [[1, 0], [5, 0]]},
    {model = "ramp", slope = [1, 0.5]},
    {model = "sine", amplitude = [0, 2], period = 4, offset = 1},
]
"""


def test_toml_terms_from_text():
    ref = leader_from_toml(tomllib.loads(TOML_TEXT)["leader"])
    assert isinstance(ref, SumLeader)
    # component 0: steps + k + 1; component 1: 0.5 k + 1 + 2 sin(pi k / 2)
    assert_allclose(ref.trajectory(4, 2), [[2, 1], [3, 3.5], [8, 2], [9, 0.5]], **TOL)


@pytest.mark.parametrize("table, cls, expected", [
    ({"starts": [0, 1], "values": [[2.0], [3.0]]}, Leader, [2, 3, 3]),
    ({"model": "steps", "starts": [0, 1], "values": [[2.0], [3.0]]}, Leader, [2, 3, 3]),
    ({"samples": [[4], [5], [6], [7]]}, SampledLeader, [4, 5, 6]),
    ({"model": "constant", "offset": -2}, ConstantLeader, [-2, -2, -2]),
    ({"model": "sine", "amplitude": 1, "period": 4}, SineLeader, [0, 1, 0]),
    ({"model": "sine", "amplitude": 1, "period": 4, "phase": math.pi / 2, "offset": 1}, SineLeader, [2, 1, 0]),
    ({"model": "ramp", "slope": 2, "offset": 1}, RampLeader, [1, 3, 5]),
    ({"terms": [{"model": "constant", "offset": 1}, {"model": "ramp", "slope": -1}]}, SumLeader, [1, 0, -1]),
])
def test_toml_models(table, cls, expected):
    ref = leader_from_toml(table)
    assert type(ref) is cls
    assert_allclose(ref.trajectory(3, 1)[:, 0], expected, **TOL)


@pytest.mark.parametrize("ref", [
    Leader([0, 4], [[1, 2], [3, 4]]),
    SampledLeader([[1, 2], [3, 4.5]]),
    ConstantLeader([1, 2]),
    ConstantLeader(3),
    SineLeader(amplitude=[1, 2], period=10, offset=0.5, phase=[0, 1]),
    RampLeader(slope=0.25, offset=[1, -1]),
    SumLeader([Leader([0, 3], [[1], [2]]), SineLeader(amplitude=1, period=5), RampLeader(slope=1)]),
])
def test_round_trip(ref):
    d = ref.describe()
    again = leader_from_toml(d)
    assert again == ref
    assert type(again) is type(ref)
    assert again.describe() == d
    assert_allclose(again.trajectory(2, 2 if ref.n is None else ref.n),
                    ref.trajectory(2, 2 if ref.n is None else ref.n), **TOL)


def test_round_trip_through_toml_text():
    ref = SumLeader([SineLeader(amplitude=[1, 2], period=7), RampLeader(slope=1)])
    text = "[leader]\nterms = [" + ", ".join(
        "{" + ", ".join(f"{k} = {v!r}" for k, v in t.items()).replace("'", '"') + "}"
        for t in ref.describe()["terms"]) + "]\n"
    assert leader_from_toml(tomllib.loads(text)["leader"]) == ref


def test_describe_fills_defaults():
    assert leader_from_toml({"model": "ramp", "slope": 1}).describe() == {"model": "ramp", "offset": 0.0,
                                                                          "slope": 1.0}
    assert leader_from_toml({"model": "sine", "amplitude": 1, "period": 3}).describe() == {
        "model": "sine", "offset": 0.0, "amplitude": 1.0, "period": 3.0, "phase": 0.0}


def test_equality():
    assert SineLeader(1, 4) == SineLeader(1.0, 4.0)
    assert SineLeader(1, 4) != SineLeader(1, 5)
    assert ConstantLeader(1) != RampLeader(slope=1)
    f = lambda k: [k]  # noqa: E731
    assert FunctionLeader(f) == FunctionLeader(f)
    assert FunctionLeader(f) != FunctionLeader(lambda k: [k])


def test_callable_has_no_toml_form():
    with pytest.raises(ScenarioError, match=r"leader\.model = \"callable\": a callable reference has no TOML form"):
        leader_from_toml(FunctionLeader(lambda k: [k]).describe())


# ----------------------------------------------------------------------------- make_leader

def test_make_leader_forms():
    assert make_leader(None) is None
    ref = RampLeader(slope=1)
    assert make_leader(ref) is ref
    s = make_leader([[1.0]] * 5)
    assert isinstance(s, SampledLeader)
    assert_allclose(s.trajectory(5)[:, 0], [1] * 5, **TOL)
    s = make_leader(np.arange(6.0).reshape(3, 2))
    assert_allclose(s.trajectory(2), [[0, 1], [2, 3]], **TOL)
    f = make_leader(lambda k: (k, -k))
    assert isinstance(f, FunctionLeader)
    assert_allclose(f.trajectory(3, 2), [[0, 0], [1, -1], [2, -2]], **TOL)
    d = make_leader({"model": "constant", "offset": 7})
    assert d == ConstantLeader(7)


@pytest.mark.parametrize("spec, pattern", [
    ([1.0, 2.0], r"^leader: expected a 2-D array .* got shape \(2,\)"),
    ([[[1.0]]], r"^leader: expected a 2-D array .* got shape \(1, 1, 1\)"),
    ([[]], r"^leader: expected a 2-D array .* got shape \(1, 0\)"),
    ([[1.0, "a"]], r"^leader: expected numbers"),
    ("sine", r"^leader: expected a reference"),
    (3.0, r"^leader: expected a reference"),
    (True, r"^leader: expected a reference"),
    ([[1.0, True]], r"^leader: expected numbers"),
    (np.array([[True, False]]), r"^leader: expected numbers"),
    ([[1.0, 2.0], [1.0]], r"^leader: expected a 2-D array"),
    ([[1.0], [math.nan]], r"^leader: expected finite numbers, got \[nan\] in row 1"),
    ([[1.0], [math.inf]], r"^leader: expected finite numbers"),
])
def test_make_leader_refuses(spec, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        make_leader(spec)


def test_sampled_too_few_rows_and_wrong_n():
    ref = make_leader([[1.0, 2.0]] * 3)
    with pytest.raises(ScenarioError, match=r"^leader: expected at least 5 rows \(one per step k = 0\.\.4\), got 3"):
        ref.validate(5, 2)
    with pytest.raises(ScenarioError, match=r"^leader: rows must have n = 3 entries"):
        ref.validate(3, 3)
    with pytest.raises(ScenarioError, match=r"^leader\.samples: expected at least 4 rows"):
        leader_from_toml({"samples": [[1.0]] * 3}).validate(4, 1)


def _raises_at_2(k):
    if k == 2:
        raise RuntimeError("boom\nsecond line")
    return [0.0]


@pytest.mark.parametrize("fn, n, pattern", [
    (lambda k: [k, k], 1, r"^leader: the callable y0\(k\) returned shape \(2,\) at k = 0, expected \(1,\)"),
    (lambda k: [k] if k < 3 else [k, k], 1, r"returned shape \(2,\) at k = 3, expected \(1,\)"),
    (lambda k: 1.0, 1, r"returned shape \(\) at k = 0, expected \(1,\)"),
    (lambda k: [[k]], 1, r"returned shape \(1, 1\) at k = 0"),
    (lambda k: [math.nan if k == 1 else 0.0], 1, r"returned non-finite values at k = 1: \[nan\]"),
    (lambda k: [math.inf], None, r"non-finite values at k = 0"),
    (_raises_at_2, 1, r"^leader: the callable y0\(k\) raised at k = 2: RuntimeError: boom second line$"),
    (lambda k: "ab", 1, r"returned 'ab' at k = 0, expected 1 numbers"),
    (lambda k: None, 1, r"returned None at k = 0"),
    (lambda k: [True], 1, r"returned \[True\] at k = 0"),
    (lambda k: [k] if k < 2 else [k, k], None, r"returned shape \(2,\) at k = 2, expected \(1,\)"),
])
def test_function_leader_refused_up_front(fn, n, pattern):
    ref = make_leader(fn)
    with pytest.raises(ScenarioError, match=pattern):
        ref.validate(5, n)


def test_function_leader_long_message_is_cut():
    def fn(k):
        raise ValueError("x" * 5000)
    with pytest.raises(ScenarioError) as e:
        make_leader(fn).validate(2, 1)
    assert len(str(e.value)) < 300


# ----------------------------------------------------------------------------- bad TOML parameters

@pytest.mark.parametrize("table, pattern", [
    # strict types
    ({"model": "constant", "offset": True}, r"^leader\.offset: expected numbers, got True$"),
    ({"model": "constant", "offset": "1"}, r"^leader\.offset: expected numbers, got '1'$"),
    ({"model": "constant", "offset": [1, False]}, r"^leader\.offset: expected numbers, got \[1, False\]$"),
    ({"model": "sine", "amplitude": [[1]], "period": 2}, r"^leader\.amplitude: expected one number or a"),
    ({"model": "sine", "amplitude": [], "period": 2}, r"^leader\.amplitude: expected one number or a non-empty list"),
    ({"model": "sine", "amplitude": {"a": 1}, "period": 2}, r"^leader\.amplitude: expected one number"),
    # non-finite
    ({"model": "ramp", "slope": math.inf}, r"^leader\.slope: expected finite numbers, got inf$"),
    ({"model": "ramp", "slope": [1, math.nan]}, r"^leader\.slope: expected finite numbers, got \[1\.0, nan\]$"),
    ({"model": "sine", "amplitude": 1, "period": 4, "phase": math.nan}, r"^leader\.phase: expected finite"),
    # ranges
    ({"model": "sine", "amplitude": 1, "period": 0}, r"^leader\.period: expected numbers > 0, got 0\.0$"),
    ({"model": "sine", "amplitude": 1, "period": [4, -1]}, r"^leader\.period: expected numbers > 0"),
    # unknown keys
    ({"model": "sine", "amplitud": 1, "period": 4},
     r"^leader\.amplitud: unknown key in \[leader\] \(expected one of "
     r"\['amplitude', 'model', 'offset', 'period', 'phase'\]\)$"),
    ({"model": "ramp", "slope": 1, "period": 4}, r"^leader\.period: unknown key in \[leader\]"),
    ({"starts": [0], "values": [[1]], "offset": 1}, r"^leader\.offset: unknown key in \[leader\] \(expected one of "
                                                    r"\['model', 'starts', 'values'\]\)"),
    ({"samples": [[1]], "slope": 1}, r"^leader\.slope: unknown key in \[leader\]"),
    # missing keys
    ({"model": "sine", "period": 4}, r"^leader\.amplitude: required key is missing for model \"sine\"$"),
    ({"model": "sine", "amplitude": 1}, r"^leader\.period: required key is missing for model \"sine\"$"),
    ({"model": "ramp", "offset": 1}, r"^leader\.slope: required key is missing for model \"ramp\"$"),
    ({"model": "constant"}, r"^leader\.offset: required key is missing for model \"constant\"$"),
    ({"starts": [0]}, r"^leader\.values: required key is missing for model \"steps\"$"),
    ({"model": "steps", "values": [[1]]}, r"^leader\.starts: required key is missing for model \"steps\"$"),
    ({}, r"^leader: no model given"),
    # models
    ({"model": "cosine", "amplitude": 1}, r"^leader\.model = 'cosine': expected one of \['constant', 'ramp', "),
    ({"model": 3}, r"^leader\.model = 3: expected one of"),
    ({"model": "terms"}, r"^leader\.model = 'terms': expected one of"),
    # terms
    ({"model": "sine", "terms": []}, r"^leader\.model: a model and terms together are refused"),
    ({"terms": []}, r"^leader\.terms: expected a non-empty array of tables"),
    ({"terms": {"model": "ramp"}}, r"^leader\.terms: expected a non-empty array of tables"),
    ({"terms": [{"model": "ramp", "slope": 1}], "offset": 1}, r"^leader\.offset: unknown key in \[leader\]"),
    ({"terms": [{"model": "ramp", "slope": 1}, {"model": "sine", "amplitude": 1, "period": -4}]},
     r"^leader\.terms\[1\]\.period: expected numbers > 0, got -4\.0$"),
    ({"terms": [{"model": "ramp", "slope": 1}, {"model": "sine", "amplitude": 1}]},
     r"^leader\.terms\[1\]\.period: required key is missing for model \"sine\"$"),
    ({"terms": [{"model": "sine", "amplitud": 1, "period": 2}]},
     r"^leader\.terms\[0\]\.amplitud: unknown key in \[leader\.terms\[0\]\]"),
    ({"terms": [{"terms": [{"model": "ramp", "slope": 1}]}]}, r"^leader\.terms\[0\]\.terms: nested terms are refused"),
    ({"terms": [{"samples": [[1]]}]}, r"^leader\.terms\[0\]: no model given"),
    ({"terms": [{"model": "samples", "samples": [[1]]}]}, r"^leader\.terms\[0\]\.model = 'samples': expected one of"),
    ({"terms": [{"model": "steps", "starts": [1], "values": [[1]]}]},
     r"^leader\.terms\[0\]\.starts: starts\[0\] must be 0, got 1$"),
    ({"terms": [3]}, r"^leader\.terms\[0\]: expected a table, got 3$"),
    # steps and samples
    ({"starts": [0, 1], "values": [[1], [True]]}, r"^leader\.values: expected numbers"),
    ({"starts": [0, 1.5], "values": [[1], [2]]}, r"^leader\.starts: expected a list of integer steps"),
    ({"samples": [1, 2]}, r"^leader\.samples: expected a 2-D array"),
    ({"samples": [[1], [False]]}, r"^leader\.samples: expected numbers"),
    ({"samples": [[1], [math.nan]]}, r"^leader\.samples: expected finite numbers"),
])
def test_bad_toml_refused(table, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        leader_from_toml(table)


def test_not_a_table():
    with pytest.raises(ScenarioError, match=r"^leader: expected a table, got \[1, 2\]$"):
        leader_from_toml([1, 2])


@pytest.mark.parametrize("table, n, pattern", [
    ({"model": "sine", "amplitude": [1.0, 2.0, 3.0], "period": 4}, 2,
     r"^leader\.amplitude: expected 2 numbers \(one per output component\) or one number, got \[1\.0, 2\.0, 3\.0\]$"),
    ({"model": "sine", "amplitude": [1, 2], "period": [4, 4, 4]}, 2, r"^leader\.period: expected 2 numbers"),
    ({"model": "sine", "amplitude": [1, 2], "period": [4, 4, 4]}, None, r"^leader\.period: expected 2 numbers"),
    ({"model": "ramp", "slope": [1, 2], "offset": [0]}, 2, r"^leader\.offset: expected 2 numbers"),
    ({"model": "constant", "offset": [1, 2]}, 3, r"^leader\.offset: expected 3 numbers"),
    ({"terms": [{"model": "ramp", "slope": [1, 2]}, {"model": "constant", "offset": [1, 2, 3]}]}, 2,
     r"^leader\.terms\[1\]\.offset: expected 2 numbers"),
    ({"terms": [{"model": "ramp", "slope": 1}, {"starts": [0], "values": [[1, 2, 3]]}]}, 2,
     r"^leader\.terms\[1\]\.values: rows must have n = 2 entries, got 3$"),
    ({"starts": [0], "values": [[1, 2, 3]]}, 2, r"^leader\.values: rows must have n = 2 entries, got 3$"),
    ({"samples": [[1, 2, 3]]}, 2, r"^leader\.samples: rows must have n = 2 entries"),
])
def test_lengths_checked_against_n(table, n, pattern):
    ref = leader_from_toml(table)  # parses: lengths are a matter of n
    with pytest.raises(ScenarioError, match=pattern):
        ref.validate(1, n)
    with pytest.raises(ScenarioError, match=pattern):
        ref.trajectory(1, n)


def test_long_values_are_abbreviated():
    with pytest.raises(ScenarioError) as e:
        leader_from_toml({"model": "sine", "amplitude": list(range(1000)), "period": 4}).validate(10, 2)
    msg = str(e.value)
    assert msg.startswith("leader.amplitude: expected 2 numbers")
    assert "(1000 entries)" in msg
    assert len(msg) < 300
    with pytest.raises(ScenarioError) as e:
        make_leader([[1.0, 2.0]] * 500 + [[1.0]])
    assert len(str(e.value)) < 300


def test_validate_accepts_good_references():
    for table in ({"model": "sine", "amplitude": [1, 2], "period": 4}, {"model": "constant", "offset": 1},
                  {"terms": [{"model": "ramp", "slope": 1}, {"starts": [0, 10], "values": [[1, 2], [3, 4]]}]}):
        leader_from_toml(table).validate(5, 2)
