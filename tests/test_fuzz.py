"""Fuzzing the scenario loader and ``rmfac simulate`` with mutated scenario files.

Every mutated scenario either runs or is refused with a :class:`rmfac.ScenarioError` (the CLI: exit
status 2 and one line ``rmfac: error: ...``): never another exception or a traceback, never an
output file beside an error, never a message that repeats a huge value.

The mutations start from the example files (examples/scenarios/*.toml) and a few more bases that
cover the other forms of graphs, leaders, plants and controllers, all cut to 20 steps:

- types: text, booleans, lists, tables, None (dict path only), datetimes in place of any value;
- ranges: negative, zero, huge (beyond 64 bits) and non-finite numbers, ``"nan"``-like strings;
- shapes: a list one entry longer or shorter, a value wrapped in a list, nested 40 levels deep, a
  200,000-character string or a 200,000-entry list;
- structure: a key or table deleted, an unknown key added, a table swapped for a list or a value
  taken from elsewhere in the file;
- bytes: bits flipped, bytes replaced, inserted or deleted in the TOML text.

CI runs ``max_examples=150`` per test (derandomized, so CI is stable); set
``RMFAC_FUZZ_EXAMPLES=1000`` for a longer, random run, and ``RMFAC_FUZZ_STATS=FILE`` to write how
many mutated scenarios ran and how many were refused (JSON). The memory limit is set to 512 MiB
(``RMFAC_MEMORY_LIMIT``) so that a mutation asking for a huge run is refused quickly.
"""
from __future__ import annotations

import contextlib
import copy
import datetime
import glob
import io
import json
import math
import os
import re
import shutil
import tempfile
import tomllib
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rmfac.analysis.serialize import to_toml

import rmfac
from rmfac.cli.commands import main
from rmfac.errors import ScenarioError

HERE = os.path.dirname(os.path.abspath(__file__))
EXAMPLES = sorted(glob.glob(os.path.join(HERE, "..", "examples", "scenarios", "*.toml")))
ENV_EXAMPLES = os.environ.get("RMFAC_FUZZ_EXAMPLES")
N_EXAMPLES = int(ENV_EXAMPLES or 150)
STEPS = 20
MAX_MESSAGE = 1000          # characters of an error message (a value shows at most ~200)

FUZZ = settings(max_examples=N_EXAMPLES, deadline=None, derandomize=ENV_EXAMPLES is None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much, HealthCheck.large_base_example])

EXTRA_BASES = {
    "generated": '''
steps = 20
[graph]
generator = "ring_lattice"
agents = 12
k = 2
pinned = [0, 6]
[leader]
terms = [{ model = "constant", offset = 0.3 }, { model = "sine", amplitude = 0.5, period = 200 },
         { model = "ramp", slope = 0.001 }, { starts = [0, 10], values = [[1, 2], [2, 1]] }]
[plant]
model = "paper"
weights = [2, 1.0, 2, 2, 1.0]
initial_output = [1.0, 0.5]
[[attack.fdi]]
model = "noise"
distribution = "gaussian"
std = 0.01
bound = 0.05
seed = 3
[[attack.fdi]]
model = "paper"
period = 300
phase = 12.5
agents = [1, 2]
gain = 0.5
[[attack.dos]]
model = "random"
mean_on = 3
mean_off = 10
seed = 2
components = [0]
[controller]
scheme = "dos-compensation"
''',
    "linear_edges": '''
steps = 20
[graph]
agents = 3
edges = [[1, 0], [2, 1, 0.5], [0, 2, 2.0]]
pinning = [1, 0, 0]
[leader]
samples = [[1.0], [1.0], [1.5], [1.5], [2.0], [2.0], [2.0], [2.0], [2.0], [2.0],
           [1.0], [1.0], [1.5], [1.5], [2.0], [2.0], [2.0], [2.0], [2.0], [2.0], [2.0]]
[plant]
model = "linear"
A = [[1.0, 0.1], [0.0, 0.9]]
B = [[0.0], [0.1]]
C = [[1.0, 0.0]]
E = [[1.0], [0.0]]
x0 = [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]
[disturbance]
model = "none"
[attack.fdi]
model = "bias"
value = 0.1
during = [[5, 15]]
[[attack.dos]]
model = "periodic"
period = 7
on = 2
[controller]
scheme = "mfac"
estimator = "output"
form = "pfdl"
Lu = 2
eta = [0.5, 0.1]
matrix_norm = "fro"
phi0 = [[0.2, 0.0]]
''',
    "houjin": '''
steps = 20
[graph]
generator = "line"
agents = 3
pinned = [0]
[leader]
model = "steps"
starts = [0, 10]
values = [[0.5], [1.0]]
[plant]
model = "hou-jin-tv"
x0 = [[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]]
[attack]
fdi = { model = "replay", record = [2, 6], agents = [2], during = [[8, 20]] }
dos = [{ model = "markov", p_jam = 0.2, p_recover = 0.5, seed = 1 }, { intervals = [[3, 5]], agents = [1] }]
[controller]
scheme = "mfac"
estimator = "output"
form = "ffdl"
Ly = 1
Lu = 1
mu = 0.01
''',
    "grid_scaling": '''
steps = 20
[graph]
generator = "grid"
rows = 2
cols = 3
directed = true
pinned = [0]
[leader]
model = "ramp"
slope = [0.01, -0.01]
offset = [1, 2]
[plant]
initial_output = [[1, 0.5], [0.5, 1], [1.5, 1], [1, 1.5], [0.8, 0.8], [1.2, 0.6]]
[disturbance]
model = "paper"
period = 100
[[attack.fdi]]
model = "scaling"
factor = 0.1
agents = [3]
[[attack.fdi]]
model = "ramp"
slope = [0.001, 0.0]
during = [[2, 8], [10, 18]]
[[attack.fdi]]
model = "sine"
amplitude = [0.05, 0.05]
period = [4, 6]
phase = 0.3
[[attack.fdi]]
model = "noise"
distribution = "uniform"
bound = [0.02, 0.01]
seed = 7
[controller]
scheme = "resilient"
l = [0.53, 0.53, 1.90, 0.26, 0.07, 1.35, 0.50, 0.25]
u_init = [[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.0, 0.0], [0.1, 0.1], [0.2, 0.2]]
''',
}


