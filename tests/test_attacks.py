"""Attack models: DoS schedules and FDI signals (docs/algorithm.rst "Signals", docs/scenario.rst [attack])."""
import math
import re
import tomllib

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from rmfac import FDI, DosBlock, DosSchedule, FunctionFDI, PaperFDI, ScenarioError, random_dos
from rmfac.model.attacks import (
    BiasFDI,
    FDISum,
    MarkovDos,
    NoiseFDI,
    PeriodicDos,
    RampFDI,
    RandomDos,
    ReplayFDI,
    ScalingFDI,
    SineFDI,
)
from rmfac.model.attacks.files import dos_from_toml, fdi_from_toml, make_fdi
from rmfac.model.attacks.program import fdi_memory, fdi_program_delta, paper_fdi_apply, paper_fdi_time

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


@pytest.mark.parametrize("kw, name, error", [
    ({"mean_on": 0.5}, "mean_on", ValueError),
    ({"mean_on": 0}, "mean_on", ValueError),
    ({"mean_off": -3}, "mean_off", ValueError),
    ({"mean_off": math.nan}, "mean_off", ValueError),
    ({"mean_on": math.inf}, "mean_on", ValueError),
    ({"mean_on": "10"}, "mean_on", TypeError),
])
def test_random_dos_bad_means(kw, name, error):
    # the same check (and exception type) as rmfac.montecarlo's mean_on / mean_off
    args = dict(mean_on=10, mean_off=40, seed=0)
    args.update(kw)
    with pytest.raises(error, match=rf"^{name}: got .*, expected a mean run length >= 1 step") as e:
        random_dos(100, **args)
    assert type(e.value) is error


@pytest.mark.parametrize("steps, error", [(0, ValueError), (-5, ValueError), (10.0, TypeError), (True, TypeError)])
def test_random_dos_bad_steps(steps, error):
    with pytest.raises(error, match=r"^steps: got .*, expected an integer >= 1$") as e:
        random_dos(steps, mean_on=2, mean_off=2, seed=0)
    assert type(e.value) is error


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


# ----------------------------------------------------------------------------- the FDI models (hand-computed)

def run_runner(fdi, y):
    """delta (T, N, n) of the runner path on a true trajectory y (T, N, n)."""
    T, N, n = y.shape
    r = fdi.runner(T, N, n)
    return np.array([r(k, y[k]) for k in range(T)])


def run_program(fdi, y, phase=None):
    """delta (T, N, n) of the compiled program on y (T, N, n)."""
    T, N, n = y.shape
    prog = fdi.compile(T, N, n)
    mem = fdi_memory(prog)
    out = np.empty((T, N, n))
    for k in range(T):
        fdi_program_delta(prog, k, y[k], mem, 0.0 if phase is None else float(phase), phase is not None, out[k])
    return out


def test_bias_by_hand_agents_and_window():
    fdi = BiasFDI([0.3, -0.2], agents=[1, 2], during=[[2, 4]])
    y = np.random.default_rng(0).normal(size=(6, 3, 2))
    got = run_runner(fdi, y)
    expected = np.zeros((6, 3, 2))
    for k in (2, 3):
        for i in (1, 2):
            expected[k, i] = [0.3, -0.2]
    assert_array_equal(got, expected)
    assert_array_equal(np.array([fdi(k, y[k]) for k in range(6)]), expected)
    assert_array_equal(BiasFDI(1.5)(0, np.zeros((2, 3))), np.full((2, 3), 1.5))


def test_ramp_restarts_at_each_window():
    fdi = RampFDI([1.0, -2.0], during=[[2, 5], [7, 9]])
    y = np.zeros((10, 1, 2))
    got = run_runner(fdi, y)[:, 0]
    # k:        0  1  2  3  4  5  6  7  8  9
    ramp_k = [0, 0, 0, 1, 2, 0, 0, 0, 1, 0]     # k - k0 inside a window, 0 outside
    assert_array_equal(got[:, 0], [1.0 * v for v in ramp_k])
    assert_array_equal(got[:, 1], [-2.0 * v for v in ramp_k])
    # without during, k0 = 0: delta = slope k
    assert_array_equal(run_runner(RampFDI(0.5), np.zeros((4, 1, 1)))[:, 0, 0], [0.0, 0.5, 1.0, 1.5])


def test_sine_by_hand():
    fdi = SineFDI(amplitude=[1.0, 2.0], period=[4, 8], phase=[0.0, math.pi / 2])
    got = run_runner(fdi, np.zeros((5, 1, 2)))[:, 0]
    r2 = math.sqrt(2.0)
    # component 0: sin(pi k / 2) = 0, 1, 0, -1, 0; component 1: 2 sin(pi k / 4 + pi / 2) = 2 cos(pi k / 4)
    assert_allclose(got[:, 0], [0.0, 1.0, 0.0, -1.0, 0.0], rtol=0, atol=1e-15)
    assert_allclose(got[:, 1], [2.0, r2, 0.0, -r2, -2.0], rtol=0, atol=1e-15)
    assert_allclose(SineFDI(3.0, 12)(1, np.zeros((1, 1))), [[1.5]], rtol=0, atol=1e-15)   # 3 sin(pi / 6)


