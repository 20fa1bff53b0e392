"""The pages of a report: a document (a list of blocks) rendered to HTML and Markdown with jinja2, and
the report folder written atomically.

A document is a list of blocks, tuples whose first item is the kind:

- ``("h", text)``: a section heading; ``("p", text)``: a paragraph;
- ``("warn", text)``: a warning, shown boxed at the top of its section;
- ``("list", entries)``; ``("pre", text)``: preformatted text (wrapped in the HTML page);
- ``("img", file, caption)``: a figure beside the page, shown at the page's full width;
- ``("table", head, rows)``.

:func:`render_html` and :func:`render_md` render the same document with the templates
``analysis/report/templates/page.html.j2`` (autoescaped, inline CSS from ``page.css``, no network fetches)
and ``page.md.j2``. Both the sweep report (:mod:`rmfac.analysis.report.sweep`) and the attack report
(:mod:`rmfac.analysis.report.attack`) use them.

>>> page = render_html("a < b", [("h", "Summary"), ("warn", "on the edge"), ("pre", "x & y")])
>>> "<title>a &lt; b</title>" in page, '<p class="warning">' in page, "<pre>x &amp; y</pre>" in page
(True, True, True)
>>> print(render_md("T", [("p", "one"), ("table", ["a", "b|c"], [[1, 2]])]))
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
import math

__all__ = ["render_html", "render_md", "fmt", "yes"]

# the fields of each kind of block, after the kind
_FIELDS = {"h": ("text",), "p": ("text",), "warn": ("text",), "list": ("entries",), "pre": ("text",),
           "img": ("src", "caption"), "table": ("head", "rows")}


def fmt(v):
    """A number as the pages show it: integers without a decimal point, else 4 significant digits.

    Parameters
    ----------
    v : str, number or None
        A string is returned as it is; None and NaN are ``"-"``.

    Returns
    -------
    str

    Examples
    --------
    >>> fmt(3.0), fmt(0.123456), fmt(float("-inf")), fmt(None), fmt("x")
    ('3', '0.1235', '-inf', '-', 'x')
    """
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


def yes(v):
    """A flag column's value in words: 1 is ``"yes"``, 0 is ``"no"``, anything else ``"-"``.

    Parameters
    ----------
    v : number or None

    Returns
    -------
    str

    Examples
    --------
    >>> yes(1), yes(0.0), yes(float("nan"))
    ('yes', 'no', '-')
    """
    return "yes" if v == 1 else ("no" if v == 0 else "-")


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


def render_md(title, blocks):
    """The document as Markdown (``page.md.j2``).

    Parameters
    ----------
    title : str
        The page's title (its first heading).
    blocks : list of tuple
        The document (the kinds of block are listed in the module's docstring).

    Returns
    -------
    str
        The Markdown text (ends with one newline).

    Raises
    ------
    ValueError
        A block of an unknown kind.

    Examples
    --------
    >>> print(render_md("T", [("h", "Part"), ("list", ["a", "b"])]), end="")
    # T
    <BLANKLINE>
    ## Part
    <BLANKLINE>
    - a
    - b
    """
    return _render("page.md.j2", title, blocks)


def render_html(title, blocks):
    """The document as one HTML page (``page.html.j2``; inline CSS, links to the figures beside it).

    Parameters
    ----------
    title : str
        The page's title.
    blocks : list of tuple
        The document (the kinds of block are listed in the module's docstring).

    Returns
    -------
    str
        The HTML text (autoescaped; ends with one newline).

    Raises
    ------
    ValueError
        A block of an unknown kind.

    Examples
    --------
    >>> "<h2>Part</h2>" in render_html("T", [("h", "Part")])
    True
    """
    return _render("page.html.j2", title, blocks)

