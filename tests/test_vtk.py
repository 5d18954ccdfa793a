"""ParaView output (wsph.vtk.export_vtk): a stage's frames as .vtu files and a .pvd collection, read back with meshio
and compared with the stage, field by field, bit for bit."""

import os
import sys
from pathlib import Path
from xml.etree import ElementTree

import meshio
import numpy as np
import pytest
from pxr import Usd, UsdGeom, Vt

from wsph import scenes
from wsph.simulation import run_scene
from wsph.usd import UsdWriter
from wsph.vtk import export_vtk

FPS = 100.0


def collection(pvd):
    """The .pvd's DataSets as (timestep, part, name, file)."""
    root = ElementTree.parse(pvd).getroot()
    assert root.get("type") == "Collection"
    return [(float(d.get("timestep")), int(d.get("part")), d.get("name"), d.get("file"))
            for d in root.find("Collection").iter("DataSet")]


def usd_points(stage, path, code):
    """A Points prim's arrays at a time code, named as the .vtu names them."""
    prim = UsdGeom.Points(stage.GetPrimAtPath(path))
    out = {"points": np.array(prim.GetPointsAttr().Get(code)), "velocity": np.array(prim.GetVelocitiesAttr().Get(code)),
           "id": np.array(prim.GetIdsAttr().Get(code)), "width": np.array(prim.GetWidthsAttr().Get(code))}
    for primvar in UsdGeom.PrimvarsAPI(prim).GetAuthoredPrimvars():
        out[primvar.GetPrimvarName()] = np.array(primvar.Get(code))
    return out


def assert_part_equals_stage(vtu, stage, path, code):
    """Every array of a .vtu equals the stage's at that time code, bit for bit (float32, int64), and the .vtu holds
    exactly the stage's fields."""
    mesh = meshio.read(vtu)
    usd = usd_points(stage, path, code)
    assert mesh.cells[0].type == "vertex" and len(mesh.cells[0].data) == len(usd["points"])
    assert np.array_equal(mesh.points, usd.pop("points")) and mesh.points.dtype == np.float32
    assert set(mesh.point_data) == set(usd)
    for name, values in usd.items():
        assert mesh.point_data[name].dtype == values.dtype, name
        assert np.array_equal(mesh.point_data[name], values), name


@pytest.fixture(scope="module")
def tank(tmp_path_factory):
    """A still tank's stage (fluid, walls, a probe and a gauge) at 100 frames per second, and its export."""
    folder = tmp_path_factory.mktemp("vtk")
    usd = folder / "tank.usdc"
    scene = scenes.get("hydrostatic")(particles=200, t_end=0.03)
    run_scene(scene, "hydrostatic", out=str(usd), fps=FPS, progress=False,
              measures=[("probe", "wall", (0.0, 0.5)), ("gauge", "mid", (1.0,))])
    written = export_vtk(usd, folder / "paraview" / "run")
    return usd, folder / "paraview" / "run", written


def test_each_frame_of_each_part_is_the_stages(tank):
    """4 frames (0 to 0.03 s) x fluid (200 particles), walls and probes: every .vtu holds the stage's points and
    fields at its frame exactly (density, pressure, mass, velocity, id, width; a probe's reading), in a folder made
    for it; the .pvd lists each file at its time [s], part 0 the fluid, 1 the walls, 2 the probes."""
    usd, out, written = tank
    stage = Usd.Stage.Open(str(usd))
    codes = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid")).GetPointsAttr().GetTimeSamples()
    assert len(codes) == 4
    parts = {"fluid": "/World/fluid", "boundary": "/World/boundary", "probes": "/World/probes"}
    entries = collection(out / "tank.pvd")
    assert written == [str(out / f) for *_, f in entries] + [str(out / "tank.pvd")]
    assert [(t, part, name) for t, part, name, _ in entries] == [
        (code / FPS, part, name) for code in codes for part, name in enumerate(parts)]
    assert [t for t, *_ in entries[::3]] == [0.0, 0.01, 0.02, 0.03]
    for k, code in enumerate(codes):
        for name, path in parts.items():
            file = f"tank_{name}_{k:06d}.vtu"
            assert (code / FPS, list(parts).index(name), name, file) in entries
            assert_part_equals_stage(out / file, stage, path, code)
    fluid = meshio.read(out / "tank_fluid_000003.vtu")
    assert len(fluid.points) == 200 and np.ptp(fluid.point_data["pressure"]) > 1000.0  # a hydrostatic column
    assert np.ptp(meshio.read(out / "tank_fluid_000003.vtu").point_data["velocity"]) > 0.0


