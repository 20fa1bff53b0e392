"""Certificates: every condition of the paper's proof checked on a run, per agent.

:func:`certify` runs the analysis modules on a :class:`rmfac.Result` and
collects their verdicts in a :class:`Certificate`: a list of conditions (name,
agent or None for global ones, holds, margin, worst step, detail), the
figures behind them, and the notes where the computation and the paper's
scalar argument disagree. ``Certificate.to_json()`` is the ``rmfac certify``
file (schema ``rmfac.certificate/1``, documented in docs/certificates.rst).

Examples
--------
>>> import rmfac
>>> from rmfac.analysis import certify
>>> res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=300), engine="batch")
>>> cert = certify(res, margin=0.01)
>>> cert.verdict in ("certified", "not certified")
True
>>> cert.holds("observer_map_contracts")
True
"""
from __future__ import annotations

import math

import numpy as np
from rmfac.analysis.checks.bounds import bound_estimate
from rmfac.analysis.checks.dos import dos_assumptions
from rmfac.analysis.checks.gainbox import observer_gain_box
from rmfac.analysis.checks.gamma import common_norm, gamma_checks
from rmfac.analysis.checks.graph import graph_checks
from rmfac.analysis.checks.observer import observer_error_map
from rmfac.analysis.checks.ppjm import ppjm_contraction
from rmfac.analysis.checks.regions import eta_mu_region, largest_margin
from rmfac.analysis.errors import SolverFailure
from rmfac.analysis.serialize import to_json
from rmfac.analysis.verdicts import CERTIFIED, CHECKS, NOT_CERTIFIED, REQUIRED

from rmfac._checks import check_count, check_real
from rmfac.model import gains as gains_registry
from rmfac.model.graph import graph_from_dict

# index_runs and agent_list are helpers of the reports and the command line
__all__ = ["Certificate", "certify"]


SCHEMA = "rmfac.certificate/1"

#: above this many agents the common quadratic norm of each agent's gammas skips its SDP when the gammas
#: are symmetric (always, by eq18) and P = I passes the numpy check: P = I is then optimal (eps2 = max s),
#: the SDP would change eps2 in its last bits only, and it costs about 0.4 s an agent
COMMON_NORM_SDP_AGENTS = 50


def _f(x):
    """JSON-friendly float (None for NaN / inf)."""
    if x is None:
        return None
    return to_json(float(x))


#: what each check's margin must reach for the check to hold: "c" (>= the --margin c), "> 0" or ">= 0";
#: a check without a margin (a yes/no test) is not listed
NEEDS = {"graph_spanning_tree": "> 0", "gamma_contracts": "c", "gamma_common_norm": "c", "gamma_gershgorin": "c",
         "ppjm_one_step": "> 0", "ppjm_window_contracts": "c", "observer_map_contracts": "c",
         "observer_gain_box": "> 0", "dos_duration": ">= 0", "bound_covers_tail": ">= 0"}
_NEEDS_WHAT = {"graph_spanning_tree": "graph (min Re eig(L + G))", "gamma_contracts": "gamma",
               "gamma_common_norm": "common norm", "gamma_gershgorin": "Gershgorin",
               "ppjm_one_step": "PPJM one-step", "ppjm_window_contracts": "PPJM window",
               "observer_map_contracts": "observer map", "observer_gain_box": "gain box (half-width)",
               "dos_duration": "DoS duration (1/T_a - jammed fraction)",
               "bound_covers_tail": "bound (Upsilon - measured)"}


def _margin_footnote(keys, c):
    """The line under the table saying what each margin must reach (c from the settings, if known)."""
    groups = {}
    for k in keys:
        if k in NEEDS:
            groups.setdefault(NEEDS[k], []).append(_NEEDS_WHAT[k])
    label = {"c": f">= {'c' if c is None else f'c = {c:g}'} (--margin)", "> 0": "> 0", ">= 0": ">= 0"}
    parts = [f"{label[g]} for {', '.join(groups[g])}" for g in ("c", "> 0", ">= 0") if g in groups]
    return "margin = smallest slack over agents and steps; a check holds when it is " + "; ".join(parts) + \
        ". No margin: a yes/no test."


