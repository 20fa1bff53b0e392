"""Every public name has a numpydoc docstring with Parameters, Returns and an Example that runs
(in the style of python-control's ``docstrings_test.py``).

The public names are ``rmfac.__all__`` and ``rmfac.analysis.__all__`` (a module listed there, such as
``rmfac.model.gains``, contributes its own ``__all__``) and every other object that ``docs/api.rst``
documents (its ``autofunction``/``autoclass`` directives, such as those of ``rmfac.kernel``, and the
members of an ``automodule`` with ``:members:``), plus the public methods (no leading ``_``) and
properties of every public class, including those it inherits from a private base class of the
project (checked once, where they are defined). For each of them, the docstring, parsed with
:mod:`numpydoc.docscrape`:

- has a "Parameters" section (or "Other Parameters") naming exactly the parameters of the
  signature (not ``self``/``cls``): every named parameter, keyword-only ones included, and no name
  that the signature does not have. ``*args``/``**kwargs`` may be omitted from a section that
  documents other names; when documented they are spelled with their stars (``**kwargs``); with
  ``**kwargs``, the keywords it takes may be documented by name. A signature of only ``*args``
  and/or ``**kwargs`` still needs a Parameters section (what may be passed). A class documents its
  constructor's parameters in its own docstring (or in a docstring of its ``__init__``); a
  NamedTuple documents its fields there. Properties need no Parameters;
- has a "Returns" (or "Yields") section when the function returns a value: its source has a
  ``return <value>`` (``return None`` does not count) or a ``yield``, found with :mod:`ast`.
  Classes and properties need none;
- has an "Examples" section with doctest lines (``>>>``), collected by :mod:`doctest` from the
  defining module under the object's name (as pytest collects them), and they pass. A plain
  ``pytest`` run (CI) collects the doctests of rmfac and analysis (``--doctest-modules`` with both
  packages in ``testpaths``, asserted below), and this test does not run them a second time; when
  the session does not hold an object's doctest item (``pytest tests/test_docstrings.py``, ``-k``,
  a deselected doctest), this test runs its examples itself, with the module's globals.

A method or property that overrides one of a project base class without a docstring of its own
inherits the base's (as ``help()`` and :func:`inspect.getdoc` show it): that docstring is checked
against the override's own signature and return statements, and its examples are the base's.

A failure names the object and everything its docstring lacks.
"""
from __future__ import annotations

import ast
import copy
import doctest
import functools
import importlib
import inspect
import os
import re
import textwrap
import tomllib
import types
import warnings
from typing import NamedTuple

import numpydoc.docscrape as numpydoc_docscrape  # the test extra installs numpydoc
import pytest
from helpers import resolve_dotted

PACKAGES = ("rmfac", "rmfac.analysis")
TESTPATHS = ("rmfac", "analysis")   # rmfac.analysis lives in the folder analysis/
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
API_RST = os.path.join(ROOT, "docs", "api.rst")

# What docs/api.rst documents beyond the packages' __all__ (rmfac.kernel is not in rmfac.__all__): a
# check on the parser below, which would otherwise let a page it cannot read pass with nothing found.
KERNEL_API = {
    "step", "controller_step", "dos_compensate", "neighborhood_error", "matrix_norm", "initial_state",
    "form_sizes", "neighbor_lists", "Gains", "State", "StepOutput",
    "controller_lane", "hold_lane", "neighborhood_lane", "singular_extremes", "norm_lane", "Ctl", "Params",
}
# Today's counts (recount when names are added or removed): 246 objects, 120 methods, 56 functions,
# 46 classes, 24 properties (18 of the functions and classes are rmfac.kernel's). A lower bound a
# little below them, so that a discovery bug cannot pass with few or no objects, while removing a
# name or two needs no edit here.
MIN_COUNTS = {"method": 116, "function": 54, "class": 44, "property": 23}
MIN_TOTAL = 240


def _pytest_options():
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        opts = tomllib.load(f).get("tool", {}).get("pytest", {}).get("ini_options", {})
    addopts = opts.get("addopts", "")
    addopts = addopts.split() if isinstance(addopts, str) else list(addopts)
    testpaths = [os.path.normpath(p) for p in opts.get("testpaths", [])]
    return addopts, testpaths


_DIRECTIVE = re.compile(r"^\.\.\s+([\w:-]+)::\s*(\S+)\s*$")
_OPTION = re.compile(r"^\s+:([\w-]+):\s*(.*)$")