def test_a_gas_carries_its_energy_and_temperature(tmp_path):
    """A shock tube (energy equation): the fluid's .vtu holds internalEnergy [J/kg] and temperature [K] besides the
    liquid's fields, each equal to the stage's."""
    usd = tmp_path / "st.usdc"
    run_scene(scenes.get("shock-tube")(particles=200, t_end=0.02), "shock-tube", out=str(usd), fps=FPS,
              progress=False)
    export_vtk(usd, tmp_path)
    fields = set(meshio.read(tmp_path / "st_fluid_000002.vtu").point_data)
    assert fields == {"velocity", "density", "pressure", "mass", "id", "width", "internalEnergy", "temperature"}
    assert_part_equals_stage(tmp_path / "st_fluid_000002.vtu", Usd.Stage.Open(str(usd)), "/World/fluid", 2.0)


def test_a_chosen_frame_in_ascii(tank, tmp_path):
    """frames=[2], binary=False: one frame's files, ASCII, equal to the stage's (11 significant digits carry a
    float32 exactly); the .pvd lists that frame alone."""
    usd, _, _ = tank
    written = export_vtk(usd, tmp_path, frames=[2], binary=False)
    assert [os.path.basename(p) for p in written] == ["tank_fluid_000002.vtu", "tank_boundary_000002.vtu",
                                                      "tank_probes_000002.vtu", "tank.pvd"]
    assert 'format="ascii"' in (tmp_path / "tank_fluid_000002.vtu").read_text()
    assert [t for t, *_ in collection(tmp_path / "tank.pvd")] == [0.02] * 3
    assert_part_equals_stage(tmp_path / "tank_fluid_000002.vtu", Usd.Stage.Open(str(usd)), "/World/fluid", 2.0)


def quaternion_matrix(x, y, z, w):
    """The rotation of a unit quaternion (x, y, z, w), written out."""
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_a_floating_bodys_particles_follow_its_pose(tmp_path):
    """A box released 2 cm above the water, 3 frames: its part (2; the scene names the body "body") holds its wall
    particles at R(q) x_body + t of each frame's pose read from the stage (to float32 round-off, 1e-6 m), and it
    falls between frames."""
    usd = tmp_path / "box.usdc"
    scene = scenes.get("floating-body")(particles=400, t_end=0.04)
    run_scene(scene, "floating-body", out=str(usd), fps=50.0, progress=False)
    export_vtk(usd, tmp_path / "vtk")
    entries = collection(tmp_path / "vtk" / "box.pvd")
    assert [(part, name) for _, part, name, _ in entries[:3]] == [(0, "fluid"), (1, "boundary"), (2, "body_body")]
    stage = Usd.Stage.Open(str(usd))
    body = stage.GetPrimAtPath("/World/bodies/body")
    geometry = UsdGeom.Points(body.GetChild("geometry"))
    x_body = np.array(geometry.GetPointsAttr().Get(), dtype=np.float64)
    centres = []
    for k, code in enumerate((0.0, 1.0, 2.0)):
        t = np.array(body.GetAttribute("xformOp:translate").Get(code))
        q = body.GetAttribute("xformOp:orient").Get(code)
        rotation = quaternion_matrix(*q.GetImaginary(), q.GetReal())
        mesh = meshio.read(tmp_path / "vtk" / f"box_body_body_{k:06d}.vtu")
        assert np.abs(mesh.points - (x_body @ rotation.T + t)).max() < 1e-6
        assert np.array_equal(mesh.point_data["width"], np.array(geometry.GetWidthsAttr().Get()))
        centres.append(mesh.points.mean(axis=0))
    assert centres[2][1] < centres[0][1] - 1e-3  # released above the water, it falls


def test_a_turned_body(tmp_path):
    """A body turned 0.7 rad about the axis (1, 2, 2)/3 and moved by (0.5, -0.25, 2) [m]: its .vtu points are
    R(q) x_body + t (to 1e-6 m), the rotation written out by hand."""
    x_body = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.3], [0.1, -0.2, 0.3]], dtype=np.float32)
    writer = UsdWriter(tmp_path / "turn.usda", 10.0, np.ones(1), bodies={"plate": (x_body, np.full(4, 0.05))})
    axis, angle = np.array([1.0, 2.0, 2.0]) / 3.0, 0.7
    q = np.array([*(np.sin(angle / 2) * axis), np.cos(angle / 2)])  # (x, y, z, w)
    t = np.array([0.5, -0.25, 2.0])
    writer.write_frame(0.0, np.zeros((1, 3)), np.zeros((1, 3)), np.ones(1), bodies={"plate": (t, q)})
    writer.close()
    export_vtk(tmp_path / "turn.usda", tmp_path)
    mesh = meshio.read(tmp_path / "turn_body_plate_000000.vtu")
    assert np.abs(mesh.points - (x_body @ quaternion_matrix(*q).T + t)).max() < 1e-6


