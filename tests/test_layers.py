"""The package's layering rules, read from the source with :mod:`ast` (and, for exception classes,
from the imported modules).

Layers, lowest first: the base (``rmfac/*.py``), ``rmfac/model``, ``rmfac/plot``, ``rmfac/sim``,
``rmfac/cli`` and ``rmfac.analysis`` (the repository's ``analysis/`` folder). The rules:

- a module imports only from its own layer or a lower one (every ``import`` statement counts, also
  one inside a function);
- no file imports an underscore name from another file (``from x import _y``, or ``m._y`` on a module
  ``m`` imported from the project);
- every module declares ``__all__``;
- every exception and warning class is defined in ``rmfac/errors.py`` or ``analysis/errors.py``;
- each package's ``API`` map equals its submodules' ``__all__``, and ``rmfac.__all__`` is the union of
  the maps of :mod:`rmfac.model`, :mod:`rmfac.sim` and :mod:`rmfac.errors`;
- no top-level package named ``analysis`` is installed.

The checker is tested on small sources with a known violation, and the scan has lower bounds on
what it read, so that it cannot pass on nothing.
"""
import ast
import importlib
import inspect
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAYERS = ("base", "model", "plot", "sim", "cli", "analysis")
ERROR_MODULES = ("rmfac.errors", "rmfac.analysis.errors")
ROOT_IMPORTS = ("rmfac._api", "rmfac.errors", "rmfac.model", "rmfac.sim")


def module_name(path):
    """The import name of a package file (a path relative to the repository)."""
    parts = path[:-3].split("/")
    if parts[0] == "analysis":
        parts = ["rmfac"] + parts
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer_of(module):
    """The layer of a project module name, or None for a module outside the project."""
    parts = module.split(".")
    if parts[0] != "rmfac":
        return None
    if len(parts) == 1:
        return "base"
    return parts[1] if parts[1] in LAYERS else "base"


def package_files():
    out = []
    for top in ("rmfac", "analysis"):
        for folder, dirs, files in os.walk(os.path.join(ROOT, top)):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            out += sorted(os.path.relpath(os.path.join(folder, f), ROOT) for f in files if f.endswith(".py"))
    return out


def _exported_from(package):
    """Name -> defining module, for the names a package exports through its API map."""
    api = getattr(importlib.import_module(package), "API", {})
    return {name: f"{package}.{sub}" for sub, names in api.items() for name in names.split()}


EXPORTS = {"rmfac": _exported_from("rmfac"), "rmfac.analysis": _exported_from("rmfac.analysis")}


def _absolute(module, level, me, is_package):
    if not level:
        return module
    base = me.split(".") if is_package else me.split(".")[:-1]
    base = base[:len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def violations(path, source):
    """The rule violations of one file: a list of (rule, text); also returns what it scanned."""
    me = module_name(path)
    mine = layer_of(me)
    tree = ast.parse(source)
    found, imports = [], 0
    modules_bound = set()            # local names bound to project modules
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Import):
            for a in node.names:
                if layer_of(a.name):
                    targets.append(a.name)
                    modules_bound.add((a.asname or a.name).split(".")[0])
        elif isinstance(node, ast.ImportFrom):
            mod = _absolute(node.module, node.level, me, path.endswith("__init__.py"))
            if layer_of(mod or ""):
                for a in node.names:
                    if a.name.startswith("_") and not a.name.startswith("__"):
                        found.append(("underscore", f"{path}:{node.lineno}: from {mod} import {a.name}"))
                    # `from rmfac.sim import batch` imports a module: its layer is the module's;
                    # `from rmfac import simulate` imports from the module that defines the name
                    if a.name in EXPORTS.get(mod, {}):
                        targets.append(EXPORTS[mod][a.name])
                    elif layer_of(f"{mod}.{a.name}") != layer_of(mod) or mod in EXPORTS:
                        targets.append(f"{mod}.{a.name}")
                    else:
                        targets.append(mod)
                    modules_bound.add(a.asname or a.name)
        for target in targets:
            imports += 1
            theirs = layer_of(target)
            if me == "rmfac":     # the root gathers the packages' API maps (their __init__ files), nothing else
                if target not in ROOT_IMPORTS:
                    found.append(("layer", f"{path}:{node.lineno}: the package root imports {target}"))
                continue
            if LAYERS.index(theirs) > LAYERS.index(mine):
                found.append(("layer", f"{path}:{node.lineno}: {mine} module {me} imports {target} ({theirs})"))
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")):
            root = node.value
            while isinstance(root, ast.Attribute):
                root = root.value
            if isinstance(root, ast.Name) and root.id in modules_bound and root.id != "self":
                found.append(("underscore", f"{path}:{node.lineno}: {ast.unparse(node)}"))
    has_all = any(isinstance(n, ast.Assign) and any(
        (isinstance(t, ast.Name) and t.id == "__all__")
        or (isinstance(t, ast.Tuple) and any(isinstance(e, ast.Name) and e.id == "__all__" for e in t.elts))
        for t in n.targets) for n in tree.body)
    if not has_all:
        found.append(("__all__", f"{path}: no __all__"))
    return found, imports