def _api_rst_directives():
    """[(directive, target, {option: value})] of the directives of docs/api.rst (others: ``.. name::``)."""
    out = []
    with open(API_RST, encoding="utf-8") as f:
        lines = f.read().splitlines()
    for k, line in enumerate(lines):
        match = _DIRECTIVE.match(line)
        if not match:
            continue
        options = {}
        for nxt in lines[k + 1:]:
            opt = _OPTION.match(nxt)
            if not opt:
                break
            options[opt.group(1)] = opt.group(2).strip()
        out.append((match.group(1), match.group(2), options))
    return out



def _api_rst_objects():
    """[(label, object)] that docs/api.rst documents besides the packages' ``__all__``; an autodoc or
    rmfac directive that this test does not know fails here instead of being skipped silently."""
    out = []
    for directive, target, options in _api_rst_directives():
        if directive == "rmfac-api":     # docs/_ext/rmfac_docs.py: the package's __all__, found below
            assert target in PACKAGES, f"docs/api.rst: rmfac-api of {target}, not one of {PACKAGES}"
        elif directive in ("autofunction", "autoclass", "autoexception"):
            out.append((target, resolve_dotted(target)))
        elif directive == "autodata":    # a constant: its ``#:`` comment is its documentation, no signature
            resolve_dotted(target)
        elif directive == "automodule":
            if "members" in options:
                module = resolve_dotted(target)
                names = [n.strip() for n in options["members"].split(",") if n.strip()] or getattr(
                    module, "__all__", [n for n in vars(module) if not n.startswith("_")])
                out += [(f"{target}.{n}", getattr(module, n)) for n in names
                        if _is_project(getattr(module, n))]
        else:
            assert not directive.startswith(("auto", "rmfac")), (
                f"docs/api.rst: the directive {directive}:: {target} is not read by this test")
    return out


def _is_project(obj):
    return (getattr(obj, "__module__", None) or "").split(".")[0] in PACKAGES


def _function_of(member):
    """The plain Python function behind a method, classmethod, staticmethod or numba dispatcher."""
    if isinstance(member, (classmethod, staticmethod)):
        member = member.__func__
    member = getattr(member, "py_func", member)  # numba
    try:
        return inspect.unwrap(member)
    except ValueError:
        return member


class Public(NamedTuple):
    label: str        # how the name is reached: rmfac.Graph.laplacian (or where a private base defines it)
    kind: str         # "function", "class", "method" or "property"
    obj: object       # for methods and properties: the attribute as stored in the class (classmethod, ...)
    owner: type       # the class defining a method or property (None for functions and classes)


def _public_objects():
    """The public names, as :class:`Public` tuples."""
    out, seen = [], set()

    def add(label, kind, obj, owner=None):
        key = id(obj)
        if key in seen:
            return
        seen.add(key)
        out.append(Public(label, kind, obj, owner))

    def add_class(label, cls):
        add(label, "class", cls)
        taken = set()  # a name is what the first class of the MRO defining it gives callers
        for klass in cls.__mro__:
            for name, member in vars(klass).items():
                if name in taken:
                    continue
                taken.add(name)
                if name.startswith("_") or not _is_project(klass):
                    continue
                where = label if klass is cls else f"{klass.__module__}.{klass.__qualname__}"
                if isinstance(member, property):
                    add(f"{where}.{name}", "property", member, klass)
                elif (isinstance(member, (classmethod, staticmethod)) or inspect.isroutine(member)
                      or hasattr(member, "py_func")):
                    add(f"{where}.{name}", "method", member, klass)

    def add_name(label, obj):
        if inspect.isclass(obj):
            add_class(label, obj)
        elif callable(obj):
            add(label, "function", obj)

    for pkg_name in PACKAGES:
        pkg = importlib.import_module(pkg_name)
        for name in pkg.__all__:
            obj = getattr(pkg, name)
            if isinstance(obj, types.ModuleType):
                for sub in getattr(obj, "__all__", [n for n in vars(obj) if not n.startswith("_")]):
                    member = getattr(obj, sub)
                    if (inspect.isclass(member) or callable(member)) and _is_project(member):
                        add_name(f"{pkg_name}.{name}.{sub}", member)
            else:
                add_name(f"{pkg_name}.{name}", obj)
    for label, obj in _api_rst_objects():
        add_name(label, obj)
    return out


OBJECTS = _public_objects()


