"""Scenarios: the whole experiment in one object, loaded from TOML
(shared/spec/SCENARIO.md) or built in Python, and the paper's two scenarios.

Examples
--------
>>> import rmfac
>>> sc = rmfac.paper_scenario("leader-follower")
>>> sc.n_agents, sc.n, sc.m, sc.steps, sc.controller.scheme
(6, 2, 2, 1500, 'resilient')
>>> sc.replace_controller(eta=0.2).controller.eta
0.2
"""
from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass, field

import numpy as np

from . import kernel
from .attacks import FDI, DosBlock, DosSchedule, PaperFDI, make_fdi
from .errors import ScenarioError
from .graph import Graph
from .plants import PaperPlant, Plant
from .signals import Disturbance, Leader, PaperDisturbance, make_disturbance

# l1..l8 chosen with the analysis tools (examples/choose_gains.py, README "Default observer gains")
PAPER_L = (0.53, 0.53, 1.90, 0.26, 0.07, 1.35, 0.50, 0.25)
PAPER_DOS = ((150, 190), (420, 440), (640, 700), (880, 900), (1150, 1220), (1400, 1420))


def _is_num(v):
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def check_number(value, key, lo=None, hi=None, lo_open=False, hi_open=False, integer=False):
    """Return ``value`` as float (or int) or raise ScenarioError naming ``key``."""
    if integer:
        ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    else:
        ok = _is_num(value) and math.isfinite(float(value))
    interval = (("(" if lo_open else "[") + ("-inf" if lo is None else f"{lo:g}") + ", "
                + ("inf" if hi is None else f"{hi:g}") + (")" if hi_open or hi is None else "]"))
    what = "an integer" if integer else "a finite number"
    if ok:
        x = int(value) if integer else float(value)
        ok = ((lo is None or (x > lo if lo_open else x >= lo)) and
              (hi is None or (x < hi if hi_open else x <= hi)))
    if not ok:
        raise ScenarioError(f"{key} = {value!r}: expected {what} in {interval}")
    return x


