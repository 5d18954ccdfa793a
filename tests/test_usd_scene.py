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
from wsph.usd import UsdWriter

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
        rows = np.array(list(csv.reader(f)), dtype=float)
    assert header == ["time [s]", "extra [Pa]", "far_wall [Pa]", "behind_block [m]"]  # the options, then the stage's
    assert np.allclose(rows[:, 0], [0.0, 0.02, 0.04]) and not rows[:, 1:].any()  # the water 1.8 m from them all
    scene = UsdScene(path=str(SHIPPED))
    _, state = scene.build("cpu")
    x = state.numpy("x")
    assert np.all(x[:, 0] < 1.0) and np.all(x[:, 1] < 2.0) and np.all(x[:, 2] < 1.0)
    inside_block = (np.abs(x[:, 0] - 2.2) < 0.2) & (x[:, 1] < 0.3) & (np.abs(x[:, 2] - 0.5) < 0.2)
    assert not inside_block.any()


def read_columns(path):
    """A CSV's columns by name without their units (``time``, ``front``, ``Block.fx``, ...), as float arrays."""
    with open(path) as f:
        rows = list(csv.reader(f))
    names = [c.split(" [")[0] for c in rows[0]]
    return dict(zip(names, np.array(rows[1:], dtype=float).T, strict=True))


def fluid_frames(path):
    """The output's fluid positions and velocities at each frame: (times [s], [x], [v])."""
    stage = Usd.Stage.Open(str(path))
    fluid = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid"))
    codes = fluid.GetPointsAttr().GetTimeSamples()
    return (np.array(codes) / stage.GetTimeCodesPerSecond(),
            [np.array(fluid.GetPointsAttr().Get(c), dtype=float) for c in codes],
            [np.array(fluid.GetVelocitiesAttr().Get(c), dtype=float) for c in codes])