def test_a_surface_mesh(tmp_path):
    """A /World/surface Mesh of 2 triangles, a quad and a pentagon with normals, its vertices and faces changing
    between 2 frames: its part holds the vertices, the faces as triangle, quad and polygon cells and the normals of
    each frame, as the stage holds them."""
    writer = UsdWriter(tmp_path / "s.usda", 10.0, np.ones(1))
    mesh = UsdGeom.Mesh.Define(writer.stage, "/World/surface")
    frames = []
    for k in range(2):
        writer.write_frame(k / 10.0, np.zeros((1, 3)), np.zeros((1, 3)), np.ones(1))
        x = np.random.default_rng(k).random((6, 3), dtype=np.float32)
        indices = (np.array([0, 1, 2, 1, 2, 3, 4, 3, 4, 5, 0, 1, 2, 3, 4]) + k) % 6
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(x), float(k))
        mesh.GetFaceVertexCountsAttr().Set([3, 4, 3, 5], float(k))
        mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(indices.astype(np.int32)), float(k))
        mesh.GetNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(x[::-1].copy()), float(k))
        frames.append((x, indices))
    writer.close()
    export_vtk(tmp_path / "s.usda", tmp_path)
    assert [name for _, _, name, _ in collection(tmp_path / "s.pvd")] == ["fluid", "surface"] * 2
    for k, (x, indices) in enumerate(frames):
        read = meshio.read(tmp_path / f"s_surface_{k:06d}.vtu")
        assert np.array_equal(read.points, x) and np.array_equal(read.point_data["normal"], x[::-1])
        assert {c.type: c.data.tolist() for c in read.cells} == {
            "triangle": [indices[:3].tolist(), indices[7:10].tolist()], "quad": [indices[3:7].tolist()],
            "polygon": [indices[10:].tolist()]}


def test_a_runs_reconstructed_surface(tmp_path):
    """A 3D dam break run with its free surface (run_scene's surface=True, pysplashsurf): the surface part of each
    frame holds the stage's vertices, triangles and normals exactly, after the fluid and the walls."""
    pytest.importorskip("pysplashsurf")
    usd = tmp_path / "d3.usdc"
    run_scene(scenes.get("dam-break")(dim=3, particles=2000, t_end=0.02), "dam-break", out=str(usd), fps=FPS,
              progress=False, surface=True)
    export_vtk(usd, tmp_path)
    assert [(part, name) for _, part, name, _ in collection(tmp_path / "d3.pvd")[:3]] == [
        (0, "fluid"), (1, "boundary"), (2, "surface")]
    stage = Usd.Stage.Open(str(usd))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/surface"))
    for k, code in enumerate((0.0, 1.0, 2.0)):
        read = meshio.read(tmp_path / f"d3_surface_{k:06d}.vtu")
        assert len(read.points) > 1000 and [c.type for c in read.cells] == ["triangle"]
        assert np.array_equal(read.points, np.array(mesh.GetPointsAttr().Get(code)))
        assert np.array_equal(read.cells[0].data.ravel(), np.array(mesh.GetFaceVertexIndicesAttr().Get(code)))
        assert np.array_equal(read.point_data["normal"], np.array(mesh.GetNormalsAttr().Get(code)))


def test_a_channels_changing_count(tmp_path):
    """An open channel (11 frames at 25 per second): each frame's fluid .vtu holds that frame's live particles,
    their ids and masses (time-sampled in the stage), and the count changes between frames."""
    usd = tmp_path / "ch.usdc"
    run_scene(scenes.get("channel")(channel=(0.4, 0.1), particles=400, t_end=0.4), "channel", out=str(usd), fps=25.0,
              progress=False)
    export_vtk(usd, tmp_path)
    stage = Usd.Stage.Open(str(usd))
    codes = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid")).GetPointsAttr().GetTimeSamples()
    assert len(codes) == 11
    counts = set()
    for k, code in enumerate(codes):
        assert_part_equals_stage(tmp_path / f"ch_fluid_{k:06d}.vtu", stage, "/World/fluid", code)
        counts.add(len(meshio.read(tmp_path / f"ch_fluid_{k:06d}.vtu").points))
    assert len(counts) > 1


