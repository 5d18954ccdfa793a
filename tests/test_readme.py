"""The README's Python tour runs as written."""

import re
import shlex
from pathlib import Path

import pytest
from pxr import Sdf

from wsph import cli

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_tour_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert blocks
    namespace = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # noqa: S102 - the project's own documentation
    assert namespace["scene"].score(namespace["state"], namespace["solver"].time)["l1_density"] < 0.003


def test_readme_liquid_problem_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert len(blocks) >= 2
    namespace = {}
    exec(compile(blocks[1], "README.md", "exec"), namespace)  # noqa: S102 - the project's own documentation
    wall, level = namespace["probes"].rows[-1]
    assert abs(wall - 1000.0 * 9.81 * 0.5) < 0.03 * 1000.0 * 9.81 and abs(level - 1.0) < 0.025


def test_readme_bodies_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert len(blocks) >= 3
    namespace = {}
    exec(compile(blocks[2], "README.md", "exec"), namespace)  # noqa: S102 - the project's own documentation
    solver = namespace["solver"]
    b = solver.bodies
    assert b.names == ["box"] and solver.time == 0.5
    assert b.position.numpy()[0][1] < 0.52  # released 2 cm above the water, it fell into it
    assert b.force.numpy()[0][1] > 0.0  # and the water holds it up


def _command_lines() -> list[str]:
    """Every ``wsph ...`` command the README shows in its indented command blocks (the parts after ``&&`` of
    the set-up lines too), less the synopsis lines that hold placeholders (``[SCENE]``, ``FILE.usdc``)."""
    lines = []
    for line in README.read_text().splitlines():
        if not line.startswith("    ") or line.startswith("     "):
            continue
        for part in line.strip().split("&&"):
            command = part.split("#")[0].strip()
            placeholder = re.search(r"\[|\b[A-Z]{2,}\b|\.\.\.", command)
            if command.startswith("wsph ") and not placeholder:
                lines.append(command)
    return lines


def test_readme_shows_command_lines():
    lines = _command_lines()
    assert "wsph run" in lines and any(line.startswith("wsph run assets/scenes/") for line in lines)


@pytest.mark.parametrize("line", _command_lines())
def test_readme_command_lines_run_as_written(line, tmp_path, monkeypatch, capsys):
    """Each command line runs as written (at 0.02 s of simulated time), from a fresh folder holding the project's
    assets: ``--out run/...`` makes its folder."""
    (tmp_path / "assets").symlink_to(README.parent / "assets")
    monkeypatch.chdir(tmp_path)
    argv = shlex.split(line)[1:]
    small = ["--t-end", "0.02"] if argv[0] == "run" else []
    assert cli.main(argv + small) == 0, capsys.readouterr().err


def test_readme_usda_blocks_are_valid_stages_that_run(tmp_path, capsys):
    """Every ``usda`` block is a complete, valid USDA layer (parsed by pxr) and runs as a scene."""
    blocks = re.findall(r"```usda\n(.*?)```", README.read_text(), re.S)
    assert blocks
    for k, text in enumerate(blocks):
        layer = Sdf.Layer.CreateAnonymous(".usda")
        assert layer.ImportFromString(text), f"usda block {k} does not parse"
        path = tmp_path / f"block{k}.usda"
        path.write_text(text)
        assert cli.main(["run", str(path), "--t-end", "0.02", "--out", str(tmp_path / f"block{k}.usdc")]) == 0
        assert "wrote" in capsys.readouterr().out


def test_readme_stage_writer_example_runs(tmp_path, monkeypatch):
    """The USD output section's own loop writes 26 frames in id order."""
    from pxr import Usd, UsdGeom

    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert len(blocks) >= 4
    monkeypatch.chdir(tmp_path)
    namespace = {}
    exec(compile(blocks[3], "README.md", "exec"), namespace)  # noqa: S102 - the project's own documentation
    stage = Usd.Stage.Open(str(tmp_path / "dam.usdc"))
    ids = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid")).GetIdsAttr()
    assert len(ids.GetTimeSamples()) == 26 and list(ids.Get(25.0)) == sorted(ids.Get(25.0))
    assert len(namespace["x"]) == namespace["state"].n_active
