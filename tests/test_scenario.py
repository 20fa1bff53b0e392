"""Scenario TOML files (docs/scenario.rst) and the paper's two scenarios (docs/algorithm.rst)."""
import math
import os
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import rmfac
from rmfac import GraphError, ScenarioError
from rmfac.model.attacks import FDI, PaperFDI
from rmfac.model.signals import Disturbance, PaperDisturbance

# scenarios with gains outside the theorem's intervals are valid files (the run goes ahead); the warning itself
# is tested in test_gains.py
pytestmark = [pytest.mark.filterwarnings(w) for w in (
    "ignore::rmfac.errors.GainRangeWarning",
)]

TOL = {"rtol": 1e-14, "atol": 1e-15}

FULL = """\
steps = 40                        # T

[graph]
adjacency = [[0,0,1],[1,0,0],[0,1,0]]
pinning = [1,0,0]

[leader]
starts = [0, 10, 25]
values = [[5,2],[2,4],[4,3]]

[plant]
model = "paper"
weights = [[2,1,2,2,1],[2,1.5,2,2,1.25],[3,1,2,2.5,1]]
initial_output = [[1,0.5],[3,2],[2,4]]

[disturbance]
model = "paper"
period = 300

[attack.fdi]
model = "paper"
period = 200

[[attack.dos]]
intervals = [[5,8],[30,50]]
agents = "all"
components = "all"

[[attack.dos]]
intervals = [[12,14]]
agents = [1]
components = [0]

[controller]
scheme = "resilient"
eta = 0.2
rho = 0.3
lambda = 1.5
mu = 0.5
l = [0.1, 0.35, 1.8, 0.1, 0.005, 0.7, 0.26, 0.013]
phi0 = [[-2,0],[0.5,-1]]
eps1 = 1e-4
eps2 = 2e-6
matrix_norm = "fro"
u_init = [[0,1],[2,3],[4,5]]
"""

MINIMAL = """\
steps = 10

[graph]
adjacency = [[0,0,1],[1,0,0],[0,1,0]]

[plant]
initial_output = [[1,0.5],[3,2],[2,4]]

[controller]
scheme = "resilient"
eta = 0.1
rho = 0.1
lambda = 1.0
mu = 1.0
l = [0.1, 0.35, 1.8, 0.1, 0.005, 0.7, 0.26, 0.013]
"""


def write(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def edit(text, old, new):
    """Replace ``old`` (which must occur exactly once) by ``new``."""
    assert text.count(old) == 1, old
    return text.replace(old, new)


def load_error(tmp_path, text, *fragments, exc=ScenarioError):
    """Load ``text``; it must fail with a message starting with the file name and
    containing every fragment (plain strings, not regexes)."""
    path = write(tmp_path, text)
    with pytest.raises(exc) as e:
        rmfac.load_scenario(path)
    msg = str(e.value)
    assert msg.startswith(f"{path}: "), msg
    for f in fragments:
        assert f in msg, (f, msg)
    assert "\n" not in msg
    return msg


# ----------------------------------------------------------------------------- valid files

def test_full_file_values_as_written(tmp_path):
    path = write(tmp_path, FULL)
    sc = rmfac.load_scenario(path)
    assert sc.source == str(path)
    assert sc.steps == 40
    assert (sc.n_agents, sc.n, sc.m) == (3, 2, 2)
    assert_allclose(sc.graph.adjacency, [[0, 0, 1], [1, 0, 0], [0, 1, 0]], **TOL)
    assert_allclose(sc.graph.pinning, [1, 0, 0], **TOL)
    assert not sc.leaderless
    assert sc.leader.starts == [0, 10, 25]
    assert_allclose(sc.leader.values, [[5, 2], [2, 4], [4, 3]], **TOL)
    y0 = sc.reference()
    assert y0.shape == (40, 2)
    assert_allclose(y0[[0, 9, 10, 24, 25, 39]], [[5, 2], [5, 2], [2, 4], [2, 4], [4, 3], [4, 3]], **TOL)
    assert isinstance(sc.plant, rmfac.PaperPlant)
    assert_allclose(sc.plant.weights, [[2, 1, 2, 2, 1], [2, 1.5, 2, 2, 1.25], [3, 1, 2, 2.5, 1]], **TOL)
    assert_allclose(sc.initial_output, [[1, 0.5], [3, 2], [2, 4]], **TOL)
    assert isinstance(sc.disturbance, PaperDisturbance) and sc.disturbance.period == 300
    assert isinstance(sc.fdi, PaperFDI) and sc.fdi.period == 200
    h = sc.dos_flags()
    assert h.shape == (40, 3, 2)
    expected = np.ones((40, 3, 2))
    expected[5:8] = 0
    expected[30:40] = 0            # [30, 50) clipped to steps = 40
    expected[12:14, 1, 0] = 0
    assert_array_equal(h, expected)
    c = sc.controller
    assert c.scheme == "resilient"
    assert (c.eta, c.rho, c.lam, c.mu) == (0.2, 0.3, 1.5, 0.5)
    assert_allclose(c.l, [0.1, 0.35, 1.8, 0.1, 0.005, 0.7, 0.26, 0.013], **TOL)
    assert_allclose(c.phi0, [[-2, 0], [0.5, -1]], **TOL)
    assert (c.eps1, c.eps2, c.matrix_norm) == (1e-4, 2e-6, "fro")
    assert_allclose(c.u_init, [[0, 1], [2, 3], [4, 5]], **TOL)
    g = c.gains()
    assert (g.eta, g.rho, g.lam, g.mu, g.eps1, g.eps2, g.matrix_norm) == (0.2, 0.3, 1.5, 0.5, 1e-4, 2e-6, "fro")


def test_full_file_disturbance_and_fdi_use_their_periods(tmp_path):
    sc = rmfac.load_scenario(write(tmp_path, FULL))
    d = sc.disturbance_array()
    assert d.shape == (40, 3, 2)
    # d1 = 0.1 cos(2 pi k/300), d2 = 0.1 sin(2 pi k/300), the same for every agent
    for k in (0, 7, 39):
        for i in range(3):
            assert_allclose(d[k, i], [0.1 * math.cos(2 * math.pi * k / 300), 0.1 * math.sin(2 * math.pi * k / 300)],
                            **TOL)
    # FDI with T = 200 at k = 50: cos(5 pi/4), cos(pi) = -1, sin(pi/2) = 1; y = (pi/2, 0)
    c54 = -math.sqrt(2) / 2
    assert_allclose(sc.fdi(50, np.array([[math.pi / 2, 0.0]])), [[0.5 * c54 - 0.5, 0.5]], rtol=1e-14, atol=1e-15)


def test_full_file_to_dict_round_trip(tmp_path):
    sc = rmfac.load_scenario(write(tmp_path, FULL))
    again = rmfac.scenario_from_dict(sc.to_dict())
    assert again.to_dict() == sc.to_dict()


def test_minimal_file_defaults_filled(tmp_path):
    sc = rmfac.load_scenario(write(tmp_path, MINIMAL))
    assert sc.leaderless and sc.leader is None and sc.reference() is None
    assert_allclose(sc.graph.pinning, [0, 0, 0], **TOL)
    c = sc.controller
    assert_allclose(c.phi0, [[-1, 0], [0, -1]], **TOL)    # -I
    assert c.eps1 == 1e-5 and c.eps2 == 1e-5
    assert c.matrix_norm == "2"
    assert_allclose(c.u_init, np.zeros((3, 2)), **TOL)
    # weights w_i = (2, 1 + 0.1 (i-1), 2, 2, 1 + 0.05 (i-1)), i = 1..N (1-based)
    assert_allclose(sc.plant.weights[0], [2, 1, 2, 2, 1], **TOL)
    assert_allclose(sc.plant.weights[2], [2, 1.2, 2, 2, 1.1], **TOL)
    assert_allclose(sc.plant.weights[1], [2, 1.1, 2, 2, 1.05], **TOL)
    # no disturbance, no FDI, no DoS
    assert type(sc.disturbance) is Disturbance
    assert_array_equal(sc.disturbance_array(), np.zeros((10, 3, 2)))
    assert type(sc.fdi) is FDI
    assert_array_equal(sc.dos_flags(), np.ones((10, 3, 2)))
    d = sc.to_dict()
    assert d["controller"]["phi0"] == [[-1.0, 0.0], [0.0, -1.0]]
    assert d["controller"]["eps1"] == 1e-5 and d["controller"]["eps2"] == 1e-5
    assert d["controller"]["u_init"] == [[0.0, 0.0]] * 3
    assert d["attack"] == {"fdi": {"model": "none"}, "dos": []}


def test_baseline_scheme_needs_no_l(tmp_path):
    text = edit(edit(MINIMAL, 'scheme = "resilient"', 'scheme = "mfac"'),
                "l = [0.1, 0.35, 1.8, 0.1, 0.005, 0.7, 0.26, 0.013]\n", "")
    sc = rmfac.load_scenario(write(tmp_path, text))
    assert sc.controller.scheme == "mfac" and sc.controller.l is None


@pytest.mark.parametrize("old, new", [
    ("eta = 0.1", "eta = 1"),          # eta in (0, 1]: 1 is allowed
    ("rho = 0.1", "rho = 1.0"),
    ("mu = 1.0", "mu = 1e-9"),
    ("lambda = 1.0", "lambda = 3"),    # integers are numbers
])
def test_boundary_values_accepted(tmp_path, old, new):
    rmfac.load_scenario(write(tmp_path, edit(MINIMAL, old, new)))


def test_eps_zero_accepted(tmp_path):
    sc = rmfac.load_scenario(write(tmp_path, MINIMAL + "eps1 = 0\neps2 = 0.0\n"))
    assert sc.controller.eps1 == 0.0 and sc.controller.eps2 == 0.0


# ----------------------------------------------------------------------------- file-level errors

def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError, match=re.escape(f"{path}: no such file")):
        rmfac.load_scenario(path)


