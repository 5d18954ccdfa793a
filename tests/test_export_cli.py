"""The command line's ParaView and surface options: ``wsph export FILE --vtk DIR``, ``wsph run --vtk DIR`` and
``wsph run --surface``, each refused in one line before anything is written where it cannot be done."""

import xml.etree.ElementTree as ElementTree

import meshio
import numpy as np
from pxr import Usd, UsdGeom

from wsph.cli import main


def test_run_with_vtk_writes_the_collection_and_export_rewrites_it(tmp_path, capsys):
    out, folder = tmp_path / "dam.usdc", tmp_path / "vtk"
    assert main(["run", "dam-break", "--particles", "200", "--t-end", "0.04", "--out", str(out), "--vtk",
                 str(folder)]) == 0
    assert f"wrote {folder / 'dam.pvd'}: 6 VTK files for ParaView" in capsys.readouterr().out
    sets = ElementTree.parse(folder / "dam.pvd").getroot().find("Collection")
    assert [float(d.get("timestep")) for d in sets if d.get("name") == "fluid"] == [0.0, 0.02, 0.04]
    stage = Usd.Stage.Open(str(out))
    fluid = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid"))
    last = meshio.read(folder / "dam_fluid_000002.vtu")
    np.testing.assert_array_equal(last.points, np.array(fluid.GetPointsAttr().Get(2.0)))
    again = tmp_path / "again"
    assert main(["export", str(out), "--vtk", str(again)]) == 0
    assert sorted(p.name for p in again.iterdir()) == sorted(p.name for p in folder.iterdir())


def test_export_and_vtk_refusals_in_one_line(tmp_path, capsys):
    a_file = tmp_path / "a.txt"
    a_file.write_text("x")
    cases = [(["export", str(tmp_path / "none.usdc"), "--vtk", str(tmp_path / "v")], "FILE: no file at"),
             (["export", str(a_file), "--vtk", str(tmp_path / "v")], "FILE"),
             (["run", "dam-break", "--vtk", str(a_file / "sub"), "--out", str(tmp_path / "r" / "x.usdc")],
              "--vtk .* cannot be a folder"),
             (["run", "dam-break", "--surface", "--out", str(tmp_path / "r" / "x.usdc")],
              "--surface: a surface mesh needs a 3-D scene")]
    import re

    for argv, message in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and re.search(message, err), err
    assert not (tmp_path / "r").exists() and not (tmp_path / "v").exists()


def test_a_restart_with_another_surface_setting_is_refused(tmp_path, capsys):
    out = tmp_path / "d.usdc"
    assert main(["run", "dam-break", "--dim", "3", "--particles", "300", "--t-end", "0.02", "--fps", "100",
                 "--checkpoint-every", "0.01", "--out", str(out)]) == 0
    import pytest

    from wsph.checkpoint import CheckpointError
    from wsph.scenes import DamBreak
    from wsph.simulation import run_scene

    with pytest.raises(CheckpointError, match="surface"):
        run_scene(DamBreak(dim=3, particles=300, t_end=0.02), "dam-break", out=str(out), fps=100,
                  restart=str(tmp_path / "d.checkpoint.npz"), surface=True)