def test_value_clip_chunks_of_a_varying_count(tmp_path):
    """A stage of 2-frame chunk layers (3 chunks) whose count grows 3, 4, ... 7: each frame's .vtu holds exactly the
    arrays written, the time of frame k is k / 8 s."""
    usd = tmp_path / "grow.usdc"
    writer = UsdWriter(usd, 8.0, None, fields=["density"], varying=True, frames_per_chunk=2)
    frames = []
    for k in range(5):
        n = 3 + k
        rng = np.random.default_rng(k)
        frame = {"x": rng.random((n, 3), dtype=np.float32), "v": rng.random((n, 3), dtype=np.float32),
                 "rho": rng.random(n, dtype=np.float32), "ids": np.arange(n) + 10 * k,
                 "m": np.full(n, 0.5 + k, dtype=np.float32)}
        writer.write_frame(k / 8.0, frame["x"], frame["v"], np.full(n, 0.1), {"density": frame["rho"]},
                           ids=frame["ids"], masses=frame["m"])
        frames.append(frame)
    writer.close()
    assert len(os.listdir(tmp_path / "grow.frames")) == 3
    export_vtk(usd, tmp_path / "out")
    assert [t for t, *_ in collection(tmp_path / "out" / "grow.pvd")] == [k / 8.0 for k in range(5)]
    for k, frame in enumerate(frames):
        mesh = meshio.read(tmp_path / "out" / f"grow_fluid_{k:06d}.vtu")
        assert np.array_equal(mesh.points, frame["x"]) and np.array_equal(mesh.point_data["velocity"], frame["v"])
        assert np.array_equal(mesh.point_data["density"], frame["rho"])
        assert np.array_equal(mesh.point_data["id"], frame["ids"])
        assert np.array_equal(mesh.point_data["mass"], frame["m"])


def test_refusals_name_the_argument_and_write_nothing(tank, tmp_path, monkeypatch):
    usd, _, _ = tank
    out = tmp_path / "new"
    with pytest.raises(ValueError, match="usd_path: no file at"):
        export_vtk(tmp_path / "missing.usdc", out)
    (tmp_path / "notes.usda").write_text("not a stage\n")
    with pytest.raises(ValueError, match="usd_path: .* is not a USD stage"):
        export_vtk(tmp_path / "notes.usda", out)
    other = Usd.Stage.CreateNew(str(tmp_path / "other.usda"))
    UsdGeom.Xform.Define(other, "/World")
    other.Save()
    with pytest.raises(ValueError, match="usd_path: .* is not a wsph stage"):
        export_vtk(tmp_path / "other.usda", out)
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="out_dir: .* is a file"):
        export_vtk(usd, tmp_path / "file")
    with pytest.raises(ValueError, match="out_dir: .* is a file"):
        export_vtk(usd, tmp_path / "file" / "below")
    with pytest.raises(ValueError, match=r"frames: each must be a frame index from 0 to 3 .* got 4"):
        export_vtk(usd, out, frames=[0, 4])
    monkeypatch.setattr(os, "access", lambda path, mode: False)  # a folder this user cannot write (even as root)
    with pytest.raises(ValueError, match="out_dir: .* is not writable"):
        export_vtk(usd, out)
    assert not out.exists()


def test_the_cost_benchmark_runs(tmp_path):
    """benchmarks/vtk_export.py at a tiny size (the figures of docs/guide/paraview.md come from it at 3200 and 20000
    particles): a row per stage with its time and size per frame."""
    bench = Path(__file__).resolve().parent.parent / "benchmarks"
    sys.path.insert(0, str(bench))
    try:
        import vtk_export
    finally:
        sys.path.remove(str(bench))
    row = vtk_export.measure(400, 2, 1, str(tmp_path))
    assert row["frames"] == 2 and row["particles"] >= 200 and row["walls"] > 0
    assert row["ms_per_frame"] > 0 and row["mb_per_frame"] > 0
    row = vtk_export.memory(500, 12, str(tmp_path))  # 2 chunk layers
    assert row["frames"] == 12 and row["chunk_mb"] > 0 and row["last_frame_mb"] > 0
