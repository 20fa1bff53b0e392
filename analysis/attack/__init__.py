"""Worst-case attacks within a budget: search the DoS and FDI classes for the attack that hurts most.

The package's modules, each owning one part:

- :mod:`rmfac.analysis.attack.budget`: the budget (:class:`AttackBudget`, :class:`DosBudget`), the
  check of a run against it and the repair of a candidate onto it;
- :mod:`rmfac.analysis.attack.space`: the candidates (``Attack``) and the unit box of the
  optimisers (:class:`AttackSpace`);
- :mod:`rmfac.analysis.attack.evaluate`: a population in one batched call, on an executor, with
  checkpoints;
- :mod:`rmfac.analysis.attack.search`: the search object (:class:`AttackSearch`, :func:`worst_attack`)
  and the optimisers behind one ask/tell loop (CMA-ES, random search);
- :mod:`rmfac.analysis.attack.baselines`: the constant-bias baseline, the scheme comparison and the
  robustness curve;
- :mod:`rmfac.analysis.attack.study`: the study behind ``rmfac attack`` (:func:`run_study`);
- :mod:`rmfac.analysis.attack.cli`: the ``rmfac attack`` command.

The names below are imported on first use.

Examples
--------
>>> from rmfac.analysis import attack
>>> attack.AttackBudget(fdi_amplitude=0.5).fdi_amplitude
0.5
"""
from rmfac._api import lazy_api

# public name lists per submodule (each the submodule's __all__)
API = {
    "budget": "AttackBudget DosBudget repair",
    "search": "AttackSearch AttackResult worst_attack",
    "baselines": "constant_bias_baseline compare_schemes robustness_curve",
}

__all__, __getattr__, __dir__ = lazy_api(__name__, API)
