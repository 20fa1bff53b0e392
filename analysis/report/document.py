"""The pages of a report: a document (a list of blocks) rendered to HTML and Markdown with jinja2, and
the report folder written atomically.

A document is a list of blocks, tuples whose first item is the kind:

- ``("h", text)``: a section heading; ``("p", text)``: a paragraph;
- ``("warn", text)``: a warning, shown boxed at the top of its section;
- ``("list", entries)``; ``("pre", text)``: preformatted text (wrapped in the HTML page);
- ``("img", file, caption)``: a figure beside the page, shown at the page's full width;
- ``("table", head, rows)``.

:func:`_render_html` and :func:`_render_md` render the same document with the templates
``analysis/report/templates/page.html.j2`` (autoescaped, inline CSS from ``page.css``, no network fetches)
and ``page.md.j2``. Both the sweep report (:mod:`rmfac.analysis.report.sweep`) and the attack report
(:mod:`rmfac.analysis.report.attack`) use them.

>>> page = _render_html("a < b", [("h", "Summary"), ("warn", "on the edge"), ("pre", "x & y")])
>>> "<title>a &lt; b</title>" in page, '<p class="warning">' in page, "<pre>x &amp; y</pre>" in page
(True, True, True)
>>> print(_render_md("T", [("p", "one"), ("table", ["a", "b|c"], [[1, 2]])]))
# T
<BLANKLINE>
one
<BLANKLINE>
| a | b\\|c |
|---|---|
| 1 | 2 |
<BLANKLINE>
"""
from __future__ import annotations

import functools
import json
import math

# the fields of each kind of block, after the kind
_FIELDS = {"h": ("text",), "p": ("text",), "warn": ("text",), "list": ("entries",), "pre": ("text",),
           "img": ("src", "caption"), "table": ("head", "rows")}


def _fmt(v):
    if isinstance(v, str):
        return v
    if v is None:
        return "-"
    v = float(v)
    if math.isnan(v):
        return "-"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if v == int(v) and abs(v) < 1e9:
        return str(int(v))
    return f"{v:.4g}"


def _yes(v):
    return "yes" if v == 1 else ("no" if v == 0 else "-")


def _toml(d, prefix=""):
    """A TOML rendering of a TOML-shaped dict (for display)."""
    lines, tables = [], []
    for k, v in d.items():
        if v is None:
            continue
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(e, dict) for e in v):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {json.dumps(v)}")
    for k, v in tables:
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            sub = _toml(v, name + ".")
            lines += ["", f"[{name}]"] + sub
        else:
            for e in v:
                lines += ["", f"[[{name}]]"] + _toml(e, name + ".")
    return lines


def _md_cell(s):
    return str(s).replace("|", "\\|").replace("\n", " ")


@functools.cache
def _env():
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("rmfac.analysis.report", "templates"),
                             autoescape=jinja2.select_autoescape(("html.j2",), default_for_string=False),
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                             undefined=jinja2.StrictUndefined)
    env.filters["md_cell"] = _md_cell
    return env


def _render(template, title, blocks):
    docs = []
    for b in blocks:
        if b[0] not in _FIELDS:
            raise ValueError(f"block: unknown kind {b[0]!r} (expected one of {', '.join(_FIELDS)})")
        docs.append({"kind": b[0], **dict(zip(_FIELDS[b[0]], b[1:]))})
    return _env().get_template(template).render(title=title, blocks=docs).rstrip("\n") + "\n"


def _render_md(title, blocks):
    """The document as Markdown (``page.md.j2``)."""
    return _render("page.md.j2", title, blocks)


def _render_html(title, blocks):
    """The document as one HTML page (``page.html.j2``; inline CSS, links to the figures beside it)."""
    return _render("page.html.j2", title, blocks)