@pytest.mark.slow
def test_the_shipped_scenes_surge_reaches_its_block_and_probes(tmp_path):
    """The shipped scene at its own spacing (2000 particles) run to 0.5 s, past the surge's arrival at the block,
    the block a fixed body (the same wall, its load measured): a probe reads a pressure exactly while fluid lies
    within its kernel's reach, so the stage's far-wall probe, its gauge behind the block and a ceiling probe read 0
    while dry; a probe on the block's upstream face gets wet when Martin & Moyce's front gets within reach, reads a
    pressure of the order of rho g H there, amid fluid moving downstream at the front's speed; the block's load is
    exactly 0 until fluid lies within reach of it and then points downstream, of the order of rho g H times its
    upstream face, with no sideways part (the scene is symmetric about z = 0.5 m). 10 to 20 s on two cores."""
    from wsph.kernels import get as kernel
    from wsph.scenes.dam_break import martin_moyce

    scene_file = tmp_path / "dbo.usda"
    layer = Sdf.Layer.CreateNew(str(scene_file))
    layer.TransferContent(Sdf.Layer.FindOrOpen(str(SHIPPED)))  # its metadata too: metres, Y up
    layer.Save()
    stage = Usd.Stage.Open(str(scene_file))
    stage.GetPrimAtPath("/Scene/Block").GetAttribute("wsph:role").Set("body")  # wsph:motion "fixed" by default
    stage.GetRootLayer().Save()
    out = tmp_path / "dbo.usdc"
    points = {"front": (1.99, 0.1, 0.5), "ceiling": (3.5, 2.9, 0.5), "far_wall": (4.0, 0.1, 0.5)}
    extra = [a for name in ("front", "ceiling") for a in ("--probe", f"{name}:{','.join(map(str, points[name]))}")]
    assert cli.main(["run", str(scene_file), "--t-end", "0.5", "--fps", "40", *extra, "--out", str(out)]) == 0
    cfg, _ = UsdScene(path=str(scene_file)).build("cpu")
    dx, rho, g, height = 0.1, 1000.0, 9.81, 2.0  # the stage's spacing [m], the water's density, gravity, its height
    reach = kernel(cfg.kernel).support * cfg.h_factor * dx  # 0.3 m
    readings = read_columns(tmp_path / "dbo.probes.csv")
    loads = read_columns(tmp_path / "dbo.bodies.csv")
    times, x, v = fluid_frames(out)
    assert np.allclose(readings["time"], times) and np.allclose(loads["time"], times) and len(times) == 21

    for name, point in points.items():
        nearest = np.array([np.linalg.norm(f - point, axis=1).min() for f in x]) / reach
        wet = readings[name] != 0.0
        # wet exactly while fluid is within reach: measured dry frames at >= 1.11 reach, wet ones at <= 0.74
        assert np.all(nearest[wet] < 1.0) and np.all(nearest[~wet] > 0.95), (name, nearest, readings[name])
    assert not readings["ceiling"].any() and not readings["far_wall"].any()  # never wet before 0.5 s
    line = np.array([np.hypot(f[:, 0] - 2.8, f[:, 2] - 0.5).min() for f in x])  # the gauge's vertical line
    assert line[0] > reach and not readings["behind_block"][line > reach].any()

    # the surge at the block: a probe 1 cm before its upstream face, 0.1 m up, wet from the frame fluid nears it
    wet = np.flatnonzero(readings["front"] != 0.0)
    first = wet[0]
    assert np.array_equal(wet, np.arange(first, len(times)))  # wet from then on
    # Martin & Moyce's front (x from the back wall, column width L = 1 m) reaches the lowest fluid layer's points
    # within reach of the probe, x = 1.99 - sqrt(reach^2 - (0.1 - dx/2)^2) = 1.69 m, at t = 0.32 s (T = 1.43);
    # measured wet from the frame at 0.325 s (+1%; 5% in T is the experiment's uncertainty, 0.025 s a frame)
    arrival = 1.99 - np.sqrt(reach**2 - (0.1 - 0.5 * dx) ** 2)
    t_expected = np.mean([np.interp(arrival, s[:, 1], s[:, 0]) for s in martin_moyce().values()]) / np.sqrt(2 * g)
    assert times[first] == pytest.approx(t_expected, rel=0.1), (times[first], t_expected)
    # the fluid within reach at arrival moves downstream at the front's speed over the frame before: measured
    # 4.6 and 4.8 m/s (-3%; the front 1.07 sqrt(g H))
    near = np.linalg.norm(x[first] - points["front"], axis=1) < reach
    front_speed = (x[first][:, 0].max() - x[first - 1][:, 0].max()) / (times[first] - times[first - 1])
    assert 0.4 * np.sqrt(g * height) < front_speed < 2.0 * np.sqrt(g * height)  # 2 sqrt(g H) at most (Ritter)
    assert v[first][near, 0].mean() == pytest.approx(front_speed, rel=0.3), (v[first][near], front_speed)
    # the impact's mean pressure: measured 1.15 rho g H (its frames swing 0.04 .. 2.46 rho g H)
    assert 0.5 < readings["front"][wet].mean() / (rho * g * height) < 2.5, readings["front"]

    # the block's load: exactly nil while no fluid is within reach of it, then downstream
    lo, hi = np.array([2.0, 0.0, 0.3]), np.array([2.4, 0.3, 0.7])
    gap = np.array([np.linalg.norm(np.maximum(np.maximum(lo - f, f - hi), 0.0), axis=1).min() for f in x])
    dry = gap > reach
    assert dry[:first].all() and not dry[-1]  # measured: the block within reach from 0.325 s, as the probe
    for part in ("fx", "fy", "fz"):
        assert not loads[f"Block.{part}"][dry].any()
    fx, fz = loads["Block.fx"][~dry].mean(), loads["Block.fz"][~dry].mean()
    face = 0.4 * 0.3  # the block's upstream face [m^2]
    assert 0.1 < fx / (rho * g * height * face) < 1.0, loads["Block.fx"]  # measured 0.39 (915 N)
    assert abs(fz) < 0.02 * fx, loads["Block.fz"]  # measured 1e-4 fx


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


def to_wsph(point):
    """A point of the Z-up centimetre stages in wsph's frame [m, y up]: (x, y, z) -> (x, z, -y) / 100."""
    p = np.asarray(point, dtype=float)
    return 0.01 * np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


STILL_TANK_START = 100.0  # the still tank's start time code (24 codes per second)
STILL_TANK_MEASURES = {"deep": ("probe", (40, 15, 10)), "shallow": ("probe", (120, 35, 20)),
                       "dry": ("probe", (150, 40, 90)), "level": ("gauge", (100, 10, 0))}  # [cm]


