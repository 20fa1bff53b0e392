"""The checks of the paper's conditions along a run, one module per condition.

:mod:`~rmfac.analysis.checks.gamma` (gamma_i(k) of eq18: Gershgorin discs, spectral radius, Lemma 3's
induced norm, a common quadratic norm), :mod:`~rmfac.analysis.checks.ppjm` (the PPJM estimation error,
eq13-eq15), :mod:`~rmfac.analysis.checks.observer` and :mod:`~rmfac.analysis.checks.gainbox` (the observer
error map eq16 and an SDP over a box of its gains), :mod:`~rmfac.analysis.checks.regions` (LP regions of
gains), :mod:`~rmfac.analysis.checks.dos` (Assumptions 6-7), :mod:`~rmfac.analysis.checks.graph`
(Assumption 1) and :mod:`~rmfac.analysis.checks.bounds` (the ultimate bound); the run-array helpers they
share live in :mod:`~rmfac.analysis.checks.arrays`. Their public names are
listed here and reached through :mod:`rmfac.analysis` too.
"""
from rmfac._api import lazy_api

API = {
    "bounds": "bound_estimate",
    "dos": "dos_assumptions",
    "gainbox": "observer_gain_box",
    "gamma": "common_norm gamma_checks gamma_matrices induced_norm",
    "graph": "graph_checks",
    "observer": "best_gains observer_error_map reduced_map reduced_spectral_radius",
    "ppjm": "ppjm_contraction",
    "regions": "eta_mu_region largest_margin rho_lambda_region",
}

__all__, __getattr__, __dir__ = lazy_api(__name__, API)
