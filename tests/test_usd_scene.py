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
    assert header == ["time [s]", "extra [Pa]", "far_wall [Pa]", "behind_block [m]"]  # the options, then the stage's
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


def stage_with_bodies(path, paddle_scale=1.0, float_attrs=None, motion="kinematic"):
    """The centimetre Z-up tank with a kinematic paddle (a 40 cm cube animated over 1 s at 24 codes/s: 50 cm
    towards the water and 20 degrees about the vertical) and a 40 cm dynamic float of density 500 kg/m^3."""
    z_up_centimetre_stage(path)
    stage = Usd.Stage.Open(str(path))
    stage.SetTimeCodesPerSecond(24.0)
    stage.SetStartTimeCode(0.0)
    stage.SetEndTimeCode(24.0)
    paddle = UsdGeom.Cube.Define(stage, "/Root/Paddle")
    paddle.GetSizeAttr().Set(40.0)
    translate, turn = paddle.AddTranslateOp(), paddle.AddRotateZOp()
    translate.Set(Gf.Vec3d(300, 50, 50), 0.0)
    translate.Set(Gf.Vec3d(250, 50, 50), 24.0)
    turn.Set(0.0, 0.0)
    turn.Set(20.0, 24.0)
    if paddle_scale != 1.0:
        scale = paddle.AddScaleOp()
        scale.Set(Gf.Vec3f(1, 1, 1), 0.0)
        scale.Set(Gf.Vec3f(paddle_scale, 1, 1), 24.0)
    paddle.GetPrim().CreateAttribute("wsph:role", Sdf.ValueTypeNames.String).Set("body")
    paddle.GetPrim().CreateAttribute("wsph:motion", Sdf.ValueTypeNames.String).Set(motion)
    float_ = UsdGeom.Cube.Define(stage, "/Root/Float")
    float_.GetSizeAttr().Set(40.0)
    float_.AddTranslateOp().Set(Gf.Vec3d(200, 50, 150))
    prim = float_.GetPrim()
    prim.CreateAttribute("wsph:role", Sdf.ValueTypeNames.String).Set("body")
    for name, value in (float_attrs or {"wsph:motion": "dynamic", "wsph:density": 500.0}).items():
        kind = Sdf.ValueTypeNames.String if isinstance(value, str) else Sdf.ValueTypeNames.Double
        prim.CreateAttribute(name, kind).Set(value)
    stage.GetRootLayer().Save()
    return path


def test_bodies_from_a_stage_follow_its_animation_and_fall(tmp_path):
    """A kinematic body follows its prim's time-sampled transform, turned into wsph's frame (Z up, cm): the stage's
    rotation about z is one about wsph's y; a dynamic body gets its mass from wsph:density; both in the CSV."""
    path = stage_with_bodies(tmp_path / "bodies.usda")
    scene = UsdScene(path=str(path))
    _, state = scene.build("cpu")
    assert state.bodies.names == ["Paddle", "Float"]
    paddle, float_ = state.bodies.bodies
    assert paddle.motion == "kinematic" and float_.motion == "dynamic"
    assert np.isclose(state.bodies.mass.numpy()[1], 500.0 * 0.4**3, rtol=1e-5)  # 32 kg
    start = state.bodies.position.numpy()[0].astype(float)
    assert np.allclose(start, [3.0, 0.5, -0.5], atol=1e-6)  # (300, 50, 50) cm -> (x, z, -y) m
    x, v, q, w = paddle.trajectory(0.5)
    half = 0.5 * np.radians(10.0)  # 10 degrees at half time (USD interpolates linearly)
    assert np.allclose(x, start + [-0.25, 0.0, 0.0], atol=1e-9)
    assert np.allclose(q, [0.0, np.sin(half), 0.0, np.cos(half)], atol=1e-9)
    assert np.allclose(v, [-0.5, 0.0, 0.0], atol=1e-6)
    assert np.allclose(w, [0.0, np.radians(20.0), 0.0], rtol=1e-4, atol=0.0)  # rotateZ is a float op
    corner = np.array([20.0, 20.0, 20.0])  # a corner of the cube in its own frame [cm]: the prim's transform ...
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath("/Root/Paddle")
    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(12.0))).T
    stage_corner = (m @ np.append(corner, 1.0))[:3] * 0.01
    expected = np.array([stage_corner[0], stage_corner[2], -stage_corner[1]])
    m0 = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(0.0))).T
    c0 = (m0 @ np.append(corner, 1.0))[:3] * 0.01
    r = np.array(Gf.Matrix3d(Gf.Rotation(Gf.Quatd(q[3], *q[:3]))).GetTranspose())  # ... and the pose agree
    assert np.allclose(r @ (np.array([c0[0], c0[2], -c0[1]]) - start) + x, expected, atol=1e-9)
    out = tmp_path / "run.usdc"
    assert cli.main(["run", str(path), "--t-end", "0.1", "--fps", "50", "--out", str(out)]) == 0
    with open(tmp_path / "run.bodies.csv") as f:
        rows = [{k.split(" [")[0]: v for k, v in r.items()} for r in csv.DictReader(f)]  # columns without units
    t = np.array([float(r["time"]) for r in rows])
    assert np.allclose([float(r["Paddle.x"]) for r in rows], 3.0 - 0.5 * t, atol=2e-6)
    assert np.allclose([float(r["Paddle.qy"]) for r in rows], np.sin(np.radians(10.0) * t), atol=2e-6)
    vy = float(rows[-1]["Float.vy"])
    assert np.isclose(vy, -9.81 * t[-1], rtol=1e-3)  # the float falls freely in the air
    result = Usd.Stage.Open(str(out))
    assert result.GetPrimAtPath("/World/bodies/Paddle").IsValid() and not validation_errors(result)