def test_scaling_by_hand():
    fdi = ScalingFDI([0.5, -1.0], agents=[0])
    y = np.array([[2.0, 3.0], [4.0, 5.0]])
    assert_array_equal(fdi(0, y), [[1.0, -3.0], [0.0, 0.0]])     # yt = (1 + a) y on agent 0 only
    assert_array_equal(y + fdi(0, y), [[3.0, 0.0], [4.0, 5.0]])


def test_noise_uniform_definition_and_mask_after_drawing():
    T, N, n = 30, 3, 2
    a = np.array([0.1, 2.0])
    ref = np.random.default_rng(7).uniform(-a, a, size=(T, N, n))   # the documented draw
    full = run_runner(NoiseFDI("uniform", bound=[0.1, 2.0], seed=7), np.zeros((T, N, n)))
    assert_array_equal(full, ref)
    part = run_runner(NoiseFDI("uniform", bound=[0.1, 2.0], seed=7, agents=[2], during=[[5, 9]]),
                      np.zeros((T, N, n)))
    expected = np.zeros((T, N, n))
    expected[5:9, 2] = ref[5:9, 2]       # the same values as unmasked, zero elsewhere
    assert_array_equal(part, expected)
    assert np.all(np.abs(full) <= a)


def test_noise_gaussian_clipped():
    T, N, n = 200, 2, 1
    ref = np.clip(np.random.default_rng(3).normal(0.0, np.array([1.0]), size=(T, N, n)), -0.5, 0.5)
    got = run_runner(NoiseFDI("gaussian", std=1.0, bound=0.5, seed=3), np.zeros((T, N, n)))
    assert_array_equal(got, ref)
    assert got.max() == 0.5 and got.min() == -0.5
    unclipped = run_runner(NoiseFDI("gaussian", std=1.0, seed=3), np.zeros((T, N, n)))
    assert_array_equal(unclipped, np.random.default_rng(3).normal(0.0, 1.0, size=(T, N, n)))


def test_noise_seeds_and_length_independence():
    y = np.zeros((50, 2, 2))
    a = run_runner(NoiseFDI("uniform", bound=1.0, seed=1), y)
    b = run_runner(NoiseFDI("uniform", bound=1.0, seed=1), y)
    c = run_runner(NoiseFDI("uniform", bound=1.0, seed=2), y)
    assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    longer = run_runner(NoiseFDI("uniform", bound=1.0, seed=1), np.zeros((80, 2, 2)))
    assert_array_equal(longer[:50], a)
    # fdi(k, y) (no validate) gives the same values
    f = NoiseFDI("uniform", bound=1.0, seed=1)
    assert_array_equal(np.array([f(k, y[k]) for k in range(50)]), a)


def hand_trajectory(T, N, n):
    """y_i,c(k) = 100 i + 10 c + k (easy to read off)."""
    k, i, c = np.meshgrid(np.arange(T), np.arange(N), np.arange(n), indexing="ij")
    return (100.0 * i + 10.0 * c + k).astype(float)


def test_replay_against_hand_trajectory():
    T, N, n = 13, 2, 2
    y = hand_trajectory(T, N, n)
    fdi = ReplayFDI(record=[2, 5], during=[[6, 9], [10, 12]], agents=[1])
    yt = y + run_runner(fdi, y)
    # agent 1 sees y(2), y(3), y(4) at k = 6, 7, 8 and y(2), y(3) at k = 10, 11; itself otherwise
    src = {6: 2, 7: 3, 8: 4, 10: 2, 11: 3}
    for k in range(T):
        assert_array_equal(yt[k, 0], y[k, 0])
        assert_array_equal(yt[k, 1], y[src.get(k, k), 1])
    # the default window [[k1, T]]: from k = 5 on, looping y(2), y(3), y(4)
    yt = y + run_runner(ReplayFDI(record=[2, 5]), y)
    assert_array_equal(yt[:5], y[:5])
    assert_array_equal(yt[5:, :, 0], y[[2, 3, 4, 2, 3, 4, 2, 3], :, 0])


def test_replay_memory_interface_is_pure():
    fdi = ReplayFDI(record=[0, 2])
    mem = fdi.initial_memory(2)
    assert mem.shape == (4,) and fdi.memory_size(2) == 4
    new = fdi.record(0, 0, np.array([1.0, 2.0]), mem)
    assert_array_equal(mem, np.zeros(4))          # not modified
    new = fdi.record(1, 0, np.array([3.0, 4.0]), new)
    assert_array_equal(new, [1.0, 2.0, 3.0, 4.0])
    assert_array_equal(fdi.record(5, 0, np.array([9.0, 9.0]), new), new)   # outside the recording
    before = new.copy()
    assert_array_equal(fdi.delta_agent(3, 0, np.array([0.5, 0.5]), new), [2.5, 3.5])   # y(0 + (3 - 2) mod 2)
    assert_array_equal(new, before)
    assert_array_equal(fdi.delta_agent(1, 0, np.array([0.5, 0.5]), new), [0.0, 0.0])   # before the window