def _short(text):
    """A base file's text cut to STEPS steps."""
    return re.sub(r"(?m)^steps = \d+", f"steps = {STEPS}", text)


BASE_TEXTS = {os.path.splitext(os.path.basename(p))[0]: _short(open(p).read()) for p in EXAMPLES}
BASE_TEXTS.update({k: v.lstrip() for k, v in EXTRA_BASES.items()})
BASES = {k: tomllib.loads(v) for k, v in BASE_TEXTS.items()}

STATS = {"dict": {"ran": 0, "refused": 0}, "toml": {"ran": 0, "refused": 0, "no TOML form": 0},
         "cli": {"ran": 0, "refused": 0}, "bytes": {"ran": 0, "refused": 0}, "bytes_cli": {"ran": 0, "refused": 0}}


@pytest.fixture(scope="module", autouse=True)
def _small_memory_limit():
    old = os.environ.get("RMFAC_MEMORY_LIMIT")
    os.environ["RMFAC_MEMORY_LIMIT"] = "512M"
    yield
    if old is None:
        del os.environ["RMFAC_MEMORY_LIMIT"]
    else:
        os.environ["RMFAC_MEMORY_LIMIT"] = old
    path = os.environ.get("RMFAC_FUZZ_STATS")
    if path:
        with open(path, "w") as f:
            json.dump({"examples_per_test": N_EXAMPLES, **STATS}, f, indent=1)


def test_bases_run():
    """Every base scenario runs (so that a mutation is what a refusal is about)."""
    for name, d in BASES.items():
        sc = rmfac.scenario_from_dict(copy.deepcopy(d))
        assert sc.steps == STEPS, name
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rmfac.simulate(sc)


# ============================================================================ mutations

def _nested(depth):
    v = [1.0]
    for _ in range(depth):
        v = [v]
    return v


SCALARS = st.one_of(
    st.text(max_size=6), st.booleans(), st.integers(-5, 5), st.integers(-2 ** 70, 2 ** 70),
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-10, 10),
    st.sampled_from(["nan", "inf", "-inf", "1", "0.1", "", "all", "paper", "none", "1e400", "\n", "a\u0000b"]),
    st.sampled_from([2 ** 63 - 1, -2 ** 63, 2 ** 63, 2 ** 64, 10 ** 30, 2 ** 31, 2 ** 31 - 1, 10 ** 7, 10 ** 400]),
    st.just(datetime.date(2020, 1, 1)),
)
JUNK = st.one_of(
    SCALARS,
    st.lists(SCALARS, max_size=4),
    st.lists(st.lists(SCALARS, max_size=3), max_size=3),
    st.dictionaries(st.sampled_from(["model", "x", "value", "period", "agents", "steps"]), SCALARS, max_size=2),
    st.sampled_from(["big_text", "big_list", "deep", "none", "empty_list", "empty_table"]),
)


