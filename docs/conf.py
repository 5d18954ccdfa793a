"""Sphinx configuration of wsph's documentation: Markdown pages (MyST), the API reference from the docstrings
(autodoc, napoleon for their Google style), the furo theme.

Build: ``pip install -e ".[docs]" && sphinx-build -W -b html docs docs/_build/html``.
"""

import sys
from pathlib import Path

import warp as wp

import wsph

sys.path.insert(0, str(Path(__file__).parent / "_ext"))
wp.config.log_level = wp.LOG_WARNING  # autodoc imports wsph: no Warp banner in the build's output

project = "wsph"
author = "the wsph authors"
copyright = "the wsph authors; Apache-2.0"
release = wsph.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "csv_figures",  # docs/_ext/csv_figures.py: tables of figures read from the shipped CSVs
]

source_suffix = {".md": "markdown"}
exclude_patterns = ["_build"]
nitpicky = False  # type names in the docstrings are prose (``wp.array``, ``(n,) float32``), not targets
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "description"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True

html_theme = "furo"
html_title = f"wsph {release}"
html_static_path = ["_static"]
html_css_files = ["tables.css"]