def z_up_still_tank(path):
    """A still tank in centimetres, Z up, its start time code 100: a Mesh tank 160 x 50 x 100 (x, y, z) holding
    water 30 deep across it (a Cube of size 10 scaled (16, 5, 3): 32 x 10 x 6 particles at its wsph:spacing 5),
    above it four obstacles, a Cube ``Beam`` turned (rotateXYZ (25, 0, 35) degrees) and scaled (3, 1.6, 2) to
    30 x 16 x 20 (its translation time-sampled: in the water at code 0, up at z = 70 from code 100), a Sphere
    ``Ball`` of radius 8 scaled by 1.5, a Cylinder ``Pipe`` (radius 8, height 30) along y turned 40 degrees about
    z and a Capsule ``Rod`` (radius 8, height 20) along z, and the Xform probes and gauge of ``STILL_TANK_MEASURES``
    (the probes 20, 10 and -60 below the surface)."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(24.0)
    stage.SetStartTimeCode(STILL_TANK_START)
    stage.SetEndTimeCode(STILL_TANK_START + 48.0)
    root = UsdGeom.Xform.Define(stage, "/Root")
    stage.SetDefaultPrim(root.GetPrim())

    def role(gprim, name):
        gprim.GetPrim().CreateAttribute("wsph:role", Sdf.ValueTypeNames.String).Set(name)
        return gprim

    points, faces = box_mesh((0, 0, 0), (160, 50, 100))
    tank = role(UsdGeom.Mesh.Define(stage, "/Root/Tank"), "container")
    tank.GetPointsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*p) for p in points.astype(float)]))
    tank.GetFaceVertexCountsAttr().Set([3] * len(faces))
    tank.GetFaceVertexIndicesAttr().Set([int(i) for i in faces.ravel()])
    water = role(UsdGeom.Cube.Define(stage, "/Root/Water"), "fluid")
    water.GetSizeAttr().Set(10.0)
    water.AddTranslateOp().Set(Gf.Vec3d(80, 25, 15))
    water.AddScaleOp().Set(Gf.Vec3f(16, 5, 3))
    water.GetPrim().CreateAttribute("wsph:spacing", Sdf.ValueTypeNames.Double).Set(5.0)
    beam = role(UsdGeom.Cube.Define(stage, "/Root/Beam"), "obstacle")
    beam.GetSizeAttr().Set(10.0)
    move = beam.AddTranslateOp()
    move.Set(Gf.Vec3d(30, 25, 20), 0.0)
    move.Set(Gf.Vec3d(30, 25, 70), STILL_TANK_START)
    beam.AddRotateXYZOp().Set(Gf.Vec3f(25, 0, 35))
    beam.AddScaleOp().Set(Gf.Vec3f(3, 1.6, 2))
    ball = role(UsdGeom.Sphere.Define(stage, "/Root/Ball"), "obstacle")
    ball.GetRadiusAttr().Set(8.0)
    ball.AddTranslateOp().Set(Gf.Vec3d(72.5, 27.5, 72.5))
    ball.AddScaleOp().Set(Gf.Vec3f(1.5, 1.5, 1.5))
    pipe = role(UsdGeom.Cylinder.Define(stage, "/Root/Pipe"), "obstacle")
    pipe.GetRadiusAttr().Set(8.0)
    pipe.GetHeightAttr().Set(30.0)
    pipe.GetAxisAttr().Set(UsdGeom.Tokens.y)
    pipe.AddTranslateOp().Set(Gf.Vec3d(110, 25, 70))
    pipe.AddRotateZOp().Set(40.0)
    rod = role(UsdGeom.Capsule.Define(stage, "/Root/Rod"), "obstacle")
    rod.GetRadiusAttr().Set(8.0)
    rod.GetHeightAttr().Set(20.0)  # the spine between the caps' centres
    rod.GetAxisAttr().Set(UsdGeom.Tokens.z)
    rod.AddTranslateOp().Set(Gf.Vec3d(147.5, 27.5, 65))
    for name, (kind, at) in STILL_TANK_MEASURES.items():
        role(UsdGeom.Xform.Define(stage, f"/Root/{name}"), kind).AddTranslateOp().Set(Gf.Vec3d(*at))
    stage.GetRootLayer().Save()
    return path


def still_tank_obstacle_distances(stage, points):
    """The signed distances [m] of points (wsph's frame) to each obstacle prim of :func:`z_up_still_tank` as the
    prim stands at the start time code (in its own frame, from the stage's transform), and how far [m] each point
    lies short of the prim's surface in each direction of the prim's own axes (a Cube's six faces, a Sphere's six
    axis directions, a Cylinder's and a Capsule's two ends and its side): ``{name: (distance, gaps)}``."""
    staged = np.stack([points[:, 0], -points[:, 2], points[:, 1]], axis=1) / 0.01
    out = {}
    for name in ("Beam", "Ball", "Pipe", "Rod"):
        prim = stage.GetPrimAtPath(f"/Root/{name}")
        m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(STILL_TANK_START))).T
        local = (np.c_[staged, np.ones(len(staged))] @ np.linalg.inv(m).T)[:, :3]
        scale = np.linalg.norm(m[:3, :3], axis=0)
        if name == "Beam":
            q = (np.abs(local) - 5.0) * scale * 0.01  # beyond each pair of faces [m]
            d = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
            faces = [(5.0 - s * local[:, k]) * scale[k] * 0.01 for k in range(3) for s in (1, -1)]
            out[name] = (d, faces)
            continue
        axis = {"Ball": None, "Pipe": 1, "Rod": 2}[name]
        radius, half = {"Ball": (8.0, 0.0), "Pipe": (8.0, 15.0), "Rod": (8.0, 10.0)}[name]
        if axis is None:
            d = (np.linalg.norm(local, axis=1) - radius) * scale[0] * 0.01
            out[name] = (d, [(radius - s * local[:, k]) * scale[0] * 0.01 for k in range(3) for s in (1, -1)])
            continue
        along = local[:, axis]
        across = np.linalg.norm(np.delete(local, axis, axis=1), axis=1)
        if name == "Pipe":
            q = np.stack([across - radius, np.abs(along) - half], axis=1) * 0.01
            d = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
            ends = half
        else:
            d = (np.hypot(across, np.abs(along) - np.clip(np.abs(along), 0.0, half)) - radius) * 0.01
            ends = half + radius
        out[name] = (d, [(ends - along) * 0.01, (ends + along) * 0.01, (radius - across) * 0.01])
    return out


def test_stage_units_and_up_axis_are_honoured(tmp_path):
    """A Z-up centimetre stage read at its start time code, in wsph's frame (metres, y up: (x, y, z) ->
    (x, z, -y) / 100): the non-cubic water's particles fill its turned box, gravity is -y, the tank's bounds and
    the probe and gauge prims are where the stage puts them, and each obstacle's wall particles lie inside its
    prim as the stage turns and scales it (the Cube turned about two axes and scaled unevenly, the uniformly scaled
    Sphere, the Cylinder and Capsule along their axis attributes), reach each of its faces (within a spacing) and
    fill its volume; the time-sampled Cube stands where it is at the start, not at code 0."""
    path = z_up_still_tank(tmp_path / "z.usda")
    scene = UsdScene(path=str(path))
    cfg, state = scene.build("cpu")
    dx = 0.05
    assert cfg.gravity == (0.0, -9.81, 0.0)
    assert state.n_active == 32 * 10 * 6
    x = state.numpy("x", active_only=False).astype(float)
    corners = to_wsph(np.array([[0, 0, 0], [160, 50, 30]]))  # the water's box in the stage
    assert np.allclose(x[: state.n_active].min(axis=0), corners.min(axis=0) + 0.5 * dx, atol=1e-6)
    assert np.allclose(x[: state.n_active].max(axis=0), corners.max(axis=0) - 0.5 * dx, atol=1e-6)
    lo, hi = scene.probe_domain()
    assert np.allclose(lo, [0.0, 0.0, -0.5]) and np.allclose(hi, [1.6, 1.0, 0.0])
    assert np.allclose(np.array(scene.stage_domain()), [[0, 0, 0], [160, 50, 100]])
    for (kind, name, coords), (staged_kind, staged_name, staged), (want_name, (want_kind, at)) in zip(
            scene.measures(), scene.stage_measures(), STILL_TANK_MEASURES.items(), strict=True):
        assert (kind, name) == (staged_kind, staged_name) == (want_kind, want_name)
        across = [0, 1, 2] if kind == "probe" else [0, 2]  # a gauge: its horizontal (x, z) in wsph, (x, y) staged
        assert np.allclose(coords, to_wsph(at)[across], atol=1e-12)
        assert np.allclose(staged, np.array(at)[[0, 1, 2] if kind == "probe" else [0, 1]], atol=1e-9)

    walls = x[state.n_active:]
    solid = walls[np.all((walls > lo) & (walls < hi), axis=1)]  # the tank's walls lie outside it
    shapes = still_tank_obstacle_distances(Usd.Stage.Open(str(path)), solid)
    distance = np.stack([d for d, _ in shapes.values()], axis=1)
    # every one inside a prim: measured the outermost 0.015 spacings inside (a prim read at code 0, or turned or
    # scaled otherwise, leaves particles outside)
    assert distance.min(axis=1).max() < 0.1 * dx, distance.min(axis=1).max() / dx
    owner = distance.argmin(axis=1)
    volumes = {"Beam": 30 * 16 * 20, "Ball": 4 / 3 * np.pi * 12**3, "Pipe": np.pi * 8**2 * 30,
               "Rod": np.pi * 8**2 * 20 + 4 / 3 * np.pi * 8**3}  # [cm^3]
    for k, (name, (_, gaps)) in enumerate(shapes.items()):
        mine = owner == k
        # the wall fills the prim (its layers span the kernel's reach): measured 0.98 .. 1.14
        assert mine.sum() * 5.0**3 / volumes[name] == pytest.approx(1.0, abs=0.2), (name, mine.sum())
        for side, gap in enumerate(gaps):
            # a particle within a spacing of each face: measured 0.015 .. 0.4 spacings
            assert gap[mine].min() < dx, (name, side, gap[mine].min() / dx)


def test_a_z_up_centimetre_stage_runs_and_shows_in_its_own_frame(tmp_path):
    """The still Z-up centimetre tank run for 0.1 s from its start time code 100: its probe prims read rho g depth
    at their depths below the 30 cm surface and 0 above it, its gauge prim the surface's 0.3 m; the output's time
    samples start at 0 (the simulated time from the stage's start); the output's ``/World/input`` turns a stage
    point (x, y, z) [cm] into (x, z, -y) / 100 [m], and through it the input's prims show, at output time 0, where
    they stand at the input's start: the time-sampled Cube as wsph read it, the probe prims at the output's
    ``/World/probes`` points (the gauge's drawn at the surface it reads)."""
    path = z_up_still_tank(tmp_path / "z.usda")
    out = tmp_path / "z.usdc"
    assert cli.main(["run", str(path), "--t-end", "0.1", "--fps", "20", "--out", str(out)]) == 0
    readings = read_columns(tmp_path / "z.probes.csv")
    assert np.allclose(readings["time"], [0.0, 0.05, 0.1])
    rho_g = 1000.0 * 9.81
    # measured +0.0 .. +0.7% (deep, 20 cm down), +0.0 .. +1.0% (shallow, 10 cm down)
    assert np.allclose(readings["deep"], rho_g * 0.2, rtol=0.03), readings["deep"]
    assert np.allclose(readings["shallow"], rho_g * 0.1, rtol=0.03), readings["shallow"]
    assert not readings["dry"].any()  # 60 cm above the water
    assert np.allclose(readings["level"], 0.3, rtol=0.01), readings["level"]  # measured -0.02 .. +0.16%

    result = Usd.Stage.Open(str(out))
    codes = UsdGeom.Points(result.GetPrimAtPath("/World/fluid")).GetPointsAttr().GetTimeSamples()
    assert np.allclose(np.array(codes) / result.GetTimeCodesPerSecond(), [0.0, 0.05, 0.1])
    frame = np.array(UsdGeom.Xformable(result.GetPrimAtPath("/World/input")).GetLocalTransformation()).T
    point = np.array([12.0, 34.0, 56.0])  # [cm] in the stage
    assert np.allclose((frame @ np.append(point, 1.0))[:3], to_wsph(point), atol=1e-12)  # (0.12, 0.56, -0.34) m
    stage = Usd.Stage.Open(str(path))

    def world(s, prim, code):
        return np.array(UsdGeom.Xformable(s.GetPrimAtPath(prim)).ComputeLocalToWorldTransform(code)).T

    corner = np.array([5.0, 5.0, 5.0, 1.0])  # a corner of the Beam in its own frame (size 10)
    shown = world(result, "/World/input/Root/Beam", Usd.TimeCode(0.0)) @ corner
    assert np.allclose(shown[:3], to_wsph((world(stage, "/Root/Beam", STILL_TANK_START) @ corner)[:3]), atol=1e-9)
    assert not np.allclose(shown[:3], to_wsph((world(stage, "/Root/Beam", 0.0) @ corner)[:3]), atol=0.1)  # 0.5 m
    probes = result.GetPrimAtPath("/World/probes")
    names = list(probes.GetAttribute("wsph:names").Get())
    drawn = np.array(UsdGeom.Points(probes).GetPointsAttr().Get(0.0), dtype=float)
    for name in ("deep", "shallow", "dry"):
        shown = world(result, f"/World/input/Root/{name}", Usd.TimeCode(0.0))[:3, 3]
        assert np.allclose(shown, to_wsph(STILL_TANK_MEASURES[name][1]), atol=1e-9)
        assert np.allclose(drawn[names.index(name)], shown, atol=1e-6)
    level = to_wsph(STILL_TANK_MEASURES["level"][1]) + [0.0, readings["level"][0], 0.0]  # drawn at its surface
    assert np.allclose(drawn[names.index("level")], level, atol=1e-6)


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
    ({"spacing": "abc"}, [], "/W/Water.wsph:spacing must be a number, got str 'abc'"),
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


def edited_stage(edit, text=None, name="bad.usda"):
    """A case of :func:`test_bad_input_is_refused_naming_the_prim_or_argument`: :func:`metre_stage` (``text``: that
    text instead) with ``edit(stage)`` applied, read as a :class:`UsdScene`."""
    def make(tmp_path):
        path = metre_stage(tmp_path / name, text=text)
        if edit is not None:
            stage = Usd.Stage.Open(str(path))
            edit(stage)
            stage.GetRootLayer().Save()
        UsdScene(path=str(path))
    return make


def with_prim(kind, name, role="obstacle", **attrs):
    """An edit adding a prim ``/W/<name>`` of type ``kind`` ("" typeless) with that role and attributes."""
    def edit(stage):
        prim = stage.DefinePrim(f"/W/{name}", kind)
        prim.CreateAttribute("wsph:role", Sdf.ValueTypeNames.String).Set(role)
        for attr, value in attrs.items():
            prim.GetAttribute(attr).Set(value)
    return edit


def set_size(prim, size):
    return lambda stage: UsdGeom.Cube(stage.GetPrimAtPath(prim)).GetSizeAttr().Set(size)


def truncated_crate(tmp_path):
    """A .usdc stage cut to half its length (a copy interrupted, say), read as a :class:`UsdScene`."""
    whole = metre_stage(tmp_path / "whole.usda")
    Usd.Stage.Open(str(whole)).Export(str(tmp_path / "bad.usdc"))
    data = (tmp_path / "bad.usdc").read_bytes()
    (tmp_path / "bad.usdc").write_bytes(data[: len(data) // 2])
    UsdScene(path=str(tmp_path / "bad.usdc"))


def refused_frame(tmp_path):
    """A second frame without the fluid's field (see :func:`test_a_refused_frame_writes_nothing_of_itself`)."""
    writer = UsdWriter(tmp_path / "frames.usda", 10.0, np.ones(2), fields=["density"])
    x = np.zeros((2, 3))
    writer.write_frame(0.0, x, x, np.ones(2), {"density": np.ones(2)})
    writer.write_frame(0.1, x, x, np.ones(2), {})


def writer(**kwargs):
    """A :class:`UsdWriter` over ``w.usda`` of two particles (those arguments replaced by ``kwargs``)."""
    return lambda tmp_path: UsdWriter(tmp_path / "w.usda", **{"fps": 10.0, "masses": np.ones(2), **kwargs})


@pytest.mark.parametrize("make,message", [
    (edited_stage(set_size("/W/Water", 0.0)), "/W/Water: size must be > 0, got 0"),  # not the schema's 2
    (edited_stage(with_prim("Sphere", "Ball", radius=0.0)), "/W/Ball: radius must be > 0, got 0"),
    (edited_stage(with_prim("Cylinder", "Pipe", height=0.0)), "/W/Pipe: height must be > 0, got 0"),
    (edited_stage(set_size("/W/Tank", -1.0)), "/W/Tank: size must be > 0, got -1"),  # not its bounds lo > hi
    (edited_stage(with_prim("", "far", role="probe")),
     "/W/far: a probe needs an Xformable prim (an Xform, say) for its position, got a typeless prim"),
    (edited_stage(with_prim("Cylinder", "Pipe", axis="W")), "/W/Pipe: axis must be one of X, Y, Z, got 'W'"),
    (edited_stage(with_prim("Mesh", "Hull", points=Vt.Vec3fArray([Gf.Vec3f(0, 0, 0)] * 3))),
     "/W/Hull: a Mesh needs points, faceVertexCounts and faceVertexIndices; missing or empty: faceVertexCounts, "
     "faceVertexIndices"),
    (edited_stage(None, text="not a stage\n"), "scene file '{tmp}/bad.usda' is not a valid USD stage: "),
    (edited_stage(None, text=""), "scene file '{tmp}/bad.usda' is not a valid USD stage: "),
    (truncated_crate, "scene file '{tmp}/bad.usdc' is not a valid USD stage: "),
    (edited_stage(None, text="neither\n", name="bad.usd"),
     "scene file '{tmp}/bad.usd' is not a valid USD stage: USD cannot read it as a layer"),
    (edited_stage(with_prim("Xform", "Group", role="container")), "/W/Group: wsph:role on an Xform; a shape must be"),
    (refused_frame, "fields must be exactly ['density'], got []"),
    (writer(frames_per_chunk=1.5), "frames_per_chunk must be None or an integer >= 1, got 1.5"),
    (writer(frames_per_chunk="x"), "frames_per_chunk must be None or an integer >= 1, got 'x'"),
    (writer(masses=None), "masses must be the fluid's particle masses [kg] (None only with varying=True"),
    (writer(bodies={"Paddle": (np.zeros((0, 3)), np.zeros(0))}),
     "body 'Paddle': needs points of shape (k, 3), k >= 1, and widths of shape (k,), got (0, 3) and (0,)"),
    (writer(bodies={"my body": (np.zeros((1, 3)), np.ones(1))}),
     "body 'my body': its name must be a valid USD prim name"),
])
def test_bad_input_is_refused_naming_the_prim_or_argument(tmp_path, make, message):
    """A bad shape attribute, probe prim, scene file or writer argument is refused in one line that names the prim,
    file, body or argument and what it may be, before anything is written: a writer's file already there is kept."""
    (tmp_path / "w.usda").write_text("#usda 1.0\n")  # a file the writer would overwrite
    with pytest.raises((ValueError, TypeError), match=re.escape(message.format(tmp=tmp_path))) as refused:
        make(tmp_path)
    assert "\n" not in str(refused.value)
    assert (tmp_path / "w.usda").read_text() == "#usda 1.0\n"


@pytest.mark.parametrize("frames_per_chunk", [None, 1])
def test_a_refused_frame_writes_nothing_of_itself(tmp_path, frames_per_chunk):
    """A frame refused for its fluid's arrays (a field of the wrong shape, one missing) leaves no sample at its time
    code, neither the fluid's nor a body's pose (checked before any is written), the frames before it intact; the
    next frame is written as usual."""
    path = tmp_path / "f.usda"
    out = UsdWriter(path, 10.0, np.ones(2), fields=["density"], frames_per_chunk=frames_per_chunk,
                    bodies={"Paddle": (np.zeros((1, 3)), np.ones(1))})
    x, pose = np.zeros((2, 3)), {"Paddle": ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))}
    for t in (0.0, 0.1):
        out.write_frame(t, x + t, x, np.ones(2), {"density": np.ones(2)}, bodies=pose)
    for fields in ({"density": np.ones(3)}, {}):
        with pytest.raises(ValueError, match=re.escape("density")):
            out.write_frame(0.2, x, x, np.ones(2), fields, bodies=pose)
    out.write_frame(0.3, x + 0.3, x, np.ones(2), {"density": np.ones(2)}, bodies=pose)
    out.close()
    stage = Usd.Stage.Open(str(path))
    fluid = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid"))
    assert fluid.GetPointsAttr().GetTimeSamples() == [0.0, 1.0, 3.0]
    assert UsdGeom.PrimvarsAPI(fluid).GetPrimvar("density").GetAttr().GetTimeSamples() == [0.0, 1.0, 3.0]
    translate = UsdGeom.Xformable(stage.GetPrimAtPath("/World/bodies/Paddle")).GetOrderedXformOps()[0]
    assert translate.GetAttr().GetTimeSamples() == [0.0, 1.0, 3.0]
    assert np.allclose(fluid.GetPointsAttr().Get(1.0), 0.1) and np.allclose(fluid.GetPointsAttr().Get(3.0), 0.3)