def test_checker_finds_each_kind_of_violation():
    src = "from rmfac.sim.batch import simulate_batch\nfrom rmfac.kernel import _private\n"
    got = {rule for rule, _ in violations("rmfac/model/example.py", src)[0]}
    assert got == {"layer", "underscore", "__all__"}
    got = violations("rmfac/plot/x.py", "import rmfac.sim.result as r\n__all__ = []\nr._allocate(1)\n")[0]
    assert [rule for rule, _ in got] == ["layer", "underscore"]
    src = "def f():\n    from rmfac.analysis.checks.gamma import gamma_checks\n__all__ = ['f']\n"
    assert [rule for rule, _ in violations("rmfac/cli/x.py", src)[0]] == ["layer"]   # a lazy import counts too
    assert violations("analysis/x.py", "from rmfac.sim import batch\nfrom rmfac import simulate\n"
                      "__all__, a = [], 1\n")[0] == []
    assert violations("rmfac/model/y.py", "from rmfac.sim import batch\n__all__ = []\n")[0][0][0] == "layer"
    assert violations("rmfac/model/z.py", "from . import gains\nfrom .attacks import FDI\n__all__ = []\n") == ([], 2)
    root = violations("rmfac/__init__.py", "from rmfac.model import API\nfrom rmfac.sim.batch import x\n__all__ = []\n")
    assert root[0] == [("layer", "rmfac/__init__.py:2: the package root imports rmfac.sim.batch")]
    # a name of the package API counts from the module that defines it
    assert violations("rmfac/model/w.py", "from rmfac import simulate\n__all__ = []\n")[0][0][0] == "layer"


def test_layers_underscores_and_all():
    files = package_files()
    problems, imports = [], 0
    for path in files:
        with open(os.path.join(ROOT, path), encoding="utf-8") as fh:
            found, n = violations(path, fh.read())
        problems += found
        imports += n
    # lower bounds: the scan cannot pass on an empty or half-read package
    assert len(files) >= 50 and imports >= 300, (len(files), imports)
    assert {layer_of(module_name(p)) for p in files} == set(LAYERS)
    assert problems == [], "\n".join(f"{rule}: {text}" for rule, text in problems)


def _project_modules():
    return [importlib.import_module(module_name(p)) for p in package_files()
            if not p.endswith("conftest.py")]


def test_exception_classes_live_in_errors_modules():
    classes = []
    for module in _project_modules():
        for obj in vars(module).values():
            if inspect.isclass(obj) and obj.__module__ == module.__name__:
                classes.append(obj)
    exceptions = [c for c in classes if issubclass(c, BaseException)]
    assert len(classes) >= 60 and len(exceptions) >= 7, (len(classes), len(exceptions))
    outside = [f"{c.__module__}.{c.__qualname__}" for c in exceptions if c.__module__ not in ERROR_MODULES]
    assert outside == []


def test_api_maps_equal_the_modules_all():
    import rmfac

    packages = [m for m in _project_modules() if hasattr(m, "__path__")]
    assert len(packages) >= 9
    checked = 0
    for pkg in packages:
        api = getattr(pkg, "API", None)
        assert isinstance(api, dict), f"{pkg.__name__} has no API map"
        for sub, names in api.items():
            module = importlib.import_module(f"{pkg.__name__}.{sub}")
            assert sorted(names.split()) == sorted(module.__all__), f"{pkg.__name__}.API[{sub!r}]"
            checked += 1
        assert sorted(pkg.__all__) == sorted(n for names in api.values() for n in names.split())
    assert checked >= 15
    union = set(rmfac.errors.__all__) | set(rmfac.model.__all__) | set(rmfac.sim.__all__)
    assert sorted(rmfac.__all__) == sorted(union)


def test_no_top_level_analysis_package_is_installed():
    # from a folder outside the repository, where only the installed distribution is visible
    code = "import importlib.util, rmfac.analysis; print(importlib.util.find_spec('analysis'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=os.path.expanduser("~"),
                         env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"}, check=True).stdout
    assert out.strip() == "None"


@pytest.mark.parametrize("name", ["rmfac.analysis", "rmfac.analysis.checks", "rmfac.analysis.attack",
                                  "rmfac.analysis.report"])
def test_analysis_is_installed_under_rmfac(name):
    module = importlib.import_module(name)
    assert os.path.commonpath([module.__file__, os.path.join(ROOT, "analysis")]) == os.path.join(ROOT, "analysis")
