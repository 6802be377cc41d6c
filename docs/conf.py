"""Sphinx configuration of quadsym's documentation: the guide pages (Markdown, MyST) and the
API reference built from the numpydoc docstrings.

Build (what ``tests/test_docs.py`` runs, warnings as errors)::

    sphinx-build -W -b html docs /tmp/quadsym-docs
"""
import quadsym

project = "quadsym"
author = "the quadsym project"
release = version = quadsym.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]

# MyST: anchors for the section headings (links such as performance.md#campaigns), GitHub tables.
myst_heading_anchors = 3

# autodoc + numpydoc: every public member (documented or not) in source order, no autosummary
# stubs; numpydoc renders the Parameters / Returns sections.
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": True}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_static_path = []