def index_runs(values):
    """The distinct integers of ``values``, sorted, as (first, last) runs of consecutive values.

    Parameters
    ----------
    values : iterable of int

    Returns
    -------
    list of tuple of int

    Examples
    --------
    >>> index_runs([4, 0, 1, 2, 2, 7])
    [(0, 2), (4, 4), (7, 7)]
    """
    runs = []
    for v in sorted({int(i) for i in values}):
        if runs and v == runs[-1][1] + 1:
            runs[-1] = (runs[-1][0], v)
        else:
            runs.append((v, v))
    return runs


def agent_list(agents, total=None, limit=12):
    """A short text naming agents 1..N (from 0-based indices): ranges, at most ``limit`` items.

    Parameters
    ----------
    agents : iterable of int
        0-based agent indices (shown from 1).
    total : int, optional
        N: when every agent is named, the text is "all N agents".
    limit : int
        At most this many items (single agents or ranges); the rest is counted ("... and K more").

    Returns
    -------
    str

    Examples
    --------
    >>> agent_list([2])
    'agent 3'
    >>> agent_list(range(6), 6)
    'all 6 agents'
    >>> agent_list([0, 1, 4, 6, 7, 8], 10)
    'agents 1, 2, 5, 7-9'
    >>> agent_list(list(range(250)) + [299] + list(range(401, 1000)), 1001)
    'agents 1-250, 300, 402-1000'
    >>> agent_list(range(0, 40, 2), limit=3)
    'agents 1, 3, 5 ... and 17 more'
    """
    a = sorted({int(i) + 1 for i in agents})
    if not a:
        return "no agent"
    if total is not None and len(a) == total and total > 1:
        return f"all {total} agents"
    if len(a) == 1:
        return f"agent {a[0]}"
    items, shown = [], 0
    for lo, hi in index_runs(a):
        if len(items) >= limit:
            break
        if hi - lo >= 2:
            items.append(f"{lo}-{hi}")
            shown += hi - lo + 1
        else:
            for v in range(lo, hi + 1):
                if len(items) < limit:
                    items.append(str(v))
                    shown += 1
    text = "agents " + ", ".join(items)
    return text + (f" ... and {len(a) - shown} more" if shown < len(a) else "")


