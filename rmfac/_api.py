"""The lazy public API of rmfac's packages (PEP 562), in one place.

Every package of rmfac lists its public names once, as a map from each submodule to the names that
the submodule's ``__all__`` declares; :func:`lazy_api` turns that map into the package's ``__all__``
and the module-level ``__getattr__`` and ``__dir__`` that import a submodule only when one of its
names is first used. ``import rmfac`` therefore loads neither numba, python-control, cvxpy nor
matplotlib. ``tests/test_layers.py`` checks that each map equals the submodules' own ``__all__``.
"""
import importlib
import os
import sys

__all__ = ["lazy_api"]


def lazy_api(package_name, api, extra_submodules=()):
    """The ``(__all__, __getattr__, __dir__)`` of the package ``package_name``.

    Parameters
    ----------
    package_name : str
        The package's ``__name__``.
    api : dict of str to str
        Submodule (relative name, dotted for a sub-package's module) -> its public names,
        separated by spaces: the submodule's ``__all__``.
    extra_submodules : iterable of str
        Submodules that do not live in the package's folder (``rmfac.analysis``).

    Returns
    -------
    tuple
        ``__all__`` (a list of the names, in the order given), ``__getattr__`` (imports the defining
        submodule on first use and stores the name in the package) and ``__dir__``.

    Examples
    --------
    >>> import rmfac
    >>> "simulate" in rmfac.__all__ and callable(rmfac.simulate)
    True
    """
    package = sys.modules[package_name]
    namespace = package.__dict__
    exports = {}
    for module, names in api.items():
        for name in names.split():
            if name in exports:
                raise ValueError(f"{package_name}: {name!r} is listed by both {exports[name]} and {module}")
            exports[name] = module
    # the submodules, from the folder itself (pkgutil imports inspect: 20 ms more at every start)
    submodules = frozenset(e.name[:-3] if e.name.endswith(".py") else e.name
                           for folder in package.__path__ for e in os.scandir(folder)
                           if (e.name.endswith(".py") and e.name != "__init__.py" and e.is_file())
                           or (e.is_dir() and os.path.isfile(os.path.join(e.path, "__init__.py")))) \
        | frozenset(extra_submodules)
    clash = submodules & set(exports)
    if clash:
        raise ValueError(f"{package_name}: {sorted(clash)} name both a submodule and an exported object")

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

    return list(exports), __getattr__, __dir__