def _special(v):
    return {"big_text": "x" * 200_000, "big_list": list(range(200_000)), "deep": _nested(40), "none": None,
            "empty_list": [], "empty_table": {}, "deeper": _nested(1000), "big_int": 10 ** 5000,
            "big_table": {f"k{i}": i for i in range(20_000)}}.get(v, v) if isinstance(v, str) else \
        copy.deepcopy(v)        # a list drawn from a strategy is shared between examples: never mutate it


#: values every parser must survive: huge, deep, beyond 64 bits, not finite, nothing
NASTY = st.sampled_from(["big_text", "big_list", "deep", "deeper", "big_int", "big_table", "none", "empty_list",
                         "empty_table", 10 ** 400, 2 ** 64, -(2 ** 64), 2 ** 63, float("nan"), float("inf"),
                         -float("inf"), "nan", "1e400", "", True, [True], [[None]], ["x" * 300]])


def _slots(d):
    """(container, key) of every value in the tree (dict keys and list indices), breadth first."""
    out, todo = [], [d]
    while todo:
        c = todo.pop(0)
        items = c.items() if isinstance(c, dict) else enumerate(c)
        for k, v in list(items):
            out.append((c, k))
            if isinstance(v, (dict, list)) and len(out) < 400:
                todo.append(v)
    return out


OPS = ("replace", "nasty", "nasty", "number", "tweak", "choice", "delete", "wrap", "length", "unknown", "swap",
       "table")
#: every name a scenario file takes as a value: a "choice" mutation swaps one for another
CHOICES = ["paper", "none", "bias", "ramp", "sine", "noise", "scaling", "replay", "callable", "intervals", "periodic",
           "random", "markov", "resilient", "mfac", "dos-compensation", "neighborhood", "output", "cfdl", "pfdl",
           "ffdl", "2", "fro", "uniform", "gaussian", "all", "linear", "hou-jin-tv", "ring_lattice", "random_digraph",
           "grid", "line", "star", "constant", "steps", "samples"]


def _tweak(v, factor):
    """A value of the same type, changed: numbers scaled, indices shifted (a plausible edit)."""
    if isinstance(v, bool):
        return not v
    if isinstance(v, int):
        return int(v * factor) if factor != 1 else v + 1
    if isinstance(v, float):
        return v * factor
    if isinstance(v, list):
        return [_tweak(x, factor) for x in v]
    return v


@st.composite
def mutated(draw, allow_none=True):
    name = draw(st.sampled_from(sorted(BASES)))
    d = copy.deepcopy(BASES[name])
    ops = []
    for _ in range(draw(st.sampled_from([1, 1, 1, 2, 3]))):
        slots = _slots(d)
        c, k = draw(st.sampled_from(slots))
        op = draw(st.sampled_from(OPS))
        v = c[k]
        where = f"{type(c).__name__}[{k!r}]"
        if op == "replace":
            new = _special(draw(JUNK))
            if new is None and not allow_none:
                new = "none"
            c[k] = new
        elif op == "nasty":
            new = _special(draw(NASTY))
            c[k] = "none" if new is None and not allow_none else new
        elif op == "number":
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                as_float = float(v) if abs(v) < 1e308 else math.copysign(math.inf, v)   # an int of 400 digits
                c[k] = draw(st.sampled_from([-v, 0, -1, v * 10 ** 6, as_float + 0.5, as_float, 2 ** 63 - 1,
                                             -2 ** 63, float("nan"), float("inf")]))
            else:
                c[k] = draw(st.sampled_from([0, -1, 1.5, 10 ** 12]))
        elif op == "tweak":
            c[k] = _tweak(v, draw(st.sampled_from([1, 0.5, 1.5, 2, -1, 0, 10, 100])))
        elif op == "choice":
            c[k] = draw(st.sampled_from(CHOICES))
        elif op == "delete":
            del c[k]
        elif op == "wrap":
            c[k] = [v]
        elif op == "length":
            if isinstance(v, list) and v:
                c[k] = draw(st.sampled_from([v[:-1], v + v[-1:], v * 2, v[:1]]))
            else:
                c[k] = [v, v]
        elif op == "unknown":
            target = c[k] if isinstance(c[k], dict) else (c if isinstance(c, dict) else d)
            target[draw(st.sampled_from(["bogus", "Eta", "model", "weights", "k", "pinning", "x" * 300]))] = \
                _special(draw(SCALARS))
        elif op == "swap":
            c2, k2 = draw(st.sampled_from(slots))
            c[k] = copy.deepcopy(c2[k2])
        elif op == "table":
            c[k] = draw(st.sampled_from([[v], {"model": v}, {}, "table"]))
        ops.append(f"{op} {where}")
    return name, d, ops


