"""The documentation runs as written: every page (README.md and docs/**/*.md) has its Python blocks run, its USD
stages parsed and run, its ``wsph`` command lines run (at 0.02 s of simulated time) and its relative links and
pictures found; no page keeps a run's date or the history of the work (that is CHANGELOG.md's)."""

import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

from wsph import cli

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"
PAGES = [README, *sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.relative_to(DOCS).parts)]
COMMAND_FENCES = ("sh", "console", "bash", "shell")


def name(page: Path) -> str:
    return page.relative_to(ROOT).as_posix()


def fenced(text: str, language: str) -> list[str]:
    """The bodies of the ```language fenced blocks of a Markdown page."""
    return re.findall(rf"^```{language}\n(.*?)^```", text, re.S | re.M)


def without_fences(text: str) -> str:
    return re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)


def python_blocks() -> list[tuple[str, int, str]]:
    return [(name(page), k, block) for page in PAGES for k, block in enumerate(fenced(page.read_text(), "python"))]


# What each example shows, checked after it ran: the page it is on and a string that only its block holds.
def _check_readme(ns, tmp_path):
    stage = Usd.Stage.Open(str(tmp_path / "dam.usdc"))
    assert len(UsdGeom.Points(stage.GetPrimAtPath("/World/fluid")).GetPointsAttr().GetTimeSamples()) == 10
    assert ns["front"] > 0.7  # the column 0.5 m wide has collapsed towards the rock


def _check_tour(ns, tmp_path):
    assert ns["scene"].score(ns["state"], ns["solver"].time)["l1_density"] < 0.003


def _check_liquid(ns, tmp_path):
    assert ns["x"][:, 0].max() > 0.9  # the water has run out from the column over the floor
    assert ns["depth"] < 0.5  # and stays inside the flume, outside the block, to within half a spacing


def _check_probes(ns, tmp_path):
    wall, level = ns["probes"].rows[-1]
    assert abs(wall - 1000.0 * 9.81 * 0.5) < 0.03 * 1000.0 * 9.81 and abs(level - 1.0) < 0.025


def _check_bodies(ns, tmp_path):
    solver = ns["solver"]
    b = solver.bodies
    assert b.names == ["box"] and solver.time == 0.5
    assert b.position.numpy()[0][1] < 0.52  # released 2 cm above the water, it fell into it
    assert b.force.numpy()[0][1] > 0.0  # and the water holds it up


def _check_gas(ns, tmp_path):
    v, v0 = ns["v"], ns["velocities"][:, 0]
    assert np.corrcoef(v, v0)[0, 1] > 0.99 and abs(np.abs(v).max() / 1e-2 - 1) < 0.05  # the wave is back


def _check_stage_writer(ns, tmp_path):
    stage = Usd.Stage.Open(str(tmp_path / "dam.usdc"))
    ids = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid")).GetIdsAttr()
    assert len(ids.GetTimeSamples()) == 26 and list(ids.Get(25.0)) == sorted(ids.Get(25.0))
    assert len(ns["x"]) == ns["state"].n_active


CHECKS = {
    ("README.md", "wsph.StageWriter(solver"): _check_readme,
    ("docs/getting-started.md", "ShockTube(particles=1000)"): _check_tour,
    ("docs/guide/liquid.md", "geometry.Polygon("): _check_liquid,
    ("docs/guide/probes.md", "Probes(state"): _check_probes,
    ("docs/guide/bodies.md", 'Body("box"'): _check_bodies,
    ("docs/guide/gas.md", "ideal_gas(gamma)"): _check_gas,
    ("docs/guide/usd-output.md", "in_id_order"): _check_stage_writer,
}


def test_every_check_finds_its_one_block():
    blocks = python_blocks()
    for page, marker in CHECKS:
        assert len([b for p, _, b in blocks if p == page and marker in b]) == 1, (page, marker)


@pytest.mark.parametrize("page,index,block", python_blocks(), ids=[f"{p}[{k}]" for p, k, _ in python_blocks()])
def test_python_block_runs(page, index, block, tmp_path, monkeypatch):
    """Each Python block runs as written, in a fresh folder (the examples write their USD there), and shows what
    its page says (CHECKS)."""
    monkeypatch.chdir(tmp_path)
    namespace = {}
    exec(compile(block, f"{page}, python block {index}", "exec"), namespace)  # noqa: S102 - the project's own docs
    for (check_page, marker), check in CHECKS.items():
        if check_page == page and marker in block:
            check(namespace, tmp_path)


def command_lines() -> list[tuple[str, str]]:
    """Every ``wsph ...`` command of the pages' command blocks (indented blocks, and ```sh fenced blocks), the parts
    after ``&&`` of the set-up lines too, less the synopsis lines that hold placeholders (``[SCENE]``,
    ``FILE.usdc``, ``...``)."""
    lines = []
    for page in PAGES:
        text = page.read_text()
        candidates = [line for line in without_fences(text).splitlines()
                      if line.startswith("    ") and not line.startswith("     ")]
        candidates += [line for fence in COMMAND_FENCES for block in fenced(text, fence) for line in block.splitlines()]
        for line in candidates:
            for part in line.strip().split("&&"):
                command = part.split("#")[0].strip()
                placeholder = re.search(r"\[|\b[A-Z]{2,}\b|\.\.\.", command)
                if command.startswith("wsph ") and not placeholder:
                    lines.append((name(page), command))
    return lines