def test_directory(tmp_path):
    with pytest.raises(ScenarioError, match=re.escape(f"{tmp_path}: is a directory")):
        rmfac.load_scenario(tmp_path)


def test_invalid_toml(tmp_path):
    load_error(tmp_path, "steps = = 3\n", "invalid TOML")
    load_error(tmp_path, FULL + "\n[graph]\nadjacency = [[0]]\n", "invalid TOML")   # table defined twice


def test_not_utf8(tmp_path):
    path = tmp_path / "bin.toml"
    path.write_bytes(b"steps = 1\n# \xff\xfe\n")
    with pytest.raises(ScenarioError, match=re.escape(f"{path}: invalid TOML")):
        rmfac.load_scenario(path)


# ----------------------------------------------------------------------------- keys

def test_unknown_top_level_key(tmp_path):
    load_error(tmp_path, "colour = 1\n" + MINIMAL, "colour", "unknown key in top level", "expected one of")


def test_unknown_key_in_controller(tmp_path):
    load_error(tmp_path, edit(MINIMAL, "[controller]\n", "[controller]\ngain = 2\n"),
               "controller.gain", "unknown key in [controller]", "'eta'")


@pytest.mark.parametrize("table, key", [("graph", "weights"), ("plant", "x0"), ("leader", "times")])
def test_unknown_key_in_other_tables(tmp_path, table, key):
    text = edit(FULL, f"[{table}]\n", f"[{table}]\n{key} = 1\n")
    load_error(tmp_path, text, f"{table}.{key}", f"unknown key in [{table}]")


def test_unknown_key_in_dos_block(tmp_path):
    load_error(tmp_path, edit(FULL, 'agents = [1]\n', 'agents = [1]\nchannels = [0]\n'),
               "attack.dos[1].channels", "unknown key in [attack.dos]")


def test_missing_steps(tmp_path):
    load_error(tmp_path, edit(MINIMAL, "steps = 10\n", ""), "steps", "required key is missing")


@pytest.mark.parametrize("line, key", [
    ("initial_output = [[1,0.5],[3,2],[2,4]]\n", "plant.initial_output"),
    ("adjacency = [[0,0,1],[1,0,0],[0,1,0]]\n", "graph.adjacency"),
])
def test_missing_required_key(tmp_path, line, key):
    load_error(tmp_path, edit(MINIMAL, line, ""), key, "required key is missing")


@pytest.mark.parametrize("line, attr", [("eta = 0.1\n", "eta"), ("rho = 0.1\n", "rho"), ("lambda = 1.0\n", "lam"),
                                        ("mu = 1.0\n", "mu"), ('scheme = "resilient"\n', "scheme")])
def test_controller_keys_default_from_the_registry(tmp_path, line, attr):
    p = tmp_path / "s.toml"
    p.write_text(edit(MINIMAL, line, ""))
    c = rmfac.load_scenario(p).controller
    expected = {"eta": 0.1, "rho": 0.1, "lam": 1.0, "mu": 1.0, "scheme": "resilient"}[attr]   # the paper's values
    assert getattr(c, attr) == expected


