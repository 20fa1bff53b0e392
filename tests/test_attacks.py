"""Attack models: DoS schedules and FDI signals (ALGORITHM.md "Signals", SCENARIO.md [attack])."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from rmfac import FDI, DosBlock, DosSchedule, FunctionFDI, PaperFDI, ScenarioError, random_dos
from rmfac.attacks import make_fdi

TOL = {"rtol": 1e-13, "atol": 1e-15}


# ----------------------------------------------------------------------------- DoS schedules

def test_empty_schedule_jams_nothing():
    h = DosSchedule().flags(steps=4, n_agents=2, n=3)
    assert h.shape == (4, 2, 3)
    assert_array_equal(h, np.ones((4, 2, 3)))


def test_flags_union_of_blocks_by_hand():
    sched = DosSchedule([
        DosBlock([[1, 3]], agents=[0], components="all"),       # agent 0, both components, k = 1, 2
        DosBlock([[2, 5]], agents="all", components=[1]),       # every agent, component 1, k = 2..4
        DosBlock([[0, 1], [5, 6]], agents=[2], components=[0]),  # agent 2, component 0, k = 0 and 5
    ])
    h = sched.flags(steps=6, n_agents=3, n=2)
    expected = np.ones((6, 3, 2))
    expected[1:3, 0, :] = 0
    expected[2:5, :, 1] = 0
    expected[0, 2, 0] = expected[5, 2, 0] = 0
    assert_array_equal(h, expected)
    # spot checks written out: agent 1 loses only component 1 at k = 2, 3, 4
    assert_array_equal(h[:, 1, 1], [1, 1, 0, 0, 0, 1])
    assert_array_equal(h[:, 1, 0], [1, 1, 1, 1, 1, 1])
    # agent 0 component 1: jammed by both blocks, the union is k = 1..4
    assert_array_equal(h[:, 0, 1], [1, 0, 0, 0, 0, 1])
    assert h.dtype == np.float64


def test_overlapping_blocks_are_united_not_toggled():
    sched = DosSchedule([DosBlock([[1, 4]]), DosBlock([[2, 3]])])
    assert_array_equal(sched.flags(5, 1, 1)[:, 0, 0], [1, 0, 0, 0, 1])


def test_union_method():
    a = DosSchedule([DosBlock([[0, 1]], agents=[0])])
    b = DosSchedule([DosBlock([[2, 3]], agents=[1])])
    h = a.union(b).flags(4, 2, 1)[:, :, 0]
    assert_array_equal(h, [[0, 1], [1, 1], [1, 0], [1, 1]])
    assert len(a.blocks) == 1  # union does not modify the operands


def test_intervals_clipped_to_steps():
    sched = DosSchedule([DosBlock([[3, 100], [10, 12]])])
    h = sched.flags(steps=5, n_agents=1, n=1)
    assert h.shape == (5, 1, 1)
    assert_array_equal(h[:, 0, 0], [1, 1, 1, 0, 0])


def test_describe():
    b = DosBlock([[1, 2]], agents=[0], components="all")
    assert DosSchedule([b]).describe() == [{"intervals": [[1, 2]], "agents": [0], "components": "all"}]


@pytest.mark.parametrize("intervals", [[[5, 5]], [[6, 5]], [[-1, 3]], [[0, 2], [4, 4]]])
def test_bad_intervals(intervals):
    with pytest.raises(ScenarioError, match=r"attack\.dos\.intervals: .* are not valid \[start, stop\) intervals "
                                            r"\(expected 0 <= start < stop\)"):
        DosBlock(intervals)


@pytest.mark.parametrize("intervals", [[[1.0, 3.0]], [[1, 2, 3]], [1, 2], "1-3", [[True, 3]], [[1]]])
def test_malformed_intervals(intervals):
    with pytest.raises(ScenarioError,
                       match=r"attack\.dos\.intervals: expected a list of \[start, stop\) integer pairs"):
        DosBlock(intervals)


def test_agent_index_out_of_range():
    sched = DosSchedule([DosBlock([[0, 1]], agents=[0, 3])])
    with pytest.raises(ScenarioError, match=r"attack\.dos\.agents: indices \[3\] out of range \(expected 0\.\.2\)"):
        sched.validate(n_agents=3, n=2)
    with pytest.raises(ScenarioError, match=r"attack\.dos\.agents: indices \[3\] out of range"):
        sched.flags(2, 3, 2)


def test_component_index_out_of_range():
    sched = DosSchedule([DosBlock([[0, 1]], components=[-1, 2])])
    with pytest.raises(ScenarioError, match=r"attack\.dos\.components: indices \[-1, 2\] out of range "
                                            r"\(expected 0\.\.1\)"):
        sched.validate(n_agents=3, n=2)


@pytest.mark.parametrize("agents", ["some", 1, [0.5], [True]])
def test_agents_not_a_list(agents):
    with pytest.raises(ScenarioError, match=r"attack\.dos\.agents: expected \"all\" or a list of integer indices"):
        DosSchedule([DosBlock([[0, 1]], agents=agents)]).validate(3, 2)


# ----------------------------------------------------------------------------- random DoS

def _jammed(sched, steps):
    return 1.0 - sched.flags(steps, 1, 1)[:, 0, 0]


def test_random_dos_reproducible_for_a_seed():
    a = random_dos(5000, mean_on=5, mean_off=20, seed=42)
    b = random_dos(5000, mean_on=5, mean_off=20, seed=42)
    assert a.describe() == b.describe()
    assert_array_equal(a.flags(5000, 2, 2), b.flags(5000, 2, 2))


def test_random_dos_differs_for_another_seed():
    a = random_dos(5000, mean_on=5, mean_off=20, seed=1)
    b = random_dos(5000, mean_on=5, mean_off=20, seed=2)
    assert not np.array_equal(_jammed(a, 5000), _jammed(b, 5000))


def test_random_dos_intervals_well_formed():
    steps = 3000
    s = random_dos(steps, mean_on=4, mean_off=8, seed=3)
    (block,) = s.blocks
    ivs = block.intervals
    assert ivs
    assert ivs[0][0] >= 1  # starts received
    for (a, b), (c, _) in zip(ivs, ivs[1:]):
        assert a < b < c    # disjoint, sorted, separated by a received run
    assert all(0 <= a < b <= steps for a, b in ivs)


def test_random_dos_mean_jammed_fraction():
    steps = 200_000
    frac = _jammed(random_dos(steps, mean_on=10, mean_off=40, seed=0), steps).mean()
    assert abs(frac - 10 / (10 + 40)) < 0.03
    frac = _jammed(random_dos(steps, mean_on=30, mean_off=30, seed=5), steps).mean()
    assert abs(frac - 0.5) < 0.05


def test_random_dos_agents_and_components_subset():
    s = random_dos(2000, mean_on=5, mean_off=5, seed=9, agents=[1], components=[0])
    h = s.flags(2000, 2, 2)
    assert_array_equal(h[:, 0, :], 1.0)
    assert_array_equal(h[:, 1, 1], 1.0)
    assert h[:, 1, 0].min() == 0.0


def test_random_dos_mean_one_jams_single_steps():
    # mean_on = 1: geometric(1) = 1, every jammed run lasts exactly one step
    s = random_dos(500, mean_on=1, mean_off=3, seed=4)
    assert all(b - a == 1 for a, b in s.blocks[0].intervals)


@pytest.mark.parametrize("kw, name", [
    ({"mean_on": 0.5}, "mean_on"),
    ({"mean_on": 0}, "mean_on"),
    ({"mean_off": -3}, "mean_off"),
    ({"mean_off": math.nan}, "mean_off"),
    ({"mean_on": math.inf}, "mean_on"),
    ({"mean_on": "10"}, "mean_on"),
])
def test_random_dos_bad_means(kw, name):
    args = dict(mean_on=10, mean_off=40, seed=0)
    args.update(kw)
    with pytest.raises(ValueError, match=rf"^{name}: expected a mean run length >= 1 step"):
        random_dos(100, **args)


@pytest.mark.parametrize("steps", [0, -5, 10.0, True])
def test_random_dos_bad_steps(steps):
    with pytest.raises(ValueError, match=r"^steps: expected an integer >= 1"):
        random_dos(steps, mean_on=2, mean_off=2, seed=0)


# ----------------------------------------------------------------------------- FDI

def test_no_fdi_is_zero():
    y = np.arange(6.0).reshape(3, 2)
    assert_array_equal(FDI()(7, y), np.zeros((3, 2)))
    assert_array_equal(FDI().for_agent(1)(7, np.ones(2)), np.zeros(2))
    assert isinstance(make_fdi(None), FDI) and type(make_fdi("none")) is FDI
    assert isinstance(make_fdi("paper"), PaperFDI)


def test_function_fdi_single_callable_per_agent_y():
    calls = []

    def delta(k, yi):
        calls.append((k, yi.copy()))
        return k * yi + np.array([1.0, -1.0])

    fdi = FunctionFDI(delta)
    y = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    out = fdi(2, y)
    assert_allclose(out, [[3.0, 3.0], [7.0, 7.0], [11.0, 11.0]], **TOL)
    assert len(calls) == 3
    for i, (k, yi) in enumerate(calls):
        assert k == 2
        assert_array_equal(yi, y[i])
    assert_allclose(fdi.for_agent(1)(3, [1.0, 1.0]), [4.0, 2.0], **TOL)
    assert make_fdi(delta).delta is delta


def test_function_fdi_cannot_change_y_in_place():
    def delta(k, yi):
        yi += 100.0
        return np.zeros(2)

    y = np.ones((2, 2))
    FunctionFDI(delta)(0, y)
    assert_array_equal(y, np.ones((2, 2)))


def test_function_fdi_per_agent_list_none_unattacked():
    fdi = FunctionFDI([lambda k, y: 0.5 * y, None, lambda k, y: np.full(2, float(k))])
    y = np.array([[2.0, 4.0], [3.0, 3.0], [1.0, 1.0]])
    out = fdi(7, y)
    assert_allclose(out, [[1.0, 2.0], [0.0, 0.0], [7.0, 7.0]], **TOL)
    assert_allclose(fdi.for_agent(0)(0, [2.0, 4.0]), [1.0, 2.0], **TOL)
    assert_allclose(fdi.for_agent(1)(0, [2.0, 4.0]), [0.0, 0.0], **TOL)
    assert_allclose(fdi.for_agent(2)(5, [2.0, 4.0]), [5.0, 5.0], **TOL)


def test_function_fdi_leading_batch_axes():
    fdi = FunctionFDI([None, lambda k, y: -y])
    y = np.arange(12.0).reshape(3, 2, 2)      # (B, N, n)
    out = fdi(0, y)
    assert out.shape == (3, 2, 2)
    assert_array_equal(out[:, 0], 0.0)
    assert_array_equal(out[:, 1], -y[:, 1])


def test_function_fdi_list_length_must_match_agents():
    fdi = FunctionFDI([None, None])
    with pytest.raises(ValueError, match=r"fdi: got 2 callables for 3 agents"):
        fdi(0, np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"fdi: no callable for agent 2"):
        fdi.for_agent(2)


@pytest.mark.parametrize("bad", [3, "paperish", [None, 3]])
def test_function_fdi_rejects_non_callables(bad):
    with pytest.raises(TypeError, match="fdi: expected a callable"):
        FunctionFDI(bad)


def paper_delta_by_hand(k, y1, y2, T=1500.0):
    d1 = 0.5 * math.cos(5 * math.pi * k / T) * math.sin(y1) + \
        0.5 * math.cos(4 * math.pi * k / T) * math.sin(y1) * math.cos(y2)
    d2 = 0.5 * math.cos(5 * math.pi * k / T) * math.cos(y1) + \
        0.5 * math.sin(2 * math.pi * k / T) * math.sin(y1) * math.cos(y2)
    return d1, d2


def test_paper_fdi_hand_points():
    fdi = PaperFDI(period=1500)
    # k = 0, y = (pi/2, 0): d1 = 0.5 + 0.5 = 1, d2 = 0.5 cos(pi/2) + 0 = 0
    assert_allclose(fdi(0, np.array([[math.pi / 2, 0.0]])), [[1.0, 0.0]], rtol=0, atol=1e-15)
    # k = 300 (T = 1500): cos(pi) = -1, cos(4pi/5) = -(1 + sqrt5)/4, sin(2pi/5) = sqrt(10 + 2 sqrt5)/4
    # y = (pi/6, pi/3): sin y1 = 1/2, cos y1 = sqrt3/2, cos y2 = 1/2
    c45 = -(1 + math.sqrt(5)) / 4
    s25 = math.sqrt(10 + 2 * math.sqrt(5)) / 4
    d1 = -0.25 + 0.125 * c45
    d2 = -math.sqrt(3) / 4 + 0.125 * s25
    assert_allclose(fdi(300, np.array([[math.pi / 6, math.pi / 3]])), [[d1, d2]], rtol=1e-14, atol=1e-15)
    # k = 750: cos(5pi/2) = 0, cos(2pi) = 1, sin(pi) = 0 -> d = (0.5 sin y1 cos y2, 0)
    y = np.array([[0.3, -1.2], [2.0, 0.7]])
    expected = [[0.5 * math.sin(0.3) * math.cos(-1.2), 0.0], [0.5 * math.sin(2.0) * math.cos(0.7), 0.0]]
    assert_allclose(fdi(750, y), expected, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("k", [0, 1, 137, 1499, 2600])
def test_paper_fdi_matches_formula(k):
    y = np.array([[1.0, 0.5], [-3.0, 2.0], [0.0, 4.0]])
    out = PaperFDI(1500.0)(k, y)
    assert out.shape == (3, 2)
    for i in range(3):
        assert_allclose(out[i], paper_delta_by_hand(k, *y[i]), rtol=1e-13, atol=1e-15)
    # a different period changes the signal
    out_T = PaperFDI(period=100.0)(k, y)
    for i in range(3):
        assert_allclose(out_T[i], paper_delta_by_hand(k, *y[i], T=100.0), rtol=1e-13, atol=1e-15)


def test_paper_fdi_for_agent_and_batch():
    fdi = PaperFDI()
    assert_allclose(fdi.for_agent(0)(10, [1.0, 0.5]), paper_delta_by_hand(10, 1.0, 0.5), rtol=1e-13, atol=1e-15)
    y = np.random.default_rng(0).normal(size=(4, 3, 2))
    out = fdi(10, y)
    assert out.shape == (4, 3, 2)
    assert_allclose(out[2, 1], paper_delta_by_hand(10, *y[2, 1]), rtol=1e-13, atol=1e-15)
    assert fdi.describe() == {"model": "paper", "period": 1500.0}


def test_paper_fdi_needs_n2():
    with pytest.raises(ValueError, match="n = 2"):
        PaperFDI()(0, np.zeros((3, 3)))
