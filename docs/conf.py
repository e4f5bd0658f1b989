"""Sphinx configuration: the user docs (Markdown, via MyST) and the API reference generated from
the numpydoc docstrings. Build: ``sphinx-build -W -b html docs docs/_build/html``."""

from importlib.metadata import version as _version

project = "mtepp"
author = "mtepp developers"
release = _version("mtepp")
extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
]
autosummary_generate = True
autosummary_imported_members = False
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "img/*.md"]
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_mock_imports = ["casadi", "pyrvo", "qpsolvers", "dask", "distributed"]
html_theme = "furo"
html_title = "mtepp"
suppress_warnings = [
    "myst.xref_missing",  # the Markdown pages link to files of the repository, not to pages
    "ref.python",  # a short name in a type (``n_features``) that several classes define
]
autodoc_default_options = {"ignore-module-all": True}  # each object where it is defined