def test_l_defaults_to_the_chosen_gains(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(edit(MINIMAL, "l = [0.1, 0.35, 1.8, 0.1, 0.005, 0.7, 0.26, 0.013]\n", ""))
    assert rmfac.load_scenario(p).controller.l.tolist() == [0.53, 0.53, 1.90, 0.26, 0.07, 1.35, 0.50, 0.25]


def test_controller_table_is_optional(tmp_path):
    parts = re.split(r"(?m)^(?=\[)", MINIMAL)
    p = tmp_path / "s.toml"
    p.write_text("".join(q for q in parts if not q.startswith("[controller]")))
    c = rmfac.load_scenario(p).controller
    assert (c.scheme, c.eta, c.rho, c.lam, c.mu, c.estimator, c.form) == ("resilient", 0.1, 0.1, 1.0, 1.0,
                                                                          "neighborhood", "cfdl")


@pytest.mark.parametrize("table", ["graph", "plant"])
def test_missing_required_table(tmp_path, table):
    # drop the table header and its keys by keeping only the other tables
    parts = re.split(r"(?m)^(?=\[)", MINIMAL)
    text = "".join(p for p in parts if not p.startswith(f"[{table}]"))
    load_error(tmp_path, text, f"[{table}]", "required table is missing")


# ----------------------------------------------------------------------------- values out of range

@pytest.mark.parametrize("old, new, fragments", [
    ("eta = 0.1", "eta = 0", ("controller.eta = 0", "expected a finite number in (0, inf)")),
    ("eta = 0.1", "eta = -0.1", ("controller.eta = -0.1", "(0, inf)")),
    ("eta = 0.1", "eta = nan", ("controller.eta = nan", "finite")),
    ("eta = 0.1", 'eta = "0.1"', ("controller.eta = '0.1'", "a finite number")),
    ("eta = 0.1", "eta = true", ("controller.eta = True", "a finite number")),
    ("rho = 0.1", "rho = 0", ("controller.rho = 0", "(0, 2]")),
    ("rho = 0.1", "rho = 2.5", ("controller.rho = 2.5", "(0, 2]")),
    ("lambda = 1.0", "lambda = 0", ("controller.lambda = 0", "(0, inf)")),
    ("lambda = 1.0", "lambda = inf", ("controller.lambda = inf", "finite")),
    ("mu = 1.0", "mu = -1", ("controller.mu = -1", "(0, inf)")),
    ("mu = 1.0", "mu = 0", ("controller.mu = 0", "(0, inf)")),
    ("steps = 10", "steps = 0", ("steps = 0", "expected an integer in [1, 2147483647]")),
    ("steps = 10", "steps = -4", ("steps = -4", "an integer")),
    ("steps = 10", "steps = 10.0", ("steps = 10.0", "an integer")),
])
def test_out_of_range(tmp_path, old, new, fragments):
    load_error(tmp_path, edit(MINIMAL, old, new), *fragments)


@pytest.mark.parametrize("key, value, fragments", [
    ("eps1", "-1", ("controller.eps1 = -1", "[0, inf)")),
    ("eps2", "-1e-9", ("controller.eps2 = -1e-09", "[0, inf)")),
])
def test_eps_out_of_range(tmp_path, key, value, fragments):
    load_error(tmp_path, MINIMAL + f"{key} = {value}\n", *fragments)


@pytest.mark.parametrize("old, new", [
    ("period = 300", "period = 0"),
    ("period = 200", "period = -1"),
])
def test_period_out_of_range(tmp_path, old, new):
    key = "disturbance.period" if "300" in old else "attack.fdi.period"
    load_error(tmp_path, edit(FULL, old, new), key, "(0, inf)")


def test_unknown_scheme(tmp_path):
    load_error(tmp_path, edit(MINIMAL, 'scheme = "resilient"', 'scheme = "pid"'),
               "controller.scheme = 'pid'", "expected one of", "'resilient'", "'mfac'", "'dos-compensation'")


@pytest.mark.parametrize("value, shown", [('"inf"', "'inf'"), ("2", "2"), ('"Fro"', "'Fro'")])
def test_matrix_norm_choices(tmp_path, value, shown):
    load_error(tmp_path, MINIMAL + f"matrix_norm = {value}\n", f"controller.matrix_norm = {shown}",
               "expected one of", "'2'", "'fro'")


@pytest.mark.parametrize("table, value", [("disturbance", "wind"), ("attack.fdi", "bogus")])
def test_unknown_signal_model(tmp_path, table, value):
    load_error(tmp_path, MINIMAL + f'\n[{table}]\nmodel = "{value}"\n', f"{table}.model = '{value}'",
               "expected one of")


def test_unknown_plant_model(tmp_path):
    load_error(tmp_path, edit(FULL, 'model = "paper"\nweights', 'model = "quadcopter"\nweights'),
               "plant.model = 'quadcopter'", "expected")


# ----------------------------------------------------------------------------- shapes

@pytest.mark.parametrize("old, new, fragments", [
    ("initial_output = [[1,0.5],[3,2],[2,4]]", "initial_output = [[1,0.5],[3,2]]",
     ("plant.initial_output", "expected shape (3, 2), got (2, 2)")),
    ("initial_output = [[1,0.5],[3,2],[2,4]]", "initial_output = [[1,0.5,0],[3,2,0],[2,4,0]]",
     ("plant.initial_output", "expected shape (3, 2), got (3, 3)")),
    ("l = [0.1, 0.35, 1.8, 0.1, 0.005, 0.7, 0.26, 0.013]", "l = [0.1, 0.35, 1.8, 0.1, 0.005, 0.7, 0.26]",
     ("controller.l", "expected shape (8,)", "got (7,)")),
    ("phi0 = [[-2,0],[0.5,-1]]", "phi0 = [[-1,0,0],[0,-1,0],[0,0,-1]]",
     ("controller.phi0", "expected shape (2, 2), got (3, 3)")),
    ("phi0 = [[-2,0],[0.5,-1]]", "phi0 = [-1, -1]",
     ("controller.phi0", "(2, 2)")),
    ("u_init = [[0,1],[2,3],[4,5]]", "u_init = [[0,1],[2,3]]",
     ("controller.u_init", "expected shape (3, 2), got (2, 2)")),
    ("weights = [[2,1,2,2,1],[2,1.5,2,2,1.25],[3,1,2,2.5,1]]", "weights = [[2,1,2,2],[2,1.5,2,2],[3,1,2,2.5]]",
     ("plant.weights", "expected shape (3, 5), got (3, 4)")),
    ("values = [[5,2],[2,4],[4,3]]", "values = [[5,2,1],[2,4,1],[4,3,1]]",
     ("leader.values", "n = 2")),
    ("values = [[5,2],[2,4],[4,3]]", "values = [[5,2],[2,4]]",
     ("leader.starts", "expected 2 entries")),
])
def test_wrong_shapes(tmp_path, old, new, fragments):
    load_error(tmp_path, edit(FULL, old, new), *fragments)


def test_non_finite_initial_output(tmp_path):
    load_error(tmp_path, edit(FULL, "[2,4]]\n\n[disturbance]", "[2,nan]]\n\n[disturbance]"),
               "plant.initial_output", "finite")


def test_boolean_matrix_entries(tmp_path):
    load_error(tmp_path, edit(FULL, "phi0 = [[-2,0],[0.5,-1]]", "phi0 = [[true,0],[0,-1]]"),
               "controller.phi0", "got True (bool) at [0, 0]")


# ----------------------------------------------------------------------------- graph and leader

def test_graph_without_spanning_tree(tmp_path):
    text = edit(MINIMAL, "adjacency = [[0,0,1],[1,0,0],[0,1,0]]", "adjacency = [[0,0,0],[0,0,0],[1,1,0]]")
    load_error(tmp_path, text, "graph: the digraph has no directed spanning tree", "agents [1]", exc=GraphError)


def test_graph_unreachable_from_leader(tmp_path):
    text = edit(edit(FULL, "adjacency = [[0,0,1],[1,0,0],[0,1,0]]", "adjacency = [[0,0,0],[1,0,0],[0,1,0]]"),
                "pinning = [1,0,0]", "pinning = [0,0,1]")
    load_error(tmp_path, text, "graph: agents [0, 1] are not reachable from the leader", exc=GraphError)


@pytest.mark.parametrize("old, new, fragments", [
    ("adjacency = [[0,0,1],[1,0,0],[0,1,0]]", "adjacency = [[0,0,1],[1,1,0],[0,1,0]]",
     ("graph.adjacency", "self-loops at agents [1]")),
    ("adjacency = [[0,0,1],[1,0,0],[0,1,0]]", "adjacency = [[0,0,1],[1,0,0],[0,-1,0]]",
     ("graph.adjacency", "negative weights at [[2, 1]]")),
    ("adjacency = [[0,0,1],[1,0,0],[0,1,0]]", "adjacency = [[0,0,1],[1,0,0]]",
     ("graph.adjacency", "square")),
    ("pinning = [1,0,0]", "pinning = [1,0]", ("graph.pinning", "expected 3 numbers")),
    ("pinning = [1,0,0]", "pinning = [1,0,-2]", ("graph.pinning", "agents [2]")),
])
def test_graph_validation_in_file(tmp_path, old, new, fragments):
    load_error(tmp_path, edit(FULL, old, new), *fragments, exc=GraphError)


def test_leader_block_in_leaderless_file(tmp_path):
    load_error(tmp_path, edit(FULL, "pinning = [1,0,0]", "pinning = [0,0,0]"),
               "leader", "refused in a leaderless scenario")


def test_missing_leader_in_pinned_file(tmp_path):
    text = edit(FULL, "[leader]\nstarts = [0, 10, 25]\nvalues = [[5,2],[2,4],[4,3]]\n", "")
    load_error(tmp_path, text, "leader", "required when some pinning gain is positive")


@pytest.mark.parametrize("starts, fragment", [
    ("[1, 10, 25]", "leader.starts: starts[0] must be 0, got 1"),
    ("[0, 25, 10]", "leader.starts: must increase strictly, got [0, 25, 10]"),
    ("[0, 10, 10]", "leader.starts: must increase strictly"),
    ("[0, 10.5, 25]", "leader.starts: expected a list of integer steps"),
])
def test_leader_starts(tmp_path, starts, fragment):
    load_error(tmp_path, edit(FULL, "starts = [0, 10, 25]", f"starts = {starts}"), fragment)


# ----------------------------------------------------------------------------- DoS blocks

@pytest.mark.parametrize("intervals", ["[[8,5]]", "[[5,5]]", "[[5,8],[30,30]]"])
def test_dos_start_not_before_stop(tmp_path, intervals):
    load_error(tmp_path, edit(FULL, "intervals = [[12,14]]", f"intervals = {intervals}"),
               "attack.dos[1].intervals", "not valid [start, stop) intervals", "0 <= start < stop")


def test_dos_intervals_not_integer_pairs(tmp_path):
    load_error(tmp_path, edit(FULL, "intervals = [[12,14]]", "intervals = [[12.0,14]]"),
               "attack.dos[1].intervals", "integer pairs")


def test_dos_missing_intervals(tmp_path):
    load_error(tmp_path, edit(FULL, "intervals = [[12,14]]\n", ""), "attack.dos[1].intervals",
               "required key is missing")


@pytest.mark.parametrize("old, new, fragment", [
    ("agents = [1]", "agents = [3]", "attack.dos[1].agents: indices [3] out of range (expected 0..2)"),
    ("agents = [1]", "agents = [0, -1]", "attack.dos[1].agents: indices [-1] out of range"),
    ("components = [0]", "components = [2]", "attack.dos[1].components: indices [2] out of range (expected 0..1)"),
    ("agents = [1]", 'agents = "some"', 'attack.dos[1].agents: expected "all" or a list of integer indices'),
])
def test_dos_indices(tmp_path, old, new, fragment):
    load_error(tmp_path, edit(FULL, old, new), fragment)


def test_dos_single_table_instead_of_array(tmp_path):
    load_error(tmp_path, MINIMAL + "\n[attack.dos]\nintervals = [[1,2]]\n", "attack.dos", "array of tables")


# ----------------------------------------------------------------------------- the paper's scenarios

def _edges(adj):
    return sorted((int(i), int(j)) for i, j in zip(*np.nonzero(adj)))


def test_paper_leaderless_values():
    sc = rmfac.paper_scenario("leaderless")
    assert (sc.n_agents, sc.n, sc.m, sc.steps) == (3, 2, 2, 1500)
    assert sc.leaderless and sc.leader is None
    # ring 1 -> 2 -> 3 -> 1: a_21 = a_32 = a_13 = 1 (1-based) = A[1,0], A[2,1], A[0,2]
    assert _edges(sc.graph.adjacency) == [(0, 2), (1, 0), (2, 1)]
    assert_allclose(sc.graph.adjacency[sc.graph.adjacency != 0], 1.0, **TOL)
    assert_allclose(sc.graph.pinning, [0, 0, 0], **TOL)
    assert_allclose(sc.initial_output, [[1, 0.5], [3, 2], [2, 4]], **TOL)
    assert_allclose(sc.controller.u_init, [[0.8, 0.4], [2.5, 1.5], [1.6, 3.0]], **TOL)
    for i in range(3):
        assert_allclose(sc.plant.weights[i], [2, 1 + 0.1 * i, 2, 2, 1 + 0.05 * i], **TOL)


def test_paper_leader_follower_values():
    sc = rmfac.paper_scenario("leader-follower")
    assert (sc.n_agents, sc.n, sc.m, sc.steps) == (6, 2, 2, 1500)
    # edges 1->2, 2->3, 3->1, 4->5, 5->6, 6->4, 3->6: a_21, a_32, a_13, a_54, a_65, a_46, a_63 (1-based)
    assert _edges(sc.graph.adjacency) == sorted([(1, 0), (2, 1), (0, 2), (4, 3), (5, 4), (3, 5), (5, 2)])
    assert_allclose(sc.graph.adjacency[sc.graph.adjacency != 0], 1.0, **TOL)
    assert_allclose(sc.graph.pinning, [1, 0, 0, 1, 0, 0], **TOL)
    assert_allclose(sc.initial_output, [[1, 0.5], [0.5, 1], [1.5, 1], [1, 1.5], [0.8, 0.8], [1.2, 0.6]], **TOL)
    assert_allclose(sc.controller.u_init, np.zeros((6, 2)), **TOL)
    for i in (0, 2, 5):
        assert_allclose(sc.plant.weights[i], [2, 1 + 0.1 * i, 2, 2, 1 + 0.05 * i], **TOL)
    y0 = sc.reference()
    assert y0.shape == (1500, 2)
    for k, v in ((0, (5, 2)), (499, (5, 2)), (500, (2, 4)), (999, (2, 4)), (1000, (4, 3)), (1499, (4, 3))):
        assert_allclose(y0[k], v, **TOL)


@pytest.mark.parametrize("name", ["leaderless", "leader-follower"])
def test_paper_common_values(name):
    sc = rmfac.paper_scenario(name)
    c = sc.controller
    assert c.scheme == "resilient"
    assert (c.eta, c.rho, c.lam, c.mu) == (0.1, 0.1, 1.0, 1.0)
    assert c.l.shape == (8,)
    assert_allclose(c.phi0, -np.eye(2), **TOL)
    assert (c.eps1, c.eps2, c.matrix_norm) == (1e-5, 1e-5, "2")
    # DoS: every agent and both components, [150,190), [420,440), [640,700), [880,900), [1150,1220), [1400,1420)
    h = sc.dos_flags()
    expected = np.ones(1500)
    for a, b in ((150, 190), (420, 440), (640, 700), (880, 900), (1150, 1220), (1400, 1420)):
        expected[a:b] = 0
    for i in range(sc.n_agents):
        for j in range(2):
            assert_array_equal(h[:, i, j], expected)
    assert int((h[:, 0, 0] == 0).sum()) == 40 + 20 + 60 + 20 + 70 + 20
    assert h[149, 0, 0] == 1 and h[150, 0, 0] == 0 and h[189, 0, 0] == 0 and h[190, 0, 0] == 1
    # disturbance d = 0.1 (cos(2 pi k/1500), sin(2 pi k/1500)) on every agent
    d = sc.disturbance_array()
    assert_allclose(d[0], np.tile([0.1, 0.0], (sc.n_agents, 1)), rtol=0, atol=1e-15)
    assert_allclose(d[375], np.tile([0.0, 0.1], (sc.n_agents, 1)), rtol=0, atol=1e-15)
    assert_allclose(d[750], np.tile([-0.1, 0.0], (sc.n_agents, 1)), rtol=0, atol=1e-15)
    # FDI at k = 0, y = (pi/2, 0): (0.5 + 0.5, 0.5 cos(pi/2)) = (1, 0)
    y = np.zeros((sc.n_agents, 2))
    y[:, 0] = math.pi / 2
    assert_allclose(sc.fdi(0, y), np.tile([1.0, 0.0], (sc.n_agents, 1)), rtol=0, atol=1e-15)
    # k = 750, y = (pi/6, 0): cos(5pi/2) = 0, cos(2pi) = 1, sin(pi) = 0 -> (0.5 * 1/2 * 1, 0) = (0.25, 0)
    y[:, 0] = math.pi / 6
    assert_allclose(sc.fdi(750, y), np.tile([0.25, 0.0], (sc.n_agents, 1)), rtol=0, atol=1e-15)
    # k = 1500, y = (pi/2, pi): cos(5pi) = -1, cos(4pi) = 1, sin(2pi) = 0
    # d1 = -0.5 + 0.5 * 1 * (-1) = -1, d2 = -0.5 cos(pi/2) + 0 = 0
    y[:, 0], y[:, 1] = math.pi / 2, math.pi
    assert_allclose(sc.fdi(1500, y), np.tile([-1.0, 0.0], (sc.n_agents, 1)), rtol=0, atol=1e-14)


def test_paper_attack_selection():
    sc = rmfac.paper_scenario("leaderless", attacks="none")
    assert_array_equal(sc.dos_flags(), 1.0)
    assert_array_equal(sc.fdi(3, np.ones((3, 2))), 0.0)
    assert isinstance(sc.disturbance, PaperDisturbance)     # the disturbance is always on
    sc = rmfac.paper_scenario("leaderless", attacks="fdi")
    assert_array_equal(sc.dos_flags(), 1.0)
    assert isinstance(sc.fdi, PaperFDI)
    sc = rmfac.paper_scenario("leaderless", attacks="dos")
    assert sc.dos_flags()[150, 0, 0] == 0
    assert type(sc.fdi) is FDI


def test_paper_steps_scheme_and_l():
    sc = rmfac.paper_scenario("leader-follower", scheme="mfac", steps=200, l=[0.0] * 8)
    assert sc.steps == 200 and sc.controller.scheme == "mfac"
    assert_allclose(sc.controller.l, np.zeros(8), **TOL)
    h = sc.dos_flags()
    assert h.shape == (200, 6, 2)
    assert h[149, 0, 0] == 1 and h[150, 0, 0] == 0 and h[190, 0, 0] == 1
    # the formulas' period stays 1500 whatever steps is
    assert sc.disturbance.period == 1500 and sc.fdi.period == 1500
    assert_allclose(sc.reference()[199], [5, 2], **TOL)


def test_paper_bad_arguments():
    with pytest.raises(ValueError, match="name"):
        rmfac.paper_scenario("ring")
    with pytest.raises(ValueError, match="attacks"):
        rmfac.paper_scenario("leaderless", attacks="all")
    with pytest.raises(ScenarioError, match="controller.scheme"):
        rmfac.paper_scenario("leaderless", scheme="pid")


# ----------------------------------------------------------------------------- leader forms and y(0) in Scenario

def _one_agent(**kw):
    g = rmfac.Graph([[0.0]], [1.0])
    pl = kw.pop("plant", rmfac.FunctionPlant(lambda y, u: 0.5 * y + u, n=1, m=1, n_agents=1))
    return rmfac.Scenario(steps=5, graph=g, plant=pl, controller=rmfac.Controller(scheme="mfac", phi0=[[-1.0]]),
                          **kw)


def test_scenario_takes_array_and_callable_leaders():
    assert _one_agent(initial_output=[[0.0]], leader=[[1.0]] * 5).reference().ravel().tolist() == [1.0] * 5
    ref = _one_agent(initial_output=[[0.0]], leader=lambda k: [0.5 * k]).reference().ravel()
    assert ref.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]


