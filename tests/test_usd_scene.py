"""Scenes authored in USD: `wsph run FILE.usda` (issue 13)."""

import csv
import re
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdValidation, Vt

from wsph import cli
from wsph.geometry import box_mesh
from wsph.scenes import UsdScene, get

SHIPPED = Path(__file__).resolve().parent.parent / "assets" / "scenes" / "dam_break_obstacle.usda"


def validation_errors(stage):
    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    return [e.GetMessage() for e in ctx.Validate(stage) if e.GetType() == UsdValidation.ValidationErrorType.Error]


def test_the_shipped_scene_runs_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "dbo.usdc"
    assert get(str(SHIPPED)) is UsdScene
    assert cli.main(["run", str(SHIPPED), "--t-end", "0.04", "--probe", "extra:3.9,0.05,0.5", "--out", str(out)]) == 0
    assert "2000 particles" in capsys.readouterr().out  # 1 x 2 x 1 m at the fluid's wsph:spacing 0.1
    stage = Usd.Stage.Open(str(out))
    assert not validation_errors(stage)
    assert stage.GetPrimAtPath("/World/input/Scene/Block").IsValid()  # the input geometry beside the fluid
    with open(tmp_path / "dbo.probes.csv") as f:
        header = next(csv.reader(f))
    assert header == ["time", "extra", "far_wall", "behind_block"]  # the options first, then the stage's
    scene = UsdScene(path=str(SHIPPED))
    _, state = scene.build("cpu")
    x = state.numpy("x")
    assert np.all(x[:, 0] < 1.0) and np.all(x[:, 1] < 2.0) and np.all(x[:, 2] < 1.0)
    inside_block = (np.abs(x[:, 0] - 2.2) < 0.2) & (x[:, 1] < 0.3) & (np.abs(x[:, 2] - 0.5) < 0.2)
    assert not inside_block.any()


def z_up_centimetre_stage(path, role_of_fluid="fluid", spacing=10.0, close_mesh=True):
    """A tank as a Mesh prim (4 x 1 x 3 m in cm, Z up) with a 1 m cube of water in a corner."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = UsdGeom.Xform.Define(stage, "/Root")
    stage.SetDefaultPrim(root.GetPrim())
    points, faces = box_mesh((0, 0, 0), (400, 100, 300))
    if not close_mesh:
        faces = faces[:-1]
    tank = UsdGeom.Mesh.Define(stage, "/Root/Tank")
    tank.GetPointsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*p) for p in points.astype(float)]))
    tank.GetFaceVertexCountsAttr().Set([3] * len(faces))
    tank.GetFaceVertexIndicesAttr().Set([int(i) for i in faces.ravel()])
    tank.GetPrim().CreateAttribute("wsph:role", Sdf.ValueTypeNames.String).Set("container")
    water = UsdGeom.Cube.Define(stage, "/Root/Water")
    water.GetSizeAttr().Set(100.0)
    water.AddTranslateOp().Set(Gf.Vec3d(50, 50, 50))
    water.GetPrim().CreateAttribute("wsph:role", Sdf.ValueTypeNames.String).Set(role_of_fluid)
    if spacing is not None:
        water.GetPrim().CreateAttribute("wsph:spacing", Sdf.ValueTypeNames.Double).Set(spacing)
    stage.GetRootLayer().Save()
    return path


def test_stage_units_and_up_axis_are_honoured(tmp_path):
    scene = UsdScene(path=str(z_up_centimetre_stage(tmp_path / "z.usda")))
    cfg, state = scene.build("cpu")
    x = state.numpy("x")
    assert state.n_active == 1000  # 1 m cube at 10 cm
    # z up becomes wsph's y up, centimetres become metres: the water's height 0..1 m is y, its width x
    assert 0.0 < x[:, 1].min() < 0.1 and 0.9 < x[:, 1].max() < 1.0 and 0.9 < x[:, 0].max() < 1.0
    assert cfg.gravity == (0.0, -9.81, 0.0)
    lo, hi = scene.probe_domain()
    assert np.allclose(lo, [0, 0, -1.0]) and np.allclose(hi, [4.0, 3.0, 0.0])  # (x, y, z) -> (x, z, -y)


@pytest.mark.parametrize("make,message", [
    (lambda p: z_up_centimetre_stage(p, role_of_fluid="water"), "wsph:role must be one of"),
    (lambda p: z_up_centimetre_stage(p, role_of_fluid="obstacle"), "exactly one prim with wsph:role = \"fluid\""),
    (lambda p: z_up_centimetre_stage(p, spacing=None), "no spacing: give --spacing"),
    (lambda p: z_up_centimetre_stage(p, close_mesh=False), "/Root/Tank: mesh is not closed"),
])
def test_bad_stages_are_refused_in_one_line(tmp_path, capsys, make, message):
    stage = make(tmp_path / "bad.usda")
    out = tmp_path / "out"
    out.mkdir()
    assert cli.main(["run", str(stage), "--out", str(out / "x.usdc")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(re.escape(message), err), err
    assert not list(out.iterdir())


def test_input_geometry_keeps_its_transforms_in_the_output(tmp_path):
    """The input's root prim keeps its own transform in the output (the simulation used the world transform)."""
    stage = Usd.Stage.Open(str(SHIPPED))
    moved = tmp_path / "moved.usda"
    layer = Sdf.Layer.CreateNew(str(moved))
    layer.TransferContent(stage.GetRootLayer())
    layer.Save()
    edited = Usd.Stage.Open(str(moved))
    UsdGeom.Xformable(edited.GetPrimAtPath("/Scene")).AddTranslateOp().Set(Gf.Vec3d(5.0, 0.0, 0.0))
    edited.GetRootLayer().Save()
    scene = UsdScene(path=str(moved), t_end=0.02)
    assert np.allclose(scene.probe_domain()[0], [5.0, 0.0, 0.0])  # the tank moved with its root
    out = tmp_path / "out.usdc"
    assert cli.main(["run", str(moved), "--t-end", "0.02", "--out", str(out)]) == 0
    result = Usd.Stage.Open(str(out))
    block = UsdGeom.Xformable(result.GetPrimAtPath("/World/input/Scene/Block"))
    where = block.ComputeLocalToWorldTransform(Usd.TimeCode.Default()).ExtractTranslation()
    assert np.allclose(list(where), [7.2, 0.15, 0.5])  # the block's (2.2, 0.15, 0.5) plus the root's (5, 0, 0)
    assert cli.main(["run", str(moved), "--out", str(moved)]) == 2  # the output would overwrite the input
