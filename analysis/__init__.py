"""Formal analysis of rmfac runs: contraction checks along trajectories, cvxpy gain
regions and verifiable certificates. This package (``rmfac.analysis``;
its folder in the repository is ``analysis/``) imports the rest of :mod:`rmfac`, never the reverse.

- :func:`gamma_checks`, :func:`induced_norm`, :func:`common_norm` (gamma_i(k) of eq18: Gershgorin
  discs, spectral radius, Lemma 3's induced norm, one quadratic norm for the whole run);
- :func:`ppjm_contraction` (eq14-eq15: eps1(k) and windowed products);
- :func:`observer_error_map`, :func:`best_gains` (eq16 with eq7-eq9 for frozen Phi: spectrum,
  the invariant mode, the reduced map) and :func:`observer_gain_box` (SDP over a box of l1..l8);
- :func:`eta_mu_region`, :func:`largest_margin`, :func:`rho_lambda_region` (LP regions);
- :func:`dos_assumptions` (Assumptions 6-7), :func:`graph_checks` (Assumption 1, L + G);
- :func:`bound_estimate` (the ultimate bound of the proof from measured quantities);
- :func:`certify` (all of it, per agent, as a JSON-able certificate);
- :func:`sweep` (bound-versus-gain sweeps on the batched engine, any executor) and
  :func:`make_report` (HTML + Markdown report of a sweep);
- :func:`worst_attack` (the worst attack within a budget) and :func:`design` (the min-max design of
  gains against every attack of a budget, :mod:`rmfac.analysis.robust`).

Examples
--------
>>> from rmfac import analysis
>>> round(analysis.observer_error_map([0.53, 0.53, 1.9, 0.26, 0.07, 1.35, 0.5, 0.25]).reduced_spectral_radius, 3)
0.455
"""
from rmfac.analysis.attack import API as ATTACK_API
from rmfac.analysis.checks import API as CHECKS_API
from rmfac.analysis.report import API as REPORT_API
from rmfac.analysis.robust import API as ROBUST_API

from rmfac._api import lazy_api

# the package API: its own modules' lists and the union of the sub-packages' lists (each the union of its
# modules' __all__), imported on first use: importing rmfac.analysis loads neither cvxpy, scipy nor numba
API = {
    "certificates": "Certificate certify",
    "sweeps": "sweep applicable_checks",
    **{f"attack.{m}": names for m, names in ATTACK_API.items()},
    **{f"checks.{m}": names for m, names in CHECKS_API.items()},
    **{f"report.{m}": names for m, names in REPORT_API.items()},
    **{f"robust.{m}": names for m, names in ROBUST_API.items()},
}

__all__, __getattr__, __dir__ = lazy_api(__name__, API)
