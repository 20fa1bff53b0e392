"""rmfac: attack-resilient model-free adaptive control for nonlinear multi-agent systems.

The reference implementation of the paper's scheme ("Observer-Based
Data-Driven Consensus Control for Nonlinear Multi-Agent Systems against DoS
and FDI attacks"), as python-control systems and a batched engine.

``import rmfac`` is quick: the public names below (and the submodules, e.g.
``rmfac.kernel``) are imported on first use, so numba and python-control are
only loaded by the names that need them.

Examples
--------
>>> import rmfac
>>> res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=50), engine="batch")
>>> res.y.shape, res.u.shape, res.phi_hat.shape
((51, 6, 2), (50, 6, 2), (50, 6, 2, 2))
"""
__version__ = "0.1.0"

# public name -> the submodule defining it, imported on first use (PEP 562); the submodules
# themselves (rmfac.gains, rmfac.kernel, ...) are attributes too
_EXPORTS = {name: module for module, names in {
    "attacks": "FDI BiasFDI DosBlock DosSchedule FDISum FunctionFDI MarkovDos NoiseFDI PaperFDI PeriodicDos "
               "RampFDI RandomDos ReplayFDI ScalingFDI SineFDI random_dos",
    "batch": "BatchResult simulate_batch",
    "blocks": "agent_controller attacked_agent dos_observer fdi_channel neighborhood_block resilient_controller",
    "engines": "simulate",
    "errors": "GraphError ScenarioError",
    "graph": "Graph",
    "network": "build_closed_loop",
    "plants": "FunctionPlant HouJinPlant LinearPlant PaperPlant SystemPlant paper_agent",
    "results": "Result",
    "scenario": "Controller Scenario load_scenario paper_scenario scenario_from_dict",
    "signals": "ConstantLeader FunctionLeader Leader PaperDisturbance RampLeader SampledLeader SineLeader SumLeader",
}.items() for name in names.split()}

__all__ = [
    "FDI", "DosBlock", "DosSchedule", "FunctionFDI", "PaperFDI", "random_dos", "GraphError", "ScenarioError",
    "Graph", "FunctionPlant", "PaperPlant", "SystemPlant", "paper_agent", "Controller", "Scenario",
    "load_scenario", "paper_scenario", "scenario_from_dict", "Leader", "PaperDisturbance", "dos_observer",
    "fdi_channel", "neighborhood_block", "resilient_controller", "build_closed_loop", "simulate", "Result",
    "simulate_batch", "BatchResult", "gains", "BiasFDI", "FDISum", "NoiseFDI", "RampFDI", "ReplayFDI", "ScalingFDI",
    "SineFDI", "MarkovDos", "PeriodicDos", "RandomDos", "HouJinPlant", "LinearPlant", "ConstantLeader",
    "FunctionLeader", "RampLeader", "SampledLeader", "SineLeader", "SumLeader", "agent_controller", "attacked_agent",
]


def _lazy_exports(package_name, exports):
    """The module-level ``__getattr__`` and ``__dir__`` (PEP 562) of a package whose public names are
    imported on first use: ``exports`` maps each name to the submodule (relative name) that defines
    it, and every submodule of the package is an attribute too. A resolved name is stored in the
    package, so the hook runs once per name; an unknown name raises the usual AttributeError.

    When a submodule has the name of an export (``analysis.certify``, the module, and
    ``analysis.certify``, the function), the export wins however the submodule gets imported,
    as it did with eager imports: the package's module type then ignores the import system
    binding the submodule to that name.
    """
    import importlib
    import os
    import sys
    import types

    package = sys.modules[package_name]
    namespace = package.__dict__
    # the submodules, from the folder itself (pkgutil imports inspect: 20 ms more at every start)
    submodules = frozenset(e.name[:-3] if e.name.endswith(".py") else e.name
                           for folder in package.__path__ for e in os.scandir(folder)
                           if (e.name.endswith(".py") and e.name != "__init__.py" and e.is_file())
                           or (e.is_dir() and os.path.isfile(os.path.join(e.path, "__init__.py"))))

    def __getattr__(name):
        if name in exports:
            value = getattr(importlib.import_module(f"{package_name}.{exports[name]}"), name)
        elif name in submodules:
            value = importlib.import_module(f"{package_name}.{name}")
        else:
            raise AttributeError(f"module {package_name!r} has no attribute {name!r}")
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(exports) | submodules)

    shadowed = submodules & set(exports)
    if shadowed:
        class _Package(types.ModuleType):
            def __setattr__(self, name, value):
                if (name in shadowed and isinstance(value, types.ModuleType)
                        and value.__name__ == f"{package_name}.{name}"):
                    return
                super().__setattr__(name, value)

        package.__class__ = _Package
    return __getattr__, __dir__


__getattr__, __dir__ = _lazy_exports(__name__, _EXPORTS)