def test_replay_needs_runner():
    fdi = FDISum([BiasFDI(1.0), ReplayFDI(record=[0, 2])])
    with pytest.raises(TypeError, match=r"has memory.*runner\(steps, n_agents, n\)"):
        fdi(0, np.zeros((1, 1)))
    with pytest.raises(TypeError, match="runner"):
        ReplayFDI(record=[0, 2])(0, np.zeros((1, 1)))
    with pytest.raises(TypeError, match="runner"):
        ReplayFDI(record=[0, 2]).for_agent(0)


def test_runner_steps_in_order():
    r = BiasFDI(1.0).runner(3, 1, 1)
    r(0, np.zeros((1, 1)))
    with pytest.raises(ValueError, match="expected step 1"):
        r(2, np.zeros((1, 1)))
    with pytest.raises(ValueError, match=r"shape \(1, 1\)"):
        r(1, np.zeros((2, 1)))


def test_paper_agents_and_windows():
    fdi = PaperFDI(agents=[1], during=[[3, 5]])
    y = np.array([[1.0, 0.5], [-3.0, 2.0]])
    for k in range(7):
        expected = np.zeros((2, 2))
        if 3 <= k < 5:
            expected[1] = paper_delta_by_hand(k, *y[1])
        assert_allclose(fdi(k, y), expected, rtol=1e-13, atol=1e-15)


def test_paper_phase_shifts_time():
    y = np.array([[1.0, 0.5]])
    assert_allclose(PaperFDI(phase=40)(10, y)[0], paper_delta_by_hand(50, 1.0, 0.5), rtol=1e-13, atol=1e-15)
    assert PaperFDI(phase=40).with_paper_phase(3).phase == 3.0


def test_entries_add_up():
    y = np.random.default_rng(1).normal(size=(2, 2))
    s = FDISum([BiasFDI([1.0, 2.0]), ScalingFDI(0.5, agents=[1]), PaperFDI()])
    expected = np.array([[1.0, 2.0], [1.0, 2.0]]) + np.array([[0.0, 0.0], 0.5 * y[1]])
    expected = expected + np.array([paper_delta_by_hand(4, *y[0]), paper_delta_by_hand(4, *y[1])])
    assert_allclose(s(4, y), expected, rtol=1e-13, atol=1e-15)
    assert_allclose(s.delta_agent(4, 1, y[1], np.zeros(0)), expected[1], rtol=1e-13, atol=1e-15)
    # with a replay entry (runner path)
    T = 8
    yy = hand_trajectory(T, 2, 2)
    s2 = FDISum([BiasFDI(0.25, during=[[0, 3]]), ReplayFDI(record=[0, 2], agents=[0])])
    d = run_runner(s2, yy)
    exp = np.zeros((T, 2, 2))
    exp[:3] += 0.25
    for k in range(2, T):
        exp[k, 0] += yy[(k - 2) % 2, 0] - yy[k, 0]
    assert_array_equal(d, exp)
    assert s2.memory_size(2) == 4


def test_gain_and_scaled():
    y = np.ones((1, 2))
    assert_array_equal(BiasFDI(1.0, gain=3.0)(0, y), [[3.0, 3.0]])
    assert_array_equal(BiasFDI(1.0).scaled(2.0)(0, y), [[2.0, 2.0]])
    s = FDISum([BiasFDI(1.0), ScalingFDI(1.0)]).scaled(0.5)
    assert_array_equal(s(0, y), [[1.0, 1.0]])
    assert FDI().scaled(4.0) == FDI()
    f = BiasFDI(1.0)
    assert f.scaled(1.0) is f and f.with_paper_phase(7.0) is f


def test_function_fdi_kiy_signature_and_selection():
    calls = []

    def delta(k, i, y):
        calls.append((k, i))
        return np.full(2, 10.0 * i + k)

    fdi = FunctionFDI(delta, signature="kiy", agents=[0, 2], during=[[1, 3]])
    y = np.zeros((3, 2))
    assert_array_equal(fdi(0, y), np.zeros((3, 2)))
    assert_array_equal(fdi(2, y), [[2.0, 2.0], [0.0, 0.0], [22.0, 22.0]])
    assert calls == [(2, 0), (2, 2)]            # never called outside the selection
    assert fdi.compile(5, 3, 2) is None
    assert fdi.describe() == {"model": "callable"}
    with pytest.raises(ValueError, match="signature"):
        FunctionFDI(delta, signature="yk")
    with pytest.raises(TypeError, match="signature='kiy'"):
        FunctionFDI([delta], signature="kiy")
    # the default form stays delta(k, y_i)
    assert_array_equal(FunctionFDI(lambda k, yi: yi + k)(2, np.ones((1, 2))), [[3.0, 3.0]])
    r = fdi.runner(4, 3, 2)
    assert_array_equal([r(k, y)[2, 0] for k in range(4)], [0.0, 21.0, 22.0, 0.0])


