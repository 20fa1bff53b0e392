"""Robust gains: the min-max design of gains that keep an objective small under every attack of a budget
(:func:`rmfac.analysis.design` is :func:`rmfac.analysis.design`).

The package's modules, each owning one part:

- :mod:`rmfac.analysis.robust.box`: the finite search box of every gain (:class:`GainBox`,
  :data:`~rmfac.analysis.robust.box.SEARCH_RANGES`) inside the registry's accepted or theorem intervals;
- :mod:`rmfac.analysis.robust.loop`: the loop (CMA-ES over the gains against a growing archive of hard
  attacks, fresh attack searches on the incumbent), independent of rmfac's engine;
- :mod:`rmfac.analysis.robust.search`: :func:`design` on the batched engine, with the verification
  searches, and its :class:`DesignResult`;
- :mod:`rmfac.analysis.robust.cli`: the ``rmfac design`` command.

The names below are imported on first use.

Examples
--------
>>> from rmfac.analysis import robust
>>> robust.GainBox(["eta"]).dim
1
"""
from rmfac._api import lazy_api

# public name lists per submodule (each the submodule's __all__)
API = {
    "box": "GainBox scheme_gains",
    "loop": "minmax MinMaxRun",
    "search": "design DesignResult ScenarioAttack current_gains default_gains",
}

__all__, __getattr__, __dir__ = lazy_api(__name__, API)
