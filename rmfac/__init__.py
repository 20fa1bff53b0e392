"""rmfac: attack-resilient model-free adaptive control for nonlinear multi-agent systems.

The reference implementation of the paper's scheme ("Observer-Based
Data-Driven Consensus Control for Nonlinear Multi-Agent Systems against DoS
and FDI attacks"), as python-control systems and a batched engine.

The package is layered; each folder owns one part and imports only from its own
layer or a lower one:

- the base (this folder): :mod:`rmfac.errors` (every exception and warning),
  the value checks, the defaults, :mod:`rmfac.kernel` (the algorithm, written
  once), files, checkpoints, interrupts and memory estimates;
- :mod:`rmfac.model`: gains, graphs, plants, signals, attacks and scenarios;
- :mod:`rmfac.plot`: the figures (they read arrays, never the result class);
- :mod:`rmfac.sim`: the python-control blocks and closed loop, the batched
  engine, the result class and Monte Carlo studies;
- :mod:`rmfac.cli`: the ``rmfac`` command;
- :mod:`rmfac.analysis` (the ``analysis/`` folder of the repository): the
  checks of the paper's proof, certificates, sweeps, attack searches and
  reports, above all of the rest.

``import rmfac`` is quick: the public names (the union of the APIs of
:mod:`rmfac.model`, :mod:`rmfac.sim` and :mod:`rmfac.errors`) are imported
on first use, so numba and python-control are only loaded by the names that
need them.

Examples
--------
>>> import rmfac
>>> res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=50), engine="batch")
>>> res.y.shape, res.u.shape, res.phi_hat.shape
((51, 6, 2), (50, 6, 2), (50, 6, 2, 2))
"""
__version__ = "0.1.0"

from rmfac import errors
from rmfac._api import lazy_api
from rmfac.model import API as MODEL_API
from rmfac.sim import API as SIM_API

# the package API: the union of the sub-packages' lists (each the union of its modules' __all__) and the
# exceptions and warnings of rmfac.errors (a small module without imports: loaded with the package)
API = {"errors": " ".join(errors.__all__),
        **{f"model.{m}": names for m, names in MODEL_API.items()},
        **{f"sim.{m}": names for m, names in SIM_API.items()}}

__all__, __getattr__, __dir__ = lazy_api(__name__, API, extra_submodules=("analysis",))