def test_a_subclass_implements_delta():
    # the subclass interface: _delta(k, i, y) without masks or gain; no compiled form, so the engines call
    # delta_agent, which applies agents, windows and gain
    class Half(FDI):
        def _delta(self, k, i, y):
            return 0.5 * y

    f = Half(agents=[1], during=[[1, 3]], gain=2.0)
    y = np.array([[2.0, 4.0], [6.0, 8.0]])
    r = f.runner(3, 2, 2)
    assert_array_equal(r(0, y), np.zeros((2, 2)))
    assert_array_equal(r(1, y), [[0.0, 0.0], [6.0, 8.0]])
    assert_array_equal(f(1, y), [[0.0, 0.0], [6.0, 8.0]])
    assert_array_equal(f.for_agent(1)(2, y[1]), [6.0, 8.0])
    assert_array_equal(f.for_agent(1)(3, y[1]), [0.0, 0.0])
    assert f.compile(3, 2, 2) is None


def test_make_fdi_forms():
    f = lambda k, y: y  # noqa: E731
    assert isinstance(make_fdi([f, None]), FunctionFDI)           # today's per-agent list
    s = make_fdi([BiasFDI(1.0), "paper", f, None])
    assert isinstance(s, FDISum)
    assert [type(e) for e in s.entries] == [BiasFDI, PaperFDI, FunctionFDI, FDI]
    assert make_fdi({"model": "bias", "value": 2}) == BiasFDI(2)
    with pytest.raises(ValueError, match="unknown model name 'bias'"):
        make_fdi("bias")
    with pytest.raises(TypeError, match="expected a callable"):
        make_fdi(3)


# ----------------------------------------------------------------------------- FDI validation

def fdi_error(spec, match, steps=100, n_agents=3, n=2):
    with pytest.raises(ScenarioError, match=match):
        fdi_from_toml(spec).validate(steps, n_agents, n)


def test_factor_per_component_message():
    fdi_error([{"model": "bias", "value": 1}, {"model": "scaling", "factor": [1, 2, 3]}],
              re.escape("attack.fdi[1].factor: expected one number or 2 numbers (one per component), got [1, 2, 3]"))


@pytest.mark.parametrize("during, fragment", [
    ([[5, 3]], "attack.fdi.during: [[5, 3]] is not a valid [k0, k1) window"),
    ([[-1, 3]], "attack.fdi.during: [[-1, 3]] is not a valid [k0, k1) window"),
    ([[0, 10], [5, 20]], "attack.fdi.during: windows [0, 10] and [5, 20] overlap"),
    ([200, 600], "attack.fdi.during: expected a list of [k0, k1] integer step windows"),
    ([[1.0, 3]], "attack.fdi.during: expected a list of [k0, k1] integer step windows"),
    ([[True, 3]], "attack.fdi.during: expected a list"),
    ("always", "attack.fdi.during: expected a list"),
])
def test_bad_windows(during, fragment):
    fdi_error({"model": "bias", "value": 1.0, "during": during}, re.escape(fragment))


