"""The reports: pages of blocks rendered to HTML and Markdown (:mod:`~rmfac.analysis.report.document`, the
one renderer), the sweep report (:mod:`~rmfac.analysis.report.sweep`, reading the sweep files with
:mod:`~rmfac.analysis.report.sweep_data`, drawing with :mod:`~rmfac.analysis.report.sweep_figures`) and the
attack study's report (:mod:`~rmfac.analysis.report.attack`). Their public names are reached through
:mod:`rmfac.analysis` too (its map includes this one).
"""
from rmfac._api import lazy_api

API = {"sweep": "make_report"}

__all__, __getattr__, __dir__ = lazy_api(__name__, API)