@pytest.mark.parametrize("leader, fragment", [
    ([[1.0]] * 3, "leader: expected at least 5 rows"),
    (lambda k: [1.0, 2.0], "returned shape (2,) at k = 0, expected (1,)"),
    ("x", "leader: expected a reference"),
])
def test_scenario_refuses_bad_leaders_up_front(leader, fragment):
    with pytest.raises(ScenarioError) as e:
        _one_agent(initial_output=[[0.0]], leader=leader)
    assert fragment in str(e.value)


def test_system_plant_x0_is_the_one_source_of_y0():
    import control as ct

    sys_ = ct.ss([[0.5, 0.1], [0.0, 0.3]], [[1.0], [0.5]], [[1.0, 0.0]], [[0.0]], dt=True, inputs=["u[0]"],
                 outputs=["y[0]"])
    plant = rmfac.SystemPlant(sys_, 1, x0=[[2.0, 1.0]])
    sc = _one_agent(plant=plant, leader=[[1.0]] * 5)
    assert sc.initial_output.tolist() == [[2.0]]                 # y(0) = C x0
    d = sc.to_dict()["plant"]
    assert d["x0"] == [[2.0, 1.0]] and "initial_output" not in d  # the meta records what ran
    with pytest.raises(ScenarioError, match="fixes y\\(0\\)"):
        _one_agent(plant=plant, initial_output=[[0.0]], leader=[[1.0]] * 5)
    r = rmfac.simulate(sc, engine="batch")
    assert r.y[0, 0, 0] == 2.0 and abs(r.y[1, 0, 0] - (0.5 * 2.0 + 0.1 * 1.0 + r.u[0, 0, 0])) < 1e-12