@pytest.mark.parametrize("spec, fragment", [
    ({"model": "bias", "value": 1, "agents": [3]}, "attack.fdi.agents: indices [3] out of range (expected 0..2)"),
    ({"model": "bias", "value": 1, "agents": [0, 0]}, "attack.fdi.agents: indices [0] repeated"),
    ({"model": "bias", "value": 1, "agents": "some"}, 'attack.fdi.agents: expected "all" or a list'),
    ({"model": "bias", "value": True}, "attack.fdi.value: expected one number or a list of numbers"),
    ({"model": "bias", "value": "0.3"}, "attack.fdi.value: expected one number"),
    ({"model": "bias", "value": [1, "x"]}, "attack.fdi.value: expected one number"),
    ({"model": "bias", "value": []}, "attack.fdi.value: expected one number"),
    ({"model": "bias", "value": math.inf}, "attack.fdi.value = inf: expected a number"),
    ({"model": "bias"}, "attack.fdi.value: required key is missing (model 'bias')"),
    ({"model": "bias", "value": 1, "slope": 2}, "attack.fdi.slope: unknown key for model 'bias' (expected one of "
                                                "['agents', 'during', 'gain', 'model', 'value'])"),
    ({"model": "ramp", "slope": [1, 2, 3]}, "attack.fdi.slope: expected one number or 2 numbers"),
    ({"model": "sine", "amplitude": 1}, "attack.fdi.period: required key is missing"),
    ({"model": "sine", "amplitude": 1, "period": 0}, "attack.fdi.period = 0: expected a number in (0, inf)"),
    ({"model": "sine", "amplitude": 1, "period": [4, -1]}, "attack.fdi.period = [4, -1]: expected numbers in (0, inf)"),
    ({"model": "noise", "std": 1.0}, "attack.fdi.bound: required for distribution = 'uniform'"),
    ({"model": "noise", "bound": 1.0, "std": 1.0}, "attack.fdi.std = 1.0: only for distribution = 'gaussian'"),
    ({"model": "noise", "distribution": "gaussian"}, "attack.fdi.std: required for distribution = 'gaussian'"),
    ({"model": "noise", "distribution": "cauchy", "bound": 1}, "attack.fdi.distribution = 'cauchy': expected one of"),
    ({"model": "noise", "bound": -1.0}, "attack.fdi.bound = -1.0: expected a number in [0, inf)"),
    ({"model": "noise", "bound": 1.0, "seed": 1.5}, "attack.fdi.seed = 1.5: expected an integer in [0, inf)"),
    ({"model": "noise", "bound": 1.0, "seed": -2}, "attack.fdi.seed = -2: expected an integer"),
    ({"model": "replay"}, "attack.fdi.record: required key is missing"),
    ({"model": "replay", "record": [5, 5]}, "attack.fdi.record: expected [k0, k1] with integers 0 <= k0 < k1"),
    ({"model": "replay", "record": [2, 6], "during": [[5, 30]]},
     "attack.fdi.during: window [5, 30] starts before the recording ends (record = [2, 6]; expected windows "
     "starting at k >= 6)"),
    ({"model": "paper", "period": -1}, "attack.fdi.period = -1: expected a number in (0, inf)"),
    ({"model": "paper", "phase": "x"}, "attack.fdi.phase = 'x': expected a number"),
    ({"model": "paper", "gain": False}, "attack.fdi.gain = False: expected a number"),
    ({"model": "paper", "value": 1}, "attack.fdi.value: unknown key for model 'paper'"),
    ({"model": "bias_", "value": 1}, "attack.fdi.model = 'bias_': expected one of ['none', 'paper', 'bias', 'ramp', "
                                     "'sine', 'noise', 'scaling', 'replay']"),
    ({"model": 3}, "attack.fdi.model = 3: expected one of"),
    ({"model": "callable"}, "attack.fdi.model = 'callable': a callable FDI comes only through the Python API"),
])
def test_bad_fdi_parameters(spec, fragment):
    fdi_error(spec, re.escape(fragment))


def test_paper_needs_n2_on_validate():
    fdi_error({"model": "paper"}, re.escape("attack.fdi.model = 'paper': the paper's model needs n = 2 outputs, "
                                            "got n = 3"), n=3)


def test_long_values_are_abbreviated():
    with pytest.raises(ScenarioError) as e:
        fdi_from_toml({"model": "bias", "value": ["x"] * 500})
    # the one brief() of rmfac._checks: a long list is cut and ends with its number of entries
    assert len(str(e.value)) < 400 and str(e.value).endswith("... (500 entries)")


def test_fdi_table_of_wrong_type():
    with pytest.raises(ScenarioError, match=r"attack\.fdi: expected a table \(\[attack\.fdi\]\) or an array"):
        fdi_from_toml(3)
    with pytest.raises(ScenarioError, match=r"attack\.fdi\[1\]: expected a table"):
        fdi_from_toml([{"model": "none"}, 3])


def test_today_fdi_tables_still_load():
    assert fdi_from_toml({"model": "paper", "period": 200}) == PaperFDI(200.0)
    assert type(fdi_from_toml({"model": "none", "period": 1500})) is FDI
    assert type(fdi_from_toml({})) is FDI
    with pytest.raises(ScenarioError, match=r"attack\.fdi\.period = 0"):
        fdi_from_toml({"model": "none", "period": 0})


# ----------------------------------------------------------------------------- round trips

ROUND_TRIP_FDI = [
    FDI(),
    PaperFDI(),
    PaperFDI(200.0, phase=37.5),
    PaperFDI(agents=[0], during=[[1, 5]], gain=0.5),
    BiasFDI([0.3, -0.2], agents=[1, 2], during=[[200, 600]]),
    RampFDI(0.01, during=[[0, 10], [20, 30]]),
    SineFDI(amplitude=[1, 2], period=[50, 70.5], phase=0.25),
    NoiseFDI("uniform", bound=0.1, seed=4),
    NoiseFDI("gaussian", std=[0.1, 0.2], bound=0.5, seed=9, agents=[2]),
    ScalingFDI([-0.5, 0.25]),
    ReplayFDI(record=[10, 20]),
    ReplayFDI(record=[10, 20], during=[[30, 60], [80, 90]], agents=[0, 1], gain=2.0),
    FDISum([BiasFDI(1.0), FDISum([PaperFDI(phase=3.0), ReplayFDI(record=[0, 5])])]),
]


@pytest.mark.parametrize("fdi", ROUND_TRIP_FDI, ids=lambda f: type(f).__name__)
def test_fdi_round_trip(fdi):
    d = fdi.describe()
    again = fdi_from_toml(d)
    assert again.describe() == d
    if isinstance(fdi, FDISum) and any(isinstance(e, FDISum) for e in fdi.entries):
        assert again == FDISum(fdi.leaves())       # nested sums come back flat
    else:
        assert again == fdi
    again.validate(100, 3, 2)