class Certificate:
    """The outcome of :func:`certify` (built by it; the verdict follows from the conditions).

    Parameters
    ----------
    conditions : list of dict
        One entry per check and agent (fields below).
    figures : dict
        The numbers behind the conditions.
    notes : list of str
        Where the computed figures and the paper's argument differ.
    settings : dict
        ``margin``, ``window``, ``tau_d``, ``t_a``.
    meta : dict
        The result's meta (scenario, version, engine).

    Attributes
    ----------
    conditions : list of dict
        ``key`` (a key of :data:`rmfac.analysis.verdicts.CHECKS`), ``name`` (its display name), ``required``
        (whether it is a condition of the proof, :data:`rmfac.analysis.verdicts.REQUIRED`, or a diagnostic),
        ``agent`` (agent index 0..N-1, shown as agent 1..N; None: global), ``holds`` (bool),
        ``margin`` (float or None; >= the required margin when it holds), ``worst_step`` (k or None),
        ``detail`` (str).
    verdict : str
        ``"certified"`` when every required condition holds (for every agent), else ``"not certified"``.
    failing : list of str
        The failing required conditions (name, and agent 1..N).
    figures : dict
        The numbers behind the conditions (observer map, gain box, DoS constants, bounds, ...).
    notes : list of str
        Where the computed figures and the paper's argument differ.

    Examples
    --------
    >>> c = Certificate([{"key": "run_finite", "name": "run stays finite", "required": True, "agent": None,
    ...                   "holds": True, "margin": None, "worst_step": None, "detail": ""},
    ...                  {"key": "dos_duration", "name": "DoS duration (Assumption 7)", "required": True,
    ...                   "agent": 1, "holds": False, "margin": None, "worst_step": None, "detail": ""}],
    ...                 figures={}, notes=[], settings={}, meta={})
    >>> c.verdict, c.failing
    ('not certified', ['DoS duration (Assumption 7) (agent 2)'])
    """

    def __init__(self, conditions, figures, notes, settings, meta):
        self.conditions = conditions
        self.figures = figures
        self.notes = notes
        self.settings = settings
        self.meta = meta
        self.failing = [c["name"] + ("" if c["agent"] is None else f" (agent {c['agent'] + 1})")
                        for c in conditions if c["required"] and not c["holds"]]
        self.verdict = CERTIFIED if not self.failing else NOT_CERTIFIED

    def holds(self, key, agent=None):
        """Whether a check holds.

        Parameters
        ----------
        key : str
            A key of :data:`rmfac.analysis.verdicts.CHECKS` (``"gamma_contracts"``) or its display name.
        agent : int, optional
            Agent index 0..N-1; None: every agent (and the global checks).

        Returns
        -------
        bool

        Raises
        ------
        KeyError
            No condition with that key or name in this certificate.

        Examples
        --------
        >>> c = Certificate([{"key": "run_finite", "name": "run stays finite", "required": True, "agent": None,
        ...                   "holds": True, "margin": None, "worst_step": None, "detail": ""}], {}, [], {}, {})
        >>> c.holds("run_finite"), c.holds("run stays finite")
        (True, True)
        """
        rows = [c for c in self.conditions if key in (c["key"], c["name"]) and (agent is None or c["agent"] == agent)]
        if not rows:
            raise KeyError(f"key: no condition {key!r} (have {sorted({c['key'] for c in self.conditions})})")
        return all(c["holds"] for c in rows)

    def to_json(self) -> dict:
        """The certificate file's content (schema ``rmfac.certificate/1``; plain JSON types).

        Returns
        -------
        dict

        Examples
        --------
        >>> import json
        >>> c = Certificate([], {}, ["a note"], {"margin": 0.01}, {"engine": "batch"})
        >>> d = json.loads(json.dumps(c.to_json()))
        >>> d["schema"], d["verdict"], d["engine"]
        ('rmfac.certificate/1', 'certified', 'batch')
        """
        return {"schema": SCHEMA, "verdict": self.verdict, "failing": self.failing, "settings": self.settings,
                "conditions": self.conditions, "figures": self.figures, "notes": self.notes,
                "scenario": self.meta.get("scenario"), "rmfac_version": self.meta.get("version"),
                "engine": self.meta.get("engine")}

    def table(self, width=100) -> str:
        """A text table within ``width`` columns: one row per check (required or diagnostic), whether it
        holds (``yes`` / ``NO`` for a global check, ``holding agents / N`` per agent), the smallest
        margin and where it occurs (agent 1..N, step k); then the verdict, the failing conditions and
        the notes, wrapped.

        Parameters
        ----------
        width : int
            Wrap the verdict, failures and notes at this many columns (the rows of the table fit 100).

        Returns
        -------
        str

        Examples
        --------
        >>> c = Certificate([{"key": "gamma_contracts", "name": "gamma contraction along the run (eq21)",
        ...                   "required": True, "agent": a, "holds": a == 0, "margin": 0.05 - 0.1 * a,
        ...                   "worst_step": 7, "detail": ""} for a in range(2)], {}, [], {}, {})
        >>> print(c.table().splitlines()[2])
        gamma contraction along the run (eq21)  required    NO 1/2   -0.05  agent 2, k = 7
        """
        keys = list(dict.fromkeys(c["key"] for c in self.conditions))
        if not keys:
            return "\n".join(["(no conditions)", "", f"verdict: {self.verdict}"])
        body = self.rows()
        name_w = max(len(r[0]) for r in body) + 2
        # every column at least two spaces from the next, whatever N (holds reads "NO 999/1000")
        hold_w = max(len("holds"), *(len(r[2]) for r in body)) + 2
        marg_w = max(len("margin"), *(len(r[3]) for r in body))
        head = f"{'check':<{name_w}}{'role':<12}{'holds':<{hold_w}}{'margin':>{marg_w}}  worst at"
        lines = [head, "-" * min(width, len(head) + 8)]
        for name, role, holds, m, where in body:
            row = f"{name:<{name_w}}{role:<12}{holds:<{hold_w}}{m:>{marg_w}}"
            if where and len(row) + 2 + len(where) > max(width, 100):
                lines += [row, f"{'':<4}worst at {where}"]        # too wide (N >= 10000): on its own line
            else:
                lines.append(f"{row}  {where}".rstrip())
        return "\n".join(lines + [self.after_table(width)])

    #: the columns of :meth:`rows`, as :meth:`table` heads them
    COLUMNS = ("check", "role", "holds", "margin", "worst at")

    def rows(self) -> list:
        """The rows of :meth:`table`: one (check, role, holds, margin, worst at) tuple of strings per
        check, in the order of ``conditions`` (the sweep report shows the same rows).

        Returns
        -------
        list of tuple of str

        Examples
        --------
        >>> c = Certificate([{"key": "run_finite", "name": "run stays finite", "required": True,
        ...                   "agent": None, "holds": True, "margin": None, "worst_step": None, "detail": ""}],
        ...                 {}, [], {}, {})
        >>> c.rows()
        [('run stays finite', 'required', 'yes', '', '')]
        """
        body = []
        for k in dict.fromkeys(c["key"] for c in self.conditions):
            rows = [c for c in self.conditions if c["key"] == k]
            per_agent = rows[0]["agent"] is not None
            ok = sum(c["holds"] for c in rows)
            holds = f"{ok}/{len(rows)}" if per_agent else ("yes" if ok else "NO")
            if per_agent and ok < len(rows):
                holds = "NO " + holds
            margins = [c for c in rows if c["margin"] is not None]
            worst = min(margins, key=lambda c: c["margin"]) if margins else None
            m = "" if worst is None else f"{worst['margin']:+.3g}"
            where = [] if worst is None or worst["agent"] is None else [f"agent {worst['agent'] + 1}"]
            if worst is not None and worst["worst_step"] is not None:
                where.append(f"k = {worst['worst_step']}")
            role = "required" if rows[0]["required"] else "diagnostic"
            body.append((CHECKS[k], role, holds, m, ", ".join(where)))
        return body

    def after_table(self, width=100) -> str:
        """What :meth:`table` prints below its rows: the margin footnote, the verdict, the failing
        required checks (agents compressed) and the notes, wrapped at ``width``.

        Parameters
        ----------
        width : int
            Wrap at this many columns.

        Returns
        -------
        str

        Examples
        --------
        >>> c = Certificate([{"key": "run_finite", "name": "run stays finite", "required": True,
        ...                   "agent": None, "holds": False, "margin": None, "worst_step": None, "detail": ""}],
        ...                 {}, [], {}, {})
        >>> [ln for ln in c.after_table().splitlines() if ln.startswith(("verdict", "fails"))]
        ['verdict: not certified (certified = every required check holds, for every agent)', \
'fails: run stays finite']
        """
        import textwrap

        keys = list(dict.fromkeys(c["key"] for c in self.conditions))
        wrap = textwrap.TextWrapper(width=width, subsequent_indent="  ", break_long_words=True)
        lines = wrap.wrap(_margin_footnote(keys, self.settings.get("margin")))
        lines += ["", f"verdict: {self.verdict} (certified = every required check holds, for every agent)"]
        for k in keys:
            bad = [c for c in self.conditions if c["key"] == k and c["required"] and not c["holds"]]
            if bad:
                n_agents = sum(1 for c in self.conditions if c["key"] == k)
                who = "" if bad[0]["agent"] is None else ": " + agent_list([c["agent"] for c in bad], n_agents)
                lines += wrap.wrap(f"fails: {CHECKS[k]}{who}")
        lines += ["", "notes:"] + [ln for n in self.notes for ln in wrap.wrap(f"- {n}")]
        return "\n".join(lines)

    def __repr__(self):
        return f"<Certificate {self.verdict}: {len(self.conditions)} conditions, {len(self.failing)} failing>"