def check_matrix(value, key, shape):
    """A finite float array of the given shape (None in shape = any size)."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"{key}: expected an array of numbers of shape {_shape_str(shape)}, "
                            f"got {value!r}") from None
    if _contains_bool(value):
        raise ScenarioError(f"{key}: expected numbers, got booleans in {value!r}")
    if a.ndim != len(shape) or any(s is not None and s != t for s, t in zip(shape, a.shape)):
        raise ScenarioError(f"{key}: expected shape {_shape_str(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ScenarioError(f"{key}: expected finite numbers")
    return a


def _contains_bool(v):
    if isinstance(v, (bool, np.bool_)):
        return True
    if isinstance(v, (list, tuple)):
        return any(_contains_bool(x) for x in v)
    return False


def _shape_str(shape):
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + (",)" if len(shape) == 1 else ")")


@dataclass
class Controller:
    """Controller settings (the ``[controller]`` table)."""

    scheme: str = "resilient"
    eta: float = 0.1
    rho: float = 0.1
    lam: float = 1.0
    mu: float = 1.0
    l: object = None  # noqa: E741
    phi0: object = None
    eps1: float = 1e-5
    eps2: float = 1e-5
    matrix_norm: str = "2"
    u_init: object = None

    def validate(self, n_agents, n, m, key="controller"):
        if self.scheme not in kernel.SCHEMES:
            raise ScenarioError(f"{key}.scheme = {self.scheme!r}: expected one of {list(kernel.SCHEMES)}")
        self.eta = check_number(self.eta, f"{key}.eta", 0, 1, lo_open=True)
        self.rho = check_number(self.rho, f"{key}.rho", 0, 1, lo_open=True)
        self.lam = check_number(self.lam, f"{key}.lambda", 0, None, lo_open=True)
        self.mu = check_number(self.mu, f"{key}.mu", 0, None, lo_open=True)
        self.eps1 = check_number(self.eps1, f"{key}.eps1", 0)
        self.eps2 = check_number(self.eps2, f"{key}.eps2", 0)
        if self.matrix_norm not in kernel.MATRIX_NORMS:
            raise ScenarioError(f"{key}.matrix_norm = {self.matrix_norm!r}: "
                                f"expected one of {list(kernel.MATRIX_NORMS)}")
        if self.l is None:
            if self.scheme == "resilient":
                raise ScenarioError(f"{key}.l: required for scheme \"resilient\" (8 numbers l1..l8)")
        else:
            self.l = check_matrix(self.l, f"{key}.l", (8,))
        if self.phi0 is None:
            self.phi0 = -np.eye(n, m)
        self.phi0 = check_matrix(self.phi0, f"{key}.phi0", (n, m))
        if self.u_init is None:
            self.u_init = np.zeros((n_agents, m))
        self.u_init = check_matrix(self.u_init, f"{key}.u_init", (n_agents, m))

    def gains(self) -> kernel.Gains:
        l = np.zeros(8) if self.l is None else self.l  # noqa: E741
        return kernel.Gains(eta=self.eta, rho=self.rho, lam=self.lam, mu=self.mu, l=l, phi0=self.phi0,
                            eps1=self.eps1, eps2=self.eps2, matrix_norm=self.matrix_norm)

    def describe(self):
        d = {"scheme": self.scheme, "eta": self.eta, "rho": self.rho, "lambda": self.lam, "mu": self.mu}
        if self.l is not None:
            d["l"] = self.l.tolist()
        d.update(phi0=self.phi0.tolist(), eps1=self.eps1, eps2=self.eps2, matrix_norm=self.matrix_norm,
                 u_init=self.u_init.tolist())
        return d


@dataclass
class Scenario:
    """One experiment: graph, leader, plant, disturbances, attacks, controller.

    Parameters
    ----------
    steps : int
        T: inputs are applied at k = 0..T-1.
    graph : Graph
    plant : Plant
        :class:`~rmfac.plants.PaperPlant`, :class:`~rmfac.plants.FunctionPlant`
        or :class:`~rmfac.plants.SystemPlant`.
    initial_output : array_like, shape (N, n)
    controller : Controller
    leader : Leader, optional
        Required when some pinning gain is positive, refused otherwise.
    disturbance, fdi : optional
        Names ("none", "paper"), model objects or callables.
    dos : DosSchedule or list of DosBlock, optional
    source : str, optional
        The file it came from (for messages and the result's meta).
    """

    steps: int
    graph: Graph
    plant: Plant
    initial_output: object
    controller: Controller
    leader: Leader | None = None
    disturbance: Disturbance | None = None
    fdi: FDI | None = None
    dos: DosSchedule = field(default_factory=DosSchedule)
    source: str | None = None

    def __post_init__(self):
        self.steps = check_number(self.steps, "steps", 1, integer=True)
        if not isinstance(self.graph, Graph):
            raise TypeError(f"graph: expected an rmfac.Graph, got {type(self.graph).__name__}")
        if not isinstance(self.plant, Plant):
            raise TypeError(f"plant: expected an rmfac plant (PaperPlant, FunctionPlant, SystemPlant), "
                            f"got {type(self.plant).__name__}")
        N = self.graph.n_agents
        if self.plant.n_agents != N:
            raise ScenarioError(f"plant: describes {self.plant.n_agents} agents, the graph has {N}")
        self.initial_output = check_matrix(self.initial_output, "plant.initial_output", (N, self.n))
        if self.graph.leaderless and self.leader is not None:
            raise ScenarioError("leader: a leader block is refused in a leaderless scenario (all pinning gains are 0)")
        if not self.graph.leaderless:
            if self.leader is None:
                raise ScenarioError("leader: required when some pinning gain is positive")
            if self.leader.n != self.n:
                raise ScenarioError(f"leader.values: rows must have n = {self.n} entries, got {self.leader.n}")
        self.disturbance = make_disturbance(self.disturbance)
        self.fdi = make_fdi(self.fdi)
        if isinstance(self.dos, (list, tuple)):
            self.dos = DosSchedule(list(self.dos))
        self.dos.validate(N, self.n)
        if not isinstance(self.controller, Controller):
            raise TypeError(f"controller: expected an rmfac.Controller, got {type(self.controller).__name__}")
        self.controller.validate(N, self.n, self.m)

    @property
    def n_agents(self) -> int:
        return self.graph.n_agents

    @property
    def n(self) -> int:
        return self.plant.n

    @property
    def m(self) -> int:
        return self.plant.m

    @property
    def leaderless(self) -> bool:
        return self.graph.leaderless

    def reference(self):
        """y0(k) for k = 0..T-1, shape (T, n), or None when leaderless."""
        return None if self.leader is None else self.leader.trajectory(self.steps)

    def dos_flags(self):
        """h_i(k), shape (T, N, n)."""
        return self.dos.flags(self.steps, self.n_agents, self.n)

    def disturbance_array(self):
        """d_i(k), shape (T, N, n)."""
        return self.disturbance.array(self.steps, self.n_agents, self.n)

    def replace(self, **changes) -> "Scenario":
        """A copy with some fields changed (validated again)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        fields["controller"] = dataclasses.replace(self.controller)
        fields.update(changes)
        return Scenario(**fields)

    def replace_controller(self, **changes) -> "Scenario":
        """A copy with some controller settings changed (``lam`` for lambda)."""
        return self.replace(controller=dataclasses.replace(self.controller, **changes))

    def to_dict(self) -> dict:
        """The scenario as a TOML-shaped dict with every default filled in."""
        d = {"steps": self.steps,
             "graph": {"adjacency": self.graph.adjacency.tolist(), "pinning": self.graph.pinning.tolist()}}
        if self.leader is not None:
            d["leader"] = self.leader.describe()
        d["plant"] = dict(self.plant.describe(), initial_output=self.initial_output.tolist())
        d["disturbance"] = self.disturbance.describe()
        d["attack"] = {"fdi": self.fdi.describe(), "dos": self.dos.describe()}
        d["controller"] = self.controller.describe()
        return d


# ----------------------------------------------------------------------------- TOML

_KEYS = {
    "": {"steps", "graph", "leader", "plant", "disturbance", "attack", "controller"},
    "graph": {"adjacency", "pinning"},
    "leader": {"starts", "values"},
    "plant": {"model", "weights", "initial_output"},
    "disturbance": {"model", "period"},
    "attack": {"fdi", "dos"},
    "attack.fdi": {"model", "period"},
    "attack.dos": {"intervals", "agents", "components"},
    "controller": {"scheme", "eta", "rho", "lambda", "mu", "l", "phi0", "eps1", "eps2", "matrix_norm", "u_init"},
}


def _table(d, key, required):
    if key not in d:
        if required:
            raise ScenarioError(f"[{key}]: required table is missing")
        return None
    return d[key]


def _check_keys(table, path):
    if not isinstance(table, dict):
        raise ScenarioError(f"{path or 'file'}: expected a table, got {table!r}")
    unknown = sorted(set(table) - _KEYS[path])
    if unknown:
        where = f"[{path}]" if path else "top level"
        raise ScenarioError(f"{path + '.' if path else ''}{unknown[0]}: unknown key in {where} "
                            f"(expected one of {sorted(_KEYS[path])})")


def _require(table, key, path):
    if key not in table:
        raise ScenarioError(f"{path}.{key}: required key is missing")
    return table[key]


def _model(table, path, choices):
    model = table.get("model", "none")
    if model not in choices:
        raise ScenarioError(f"{path}.model = {model!r}: expected one of {list(choices)}")
    return model


def scenario_from_dict(d: dict, source: str | None = None) -> Scenario:
    """Build and validate a :class:`Scenario` from a TOML-shaped dict."""
    _check_keys(d, "")
    steps = _require(d, "steps", "") if "steps" in d else None
    if steps is None:
        raise ScenarioError("steps: required key is missing")
    g = _table(d, "graph", True)
    _check_keys(g, "graph")
    graph = Graph(_require(g, "adjacency", "graph"), g.get("pinning"))
    N = graph.n_agents

    leader = None
    if "leader" in d:
        lt = d["leader"]
        _check_keys(lt, "leader")
        if graph.leaderless:
            raise ScenarioError("leader: a leader block is refused in a leaderless scenario (all graph.pinning are 0)")
        leader = Leader(_require(lt, "starts", "leader"), _require(lt, "values", "leader"))

    pt = _table(d, "plant", True)
    _check_keys(pt, "plant")
    model = pt.get("model", "paper")
    if model != "paper":
        raise ScenarioError(f"plant.model = {model!r}: expected \"paper\" (other plants come through the Python API)")
    weights = pt.get("weights", PaperPlant.default_weights(N))
    weights = check_matrix(weights, "plant.weights", (N, 5))
    plant = PaperPlant(weights)
    y_init = _require(pt, "initial_output", "plant")

    dist = None
    if "disturbance" in d:
        dt_ = d["disturbance"]
        _check_keys(dt_, "disturbance")
        period = check_number(dt_.get("period", 1500), "disturbance.period", 0, lo_open=True)  # checked, even if unused
        if _model(dt_, "disturbance", ("paper", "none")) == "paper":
            dist = PaperDisturbance(period)

    fdi, dos = None, DosSchedule()
    if "attack" in d:
        at = d["attack"]
        _check_keys(at, "attack")
        if "fdi" in at:
            ft = at["fdi"]
            _check_keys(ft, "attack.fdi")
            period = check_number(ft.get("period", 1500), "attack.fdi.period", 0, lo_open=True)
            if _model(ft, "attack.fdi", ("paper", "none")) == "paper":
                fdi = PaperFDI(period)
        if "dos" in at:
            blocks = at["dos"]
            if not isinstance(blocks, list):
                raise ScenarioError("attack.dos: expected an array of tables ([[attack.dos]] blocks)")
            bl = []
            for b in blocks:
                _check_keys(b, "attack.dos")
                bl.append(DosBlock(_require(b, "intervals", "attack.dos"), b.get("agents", "all"),
                                   b.get("components", "all")))
            dos = DosSchedule(bl)

    ct_ = _table(d, "controller", True)
    _check_keys(ct_, "controller")
    kw = {"scheme": _require(ct_, "scheme", "controller")}
    for key, attr in (("eta", "eta"), ("rho", "rho"), ("lambda", "lam"), ("mu", "mu")):
        kw[attr] = _require(ct_, key, "controller")
    for key in ("l", "phi0", "eps1", "eps2", "matrix_norm", "u_init"):
        if key in ct_:
            kw[key] = ct_[key]
    return Scenario(steps=steps, graph=graph, plant=plant, initial_output=y_init, controller=Controller(**kw),
                    leader=leader, disturbance=dist, fdi=fdi, dos=dos, source=source)


def load_scenario(path) -> Scenario:
    """Load and validate a scenario TOML file.

    Raises
    ------
    ScenarioError
        With a one-line message ``FILE: KEY ...: expected ...``; also for a
        missing file or a file that is not valid TOML.
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, expected a scenario .toml file") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: invalid TOML: {e}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: invalid TOML: not UTF-8 text") from None
    try:
        return scenario_from_dict(data, source=path)
    except ScenarioError as e:
        raise type(e)(f"{path}: {e}") from None


# ----------------------------------------------------------------------------- the paper's scenarios

def paper_scenario(name: str, scheme: str = "resilient", attacks: str = "fdi+dos", steps: int = 1500,
                   l=PAPER_L) -> Scenario:
    """The paper's two scenarios with the values of ALGORITHM.md.

    Parameters
    ----------
    name : {"leaderless", "leader-follower"}
    scheme : {"resilient", "mfac", "dos-compensation"}
    attacks : {"fdi+dos", "fdi", "dos", "none"}
        Which of the paper's attacks are on (the disturbance always is).
    steps : int
        Number of steps T (the formulas' period stays 1500).
    l : sequence of 8 floats
        Observer gains l1..l8.
    """
    if name not in ("leaderless", "leader-follower"):
        raise ValueError(f"name: got {name!r}, expected \"leaderless\" or \"leader-follower\"")
    if attacks not in ("fdi+dos", "fdi", "dos", "none"):
        raise ValueError(f"attacks: got {attacks!r}, expected one of 'fdi+dos', 'fdi', 'dos', 'none'")
    if name == "leaderless":
        A = np.zeros((3, 3))
        A[1, 0] = A[2, 1] = A[0, 2] = 1.0
        graph = Graph(A)
        y_init = [[1, 0.5], [3, 2], [2, 4]]
        u_init = [[0.8, 0.4], [2.5, 1.5], [1.6, 3.0]]
        leader = None
    else:
        A = np.zeros((6, 6))
        for i, j in ((1, 0), (2, 1), (0, 2), (4, 3), (5, 4), (3, 5), (5, 2)):
            A[i, j] = 1.0
        graph = Graph(A, [1, 0, 0, 1, 0, 0])
        y_init = [[1, 0.5], [0.5, 1], [1.5, 1], [1, 1.5], [0.8, 0.8], [1.2, 0.6]]
        u_init = None
        leader = Leader([0, 500, 1000], [[5, 2], [2, 4], [4, 3]])
    N = graph.n_agents
    dos = [DosBlock([list(iv) for iv in PAPER_DOS])] if "dos" in attacks else []
    return Scenario(steps=steps, graph=graph, plant=PaperPlant(PaperPlant.default_weights(N)),
                    initial_output=y_init,
                    controller=Controller(scheme=scheme, eta=0.1, rho=0.1, lam=1.0, mu=1.0, l=list(l),
                                          u_init=u_init),
                    leader=leader, disturbance=PaperDisturbance(1500.0),
                    fdi=PaperFDI(1500.0) if "fdi" in attacks else None, dos=dos)
