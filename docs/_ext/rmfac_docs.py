"""Sphinx directives that generate parts of the rmfac docs from the code, so that they cannot drift:

- ``.. rmfac-cli::`` -- every subcommand of the ``rmfac`` command line with its usage, positional
  arguments and options (help text with the defaults, exactly as ``--help`` prints them), from the
  parser that the ``rmfac`` command builds (:func:`rmfac.cli.commands._parser`, which also registers the
  subcommands of other packages through the ``rmfac.commands`` entry points);
- ``.. rmfac-api:: PACKAGE`` -- autodoc entries for every name of ``PACKAGE.__all__``, grouped by the
  submodule that defines it;
- ``.. rmfac-gains::`` -- the gain registry :data:`rmfac.model.gains.GAINS` as a table;
- ``.. rmfac-limits::`` -- the size limits of :mod:`rmfac._checks` and :mod:`rmfac.memory` as a table, from
  their constants;
- ``:src:`dotted.name``` -- a "[source]" link to the code of a function or class (viewcode's page);
  the object must be documented somewhere in the docs (viewcode anchors only those), else the build
  warns.

At ``builder-inited`` the extension also checks that ``results.rst`` names every array of the result
file and ``scenario.rst`` every key and model the scenario loader accepts; a name that is missing is
a warning (an error in the ``-W`` build), so a new array, key or model cannot go undocumented.
"""
from __future__ import annotations

import argparse
import importlib
import inspect
import os
import re

from docutils import nodes
from docutils.parsers.rst import directives
from docutils.statemachine import StringList
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

logger = logging.getLogger(__name__)

#: argparse help is formatted at this width (not the terminal's), so the pages do not depend on it
HELP_WIDTH = 80


# ============================================================================ rmfac-cli

def build_parser():
    """The parser of the ``rmfac`` command, built as ``rmfac.cli.commands.main`` builds it."""
    from rmfac.cli import commands as cli

    return cli._parser()


def _formatter(parser):
    return parser.formatter_class(prog=parser.prog, width=HELP_WIDTH)


def _usage(parser):
    fmt = _formatter(parser)
    fmt.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups)
    return fmt.format_help().strip()