def test_pages_show_command_lines():
    lines = [line for _, line in command_lines()]
    assert ("README.md", "wsph run") in command_lines()
    assert any(line.startswith("wsph run assets/scenes/") for line in lines)


@pytest.mark.parametrize("page,line", command_lines(), ids=[f"{p}: {c}" for p, c in command_lines()])
def test_command_lines_run_as_written(page, line, tmp_path, monkeypatch, capsys):
    """Each command line runs as written (``wsph run`` at 0.02 s of simulated time), from a fresh folder holding
    the project's assets: ``--out run/...`` makes its folder."""
    (tmp_path / "assets").symlink_to(ROOT / "assets")
    monkeypatch.chdir(tmp_path)
    argv = shlex.split(line)[1:]
    small = ["--t-end", "0.02"] if argv[0] == "run" else []
    assert cli.main(argv + small) == 0, capsys.readouterr().err


def usda_blocks() -> list[tuple[str, int, str]]:
    return [(name(page), k, block) for page in PAGES for k, block in enumerate(fenced(page.read_text(), "usda"))]


def test_pages_show_a_usda_stage():
    assert usda_blocks()


@pytest.mark.parametrize("page,index,text", usda_blocks(), ids=[f"{p}[{k}]" for p, k, _ in usda_blocks()])
def test_usda_blocks_are_valid_stages_that_run(page, index, text, tmp_path, capsys):
    """Every ``usda`` block is a complete, valid USDA layer (parsed by pxr) and runs as a scene."""
    layer = Sdf.Layer.CreateAnonymous(".usda")
    assert layer.ImportFromString(text), f"{page}: usda block {index} does not parse"
    path = tmp_path / "block.usda"
    path.write_text(text)
    assert cli.main(["run", str(path), "--t-end", "0.02", "--out", str(tmp_path / "block.usdc")]) == 0
    assert "wrote" in capsys.readouterr().out


# A run's date or the history of the work: CHANGELOG.md holds what changed, the pages what is.
HISTORY = [
    r"\b20\d\d-\d\d-\d\d\b",  # a date
    r"\bsessions?\b",
    r"\bissues? \d+",
    r"(?<![-\w])rounds? \d+\b|\bearlier rounds?\b|\bprevious rounds?\b",  # not the scripts' --rounds 10
    r"\bbefore this\b|\bfrom before\b|\bbefore both\b|\bbefore session\b",
    r"\bearlier (?:that|the same) day\b|\bthe same day\b|\bon the day\b|\btoday\b|\byesterday\b",
    r"\bthe commit before\b|\bprevious commit\b|\bthe run before\b|\bthe rows before\b",
    r"\bre-?measured\b|\bmeasured again\b|\bre-?run with\b|\bran again\b|\brun again on its own\b",
    r"\bthe default then\b|\bwas the default\b|\bkept as it was measured\b|\bwent in\b",
    r"\bearlier runs?\b|\bfirst runs\b",
]


def history_in(text: str) -> list[str]:
    return [m.group(0) for pattern in HISTORY for m in re.finditer(pattern, text, re.I)]


@pytest.mark.parametrize("text", [
    "three runs on 2026-12-16", "before session 17 the lift read", "Issue 17's targets are met",
    "with the full lists, earlier that day", "Today, with the half lists", "(the cylinder's first runs started",
    "the table is from before both", "re-run with the wall lists", "x1.63 in earlier runs",
    "the commit before", "on the day the wall lists went in", "Wendland C4 (the default then)",
])
def test_history_words_are_found(text):
    assert history_in(text)


@pytest.mark.parametrize("text", [
    "a benchmark you can rerun", "refused before any particle is built", "before `solver.step(dt)` write the pose",
    "keeping the frames written before it", "the issue tracker", "the first bad particle", "an earlier revision",
    "draws every chart again", "5 rounds of 10 steps", "`--rounds 10`",
])
def test_history_words_spare_plain_text(text):
    assert not history_in(text)


@pytest.mark.parametrize("page", PAGES, ids=name)
def test_pages_keep_no_run_history(page):
    assert not history_in(page.read_text()), f"{name(page)}: {history_in(page.read_text())}"


@pytest.mark.parametrize("page", PAGES, ids=name)
def test_relative_links_and_pictures_exist(page):
    """Every relative link and picture of a page points to a file that exists (on GitHub as in the built site)."""
    targets = re.findall(r"!?\[[^\]]*\]\(([^)\s]+)\)", without_fences(page.read_text()))
    for target in targets:
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        path = (page.parent / target.split("#")[0]).resolve()
        assert path.exists(), f"{name(page)}: {target}"