# ----------------------------------------------------------------------------- round trips (issue 12, item 7)

def _linear(N):
    return rmfac.LinearPlant([[1.0, 0.1], [0.0, 0.9]], [[0.0], [0.1]], [[1.0, 0.0]], E=[[1.0], [0.0]],
                             x0=[[0.1 * i, 0.0] for i in range(N)])


def _paper(N):
    return rmfac.PaperPlant(rmfac.PaperPlant.default_weights(N))


def _y0(N, n=2):
    return [[1.0 + 0.3 * i, 0.5 + 0.1 * i][:n] for i in range(N)]


def _round_trip_scenarios():
    """(label, scenario): every kind of graph, leader, plant, disturbance, FDI, DoS and controller the
    library makes, and the scenarios of every override."""
    from rmfac.model import graph as gr
    from rmfac.model.attacks import (
        BiasFDI,
        DosBlock,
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
    from rmfac.model.signals import ConstantLeader, RampLeader, SampledLeader, SineLeader, SumLeader
    from rmfac.sim.montecarlo import montecarlo

    T = 40
    lf = rmfac.paper_scenario("leader-follower", steps=T)
    ll = rmfac.paper_scenario("leaderless", steps=T)
    out = [("paper leader-follower", lf), ("paper leaderless", ll)]
    for scheme in ("mfac", "dos-compensation"):
        out.append((f"paper {scheme}", rmfac.paper_scenario("leader-follower", scheme=scheme, steps=T)))
    # graphs: generators, the edge list form (> 100 agents), dense
    for name, g in (("ring_lattice", gr.ring_lattice(8, k=2, pinned=[0, 4], weight=0.7, gain=1.3)),
                    ("random_digraph", gr.random_digraph(9, mean_degree=2.5, seed=4, pinned=2)),
                    ("grid", gr.grid(2, 3, directed=True)), ("line", gr.line(4)), ("star", gr.star(5, pinned=[])),
                    ("edges", gr.ring_lattice(120, k=1).__class__.from_edges(
                        120, [[i, i - 1, 1.0 + 0.01 * i] for i in range(1, 120)], pinning=[1.0] + [0.0] * 119))):
        N = g.n_agents
        leader = None if g.leaderless else rmfac.Leader([0, 15], [[1.0, 2.0], [2.0, 1.0]])
        out.append((f"graph {name}", rmfac.Scenario(steps=T, graph=g, plant=_paper(N), initial_output=_y0(N),
                                                    leader=leader, disturbance="paper", fdi="paper")))
    # leaders
    leaders = {"steps": rmfac.Leader([0, 7, 30], [[5, 2], [2, 4], [4, 3]]),
               "samples": SampledLeader(np.linspace(0, 1, 2 * (T + 5)).reshape(T + 5, 2)),
               "constant": ConstantLeader([1.0, -0.5]), "sine": SineLeader(amplitude=[1, 0.5], period=[30, 17],
                                                                            offset=2.0, phase=0.3),
               "ramp": RampLeader(slope=0.01, offset=[1, 2]),
               "terms": SumLeader([ConstantLeader(0.3), SineLeader(amplitude=0.5, period=20),
                                   RampLeader(slope=[0.001, 0.002]), rmfac.Leader([0, 9], [[0, 1], [1, 0]])])}
    for name, ref in leaders.items():
        out.append((f"leader {name}", lf.replace(leader=ref)))
    # plants
    g3 = rmfac.Graph([[0, 0, 1], [1, 0, 0], [0, 1, 0]], pinning=[1, 0, 0])
    one = rmfac.Leader([0], [[1.0]])
    out.append(("plant linear", rmfac.Scenario(steps=T, graph=g3, plant=_linear(3), leader=one,
                                               controller=rmfac.Controller("mfac", estimator="output", form="pfdl",
                                                                           Lu=2, eta=[0.5, 0.2],
                                                                           phi0=[[0.2, 0.0]]))))
    out.append(("plant linear 3-D", rmfac.Scenario(
        steps=T, graph=g3, leader=one, controller=rmfac.Controller("mfac", estimator="output", phi0=[[0.3]]),
        plant=rmfac.LinearPlant([[[0.9]], [[0.8]], [[0.7]]], [[1.0]], [[1.0]], key="plant"))))
    out.append(("plant hou-jin x0", rmfac.Scenario(
        steps=T, graph=g3, leader=one, plant=rmfac.HouJinPlant(x0=[[0.0, 0.0], [0.1, 0.0], [0.2, 0.1]]),
        controller=rmfac.Controller("mfac", estimator="output", form="ffdl", Ly=1, Lu=2, mu=0.01,
                                    matrix_norm="fro"))))
    out.append(("plant hou-jin y0", rmfac.Scenario(
        steps=T, graph=g3, leader=one, plant=rmfac.HouJinPlant(n_agents=3), initial_output=[[0.1], [0.2], [0.3]],
        controller=rmfac.Controller("dos-compensation", estimator="output", phi0=[[0.01]]))))
    # FDI models, alone and summed, with agents / during / gain
    fdis = {"bias": BiasFDI([0.3, -0.2], agents=[1, 2], during=[[5, 20]]),
            "ramp": RampFDI([0.01, 0.0], agents=[4], during=[[3, 10], [20, 30]]),
            "sine": SineFDI(amplitude=[0.05, 0.02], period=[8, 12], phase=0.4, gain=2.0),
            "noise uniform": NoiseFDI(distribution="uniform", bound=[0.02, 0.01], seed=7),
            "noise gaussian": NoiseFDI(distribution="gaussian", std=0.01, bound=0.03, seed=2, agents=[0]),
            "scaling": ScalingFDI([0.1, 0.05], agents=[3], during=[[10, 40]]),
            "replay": ReplayFDI(record=[2, 8], agents=[5], during=[[10, 30]]),
            "paper phase": PaperFDI(period=300.0, phase=12.5, agents=[0, 1], gain=0.5),
            "none": FDI()}
    for name, f in fdis.items():
        out.append((f"fdi {name}", lf.replace(fdi=f)))
    out.append(("fdi sum", lf.replace(fdi=FDISum(list(fdis.values())[:-1]))))
    # DoS models
    dos = {"intervals": DosBlock([[3, 9], [20, 22]], agents=[0, 1], components=[1]),
           "periodic": PeriodicDos(period=10, on=3, offset=2, agents=[2]),
           "random": RandomDos(3, 10, seed=5, components=[0]), "markov": MarkovDos(0.2, 0.5, seed=3)}
    for name, b in dos.items():
        out.append((f"dos {name}", lf.replace(dos=[b])))
    out.append(("dos all", lf.replace(dos=list(dos.values()))))
    # controller settings
    out.append(("controller replace", lf.replace_controller(eta=0.2, rho=0.3, lam=1.5, mu=0.5, eps1=1e-4,
                                                            eps2=2e-6, matrix_norm="fro", l=[0.1] * 8,
                                                            phi0=[[-2.0, 0.0], [0.5, -1.0]],
                                                            u_init=np.arange(12.0).reshape(6, 2) / 10)))
    out.append(("replace steps", lf.replace(steps=25, disturbance=PaperDisturbance(period=70))))
    # overrides of simulate_batch and montecarlo
    zoo = rmfac.load_scenario("examples/scenarios/attack_zoo.toml").replace(steps=T)
    batches = {"eta": dict(overrides={"eta": [0.05, 0.2]}),
               "l3": dict(overrides={"l3": [1.5, 1.8], "rho": [0.1, 0.2]}),
               "l": dict(overrides={"l": np.full((2, 8), 0.3)}),
               "arrays": dict(overrides={"phi0": np.stack([-np.eye(2), -2 * np.eye(2)]),
                                         "u_init": np.ones((2, 6, 2)), "initial_output": np.ones((2, 6, 2))}),
               "fdi_phase": dict(overrides={"fdi_phase": [3.0, 1234.5]}),
               "fdi_amplitude": dict(overrides={"fdi_amplitude": [0.5, 2.0]}),
               "fdi": dict(overrides={"fdi": [BiasFDI(0.1), [BiasFDI(0.2), RampFDI(0.01)]]}),
               "dos": dict(overrides={"dos": [rmfac.DosSchedule([PeriodicDos(5, 1)]), rmfac.DosSchedule()]}),
               "seeds": dict(seeds=[3, 4])}
    for name, kw in batches.items():
        b = rmfac.simulate_batch(lf, metrics_only=True, **kw)
        out += [(f"batch {name} [{j}]", b.variant(j)) for j in range(len(b))]
    b = rmfac.simulate_batch(zoo, overrides={"fdi_amplitude": [0.0, 3.0]}, metrics_only=True)
    out += [(f"batch zoo fdi_amplitude [{j}]", b.variant(j)) for j in range(2)]
    mc = montecarlo(lf, runs=2, seed=1, fdi_phase=True)
    out += [(f"montecarlo fdi_phase [{j}]", mc.batch.variant(j)) for j in range(2)]
    out.append(("attack zoo", zoo))
    for path in sorted(__import__("glob").glob("examples/scenarios/*.toml")):
        out.append((path, rmfac.load_scenario(path).replace(steps=T)))
    return out


def _same_run(a, b, label):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ra, rb = rmfac.simulate(a), rmfac.simulate(b)
    assert sorted(ra.arrays) == sorted(rb.arrays), label
    for k in ra.arrays:
        assert_array_equal(ra.arrays[k], rb.arrays[k], err_msg=f"{label}: {k}")


@pytest.fixture(scope="module")
def round_trip_scenarios():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _round_trip_scenarios()


def test_every_scenario_the_library_makes_loads_back_and_runs_to_the_same_numbers(round_trip_scenarios):
    """scenario_from_dict(sc.to_dict()) is the same scenario: the same dict and bit-identical outputs."""
    import warnings

    assert len(round_trip_scenarios) > 60
    for label, sc in round_trip_scenarios:
        d = sc.to_dict()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            back = rmfac.scenario_from_dict(d)
        assert back.to_dict() == d, label
        _same_run(sc, back, label)


def test_round_trips_through_toml_text(round_trip_scenarios, tmp_path):
    """... and through the TOML text of rmfac.analysis.serialize.to_toml and load_scenario."""
    import warnings

    from rmfac.analysis.serialize import to_toml

    for j, (label, sc) in enumerate(round_trip_scenarios):
        path = tmp_path / f"s{j}.toml"
        path.write_text(to_toml(sc.to_dict()))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            back = rmfac.load_scenario(path)
        assert back.to_dict() == sc.to_dict(), label
        _same_run(sc, back, label)


def test_callable_parts_have_no_file_form():
    """A callable leader / plant / FDI describes itself as model = "callable", which the loader refuses by name."""
    lf = rmfac.paper_scenario("leader-follower", steps=20)
    cases = [(lf.replace(leader=lambda k: [1.0, 2.0]), "leader.model = \"callable\""),
             (lf.replace(fdi=rmfac.FunctionFDI(lambda k, y: 0 * y)), "attack.fdi.model = 'callable'"),
             (lf.replace(plant=rmfac.FunctionPlant(lambda y, u: y + u, n=2, m=2, n_agents=6)),
              "plant.model = 'callable': a plant given by Python code")]
    for sc, fragment in cases:
        with pytest.raises(ScenarioError, match=re.escape(fragment)):
            rmfac.scenario_from_dict(sc.to_dict())


# ----------------------------------------------------------------------------- strict types, sizes (items 4, 5)

@pytest.mark.parametrize("where, value, fragment", [
    (("graph", "pinning"), ["1", 0, 0], "graph.pinning: expected 3 numbers, got '1' (str) at [0]"),
    (("graph", "pinning"), [0, False, 0], "graph.pinning: expected 3 numbers, got False (bool) at [1]"),
    (("graph", "adjacency"), [[0, 0, "1"], [1, 0, 0], [0, 1, 0]], "graph.adjacency: expected a square matrix of "
                                                                  "numbers, got '1' (str) at [0, 2]"),
    (("graph", "adjacency"), [[0, 0, [1]], [1, 0, 0], [0, 1, 0]], "graph.adjacency: expected a square matrix of "
                                                                  "numbers, got [[0, 0, [1]], [1, 0, 0]"),
    (("plant", "weights"), [[2, 1, 2, 2, "1"]] * 3, "plant.weights: expected numbers, got '1'"),
    (("plant", "initial_output"), [[1, 0.5], [3, None], [2, 4]], "plant.initial_output: expected numbers, got None"),
    (("controller", "eta"), True, "controller.eta = True: expected a finite number"),
    (("controller", "eta"), "0.1", "controller.eta = '0.1': expected a finite number"),
    (("controller", "eta"), [[0.5], 0.1], "controller.eta: expected a rectangular array of numbers"),
    (("controller", "l"), [0.1] * 7 + ["x"],
     "controller.l: expected an array of numbers of shape (8,), got 'x' (str) at [7]"),
    (("controller", "u_init"), [[1, 2], [3, 4], [5, True]],
     "controller.u_init: expected an array of numbers of shape (3, 2), got True (bool) at [2, 1]"),
    (("controller", "Ly"), 1.0, "controller.Ly = 1.0: expected an integer"),
    (("disturbance", "period"), "1500", "disturbance.period = '1500': expected a finite number"),
    (("steps",), True, "steps = True: expected an integer in [1, 2147483647]"),
    (("steps",), 20.0, "steps = 20.0: expected an integer"),
    (("steps",), 2 ** 40, "steps = 1099511627776: more than the limit of 2147483647 steps"),
    (("steps",), 10 ** 400, "steps = <an integer of ~401 digits>: an integer outside the 64-bit range"),
    (("controller", "rho"), 10 ** 400, "controller.rho = <an integer of ~401 digits>: an integer outside"),
])
def test_strict_types_name_the_key(where, value, fragment):

    import tomllib

    d = tomllib.loads(FULL)
    if where[0] == "graph" and where[1] == "pinning":
        d.pop("leader")
    target = d
    for k in where[:-1]:
        target = target[k]
    target[where[-1]] = value
    with pytest.raises(ScenarioError) as e:
        rmfac.scenario_from_dict(d)
    assert fragment in str(e.value), str(e.value)
    assert "\n" not in str(e.value) and len(str(e.value)) < 400


def test_leaderless_pinning_text_speaks_of_the_pinning(tmp_path):
    text = edit(MINIMAL, "[plant]", "pinning = [\"1\", 0, 0]\n\n[plant]")
    load_error(tmp_path, text, "graph.pinning: expected 3 numbers, got '1' (str) at [0]")


def test_load_with_steps_override(tmp_path):
    path = write(tmp_path, edit(MINIMAL, "steps = 10", "steps = 2147483647"))
    assert rmfac.load_scenario(path, steps=30).steps == 30
    with pytest.raises(ScenarioError, match=r"--steps = 0: expected an integer in \[1, 2147483647\]"):
        rmfac.load_scenario(path, steps=0)
    with pytest.raises(ScenarioError, match=r"steps = 2147483648: more than the limit"):
        rmfac.load_scenario(write(tmp_path, edit(MINIMAL, "steps = 10", "steps = 2147483648")), steps=30)


def test_file_too_long_and_unreadable(tmp_path, monkeypatch):
    from rmfac.model import scenario as scenario_module

    path = write(tmp_path, MINIMAL)
    monkeypatch.setattr(scenario_module, "MAX_FILE_BYTES", 100)
    load_error(tmp_path, MINIMAL, "longer than the limit of 100 B of a scenario file")
    monkeypatch.undo()
    path.chmod(0)
    try:
        if not os.access(path, os.R_OK):           # (root reads anything)
            with pytest.raises(ScenarioError, match="cannot read: Permission denied"):
                rmfac.load_scenario(path)
    finally:
        path.chmod(0o644)


def test_scenario_too_large_for_memory_is_refused_at_load(tmp_path, monkeypatch):
    monkeypatch.setenv("RMFAC_MEMORY_LIMIT", "64M")
    msg = load_error(tmp_path, edit(MINIMAL, "steps = 10", "steps = 1000000"), "steps = 1000000 with 3 agents needs ~",
                     "(limit RMFAC_MEMORY_LIMIT = 64.0 MiB): use fewer steps")
    assert len(msg) < 400
    with pytest.raises(ScenarioError, match=r"^graph: 100000000 agents and ~200000000 edges needs ~"):
        rmfac.scenario_from_dict({"steps": 10, "graph": {"generator": "ring_lattice", "agents": 10 ** 8, "k": 2},
                                  "plant": {"initial_output": [1.0, 0.5]}})
