"""Scenarios: the whole experiment in one object, loaded from TOML
(every table and key: docs/scenario.rst) or built in Python, and the paper's two scenarios.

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
import os
import tomllib
from dataclasses import dataclass, field

import numpy as np

from rmfac import kernel
from rmfac._checks import (
    MAX_DEPTH,
    MAX_FILE_BYTES,
    brief,
    check_interval,
    check_number,
    check_steps,
    check_tree,
    key_text,
    numbers,
)
from rmfac.errors import LimitError, ScenarioError
from rmfac.memory import check_scenario, format_bytes
from rmfac.model import gains as gains_mod
from rmfac.model.attacks import FDI, DosBlock, DosSchedule, PaperFDI
from rmfac.model.attacks.files import dos_from_toml, fdi_from_toml, make_fdi
from rmfac.model.gains import GAINS, PAPER_L
from rmfac.model.graph import Graph, graph_from_dict
from rmfac.model.plants import PaperPlant, Plant, plant_from_toml
from rmfac.model.signals import Disturbance, Leader, PaperDisturbance, leader_from_toml, make_disturbance, make_leader

__all__ = ["Controller", "Scenario", "scenario_from_dict", "load_scenario", "paper_scenario"]

PAPER_DOS = ((150, 190), (420, 440), (640, 700), (880, 900), (1150, 1220), (1400, 1420))


def _same(a, b):
    try:
        return np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    except (TypeError, ValueError, OverflowError):
        return False


_CONTROLLER_DEFAULTS = {"scheme": "resilient", "estimator": "neighborhood", "form": "cfdl", "Ly": 0, "Lu": 1,
                        **{GAINS[g].field: GAINS[g].default for g in gains_mod.SCALAR},
                        "l": None, "phi0": None, "matrix_norm": "2", "u_init": None,
                        **{GAINS[g].field: GAINS[g].default for g in gains_mod.REMEDIES}}


@dataclass(init=False)
class Controller:
    """Controller settings (the ``[controller]`` table).

    Every gain has a default (:mod:`rmfac.model.gains`); ``lambda`` may be given as
    ``lam`` or, as in the files, ``Controller(**{"lambda": 1.0})``.

    Parameters
    ----------
    scheme : {"resilient", "mfac", "dos-compensation"}
        The paper's scheme (default), plain MFAC, or MFAC with the DoS hold only;
        the only setting that may be given by position.
    estimator : {"neighborhood", "output"}
        What the PPJM explains: the neighbourhood error chi (the paper's) or
        the agent's own measured output (Hou and Jin's textbook MFAC).
    form : {"cfdl", "pfdl", "ffdl"}
        Compact, partial or full form dynamic linearisation with pseudo-orders
        ``Ly`` (outputs; 0 except for FFDL) and ``Lu`` (inputs; 1 for CFDL).
        ``resilient`` is CFDL with the neighbourhood estimator; the
        neighbourhood estimator is CFDL only.
    Ly, Lu : int
        The pseudo-orders (default 0 and 1).
    eta, rho, lam, mu, eps1, eps2 : float
        The gains of :data:`rmfac.model.gains.GAINS` (``lam`` is ``lambda``).
        ``eta`` may be a sequence eta_1 .. eta_{Ly+Lu} (PFDL/FFDL; a number
        means the same value for every j).
    l : sequence of 8 floats, optional
        l1..l8 (``resilient``; default :data:`rmfac.model.gains.PAPER_L`).
    phi0 : array_like, optional
        Initial PPJM and reset value, n x (n Ly + m Lu): default -I for the
        neighbourhood estimator, +I in the Ly+1 block (0 elsewhere) for the
        output estimator.
    matrix_norm : {"2", "fro"}
        The norm of ||Phi(k)|| in the reset test (default "2").
    u_init : array_like (N, m), optional
        u_i(-1); default 0.
    hold_decay : float in [0, 1]
        The DoS hold decay of step 4 (docs/algorithm.rst, "Remedies"): a jammed
        component of chi keeps ``hold_decay`` times its last value at each jammed
        step. Default 1: the paper's hold. Read by ``resilient`` and
        ``dos-compensation`` (``mfac`` has no hold).
    du_limit : float or sequence of m floats, > 0 (inf allowed)
        A limit on each component of the control increment (step 8):
        du = clip(u_law - u(k-1), -du_limit, du_limit). One number for every input
        component or one per component. Default inf: no limit (the paper's law).
    **kw
        The settings above, by name (``lambda`` for ``lam`` too).

    Examples
    --------
    >>> c = Controller(scheme="mfac", estimator="output", form="pfdl", Lu=3, **{"lambda": 2.0})
    >>> c.lam, c.Lu, c.form
    (2.0, 3, 'pfdl')
    >>> c.hold_decay, c.du_limit               # the remedies are off by default
    (1.0, inf)
    """

    scheme: str
    estimator: str
    form: str
    Ly: int
    Lu: int
    eta: object
    rho: float
    lam: float
    mu: float
    eps1: float
    eps2: float
    l: object  # noqa: E741
    phi0: object
    matrix_norm: str
    u_init: object
    hold_decay: float
    du_limit: object

    def __init__(self, *args, **kw):
        names = list(_CONTROLLER_DEFAULTS)
        if len(args) > 1:
            raise TypeError("Controller: only scheme may be given by position; name the other settings")
        if args:
            if "scheme" in kw:
                raise TypeError("Controller: scheme given twice")
            kw["scheme"] = args[0]
        if "lambda" in kw:
            if "lam" in kw:
                raise TypeError("Controller: give lambda or lam, not both")
            kw["lam"] = kw.pop("lambda")
        unknown = sorted(set(kw) - set(names))
        if unknown:
            raise TypeError(f"Controller: unknown setting {unknown[0]!r} (expected one of {names + ['lambda']})")
        for k in names:
            setattr(self, k, kw.get(k, _CONTROLLER_DEFAULTS[k]))

    @property
    def n_eta(self) -> int:
        """Ly + Lu: the number of control-law steps eta_j.

        Examples
        --------
        >>> Controller().n_eta, Controller(scheme="mfac", estimator="output", form="ffdl", Ly=2, Lu=3).n_eta
        (1, 5)
        """
        return self.Ly + self.Lu

    def validate(self, n_agents, n, m, key="controller", warn=True):
        """Check the settings for a run's sizes and fill in the defaults that depend on them.

        Normalises the settings in place: gains become floats (``eta`` an array for
        Ly + Lu > 1, ``du_limit`` an array (m,) when given per component), ``l`` defaults to
        :data:`rmfac.model.gains.PAPER_L` for ``resilient``, ``phi0`` and ``u_init`` to their
        defaults of shape (n, n Ly + m Lu) and (N, m).

        Parameters
        ----------
        n_agents : int
            N, the number of agents.
        n, m : int
            The numbers of outputs and inputs of an agent.
        key : str
            The TOML table named by error messages (default ``controller``).
        warn : bool
            Whether to warn (:class:`rmfac.errors.GainRangeWarning`) about gains outside the
            theorem's intervals (default True).

        Raises
        ------
        ScenarioError
            A setting that is not accepted, naming ``key.setting``.

        Examples
        --------
        >>> c = Controller(scheme="mfac")
        >>> c.validate(n_agents=3, n=2, m=2)
        >>> c.phi0, c.u_init.shape
        (array([[-1., -0.],
               [-0., -1.]]), (3, 2))
        """
        for name, choices in (("scheme", kernel.SCHEMES), ("estimator", kernel.ESTIMATORS), ("form", kernel.FORMS),
                              ("matrix_norm", kernel.MATRIX_NORMS)):
            if not isinstance(getattr(self, name), str) or getattr(self, name) not in choices:
                raise ScenarioError(f"{key}.{name} = {brief(getattr(self, name))}: expected one of {list(choices)}")
        self.Ly = check_number(self.Ly, f"{key}.Ly", 0, 64, integer=True)
        self.Lu = check_number(self.Lu, f"{key}.Lu", 1, 64, integer=True)
        need = {"cfdl": "Ly = 0 and Lu = 1", "pfdl": "Ly = 0 and Lu >= 1", "ffdl": "Ly >= 1 and Lu >= 1"}[self.form]
        ok = {"cfdl": self.Ly == 0 and self.Lu == 1, "pfdl": self.Ly == 0, "ffdl": self.Ly >= 1}[self.form]
        if not ok:
            raise ScenarioError(f"{key}.Ly, {key}.Lu = {self.Ly}, {self.Lu}: form {self.form!r} needs {need}")
        if self.estimator == "neighborhood" and self.form != "cfdl":
            raise ScenarioError(f"{key}.form = {self.form!r}: the neighborhood estimator is defined for the compact "
                                "form only (form = \"cfdl\"); use estimator = \"output\" for PFDL/FFDL")
        if self.scheme == "resilient" and (self.estimator, self.form) != ("neighborhood", "cfdl"):
            raise ScenarioError(f"{key}.scheme = \"resilient\": the paper's observers are defined for the "
                                f"neighborhood estimator with CFDL, got estimator = {self.estimator!r}, form = "
                                f"{self.form!r} (use scheme \"mfac\" or \"dos-compensation\")")
        values = {}
        for name in gains_mod.SCALAR:
            g = GAINS[name]
            if name == "eta":
                continue
            v = check_interval(getattr(self, g.field), f"{key}.{name}", g.accepted)
            setattr(self, g.field, v)
            values[name] = v
        self.eta = self._check_eta(key)
        values["eta"] = self.eta
        if self.l is None and self.scheme == "resilient":
            self.l = np.array(gains_mod.PAPER_L)
        if self.l is not None:
            self.l = numbers(self.l, f"{key}.l", (8,))
            if self.scheme == "resilient":
                values.update({f"l{j + 1}": float(v) for j, v in enumerate(self.l)})
        L = n * self.Ly + m * self.Lu
        if self.phi0 is None:
            if self.estimator == "neighborhood":
                self.phi0 = -np.eye(n, m)
            else:
                self.phi0 = np.zeros((n, L))
                self.phi0[:, n * self.Ly:n * self.Ly + m] = np.eye(n, m)
        self.phi0 = numbers(self.phi0, f"{key}.phi0", (n, L))
        if self.u_init is None:
            self.u_init = np.zeros((n_agents, m))
        self.u_init = numbers(self.u_init, f"{key}.u_init", (n_agents, m))
        self.hold_decay = check_interval(self.hold_decay, f"{key}.hold_decay", GAINS["hold_decay"].accepted)
        if self.scheme != "mfac":        # the mfac baseline has no hold to decay
            values["hold_decay"] = self.hold_decay
        self.du_limit = self._check_du_limit(key, m)
        values["du_limit"] = self.du_limit
        if warn:
            gains_mod.warn_outside_theorem(values, key, stacklevel=5)

    def _check_du_limit(self, key, m):
        iv = GAINS["du_limit"].accepted
        v = self.du_limit
        if isinstance(v, np.ndarray) and v.ndim == 0:
            v = v.item()
        if not isinstance(v, (list, tuple, np.ndarray)):
            return check_interval(v, f"{key}.du_limit", iv)
        arr = numbers(v, f"{key}.du_limit", (None,), finite=False)
        if arr.shape != (m,):
            raise ScenarioError(f"{key}.du_limit: expected one number or m = {m} numbers (one per input "
                                f"component), got {arr.size}")
        for j, x in enumerate(arr):
            check_interval(float(x), f"{key}.du_limit[{j}]", iv)
        return arr

    def _check_eta(self, key):
        g = GAINS["eta"]
        L = self.n_eta
        if not isinstance(self.eta, (list, tuple, np.ndarray)) or (isinstance(self.eta, np.ndarray) and
                                                                   self.eta.ndim == 0):
            v = check_interval(self.eta.item() if isinstance(self.eta, np.ndarray) else self.eta, f"{key}.eta",
                               g.accepted)
            return v if L == 1 else np.full(L, v)
        arr = numbers(self.eta, f"{key}.eta", (None,))
        if arr.shape != (L,):
            raise ScenarioError(f"{key}.eta: expected one number or Ly + Lu = {L} numbers (eta_1 .. eta_{L}), "
                                f"got {arr.size}")
        for j, v in enumerate(arr):
            check_interval(float(v), f"{key}.eta[{j}]", g.accepted)
        return float(arr[0]) if L == 1 else arr

    def eta_vector(self):
        """eta_1 .. eta_{Ly+Lu} as an array.

        Returns
        -------
        ndarray, shape (Ly + Lu,)
            A new array (a single ``eta`` repeated).

        Examples
        --------
        >>> Controller(scheme="mfac", estimator="output", form="pfdl", Lu=3, eta=0.2).eta_vector()
        array([0.2, 0.2, 0.2])
        """
        return np.broadcast_to(np.asarray(self.eta, dtype=float), (self.n_eta,)).copy()

    def gains(self) -> kernel.Gains:
        """The settings as the kernel's :class:`rmfac.kernel.Gains` (after :meth:`validate`).

        Returns
        -------
        rmfac.kernel.Gains
            ``l`` is zeros when unset (schemes without observers); ``eta`` is a float, or
            the array of :meth:`eta_vector` when Ly + Lu > 1.

        Examples
        --------
        >>> c = Controller(eta=0.2)
        >>> c.validate(n_agents=3, n=2, m=2, warn=False)
        >>> g = c.gains()
        >>> g.eta, g.lam, float(g.l[2]), g.phi0.shape
        (0.2, 1.0, 1.9, (2, 2))
        """
        l = np.zeros(8) if self.l is None else self.l  # noqa: E741
        eta = self.eta if self.n_eta == 1 else self.eta_vector()
        return kernel.Gains(eta=eta, rho=self.rho, lam=self.lam, mu=self.mu, l=l, phi0=self.phi0,
                            eps1=self.eps1, eps2=self.eps2, matrix_norm=self.matrix_norm,
                            estimator=self.estimator, Ly=self.Ly, Lu=self.Lu, hold_decay=self.hold_decay,
                            du_limit=self.du_limit)

    def describe(self, all_gains=False):
        """The ``[controller]`` table of a scenario file, every setting filled in (after :meth:`validate`).

        Parameters
        ----------
        all_gains : bool
            Also write ``hold_decay`` and ``du_limit`` when they have their defaults (1 and inf:
            the paper's scheme); by default they are written only when they differ, so that a
            scenario without the remedies gives the table it always gave.

        Returns
        -------
        dict
            Plain Python numbers and lists; the estimator and form only when not the
            paper's (neighborhood, cfdl); ``lambda`` for ``lam``; ``du_limit`` a number or a
            list (inf where a component has no limit).

        Examples
        --------
        >>> c = Controller(scheme="mfac", **{"lambda": 2.0})
        >>> c.validate(n_agents=1, n=1, m=1)
        >>> c.describe()
        {'scheme': 'mfac', 'eta': 0.1, 'rho': 0.1, 'lambda': 2.0, 'mu': 1.0, 'phi0': [[-1.0]], \
'eps1': 1e-05, 'eps2': 1e-05, 'matrix_norm': '2', 'u_init': [[0.0]]}
        >>> c = Controller(du_limit=[0.5, float("inf")])
        >>> c.validate(n_agents=1, n=2, m=2, warn=False)
        >>> {k: c.describe()[k] for k in ("du_limit",)}, "hold_decay" in c.describe()
        ({'du_limit': [0.5, inf]}, False)
        >>> c.describe(all_gains=True)["hold_decay"]
        1.0
        """
        d = {"scheme": self.scheme}
        if (self.estimator, self.form) != ("neighborhood", "cfdl"):
            d.update(estimator=self.estimator, form=self.form, Ly=self.Ly, Lu=self.Lu)
        eta = self.eta if self.n_eta == 1 else self.eta_vector().tolist()
        d.update({"eta": eta, "rho": self.rho, "lambda": self.lam, "mu": self.mu})
        if self.l is not None:
            d["l"] = np.asarray(self.l, dtype=float).tolist()
        d.update(phi0=self.phi0.tolist(), eps1=self.eps1, eps2=self.eps2, matrix_norm=self.matrix_norm,
                 u_init=self.u_init.tolist())
        if all_gains or self.hold_decay != GAINS["hold_decay"].default:
            d["hold_decay"] = self.hold_decay
        dul = np.asarray(self.du_limit, dtype=float)
        if all_gains or np.any(dul != GAINS["du_limit"].default):
            d["du_limit"] = dul.tolist() if dul.ndim else float(dul)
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
        :class:`~rmfac.model.plants.PaperPlant`, :class:`~rmfac.model.plants.FunctionPlant`
        or :class:`~rmfac.model.plants.SystemPlant`.
    initial_output : array_like, shape (N, n)
    controller : Controller
    leader : Leader, optional
        Required when some pinning gain is positive, refused otherwise.
    disturbance, fdi : optional
        Names ("none", "paper"), model objects or callables.
    dos : DosSchedule or list of DosBlock, optional
    source : str, optional
        The file it came from (for messages and the result's meta).

    Raises
    ------
    ScenarioError
        An invalid part, naming its TOML key (``TypeError`` for an object of the wrong type).

    Examples
    --------
    >>> import rmfac
    >>> sc = rmfac.Scenario(steps=20, graph=rmfac.Graph([[0, 1], [1, 0]]),
    ...                     plant=rmfac.PaperPlant(rmfac.PaperPlant.default_weights(2)),
    ...                     initial_output=[[1.0, 0.5], [3.0, 2.0]], controller=rmfac.Controller("mfac"))
    >>> sc.n_agents, sc.n, sc.m, sc.leaderless, sc.dos_flags().shape
    (2, 2, 2, True, (20, 2, 2))
    """

    steps: int
    graph: Graph
    plant: Plant
    initial_output: object = None
    controller: Controller = field(default_factory=Controller)
    leader: object = None
    disturbance: Disturbance | None = None
    fdi: FDI | None = None
    dos: DosSchedule = field(default_factory=DosSchedule)
    source: str | None = None

    def __post_init__(self):
        self.steps = check_steps(self.steps)
        if not isinstance(self.graph, Graph):
            raise TypeError(f"graph: expected an rmfac.Graph, got {type(self.graph).__name__}")
        if not isinstance(self.plant, Plant):
            raise TypeError(f"plant: expected an rmfac plant (PaperPlant, FunctionPlant, SystemPlant), "
                            f"got {type(self.plant).__name__}")
        N = self.graph.n_agents
        if self.plant.n_agents != N:
            raise ScenarioError(f"plant: describes {self.plant.n_agents} agents, the graph has {N}")
        own = self.plant.initial_output()       # one source of truth for y(0)
        if own is not None:
            if self.initial_output is not None and not _same(self.initial_output, own):
                raise ScenarioError("plant.initial_output: this plant's own initial state (x0) fixes y(0) = "
                                    f"{brief(np.asarray(own))}; leave initial_output out")
            self.initial_output = np.array(own, dtype=float)
        if self.initial_output is None:
            raise ScenarioError("plant.initial_output: required (y_i(0), one row per agent)")
        self.initial_output = numbers(self.initial_output, "plant.initial_output", (N, self.n))
        self.leader = make_leader(self.leader)
        if self.graph.leaderless and self.leader is not None:
            raise ScenarioError("leader: a leader block is refused in a leaderless scenario (all pinning gains are 0)")
        if not self.graph.leaderless and self.leader is None:
            raise ScenarioError("leader: required when some pinning gain is positive")
        self.disturbance = make_disturbance(self.disturbance)
        if type(self.disturbance) is not Disturbance and not self.plant.takes_disturbance:
            raise ScenarioError(f"disturbance: the plant ({type(self.plant).__name__}) has no disturbance input; "
                                "remove the disturbance or give the plant one (for a linear plant: plant.E)")
        self.fdi = make_fdi(self.fdi)
        self.fdi.validate(self.steps, N, self.n)
        if isinstance(self.dos, (list, tuple)):
            self.dos = DosSchedule(list(self.dos))
        if not isinstance(self.dos, DosSchedule):
            raise TypeError(f"dos: expected an rmfac.DosSchedule or a list of DoS blocks, got {brief(self.dos)}")
        self.dos.validate(N, self.n)
        if not isinstance(self.controller, Controller):
            raise TypeError(f"controller: expected an rmfac.Controller, got {type(self.controller).__name__}")
        check_scenario(self)     # before any per-step array (the leader's y0 first)
        if self.leader is not None:
            self.leader.validate(self.steps, self.n)
        self._y0 = None if self.leader is None else self.leader.trajectory(self.steps, self.n)
        self.controller.validate(N, self.n, self.m)

    @property
    def n_agents(self) -> int:
        """N, the number of agents (of the graph and the plant).

        Examples
        --------
        >>> paper_scenario("leader-follower", steps=10).n_agents
        6
        """
        return self.graph.n_agents

    @property
    def n(self) -> int:
        """n, the number of outputs of an agent.

        Examples
        --------
        >>> paper_scenario("leaderless", steps=10).n
        2
        """
        return self.plant.n

    @property
    def m(self) -> int:
        """m, the number of inputs of an agent.

        Examples
        --------
        >>> paper_scenario("leaderless", steps=10).m
        2
        """
        return self.plant.m

    @property
    def leaderless(self) -> bool:
        """True when no agent is pinned to the leader (the graph's :attr:`~rmfac.Graph.leaderless`).

        Examples
        --------
        >>> paper_scenario("leaderless", steps=10).leaderless, paper_scenario("leader-follower", steps=10).leaderless
        (True, False)
        """
        return self.graph.leaderless

    def reference(self):
        """The leader's trajectory y0(k).

        Returns
        -------
        ndarray, shape (T, n), or None
            y0(k) for k = 0..T-1 (a copy); None when leaderless.

        Examples
        --------
        >>> y0 = paper_scenario("leader-follower", steps=600).reference()
        >>> y0.shape, y0[0].tolist(), y0[599].tolist()
        ((600, 2), [5.0, 2.0], [2.0, 4.0])
        >>> print(paper_scenario("leaderless", steps=10).reference())
        None
        """
        return None if self._y0 is None else self._y0.copy()

    def dos_flags(self):
        """The DoS flags h_i(k) of the scenario's schedule.

        Returns
        -------
        ndarray, shape (T, N, n)
            1.0 where agent i receives component c at step k, 0.0 where it is jammed.

        Examples
        --------
        >>> h = paper_scenario("leader-follower", steps=200).dos_flags()
        >>> h.shape, float(h[149, 0, 0]), float(h[150, 0, 0]), int((h[:, 0, 0] == 0).sum())
        ((200, 6, 2), 1.0, 0.0, 40)
        """
        return self.dos.flags(self.steps, self.n_agents, self.n)

    def disturbance_array(self):
        """The disturbances d_i(k) of the scenario's disturbance model.

        Returns
        -------
        ndarray, shape (T, N, n)
            d_i(k) for k = 0..T-1 (zeros without a disturbance).

        Examples
        --------
        >>> d = paper_scenario("leaderless", steps=50).disturbance_array()
        >>> d.shape, d[0].tolist()              # the paper's: 0.1 cos(2 pi k/T), 0.1 sin(2 pi k/T)
        ((50, 3, 2), [[0.1, 0.0], [0.1, 0.0], [0.1, 0.0]])
        """
        return self.disturbance.array(self.steps, self.n_agents, self.n)

    def replace(self, **changes) -> "Scenario":
        """A copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            New values of fields of :class:`Scenario` (``steps``, ``graph``, ``fdi``, ...).

        Returns
        -------
        Scenario
            A new scenario (the controller is copied, never shared).

        Examples
        --------
        >>> sc = paper_scenario("leaderless", steps=50)
        >>> sc.replace(steps=20, fdi=None).steps, sc.steps
        (20, 50)
        """
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        fields["controller"] = dataclasses.replace(self.controller)
        fields.update(changes)
        return Scenario(**fields)

    def replace_controller(self, **changes) -> "Scenario":
        """A copy with some controller settings changed (``lam`` for lambda).

        Parameters
        ----------
        **changes
            New values of fields of :class:`Controller` (``eta``, ``lam``, ``scheme``, ...).

        Returns
        -------
        Scenario
            A new, validated scenario.

        Examples
        --------
        >>> sc = paper_scenario("leaderless", steps=50).replace_controller(scheme="mfac", lam=2.0)
        >>> sc.controller.scheme, sc.controller.lam
        ('mfac', 2.0)
        """
        return self.replace(controller=dataclasses.replace(self.controller, **changes))

    def with_gains(self, gains) -> "Scenario":
        """A copy with gains of the registry (:mod:`rmfac.model.gains`) applied: the one "apply these
        gains to a scenario" (used by ``BatchResult.variant`` and the sweep report).

        Parameters
        ----------
        gains : dict
            Registry name -> value: the scalar gains (``eta``, ``rho``, ``lambda``, ``mu``, ``eps1``,
            ``eps2``; ``eta`` may be a vector of one entry per lag), ``l`` (the 8 observer gains),
            ``l1`` ... ``l8`` (one observer gain each, applied after ``l``; the observer gains not given
            keep the scenario's values, or :data:`rmfac.model.gains.PAPER_L` when it has none) and the
            remedies ``hold_decay`` and ``du_limit`` (a number or one per input component).

        Returns
        -------
        Scenario
            A new, validated scenario (``self`` when ``gains`` is empty).

        Raises
        ------
        ScenarioError
            An unknown gain name, or a value the controller refuses.

        Examples
        --------
        >>> sc = paper_scenario("leaderless", steps=50).with_gains({"eta": 0.2, "l3": 1.5})
        >>> sc.controller.eta, float(sc.controller.l[2])
        (0.2, 1.5)
        >>> import warnings
        >>> with warnings.catch_warnings():                  # the remedies lie outside the theorem: a warning
        ...     warnings.simplefilter("ignore")
        ...     sc.with_gains({"hold_decay": 0.5, "du_limit": [0.2, 0.3]}).controller.du_limit
        array([0.2, 0.3])
        """
        known = list(gains_mod.SCALAR) + ["l"] + list(gains_mod.OBSERVER) + list(gains_mod.REMEDIES)
        unknown = sorted(set(gains) - set(known), key=str)
        if unknown:
            raise ScenarioError(f"{key_text(unknown[0])}: not a gain (expected one of {known})")
        ctrl = {}
        for k in (*gains_mod.SCALAR, *gains_mod.REMEDIES):
            if k in gains:
                v = gains[k]
                ctrl[GAINS[k].field] = float(v) if np.ndim(v) == 0 else np.array(v, dtype=float)
        c = self.controller
        l = None if c.l is None else np.array(c.l, dtype=float)  # noqa: E741
        if "l" in gains:
            l = np.array(gains["l"], dtype=float)  # noqa: E741
        for j, name in enumerate(gains_mod.OBSERVER):
            if name in gains:
                l = np.array(PAPER_L, dtype=float) if l is None else l  # noqa: E741
                l[j] = gains[name]
        if "l" in gains or any(name in gains for name in gains_mod.OBSERVER):
            ctrl["l"] = l
        return self.replace_controller(**ctrl) if ctrl else self

    def to_dict(self, all_gains=False) -> dict:
        """The scenario as a TOML-shaped dict with every default filled in.

        The ``graph`` table is :meth:`rmfac.Graph.describe`: a generated graph as its generator table
        (``generator = "ring_lattice"``, ``agents``, ...), a graph of at most
        ``rmfac.model.graph.DENSE_MAX_AGENTS`` (100) agents as ``adjacency``/``pinning``, a larger one as
        ``agents``/``edges``/``pinning``; :func:`scenario_from_dict` reads each back to an equal graph.

        Parameters
        ----------
        all_gains : bool
            Write the remedies ``hold_decay`` and ``du_limit`` in ``[controller]`` even at their
            defaults (:meth:`Controller.describe`); by default only when they differ from them.

        Returns
        -------
        dict
            Plain Python numbers, strings and lists (TOML-ready); :func:`scenario_from_dict`
            rebuilds an equal scenario from it.

        Examples
        --------
        >>> d = paper_scenario("leaderless", steps=50).to_dict()
        >>> sorted(d), d["steps"], d["attack"]["fdi"]
        (['attack', 'controller', 'disturbance', 'graph', 'plant', 'steps'], 50, {'model': 'paper', 'period': 1500.0})
        >>> scenario_from_dict(d).to_dict() == d
        True
        """
        d = {"steps": self.steps, "graph": self.graph.describe()}
        if self.leader is not None:
            d["leader"] = self.leader.describe()
        d["plant"] = self.plant.describe()
        if self.plant.initial_output() is None:
            d["plant"]["initial_output"] = self.initial_output.tolist()
        d["disturbance"] = self.disturbance.describe()
        d["attack"] = {"fdi": self.fdi.describe(), "dos": self.dos.describe()}
        d["controller"] = self.controller.describe(all_gains=all_gains)
        return d


# ----------------------------------------------------------------------------- TOML

_KEYS = {
    "": {"steps", "graph", "leader", "plant", "disturbance", "attack", "controller"},
    "disturbance": {"model", "period"},
    "attack": {"fdi", "dos"},
    "controller": {"scheme", "estimator", "form", "Ly", "Lu", "l", "phi0", "matrix_norm", "u_init",
                   *gains_mod.SCALAR, *gains_mod.REMEDIES},
}


def _table(d, key, required):
    if key not in d:
        if required:
            raise ScenarioError(f"[{key}]: required table is missing")
        return None
    return d[key]


def _check_keys(table, path):
    if not isinstance(table, dict):
        raise ScenarioError(f"{path or 'file'}: expected a table, got {brief(table)}")
    unknown = sorted(set(table) - _KEYS[path], key=str)
    if unknown:
        where = f"[{path}]" if path else "top level"
        raise ScenarioError(f"{path + '.' if path else ''}{key_text(unknown[0])}: unknown key in {where} "
                            f"(expected one of {sorted(_KEYS[path])})")


def _require(table, key, path):
    if key not in table:
        raise ScenarioError(f"{path}.{key}: required key is missing")
    return table[key]


def _model(table, path, choices):
    model = table.get("model", "none")
    if not isinstance(model, str) or model not in choices:
        raise ScenarioError(f"{path}.model = {brief(model)}: expected one of {list(choices)}")
    return model


def scenario_from_dict(d: dict, source: str | None = None) -> Scenario:
    """Build and validate a :class:`Scenario` from a TOML-shaped dict.

    ``[graph]`` takes one of three forms (``rmfac.model.graph.graph_from_dict``): ``adjacency`` (+
    ``pinning``); ``agents`` + ``edges`` (+ ``pinning``); ``generator`` + its parameters.

    Parameters
    ----------
    d : dict
        The file's tables (docs/scenario.rst), as ``tomllib.load`` gives them.
    source : str, optional
        The file it came from (kept as ``Scenario.source``).

    Returns
    -------
    Scenario
        Validated.

    Raises
    ------
    ScenarioError
        An invalid or unknown key, naming it; a value nested deeper than
        :data:`rmfac._checks.MAX_DEPTH`, with more than :data:`rmfac._checks.MAX_ELEMENTS` entries or an
        integer outside 64 bits (:func:`rmfac._checks.check_tree`), or steps and agents that no run
        could hold in memory (:class:`rmfac.errors.LimitError`).

    Examples
    --------
    >>> sc = scenario_from_dict({
    ...     "steps": 30,
    ...     "graph": {"generator": "ring_lattice", "agents": 4, "pinned": []},
    ...     "plant": {"model": "paper", "initial_output": [[1, 0], [2, 0], [3, 0], [4, 0]]},
    ...     "controller": {"scheme": "mfac", "lambda": 2.0}})
    >>> sc.n_agents, sc.leaderless, sc.controller.lam, sc.fdi.describe()
    (4, True, 2.0, {'model': 'none'})
    """
    if isinstance(d, dict):
        check_tree(d)        # depth, sizes and 64-bit integers before any parser looks
    _check_keys(d, "")
    steps = _require(d, "steps", "") if "steps" in d else None
    if steps is None:
        raise ScenarioError("steps: required key is missing")
    steps = check_steps(steps)
    graph = graph_from_dict(_table(d, "graph", True), key="graph")   # adjacency, edges or generator form
    N = graph.n_agents

    leader = None
    if "leader" in d:
        if graph.leaderless:
            raise ScenarioError("leader: a leader block is refused in a leaderless scenario (all graph.pinning are 0)")
        leader = leader_from_toml(d["leader"], key="leader")

    pt = _table(d, "plant", True)
    plant, y_init = plant_from_toml(pt, N, key="plant")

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
            fdi = fdi_from_toml(at["fdi"], key="attack.fdi")
        if "dos" in at:
            dos = dos_from_toml(at["dos"], key="attack.dos")

    ct_ = d.get("controller", {})
    _check_keys(ct_, "controller")
    kw = {("lam" if key == "lambda" else key): v for key, v in ct_.items()}
    return Scenario(steps=steps, graph=graph, plant=plant, initial_output=y_init, controller=Controller(**kw),
                    leader=leader, disturbance=dist, fdi=fdi, dos=dos, source=source)


def load_scenario(path, steps=None) -> Scenario:
    """Load and validate a scenario TOML file.

    The file is read up to :data:`rmfac._checks.MAX_FILE_BYTES`; its values are checked as a whole
    first (:func:`rmfac._checks.check_tree`: nesting, sizes, 64-bit integers), then table by table.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.toml`` file (docs/scenario.rst).
    steps : int, optional
        Run this many steps instead of the file's ``steps`` (which must still be a valid number of
        steps); the scenario is built, and its size checked, with these (``rmfac simulate --steps``).

    Returns
    -------
    Scenario
        Validated, with ``source`` = ``path``.

    Raises
    ------
    ScenarioError
        With a one-line message ``FILE: KEY ...: expected ...``; also for a
        missing file or a file that is not valid TOML.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "two.toml")
    >>> with open(path, "w") as f:
    ...     _ = f.write('''
    ... steps = 40
    ... [graph]
    ... adjacency = [[0, 1], [1, 0]]
    ... [plant]
    ... model = "paper"
    ... initial_output = [[1.0, 0.5], [3.0, 2.0]]
    ... [controller]
    ... scheme = "mfac"
    ... ''')
    >>> sc = load_scenario(path)
    >>> sc.steps, sc.n_agents, sc.controller.scheme, sc.source == path
    (40, 2, 'mfac', True)
    >>> load_scenario(path, steps=5).steps
    5
    >>> load_scenario(os.path.join(os.path.dirname(path), "missing.toml"))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rmfac.errors.ScenarioError: ...missing.toml: no such file
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, expected a scenario .toml file") from None
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read: {e.strerror or type(e).__name__}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise LimitError(f"{path}: longer than the limit of {format_bytes(MAX_FILE_BYTES)} of a "
                                "scenario file (rmfac._checks.MAX_FILE_BYTES): give large graphs as a generator")
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: invalid TOML: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: invalid TOML: {' '.join(str(e).split())}") from None
    except RecursionError:
        raise LimitError(f"{path}: nested deeper than {MAX_DEPTH} levels") from None
    except ValueError as e:         # an integer of more than 4300 digits (Python's int conversion limit)
        why = " ".join(str(e).split())
        raise ScenarioError(f"{path}: invalid TOML: {why if len(why) <= 160 else why[:157] + '...'}") from None
    if steps is not None and isinstance(data, dict) and "steps" in data:
        try:
            check_steps(data["steps"])
            data["steps"] = check_steps(steps, "--steps")
        except ScenarioError as e:
            raise type(e)(f"{path}: {e}") from None
    try:
        return scenario_from_dict(data, source=path)
    except ScenarioError as e:
        raise type(e)(f"{path}: {e}") from None
    except RecursionError:
        raise LimitError(f"{path}: nested deeper than {MAX_DEPTH} levels") from None


# ----------------------------------------------------------------------------- the paper's scenarios

def paper_scenario(name: str, scheme: str = "resilient", attacks: str = "fdi+dos", steps: int = 1500,
                   l=PAPER_L) -> Scenario:
    """The paper's two scenarios with the values of docs/algorithm.rst.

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

    Returns
    -------
    Scenario
        Leaderless: 3 agents on a ring; leader-follower: 6 agents, agents 0 and 3 pinned to a
        piecewise-constant leader. n = m = 2 (:class:`~rmfac.model.plants.PaperPlant`).

    Examples
    --------
    >>> sc = paper_scenario("leader-follower", scheme="mfac", attacks="dos", steps=30)
    >>> sc.n_agents, sc.controller.scheme, sc.fdi.describe(), len(sc.dos.blocks)
    (6, 'mfac', {'model': 'none'}, 1)
    >>> paper_scenario("leaderless", steps=30).graph.adjacency.tolist()
    [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    """
    if name not in ("leaderless", "leader-follower"):
        raise ValueError(f"name: got {brief(name)}, expected \"leaderless\" or \"leader-follower\"")
    if attacks not in ("fdi+dos", "fdi", "dos", "none"):
        raise ValueError(f"attacks: got {brief(attacks)}, expected one of 'fdi+dos', 'fdi', 'dos', 'none'")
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