def remedies_outside_theorem(controller: dict) -> list:
    """The remedies of a ``[controller]`` table (:meth:`rmfac.Controller.describe`) whose values lie
    outside the theorem's intervals of the gain registry, as ``"name = value (theorem: {..})"``.

    ``hold_decay`` counts for the schemes with a DoS hold (``resilient``, ``dos-compensation``);
    ``du_limit`` for every scheme. A table without the keys has the defaults (1 and inf: inside).

    Parameters
    ----------
    controller : dict
        The ``[controller]`` table (a result's ``meta["scenario"]["controller"]``).

    Returns
    -------
    list of str
        Empty when the controller is the theorem's.

    Examples
    --------
    >>> remedies_outside_theorem({"scheme": "resilient"})
    []
    >>> remedies_outside_theorem({"scheme": "resilient", "hold_decay": 0.5, "du_limit": [0.2, float("inf")]})
    ['hold_decay = 0.5 (theorem: {1})', 'du_limit = [0.2, inf] (theorem: {inf})']
    """
    out = []
    for name in gains_registry.REMEDIES:
        g = gains_registry.GAINS[name]
        if name == "hold_decay" and controller.get("scheme") == "mfac":
            continue
        v = controller.get(name, g.default)
        vals = np.atleast_1d(np.asarray(v, dtype=float))
        if not all(gains_registry.inside(float(x), g.theorem) for x in vals):
            text = f"{float(vals[0]):g}" if np.ndim(v) == 0 else "[" + ", ".join(f"{float(x):g}" for x in vals) + "]"
            out.append(f"{name} = {text} (theorem: {gains_registry.interval_text(g.theorem)})")
    return out


