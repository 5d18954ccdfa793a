"""The README's Python tour runs as written."""

import re
from pathlib import Path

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