def test_toml_example_from_the_brief():
    text = """
[[attack.fdi]]
model = "bias"
value = [0.3, -0.2]
agents = [1, 2]
during = [[200, 600]]
[[attack.dos]]
model = "periodic"
period = 100
on = 20
offset = 10
[[attack.dos]]
model = "markov"
p_jam = 0.02
p_recover = 0.2
seed = 3
"""
    d = tomllib.loads(text)["attack"]
    fdi = fdi_from_toml(d["fdi"])
    assert fdi == FDISum([BiasFDI([0.3, -0.2], agents=[1, 2], during=[[200, 600]])])
    dos = dos_from_toml(d["dos"])
    assert dos == DosSchedule([PeriodicDos(100, 20, 10), MarkovDos(0.02, 0.2, seed=3)])
    assert dos_from_toml(dos.describe()) == dos
    h = dos.flags(1000, 3, 2)
    assert h.shape == (1000, 3, 2)
    assert np.all(h[10:30] == 0.0) and np.all(h[110:130] == 0.0)


# ----------------------------------------------------------------------------- compiled program == runner

def _random_windows(rng, T, lo=0):
    pts = np.sort(rng.choice(np.arange(lo, T + 5), size=2 * int(rng.integers(1, 3)), replace=False))
    return [[int(a), int(b)] for a, b in pts.reshape(-1, 2)]


