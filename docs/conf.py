"""Sphinx configuration of the rmfac documentation.

Build (warnings are errors), then check that no page links outside the site::

    sphinx-build -W --keep-going -b html docs docs/_build/html
    python docs/check_links.py docs/_build/html

The site is self-contained: no intersphinx, MathJax served from the build folder
(``sphinx-mathjax-offline``), no theme links to outside pages. The gallery runs
``examples/*.py`` with sphinx-gallery (see ``_ext/rmfac_gallery.py``); the command
line page is generated from the ``rmfac`` argument parser and the API page from
``rmfac.__all__`` and ``rmfac.analysis.__all__`` (``_ext/rmfac_docs.py``), so that all three
follow the code without editing.
"""
import os
import sys

DOCS = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(DOCS)
sys.path.insert(0, os.path.join(DOCS, "_ext"))
sys.path.insert(0, ROOT)

import rmfac_gallery  # noqa: E402

import rmfac  # noqa: E402

project = "rmfac"
author = "the rmfac developers"
copyright = "the rmfac developers"
version = release = rmfac.__version__
language = "en"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",     # MathJax 3 copied into _static: no CDN
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "rmfac_docs",
]

root_doc = "index"
exclude_patterns = ["_build"]
pygments_style = "sphinx"

# Every cross-reference must resolve: a reference to an object that the docs do not describe is a
# warning (an error in the -W build). The docstrings name other projects' objects (NumPy,
# python-control, the standard library) as ``literal`` text, not as references, because there is
# no intersphinx inventory offline; so nothing needs to be ignored.
nitpicky = True
nitpick_ignore = []
keep_warnings = False

# ---------------------------------------------------------------- autodoc, numpydoc
autodoc_member_order = "bysource"
autodoc_typehints = "none"      # the numpydoc sections give the types
autosummary_generate = False    # no stub files: api.rst documents every name itself
add_module_names = False
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks = set()
numpydoc_xref_param_type = False
numpydoc_use_plots = False

# ---------------------------------------------------------------- HTML
html_theme = "alabaster"
html_theme_options = {
    "show_powered_by": False,
    "page_width": "1180px",
    "sidebar_width": "230px",
    "body_max_width": "none",
    "description": "attack-resilient model-free adaptive control for multi-agent systems",
}
html_title = f"rmfac {release}"
html_static_path = ["_static"]
html_css_files = ["rmfac.css"]
html_show_sphinx = False
html_show_sourcelink = False
html_copy_source = False
html_last_updated_fmt = None
html_permalinks = True
html_sidebars = {"**": ["about.html", "navigation.html", "searchbox.html"]}

# ---------------------------------------------------------------- gallery (examples/*.py, executed)
sphinx_gallery_conf = rmfac_gallery.gallery_conf(DOCS, ROOT)