def _parse(doc):
    """(NumpyDocString, None), or (None, what is wrong) for a docstring that numpydoc cannot parse."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unknown sections: reported below as missing ones
        try:
            return numpydoc_docscrape.NumpyDocString(doc), None
        except Exception as exc:  # numpydoc raises ValueError on a malformed section
            return None, f"a docstring that numpydoc cannot parse ({exc})"


def _signature_names(obj, kind):
    """(named parameters, variadic parameters with their stars), or None without a signature."""
    target = obj if kind == "class" else _function_of(obj)
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return None
    named, variadic = [], []
    params = list(sig.parameters.values())
    if kind == "method" and params and params[0].name in ("self", "cls") and not isinstance(
            obj, staticmethod):
        params = params[1:]
    for p in params:
        if p.kind is p.VAR_POSITIONAL:
            variadic.append(f"*{p.name}")
        elif p.kind is p.VAR_KEYWORD:
            variadic.append(f"**{p.name}")
        else:
            named.append(p.name)
    return named, variadic


def _documented_names(doc):
    names = []
    for section in ("Parameters", "Other Parameters"):
        for param in doc[section]:
            for name in param.name.split(","):
                name = name.strip()
                if name:
                    names.append(name)
    return names


class _ReturnFinder(ast.NodeVisitor):
    """Whether a function's own body (not nested functions or classes) returns a value or yields."""

    def __init__(self):
        self.returns = self.yields = False
        self.depth = 0

    def _nested(self, node):
        self.depth += 1
        if self.depth == 1:
            self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = visit_ClassDef = _nested

    def visit_Return(self, node):
        if node.value is not None and not (isinstance(node.value, ast.Constant) and node.value.value is None):
            self.returns = True

    def visit_Yield(self, node):
        self.yields = True

    visit_YieldFrom = visit_Yield


@functools.lru_cache(maxsize=None)
def _returns_value(func):
    try:
        source = textwrap.dedent(inspect.getsource(func))
    except (OSError, TypeError):
        return False
    tree = ast.parse(source)
    node = tree.body[0]
    finder = _ReturnFinder()
    finder.visit(node)
    return finder.returns or finder.yields


@functools.lru_cache(maxsize=None)
def _module_doctests(module_name):
    """name -> DocTest of the doctests that doctest collects from a module (as pytest does)."""
    module = importlib.import_module(module_name)
    return {t.name: t for t in doctest.DocTestFinder(exclude_empty=False).find(module, module_name)}


def _doctest_of(obj, kind):
    """The DocTest that doctest collects for ``obj`` from its defining module (None if none)."""
    target = obj.fget if kind == "property" else _function_of(obj) if kind == "method" else obj
    target = _function_of(target) if kind == "function" else target
    module_name = getattr(target, "__module__", None)
    qualname = getattr(target, "__qualname__", None)
    if not module_name or not qualname:
        return None
    return _module_doctests(module_name).get(f"{module_name}.{qualname}")


def _own_doc(kind, obj):
    if kind in ("class", "property"):
        doc = obj.__doc__
        if kind == "class" and doc and doc.startswith(f"{obj.__name__}("):
            return None  # the signature that dataclasses write when there is no docstring
        return doc
    return _function_of(obj).__doc__


def _docstring_source(item):
    """(docstring, the Public item whose docstring it is): a method or property without a docstring of
    its own inherits the one of the project base class it overrides (as ``help`` and ``inspect.getdoc``
    show it), and is checked with it against its own signature."""
    doc = _own_doc(item.kind, item.obj)
    if doc or item.owner is None:
        return doc, item
    name = item.label.rsplit(".", 1)[1]
    for base in item.owner.__mro__[1:]:
        if _is_project(base) and name in vars(base):
            member = vars(base)[name]
            kind = "property" if isinstance(member, property) else "method"
            doc = _own_doc(kind, member)
            if doc:
                return doc, Public(f"{base.__module__}.{base.__qualname__}.{name}", kind, member, base)
    return None, item