def _random_entry(rng, T, N, n, with_paper):
    kinds = ["bias", "ramp", "sine", "noise", "scaling", "replay"] + (["paper"] if with_paper else [])
    kind = kinds[int(rng.integers(len(kinds)))]
    common = {}
    if rng.random() < 0.5:
        common["agents"] = sorted(int(i) for i in rng.choice(N, size=int(rng.integers(1, N + 1)), replace=False))
    if rng.random() < 0.3:
        common["gain"] = float(rng.uniform(-1, 2))
    vec = lambda lo=-1.0, hi=1.0: [float(x) for x in rng.uniform(lo, hi, n)]  # noqa: E731
    if kind == "replay":
        k0 = int(rng.integers(0, T // 3))
        k1 = k0 + int(rng.integers(1, T // 3))
        if rng.random() < 0.6:
            common["during"] = _random_windows(rng, T, lo=k1)
        return ReplayFDI(record=[k0, k1], **common)
    if rng.random() < 0.6:
        common["during"] = _random_windows(rng, T)
    if kind == "bias":
        return BiasFDI(vec(), **common)
    if kind == "ramp":
        return RampFDI(vec(-0.05, 0.05), **common)
    if kind == "sine":
        return SineFDI(vec(), vec(3.0, 40.0), vec(-3, 3), **common)
    if kind == "noise":
        if rng.random() < 0.5:
            return NoiseFDI("uniform", bound=vec(0, 1), seed=int(rng.integers(100)), **common)
        return NoiseFDI("gaussian", std=vec(0, 1), bound=0.8, seed=int(rng.integers(100)), **common)
    if kind == "scaling":
        return ScalingFDI(vec(), **common)
    return PaperFDI(float(rng.uniform(50, 500)), float(rng.uniform(0, 100)), **common)


@pytest.mark.parametrize("seed", range(25))
def test_compiled_program_equals_runner(seed):
    rng = np.random.default_rng(seed)
    T, N = int(rng.integers(5, 40)), int(rng.integers(1, 5))
    with_paper = seed % 2 == 0
    n = 2 if with_paper else int(rng.integers(1, 4))
    fdi = FDISum([_random_entry(rng, T, N, n, with_paper) for _ in range(int(rng.integers(1, 6)))])
    y = rng.uniform(-1, 1, size=(T, N, n))
    assert_allclose(run_program(fdi, y), run_runner(fdi, y), rtol=1e-15, atol=1e-15)
    if with_paper:
        ph = float(rng.uniform(0, 1500))
        assert_allclose(run_program(fdi, y, phase=ph), run_runner(fdi.with_paper_phase(ph), y),
                        rtol=1e-15, atol=1e-15)


def test_compiled_replay_with_two_entries_of_different_lengths():
    T, N, n = 20, 2, 1
    y = hand_trajectory(T, N, n)
    fdi = FDISum([ReplayFDI(record=[0, 3], agents=[0]), ReplayFDI(record=[2, 4], during=[[10, 15]])])
    got = run_program(fdi, y)
    assert_array_equal(got, run_runner(fdi, y))
    prog = fdi.compile(T, N, n)
    assert fdi_memory(prog, 5).shape == (5, 2, 3, N, n)
    assert_array_equal(prog.rep_src[1, 9:16], [-1, 2, 3, 2, 3, 2, -1])


def test_compiled_paper_is_bit_for_bit_today():
    T, N = 60, 3
    y = np.random.default_rng(5).normal(size=(T, N, 2))
    fdi = PaperFDI(150.0, phase=12.0)
    got = run_program(fdi, y)
    ref = np.empty((T, N, 2))
    for k in range(T):
        c5, c4, s2 = paper_fdi_time(k, 150.0, 12.0)
        for i in range(N):
            paper_fdi_apply(c5, c4, s2, y[k, i], ref[k, i])
    assert_array_equal(got, ref)
    assert_array_equal(y + got, y + ref)
    assert_array_equal(run_runner(fdi, y), ref)
    # the per-variant phase override replaces the phase
    ph = np.empty((T, N, 2))
    for k in range(T):
        c5, c4, s2 = paper_fdi_time(k, 150.0, 99.0)
        for i in range(N):
            paper_fdi_apply(c5, c4, s2, y[k, i], ph[k, i])
    assert_array_equal(run_program(fdi, y, phase=99.0), ph)


def test_compile_none_and_trivial_programs():
    prog = FDI().compile(4, 2, 3)
    assert prog.add.shape == (4, 2, 3) and not prog.add.any() and not prog.scale.any()
    assert prog.paper_period.shape == (0,) and prog.rep_k0.shape == (0,)
    assert_array_equal(run_program(FDI(), np.ones((4, 2, 3))), np.zeros((4, 2, 3)))
    assert FDISum([BiasFDI(1.0), FunctionFDI(lambda k, y: y)]).compile(4, 2, 3) is None
    with pytest.raises(ValueError, match="the program is for N = 2"):
        fdi_memory(prog, 3, 5, 3)


# ----------------------------------------------------------------------------- DoS models

def test_periodic_by_hand():
    h = DosSchedule([PeriodicDos(period=5, on=2, offset=3)]).flags(15, 1, 1)[:, 0, 0]
    #           k: 0  1  2  3  4  5  6  7  8  9 10 11 12 13 14
    assert_array_equal(h, [1, 1, 1, 0, 0, 1, 1, 1, 0, 0, 1, 1, 1, 0, 0])
    assert_array_equal(DosSchedule([PeriodicDos(3, 0)]).flags(6, 1, 1)[:, 0, 0], np.ones(6))
    assert_array_equal(DosSchedule([PeriodicDos(3, 3)]).flags(6, 1, 1)[:, 0, 0], np.zeros(6))
    h = DosSchedule([PeriodicDos(4, 1, agents=[1], components=[0])]).flags(5, 2, 2)
    assert_array_equal(h[:, 1, 0], [0, 1, 1, 1, 0])
    assert_array_equal(h[:, 0], 1.0)
    assert_array_equal(h[:, 1, 1], 1.0)


def markov_by_loop(T, n_channels_a, n_channels_c, p_jam, p_recover, seed):
    U = np.random.default_rng(seed).random((T, n_channels_a, n_channels_c))
    h = np.ones((T, n_channels_a, n_channels_c))
    for a in range(n_channels_a):
        for c in range(n_channels_c):
            for k in range(1, T):
                if h[k - 1, a, c] == 1.0:
                    h[k, a, c] = 0.0 if U[k, a, c] < p_jam else 1.0
                else:
                    h[k, a, c] = 1.0 if U[k, a, c] < p_recover else 0.0
    return h


def test_markov_against_plain_loop():
    T = 400
    h = DosSchedule([MarkovDos(0.1, 0.3, seed=5, agents=[0, 2], components=[1])]).flags(T, 3, 2)
    ref = markov_by_loop(T, 2, 1, 0.1, 0.3, 5)
    assert_array_equal(h[:, [0, 2]][:, :, [1]], ref)
    assert_array_equal(h[:, 1], 1.0)
    assert_array_equal(h[:, :, 0], 1.0)
    assert 0.0 in ref and np.all(h[0] == 1.0)
    full = DosSchedule([MarkovDos(0.05, 0.5, seed=1)]).flags(T, 2, 2)
    assert_array_equal(full, markov_by_loop(T, 2, 2, 0.05, 0.5, 1))
    assert not np.array_equal(full[:, 0, 0], full[:, 1, 1])        # one chain per channel


def test_markov_seeds():
    a = MarkovDos(0.1, 0.2, seed=1).jammed(500, 2, 2)
    assert_array_equal(a, MarkovDos(0.1, 0.2, seed=1).jammed(500, 2, 2))
    assert not np.array_equal(a, MarkovDos(0.1, 0.2, seed=2).jammed(500, 2, 2))
    assert not MarkovDos(0.0, 0.5).jammed(100, 1, 1).any()


def test_random_model_is_todays_generator():
    for seed in (0, 1, 42):
        ref = random_dos(3000, mean_on=5, mean_off=20, seed=seed).flags(3000, 2, 2)
        got = DosSchedule([RandomDos(5, 20, seed=seed)]).flags(3000, 2, 2)
        assert_array_equal(got, ref)
    a = DosSchedule([RandomDos(5, 20, seed=1, agents=[1])]).flags(2000, 2, 1)
    assert_array_equal(a[:, 0], 1.0)
    assert not np.array_equal(a, DosSchedule([RandomDos(5, 20, seed=2, agents=[1])]).flags(2000, 2, 1))


def test_dos_union_of_models():
    s = DosSchedule([DosBlock([[0, 2]], agents=[0]), PeriodicDos(3, 1, offset=1, agents=[0])])
    assert_array_equal(s.flags(7, 2, 1)[:, 0, 0], [0, 0, 1, 1, 0, 1, 1])
    assert_array_equal(s.flags(7, 2, 1)[:, 1, 0], np.ones(7))


@pytest.mark.parametrize("block, fragment", [
    ({"model": "periodic", "period": 0, "on": 0}, "attack.dos[2].period = 0: expected an integer in [1, inf)"),
    ({"model": "periodic", "period": 10, "on": 11}, "attack.dos[2].on = 11: expected an integer in [0, 10]"),
    ({"model": "periodic", "period": 10, "on": 2.5}, "attack.dos[2].on = 2.5: expected an integer"),
    ({"model": "periodic", "period": 10, "on": 2, "offset": -1}, "attack.dos[2].offset = -1: expected an integer"),
    ({"model": "periodic", "period": True, "on": 0}, "attack.dos[2].period = True: expected an integer"),
    ({"model": "periodic", "on": 2}, "attack.dos[2].period: required key is missing (model 'periodic')"),
    ({"model": "markov", "p_jam": 1.5, "p_recover": 0.1}, "attack.dos[2].p_jam = 1.5: expected a number in [0, 1]"),
    ({"model": "markov", "p_jam": 0.5, "p_recover": -0.1}, "attack.dos[2].p_recover = -0.1: expected a number in"),
    ({"model": "markov", "p_jam": 0.5, "p_recover": "0.1"}, "attack.dos[2].p_recover = '0.1': expected a number"),
    ({"model": "markov", "p_jam": 0.5, "p_recover": 0.1, "seed": 0.5}, "attack.dos[2].seed = 0.5: expected an int"),
    ({"model": "random", "mean_on": 0.5, "mean_off": 3}, "attack.dos[2].mean_on = 0.5: expected a mean run length"),
    ({"model": "random", "mean_on": 2, "mean_off": math.nan}, "attack.dos[2].mean_off = nan: expected a mean run"),
    ({"model": "random", "mean_on": 2, "mean_off": 3, "p_jam": 1}, "attack.dos[2].p_jam: unknown key in "
                                                                   "[attack.dos] for model 'random'"),
    ({"model": "bursty"}, "attack.dos[2].model = 'bursty': expected one of ['intervals', 'periodic', 'random', "
                          "'markov']"),
    ({"intervals": [[5, 3]]}, "attack.dos[2].intervals: [[5, 3]] are not valid [start, stop) intervals"),
    ({"agents": [0]}, "attack.dos[2].intervals: required key is missing (model 'intervals')"),
    ({"model": "markov", "p_jam": 0.5, "p_recover": 0.1, "agents": [0, 5]},
     "attack.dos[2].agents: indices [5] out of range (expected 0..2)"),
    ({"model": "markov", "p_jam": 0.5, "p_recover": 0.1, "components": "x"},
     'attack.dos[2].components: expected "all" or a list of integer indices'),
])
def test_bad_dos_parameters(block, fragment):
    blocks = [{"intervals": [[0, 1]]}, {"model": "periodic", "period": 4, "on": 1}, block]
    with pytest.raises(ScenarioError, match=re.escape(fragment)):
        dos_from_toml(blocks).validate(3, 2)


def test_dos_from_toml_shapes():
    with pytest.raises(ScenarioError, match=re.escape("attack.dos: expected an array of tables ([[attack.dos]] "
                                                      "blocks)")):
        dos_from_toml({"intervals": [[1, 2]]})
    with pytest.raises(ScenarioError, match=re.escape("attack.dos[0]: expected a table")):
        dos_from_toml([3])
    # today's blocks (no model key) load unchanged and describe as before
    d = [{"intervals": [[5, 8], [30, 50]], "agents": "all", "components": "all"},
         {"intervals": [[12, 14]], "agents": [1], "components": [0]}]
    s = dos_from_toml(d)
    assert s == DosSchedule([DosBlock([[5, 8], [30, 50]]), DosBlock([[12, 14]], [1], [0])])
    assert s.describe() == d


@pytest.mark.parametrize("sched", [
    DosSchedule([]),
    DosSchedule([DosBlock([[1, 4]], agents=[0]), PeriodicDos(10, 3, 2, components=[1]),
                 RandomDos(4.0, 30.0, seed=7, agents=[1, 2]), MarkovDos(0.01, 0.3, seed=11)]),
])
def test_dos_round_trip(sched):
    again = dos_from_toml(sched.describe())
    assert again == sched
    assert_array_equal(again.flags(300, 3, 2), sched.flags(300, 3, 2))


def test_dos_schedule_refuses_non_blocks():
    with pytest.raises(TypeError, match="DosSchedule: expected DoS blocks"):
        DosSchedule([{"intervals": [[0, 1]]}])
