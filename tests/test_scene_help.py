"""Scene options explain themselves: meaning, unit and range from the scene's docstring (issue 20)."""

import contextlib
import io
import re

import pytest

from wsph import cli, scenes

CLASSES = [scenes.get(name) for name in scenes.names()] + [scenes.UsdScene]
UNIT = re.compile(r"\[[^\]]+\]")  # [m], [kg/m^3], [-] for a dimensionless one, ...


def squash(text: str) -> str:
    return " ".join(text.split())


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_every_option_is_documented_with_a_unit(cls):
    docs = scenes.field_docs(cls)
    for f in scenes.fields(cls):
        assert f.name in docs, f"{cls.__name__}.{f.name} has no entry in the docstring's Attributes"
        assert UNIT.search(docs[f.name]), f"{cls.__name__}.{f.name}: no unit in brackets ([-] if dimensionless)"
        if f.default is None:  # a None default says what it means
            assert "default:" in docs[f.name], f"{cls.__name__}.{f.name}: say what the default None means"


def help_of(argv) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        cli.main(argv)
    return squash(out.getvalue())


@pytest.mark.parametrize("name", scenes.names())
def test_run_help_shows_the_docstring(name):
    cls = scenes.get(name)
    text = help_of(["run", name, "--help"])
    for f in scenes.fields(cls):
        assert squash(scenes.option_help(cls, f)) in text, (name, f.name)
        assert squash(scenes.field_docs(cls)[f.name]).rstrip(".") in text  # the docstring's words, as written


def test_scene_listing_one_scene_in_full_and_the_overview_short(capsys):
    assert cli.main(["scenes", "dam-break"]) == 0
    full = squash(capsys.readouterr().out)
    assert "--column W,H[,D]" in full and "--obstacle x0,y0[,z0]:x1,y1[,z1]" in full and "--probe NAME:x,y[,z]" in full
    assert "column width L [m], > 0" in full and "(default 3200)" in full
    assert cli.main(["scenes"]) == 0
    overview = capsys.readouterr().out
    assert "--" not in overview.replace("(--dim)", "") and overview.count("physics:") == len(scenes.names())
    assert cli.main(["scenes", "nope"]) == 2
    assert "scene must be one of" in capsys.readouterr().err
