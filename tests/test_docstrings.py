"""Every public name has a numpydoc docstring with Parameters, Returns and an Example that runs
(in the style of python-control's ``docstrings_test.py``).

The public names are ``rmfac.__all__`` and ``analysis.__all__`` (a module listed there, such as
``rmfac.gains``, contributes its own ``__all__``), plus the public methods (no leading ``_``) and
properties of every public class, including those it inherits from a private base class of the
project (checked once, where they are defined). For each of them, the docstring, parsed with
:mod:`numpydoc.docscrape`:

- has a "Parameters" section (or "Other Parameters") naming exactly the parameters of the
  signature (not ``self``/``cls``): every named parameter, keyword-only ones included, and no name
  that the signature does not have. ``*args``/``**kwargs`` may be omitted; when documented they are
  spelled with their stars (``**kwargs``); with ``**kwargs``, the keywords it takes may be documented
  by name. A class documents its constructor's parameters in its own docstring (or in a docstring
  of its ``__init__``). Properties need no Parameters;
- has a "Returns" (or "Yields") section when the function returns a value: its source has a
  ``return <value>`` (``return None`` does not count) or a ``yield``, found with :mod:`ast`.
  Classes and properties need none;
- has an "Examples" section with doctest lines (``>>>``), and :mod:`doctest` finds them. The
  project's pytest configuration runs the doctests of rmfac and analysis (``--doctest-modules``
  with both packages in ``testpaths``), so here the examples are only required to be collected
  from the defining module, under the object's name, exactly as pytest collects them; without
  that configuration this test runs them itself.

A method or property that overrides one of a project base class without a docstring of its own
inherits the base's (as ``help()`` and :func:`inspect.getdoc` show it): that docstring is checked
against the override's own signature and return statements, and its examples are the base's.

A failure names the object and everything its docstring lacks.
"""
from __future__ import annotations

import ast
import doctest
import functools
import importlib
import inspect
import os
import textwrap
import tomllib
import types
import warnings
from typing import NamedTuple

import numpydoc.docscrape as numpydoc_docscrape  # the test extra installs numpydoc
import pytest

PACKAGES = ("rmfac", "analysis")
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def _pytest_runs_doctests_of(package):
    """Whether plain ``pytest`` (pyproject.toml's options) collects the doctests of ``package``."""
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        opts = tomllib.load(f).get("tool", {}).get("pytest", {}).get("ini_options", {})
    addopts = opts.get("addopts", "")
    addopts = addopts.split() if isinstance(addopts, str) else list(addopts)
    testpaths = [os.path.normpath(p) for p in opts.get("testpaths", [])]
    return "--doctest-modules" in addopts and package in testpaths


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


def _problems(item):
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
        elif not _pytest_runs_doctests_of(test.name.split(".")[0]):
            runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
            out = []
            result = runner.run(test, out=out.append)
            if result.failed:
                problems.append(f"failing Examples ({result.failed} of {result.attempted} failed):\n"
                                + "".join(out))
    if problems and source is not item:
        problems[0] = f"its docstring, inherited from {source.label}: {problems[0]}"
    return problems


def test_public_names_found():
    labels = [item.label for item in OBJECTS]
    assert "rmfac.simulate" in labels and "analysis.certify" in labels
    assert "rmfac.Scenario.replace" in labels and "rmfac.Graph.n_agents" in labels
    assert len(labels) == len(set(labels))


@pytest.mark.parametrize("item", OBJECTS, ids=[item.label for item in OBJECTS])
def test_docstring(item):
    problems = _problems(item)
    assert not problems, f"{item.label} ({item.kind}): " + "; ".join(problems)
