"""The model layer: what a scenario is made of.

Gains (:mod:`rmfac.model.gains`, the registry of every gain with its default, accepted and
theorem intervals), communication graphs, plants, leader and disturbance signals, FDI and DoS
attacks, and the scenario that joins them (:mod:`rmfac.model.scenario`). Imports only the base
layer (:mod:`rmfac.errors`, the value checks, :mod:`rmfac.kernel`).
"""
from rmfac._api import lazy_api
from rmfac.model.attacks import API as ATTACKS_API

API = {
    "attacks": " ".join(ATTACKS_API.values()),     # the attack package's own list
    "graph": "Graph",
    "plants": "FunctionPlant HouJinPlant LinearPlant PaperPlant SystemPlant paper_agent",
    "scenario": "Controller Scenario load_scenario paper_scenario scenario_from_dict",
    "signals": "ConstantLeader FunctionLeader Leader PaperDisturbance RampLeader SampledLeader SineLeader SumLeader",
}

__all__, __getattr__, __dir__ = lazy_api(__name__, API)
