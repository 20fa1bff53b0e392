"""The one vocabulary of the analysis: the names of the checks, what "certified" means, status names.

Every tool (``rmfac certify`` and its JSON, ``rmfac sweep`` and its CSV, the sweep report, the docs)
takes its names from here.

*Certified* means one thing: **every condition of the paper's proof holds** on the run, i.e. every
check in :data:`REQUIRED`. A check is named for what it checks. Some checks are *diagnostics*: they
explain a run (a sufficient test that is stricter than needed, a consequence of the others) but do
not enter the verdict. A sweep checks only a few of the required conditions at every grid point (the
cheap ones); a point where they hold is a point that *passes the sweep checks*, never "certified";
only :func:`rmfac.analysis.certify` certifies.

Each check has a key (a column or field name: letters, digits and ``_``) and a display name.

>>> CHECKS["observer_map_contracts"]
'observer error map contracts (eq16)'
>>> set(SWEEP_CHECKS) <= set(REQUIRED)
True
>>> key_of("gamma contraction along the run (eq21)")
'gamma_contracts'
"""
from __future__ import annotations

__all__ = ["CHECKS", "REQUIRED", "DIAGNOSTIC", "SWEEP_CHECKS", "SWEEP_PASS", "SWEEP_PASS_NAME", "CERTIFIED",
           "NOT_CERTIFIED", "STATUSES", "key_of"]


#: key -> display name, in the order of the certificate
CHECKS = {
    "run_finite": "run stays finite",
    "theorem_controller": "hold_decay = 1 and du_limit = inf (theorem)",
    "graph_spanning_tree": "graph has a spanning tree (Assumption 1)",
    "gamma_contracts": "gamma contraction along the run (eq21)",
    "gamma_common_norm": "gamma common quadratic norm (eq19-eq22)",
    "gamma_gershgorin": "gamma Gershgorin discs (Lemma 2, eq20)",
    "ppjm_one_step": "PPJM one-step factor below 1 (eq14)",
    "ppjm_window_contracts": "PPJM window contraction (eq14-eq15)",
    "eta_mu_in_region": "(eta, mu) inside the contraction region (eq21)",
    "observer_map_contracts": "observer error map contracts (eq16)",
    "observer_mode_at_rest": "observer invariant mode at rest",
    "observer_gain_box": "observer gain box contracts (SDP, verified)",
    "dos_frequency": "DoS frequency (Assumption 6)",
    "dos_duration": "DoS duration (Assumption 7)",
    "bound_covers_tail": "bound estimate covers the tail",
}

#: the conditions of the paper's proof: "certified" means all of them hold
REQUIRED = ("run_finite", "theorem_controller", "graph_spanning_tree", "gamma_contracts", "gamma_common_norm",
            "ppjm_window_contracts", "eta_mu_in_region", "observer_map_contracts", "observer_gain_box",
            "dos_frequency", "dos_duration")

#: checks that explain a run but do not enter the verdict
DIAGNOSTIC = tuple(k for k in CHECKS if k not in REQUIRED)

#: the required conditions a sweep evaluates at every grid point (a priori and along the run)
SWEEP_CHECKS = ("run_finite", "observer_map_contracts", "gamma_contracts")

#: the column of a sweep that says all of SWEEP_CHECKS hold at a point, and its display name
SWEEP_PASS = "passes_sweep_checks"
SWEEP_PASS_NAME = "passes the sweep checks"

#: the two verdicts of a certificate
CERTIFIED, NOT_CERTIFIED = "certified", "not certified"

#: the status of a solved analysis problem (gain box, LP region, common norm), one set for all of them
STATUSES = {
    "verified": "a solution was found and re-checked independently by numpy",
    "solved": "the solver returned a solution (a region with interior)",
    "degenerate": "non-empty, but numerically without interior",
    "unverified": "the solver returned a solution that failed the independent re-check",
    "infeasible": "proved empty: the solver's certificate or an exact argument",
    "inaccurate": "the solver found it infeasible only to low accuracy: likely empty, not proved",
    "sampled": "non-empty on a grid of samples: evidence, not a proof",
    "none sampled": "no sample of the grid passed: evidence, not a proof of emptiness",
}


def key_of(name: str) -> str:
    """The key of a check given its display name (KeyError naming the known names otherwise).

    Parameters
    ----------
    name : str
        A display name, a value of :data:`CHECKS`.

    Returns
    -------
    str
        Its key in :data:`CHECKS`.

    Raises
    ------
    KeyError
        No check has this display name.

    Examples
    --------
    >>> key_of("DoS frequency (Assumption 6)")
    'dos_frequency'
    >>> all(key_of(v) == k for k, v in CHECKS.items())
    True
    >>> key_of("no such check")
    Traceback (most recent call last):
        ...
    KeyError: "name: no check 'no such check' (known: run stays finite, ...)"
    """
    for k, v in CHECKS.items():
        if v == name:
            return k
    raise KeyError(f"name: no check {name!r} (known: {', '.join(CHECKS.values())})")
