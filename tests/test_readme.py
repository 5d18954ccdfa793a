"""README.md is the front page: short, the two set-up commands CI runs, and a link to every page of the docs.

What its blocks show is checked with the docs pages' in ``tests/test_docs.py`` (its Python block, its command
lines, its links and pictures, no run history)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
SET_UP = 'pip install . && wsph run'
TESTS = 'pip install -e ".[test]" && pytest'


def test_readme_is_a_front_page():
    assert len(README.read_text().splitlines()) < 200


def test_readme_gives_the_two_set_up_commands():
    lines = README.read_text().splitlines()
    assert f"    {SET_UP}" in lines and f"    {TESTS}" in lines
    assert "Install and run the tests:" in lines


def test_ci_runs_the_readmes_test_command():
    """.ci/run builds the docs (warnings as errors), then installs and tests as README.md's "Install and run the
    tests" says, last, so that the test summary ends the log."""
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    k = ci.index('# README.md, "Run the tests":')
    assert ci[k + 1] == TESTS and k + 2 == len(ci)
    assert 'pip install -e ".[docs]" && sphinx-build -q -W -b html docs docs/_build/html' in ci[:k]
    assert "set -euo pipefail" in ci


def test_readme_links_every_docs_page_and_the_changelog():
    text = README.read_text()
    linked = {Path(t.split("#")[0]) for t in re.findall(r"\]\(([^)\s]+)\)", text)}
    pages = {p.relative_to(ROOT) for p in (ROOT / "docs").rglob("*.md") if "_build" not in p.parts}
    assert pages - {Path("docs/index.md")} <= linked, pages - linked
    assert Path("CHANGELOG.md") in linked and re.search(r"!\[[^\]]+\]\(assets/[^)]+\.png\)", text)