@pytest.mark.parametrize("kwargs,message", [
    ({"paddle_scale": 1.5}, "/Root/Paddle: a kinematic body's animation must be rigid; at time code 24"),
    ({"motion": "moving"}, "/Root/Paddle: wsph:motion must be one of fixed, dynamic, kinematic"),
    ({"float_attrs": {"wsph:motion": "dynamic"}}, "/Root/Float: a dynamic body needs wsph:density"),
    ({"float_attrs": {"wsph:motion": "dynamic", "wsph:mass": -1.0}}, "/Root/Float: wsph:mass must be a positive"),
])
def test_bad_bodies_in_a_stage_are_refused_in_one_line(tmp_path, capsys, kwargs, message):
    stage = stage_with_bodies(tmp_path / "bad.usda", **kwargs)
    out = tmp_path / "out"
    out.mkdir()
    assert cli.main(["run", str(stage), "--out", str(out / "x.usdc")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not list(out.iterdir())


def metre_stage(path, water=(0.25, 0.25, 0.25), water_size=(0.5, 0.5, 0.5), spacing=0.05, obstacle=None,
                body=None, up="Y", unit=1.0, start=0.0, text=None, probe_at=None):
    """A 2 x 1 x 0.5 m tank of cubes with a block of water, optionally an obstacle and a fixed body
    (``(centre, size)`` each) [m, Y up] and a probe prim ``far`` (at ``probe_at``, in stage units); with ``up="Z"``
    and ``unit`` the same scene in other axes and units; ``text`` writes that text instead (a file that is not
    valid USDA; ``"folder"``: a folder of that name); a string ``spacing`` is authored as a string."""
    if text == "folder":
        path.mkdir()
        return path
    if text is not None:
        path.write_text(text)
        return path
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, up)
    UsdGeom.SetStageMetersPerUnit(stage, unit)
    stage.SetStartTimeCode(start)
    root = UsdGeom.Xform.Define(stage, "/W")
    stage.SetDefaultPrim(root.GetPrim())

    def staged(v):  # wsph's (x, y, z) [m] in the stage's axes and units
        return (v[0] / unit, -v[2] / unit, v[1] / unit) if up == "Z" else tuple(c / unit for c in v)

    def cube(name, role, centre, size, **attrs):
        prim = UsdGeom.Cube.Define(stage, f"/W/{name}")
        prim.GetSizeAttr().Set(1.0)
        prim.AddTranslateOp().Set(Gf.Vec3d(*staged(centre)))
        prim.AddScaleOp().Set(Gf.Vec3f(*np.abs(staged(size))))
        prim.GetPrim().CreateAttribute("wsph:role", Sdf.ValueTypeNames.String).Set(role)
        for k, v in attrs.items():
            kind = Sdf.ValueTypeNames.String if isinstance(v, str) else Sdf.ValueTypeNames.Double
            prim.GetPrim().CreateAttribute(k, kind).Set(v)

    cube("Tank", "container", (1.0, 0.5, 0.25), (2.0, 1.0, 0.5))
    cube("Water", "fluid", water, water_size, **{"wsph:spacing": spacing if isinstance(spacing, str)
                                                 else spacing / unit})
    if probe_at is not None:
        probe = UsdGeom.Xform.Define(stage, "/W/far")
        probe.AddTranslateOp().Set(Gf.Vec3d(*probe_at))
        probe.GetPrim().CreateAttribute("wsph:role", Sdf.ValueTypeNames.String).Set("probe")
    if obstacle:
        cube("Block", "obstacle", *obstacle)
    if body:
        cube("Paddle", "body", *body)
    stage.GetRootLayer().Save()
    return path


@pytest.mark.parametrize("kwargs,options,message", [
    ({"water": (5.0, 0.25, 0.25)}, [], "/W/Water: the region holds no liquid inside the containers"),
    ({"body": ((5.0, 0.5, 0.25), (0.2, 0.2, 0.2))}, [], "/W/Paddle (bounds (4.9, 0.4, 0.15) .. (5.1, 0.6, 0.35) m) "
                                                         "is not inside the containers"),
    ({"obstacle": ((1.5, 0.2, 0.25), (0.3, 0.3, 0.3)), "body": ((1.55, 0.25, 0.25), (0.2, 0.2, 0.2))}, [],
     "/W/Paddle overlaps /W/Block"),
    ({"obstacle": ((1.5, 0.2, 0.25), (0.05, 0.3, 0.3))}, [], "/W/Block: spacing 0.05 m is too coarse"),
    ({"spacing": 0.6}, [], "/W/Tank: spacing 0.6 m is too coarse to resolve it"),
    ({}, ["--spacing", "0.6"], "/W/Tank: spacing 0.6 m is too coarse to resolve it"),
    ({"text": '#usda 1.0\ndef Cube "A" { custom string wsph:role = "container" double size = 1 }\n'}, [],
     "is not a valid USD stage: "),
    ({}, ["--probe", "p:3,0.5,0.25"], "probe p: (3, 0.5, 0.25) stage units is outside the tank (0, 0, 0) .. "
                                      "(2, 1, 0.5) stage units"),
    ({"up": "Z", "unit": 0.01}, ["--gauge", "g:300,-25"], "gauge g: (300, -25) stage units is outside the tank "
                                                         "(0, -50) .. (200, 0) stage units"),
    ({"up": "Z", "unit": 0.01}, ["--gauge", "g:30,-25,10"], "--gauge expects NAME:x,y in 3D"),  # Z up: x, y
    ({"up": "Z", "unit": 0.01}, ["--spacing", "0"], "--spacing must be a positive length [stage units], got 0.0"),
    ({"spacing": "abc"}, [], "/W/Water: wsph:spacing must be a positive number [stage units], got 'abc'"),
    ({"probe_at": (300.0, 5.0, 10.0), "up": "Z", "unit": 0.01}, [],
     "probe far: (300, 5, 10) stage units is outside the tank (0, -50, 0) .. (200, 0, 100) stage units"),
    ({"text": "folder"}, [], "is a folder, not a USD file"),
])
def test_geometry_and_stage_errors_are_one_line_with_the_prim(tmp_path, capsys, kwargs, options, message):
    """Every geometry and stage error of ``wsph run FILE.usda`` is one line naming the prim (or option) and what is
    wrong, exit status 2, nothing written."""
    stage = metre_stage(tmp_path / "bad.usda", **kwargs)
    out = tmp_path / "out"
    assert cli.main(["run", str(stage), *options, "--out", str(out / "x.usdc")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not out.exists()  # not even the output's folder


def test_options_are_read_in_the_stages_units_and_axes(tmp_path, capsys):
    """--spacing, --probe and --gauge in the stage's units and axes: the same scene in metres Y up and in
    centimetres Z up gives the same particles, probe readings and gauge heights; the CSV says its units."""
    readings = {}
    for up, unit, options in (("Y", 1.0, ["--spacing", "0.1", "--probe", "p:0.2,0.1,0.25", "--gauge", "g:0.3,0.25"]),
                              ("Z", 0.01, ["--spacing", "10", "--probe", "p:20,-25,10", "--gauge", "g:30,-25"])):
        stage = metre_stage(tmp_path / f"{up}.usda", up=up, unit=unit)
        out = tmp_path / f"{up}.usdc"
        assert cli.main(["run", str(stage), "--t-end", "0.02", *options, "--out", str(out)]) == 0
        assert "125 particles" in capsys.readouterr().out  # 0.5 m cube at 0.1 m, not at the stage's 0.05 m
        with open(tmp_path / f"{up}.probes.csv") as f:
            rows = list(csv.reader(f))
        assert rows[0] == ["time [s]", "p [Pa]", "g [m]"]
        readings[up] = np.array(rows[1:], dtype=float)
    assert np.allclose(readings["Y"], readings["Z"], rtol=1e-4, atol=1e-3)
    assert readings["Y"][0, 1] == pytest.approx(1000 * 9.81 * 0.4, rel=0.05)  # 0.4 m under the surface
    assert readings["Y"][0, 2] == pytest.approx(0.5, abs=0.05)  # the surface's height [m]


@pytest.mark.parametrize("start", [1.0, 1001.0])
def test_the_inputs_animation_plays_at_the_simulated_time(tmp_path, start):
    """The output's /World/input starts the input stage at its own startTimeCode: an animated body there and in
    /World/bodies are at the same place at every frame (the input at 24 time codes per second, the output at fps)."""
    path = metre_stage(tmp_path / "anim.usda", body=((1.5, 0.5, 0.25), (0.2, 0.2, 0.2)), start=start)
    stage = Usd.Stage.Open(str(path))
    stage.SetTimeCodesPerSecond(24.0)
    paddle = stage.GetPrimAtPath("/W/Paddle")
    paddle.CreateAttribute("wsph:motion", Sdf.ValueTypeNames.String).Set("kinematic")
    move = UsdGeom.Xformable(paddle).GetOrderedXformOps()[0]
    move.Set(Gf.Vec3d(1.5, 0.5, 0.25), start)
    move.Set(Gf.Vec3d(1.0, 0.5, 0.25), start + 24.0)  # 0.5 m/s towards the water
    stage.GetRootLayer().Save()
    out = tmp_path / "out.usdc"
    assert cli.main(["run", str(path), "--t-end", "0.2", "--fps", "10", "--out", str(out)]) == 0
    result = Usd.Stage.Open(str(out))
    for t in (0.0, 0.1, 0.2):
        code = t * result.GetTimeCodesPerSecond()
        shown = [UsdGeom.Xformable(result.GetPrimAtPath(p)).ComputeLocalToWorldTransform(code).ExtractTranslation()
                 for p in ("/World/input/W/Paddle", "/World/bodies/Paddle")]
        assert np.allclose(shown[0], [1.5 - 0.5 * t, 0.5, 0.25], atol=1e-9)
        assert np.allclose(shown[0], shown[1], atol=1e-6)


def test_a_usd_scenes_default_output_is_not_the_scene_and_clipping_is_said(tmp_path, capsys, monkeypatch):
    """``wsph run scene.usdc`` without --out writes scene.out.usdc beside it (not over it, not blaming an --out
    never given); a fluid prim partly outside the tank is clipped with a one-line warning saying how much."""
    monkeypatch.chdir(tmp_path)
    Usd.Stage.Open(str(metre_stage(tmp_path / "s.usda", water=(1.9, 0.25, 0.25)))).Export(str(tmp_path / "s.usdc"))
    assert cli.main(["run", "s.usdc", "--t-end", "0.01"]) == 0
    captured = capsys.readouterr()
    assert "wrote s.out.usdc" in captured.out and (tmp_path / "s.out.usdc").exists()
    assert captured.err.strip() == "wsph run: warning: /W/Water: 300 of its 1000 particles lie outside the " \
                                   "containers and are left out"
