"""Sphinx configuration of wsph's documentation: Markdown pages (MyST), the API reference from the docstrings
(autodoc, napoleon for their Google style), the furo theme.

Build: ``pip install -e ".[docs]" && sphinx-build -W -b html docs docs/_build/html``.
"""

import re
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


# Docstring quirks, mended as the docstrings are read (wsph's docstrings are written for people reading the
# source; these four habits of theirs are not valid reStructuredText):
#
# 1. ``Attributes (and the liquid's, :class:`...`):`` (the liquid scenes): a section header with words in it,
#    which napoleon does not recognise; it becomes a sentence and a plain ``Attributes:`` header.
# 2. ````wp.array``s``: an inline literal followed by a letter; an escaped space ends the literal.
# 3. ``|r_ab|``, ``|curl v|``: absolute values, which reStructuredText reads as substitutions; escaped.
# 4. A paragraph followed by an indented block without ``::`` (a displayed formula or a code example): the block
#    becomes a literal block, as it reads in the source.
_SECTION = re.compile(r"^(\s*)Attributes \((and [^)]*?(?:\([^)]*\)[^)]*?)*)\):\s*$")
_BARS = re.compile(r"(?<![\\\w|])\|(?=\S)([^|`\n]*?\S)\|(?![\w|])")
_HEADER = re.compile(r"^[A-Z][A-Za-z ]*:$")  # a napoleon section header (Args:, Returns:, Example:, ...)


def _mend_inline(line: str) -> str:
    """Outside inline literals, escape ``|...|``; after one, an escaped space before a letter."""
    parts = line.split("``")
    for k in range(0, len(parts), 2):  # even parts lie outside ``...``
        parts[k] = _BARS.sub(r"\\|\1\\|", parts[k])
        if k > 0 and len(parts) % 2 == 1 and re.match(r"[A-Za-z0-9]", parts[k]):
            parts[k] = "\\ " + parts[k]
    return "``".join(parts)


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _starts_literal(line: str, out: list[str]) -> bool:
    """``line`` opens an indented block after a blank line below a plain paragraph at a lower indentation (not
    a list item, a directive, a field, a section header or a paragraph already ending in ``::``)."""
    if not line.strip() or not out or out[-1].strip():
        return False
    before = next((p for p in reversed(out) if p.strip()), None)
    return (before is not None and _indent(line) > _indent(before) and not before.rstrip().endswith("::")
            and not _HEADER.match(before.strip()) and not re.match(r"\s*([*+-]|\d+\.)\s", before)
            and not before.lstrip().startswith(("..", ":")))


def _mend(lines: list[str]) -> list[str]:
    out: list[str] = []
    literal = None  # inside a literal block: the indentation of the paragraph that opened it
    for line in lines:
        if literal is not None and line.strip() and _indent(line) <= literal:
            literal = None
        if literal is None and _starts_literal(line, out):
            before = next(p for p in reversed(out) if p.strip())
            out[-1:] = ["", " " * _indent(before) + "::", ""]
            literal = _indent(before)
        if literal is not None:  # literal text stays as written
            out.append(line)
            continue
        section = _SECTION.match(line)
        if section:
            words = section.group(2)
            out += [f"{section.group(1)}{words[0].upper()}{words[1:]}.", "", f"{section.group(1)}Attributes:"]
            continue
        out.append(_mend_inline(line))
        if line.rstrip().endswith("::"):
            literal = _indent(line)
    return out


def _mend_docstring(app, what, name, obj, options, lines):
    lines[:] = _mend(lines)


def setup(app):
    app.connect("autodoc-process-docstring", _mend_docstring, priority=100)  # before napoleon (500)