def _problems(item, collected=frozenset()):
    """What the docstring of ``item`` lacks; its examples run here unless ``collected`` (the names of
    the doctest items of the pytest session) holds them."""
    kind, obj = item.kind, item.obj
    raw, source = _docstring_source(item)
    doc = inspect.cleandoc(raw) if raw else ""
    if not doc.strip():
        return ["no docstring"]
    parsed, error = _parse(doc)
    if parsed is None:
        return [error]
    problems = []

    # Parameters
    if kind != "property":
        sig = _signature_names(obj, kind)
        documented = _documented_names(parsed)
        if kind == "class" and not documented and "__init__" in vars(obj) and vars(obj)["__init__"].__doc__:
            init_doc, _ = _parse(inspect.getdoc(vars(obj)["__init__"]))
            documented = _documented_names(init_doc) if init_doc is not None else []
        if sig is not None:
            named, variadic = sig
            missing = [n for n in named if n not in documented]
            extra = [n for n in documented if n not in named and n not in variadic
                     and not any(v.startswith("**") for v in variadic)]  # **kwargs takes any keyword
            if missing and not documented:
                problems.append(f"no Parameters section (the signature has {', '.join(missing)})")
            elif variadic and not named and not documented:
                problems.append(f"no Parameters section (the signature takes {', '.join(variadic)})")
            elif missing:
                problems.append(f"no Parameters entry for {', '.join(missing)}")
            if extra:
                problems.append(f"Parameters entries for {', '.join(extra)}, which the signature does not have")

    # Returns / Yields
    if kind in ("function", "method") and not (parsed["Returns"] or parsed["Yields"]):
        if _returns_value(_function_of(obj)):
            problems.append("no Returns section (it returns a value)")

    # Examples
    examples = "\n".join(parsed["Examples"])
    if ">>>" not in examples:
        problems.append("no Examples section with >>> lines")
    else:
        test = _doctest_of(source.obj, source.kind)
        if test is None or not test.examples:
            problems.append("Examples that doctest does not collect from its module")
        elif test.name not in collected:
            failure = _run_examples(test)
            if failure:
                problems.append(failure)
    if problems and source is not item:
        problems[0] = f"its docstring, inherited from {source.label}: {problems[0]}"
    return problems


_RAN = {}   # doctest name -> failure report (or None): an inherited docstring's examples run once


def _run_examples(test):
    """None, or the doctest report of the examples of ``test`` that fail (run as pytest runs them: the
    module's globals, pytest's default option flag ELLIPSIS)."""
    if test.name not in _RAN:
        test = copy.copy(test)
        test.globs = dict(test.globs)    # the runner clears the globals it was given
        runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
        out = []
        result = runner.run(test, out=out.append)
        _RAN[test.name] = (f"failing Examples ({result.failed} of {result.attempted} failed):\n" + "".join(out)
                           if result.failed else None)
    return _RAN[test.name]


@pytest.fixture(scope="session")
def collected_doctests(request):
    """The names of the doctest items that this pytest session runs (``--doctest-modules``)."""
    return frozenset(item.dtest.name for item in request.session.items
                     if isinstance(getattr(item, "dtest", None), doctest.DocTest))


def test_public_names_found():
    labels = [item.label for item in OBJECTS]
    assert "rmfac.simulate" in labels and "rmfac.analysis.certify" in labels
    assert "rmfac.Scenario.replace" in labels and "rmfac.Graph.n_agents" in labels
    assert "rmfac.kernel.controller_lane" in labels and "rmfac.kernel.Gains" in labels
    assert len(labels) == len(set(labels))
    counts = {kind: sum(item.kind == kind for item in OBJECTS) for kind in MIN_COUNTS}
    assert len(OBJECTS) >= MIN_TOTAL and all(counts[k] >= n for k, n in MIN_COUNTS.items()), (
        f"{len(OBJECTS)} objects {counts}, expected at least {MIN_TOTAL} {MIN_COUNTS}")


def test_api_rst_objects_checked():
    """Every object that docs/api.rst documents is checked, and the page's kernel section is read."""
    documented = _api_rst_objects()
    kernel = {label.rsplit(".", 1)[1] for label, _ in documented if label.startswith("rmfac.kernel.")}
    assert kernel == KERNEL_API
    checked = {id(item.obj) for item in OBJECTS}
    assert [label for label, obj in documented if id(obj) not in checked] == []
    directives = {d for d, _, _ in _api_rst_directives()}
    assert {"rmfac-api", "autofunction", "autoclass"} <= directives


def test_pytest_runs_the_doctests():
    """A plain ``pytest`` (CI) runs the examples of both packages, so this test need not run them again."""
    addopts, testpaths = _pytest_options()
    assert "--doctest-modules" in addopts
    assert set(TESTPATHS) <= set(testpaths)


@pytest.mark.parametrize("item", OBJECTS, ids=[item.label for item in OBJECTS])
def test_docstring(item, collected_doctests):
    problems = _problems(item, collected_doctests)
    assert not problems, f"{item.label} ({item.kind}): " + "; ".join(problems)