def certify(result, margin=0.01, window=10, tau_d=100.0, t_a=10.0, box_margin=None, progress=None):
    """Check the conditions of the paper's proof along ``result`` (a resilient-scheme run).

    Parameters
    ----------
    result : rmfac.Result
    margin : float in [0, 1)
        Required contraction margin c: a factor must be <= 1 - c.
    window : int
        Window length W of the PPJM persistent-excitation check.
    tau_d, t_a : float
        DoS frequency and duration parameters of Assumptions 6-7.
    box_margin : float, optional
        Margin of the observer gain box (default ``margin``).
    progress : callable, optional
        ``progress(phase, done, total)``, called before the work of each phase (``done = 0``) and after
        each agent of the per-agent phases (``"gamma"``, ``"PPJM"``, ``"eta-mu region"``, ``"DoS"``,
        ``"bound"``; ``total = N``); ``total`` is None for a phase done in one piece (the graph, the
        largest eta-mu margin, the observer SDP). The command line draws progress bars with it and
        stops there on a pending Ctrl-C or SIGTERM (an exception it raises ends certify).

    Returns
    -------
    Certificate
        ``verdict`` is ``"certified"`` only when every required check of
        :data:`rmfac.analysis.verdicts.REQUIRED` holds for every agent.

    Raises
    ------
    TypeError, ValueError
        A bad argument (named in the message), or a result of another scheme than ``resilient``.

    Examples
    --------
    >>> import rmfac
    >>> res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=200))
    >>> cert = certify(res, margin=0.01)
    >>> cert.holds("observer_map_contracts"), cert.holds("dos_duration", agent=0)
    (True, False)
    >>> cert.verdict
    'not certified'
    """
    from rmfac.sim.result import Result

    if not isinstance(result, Result):
        raise TypeError(f"result: got {type(result).__name__}, expected an rmfac.Result (from rmfac.simulate "
                        f"or rmfac.Result.load)")
    check_real(margin, "margin", 0, 1, hi_open=True)
    if box_margin is not None:
        check_real(box_margin, "box_margin", 0, 1, hi_open=True)
    check_count(window, "window", 1, "a whole number of steps >= 1")
    for name, v in (("tau_d", tau_d), ("t_a", t_a)):
        check_real(v, name, 0, lo_open=True, inf=True, what="a number of steps > 0 (inf allowed)")
    c = float(margin)
    meta = result.meta
    ctrl = meta["scenario"]["controller"]
    if ctrl["scheme"] != "resilient":
        raise ValueError(f"result: scheme {ctrl['scheme']!r}; certify needs the resilient scheme (the observers)")
    T, N = result.arrays["reset"].shape
    conds, figures, notes = [], {}, []
    if progress is None:
        def progress(phase, done, total):
            return None
    shortcut = N > COMMON_NORM_SDP_AGENTS

    def add(key, agent, holds, margin_value=None, worst=None, detail=""):
        conds.append({"key": key, "name": CHECKS[key], "required": key in REQUIRED, "agent": agent,
                      "holds": bool(holds), "margin": _f(margin_value),
                      "worst_step": None if worst is None else int(worst), "detail": detail})

    div = result.diverged_at
    progress("graph: reachability search", 0, None)
    add("run_finite", None, div is None, detail="" if div is None else f"diverged at k = {div}")

    outside = remedies_outside_theorem(ctrl)
    add("theorem_controller", None, not outside,
        detail="no remedy: the paper's DoS hold and control law" if not outside else
        "; ".join(outside) + ": the paper's theorem does not cover this controller")
    if outside:
        notes.append("the certificate does not apply: " + "; ".join(outside) + " lie outside the theorem's "
                     "intervals (the paper's proof covers neither the hold decay nor the increment limit); the "
                     "other checks are reported as computed along the run, but no verdict can certify this "
                     "controller")

    gc = graph_checks(graph_from_dict(meta["scenario"]["graph"]))   # any [graph] form: matrix, edges, generator
    add("graph_spanning_tree", None, gc.holds, None if gc.leaderless else _f(gc.min_real), None, gc.message)
    figures["graph"] = gc.summary()

    progress("gamma", 0, N)
    gam = gamma_checks(result)
    for i in range(N):
        if i:
            progress("gamma", i, N)
        s = gam.spectral_radius[:, i]
        ok = np.isfinite(s)
        if not ok.any():
            add("gamma_contracts", i, False, None, None, "no valid step")
            continue
        k = int(np.nanargmax(s))
        add("gamma_contracts", i, 1 - s[k] >= c, 1 - s[k], k, f"max s(gamma) = {s[k]:.6g}")
        gr = gam.gershgorin_radius[:, i]
        kg = int(np.nanargmax(gr))
        add("gamma_gershgorin", i, 1 - gr[kg] >= c, 1 - gr[kg], kg,
            f"max |g_pp| + R_p = {gr[kg]:.6g}; below 1 at {np.mean(gam.gershgorin_holds[ok, i]):.4f} "
            "of the steps")
        cn = common_norm(gam.gammas[ok, i], symmetric_shortcut=shortcut)
        add("gamma_common_norm", i, cn.verified and cn.eps2 <= 1 - c, 1 - cn.eps2, None,
            f"gamma contraction factor eps2 (eq21-eq22; not the reset threshold eps2) = {cn.eps2:.6g} in the "
            f"norm x^T P x (P verified by numpy: {cn.verified})")
    progress("gamma", N, N)
    figures["gamma"] = gam.summary()
    notes += gam.notes
    if shortcut:
        notes.append(f"N = {N} > {COMMON_NORM_SDP_AGENTS} agents: the common quadratic norm of each agent is P = I "
                     "without an SDP where the gammas are symmetric (eq18) and P = I passes the numpy check, "
                     "which is optimal (eps2 = max_k s(gamma_k)); the SDP is solved for the other agents.")

    progress("PPJM", 0, N)
    one = ppjm_contraction(result, window=1)
    win = ppjm_contraction(result, window=window)
    for i in range(N):
        progress("PPJM", i, N)
        f1 = one.factor[:, i]
        k1 = int(np.nanargmax(f1)) if np.isfinite(f1).any() else None
        add("ppjm_one_step", i, k1 is not None and f1[k1] < 1,
            None if k1 is None else 1 - f1[k1], k1, "")
        fw = win.factor[:, i]
        kw = int(np.nanargmax(fw)) if np.isfinite(fw).any() else None
        add("ppjm_window_contracts", i, kw is not None and fw[kw] <= 1 - c,
            None if kw is None else 1 - fw[kw], kw, f"window W = {window}")
    progress("PPJM", N, N)
    figures["ppjm"] = {"one_step": one.summary(), "window": win.summary(), "paper_scalar": _f(one.paper_scalar)}
    notes += one.notes + win.notes

    eta, mu = ctrl["eta"], ctrl["mu"]
    phis = result.arrays["phi_hat"]
    progress("eta-mu region", 0, N)
    for i in range(N):
        if i:
            progress("eta-mu region", i, N)
        p = phis[:, i][np.all(np.isfinite(phis[:, i]), axis=(-2, -1))]
        reg = eta_mu_region(p, margin=c, matrix_norm=ctrl["matrix_norm"])
        inside = reg.status == "solved" and bool(reg.contains((eta, mu)))
        add("eta_mu_in_region", i, inside, None, None,
            f"region {reg.status}" + (f": {reg.reason}" if getattr(reg, "reason", "") else ""))
    progress("eta-mu region", N, N)
    progress("largest eta-mu margin (LP bisection)", 0, None)
    p_all = phis[np.all(np.isfinite(phis), axis=(-2, -1))]
    try:
        lm = largest_margin(p_all, matrix_norm=ctrl["matrix_norm"])
    except SolverFailure as e:   # a figure, not a condition: say so and go on (seen at N = 10000: 2e6 LP rows)
        figures["eta_mu"] = {"largest_margin": None, "status": "solver failed", "chebyshev_center": None}
        notes.append(f"the largest eta-mu margin over all agents ({p_all.shape[0]} PPJM estimates) was not "
                     f"computed: {e}")
    else:
        figures["eta_mu"] = {"largest_margin": _f(lm.margin), "status": lm.status,
                             "chebyshev_center": to_json(lm.chebyshev_center)}

    progress("observer map and gain box (SDP)", 0, None)
    l = ctrl["l"]  # noqa: E741
    om = observer_error_map(l, n=result.arrays["chi"].shape[-1])
    add("observer_map_contracts", None, om.reduced_spectral_radius <= 1 - c,
        1 - om.reduced_spectral_radius, None, f"spectral radius of the reduced map = {om.reduced_spectral_radius:.6g}")
    q = l[7] * result.arrays["d_hat"] - l[6] * result.arrays["delta_hat"]
    qmax = float(np.nanmax(np.abs(q))) if np.isfinite(q).any() else float("nan")
    scale = max(1.0, float(np.nanmax(np.abs(result.arrays["d_hat"]))))
    add("observer_mode_at_rest", None, qmax <= 1e-9 * scale, None, None,
        f"the full error map has the eigenvalue 1 for every gain choice (l8 d-hat - l7 delta-hat is conserved); "
        f"along the run max |l8 d-hat - l7 delta-hat| = {qmax:.3g}")
    box = observer_gain_box(l, margin=c if box_margin is None else box_margin, domain=None)
    if box.status == "verified":
        box.verify()
    add("observer_gain_box", None, box.status == "verified" and bool(box.verified),
        box.halfwidth if box.status == "verified" else None, None,
        f"status {box.status}" + (f": {box.reason}" if box.reason else "") +
        ("" if box.status != "verified" else f"; half-width {box.halfwidth:.4g} around the gains"))
    figures["observer"] = {"matrix": om.component.tolist(), "eigenvalues": [str(z) for z in om.eigenvalues],
                           "reduced": om.reduced_component.tolist(),
                           "reduced_spectral_radius": _f(om.reduced_spectral_radius),
                           "invariant_modes": [m.describe() for m in om.invariant_modes]}
    figures["gain_box"] = {"status": box.status, "reason": box.reason, "halfwidth": _f(box.halfwidth),
                           "lower": None if box.lower is None else np.asarray(box.lower).tolist(),
                           "upper": None if box.upper is None else np.asarray(box.upper).tolist(),
                           "P": None if box.P is None else np.asarray(box.P).tolist(), "verified": bool(box.verified)}

    progress("DoS", 0, N)
    dos = dos_assumptions(result.arrays["dos"], tau_d=tau_d, t_a=t_a)
    for i in range(N):
        if i:
            progress("DoS", i, N)
        add("dos_frequency", i, True, None, None,
            f"kappa = {np.max(dos.kappa[i]):.4g} for tau_D = {tau_d:g}")
        frac = float(np.max(dos.jammed_fraction[i]))
        # margin: 1/T_a minus the jammed fraction of the agent's most jammed channel (>= 0 when it holds)
        add("dos_duration", i, frac <= 1 / t_a, 1 / t_a - frac, None,
            f"Xi0 = {np.max(dos.xi0[i]):.4g} for T_a = {t_a:g}; jammed fraction {frac:.3f} "
            f"{'<=' if frac <= 1 / t_a else '>'} 1/T_a = {1 / t_a:.3f}")
    progress("DoS", N, N)
    figures["dos"] = dos.summary()

    if div is None and T < 3:
        notes.append(f"the bound estimate needs at least 3 steps (the recursions and a tail); this run has {T}: "
                     "not estimated")
    elif div is None:
        progress("bound", 0, N)
        be = bound_estimate(result)
        for i in range(N):
            progress("bound", i, N)
            ups = float(be.full.upsilon[i])
            meas = float(be.tail_sup_chi[i])
            add("bound_covers_tail", i, bool(be.within[i]), None if not math.isfinite(ups) else
                ups - meas, None, f"Upsilon = {ups:.4g}, measured tail sup ||chi|| = {meas:.4g}")
        progress("bound", N, N)
        figures["bounds"] = be.summary()
        notes += be.notes
    settings = {"margin": c, "window": int(window), "tau_d": float(tau_d), "t_a": float(t_a)}
    return Certificate(conds, to_json(figures), list(dict.fromkeys(notes)), settings, meta)
