"""The simulation layer: running scenarios.

The python-control blocks and the closed loop over the graph (:mod:`rmfac.sim.blocks`,
:mod:`rmfac.sim.network`), the batched engine (:mod:`rmfac.sim.batch`), the engine choice
(:func:`rmfac.simulate`), the result class (:mod:`rmfac.sim.result`) and Monte Carlo studies.
Imports the base, model and plot layers.
"""
from rmfac._api import lazy_api

API = {
    "batch": "BatchResult simulate_batch",
    "blocks": "agent_controller attacked_agent dos_observer fdi_channel neighborhood_block resilient_controller",
    "engines": "simulate",
    "network": "build_closed_loop",
    "result": "Result",
}

__all__, __getattr__, __dir__ = lazy_api(__name__, API)