def _subparsers_action(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action
    return None


def _help_text(parser, action):
    fmt = _formatter(parser)
    if action.help is argparse.SUPPRESS:
        return None
    return " ".join(fmt._expand_help(action).split()) if action.help else ""


def _invocation(parser, action):
    fmt = _formatter(parser)
    if not action.option_strings:
        return action.metavar or action.dest
    return fmt._format_action_invocation(action)


def _para(text):
    return nodes.paragraph(text, text)


def _section(document, title, ident):
    sec = nodes.section(ids=[ident], names=[nodes.fully_normalize_name(title)])
    sec += nodes.title(title, "", nodes.literal(title, title))
    document.note_implicit_target(sec, sec)
    return sec


def _arguments(parser):
    """[(group title, [(invocation, help)])] of a parser, positionals first (as argparse orders them)."""
    out = []
    for group in parser._action_groups:
        rows = []
        for action in group._group_actions:
            if isinstance(action, argparse._SubParsersAction):
                continue
            text = _help_text(parser, action)
            if text is None:
                continue
            rows.append((_invocation(parser, action), text))
        if rows:
            title = {"positional arguments": "Positional arguments", "options": "Options",
                     "optional arguments": "Options"}.get(group.title, f"Options: {group.title}")
            out.append((title, rows))
    return out


def _argument_list(parser):
    body = []
    for title, rows in _arguments(parser):
        body.append(nodes.rubric(title, title))
        dl = nodes.definition_list()
        for inv, text in rows:
            item = nodes.definition_list_item()
            term = nodes.term()
            term += nodes.literal(inv, inv)
            item += term
            definition = nodes.definition()
            definition += _para(text)
            item += definition
            dl += item
        body.append(dl)
    return body


class CliDirective(SphinxDirective):
    """The whole ``rmfac`` command line, one section per subcommand."""

    has_content = False

    def run(self):
        parser = build_parser()
        document = self.state.document
        out = []
        top = _section(document, parser.prog, "cli-" + parser.prog)
        if parser.description:
            top += _para(parser.description)
        top += nodes.literal_block(_usage(parser), _usage(parser))
        top.extend(_argument_list(parser))
        out.append(top)
        sub = _subparsers_action(parser)
        if sub is None:
            raise self.error("rmfac-cli: the rmfac parser has no subcommands")
        helps = {a.dest: a.help for a in sub._choices_actions}
        from rmfac.cli.commands import HANDLERS

        if not HANDLERS:
            logger.warning("rmfac-cli: no subcommand is registered through the rmfac.commands entry points "
                           "(install the project, e.g. pip install -e .): the analysis commands are missing",
                           location=self.get_location())
        for name, subparser in sub.choices.items():
            sec = _section(document, f"{parser.prog} {name}", f"cli-{parser.prog}-{name}")
            if helps.get(name):
                p = nodes.paragraph()
                p += nodes.emphasis(helps[name], helps[name])
                sec += p
            if subparser.description:
                sec += _para(subparser.description)
            usage = _usage(subparser)
            sec += nodes.literal_block(usage, usage)
            sec.extend(_argument_list(subparser))
            out.append(sec)
        return out


# ============================================================================ rmfac-api

#: the order of the submodule groups on the API page (modules not listed here come after, by name)
MODULE_ORDER = (
    "rmfac.model.scenario", "rmfac.sim.engines", "rmfac.sim.batch", "rmfac.sim.result", "rmfac.model.graph",
    "rmfac.model.plants", "rmfac.model.signals", "rmfac.model.attacks.fdi", "rmfac.model.attacks.dos",
    "rmfac.sim.blocks", "rmfac.sim.network",
    "rmfac.model.gains", "rmfac.errors", "rmfac.analysis.certificates", "rmfac.analysis.checks.gamma",
    "rmfac.analysis.checks.ppjm", "rmfac.analysis.checks.observer", "rmfac.analysis.checks.gainbox",
    "rmfac.analysis.checks.regions", "rmfac.analysis.checks.dos", "rmfac.analysis.checks.graph",
    "rmfac.analysis.checks.bounds", "rmfac.analysis.sweeps", "rmfac.analysis.report.sweep",
    "rmfac.analysis.attack.budget", "rmfac.analysis.attack.search", "rmfac.analysis.attack.baselines",
)


def _home(obj):
    if inspect.ismodule(obj):
        return obj.__name__
    return getattr(obj, "__module__", None) or ""


def _first_line(module):
    doc = inspect.getdoc(module) or ""
    para = doc.strip().split("\n\n")[0]
    return " ".join(para.split())


class ApiDirective(SphinxDirective):
    """Autodoc entries for every name of ``PACKAGE.__all__``, grouped by defining submodule."""

    required_arguments = 1
    option_spec = {"heading": directives.unchanged}

    def run(self):
        pkg_name = self.arguments[0]
        pkg = importlib.import_module(pkg_name)
        char = self.options.get("heading", "~")
        groups = {}
        for name in pkg.__all__:
            obj = getattr(pkg, name)
            groups.setdefault(_home(obj), []).append((name, obj))
        order = sorted(groups, key=lambda m: (MODULE_ORDER.index(m) if m in MODULE_ORDER else len(MODULE_ORDER), m))
        lines = []
        for modname in order:
            module = importlib.import_module(modname)
            title = f"``{modname}``"
            lines += [title, char * len(title), ""]
            members = groups[modname]
            if len(members) == 1 and inspect.ismodule(members[0][1]):
                # a public submodule (rmfac.model.gains): its own docstring and its own __all__
                own = [n for n in getattr(module, "__all__", []) if not n.startswith("_")]
                lines += [f".. automodule:: {modname}"]
                lines += [f"   :members: {', '.join(own)}", "   :undoc-members:", ""] if own else [""]
                continue
            lines += [f".. py:module:: {modname}", ""]
            summary = _first_line(module)
            if summary:
                lines += [".. rst-class:: rmfac-module-summary", "", summary, ""]
            lines += [f".. currentmodule:: {pkg_name}", "", ".. autosummary::", "   :nosignatures:", ""]
            lines += [f"   {name}" for name, _ in members] + [""]
            for name, obj in members:
                if inspect.isclass(obj):
                    if issubclass(obj, BaseException):
                        lines += [f".. autoexception:: {name}", ""]
                    else:
                        lines += [f".. autoclass:: {name}", "   :members:", ""]
                else:
                    lines += [f".. autofunction:: {name}", ""]
        self.state_machine.insert_input(StringList(lines, source=f"<rmfac-api {pkg_name}>"), f"<rmfac-api {pkg_name}>")
        return []


# ============================================================================ rmfac-gains

class GainsDirective(SphinxDirective):
    """The gain registry as a table: name, Controller field, default, theorem's interval, accepted."""

    def run(self):
        from rmfac.model.gains import GAINS, interval_text

        header = ("TOML key", "Controller field", "default", "theorem's interval", "accepted", "meaning")
        rows = [(g.name, g.field, f"{g.default:g}", interval_text(g.theorem), interval_text(g.accepted), g.meaning)
                for g in GAINS.values()]
        table = nodes.table(classes=["rmfac-gains"])
        tgroup = nodes.tgroup(cols=len(header))
        table += tgroup
        for _ in header:
            tgroup += nodes.colspec(colwidth=1)
        thead = nodes.thead()
        tgroup += thead
        thead += self._row(header, literal=False)
        tbody = nodes.tbody()
        tgroup += tbody
        for r in rows:
            tbody += self._row(r, literal=True)
        return [table]

    @staticmethod
    def _row(cells, literal):
        row = nodes.row()
        for j, text in enumerate(cells):
            entry = nodes.entry()
            p = nodes.paragraph()
            p += nodes.literal(text, text) if literal and j < 2 else nodes.Text(text)
            entry += p
            row += entry
        return row


# ============================================================================ rmfac-limits

def limit_rows():
    """(what, limit, constant) of every limit of :mod:`rmfac._checks` (sizes) and :mod:`rmfac.memory`
    (memory), from their constants."""
    from types import SimpleNamespace

    from rmfac import _checks, memory

    L = SimpleNamespace(**{k: getattr(_checks, k) for k in _checks.__all__},
                        **{k: getattr(memory, k) for k in memory.__all__})

    return [
        ("steps (the file's, or --steps), and every leader starts entry", f"1 to {L.MAX_STEPS:,}",
         "MAX_STEPS"),
        ("agents of a graph (graph.agents, a generator's agents, rows x cols)", f"1 to {L.MAX_AGENTS:,}",
         "MAX_AGENTS"),
        ("size of a scenario file", f"{L.MAX_FILE_BYTES:,} bytes ({L.format_bytes(L.MAX_FILE_BYTES)})",
         "MAX_FILE_BYTES"),
        ("nesting of tables and arrays, the file's own table included", f"{L.MAX_DEPTH} levels", "MAX_DEPTH"),
        ("entries of one value given as a (nested) list: an adjacency, an edge list, leader samples, ...",
         f"{L.MAX_ELEMENTS:,}", "MAX_ELEMENTS"),
        ("an integer anywhere in the file", "-2**63 to 2**63 - 1 (64 bits)", "(TOML)"),
        ("memory a run may take (estimated before anything is allocated)",
         f"{L.MEMORY_FRACTION:.0%} of the machine's memory, or RMFAC_MEMORY_LIMIT", "MEMORY_FRACTION"),
    ]


class LimitsDirective(SphinxDirective):
    """The limits of :mod:`rmfac._checks` and :mod:`rmfac.memory` as a table (what, limit, constant)."""

    def run(self):
        header = ("What", "Limit", "Constant")
        table = nodes.table(classes=["rmfac-limits"])
        tgroup = nodes.tgroup(cols=3)
        table += tgroup
        for w in (50, 30, 20):
            tgroup += nodes.colspec(colwidth=w)
        thead = nodes.thead()
        tgroup += thead
        thead += GainsDirective._row(header, literal=False)
        tbody = nodes.tbody()
        tgroup += tbody
        for what, limit, const in limit_rows():
            row = nodes.row()
            home = "rmfac.memory" if const == "MEMORY_FRACTION" else "rmfac._checks"
            shown = const if const.startswith("(") else f"{home}.{const}"
            for j, text in enumerate((what, limit, shown)):
                entry = nodes.entry()
                p = nodes.paragraph()
                p += nodes.literal(text, text) if j == 2 and shown != const else nodes.Text(text)
                entry += p
                row += entry
            tbody += row
        return [table]


# ============================================================================ :src: role

def _resolve(dotted):
    """(module name, qualified name) of the object ``dotted`` (``rmfac.kernel.controller_lane``,
    ``rmfac.DosSchedule.flags``): the module that defines it, as viewcode names its pages."""
    parts = dotted.split(".")
    for cut in range(len(parts) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for name in parts[cut:]:
            obj = getattr(obj, name)
        obj = getattr(obj, "py_func", obj)          # a numba dispatcher: the Python function
        owner = obj
        if not (inspect.isfunction(owner) or inspect.isclass(owner)):
            raise ValueError(f"{dotted}: not a function, method or class")
        return owner.__module__, owner.__qualname__
    raise ValueError(f"{dotted}: not importable")


def src_role(name, rawtext, text, lineno, inliner, options=None, content=None):
    """``:src:`rmfac.kernel.controller_lane``` -- a "[source]" link to the highlighted source of a
    function or class (the page that sphinx.ext.viewcode writes); ``:src:`title <dotted.name>```
    sets the link text."""
    m = re.match(r"^(.*?)\s*<([^<>]+)>$", text)
    title, target = (m.group(1), m.group(2)) if m else ("[source]", text)
    try:
        modname, qualname = _resolve(target.strip())
    except (ValueError, AttributeError) as exc:
        msg = inliner.reporter.error(f"src: {exc}", line=lineno)
        return [inliner.problematic(rawtext, rawtext, msg)], [msg]
    docname = inliner.document.settings.env.docname
    uri = "../" * docname.count("/") + "_modules/" + modname.replace(".", "/") + ".html#" + qualname
    node = nodes.reference(rawtext, title, refuri=uri, classes=["viewcode-link"])
    node["rmfac_src"] = (modname, qualname, target.strip())
    return [node], []


def resolve_src_links(app, doctree, docname):
    """Check every ``:src:`` link against the source pages of viewcode: a warning (an error in the
    ``-W`` build) when the module has no source page, or when the object has no anchor on it.
    viewcode anchors only the objects that the docs describe (an ``autofunction`` or ``autoclass``
    entry, e.g. on :doc:`api`), so a link to an undocumented object would land at the top of the
    module's page; the link then points there, and the warning says which entry is missing."""
    modules = getattr(app.env, "_viewcode_modules", {})
    for node in doctree.findall(nodes.reference):
        if "rmfac_src" not in node:
            continue
        modname, qualname, target = node["rmfac_src"]
        entry = modules.get(modname)
        if not entry:
            logger.warning(f"src: no source page for {target} (module {modname})", location=node)
        elif qualname not in entry[2]:
            logger.warning(f"src: {target} has no anchor on the source page of {modname}: viewcode anchors "
                           f"only documented objects; document it (e.g. an autofunction / autoclass entry in "
                           f"api.rst)", location=node)
            node["refuri"] = node["refuri"].split("#")[0]
        del node["rmfac_src"]


def add_viewcode_anchors(app, doctree, docname):
    """Give a documented object the anchor that viewcode's "[docs]" link on the source page uses.

    viewcode links back from a module's source page to ``#REFNAME.NAME``, with REFNAME the module
    name under which the first object of that module was documented (``rmfac`` for
    ``rmfac.simulate_batch``); an object of the same module documented under its own module name
    (``rmfac.sim.batch.variant_step``) has no such anchor. The anchor is added to its signature."""
    from sphinx import addnodes

    try:
        from sphinx.ext.viewcode import _get_full_modname
    except ImportError:         # pragma: no cover - another Sphinx: check_links.py reports any gap
        return
    modules = getattr(app.env, "_viewcode_modules", {})
    for sig in doctree.findall(addnodes.desc_signature):
        modname, fullname = sig.get("module"), sig.get("fullname")
        if not modname or not fullname:
            continue
        entry = modules.get(_get_full_modname(modname, fullname))
        if not entry or entry[3] == modname or entry[2].get(fullname) != docname:
            continue
        ident = f"{entry[3]}.{fullname}"
        if ident not in sig["ids"]:
            sig["ids"].append(ident)


# ============================================================================ docstrings: plain-text |x|

_CODE_SPAN = re.compile(r"(:[\w:.+-]+:)?(``.+?``|`[^`]+`_{0,2})")


def _escape_outside_code(line):
    out, pos = [], 0
    for m in _CODE_SPAN.finditer(line):
        out.append(line[pos:m.start()].replace("|", r"\|"))
        out.append(m.group(0))
        pos = m.end()
    out.append(line[pos:].replace("|", r"\|"))
    return "".join(out)


def escape_pipes(app, what, name, obj, options, lines):
    """Escape ``|`` in docstring prose: the code's docstrings write absolute values and norms as
    plain text (``|du(k-1)|``, ``||Phi||``), which reStructuredText would read as substitution
    references. Literal blocks, doctests, directive bodies (math), inline code and math, line
    blocks and grid tables are left as they are."""
    skip_indent = None          # inside a literal block or directive body indented deeper than this
    doctest = False
    for j, line in enumerate(lines):
        stripped = line.strip()
        indent = len(line) - len(line.lstrip())
        if skip_indent is not None:
            if not stripped or indent > skip_indent:
                continue
            skip_indent = None
        if doctest:
            if stripped:
                continue
            doctest = False
            continue
        if stripped.startswith(">>>"):
            doctest = True
            continue
        if stripped.startswith(".. ") or stripped.endswith("::"):
            skip_indent = indent
            continue
        if "|" not in line or stripped.startswith("| ") or stripped.startswith("+-") or stripped.startswith("+="):
            continue
        if stripped.startswith("|") and stripped.endswith("|") and j and lines[j - 1].strip()[:1] in "+|":
            continue            # a grid table row
        lines[j] = _escape_outside_code(line)


# ============================================================================ sync checks

def _documented(path):
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    return set(re.findall(r"``([^`]+)``", text)), text


def check_results_page(app):
    from rmfac.sim.result import OBSERVER_ARRAYS, PER_STEP

    path = os.path.join(app.srcdir, "results.rst")
    names, _ = _documented(path)
    for name in ("y", "meta", "diverged_at", *PER_STEP, *OBSERVER_ARRAYS):
        if name not in names:
            logger.warning(f"results.rst does not describe the result array or entry ``{name}``", location="results")


def _scenario_names():
    """(what, name) of every key and model that the scenario loader accepts."""
    from rmfac.model import gains, graph, plants, scenario, signals
    from rmfac.model.attacks import dos, fdi, files

    out = [("top-level key", k) for k in scenario._KEYS[""]]
    out += [("[disturbance] key", k) for k in scenario._KEYS["disturbance"]]
    out += [("[controller] key", k) for k in scenario._KEYS["controller"]]
    out += [("[graph] key", k) for k in ("adjacency", "pinning", "agents", "edges", "generator")]
    for gen, params in graph._PARAMS.items():
        out.append(("graph generator", gen))
        out += [(f"graph generator {gen} key", fk) for fk, _, _ in params]
    out += [("[leader] model", m) for m in signals._TOML_MODELS]
    out += [("[leader] key", k) for k in ("starts", "values", "samples", "terms", "model")]
    for cls in signals._MODELS.values():
        out += [(f"[leader] {cls.model} key", name) for name, _, _ in cls.params]
    for model in list(plants._PLANT_KEYS) + list(plants.CATALOGUE):
        out.append(("[plant] model", model))
        out += [(f"[plant] {model} key", k) for k in plants._plant_keys(model)]
    for model, cls in fdi.FDI_MODELS.items():
        out.append(("FDI model", model))
        out += [(f"FDI {model} key", k) for k in cls.params]
    out += [("FDI key", k) for k in files.FDI_COMMON]
    for model, cls in dos.DOS_MODELS.items():
        out.append(("DoS model", model))
        out += [(f"DoS {model} key", k) for k in cls.params]
    out += [("DoS key", k) for k in files.DOS_COMMON]
    out += [("controller scheme", s) for s in __import__("rmfac.kernel").kernel.SCHEMES]
    out += [("controller gain", g) for g in gains.GAINS]
    return out


def check_scenario_page(app):
    path = os.path.join(app.srcdir, "scenario.rst")
    names, _ = _documented(path)
    quoted = {n.strip('"') for n in names}
    missing = sorted({(what, name) for what, name in _scenario_names() if name not in quoted})
    for what, name in missing:
        logger.warning(f"scenario.rst does not describe the {what} ``{name}``", location="scenario")


def _checks(app):
    if app.builder.format != "html":
        return
    check_results_page(app)
    check_scenario_page(app)


def setup(app):
    app.add_directive("rmfac-cli", CliDirective)
    app.add_directive("rmfac-api", ApiDirective)
    app.add_directive("rmfac-gains", GainsDirective)
    app.add_directive("rmfac-limits", LimitsDirective)
    app.add_role("src", src_role)
    app.connect("doctree-resolved", resolve_src_links)
    app.connect("doctree-resolved", add_viewcode_anchors)
    app.connect("builder-inited", _checks)
    app.connect("autodoc-process-docstring", escape_pipes, priority=600)   # after numpydoc
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