def _check_message(msg, path=None):
    assert "\n" not in msg and "\r" not in msg, f"not one line: {msg[:300]!r}"
    assert len(msg) <= MAX_MESSAGE, f"{len(msg)} characters: {msg[:300]}..."
    if path is not None:
        assert msg.startswith(f"{path}: "), msg[:300]


def _run(sc):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = rmfac.simulate(sc.replace(steps=min(sc.steps, STEPS)))
    assert res.y.shape[0] == min(sc.steps, STEPS) + 1


def _load_and_run(load, path=None):
    """'ran' or 'refused'; any exception but a ScenarioError fails the test."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sc = load()
    except ScenarioError as e:
        _check_message(str(e), path)
        return "refused"
    _run(sc)
    return "ran"


def _cli(path, folder):
    """'ran' or 'refused' of ``rmfac simulate PATH --steps 20 --out OUT`` (in process)."""
    out = os.path.join(folder, "out.npz")
    err, std = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        status = main(["simulate", path, "--steps", str(STEPS), "--out", out])
    lines = [ln for ln in err.getvalue().splitlines() if not ln.startswith("rmfac: warning: ")]
    if status == 0:
        assert os.path.isfile(out) and not lines, lines
        os.remove(out)
        return "ran"
    assert status == 2, status
    assert not os.path.exists(out), "an output file beside an error"
    assert len(lines) == 1 and lines[0].startswith("rmfac: error: "), err.getvalue()[:2000]
    _check_message(lines[0][len("rmfac: error: "):])
    return "refused"


@contextlib.contextmanager
def _folder():
    folder = tempfile.mkdtemp(prefix="rmfac-fuzz-")
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


# ============================================================================ the tests

@FUZZ
@given(mutated())
def test_mutated_dicts(case):
    """scenario_from_dict of a mutated scenario: runs or ScenarioError (one line, short)."""
    name, d, ops = case
    STATS["dict"][_load_and_run(lambda: rmfac.scenario_from_dict(d))] += 1


def _toml_text(d):
    try:
        return to_toml(d)
    except (TypeError, ValueError, RecursionError):
        return None                 # None (no TOML form), an int too long to write or nesting too deep to write


@FUZZ
@given(mutated(allow_none=False))
def test_mutated_files(case):
    """load_scenario and `rmfac simulate` of a mutated file: each runs or refuses it in one line."""
    name, d, ops = case
    text = _toml_text(d)
    if text is None:
        STATS["toml"]["no TOML form"] += 1
        return
    with _folder() as folder:
        path = os.path.join(folder, f"{name}.toml")
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
        loaded = _load_and_run(lambda: rmfac.load_scenario(path), path)
        cli = _cli(path, folder)
        # the command line judges a file as the loader does with the same --steps (which applies before
        # the file's sizes are checked: a file too long to run may be run shorter)
        short = loaded if loaded == "ran" else _load_and_run(lambda: rmfac.load_scenario(path, steps=STEPS), path)
        assert cli == short, (cli, short)
        STATS["toml"][loaded] += 1
        STATS["cli"][cli] += 1


BYTE_OPS = st.lists(st.tuples(st.sampled_from(["flip", "set", "insert", "delete"]), st.floats(0, 1, exclude_max=True),
                              st.integers(0, 255)), min_size=1, max_size=4)


@FUZZ
@given(st.sampled_from(sorted(BASE_TEXTS)), BYTE_OPS)
def test_byte_flips(name, edits):
    """A TOML text with bytes flipped, replaced, inserted or deleted: loads and runs, or one line."""
    data = bytearray(BASE_TEXTS[name].encode())
    for op, where, byte in edits:
        i = int(where * len(data))
        if op == "flip":
            data[i] ^= 1 << (byte % 8)
        elif op == "set":
            data[i] = byte
        elif op == "insert":
            data.insert(i, byte)
        elif len(data) > 1:
            del data[i]
    with _folder() as folder:
        path = os.path.join(folder, f"{name}.toml")
        with open(path, "wb") as f:
            f.write(bytes(data))
        loaded = _load_and_run(lambda: rmfac.load_scenario(path), path)
        cli = _cli(path, folder)
        assert cli == loaded, (cli, loaded)
        STATS["bytes"][loaded] += 1
        STATS["bytes_cli"][cli] += 1


# ================================================================ fixed cases the fuzzer found or the issue names

def _write(folder, text, name="s.toml"):
    path = os.path.join(folder, name)
    with open(path, "w") as f:
        f.write(text)
    return path


LEADERLESS = BASE_TEXTS["leaderless"]


@pytest.mark.parametrize("edit, fragment", [
    (("steps = 20", "steps = 9223372036854775807"), "steps = 9223372036854775807: more than the limit"),
    (("steps = 20", "steps = 99999999999999999999999"), "steps = 99999999999999999999999: an integer outside the "
                                                         "64-bit range"),
    (("steps = 20", "steps = " + "9" * 5000), "invalid TOML: Exceeds the limit (4300 digits)"),
    (("steps = 20", "steps = 20\nbogus = " + "[" * 1000 + "]" * 1000), "nested deeper than 32 levels"),
    (("steps = 20", "steps = 20\nbogus = " + "[" * 100 + "]" * 100), "bogus: nested deeper than 32 levels"),
    (("l = [0.53", "l = " + "[" * 40 + "1" + "]" * 40 + "\nx = [0.53"), "controller.l: nested deeper than 32 levels"),
    (("pinning = [0, 0, 0]", 'pinning = ["1", 0, 0]'), "graph.pinning: expected 3 numbers, got '1' (str) at [0]"),
    (("pinning = [0, 0, 0]", "pinning = [true, 0, 0]"), "graph.pinning: expected 3 numbers, got True (bool) at [0]"),
    (("eta = 0.1", 'eta = "' + "x" * 200_000 + '"'), "controller.eta = 'xxxxx"),
    (("eta = 0.1", "eta = 1e400"), "controller.eta = inf: expected a finite number"),
    (("[controller]", "[controller]\n" + '"' + "k" * 300 + '" = 1'), "unknown key in [controller]"),
])
def test_one_line_errors(tmp_path, edit, fragment):
    path = _write(tmp_path, LEADERLESS.replace(*edit))
    with pytest.raises(ScenarioError) as e:
        rmfac.load_scenario(path)
    msg = str(e.value)
    _check_message(msg, path)
    assert fragment in msg, msg[:400]
    assert len(msg) < 600


def test_inline_adjacency_of_a_hundred_million_entries_is_refused_by_count():
    row = [0] * 10_000
    d = copy.deepcopy(BASES["leaderless"])
    d["graph"] = {"adjacency": [row] * 10_000}
    with pytest.raises(ScenarioError, match=r"^graph\.adjacency: 100000000 entries, more than the limit of 10000000 "
                                            r"of one value .*: give the graph as graph\.edges with graph\.agents, "
                                            r"or as a graph\.generator$"):
        rmfac.scenario_from_dict(d)


def test_a_200000_entry_value_is_shown_in_a_short_message():
    d = copy.deepcopy(BASES["leaderless"])
    d["controller"]["u_init"] = list(range(199_999)) + [[1]]          # ragged: the message shows the value
    with pytest.raises(ScenarioError) as e:
        rmfac.scenario_from_dict(d)
    assert len(str(e.value)) < 400 and "(200000 entries)" in str(e.value)


@pytest.mark.parametrize("where, value, fragment", [
    (("attack", "fdi"), {"model": "bias", "value": 1, "agents": list(range(200_000))},
     "attack.fdi.agents: indices [6, 7, 8"),
    (("attack", "fdi"), {"model": "bias", "value": 1, "agents": [1] * 200_000}, "attack.fdi.agents: indices [1] "
                                                                                 "repeated"),
    (("attack", "dos"), [{"intervals": [[0, 5]], "components": [0] * 200_000}], "attack.dos[0].components: indices "
                                                                               "[0] repeated"),
    (("attack", "dos"), [{"intervals": [[5, 2]] * 100_000}], "attack.dos[0].intervals: [[5, 2], [5, 2]"),
    (("leader",), {f"k{i}": i for i in range(20_000)}, "leader: no model given"),
    (("graph", "pinning"), list(range(200_000)), "graph.pinning: expected 6 numbers (one per agent), got shape"),
])
def test_long_values_give_short_messages_quickly(where, value, fragment):
    """Lists of 200,000 agents, indices or keys: a short message, and no quadratic check on the way."""
    d = copy.deepcopy(BASES["leader_follower"])
    target = d
    for k in where[:-1]:
        target = target[k]
    target[where[-1]] = value
    with pytest.raises(ScenarioError) as e:
        rmfac.scenario_from_dict(d)
    msg = str(e.value)
    assert msg.startswith(fragment) and len(msg) < 400, msg[:400]
